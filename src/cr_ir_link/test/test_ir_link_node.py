"""The ir_link node over DDS: two installed executables in /cr1 and /cr2, the test as the channel.

The test's own node relays /cr1/ir/tx -> /cr2/ir/rx and /cr2/ir/tx -> /cr1/ir/rx (or drops
frames), publishes the sender learner's Decision and reads both MatingResults and
/diagnostics. Both links hold the experiment's key ``KEY`` unless a test says otherwise.
Every wait is on an event with a timeout, never a fixed sleep.

Before a test sends anything once, :meth:`Channel.handshake` makes sure that it arrives: DDS
matching is not symmetric (a publisher may count a subscription that has not matched it yet,
and a volatile reader drops what a writer it has not matched sends), so each link must answer
a probe on every topic the test writes to it, from its own side, before the test goes on.
"""
import signal
import time

from builtin_interfaces.msg import Time
from cr_common.processes import ProcessGroup
from cr_interfaces.msg import Decision, IrFrame, IrStatus
from cr_ir_link import protocol
from cr_ir_link.ir_link_node import frame_from_msg, frame_to_msg
from ir_channel import (assert_clean_exit, Channel, compact, DISCOVERY_S, KEY, MAX_U32, NODES,
                        OTHER_KEY, PAYLOADS, STAMP, STAMP_NS, start_link, start_pair)
import pytest
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

pytestmark = pytest.mark.ros


def test_kinds_match_the_message():
    assert (protocol.REQUEST, protocol.ACKNOWLEDGE, protocol.CONFIRM) == \
        (IrFrame.REQUEST, IrFrame.ACKNOWLEDGE, IrFrame.CONFIRM)


def test_lossless_channel_gives_a_mating_with_each_others_payload(tmp_path, ros):
    add, spin_until = ros
    with ProcessGroup(tmp_path) as group:
        start_pair(group, tmp_path, timeout=2.0)
        channel = add(Channel())
        channel.handshake(spin_until)
        channel.attempt()
        spin_until(lambda: channel.results['/cr1'] and channel.results['/cr2'], 10.0,
                   'both mating results')

        (sender,), (receiver,) = channel.results['/cr1'], channel.results['/cr2']
        assert sender.success and receiver.success, (sender, receiver)
        assert bytes(sender.partner_payload) == compact(PAYLOADS['/cr2'])
        assert bytes(receiver.partner_payload) == compact(PAYLOADS['/cr1'])
        assert (sender.partner_id, receiver.partner_id) == (2, 1)
        assert sender.sequence == receiver.sequence == 1
        assert sender.header.stamp == receiver.header.stamp == STAMP
        assert sender.reason == receiver.reason == ''

        # the frames on the channel: REQUEST, ACKNOWLEDGE, CONFIRM, all with the attempt stamp,
        # each with its transmitter's epoch, the answered frame's epoch and the key's MAC
        spin_until(lambda: all(channel.counters(n).get('matings') == 1 for n in NODES), 5.0,
                   'diagnostics counting the mating')
        epochs = {ns: channel.counters(f'{ns}/ir_link')['epoch'] for ns in ('/cr1', '/cr2')}
        (request, confirm), (ack,) = channel.frames['/cr1'], channel.frames['/cr2']
        assert [f.kind for f in (request, ack, confirm)] == [IrFrame.REQUEST, IrFrame.ACKNOWLEDGE,
                                                             IrFrame.CONFIRM]
        sender_epoch, receiver_epoch = epochs['/cr1'], epochs['/cr2']
        assert [(f.epoch, f.peer_epoch) for f in (request, ack, confirm)] == [
            (sender_epoch, 0), (receiver_epoch, sender_epoch), (sender_epoch, receiver_epoch)]
        for f in (request, ack, confirm):
            assert f.header.stamp == STAMP and f.sequence == 1
            assert protocol.verify(frame_from_msg(f), KEY)
        assert all(channel.counters(n)['partner_epochs'] == 1 for n in NODES)
        key_id = protocol.key_id(KEY)
        for ns in ('/cr1', '/cr2'):
            assert f'authenticated: HMAC-SHA256, key id {key_id}' in group.log_text(ns)
        assert_clean_exit(group)


