"""The results of recorded runs, from their bags alone (``cr_bag analyze``); no rclpy.

:func:`trial_records` turns a bag into the trial records of the results schema
(``cr_study.results``): per trial, the simulator's END on ``/trial_event`` (steps,
truncated) and both learners' books on ``<robot>/learner/trial`` (reward, losses, actions,
search steps, attempts, the sender's face-visible states), exactly what the experiment
launcher assembles while the graph runs; trials without an END or without both books are
dropped. :func:`analyze` then writes a run folder like the batch engine's. One bag is one
experiment; bags are grouped into conditions by their run info (``condition``, else
``use_macros``), numbered by ``experiment`` and seeded by ``seed`` when the run info has them.

A colony's bag (cr_colony: ``/colony/population``) gives instead the array engine's table of
a colony study (:func:`generation_rows`: one row per report window, from the report each
Population message of a closing window carries), written by ``cr_study.results.
write_generations`` as ``cr_study.evolve`` writes it: generations.csv, summary.json and
evolution.png. One bag is one colony; its run info names the seed and colony.

Messages are decoded with the schemas stored in the bag (mcap_ros2), so no workspace needs
to be sourced.
"""
from __future__ import annotations

from typing import Sequence

from cr_bag.reader import open_bag, SequentialReader
from cr_bag.schema import BagError, StorageFilter
import numpy as np

TRIAL_EVENT_TOPIC = '/trial_event'
POPULATION_TOPIC = '/colony/population'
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


def generation_rows(reader: SequentialReader, seed: int = 0, colony: int = 0) -> list[dict]:
    """The report rows of a colony's bag, in window order (``ColonyBatch.rows``' layout: the
    colony, seed and window, then the report's columns; None for a value that is not finite).
    A window reported twice (a latched message handed to a restarted recorder) counts once.
    """
    reader.set_filter(StorageFilter(topics=[POPULATION_TOPIC]))
    rows = {}
    while reader.has_next():
        topic, data, _ = reader.read_next()
        msg = reader.decode(topic, data)
        if len(msg.report):
            window = int(msg.windows) - 1
            row = {'colony': colony, 'seed': seed, 'window': window}
            for name, v in zip(msg.report_names, msg.report):
                row[name] = float(v) if np.isfinite(v) else None
            rows.setdefault(window, row)
    return [rows[w] for w in sorted(rows)]


def is_colony_bag(reader: SequentialReader) -> bool:
    return any(t.name == POPULATION_TOPIC for t in reader.get_all_topics_and_types())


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

    found, sources, colonies = {}, [], []
    for i, path in enumerate(bags):
        reader = open_bag(path)
        run_info = reader.get_metadata().run_info
        if is_colony_bag(reader):
            rows = generation_rows(reader, int(run_info.get('seed', 0)),
                                   int(run_info.get('colony', i)))
            if not rows:
                raise BagError(f'{path}: no report window on {POPULATION_TOPIC}')
            colonies.append((rows, {'bag': str(path), 'windows': len(rows),
                                    'run_info': run_info, 'problem': reader.problem}))
            continue
        records = trial_records(reader, sender, receiver)
        if not len(records):
            raise BagError(f'{path}: no complete trial (END on {TRIAL_EVENT_TOPIC} and both '
                           f"learners' books)")
        condition = condition_of(run_info)
        found.setdefault(condition, []).append(
            (int(run_info.get('seed', 0)), int(run_info.get('experiment', i)), records))
        sources.append({'bag': str(path), 'condition': condition, 'trials': len(records),
                        'run_info': run_info, 'problem': reader.problem})
    if colonies:
        if found:
            raise BagError("a colony's bags and the mating task's cannot be analyzed together")
        rows = [row for r, _ in colonies for row in r]
        info = colonies[0][1]['run_info']
        return results.write_generations(out_dir, rows, {
            'kind': 'colony_bags', 'seed': info.get('seed'), 'robots': info.get('robots'),
            'colonies': len(colonies), 'bags': [s for _, s in colonies]}, plots=plots)
    runs = {}
    for condition, parts in found.items():
        n = min(len(r) for _, _, r in parts)   # a condition's experiments: equal trial counts
        runs[condition] = (parts[0][0], [e for _, e, _ in parts],
                           np.stack([r[:n] for _, _, r in parts]))
    return results.write_run(out_dir, runs, {'kind': 'bags', 'bags': sources}, plots=plots,
                             n_boot=200)
