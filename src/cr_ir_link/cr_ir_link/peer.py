"""The IR handshake of a colony: any two robots mate, the roles settled per encounter. ROS-free.

The mating task has two robots with fixed roles (:class:`cr_ir_link.protocol.Handshake`: the
sender attempts, the receiver answers). In a colony every robot may attempt, and the one it
attempts with is whichever robot hears it: IR is directional, so the REQUEST is addressed to
every robot (:data:`~cr_ir_link.protocol.BROADCAST`) and the channel (the world) decides who
hears it. The frames, their MAC and the session epochs are the mating task's::

    initiator                      responder (whoever heard the REQUEST)
      | REQUEST(seq, to BROADCAST, initiator's payload)  on its learner's attempt
      | -------------------------------------------->  |
      | ACKNOWLEDGE(seq, to initiator, responder's payload)
      | <--------------------------------------------  |
      | CONFIRM(seq, to responder)                      |
      | -------------------------------------------->  |  success on both sides

The payload of a colony's handshake is the robot's genome (cr_evolution.genome); the link
checks only that it is JSON, the learner that takes it checks the genome (so a refused genome
still is a mating, as in the array engine).

Roles per encounter (the array engine's order: in a step, a lower-numbered robot's attempt
is handled first):

* a robot whose own REQUEST is unanswered and that hears another's yields to a lower id: it
  drops its own exchange (outcome ``yielded``) and answers; it keeps its own, and refuses
  the other's REQUEST (``crossed``), when its id is the lower;
* a new REQUEST replaces a half-open exchange of a responder (as in the mating task);
* after a mating, a robot neither attempts (``attempts_refractory``) nor answers
  (``requests_refractory``) an exchange stamped less than ``refractory_s`` later (the array
  engine's ``colony.mating_refractory``).

Each partner has its own replay window (its newest authenticated session epoch, and per kind
the last sequence accepted in it). Refused frames are counted as ``frames_rejected_<reason>``
(:data:`cr_ir_link.protocol.REJECT_REASONS`, ``foreign`` for a robot outside the colony) and
never give a mating.
"""
from __future__ import annotations

from dataclasses import dataclass

from cr_ir_link.protocol import (ACKNOWLEDGE, authentic_for, BROADCAST, CONFIRM, Counters,
                                 EVENTS, Frame, is_json, Link, MAX_EPOCH, MIN_KEY_BYTES, Outcome,
                                 REJECT_REASONS, REQUEST, Session, sign)

#: The role of a colony robot's link (the node's ``role`` parameter): both sides by turns.
PEER = 'peer'
#: What a colony's link counts besides the mating task's events.
PEER_EVENTS = EVENTS + ('yielded', 'crossed', 'attempts_refractory', 'requests_refractory')


