#!/usr/bin/env python3
"""Benchmark of the whole node graph (9 processes over DDS, as the experiment launcher runs it).

* lockstep: control steps per second of the graph and the ratio of sim time to wall time,
  measured between the end of the first trial and the end of the last (start-up excluded);
  median over ``--repeats`` runs of the same seeded experiment. Side by side, in turn within
  each repeat: the graph alone, with the Foxglove bridge (``foxglove_bridge``, no client),
  and with the bridge and a client watching every channel and reading everything
  (``python -m cr_bringup.foxglove_client``, a process of its own); ``--no-bridge`` skips
  the bridge cases.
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
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from cr_interfaces.msg import TrialEvent

from cr_bringup.graph import graph_nodes
from cr_bringup.graph_run import GraphRun
from cr_common.processes import claim_domain_id

STEP_S = 0.2
#: The lockstep cases: the graph alone, with the bridge, with the bridge and a client.
CASES = ('plain', 'bridge', 'client')
LABELS = {'plain': '', 'bridge': ', Foxglove bridge', 'client': ', bridge + client'}


def lockstep_run(trials: int, seed: int, use_macros: bool, run_dir: Path,
                 case: str = 'plain') -> dict:
    """One seeded lockstep run of ``case`` (:data:`CASES`): steps/s between trial ends."""
    client = case == 'client'
    # observers: GraphRun's own /trial_event, the one timing the trials below and, with a
    # client, the bridge's on the client's behalf (the first trial waits for the client)
    run = GraphRun(graph_nodes(seed=seed, trials=trials, use_macros=use_macros, run_dir=run_dir,
                               observers=2 + client,
                               foxglove_port=None if case == 'plain' else 0), run_dir)
    ends, watcher = {}, None

    def on_event(msg: TrialEvent) -> None:
        if msg.kind == TrialEvent.END:
            ends.setdefault(msg.trial, (time.monotonic(), msg.steps))
    run.node.create_subscription(TrialEvent, '/trial_event', on_event, 1000)
    try:
        if client:
            run.spin_until(lambda: run.counter('/foxglove_bridge', 'port') > 0, 120,
                           "the bridge's port")
            port = int(run.counter('/foxglove_bridge', 'port'))
            watcher = subprocess.Popen([sys.executable, '-m', 'cr_bringup.foxglove_client',
                                        f'ws://127.0.0.1:{port}'], stdout=subprocess.PIPE,
                                       text=True)
        run.wait_finished(timeout=1800)
        bridge = dict(run.diagnostics.get('/foxglove_bridge', {}))
    finally:
        run.close(check=False)    # the trials are timed: a slow stop does not change them
        received = watcher.communicate(timeout=60)[0] if watcher is not None else ''
    first, last = min(ends), max(ends)
    steps = sum(ends[t][1] for t in ends if t != first)
    wall = ends[last][0] - ends[first][0]
    messages = sum(int(line.split(': ')[1].split()[0]) for line in received.splitlines())
    return {'steps': steps, 'wall_s': wall, 'steps_per_s': steps / wall,
            'sim_per_wall': steps * STEP_S / wall, 'client_messages': messages,
            'outbox_full': int(bridge.get('outbox_full', 0))}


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
    p.add_argument('--no-bridge', action='store_true', help='skip the Foxglove bridge cases')
    p.add_argument('--realtime-seconds', type=float, default=30.0,
                   help='wall time of the realtime measurement (30; 0 = skip)')
    p.add_argument('--executors', nargs='+', default=['events', 'single'],
                   choices=['events', 'single'], help='CR_EXECUTOR of the runs, compared')
    args = p.parse_args()
    domain, _lock = claim_domain_id()
    print(f'node graph benchmark, ROS_DOMAIN_ID={domain}')
    cases = CASES[:1] if args.no_bridge else CASES
    with tempfile.TemporaryDirectory() as tmp:
        runs = {(ex, case): [] for ex in args.executors for case in cases}
        for k in range(args.repeats):
            for ex in args.executors:
                os.environ['CR_EXECUTOR'] = ex       # the graph's processes inherit it
                for case in cases:
                    r = lockstep_run(args.trials, args.seed, not args.no_macros,
                                     Path(tmp) / f'ls{k}_{ex}_{case}', case)
                    runs[ex, case].append(r)
                    extra = (f'; the client received {r["client_messages"]} messages, the '
                             f'bridge reported {r["outbox_full"]} full client queues'
                             if case == 'client' else '')
                    print(f'  lockstep run {k + 1} {ex:>6}{LABELS[case]}: {r["steps"]} steps in '
                          f'{r["wall_s"]:.1f} s: {r["steps_per_s"]:.0f} steps/s, '
                          f'{r["sim_per_wall"]:.1f}x real time{extra}', flush=True)
        rates = {key: [r['steps_per_s'] for r in rs] for key, rs in runs.items()}
        medians = {key: statistics.median(v) for key, v in rates.items()}
        for ex in args.executors:
            rate = medians[ex, 'plain']
            print(f'lockstep {ex:>6}: median {rate:.0f} steps/s = {rate * STEP_S:.1f}x real '
                  f'time (goal >= 250 steps/s, 50x); spread {min(rates[ex, "plain"]):.0f}-'
                  f'{max(rates[ex, "plain"]):.0f}')
            for case in cases[1:]:
                median = medians[ex, case]
                print(f'lockstep {ex:>6}{LABELS[case]}: median {median:.0f} steps/s '
                      f'({100 * (median / rate - 1):+.1f} % vs the graph alone); spread '
                      f'{min(rates[ex, case]):.0f}-{max(rates[ex, case]):.0f}')
        if len(args.executors) == 2:
            new, old = args.executors
            for case in cases:
                print(f'lockstep{LABELS[case]}: {new} / {old} '
                      f'{medians[new, case] / medians[old, case]:.2f}x')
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
