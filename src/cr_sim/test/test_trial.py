"""The trial procedure for K experiments: attempts, the IR check, books, truncation, timing,
and the same trials alone or in a batch of any size.
"""
import math

from cr_learner import actions as A
from cr_learner.config import LearnerConfig
from cr_sim.trial import run_trials, TaskConfig, Timing, TrialBatch
from cr_sim.world import WorldConfig
import numpy as np
import pytest

FACING = ((1.0, 1.25, 0.0), (1.5, 1.25, math.pi))            # 0.5 m apart, face to face
TURNED = ((1.0, 1.25, 0.0), (1.5, 1.25, math.pi - 0.7))      # face seen, out of the IR cone
LEARNERS = (LearnerConfig(role='sender'), LearnerConfig(role='receiver'))


def forced(action_sender, action_receiver, task=TaskConfig(), trials=1, poses=FACING,
           use_macros=False):
    """A batch of one experiment whose learners (almost surely) always choose the given
    primitives, starting from ``poses``.
    """
    learners = tuple(LearnerConfig(role=r, use_macros=use_macros) for r in ('sender', 'receiver'))
    b = TrialBatch(task, learners, 7, [0], trials)
    b.bank.theta[0, :, action_sender] = 50.0
    b.bank.theta[1, :, action_receiver] = 50.0
    b.experiment_state['poses'][0] = poses
    return b


def test_facing_robots_mate_at_the_first_attempt_without_moving():
    b = forced(A.STOP_OR_SEND, A.STRAIGHT_AHEAD)
    r = b.run()[0, 0]
    assert r['mated'] and not r['truncated'] and r['steps'] == 1 and r['attempts'] == 1
    assert tuple(r['reward']) == (1.0, 1.0) and tuple(r['learning_steps']) == (1, 1)
    assert tuple(r['learning_time']) == pytest.approx((0.2, 0.2))
    assert r['face'].sum() == 1 and r['face'][2].sum() == 1          # the centre angle bin
    # both learned the +1 of the mating (terminal: delta = 1 - Q(s, a) = 1 - 50 < 0)
    assert b.bank.theta[0, :9, A.STOP_OR_SEND].max() < 50.0
    assert b.bank.theta[1, :9, A.STRAIGHT_AHEAD].max() < 50.0


def test_an_attempt_out_of_the_ir_cone_does_not_mate_and_the_world_moves():
    b = forced(A.STOP_OR_SEND, A.STRAIGHT_AHEAD, TaskConfig(max_steps_per_trial=3),
               poses=TURNED)
    r = b.run()[0, 0]
    assert r['truncated'] and not r['mated'] and r['steps'] == 3 and r['attempts'] >= 1
    assert b.experiment_state['poses'][0][1, 0] < 1.5           # the receiver drove on


def test_truncation_and_cumulative_learning_time():
    b = forced(A.ROTATE_LEFT, A.ROTATE_LEFT, TaskConfig(max_steps_per_trial=5), trials=3)
    rec = b.run()[0]
    assert rec['truncated'].all() and (rec['steps'] == 5).all()
    total = rec['learning_time'].cumsum(axis=0)
    np.testing.assert_allclose(rec['cumulative_learning_time'], total)
    assert (rec['learning_steps'] + rec['search_steps'] == 5).all()


def test_losses_of_vision_are_in_the_books():
    # both rotate in place: each sees the other for a while, then loses it
    b = forced(A.ROTATE_LEFT, A.ROTATE_RIGHT, TaskConfig(max_steps_per_trial=60))
    r = b.run()[0, 0]
    assert r['losses'][0] >= 1 and r['reward'][0] == -r['losses'][0]
    assert r['search_steps'][0] >= 1


