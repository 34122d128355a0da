"""recorder: records topics of the graph into a rosbag2-compatible MCAP bag (cr_bag.bag).

Our own ``ros2 bag record -s mcap`` for machines without rosbag2. Every ``discovery_period``
it lists the graph's topics, and subscribes to each new one that is selected -- ``topics``
(exact names; empty = all) minus those matching an ``exclude`` regex -- without knowing the
type in advance: the type comes from the graph, the subscription is raw (CDR bytes written as
received) and asks for the QoS the publishers offer (reliable / transient local only when all
of them offer it, as rosbag2 does). Their offered profiles go into the bag.

Parameters:
  output           bag directory (default ``bags/rosbag2_<date-time>``); an existing bag is
                   never overwritten: the node exits 1 with one line saying so
  topics, exclude  string lists (see above)
  run_info         JSON text of the run's parameters and seed: MCAP metadata record
                   ``cr_run`` and ``custom_data.run_info`` of metadata.yaml
  chunk_size       bytes of uncompressed messages per zstd chunk (default 1 MiB)
  flush_period     s of wall time after which the chunk in progress is written anyway, so a
                   crash (SIGKILL) loses at most this much (default 1.0)
  discovery_period s between looks at the graph (default 0.5)
  use_sim_time     log time of a message is its receive time (wall clock, ns since epoch);
                   with ``use_sim_time`` it is the message's own stamp when its type starts
                   with a ``std_msgs/Header`` or a ``builtin_interfaces/Time`` (images,
                   states, decisions, /clock...), else the node's sim time at receipt. The
                   publish time is always the publisher's source timestamp.

SIGINT or SIGTERM close the bag (summary, metadata.yaml) and exit 0, after writing what the
subscriptions still hold (the messages already received, until none came for
``DRAIN_QUIET`` s).

    ros2 run cr_bag recorder --ros-args -p output:=bags/run1 -p 'exclude:=[/rosout]'
"""
import importlib
import json
import os
import re
import sys
import time

import rclpy
import rclpy.logging
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from cr_bag import bag
from cr_common.node import make_executor, run, subscribe_with_info

#: Depth of the recorder's subscriptions (history does not affect QoS compatibility).
RECORD_DEPTH = 1000
#: At shutdown: s without a new message after which the subscriptions count as drained...
DRAIN_QUIET = 0.2
#: ...and s of draining at most (publishers that keep publishing).
DRAIN_LIMIT = 5.0


def import_message_type(type_name: str):
    """The Python class of ``pkg/msg/Type`` (or ``pkg/srv/Type_Event``...)."""
    pkg, ns, name = bag.split_type_name(type_name)
    try:
        return getattr(importlib.import_module(f'{pkg}.{ns}'), name)
    except (ImportError, AttributeError):
        raise bag.BagError(f'message type {type_name} is not installed '
                           f'(source the workspace that builds {pkg})') from None


def qos_dict(qos: QoSProfile) -> dict:
    """An rclpy QoS profile as the bag's ``offered_qos_profiles`` entry (names in lowercase)."""
    return bag.qos_profile(
        reliability=qos.reliability.name.lower(), durability=qos.durability.name.lower(),
        history=qos.history.name.lower(), depth=qos.depth,
        deadline=bag.duration_dict(qos.deadline.nanoseconds),
        lifespan=bag.duration_dict(qos.lifespan.nanoseconds),
        liveliness=qos.liveliness.name.lower(),
        liveliness_lease_duration=bag.duration_dict(qos.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions)


def request_qos(offered) -> QoSProfile:
    """The subscription QoS that matches every offered profile (rosbag2's rule)."""
    profiles = list(offered)
    reliable = bool(profiles) and all(q.reliability == ReliabilityPolicy.RELIABLE
                                      for q in profiles)
    latched = bool(profiles) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                     for q in profiles)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


def string_list(node: Node, name: str) -> list:
    """A string-array parameter; unset or ``[]`` on the command line is the empty list."""
    param = node.get_parameter_or(name, None)
    value = param.value if param is not None else None
    return [v for v in (value or []) if v]


