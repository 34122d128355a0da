#!/usr/bin/env python3
"""Lockstep steps per second of a colony's graph (cr_colony: colony_sim and, per robot, its
vision, colony_agent, wheels and colony_ir_link over DDS) for N robots, beside the array
engine's colony of the same seed and, with ``--before REV``, the graph of an earlier revision
in the same run (default 6b0758c^: one colony_agent process per robot, which got its view
computed by the simulator, and exchanged genomes itself).

For each N: ``--repeats`` runs of ``--steps`` steps; the graph's rate is the steps over the
wall time from the simulator's first step to its last (its log's "the colony starts" and
"steps done" lines: start-up and shutdown excluded), the engine's the same steps of one
colony in this process (compiled once before). Medians; the cost per robot-step of each, and
the CPU time the graph's processes took per step, start-up included (getrusage of the
children: on 2 cores a step cannot take less wall time than half of it).

    source install/setup.bash
    python benchmarks/bench_colony_graph.py [--robots 2 4 8] [--steps 2000] [--repeats 2]
        [--check] [--load] [--composed] [--before REV]

``--check`` compares every run's world and agents with the array engine's (the arrays of
the world, each agent's id, genome and weights): the count of identical runs is printed.
``--load`` keeps every core busy meanwhile (a spinning process per core). ``--composed``
also runs each N with every node in one process (cr_bringup.container), side by side.
``--before REV`` runs each N and mode of that revision too (its tree built once under /tmp,
benchmarks/baseline.py), interleaved with this tree's, and prints the ratio.
"""
import argparse
import json
from pathlib import Path
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import baseline

LINE = re.compile(r'\[(\d+\.\d+)\] \[colony_sim\]: (every agent is there|\d+ steps done)')


def graph_rate(robots: int, steps: int, seed: int, run_dir: Path,
               composed: bool = False) -> tuple[float, float]:
    """Steps/s of the run's stepping, and its processes' CPU ms per step."""
    from cr_bringup.colony_graph import colony_nodes, run_colony
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    run_colony(colony_nodes(robots, seed, steps, run_dir), run_dir, timeout=1800,
               composed=composed)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    log = 'container.log' if composed else 'colony_sim.log'
    stamps = [float(m[1]) for m in LINE.finditer((run_dir / 'logs' / log).read_text())]
    if len(stamps) != 2:
        raise RuntimeError(f'the simulator log of {run_dir} lacks its start or end line')
    return steps / (stamps[1] - stamps[0]), 1e3 * cpu / steps


def engine_run(robots: int, steps: int, seed: int):
    """The array engine's colony 0 of ``seed`` and its steps per second."""
    from cr_evolution.colony import ColonyBatch
    from cr_evolution.config import load
    config = load(sets=['colony.pack_bearing=blob', f'colony.robots={robots}'])  # the graph's
    ColonyBatch(config, seed, [0], 10).run(chunk=10)          # compiled before the clock
    start = time.perf_counter()
    batch = ColonyBatch(config, seed, [0], steps).run(chunk=steps)
    return batch, steps / (time.perf_counter() - start)


def identical(run_dir: Path, batch, robots: int) -> bool:
    """The run's world and agents are the array engine's, bit for bit."""
    import numpy as np
    from cr_evolution import engine
    world = np.load(run_dir / 'world.npz')
    same = all(np.array_equal(world[name], getattr(batch, name), equal_nan=True)
               for name in ('poses', 'commands', 'batteries', 'placements', 'RI', 'CI', 'CF',
                            'genomes', 'reports'))
    for i in range(robots):
        agent = np.load(run_dir / f'cr{i + 1}_agent.npz')
        same = same and np.array_equal(agent['genome'], batch.genomes[0, i]) and all(
            np.array_equal(agent['theta'][m],
                           batch.bank.theta[engine.learner_index(0, i, m, robots)])
            for m in (engine.FORAGE, engine.MATE))
    return bool(same)


