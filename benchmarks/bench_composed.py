"""Lockstep steps per second: separate processes and the composed mode, recorded and not,
side by side with an earlier revision (default 10cf708, before the robot interfaces), in one
run on the same machine.

Each figure is one run of the same seeded lockstep graph (N trials with macros), made by
``bench_graph_recording.one_run`` in a process of its own started in that revision's built
workspace (``baseline.workspace``): steps of the trial phase over the wall time from the START
of trial 0 to the END of the last trial (start-up and shutdown excluded). The runs alternate
(old, new separate, new composed; without then with the recorder) ``--repeats`` times; the
tables give the medians and the fastest runs, the recording overhead, and each figure's ratio
to the old revision's.
``--trials 5`` (short trials) against the default 15 shows what the trial boundary costs.

    source install/setup.bash
    python benchmarks/bench_composed.py [--trials 15] [--repeats 3] [--old 10cf708]
                                        [--before REV] [--modes separate composed]

Goals (issue 21): recorded, >= 1000 steps/s composed and >= 500 in separate processes;
recording overhead <= 10 % in both.
"""
import argparse
import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import baseline  # noqa: E402,I100 (benchmarks/ is on sys.path from the line above)

ROOT = Path(__file__).resolve().parents[1]
OLD = '10cf708'


def worker(args) -> int:
    """One run in this process's workspace; its figures as one JSON line."""
    from bench_graph_recording import one_run
    with tempfile.TemporaryDirectory() as d:
        result = one_run(Path(d) / 'run', args.trials, args.seed, args.record,
                         composed=args.composed)
    print(json.dumps(result), flush=True)
    return 0


def run_in(tree: Path, trials: int, seed: int, record: bool, composed: bool) -> dict:
    command = [sys.executable, str(Path(__file__).resolve()), '--worker', '--trials',
               str(trials), '--seed', str(seed)] + ['--record'] * record + \
        ['--composed'] * composed
    out = subprocess.run(baseline.sourced(tree, command), capture_output=True, text=True,
                         cwd=tree, timeout=1800)
    if out.returncode != 0:
        raise RuntimeError(f'a run in {tree} failed:\n{out.stdout[-2000:]}{out.stderr[-3000:]}')
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--trials', type=int, default=15)
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--old', default=OLD, help=f'the revision to compare with ({OLD})')
    parser.add_argument('--before', default=None,
                        help='a later revision with the composed mode, run in both modes too '
                             '(the change since it)')
    parser.add_argument('--modes', nargs='+', default=['separate', 'composed'],
                        choices=['separate', 'composed'],
                        help='the modes of this tree (and --before) to run; the old revision '
                             'runs separate processes always')
    parser.add_argument('--worker', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--record', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--composed', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        return worker(args)
    from cr_common.processes import claim_domain_id
    _domain, _lock = claim_domain_id()    # the workers inherit the domain
    print(f'building {args.old} (once, cached under {tempfile.gettempdir()}) ...', flush=True)
    trees = {args.old: baseline.workspace(args.old), 'this tree': ROOT}
    setups = [(args.old, 'separate')]
    if args.before:
        trees[args.before] = baseline.workspace(args.before)
        setups += [(args.before, mode) for mode in args.modes]
    setups += [('this tree', mode) for mode in args.modes]
    runs = {(tree, mode, record): [] for tree, mode in setups for record in (False, True)}
    for k in range(args.repeats):
        for tree, mode in setups:
            for record in (False, True):
                r = run_in(trees[tree], args.trials, args.seed, record, mode == 'composed')
                runs[tree, mode, record].append(r)
                print(f'repeat {k} {tree:>9} {mode:>8} {"recorded" if record else "plain   "}:'
                      f' {r["steps"]} steps in {r["wall"]:.2f} s = {r["steps_per_s"]:.1f} '
                      'steps/s', flush=True)
    # the median, and the fastest run: on a shared VM the machine's own noise only slows a run
    # (timeit's rule), so the fastest of N is the steadier estimate of what the code costs
    for label, pick in (('median', statistics.median), ('fastest', max)):
        rate = {key: pick(r['steps_per_s'] for r in rs) for key, rs in runs.items()}
        print(f'\nlockstep steps/s, {label} of {args.repeats} runs of {args.trials} trials '
              f'(seed {args.seed}), {os.cpu_count()} cores:')
        print(f'{"":>9} {"":>8} {"plain":>8} {"recorded":>9} {"overhead":>9} '
              f'{"vs " + args.old + " (plain / recorded)":>30}'
              + (f'{"vs " + args.before + ", same mode":>28}' if args.before else ''))
        for tree, mode in setups:
            plain, recorded = rate[tree, mode, False], rate[tree, mode, True]
            old_plain, old_recorded = rate[args.old, 'separate', False], rate[
                args.old, 'separate', True]
            line = (f'{tree:>9} {mode:>8} {plain:8.1f} {recorded:9.1f} '
                    f'{100 * (plain / recorded - 1):+8.1f}% '
                    f'{plain / old_plain:14.2f}x / {recorded / old_recorded:.2f}x')
            if args.before and tree == 'this tree':
                line += (f'{plain / rate[args.before, mode, False]:14.2f}x / '
                         f'{recorded / rate[args.before, mode, True]:.2f}x')
            print(line)
    print('goals: recorded >= 1000 steps/s composed, >= 500 separate; overhead <= 10 % '
          '(wall time per step, recorded over plain)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
