"""The one results schema of the project and its one writer, whoever ran the trials.

The batch engine, the node graph's launcher and the analysis of recorded bags all produce
trial records of ``cr_sim.trial.TRIAL_DTYPE`` (one per trial: steps, mated, truncated and,
per robot, the learners' books) and hand them to :func:`write_run`, which writes a *run
folder*:

* ``trials.csv`` -- one row per condition x experiment x trial, columns :data:`TRIAL_COLUMNS`;
* ``summary.json`` -- what ran (``run``: kind, settings, configuration, seeds), per-condition
  statistics (:func:`condition_stats`), the claims table when asked, timing and platform;
* ``fig3_reward.png``, ``fig4_states.png``, ``actions_per_mating.png`` (``cr_study.plots``).

A run folder's name says what ran, in the manner of CleanRL's run names (:func:`run_name`):
``<kind>__<conditions>__seed<seed>__<YYYYmmdd-HHMMSS>``, e.g.
``batch__macros+no_macros__seed0__20261216-153000``.

The columns, per trial (sender / receiver where a robot is named):

``condition, experiment, seed, trial, steps, mated, truncated, reward_*, losses_*,
actions_*, learning_time_*, cumulative_learning_time_*, search_steps_*, attempts,
face_a<i>_s<j>`` -- actions are the learning decisions (the paper's "actions per mating"),
learning time = actions x 200 ms, and ``face_a<i>_s<j>`` counts the sender's face-visible
states in angle bin i and size bin j of Fig 4.
"""
from __future__ import annotations

import csv
import json
import math
import os
import platform
import time
from typing import Mapping, Optional, Sequence

from cr_sim.trial import TRIAL_DTYPE
import numpy as np

from . import claims as claims_mod
from .claims import ConditionData

FACE_BINS = TRIAL_DTYPE['face'].shape[0]
FACE_COLUMNS = [f'face_a{a}_s{s}' for a in range(FACE_BINS) for s in range(FACE_BINS)]
_ROBOTS = ('sender', 'receiver')
_PER_ROBOT = ('reward', 'losses', 'actions', 'learning_time', 'cumulative_learning_time',
              'search_steps')
TRIAL_COLUMNS = (['condition', 'experiment', 'seed', 'trial', 'steps', 'mated', 'truncated']
                 + [f'{name}_{who}' for name in _PER_ROBOT for who in _ROBOTS]
                 + ['attempts'] + FACE_COLUMNS)
#: The record field behind each per-robot column.
_FIELD = {'actions': 'learning_steps'}


def run_name(kind: str, conditions: Sequence[str], seed: int,
             when: Optional[float] = None) -> str:
    """``<kind>__<conditions>__seed<seed>__<YYYYmmdd-HHMMSS>`` (module doc)."""
    stamp = time.strftime('%Y%m%d-%H%M%S', time.localtime(time.time() if when is None else when))
    return f'{kind}__{"+".join(conditions)}__seed{seed}__{stamp}'


# -- records <-> rows -----------------------------------------------------------------------------
def rows(condition: str, seed: int, experiments: Sequence[int], records: np.ndarray) -> list:
    """The CSV rows of ``records`` (E, T) of one condition."""
    out = []
    for e, row_records in zip(experiments, records):
        for r in row_records:
            row = {'condition': condition, 'experiment': int(e), 'seed': int(seed),
                   'trial': int(r['trial']), 'steps': int(r['steps']), 'mated': int(r['mated']),
                   'truncated': int(r['truncated'])}
            for name in _PER_ROBOT:
                values = r[_FIELD.get(name, name)]
                for i, who in enumerate(_ROBOTS):
                    v = values[i].item()
                    row[f'{name}_{who}'] = round(v, 6) if isinstance(v, float) else v
            row['attempts'] = int(r['attempts'])
            for column, v in zip(FACE_COLUMNS, r['face'].ravel()):
                row[column] = int(v)
            out.append(row)
    return out


