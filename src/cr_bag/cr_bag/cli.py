"""cr_bag: inspect, analyse and repair recorded bags, without the graph running (no rclpy).

    cr_bag info BAG                 # like `ros2 bag info`, plus chunk compression, run info
    cr_bag analyze BAG... --out DIR # the batch engine's trials.csv, summary.json and figures
    cr_bag reindex BAG              # rebuild a bag whose recorder died (SIGKILL, power...)

``analyze`` turns each bag into the per-trial records of the batch engine
(:class:`cr_sim.mating_task.TrialRecord`) from the graph's topics, then writes exactly what
the batch engine writes (:func:`cr_study.batch.write_outputs`: ``trials.csv``, ``summary.json``
with the per-condition statistics and claims, ``fig3_reward.png``, ``fig4_states.png``,
``actions_per_mating.png``). One bag is one experiment; bags are grouped into conditions by
their run info (``condition``, else ``use_macros``), numbered by ``experiment`` and seeded by
``seed`` when the run info has them.

Per trial, from the bag:

* ``/trial_event`` (END): trial, reward, actions, learning time per robot, truncated
  (a trial that ends untruncated ended with a mating); trials without an END are dropped;
  a START's stamp is the stamp of its trial's first step;
* ``<robot>/learner/decision`` of both robots: control steps of the trial (sender), losses of
  vision (reward < 0), search steps, the sender's attempts; a decision belongs to the trial
  whose START stamp is the last one at or before its own (its ``trial`` field can still name
  the previous trial at the first step), and one sent again for a retransmitted image (the
  same stamp) counts once;
* ``<sender>/vision/state``: the sender's face-visible states, binned 5 x 5 (angle, size)
  like the batch engine (:func:`cr_sim.mating_task.face_bin`), counted at the sender's
  learning steps; a decision is matched to its state by the header stamp.

Messages are decoded with the schemas stored in the bag (mcap_ros2), so no workspace needs
to be sourced. Errors are one line on stderr and exit status 1.
"""
from __future__ import annotations

import argparse
import bisect
import sys
from collections import defaultdict
from typing import Optional, Sequence

import numpy as np

from .bag import BagError, BagReader, format_info, reindex

TRIAL_EVENT_TOPIC = '/trial_event'
TRIAL_START = 1        #: cr_interfaces/TrialEvent.START
TRIAL_END = 2          #: cr_interfaces/TrialEvent.END
FACE = 2               #: cr_interfaces/VisualState.FACE


