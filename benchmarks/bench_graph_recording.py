"""Recording overhead on the real lockstep graph, and the bag size per 1000 steps.

The same seeded lockstep run (N trials with macros) with and without the recorder, with each
executor of cr_common.node.run (``CR_EXECUTOR``: ``events``, rclpy's EventsExecutor, the
default; ``single``, the SingleThreadedExecutor it replaced), alternately, several times: the
figures of one run side by side on the same (shared, noisy) machine. Steps per second of the
trial phase: the simulator's steps (the ``steps`` of every trial's END) over the wall time
from the START of trial 0 to the END of the last trial, as the observer receives them
(start-up and shutdown excluded). Medians.

    source install/setup.bash
    python benchmarks/bench_graph_recording.py [--trials 10] [--repeats 3] [--executors events]

Goals (issue 13): >= 500 steps/s with the recorder on; recording overhead <= 10 %.
"""
import argparse
import os
from pathlib import Path
import statistics
import sys
import tempfile
import time


def one_run(run_dir: Path, trials: int, seed: int, record: bool, composed: bool = False) -> dict:
    """One run's steps, wall time of the trial phase and steps/s (and its bag's size).
    ``composed``: every node in one process (a revision before the composed mode runs only
    separate processes: it is never asked for it).
    """
    from cr_bag.reader import open_bag
    from cr_bringup.graph import graph_nodes
    from cr_bringup.graph_run import GraphRun
    from cr_interfaces.msg import TrialEvent

    # two observers: GraphRun's own /trial_event subscription and the one timing the trials
    run = GraphRun(graph_nodes(seed=seed, trials=trials, run_dir=run_dir, record=record,
                               observers=2), run_dir, **({'composed': True} if composed else {}))
    times = {}
    run.node.create_subscription(TrialEvent, '/trial_event', lambda m: times.setdefault(
        (m.kind, m.trial), time.monotonic()), 1000)
    try:
        run.wait_finished(timeout=1800)
    finally:
        run.close()
    steps = sum(e.steps for e in run.ends.values())
    wall = times[TrialEvent.END, trials - 1] - times[TrialEvent.START, 0]
    result = {'steps': steps, 'wall': wall, 'steps_per_s': steps / wall}
    if record:
        info = open_bag(run_dir / 'bag').get_metadata()
        result.update(bag_MB=info.bag_size / 1e6, messages=info.message_count,
                      bag_MB_per_1000_steps=info.bag_size / 1e6 * 1000 / steps)
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--trials', type=int, default=10)
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--executors', nargs='+', default=['events', 'single'],
                        choices=['events', 'single'], help='CR_EXECUTOR of the runs, compared')
    args = parser.parse_args()
    from cr_common.processes import claim_domain_id
    _domain, _lock = claim_domain_id()
    runs = {(ex, record): [] for ex in args.executors for record in (False, True)}
    with tempfile.TemporaryDirectory() as d:
        for k in range(args.repeats):
            for ex in args.executors:
                os.environ['CR_EXECUTOR'] = ex       # the graph's processes inherit it
                for record in (False, True):
                    r = one_run(Path(d) / f'{k}_{ex}_{int(record)}', args.trials, args.seed,
                                record)
                    runs[ex, record].append(r)
                    print(f'repeat {k} {ex:>6} {"recorded" if record else "plain   "}: '
                          f'{r["steps"]} steps in {r["wall"]:.1f} s = '
                          f'{r["steps_per_s"]:.1f} steps/s'
                          + (f', bag {r["bag_MB"]:.2f} MB ({r["messages"]} messages)'
                             if record else ''), flush=True)
    rate = {key: statistics.median(r['steps_per_s'] for r in rs) for key, rs in runs.items()}
    print(f'lockstep steps/s, median of {args.repeats} runs of {args.trials} trials:')
    for ex in args.executors:
        plain, recorded = rate[ex, False], rate[ex, True]
        print(f'  {ex:>6}: without recorder {plain:.1f}, with recorder {recorded:.1f} '
              f'(goal >= 500): overhead {100 * (plain / recorded - 1):+.1f} % wall time per '
              f'step ({100 * (1 - recorded / plain):.1f} % fewer steps/s; goal <= 10 %)')
    if len(args.executors) == 2:
        new, old = args.executors
        for record in (False, True):
            print(f'  {new} / {old}, {"with" if record else "without"} recorder: '
                  f'{rate[new, record] / rate[old, record]:.2f}x')
    per_1000 = statistics.median(r['bag_MB_per_1000_steps'] for ex in args.executors
                                 for r in runs[ex, True])
    print(f'bag size: {per_1000:.2f} MB per 1000 steps (every topic, zstd chunks)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
