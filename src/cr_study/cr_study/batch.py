"""Headless batch engine: the paper's simulation experiments, seeded and in parallel.

A *condition* is learning with macro actions (``'macros'``: 9 primitives + 3 options) or
without (``'no_macros'``: 9 primitives). An *experiment* is one independent run of T trials by
a fresh sender and receiver; experiment ``e`` uses seed ``base_seed + e`` in every condition
(world stream 0, sender stream 1, receiver stream 2; ``cr_common.seeding``), so its results
depend only on (condition, seed) -- never on the number of workers or the order of the tasks.

The work is one task per (condition, experiment), spread over a process pool (``workers``;
0 or 1 runs everything in this process). A tqdm bar counts completed trials.

Outputs (:func:`run_batch` with ``out_dir``):

* ``trials.csv`` -- one row per condition x experiment x trial (:data:`CSV_FIELDS`);
* ``summary.json`` -- settings, seeds, per-condition statistics, the claims table;
* ``fig3_reward.png``, ``fig4_states.png``, ``actions_per_mating.png`` (:mod:`cr_study.plots`).
"""
from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import platform
import queue as queue_mod
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from . import claims as claims_mod
from .claims import ConditionData
from cr_sim.mating_task import (DEFAULT_MAX_STEPS, FACE_BINS, STEP_SECONDS, MatingTask, TaskConfig,
                          TrialRecord, run_trials)

CONDITIONS = ('macros', 'no_macros')
_USE_MACROS = {'macros': True, 'no_macros': False}

FACE_FIELDS = [f'face_a{a}_s{s}' for a in range(FACE_BINS) for s in range(FACE_BINS)]
CSV_FIELDS = ['condition', 'experiment', 'seed', 'trial', 'steps', 'mated', 'truncated',
              'reward_sender', 'reward_receiver', 'losses_sender', 'losses_receiver',
              'actions_sender', 'actions_receiver',
              'learning_steps_sender', 'learning_steps_receiver',
              'learning_time_sender', 'learning_time_receiver',
              'cumulative_learning_time_sender', 'cumulative_learning_time_receiver',
              'search_steps_sender', 'search_steps_receiver', 'attempts'] + FACE_FIELDS


@dataclass(frozen=True)
class BatchSettings:
    """Everything that defines a reproduction. Defaults reproduce the paper (50 x 300)."""

    runs: int = 50
    trials: int = 300
    base_seed: int = 0
    conditions: tuple[str, ...] = CONDITIONS
    vision: str = 'analytic'
    max_steps_per_trial: int = DEFAULT_MAX_STEPS
    workers: int = 2
    #: LearnerConfig overrides (as LearnerConfig.to_dict keys) applied to both learners
    learner_overrides: tuple = ()

    def __post_init__(self):
        if self.runs < 1:
            raise ValueError(f'runs must be >= 1, got {self.runs}')
        if self.trials < 1:
            raise ValueError(f'trials must be >= 1, got {self.trials}')
        if self.base_seed < 0:
            raise ValueError(f'base_seed must be >= 0, got {self.base_seed}')
        if self.workers < 0:
            raise ValueError(f'workers must be >= 0, got {self.workers}')
        if self.max_steps_per_trial < 1:
            raise ValueError(f'max_steps_per_trial must be >= 1, got {self.max_steps_per_trial}')
        bad = [c for c in self.conditions if c not in _USE_MACROS]
        if bad or not self.conditions:
            raise ValueError(f'conditions must be a non-empty subset of {CONDITIONS}, got '
                             f'{self.conditions}')
        TaskConfig(vision=self.vision)  # validates the vision mode

    def seeds(self) -> list[int]:
        return [self.base_seed + e for e in range(self.runs)]

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d['conditions'] = list(self.conditions)
        d['learner_overrides'] = dict(self.learner_overrides)
        return d


