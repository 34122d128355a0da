"""wheels: the learner's decision -> the base's velocity command per Table I, limits, a watchdog.

Subscribes ``learner/decision`` (cr_interfaces/Decision); publishes ``cmd_vel``
(geometry_msgs/TwistStamped, the standard command of a differential-drive base, as ROS 2
Jazzy's diff_drive_controller takes it: stamped with the decision's stamp, frame
``base_frame``, ``<namespace>/base_link`` by default). The mapping is
:func:`cr_learner.actions.wheel_velocities` (Table I, pairs read as (right, left)), each
wheel clipped to ``max_wheel_speed`` (the configuration's ``world.max_wheel_speed``), then
:func:`cr_common.diff_drive.twist_from_wheels` with ``wheel_base`` (``world.wheel_base``):
linear.x m/s forward, angular.z rad/s counter-clockwise.
When no decision has arrived for ``watchdog_timeout`` seconds of the node's clock (the
graph's, with ``use_sim_time``), the robot is stopped: a zero twist stamped with the node's
clock, repeated every ``watchdog_timeout`` until decisions come back. ``watchdog_timeout``
0 is no watchdog: the lockstep graph (cr_sim.config.graph_parameters) needs none, its
simulator holds each step until the step's own command comes, and a stop there would carry
the open step's stamp (the node's clock is the step's) and could be taken for its command.

A decision is checked whole before it drives anything (:func:`cr_common.validate
.validate_decision`) and a refused one is counted on ``/diagnostics`` as
``rejected_<why>``: an action outside 0..8 (``action``); any other field out of its bounds,
a NaN or an absurd value (``decision``); another robot's camera frame (``frame``); a stamp
malformed (``stamp``) or more than ``future_tolerance`` ahead of the node's clock
(``future``).

A colony robot's wheels (``mode:=colony``, docs/evolution.md) take its agent's
``colony/decision`` (cr_interfaces/ColonyDecision) instead: the same mapping of its action,
the same checks of the action, frame and stamp.

    ros2 run cr_learner wheels --ros-args -r __ns:=/cr1
"""
import sys

from cr_common.diff_drive import twist_from_wheels
from cr_common.node import float_param, GraphNode, param, run, STEP_QUEUE
from cr_common.robots import MAX_WHEEL_SPEED, MAX_WHEEL_SPEED_RANGE, WHEEL_BASE
from cr_common.validate import (DECISION_REASONS, validate_colony_decision, validate_decision,
                                validate_frame, validate_stamp)
from cr_interfaces.msg import ColonyDecision, Decision
from cr_learner.actions import wheel_velocities
from geometry_msgs.msg import TwistStamped
from std_msgs.msg import Header


class WheelsNode(GraphNode):

    def __init__(self, **kwargs):
        super().__init__('wheels', **kwargs)
        self.max_speed = float_param(self, 'max_wheel_speed', MAX_WHEEL_SPEED,
                                     *MAX_WHEEL_SPEED_RANGE, "m/s, limit of each wheel's speed")
        self.wheel_base = float_param(self, 'wheel_base', WHEEL_BASE, 0.05, 0.5,
                                      'm, the distance between the wheels')
        timeout = float_param(self, 'watchdog_timeout', 1.0, 0.0, 60.0,
                              's without a decision before the robot is stopped (0 = never)')
        self.camera_frame = self.declare_camera_frame('decisions')
        self.base_frame = param(self, 'base_frame', '',
                                "header.frame_id of cmd_vel ('' = <namespace>/base_link)") or \
            f'{self.get_namespace().strip("/")}/base_link'.lstrip('/')
        self.future_tolerance = self.declare_future_tolerance('a decision')
        self.counters = {'commands': 0, 'watchdog_stops': 0, 'clipped': 0}
        self.counters.update({f'rejected_{why}': 0 for why in DECISION_REASONS})
        colony = param(self, 'mode', 'mating', 'mating (learner/decision) or colony '
                       "(colony/decision, a colony agent's)", ('mating', 'colony')) == 'colony'
        self.cmd_pub = self.create_publisher(TwistStamped, 'cmd_vel', STEP_QUEUE)
        self.validate = validate_colony_decision if colony else validate_decision
        if colony:
            self.create_subscription(ColonyDecision, 'colony/decision', self.on_decision,
                                     STEP_QUEUE)
        else:
            self.create_subscription(Decision, 'learner/decision', self.on_decision,
                                     STEP_QUEUE)
        self.watchdog = self.create_timer(timeout, self.on_watchdog) if timeout > 0 else None

    def on_decision(self, msg: Decision | ColonyDecision) -> None:
        why = (self.validate(msg) or validate_frame(msg.header, self.camera_frame)
               or validate_stamp(msg.header.stamp, self.clock_ns(),
                                 self.future_tolerance))
        if why is not None:
            self.reject(why, f'decision: {msg}')
            return
        if self.watchdog is not None:
            self.watchdog.reset()
        right, left = wheel_velocities(msg.action)
        limited = (max(-self.max_speed, min(self.max_speed, v)) for v in (right, left))
        right_l, left_l = limited
        if (right_l, left_l) != (right, left):
            self.counters['clipped'] += 1
        self.counters['commands'] += 1
        self.cmd_pub.publish(self.command(msg.header.stamp, right_l, left_l))

    def command(self, stamp, right: float, left: float) -> TwistStamped:
        cmd = TwistStamped(header=Header(stamp=stamp, frame_id=self.base_frame))
        cmd.twist.linear.x, cmd.twist.angular.z = twist_from_wheels(right, left, self.wheel_base)
        return cmd

    def on_watchdog(self) -> None:
        self.counters['watchdog_stops'] += 1
        self.cmd_pub.publish(self.command(self.get_clock().now().to_msg(), 0.0, 0.0))


def main(args=None):
    return run(WheelsNode, args)


if __name__ == '__main__':
    sys.exit(main())
