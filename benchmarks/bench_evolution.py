#!/usr/bin/env python3
"""The colony engine's speed (issue 19) and the mating engine's, old and new side by side.

    source install/setup.bash
    python benchmarks/bench_evolution.py              # the three parts, about 3 min
    python benchmarks/bench_evolution.py --pairs 40   # more old/new alternations

1. Microseconds per robot-step of the compiled colony engine (``cr_evolution``: world,
   vision, two learners per agent, IR, energy, evolution) in one process, for N = 2, 10 and
   100 robots per colony (K colonies so that each size runs about the same robot-steps;
   the best of ``--repeats``), the growth of the cost per robot-step from N = 10 to N = 100
   (1.0 = linear in N), and what the issue's goal, 10^8 robot-steps, takes on 2 workers.
2. The mating task's engine (``cr_sim.trial.TrialBatch``, 64 experiments x 20 trials) of
   today against commit 10cf708 (before the N-body world; its ``src/`` from ``git archive``,
   ``benchmarks/baseline.py``), each in its own live process, measured alternately
   ``--pairs`` times: microseconds per experiment-step (best and median) and the speed ratio
   today / 10cf708 (>= 0.95 wanted). The best of many alternations is robust to a machine
   that others load at the same time.
3. The colony engine of today against ``--colony-old`` (3eacc7e, before its stages were split
   so that a colony's world and its agents can run apart), the same way: microseconds per
   robot-step of 4 colonies x 10 robots x 10 000 steps.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
import statistics
import subprocess
import sys
import time

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import baseline  # noqa: E402,I100 (benchmarks/ is on sys.path from the line above)

#: The revision before the N-body world core (issue 19).
BEFORE_N_BODIES = '10cf708'
#: The colony engine before its stages were split for the graph (issue 20).
COLONY_BEFORE = '3eacc7e'

_MATING = """
import sys, time
from cr_learner.config import LearnerConfig
from cr_sim.trial import TaskConfig, TrialBatch
learners = (LearnerConfig(role='sender'), LearnerConfig(role='receiver'))
TrialBatch(TaskConfig(), learners, 0, [0], 2).run()
print('ready', flush=True)
for line in sys.stdin:
    b = TrialBatch(TaskConfig(), learners, 0, list(range(64)), 20)
    t0 = time.perf_counter()
    r = b.run()
    print((time.perf_counter() - t0) / int(r['steps'].sum()) * 1e6, flush=True)
"""


_COLONY = """
import sys, time
from cr_evolution.colony import ColonyBatch
from cr_evolution.config import load
config = load(sets=['colony.robots=10', 'evolution.report_steps=1000'])
ColonyBatch(config, 0, [0], 1000).run()
print('ready', flush=True)
for line in sys.stdin:
    b = ColonyBatch(config, 0, list(range(4)), 10000)
    t0 = time.perf_counter()
    b.run(chunk=10000)
    print((time.perf_counter() - t0) / (4 * 10 * 10000) * 1e6, flush=True)