def test_a_repeated_step_repairs_a_lost_frame_and_runs_the_handshake_once(tmp_path, ros):
    """The receiver's ACKNOWLEDGE is lost once; the step's decision sent again makes the
    sender send its REQUEST again, the receiver answers the repeated REQUEST with its
    ACKNOWLEDGE again (nothing new started): one handshake, one mating each. A decision older
    than the newest is stale and starts nothing.
    """
    add, spin_until = ros
    lost = []

    def drop_first_ack(source, msg):
        if source == '/cr2' and msg.kind == IrFrame.ACKNOWLEDGE and not lost:
            lost.append(msg)
            return True
        return False

    with ProcessGroup(tmp_path) as group:
        start_pair(group, tmp_path, timeout=5.0)
        channel = add(Channel(drop_first_ack))
        channel.handshake(spin_until)
        channel.attempt()
        spin_until(lambda: lost, 10.0, 'the lost acknowledgement')
        channel.attempt()              # the step again (the lockstep simulator's retransmission)
        spin_until(lambda: channel.results['/cr1'] and channel.results['/cr2'], 10.0,
                   'both mating results')
        channel.attempt(Time(sec=41))  # stale
        spin_until(lambda: all(channel.counters(n).get('inputs_repeated', 0) >= 1
                               for n in NODES)
                   and channel.counters('/cr1/ir_link').get('decisions_stale') == 1, 10.0,
                   'the repeats and the stale decision counted')
        for n in NODES:
            counts = channel.counters(n)
            assert counts['matings'] == 1 and counts['handshakes_started'] == 1, (n, counts)
        assert all(r.success for r in channel.results['/cr1'] + channel.results['/cr2'])
        assert {r.sequence for r in channel.results['/cr1'] + channel.results['/cr2']} == {1}
        assert_clean_exit(group)


def test_a_repeated_frame_is_answered_once_with_its_own_answers(tmp_path, ros):
    """A copy of the ACKNOWLEDGE of a finished handshake, in its step, to the sender, with a
    channel that relays every frame: the sender sends its CONFIRM again (not its REQUEST), the
    receiver, given that CONFIRM again, has no frame to answer it with. One repeat each, two
    frames more in all, and no handshake more (answering a repeat with every frame of the step
    made the two links repeat each other's frames without end).
    """
    add, spin_until = ros
    with ProcessGroup(tmp_path) as group:
        start_pair(group, tmp_path, timeout=2.0)
        channel = add(Channel())
        intruder = add(Node('intruder'))
        inject = intruder.create_publisher(IrFrame, '/cr1/ir/rx', 10)
        spin_until(lambda: inject.get_subscription_count() >= 1, DISCOVERY_S, 'discovery')
        channel.handshake(spin_until, [('/cr1', inject, 'frame')])
        channel.attempt()
        spin_until(lambda: channel.results['/cr1'] and channel.results['/cr2'], 10.0,
                   'the mating')
        (ack,) = channel.frames['/cr2']
        inject.publish(ack)
        spin_until(lambda: all(channel.counters(n).get('inputs_repeated') == 1 for n in NODES),
                   10.0, 'one repeat at each link')
        # a few diagnostics later (1 s of wall time each), nothing more came
        for _ in range(2):
            channel.diagnostics.clear()
            spin_until(lambda: all(n in channel.diagnostics for n in NODES), 5.0, 'diagnostics')
        assert [[f.kind for f in channel.frames[ns]] for ns in ('/cr1', '/cr2')] == [
            [IrFrame.REQUEST, IrFrame.CONFIRM, IrFrame.CONFIRM], [IrFrame.ACKNOWLEDGE]]
        again, first = (frame_from_msg(f) for f in channel.frames['/cr1'][:0:-1])
        assert again == first                                           # byte for byte
        for n in NODES:
            counts = channel.counters(n)
            assert counts['inputs_repeated'] == 1, (n, counts)
            assert counts['matings'] == 1 and counts['handshakes_started'] == 1, (n, counts)
        assert [len(channel.results[ns]) for ns in ('/cr1', '/cr2')] == [2, 2]  # results again
        assert_clean_exit(group)


