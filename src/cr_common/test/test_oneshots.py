"""GraphNode.create_oneshot: every call made once, in time order, by one timer per clock."""
import random

from cr_common.node import EXECUTORS, GraphNode, make_executor
import pytest
import rclpy
from rclpy.clock import Clock, ClockType


@pytest.mark.parametrize('kind', EXECUTORS)
def test_thousands_of_oneshots_are_called_once_in_time_order_by_one_timer(kind):
    context = rclpy.Context()
    rclpy.init(context=context, args=['--ros-args', '-p', 'use_sim_time:=false'])
    try:
        node = GraphNode('oneshots', context=context)
        timers_before = len(list(node.timers))
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        rng = random.Random(7)
        delays = [rng.choice((0.0, 0.001, 0.002, 0.005, 0.01, 0.02)) for _ in range(3000)]
        called = []
        for n, delay in enumerate(delays):
            node.create_oneshot(delay, lambda n=n: called.append(n), clock=wall)
        # a call that schedules another, on the node's own clock
        node.create_oneshot(0.0, lambda: node.create_oneshot(0.001, lambda: called.append(-1)))
        assert len(list(node.timers)) == timers_before + 2     # one per clock, whatever the n
        executor = make_executor(context, kind)
        executor.add_node(node)
        for _ in range(200000):                 # a bound on the spins, not on the wall time
            if len(called) == len(delays) + 1:
                break
            executor.spin_once(timeout_sec=0.05)
        assert sorted(called) == [-1] + list(range(len(delays)))     # each once
        order = [n for n in called if n >= 0]
        # calls at one delay keep their order; a shorter delay never comes after a longer one
        # scheduled at the same moment (all were scheduled within a few ms)
        for delay in set(delays):
            same = [n for n in order if delays[n] == delay]
            assert same == sorted(same)
        assert len(list(node.timers)) == timers_before + 2
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
