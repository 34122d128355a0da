"""cr_bag: inspect, analyse and repair recorded bags, without the graph running (no rclpy).

    cr_bag info BAG                 # like `ros2 bag info`, plus chunk compression, run info
    cr_bag analyze BAG... --out DIR # the results (trials.csv, summary.json, figures) of bags
    cr_bag reindex BAG              # rebuild a bag whose recorder died (SIGKILL, power...)

``analyze`` turns each bag into the trial records of the results schema
(``cr_study.results``): per trial, the simulator's END on ``/trial_event`` (steps,
truncated) and both learners' books on ``<robot>/learner/trial`` (reward, losses, actions,
search steps, attempts, the sender's face-visible states), exactly what the experiment
launcher assembles while the graph runs; trials without an END or without both books are
dropped. It then writes a run folder like the batch engine's. One bag is one experiment; bags
are grouped into conditions by their run info (``condition``, else ``use_macros``),
numbered by ``experiment`` and seeded by ``seed`` when the run info has them.

Messages are decoded with the schemas stored in the bag (mcap_ros2), so no workspace needs
to be sourced. Errors are one line on stderr and exit status 1.
"""
from __future__ import annotations

import argparse
import sys
from typing import Optional, Sequence

import numpy as np

from .bag import BagError, BagReader, format_info, reindex

TRIAL_EVENT_TOPIC = '/trial_event'
TRIAL_END = 2          #: cr_interfaces/TrialEvent.END


def trial_records(reader: BagReader, sender: str = '/cr1', receiver: str = '/cr2'
                  ) -> np.ndarray:
    """The records (``cr_sim.trial.TRIAL_DTYPE``) of every complete trial of a bag, in order."""
    from cr_sim.trial import TRIAL_DTYPE
    from cr_study.results import trial_record

    book_topics = {f'{sender.rstrip("/")}/learner/trial': 0,
                   f'{receiver.rstrip("/")}/learner/trial': 1}
    ends, books = {}, ({}, {})
    for msg, obj in reader.decoded([TRIAL_EVENT_TOPIC, *book_topics]):
        if msg.topic == TRIAL_EVENT_TOPIC:
            if obj.kind == TRIAL_END:
                ends.setdefault(int(obj.trial), obj)
        elif obj.trial >= 0:
            books[book_topics[msg.topic]].setdefault(int(obj.trial), obj)
    cumulative = [0.0, 0.0]
    records = []
    for trial in sorted(ends):
        if trial != len(records) or not all(trial in b for b in books):
            break                 # the records of a run are its first complete trials
        records.append(trial_record(ends[trial], [b[trial] for b in books], cumulative))
    return np.array(records, dtype=TRIAL_DTYPE)


def condition_of(run_info: dict) -> str:
    """The batch engine's condition name of a run: 'macros', 'no_macros', or 'bag'."""
    if run_info.get('condition'):
        return str(run_info['condition'])
    if 'use_macros' in run_info:
        return 'macros' if run_info['use_macros'] else 'no_macros'
    return 'bag'


def analyze(bags: Sequence[str], out_dir: str, sender: str = '/cr1', receiver: str = '/cr2',
            plots: bool = True) -> dict:
    """Write the run folder of one or more bags (``cr_study.results``); returns its summary."""
    from cr_study import results

    found, sources = {}, []
    for i, path in enumerate(bags):
        reader = BagReader(path)
        run_info = reader.run_info()
        records = trial_records(reader, sender, receiver)
        if not len(records):
            raise BagError(f'{path}: no complete trial (END on {TRIAL_EVENT_TOPIC} and both '
                           f'learners\' books)')
        condition = condition_of(run_info)
        found.setdefault(condition, []).append(
            (int(run_info.get('seed', 0)), int(run_info.get('experiment', i)), records))
        sources.append({'bag': str(path), 'condition': condition, 'trials': len(records),
                        'run_info': run_info, 'problem': reader.problem})
    runs = {}
    for condition, parts in found.items():
        n = min(len(r) for _, _, r in parts)   # a condition's experiments: equal trial counts
        runs[condition] = (parts[0][0], [e for _, e, _ in parts],
                           np.stack([r[:n] for _, _, r in parts]))
    return results.write_run(out_dir, runs, {'kind': 'bags', 'bags': sources}, plots=plots,
                             n_boot=200)


def _print_analysis(summary: dict) -> None:
    for name, stats in summary['conditions'].items():
        reward = stats['reward_all_trials']['mean']
        print(f'{name}: {stats["runs"]} run(s), {stats["trials"]} trials, '
              f'{stats["mated_trials"]} mated, mean sender reward per trial '
              f'{"n/a" if reward is None else f"{reward:.3f}"}')
    for key, path in summary['files'].items():
        print(f'  {key}: {path}')


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog='cr_bag', description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    p = sub.add_parser('info', help="what a bag holds, like 'ros2 bag info'")
    p.add_argument('bag')
    p = sub.add_parser('analyze', help='the results (trials.csv, summary.json, figures) of bags')
    p.add_argument('bags', nargs='+', metavar='BAG')
    p.add_argument('--out', required=True, help='output directory')
    p.add_argument('--sender', default='/cr1', help='namespace of the sender (default /cr1)')
    p.add_argument('--receiver', default='/cr2', help='namespace of the receiver (/cr2)')
    p.add_argument('--no-plots', action='store_true', help='only trials.csv and summary.json')
    p = sub.add_parser('reindex', help='rebuild a bag that was not closed properly')
    p.add_argument('bag')
    args = parser.parse_args(argv)
    try:
        if args.command == 'info':
            print(format_info(BagReader(args.bag).info()))
        elif args.command == 'analyze':
            _print_analysis(analyze(args.bags, args.out, args.sender, args.receiver,
                                    plots=not args.no_plots))
        else:
            info = reindex(args.bag)
            print(f'rebuilt {info.path}: {info.message_count} messages on '
                  f'{len(info.topics)} topics, {info.duration / 1e9:.3f} s')
    except BagError as err:
        print(f'cr_bag: error: {err}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == '__main__':
    sys.exit(main())
