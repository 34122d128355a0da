"""calibrate: the hardware-like profile fitted to the paper's with-macro hardware run only.

    python -m cr_study.calibrate search --out DIR [--budget N]      # Optuna TPE, macros only
    python -m cr_study.calibrate select --out DIR [--top K]         # the best K again, new seeds
    python -m cr_study.calibrate sensitivity --out DIR              # +-steps around the profile
    python -m cr_study.calibrate predict --out DIR                  # the held-out test

The defaults are those of the committed study (studies/hardware/calibrate.sh,
studies/hardware/calibration/).

What is fitted (:data:`PARAMETERS`): the values of the hardware-like profile that the paper
leaves open, each searched over the physically plausible range argued in
docs/configuration.md. Everything else is the ``hardware`` profile's (the 240 ms delay of
Table II, the vision noise) and Table II's learner.

The objective (:func:`loss_terms`), fixed before any fitting: the sum over the paper's five
with-macro hardware figures (sec. V-C, Fig. 5a) of a squared deviation in units of a
tolerance, computed on the macro condition of a batch run of ``runs`` experiments x 300
trials (:func:`statistics`; both robots where the paper says "for both"):

==================  ============================================  ========  ===============
term                statistic (mean over experiments)             target    tolerance
==================  ============================================  ========  ===============
``reward``          reward per trial, both robots, last 100       0.6       0.1 (absolute)
``actions``         sender actions per mated trial, last 100      10        x 1.25 (log)
``time_100``        sender learning time at trial 100             1000 s    x 1.25 (log)
``learned``         first trial at which the 5-trial moving       100       25 trials
                    mean of the mean reward (both robots)
                    reaches 90 % of the ``reward`` level
``early``           reward per trial, both robots, trials 1-10    >= -1     0.5 (one-sided)
==================  ============================================  ========  ===============

Each row of a study's CSV has the statistics (``reward``, ...) and their costs
(``cost_reward``, ...). A statistic that cannot be computed (no mating in the window, a level
never reached) costs :data:`MISSING` for its term. The loss is the sum of the terms: 0 is a
point that meets every figure exactly, 1 per term is one tolerance off.

The held-out test: the no-macro condition is never run by ``search``, ``select`` or
``sensitivity`` (:func:`run_macros` refuses anything else). Only ``predict``, after the chosen
point is the ``hardware`` profile, runs it: 50 experiments x 83 trials, as the paper's
hardware run without macros, and 50 x 300 with macros, with the claims' 95 % CIs.

Seeds: the search runs experiments 0..runs-1 of seed :data:`FIT_SEED`, the selection those of
:data:`SELECT_SEED`, the sensitivity those of :data:`SELECT_SEED` too, the prediction the
project's usual seed 0 (experiments 0-49): the reported fit is on seeds the search never saw.
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
from dataclasses import dataclass
import json
import math
import os
import sys
import time
from typing import Mapping, Optional, Sequence

from cr_sim.config import Config, load
import numpy as np

from .batch import BatchSettings, run_batch, run_experiments

#: The seeds of the search, of the selection and sensitivity, of the reported prediction.
FIT_SEED = 1
SELECT_SEED = 2
PREDICT_SEED = 0
#: The paper's hardware runs: 300 trials with macros, stopped after 83 without.
MACRO_TRIALS = 300
NO_MACRO_TRIALS = 83
#: The cost of a term whose statistic cannot be computed.
MISSING = 25.0
#: The search's cap on control steps per trial (the profile's is 5000): a point whose trials
#: reach 600 steps (120 s) is far from the paper's 10 s per trial, and would cost minutes.
SEARCH_MAX_STEPS = 600


@dataclass(frozen=True)
class Parameter:
    """One fitted value: a configuration key searched over [low, high]."""

    key: str
    low: float
    high: float
    #: the step of the sensitivity study, +- around the point (clipped to the range)
    step: float
    unit: str = ''


#: The values the paper leaves open, with the ranges of docs/configuration.md.
PARAMETERS: tuple[Parameter, ...] = (
    Parameter('ir.half_angle', math.pi / 9, math.pi / 3, 0.1, 'rad'),
    Parameter('ir.range', 0.6, 1.5, 0.15, 'm'),
    Parameter('ir.success_probability', 0.2, 1.0, 0.15),
    Parameter('camera.loss_probability', 0.0, 0.05, 0.005),
    Parameter('world.arena_size', 1.5, 4.0, 0.4, 'm'),
    Parameter('control.receiver_phase', 0.0, 0.19, 0.05, 's'),
    Parameter('calibration.reference_distance', 0.6, 1.2, 0.1, 'm'),
)


@dataclass(frozen=True)
class Target:
    """One of the paper's figures: the statistic's target and tolerance."""

    name: str
    paper: str
    target: float
    tolerance: float
    kind: str            #: 'absolute', 'log' (tolerance a factor) or 'at_least'


TARGETS: tuple[Target, ...] = (
    Target('reward', 'reaches a relatively stable level of approximately 0.6', 0.6, 0.1,
           'absolute'),
    Target('actions', 'the agents need only approximately 10 actions to perform a mating',
           10.0, 1.25, 'log'),
    Target('time_100', 'it took approximately 1000 s ...', 1000.0, 1.25, 'log'),
    Target('learned', '... corresponding to 100 trials, to learn a good mating behavior',
           100.0, 25.0, 'absolute'),
    Target('early', 'in the beginning of learning ... relatively high rewards', -1.0, 0.5,
           'at_least'),
)


def statistics(records: np.ndarray) -> dict:
    """The five statistics of the objective from the macro condition's records (E, T)."""
    reward = records['reward'].astype(float).mean(axis=2)          # (E, T), both robots
    trials = reward.shape[1]
    late = slice(max(0, trials - 100), trials)
    level = float(reward[:, late].mean())
    mated = records['mated'][:, late]
    actions = records['learning_steps'][:, late, 0].astype(float)
    n = mated.sum(axis=1)
    per_run = np.where(n > 0, (actions * mated).sum(axis=1) / np.maximum(n, 1), np.nan)
    from .claims import first_crossing, moving_mean
    learned = first_crossing(moving_mean(reward.mean(axis=0), 5), 0.9 * level) \
        if level > 0 else math.inf
    time_100 = float(records['cumulative_learning_time'][:, 99, 0].mean()) \
        if trials >= 100 else math.nan
    return {'reward': level,
            'actions': float(np.nanmean(per_run)) if np.isfinite(per_run).any() else math.nan,
            'time_100': time_100, 'learned': learned,
            'early': float(reward[:, :min(10, trials)].mean()),
            'losses_late': float(records['losses'][:, late].astype(float).mean()),
            'truncated': int(records['truncated'].sum())}