class Recorder(Node):
    """Subscribes to the selected topics as they appear and writes them to one bag."""

    def __init__(self):
        super().__init__('recorder')
        self.declare_parameter('output', '', ParameterDescriptor(
            description='bag directory; default bags/rosbag2_<date-time>'))
        self.declare_parameter('topics', Parameter.Type.STRING_ARRAY, ParameterDescriptor(
            description='topics to record (exact names); empty = every topic'))
        self.declare_parameter('exclude', Parameter.Type.STRING_ARRAY, ParameterDescriptor(
            description='regexes (full match) of topics not to record'))
        self.declare_parameter('run_info', '', ParameterDescriptor(
            description='JSON object: the run parameters and seed, stored in the bag'))
        self.declare_parameter('chunk_size', bag.DEFAULT_CHUNK_SIZE, ParameterDescriptor(
            description='bytes of messages per compressed chunk',
            integer_range=[IntegerRange(from_value=1024, to_value=1 << 30)]))
        self.declare_parameter('flush_period', 1.0, ParameterDescriptor(
            description='s; the chunk in progress is written at least this often',
            floating_point_range=[FloatingPointRange(from_value=0.05, to_value=3600.0)]))
        self.declare_parameter('discovery_period', 0.5, ParameterDescriptor(
            description='s between looks at the graph for new topics',
            floating_point_range=[FloatingPointRange(from_value=0.01, to_value=60.0)]))

        output = self.get_parameter('output').value or os.path.join(
            'bags', bag.default_bag_name())
        self.topics = set(string_list(self, 'topics'))
        try:
            self.exclude = [re.compile(x) for x in string_list(self, 'exclude')]
        except re.error as err:
            raise bag.BagError(f'bad exclude regex: {err}') from None
        text = self.get_parameter('run_info').value
        try:
            run_info = json.loads(text) if text else None
        except ValueError as err:
            raise bag.BagError(f'run_info is not JSON: {err}') from None
        self.sim_time = self.get_parameter('use_sim_time').value
        self.writer = bag.BagWriter(output, chunk_size=self.get_parameter('chunk_size').value,
                                    run_info=run_info)
        self._subscriptions_by_topic = {}
        self._skipped = set()
        self.get_logger().info(f'recording to {self.writer.path} '
                               f'({"all topics" if not self.topics else sorted(self.topics)})')
        self.create_timer(self.get_parameter('discovery_period').value, self.discover)
        self.create_timer(self.get_parameter('flush_period').value, self.writer.flush)
        self.discover()

    def selected(self, topic: str) -> bool:
        if self.topics and topic not in self.topics:
            return False
        return not any(x.fullmatch(topic) for x in self.exclude)

    def discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subscriptions_by_topic or topic in self._skipped:
                continue
            if not self.selected(topic):
                self._skipped.add(topic)
                continue
            if len(types) != 1:
                self.get_logger().warning(f'not recording {topic}: it has {len(types)} types '
                                          f'{types}')
                self._skipped.add(topic)
                continue
            self.subscribe(topic, types[0])

    def subscribe(self, topic: str, type_name: str) -> None:
        offered = [e.qos_profile for e in self.get_publishers_info_by_topic(topic)]
        if not offered:
            return  # only subscribers so far: look again later
        try:
            msg_type = import_message_type(type_name)
            self.writer.add_topic(topic, type_name, [qos_dict(q) for q in offered])
        except bag.BagError as err:
            self.get_logger().error(f'not recording {topic}: {err}')
            self._skipped.add(topic)
            return
        stamped = self.sim_time and bag.header_first(
            self.writer.definitions[self.writer.topics[topic].type])
        self._subscriptions_by_topic[topic] = subscribe_with_info(
            self, msg_type, topic, lambda data, info: self.on_message(topic, stamped, data, info),
            request_qos(offered), raw=True)
        self.get_logger().info(f'recording {topic} [{type_name}]')

    def on_message(self, topic: str, stamped: bool, data: bytes, info: dict) -> None:
        publish_time = info.get('source_timestamp') or time.time_ns()
        if not self.sim_time:
            log_time = info.get('received_timestamp') or time.time_ns()
        elif stamped:
            log_time = bag.cdr_stamp(data)
        else:
            log_time = self.get_clock().now().nanoseconds
        self.writer.write(topic, data, log_time, publish_time)

    def drain(self) -> None:
        """Write the messages the subscriptions hold but have not handed over yet."""
        if not self.context.ok():
            return
        executor = self.executor       # the one cr_common.node.run spins this node with
        if executor is None:
            executor = make_executor(context=self.context)
            executor.add_node(self)
        start = quiet_since = time.monotonic()
        count = self.writer.message_count
        while time.monotonic() - quiet_since < DRAIN_QUIET and \
                time.monotonic() - start < DRAIN_LIMIT:
            executor.spin_once(timeout_sec=DRAIN_QUIET / 4)
            if self.writer.message_count != count:
                count, quiet_since = self.writer.message_count, time.monotonic()

    def on_shutdown(self) -> dict:
        """Called by :func:`cr_common.node.run` after SIGINT/SIGTERM: drain, close."""
        self.drain()
        meta = self.writer.close()
        rclpy.logging.get_logger('recorder').info(
            f'closed {self.writer.path}: {meta["message_count"]} messages on '
            f'{len(meta["topics_with_message_count"])} topics')
        return meta


def main(args=None):
    try:
        return run(Recorder, args)
    except bag.BagError as err:
        print(f'recorder: error: {err}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
