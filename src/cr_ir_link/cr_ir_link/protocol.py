"""The IR handshake of two Cyber Rodents: request, acknowledge, confirm. ROS-free.

A mating (Elfwing et al. 2004, section V-A) is (1) the sender's attempt, (2) a successful
sender -> receiver communication and (3) the receiver verifying that the link works in both
directions. Over IR that is three frames::

    sender                         receiver
      | REQUEST(seq, sender payload)  |     on the learner's attempt
      | ----------------------------> |
      | ACKNOWLEDGE(seq, rx payload)  |     the receiver heard the sender
      | <---------------------------- |
      | CONFIRM(seq)                  |     the sender heard the receiver: success (sender)
      | ----------------------------> |     the link works both ways: success (receiver)

Every frame of one exchange and its :class:`Outcome` carry the attempt stamp. A new attempt
supersedes a pending one; a pending exchange with no answer after ``timeout_s`` fails with
reason ``timeout`` on the sender and is dropped silently on the receiver. Frames that are
corrupt, foreign, not addressed to this robot, of the wrong direction for its role, replayed
or unexpected are rejected, counted as ``frames_rejected_<reason>`` and never give a mating.
"""
from __future__ import annotations

import json
import struct
import zlib
from dataclasses import dataclass

#: Frame kinds, equal to the constants of ``cr_interfaces/msg/IrFrame``.
REQUEST = 1
ACKNOWLEDGE = 2
CONFIRM = 3
KIND_NAMES = {REQUEST: 'request', ACKNOWLEDGE: 'acknowledge', CONFIRM: 'confirm'}

SENDER = 'sender'
RECEIVER = 'receiver'
ROLES = (SENDER, RECEIVER)

#: The kinds each role accepts from its partner.
ACCEPTS = {SENDER: (ACKNOWLEDGE,), RECEIVER: (REQUEST, CONFIRM)}

#: The one byte packing the checksum covers: from_id (u8), to_id (u8), sequence (u32),
#: kind (u8), big-endian, followed by the payload bytes.
HEADER_PACKING = struct.Struct('>BBIB')

#: Why a frame is rejected; each is counted as ``frames_rejected_<reason>``.
REJECT_REASONS = (
    'malformed',        # a field out of the range of its wire type
    'checksum',         # CRC-32 mismatch
    'bad_kind',         # not REQUEST, ACKNOWLEDGE or CONFIRM
    'not_addressed',    # to_id is not this robot
    'foreign',          # from_id is not the configured partner
    'wrong_direction',  # a kind this role never receives (e.g. a sender receiving a REQUEST)
    'replayed',         # sequence not newer than the last accepted one of that kind
    'unexpected',       # ACKNOWLEDGE/CONFIRM for no pending exchange (late, stale, unsolicited)
    'bad_payload',      # REQUEST/ACKNOWLEDGE payload that is not UTF-8 JSON
)
EVENTS = ('handshakes_started', 'matings', 'timeouts', 'superseded', 'attempts_ignored',
          'attempts_repeated')


def pack(from_id: int, to_id: int, sequence: int, kind: int, payload: bytes) -> bytes:
    """The bytes the checksum covers (raises ``struct.error`` on a field out of range)."""
    return HEADER_PACKING.pack(from_id, to_id, sequence, kind) + bytes(payload)


def checksum(from_id: int, to_id: int, sequence: int, kind: int, payload: bytes) -> int:
    """CRC-32 (``zlib.crc32``) over :func:`pack` of the fields."""
    return zlib.crc32(pack(from_id, to_id, sequence, kind, payload))


@dataclass(frozen=True)
class Frame:
    """One IR frame, as on ``cr_interfaces/msg/IrFrame``; ``stamp_ns`` is its header stamp."""
    from_id: int
    to_id: int
    sequence: int
    kind: int
    payload: bytes
    checksum: int
    stamp_ns: int = 0


def make_frame(from_id: int, to_id: int, sequence: int, kind: int, payload: bytes = b'',
               stamp_ns: int = 0) -> Frame:
    """A frame with its checksum computed."""
    payload = bytes(payload)
    return Frame(from_id, to_id, sequence, kind, payload,
                 checksum(from_id, to_id, sequence, kind, payload), stamp_ns)


