r"""ir_link: one robot's side of the IR handshake (:mod:`cr_ir_link.protocol`) on the graph.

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

Inputs repeated (the lockstep simulator sent a step again, or the transport duplicated a
message): a decision or a frame this link has already handled (a frame: the same one, MAC
and all, of the partner's present session) starts nothing new; what the link published in
answer to that input (its frames, results and status, in their order, byte for byte) is
published again, so a message lost
anywhere downstream is repaired by the step's retransmission and the handshake is run once.
Only the answers to that one input: a repeated ACKNOWLEDGE brings the CONFIRM again, not the
REQUEST, so repeats between two links that relay each other's frames end with the handshake
(a REQUEST's answer is an ACKNOWLEDGE, whose answer is a CONFIRM, which has none). A decision
older than the newest one is stale and ignored (a late duplicate would otherwise start a
handshake of a finished step), but ``STALE_PATIENCE`` of them in a row while the newest is
still ahead of the node's clock mean that the newest came from no learner (a decision of the
future let through by a forged /clock): it is dropped (``references_dropped``) and the
decision taken, so that no message can silence the link, and with it the lockstep graph.
Timeouts run on the node's clock (sim time with ``use_sim_time``).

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

A colony's robot (``role:=peer``, :mod:`cr_ir_link.peer`) has no fixed partner and no fixed
side: ``colony`` lists every robot's id, its REQUEST goes to whichever robot hears it, crossed
requests are settled by the lower id, and for ``refractory`` s after a mating it neither
attempts nor answers; ``partner_id`` is then unused.

    ros2 run cr_ir_link ir_link --ros-args -r __ns:=/cr1 -p robot_id:=1 -p partner_id:=2 \
        -p role:=sender -p payload:="'{\"alpha\": 0.125}'" -p auth_key:="'<64 hex digits>'"
    ros2 run cr_ir_link ir_link --ros-args -r __ns:=/cr3 -p robot_id:=3 -p role:=peer \
        -p colony:="[1, 2, 3, 4]" -p refractory:=300.0 -p auth_key:="'<64 hex digits>'"
"""
import sys
import time

from cr_common.node import (float_param, GraphNode, int_param, ns_stamp, param, ParameterError,
                            run, stamp_ns, STEP_QUEUE)
from cr_common.validate import (DECISION_REASONS, validate_decision, validate_frame,
                                validate_stamp)
from cr_interfaces.msg import Decision, IrFrame, IrStatus, MatingResult
from cr_ir_link import protocol
from cr_ir_link.peer import PEER, PeerHandshake

