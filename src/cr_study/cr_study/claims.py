"""The paper's simulation claims beside what our batch runs measure (docs/paper.md, "The
claims we test").

Every claim has an explicit operational test on the per-trial results of E independent
experiments of T trials (sender values unless stated, as in the paper's Fig. 3 and 4), a 95 %
confidence interval over experiments, and a plain verdict.

Confidence intervals
    * a per-experiment scalar (e.g. mean reward over the last 50 trials): Student-t interval of
      the mean over experiments;
    * a statistic of the across-experiment mean curve (e.g. the first trial at which the mean
      reward crosses 0.8): percentile bootstrap, resampling experiments with replacement
      (``n_boot`` resamples, seeded, so the table is reproducible).

Verdicts (``"reproduces"``, ``"does not reproduce"``, ``"inconclusive"``)
    * *band* claims ("approximately X"): the claim's band is stated per claim ("≈" is read as
      ±25 % unless stated). Reproduces when the estimate lies in the band (so its CI overlaps
      it); does not reproduce when the whole CI lies outside the band; inconclusive otherwise:
      the estimate is outside but the CI reaches into the band (borderline), the CI cannot be
      computed (fewer than two experiments), or it is wider than twice the band (too little
      data to tell).
    * *one-sided* claims ("below −1", "rising"): reproduces when the whole CI is on the claimed
      side of the threshold, does not reproduce when the whole CI is on the other side,
      inconclusive when the CI straddles it or cannot be computed.
    * the *peak* claim (Fig. 4d): reproduces when the largest cell of the mean end distribution
      lies in the centre angle band [−π/10, π/10] and the CI of its mass is above the "large"
      threshold; does not reproduce when it is off-centre or its CI is below the threshold;
      inconclusive otherwise.
    * a claim whose test needs more trials than the condition has (``Claim.min_trials``: a run
      stopped early) is inconclusive, with no value and a note saying how many it needs.

The hardware claims (sec. V-C) are tested on runs of the hardware-like profile.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Callable, Optional, Sequence

import numpy as np

REPRODUCES = 'reproduces'
DOES_NOT = 'does not reproduce'
INCONCLUSIVE = 'inconclusive'
VERDICTS = (REPRODUCES, DOES_NOT, INCONCLUSIVE)

#: Threshold of "good mating behaviour" on the 10-trial moving mean of the mean reward.
GOOD_REWARD = 0.8
MOVING_WINDOW = 10
#: Fig. 4 windows: "after 20 trials" = trials 1-20; "end" = the last 20 trials.
FIG4_WINDOW = 20
#: Mass of one cell above which a 5 x 5 distribution has a "large peak" (5 x flat = 0.2).
LARGE_PEAK = 0.2
CENTRE_ANGLE_BIN = 2

_T975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179,
         2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064,
         2.060, 2.056, 2.052, 2.048, 2.045, 2.042]


def t975(df: int) -> float:
    """Two-sided 95 % Student-t quantile (table to 30 degrees of freedom, then expansion)."""
    if df < 1:
        return math.nan
    if df <= len(_T975):
        return _T975[df - 1]
    z = 1.959963984540054
    return (z + (z ** 3 + z) / (4 * df) + (5 * z ** 5 + 16 * z ** 3 + 3 * z) / (96 * df ** 2)
            + (3 * z ** 7 + 19 * z ** 5 + 17 * z ** 3 - 15 * z) / (384 * df ** 3))


def t_interval(values) -> tuple[float, float, float]:
    """(mean, low, high) of the 95 % t interval of the mean of ``values`` (NaNs dropped)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan, math.nan
    m = float(v.mean())
    if v.size < 2:
        return m, math.nan, math.nan
    h = t975(v.size - 1) * float(v.std(ddof=1)) / math.sqrt(v.size)
    return m, m - h, m + h