def run_in(tree: Path, robots: int, steps: int, seed: int, run_dir: Path,
           composed: bool) -> tuple[float, float]:
    """:func:`graph_rate` in the workspace ``tree`` (an earlier revision's)."""
    command = [sys.executable, str(Path(__file__).resolve()), '--worker', str(run_dir),
               '--robots', str(robots), '--steps', str(steps), '--seed', str(seed)] + \
        ['--composed'] * composed
    out = subprocess.run(baseline.sourced(tree, command), capture_output=True, text=True,
                         cwd=tree, timeout=3600)
    if out.returncode != 0:
        raise RuntimeError(f'a run in {tree} failed:\n{out.stdout[-2000:]}{out.stderr[-3000:]}')
    rate, ms = json.loads(out.stdout.strip().splitlines()[-1])
    return rate, ms


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--robots', type=int, nargs='+', default=[2, 4, 8])
    parser.add_argument('--steps', type=int, default=2000)
    parser.add_argument('--repeats', type=int, default=2)
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--check', action='store_true', help="compare with the engine's run")
    parser.add_argument('--load', action='store_true', help='every core busy meanwhile')
    parser.add_argument('--composed', action='store_true',
                        help='also each N with every node in one process')
    parser.add_argument('--before', default=None, nargs='?', const='6b0758c^',
                        help='an earlier revision to run side by side (default 6b0758c^)')
    parser.add_argument('--worker', default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(graph_rate(args.robots[0], args.steps, args.seed, Path(args.worker),
                                    args.composed)))
        return 0
    spinners = []
    if args.load:
        import multiprocessing
        import os
        spinners = [multiprocessing.Process(target=_spin, daemon=True)
                    for _ in range(os.cpu_count())]
        for proc in spinners:
            proc.start()
    from cr_common.processes import claim_domain_id
    _domain, _lock = claim_domain_id()    # the workers inherit the domain
    old = baseline.workspace(args.before) if args.before else None
    trees = ['this tree'] + ([args.before] if args.before else [])
    rows, same, runs = {}, 0, 0
    with tempfile.TemporaryDirectory() as d:
        for n in args.robots:
            batch, engine_rate = engine_run(n, args.steps, args.seed)
            for composed in (False, True) if args.composed else (False,):
                mode = 'composed' if composed else 'separate'
                rates = {tree: ([], []) for tree in trees}
                for k in range(args.repeats):
                    for tree in trees:
                        run_dir = Path(d) / (f'n{n}_{mode}_{k}'
                                             + ('' if tree == 'this tree' else '_before'))
                        run_dir.mkdir()
                        if tree == 'this tree':
                            rate, ms = graph_rate(n, args.steps, args.seed, run_dir, composed)
                        else:
                            rate, ms = run_in(old, n, args.steps, args.seed, run_dir, composed)
                        rates[tree][0].append(rate)
                        rates[tree][1].append(ms)
                        check = ''
                        if args.check and tree == 'this tree':
                            runs += 1
                            ok = identical(run_dir, batch, n)
                            same += ok
                            check = (', identical to the engine' if ok
                                     else ', DIFFERS from the engine')
                        print(f'N = {n}, {mode}, {tree}, run {k}: graph {rate:.1f} steps/s, '
                              f'{ms:.2f} ms CPU per step{check}', flush=True)
                for tree in trees:
                    rows[n, mode, tree] = (statistics.median(rates[tree][0]),
                                           statistics.median(rates[tree][1]), engine_rate)
    for proc in spinners:
        proc.terminate()
    print(f'\ncolony lockstep, {args.steps} steps, median of {args.repeats} runs (this tree, '
          'separate: 4N + 1 processes, colony_sim and per robot vision, colony_agent, wheels, '
          'colony_ir_link; composed: all in one)'
          + (f'; {args.before}: N + 1 processes, colony_sim and a colony_agent per robot'
             if args.before else '') + ':')
    print(f'{"N":>4} {"mode":>9} {"tree":>10} {"graph steps/s":>14} {"us/robot-step":>14} '
          f'{"CPU ms/step":>12} {"engine steps/s":>15} {"engine / graph":>15}'
          + (f' {"this / before":>14}' if args.before else ''))
    for (n, mode, tree), (g, c, e) in rows.items():
        line = (f'{n:>4} {mode:>9} {tree[:10]:>10} {g:>14.1f} {1e6 / (g * n):>14.1f} '
                f'{c:>12.2f} {e:>15.0f} {e / g:>15.0f}')
        if args.before and tree == 'this tree':
            line += f' {g / rows[n, mode, args.before][0]:>13.2f}x'
        print(line)
    if args.check:
        busy = ' (every core busy)' if args.load else ''
        print(f'graph == array engine: {same} of {runs} runs identical{busy}')
    return 0 if same == runs else 1


def _spin() -> None:
    while True:
        pass


if __name__ == '__main__':
    sys.exit(main())
