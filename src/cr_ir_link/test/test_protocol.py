"""The ROS-free IR handshake core: request, acknowledge, confirm between sender 1 and receiver 2."""
import dataclasses
import json
import struct
import zlib

import pytest

from cr_ir_link import protocol
from cr_ir_link.protocol import (ACKNOWLEDGE, CONFIRM, REQUEST, Counters, Frame, Handshake,
                                 Outcome, checksum, make_frame)

MS = 1_000_000
STAMP = 0  # the attempt stamp: the first step (no later than the node clocks of these tests)
SENDER_PAYLOAD = b'{"alpha":0.125}'
RECEIVER_PAYLOAD = b'{"alpha":0.25}'


def pair(timeout_s=0.1):
    return (Handshake(1, 2, 'sender', timeout_s, SENDER_PAYLOAD),
            Handshake(2, 1, 'receiver', timeout_s, RECEIVER_PAYLOAD))


def relay(link, frames, now_ns):
    """Deliver every frame to ``link``; all it sends back and every outcome."""
    sent, outcomes = [], []
    for frame in frames:
        out, ends = link.on_frame(frame, now_ns)
        sent += out
        outcomes += ends
    return sent, outcomes


def rejected(link):
    return {k[len('frames_rejected_'):]: v for k, v in link.counters.as_dict().items()
            if k.startswith('frames_rejected_') and v}


