"""compare: a run of the node graph against the batch engine, exactly or statistically.

    python -m cr_study.compare RUN
    python -m cr_study.compare --bands BATCH_RUN RUN [RUN ...] [--out DIR]

Exactly (lockstep): for each condition of the run's ``trials.csv`` it runs the batch engine
(rendered vision, the path the graph's vision nodes take) for the same seed, experiment and
number of trials and compares every field of every trial record. Exit 0 when all are
identical, 1 (naming the first differing trial and field) otherwise, 2 for a folder without
trials.

Statistically (``--bands``, for realtime runs, which are asynchronous and not repeatable):
each run is one experiment of a distribution the batch run (many experiments of the same
configuration) samples. For each statistic of :data:`BAND_STATISTICS`, computed over the
run's first T trials, the batch gives its 95 % band (2.5th-97.5th percentile over its
experiments' first T trials); the run agrees where it falls inside. The 5-trial moving mean
of the reward is also compared trial by trial (the share of trials inside the batch's
per-trial band; a run agrees with 80 % or more). A statistic *agrees* when most runs fall
inside its band (each run falls outside by chance 5 % of the time). Exit 0 when every statistic agrees, 1 otherwise.
``--out`` writes ``bands.csv`` (a row per condition x statistic x run), ``bands.json`` and
``bands_<condition>.png`` (the Fig. 5 analogue: the batch band and every run).
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
from typing import Optional, Sequence

import numpy as np

from cr_sim.config import Config, load
from cr_sim.trial import run_trials

from .batch import BatchSettings
from .claims import actions_per_mating, moving_mean
from .results import condition_data, read_trials


def differences(condition: str, seed: int, experiment: int, records: np.ndarray,
                config: Config) -> list:
    """(trial, field) of every difference between ``records`` (T,) and the batch engine."""
    settings = BatchSettings(vision='rendered', config=config)
    batch = run_trials(settings.task(), settings.learners(condition), seed, [experiment],
                       len(records))[0]
    out = []
    for t, (a, b) in enumerate(zip(records, batch)):
        for field in records.dtype.names:
            x, y = np.asarray(a[field]), np.asarray(b[field])
            same = np.allclose(x, y, rtol=0, atol=1e-6) if x.dtype.kind == 'f' \
                else np.array_equal(x, y)
            if not same:
                out.append((t, field, x.tolist(), y.tolist()))
    return out


def _face_peak(d, trials: slice) -> np.ndarray:
    """(E,) mass of the largest cell of each experiment's face-visit distribution."""
    dist, ok = d.face_distributions(trials)
    return np.where(ok, dist.max(axis=(1, 2)), math.nan)


def _last(d, n: int) -> slice:
    return slice(max(0, d.trials - n), d.trials)


