"""The replay node in its own process: a bag's messages back into the graph, byte for byte."""
import time

from cr_bag.schema import qos_profile, StorageOptions, TopicMetadata
from cr_bag.writer import SequentialWriter
from cr_common.processes import ProcessGroup, ros_args
from cr_interfaces.msg import VisualState
import pytest
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

pytestmark = pytest.mark.ros

N = 40
SPACING_NS = 25_000_000      # 40 messages per topic over 1 s of bag time
T0 = 5_000_000_000


def write_bag(path):
    """/a (String) and /b (VisualState), interleaved; returns the messages as (topic, data).

    Both reliable: counts are exact only when delivery is (best effort may drop the first
    messages while the subscriber side is still matching).
    """
    w = SequentialWriter()
    w.open(StorageOptions(str(path)))
    w.create_topic(TopicMetadata(0, '/a', 'std_msgs/msg/String', 'cdr', [qos_profile()]))
    w.create_topic(TopicMetadata(0, '/b', 'cr_interfaces/msg/VisualState', 'cdr',
                                 [qos_profile()]))
    written = []
    for i in range(N):
        t = T0 + i * SPACING_NS
        a = serialize_message(String(data=f'message {i}'))
        b = serialize_message(VisualState(feature=2, angle=i / N, size=0.5))
        w.write('/a', a, t)
        w.write('/b', b, t + 1000)
        written += [('/a', a), ('/b', b)]
    w.close()
    return written


def unpadded(data: bytes, reference: bytes) -> bytes:
    """``data`` without the zero padding Fast DDS adds to reach a multiple of 4 bytes."""
    extra = data[len(reference):]
    return data[:len(reference)] if len(extra) < 4 and not extra.strip(b'\0') else data


class Listener:
    """Raw subscriptions in the test process; records (topic, bytes, arrival time).

    :meth:`subscribe` subscribes only once this process has discovered the replay's
    publishers: a new reader is matched at once with the writers its participant knows, so
    it has matched the replay's writer before the replay (``wait_for_subscribers``) can see
    it and play. DDS matching is not symmetric: a reader subscribed first may be counted by
    the replay's publisher before it has matched that publisher itself, and then drops the
    first messages (a volatile reader takes nothing from a writer it has not matched).
    """

    def __init__(self):
        rclpy.init()
        self.node = Node('replay_listener')
        self.got = []
        self.clock = []

    def subscribe(self, topics, timeout: float = 60.0, clock: bool = False):
        every = [t for t, _ in topics] + (['/clock'] if clock else [])
        deadline = time.monotonic() + timeout
        while not all(self.node.count_publishers(t) >= 1 for t in every):
            assert time.monotonic() < deadline, f'no replay publisher on each of {every}'
            rclpy.spin_once(self.node, timeout_sec=0.05)
        for topic, msg_type in topics:
            self.node.create_subscription(
                msg_type, topic,
                lambda data, topic=topic: self.got.append((topic, data, time.monotonic())),
                QoSProfile(depth=1000), raw=True)
        if clock:
            self.node.create_subscription(Clock, '/clock', lambda m: self.clock.append(
                m.clock.sec * 1_000_000_000 + m.clock.nanosec), 100)

    def spin_until(self, done, timeout):
        deadline = time.monotonic() + timeout
        while not done() and time.monotonic() < deadline:
            rclpy.spin_once(self.node, timeout_sec=0.05)

    def close(self):
        self.node.destroy_node()
        rclpy.shutdown()