def test_dropping_channel_gives_a_timeout_on_wall_time(tmp_path, ros):
    """(Without a key: the links warn that their frames are not authenticated, and mate.)"""
    add, spin_until = ros
    timeout = 0.5
    with ProcessGroup(tmp_path) as group:
        start_pair(group, tmp_path, timeout=timeout, auth_key='')
        # the receiver's ACKNOWLEDGE never reaches the sender
        channel = add(Channel(drop=lambda source, msg: source == '/cr2'))
        channel.handshake(spin_until)
        sent = time.monotonic()
        channel.attempt()
        spin_until(lambda: channel.results['/cr1'], 10.0, "the sender's result")
        elapsed = time.monotonic() - sent

        (result,) = channel.results['/cr1']
        assert not result.success and result.reason == 'timeout', result
        assert result.header.stamp == STAMP and result.sequence == 1
        assert elapsed >= timeout
        # the receiver answered, then dropped its half-open exchange without a result
        assert [f.kind for f in channel.frames['/cr2']] == [IrFrame.ACKNOWLEDGE]
        spin_until(lambda: all(channel.counters(n).get('timeouts') == 1 for n in NODES), 5.0,
                   'diagnostics counting the timeouts')
        assert channel.results['/cr2'] == []
        assert all(channel.counters(n)['matings'] == 0 for n in NODES)

        # the channel heals: the next attempt mates (a failure, then a success, in one process)
        channel.drop = lambda source, msg: False
        channel.attempt(stamp=Time(sec=43))
        spin_until(lambda: len(channel.results['/cr1']) == 2 and channel.results['/cr2'], 10.0,
                   'the mating after the timeout')
        sender, (receiver,) = channel.results['/cr1'][1], channel.results['/cr2']
        assert sender.success and receiver.success and sender.sequence == receiver.sequence == 2
        assert sender.header.stamp == receiver.header.stamp == Time(sec=43)
        for ns in ('/cr1', '/cr2'):
            assert 'auth_key is empty: IR frames are NOT authenticated' in group.log_text(ns)
        assert_clean_exit(group)


def test_timeout_runs_on_sim_time(tmp_path, ros):
    add, spin_until = ros
    t0 = Time(sec=100)
    with ProcessGroup(tmp_path) as group:
        start_pair(group, tmp_path, timeout=0.1, use_sim_time=True)
        channel = add(Channel(drop=lambda source, msg: True))
        clock = channel.create_publisher(Clock, '/clock', 10)

        def clock_reached(stamp):
            clock.publish(Clock(clock=stamp))
            return all(channel.diagnostic_stamps.get(n) == stamp for n in NODES)

        spin_until(channel.connected, DISCOVERY_S, 'discovery')
        spin_until(lambda: clock_reached(t0), 10.0, 'both nodes on sim time')
        channel.handshake(spin_until)
        channel.attempt(stamp=t0)
        spin_until(lambda: channel.counters('/cr1/ir_link').get('handshakes_started') == 1, 5.0,
                   'the handshake to start')
        # sim time stands still: two more diagnostics later (2 s of wall time) no timeout yet
        for _ in range(2):
            channel.diagnostics.clear()
            spin_until(lambda: '/cr1/ir_link' in channel.diagnostics, 5.0, 'diagnostics')
        assert channel.counters('/cr1/ir_link')['timeouts'] == 0
        assert channel.results['/cr1'] == []

        def clock_past_deadline():    # the nodes' /clock is best effort: sent until it works
            clock.publish(Clock(clock=Time(sec=100, nanosec=200_000_000)))
            return bool(channel.results['/cr1'])
        spin_until(clock_past_deadline, 10.0, 'the timeout on sim time')
        (result,) = channel.results['/cr1']
        assert not result.success and result.reason == 'timeout' and result.header.stamp == t0
        assert_clean_exit(group)


