#!/usr/bin/env python3
"""Benchmark of the whole node graph (9 processes over DDS, as the experiment launcher runs it).

* lockstep: control steps per second of the graph and the ratio of sim time to wall time,
  measured between the end of the first trial and the end of the last (start-up excluded);
  median over ``--repeats`` runs of the same seeded experiment.
* realtime: the latency from a camera frame's stamp to the wheel command it caused, as the
  simulator receives it (p50, p99), and the jitter of each robot's 200 ms command period
  (p99 of |period - 200 ms|), over ``--realtime-seconds`` of wall time.

Each measurement is made with each executor of cr_common.node.run (``CR_EXECUTOR``: ``events``,
rclpy's EventsExecutor, the default; ``single``, the SingleThreadedExecutor it replaced),
alternately in one run, so that the two are compared on the same (shared, noisy) machine.

    source install/setup.bash && python benchmarks/bench_graph.py [--trials 30] [--repeats 3]
        [--executors events single]

Goals (issue 5): lockstep >= 250 steps/s (>= 50x real time); realtime p99 latency <= 10 ms.
Issue 13: >= 500 steps/s (100x) with the recorder on (bench_graph_recording.py).
"""
import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

from cr_bringup.graph import graph_nodes
from cr_bringup.graph_run import GraphRun
from cr_common.processes import claim_domain_id

STEP_S = 0.2


def lockstep_run(trials: int, seed: int, use_macros: bool, run_dir: Path) -> dict:
    from cr_interfaces.msg import TrialEvent

    ends = {}
    # two observers: GraphRun's own /trial_event subscription and the one timing the trials
    run = GraphRun(graph_nodes(seed=seed, trials=trials, use_macros=use_macros, run_dir=run_dir,
                               observers=2), run_dir)
    run.node.create_subscription(TrialEvent, '/trial_event', lambda m: ends.setdefault(
        m.trial, (time.monotonic(), m.steps)) if m.kind == TrialEvent.END else None, 1000)
    try:
        run.wait_finished(timeout=1800)
    finally:
        run.close()
    first, last = min(ends), max(ends)
    steps = sum(ends[t][1] for t in ends if t != first)
    wall = ends[last][0] - ends[first][0]
    return {'steps': steps, 'wall_s': wall, 'steps_per_s': steps / wall,
            'sim_per_wall': steps * STEP_S / wall}


def realtime_run(seconds: float, seed: int, run_dir: Path) -> dict:
    run = GraphRun(graph_nodes(seed=seed, trials=0, mode='realtime', use_macros=True,
                               run_dir=run_dir, observers=1), run_dir)
    try:
        end = time.monotonic() + seconds
        run.spin_until(lambda: time.monotonic() > end, seconds + 60, 'the realtime window')
        fresh = time.monotonic() + 1.2     # one more 1 s diagnostics period
        run.spin_until(lambda: time.monotonic() > fresh and '/simulator' in run.diagnostics,
                       30, 'the simulator diagnostics')
        return dict(run.diagnostics['/simulator'])
    finally:
        run.close()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--trials', type=int, default=30, help='lockstep trials per run (30)')
    p.add_argument('--repeats', type=int, default=3, help='lockstep runs (3)')
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--no-macros', action='store_true', help='learn without the options')
    p.add_argument('--realtime-seconds', type=float, default=30.0,
                   help='wall time of the realtime measurement (30; 0 = skip)')
    p.add_argument('--executors', nargs='+', default=['events', 'single'],
                   choices=['events', 'single'], help='CR_EXECUTOR of the runs, compared')
    args = p.parse_args()
    domain, _lock = claim_domain_id()
    print(f'node graph benchmark, ROS_DOMAIN_ID={domain}')
    with tempfile.TemporaryDirectory() as tmp:
        runs = {ex: [] for ex in args.executors}
        for k in range(args.repeats):
            for ex in args.executors:
                os.environ['CR_EXECUTOR'] = ex       # the graph's processes inherit it
                r = lockstep_run(args.trials, args.seed, not args.no_macros,
                                 Path(tmp) / f'ls{k}_{ex}')
                runs[ex].append(r)
                print(f'  lockstep run {k + 1} {ex:>6}: {r["steps"]} steps in '
                      f'{r["wall_s"]:.1f} s: {r["steps_per_s"]:.0f} steps/s, '
                      f'{r["sim_per_wall"]:.1f}x real time', flush=True)
        rates = {}
        for ex in args.executors:
            rate = rates[ex] = statistics.median(r['steps_per_s'] for r in runs[ex])
            print(f'lockstep {ex:>6}: median {rate:.0f} steps/s = {rate * STEP_S:.1f}x real time '
                  f'(goal >= 250 steps/s, 50x); spread '
                  f'{min(r["steps_per_s"] for r in runs[ex]):.0f}-'
                  f'{max(r["steps_per_s"] for r in runs[ex]):.0f}')
        if len(args.executors) == 2:
            new, old = args.executors
            print(f'lockstep {new} / {old}: {rates[new] / rates[old]:.2f}x')
        if args.realtime_seconds > 0:
            for ex in args.executors:
                os.environ['CR_EXECUTOR'] = ex
                d = realtime_run(args.realtime_seconds, args.seed, Path(tmp) / f'rt_{ex}')
                for robot in ('cr1', 'cr2'):
                    print(f'realtime {ex:>6} {robot}: frame->wheel latency p50 '
                          f'{d.get(robot + "_latency_p50_ms")} ms, p99 '
                          f'{d.get(robot + "_latency_p99_ms")} ms (goal p99 <= 10 ms); period '
                          f'mean {d.get(robot + "_period_mean_ms")} ms, jitter p99 '
                          f'{d.get(robot + "_period_jitter_p99_ms")} ms over '
                          f'{d.get(robot + "_commands")} commands', flush=True)


if __name__ == '__main__':
    main()