def test_replays_every_message_at_rate_with_remap_and_clock(tmp_path):
    written = write_bag(tmp_path / 'bag')
    listener = Listener()
    try:
        with ProcessGroup(tmp_path / 'logs') as group:
            group.start('replay', 'cr_bag', 'replay', ros_args(params={
                'bag': str(tmp_path / 'bag'), 'rate': 2.0, 'remap': ['/a:=/replayed/a'],
                'clock': True, 'wait_for_subscribers': 1}))
            listener.subscribe([('/replayed/a', String), ('/b', VisualState)], clock=True)
            listener.spin_until(lambda: len(listener.got) >= 2 * N
                                or 'replay' in group.exited(), 60.0)
            listener.spin_until(lambda: 'replay' in group.exited(), 30.0)
            assert group.wait('replay', 30.0) == 0, group.log_text('replay')
            assert f'replayed {2 * N} messages' in group.log_text('replay')
    finally:
        listener.close()
    by_topic = {t: [d for topic, d, _ in listener.got if topic == t]
                for t in ('/replayed/a', '/b')}
    for played, recorded in (('/replayed/a', '/a'), ('/b', '/b')):
        expected = [d for t, d in written if t == recorded]
        assert len(by_topic[played]) == len(expected)
        # the same bytes in the same order (up to the transport's alignment padding)
        assert [unpadded(d, e) for d, e in zip(by_topic[played], expected)] == expected
    times = [at for topic, _, at in listener.got if topic == '/replayed/a']
    span = times[-1] - times[0]
    assert 0.35 < span < 1.0, span        # 0.975 s of bag time at rate 2 is 0.49 s
    assert listener.clock and set(listener.clock) <= {T0 + i * SPACING_NS + k
                                                      for i in range(N) for k in (0, 1000)}


def test_topic_selection_and_loop(tmp_path):
    write_bag(tmp_path / 'bag')
    listener = Listener()
    try:
        with ProcessGroup(tmp_path / 'logs') as group:
            group.start('replay', 'cr_bag', 'replay', ros_args(params={
                'bag': str(tmp_path / 'bag'), 'rate': 0.0, 'topics': ['/a'], 'loop': True,
                'wait_for_subscribers': 1}))
            listener.subscribe([('/a', String)])
            # /b is not played: a subscription to it must get nothing
            listener.node.create_subscription(VisualState, '/b', lambda m: listener.got.append(
                ('/b', m, time.monotonic())), QoSProfile(depth=1000))
            listener.spin_until(lambda: len(listener.got) >= 3 * N, 60.0)
            codes = group.stop()
    finally:
        listener.close()
    assert len(listener.got) >= 3 * N   # looped at least three times
    assert {t for t, _, _ in listener.got} == {'/a'}
    assert codes == {'replay': 0}


@pytest.mark.parametrize('rate', [0.0, 1.0])
def test_a_looping_replay_stopped_by_sigint_exits_cleanly(tmp_path, rate):
    """Stopped while it publishes (rate 0: as fast as it can) or while it waits for the next
    message's time: exit code 0 each time, never the error of a publisher whose context the
    stop has just shut down (a replay once exited with code 1 that way).
    """
    write_bag(tmp_path / 'bag')
    for k in range(3):
        listener = Listener()         # a new one each time: no message of the replay before
        try:
            with ProcessGroup(tmp_path / f'logs{k}') as group:
                group.start('replay', 'cr_bag', 'replay', ros_args(params={
                    'bag': str(tmp_path / 'bag'), 'rate': rate, 'topics': ['/a'],
                    'loop': True, 'wait_for_subscribers': 1}))
                listener.subscribe([('/a', String)])
                listener.spin_until(lambda: len(listener.got) > 1 + k * 7, 60.0)
                assert listener.got, 'the replay played nothing'
                codes = group.stop()
        finally:
            listener.close()
        assert codes == {'replay': 0}, group.log_text('replay')[-3000:]


@pytest.mark.parametrize('case', ['missing', 'garbage', 'truncated', 'empty'])
def test_bad_bag_is_one_line_error(tmp_path, case):
    path = tmp_path / 'bag'
    if case == 'garbage':
        path.mkdir()
        (path / 'bag_0.mcap').write_bytes(b'\0' * 1000)
    elif case == 'truncated':
        write_bag(path)
        f = path / 'bag_0.mcap'
        f.write_bytes(f.read_bytes()[:-100])
    elif case == 'empty':
        path.mkdir()
    with ProcessGroup(tmp_path / 'logs') as group:
        group.start('replay', 'cr_bag', 'replay', ros_args(params={'bag': str(path)}))
        assert group.wait('replay', 30.0) == 1
        log = group.log_text('replay')
    assert 'Traceback' not in log
    errors = [line for line in log.splitlines() if line.startswith('replay: error: ')]
    assert len(errors) == 1 and str(path) in errors[0], log