def forged(from_id, to_id, sequence, kind, payload=b'{}', key=KEY, epoch=1, peer_epoch=0):
    """A frame made by someone else than the links: signed with ``key``."""
    return frame_to_msg(protocol.sign(protocol.Frame(from_id, to_id, epoch, peer_epoch,
                                                     sequence, kind, payload, STAMP_NS), key))


def test_injected_frames_never_mate_and_are_counted(tmp_path, ros):
    add, spin_until = ros
    with ProcessGroup(tmp_path) as group:
        start_pair(group, tmp_path, timeout=2.0)
        channel = add(Channel())
        intruder = add(Node('intruder'))
        inject = {ns: intruder.create_publisher(IrFrame, f'{ns}/ir/rx', 10)
                  for ns in ('/cr1', '/cr2')}
        receiver_decision = intruder.create_publisher(Decision, '/cr2/learner/decision', 10)
        spin_until(lambda: all(p.get_subscription_count() >= 1 for p in inject.values())
                   and receiver_decision.get_subscription_count() >= 1,
                   DISCOVERY_S, 'discovery')
        channel.handshake(spin_until, [*((ns, p, 'frame') for ns, p in inject.items()),
                                       ('/cr2', receiver_decision, 'decision')])
        channel.attempt()
        spin_until(lambda: channel.results['/cr1'] and channel.results['/cr2'], 10.0,
                   'the first mating')
        assert channel.results['/cr1'][0].success and channel.results['/cr2'][0].success
        request, confirm = channel.frames['/cr1']
        (ack,) = channel.frames['/cr2']
        sender_epoch, receiver_epoch = request.epoch, ack.epoch
        # three later steps without an attempt: the frames of the mating's step are no longer
        # kept, so copies of them are replays (in a kept step they are repeated inputs,
        # answered again: test_a_repeated_frame_is_answered_once_with_its_own_answers)
        for sec in (43, 44, 45):
            channel.attempt(Time(sec=sec), attempt=False)
            receiver_decision.publish(Decision(
                header=Header(stamp=Time(sec=sec), frame_id='cr2/camera'),
                option=Decision.NO_OPTION))
        spin_until(lambda: all(any(m.input == IrStatus.DECISION and m.header.stamp.sec == 45
                                   for m in channel.statuses[ns]) for ns in ('/cr1', '/cr2')),
                   10.0, 'both links at step 45 s')

        for msg in (forged(3, 2, 50, IrFrame.REQUEST),                   # a third robot
                    # without the key, fresh sequences: what a CRC let through
                    forged(1, 2, 51, IrFrame.REQUEST, key=OTHER_KEY, epoch=sender_epoch),
                    forged(1, 2, 52, IrFrame.REQUEST, key=b'', epoch=sender_epoch + 1),
                    forged(1, 2, 53, IrFrame.CONFIRM, b'', key=b'', epoch=sender_epoch,
                           peer_epoch=receiver_epoch),
                    forged(1, 2, MAX_U32, IrFrame.REQUEST, key=OTHER_KEY,   # the 2**32-1 attack
                           epoch=sender_epoch),
                    forged(1, 2, 54, 9),                                 # no such kind
                    forged(1, 3, 55, IrFrame.REQUEST),                   # not for /cr2
                    request, confirm):                                   # replays
            inject['/cr2'].publish(msg)
        for msg in (ack, forged(2, 1, 56, IrFrame.REQUEST),              # replay, wrong way
                    forged(2, 1, 1, IrFrame.ACKNOWLEDGE, key=OTHER_KEY, epoch=receiver_epoch,
                           peer_epoch=sender_epoch)):
            inject['/cr1'].publish(msg)

        expected = {   # and the handshake's probes, refused as forged
            '/cr2/ir_link': channel.with_probes('/cr2', {
                'frames_rejected_foreign': 1, 'frames_rejected_forged': 4,
                'frames_rejected_bad_kind': 1, 'frames_rejected_not_addressed': 1,
                'frames_rejected_replayed': 2}),
            '/cr1/ir_link': channel.with_probes('/cr1', {
                'frames_rejected_replayed': 1, 'frames_rejected_wrong_direction': 1,
                'frames_rejected_forged': 1}),
        }

        def all_counted():
            return all(all(channel.counters(n).get(k) == v for k, v in want.items())
                       for n, want in expected.items())

        spin_until(all_counted, 10.0, f'the rejects on /diagnostics: {expected}')
        for name in NODES:
            counts = channel.counters(name)
            assert counts['matings'] == 1 and counts['handshakes_started'] == 1, counts
            rejected = {k: v for k, v in counts.items() if k.startswith('frames_rejected_') and v}
            assert rejected == expected[name]
        assert [len(channel.results[ns]) for ns in ('/cr1', '/cr2')] == [1, 1]
        assert [len(channel.frames[ns]) for ns in ('/cr1', '/cr2')] == [2, 1]  # nothing answered

        # the next attempt mates: the 2**32-1 REQUEST blocked nothing
        channel.attempt(stamp=Time(sec=46))
        # both links' results: the receiver's may come before the sender's
        spin_until(lambda: all(len(channel.results[ns]) == 2 for ns in ('/cr1', '/cr2')),
                   10.0, "both links' results of the second mating")
        assert all(channel.results[ns][1].success for ns in ('/cr1', '/cr2'))
        assert channel.results['/cr2'][1].sequence == 2
        assert_clean_exit(group)


