#!/usr/bin/env python3
"""The colony study of docs/evolution.md: every run, its comparisons with 95 % CIs.

    source install/setup.bash
    python studies/evolution/study.py [--out runs/evolution] [--steps 200000] [--colonies 8]

Runs (``cr_study.evolve.evolve``, K colonies x N = 10 robots, 2 workers), each resumable:

* ``embodied``: genomes drawn at random, reproduction only by mating (the 2011 design);
* ``table2``: every agent Table II's meta-parameters, no shaping, threshold 0.5, no mutation:
  the hand-set baseline (it still mates and replaces agents, but the genes never change);
* ``table2_shaped``: the same with both shaping weights 1 (the random genomes' mean);
* ``centralized``: the same genes and learners, every dead agent replaced at once by the
  offspring of two tournament winners (fitness: captures + matings per hour of life);
* ``scarce`` and ``abundant``: embodied, with 0.25 and 1.5 packs per robot (polymorphism).

Then the mating task of the paper (``cr_sim.trial``, 300 trials) is run again with each
embodied colony's evolved meta-parameters (the mean genome of its live agents) against Table
II's, for the same experiments. Prints the Markdown tables of docs/evolution.md and writes
``study.json`` and the README figure (``docs/media/evolution.png``).
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import sys
import time

import numpy as np

#: name: (keys set, colonies, steps); None takes the command line's.
RUNS = {
    'embodied': ([], None, None),
    'table2': (['evolution.initial_genomes=table2', 'evolution.mutation_rate=0'], None, None),
    'table2_shaped': (['evolution.initial_genomes=table2_shaped', 'evolution.mutation_rate=0'],
                      None, None),
    'centralized': (['evolution.selection=centralized'], None, None),
    'scarce': (['colony.batteries_per_robot=0.25'], None, None),
    'abundant': (['colony.batteries_per_robot=1.5'], None, None),
    'large': (['colony.robots=50', 'colony.batteries_per_robot=1.5'], 4, 300000),
}
ROOT = Path(__file__).resolve().parents[2]


def t_ci(values):
    from cr_study.claims import t_interval
    return t_interval([v for v in values if v is not None and math.isfinite(v)])


def fmt(m, lo, hi, digits=3):
    if m is None or not math.isfinite(m):
        return '-'
    if lo is None or not math.isfinite(lo):
        return f'{m:.{digits}g}'
    return f'{m:.{digits}g} [{lo:.{digits}g}, {hi:.{digits}g}]'


def last_windows(summary_dir: Path, column: str, last: int = 5) -> list:
    """Per colony, the mean of ``column`` over its last ``last`` report windows."""
    import csv
    with open(summary_dir / 'generations.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    out = []
    for c in sorted({int(r['colony']) for r in rows}):
        v = [float(r[column]) for r in rows if int(r['colony']) == c and r[column] != ''][-last:]
        out.append(float(np.mean(v)) if v else math.nan)
    return out


def bimodality(x) -> float:
    """Sarle's bimodality coefficient (skew^2 + 1) / (kurtosis + 3 (n-1)^2 / ((n-2)(n-3))):
    above 5/9 (0.555) suggests two modes.
    """
    x = np.asarray(x, float)
    n = len(x)
    if n < 4 or x.std() == 0:
        return math.nan
    m = x - x.mean()
    s2 = (m ** 2).mean()
    g = (m ** 3).mean() / s2 ** 1.5
    k = (m ** 4).mean() / s2 ** 2 - 3.0
    return (g * g + 1.0) / (k + 3.0 * (n - 1) ** 2 / ((n - 2) * (n - 3)))


def mating_rerun(genomes: list, experiments: int, trials: int) -> dict:
    """The paper's mating task (with macros) with each genome's meta-parameters and with
    Table II's: the sender's mean reward over the last 100 trials, per experiment.
    """
    from cr_evolution.genome import learner_config, TABLE_II
    from cr_sim.config import defaults
    from cr_sim.trial import TrialBatch
    task = defaults().task()

    def reward(genes):
        learners = (learner_config(genes, 'sender'), learner_config(genes, 'receiver'))
        r = TrialBatch(task, learners, 0, list(range(experiments)), trials).run()
        return r['reward'][:, -100:, 0].mean(axis=1)

    evolved = [float(reward(g).mean()) for g in genomes]       # one value per colony
    table2 = [float(v) for v in reward(TABLE_II)]               # one value per experiment
    return {'evolved_per_colony': evolved, 'table2_per_experiment': table2}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--out', default=str(ROOT / 'runs' / 'evolution'))
    p.add_argument('--steps', type=int, default=200000)
    p.add_argument('--colonies', type=int, default=8)
    p.add_argument('--robots', type=int, default=10)
    p.add_argument('--workers', type=int, default=2)
    p.add_argument('--experiments', type=int, default=10, help='mating task re-run')
    p.add_argument('--trials', type=int, default=300, help='mating task re-run')
    args = p.parse_args(argv)
    from cr_evolution.config import load
    from cr_evolution.genome import GENE_NAMES
    from cr_study.evolve import evolve
    out = Path(args.out)
    summaries = {}
    t0 = time.perf_counter()
    for name, (sets, colonies, steps) in RUNS.items():
        config = load(sets=[f'colony.robots={args.robots}', 'evolution.report_steps=6000']
                      + sets)
        colonies = colonies or args.colonies
        steps = steps or args.steps
        print(f'== {name}: {colonies} x {config["colony.robots"]} robots x {steps} steps',
              flush=True)
        summaries[name] = evolve(config, 0, colonies, steps, str(out / name), args.workers,
                                 progress=False)
    wall = time.perf_counter() - t0
    result = {'sizes': vars(args), 'wall_seconds_colonies': wall, 'runs': {}}
    columns = ('population', 'energy', 'captures_per_robot_hour', 'matings_per_robot_hour',
               'generation', 'forage_fraction') + tuple(f'{g}_mean' for g in GENE_NAMES)
    for name in RUNS:
        result['runs'][name] = {c: last_windows(out / name, c) for c in columns}
        t = summaries[name]['totals']
        result['runs'][name]['extinct'] = sum(1 for x in t['population'] if x < 2)
        result['runs'][name]['refused'] = sum(t['rejected_genomes'])
    # polymorphism: the live agents' thresholds at the end, per run
    for name in RUNS:
        with np.load(out / name / 'genomes.npz') as z:
            th = [z[k][:, list(GENE_NAMES).index('mate_threshold')] for k in z.files
                  if k.startswith('colony_')]
        result['runs'][name]['within_sd'] = [float(x.std()) if len(x) else math.nan
                                             for x in th]
        result['runs'][name]['bimodality'] = [bimodality(x) for x in th]
        result['runs'][name]['thresholds'] = [sorted(np.round(x, 3).tolist()) for x in th]
    # the mating task with the evolved genes
    with np.load(out / 'embodied' / 'genomes.npz') as z:
        mean_genomes = [z[k].mean(axis=0) for k in z.files if k.startswith('colony_')
                        and len(z[k])]
    t1 = time.perf_counter()
    result['mating_task'] = mating_rerun(mean_genomes, args.experiments, args.trials)
    result['mating_task']['genomes'] = [g.tolist() for g in mean_genomes]
    result['wall_seconds_mating'] = time.perf_counter() - t1
    with open(out / 'study.json', 'w') as f:
        json.dump(result, f, indent=1)
    # the tables
    print(f'\ncolonies: {wall:.0f} s; mating re-run: {result["wall_seconds_mating"]:.0f} s')
    print('\n| run | population | energy | captures / robot-h | matings / robot-h | '
          'generation | time foraging | extinct |')
    print('|---|---|---|---|---|---|---|---|')
    for name in RUNS:
        r = result['runs'][name]
        cells = [fmt(*t_ci(r[c])) for c in columns[:6]]
        print(f'| {name} | ' + ' | '.join(cells) + f' | {r["extinct"]} |')
    print('\n| run | ' + ' | '.join(GENE_NAMES) + ' |')
    print('|---|' + '---|' * len(GENE_NAMES))
    for name in RUNS:
        r = result['runs'][name]
        print(f'| {name} | ' + ' | '.join(fmt(*t_ci(r[f'{g}_mean'])) for g in GENE_NAMES)
              + ' |')
    print('\n| run | within a colony: SD of mate_threshold | bimodality coefficient '
          '(colonies > 0.555) | between colonies: trackers (< 0.5) / foragers | '
          'bimodality coefficient of the colony means |')
    print('|---|---|---|---|---|')
    for name in RUNS:
        r = result['runs'][name]
        b = [x for x in r['bimodality'] if math.isfinite(x)]
        means = [m for m in r['mate_threshold_mean'] if math.isfinite(m)]
        print(f'| {name} | {fmt(*t_ci(r["within_sd"]))} | {sum(x > 5 / 9 for x in b)} of '
              f'{len(b)} | {sum(m < 0.5 for m in means)} / {sum(m >= 0.5 for m in means)} | '
              f'{fmt(bimodality(means), None, None)} |')
    m = result['mating_task']
    print(f'\nmating task, last 100 trials, sender reward: evolved (per colony) '
          f'{fmt(*t_ci(m["evolved_per_colony"]))}, Table II (per experiment) '
          f'{fmt(*t_ci(m["table2_per_experiment"]))}')
    # the README figure
    import csv
    from cr_study.plots import evolution
    with open(out / 'embodied' / 'generations.csv', newline='') as f:
        rows = [{k: (float(v) if v not in ('',) else None) for k, v in r.items()}
                for r in csv.DictReader(f)]
    for r in rows:
        r['colony'] = int(r['colony'])
        r['window'] = int(r['window'])
    media = ROOT / 'docs' / 'media'
    media.mkdir(exist_ok=True)
    evolution(rows, str(media / 'evolution.png'),
              title=f'embodied evolution: {args.colonies} colonies x {args.robots} robots '
                    '(grey), their mean (95 % band)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
