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
reason ``timeout`` on the sender and is dropped silently on the receiver.

Authentication and sessions. Every frame carries its transmitter's *session epoch* (a new,
larger one each time a link starts: the ir_link node takes the wall clock at start) and an
HMAC-SHA256 (:func:`sign`) with the experiment's key over every field the links use (ids,
epochs, sequence, kind, stamp, payload). An answer (ACKNOWLEDGE, CONFIRM) also carries, as
``peer_epoch``, the session epoch of the frame it answers, so it can only complete an exchange
of the addressee's present session. The receiving side keeps one replay window per partner
session: a frame whose MAC does not verify is refused as ``forged``; one from an older epoch
than the partner's newest authenticated one as ``stale_epoch``; one whose sequence is not
newer than the last accepted one of its kind in that epoch as ``replayed``. An authenticated
frame of a *newer* epoch is the partner restarted: its window starts afresh (counted as
``partner_epochs``), so a link restarted alone mates again at once, and no frame of its
earlier life is accepted.

The empty key means no authentication (a link used alone, by hand): the MAC is then keyed
with the empty key, which anyone can compute, so it still detects a corrupt frame but not a
forged one; a link with a key and one without refuse each other's frames as ``forged``.

Refused frames are counted as ``frames_rejected_<reason>`` and never give a mating.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
import hashlib
import hmac
import json
import struct

#: Frame kinds, equal to the constants of ``cr_interfaces/msg/IrFrame``.
REQUEST = 1
ACKNOWLEDGE = 2
CONFIRM = 3
KIND_NAMES = {REQUEST: 'request', ACKNOWLEDGE: 'acknowledge', CONFIRM: 'confirm'}

#: The address of a REQUEST to whichever robot hears it (a colony's handshake; robot ids
#: are 1..255).
BROADCAST = 0

SENDER = 'sender'
RECEIVER = 'receiver'
ROLES = (SENDER, RECEIVER)

#: The kinds each role accepts from its partner.
ACCEPTS = {SENDER: (ACKNOWLEDGE,), RECEIVER: (REQUEST, CONFIRM)}

#: The fixed fields the MAC covers, big-endian: from_id (u8), to_id (u8), epoch (u64),
#: peer_epoch (u64), sequence (u32), kind (u8), stamp_ns (i64); the payload bytes follow.
HEADER_PACKING = struct.Struct('>BBQQIBq')
#: Bytes of a MAC (HMAC-SHA256), the size of ``IrFrame.mac``.
MAC_SIZE = 32
#: The shortest key accepted, bytes (the launcher's keys have 32).
MIN_KEY_BYTES = 16
MAX_EPOCH = 2**64 - 1

#: Why a frame is refused; each is counted as ``frames_rejected_<reason>``.
REJECT_REASONS = (
    'malformed',        # a field out of the range of its wire type, or a MAC not 32 bytes
    'forged',           # the MAC does not verify with this link's key (forged or corrupt)
    'bad_kind',         # not REQUEST, ACKNOWLEDGE or CONFIRM
    'not_addressed',    # to_id is not this robot
    'foreign',          # from_id is not the configured partner
    'wrong_direction',  # a kind this role never receives (e.g. a sender receiving a REQUEST)
    'stale_epoch',      # from an older session of the partner than its newest authenticated one
    'replayed',         # sequence not newer than the last accepted one of its kind, same epoch
    'unexpected',       # an answer for no pending exchange of this link's present session
    'bad_payload',      # REQUEST/ACKNOWLEDGE payload that is not UTF-8 JSON
)
EVENTS = ('handshakes_started', 'matings', 'timeouts', 'superseded', 'attempts_ignored',
          'attempts_repeated', 'partner_epochs')


@dataclass(frozen=True)
class Frame:
    """One IR frame, as on ``cr_interfaces/msg/IrFrame``; ``stamp_ns`` is its header stamp."""

    from_id: int
    to_id: int
    epoch: int          #: the transmitter's session epoch
    peer_epoch: int     #: ACKNOWLEDGE, CONFIRM: the epoch of the frame answered; 0 in a REQUEST
    sequence: int
    kind: int
    payload: bytes = b''
    stamp_ns: int = 0
    mac: bytes = b''

    def signed_bytes(self) -> bytes:
        """What the MAC covers: every field but the MAC (``struct.error`` when a field is out
        of the range of its wire type).
        """
        return HEADER_PACKING.pack(self.from_id, self.to_id, self.epoch, self.peer_epoch,
                                   self.sequence, self.kind, self.stamp_ns) + bytes(self.payload)


