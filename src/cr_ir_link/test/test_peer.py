"""The colony's IR handshake (cr_ir_link.peer): any two robots mate, the roles settled per
encounter, each one's payload to the other, one replay window per partner. (The genome as
the payload: cr_evolution's test_genome.py.)
"""
import json

from cr_ir_link.peer import PeerHandshake
from cr_ir_link.protocol import ACKNOWLEDGE, BROADCAST, CONFIRM, Frame, REQUEST, sign
import pytest

KEY = bytes(range(32))
COLONY = (1, 2, 3, 4)
MS = 1_000_000
STEP = 200 * MS


def link(robot_id, payload=b'{}', refractory_s=0.0, key=KEY, colony=COLONY):
    return PeerHandshake(robot_id, colony, 0.1, payload, refractory_s, key=key,
                         epoch=1000 * robot_id)


def deliver(to, frames, now_ns=0):
    """Every frame to ``to``: what it sends back and its outcomes."""
    sent, ends = [], []
    for f in frames:
        out, done = to.on_frame(f, now_ns)
        sent += out
        ends += done
    return sent, ends


def mate(a, b, stamp_ns=0):
    """``a`` attempts and only ``b`` hears it, over a lossless channel: both outcomes."""
    request, _ = a.on_attempt(stamp_ns, stamp_ns)
    ack, _ = deliver(b, request, stamp_ns)
    confirm, a_ends = deliver(a, ack, stamp_ns)
    _, b_ends = deliver(b, confirm, stamp_ns)
    return a_ends, b_ends


def test_any_two_robots_mate_and_exchange_their_payloads():
    links = {i: link(i, json.dumps({'robot': i}).encode()) for i in COLONY}
    for a, b in ((3, 1), (2, 4), (4, 3)):
        stamp = STEP * a
        request, _ = links[a].on_attempt(stamp, stamp)
        assert request[0].to_id == BROADCAST and request[0].kind == REQUEST
        ack, _ = deliver(links[b], request, stamp)
        confirm, a_ends = deliver(links[a], ack, stamp)
        _, b_ends = deliver(links[b], confirm, stamp)
        assert [(o.success, o.partner_id) for o in a_ends] == [(True, b)]
        assert [(o.success, o.partner_id) for o in b_ends] == [(True, a)]
        assert json.loads(a_ends[0].partner_payload) == {'robot': b}
        assert json.loads(b_ends[0].partner_payload) == {'robot': a}


def test_a_request_heard_by_two_robots_mates_with_the_first_answer():
    a, b, c = link(2), link(1), link(3)
    request, _ = a.on_attempt(0, 0)
    ack_b, _ = deliver(b, request)
    ack_c, _ = deliver(c, request)
    confirm, a_ends = deliver(a, ack_b + ack_c)
    assert [(o.success, o.partner_id) for o in a_ends] == [(True, 1)]
    assert a.counters['frames_rejected_unexpected'] == 1           # c's answer came second
    assert [f.to_id for f in confirm] == [1]
    _, b_ends = deliver(b, confirm)
    assert b_ends[0].success
    _, c_ends = deliver(c, confirm)                                # not addressed to c
    assert c_ends == [] and c.counters['frames_rejected_not_addressed'] == 1
    assert c.on_time(STEP) == [] and c.counters['timeouts'] == 1  # its half-open ends silently


def test_crossed_requests_the_lower_id_initiates_the_higher_yields():
    one, two = link(1), link(2)
    r1, _ = one.on_attempt(0, 0)
    r2, _ = two.on_attempt(0, 0)
    nothing, _ = deliver(one, r2)
    assert nothing == [] and one.counters['crossed'] == 1
    ack, two_ends = deliver(two, r1)
    assert [(o.success, o.reason) for o in two_ends] == [(False, 'yielded')]
    assert two.counters['yielded'] == 1
    confirm, one_ends = deliver(one, ack)
    _, two_ends = deliver(two, confirm)
    assert one_ends[0].success and one_ends[0].partner_id == 2
    assert two_ends[0].success and two_ends[0].partner_id == 1


def test_no_mating_within_the_refractory_time_of_the_last():
    refractory = 1500 * 0.2          # colony.mating_refractory: 1500 steps
    one, two, three = (link(i, refractory_s=refractory) for i in (1, 2, 3))
    assert all(o.success for o in sum(mate(one, two), []))
    soon = 1499 * STEP
    assert one.on_attempt(soon, soon) == ([], []) and one.counters['attempts_refractory'] == 1
    request, _ = three.on_attempt(soon, soon)
    assert deliver(two, request, soon) == ([], [])
    assert two.counters['requests_refractory'] == 1
    later = 1500 * STEP
    a_ends, b_ends = mate(three, two, later)
    assert a_ends[0].success and b_ends[0].success


def test_foreign_forged_replayed_and_misdirected_frames_never_mate():
    one, two = link(1), link(2)
    outsider = link(9, colony=(9, 2))                 # the run's key, not of this colony
    request, _ = outsider.on_attempt(0, 0)
    assert deliver(two, request) == ([], []) and two.counters['frames_rejected_foreign'] == 1
    forged = sign(Frame(1, BROADCAST, 1000, 0, 7, REQUEST, b'{}', 0), bytes(32))
    assert deliver(two, [forged]) == ([], []) and two.counters['frames_rejected_forged'] == 1
    request, _ = one.on_attempt(0, 0)
    ack, _ = deliver(two, request)
    assert deliver(two, request) == ([], [])          # the same REQUEST again
    assert two.counters['frames_rejected_replayed'] == 1
    three_confirm = sign(Frame(3, 2, 3000, two.epoch, request[0].sequence, CONFIRM, b'', 0),
                         KEY)
    assert deliver(two, [three_confirm]) == ([], [])  # not the robot it answered
    assert two.counters['frames_rejected_unexpected'] == 1
    to_all = sign(Frame(1, BROADCAST, 1000, two.epoch, 1, ACKNOWLEDGE, b'{}', 0), KEY)
    assert deliver(two, [to_all]) == ([], [])         # only a REQUEST goes to every robot
    assert two.counters['frames_rejected_not_addressed'] == 1
    confirm, ends = deliver(one, ack)
    assert ends[0].success and deliver(two, confirm)[1][0].success


def test_a_payload_that_is_not_json_is_refused_on_arrival():
    a_ends, b_ends = mate(link(1), link(2, b'{"genes": [0.1, 0.'))     # truncated
    assert a_ends == [] and b_ends == []


@pytest.mark.parametrize('kwargs, name', [
    ({'robot_id': 0}, 'robot_id'), ({'colony': (1, 3)}, 'colony'),
    ({'colony': (2, 2)}, 'colony'), ({'colony': (2,)}, 'colony'),
    ({'colony': (2, 256)}, 'colony'), ({'timeout_s': 0.001}, 'timeout'),
    ({'refractory_s': -1.0}, 'refractory'), ({'key': b'short'}, 'auth_key')])
def test_invalid_configuration_names_the_parameter(kwargs, name):
    config = {'robot_id': 2, 'colony': COLONY, 'timeout_s': 0.1, 'refractory_s': 0.0,
              'key': KEY, 'epoch': 1}
    with pytest.raises(ValueError, match=name):
        PeerHandshake(**(config | kwargs))
