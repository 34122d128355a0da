"""replay: publishes a recorded bag back into the graph (our ``ros2 bag play``).

Each message is published as the CDR bytes recorded, by a publisher of its recorded type,
at its original log-time offset from the first message divided by ``rate``. The publishers
offer the recorded reliability and durability; their history is keep-last with the recorded
depth, at least 100 on volatile topics so that bursts at a high rate are not dropped.

Parameters:
  bag                  bag directory (or .mcap file); required
  rate                 time scale (2.0 = twice as fast); 0 = as fast as possible
  topics, exclude      topics to play (exact names; empty = all) minus regexes (full match)
  remap                list of 'from:=to' topic renames applied when publishing
  loop                 play again from the start when the bag ends
  clock                publish rosgraph_msgs/Clock on /clock with each message's log time
                       (just before the message); the bag's own /clock is then not played
  wait_for_subscribers before playing, wait until every publisher has at least this many
                       matched subscriptions (0 = do not wait)...
  wait_timeout         ...for at most this many seconds

A publisher counts a subscription when it has matched it, which may be before that
subscription has matched the publisher (DDS matching is not symmetric); a volatile reader then
drops the first messages. A reader created once its process has discovered the replay's
publishers is matched at creation and misses nothing (src/cr_bag/test/test_replay.py); a
subscriber that must see every message otherwise plays with ``loop``.

Exits 0 at the end of the bag (after the reliable subscribers acknowledged everything), 0 on
SIGINT/SIGTERM, 1 with one line on stderr for an unknown, unreadable or corrupt bag.

    ros2 run cr_bag replay --ros-args -p bag:=bags/run1 -p rate:=5.0 -p clock:=true
"""
import re
import sys
import time

from cr_bag.discovery import import_message_type
from cr_bag.reader import open_bag
from cr_bag.recorder_node import string_list
from cr_bag.schema import BagError, StorageFilter
from cr_common.node import float_param, int_param, param, ParameterError
import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

MIN_VOLATILE_DEPTH = 100


def publisher_qos(offered: list) -> QoSProfile:
    """The QoS to replay a topic with, from its recorded offered profiles."""
    first = offered[0] if offered else {}
    reliable = first.get('reliability', 'reliable') != 'best_effort'
    latched = first.get('durability') == 'transient_local'
    depth = int(first.get('depth') or 0) if first.get('history') == 'keep_last' else 0
    if not latched:
        depth = max(depth, MIN_VOLATILE_DEPTH)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(depth, 1),
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


def parse_remaps(items) -> dict:
    remaps = {}
    for item in items:
        src, sep, dst = item.partition(':=')
        if not sep or not src or not dst:
            raise BagError(f"remap entries must read 'from:=to', got {item!r}")
        remaps[src] = dst
    return remaps


class Replay(Node):
    """Opens the bag, creates one publisher per played topic, then :meth:`play` publishes."""

    def __init__(self):
        super().__init__('replay')
        self.path = param(self, 'bag', '', 'bag to play')
        self.rate = float_param(self, 'rate', 1.0, 0.0, 1e6, 'time scale; 0 = as fast as possible')
        wanted = set(string_list(self, 'topics', 'topics to play (exact names); empty = all'))
        exclude = string_list(self, 'exclude', 'regexes (full match) of topics not to play')
        remap = string_list(self, 'remap', "'from:=to' topic renames")
        self.loop = bool(param(self, 'loop', False, 'play again from the start at the end'))
        self.clock = bool(param(self, 'clock', False,
                                'publish /clock from the log times of the bag'))
        self.subscribers = int_param(self, 'wait_for_subscribers', 0, 0, 10_000,
                                     'subscriptions every publisher waits for before playing')
        self.wait_timeout = float_param(self, 'wait_timeout', 30.0, 0.0, 86_400.0,
                                        's to wait for those subscriptions at most')
        if not self.path:
            raise BagError('no bag given: -p bag:=<directory>')
        self.reader = open_bag(self.path)
        try:
            exclude = [re.compile(x) for x in exclude]
        except re.error as err:
            raise BagError(f'bad exclude regex: {err}') from None
        remaps = parse_remaps(remap)

        self.publishers_by_topic = {}
        recorded = self.reader.get_all_topics_and_types()
        for info in recorded:
            if wanted and info.name not in wanted:
                continue
            if any(x.fullmatch(info.name) for x in exclude):
                continue
            if self.clock and info.name == '/clock':
                continue
            msg_type = import_message_type(info.type)
            self.publishers_by_topic[info.name] = self.create_publisher(
                msg_type, remaps.get(info.name, info.name),
                publisher_qos(info.offered_qos_profiles))
        absent = wanted - {info.name for info in recorded}
        if absent:
            self.get_logger().warning(f'not in the bag: {sorted(absent)}')
        self.clock_pub = self.create_publisher(Clock, '/clock', 10) if self.clock else None
        self.published = 0

    def wait_for_subscribers(self) -> bool:
        needed = self.subscribers
        if needed <= 0:
            return True
        deadline = time.monotonic() + self.wait_timeout
        pubs = list(self.publishers_by_topic.values())
        while rclpy.ok() and time.monotonic() < deadline:
            if all(p.get_subscription_count() >= needed for p in pubs):
                return True
            time.sleep(0.02)
        missing = [p.topic_name for p in pubs if p.get_subscription_count() < needed]
        self.get_logger().warning(f'playing without {needed} subscribers on {missing}')
        return False

    def play_once(self) -> None:
        """Publish the bag once, keeping the recorded time offsets scaled by 1/rate."""
        first = None
        start = time.monotonic()
        last_clock = None
        self.reader = open_bag(self.path)
        self.reader.set_filter(StorageFilter(topics=list(self.publishers_by_topic)))
        while self.publishers_by_topic and self.reader.has_next():
            topic, data, log_time = self.reader.read_next()
            if not rclpy.ok():
                return
            if first is None:
                first = log_time
            if self.rate > 0:
                due = start + (log_time - first) / 1e9 / self.rate
                while rclpy.ok() and time.monotonic() < due:
                    time.sleep(max(0.0, min(0.1, due - time.monotonic())))
            try:
                if self.clock_pub is not None and log_time != last_clock:
                    stamp = Clock()
                    stamp.clock.sec, stamp.clock.nanosec = divmod(log_time, 1_000_000_000)
                    self.clock_pub.publish(stamp)
                    last_clock = log_time
                self.publishers_by_topic[topic].publish(data)
            except _rclpy.RCLError:
                if rclpy.ok():
                    raise
                return          # stopped between the check above and the publish
            self.published += 1
        if self.reader.problem:
            self.get_logger().warning(self.reader.problem)

    def play(self) -> None:
        self.wait_for_subscribers()
        while rclpy.ok():
            self.play_once()
            if not self.loop:
                break
        for pub in self.publishers_by_topic.values():
            if not rclpy.ok():
                break           # stopped (Ctrl-C, SIGTERM): no acknowledgement to wait for
            try:
                pub.wait_for_all_acked(Duration(seconds=5.0))
            except _rclpy.RCLError:
                if rclpy.ok():
                    raise
                break           # the stop came while it waited: the context is gone
        self.get_logger().info(f'replayed {self.published} messages from {self.path}')


def main(args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = Replay()
        node.play()
        return 0
    except BagError as err:
        print(f'replay: error: {err}', file=sys.stderr)
        return 1
    except ParameterError as err:
        print(f'[FATAL] invalid {err}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
