"""The ROS-free IR handshake core: request, acknowledge, confirm between sender 1 and receiver 2,
authenticated with the experiment's key, one replay window per session epoch of the partner."""
import dataclasses
import hashlib
import hmac
import json
import struct

import pytest

from cr_ir_link import protocol
from cr_ir_link.protocol import (ACKNOWLEDGE, CONFIRM, REQUEST, Counters, Frame, Handshake,
                                 Outcome, sign, verify)

MS = 1_000_000
STAMP = 0  # the attempt stamp: the first step (no later than the node clocks of these tests)
SENDER_PAYLOAD = b'{"alpha":0.125}'
RECEIVER_PAYLOAD = b'{"alpha":0.25}'
KEY = bytes(range(32))                  # the experiment's key
OTHER_KEY = bytes(range(100, 132))      # a key the forger guessed (or another run's)
#: session epochs: the sender's and receiver's first, then each one's after a restart
SENDER_EPOCH, RECEIVER_EPOCH, SENDER_EPOCH_2, RECEIVER_EPOCH_2 = 1000, 2000, 3000, 4000
MAX_U32 = 2**32 - 1


def sender(epoch=SENDER_EPOCH, timeout_s=0.1, key=KEY):
    return Handshake(1, 2, 'sender', timeout_s, SENDER_PAYLOAD, key=key, epoch=epoch)


def receiver(epoch=RECEIVER_EPOCH, timeout_s=0.1, key=KEY):
    return Handshake(2, 1, 'receiver', timeout_s, RECEIVER_PAYLOAD, key=key, epoch=epoch)


def pair(timeout_s=0.1):
    return sender(timeout_s=timeout_s), receiver(timeout_s=timeout_s)


def frame(from_id, to_id, sequence, kind, payload=b'{}', epoch=None, peer_epoch=0,
          stamp_ns=STAMP, key=KEY):
    """A frame signed with ``key``, by default in the first session of its transmitter."""
    if epoch is None:
        epoch = SENDER_EPOCH if from_id == 1 else RECEIVER_EPOCH
    return sign(Frame(from_id, to_id, epoch, peer_epoch, sequence, kind, payload, stamp_ns), key)


def relay(link, frames, now_ns):
    """Deliver every frame to ``link``; all it sends back and every outcome."""
    sent, outcomes = [], []
    for f in frames:
        out, ends = link.on_frame(f, now_ns)
        sent += out
        outcomes += ends
    return sent, outcomes


def handshake(s, r, now_ns, stamp_ns=STAMP):
    """One attempt of ``s`` over a lossless channel: the frames and both outcomes."""
    request, _ = s.on_attempt(now_ns, stamp_ns)
    ack, _ = relay(r, request, now_ns)
    confirm, sender_ends = relay(s, ack, now_ns)
    _, receiver_ends = relay(r, confirm, now_ns)
    return (request, ack, confirm), sender_ends, receiver_ends


def mated(s, r, now_ns, stamp_ns=STAMP):
    _, sender_ends, receiver_ends = handshake(s, r, now_ns, stamp_ns)
    return ([e.success for e in sender_ends] == [True]
            and [e.success for e in receiver_ends] == [True])


def rejected(link):
    return {k[len('frames_rejected_'):]: v for k, v in link.counters.as_dict().items()
            if k.startswith('frames_rejected_') and v}


def test_kinds_packing_and_the_mac_over_every_field():
    assert (REQUEST, ACKNOWLEDGE, CONFIRM) == (1, 2, 3)
    f = Frame(1, 2, 0x0102030405060708, 9, 7, REQUEST, b'{}', stamp_ns=5)
    assert f.signed_bytes() == (bytes([1, 2]) + bytes(range(1, 9)) + bytes(7) + bytes([9])
                                + bytes([0, 0, 0, 7, 1]) + bytes(7) + bytes([5]) + b'{}')
    signed = sign(f, KEY)
    assert signed.mac == hmac.new(KEY, f.signed_bytes(), hashlib.sha256).digest()
    assert len(signed.mac) == protocol.MAC_SIZE and verify(signed, KEY)
    assert sign(f, KEY) == signed                       # deterministic: a resend is identical
    assert not verify(signed, OTHER_KEY) and not verify(signed, b'')
    # every field is covered: change any one and the MAC no longer verifies
    for name, value in (('from_id', 3), ('to_id', 3), ('epoch', 1), ('peer_epoch', 8),
                        ('sequence', 8), ('kind', ACKNOWLEDGE), ('payload', b'[]'),
                        ('stamp_ns', 6)):
        assert not verify(dataclasses.replace(signed, **{name: value}), KEY), name
    with pytest.raises(dataclasses.FrozenInstanceError):
        signed.sequence = 8
    with pytest.raises(struct.error):
        Frame(256, 2, 1, 0, 7, REQUEST).signed_bytes()