@dataclass
class ConditionData:
    """Per-trial results of one condition as (experiments, trials) arrays (sender unless _r)."""

    name: str
    seeds: np.ndarray            #: (E,)
    reward: np.ndarray           #: (E, T) sender reward per trial
    reward_r: np.ndarray         #: (E, T) receiver reward per trial
    actions: np.ndarray          #: (E, T) sender learning decisions per trial
    actions_r: np.ndarray        #: (E, T)
    learning_time: np.ndarray    #: (E, T) sender learning time per trial, s
    cum_learning_time: np.ndarray  #: (E, T) sender cumulative learning time, s
    mated: np.ndarray            #: (E, T) bool
    truncated: np.ndarray        #: (E, T) bool
    face: np.ndarray             #: (E, T, 5, 5) sender face-visible visits [angle, size]

    @property
    def runs(self) -> int:
        return self.reward.shape[0]

    @property
    def trials(self) -> int:
        return self.reward.shape[1]

    def face_distributions(self, trials: slice) -> tuple[np.ndarray, np.ndarray]:
        """Per experiment, its normalized face-visit distribution over ``trials`` (E, 5, 5)
        and whether it has any visit there (E,); computed once per window.
        """
        cache = self.__dict__.setdefault('_face_cache', {})
        key = (trials.start, trials.stop, trials.step)
        if key not in cache:
            counts = self.face[:, trials].sum(axis=1).astype(float)   # (E, 5, 5)
            tot = counts.sum(axis=(1, 2))
            ok = tot > 0
            cache[key] = (counts / np.where(ok, tot, 1.0)[:, None, None], ok)
        return cache[key]

    def take(self, idx) -> 'ConditionData':
        """The same condition restricted to experiments ``idx`` (bootstrap resampling).

        A view: each array is taken from this one the first time a statistic reads it, so a
        resample costs only what its statistic uses.
        """
        return _Resampled(self, np.asarray(idx))


class _Resampled(ConditionData):
    """:meth:`ConditionData.take` -- the arrays of ``base`` at experiments ``idx``, on demand."""

    def __init__(self, base: ConditionData, idx: np.ndarray):   # noqa: D107 -- no fields set
        self._base = base
        self._idx = idx

    def __getattr__(self, name):      # only for what __init__ did not set: the fields
        if name.startswith('_'):
            raise AttributeError(name)
        value = getattr(self._base, name)
        if isinstance(value, np.ndarray):
            value = value[self._idx]
        setattr(self, name, value)
        return value

    def face_distributions(self, trials: slice) -> tuple[np.ndarray, np.ndarray]:
        dist, ok = self._base.face_distributions(trials)
        return dist[self._idx], ok[self._idx]


