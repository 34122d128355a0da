"""PNG figures of a batch run (matplotlib, Agg back end): analogues of the paper's Fig. 3, 4.

Fig. 3 analogue -- mean reward per trial over learning time
    The paper plots "the average reward per trial for 50 simulation experiments plotted as
    function of learning time". Experiments reach trial k at different learning times, so we
    plot **per trial index** k: y = mean over experiments of the sender's reward in trial k,
    x = mean over experiments of the sender's cumulative learning time at the end of trial k.
    Every point then averages exactly one value of every experiment, so the shaded band is a
    proper 95 % t interval across experiments; binning by learning time instead would mix
    different numbers of trials per experiment and leave empty or one-experiment bins where
    the runs spread out. No smoothing is applied. Like the paper's figure, the y axis is cut
    (at -3) when the first trials without macros go far below.

Fig. 4 analogue -- face-visible states of the sender
    Normalized 5 x 5 distributions over (angle, size) of the states the sender visited while
    it saw the receiver's face, for trials 1-20 ("after 20 trials") and for the last 20
    trials ("end of learning"), each experiment normalized then averaged; four panels in the
    paper's order: (a) without macros, 20 trials; (b) without, end; (c) with, 20; (d) with, end.

Actions per mating
    Mean over experiments of the sender's actions (learning steps) in each mated trial, with a
    10-trial moving mean, both conditions.
"""
from __future__ import annotations

import contextlib
import math
import os
import warnings

import numpy as np

from .claims import (early_window, end_window, FIG4_WINDOW, HARDWARE_STOP, mean_time_axis,
                     moving_mean, state_distribution, t975)

LABELS = {'macros': 'with macro actions', 'no_macros': 'without macro actions'}
COLOURS = {'macros': 'tab:blue', 'no_macros': 'tab:red'}


def _plt():
    import matplotlib
    matplotlib.use('Agg', force=True)
    import matplotlib.pyplot as plt
    return plt


@contextlib.contextmanager
def _empty_is_nan():
    """A mean or spread over no finite value is NaN, as intended: no warning about it."""
    with np.errstate(invalid='ignore'), warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)
        yield


def _band(y: np.ndarray):
    """Mean and 95 % t half-width over axis 0, NaN-aware."""
    n = np.isfinite(y).sum(axis=0)
    with _empty_is_nan():
        m = np.nanmean(y, axis=0) if y.size else np.array([])
        sd = np.nanstd(y, axis=0, ddof=1) if y.shape[0] > 1 else np.full(y.shape[1], np.nan)
    h = np.array([t975(int(k) - 1) if k > 1 else math.nan for k in n]) * sd / np.sqrt(
        np.maximum(n, 1))
    return m, h


