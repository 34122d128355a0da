"""ir_link: one robot's side of the IR handshake (:mod:`cr_ir_link.protocol`) on the graph.

Topics, relative to the robot's namespace (``/cr1`` the sender, ``/cr2`` the receiver):

* subscribes ``learner/decision`` (cr_interfaces/Decision): ``attempt`` starts a handshake
  on the sender; its ``header.stamp`` is the attempt stamp every frame and result carry;
* subscribes ``ir/rx`` (cr_interfaces/IrFrame): frames the channel delivered to this robot;
* publishes ``ir/tx`` (cr_interfaces/IrFrame): frames this robot emits into the channel;
* publishes ``mating_result`` (cr_interfaces/MatingResult): every ended handshake;
* publishes ``ir/status`` (cr_interfaces/IrStatus) after every input it handles: what the
  input was (a decision, a frame -- which one --, a timeout), the frames sent for it, the
  counts and matings so far (the lockstep simulator's barrier);
* publishes ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): the counters, every 1 s of
  wall time and at shutdown.

A decision repeated with its stamp (the lockstep simulator sent a step again) starts nothing
new: the frames this link sent for it are sent again, byte for byte, and its status. Timeouts
run on the node's clock (sim time with ``use_sim_time``).

A decision is checked whole before it starts anything, as the wheels node checks it
(:func:`cr_common.validate.validate_decision`), and a refused one is counted on
``/diagnostics`` as ``rejected_<why>``: an action outside 0..8 (``action``), any other field
out of its bounds (``decision``), another robot's camera frame (``frame``), a stamp malformed
(``stamp``) or more than ``future_tolerance`` ahead of the node's clock (``future``: an
attempt stamped in the future would hold a handshake, and every frame and result of it, out
of the graph's time).

Frames are authenticated with ``auth_key``, the experiment's key as a hex string (the
experiment launcher and the launch file give both links a new one per run). The empty key
(the default, for a link started by hand) means no authentication: anyone who can publish on
``ir/rx`` can forge frames; the node says so in its log. The session epoch of the frames is
the wall clock at the start of the process (ns since the Unix epoch), so a restarted link is
a new, later session its partner accepts.

    ros2 run cr_ir_link ir_link --ros-args -r __ns:=/cr1 -p robot_id:=1 -p partner_id:=2 \\
        -p role:=sender -p payload:="'{\\"alpha\\": 0.125}'" -p auth_key:="'<64 hex digits>'"
"""
import sys
import time

from cr_interfaces.msg import Decision, IrFrame, IrStatus, MatingResult

from cr_ir_link import protocol
from cr_common.node import (STEP_QUEUE, GraphNode, ParameterError, float_param,
                            int_param, ns_stamp, param, run, stamp_ns)
from cr_common.validate import (DECISION_REASONS, FUTURE_TOLERANCE, validate_decision,
                                validate_frame, validate_stamp)


def frame_from_msg(msg: IrFrame) -> protocol.Frame:
    """The protocol's frame of a message."""
    return protocol.Frame(msg.from_id, msg.to_id, msg.epoch, msg.peer_epoch, msg.sequence,
                          msg.kind, bytes(msg.payload), stamp_ns(msg.header.stamp),
                          bytes(msg.mac))


def frame_to_msg(frame: protocol.Frame) -> IrFrame:
    """The message of a (signed) protocol frame."""
    msg = IrFrame(from_id=frame.from_id, to_id=frame.to_id, epoch=frame.epoch,
                  peer_epoch=frame.peer_epoch, sequence=frame.sequence, kind=frame.kind,
                  payload=list(frame.payload), mac=list(frame.mac))
    msg.header.stamp = ns_stamp(frame.stamp_ns)
    return msg


def outcome_to_msg(outcome: protocol.Outcome) -> MatingResult:
    msg = MatingResult(sequence=outcome.sequence, success=outcome.success,
                       partner_id=outcome.partner_id,
                       partner_payload=list(outcome.partner_payload), reason=outcome.reason)
    msg.header.stamp = ns_stamp(outcome.stamp_ns)
    return msg