def test_kinds_and_packing():
    assert (REQUEST, ACKNOWLEDGE, CONFIRM) == (1, 2, 3)
    assert protocol.pack(1, 2, 7, REQUEST, b'{}') == bytes([1, 2, 0, 0, 0, 7, 1]) + b'{}'
    assert checksum(1, 2, 7, REQUEST, b'{}') == zlib.crc32(bytes([1, 2, 0, 0, 0, 7, 1, 123, 125]))
    # every field is covered
    base = checksum(1, 2, 7, REQUEST, b'{}')
    for changed in ((3, 2, 7, 1, b'{}'), (1, 3, 7, 1, b'{}'), (1, 2, 8, 1, b'{}'),
                    (1, 2, 7, 2, b'{}'), (1, 2, 7, 1, b'[]')):
        assert checksum(*changed) != base
    frame = make_frame(1, 2, 7, REQUEST, b'{}', stamp_ns=5)
    assert frame == Frame(1, 2, 7, REQUEST, b'{}', base, 5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        frame.sequence = 8
    with pytest.raises(struct.error):
        checksum(256, 2, 7, REQUEST, b'')


def test_full_handshake_both_roles():
    sender, receiver = pair()
    now = 1000 * MS
    request, ends = sender.on_attempt(now, STAMP)
    assert ends == []
    assert request == [make_frame(1, 2, 1, REQUEST, SENDER_PAYLOAD, STAMP)]

    ack, ends = relay(receiver, request, now + 1 * MS)
    assert ends == []
    assert ack == [make_frame(2, 1, 1, ACKNOWLEDGE, RECEIVER_PAYLOAD, STAMP)]

    confirm, sender_ends = relay(sender, ack, now + 2 * MS)
    assert confirm == [make_frame(1, 2, 1, CONFIRM, b'', STAMP)]
    assert sender_ends == [Outcome(1, True, 2, RECEIVER_PAYLOAD, '', STAMP)]

    nothing, receiver_ends = relay(receiver, confirm, now + 3 * MS)
    assert nothing == []
    assert receiver_ends == [Outcome(1, True, 1, SENDER_PAYLOAD, '', STAMP)]

    for link in (sender, receiver):
        assert link.pending is None
        assert link.counters['matings'] == 1
        assert link.counters['handshakes_started'] == 1
        assert rejected(link) == {}
        assert link.on_time(now + 10**10) == []  # nothing left to time out

    # the next attempt gets the next sequence and works again
    request, _ = sender.on_attempt(now + 200 * MS, STAMP + 200 * MS)
    assert request[0].sequence == 2
    ack, _ = relay(receiver, request, now + 201 * MS)
    confirm, (end,) = relay(sender, ack, now + 202 * MS)
    _, (receiver_end,) = relay(receiver, confirm, now + 203 * MS)
    assert end.success and receiver_end.success and end.sequence == receiver_end.sequence == 2
    assert end.stamp_ns == receiver_end.stamp_ns == STAMP + 200 * MS


def test_receiver_ignores_attempts():
    _, receiver = pair()
    assert receiver.on_attempt(0, STAMP) == ([], [])
    assert receiver.counters['attempts_ignored'] == 1 and receiver.pending is None


def test_sender_timeout_on_node_clock():
    sender, receiver = pair(timeout_s=0.1)
    request, _ = sender.on_attempt(1000 * MS, STAMP)
    assert sender.deadline_ns == 1100 * MS
    assert sender.on_time(1099 * MS) == []
    assert sender.on_time(1100 * MS) == [Outcome(1, False, 2, b'', 'timeout', STAMP)]
    assert sender.pending is None and sender.counters['timeouts'] == 1
    assert sender.on_time(2000 * MS) == []  # reported once
    # the late ACK is no mating
    ack, _ = relay(receiver, request, 1150 * MS)
    confirm, ends = relay(sender, ack, 1200 * MS)
    assert confirm == [] and ends == []
    assert rejected(sender) == {'unexpected': 1}


def test_a_late_answer_times_out_first():
    sender, receiver = pair(timeout_s=0.1)
    request, _ = sender.on_attempt(0, STAMP)
    ack, _ = relay(receiver, request, 1 * MS)
    confirm, ends = relay(sender, ack, 100 * MS)  # the deadline passed before the timer ran
    assert confirm == [] and [(e.success, e.reason) for e in ends] == [(False, 'timeout')]
    assert sender.counters['matings'] == 0


def test_receiver_drops_half_open_exchange_silently():
    sender, receiver = pair(timeout_s=0.1)
    request, _ = sender.on_attempt(0, STAMP)
    relay(receiver, request, 0)
    assert receiver.pending is not None
    assert receiver.on_time(100 * MS) == []
    assert receiver.pending is None and receiver.counters['timeouts'] == 1
    # the CONFIRM that comes too late is no mating
    confirm = make_frame(1, 2, 1, CONFIRM, b'', STAMP)
    assert relay(receiver, [confirm], 150 * MS) == ([], [])
    assert rejected(receiver) == {'unexpected': 1}


def test_new_attempt_supersedes_the_pending_one():
    sender, receiver = pair()
    first, _ = sender.on_attempt(0, STAMP)
    second, ends = sender.on_attempt(10 * MS, STAMP + 1)
    assert ends == [Outcome(1, False, 2, b'', 'superseded', STAMP)]
    assert second[0].sequence == 2 and sender.counters['superseded'] == 1
    # the answer to the superseded request is no mating; the new one completes
    old_ack, _ = relay(receiver, first, 11 * MS)
    assert relay(sender, old_ack, 12 * MS) == ([], [])
    assert rejected(sender) == {'unexpected': 1}
    ack, _ = relay(receiver, second, 13 * MS)
    confirm, (end,) = relay(sender, ack, 14 * MS)
    assert end.success and end.sequence == 2 and end.stamp_ns == STAMP + 1
    _, (receiver_end,) = relay(receiver, confirm, 15 * MS)
    assert receiver_end.success and receiver_end.sequence == 2


@pytest.mark.parametrize('frame, reason', [
    (make_frame(1, 3, 1, REQUEST, b'{}'), 'not_addressed'),
    (make_frame(3, 2, 1, REQUEST, b'{}'), 'foreign'),
    (dataclasses.replace(make_frame(1, 2, 1, REQUEST, b'{}'), checksum=0xDEADBEEF), 'checksum'),
    (dataclasses.replace(make_frame(1, 2, 1, REQUEST, b'{}'), payload=b'{"x":1}'), 'checksum'),
    (dataclasses.replace(make_frame(1, 2, 1, REQUEST, b'{}'), from_id=1, sequence=9), 'checksum'),
    (make_frame(1, 2, 1, 7, b'{}'), 'bad_kind'),
    (make_frame(1, 2, 1, 0, b'{}'), 'bad_kind'),
    (make_frame(1, 2, 1, ACKNOWLEDGE, b'{}'), 'wrong_direction'),
    (make_frame(1, 2, 1, REQUEST, b'{not json'), 'bad_payload'),
    (make_frame(1, 2, 1, REQUEST, b'\xff\xfe'), 'bad_payload'),
    (make_frame(1, 2, 0, REQUEST, b'{}'), 'replayed'),
    (make_frame(1, 2, 1, CONFIRM, b''), 'unexpected'),
    (Frame(1, 2, -1, REQUEST, b'{}', 0, 0), 'malformed'),
    (Frame(1, 2, 1, REQUEST, None, 0, 0), 'malformed'),
])
def test_receiver_rejects_and_counts(frame, reason):
    _, receiver = pair()
    assert receiver.on_frame(frame, 0) == ([], [])
    assert rejected(receiver) == {reason: 1}
    assert receiver.pending is None and receiver.counters['matings'] == 0


@pytest.mark.parametrize('frame, reason', [
    (make_frame(2, 1, 1, REQUEST, b'{}'), 'wrong_direction'),
    (make_frame(2, 1, 1, CONFIRM, b''), 'wrong_direction'),
    (make_frame(3, 1, 1, ACKNOWLEDGE, b'{}'), 'foreign'),
    (make_frame(2, 9, 1, ACKNOWLEDGE, b'{}'), 'not_addressed'),
    (make_frame(2, 1, 2, ACKNOWLEDGE, b'{}'), 'unexpected'),  # not the pending sequence
    (dataclasses.replace(make_frame(2, 1, 1, ACKNOWLEDGE, b'{}'), checksum=1), 'checksum'),
    (make_frame(2, 1, 1, ACKNOWLEDGE, b'nope'), 'bad_payload'),
])
def test_sender_rejects_and_counts(frame, reason):
    sender, _ = pair()
    sender.on_attempt(0, STAMP)
    assert sender.on_frame(frame, 1 * MS) == ([], [])
    assert rejected(sender) == {reason: 1}
    assert sender.pending is not None and sender.counters['matings'] == 0


def test_replays_of_a_completed_exchange_are_rejected():
    sender, receiver = pair()
    request, _ = sender.on_attempt(0, STAMP)
    ack, _ = relay(receiver, request, 1 * MS)
    confirm, _ = relay(sender, ack, 2 * MS)
    relay(receiver, confirm, 3 * MS)
    assert sender.counters['matings'] == receiver.counters['matings'] == 1

    # the recorded frames, played again: no new exchange, no mating
    assert relay(receiver, request, 4 * MS) == ([], [])
    assert relay(sender, ack, 5 * MS) == ([], [])
    assert relay(receiver, confirm, 6 * MS) == ([], [])
    assert rejected(receiver) == {'replayed': 2} and rejected(sender) == {'replayed': 1}
    # also while a new exchange is pending: an old ACK can't complete it
    sender.on_attempt(10 * MS, STAMP + 1)
    assert relay(sender, ack, 11 * MS) == ([], [])
    assert rejected(sender) == {'replayed': 2}
    assert sender.counters['matings'] == receiver.counters['matings'] == 1


def test_a_replayed_request_does_not_hijack_a_pending_exchange():
    sender, receiver = pair()
    request1, _ = sender.on_attempt(0, STAMP)
    relay(sender, relay(receiver, request1, 0)[0], 0)  # ACK reached the sender, CONFIRM lost
    request2, _ = sender.on_attempt(1 * MS, STAMP + 1)
    ack2, _ = relay(receiver, request2, 1 * MS)
    assert relay(receiver, request1, 2 * MS) == ([], [])  # replayed
    assert receiver.pending.sequence == 2
    confirm2, _ = relay(sender, ack2, 3 * MS)
    _, (end,) = relay(receiver, confirm2, 4 * MS)
    assert end.success and end.sequence == 2


def test_counters():
    counters = Counters(['a'])
    counters.add('a')
    counters.add('b', 3)
    counters.reject('checksum')
    assert counters.as_dict() == {'a': 1, 'b': 3, 'frames_rejected_checksum': 1}
    assert counters['missing'] == 0
    # a link reports every counter from the start, zeros included
    sender, _ = pair()
    names = sender.counters.as_dict()
    assert {'handshakes_started', 'matings', 'timeouts'} <= set(names)
    assert {f'frames_rejected_{r}' for r in protocol.REJECT_REASONS} <= set(names)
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
    (dict(timeout_s=0.0), 'timeout'),
])
def test_invalid_configuration_names_the_parameter(kwargs, name):
    config = dict(robot_id=1, partner_id=2, role='sender', timeout_s=0.1) | kwargs
    with pytest.raises(ValueError, match=f"'{name}'"):
        Handshake(**config)
    Handshake(1, 2, 'sender', 10.0)  # the bounds
    Handshake(255, 1, 'receiver', 0.0011)


