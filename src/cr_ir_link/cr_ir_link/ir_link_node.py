"""ir_link: one robot's side of the IR handshake (:mod:`cr_ir_link.protocol`) on the graph.

Topics, relative to the robot's namespace (``/cr1`` the sender, ``/cr2`` the receiver):

* subscribes ``learner/decision`` (cr_interfaces/Decision): ``attempt`` starts a handshake
  on the sender; its ``header.stamp`` is the attempt stamp every frame and result carry;
* subscribes ``ir/rx`` (cr_interfaces/IrFrame): frames the channel delivered to this robot;
* publishes ``ir/tx`` (cr_interfaces/IrFrame): frames this robot emits into the channel;
* publishes ``mating_result`` (cr_interfaces/MatingResult): every ended handshake;
* publishes ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): the counters, every 1 s of
  wall time and at shutdown.

Timeouts run on the node's clock (sim time with ``use_sim_time``).

    ros2 run cr_ir_link ir_link --ros-args -r __ns:=/cr1 -p robot_id:=1 -p partner_id:=2 \\
        -p role:=sender -p payload:="'{\\"alpha\\": 0.125}'"
"""
import signal
import sys

import rclpy
import rclpy.duration
import rclpy.logging
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from cr_interfaces.msg import Decision, IrFrame, MatingResult
from cr_ir_link import protocol


def to_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def to_stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def frame_from_msg(msg: IrFrame) -> protocol.Frame:
    return protocol.Frame(msg.from_id, msg.to_id, msg.sequence, msg.kind, bytes(msg.payload),
                          msg.checksum, to_ns(msg.header.stamp))


def frame_to_msg(frame: protocol.Frame) -> IrFrame:
    msg = IrFrame(from_id=frame.from_id, to_id=frame.to_id, sequence=frame.sequence,
                  kind=frame.kind, payload=list(frame.payload), checksum=frame.checksum)
    msg.header.stamp = to_stamp(frame.stamp_ns)
    return msg


def outcome_to_msg(outcome: protocol.Outcome) -> MatingResult:
    msg = MatingResult(sequence=outcome.sequence, success=outcome.success,
                       partner_id=outcome.partner_id,
                       partner_payload=list(outcome.partner_payload), reason=outcome.reason)
    msg.header.stamp = to_stamp(outcome.stamp_ns)
    return msg


def diagnostics_msg(name: str, hardware_id: str, counters: protocol.Counters,
                    stamp: Time, final: bool = False) -> DiagnosticArray:
    counts = counters.as_dict()
    rejected = sum(v for k, v in counts.items() if k.startswith('frames_rejected_'))
    status = DiagnosticStatus(
        level=DiagnosticStatus.OK, name=name, hardware_id=hardware_id,
        message=f"{counts.get('matings', 0)} matings, {rejected} frames rejected"
                + (' (final)' if final else ''),
        values=[KeyValue(key=k, value=str(v)) for k, v in sorted(counts.items())])
    msg = DiagnosticArray(status=[status])
    msg.header.stamp = stamp
    return msg


class ConfigError(Exception):
    """An invalid parameter: the node stops at start with this message."""


class IrLinkNode(Node):
    """Wires :class:`protocol.Handshake` to topics, a timeout timer and /diagnostics."""

    def __init__(self):
        super().__init__('ir_link')
        robot_id = self._declare('robot_id', 1, 'id of this robot (1 = sender, 2 = receiver)',
                                 integer_range=[IntegerRange(from_value=1, to_value=255, step=1)])
        partner_id = self._declare('partner_id', 2, 'id of the partner robot, not robot_id',
                                   integer_range=[IntegerRange(from_value=1, to_value=255, step=1)])
        role = self._declare('role', protocol.SENDER, 'sender or receiver',
                             additional_constraints="one of 'sender', 'receiver'")
        timeout = self._declare('timeout', 0.1, 's of the node clock to wait for an answer',
                                floating_point_range=[FloatingPointRange(
                                    from_value=0.001, to_value=10.0, step=0.0)],
                                additional_constraints='0.001 < timeout <= 10')
        payload = self._declare('payload', '{}', "this robot's learning meta-parameters, "
                                'sent to the partner', additional_constraints='a JSON string')
        try:
            self.link = protocol.Handshake(robot_id, partner_id, role, timeout,
                                           protocol.encode_payload(payload))
        except ValueError as err:
            raise ConfigError(str(err)) from None

        self._tx = self.create_publisher(IrFrame, 'ir/tx', 10)
        self._result = self.create_publisher(MatingResult, 'mating_result', 10)
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Decision, 'learner/decision', self._on_decision, 10)
        self.create_subscription(IrFrame, 'ir/rx', self._on_frame, 10)
        # checks the deadline of a pending exchange on the node clock; runs only while one is
        self._timeout_timer = self.create_timer(max(timeout / 10.0, 0.001), self._on_timer)
        self._timeout_timer.cancel()
        self.create_timer(1.0, self.publish_diagnostics,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'{role} {robot_id} <-> partner {partner_id}, timeout {timeout} s')

    def _declare(self, name, default, description, **ranges):
        try:
            value = self.declare_parameter(name, default, ParameterDescriptor(
                description=description, **ranges)).value
        except ParameterException as err:  # wrong type, out of range
            raise ConfigError(f"parameter '{name}': {err}") from None
        return value

    def _now(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_decision(self, msg: Decision):
        if msg.attempt:
            self._handle(self.link.on_attempt(self._now(), to_ns(msg.header.stamp)))

    def _on_frame(self, msg: IrFrame):
        try:
            frame = frame_from_msg(msg)
        except Exception:  # noqa: BLE001 — bad contents must never stop the node
            self.link.counters.reject('malformed')
            return
        self._handle(self.link.on_frame(frame, self._now()))

    def _on_timer(self):
        self._handle(([], self.link.on_time(self._now())))

    def _handle(self, result):
        frames, outcomes = result
        for frame in frames:
            self._tx.publish(frame_to_msg(frame))
        for outcome in outcomes:
            self._result.publish(outcome_to_msg(outcome))
            if outcome.success:   # rclpy: one severity per logging call site
                self.get_logger().info(f'handshake {outcome.sequence}: mating')
            else:
                self.get_logger().warn(f'handshake {outcome.sequence}: failed ({outcome.reason})',
                                       throttle_duration_sec=5.0)
        if self.link.pending is None:
            self._timeout_timer.cancel()
        elif self._timeout_timer.is_canceled():
            self._timeout_timer.reset()

    def publish_diagnostics(self, final: bool = False):
        self._diagnostics.publish(diagnostics_msg(
            self.get_fully_qualified_name(), f'cr{self.link.robot_id}', self.link.counters,
            self.get_clock().now().to_msg(), final))


def _raise_keyboard_interrupt(signum, frame):
    raise KeyboardInterrupt


def main(args=None):
    # our own signal handling keeps the context alive, so the last /diagnostics get out
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as err:  # noqa: BLE001 — e.g. an unparsable -p override: no traceback
        hint = ('; quote a JSON payload for YAML: -p payload:="\'{...}\'"'
                if 'payload' in str(err) else '')
        print(f'ir_link: cannot start: {err}{hint}', file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
    node = None
    code = 0
    try:
        node = IrLinkNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except ConfigError as err:
        rclpy.logging.get_logger('ir_link').fatal(str(err))
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if rclpy.ok():
                try:
                    node.publish_diagnostics(final=True)
                    node._diagnostics.wait_for_all_acked(rclpy.duration.Duration(seconds=1.0))
                except Exception:  # noqa: BLE001 — best effort on the way out
                    pass
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
