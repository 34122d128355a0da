"""Recording overhead on the real lockstep graph, and the bag size per 1000 steps.

The same seeded lockstep run (N trials with macros) with and without the recorder,
alternately, several times. Steps per second of the trial phase: the simulator's steps (the
``steps`` of every trial's END) over the wall time from the START of trial 0 to the END of
the last trial, as the observer receives them (start-up and shutdown excluded). Medians.

    source install/setup.bash
    python benchmarks/bench_graph_recording.py [--trials 10] [--repeats 3]
"""
import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path


def one_run(run_dir: Path, trials: int, seed: int, record: bool) -> dict:
    from cr_interfaces.msg import TrialEvent

    from cr_bag.reader import open_bag
    from cr_bringup.graph import graph_nodes
    from cr_bringup.graph_run import GraphRun

    # two observers: GraphRun's own /trial_event subscription and the one timing the trials
    run = GraphRun(graph_nodes(seed=seed, trials=trials, run_dir=run_dir, record=record,
                               observers=2), run_dir)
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
    args = parser.parse_args()
    from cr_common.processes import claim_domain_id
    claim_domain_id()
    runs = {False: [], True: []}
    with tempfile.TemporaryDirectory() as d:
        for k in range(args.repeats):
            for record in (False, True):
                r = one_run(Path(d) / f'{k}_{int(record)}', args.trials, args.seed, record)
                runs[record].append(r)
                print(f'repeat {k} {"recorded" if record else "plain   "}: {r["steps"]} steps in '
                      f'{r["wall"]:.1f} s = {r["steps_per_s"]:.1f} steps/s'
                      + (f', bag {r["bag_MB"]:.2f} MB ({r["messages"]} messages)'
                         if record else ''), flush=True)
    plain = statistics.median(r['steps_per_s'] for r in runs[False])
    recorded = statistics.median(r['steps_per_s'] for r in runs[True])
    per_1000 = statistics.median(r['bag_MB_per_1000_steps'] for r in runs[True])
    print(f'lockstep steps/s (median of {args.repeats}, {args.trials} trials): without recorder '
          f'{plain:.1f}, with recorder {recorded:.1f}: overhead '
          f'{100 * (plain / recorded - 1):+.1f} % wall time per step '
          f'({100 * (1 - recorded / plain):.1f} % fewer steps/s)')
    print(f'bag size: {per_1000:.2f} MB per 1000 steps (every topic, zstd chunks)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