def fig3_reward(data: dict, path: str, cut: float = -3.0, title: str = '') -> str:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for name, d in data.items():
        x = mean_time_axis(d)
        m, h = _band(d.reward.astype(float))
        c = COLOURS.get(name)
        ax.plot(x, m, color=c, lw=1.2, label=f'{LABELS.get(name, name)} (n={d.runs})')
        if d.runs > 1:
            ax.fill_between(x, m - h, m + h, color=c, alpha=0.25, lw=0)
    ax.axhline(0.9, color='grey', ls=':', lw=0.8)
    lows = [float(np.nanmin(d.reward.mean(axis=0))) for d in data.values() if d.trials]
    if lows and min(lows) < cut:
        ax.set_ylim(cut, 1.3)
        ax.text(0.01, 0.02, f"cut at {cut:g} like the paper's Fig. 3; lowest mean reward "
                f'{min(lows):.1f}', transform=ax.transAxes, fontsize=8, color='grey')
    ax.set_xlabel('learning time of the sender (s), mean over experiments at each trial')
    ax.set_ylabel('reward per trial (sender)')
    ax.set_title('Fig. 3 analogue: mean reward per trial, 95 % band across experiments'
                 + (f'\n{title}' if title else ''), fontsize=10 if title else None)
    ax.legend(loc='lower right')
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def fig4_states(data: dict, path: str, windows: dict = None,
                title: str = f'Fig. 4 analogue: sender, face visible (first / last {FIG4_WINDOW} '
                             'trials)') -> str:
    """Face-visible state distributions; ``windows`` maps a condition to its two trial
    windows (slices; default the first and the last 20 trials).
    """
    plt = _plt()
    windows = windows or {}
    order = [(n, w) for n in ('no_macros', 'macros') if n in data for w in ('early', 'end')]
    order += [(n, w) for n in data if n not in ('no_macros', 'macros') for w in ('early', 'end')]
    cols = 2
    rows = max(1, math.ceil(len(order) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(9, 3.8 * rows), squeeze=False)
    edges = ['-π/2', '-3π/10', '-π/10', 'π/10', '3π/10', 'π/2']
    letters = 'abcdefgh'
    for k, ax in enumerate(axes.flat):
        if k >= len(order):
            ax.axis('off')
            continue
        name, which = order[k]
        d = data[name]
        default = (early_window(d), end_window(d))
        win = windows.get(name, default)[0 if which == 'early' else 1]
        dist = state_distribution(d, win)
        im = ax.imshow(dist.T, origin='lower', extent=(0, 5, 0, 5), vmin=0,
                       vmax=max(0.2, float(np.nanmax(dist)) if np.isfinite(dist).any() else 0.2),
                       cmap='viridis')
        for a in range(5):
            for s in range(5):
                v = dist[a, s]
                if np.isfinite(v):
                    ax.text(a + 0.5, s + 0.5, f'{v:.2f}', ha='center', va='center',
                            color='w' if v < 0.6 * im.get_clim()[1] else 'k', fontsize=7)
        ax.set_xticks(range(6))
        ax.set_xticklabels(edges, fontsize=7)
        ax.set_yticks(range(6))
        ax.set_yticklabels([f'{v:.1f}' for v in np.linspace(0, 1, 6)], fontsize=7)
        ax.set_xlabel('angle (bearing, rad)')
        ax.set_ylabel('size state')
        span = f'trials {win.start + 1}-{win.stop}'
        ax.set_title(f'({letters[k]}) {LABELS.get(name, name)}, {span}', fontsize=9)
        fig.colorbar(im, ax=ax, fraction=0.046)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def actions_per_mating(data: dict, path: str) -> str:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for name, d in data.items():
        a = np.where(d.mated, d.actions.astype(float), np.nan)
        with _empty_is_nan():
            m = np.nanmean(a, axis=0) if d.runs else a
        trials = np.arange(1, d.trials + 1)
        c = COLOURS.get(name)
        ax.plot(trials, m, color=c, alpha=0.3, lw=0.8)
        ok = np.isfinite(m)
        sm = moving_mean(np.where(ok, m, 0.0), 10) / np.maximum(
            moving_mean(ok.astype(float), 10), 1e-12)
        sm[moving_mean(ok.astype(float), 10) == 0] = np.nan
        ax.plot(trials, sm, color=c, lw=1.6, label=f'{LABELS.get(name, name)} (10-trial mean)')
    ax.axhline(20, color='tab:blue', ls=':', lw=0.8)
    ax.axhline(50, color='tab:red', ls=':', lw=0.8)
    ax.set_yscale('log')
    ax.set_xlabel('trial')
    ax.set_ylabel('sender actions per mating')
    ax.set_title('Actions per mating (mean over experiments; dotted: paper 20 and 50)')
    ax.legend()
    ax.grid(alpha=0.3, which='both')
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def fig5_hardware(data: dict, path: str) -> str:
    """Fig. 5 analogue: reward per trial as a moving average over 5 trials, sender and
    receiver, over learning time; without macros up to the paper's trial 83 and beyond.
    """
    plt = _plt()
    fig, axes = plt.subplots(1, len(data), figsize=(6 * len(data), 4.2), squeeze=False)
    for ax, (name, d) in zip(axes.flat, data.items()):
        x = mean_time_axis(d)
        for reward, who, style in ((d.reward, 'sender', '-'), (d.reward_r, 'receiver', '--')):
            curve = moving_mean(reward.astype(float).mean(axis=0), 5)
            ax.plot(x, curve, style, color=COLOURS.get(name), lw=1.2, label=who)
        if name == 'no_macros' and d.trials >= HARDWARE_STOP:
            ax.axvline(x[HARDWARE_STOP - 1], color='grey', ls=':', lw=0.8)
            ax.text(x[HARDWARE_STOP - 1], ax.get_ylim()[0], f' trial {HARDWARE_STOP}',
                    fontsize=8, color='grey', va='bottom')
        ax.axhline(0.6, color='grey', ls=':', lw=0.8)
        ax.set_xlabel('learning time (s), mean over experiments at each trial')
        ax.set_ylabel('reward per trial, 5-trial moving average')
        ax.set_title(f'{LABELS.get(name, name)} (n={d.runs})', fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(loc='lower right')
    fig.suptitle('Fig. 5 analogue (hardware-like profile): mean over experiments')
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


EVOLUTION_PANELS = (('population', 'population (live robots)'), ('energy', 'mean energy'),
                    ('captures_per_robot_hour', 'captures per robot-hour'),
                    ('matings_per_robot_hour', 'matings per robot-hour'),
                    ('mate_threshold_mean', 'gene mate_threshold (mean)'),
                    ('forage_fraction', 'time foraging (fraction)'))


def evolution(rows, path: str, title: str = '') -> str:
    """A colony study (``generations.csv`` rows): six panels over time, each colony (grey)
    and the mean over colonies with its 95 % t band (blue).
    """
    plt = _plt()
    colonies = sorted({r['colony'] for r in rows})
    windows = max(r['window'] for r in rows) + 1
    hours = np.array([r['step'] for r in rows if r['colony'] == colonies[0]]) * 0.2 / 3600
    fig, axes = plt.subplots(2, 3, figsize=(11, 5.5), sharex=True)
    for ax, (column, label) in zip(axes.ravel(), EVOLUTION_PANELS):
        y = np.full((len(colonies), windows), np.nan)
        for r in rows:
            v = r[column]
            y[colonies.index(r['colony']), r['window']] = np.nan if v is None else v
        m, h = _band(y)
        for colony in y:
            ax.plot(hours[:windows], colony, color='0.6', lw=0.6, alpha=0.7)
        ax.plot(hours[:windows], m, color='tab:blue')
        ax.fill_between(hours[:windows], m - h, m + h, color='tab:blue', alpha=0.2, lw=0)
        ax.set_title(label, fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel('time (h)')
    fig.suptitle(title or f'{len(colonies)} colonies (grey) and their mean (95 % band)',
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_all(data: dict, out_dir: str, profile: str = 'simulation') -> list[str]:
    """Write the figures into ``out_dir`` (with the hardware ones for the hardware-like
    profile); returns their paths.
    """
    os.makedirs(out_dir, exist_ok=True)
    paths = [fig3_reward(data, os.path.join(out_dir, 'fig3_reward.png')),
             fig4_states(data, os.path.join(out_dir, 'fig4_states.png')),
             actions_per_mating(data, os.path.join(out_dir, 'actions_per_mating.png'))]
    if profile == 'hardware':
        paths.append(fig5_hardware(data, os.path.join(out_dir, 'fig5_hardware.png')))
        windows = {'no_macros': (slice(0, FIG4_WINDOW),
                                 slice(HARDWARE_STOP - FIG4_WINDOW, HARDWARE_STOP))}
        paths.append(fig4_states(data, os.path.join(out_dir, 'fig6_states.png'), windows,
                                 'Fig. 6 analogue (hardware-like profile): sender, face '
                                 f'visible; without macros at trial {HARDWARE_STOP}'))
    return paths