def validate_peer_config(robot_id, colony, timeout_s, refractory_s, key, epoch) -> None:
    """Raise ValueError naming the first invalid parameter."""
    for name, value in (('robot_id', robot_id), *(('colony', c) for c in colony)):
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 255:
            raise ValueError(f"parameter '{name}' must hold integers in 1..255, got {value!r}")
    if robot_id not in colony or len(set(colony)) != len(colony) or len(colony) < 2:
        raise ValueError(f"parameter 'colony' must list at least 2 distinct robot ids, this "
                         f'robot ({robot_id}) among them, got {list(colony)}')
    for name, value, low, high in (('timeout', timeout_s, 0.001, 10.0),
                                   ('refractory', refractory_s, 0.0, 1e6)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not low <= value <= high or (name == 'timeout' and value == low):
            raise ValueError(f"parameter '{name}' must be in [{low}, {high}] s, got {value!r}")
    if not isinstance(key, bytes) or 0 < len(key) < MIN_KEY_BYTES:
        raise ValueError(f"parameter 'auth_key' must be empty or hold at least {MIN_KEY_BYTES} "
                         'bytes')
    if isinstance(epoch, bool) or not isinstance(epoch, int) or not 1 <= epoch <= MAX_EPOCH:
        raise ValueError(f'the session epoch must be an integer in 1..2**64-1, got {epoch!r}')


@dataclass
class _PeerExchange:
    """One handshake in progress, as initiator (``partner_id`` 0 until an answer came) or as
    responder.
    """

    initiator: bool
    sequence: int
    stamp_ns: int
    deadline_ns: int
    partner_id: int = 0
    partner_payload: bytes = b''
    partner_epoch: int = 0


class PeerHandshake(Link):
    """The IR link of one colony robot (module doc): ``colony`` lists every robot's id, this
    one's among them. Times are integer nanoseconds of the caller's clock; every method
    returns what to transmit and what ended, as :class:`cr_ir_link.protocol.Handshake` does.
    """

    def __init__(self, robot_id: int, colony, timeout_s: float = 0.1, payload: bytes = b'{}',
                 refractory_s: float = 0.0, *, key: bytes, epoch: int):
        colony = tuple(colony)
        validate_peer_config(robot_id, colony, timeout_s, refractory_s, key, epoch)
        self.robot_id, self.colony = robot_id, frozenset(colony) - {robot_id}
        self.timeout_ns = int(round(timeout_s * 1e9))
        self.refractory_ns = int(round(refractory_s * 1e9))
        self.payload = bytes(payload)
        self.key, self.epoch = key, epoch
        self.counters = Counters([f'frames_rejected_{r}' for r in REJECT_REASONS]
                                 + list(PEER_EVENTS))
        self.pending: _PeerExchange | None = None
        self.sessions: dict[int, Session] = {}     # partner id -> its newest session
        self.refractory_until_ns: int | None = None  # no exchange stamped before this
        self._last_attempt_stamp_ns = None
        self._next_sequence = 1

    def session_epoch(self, robot_id: int) -> int | None:
        """The newest authenticated session epoch of robot ``robot_id``, or None."""
        session = self.sessions.get(robot_id)
        return None if session is None else session.epoch

    def refractory(self, stamp_ns: int) -> bool:
        """An exchange stamped ``stamp_ns`` comes too soon after this robot's last mating."""
        return self.refractory_until_ns is not None and stamp_ns < self.refractory_until_ns

    def on_attempt(self, now_ns: int, stamp_ns: int) -> tuple[list[Frame], list[Outcome]]:
        """The learner attempts to mate: a REQUEST to whichever robot hears it; a pending
        exchange of this robot's own is superseded. The same attempt again starts nothing.
        """
        if stamp_ns == self._last_attempt_stamp_ns:
            self.counters.add('attempts_repeated')
            return [], []
        self._last_attempt_stamp_ns = stamp_ns
        outcomes = self.on_time(now_ns)
        if self.refractory(stamp_ns):
            self.counters.add('attempts_refractory')
            return [], outcomes
        if self.pending is not None and self.pending.initiator:
            self.counters.add('superseded')
            outcomes.append(self._failed(self.pending, 'superseded'))
        sequence = self._next_sequence
        self._next_sequence += 1
        self.pending = _PeerExchange(True, sequence, stamp_ns, max(now_ns, stamp_ns)
                                     + self.timeout_ns)
        self.counters.add('handshakes_started')
        return [self._frame(BROADCAST, 0, sequence, REQUEST, self.payload, stamp_ns)], outcomes

    def on_frame(self, frame: Frame, now_ns: int) -> tuple[list[Frame], list[Outcome]]:
        """A frame the channel delivered to this robot."""
        outcomes, admitted = self._admit(frame, now_ns)
        if not admitted:
            return [], outcomes
        self.sessions[frame.from_id].last[frame.kind] = frame.sequence
        if frame.kind == REQUEST:
            return self._on_request(frame, now_ns, outcomes)
        done, self.pending = self.pending, None
        self.counters.add('matings')
        self.refractory_until_ns = done.stamp_ns + self.refractory_ns
        partner_payload = frame.payload if frame.kind == ACKNOWLEDGE else done.partner_payload
        outcomes.append(Outcome(done.sequence, True, frame.from_id, partner_payload,
                                stamp_ns=done.stamp_ns))
        if frame.kind == ACKNOWLEDGE:  # initiator: tell the responder both directions work
            return [self._frame(frame.from_id, frame.epoch, done.sequence, CONFIRM, b'',
                                done.stamp_ns)], outcomes
        return [], outcomes

    def _on_request(self, frame: Frame, now_ns: int, outcomes: list) -> tuple[list, list]:
        if self.refractory(frame.stamp_ns):
            self.counters.add('requests_refractory')
            return [], outcomes
        own = self.pending
        if own is not None and own.initiator:
            if self.robot_id < frame.from_id:      # the lower id initiates: ours stands
                self.counters.add('crossed')
                return [], outcomes
            self.counters.add('yielded')
            outcomes.append(self._failed(own, 'yielded'))
        self.pending = _PeerExchange(False, frame.sequence, frame.stamp_ns,
                                     max(now_ns, frame.stamp_ns) + self.timeout_ns,
                                     frame.from_id, frame.payload, frame.epoch)
        self.counters.add('handshakes_started')
        return [self._frame(frame.from_id, frame.epoch, frame.sequence, ACKNOWLEDGE,
                            self.payload, frame.stamp_ns)], outcomes

    def on_time(self, now_ns: int) -> list[Outcome]:
        """Expire a pending exchange whose deadline has passed (a responder's silently)."""
        if self.pending is None or now_ns < self.pending.deadline_ns:
            return []
        expired, self.pending = self.pending, None
        self.counters.add('timeouts')
        return [self._failed(expired, 'timeout')] if expired.initiator else []

    def _failed(self, exchange: _PeerExchange, reason: str) -> Outcome:
        return Outcome(exchange.sequence, False, exchange.partner_id, reason=reason,
                       stamp_ns=exchange.stamp_ns)

    def _frame(self, to_id: int, peer_epoch: int, sequence: int, kind: int, payload: bytes,
               stamp_ns: int) -> Frame:
        return sign(Frame(self.robot_id, to_id, self.epoch, peer_epoch, sequence, kind,
                          payload, stamp_ns), self.key)

    def _rejection(self, frame: Frame) -> str | None:
        """Why ``frame`` is refused, or None when it advances a handshake (module doc)."""
        reason = authentic_for(frame, self.key, self.robot_id, broadcast=True)
        if reason is not None:
            return reason
        if frame.from_id not in self.colony:
            return 'foreign'
        session = self.sessions.get(frame.from_id)
        if session is not None and frame.epoch < session.epoch:
            return 'stale_epoch'
        if session is None or frame.epoch > session.epoch:
            session = self.sessions[frame.from_id] = Session(frame.epoch)
            self.counters.add('partner_epochs')
        if frame.sequence <= session.last[frame.kind]:
            return 'replayed'
        pending = self.pending
        if frame.kind == ACKNOWLEDGE and (
                pending is None or not pending.initiator or frame.sequence != pending.sequence
                or frame.peer_epoch != self.epoch):
            return 'unexpected'
        if frame.kind == CONFIRM and (
                pending is None or pending.initiator or frame.sequence != pending.sequence
                or frame.from_id != pending.partner_id or frame.peer_epoch != self.epoch
                or frame.epoch != pending.partner_epoch):
            return 'unexpected'
        if frame.kind != CONFIRM and not is_json(frame.payload):
            return 'bad_payload'
        return None
