"""The ir_link node over DDS: two installed executables in /cr1 and /cr2, the test as the channel.

The test's own node relays /cr1/ir/tx -> /cr2/ir/rx and /cr2/ir/tx -> /cr1/ir/rx (or drops
frames), publishes the sender learner's Decision and reads both MatingResults and
/diagnostics. Every wait is on an event with a timeout, never a fixed sleep.
"""
import json
import signal
import time

import pytest
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

from cr_interfaces.msg import Decision, IrFrame, MatingResult
from cr_ir_link import protocol
from cr_common.processes import ProcessGroup

pytestmark = pytest.mark.ros

PAYLOADS = {'/cr1': {'alpha': 0.125, 'role': 'sender'}, '/cr2': {'alpha': 0.25, 'role': 'receiver'}}
STAMP = Time(sec=42, nanosec=200_000_000)
STAMP_NS = 42_200_000_000
NODES = ('/cr1/ir_link', '/cr2/ir_link')
DISCOVERY_S = 30.0


def compact(value) -> bytes:
    return json.dumps(value, separators=(',', ':')).encode()


def start_pair(group, tmp_path, **params):
    """Sender /cr1 (id 1) and receiver /cr2 (id 2), configured by a parameter file."""
    config = {}
    for ns, robot_id, partner_id, role in (('/cr1', 1, 2, 'sender'), ('/cr2', 2, 1, 'receiver')):
        config[f'{ns}/ir_link'] = {'ros__parameters': dict(
            robot_id=robot_id, partner_id=partner_id, role=role,
            payload=json.dumps(PAYLOADS[ns], indent=1), **params)}
    path = tmp_path / 'ir_link.yaml'
    path.write_text(json.dumps(config))  # JSON is YAML
    for ns in ('/cr1', '/cr2'):
        group.start(ns, 'cr_ir_link', 'ir_link',
                    ['--ros-args', '-r', f'__ns:={ns}', '--params-file', str(path)])


class Channel(Node):
    """The IR channel between the two robots, the sender's learner and an observer."""

    def __init__(self, drop=lambda source, msg: False):
        super().__init__('ir_channel')
        self.drop = drop
        self.frames = {'/cr1': [], '/cr2': []}   # what each robot transmitted
        self.results = {'/cr1': [], '/cr2': []}
        self.diagnostics = {}                     # status name -> last DiagnosticStatus
        self.diagnostic_stamps = {}
        self.rx = {ns: self.create_publisher(IrFrame, f'{ns}/ir/rx', 10) for ns in ('/cr1', '/cr2')}
        self.tx = [self.create_subscription(IrFrame, f'{ns}/ir/tx',
                                            lambda m, ns=ns: self._relay(ns, m), 10)
                   for ns in ('/cr1', '/cr2')]
        self.result_subs = [self.create_subscription(
            MatingResult, f'{ns}/mating_result', lambda m, ns=ns: self.results[ns].append(m), 10)
            for ns in ('/cr1', '/cr2')]
        self.decision = self.create_publisher(Decision, '/cr1/learner/decision', 10)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)

    def _relay(self, source, msg):
        self.frames[source].append(msg)
        if not self.drop(source, msg):
            self.rx['/cr2' if source == '/cr1' else '/cr1'].publish(msg)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            self.diagnostics[status.name] = status
            self.diagnostic_stamps[status.name] = msg.header.stamp

    def counters(self, node_name):
        status = self.diagnostics.get(node_name)
        return {} if status is None else {kv.key: int(kv.value) for kv in status.values}

    def connected(self):
        publishers = [*self.rx.values(), self.decision]
        subscriptions = [*self.tx, *self.result_subs]
        return (all(p.get_subscription_count() >= 1 for p in publishers)
                and all(s.get_publisher_count() >= 1 for s in subscriptions)
                and all(name in self.diagnostics for name in NODES))

    def attempt(self, stamp=STAMP):
        self.decision.publish(Decision(header=Header(stamp=stamp), attempt=True, action=0,
                                       option=Decision.NO_OPTION))


@pytest.fixture
def ros():
    rclpy.init()
    executor = SingleThreadedExecutor()
    nodes = []

    def add(node):
        nodes.append(node)
        executor.add_node(node)
        return node

    def spin_until(predicate, timeout, what):
        deadline = time.monotonic() + timeout
        while not predicate():
            assert time.monotonic() < deadline, f'timed out after {timeout} s waiting for {what}'
            executor.spin_once(timeout_sec=0.05)

    yield add, spin_until
    for node in nodes:
        node.destroy_node()
    rclpy.shutdown()


def assert_clean_exit(group):
    codes = group.stop()
    for name, code in codes.items():
        log = group.log_path(name).read_text()
        assert code == 0, (name, code, log)
        assert 'Traceback' not in log, log


def test_kinds_match_the_message():
    assert (protocol.REQUEST, protocol.ACKNOWLEDGE, protocol.CONFIRM) == \
        (IrFrame.REQUEST, IrFrame.ACKNOWLEDGE, IrFrame.CONFIRM)


def test_lossless_channel_gives_a_mating_with_each_others_payload(tmp_path, ros):
    add, spin_until = ros
    with ProcessGroup(tmp_path) as group:
        start_pair(group, tmp_path, timeout=2.0)
        channel = add(Channel())
        spin_until(channel.connected, DISCOVERY_S, 'discovery')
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

        # the frames on the channel: REQUEST, ACKNOWLEDGE, CONFIRM, all with the attempt stamp
        frames = [*channel.frames['/cr1'], *channel.frames['/cr2']]
        assert sorted(f.kind for f in frames) == [IrFrame.REQUEST, IrFrame.ACKNOWLEDGE,
                                                  IrFrame.CONFIRM]
        for f in frames:
            assert f.header.stamp == STAMP and f.sequence == 1
            assert f.checksum == protocol.checksum(f.from_id, f.to_id, f.sequence, f.kind,
                                                   bytes(f.payload))
        spin_until(lambda: all(channel.counters(n).get('matings') == 1 for n in NODES), 5.0,
                   'diagnostics counting the mating')
        assert_clean_exit(group)