class IrLinkNode(GraphNode):
    """Wires :class:`protocol.Handshake` to topics, a timeout timer and /diagnostics."""

    rejected_prefix = ('frames_rejected', 'rejected')

    def __init__(self):
        super().__init__('ir_link')
        robot_id = int_param(self, 'robot_id', 1, 1, 255,
                             'id of this robot (1 = sender, 2 = receiver)')
        partner_id = int_param(self, 'partner_id', 2, 1, 255,
                               'id of the partner robot, not robot_id')
        role = param(self, 'role', protocol.SENDER, 'this robot\'s side of the handshake',
                     protocol.ROLES)
        timeout = float_param(self, 'timeout', 0.1, 0.001, 10.0,
                              's of the node clock to wait for an answer, in (0.001, 10]')
        payload = param(self, 'payload', '{}', "this robot's learning meta-parameters (a JSON "
                        'string), sent to the partner')
        auth_key = param(self, 'auth_key', '', "the experiment's key of the IR frames' MAC, hex "
                         f"(at least {2 * protocol.MIN_KEY_BYTES} digits); '' = no "
                         'authentication')
        frame = param(self, 'camera_frame', '',
                      "expected header.frame_id of the decisions ('' = <namespace>/camera)")
        self.camera_frame = frame or f'{self.get_namespace().strip("/")}/camera'.lstrip('/')
        self.future_tolerance = float_param(
            self, 'future_tolerance', FUTURE_TOLERANCE, 0.0, 3600.0,
            's a decision may be stamped ahead of the node clock')
        self.counters = {f'rejected_{why}': 0 for why in DECISION_REASONS}
        try:
            # this process's session: a new, later epoch at each start
            self.link = protocol.Handshake(robot_id, partner_id, role, timeout,
                                           protocol.encode_payload(payload),
                                           key=protocol.parse_key(auth_key),
                                           epoch=time.time_ns())
        except ValueError as err:
            raise ParameterError(str(err)) from None

        self._tx = self.create_publisher(IrFrame, 'ir/tx', STEP_QUEUE)
        self._result = self.create_publisher(MatingResult, 'mating_result', STEP_QUEUE)
        self._status = self.create_publisher(IrStatus, 'ir/status', STEP_QUEUE)
        self.frames_sent = 0
        self.frames_received = 0
        self.sent_for = (-1, [])      # (attempt stamp, the frames sent for that attempt)
        self.create_subscription(Decision, 'learner/decision', self._on_decision, STEP_QUEUE)
        self.create_subscription(IrFrame, 'ir/rx', self._on_frame, STEP_QUEUE)
        # checks the deadline of a pending exchange on the node clock; runs only while one is
        self._timeout_timer = self.create_timer(max(timeout / 10.0, 0.001), self._on_timer)
        self._timeout_timer.cancel()
        self.get_logger().info(f'{role} {robot_id} <-> partner {partner_id}, timeout {timeout} s, '
                               f'session epoch {self.link.epoch}')
        if self.link.authenticated:
            self.get_logger().info('IR frames authenticated: HMAC-SHA256, key id '
                                   f'{protocol.key_id(self.link.key)}')
        else:
            self.get_logger().warn('auth_key is empty: IR frames are NOT authenticated (anyone '
                                   'who can publish on ir/rx can forge one); for a link used '
                                   'alone only')

    def diagnostic_values(self) -> dict:
        """The node's counters (rejected_clock, ...), the link's and its session epoch."""
        return {**self.counters, **dict(sorted(self.link.counters.as_dict().items())),
                'epoch': self.link.epoch}

    def _now(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_decision(self, msg: Decision):
        why = (validate_decision(msg) or validate_frame(msg.header, self.camera_frame)
               or validate_stamp(msg.header.stamp, self._now(), self.future_tolerance))
        if why is not None:
            self.reject(why, f'decision: action {msg.action}, attempt {msg.attempt}, frame '
                             f'{msg.header.frame_id!r}, stamped {stamp_ns(msg.header.stamp)} ns')
            return
        stamp = stamp_ns(msg.header.stamp)
        if msg.attempt and stamp == self.sent_for[0]:
            # the step sent again: the same frames again, nothing new started
            for frame in self.sent_for[1]:
                self._tx.publish(frame_to_msg(frame))
            self.publish_status(IrStatus.DECISION, stamp, self.sent_for[1])
        elif msg.attempt:
            self.sent_for = (stamp, [])
            self._handle(self.link.on_attempt(self._now(), stamp), IrStatus.DECISION, stamp)
        else:
            self.publish_status(IrStatus.DECISION, stamp, [])

    def _on_frame(self, msg: IrFrame):
        self.frames_received += 1
        rx = (msg.from_id, msg.sequence, msg.kind)
        try:
            frame = frame_from_msg(msg)
        except Exception:  # noqa: BLE001 -- bad contents must never stop the node
            self.link.counters.reject('malformed')
            self.publish_status(IrStatus.FRAME, stamp_ns(msg.header.stamp), [], rx)
            return
        self._handle(self.link.on_frame(frame, self._now()), IrStatus.FRAME, frame.stamp_ns, rx)

    def _on_timer(self):
        self._handle(([], self.link.on_time(self._now())), IrStatus.TIMER, self._now())

    def publish_status(self, kind: int, stamp: int, sent, rx=(0, 0, 0)) -> None:
        msg = IrStatus(epoch=self.link.epoch, input=kind, rx_from=rx[0], rx_sequence=rx[1],
                       rx_kind=rx[2], tx_sequences=[f.sequence for f in sent],
                       tx_kinds=[f.kind for f in sent], frames_sent=self.frames_sent,
                       frames_received=self.frames_received,
                       matings=self.link.counters['matings'],
                       pending=self.link.pending is not None)
        msg.header.stamp = ns_stamp(stamp)
        self._status.publish(msg)

    def _handle(self, result, kind: int, stamp: int, rx=(0, 0, 0)):
        frames, outcomes = result
        for frame in frames:
            self._tx.publish(frame_to_msg(frame))
            self.frames_sent += 1
            if frame.stamp_ns == self.sent_for[0]:
                self.sent_for[1].append(frame)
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
        self.publish_status(kind, stamp, frames, rx)


def main(args=None):
    return run(IrLinkNode, args)


if __name__ == '__main__':
    sys.exit(main())
