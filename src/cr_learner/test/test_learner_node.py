"""The learner node: every refused state counted through the shared ``GraphNode.reject()``, and
a corrupt checkpoint refused in one line.

A state that passes ``validate_visual_state`` but that the core refuses (``Agent.step`` raises
ValueError) was once counted by hand, without reject()'s log line; it must go the one way
every other refusal goes: ``rejected_state`` on /diagnostics and one throttled warning.
"""
from cr_common.node import ParameterError
from cr_interfaces.msg import VisualState as VisualStateMsg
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
