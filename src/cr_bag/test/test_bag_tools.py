"""cr_bag: info / analyze / reindex on bags written with the bag core (no graph running)."""
import csv
import json
import math
import subprocess

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from cr_interfaces.msg import Decision, TrialEvent, VisualState
from cr_bag import bag
from cr_bag.cli import analyze, condition_of, trial_records
from cr_common.processes import find_executable

TRIALS = 25
STEP_NS = 200_000_000
T0 = 1_000_000_000_000


def stamp(msg, ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    return msg


def synthetic_run(path, trials=TRIALS, run_info=None):
    """A bag of the graph's topics for ``trials`` trials; returns the expected records.

    Trial k lasts k + 3 steps: the sender sees nothing at its first step (search, reward -1
    when k is odd), the LED at the second, the face at the others (angle and size sweep);
    it attempts at its last step; every third trial is truncated instead of mated.
    """
    w = bag.BagWriter(path, run_info=run_info)
    for topic, cls in (('/trial_event', TrialEvent), ('/cr1/vision/state', VisualState),
                       ('/cr1/learner/decision', Decision), ('/cr2/learner/decision', Decision)):
        w.add_topic(topic, f'cr_interfaces/msg/{cls.__name__}', [bag.qos_profile()])

    def put(topic, msg, ns):
        w.write(topic, serialize_message(msg), ns)

    expected = []
    t = T0
    step = 0
    for k in range(trials):
        # as the simulator stamps it: with the stamp of the trial's first step
        put('/trial_event', stamp(TrialEvent(kind=TrialEvent.START, trial=k), t + STEP_NS), t)
        n = k + 3
        face = np.zeros((5, 5), dtype=int)
        learning = [0, 0]
        losses = [0, 0]
        for s in range(n):
            t += STEP_NS
            if s == 0:
                state = VisualState(feature=VisualState.NONE, angle=math.nan, size=math.nan)
            elif s == 1:
                state = VisualState(feature=VisualState.LED, angle=0.5, size=0.5)
            else:
                state = VisualState(feature=VisualState.FACE, angle=(s % 5) / 5 + 0.1,
                                    size=(k % 5) / 5 + 0.05)
                face[s % 5, k % 5] += 1
            put('/cr1/vision/state', stamp(state, t), t)
            seen = state.feature != VisualState.NONE
            for robot in (1, 2):
                reward = -1.0 if (s == 0 and k % 2 == 1 and robot == 1) else 0.0
                d = Decision(trial=k, step=step, action=0, learning=seen, searching=not seen,
                             attempt=robot == 1 and s == n - 1, reward=reward)
                put(f'/cr{robot}/learner/decision', stamp(d, t), t + 1)
                learning[robot - 1] += int(seen)
                losses[robot - 1] += int(reward < 0)
            step += 1
        truncated = k % 3 == 2
        bonus = 0.0 if truncated else 1.0
        reward = [bonus - losses[0], bonus - losses[1]]
        lt = [0.2 * learning[0], 0.2 * learning[1]]
        put('/trial_event', stamp(TrialEvent(kind=TrialEvent.END, trial=k, reward=reward,
                                             actions=learning, learning_time=lt,
                                             truncated=truncated), t), t + 2)
        expected.append(dict(trial=k, steps=n, reward=tuple(reward), actions=tuple(learning),
                             losses=tuple(losses), search=(1, 1), truncated=truncated,
                             lt=tuple(lt), face=face))
    # a trial that never ended is left out
    put('/trial_event', stamp(TrialEvent(kind=TrialEvent.START, trial=trials), t + STEP_NS), t + 3)
    w.close()
    return expected


def test_trial_records_from_a_bag(tmp_path):
    expected = synthetic_run(tmp_path / 'run')
    records = trial_records(bag.BagReader(tmp_path / 'run'))
    assert len(records) == TRIALS
    cumulative = 0.0
    for r, e in zip(records, expected):
        cumulative += e['lt'][0]
        assert (r.trial, r.steps, r.truncated, r.mated) == (
            e['trial'], e['steps'], e['truncated'], not e['truncated'])
        assert r.reward == e['reward'] and r.actions == e['actions']
        assert r.losses == e['losses'] and r.search_steps == e['search']
        assert r.attempts == 1 and r.learning_time == pytest.approx(e['lt'])
        assert r.cumulative_learning_time[0] == pytest.approx(cumulative)
        assert r.learning_steps == e['actions']
        np.testing.assert_array_equal(r.face_visits, e['face'])


def test_analyze_writes_the_batch_outputs(tmp_path):
    expected = synthetic_run(tmp_path / 'run', run_info={'condition': 'macros', 'seed': 5})
    res = analyze([str(tmp_path / 'run')], str(tmp_path / 'out'))
    for name in ('trials.csv', 'summary.json', 'fig3_reward.png', 'fig4_states.png',
                 'actions_per_mating.png'):
        assert (tmp_path / 'out' / name).stat().st_size > 0, name
    with open(tmp_path / 'out' / 'trials.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == TRIALS
    assert [float(r['reward_sender']) for r in rows] == [e['reward'][0] for e in expected]
    assert rows[0]['condition'] == 'macros' and rows[0]['seed'] == '5'
    summary = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    stats = summary['conditions']['macros']
    assert stats['runs'] == 1 and stats['trials'] == TRIALS
    assert stats['mated_trials'] == sum(not e['truncated'] for e in expected)
    early = sum(e['face'] for e in expected[:20]).astype(float)
    end = sum(e['face'] for e in expected[-20:]).astype(float)
    assert np.allclose(stats['state_distribution_early'], early / early.sum(), atol=1e-4)
    assert np.allclose(stats['state_distribution_end'], end / end.sum(), atol=1e-4)
    assert summary['bags'][0]['run_info'] == {'condition': 'macros', 'seed': 5}
    assert res.data['macros'].reward.shape == (1, TRIALS)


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
