"""The learner node: every refused state counted through the shared ``GraphNode.reject()``, and
a corrupt checkpoint refused in one line.

A state that passes ``validate_visual_state`` but that the core refuses (``Agent.step`` raises
ValueError) was once counted by hand, without reject()'s log line; it must go the one way
every other refusal goes: ``rejected_state`` on /diagnostics and one throttled warning.
"""
from cr_common.node import ParameterError
from cr_common.validate import stamp_ns
from cr_interfaces.msg import TrialEvent, VisualState as VisualStateMsg
from cr_learner import checkpoint
from cr_learner.learner_node import LearnerNode
import pytest
import rclpy

pytestmark = pytest.mark.ros


@pytest.fixture
def learner():
    rclpy.init(args=['--ros-args', '-p', 'use_sim_time:=false', '-r', '__ns:=/cr1'])
    node = LearnerNode()
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown()


def test_a_state_the_core_refuses_is_counted_through_reject(learner, monkeypatch):
    rejected = []
    monkeypatch.setattr(learner, 'reject', lambda why, detail='': rejected.append((why, detail)))

    def refuse(state):
        raise ValueError('angle and size of a visible state must be finite and in [0, 1]')
    monkeypatch.setattr(learner.agent, 'step', refuse)
    msg = VisualStateMsg(feature=VisualStateMsg.FACE, angle=0.5, size=0.5)
    msg.header.frame_id = 'cr1/camera'
    msg.header.stamp = learner.get_clock().now().to_msg()
    steps = learner.counters['steps']
    learner.on_state(msg)
    assert rejected == [('state', 'angle and size of a visible state must be finite and in '
                                  '[0, 1]')]
    assert learner.counters['steps'] == steps


def test_a_learner_resumed_from_a_corrupt_checkpoint_is_refused_in_one_line(tmp_path):
    """Like the simulator's state file: a ParameterError (cr_common.node.run: one [FATAL]
    line, exit code 2), not a traceback.
    """
    path = tmp_path / 'cr1_learner.npz'
    path.write_bytes(b'PK\x03\x04 not a whole checkpoint')
    rclpy.init(args=['--ros-args', '-p', 'resume:=true', '-p', f'checkpoint:={path}'])
    try:
        with pytest.raises(ParameterError, match=f"^checkpoint '{path}': ") as err:
            LearnerNode()
        assert '\n' not in str(err.value)
    finally:
        rclpy.shutdown()


# -- a trial ended while a learner was down (supervision) -------------------------------------
BASE_NS = 1_000 * 10**9     # sim time of the tests' first state
STEP_NS = 200_000_000


def stamped(msg, ns: int):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
    return msg


def event(kind: int, trial: int, ns: int, steps: int = 0):
    return stamped(TrialEvent(kind=kind, trial=trial, steps=steps, truncated=True), ns)


def run_trial(node, trial: int, first_ns: int, steps: int = 6) -> int:
    """States of ``steps`` control steps from ``first_ns``, then the END (truncated); the
    END's stamp.
    """
    for k in range(steps):
        msg = VisualStateMsg(feature=VisualStateMsg.FACE, angle=0.1 + 0.1 * k, size=0.3)
        msg.header.frame_id = 'cr1/camera'
        node.on_state(stamped(msg, first_ns + k * STEP_NS))
    end = first_ns + steps * STEP_NS
    node.on_trial_event(event(TrialEvent.END, trial, end, steps))
    return end


def sim_time_node(tmp_path, resume: bool):
    rclpy.init(args=['--ros-args', '-r', '__ns:=/cr1', '-p', 'use_sim_time:=true',
                     '-p', f'checkpoint:={tmp_path / "cr1_learner.npz"}',
                     '-p', 'checkpoint_every:=0', '-p', f'resume:={str(resume).lower()}'])
    node = LearnerNode()
    node.clock_ns = lambda: 10 ** 15            # no input is from the future here
    books = []
    node.trial_pub.publish = books.append
    return node, books


def close(node):
    node.destroy_node()
    rclpy.shutdown()


def test_a_learner_started_again_after_its_trials_end_asks_for_that_trial_again(tmp_path):
    """Started again from the checkpoint of trial 1's start, it gets the END of trial 1 (the
    simulator ended it while the learner was down): it did not run that trial, so it answers
    with the books of trial 0 stamped as that END, learns nothing, and stays in trial 1.
    """
    node, _ = sim_time_node(tmp_path, resume=False)
    try:
        node.on_trial_event(event(TrialEvent.START, 0, BASE_NS))
        run_trial(node, 0, BASE_NS)
        books_0 = node.books_msg
    finally:
        close(node)
    node, books = sim_time_node(tmp_path, resume=True)
    try:
        steps = node.agent.n_steps
        end = event(TrialEvent.END, 1, BASE_NS + 40 * STEP_NS, steps=9)
        node.on_trial_event(end)
        assert node.counters['trials_lost'] == 1
        assert (books[-1].trial, books[-1].next_trial) == (0, 1)
        assert books[-1].reward == books_0.reward
        assert books[-1].header.stamp == end.header.stamp
        assert (node.trial, node.agent.n_steps) == (1, steps)
    finally:
        close(node)


def test_the_other_learner_goes_back_to_the_trial_placed_again_after_its_end(tmp_path):
    """Past the END of trial 1, a START of trial 1 stamped later: back to the state at trial
    1's start, answered with the books of trial 0; the trial run again gives the same books.
    """
    node, books = sim_time_node(tmp_path, resume=False)
    try:
        node.on_trial_event(event(TrialEvent.START, 0, BASE_NS))
        end_0 = run_trial(node, 0, BASE_NS)
        books_0 = node.books_msg
        at_start = node.agent.get_state()
        end_1 = run_trial(node, 1, end_0 + STEP_NS)
        first_run = books[-1]
        assert (first_run.trial, node.trial) == (1, 2)
        again = end_1 + STEP_NS
        node.on_trial_event(event(TrialEvent.START, 1, again))
        assert node.trial == 1
        assert (books[-1].trial, books[-1].next_trial) == (0, 1)
        assert books[-1].reward == books_0.reward
        assert stamp_ns(books[-1].header.stamp) == again
        state = node.agent.get_state()
        assert all((state[k] == at_start[k]).all() for k in ('theta', 'traces', 'visits'))
        assert state['record'] == at_start['record']
        # checkpointed where it went back: a learner started again now is in trial 1
        assert checkpoint.load(str(tmp_path / 'cr1_learner.npz')).n_trials - 1 == 1
        run_trial(node, 1, again)
        second_run = books[-1]
        assert (second_run.trial, second_run.reward, second_run.learning_steps) == (
            1, first_run.reward, first_run.learning_steps)
        assert node.counters['replaced'] == 1
    finally:
        close(node)
