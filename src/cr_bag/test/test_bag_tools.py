"""cr_bag: info / analyze / reindex on bags written with the bag core (no graph running)."""
import csv
import json
import subprocess

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from cr_interfaces.msg import TrialBooks, TrialEvent
from cr_bag.analysis import analyze, condition_of, trial_records
from cr_bag.reader import open_bag
from cr_bag.schema import StorageOptions, TopicMetadata, qos_profile, run_custom_data
from cr_bag.writer import SequentialWriter
from cr_common.processes import find_executable

TRIALS = 25
STEP_NS = 200_000_000
T0 = 1_000_000_000_000


def stamp(msg, ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    return msg


def synthetic_run(path, trials=TRIALS, run_info=None):
    """A bag of the graph's trial topics for ``trials`` trials; returns the expected records.

    Trial k lasts k + 3 steps; every third is truncated, the others mated; the learners'
    books: the sender lost vision once in odd trials, both saw the face in k + 1 cells.
    """
    w = SequentialWriter()
    w.open(StorageOptions(str(path), custom_data=run_custom_data(run_info) if run_info else {}))
    for topic, cls in (('/trial_event', TrialEvent), ('/cr1/learner/trial', TrialBooks),
                       ('/cr2/learner/trial', TrialBooks)):
        w.create_topic(TopicMetadata(0, topic, f'cr_interfaces/msg/{cls.__name__}', 'cdr',
                                     [qos_profile()]))

    def put(topic, msg, ns):
        w.write(topic, serialize_message(msg), ns)

    expected = []
    t = T0
    for robot in (1, 2):      # ready for trial 0: not a trial's books
        put(f'/cr{robot}/learner/trial', TrialBooks(trial=-1, next_trial=0), t)
    for k in range(trials):
        put('/trial_event', stamp(TrialEvent(kind=TrialEvent.START, trial=k), t), t)
        n = k + 3
        t += n * STEP_NS
        truncated = k % 3 == 2
        put('/trial_event', stamp(TrialEvent(kind=TrialEvent.END, trial=k, steps=n,
                                             truncated=truncated), t), t + 1)
        face = np.zeros(25, dtype=int)
        face[:k % 25 + 1] = 1
        books = []
        for robot in (1, 2):
            losses = int(robot == 1 and k % 2 == 1)
            b = TrialBooks(trial=k, next_trial=k + 1, mated=not truncated,
                           reward=(0.0 if truncated else 1.0) - losses, losses=losses,
                           learning_steps=n - losses, search_steps=losses,
                           attempts=int(robot == 1), face=face.tolist())
            put(f'/cr{robot}/learner/trial', b, t + 2 + robot)
            books.append(b)
        expected.append(dict(trial=k, steps=n, truncated=truncated, books=books,
                             face=face.reshape(5, 5)))
    # a trial that never ended is left out
    put('/trial_event', stamp(TrialEvent(kind=TrialEvent.START, trial=trials), t), t + 5)
    w.close()
    return expected


def test_trial_records_from_a_bag(tmp_path):
    expected = synthetic_run(tmp_path / 'run')
    records = trial_records(open_bag(tmp_path / 'run'))
    assert len(records) == TRIALS
    cumulative = [0.0, 0.0]
    for r, e in zip(records, expected):
        assert (r['trial'], r['steps'], r['truncated'], r['mated']) == (
            e['trial'], e['steps'], e['truncated'], not e['truncated'])
        for i, b in enumerate(e['books']):
            cumulative[i] += 0.2 * b.learning_steps
            assert r['reward'][i] == b.reward and r['losses'][i] == b.losses
            assert r['learning_steps'][i] == b.learning_steps
            assert r['search_steps'][i] == b.search_steps
            assert r['learning_time'][i] == pytest.approx(0.2 * b.learning_steps)
            assert r['cumulative_learning_time'][i] == pytest.approx(cumulative[i])
        assert r['attempts'] == 1
        np.testing.assert_array_equal(r['face'], e['face'])


def test_a_trial_without_both_books_ends_the_records(tmp_path):
    synthetic_run(tmp_path / 'run', trials=4)
    path = tmp_path / 'cut'
    reader = open_bag(tmp_path / 'run')
    w = SequentialWriter()
    w.open(StorageOptions(str(path)))
    for topic in reader.get_all_topics_and_types():
        w.create_topic(topic)
    while reader.has_next():
        topic, data, t = reader.read_next()
        if not (topic == '/cr2/learner/trial' and reader.decode(topic, data).trial == 2):
            w.write(topic, data, t)
    w.close()
    assert [int(r['trial']) for r in trial_records(open_bag(path))] == [0, 1]


def test_analyze_writes_the_run_folder(tmp_path):
    expected = synthetic_run(tmp_path / 'run', run_info={'condition': 'macros', 'seed': 5})
    summary = analyze([str(tmp_path / 'run')], str(tmp_path / 'out'))
    for name in ('trials.csv', 'summary.json', 'fig3_reward.png', 'fig4_states.png',
                 'actions_per_mating.png'):
        assert (tmp_path / 'out' / name).stat().st_size > 0, name
    with open(tmp_path / 'out' / 'trials.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == TRIALS
    assert [float(r['reward_sender']) for r in rows] == [e['books'][0].reward for e in expected]
    assert rows[0]['condition'] == 'macros' and rows[0]['seed'] == '5'
    written = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    stats = written['conditions']['macros']
    assert stats['runs'] == 1 and stats['trials'] == TRIALS
    assert stats['mated_trials'] == sum(not e['truncated'] for e in expected)
    early = sum(e['face'] for e in expected[:20]).astype(float)
    end = sum(e['face'] for e in expected[-20:]).astype(float)
    assert np.allclose(stats['state_distribution_early'], early / early.sum(), atol=1e-4)
    assert np.allclose(stats['state_distribution_end'], end / end.sum(), atol=1e-4)
    assert written['run']['bags'][0]['run_info'] == {'condition': 'macros', 'seed': 5}
    assert summary['conditions'] == written['conditions']


def test_condition_of_run_info():
    assert condition_of({'condition': 'no_macros'}) == 'no_macros'
    assert condition_of({'use_macros': True}) == 'macros'
    assert condition_of({'use_macros': False}) == 'no_macros'
    assert condition_of({}) == 'bag'


def run_cr_bag(*args):
    return subprocess.run([str(find_executable('cr_bag', 'cr_bag')), *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def test_cr_bag_command_line(tmp_path):
    synthetic_run(tmp_path / 'run', trials=3, run_info={'seed': 1})
    out = run_cr_bag('info', tmp_path / 'run')
    assert out.returncode == 0, out.stderr
    assert 'Topic: /trial_event' in out.stdout and 'Count: 7' in out.stdout
    assert 'Storage id:          mcap' in out.stdout and '"seed": 1' in out.stdout
    out = run_cr_bag('analyze', tmp_path / 'run', '--out', tmp_path / 'out', '--no-plots')
    assert out.returncode == 0, out.stderr
    assert (tmp_path / 'out' / 'trials.csv').is_file()
    out = run_cr_bag('reindex', tmp_path / 'run')
    assert out.returncode == 0 and 'rebuilt' in out.stdout, out.stderr
    for bad in (tmp_path / 'missing', tmp_path / 'out'):
        out = run_cr_bag('info', bad)
        assert out.returncode == 1
        assert out.stderr.startswith('cr_bag: error: ') and out.stderr.count('\n') == 1, \
            out.stderr
