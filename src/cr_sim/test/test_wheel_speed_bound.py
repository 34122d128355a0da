"""The bound of a wheel's speed has one default: the configuration's ``world.max_wheel_speed``.

The world (``WorldConfig``), the simulator (through the configuration) and the wheels node
once had three defaults that disagreed (1.0, 0.25 and 0.25 m/s); all now take
``cr_common.robots.MAX_WHEEL_SPEED``, the configuration key's default.
"""
from cr_learner.wheels_node import WheelsNode
from cr_sim.config import defaults, ENTRIES
from cr_sim.world import WorldConfig
import pytest
import rclpy
from rclpy.parameter import Parameter

KEY = 'world.max_wheel_speed'


def entry():
    return next(e for e in ENTRIES if e.key == KEY)


def test_the_world_takes_the_configurations_default():
    assert WorldConfig().max_wheel_speed == defaults()[KEY] == 0.25
    assert defaults().task().world.max_wheel_speed == defaults()[KEY]


@pytest.mark.ros
def test_the_wheels_node_takes_the_configurations_default_and_range():
    rclpy.init(args=[])
    try:
        node = WheelsNode()
        try:
            assert node.max_speed == defaults()[KEY]
            ranges = node.describe_parameter('max_wheel_speed').floating_point_range
            assert (ranges[0].from_value, ranges[0].to_value) == (entry().low, entry().high)
            assert not node.set_parameters([Parameter('max_wheel_speed', value=entry().high * 2)])[
                0].successful
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown()