def learner_configs(condition: str, overrides: Optional[dict] = None):
    """(sender, receiver) ``LearnerConfig`` of a condition (Table II defaults)."""
    from cr_learner.config import LearnerConfig
    base = dict(overrides or {})
    base['use_macros'] = _USE_MACROS[condition]
    return (LearnerConfig.from_dict({**base, 'role': 'sender'}),
            LearnerConfig.from_dict({**base, 'role': 'receiver'}))


@dataclass
class ExperimentResult:
    condition: str
    experiment: int
    seed: int
    records: list[TrialRecord]
    wall_seconds: float
    steps: int = 0

    def rows(self) -> list[dict]:
        return [trial_row(self.condition, self.experiment, self.seed, r) for r in self.records]


def trial_row(condition: str, experiment: int, seed: int, r: TrialRecord) -> dict:
    row = {'condition': condition, 'experiment': experiment, 'seed': seed, 'trial': r.trial,
           'steps': r.steps, 'mated': int(r.mated), 'truncated': int(r.truncated),
           'attempts': r.attempts}
    for i, who in enumerate(('sender', 'receiver')):
        row[f'reward_{who}'] = r.reward[i]
        row[f'losses_{who}'] = r.losses[i]
        row[f'actions_{who}'] = r.actions[i]
        row[f'learning_steps_{who}'] = r.learning_steps[i]
        row[f'learning_time_{who}'] = round(r.learning_time[i], 6)
        row[f'cumulative_learning_time_{who}'] = round(r.cumulative_learning_time[i], 6)
        row[f'search_steps_{who}'] = r.search_steps[i]
    for name, v in zip(FACE_FIELDS, r.face_visits.ravel()):
        row[name] = int(v)
    return row


_PROGRESS = None


def _init_worker(progress_queue):
    global _PROGRESS
    _PROGRESS = progress_queue


def run_experiment(condition: str, experiment: int, settings: BatchSettings,
                   progress=None) -> ExperimentResult:
    """One experiment: fresh task and agents seeded with ``base_seed + experiment``.

    ``progress`` is a callable (or, in a worker, the pool's queue) told about every finished
    trial.
    """
    from cr_learner.agent import Agent
    from cr_common.seeding import RECEIVER_STREAM, SENDER_STREAM

    seed = settings.base_seed + experiment
    t0 = time.perf_counter()
    task = MatingTask(seed, TaskConfig(vision=settings.vision,
                                       max_steps_per_trial=settings.max_steps_per_trial))
    cfg_s, cfg_r = learner_configs(condition, dict(settings.learner_overrides))
    agents = (Agent(cfg_s, seed, SENDER_STREAM), Agent(cfg_r, seed, RECEIVER_STREAM))
    if progress is None and _PROGRESS is not None:
        q = _PROGRESS
        progress = lambda rec: q.put(1)  # noqa: E731
    records = run_trials(task, agents, settings.trials, on_trial=progress)
    return ExperimentResult(condition, experiment, seed, records, time.perf_counter() - t0,
                            sum(r.steps for r in records))


def _task(args):
    return run_experiment(*args)


def run_experiments(settings: BatchSettings, progress: bool = True) -> list[ExperimentResult]:
    """All (condition, experiment) tasks; results sorted by (condition order, experiment)."""
    tasks = [(c, e, settings) for e in range(settings.runs) for c in settings.conditions]
    total = len(tasks) * settings.trials
    bar = _bar(total, progress)
    results = []
    try:
        if settings.workers <= 1:
            for t in tasks:
                results.append(run_experiment(*t, progress=lambda rec: bar.update(1)))
        else:
            import multiprocessing as mp
            ctx = mp.get_context('fork' if 'fork' in mp.get_all_start_methods() else 'spawn')
            q = ctx.Queue()
            with ProcessPoolExecutor(max_workers=settings.workers, mp_context=ctx,
                                     initializer=_init_worker, initargs=(q,)) as pool:
                futures = [pool.submit(_task, t) for t in tasks]
                pending = set(futures)
                while pending:
                    try:
                        q.get(timeout=0.2)
                        bar.update(1)
                        while True:
                            q.get_nowait()
                            bar.update(1)
                    except queue_mod.Empty:
                        pass
                    pending = {f for f in pending if not f.done()}
                results = [f.result() for f in futures]
                bar.n = total
                bar.refresh()
    finally:
        bar.close()
    order = {c: i for i, c in enumerate(settings.conditions)}
    results.sort(key=lambda r: (order[r.condition], r.experiment))
    return results