def test_a_repeated_attempt_starts_no_second_handshake():
    sender = protocol.Handshake(1, 2, protocol.SENDER, 0.1, b'{}')
    frames, _ = sender.on_attempt(0, 200_000_000)
    assert len(frames) == 1
    assert sender.on_attempt(1_000, 200_000_000) == ([], [])
    assert sender.counters['attempts_repeated'] == 1
    assert sender.counters['handshakes_started'] == 1
    frames, outcomes = sender.on_attempt(2_000, 400_000_000)   # the next step's attempt
    assert len(frames) == 1 and outcomes[0].reason == 'superseded'


def test_the_timeout_counts_from_the_attempt_stamp_when_the_clock_lags():
    """Lockstep: the sim clock may still show the previous step when the decision arrives."""
    step = 200_000_000
    sender = protocol.Handshake(1, 2, protocol.SENDER, 0.1, b'{}')
    receiver = protocol.Handshake(2, 1, protocol.RECEIVER, 0.1, b'{}')
    (request,), _ = sender.on_attempt(now_ns=4 * step, stamp_ns=5 * step)
    (ack,), _ = receiver.on_frame(request, now_ns=4 * step)
    # the clock reaches the step itself before the answer: still within the timeout
    (confirm,), outcomes = sender.on_frame(ack, now_ns=5 * step)
    assert outcomes[0].success
    _, outcomes = receiver.on_frame(confirm, now_ns=5 * step)
    assert outcomes[0].success