def trial_record(end, books: Sequence, cumulative: list) -> np.void:
    """The record of one trial from the simulator's END event (``trial``, ``steps``,
    ``truncated``) and both learners' books (``reward``, ``losses``, ``learning_steps``,
    ``search_steps``, ``attempts``, ``face``): the graph's messages, live or from a bag.
    ``cumulative`` holds each robot's learning time so far and is updated.
    """
    from cr_common.robots import STEP_SECONDS
    rec = np.zeros(1, dtype=TRIAL_DTYPE)[0]
    rec['trial'] = int(end.trial)
    rec['steps'] = int(end.steps)
    rec['truncated'] = bool(end.truncated)
    rec['mated'] = not bool(end.truncated)
    for i, b in enumerate(books):
        rec['reward'][i] = float(b.reward)
        rec['losses'][i] = int(b.losses)
        rec['learning_steps'][i] = int(b.learning_steps)
        rec['search_steps'][i] = int(b.search_steps)
        rec['learning_time'][i] = int(b.learning_steps) * STEP_SECONDS
        cumulative[i] += rec['learning_time'][i]
        rec['cumulative_learning_time'][i] = cumulative[i]
    rec['attempts'] = int(books[0].attempts)
    rec['face'] = np.asarray(list(books[0].face), dtype=np.int64).reshape(FACE_BINS, FACE_BINS)
    return rec


def records_of_rows(table: Sequence[Mapping]) -> dict:
    """``{condition: (seed, experiments, records (E, T))}`` of CSV rows (a trials.csv)."""
    out = {}
    for condition in dict.fromkeys(r['condition'] for r in table):
        mine = [r for r in table if r['condition'] == condition]
        experiments = sorted({int(r['experiment']) for r in mine})
        by = {e: sorted((r for r in mine if int(r['experiment']) == e),
                        key=lambda r: int(r['trial'])) for e in experiments}
        n = max(len(v) for v in by.values())
        if any(len(v) != n for v in by.values()):
            raise ValueError(f'{condition}: experiments with different numbers of trials')
        records = np.zeros((len(experiments), n), dtype=TRIAL_DTYPE)
        for i, e in enumerate(experiments):
            for j, r in enumerate(by[e]):
                rec = records[i, j]
                rec['trial'] = int(r['trial'])
                rec['steps'] = int(r['steps'])
                rec['mated'] = bool(int(r['mated']))
                rec['truncated'] = bool(int(r['truncated']))
                for name in _PER_ROBOT:
                    rec[_FIELD.get(name, name)] = [float(r[f'{name}_{who}']) for who in _ROBOTS]
                rec['attempts'] = int(r['attempts'])
                rec['face'] = np.array([int(float(r[c])) for c in FACE_COLUMNS]).reshape(
                    FACE_BINS, FACE_BINS)
        out[condition] = (int(mine[0]['seed']), experiments, records)
    return out


def read_trials(path: str) -> dict:
    """:func:`records_of_rows` of a ``trials.csv``."""
    with open(path, newline='') as f:
        return records_of_rows(list(csv.DictReader(f)))


def condition_data(condition: str, experiments: Sequence[int], records: np.ndarray
                   ) -> ConditionData:
    """The (E, T) arrays of one condition the claims and the figures work on."""
    return ConditionData(
        name=condition, seeds=np.asarray(experiments),
        reward=records['reward'][..., 0].astype(float),
        reward_r=records['reward'][..., 1].astype(float),
        actions=records['learning_steps'][..., 0].astype(float),
        actions_r=records['learning_steps'][..., 1].astype(float),
        learning_time=records['learning_time'][..., 0].astype(float),
        cum_learning_time=records['cumulative_learning_time'][..., 0].astype(float),
        mated=records['mated'].astype(bool), truncated=records['truncated'].astype(bool),
        face=records['face'].astype(np.int64))


# -- statistics -------------------------------------------------------------------------------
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
        'total_learning_time_s': ci(d.cum_learning_time[:, -1] if d.trials
                                    else np.full(d.runs, np.nan)),
        # [angle bin][size bin], angle bins from -pi/2; None where no data
        'state_distribution_early': _grid(claims_mod.state_distribution(
            d, claims_mod.early_window(d))),
        'state_distribution_end': _grid(claims_mod.state_distribution(
            d, claims_mod.end_window(d))),
    }


def _grid(a: np.ndarray) -> list:
    return [[None if not math.isfinite(v) else round(float(v), 4) for v in row] for row in a]