def _stamp(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def trial_records(reader: BagReader, sender: str = '/cr1', receiver: str = '/cr2') -> list:
    """The :class:`~cr_sim.mating_task.TrialRecord` of every ended trial in a bag, in order."""
    from cr_common.observation import Feature, VisualState

    from cr_sim.mating_task import FACE_BINS, STEP_SECONDS, face_bin

    sender, receiver = sender.rstrip('/'), receiver.rstrip('/')
    state_topic = f'{sender}/vision/state'
    decision_topics = {f'{sender}/learner/decision': 0, f'{receiver}/learner/decision': 1}
    ends = {}
    starts = {}                   # trial -> stamp of its first step
    states = {}                   # sender's states by stamp: (feature, angle, size)
    decisions = {}                # (robot, stamp) -> decision: a retransmission counts once
    for msg, obj in reader.decoded([TRIAL_EVENT_TOPIC, state_topic, *decision_topics]):
        if msg.topic == TRIAL_EVENT_TOPIC:
            if obj.kind == TRIAL_END:
                ends[int(obj.trial)] = obj
            elif obj.kind == TRIAL_START:
                starts[int(obj.trial)] = _stamp(obj.header)
        elif msg.topic == state_topic:
            states[_stamp(obj.header)] = (int(obj.feature), float(obj.angle), float(obj.size))
        else:
            decisions[decision_topics[msg.topic], _stamp(obj.header)] = obj

    per_trial = defaultdict(lambda: {'steps': 0, 'losses': [0, 0], 'search': [0, 0],
                                     'attempts': 0,
                                     'face': np.zeros((FACE_BINS, FACE_BINS), dtype=np.int64)})
    first_steps = sorted((stamp, trial) for trial, stamp in starts.items())
    first_stamps = [stamp for stamp, _ in first_steps]

    def trial_of(stamp: int, decision) -> int:
        i = bisect.bisect_right(first_stamps, stamp) - 1
        return first_steps[i][1] if i >= 0 else int(decision.trial)

    for (robot, stamp), d in decisions.items():
        t = per_trial[trial_of(stamp, d)]
        if d.reward < 0:
            t['losses'][robot] += 1
        if d.searching:
            t['search'][robot] += 1
        if robot == 0:
            t['steps'] += 1
            t['attempts'] += int(bool(d.attempt))
            state = states.get(_stamp(d.header))
            if d.learning and state is not None:
                b = face_bin(VisualState(Feature(state[0]), state[1], state[2]))
                if b is not None:
                    t['face'][b] += 1

    from cr_sim.mating_task import TrialRecord
    records = []
    cumulative = [0.0, 0.0]
    for trial in sorted(ends):
        ev, t = ends[trial], per_trial[trial]
        lt = tuple(float(x) for x in ev.learning_time)
        cumulative = [cumulative[i] + lt[i] for i in range(2)]
        learning_steps = tuple(int(round(x / STEP_SECONDS)) for x in lt)
        records.append(TrialRecord(
            trial=trial, steps=t['steps'] or max(learning_steps[0], 1),
            mated=not ev.truncated, truncated=bool(ev.truncated),
            reward=tuple(float(x) for x in ev.reward), losses=tuple(t['losses']),
            actions=tuple(int(x) for x in ev.actions), learning_steps=learning_steps,
            learning_time=lt, cumulative_learning_time=tuple(cumulative),
            search_steps=tuple(t['search']), attempts=t['attempts'],
            face_visits=t['face'].copy()))
    return records


def condition_of(run_info: dict) -> str:
    """The batch engine's condition name of a run: 'macros', 'no_macros', or 'bag'."""
    if run_info.get('condition'):
        return str(run_info['condition'])
    if 'use_macros' in run_info:
        return 'macros' if run_info['use_macros'] else 'no_macros'
    return 'bag'


def analyze(bags: Sequence[str], out_dir: str, sender: str = '/cr1', receiver: str = '/cr2',
            plots: bool = True):
    """Write the batch engine's outputs for one or more bags; returns the BatchResult."""
    from cr_study import batch, claims

    results, sources = [], []
    for i, path in enumerate(bags):
        reader = BagReader(path)
        run_info = reader.run_info()
        records = trial_records(reader, sender, receiver)
        if not records:
            raise BagError(f'{path}: no ended trial (no END on {TRIAL_EVENT_TOPIC})')
        condition = condition_of(run_info)
        results.append(batch.ExperimentResult(
            condition=condition, experiment=int(run_info.get('experiment', i)),
            seed=int(run_info.get('seed', 0)), records=records, wall_seconds=0.0,
            steps=sum(r.steps for r in records)))
        sources.append({'bag': str(path), 'condition': condition, 'trials': len(records),
                        'run_info': run_info, 'problem': reader.problem})
    conditions = list(dict.fromkeys(r.condition for r in results))
    trials = {c: min(len(r.records) for r in results if r.condition == c) for c in conditions}
    for r in results:  # conditions need equal trial counts: cut to the shortest run
        r.records = r.records[:trials[r.condition]]
    data = {c: batch.condition_data(results, c) for c in conditions}
    table = claims.evaluate(data)
    summary = {'source': 'bags', 'bags': sources,
               'seeds': [r.seed for r in results],
               'conditions': {c: batch.condition_stats(d) for c, d in data.items()},
               'claims': table}
    res = batch.BatchResult(settings=None, results=results, data=data, claims=table,
                            summary=summary, wall_seconds=0.0)
    res.paths = batch.write_outputs(res, out_dir, plots=plots)
    return res


def _print_analysis(res) -> None:
    for name, stats in res.summary['conditions'].items():
        reward = stats['reward_all_trials']['mean']
        print(f'{name}: {stats["runs"]} run(s), {stats["trials"]} trials, '
              f'{stats["mated_trials"]} mated, mean sender reward per trial '
              f'{"n/a" if reward is None else f"{reward:.3f}"}')
    for key, path in res.paths.items():
        print(f'  {key}: {path}')


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog='cr_bag', description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    p = sub.add_parser('info', help="what a bag holds, like 'ros2 bag info'")
    p.add_argument('bag')
    p = sub.add_parser('analyze', help="the batch engine's results and figures from bags")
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