#: Steps whose outputs a link keeps to publish again: the newest decision's and those nearest
#: to it (a frame of the next step may come before its decision).
KEPT_STEPS = 3
#: Stale decisions in a row after which the newest decision's stamp is not believed (module
#: doc).
STALE_PATIENCE = 5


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
    """Wires :class:`protocol.Handshake` (or, ``role:=peer``, a colony's
    :class:`cr_ir_link.peer.PeerHandshake`) to topics, a timeout timer and /diagnostics.
    """

    rejected_prefix = ('frames_rejected', 'rejected')

    def __init__(self, **kwargs):
        super().__init__('ir_link', **kwargs)
        robot_id = int_param(self, 'robot_id', 1, 1, 255,
                             'id of this robot (1 = sender, 2 = receiver)')
        partner_id = int_param(self, 'partner_id', 2, 1, 255,
                               'id of the partner robot, not robot_id')
        role = param(self, 'role', protocol.SENDER, "this robot's side of the handshake "
                     f"({PEER}: a colony's robot, either side by turns)", (*protocol.ROLES, PEER))
        colony = list(param(self, 'colony', [0], f'role {PEER}: the ids of every robot of the '
                            'colony, this one among them'))
        refractory = float_param(self, 'refractory', 0.0, 0.0, 1e6,
                                 f'role {PEER}: s of the node clock after a mating in which '
                                 'this robot neither attempts nor answers')
        timeout = float_param(self, 'timeout', 0.1, 0.001, 10.0,
                              's of the node clock to wait for an answer, in (0.001, 10]')
        payload = param(self, 'payload', '{}', "this robot's learning meta-parameters (a JSON "
                        'string), sent to the partner')
        auth_key = param(self, 'auth_key', '', "the experiment's key of the IR frames' MAC, hex "
                         f"(at least {2 * protocol.MIN_KEY_BYTES} digits); '' = no "
                         'authentication')
        self.camera_frame = self.declare_camera_frame('decisions')
        self.future_tolerance = self.declare_future_tolerance('a decision')
        self.counters = {f'rejected_{why}': 0 for why in DECISION_REASONS}
        try:
            # this process's session: a new, later epoch at each start
            key, epoch = protocol.parse_key(auth_key), time.time_ns()
            if role == PEER:
                self.link = PeerHandshake(robot_id, colony, timeout,
                                          protocol.encode_payload(payload), refractory,
                                          key=key, epoch=epoch)
            else:
                self.link = protocol.Handshake(robot_id, partner_id, role, timeout,
                                               protocol.encode_payload(payload), key=key,
                                               epoch=epoch)
        except ValueError as err:
            raise ParameterError(str(err)) from None

        self._tx = self.create_publisher(IrFrame, 'ir/tx', STEP_QUEUE)
        self._result = self.create_publisher(MatingResult, 'mating_result', STEP_QUEUE)
        self._status = self.create_publisher(IrStatus, 'ir/status', STEP_QUEUE)
        self.frames_sent = 0
        self.frames_received = 0
        self.newest_decision = -1     # stamp of the newest decision handled
        #: per step stamp, per input handled (its key): the answers published (publisher, msg)
        self.steps: dict[int, dict[tuple, list]] = {}
        self._answers = None          # those of the input being handled
        self.node_counters = {'inputs_repeated': 0, 'decisions_stale': 0,
                              'references_dropped': 0}
        self.stale_run = 0            # stale decisions in a row
        self.create_subscription(Decision, 'learner/decision', self._on_decision, STEP_QUEUE)
        self.create_subscription(IrFrame, 'ir/rx', self._on_frame, STEP_QUEUE)
        # checks the deadline of a pending exchange on the node clock; runs only while one is
        self._timeout_timer = self.create_timer(max(timeout / 10.0, 0.001), self._on_timer)
        self._timeout_timer.cancel()
        partners = (f'colony {sorted(self.link.colony)}, refractory {refractory} s'
                    if role == PEER else f'partner {partner_id}')
        self.get_logger().info(f'{role} {robot_id} <-> {partners}, timeout {timeout} s, '
                               f'session epoch {self.link.epoch}')
        if self.link.authenticated:
            self.get_logger().info('IR frames authenticated: HMAC-SHA256, key id '
                                   f'{protocol.key_id(self.link.key)}')
        else:
            self.get_logger().warn('auth_key is empty: IR frames are NOT authenticated (anyone '
                                   'who can publish on ir/rx can forge one); for a link used '
                                   'alone only')

    def diagnostic_values(self) -> dict:
        """The link's counters, the repeats and stale decisions, the refused inputs
        (``rejected_<why>``) and its session epoch.
        """
        counts = {**self.link.counters.as_dict(), **self.node_counters, **self.counters}
        return {**dict(sorted(counts.items())), 'epoch': self.link.epoch}

    def _now(self) -> int:
        return self.get_clock().now().nanoseconds

    def _input(self, key: tuple, stamp: int) -> None:
        """Begin input ``key`` of the step stamped ``stamp``: what is published in answer to it
        is kept (only for the steps nearest the newest decision, module doc).
        """
        self._answers = None
        if stamp < self.newest_decision:       # inputs of older steps are not kept
            return
        if stamp not in self.steps:
            self.steps[stamp] = {}
            while len(self.steps) > KEPT_STEPS:     # the farthest from the newest decision
                del self.steps[max(self.steps, key=lambda t: abs(t - self.newest_decision))]
        self._answers = self.steps.get(stamp, {}).setdefault(key, [])

    def _repeated(self, key: tuple, stamp: int) -> bool:
        """True when input ``key`` of step ``stamp`` was handled already: its answers are
        published again (lost ones are repaired; duplicates are ignored downstream).
        """
        answers = self.steps.get(stamp, {}).get(key)
        if answers is None:
            return False
        self.node_counters['inputs_repeated'] += 1
        for publisher, out in answers:
            publisher.publish(out)
        return True

    def _publish(self, publisher, msg, keep: bool = True) -> None:
        """Publish ``msg``; an answer to a kept input is kept to be sent again."""
        if keep and self._answers is not None:
            self._answers.append((publisher, msg))
        publisher.publish(msg)

    def _on_decision(self, msg: Decision):
        why = (validate_decision(msg) or validate_frame(msg.header, self.camera_frame)
               or validate_stamp(msg.header.stamp, self.clock_ns(), self.future_tolerance))
        if why is not None:
            self.reject(why, f'decision: action {msg.action}, attempt {msg.attempt}, frame '
                             f'{msg.header.frame_id!r}, stamped {stamp_ns(msg.header.stamp)} ns')
            return
        stamp = stamp_ns(msg.header.stamp)
        if stamp < self.newest_decision:
            self.stale_run += 1
            now = self.clock_ns()
            if self.stale_run < STALE_PATIENCE or now is None or self.newest_decision <= now:
                self.node_counters['decisions_stale'] += 1
                return
            self.node_counters['references_dropped'] += 1
            self.get_logger().warn(f'{self.stale_run} stale decisions in a row: the newest '
                                   f'{self.newest_decision} ns came from no learner; {stamp} ns '
                                   'taken', throttle_duration_sec=5.0)
            self.newest_decision = stamp
        self.stale_run = 0
        key = ('decision',)
        if self._repeated(key, stamp):
            return
        self.newest_decision = stamp
        self._input(key, stamp)
        if msg.attempt:
            self._handle(self.link.on_attempt(self._now(), stamp), IrStatus.DECISION, stamp)
        else:
            self.publish_status(IrStatus.DECISION, stamp, [])

    def _on_frame(self, msg: IrFrame):
        stamp = stamp_ns(msg.header.stamp)
        rx = (msg.from_id, msg.sequence, msg.kind)
        key = ('frame', *rx, msg.to_id, msg.epoch, msg.peer_epoch, bytes(msg.mac))
        epoch = self.link.session_epoch(msg.from_id)   # an older session's: for the protocol
        if epoch is not None and msg.epoch == epoch and self._repeated(key, stamp):
            return
        self.frames_received += 1
        self._input(key, stamp)
        try:
            frame = frame_from_msg(msg)
        except Exception:  # noqa: BLE001 -- bad contents must never stop the node
            self.link.counters.reject('malformed')
            self.publish_status(IrStatus.FRAME, stamp, [], rx)
            return
        self._handle(self.link.on_frame(frame, self._now()), IrStatus.FRAME, frame.stamp_ns, rx)

    def _on_timer(self):
        self._handle(([], self.link.on_time(self._now())), IrStatus.TIMER, self._now())

    def publish_status(self, kind: int, stamp: int, sent, rx=(0, 0, 0)) -> None:
        """The link's status after an input (kept with the input's answers, module doc)."""
        msg = IrStatus(epoch=self.link.epoch, input=kind, rx_from=rx[0], rx_sequence=rx[1],
                       rx_kind=rx[2], tx_sequences=[f.sequence for f in sent],
                       tx_kinds=[f.kind for f in sent], frames_sent=self.frames_sent,
                       frames_received=self.frames_received,
                       matings=self.link.counters['matings'],
                       pending=self.link.pending is not None)
        msg.header.stamp = ns_stamp(stamp)
        self._publish(self._status, msg, keep=kind != IrStatus.TIMER)

    def _handle(self, result, kind: int, stamp: int, rx=(0, 0, 0)):
        frames, outcomes = result
        keep = kind != IrStatus.TIMER
        for frame in frames:
            self._publish(self._tx, frame_to_msg(frame), keep)
            self.frames_sent += 1
        for outcome in outcomes:
            self._publish(self._result, outcome_to_msg(outcome), keep)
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
