"""evolve: K colonies x N robots of embodied evolution, locally or on a Ray cluster, resumable.

    python -m cr_study.evolve --colonies K --robots N --steps S [--config FILE]
        [--set KEY=VALUE] [--seed SEED] [--out DIR] [--workers W] [--ray [ADDRESS]]

The colonies are cut into chunks (``--chunk`` colonies, one ``cr_evolution.colony.
ColonyBatch`` each), run by ``--workers`` processes or, with ``--ray``, as Ray tasks through
the sweep's machinery (``cr_study.sweep.ray_map``). Colony ``k`` draws from the streams of
(seed, k) only, so its history is the same whatever the chunks, workers or machines.

Resumable: every chunk saves its state (``DIR/state/<chunk>.npz``) every ``--checkpoint``
steps and when it ends; a rerun with the same configuration goes on from there (a finished
chunk is not run again). A tqdm bar counts colony-steps.

Outputs in DIR (``cr_study.results.write_generations``): ``generations.csv`` (per colony and
report window: population, energy, captures and matings per robot-hour, births, deaths,
refused genomes, generation, time foraging, mean and SD of every gene), ``summary.json``
(the last windows over the colonies with 95 % CIs), ``genomes.npz`` (the live agents'
genomes at the end, per colony) and ``evolution.png``.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import sys
import time
from typing import Optional, Sequence

from cr_evolution.colony import ColonyBatch
from cr_evolution.config import load
from cr_evolution.genome import GENE_NAMES
import numpy as np

from . import pool
from . import results as results_mod


def run_colonies(config, seed: int, colonies: list, steps: int, state: Optional[str],
                 checkpoint: int = 20000, on_steps=None) -> dict:
    """One task: ``colonies`` as one ColonyBatch, resumed from ``state`` when it holds its
    state; the rows, totals and live genomes.
    """
    t0 = time.perf_counter()
    on_steps = on_steps or pool.progress()
    batch = ColonyBatch(config, seed, colonies, steps)
    resumed = state is not None and batch.load(state)
    resumed_from = batch.step
    if resumed and on_steps is not None:
        on_steps(batch.step * len(colonies))
    last = [batch.step]

    def save(b):
        if state is not None and (b.step - last[0] >= checkpoint or b.done):
            b.save(state)
            last[0] = b.step
    batch.run(on_steps, chunk=min(2000, checkpoint), on_chunk=save)
    return {'colonies': colonies, 'rows': batch.rows(), 'totals': batch.totals(),
            'genomes': batch.living_genomes(), 'wall_seconds': time.perf_counter() - t0,
            'resumed_from': resumed_from}


def evolve(config, seed: int, colonies: int, steps: int, out: str, workers: int = 2,
           chunk: int = 0, ray_address=False, progress: bool = True, plots: bool = True,
           checkpoint: int = 20000) -> dict:
    """Run every colony into ``out``; returns the summary."""
    from tqdm import tqdm
    ids = list(range(colonies))
    size = chunk or -(-colonies // max(1, workers))
    parts = [ids[i:i + size] for i in range(0, colonies, size)]
    (Path(out) / 'state').mkdir(parents=True, exist_ok=True)
    tasks = [(config, seed, p, steps, str(Path(out) / 'state' / f'{p[0]}-{p[-1]}.npz'),
              checkpoint) for p in parts]
    bar = tqdm(total=colonies * steps, unit='step', unit_scale=True, desc='colony-steps',
               disable=not progress, file=sys.stderr, dynamic_ncols=True, mininterval=0.5)
    done = []
    t0 = time.perf_counter()
    try:
        if ray_address is not False:
            from .sweep import ray_map
            ray_map(run_colonies, [(i, t) for i, t in enumerate(tasks)], ray_address,
                    lambda key, r: (done.append(r), bar.update(len(r['colonies']) * steps)))
        elif workers <= 1 or len(tasks) == 1:
            for t in tasks:
                done.append(run_colonies(*t, on_steps=bar.update))
        else:
            ColonyBatch(config, seed, [0], 1).run()          # compile once, before forking
            pool.pool_map(run_colonies, list(enumerate(tasks)), workers,
                          lambda _, result: done.append(result), bar.update)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    done.sort(key=lambda r: r['colonies'][0])
    rows = [row for r in done for row in r['rows']]
    totals = {}
    for r in done:
        for key, values in r['totals'].items():
            totals.setdefault(key, []).extend(values)
    genomes = {f'colony_{c}': g for r in done for c, g in zip(r['colonies'], r['genomes'])}
    np.savez(Path(out) / 'genomes.npz', genes=np.array(GENE_NAMES), **genomes)
    n = config['colony.robots']
    run = {'kind': 'evolve', 'seed': seed, 'colonies': colonies, 'robots': n, 'steps': steps,
           'config': config.to_dict(), 'robot_hours': colonies * n * steps * 0.2 / 3600}
    perf = {'wall_seconds': wall, 'robot_steps': colonies * n * steps,
            'us_per_robot_step_per_worker': wall * max(1, min(workers, len(tasks))) * 1e6 / (
                colonies * n * steps)}
    return results_mod.write_generations(out, rows, run, plots=plots,
                                         extra={'totals': totals, 'performance': perf})


def report(summary: dict) -> str:
    """The last windows' statistics over the colonies, as a table."""
    final = summary['final']
    lines = [f"{summary['run']['colonies']} colonies x {summary['run']['robots']} robots x "
             f"{summary['run']['steps']} steps ({summary['run']['robot_hours']:.1f} robot-hours)"
             f" in {summary['performance']['wall_seconds']:.1f} s",
             'last 3 report windows, mean over colonies [95 % CI]:']
    for key in ('population', 'energy', 'captures_per_robot_hour', 'matings_per_robot_hour',
                'generation', 'forage_fraction') + tuple(f'{g}_mean' for g in GENE_NAMES):
        v = final[key]
        if v['mean'] is None:
            lines.append(f'  {key:26s} -')
            continue
        lo, hi = v['ci95']
        ci = '' if lo is None else f' [{lo:.3g}, {hi:.3g}]'
        lines.append(f"  {key:26s} {v['mean']:.3g}{ci}")
    t = summary['totals']
    lines.append(f"totals: births {sum(t['births'])}, deaths {sum(t['deaths'])}, captures "
                 f"{sum(t['captures'])}, matings {sum(t['matings'])}, refused genomes "
                 f"{sum(t['rejected_genomes'])}, extinct colonies "
                 f"{sum(1 for p in t['population'] if p < 2)}")
    return '\n'.join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog='evolve', description=__doc__.split('\n')[0])
    p.add_argument('--colonies', type=int, required=True, help='K colonies')
    p.add_argument('--robots', type=int, required=True, help='N robots per colony (2..200)')
    p.add_argument('--steps', type=int, required=True, help='control steps (200 ms) per colony')
    p.add_argument('--config', help='a configuration file (cr_evolution.config)')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--out', help='output folder (a rerun resumes it); default runs/<name>')
    p.add_argument('--workers', type=int, default=2)
    p.add_argument('--chunk', type=int, default=0, help='colonies per task (0: even split)')
    p.add_argument('--checkpoint', type=int, default=20000, help='steps between checkpoints')
    p.add_argument('--ray', nargs='?', const='', default=False, metavar='ADDRESS',
                   help='run the chunks as Ray tasks (a local instance or the cluster at ADDRESS)')
    p.add_argument('--no-plots', action='store_true')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    args = p.parse_args(argv)
    try:
        if args.colonies < 1:
            raise ValueError(f'--colonies must be >= 1, got {args.colonies}')
        if args.steps < 1:
            raise ValueError(f'--steps must be >= 1, got {args.steps}')
        config = load(args.config, args.set + [f'colony.robots={args.robots}'])
        report_steps = config['evolution.report_steps']
        if args.steps < report_steps:
            raise ValueError(f'--steps {args.steps} is shorter than one report window '
                             f'(evolution.report_steps = {report_steps})')
    except ValueError as err:
        print(f'evolve: {err}', file=sys.stderr)
        return 2
    out = args.out or os.path.join('runs', results_mod.run_name(
        'evolve', [config['evolution.selection'], f'N{args.robots}'], args.seed))
    summary = evolve(config, args.seed, args.colonies, args.steps, out, args.workers,
                     args.chunk, args.ray, not args.quiet, not args.no_plots, args.checkpoint)
    print(report(summary))
    print(f'evolve: {out}/generations.csv, summary.json, genomes.npz'
          f'{", evolution.png" if not args.no_plots else ""}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