# -- statistics shared with the plots --------------------------------------------------
def moving_mean(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving mean along the last axis (shorter windows at the start)."""
    x = np.asarray(x, dtype=float)
    c = np.cumsum(x, axis=-1)
    out = c.copy()
    out[..., window:] = c[..., window:] - c[..., :-window]
    n = np.minimum(np.arange(1, x.shape[-1] + 1), window)
    return out / n


def mean_time_axis(d: ConditionData) -> np.ndarray:
    """(T,) mean over experiments of the sender's cumulative learning time at each trial end."""
    return d.cum_learning_time.mean(axis=0)


def first_crossing(curve: np.ndarray, threshold: float) -> float:
    """1-based index of the first element >= threshold, or +inf when never reached."""
    hit = np.nonzero(np.asarray(curve) >= threshold)[0]
    return float(hit[0] + 1) if hit.size else math.inf


def state_distribution(d: ConditionData, trials: slice) -> np.ndarray:
    """(5, 5) mean over experiments of each experiment's normalized face-visit distribution
    over ``trials`` (experiments without any face visit in the window are left out).
    """
    dist, ok = d.face_distributions(trials)
    if not ok.any():
        return np.full((5, 5), math.nan)
    return dist[ok].mean(axis=0)


def early_window(d: ConditionData) -> slice:
    return slice(0, min(FIG4_WINDOW, d.trials))


def end_window(d: ConditionData) -> slice:
    return slice(max(0, d.trials - FIG4_WINDOW), d.trials)


def actions_per_mating(d: ConditionData, trials: slice) -> np.ndarray:
    """(E,) mean sender actions per mated trial in ``trials`` (NaN without matings)."""
    a = d.actions[:, trials].astype(float)
    m = d.mated[:, trials]
    n = m.sum(axis=1)
    with np.errstate(invalid='ignore', divide='ignore'):
        return np.where(n > 0, (a * m).sum(axis=1) / np.maximum(n, 1), math.nan)


# -- claims ----------------------------------------------------------------------------
@dataclass
class Measurement:
    value: float
    low: float
    high: float
    note: str = ''


@dataclass
class Claim:
    """One claim: what the paper says, how we test it, and the rule for the verdict."""

    key: str
    condition: str               #: 'macros', 'no_macros' or 'both'
    paper: str                   #: the claim in the paper's words (docs/paper.md)
    test: str                    #: the operational test
    kind: str                    #: 'band', 'below', 'above', 'peak'
    target: tuple                #: band (lo, hi) or (threshold,)
    measure: Callable = field(repr=False)
    unit: str = ''
    #: The fewest trials per experiment on which the operational test is defined.
    min_trials: int = 1


def _boot(d: ConditionData, stat, n_boot: int, rng) -> Measurement:
    value = stat(d)
    if d.runs < 2:
        return Measurement(value, math.nan, math.nan, 'one experiment: no CI')
    samples = np.array([stat(d.take(rng.integers(0, d.runs, d.runs))) for _ in range(n_boot)])
    lo = np.percentile(samples, 2.5, method='lower')
    hi = np.percentile(samples, 97.5, method='higher')
    return Measurement(value, float(lo), float(hi))


def _t(values, note='') -> Measurement:
    m, lo, hi = t_interval(values)
    v = np.asarray(values, dtype=float)
    missing = int((~np.isfinite(v)).sum())
    if missing:
        note = (note + '; ' if note else '') + f'{missing} experiment(s) without data left out'
    return Measurement(m, lo, hi, note)


def _good_trial(d: ConditionData) -> float:
    return first_crossing(moving_mean(d.reward.mean(axis=0), MOVING_WINDOW), GOOD_REWARD)


def m_good_trial(d, n_boot, rng):
    return _boot(d, _good_trial, n_boot, rng)


def m_good_time(d, n_boot, rng):
    def stat(x):
        k = _good_trial(x)
        return float(mean_time_axis(x)[int(k) - 1]) if math.isfinite(k) else math.inf
    return _boot(d, stat, n_boot, rng)


def m_final_reward(d, n_boot, rng):
    w = slice(max(0, d.trials - 50), d.trials)
    return _t(d.reward[:, w].mean(axis=1))


def m_actions_learned(d, n_boot, rng):
    return _t(actions_per_mating(d, slice(max(0, d.trials - 100), d.trials)))


def m_actions_second_half(d, n_boot, rng):
    return _t(actions_per_mating(d, slice(d.trials // 2, d.trials)))


def m_end_peak(d, n_boot, rng):
    def stat(x):
        return float(np.nanmax(state_distribution(x, end_window(x))))
    meas = _boot(d, stat, n_boot, rng)
    dist = state_distribution(d, end_window(d))
    if np.isfinite(dist).all():
        a, s = np.unravel_index(int(np.nanargmax(dist)), dist.shape)
        early = state_distribution(d, early_window(d))
        ea, es = np.unravel_index(int(np.nanargmax(early)), early.shape) \
            if np.isfinite(early).all() else (-1, -1)
        meas.note = (f'largest cell: angle bin {a}, size bin {s} (bins from 0); for comparison '
                     f'trials 1-{early_window(d).stop}: largest cell {np.nanmax(early):.3f} at '
                     f'angle bin {ea}, size bin {es}')
        meas.peak_bin = (int(a), int(s))
    else:
        meas.peak_bin = None
        meas.note = 'no face-visible state in the window'
    return meas


def m_early_reward(d, n_boot, rng):
    def stat(x):
        t = mean_time_axis(x)
        start = np.concatenate([[0.0], t[:-1]])
        n = max(1, int((start < 1000.0).sum()))
        return float(moving_mean(x.reward.mean(axis=0), 5)[:n].max())
    meas = _boot(d, stat, n_boot, rng)
    t = mean_time_axis(d)
    n = max(1, int((np.concatenate([[0.0], t[:-1]]) < 1000.0).sum()))
    meas.note = f'first {n} trials start before 1000 s (mean learning time)'
    return meas


def m_late_slope(d, n_boot, rng):
    w = slice(max(0, d.trials - 100), d.trials)
    y = d.reward[:, w].astype(float)
    x = np.arange(y.shape[1], dtype=float)
    xc = x - x.mean()
    slopes = (y - y.mean(axis=1, keepdims=True)) @ xc / (xc @ xc)
    return _t(slopes * 100.0, 'reward change per 100 trials')


def _mean_late_reward(d):
    w = slice(max(0, d.trials - 100), d.trials)
    return d.reward[:, w].mean(axis=1)


def _sender_receiver(d, n_boot, rng):
    return _t((d.reward - d.reward_r).mean(axis=1))


CLAIMS: tuple[Claim, ...] = (
    Claim('M1', 'macros', 'good mating behaviour after ≈ 75 trials',
          f'first trial at which the {MOVING_WINDOW}-trial moving mean of the mean sender reward '
          f'reaches {GOOD_REWARD}; bootstrap CI; band 75 ± 25 %', 'band', (56.25, 93.75),
          m_good_trial, 'trials'),
    Claim('M2', 'macros', '... after ≈ 700 s of learning time',
          'mean cumulative sender learning time at the M1 trial; bootstrap CI; band 700 ± 25 %',
          'band', (525.0, 875.0), m_good_time, 's'),
    Claim('M3', 'macros', 'average reward per trial converges to ≈ 0.9',
          'mean sender reward over the last 50 trials; t CI; band [0.8, 1.0]', 'band',
          (0.8, 1.0), m_final_reward),
    Claim('M4', 'macros', '≈ 20 actions per mating once learned',
          'mean sender actions (learning steps) per mated trial over the last 100 trials; '
          't CI; band [15, 25]', 'band', (15.0, 25.0), m_actions_learned, 'actions'),
    Claim('M5', 'macros', 'face-state distribution ends with one large peak in the centre angle '
          'band', f'mass of the largest cell of the mean 5x5 distribution over the last '
          f'{FIG4_WINDOW} trials; must lie in angle bin [-π/10, π/10] with CI above '
          f'{LARGE_PEAK} (5 x flat); bootstrap CI', 'peak', (LARGE_PEAK,), m_end_peak),
    Claim('N1', 'no_macros', 'average reward per trial < −1 during the first 1000 s',
          'max over the trials that start before 1000 s (mean learning time) of the 5-trial '
          'moving mean of the mean sender reward; bootstrap CI; below −1', 'below', (-1.0,),
          m_early_reward),
    Claim('N2', 'no_macros', 'reward still rising slowly at 300 trials (never converges)',
          'per-experiment least-squares slope of the sender reward over the last 100 trials '
          '(per 100 trials); t CI; above 0', 'above', (0.0,), m_late_slope, '/100 trials',
          min_trials=2),
    Claim('N3', 'no_macros', '≈ 50 actions per mating in the second half',
          'mean sender actions per mated trial over the second half of the trials; t CI; band '
          '50 ± 25 %', 'band', (37.5, 62.5), m_actions_second_half, 'actions'),
    Claim('N4', 'no_macros', 'face-state distribution stays flat (no large peak)',
          f'mass of the largest cell of the mean 5x5 distribution over the last {FIG4_WINDOW} '
          f'trials; bootstrap CI; below {LARGE_PEAK} (5 x flat)', 'below', (LARGE_PEAK,),
          m_end_peak),
)

#: Claims that compare the two conditions: measure(macros, no_macros, n_boot, rng).
COMPARATIVE_CLAIMS: tuple[Claim, ...] = (
    Claim('C1', 'both', 'with macros the agents learn the task, without they fail',
          'difference (macros − no macros) of the mean sender reward over the last 100 trials; '
          'Welch t CI; above 0', 'above', (0.0,),
          lambda a, b, n_boot, rng: _welch(_mean_late_reward(a), _mean_late_reward(b))),
)

#: Claims checked in every condition present.
PER_CONDITION_CLAIMS: tuple[Claim, ...] = (
    Claim('S1', 'each', 'no significant difference between sender and receiver (simulation)',
          'per-experiment mean over all trials of (sender − receiver) reward; t CI; band '
          '[−0.2, 0.2]', 'band', (-0.2, 0.2), _sender_receiver),
)


# -- the hardware experiment (sec. V-C, Figs 5 and 6), for runs of the hardware-like profile --
#: The paper stopped learning without macros after 83 trials.
HARDWARE_STOP = 83


def _window(d: ConditionData, first: int, last: int) -> slice:
    """Trials ``first``..``last`` (1-based, inclusive), cut to the trials there are."""
    return slice(min(first - 1, d.trials), min(last, d.trials))


def _learned_trial(d: ConditionData) -> float:
    """First trial at which the 5-trial moving mean of the mean sender reward reaches 90 % of
    its final level (the mean over the last 50 trials): "reaches a relatively stable level".
    """
    curve = moving_mean(d.reward.mean(axis=0), 5)
    final = float(d.reward[:, max(0, d.trials - 50):].mean())
    return first_crossing(curve, 0.9 * final) if final > 0 else math.inf


def h_learned_trial(d, n_boot, rng):
    return _boot(d, _learned_trial, n_boot, rng)


def h_learned_time(d, n_boot, rng):
    def stat(x):
        k = _learned_trial(x)
        return float(mean_time_axis(x)[int(k) - 1]) if math.isfinite(k) else math.inf
    return _boot(d, stat, n_boot, rng)


def h_early_reward(d, n_boot, rng):
    return _t(d.reward[:, _window(d, 1, 10)].mean(axis=1), 'mean over trials 1-10')


def h_stop_peak(d, n_boot, rng):
    w = _window(d, HARDWARE_STOP - 19, HARDWARE_STOP)
    return _boot(d, lambda x: float(np.nanmax(state_distribution(x, w))), n_boot, rng)


def _mean_reward_until_stop(d):
    return d.reward[:, _window(d, HARDWARE_STOP - 19, HARDWARE_STOP)].mean(axis=1)


HARDWARE_CLAIMS: tuple[Claim, ...] = (
    Claim('H1', 'macros', 'a good mating behaviour after ≈ 100 trials (hardware)',
          'first trial at which the 5-trial moving mean of the mean sender reward reaches 90 % '
          'of its final level (last 50 trials); bootstrap CI; band 100 ± 25 %', 'band',
          (75.0, 125.0), h_learned_trial, 'trials'),
    Claim('H2', 'macros', '... after ≈ 1000 s of learning time (hardware)',
          'mean cumulative sender learning time at the H1 trial; bootstrap CI; band 1000 ± 25 %',
          'band', (750.0, 1250.0), h_learned_time, 's'),
    Claim('H3', 'macros', 'reward settles at ≈ 0.6 (5-trial moving average, hardware)',
          'mean sender reward over the last 50 trials; t CI; band 0.6 ± 25 %', 'band',
          (0.45, 0.75), m_final_reward),
    Claim('H4', 'macros', '≈ 10 actions per mating once learned (hardware)',
          'mean sender actions per mated trial over the last 100 trials; t CI; band 10 ± 25 %',
          'band', (7.5, 12.5), m_actions_learned, 'actions'),
    Claim('H7', 'macros', 'relatively high reward early on: near-random behaviour mates '
          '(hardware)', 'mean sender reward over trials 1-10; t CI; above -1 (the simulation '
          'without macros: below -1)', 'above', (-1.0,), h_early_reward),
    Claim('H7', 'no_macros', 'relatively high reward early on: near-random behaviour mates '
          '(hardware)', 'mean sender reward over trials 1-10; t CI; above -1', 'above', (-1.0,),
          h_early_reward),
    Claim('H6', 'no_macros', f'a flat state distribution at trial {HARDWARE_STOP} (hardware)',
          f'mass of the largest cell of the mean 5x5 distribution over trials '
          f'{HARDWARE_STOP - 19}-{HARDWARE_STOP}; bootstrap CI; below {LARGE_PEAK}', 'below',
          (LARGE_PEAK,), h_stop_peak, min_trials=HARDWARE_STOP - 19),
)

#: Compared in the hardware profile: measure(macros, no_macros, n_boot, rng).
HARDWARE_COMPARATIVE_CLAIMS: tuple[Claim, ...] = (
    Claim('H5', 'both', f'without macros no mating behaviour learned by trial {HARDWARE_STOP}'
          ' (hardware)', f'difference (macros - no macros) of the mean sender reward over '
          f'trials {HARDWARE_STOP - 19}-{HARDWARE_STOP}; Welch t CI; above 0', 'above', (0.0,),
          lambda a, b, n_boot, rng: _welch(_mean_reward_until_stop(a),
                                           _mean_reward_until_stop(b)),
          min_trials=HARDWARE_STOP - 19),
)


def _welch(a, b) -> Measurement:
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    m = float(a.mean() - b.mean())
    if a.size < 2 or b.size < 2:
        return Measurement(m, math.nan, math.nan, 'fewer than two experiments')
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    se = math.sqrt(va + vb)
    if se == 0:
        return Measurement(m, m, m)
    df = (va + vb) ** 2 / ((va ** 2 / (a.size - 1) if a.size > 1 else 0)
                           + (vb ** 2 / (b.size - 1) if b.size > 1 else 0) or 1e-300)
    h = t975(max(1, int(df))) * se
    return Measurement(m, m - h, m + h)


def verdict(kind: str, target: Sequence[float], m: Measurement,
            peak_bin: Optional[tuple[int, int]] = None) -> str:
    """The verdict rule of the module docstring for one measurement."""
    lo, hi, v = m.low, m.high, m.value
    if kind == 'peak':
        if peak_bin is None or not math.isfinite(v):
            return INCONCLUSIVE
        if peak_bin[0] != CENTRE_ANGLE_BIN:
            return DOES_NOT
        kind = 'above'
    if math.isnan(lo) or math.isnan(hi):
        return INCONCLUSIVE       # NaN: no CI
    if kind == 'band':
        b_lo, b_hi = target
        if hi < b_lo or lo > b_hi:
            return DOES_NOT
        if (hi - lo) > 2.0 * (b_hi - b_lo) or not b_lo <= v <= b_hi:
            return INCONCLUSIVE
        return REPRODUCES
    thr = target[0]
    if kind == 'below':
        return REPRODUCES if hi < thr else DOES_NOT if lo >= thr else INCONCLUSIVE
    if kind == 'above':
        return REPRODUCES if lo > thr else DOES_NOT if hi <= thr else INCONCLUSIVE
    raise ValueError(f'unknown claim kind {kind!r}')


def _target_text(c: Claim) -> str:
    if c.kind == 'band':
        return f'[{c.target[0]:g}, {c.target[1]:g}]'
    if c.kind == 'below':
        return f'< {c.target[0]:g}'
    if c.kind == 'above':
        return f'> {c.target[0]:g}'
    return f'centre, > {c.target[0]:g}'


def evaluate(data: dict, n_boot: int = 2000, seed: int = 12345,
             profile: str = 'simulation') -> list[dict]:
    """The claims table for the conditions present in ``data`` (name -> ConditionData).

    Each row: key, condition, paper, test, target, value, ci_low, ci_high, unit, verdict,
    note. Claims whose condition was not run are listed with verdict "not run", and claims
    whose test needs more trials than the condition has (a run stopped early) as inconclusive,
    the note saying how many it needs. A run of the hardware-like ``profile`` is held against
    the paper's hardware claims (sec. V-C), and C1.
    """
    rng = np.random.default_rng(seed)
    rows = []

    def row(c: Claim, cond: str, conds: Sequence[Optional[ConditionData]], measure):
        base = {'key': c.key, 'condition': cond, 'paper': c.paper, 'test': c.test,
                'target': _target_text(c), 'unit': c.unit}
        trials = min((d.trials for d in conds if d is not None), default=0)
        if any(d is None for d in conds):
            m, v, note = None, 'not run', 'condition not run'
        elif trials < c.min_trials:
            m, v = None, INCONCLUSIVE
            note = (f'too few trials: the test needs at least {c.min_trials}, the run has '
                    f'{trials}')
        else:
            m = measure(*conds, n_boot, rng)
            v, note = verdict(c.kind, c.target, m, getattr(m, 'peak_bin', None)), m.note
        value, low, high = (None, None, None) if m is None else (m.value, m.low, m.high)
        rows.append({**base, 'value': _num(value), 'ci_low': _num(low), 'ci_high': _num(high),
                     'verdict': v, 'note': note})

    hardware = profile == 'hardware'
    for c in HARDWARE_CLAIMS if hardware else CLAIMS:
        row(c, c.condition, [data.get(c.condition)], c.measure)
    for c in (HARDWARE_COMPARATIVE_CLAIMS if hardware else ()) + COMPARATIVE_CLAIMS:
        row(c, c.condition, [data.get('macros'), data.get('no_macros')], c.measure)
    for c in () if hardware else PER_CONDITION_CLAIMS:
        for name, d in data.items():
            row(c, name, [d], c.measure)
    return rows


def _num(x) -> Optional[float]:
    """JSON-safe number: NaN -> None, inf kept as a string."""
    if x is None:
        return None
    x = float(x)
    if math.isnan(x):
        return None
    if math.isinf(x):
        return 'inf' if x > 0 else '-inf'
    return x


def _fmt(x) -> str:
    if x is None:
        return '-'
    if isinstance(x, str):
        return 'never' if x == 'inf' else x
    return f'{x:.3g}' if abs(x) < 1000 else f'{x:.0f}'


def format_table(rows: list[dict]) -> str:
    """Plain-text claims table."""
    head = ('claim', 'condition', 'paper', 'target', 'measured [95% CI]', 'verdict')
    body = []
    for r in rows:
        meas = _fmt(r['value'])
        if r['ci_low'] is not None or r['ci_high'] is not None:
            meas += f" [{_fmt(r['ci_low'])}, {_fmt(r['ci_high'])}]"
        if r['unit']:
            meas += f" {r['unit']}"
        body.append((r['key'], r['condition'], r['paper'], r['target'], meas, r['verdict']))
    widths = [max(len(h), *(len(b[i]) for b in body)) if body else len(h)
              for i, h in enumerate(head)]
    widths[2] = min(widths[2], 60)
    lines = ['  '.join(h.ljust(w) for h, w in zip(head, widths)),
             '  '.join('-' * w for w in widths)]
    for b in body:
        cells = list(b)
        if len(cells[2]) > widths[2]:
            cells[2] = cells[2][:widths[2] - 1] + '…'
        lines.append('  '.join(c.ljust(w) for c, w in zip(cells, widths)))
    lines += ['', 'Operational tests:']
    tests = {r['key']: r['test'] for r in reversed(rows)}      # the first row's of each key
    lines += [f'  {k}: {tests[k]}' for k in dict.fromkeys(r['key'] for r in rows)]
    notes = [(r['key'], r['condition'], r['note']) for r in rows if r.get('note')]
    if notes:
        lines.append('Notes:')
        lines.extend(f'  {k} ({c}): {n}' for k, c, n in notes)
    return '\n'.join(lines)
