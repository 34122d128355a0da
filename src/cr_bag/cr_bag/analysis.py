"""The results of recorded runs, from their bags alone (``cr_bag analyze``); no rclpy.

:func:`trial_records` turns a bag into the trial records of the results schema
(``cr_study.results``): per trial, the simulator's END on ``/trial_event`` (steps,
truncated) and both learners' books on ``<robot>/learner/trial`` (reward, losses, actions,
search steps, attempts, the sender's face-visible states), exactly what the experiment
launcher assembles while the graph runs; trials without an END or without both books are
dropped. :func:`analyze` then writes a run folder like the batch engine's. One bag is one
experiment; bags are grouped into conditions by their run info (``condition``, else
``use_macros``), numbered by ``experiment`` and seeded by ``seed`` when the run info has them.

Messages are decoded with the schemas stored in the bag (mcap_ros2), so no workspace needs
to be sourced.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from cr_bag.reader import SequentialReader, open_bag
from cr_bag.schema import BagError, StorageFilter

TRIAL_EVENT_TOPIC = '/trial_event'
TRIAL_START = 1        #: cr_interfaces/TrialEvent.START
TRIAL_END = 2          #: cr_interfaces/TrialEvent.END


def trial_records(reader: SequentialReader, sender: str = '/cr1', receiver: str = '/cr2'
                  ) -> np.ndarray:
    """The records (``cr_sim.trial.TRIAL_DTYPE``) of every complete trial of a bag, in order.

    Reads ``reader`` from where it is to its end (with a filter on the trial topics).
    """
    from cr_sim.trial import TRIAL_DTYPE
    from cr_study.results import trial_record

    book_topics = {f'{sender.rstrip("/")}/learner/trial': 0,
                   f'{receiver.rstrip("/")}/learner/trial': 1}
    ends, books = {}, ({}, {})
    reader.set_filter(StorageFilter(topics=[TRIAL_EVENT_TOPIC, *book_topics]))
    while reader.has_next():
        topic, data, _ = reader.read_next()
        obj = reader.decode(topic, data)
        if topic == TRIAL_EVENT_TOPIC:
            if obj.kind == TRIAL_END:
                ends.setdefault(int(obj.trial), obj)
        elif obj.trial >= 0:
            books[book_topics[topic]].setdefault(int(obj.trial), obj)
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
        reader = open_bag(path)
        run_info = reader.get_metadata().run_info
        records = trial_records(reader, sender, receiver)
        if not len(records):
            raise BagError(f'{path}: no complete trial (END on {TRIAL_EVENT_TOPIC} and both '
                           f"learners' books)")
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
