#!/usr/bin/env python3
"""Lockstep steps per second of a colony's graph (cr_colony: colony_sim and N colony_agent
processes over DDS) for N robots, beside the array engine's colony of the same seed.

For each N: ``--repeats`` runs of ``--steps`` steps; the graph's rate is the steps over the
wall time from the simulator's first step to its last (its log's "the colony starts" and
"steps done" lines: start-up and shutdown excluded), the engine's the same steps of one
colony in this process (compiled once before). Medians; the cost per robot-step of each, and
the CPU time the graph's processes took per step, start-up included (getrusage of the
children: on 2 cores a step cannot take less wall time than half of it).

    source install/setup.bash
    python benchmarks/bench_colony_graph.py [--robots 2 4 8] [--steps 2000] [--repeats 2]
        [--check] [--load] [--composed]

``--check`` compares every run's world and agents with the array engine's (the arrays of
the world, each agent's id, genome and weights): the count of identical runs is printed.
``--load`` keeps every core busy meanwhile (a spinning process per core). ``--composed``
also runs each N with every node in one process (cr_bringup.container), side by side.
"""
import argparse
from pathlib import Path
import re
import resource
import statistics
import sys
import tempfile
import time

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
    config = load(sets=[f'colony.robots={robots}'])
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
    args = parser.parse_args()
    spinners = []
    if args.load:
        import multiprocessing
        import os
        spinners = [multiprocessing.Process(target=_spin, daemon=True)
                    for _ in range(os.cpu_count())]
        for proc in spinners:
            proc.start()
    from cr_common.processes import claim_domain_id
    _domain, _lock = claim_domain_id()
    rows, same, runs = [], 0, 0
    with tempfile.TemporaryDirectory() as d:
        for n in args.robots:
            batch, engine_rate = engine_run(n, args.steps, args.seed)
            for composed in (False, True) if args.composed else (False,):
                mode = 'composed' if composed else 'separate'
                graph, cpu = [], []
                for k in range(args.repeats):
                    run_dir = Path(d) / f'n{n}_{mode}_{k}'
                    run_dir.mkdir()
                    rate, ms = graph_rate(n, args.steps, args.seed, run_dir, composed)
                    graph.append(rate)
                    cpu.append(ms)
                    check = ''
                    if args.check:
                        runs += 1
                        ok = identical(run_dir, batch, n)
                        same += ok
                        check = (', identical to the engine' if ok
                                 else ', DIFFERS from the engine')
                    print(f'N = {n}, {mode}, run {k}: graph {rate:.1f} steps/s, {ms:.2f} ms '
                          f'CPU per step{check}', flush=True)
                rows.append((n, mode, statistics.median(graph), statistics.median(cpu),
                             engine_rate))
    for proc in spinners:
        proc.terminate()
    print(f'\ncolony lockstep, {args.steps} steps, median of {args.repeats} runs '
          '(separate: N + 1 processes, colony_sim and one colony_agent per robot; composed: '
          'all in one):')
    print(f'{"N":>4} {"processes":>9} {"graph steps/s":>14} {"us/robot-step":>14} '
          f'{"CPU ms/step":>12} {"engine steps/s":>15} {"engine / graph":>15}')
    for n, mode, g, c, e in rows:
        print(f'{n:>4} {mode:>9} {g:>14.1f} {1e6 / (g * n):>14.1f} {c:>12.2f} {e:>15.0f} '
              f'{e / g:>15.0f}')
    if args.check:
        busy = ' (every core busy)' if args.load else ''
        print(f'graph == array engine: {same} of {runs} runs identical{busy}')
    return 0 if same == runs else 1


def _spin() -> None:
    while True:
        pass


if __name__ == '__main__':
    sys.exit(main())