def restart(group, channel, spin_until, ns, path):
    """SIGKILL the ir_link in ``ns`` and start it again alone; once every DDS endpoint of the
    new process is known (its predecessor's may linger until their lease ends) and its first
    diagnostics have come: its new session epoch.
    """
    old_epoch = channel.counters(f'{ns}/ir_link')['epoch']
    old = channel.endpoints(ns)
    group.kill(ns, signal.SIGKILL)
    group.forget(ns)
    start_link(group, ns, path)
    spin_until(lambda: all(gids - old[t] for t, gids in channel.endpoints(ns).items())
               and channel.counters(f'{ns}/ir_link').get('epoch', old_epoch) != old_epoch,
               DISCOVERY_S, f'the restarted {ns}/ir_link')
    epoch = channel.counters(f'{ns}/ir_link')['epoch']
    assert epoch > old_epoch
    return epoch


def test_a_link_restarted_alone_mates_at_once_and_its_earlier_frames_are_refused(tmp_path, ros):
    """Kill either link and start it again, its partner left running: the next handshake
    mates; the frames of the killed process, played again, are refused as stale.
    """
    add, spin_until = ros
    with ProcessGroup(tmp_path) as group:
        path = start_pair(group, tmp_path, timeout=2.0)
        # every publisher writing to a link that is killed lives in a child process
        channel = add(Channel(remote=True, extra=[(IrFrame, f'{ns}/ir/rx')
                                                  for ns in ('/cr1', '/cr2')]))
        inject = dict(zip(('/cr1', '/cr2'), channel.extra))     # the intruder's
        probed = [(ns, p, 'frame') for ns, p in inject.items()]
        spin_until(lambda: all(p.get_subscription_count() >= 1 for p in inject.values()),
                   DISCOVERY_S, 'discovery')
        channel.handshake(spin_until, probed)

        def mate(sec):
            """One attempt, stamped ``sec``: both results; the frames it took."""
            before = {ns: (len(channel.results[ns]), len(channel.frames[ns]))
                      for ns in ('/cr1', '/cr2')}
            channel.attempt(stamp=Time(sec=sec))
            spin_until(lambda: all(len(channel.results[ns]) > before[ns][0]
                                   for ns in ('/cr1', '/cr2')), 10.0, f'mating {sec}')
            for ns in ('/cr1', '/cr2'):
                (result,) = channel.results[ns][before[ns][0]:]
                assert result.success and result.header.stamp == Time(sec=sec), result
            return {ns: channel.frames[ns][before[ns][1]:] for ns in ('/cr1', '/cr2')}

        def counted(name, **want):
            spin_until(lambda: all(channel.counters(name).get(k) == v for k, v in want.items()),
                       10.0, f'{name}: {want}')

        first = mate(42)
        (old_request, old_confirm), (old_ack,) = first['/cr1'], first['/cr2']

        # the receiver restarts alone: the sender's next REQUEST (sequence 2) mates with it;
        # its predecessor's ACK, played to the sender, is stale
        receiver_epoch = restart(group, channel, spin_until, '/cr2', path)
        channel.handshake(spin_until, probed, namespaces=['/cr2'])    # its new readers
        second = mate(43)
        assert [f.sequence for f in second['/cr1']] == [2, 2]
        assert second['/cr2'][0].epoch == receiver_epoch
        inject['/cr1'].publish(old_ack)
        counted('/cr1/ir_link', matings=2, partner_epochs=2, frames_rejected_stale_epoch=1)

        # the sender restarts alone: its sequences start at 1 again, in its new session; the
        # receiver takes that at once. Its predecessor's frames are stale.
        sender_epoch = restart(group, channel, spin_until, '/cr1', path)
        channel.handshake(spin_until, probed, namespaces=['/cr1'])
        third = mate(44)
        assert [(f.epoch, f.sequence) for f in third['/cr1']] == [(sender_epoch, 1)] * 2
        for msg in (old_request, old_confirm):
            inject['/cr2'].publish(msg)
        counted('/cr2/ir_link', matings=2, partner_epochs=2, frames_rejected_stale_epoch=2)
        counted('/cr1/ir_link', matings=1, partner_epochs=1)
        for name in NODES:
            counts = channel.counters(name)
            rejected = {k: v for k, v in counts.items() if k.startswith('frames_rejected_') and v}
            stale = {k: v for k, v in rejected.items() if k == 'frames_rejected_stale_epoch'}
            assert rejected == channel.with_probes(name[:4], stale), counts
        assert_clean_exit(group)


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_shutdown_exits_0_with_final_diagnostics(tmp_path, ros, sig):
    add, spin_until = ros
    with ProcessGroup(tmp_path) as group:
        start_pair(group, tmp_path)
        channel = add(Channel())
        spin_until(channel.connected, DISCOVERY_S, 'discovery')
        group.kill('/cr2', sig)
        assert group.exited()['/cr2'] == 0, group.log_text('/cr2')
        spin_until(lambda: channel.diagnostics['/cr2/ir_link'].message.endswith('(final)'), 5.0,
                   'the final diagnostics')
        assert 'Traceback' not in group.log_text('/cr2')
        assert_clean_exit(group)


@pytest.mark.parametrize('override, name', [
    ('robot_id:=0', 'robot_id'), ('robot_id:=256', 'robot_id'), ('robot_id:=one', 'robot_id'),
    ('partner_id:=1', 'partner_id'), ('role:=leader', 'role'), ('timeout:=0.001', 'timeout'),
    ('timeout:=10.5', 'timeout'), ("payload:='{not json'", 'payload'),
    ('auth_key:=not-hex', 'auth_key'), ('auth_key:=abcdef', 'auth_key'),
])
def test_invalid_parameter_stops_the_node_naming_it(tmp_path, override, name):
    with ProcessGroup(tmp_path) as group:
        group.start('ir_link', 'cr_ir_link', 'ir_link',
                    ['--ros-args', '-p', override])
        code = group.wait('ir_link', timeout=30.0)
        log = group.log_text('ir_link')
        assert code == 2, log
        assert f"parameter '{name}'" in log and 'Traceback' not in log, log
