"""sweep: the paper's study over many configurations, locally or on a Ray cluster, resumable.

    python -m cr_study.sweep SPEC.yaml --out DIR [--workers N] [--ray [ADDRESS]]

A *spec* (YAML) lists what to run::

    runs: 50                  # experiments per cell and condition
    trials: 300
    seed: 0
    base: {profile: simulation}          # the configuration every cell starts from
    factors:                  # one factor at a time around the base, each value a cell
      world.arena_size: [1.5, 2.0, 3.5, 5.0]
      placement.mode: [random_moves, none]
    combinations:             # explicit cells: mappings of keys
      - {world.arena_size: 1.5, camera.face_visible_half_angle: 0.5236}
    grid:                     # a full factorial: a cell for every combination of values
      learner.beta_max: [10.0, 100.0]
      camera.loss_probability: [0.0, 0.03]
    conditions: [macros, no_macros]

Every cell (the base, each factor value, each combination) is validated before anything
runs (an unknown key or a value out of range is refused, naming the key and its range), then
runs both conditions x ``runs`` experiments x ``trials`` trials on the batch engine, cut into
chunks of experiments: the tasks of all cells share one pool of ``--workers`` processes (all
cores by default), or, with ``--ray [ADDRESS]``, run as Ray tasks (a local Ray instance, or
the cluster at ADDRESS: ``ray start --head`` on one machine, ``ray start --address=HOST:6379``
on the others). A cell's results are the same either way: every random draw is addressed by
(seed, experiment) (``cr_common.seeding``).

Resumable: a finished cell is stored under ``DIR/cells/<key>/`` with ``<key>`` the hash of
its full configuration, runs, trials, seed and the code version (the sources of the packages
that make the results); a rerun skips it. Outputs in DIR:

* ``table.csv`` -- one row per cell x condition: the cell's changes, and every claim's
  statistic with its 95 % CI (C1, M1-M4, N1-N3...) for that condition;
* ``cells/<key>/records.npz`` -- the per-trial records of the cell (``cr_sim.trial.TRIAL_DTYPE``,
  one array per condition; :func:`load_records`), and ``cells/<key>/cell.json``;
* ``forest_c1.png`` -- the C1 difference (macros - no macros, last 100 trials) per cell,
  grouped by factor, with its 95 % CI;
* ``fig3_<cell>.png`` -- the Fig 3 curves of the most informative cells.
"""
from __future__ import annotations

import argparse
import ast
import csv
from dataclasses import dataclass
import hashlib
import itertools
import json
import os
from pathlib import Path
import sys
import time
from typing import Optional, Sequence

from cr_common.robots import STEP_SECONDS
from cr_sim.config import Config, load
import numpy as np
import yaml

from . import claims as claims_mod
from . import pool
from . import results as results_mod
from .batch import BatchSettings, chunks, CONDITIONS, run_chunk, warm_up

#: The packages whose code makes a cell's records; of these, the modules the batch engine
#: imports are the code version (:func:`code_version`).
RESULT_PACKAGES = ('cr_common', 'cr_learner', 'cr_vision', 'cr_ir_link', 'cr_sim', 'cr_study')
#: Modules of RESULT_PACKAGES that read records but never make them: not part of the version.
TABLE_MODULES = ('cr_study.claims', 'cr_study.plots', 'cr_study.results', 'cr_study.sweep',
                 'cr_study.compare', 'cr_study.reproduce', 'cr_study.warm')
#: The claims of the table, per condition, in this order.
TABLE_CLAIMS = ('C1', 'M1', 'M2', 'M3', 'M4', 'M5', 'N1', 'N2', 'N3', 'N4', 'S1')


@dataclass(frozen=True)
class Cell:
    """One configuration of a sweep."""

    name: str            #: 'base', 'factor=value' or 'combination <i>'
    factor: str          #: the factor varied ('' for the base and combinations)
    value: object        #: its value
    changes: dict        #: keys changed from the base
    config: Config