#: (name, what it is, per-experiment statistic of a ConditionData cut to the run's trials).
BAND_STATISTICS = (
    ('reward_first_10', 'mean sender reward, trials 1-10',
     lambda d: d.reward[:, :10].mean(axis=1)),
    ('reward_r_first_10', 'mean receiver reward, trials 1-10',
     lambda d: d.reward_r[:, :10].mean(axis=1)),
    ('reward_last_20', 'mean sender reward, last 20 trials',
     lambda d: d.reward[:, _last(d, 20)].mean(axis=1)),
    ('reward_r_last_20', 'mean receiver reward, last 20 trials',
     lambda d: d.reward_r[:, _last(d, 20)].mean(axis=1)),
    ('mated_fraction', 'share of trials that end in a mating', lambda d: d.mated.mean(axis=1)),
    ('actions_per_mating_second_half', 'mean sender actions per mated trial, second half',
     lambda d: actions_per_mating(d, slice(d.trials // 2, d.trials))),
    ('learning_time', 'sender learning time of all trials, s',
     lambda d: d.cum_learning_time[:, -1]),
    ('face_peak_first_20', 'largest cell of the face-visit distribution, trials 1-20',
     lambda d: _face_peak(d, slice(0, min(20, d.trials)))),
    ('face_peak_last_20', 'largest cell of the face-visit distribution, last 20 trials',
     lambda d: _face_peak(d, _last(d, 20))),
)


def _cut(d, trials: int):
    """The condition data restricted to its first ``trials`` trials."""
    import dataclasses
    return dataclasses.replace(d, **{f.name: getattr(d, f.name)[:, :trials]
                                     for f in dataclasses.fields(d)
                                     if f.name not in ('name', 'seeds')})


def bands(batch: dict, runs: Sequence[dict]) -> list:
    """Rows comparing each run with the batch's 95 % bands (see the module docstring).

    ``batch`` and each of ``runs``: {condition: ConditionData} (a run: one experiment per
    condition, or several). Rows: condition, statistic, description, run, trials, value,
    band_low, band_high, inside."""
    rows = []
    for condition, b in batch.items():
        for k, run in enumerate(runs):
            if condition not in run:
                continue
            g = run[condition]
            if g.trials > b.trials:
                raise ValueError(f'{condition}: the run has {g.trials} trials, the batch only '
                                 f'{b.trials}')
            ref = _cut(b, g.trials)
            for name, text, stat in BAND_STATISTICS:
                with np.errstate(invalid='ignore'):
                    low, high = np.nanpercentile(stat(ref), [2.5, 97.5])
                for e, value in enumerate(stat(g)):
                    rows.append({'condition': condition, 'statistic': name, 'description': text,
                                 'run': k if g.runs == 1 else f'{k}.{e}', 'trials': g.trials,
                                 'value': float(value), 'band_low': float(low),
                                 'band_high': float(high),
                                 'inside': bool(low <= value <= high)})
            curve_b = moving_mean(ref.reward, 5)
            low, high = np.percentile(curve_b, [2.5, 97.5], axis=0)
            for e, curve in enumerate(moving_mean(g.reward, 5)):
                share = float(np.mean((curve >= low) & (curve <= high)))
                rows.append({'condition': condition, 'statistic': 'reward_ma5_per_trial',
                             'description': 'share of trials whose 5-trial moving mean of the '
                                            'sender reward is inside the per-trial band',
                             'run': k if g.runs == 1 else f'{k}.{e}', 'trials': g.trials,
                             'value': share, 'band_low': 0.8, 'band_high': 1.0,
                             'inside': bool(share >= 0.8)})
    return rows


def agreement(rows: Sequence[dict]) -> dict:
    """{(condition, statistic): (runs inside, runs)}; a statistic agrees with most inside."""
    out = {}
    for r in rows:
        inside, n = out.get((r['condition'], r['statistic']), (0, 0))
        out[(r['condition'], r['statistic'])] = (inside + int(r['inside']), n + 1)
    return out


def _load_run(path: str) -> dict:
    table = os.path.join(path, 'trials.csv')
    if not os.path.isfile(table):
        raise ValueError(f'{path}: no trials.csv')
    return {c: condition_data(c, list(experiments), records)
            for c, (_, experiments, records) in read_trials(table).items()}


def plot_bands(batch: dict, runs: Sequence[dict], out_dir: str) -> list:
    """``bands_<condition>.png``: the 5-trial moving mean of the reward per trial, sender and
    receiver, the batch's mean and 95 % band (percentiles) and every run."""
    from .plots import COLOURS, LABELS, _plt
    plt = _plt()
    paths = []
    for condition, b in batch.items():
        mine = [r[condition] for r in runs if condition in r]
        if not mine:
            continue
        trials = max(g.trials for g in mine)
        ref = _cut(b, trials)
        fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
        for ax, field, who in ((axes[0], 'reward', 'sender'), (axes[1], 'reward_r', 'receiver')):
            curves = moving_mean(getattr(ref, field), 5)
            x = np.arange(1, trials + 1)
            low, high = np.percentile(curves, [2.5, 97.5], axis=0)
            ax.fill_between(x, low, high, color=COLOURS.get(condition), alpha=0.2,
                            label=f'batch, 95 % of {ref.runs} experiments')
            ax.plot(x, curves.mean(axis=0), color=COLOURS.get(condition), lw=1.5,
                    label='batch, mean')
            for k, g in enumerate(mine):
                for curve in moving_mean(getattr(g, field), 5):
                    ax.plot(np.arange(1, g.trials + 1), curve, color='k', lw=0.8, alpha=0.7,
                            label='graph runs' if k == 0 else None)
            ax.set_title(f'{LABELS.get(condition, condition)}: {who}', fontsize=10)
            ax.set_xlabel('trial')
            ax.grid(alpha=0.3)
        axes[0].set_ylabel('reward, 5-trial moving average')
        axes[0].legend(loc='lower right', fontsize=8)
        fig.suptitle('Realtime node graph vs batch engine (same configuration)')
        fig.tight_layout()
        path = os.path.join(out_dir, f'bands_{condition}.png')
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths


def main_bands(batch_dir: str, run_dirs: Sequence[str], out: Optional[str]) -> int:
    try:
        batch = _load_run(batch_dir)
        runs = [_load_run(r) for r in run_dirs]
        rows = bands(batch, runs)
    except ValueError as err:
        print(f'compare: {err}', file=sys.stderr)
        return 2
    if not rows:
        print('compare: no condition of the runs is in the batch run', file=sys.stderr)
        return 2
    verdicts = agreement(rows)
    print(f'{"condition":10} {"statistic":32} {"runs inside":>11}  values [batch 95 % band]')
    for (condition, name), (inside, n) in verdicts.items():
        mine = [r for r in rows if r['condition'] == condition and r['statistic'] == name]
        values = ', '.join(f'{r["value"]:.3g}' for r in mine)
        print(f'{condition:10} {name:32} {inside:>5}/{n:<5}  {values} '
              f'[{mine[0]["band_low"]:.3g}, {mine[0]["band_high"]:.3g}]')
    agree = all(2 * inside > n for inside, n in verdicts.values())
    print('compare: every statistic agrees with the batch engine' if agree else
          'compare: some statistics fall outside the batch\'s bands: ' + ', '.join(
              f'{c}/{s}' for (c, s), (i, n) in verdicts.items() if 2 * i <= n))
    if out:
        os.makedirs(out, exist_ok=True)
        with open(os.path.join(out, 'bands.csv'), 'w', newline='') as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        with open(os.path.join(out, 'bands.json'), 'w') as f:
            json.dump({'batch': batch_dir, 'runs': list(run_dirs), 'agree': agree,
                       'statistics': {f'{c}/{s}': {'inside': i, 'runs': n}
                                      for (c, s), (i, n) in verdicts.items()}}, f, indent=1)
        plot_bands(batch, runs, out)
    return 0 if agree else 1


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog='compare', description=__doc__.split('\n')[0])
    p.add_argument('run', nargs='+', help='run folder(s) with trials.csv')
    p.add_argument('--bands', metavar='BATCH_RUN', default=None,
                   help='compare statistically with the 95 %% bands of this batch run')
    p.add_argument('--out', default=None, help='--bands: write bands.csv/json/png here')
    args = p.parse_args(argv)
    if args.bands:
        return main_bands(args.bands, args.run, args.out)
    if len(args.run) != 1:
        p.error('an exact comparison takes one run folder')
    args.run = args.run[0]
    path = os.path.join(args.run, 'trials.csv')
    summary = os.path.join(args.run, 'summary.json')
    if not (os.path.isfile(path) and os.path.isfile(summary)):
        print(f'compare: {args.run}: no trials.csv and summary.json', file=sys.stderr)
        return 2
    with open(summary) as f:
        config = load(data=json.load(f)['run'].get('config'))
    code = 0
    for condition, (seed, experiments, records) in read_trials(path).items():
        for experiment, rows in zip(experiments, records):
            diff = differences(condition, seed, experiment, rows, config)
            if diff:
                t, field, graph, batch = diff[0]
                print(f'compare: {condition}, seed {seed}, experiment {experiment}: '
                      f'{len(diff)} difference(s); first: trial {t} {field}: run {graph}, '
                      f'batch engine {batch}')
                code = 1
            else:
                print(f'compare: {condition}, seed {seed}, experiment {experiment}: all '
                      f'{len(rows)} trials identical to the batch engine\'s')
    return code


if __name__ == '__main__':
    sys.exit(main())