def sign(frame: Frame, key: bytes) -> Frame:
    """``frame`` with its MAC: HMAC-SHA256 with ``key`` over :meth:`Frame.signed_bytes`.

    Deterministic: the same frame signed again is byte-identical.
    """
    payload = bytes(frame.payload)
    digest = hmac.new(key, replace(frame, payload=payload).signed_bytes(), hashlib.sha256)
    return replace(frame, payload=payload, mac=digest.digest())


def verify(frame: Frame, key: bytes) -> bool:
    """True when ``frame``'s MAC is the one :func:`sign` gives with ``key``."""
    return hmac.compare_digest(sign(frame, key).mac, bytes(frame.mac))


def authentic_for(frame: Frame, key: bytes, robot_id: int, broadcast: bool = False) -> str | None:
    """Why ``frame`` is no authentic frame for robot ``robot_id`` ('malformed', 'forged',
    'bad_kind', 'not_addressed'), or None. ``broadcast``: a REQUEST may also be addressed to
    every robot (:data:`BROADCAST`, a colony's handshake, cr_ir_link.peer).
    """
    try:
        frame.signed_bytes()
        if len(frame.mac) != MAC_SIZE:
            return 'malformed'
        valid = verify(frame, key)
    except (struct.error, TypeError, ValueError):
        return 'malformed'
    if not valid:
        return 'forged'
    if frame.kind not in KIND_NAMES:
        return 'bad_kind'
    if frame.to_id != robot_id and not (broadcast and frame.kind == REQUEST
                                        and frame.to_id == BROADCAST):
        return 'not_addressed'
    return None


def parse_key(text: str) -> bytes:
    """The key of a hex string ('' = no authentication); ValueError naming the parameter."""
    try:
        key = bytes.fromhex(text)
    except (TypeError, ValueError):
        raise ValueError("parameter 'auth_key' must be a hex string (or '' for no "
                         'authentication)') from None
    if key and len(key) < MIN_KEY_BYTES:
        raise ValueError(f"parameter 'auth_key' must hold at least {MIN_KEY_BYTES} bytes "
                         f'({2 * MIN_KEY_BYTES} hex digits), got {len(key)}')
    return key


def key_id(key: bytes) -> str:
    """A short public name of a key (the two links of a run log the same one); '' for none."""
    return hashlib.sha256(b'cr_ir_link key id' + key).hexdigest()[:8] if key else ''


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
    """One handshake in progress: its sequence, attempt stamp and deadline, and what the
    partner sent so far (its payload; the session epoch of its frame: the answers' peer).
    """

    sequence: int
    stamp_ns: int
    deadline_ns: int
    partner_payload: bytes = b''
    partner_epoch: int = 0


@dataclass
class Session:
    """The replay window of one session of the partner: its epoch and, per kind, the last
    sequence accepted in it.
    """

    epoch: int
    last: dict = field(default_factory=lambda: dict.fromkeys(KIND_NAMES, 0))


def validate_config(robot_id, partner_id, role, timeout_s, key, epoch) -> None:
    """Raise ValueError naming the first invalid parameter."""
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
    if not isinstance(key, bytes) or 0 < len(key) < MIN_KEY_BYTES:
        raise ValueError(f"parameter 'auth_key' must be empty or hold at least {MIN_KEY_BYTES} "
                         'bytes')
    if isinstance(epoch, bool) or not isinstance(epoch, int) or not 1 <= epoch <= MAX_EPOCH:
        raise ValueError(f'the session epoch must be an integer in 1..2**64-1, got {epoch!r}')


class Link:
    """What both handshakes (:class:`Handshake`, ``cr_ir_link.peer.PeerHandshake``) share:
    their ``key`` and ``pending`` exchange.
    """

    key: bytes = b''
    pending = None

    @property
    def authenticated(self) -> bool:
        """Frames are authenticated: the link has a key."""
        return bool(self.key)

    @property
    def deadline_ns(self) -> int | None:
        """When the pending exchange times out, or None."""
        return None if self.pending is None else self.pending.deadline_ns

    def _admit(self, frame: Frame, now_ns: int) -> tuple[list, bool]:
        """Expire a pending exchange that is due, then check ``frame`` (``_rejection``):
        (the outcomes so far, whether it advances a handshake); a refused frame is counted.
        """
        outcomes = self.on_time(now_ns)
        reason = self._rejection(frame)
        if reason is not None:
            self.counters.reject(reason)
        return outcomes, reason is None