def test_keys():
    assert protocol.parse_key('') == b''
    assert protocol.parse_key('00' * 15 + 'ff') == bytes(15) + b'\xff'
    for bad in ('xyz', 'abc', '00' * 15, None):
        with pytest.raises(ValueError, match="'auth_key'"):
            protocol.parse_key(bad)
    assert protocol.key_id(b'') == ''
    assert protocol.key_id(KEY) == protocol.key_id(bytes(KEY)) != protocol.key_id(OTHER_KEY)
    assert len(protocol.key_id(KEY)) == 8
    assert sender().authenticated and not sender(key=b'').authenticated


def test_full_handshake_both_roles():
    s, r = pair()
    now = 1000 * MS
    request, ends = s.on_attempt(now, STAMP)
    assert ends == []
    assert request == [frame(1, 2, 1, REQUEST, SENDER_PAYLOAD)]

    ack, ends = relay(r, request, now + 1 * MS)
    assert ends == []
    assert ack == [frame(2, 1, 1, ACKNOWLEDGE, RECEIVER_PAYLOAD, peer_epoch=SENDER_EPOCH)]

    confirm, sender_ends = relay(s, ack, now + 2 * MS)
    assert confirm == [frame(1, 2, 1, CONFIRM, b'', peer_epoch=RECEIVER_EPOCH)]
    assert sender_ends == [Outcome(1, True, 2, RECEIVER_PAYLOAD, '', STAMP)]

    nothing, receiver_ends = relay(r, confirm, now + 3 * MS)
    assert nothing == []
    assert receiver_ends == [Outcome(1, True, 1, SENDER_PAYLOAD, '', STAMP)]

    for link in (s, r):
        assert link.pending is None
        assert link.counters['matings'] == 1
        assert link.counters['handshakes_started'] == 1
        assert link.counters['partner_epochs'] == 1
        assert rejected(link) == {}
        assert link.on_time(now + 10**10) == []  # nothing left to time out

    # the next attempt gets the next sequence and works again
    request, _ = s.on_attempt(now + 200 * MS, STAMP + 200 * MS)
    assert request[0].sequence == 2
    ack, _ = relay(r, request, now + 201 * MS)
    confirm, (end,) = relay(s, ack, now + 202 * MS)
    _, (receiver_end,) = relay(r, confirm, now + 203 * MS)
    assert end.success and receiver_end.success and end.sequence == receiver_end.sequence == 2
    assert end.stamp_ns == receiver_end.stamp_ns == STAMP + 200 * MS


def test_receiver_ignores_attempts():
    _, r = pair()
    assert r.on_attempt(0, STAMP) == ([], [])
    assert r.counters['attempts_ignored'] == 1 and r.pending is None


def test_sender_timeout_on_node_clock():
    s, r = pair(timeout_s=0.1)
    request, _ = s.on_attempt(1000 * MS, STAMP)
    assert s.deadline_ns == 1100 * MS
    assert s.on_time(1099 * MS) == []
    assert s.on_time(1100 * MS) == [Outcome(1, False, 2, b'', 'timeout', STAMP)]
    assert s.pending is None and s.counters['timeouts'] == 1
    assert s.on_time(2000 * MS) == []  # reported once
    # the late ACK is no mating
    ack, _ = relay(r, request, 1150 * MS)
    confirm, ends = relay(s, ack, 1200 * MS)
    assert confirm == [] and ends == []
    assert rejected(s) == {'unexpected': 1}


def test_a_late_answer_times_out_first():
    s, r = pair(timeout_s=0.1)
    request, _ = s.on_attempt(0, STAMP)
    ack, _ = relay(r, request, 1 * MS)
    confirm, ends = relay(s, ack, 100 * MS)  # the deadline passed before the timer ran
    assert confirm == [] and [(e.success, e.reason) for e in ends] == [(False, 'timeout')]
    assert s.counters['matings'] == 0