@dataclass
class Outcome:
    """The end of one handshake, as published on ``cr_interfaces/msg/MatingResult``."""
    sequence: int
    success: bool
    partner_id: int
    partner_payload: bytes = b''
    reason: str = ''      # '' on success, else 'timeout' or 'superseded'
    stamp_ns: int = 0     # the attempt stamp


def encode_payload(text: str) -> bytes:
    """Compact UTF-8 JSON of ``text``; ValueError naming the parameter when it isn't JSON."""
    try:
        value = json.loads(text)
    except (TypeError, ValueError) as err:
        raise ValueError(f"parameter 'payload' must be a JSON string: {err}") from None
    return json.dumps(value, separators=(',', ':'), ensure_ascii=False).encode('utf-8')


def is_json(data: bytes) -> bool:
    """True when ``data`` is UTF-8 JSON."""
    try:
        json.loads(bytes(data).decode('utf-8'))
    except (UnicodeDecodeError, ValueError):
        return False
    return True


class Counters:
    """Named event counts, every known name present from the start (so zeros get reported)."""

    def __init__(self, names=()):
        self._counts = dict.fromkeys(names, 0)

    def add(self, name: str, n: int = 1) -> None:
        self._counts[name] = self._counts.get(name, 0) + n

    def reject(self, reason: str) -> None:
        self.add(f'frames_rejected_{reason}')

    def __getitem__(self, name: str) -> int:
        return self._counts.get(name, 0)

    def as_dict(self) -> dict[str, int]:
        return dict(self._counts)


@dataclass
class _Exchange:
    sequence: int
    stamp_ns: int
    deadline_ns: int
    partner_payload: bytes = b''


def validate_config(robot_id, partner_id, role, timeout_s) -> None:
    """ValueError naming the first invalid parameter."""
    for name, value in (('robot_id', robot_id), ('partner_id', partner_id)):
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 255:
            raise ValueError(f"parameter '{name}' must be an integer in 1..255, got {value!r}")
    if partner_id == robot_id:
        raise ValueError(f"parameter 'partner_id' must differ from robot_id ({robot_id})")
    if role not in ROLES:
        raise ValueError(f"parameter 'role' must be 'sender' or 'receiver', got {role!r}")
    if isinstance(timeout_s, bool) or not isinstance(timeout_s, (int, float)) \
            or not 0.001 < timeout_s <= 10.0:
        raise ValueError(f"parameter 'timeout' must be in (0.001, 10] s, got {timeout_s!r}")


