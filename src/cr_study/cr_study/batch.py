"""Headless batch engine: the paper's simulation experiments, seeded and in parallel.

A *condition* is learning with macro actions (``'macros'``: 9 primitives + 3 options) or
without (``'no_macros'``: 9 primitives). An *experiment* is one independent run of T trials by
a fresh sender and receiver; experiment ``e`` of a study with seed ``s`` draws every random
number from the streams of ``(s, e)`` (``cr_common.seeding``) in every condition, so its
results depend only on (condition, seed, e) -- never on the number of workers, the chunks or
the order of the tasks.

The experiments of each condition are cut into chunks of ``chunk`` experiments; each chunk is
one :class:`cr_sim.trial.TrialBatch` (K experiments stepped together as arrays by the compiled
trial procedure) and one task of a process pool of ``workers`` processes (0 or 1 runs
everything in this process). A tqdm bar counts finished trials.

Outputs (:func:`run_batch` with ``out_dir``): the run folder of ``cr_study.results``.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import sys
import time
from typing import Optional

from cr_common.robots import STEP_SECONDS
from cr_sim.config import Config, defaults
from cr_sim.trial import TaskConfig, TrialBatch, VISION_MODES
import numpy as np

from . import pool
from . import results as results_mod

CONDITIONS = ('macros', 'no_macros')
_USE_MACROS = {'macros': True, 'no_macros': False}


@dataclass(frozen=True)
class BatchSettings:
    """Everything that defines a reproduction. Defaults reproduce the paper (50 x 300)."""

    runs: int = 50
    trials: int = 300
    base_seed: int = 0
    conditions: tuple[str, ...] = CONDITIONS
    vision: str = 'analytic'
    workers: int = 2
    #: experiments per task (one TrialBatch); 0 = split each condition evenly over the workers
    chunk: int = 10
    #: the validated configuration of the world and the learners (cr_sim.config)
    config: Config = dataclasses.field(default_factory=defaults)

    def __post_init__(self):
        for name, lo in (('runs', 1), ('trials', 1), ('base_seed', 0), ('workers', 0),
                         ('chunk', 0)):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= lo):
                raise ValueError(f'{name} must be an integer >= {lo}, got {v!r}')
        bad = [c for c in self.conditions if c not in _USE_MACROS]
        if bad or not self.conditions:
            raise ValueError(f'conditions must be a non-empty subset of {CONDITIONS}, got '
                             f'{self.conditions}')
        if self.vision not in VISION_MODES:
            raise ValueError(f'vision must be one of {VISION_MODES}, got {self.vision!r}')
        if not isinstance(self.config, Config):
            raise ValueError('config must be a cr_sim.config.Config (cr_sim.config.load)')

    def experiments(self) -> list[int]:
        return list(range(self.runs))

    def task(self) -> TaskConfig:
        return self.config.task(self.vision)

    def learners(self, condition: str):
        """(sender, receiver) ``LearnerConfig`` of a condition."""
        return self.config.learners(_USE_MACROS[condition])

    def to_dict(self) -> dict:
        """The settings but the configuration (a run's summary has it as ``config``)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != 'config'}
        d['conditions'] = list(self.conditions)
        return d


def chunks(settings: BatchSettings) -> list[tuple[str, list[int]]]:
    """The tasks: (condition, experiments), conditions interleaved so both progress at once."""
    experiments = settings.experiments()
    size = settings.chunk or -(-len(experiments) // max(1, settings.workers))
    per = {c: [experiments[i:i + size] for i in range(0, len(experiments), size)]
           for c in settings.conditions}
    out = []
    for i in range(max(len(v) for v in per.values())):
        out += [(c, per[c][i]) for c in settings.conditions if i < len(per[c])]
    return out


def run_chunk(condition: str, experiments: list[int], settings: BatchSettings,
              on_trials=None) -> tuple[str, list[int], np.ndarray, float]:
    """One task: the experiments of one condition as one TrialBatch; (condition, experiments,
    records (len(experiments), trials), wall seconds).
    """
    t0 = time.perf_counter()
    on_trials = on_trials or pool.progress()
    batch = TrialBatch(settings.task(), settings.learners(condition), settings.base_seed,
                       experiments, settings.trials)
    records = batch.run(on_trials)
    return condition, experiments, records, time.perf_counter() - t0


def warm_up(settings: BatchSettings) -> None:
    """Load (or compile, the first time on a machine) the compiled kernels in this process, so
    that forked workers start with them.
    """
    run_chunk(settings.conditions[0], [0], dataclasses.replace(settings, trials=1))


def run_experiments(settings: BatchSettings, progress: bool = True) -> dict:
    """Every experiment of every condition: ``{condition: records (E, T)}``, experiments in
    order.
    """
    tasks = chunks(settings)
    total = len(settings.conditions) * settings.runs * settings.trials
    bar = _bar(total, progress)
    done = []
    try:
        if settings.workers <= 1:
            for condition, experiments in tasks:
                done.append(run_chunk(condition, experiments, settings, bar.update))
        else:
            warm_up(settings)
            pool.pool_map(run_chunk, [(i, (c, e, settings)) for i, (c, e) in enumerate(tasks)],
                          settings.workers, lambda _, result: done.append(result), bar.update)
            bar.n = total
            bar.refresh()
    finally:
        bar.close()
    out = {}
    for condition in settings.conditions:
        parts = sorted((e[0], r) for c, e, r, _ in done if c == condition)
        out[condition] = np.concatenate([r for _, r in parts])
    return out


def _bar(total: int, enabled: bool):
    from tqdm import tqdm
    return tqdm(total=total, unit='trial', desc='trials', disable=not enabled,
                file=sys.stderr, dynamic_ncols=True, mininterval=0.5)


@dataclass
class BatchResult:
    settings: BatchSettings
    records: dict                   #: condition -> records (E, T), cr_sim.trial.TRIAL_DTYPE
    summary: dict
    wall_seconds: float
    out_dir: Optional[str] = None

    @property
    def data(self) -> dict:
        """The data of each condition: condition -> cr_study.claims.ConditionData."""
        return {c: results_mod.condition_data(c, self.settings.experiments(), r)
                for c, r in self.records.items()}

    @property
    def claims(self) -> list:
        return self.summary.get('claims', [])


def performance(records: dict, wall: float) -> dict:
    """Speed of a batch run: control steps, steps/s, world and learning time per wall second."""
    steps = int(sum(r['steps'].sum() for r in records.values()))
    learning = float(sum(r['cumulative_learning_time'][:, -1, 0].sum() for r in records.values()))
    world = steps * STEP_SECONDS
    return {'wall_seconds': wall, 'control_steps': steps,
            'steps_per_second': steps / wall if wall > 0 else None,
            'world_time_s': world, 'world_time_per_wall_second': world / wall if wall else None,
            'sender_learning_time_s': learning,
            'learning_time_per_wall_second': learning / wall if wall > 0 else None}


def run_batch(settings: BatchSettings = BatchSettings(), out_dir: Optional[str] = None,
              progress: bool = True, plots: bool = True, n_boot: int = 2000) -> BatchResult:
    """Run every experiment, evaluate the claims, write the run folder into ``out_dir``."""
    t0 = time.perf_counter()
    records = run_experiments(settings, progress=progress)
    wall = time.perf_counter() - t0
    experiments = settings.experiments()
    runs = {c: (settings.base_seed, experiments, r) for c, r in records.items()}
    run = {'kind': 'batch', 'seed': settings.base_seed, 'experiments': experiments,
           'settings': settings.to_dict(), 'config': settings.config.to_dict(),
           'learner_configs': {c: [x.to_dict() for x in settings.learners(c)]
                               for c in settings.conditions}}
    extra = {'performance': performance(records, wall)}
    if out_dir is None:
        import tempfile
        with tempfile.TemporaryDirectory() as tmp:
            summary = results_mod.write_run(tmp, runs, run, plots=False, n_boot=n_boot,
                                            extra=extra)
    else:
        summary = results_mod.write_run(out_dir, runs, run, plots=plots, n_boot=n_boot,
                                        extra=extra)
    return BatchResult(settings, records, summary, wall, out_dir)
