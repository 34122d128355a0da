"""The simulator node places an ended trial again when a learner did not run it (supervision).

A learner started again after the END of trial n answers that END with the books of the trial
before, stamped as the END (cr_learner.learner_node): the simulator places trial n again --
a START stamped later than the END, the robots as they began it, counted once -- and runs it
when both learners have answered that START, whatever books of earlier publishes are still on
their way.
"""
from cr_common.robots import STEP_SECONDS
from cr_common.validate import stamp_ns
from cr_interfaces.msg import TrialBooks
from cr_sim.sim_node import SimulatorNode
import pytest
import rclpy

pytestmark = pytest.mark.ros
STEP_NS = round(STEP_SECONDS * 1e9)


@pytest.fixture
def simulator():
    rclpy.init(args=['--ros-args', '-p', 'trials:=3', '-p', 'use_sim_time:=false'])
    node = SimulatorNode()
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown()


def books(trial: int, stamp) -> TrialBooks:
    msg = TrialBooks(trial=trial, next_trial=trial + 1)
    msg.header.stamp = stamp
    return msg


def test_an_ended_trial_a_learner_did_not_run_is_placed_again(simulator):
    simulator.begin_trial()                           # trial 0
    start = simulator.sim.counters()
    simulator.timekeeper.set_clock(simulator.timekeeper.clock_ns() + 7 * STEP_NS)  # 7 steps
    simulator.end_trial(truncated=True)
    end = simulator.end_event.header.stamp
    assert (simulator.phase, simulator.counters['trials']) == ('between_trials', 1)
    simulator.on_books(1, books(0, end))              # the receiver ran it
    simulator.on_books(0, books(-1, end))             # the sender did not (started again)
    simulator.on_tick()
    assert simulator.phase == 'placing'
    assert simulator.start_event.trial == 0
    assert stamp_ns(simulator.start_event.header.stamp) > stamp_ns(end)
    assert simulator.sim.counters() == start          # the same draws as the first time
    assert (simulator.counters['trials'], simulator.counters['replaced']) == (0, 1)
    again = simulator.start_event.header.stamp
    simulator.on_books(1, books(0, end))              # a publish of before, late: no answer
    simulator.on_books(1, books(-1, again))           # the receiver went back: it answers
    assert simulator.phase == 'placing'
    simulator.on_books(0, books(-1, again))
    assert simulator.phase == 'running'


def test_books_of_the_trial_before_that_answer_no_end_place_nothing_again(simulator):
    """The sender's books of the trial before, published before the END (a repeat while it
    waited), are no sign that it lost the trial.
    """
    simulator.begin_trial()
    before = simulator.start_event.header.stamp
    simulator.end_trial(truncated=True)          # reset at its first step: END == START stamp
    simulator.on_books(0, books(-1, before))
    simulator.on_tick()
    assert simulator.phase == 'between_trials'
    assert simulator.counters['replaced'] == 0
