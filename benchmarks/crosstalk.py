#!/usr/bin/env python3
"""No cross-talk between runs: rounds of launchers side by side, each in a ROS domain of its own.

Each round starts ``--runs`` recorded experiment launchers at once (``--isolated-domain``),
each with a seed of its own, optionally with every core kept busy (``--load``). A run is
right when it exits 0, its bag is closed, the recorder found no publisher outside the run
(the bag's ``foreign_publishers`` is ``[]``: cr_bag.discovery.ForeignPublishers) and the
bag's trials are, bit for bit, the batch engine's for its seed (a message of another run
would change them). Prints a line per round and a summary; ``--out`` writes JSON.

    source install/setup.bash
    python benchmarks/crosstalk.py --rounds 20 --runs 6 --trials 4 --load
        --out benchmarks/results/crosstalk.json
"""
from __future__ import annotations

import argparse
from contextlib import nullcontext
import json
from pathlib import Path
import subprocess
import sys
import tempfile
import time

from cr_bag.analysis import trial_records
from cr_bag.reader import open_bag
from cr_bag.schema import BagError
from cr_learner.config import LearnerConfig
from cr_sim.config import load
from cr_sim.trial import run_trials

sys.path.insert(0, str(Path(__file__).resolve().parent))
from suite_repeat import Load  # noqa: E402 -- the one load generator of the benchmarks


def expected_trials(seed: int, trials: int):
    learners = tuple(LearnerConfig(role=r, use_macros=True) for r in ('sender', 'receiver'))
    return run_trials(load().task('rendered'), learners, seed, [0], trials)[0]


def check(out: Path, code: int, seed: int, trials: int, expected) -> dict:
    """What is wrong with one run (an empty 'problems' list: nothing)."""
    problems = []
    if code != 0:
        problems.append(f'exit code {code}')
    try:
        reader = open_bag(out / 'macros' / 'bag')
        info = reader.get_metadata()
        records = trial_records(reader)
    except (BagError, OSError) as err:
        return {'seed': seed, 'problems': problems + [f'bag: {err}']}
    foreign = json.loads(info.custom_data.get('foreign_publishers') or 'null')
    if not info.closed:
        problems.append('bag not closed')
    if foreign != []:
        problems.append(f'foreign publishers: {foreign}')
    if records.shape != (trials,) or records.tobytes() != expected.tobytes():
        problems.append(f'trials differ from the batch engine ({records.shape[0]} of {trials})')
    return {'seed': seed, 'problems': problems, 'messages': info.message_count,
            'enclave': info.custom_data.get('run_enclave')}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--rounds', type=int, default=20)
    p.add_argument('--runs', type=int, default=6)
    p.add_argument('--trials', type=int, default=4)
    p.add_argument('--load', action='store_true', help='keep every core busy meanwhile')
    p.add_argument('--out', type=Path, default=None)
    args = p.parse_args(argv)
    seeds = list(range(100, 100 + args.runs))
    expected = {s: expected_trials(s, args.trials) for s in seeds}
    rounds = []
    with tempfile.TemporaryDirectory(prefix='cr_crosstalk_') as tmp, \
            (Load(2) if args.load else nullcontext()):
        for r in range(1, args.rounds + 1):
            t0 = time.monotonic()
            procs = {}
            for s in seeds:
                out = Path(tmp) / f'round{r}_seed{s}'
                procs[s] = (out, subprocess.Popen(
                    [sys.executable, '-m', 'cr_bringup.experiment', '--trials', str(args.trials),
                     '--seed', str(s), '--conditions', 'macros', '--out', str(out),
                     '--no-progress', '--isolated-domain'],
                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
            runs = [check(out, proc.wait(), s, args.trials, expected[s])
                    for s, (out, proc) in procs.items()]
            bad = [x for x in runs if x['problems']]
            rounds.append({'round': r, 'wall_s': round(time.monotonic() - t0, 1), 'runs': runs})
            print(f'round {r:2d}: {len(runs) - len(bad)} of {len(runs)} runs right, '
                  f'{time.monotonic() - t0:.0f} s' + ''.join(
                      f'\n    seed {x["seed"]}: {"; ".join(x["problems"])}' for x in bad),
                  flush=True)
    total = sum(len(x['runs']) for x in rounds)
    right = sum(1 for x in rounds for y in x['runs'] if not y['problems'])
    print(f'\n{right} of {total} runs right in {len(rounds)} rounds of {args.runs} '
          f'({"every core loaded" if args.load else "no extra load"})')
    if args.out:
        args.out.write_text(json.dumps({'rounds': rounds, 'right': right, 'total': total,
                                        'load': args.load}, indent=1) + '\n')
    return 0 if right == total else 1


if __name__ == '__main__':
    sys.exit(main())