def test_receiver_drops_half_open_exchange_silently():
    s, r = pair(timeout_s=0.1)
    request, _ = s.on_attempt(0, STAMP)
    relay(r, request, 0)
    assert r.pending is not None
    assert r.on_time(100 * MS) == []
    assert r.pending is None and r.counters['timeouts'] == 1
    # the CONFIRM that comes too late is no mating
    confirm = frame(1, 2, 1, CONFIRM, b'', peer_epoch=RECEIVER_EPOCH)
    assert relay(r, [confirm], 150 * MS) == ([], [])
    assert rejected(r) == {'unexpected': 1}


def test_new_attempt_supersedes_the_pending_one():
    s, r = pair()
    first, _ = s.on_attempt(0, STAMP)
    second, ends = s.on_attempt(10 * MS, STAMP + 1)
    assert ends == [Outcome(1, False, 2, b'', 'superseded', STAMP)]
    assert second[0].sequence == 2 and s.counters['superseded'] == 1
    # the answer to the superseded request is no mating; the new one completes
    old_ack, _ = relay(r, first, 11 * MS)
    assert relay(s, old_ack, 12 * MS) == ([], [])
    assert rejected(s) == {'unexpected': 1}
    ack, _ = relay(r, second, 13 * MS)
    confirm, (end,) = relay(s, ack, 14 * MS)
    assert end.success and end.sequence == 2 and end.stamp_ns == STAMP + 1
    _, (receiver_end,) = relay(r, confirm, 15 * MS)
    assert receiver_end.success and receiver_end.sequence == 2


REQUEST_1 = frame(1, 2, 1, REQUEST)


@pytest.mark.parametrize('f, reason', [
    (frame(1, 3, 1, REQUEST), 'not_addressed'),
    (frame(3, 2, 1, REQUEST), 'foreign'),
    (dataclasses.replace(REQUEST_1, mac=bytes(32)), 'forged'),
    (frame(1, 2, 1, REQUEST, key=OTHER_KEY), 'forged'),
    (frame(1, 2, 1, REQUEST, key=b''), 'forged'),                  # what anyone can compute
    (dataclasses.replace(REQUEST_1, payload=b'{"x":1}'), 'forged'),
    (dataclasses.replace(REQUEST_1, sequence=9), 'forged'),
    (dataclasses.replace(REQUEST_1, epoch=SENDER_EPOCH + 1), 'forged'),
    (dataclasses.replace(REQUEST_1, stamp_ns=STAMP + 1), 'forged'),
    (frame(1, 2, 1, 7), 'bad_kind'),
    (frame(1, 2, 1, 0), 'bad_kind'),
    (frame(1, 2, 1, ACKNOWLEDGE), 'wrong_direction'),
    (frame(1, 2, 1, REQUEST, b'{not json'), 'bad_payload'),
    (frame(1, 2, 1, REQUEST, b'\xff\xfe'), 'bad_payload'),
    (frame(1, 2, 0, REQUEST), 'replayed'),
    (frame(1, 2, 1, CONFIRM, b'', peer_epoch=RECEIVER_EPOCH), 'unexpected'),
    (Frame(1, 2, 1, 0, -1, REQUEST, b'{}', 0, bytes(32)), 'malformed'),
    (Frame(1, 2, 2**64, 0, 1, REQUEST, b'{}', 0, bytes(32)), 'malformed'),
    (Frame(1, 2, 1, 0, 1, REQUEST, None, 0, bytes(32)), 'malformed'),
    (dataclasses.replace(REQUEST_1, mac=REQUEST_1.mac[:31]), 'malformed'),
    (dataclasses.replace(REQUEST_1, mac=None), 'malformed'),
])
def test_receiver_rejects_and_counts(f, reason):
    r = receiver()
    assert r.on_frame(f, 0) == ([], [])
    assert rejected(r) == {reason: 1}
    assert r.pending is None and r.counters['matings'] == 0