def term(target: Target, value: float) -> float:
    """The squared deviation of ``value`` from ``target`` in units of its tolerance."""
    if value is None or not math.isfinite(value):
        return MISSING
    if target.kind == 'absolute':
        z = (value - target.target) / target.tolerance
    elif target.kind == 'log':
        if value <= 0:
            return MISSING
        z = math.log(value / target.target) / math.log(target.tolerance)
    else:
        z = min(0.0, value - target.target) / target.tolerance
    return min(MISSING, z * z)


def loss_terms(stats: Mapping[str, float]) -> dict:
    """{'cost_<name>': cost} of each of :data:`TARGETS` and ``'loss'``, their sum."""
    terms = {f'cost_{t.name}': term(t, stats[t.name]) for t in TARGETS}
    terms['loss'] = float(sum(terms.values()))
    return terms


def fitted_config(values: Mapping[str, float], base: Optional[Config] = None) -> Config:
    """The ``hardware`` profile (or ``base``) with the fitted ``values``."""
    base = base if base is not None else load(sets=['profile=hardware'])
    return load(data={k: float(v) for k, v in values.items()}, base=base)


def run_macros(config: Config, runs: int, seed: int, trials: int = MACRO_TRIALS,
               conditions: Sequence[str] = ('macros',)) -> np.ndarray:
    """The macro condition's records (runs, trials) in this process; nothing else runs."""
    if tuple(conditions) != ('macros',):
        raise ValueError('the calibration runs the macro condition only: the no-macro '
                         'condition is held out (python -m cr_study.calibrate predict)')
    settings = BatchSettings(runs=runs, trials=trials, base_seed=seed, conditions=('macros',),
                             workers=1, chunk=runs, config=config)
    return run_experiments(settings, progress=False)['macros']