def _bar(total: int, enabled: bool):
    from tqdm import tqdm
    return tqdm(total=total, unit='trial', desc='trials', disable=not enabled,
                file=sys.stderr, dynamic_ncols=True, mininterval=0.5)


def condition_data(results: Sequence[ExperimentResult], condition: str) -> ConditionData:
    """(E, T) arrays of one condition from its experiment results."""
    rs = sorted((r for r in results if r.condition == condition), key=lambda r: r.experiment)
    if not rs:
        raise KeyError(condition)

    def arr(f, dtype=float):
        return np.array([[f(t) for t in r.records] for r in rs], dtype=dtype)

    return ConditionData(
        name=condition, seeds=np.array([r.seed for r in rs]),
        reward=arr(lambda t: t.reward[0]), reward_r=arr(lambda t: t.reward[1]),
        actions=arr(lambda t: t.actions[0]), actions_r=arr(lambda t: t.actions[1]),
        learning_time=arr(lambda t: t.learning_time[0]),
        cum_learning_time=arr(lambda t: t.cumulative_learning_time[0]),
        mated=arr(lambda t: t.mated, bool), truncated=arr(lambda t: t.truncated, bool),
        face=np.array([[t.face_visits for t in r.records] for r in rs], dtype=np.int64))


def condition_data_from_rows(rows: Sequence[dict], condition: str) -> ConditionData:
    """The same arrays from CSV rows (e.g. a ``trials.csv`` read back)."""
    rows = [r for r in rows if r['condition'] == condition]
    exps = sorted({int(r['experiment']) for r in rows})
    by = {e: sorted((r for r in rows if int(r['experiment']) == e), key=lambda r: int(r['trial']))
          for e in exps}

    def arr(key, dtype=float):
        return np.array([[float(r[key]) for r in by[e]] for e in exps]).astype(dtype)

    face = np.array([[[float(r[k]) for k in FACE_FIELDS] for r in by[e]] for e in exps])
    return ConditionData(
        name=condition, seeds=np.array([int(by[e][0]['seed']) for e in exps]),
        reward=arr('reward_sender'), reward_r=arr('reward_receiver'),
        actions=arr('actions_sender'), actions_r=arr('actions_receiver'),
        learning_time=arr('learning_time_sender'),
        cum_learning_time=arr('cumulative_learning_time_sender'),
        mated=arr('mated', bool), truncated=arr('truncated', bool),
        face=face.reshape(len(exps), -1, FACE_BINS, FACE_BINS).astype(np.int64))