class Handshake(Link):
    """The IR link of one robot: its side of the handshake with its one partner.

    ``key``: the experiment's key (b'' = no authentication); ``epoch``: this link's session
    epoch, larger than that of any earlier session of the same robot. Times are integer
    nanoseconds of the caller's clock (the node's clock, sim time in lockstep mode). Every
    method returns what to transmit and what ended.
    """

    def __init__(self, robot_id: int, partner_id: int, role: str, timeout_s: float = 0.1,
                 payload: bytes = b'{}', *, key: bytes, epoch: int):
        validate_config(robot_id, partner_id, role, timeout_s, key, epoch)
        self.robot_id, self.partner_id, self.role = robot_id, partner_id, role
        self.timeout_ns = int(round(timeout_s * 1e9))
        self.payload = bytes(payload)
        self.key, self.epoch = key, epoch
        self.counters = Counters([f'frames_rejected_{r}' for r in REJECT_REASONS] + list(EVENTS))
        self._last_attempt_stamp_ns = None
        self.pending: _Exchange | None = None
        self._next_sequence = 1
        #: the partner's newest authenticated session and its replay window (None: none yet)
        self.partner: Session | None = None

    def session_epoch(self, robot_id: int) -> int | None:
        """The newest authenticated session epoch of robot ``robot_id``, or None."""
        return self.partner.epoch if self.partner and robot_id == self.partner_id else None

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
        return [self._frame(0, sequence, REQUEST, self.payload, stamp_ns)], outcomes

    def on_frame(self, frame: Frame, now_ns: int) -> tuple[list[Frame], list[Outcome]]:
        """A frame the channel delivered to this robot."""
        outcomes, admitted = self._admit(frame, now_ns)
        if not admitted:
            return [], outcomes
        self.partner.last[frame.kind] = frame.sequence
        if frame.kind == REQUEST:  # receiver: a new exchange replaces a half-open one
            self.pending = _Exchange(frame.sequence, frame.stamp_ns,
                                     self._deadline(now_ns, frame.stamp_ns),
                                     frame.payload, frame.epoch)
            self.counters.add('handshakes_started')
            ack = self._frame(frame.epoch, frame.sequence, ACKNOWLEDGE, self.payload,
                              frame.stamp_ns)
            return [ack], outcomes
        done, self.pending = self.pending, None
        self.counters.add('matings')
        partner_payload = frame.payload if frame.kind == ACKNOWLEDGE else done.partner_payload
        outcomes.append(Outcome(done.sequence, True, self.partner_id, partner_payload,
                                stamp_ns=done.stamp_ns))
        if frame.kind == ACKNOWLEDGE:  # sender: tell the receiver both directions work
            confirm = self._frame(frame.epoch, done.sequence, CONFIRM, b'', done.stamp_ns)
            return [confirm], outcomes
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

    def _frame(self, peer_epoch: int, sequence: int, kind: int, payload: bytes,
               stamp_ns: int) -> Frame:
        return sign(Frame(self.robot_id, self.partner_id, self.epoch, peer_epoch, sequence,
                          kind, payload, stamp_ns), self.key)

    def _rejection(self, frame: Frame) -> str | None:
        """Why ``frame`` is refused, or None when it advances the handshake.

        An authentic frame of the partner of a newer epoch than its newest known one starts
        that session's replay window (the partner restarted), whatever follows.
        """
        reason = authentic_for(frame, self.key, self.robot_id)
        if reason is not None:
            return reason
        if frame.from_id != self.partner_id:
            return 'foreign'
        if frame.kind not in ACCEPTS[self.role]:
            return 'wrong_direction'
        if self.partner is not None and frame.epoch < self.partner.epoch:
            return 'stale_epoch'
        if self.partner is None or frame.epoch > self.partner.epoch:
            self.partner = Session(frame.epoch)
            self.counters.add('partner_epochs')
        if frame.sequence <= self.partner.last[frame.kind]:
            return 'replayed'
        if frame.kind != REQUEST and (
                self.pending is None or frame.sequence != self.pending.sequence
                or frame.peer_epoch != self.epoch      # answers an earlier session of ours
                or frame.kind == CONFIRM and frame.epoch != self.pending.partner_epoch):
            return 'unexpected'
        if frame.kind != CONFIRM and not is_json(frame.payload):
            return 'bad_payload'
        return None