@pytest.mark.parametrize('f, reason', [
    (frame(2, 1, 1, REQUEST), 'wrong_direction'),
    (frame(2, 1, 1, CONFIRM, b''), 'wrong_direction'),
    (frame(3, 1, 1, ACKNOWLEDGE, peer_epoch=SENDER_EPOCH), 'foreign'),
    (frame(2, 9, 1, ACKNOWLEDGE, peer_epoch=SENDER_EPOCH), 'not_addressed'),
    (frame(2, 1, 2, ACKNOWLEDGE, peer_epoch=SENDER_EPOCH), 'unexpected'),  # not the pending
    (frame(2, 1, 1, ACKNOWLEDGE, peer_epoch=SENDER_EPOCH - 1), 'unexpected'),  # not my session
    (frame(2, 1, 1, ACKNOWLEDGE, peer_epoch=SENDER_EPOCH, key=OTHER_KEY), 'forged'),
    (frame(2, 1, 1, ACKNOWLEDGE, b'nope', peer_epoch=SENDER_EPOCH), 'bad_payload'),
])
def test_sender_rejects_and_counts(f, reason):
    s = sender()
    s.on_attempt(0, STAMP)
    assert s.on_frame(f, 1 * MS) == ([], [])
    assert rejected(s) == {reason: 1}
    assert s.pending is not None and s.counters['matings'] == 0


def test_forged_frames_with_fresh_sequences_never_mate_and_are_counted():
    """Frames made without the key -- fresh sequences, any epoch, the empty key's MAC -- are
    refused as forged and change nothing: the real handshake after them mates."""
    s, r = pair()
    forgeries = [frame(1, 2, seq, REQUEST, epoch=epoch, key=key)
                 for seq, epoch, key in ((100, SENDER_EPOCH, OTHER_KEY), (101, 2**64 - 1, b''),
                                         (MAX_U32, SENDER_EPOCH, b''))]
    forgeries.append(frame(1, 2, 100, CONFIRM, b'', peer_epoch=RECEIVER_EPOCH, key=b''))
    assert relay(r, forgeries, 0) == ([], [])
    forged_ack = frame(2, 1, 1, ACKNOWLEDGE, peer_epoch=SENDER_EPOCH, key=OTHER_KEY)
    request, _ = s.on_attempt(0, STAMP)
    assert relay(s, [forged_ack], 0) == ([], [])
    assert rejected(r) == {'forged': 4} and rejected(s) == {'forged': 1}
    assert r.partner is None and s.pending is not None      # nothing moved
    ack, _ = relay(r, request, 1 * MS)
    confirm, (end,) = relay(s, ack, 2 * MS)
    _, (receiver_end,) = relay(r, confirm, 3 * MS)
    assert end.success and receiver_end.success


def test_the_max_sequence_request_attack_no_longer_blocks_matings():
    """Before: one REQUEST with sequence 2**32-1 and a valid CRC made every later REQUEST of
    the sender 'replayed'. Without the key it is refused as forged; every later attempt mates."""
    s, r = pair()
    attack = frame(1, 2, MAX_U32, REQUEST, key=OTHER_KEY)
    assert relay(r, [attack], 0) == ([], [])
    assert rejected(r) == {'forged': 1}
    assert all(mated(s, r, k * 200 * MS, STAMP + k * 200 * MS) for k in range(5))
    assert r.counters['matings'] == s.counters['matings'] == 5 and rejected(s) == {}


def test_without_a_key_frames_are_not_authenticated():
    """The empty key: two such links mate, a corrupt frame is still refused, but anyone can
    forge a frame (so the max-sequence REQUEST blocks the sender's session, until it
    restarts); links with and without a key refuse each other's frames."""
    s, r = sender(key=b''), receiver(key=b'')
    assert mated(s, r, 0)
    corrupt = dataclasses.replace(frame(1, 2, 2, REQUEST, key=b''), sequence=3)
    assert relay(r, [corrupt], 0) == ([], []) and rejected(r) == {'forged': 1}
    assert relay(r, [frame(1, 2, MAX_U32, REQUEST, key=b'')], 0)[0]     # accepted: forgeable
    assert not mated(s, r, 200 * MS, 200 * MS) and rejected(r)['replayed'] == 1
    assert mated(sender(epoch=SENDER_EPOCH_2, key=b''), r, 400 * MS, 400 * MS)  # restarted

    keyed, unkeyed = sender(), receiver(key=b'')
    request, _ = keyed.on_attempt(0, STAMP)
    assert relay(unkeyed, request, 0) == ([], []) and rejected(unkeyed)['forged'] == 1
    keyed_r, unkeyed_s = receiver(), sender(key=b'')
    request, _ = unkeyed_s.on_attempt(0, STAMP)
    assert relay(keyed_r, request, 0) == ([], []) and rejected(keyed_r) == {'forged': 1}