def test_a_repeated_step_repairs_a_lost_frame_and_runs_the_handshake_once(tmp_path, ros):
    """The receiver's ACKNOWLEDGE is lost once; the step's decision sent again makes the
    sender send its REQUEST again, the receiver answers the repeated REQUEST with its
    ACKNOWLEDGE again (nothing new started): one handshake, one mating each. A decision older
    than the newest is stale and starts nothing."""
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
        spin_until(channel.connected, DISCOVERY_S, 'discovery')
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


def test_dropping_channel_gives_a_timeout_on_wall_time(tmp_path, ros):
    add, spin_until = ros
    timeout = 0.5
    with ProcessGroup(tmp_path) as group:
        start_pair(group, tmp_path, timeout=timeout)
        # the receiver's ACKNOWLEDGE never reaches the sender
        channel = add(Channel(drop=lambda source, msg: source == '/cr2'))
        spin_until(channel.connected, DISCOVERY_S, 'discovery')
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
        channel.attempt(stamp=t0)
        spin_until(lambda: channel.counters('/cr1/ir_link').get('handshakes_started') == 1, 5.0,
                   'the handshake to start')
        # sim time stands still: two more diagnostics later (2 s of wall time) no timeout yet
        for _ in range(2):
            channel.diagnostics.clear()
            spin_until(lambda: '/cr1/ir_link' in channel.diagnostics, 5.0, 'diagnostics')
        assert channel.counters('/cr1/ir_link')['timeouts'] == 0
        assert channel.results['/cr1'] == []

        clock.publish(Clock(clock=Time(sec=100, nanosec=200_000_000)))
        spin_until(lambda: channel.results['/cr1'], 10.0, 'the timeout on sim time')
        (result,) = channel.results['/cr1']
        assert not result.success and result.reason == 'timeout' and result.header.stamp == t0
        assert_clean_exit(group)


def test_injected_frames_never_mate_and_are_counted(tmp_path, ros):
    add, spin_until = ros
    with ProcessGroup(tmp_path) as group:
        start_pair(group, tmp_path, timeout=2.0)
        channel = add(Channel())
        intruder = add(Node('intruder'))
        inject = {ns: intruder.create_publisher(IrFrame, f'{ns}/ir/rx', 10)
                  for ns in ('/cr1', '/cr2')}
        spin_until(lambda: channel.connected()
                   and all(p.get_subscription_count() >= 1 for p in inject.values()),
                   DISCOVERY_S, 'discovery')
        channel.attempt()
        spin_until(lambda: channel.results['/cr1'] and channel.results['/cr2'], 10.0,
                   'the first mating')
        assert channel.results['/cr1'][0].success and channel.results['/cr2'][0].success
        request, confirm = channel.frames['/cr1']
        (ack,) = channel.frames['/cr2']

        def forged(from_id, to_id, sequence, kind, payload=b'{}', crc=None):
            frame = protocol.make_frame(from_id, to_id, sequence, kind, payload)
            return IrFrame(header=Header(stamp=STAMP), from_id=from_id, to_id=to_id,
                           sequence=sequence, kind=kind, payload=list(payload),
                           checksum=frame.checksum if crc is None else crc)

        def replayed(msg):
            """A frame heard again later (an exact copy in the same step is a repeated input,
            answered with the step's outputs: test_a_repeated_step_repairs_a_lost_frame...)."""
            return IrFrame(header=Header(stamp=Time(sec=43)), from_id=msg.from_id,
                           to_id=msg.to_id, sequence=msg.sequence, kind=msg.kind,
                           payload=msg.payload, checksum=msg.checksum)

        for msg in (forged(3, 2, 50, IrFrame.REQUEST),                   # a third robot
                    forged(1, 2, 51, IrFrame.REQUEST, crc=0x12345678),   # forged, bad CRC
                    forged(1, 2, 52, 9),                                 # no such kind
                    forged(1, 3, 53, IrFrame.REQUEST),                   # not for /cr2
                    replayed(request), replayed(confirm)):               # replays
            inject['/cr2'].publish(msg)
        for msg in (replayed(ack), forged(2, 1, 54, IrFrame.REQUEST)):   # replay, wrong way
            inject['/cr1'].publish(msg)

        expected = {
            '/cr2/ir_link': {'frames_rejected_foreign': 1, 'frames_rejected_checksum': 1,
                             'frames_rejected_bad_kind': 1, 'frames_rejected_not_addressed': 1,
                             'frames_rejected_replayed': 2},
            '/cr1/ir_link': {'frames_rejected_replayed': 1, 'frames_rejected_wrong_direction': 1},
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
    ('robot_id:=0', 'robot_id'), ('robot_id:=256', 'robot_id'), ("robot_id:=one", 'robot_id'),
    ('partner_id:=1', 'partner_id'), ('role:=leader', 'role'), ('timeout:=0.001', 'timeout'),
    ('timeout:=10.5', 'timeout'), ("payload:='{not json'", 'payload'),
])
def test_invalid_parameter_stops_the_node_naming_it(tmp_path, override, name):
    with ProcessGroup(tmp_path) as group:
        group.start('ir_link', 'cr_ir_link', 'ir_link',
                    ['--ros-args', '-p', override])
        code = group.wait('ir_link', timeout=30.0)
        log = group.log_text('ir_link')
        assert code == 2, log
        assert f"parameter '{name}'" in log and 'Traceback' not in log, log