"""


class Engine:
    """A process holding one revision's engine (``rev``; None: today's), measuring on demand
    (``code``: :data:`_MATING` or :data:`_COLONY`).
    """

    def __init__(self, rev, code: str = _MATING):
        env = baseline.env(rev) if rev else dict(os.environ)
        self.p = subprocess.Popen([sys.executable, '-c', code], env=env, text=True,
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        if self.p.stdout.readline().strip() != 'ready':
            raise RuntimeError('the engine did not start')

    def measure(self) -> float:
        """Microseconds per experiment-step of one batch of 64 x 20 trials (or per
        robot-step of 4 colonies x 10 robots x 10 000 steps).
        """
        self.p.stdin.write('go\n')
        self.p.stdin.flush()
        return float(self.p.stdout.readline())

    def close(self) -> None:
        self.p.stdin.close()
        self.p.wait()


def colony_step_us(robots: int, robot_steps: int, repeats: int) -> tuple:
    """(best microseconds per robot-step, live fraction) of the colony engine at N robots."""
    from cr_evolution.colony import ColonyBatch
    from cr_evolution.config import load
    config = load(sets=[f'colony.robots={robots}', 'evolution.report_steps=1000'])
    steps = 10000
    colonies = max(1, robot_steps // (robots * steps))
    ColonyBatch(config, 0, [0], 1000).run()          # load the compiled kernels
    best = None
    for _ in range(repeats):
        b = ColonyBatch(config, 0, list(range(colonies)), steps)
        t0 = time.perf_counter()
        b.run(chunk=steps)
        us = (time.perf_counter() - t0) / (colonies * robots * steps) * 1e6
        best = us if best is None else min(best, us)
    alive = float(b.RI[..., 0].mean())
    return best, alive, colonies, steps


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--pairs', type=int, default=15, help='old/new alternations (part 2)')
    p.add_argument('--repeats', type=int, default=3, help='repeats per colony size (part 1)')
    p.add_argument('--robot-steps', type=int, default=2_000_000,
                   help='robot-steps per colony size (part 1)')
    p.add_argument('--skip-old', action='store_true', help='part 1 only')
    p.add_argument('--colony-old', default=COLONY_BEFORE, metavar='REV',
                   help=f'the colony engine to compare with in part 3 ({COLONY_BEFORE})')
    args = p.parse_args(argv)
    print('== 1. colony engine, one process: microseconds per robot-step')
    print('     N   colonies x steps   us/robot-step   live at the end')
    costs = {}
    for n in (2, 10, 100):
        us, alive, k, steps = colony_step_us(n, args.robot_steps, args.repeats)
        costs[n] = us
        print(f'  {n:4d}   {k:8d} x {steps:5d}   {us:13.2f}   {alive:6.0%}')
    print(f'  growth of the cost per robot-step from N = 10 to 100: '
          f'{costs[100] / costs[10]:.2f} (1.0 = linear in N; goal <= 6 us per robot-step)')
    worst = max(costs.values())
    print(f'  10^8 robot-steps at the slowest size: {worst * 1e8 / 1e6 / 60:.1f} min in one '
          f'process, {worst * 1e8 / 1e6 / 60 / 2:.1f} min on 2 workers (goal <= 10 min)')
    if args.skip_old:
        return 0
    print(f'\n== 2. mating engine, 64 experiments x 20 trials: today vs {BEFORE_N_BODIES}, '
          f'{args.pairs} alternations in two live processes')
    side_by_side(BEFORE_N_BODIES, _MATING, args.pairs, 'us per experiment-step')
    print(f'\n== 3. colony engine, 4 colonies x 10 robots x 10 000 steps: today vs '
          f'{args.colony_old}, {args.pairs} alternations in two live processes')
    side_by_side(args.colony_old, _COLONY, args.pairs, 'us per robot-step')
    return 0


def side_by_side(rev: str, code: str, pairs: int, unit: str) -> None:
    """Today's engine and ``rev``'s, measured in turn ``pairs`` times; best, median, ratio."""
    old, new = Engine(rev, code), Engine(None, code)
    times = {'old': [], 'new': []}
    try:
        for _ in range(pairs):
            times['old'].append(old.measure())
            times['new'].append(new.measure())
    finally:
        old.close()
        new.close()
    ratios = [o / n for o, n in zip(times['old'], times['new'])]
    print(f'  {rev}: best {min(times["old"]):.3f}, median '
          f'{statistics.median(times["old"]):.3f} {unit}')
    print(f'  today:   best {min(times["new"]):.3f}, median '
          f'{statistics.median(times["new"]):.3f} {unit}')
    print(f'  speed today / {rev}: {min(times["old"]) / min(times["new"]):.3f} '
          f'(best against best), median of the pairs {statistics.median(ratios):.3f} '
          f'(goal >= 0.95)')


if __name__ == '__main__':
    sys.exit(main())