def evaluate(values: Mapping[str, float], runs: int, seed: int, trials: int = MACRO_TRIALS,
             base: Optional[Config] = None) -> dict:
    """One point: its statistics, terms, loss and cost (wall seconds, control steps)."""
    t0 = time.perf_counter()
    records = run_macros(fitted_config(values, base), runs, seed, trials)
    stats = statistics(records)
    return {**{k: float(v) for k, v in values.items()}, **stats, **loss_terms(stats),
            'wall_s': time.perf_counter() - t0, 'steps': int(records['steps'].sum())}


# -- the search -------------------------------------------------------------------------------
def _write_csv(path: str, rows: Sequence[Mapping]) -> None:
    keys = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    with open(path, 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f'{v:.6g}' if isinstance(v, float) else v) for k, v in r.items()})


def _read_csv(path: str) -> list:
    with open(path, newline='') as f:
        return [{k: _number(v) for k, v in r.items()} for r in csv.DictReader(f)]


def _number(text: str):
    try:
        return int(text)
    except ValueError:
        try:
            return float(text)
        except ValueError:
            return text


def search(out: str, budget: int, runs: int = 24, sampler_seed: int = 0,
           trials: int = MACRO_TRIALS, startup: int = 20,
           parameters: Sequence[Parameter] = PARAMETERS, base: Optional[Config] = None,
           log=print) -> dict:
    """Optuna TPE over ``parameters`` for ``budget`` evaluations (resumable: the study is a
    journal file in ``out``); writes ``search.csv`` (one row per evaluation, in order) and
    ``search.json``. The loss of a point is :func:`loss_terms` on ``runs`` experiments of
    :data:`FIT_SEED`.
    """
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend
    os.makedirs(out, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = JournalStorage(JournalFileBackend(os.path.join(out, 'optuna.journal')))
    sampler = optuna.samplers.TPESampler(seed=sampler_seed, n_startup_trials=startup,
                                         multivariate=True)
    study = optuna.create_study(study_name='hardware', storage=storage, sampler=sampler,
                                direction='minimize', load_if_exists=True)
    t0 = time.perf_counter()

    def objective(trial):
        values = {p.key: trial.suggest_float(p.key, p.low, p.high) for p in parameters}
        row = evaluate(values, runs, FIT_SEED, trials, base)
        for k, v in row.items():
            if k not in values:
                trial.set_user_attr(k, v)
        log(f'[{trial.number}] loss {row["loss"]:.2f} reward {row["reward"]:.2f} actions '
            f'{row["actions"]:.1f} time_100 {row["time_100"]:.0f} learned {row["learned"]} '
            f'early {row["early"]:.2f} ({row["wall_s"]:.0f} s)')
        return row['loss']

    done = len([t for t in study.trials if t.state.name == 'COMPLETE'])
    if budget > done:
        study.optimize(objective, n_trials=budget - done)
    rows = [{'number': t.number, **t.params, **t.user_attrs}
            for t in study.trials if t.state.name == 'COMPLETE']
    _write_csv(os.path.join(out, 'search.csv'), rows)
    best = min(rows, key=lambda r: r['loss'])
    meta = {'sampler': 'optuna TPESampler(multivariate=True)', 'optuna': optuna.__version__,
            'sampler_seed': sampler_seed, 'startup_trials': startup, 'budget': budget,
            'evaluations': len(rows), 'runs': runs, 'trials': trials, 'seed': FIT_SEED,
            'max_steps': (base or load(sets=['profile=hardware']))['trial.max_steps'],
            'conditions': ['macros'], 'targets': [dataclasses.asdict(t) for t in TARGETS],
            'parameters': [dataclasses.asdict(p) for p in parameters],
            'wall_s_this_session': time.perf_counter() - t0,
            'worker_s_total': float(sum(r['wall_s'] for r in rows)),
            'steps_total': int(sum(r['steps'] for r in rows)), 'best': best}
    with open(os.path.join(out, 'search.json'), 'w') as f:
        json.dump(meta, f, indent=1)
    return meta


def select(out: str, top: int = 8, runs: int = 50, trials: int = MACRO_TRIALS,
           parameters: Sequence[Parameter] = PARAMETERS, base: Optional[Config] = None,
           log=print) -> dict:
    """The ``top`` points of ``search.csv`` again on ``runs`` experiments of
    :data:`SELECT_SEED` (the search's best is optimistic: it was picked on its own noise);
    the lowest loss is the chosen point, written to ``point.json`` and ``select.csv``.
    """
    rows = sorted(_read_csv(os.path.join(out, 'search.csv')), key=lambda r: r['loss'])[:top]
    again = []
    for r in rows:
        values = {p.key: r[p.key] for p in parameters}
        row = {'number': r['number'], 'search_loss': r['loss'],
               **evaluate(values, runs, SELECT_SEED, trials, base)}
        log(f'search trial {r["number"]}: loss {r["loss"]:.2f} -> {row["loss"]:.2f}')
        again.append(row)
    _write_csv(os.path.join(out, 'select.csv'), again)
    best = min(again, key=lambda r: r['loss'])
    point = {'values': {p.key: best[p.key] for p in parameters}, 'search_trial': best['number'],
             'runs': runs, 'seed': SELECT_SEED, 'loss': best['loss'],
             'statistics': {t.name: best[t.name] for t in TARGETS}}
    with open(os.path.join(out, 'point.json'), 'w') as f:
        json.dump(point, f, indent=1)
    return point


def sensitivity(out: str, values: Mapping[str, float], runs: int = 50,
                trials: int = MACRO_TRIALS, parameters: Sequence[Parameter] = PARAMETERS,
                base: Optional[Config] = None, log=print) -> list:
    """The point and each fitted value moved by -step and +step alone (clipped to its range),
    on ``runs`` experiments of :data:`SELECT_SEED`, macros only; ``sensitivity.csv``.
    """
    rows = [{'change': 'point', 'key': '', 'value': math.nan,
             **evaluate(values, runs, SELECT_SEED, trials, base)}]
    log(f'point: loss {rows[0]["loss"]:.2f}')
    for p in parameters:
        for sign in (-1, 1):
            v = min(p.high, max(p.low, values[p.key] + sign * p.step))
            if v == values[p.key]:
                continue
            row = evaluate({**values, p.key: v}, runs, SELECT_SEED, trials, base)
            rows.append({'change': f'{p.key} {"-+"[sign > 0]}{p.step:g}', 'key': p.key,
                         'value': v, **row})
            log(f'{rows[-1]["change"]}: loss {row["loss"]:.2f}')
    _write_csv(os.path.join(out, 'sensitivity.csv'), rows)
    return rows


# -- the held-out test ------------------------------------------------------------------------
def held_out_statistics(records: np.ndarray) -> dict:
    """The no-macro run against the paper's description (sec. V-C, Figs 5b, 6a, 6b): per
    experiment, then t CIs over experiments.
    """
    from .claims import t_interval
    from .results import condition_data
    from .claims import state_distribution

    def ci(x):
        m, lo, hi = t_interval(x)
        return [m, lo, hi]

    d = condition_data('no_macros', range(records.shape[0]), records)
    t = records.shape[1]
    early, late = slice(0, min(20, t)), slice(max(0, t - 20), t)
    losses = records['losses'][..., 0].astype(float)
    mated = d.mated.astype(float)

    def per_mating(w):
        n = d.mated[:, w].sum(axis=1)
        return np.where(n > 0, (d.actions[:, w] * d.mated[:, w]).sum(axis=1) / np.maximum(n, 1),
                        np.nan)

    def peak(w):
        dist, ok = d.face_distributions(w)
        return np.where(ok, dist.reshape(len(ok), -1).max(axis=1), np.nan)

    return {
        'trials': t, 'runs': records.shape[0],
        'reward_first_20': ci(d.reward[:, early].mean(axis=1)),
        'reward_last_20': ci(d.reward[:, late].mean(axis=1)),
        'reward_receiver_last_20': ci(d.reward_r[:, late].mean(axis=1)),
        'losses_first_20': ci(losses[:, early].mean(axis=1)),
        'losses_last_20': ci(losses[:, late].mean(axis=1)),
        'mated_first_20': ci(mated[:, early].mean(axis=1)),
        'mated_last_20': ci(mated[:, late].mean(axis=1)),
        'actions_per_mating_first_20': ci(per_mating(early)),
        'actions_per_mating_last_20': ci(per_mating(late)),
        'learning_time_s': ci(d.cum_learning_time[:, -1]),
        'face_peak_first_20': ci(peak(early)), 'face_peak_last_20': ci(peak(late)),
        'face_distribution_first_20': state_distribution(d, early).round(4).tolist(),
        'face_distribution_last_20': state_distribution(d, late).round(4).tolist(),
    }


def predict(out: str, runs: int = 50, workers: int = 1, n_boot: int = 2000,
            trials: tuple = (MACRO_TRIALS, NO_MACRO_TRIALS),
            config: Optional[Config] = None) -> dict:
    """The calibrated ``hardware`` profile in both conditions: 50 x 300 with macros, 50 x 83
    without (the paper's hardware runs), seed :data:`PREDICT_SEED`; each a run folder of
    ``cr_study.results`` under ``out``, ``prediction.json`` and ``figures/`` (the Fig. 5 and
    Fig. 6 analogues of both conditions). ``trials`` (with macros, without) and ``config``
    (instead of the ``hardware`` profile) are for tests.
    """
    from .claims import evaluate as evaluate_claims
    from .results import condition_data
    config = config if config is not None else load(sets=['profile=hardware'])
    result = {'config': config.changed()}
    data = {}
    for condition, n in zip(('macros', 'no_macros'), trials):
        settings = BatchSettings(runs=runs, trials=n, base_seed=PREDICT_SEED,
                                 conditions=(condition,), workers=workers, chunk=10,
                                 config=config)
        batch = run_batch(settings, out_dir=os.path.join(out, condition), progress=False,
                          n_boot=n_boot)
        records = batch.records[condition]
        data[condition] = condition_data(condition, settings.experiments(), records)
        entry = {'wall_s': batch.wall_seconds}
        if condition == 'macros':
            stats = statistics(records)
            entry['objective'] = {**stats, **loss_terms(stats)}
            entry['objective_ci'] = _objective_cis(records)
        else:
            entry['held_out'] = held_out_statistics(records)
        result[condition] = entry
    # the paper's hardware claims (H1-H7) on both runs; C1 compares the last 100 trials of
    # each, which the 83-trial run does not have: left out
    result['claims'] = [c for c in evaluate_claims(data, n_boot, profile='hardware')
                        if c['key'] != 'C1']
    from .plots import write_all
    write_all(data, os.path.join(out, 'figures'), profile='hardware')   # Figs 5, 6 of both
    with open(os.path.join(out, 'prediction.json'), 'w') as f:
        json.dump(result, f, indent=1, default=_json_default)
    return result


def _objective_cis(records: np.ndarray) -> dict:
    """95 % t CIs over experiments of the per-experiment versions of the objective's
    statistics (the learned trial is a statistic of the mean curve: bootstrap).
    """
    from .claims import first_crossing, moving_mean, t_interval
    reward = records['reward'].astype(float).mean(axis=2)
    t = reward.shape[1]
    late = slice(max(0, t - 100), t)
    mated = records['mated'][:, late]
    actions = records['learning_steps'][:, late, 0].astype(float)
    n = mated.sum(axis=1)
    out = {'reward': t_interval(reward[:, late].mean(axis=1)),
           'actions': t_interval(np.where(n > 0, (actions * mated).sum(axis=1)
                                          / np.maximum(n, 1), np.nan)),
           'time_100': t_interval(records['cumulative_learning_time'][:, min(99, t - 1), 0]),
           'early': t_interval(reward[:, :10].mean(axis=1))}
    rng = np.random.default_rng(12345)
    boots = []
    for _ in range(2000):
        r = reward[rng.integers(0, len(reward), len(reward))]
        level = r[:, late].mean()
        boots.append(first_crossing(moving_mean(r.mean(axis=0), 5), 0.9 * level)
                     if level > 0 else math.inf)
    level = reward[:, late].mean()
    out['learned'] = (first_crossing(moving_mean(reward.mean(axis=0), 5), 0.9 * level),
                      float(np.percentile(boots, 2.5, method='lower')),
                      float(np.percentile(boots, 97.5, method='higher')))
    return {k: [float(x) for x in v] for k, v in out.items()}


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog='calibrate', description=__doc__.split('\n\n')[0])
    sub = p.add_subparsers(dest='command', required=True)
    s = sub.add_parser('search', help='Optuna TPE on the macro condition')
    s.add_argument('--budget', type=int, default=200, help='evaluations in all (200)')
    s.add_argument('--runs', type=int, default=24, help='experiments per evaluation (24)')
    s.add_argument('--sampler-seed', type=int, default=0)
    s.add_argument('--startup', type=int, default=20, help='random points before TPE (20)')
    s.add_argument('--max-steps', type=int, default=SEARCH_MAX_STEPS,
                   help=f'steps per trial before it is truncated ({SEARCH_MAX_STEPS})')
    s = sub.add_parser('select', help='the best points of the search again, on new seeds')
    s.add_argument('--top', type=int, default=8)
    s.add_argument('--runs', type=int, default=50)
    s = sub.add_parser('sensitivity', help='one value at a time, -step and +step')
    s.add_argument('--runs', type=int, default=50)
    s.add_argument('--point', help="a point.json (default: the hardware profile's values)")
    s = sub.add_parser('predict', help='the calibrated hardware profile, both conditions')
    s.add_argument('--runs', type=int, default=50)
    for s in sub.choices.values():
        s.add_argument('--out', required=True, help='the study folder')
        s.add_argument('--trials', type=int, default=MACRO_TRIALS,
                       help=argparse.SUPPRESS if s.prog.endswith('predict') else
                       'trials per experiment (300)')
    args = p.parse_args(argv)
    if args.command == 'search':
        base = load(sets=['profile=hardware', f'trial.max_steps={args.max_steps}'])
        search(args.out, args.budget, args.runs, args.sampler_seed, args.trials, args.startup,
               base=base)
    elif args.command == 'select':
        select(args.out, args.top, args.runs, args.trials)
    elif args.command == 'sensitivity':
        if args.point:
            with open(args.point) as f:
                values = json.load(f)['values']
        else:
            profile = load(sets=['profile=hardware'])
            values = {p.key: profile[p.key] for p in PARAMETERS}
        sensitivity(args.out, values, args.runs, args.trials)
    else:
        predict(args.out, args.runs)
    return 0


if __name__ == '__main__':
    sys.exit(main())