# -- the writer -------------------------------------------------------------------------------
def write_run(out_dir: str, runs: Mapping[str, tuple], run: Mapping, *, claims: bool = True,
              plots: bool = True, n_boot: int = 2000, extra: Optional[Mapping] = None) -> dict:
    """Write a run folder (module doc) and return its summary.

    ``runs`` maps each condition to ``(seed, experiments, records (E, T))``; ``run`` says
    what ran (kind, settings, ...; it must be JSON-able). The claims table needs both
    conditions (missing ones are listed as such); ``extra`` adds top-level summary entries.
    """
    os.makedirs(out_dir, exist_ok=True)
    data = {c: condition_data(c, experiments, records)
            for c, (seed, experiments, records) in runs.items()}
    paths = {'csv': os.path.join(out_dir, 'trials.csv'),
             'summary': os.path.join(out_dir, 'summary.json')}
    with open(paths['csv'], 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=TRIAL_COLUMNS)
        writer.writeheader()
        for c, (seed, experiments, records) in runs.items():
            writer.writerows(rows(c, seed, experiments, records))
    summary = {'run': dict(run),
               'conditions': {c: condition_stats(d) for c, d in data.items()}}
    profile = (run.get('config') or {}).get('profile', 'simulation')
    if claims:
        summary['claims'] = claims_mod.evaluate(data, n_boot=n_boot,
                                                seed=int(run.get('seed', 0) or 0),
                                                profile=profile)
    summary.update(extra or {})
    summary['platform'] = {'python': platform.python_version(), 'machine': platform.machine(),
                           'cpus': os.cpu_count()}
    if plots and any(d.trials for d in data.values()):
        from . import plots as plots_mod
        for p in plots_mod.write_all(data, out_dir, profile):
            paths[os.path.splitext(os.path.basename(p))[0]] = p
    summary['files'] = paths
    with open(paths['summary'], 'w') as f:
        json.dump(summary, f, indent=1, default=_json_default, allow_nan=False)
    return summary


# -- colonies (cr_study.evolve) --------------------------------------------------------------
def generation_columns() -> list:
    """The columns of ``generations.csv``: one row per colony and report window."""
    from cr_evolution.engine import REPORT_NAMES
    from cr_evolution.genome import GENE_NAMES
    return (['colony', 'seed', 'window'] + list(REPORT_NAMES) + [f'{g}_mean' for g in GENE_NAMES]
            + [f'{g}_sd' for g in GENE_NAMES])


def colony_stats(rows: Sequence[Mapping], last: int = 3) -> dict:
    """Per column of :func:`generation_columns`, the mean over each colony's ``last`` report
    windows, then its mean and 95 % t interval over the colonies.
    """
    colonies = sorted({r['colony'] for r in rows})
    out = {}
    for column in generation_columns()[3:]:
        values = []
        for c in colonies:
            mine = [r[column] for r in rows if r['colony'] == c][-last:]
            mine = [v for v in mine if v is not None]
            if mine:
                values.append(float(np.mean(mine)))
        m, lo, hi = claims_mod.t_interval(values) if len(values) else (math.nan,) * 3
        ci = [claims_mod._num(lo), claims_mod._num(hi)]
        out[column] = {'mean': claims_mod._num(m), 'ci95': ci, 'colonies': len(values)}
    return out


def write_generations(out_dir: str, rows: Sequence[Mapping], run: Mapping, *,
                      plots: bool = True, extra: Optional[Mapping] = None) -> dict:
    """The run folder of a colony study: ``generations.csv`` (:func:`generation_columns`),
    ``summary.json`` (``run``, the last windows' statistics over the colonies,
    :func:`colony_stats`, ``extra``, the platform) and ``evolution.png``
    (``cr_study.plots.evolution``).
    """
    os.makedirs(out_dir, exist_ok=True)
    paths = {'csv': os.path.join(out_dir, 'generations.csv'),
             'summary': os.path.join(out_dir, 'summary.json')}
    with open(paths['csv'], 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=generation_columns())
        writer.writeheader()
        for r in rows:
            writer.writerow({k: '' if v is None else round(v, 6) if isinstance(v, float) else v
                             for k, v in r.items()})
    summary = {'run': dict(run), 'final': colony_stats(rows)}
    summary.update(extra or {})
    summary['platform'] = {'python': platform.python_version(), 'machine': platform.machine(),
                           'cpus': os.cpu_count()}
    if plots and rows:
        from . import plots as plots_mod
        paths['evolution'] = plots_mod.evolution(rows, os.path.join(out_dir, 'evolution.png'))
    summary['files'] = paths
    with open(paths['summary'], 'w') as f:
        json.dump(summary, f, indent=1, default=_json_default, allow_nan=False)
    return summary


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return claims_mod._num(float(o))
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))