def test_an_experiment_is_the_same_alone_or_as_one_of_64():
    task = TaskConfig(max_steps_per_trial=2000)
    alone = [run_trials(task, LEARNERS, 3, [e], 20)[0] for e in (0, 17, 63)]
    batch = TrialBatch(task, LEARNERS, 3, list(range(64)), 20)
    many = batch.run()
    for e, records in zip((0, 17, 63), alone):
        assert many[e].tobytes() == records.tobytes()
    # and again, in another order of the experiments
    shuffled = TrialBatch(task, LEARNERS, 3, [63, 17, 0], 20).run()
    assert shuffled[0].tobytes() == alone[2].tobytes()
    assert shuffled[2].tobytes() == alone[0].tobytes()


def test_weights_are_the_same_alone_or_in_a_batch():
    task = TaskConfig(max_steps_per_trial=2000)
    one = TrialBatch(task, LEARNERS, 5, [9], 10)
    one.run()
    many = TrialBatch(task, LEARNERS, 5, [3, 9, 11], 10)
    many.run()
    assert one.bank.theta[0].tobytes() == many.bank.theta[2].tobytes()
    assert one.bank.visits[1].tobytes() == many.bank.visits[3].tobytes()


def test_trial_n_starts_from_the_same_placement_in_every_condition():
    task = TaskConfig(max_steps_per_trial=300)
    starts = []
    for macros in (True, False):
        learners = tuple(LearnerConfig(role=r, use_macros=macros) for r in ('sender', 'receiver'))
        b = TrialBatch(task, learners, 2, [0], 1)
        starts.append(b.experiment_state['poses'][0].copy())
    np.testing.assert_array_equal(*starts)


def test_rendered_vision_gives_the_same_trials_as_the_analytic_path():
    task = TaskConfig(max_steps_per_trial=800)
    analytic = run_trials(task, LEARNERS, 0, [0], 3)
    rendered = run_trials(TaskConfig(max_steps_per_trial=800, vision='rendered'), LEARNERS, 0,
                          [0], 3)
    assert analytic.tobytes() == rendered.tobytes()


def test_a_computational_delay_keeps_the_previous_command_until_it_starts():
    # frame at 0 s: send; its command starts at 0.24 s, after the frame at 0.2 s: 2 steps
    b = forced(A.STOP_OR_SEND, A.STOP_OR_SEND, TaskConfig(timing=Timing(delay=(0.24, 0.24))))
    r = b.run()[0, 0]
    assert r['mated'] and r['steps'] == 2
    b = forced(A.STOP_OR_SEND, A.STOP_OR_SEND, TaskConfig(timing=Timing(delay=(0.1, 0.1))))
    assert b.run()[0, 0]['steps'] == 1


def test_asynchronous_robots_run_and_differ_from_the_synchronous_ones():
    sync = run_trials(TaskConfig(max_steps_per_trial=2000), LEARNERS, 1, [0], 10)
    task = TaskConfig(max_steps_per_trial=2000, timing=Timing(phase=(0.0, 0.1)))
    async_ = run_trials(task, LEARNERS, 1, [0], 10)
    again = run_trials(task, LEARNERS, 1, [0], 10)
    assert async_.tobytes() == again.tobytes()
    assert async_.tobytes() != sync.tobytes()
    assert async_['mated'].sum() >= 5


@pytest.mark.parametrize('kw', [{'vision': 'x'}, {'max_steps_per_trial': 0},
                                {'a0': (1.0, -1.0)},
                                {'world': WorldConfig(arena_size=3.0)}])
def test_bad_task_config(kw):
    with pytest.raises(ValueError):
        TaskConfig(**kw)


@pytest.mark.parametrize('kw', [{'period': 0.0}, {'phase': (0.0, 0.2)},
                                {'delay': (-1.0, 0.0)}, {'delay': (2.0, 0.0)}])
def test_bad_timing(kw):
    with pytest.raises(ValueError):
        Timing(**kw)


def test_bad_batch():
    with pytest.raises(ValueError):
        TrialBatch(TaskConfig(), LEARNERS[::-1], 0, [0], 1)      # receiver first
    with pytest.raises(ValueError):
        TrialBatch(TaskConfig(), LEARNERS, 0, [0, 0], 1)         # the same experiment twice
    with pytest.raises(ValueError):
        TrialBatch(TaskConfig(), LEARNERS, 0, [0], 0)