@dataclass(frozen=True)
class Spec:
    runs: int
    trials: int
    seed: int
    conditions: tuple
    cells: tuple


def _code_text(path: Path) -> str:
    """A module's code without its docstrings and comments (its AST): what it computes."""
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        body = getattr(node, 'body', None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                and isinstance(body[0].value, ast.Constant) \
                and isinstance(body[0].value.value, str):
            node.body = body[1:] or ([] if isinstance(node, ast.Module) else [ast.Pass()])
    return ast.dump(tree)


#: The modules the batch engine starts from (with its rendered-vision path).
ENGINE_MODULES = ('cr_study.batch', 'cr_sim.trial', 'cr_vision.blobs', 'cr_vision.visual_state')


def _imported_modules(name: str) -> set:
    """The modules of :data:`RESULT_PACKAGES` that module ``name`` imports anywhere in its
    code (also inside functions), read from its source: whatever has been imported so far.
    """
    import importlib.util
    spec = importlib.util.find_spec(name)
    package = name if spec.submodule_search_locations else name.rpartition('.')[0]
    found = set()
    for node in ast.walk(ast.parse(Path(spec.origin).read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = importlib.util.resolve_name('.' * node.level + (node.module or ''), package) \
                if node.level else node.module
            found.add(base)
            found.update(f'{base}.{a.name}' for a in node.names)   # 'from pkg import module'
    return {m for m in found if m.split('.')[0] in RESULT_PACKAGES and _is_module(m)}


def _is_module(name: str) -> bool:
    import importlib.util
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False                  # 'pkg.function': a name, not a module


def code_version() -> str:
    """SHA-256 of the code of every module that makes a cell's records.

    Those are the modules of :data:`RESULT_PACKAGES` that the batch engine's modules
    (:data:`ENGINE_MODULES`) import, directly or not, read from their sources (not the nodes,
    not the table's statistics, :data:`TABLE_MODULES`), and compared by their syntax trees
    without docstrings or comments: a change of wording keeps the finished cells, a change of
    code reruns them. The same sources give the same version whatever else has been
    imported.
    """
    import importlib.util
    todo, seen = list(ENGINE_MODULES), set()
    while todo:
        name = todo.pop()
        if name in seen or name in TABLE_MODULES:
            continue
        seen.add(name)
        todo += sorted(_imported_modules(name))
        if '.' in name:
            todo.append(name.rpartition('.')[0])     # a package's __init__ runs first
    h = hashlib.sha256()
    for name in sorted(seen):
        h.update(f'{name}\n'.encode())
        h.update(_code_text(Path(importlib.util.find_spec(name).origin)).encode())
    return h.hexdigest()


def _value_text(value) -> str:
    return f'{value:g}' if isinstance(value, float) else str(value)


def read_spec(path: str) -> Spec:
    """The validated spec of a YAML file; ValueError (naming the key) for anything wrong."""
    try:
        with open(path) as f:
            data = yaml.safe_load(f) or {}
    except OSError as err:
        raise ValueError(f'{path}: {err.strerror or err}') from None
    except yaml.YAMLError as err:
        raise ValueError(f'{path}: not valid YAML: {err}') from None
    known = {'runs', 'trials', 'seed', 'base', 'factors', 'combinations', 'grid', 'conditions',
             'include_base'}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f'{path}: unknown spec key(s) {unknown}; known: {sorted(known)}')
    for name, lo in (('runs', 1), ('trials', 1), ('seed', 0)):
        v = data.get(name, {'runs': 50, 'trials': 300, 'seed': 0}[name])
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ValueError(f'{path}: {name} must be an integer >= {lo}, got {v!r}')
    conditions = tuple(data.get('conditions', CONDITIONS))
    if not conditions or any(c not in CONDITIONS for c in conditions):
        raise ValueError(f'{path}: conditions must be a non-empty subset of {CONDITIONS}')
    base_data = data.get('base') or {}
    base = load(base_data) if isinstance(base_data, str) else load(data=base_data)
    cells = []
    if data.get('include_base', True):
        cells.append(Cell('base', '', None, {}, base))
    for factor, values in (data.get('factors') or {}).items():
        if not isinstance(values, list) or not values:
            raise ValueError(f'{path}: factor {factor}: a non-empty list of values')
        for value in values:
            config = load(data={factor: value}, base=base)
            cells.append(Cell(f'{factor}={_value_text(value)}', factor, value, {factor: value},
                              config))
    grid = data.get('grid') or {}
    if not isinstance(grid, dict) or any(not isinstance(v, list) or not v for v in grid.values()):
        raise ValueError(f'{path}: grid: a mapping of keys to non-empty lists of values')
    combinations = list(data.get('combinations') or [])
    if grid:
        combinations += [dict(zip(grid, v)) for v in itertools.product(*grid.values())]
    for i, combo in enumerate(combinations):
        if not isinstance(combo, dict) or not combo:
            raise ValueError(f'{path}: combination {i}: a mapping of keys to values')
        cells.append(Cell('combination ' + ', '.join(f'{k}={_value_text(v)}'
                                                     for k, v in combo.items()),
                          '', None, dict(combo), load(data=combo, base=base)))
    seen = {}
    for c in cells:                  # the same configuration twice is one cell
        seen.setdefault(c.config.digest(), c)
    return Spec(data.get('runs', 50), data.get('trials', 300), data.get('seed', 0), conditions,
                tuple(seen.values()))


def cell_key(cell: Cell, spec: Spec, version: str) -> str:
    text = json.dumps({'config': dict(cell.config), 'runs': spec.runs, 'trials': spec.trials,
                       'seed': spec.seed, 'conditions': list(spec.conditions),
                       'code': version}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def settings_of(cell: Cell, spec: Spec, chunk: int) -> BatchSettings:
    return BatchSettings(runs=spec.runs, trials=spec.trials, base_seed=spec.seed,
                         conditions=spec.conditions, workers=1, chunk=chunk, config=cell.config)


def load_records(cell_dir: str) -> dict:
    """{condition: records (E, T)} of a finished cell."""
    with np.load(os.path.join(cell_dir, 'records.npz'), allow_pickle=False) as z:
        return {name: z[name] for name in z.files}


# -- running ---------------------------------------------------------------------------------
#: Starts of a local Ray instance before its startup timeout is an error (:func:`ray_map`).
RAY_START_ATTEMPTS = 3


def ray_map(function, tasks: list, address: Optional[str], on_done) -> None:
    """``function(*args)`` of every ``(key, args)`` of ``tasks`` as Ray tasks (a local
    instance, or the cluster at ``address``); ``on_done(key, result)`` as each ends.
    """
    import ray
    for attempt in range(RAY_START_ATTEMPTS):
        try:
            ray.init(address=address or None, ignore_reinit_error=True, log_to_driver=False,
                     include_dashboard=False)
            break
        except Exception as err:  # noqa: BLE001 -- Ray raises a bare Exception for this
            # a local instance on a loaded machine: its raylet may take longer to register
            # than the 30 s Ray waits; start it again (the suite met it under load)
            if address or 'timed out during startup' not in str(err) \
                    or attempt + 1 == RAY_START_ATTEMPTS:
                raise
            ray.shutdown()
    remote = ray.remote(function)
    refs = {remote.remote(*args): key for key, args in tasks}
    pending = list(refs)
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            on_done(refs[ref], ray.get(ref))


def _run_ray(tasks: list, address: Optional[str], on_trials, on_done) -> None:
    def done(key, result):
        on_trials(result[2].shape[0] * result[2].shape[1])
        on_done(key, result)
    ray_map(run_chunk, [(key, (c, e, s)) for key, c, e, s in tasks], address, done)


def run_sweep(spec: Spec, out: str, workers: int = 0, ray_address=False, progress: bool = True,
              n_boot: int = 1000, plots: bool = True) -> list:
    """Run every unfinished cell of ``spec`` into ``out``; returns the table rows."""
    version = code_version()
    cells_dir = Path(out) / 'cells'
    cells_dir.mkdir(parents=True, exist_ok=True)
    workers = workers or os.cpu_count() or 1
    keys = {cell_key(c, spec, version): c for c in spec.cells}
    todo = {k: c for k, c in keys.items() if not (cells_dir / k / 'cell.json').is_file()}
    per_cell_trials = len(spec.conditions) * spec.runs * spec.trials
    from tqdm import tqdm
    bar = tqdm(total=len(todo) * per_cell_trials, unit='trial', disable=not progress,
               desc=f'{len(todo)}/{len(keys)} cells to run', file=sys.stderr, dynamic_ncols=True,
               mininterval=0.5)
    parts: dict = {k: [] for k in todo}
    n_tasks: dict = {}
    tasks = []
    chunk = max(1, -(-spec.runs // 4))
    for key, cell in todo.items():
        settings = settings_of(cell, spec, chunk)
        mine = [(key, c, e, settings) for c, e in chunks(settings)]
        n_tasks[key] = len(mine)
        tasks += mine
    started = time.perf_counter()

    def done(key, result):
        parts[key].append(result)
        if len(parts[key]) == n_tasks[key]:
            _store_cell(cells_dir / key, keys[key], spec, parts.pop(key), version)
            bar.set_description(f'{len(keys) - len(parts)}/{len(keys)} cells')

    try:
        if tasks and ray_address is not False:
            _run_ray(tasks, ray_address, bar.update, done)
        elif tasks and workers <= 1:
            for key, c, e, s in tasks:
                done(key, run_chunk(c, e, s, bar.update))
        elif tasks:
            warm_up(settings_of(next(iter(todo.values())), spec, chunk))
            pool.pool_map(run_chunk, [(key, (c, e, s)) for key, c, e, s in tasks], workers,
                          done, bar.update)
    finally:
        bar.close()
    wall = time.perf_counter() - started
    rows = write_table(out, spec, keys, n_boot)
    if plots:
        plot_sweep(out, spec, keys, rows)
    steps, worker_seconds = _cost(cells_dir, keys)
    with open(Path(out) / 'sweep.json', 'w') as f:
        json.dump({'cells': len(keys), 'run_now': len(todo), 'wall_seconds': wall,
                   'runs': spec.runs, 'trials': spec.trials, 'seed': spec.seed,
                   'code_version': version,
                   # every cell, also those of earlier runs: what the whole study cost
                   'steps': steps, 'worker_seconds': worker_seconds,
                   'steps_per_worker_second': steps / worker_seconds if worker_seconds else 0.0,
                   'real_time_factor_per_worker':
                       steps * STEP_SECONDS / worker_seconds if worker_seconds else 0.0},
                  f, indent=1)
    return rows


def _cost(cells_dir: Path, keys) -> tuple:
    """(control steps, worker seconds) of the cells ``keys``: what the study cost."""
    steps = worker_seconds = 0
    for key in keys:
        meta = json.loads((cells_dir / key / 'cell.json').read_text())
        worker_seconds += meta['worker_seconds']
        if 'steps' not in meta:           # a cell stored before cells counted their steps
            meta['steps'] = sum(int(r['steps'].sum())
                                for r in load_records(str(cells_dir / key)).values())
        steps += meta['steps']
    return steps, worker_seconds


def _store_cell(path: Path, cell: Cell, spec: Spec, parts: list, version: str) -> None:
    records = {}
    for condition in spec.conditions:
        mine = sorted((e[0], r) for c, e, r, _ in parts if c == condition)
        records[condition] = np.concatenate([r for _, r in mine])
    path.mkdir(parents=True, exist_ok=True)
    tmp = path / 'records.tmp.npz'
    np.savez_compressed(tmp, **records)
    os.replace(tmp, path / 'records.npz')
    meta = {'name': cell.name, 'factor': cell.factor, 'value': cell.value,
            'changes': cell.changes, 'config': dict(cell.config), 'runs': spec.runs,
            'trials': spec.trials, 'seed': spec.seed, 'code_version': version,
            'worker_seconds': sum(p[3] for p in parts),
            'steps': int(sum(int(r['steps'].sum()) for r in records.values()))}
    (path / 'cell.json').write_text(json.dumps(meta, indent=1, default=str))   # last: the mark


# -- the table and the plots ------------------------------------------------------------------
TABLE_COLUMNS = ['cell', 'factor', 'value', 'changes', 'condition', 'runs', 'trials',
                 'reward_last_100', 'reward_last_100_low', 'reward_last_100_high',
                 'fails_as_in_the_paper'] + [
    f'{c}{s}' for c in TABLE_CLAIMS for s in ('', '_low', '_high', '_verdict')] + ['key']


def fails_as_in_the_paper(claims: dict) -> bool:
    """Does a cell show the paper's failure without macros (sec. V-B) while macros learn?

    Without macros the reward at 300 trials is well below the macro condition (C1's CI above
    0), still rising (N2's CI above 0) with about 50 actions per mating in the second half
    (N3 in its band), while with macros the reward converges to about 0.9 (M3 in its band).
    ``claims`` maps a claim's key to its row of the claims table.
    """
    def ok(key):
        return claims.get(key, {}).get('verdict') == claims_mod.REPRODUCES
    return ok('C1') and ok('N2') and ok('N3') and ok('M3')


def _cell_data(cells_dir: Path, key: str, spec: Spec) -> dict:
    records = load_records(str(cells_dir / key))
    return {c: results_mod.condition_data(c, list(range(spec.runs)), r)
            for c, r in records.items()}


def write_table(out: str, spec: Spec, keys: dict, n_boot: int) -> list:
    cells_dir = Path(out) / 'cells'
    rows = []
    for key, cell in keys.items():
        data = _cell_data(cells_dir, key, spec)
        table = claims_mod.evaluate(data, n_boot=n_boot, seed=spec.seed)
        failure = fails_as_in_the_paper({c['key']: c for c in table if c['key'] != 'S1'})
        for condition, d in data.items():
            last = d.reward[:, max(0, d.trials - 100):].mean(axis=1)
            m, lo, hi = claims_mod.t_interval(last)
            row = {'cell': cell.name, 'factor': cell.factor,
                   'value': '' if cell.value is None else cell.value,
                   'changes': json.dumps(cell.changes, sort_keys=True), 'condition': condition,
                   'runs': d.runs, 'trials': d.trials, 'reward_last_100': m,
                   'reward_last_100_low': lo, 'reward_last_100_high': hi,
                   'fails_as_in_the_paper': int(failure), 'key': key}
            for c in table:
                if c['key'] in TABLE_CLAIMS and c['condition'] in (condition, 'both'):
                    row[c['key']] = c['value']
                    row[c['key'] + '_low'] = c['ci_low']
                    row[c['key'] + '_high'] = c['ci_high']
                    row[c['key'] + '_verdict'] = c['verdict']
            rows.append(row)
    with open(Path(out) / 'table.csv', 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=TABLE_COLUMNS, restval='')
        writer.writeheader()
        writer.writerows(rows)
    return rows


def short_name(cell: str) -> str:
    """A cell's name for a plot: 'beta_max=10, loss_probability=0.03' (no section names)."""
    if cell.startswith('combination '):
        cell = cell[len('combination '):]
    return ', '.join(part.strip().split('.', 1)[-1] for part in cell.split(','))


def plot_sweep(out: str, spec: Spec, keys: dict, rows: list, n_curves: int = 4) -> list:
    """The forest plot of C1 and the Fig 3 curves of the most informative cells."""
    from . import plots as plots_mod
    plt = plots_mod._plt()
    c1 = [r for r in rows if r['condition'] == spec.conditions[0] and r.get('C1') is not None]
    if not c1:
        return []
    order = sorted(c1, key=lambda r: (r['factor'] or '~', str(r['value'])))
    fig, ax = plt.subplots(figsize=(8, 0.28 * len(order) + 1.5))
    y = np.arange(len(order))[::-1]
    vals = np.array([float(r['C1']) for r in order])
    lo = np.array([float(r['C1_low']) if r['C1_low'] is not None else np.nan for r in order])
    hi = np.array([float(r['C1_high']) if r['C1_high'] is not None else np.nan for r in order])
    colours = ['tab:red' if h < 0 else ('tab:green' if low > 0 else 'tab:grey')
               for low, h in zip(lo, hi)]
    ax.hlines(y, lo, hi, colors=colours, lw=1.5)
    ax.scatter(vals, y, c=colours, s=14, zorder=3)
    ax.axvline(0.0, color='k', lw=0.8)
    ax.set_yticks(y)
    ax.set_yticklabels([short_name(r['cell']) for r in order], fontsize=7)
    if np.nanmax(np.abs(np.r_[lo, hi, vals])) > 5.0:      # a few cells far out: symlog
        ax.set_xscale('symlog', linthresh=1.0)
    ax.set_xlabel('C1: reward per trial, macros - no macros, last 100 trials (95 % CI)')
    ax.set_title('Does learning with macros beat learning without?\n'
                 '(green: yes, red: no, grey: inconclusive)', fontsize=10)
    ax.grid(axis='x', alpha=0.3)
    fig.tight_layout()
    paths = [os.path.join(out, 'forest_c1.png')]
    fig.savefig(paths[0], dpi=110, bbox_inches='tight')
    plt.close(fig)
    # the most informative cells: the largest C1 either way
    by_c1 = sorted(c1, key=lambda r: float(r['C1']))
    chosen = {r['key']: r for r in by_c1[:n_curves // 2] + by_c1[-(n_curves // 2):]}
    cells_dir = Path(out) / 'cells'
    for key, r in chosen.items():
        data = _cell_data(cells_dir, key, spec)
        label = short_name(r['cell'])
        safe = ''.join(ch if ch.isalnum() or ch in '.-' else '_' for ch in label)
        path = os.path.join(out, f'fig3_{safe[:100]}.png')
        plots_mod.fig3_reward(data, path, title=label)
        paths.append(path)
    return paths


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog='sweep', description=__doc__.split('\n\n')[0])
    p.add_argument('spec', help='the sweep spec (YAML)')
    p.add_argument('--out', required=True, help='output folder (a rerun resumes it)')
    p.add_argument('--workers', type=int, default=0, help='local processes (default: all cores)')
    p.add_argument('--ray', nargs='?', const='', default=False, metavar='ADDRESS',
                   help='run the cells as Ray tasks (a local instance, or the cluster at ADDRESS)')
    p.add_argument('--bootstrap', type=int, default=1000, help='resamples of the claims CIs')
    p.add_argument('--no-plots', action='store_true')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    args = p.parse_args(argv)
    try:
        spec = read_spec(args.spec)
    except ValueError as err:
        print(f'sweep: {err}', file=sys.stderr)
        return 2
    print(f'sweep: {len(spec.cells)} cells x {len(spec.conditions)} conditions x {spec.runs} '
          f'experiments x {spec.trials} trials -> {args.out}', flush=True)
    t0 = time.perf_counter()
    rows = run_sweep(spec, args.out, args.workers, args.ray, not args.quiet, args.bootstrap,
                     not args.no_plots)
    print(f'sweep: {len(rows)} rows in {os.path.join(args.out, "table.csv")} '
          f'({time.perf_counter() - t0:.1f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
