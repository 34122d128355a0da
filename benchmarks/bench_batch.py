#!/usr/bin/env python3
"""The batch engine's figures (issue 9): world time per wall second, old and new side by side.

    source install/setup.bash
    python benchmarks/bench_batch.py                 # everything below, ~6 min
    python benchmarks/bench_batch.py --skip-old      # the new engine only

1. The full reproduction, 2 conditions x 50 experiments x 300 trials, as a user runs it
   (``python -m cr_study.reproduce``, 2 workers), for the engine of today and the engine
   before the array core (``benchmarks/baseline.py``), alternated ``--pairs`` times: world
   time (control steps x 0.2 s) per wall second of the engine, the ratio new / old per pair,
   the whole command's wall time and its peak RSS (the largest process; the engine's workers
   are forked, so this is per process).
2. Cost per experiment-step of the compiled trial procedure at K = 1, 64 and 1024
   experiments in one batch (one process), and of the learner node's step (``Agent.step``,
   K = 1), in microseconds.
3. The ceiling of a numpy formulation (no JIT): one vectorized Sarsa(lambda) learner step over
   K learners, primitives only, no options, no world and no vision -- a lower bound of any
   numpy engine's step -- and what it implies for the full reproduction, whose longest
   experiment takes tens of thousands of steps that no batching can split.
4. The claims tables of both engines for the same 50 experiments, side by side.

Compile time: the first process on a machine compiles the kernels (numba, cached on disk);
``--cold`` clears the cache first so that the figure includes the compilation.
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import baseline  # noqa: E402,I100 (benchmarks/ is on sys.path from the line above)

STEP_SECONDS = 0.2


def reproduce(old: bool, out: Path) -> dict:
    """One full reproduction in a fresh process; engine wall, command wall, peak RSS."""
    module = 'cr_sim.reproduce' if old else 'cr_study.reproduce'
    env = baseline.env() if old else dict(os.environ, MPLBACKEND='Agg')
    cmd = ['/usr/bin/time', '-f', '%M', sys.executable, '-m', module, '--runs', '50',
           '--trials', '300', '--out', str(out), '--quiet', '--no-plots']
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise RuntimeError(f'{module} failed:\n{p.stderr[-3000:]}')
    summary = json.loads((out / 'summary.json').read_text())
    perf = summary['performance']
    engine = perf['wall_seconds']
    steps = perf['control_steps']
    return {'engine_s': engine, 'command_s': wall, 'steps': steps,
            'world_per_wall': steps * STEP_SECONDS / engine,
            'peak_rss_mib': int(p.stderr.strip().splitlines()[-1]) / 1024,
            'claims': summary['claims']}


def per_step_costs() -> dict:
    from cr_learner.config import LearnerConfig
    from cr_sim.trial import TaskConfig, TrialBatch
    learners = (LearnerConfig(role='sender'), LearnerConfig(role='receiver'))
    TrialBatch(TaskConfig(), learners, 0, [0], 2).run()        # load the compiled kernels
    out = {}
    for k, trials in ((1, 100), (64, 30), (1024, 8)):
        best = None
        for _ in range(3):
            b = TrialBatch(TaskConfig(), learners, 0, list(range(k)), trials)
            t0 = time.perf_counter()
            r = b.run()
            dt = time.perf_counter() - t0
            us = dt / int(r['steps'].sum()) * 1e6
            best = us if best is None else min(best, us)
        out[k] = best
    return out


def learner_node_step() -> float:
    """Median of 5 x 20000 steps of Agent.step on a stream of random visible states."""
    from cr_common.observation import Feature, VisualState
    from cr_learner.agent import Agent
    from cr_learner.config import LearnerConfig
    rng = np.random.default_rng(0)
    states = [VisualState(Feature.FACE if rng.random() < 0.6 else Feature.LED,
                          float(rng.random()), float(rng.random())) for _ in range(20000)]
    agent = Agent(LearnerConfig(), seed=1)
    agent.step(states[0])
    runs = []
    for _ in range(5):
        t0 = time.perf_counter()
        for s in states:
            agent.step(s)
        runs.append((time.perf_counter() - t0) / len(states) * 1e6)
    return statistics.median(runs)


def numpy_ceiling(k: int, steps: int = 2000) -> float:
    """Microseconds per batch step of a vectorized numpy learner step over k learners (a lower
    bound).
    """
    rng = np.random.default_rng(0)
    centres = np.array([(a, s) for a in (0, 0.5, 1) for s in (0, 0.5, 1)])
    neg = -1.0 / (2 * 0.25 ** 2)
    theta = np.zeros((k, 18, 9))
    traces = np.zeros((k, 18, 9))
    visits = np.zeros((k, 2, 5, 5), dtype=np.int64)
    prev_phi = np.zeros((k, 18))
    prev_a = np.zeros(k, dtype=np.int64)
    rows = np.arange(k)
    states = rng.random((steps, k, 2))
    blocks = rng.integers(0, 2, (steps, k))
    draws = rng.random((steps, k))
    t0 = time.perf_counter()
    for t in range(steps):
        s, block, u = states[t], blocks[t], draws[t]
        d2 = ((s[:, None, :] - centres[None]) ** 2).sum(axis=2)            # eq 2
        g = np.exp(d2 * neg)
        phi9 = g / g.sum(axis=1, keepdims=True)
        phi = np.zeros((k, 18))
        phi[rows[:, None], block[:, None] * 9 + np.arange(9)] = phi9
        q = np.einsum('kf,kfa->ka', phi, theta)                              # eq 1
        cell = np.minimum((s * 5).astype(np.int64), 4)
        n = visits[rows, block, cell[:, 0], cell[:, 1]]
        visits[rows, block, cell[:, 0], cell[:, 1]] = n + 1
        beta = np.minimum(1.0 + 0.05 * n, 100.0)                             # eq 7
        w = np.exp(beta[:, None] * (q - q.max(axis=1, keepdims=True)))       # eq 6
        c = np.cumsum(w, axis=1)
        a = np.minimum((c < (u * c[:, -1])[:, None]).sum(axis=1), 8)
        q_prev = np.einsum('kf,kf->k', prev_phi, theta[rows, :, prev_a])
        delta = 0.95 * q[rows, a] - q_prev                                   # eq 4
        theta += (0.125 * delta)[:, None, None] * traces                    # eq 3
        traces *= 0.95 * 0.4                                                 # eq 5
        traces[rows, :, a] += phi
        prev_phi, prev_a = phi, a
    return (time.perf_counter() - t0) / steps * 1e6


def longest_experiment(out: Path) -> int:
    import csv
    totals = {}
    with open(out / 'trials.csv', newline='') as f:
        for r in csv.DictReader(f):
            key = (r['condition'], r['experiment'])
            totals[key] = totals.get(key, 0) + int(r['steps'])
    return max(totals.values())


def claims_side_by_side(old: list, new: list) -> str:
    def cell(c):
        if c['value'] is None:
            return '-'
        lo, hi = c['ci_low'], c['ci_high']
        ci = '' if lo is None else f' [{lo:.3g}, {hi:.3g}]'
        return f"{c['value']:.3g}{ci}"

    def overlap(a, b):
        if None in (a['ci_low'], a['ci_high'], b['ci_low'], b['ci_high']):
            return '?'
        return 'yes' if a['ci_low'] <= b['ci_high'] and b['ci_low'] <= a['ci_high'] else 'NO'

    rows = [('claim', 'condition', 'before the array core', 'verdict', 'today', 'verdict',
             'CIs overlap')]
    for a, b in zip(old, new):
        rows.append((a['key'], a['condition'], cell(a), a['verdict'], cell(b), b['verdict'],
                     overlap(a, b)))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return '\n'.join('  '.join(v.ljust(w) for v, w in zip(r, widths)) for r in rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--pairs', type=int, default=1, help='old/new alternations of the full run')
    p.add_argument('--skip-old', action='store_true', help='only the engine of today')
    p.add_argument('--cold', action='store_true', help='clear the compiled-kernel cache first')
    args = p.parse_args(argv)
    if args.cold:
        for cache in Path(__file__).resolve().parents[1].glob('src/*/*/__pycache__/*.nbi'):
            cache.unlink()
    work = Path(tempfile.mkdtemp(prefix='bench_batch_'))
    print('== 1. full reproduction, 2 x 50 x 300, 2 workers (engine wall; whole command)')
    pairs = []
    for i in range(args.pairs):
        old = None if args.skip_old else reproduce(True, work / f'old{i}')
        new = reproduce(False, work / f'new{i}')
        pairs.append((old, new))
        for name, r in (('before', old), ('today', new)):
            if r is not None:
                print(f'  {name:>6}: engine {r["engine_s"]:7.2f} s, {r["steps"]} steps, '
                      f'world time {r["world_per_wall"]:9.0f} x real time; command '
                      f'{r["command_s"]:6.1f} s, peak RSS {r["peak_rss_mib"]:.0f} MiB')
        if old is not None:
            print(f'  ratio today / before (world time per wall second): '
                  f'{new["world_per_wall"] / old["world_per_wall"]:.1f} x')
    news = [n for _, n in pairs]
    print(f'  today, median of {len(news)}: '
          f'{statistics.median(n["world_per_wall"] for n in news):.0f} x real time')

    print('\n== 2. cost per experiment-step of the compiled trial procedure (one process)')
    for k, us in per_step_costs().items():
        print(f'  K = {k:5d}: {us:6.2f} us per experiment-step')
    print(f'  learner node step (Agent.step, K = 1): {learner_node_step():.2f} us')

    print('\n== 3. the ceiling of a numpy formulation (no JIT), one learner step')
    longest = longest_experiment(work / 'new0')
    for k in (1, 50, 1024):
        us = numpy_ceiling(k, 2000 if k < 1024 else 300)
        print(f'  K = {k:5d}: {us:8.1f} us per batch step ({us / k:.2f} us per learner)')
        if k == 50:
            bound = longest * 2 * us / 1e6
            world = news[0]['steps'] * STEP_SECONDS
            print(f'  the longest experiment has {longest} steps: a numpy engine needs at '
                  f'least {longest} x 2 learners x {us:.0f} us = {bound:.1f} s for it alone, '
                  f'<= {world / bound:.0f} x real time for the full reproduction '
                  f'(goal 100 000 x)')

    if pairs[0][0] is not None:
        print('\n== 4. claims, the same 50 experiments per condition (random streams differ)')
        print(claims_side_by_side(pairs[0][0]['claims'], pairs[0][1]['claims']))
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