def test_replays_of_a_completed_exchange_are_rejected():
    s, r = pair()
    (request, ack, confirm), _, _ = handshake(s, r, 0)
    assert s.counters['matings'] == r.counters['matings'] == 1

    # the recorded frames, played again: no new exchange, no mating
    assert relay(r, request, 4 * MS) == ([], [])
    assert relay(s, ack, 5 * MS) == ([], [])
    assert relay(r, confirm, 6 * MS) == ([], [])
    assert rejected(r) == {'replayed': 2} and rejected(s) == {'replayed': 1}
    # also while a new exchange is pending: an old ACK can't complete it
    s.on_attempt(10 * MS, STAMP + 1)
    assert relay(s, ack, 11 * MS) == ([], [])
    assert rejected(s) == {'replayed': 2}
    assert s.counters['matings'] == r.counters['matings'] == 1


def test_a_replayed_request_does_not_hijack_a_pending_exchange():
    s, r = pair()
    request1, _ = s.on_attempt(0, STAMP)
    relay(s, relay(r, request1, 0)[0], 0)  # ACK reached the sender, CONFIRM lost
    request2, _ = s.on_attempt(1 * MS, STAMP + 1)
    ack2, _ = relay(r, request2, 1 * MS)
    assert relay(r, request1, 2 * MS) == ([], [])  # replayed
    assert r.pending.sequence == 2
    confirm2, _ = relay(s, ack2, 3 * MS)
    _, (end,) = relay(r, confirm2, 4 * MS)
    assert end.success and end.sequence == 2


def test_a_restarted_sender_is_accepted_and_its_earlier_life_is_not():
    """The sender restarts alone (new, later epoch; its sequences start at 1 again): the
    receiver takes it as a new session at once; frames of the earlier session are stale, and
    the receiver's answers to that session can't complete an exchange of the new one."""
    s, r = pair()
    assert mated(s, r, 0) and mated(s, r, 200 * MS, 200 * MS)
    (old_request, old_ack, old_confirm), _, _ = handshake(s, r, 400 * MS, 400 * MS)

    s2 = sender(epoch=SENDER_EPOCH_2)
    request, _ = s2.on_attempt(600 * MS, 600 * MS)
    assert request[0].sequence == 1 and request[0].epoch == SENDER_EPOCH_2
    # an ACK the receiver sent to the earlier session, for sequence 1 too: not for this one
    first_ack = frame(2, 1, 1, ACKNOWLEDGE, RECEIVER_PAYLOAD, peer_epoch=SENDER_EPOCH)
    assert relay(s2, [first_ack], 600 * MS) == ([], []) and rejected(s2) == {'unexpected': 1}
    ack, _ = relay(r, request, 600 * MS)                       # a new session: accepted
    assert r.counters['partner_epochs'] == 2 and r.partner.epoch == SENDER_EPOCH_2
    confirm, (end,) = relay(s2, ack, 600 * MS)
    _, (receiver_end,) = relay(r, confirm, 600 * MS)
    assert end.success and receiver_end.success and end.sequence == 1

    # the earlier session's frames, played to the receiver: stale
    assert relay(r, [*old_request, *old_confirm], 800 * MS) == ([], [])
    assert rejected(r) == {'stale_epoch': 2}
    assert mated(s2, r, 800 * MS, 800 * MS)


def test_a_restarted_receiver_is_accepted_and_its_earlier_life_is_not():
    s, r = pair()
    (old_request, old_ack, old_confirm), _, _ = handshake(s, r, 0)
    r2 = receiver(epoch=RECEIVER_EPOCH_2)
    # the recorded REQUEST and CONFIRM played to the new receiver: no mating (the CONFIRM
    # answers the earlier receiver's ACK)
    ack, _ = relay(r2, old_request, 100 * MS)
    assert relay(r2, old_confirm, 100 * MS) == ([], []) and rejected(r2) == {'unexpected': 1}
    assert r2.counters['matings'] == 0
    assert relay(s, ack, 100 * MS) == ([], [])                 # nothing pending on the sender
    # the real next attempt mates with the new receiver at once
    assert mated(s, r2, 200 * MS, 200 * MS)
    assert s.counters['partner_epochs'] == 2 and s.partner.epoch == RECEIVER_EPOCH_2
    # the earlier receiver's ACK, played to the sender: stale
    s.on_attempt(400 * MS, 400 * MS)
    assert relay(s, old_ack, 400 * MS) == ([], [])
    assert rejected(s) == {'unexpected': 1, 'stale_epoch': 1}