class Handshake:
    """The IR link of one robot: its side of the handshake with its one partner.

    Times are integer nanoseconds of the caller's clock (the node's clock, sim time in
    lockstep mode). Every method returns what to transmit and what ended.
    """

    def __init__(self, robot_id: int, partner_id: int, role: str, timeout_s: float = 0.1,
                 payload: bytes = b'{}'):
        validate_config(robot_id, partner_id, role, timeout_s)
        self.robot_id, self.partner_id, self.role = robot_id, partner_id, role
        self.timeout_ns = int(round(timeout_s * 1e9))
        self.payload = bytes(payload)
        self.counters = Counters([f'frames_rejected_{r}' for r in REJECT_REASONS] + list(EVENTS))
        self._last_attempt_stamp_ns = None
        self.pending: _Exchange | None = None
        self._next_sequence = 1
        self._last_accepted = dict.fromkeys(KIND_NAMES, 0)  # per kind, from the partner

    @property
    def deadline_ns(self) -> int | None:
        """When the pending exchange times out, or None."""
        return None if self.pending is None else self.pending.deadline_ns

    def _deadline(self, now_ns: int, stamp_ns: int) -> int:
        """When an exchange begun now for the attempt stamped ``stamp_ns`` times out.

        Counted from the later of the two: in lockstep the node's sim clock may still show the
        previous step when the step's decision or frame arrives (``/clock`` is another topic),
        and an exchange must not expire before its own step has even begun.
        """
        return max(now_ns, stamp_ns) + self.timeout_ns

    def on_attempt(self, now_ns: int, stamp_ns: int) -> tuple[list[Frame], list[Outcome]]:
        """The learner attempts to mate: send a REQUEST; a pending exchange is superseded.

        The same attempt again (a decision repeated with its stamp, as the learner does when
        the lockstep simulator sends a step again) starts nothing: one attempt, one handshake.
        """
        if self.role != SENDER:
            self.counters.add('attempts_ignored')
            return [], []
        if stamp_ns == self._last_attempt_stamp_ns:
            self.counters.add('attempts_repeated')
            return [], []
        self._last_attempt_stamp_ns = stamp_ns
        outcomes = self.on_time(now_ns)
        if self.pending is not None:
            self.counters.add('superseded')
            outcomes.append(Outcome(self.pending.sequence, False, self.partner_id,
                                    reason='superseded', stamp_ns=self.pending.stamp_ns))
        sequence = self._next_sequence
        self._next_sequence += 1
        self.pending = _Exchange(sequence, stamp_ns, self._deadline(now_ns, stamp_ns))
        self.counters.add('handshakes_started')
        return [self._frame(sequence, REQUEST, self.payload, stamp_ns)], outcomes

    def on_frame(self, frame: Frame, now_ns: int) -> tuple[list[Frame], list[Outcome]]:
        """A frame the channel delivered to this robot."""
        outcomes = self.on_time(now_ns)
        reason = self._rejection(frame)
        if reason is not None:
            self.counters.reject(reason)
            return [], outcomes
        self._last_accepted[frame.kind] = frame.sequence
        if frame.kind == REQUEST:  # receiver: a new exchange replaces a half-open one
            self.pending = _Exchange(frame.sequence, frame.stamp_ns,
                                     self._deadline(now_ns, frame.stamp_ns),
                                     frame.payload)
            self.counters.add('handshakes_started')
            ack = self._frame(frame.sequence, ACKNOWLEDGE, self.payload, frame.stamp_ns)
            return [ack], outcomes
        done, self.pending = self.pending, None
        self.counters.add('matings')
        partner_payload = frame.payload if frame.kind == ACKNOWLEDGE else done.partner_payload
        outcomes.append(Outcome(done.sequence, True, self.partner_id, partner_payload,
                                stamp_ns=done.stamp_ns))
        if frame.kind == ACKNOWLEDGE:  # sender: tell the receiver both directions work
            return [self._frame(done.sequence, CONFIRM, b'', done.stamp_ns)], outcomes
        return [], outcomes

    def on_time(self, now_ns: int) -> list[Outcome]:
        """Expire a pending exchange whose deadline has passed."""
        if self.pending is None or now_ns < self.pending.deadline_ns:
            return []
        expired, self.pending = self.pending, None
        self.counters.add('timeouts')
        if self.role == RECEIVER:
            return []  # a half-open exchange ends silently
        return [Outcome(expired.sequence, False, self.partner_id, reason='timeout',
                        stamp_ns=expired.stamp_ns)]

    def _frame(self, sequence: int, kind: int, payload: bytes, stamp_ns: int) -> Frame:
        return make_frame(self.robot_id, self.partner_id, sequence, kind, payload, stamp_ns)

    def _rejection(self, frame: Frame) -> str | None:
        """Why ``frame`` is rejected, or None when it advances the handshake."""
        try:
            valid = frame.checksum == checksum(frame.from_id, frame.to_id, frame.sequence,
                                               frame.kind, frame.payload)
        except (struct.error, TypeError, ValueError):
            return 'malformed'
        if not valid:
            return 'checksum'
        if frame.kind not in KIND_NAMES:
            return 'bad_kind'
        if frame.to_id != self.robot_id:
            return 'not_addressed'
        if frame.from_id != self.partner_id:
            return 'foreign'
        if frame.kind not in ACCEPTS[self.role]:
            return 'wrong_direction'
        if frame.sequence <= self._last_accepted[frame.kind]:
            return 'replayed'
        if frame.kind != REQUEST and (self.pending is None
                                      or frame.sequence != self.pending.sequence):
            return 'unexpected'
        if frame.kind != CONFIRM and not is_json(frame.payload):
            return 'bad_payload'
        return None