def condition_stats(d: ConditionData) -> dict:
    """Per-condition summary statistics (sender unless stated), t CIs over experiments."""
    def ci(values):
        m, lo, hi = claims_mod.t_interval(values)
        return {'mean': claims_mod._num(m), 'ci95': [claims_mod._num(lo), claims_mod._num(hi)]}

    last = slice(max(0, d.trials - 50), d.trials)
    return {
        'runs': d.runs, 'trials': d.trials,
        'truncated_trials': int(d.truncated.sum()),
        'experiments_with_truncation': int(d.truncated.any(axis=1).sum()),
        'mated_trials': int(d.mated.sum()),
        'reward_all_trials': ci(d.reward.mean(axis=1)),
        'reward_last_50': ci(d.reward[:, last].mean(axis=1)),
        'reward_receiver_last_50': ci(d.reward_r[:, last].mean(axis=1)),
        'actions_per_mating_last_100': ci(claims_mod.actions_per_mating(
            d, slice(max(0, d.trials - 100), d.trials))),
        'actions_per_mating_second_half': ci(claims_mod.actions_per_mating(
            d, slice(d.trials // 2, d.trials))),
        'total_learning_time_s': ci(d.cum_learning_time[:, -1]),
        # [angle bin][size bin], angle bins from -pi/2; None where no data
        'state_distribution_early': _grid(claims_mod.state_distribution(
            d, claims_mod.early_window(d))),
        'state_distribution_end': _grid(claims_mod.state_distribution(
            d, claims_mod.end_window(d))),
    }


def _grid(a: np.ndarray) -> list:
    return [[None if not math.isfinite(v) else round(float(v), 4) for v in row] for row in a]


@dataclass
class BatchResult:
    settings: BatchSettings
    results: list[ExperimentResult]
    data: dict                      #: condition -> ConditionData
    claims: list[dict]
    summary: dict
    wall_seconds: float
    paths: dict = field(default_factory=dict)

    @property
    def rows(self) -> list[dict]:
        return [row for r in self.results for row in r.rows()]


def run_batch(settings: BatchSettings = BatchSettings(), out_dir: Optional[str] = None,
              progress: bool = True, plots: bool = True, n_boot: int = 2000) -> BatchResult:
    """Run every experiment, evaluate the claims, write the outputs into ``out_dir``."""
    t0 = time.perf_counter()
    results = run_experiments(settings, progress=progress)
    wall = time.perf_counter() - t0
    data = {c: condition_data(results, c) for c in settings.conditions}
    table = claims_mod.evaluate(data, n_boot=n_boot, seed=settings.base_seed)
    steps = sum(r.steps for r in results)
    sim_learning = float(sum(d.cum_learning_time[:, -1].sum() for d in data.values()))
    summary = {
        'settings': settings.to_dict(),
        'seeds': settings.seeds(),
        'learner_configs': {c: [x.to_dict() for x in learner_configs(
            c, dict(settings.learner_overrides))] for c in settings.conditions},
        'conditions': {c: condition_stats(d) for c, d in data.items()},
        'claims': table,
        'performance': {
            'wall_seconds': wall, 'control_steps': steps,
            'steps_per_second': steps / wall if wall > 0 else None,
            'sender_learning_time_s': sim_learning,
            'simulated_time_s': steps * STEP_SECONDS,
            'learning_time_per_wall_second': sim_learning / wall if wall > 0 else None,
            'worker_seconds': sum(r.wall_seconds for r in results),
        },
        'platform': {'python': platform.python_version(), 'machine': platform.machine(),
                     'cpus': os.cpu_count()},
    }
    out = BatchResult(settings, results, data, table, summary, wall)
    if out_dir is not None:
        out.paths = write_outputs(out, out_dir, plots=plots)
    return out


def write_outputs(res: BatchResult, out_dir: str, plots: bool = True) -> dict:
    os.makedirs(out_dir, exist_ok=True)
    paths = {'csv': os.path.join(out_dir, 'trials.csv'),
             'summary': os.path.join(out_dir, 'summary.json')}
    with open(paths['csv'], 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        w.writeheader()
        w.writerows(res.rows)
    if plots:
        from . import plots as plots_mod
        for p in plots_mod.write_all(res.data, out_dir):
            paths[os.path.splitext(os.path.basename(p))[0]] = p
    res.summary['files'] = dict(paths, summary=paths['summary'])
    with open(paths['summary'], 'w') as f:
        json.dump(res.summary, f, indent=1, default=_json_default, allow_nan=False)
    return paths


def _json_default(o):
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return claims_mod._num(float(o))
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


def read_csv(path: str) -> list[dict]:
    with open(path, newline='') as f:
        return list(csv.DictReader(f))