def test_a_restart_in_mid_exchange():
    """The receiver restarts between its ACK and the CONFIRM: that exchange cannot mate (the
    new receiver never heard the REQUEST); the next one does."""
    s, r = pair()
    request, _ = s.on_attempt(0, STAMP)
    ack, _ = relay(r, request, 0)
    r2 = receiver(epoch=RECEIVER_EPOCH_2)
    confirm, (end,) = relay(s, ack, 0)            # the sender heard the earlier receiver
    assert end.success
    assert relay(r2, confirm, 0) == ([], []) and rejected(r2) == {'unexpected': 1}
    assert mated(s, r2, 200 * MS, 200 * MS)


def test_counters():
    counters = Counters(['a'])
    counters.add('a')
    counters.add('b', 3)
    counters.reject('forged')
    assert counters.as_dict() == {'a': 1, 'b': 3, 'frames_rejected_forged': 1}
    assert counters['missing'] == 0
    # a link reports every counter from the start, zeros included
    names = sender().counters.as_dict()
    assert {'handshakes_started', 'matings', 'timeouts', 'partner_epochs'} <= set(names)
    assert {f'frames_rejected_{r}' for r in protocol.REJECT_REASONS} <= set(names)
    assert {'frames_rejected_forged', 'frames_rejected_stale_epoch',
            'frames_rejected_replayed'} <= set(names)
    assert set(names.values()) == {0}


def test_payload_encoding():
    assert protocol.encode_payload('{"alpha": 0.125, "name": "cr\u00e9"}') == \
        '{"alpha":0.125,"name":"cr\u00e9"}'.encode('utf-8')
    assert protocol.encode_payload('{}') == b'{}'
    for bad in ('{bad', '', "{'a': 1}"):
        with pytest.raises(ValueError, match="'payload'"):
            protocol.encode_payload(bad)
    assert protocol.is_json(b'{"a":[1,2]}') and not protocol.is_json(b'{')
    assert json.loads(protocol.encode_payload(' [1, 2] ')) == [1, 2]


@pytest.mark.parametrize('kwargs, name', [
    (dict(robot_id=0), 'robot_id'), (dict(robot_id=256), 'robot_id'),
    (dict(robot_id=1.0), 'robot_id'), (dict(partner_id=0), 'partner_id'),
    (dict(partner_id=1), 'partner_id'), (dict(role='leader'), 'role'),
    (dict(timeout_s=0.001), 'timeout'), (dict(timeout_s=10.5), 'timeout'),
    (dict(timeout_s=0.0), 'timeout'), (dict(key=bytes(15)), 'auth_key'),
    (dict(key='00' * 32), 'auth_key'), (dict(epoch=0), 'epoch'), (dict(epoch=2**64), 'epoch'),
])
def test_invalid_configuration_names_the_parameter(kwargs, name):
    config = dict(robot_id=1, partner_id=2, role='sender', timeout_s=0.1, key=KEY, epoch=1)
    with pytest.raises(ValueError, match=name):
        Handshake(**(config | kwargs))
    Handshake(1, 2, 'sender', 10.0, key=b'', epoch=2**64 - 1)  # the bounds
    Handshake(255, 1, 'receiver', 0.0011, key=bytes(16), epoch=1)


def test_a_repeated_attempt_starts_no_second_handshake():
    s = sender()
    frames, _ = s.on_attempt(0, 200_000_000)
    assert len(frames) == 1
    assert s.on_attempt(1_000, 200_000_000) == ([], [])
    assert s.counters['attempts_repeated'] == 1
    assert s.counters['handshakes_started'] == 1
    frames, outcomes = s.on_attempt(2_000, 400_000_000)   # the next step's attempt
    assert len(frames) == 1 and outcomes[0].reason == 'superseded'


def test_the_timeout_counts_from_the_attempt_stamp_when_the_clock_lags():
    """Lockstep: the sim clock may still show the previous step when the decision arrives."""
    step = 200_000_000
    s, r = pair()
    (request,), _ = s.on_attempt(now_ns=4 * step, stamp_ns=5 * step)
    (ack,), _ = r.on_frame(request, now_ns=4 * step)
    # the clock reaches the step itself before the answer: still within the timeout
    (confirm,), outcomes = s.on_frame(ack, now_ns=5 * step)
    assert outcomes[0].success
    _, outcomes = r.on_frame(confirm, now_ns=5 * step)
    assert outcomes[0].success
