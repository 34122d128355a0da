"""recorder: records topics of the graph into a rosbag2-compatible MCAP bag (cr_bag.writer).

Our own ``ros2 bag record -s mcap`` for machines without rosbag2. Every ``discovery_period``
it lists the graph's topics, and subscribes to each new one that is selected -- ``topics``
(exact names; empty = all) minus those matching an ``exclude`` regex -- without knowing the
type in advance: the type comes from the graph, the subscription is raw (CDR bytes written as
received) and asks for the QoS the publishers offer (reliable / transient local only when all
of them offer it, as rosbag2 does). Their offered profiles go into the bag.

Parameters:
  output           bag directory (default ``bags/rosbag2_<date-time>``); an existing bag is
                   never overwritten: the node exits 1 with one line saying so
  append           continue the bag in ``output`` instead (a recorder started again after it
                   died): its unfinished files are sealed, the next file ``<bag>_<n>.mcap`` is
                   written, and metadata.yaml lists them all (cr_bag.segments). What the
                   publishers of a latched topic hand the new recorder again (their history:
                   the learners' books, ``/rosout``) is written only if the earlier files do
                   not hold it (``cr_bag.segments.latched_messages``): nothing twice
  flush_topics     topics after each message of which the chunk in progress is written, so a
                   crash never loses one of them (e.g. ``/trial_event``: every ended trial)
  topics, exclude  string lists (see above)
  run_info         JSON text of the run's parameters and seed: MCAP metadata record
                   ``cr_run`` and ``custom_data.run_info`` of metadata.yaml
  run_enclave      the ROS enclave of the run's nodes ('' = no check): every publisher of a
                   recorded topic must be of it (cr_bag.discovery.ForeignPublishers); each
                   one that is not is logged, and the bag's ``custom_data`` holds
                   ``run_enclave`` and ``foreign_publishers`` (a JSON list; ``[]``: every
                   message in the bag is the run's own)
  diagnostics      report on /diagnostics every second (default false; see below)
  chunk_size       bytes of uncompressed messages per zstd chunk (default 1 MiB)
  flush_period     s of wall time after which the chunk in progress is written anyway, so a
                   crash (SIGKILL) loses at most this much (default 1.0)
  discovery_period s between looks at the graph (default 0.5)
  use_sim_time     log time of a message is its receive time (wall clock, ns since epoch);
                   with ``use_sim_time`` it is the message's own stamp when its type starts
                   with a ``std_msgs/Header`` or a ``builtin_interfaces/Time`` (images,
                   states, decisions, /clock...), else the node's sim time at receipt. The
                   publish time is always the publisher's source timestamp.

With ``diagnostics`` (the graph's recorder) it reports on ``/diagnostics`` every second
(status ``/recorder``, recorded too, like every node's): ``messages`` written,
its ``pid``, and ``heard``: the nodes whose own ``/diagnostics`` it has received, comma
separated -- proof that each of them has matched the recorder from its side (DDS discovery is
told to each participant on its own: a recorder started again can see a publisher long
before that publisher sends it anything). A supervisor releases the graph only once a
restarted recorder has heard every node (cr_bringup.graph_run).

SIGINT or SIGTERM close the bag (summary, metadata.yaml) and exit 0, after writing what the
subscriptions still hold (the messages already received, until none came for
``DRAIN_QUIET`` s). When the bag cannot be written (a full disk), recording stops: the bag is
closed with what it holds if at all possible (else left readable up to its last chunk), and
the node exits 1 with one line naming the cause ("No space left on device").

    ros2 run cr_bag recorder --ros-args -p output:=bags/run1 -p 'exclude:=[/rosout]'
"""
import json
import os
import re
import sys
import time

from cr_bag.discovery import (ForeignPublishers, import_message_type, request_qos,
                              TopicDiscovery)
from cr_bag.schema import (BagError, cdr_stamp, DEFAULT_CHUNK_SIZE, duration_dict, header_first,
                           MESSAGE_ENCODING, qos_profile, run_custom_data, StorageOptions,
                           TopicMetadata)
from cr_bag.segments import latched_messages, message_key
from cr_bag.writer import default_bag_name, SequentialWriter
from cr_common.node import (diagnostics, float_param, int_param, make_executor, param, run,
                            spin_once, subscribe_with_info)
from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
import rclpy.logging
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message

#: The topic of every node's counters (GraphNode), and of the recorder's own report.
DIAGNOSTICS = '/diagnostics'
#: Depth of the recorder's subscriptions (history does not affect QoS compatibility).
RECORD_DEPTH = 1000
#: At shutdown: s without a new message after which the subscriptions count as drained...
DRAIN_QUIET = 0.2
#: ...and s of draining at most (publishers that keep publishing).
DRAIN_LIMIT = 5.0


def qos_dict(qos: QoSProfile) -> dict:
    """An rclpy QoS profile as the bag's ``offered_qos_profiles`` entry (names in lowercase)."""
    return qos_profile(
        reliability=qos.reliability.name.lower(), durability=qos.durability.name.lower(),
        history=qos.history.name.lower(), depth=qos.depth,
        deadline=duration_dict(qos.deadline.nanoseconds),
        lifespan=duration_dict(qos.lifespan.nanoseconds),
        liveliness=qos.liveliness.name.lower(),
        liveliness_lease_duration=duration_dict(qos.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions)


def string_list(node: Node, name: str, description: str) -> list:
    """Declare a string-array parameter; unset or ``[]`` on the command line is the empty list."""
    return [v for v in (param(node, name, Parameter.Type.STRING_ARRAY, description) or []) if v]


class Recorder(Node):
    """Subscribes to the selected topics as they appear and writes them to one bag."""

    def __init__(self, **kwargs):
        super().__init__('recorder', **kwargs)
        output = param(self, 'output', '', 'bag directory; default bags/rosbag2_<date-time>') \
            or os.path.join('bags', default_bag_name())
        self.topics = set(string_list(self, 'topics',
                                      'topics to record (exact names); empty = every topic'))
        exclude = string_list(self, 'exclude', 'regexes (full match) of topics not to record')
        text = param(self, 'run_info', '',
                     'JSON object: the run parameters and seed, stored in the bag')
        chunk_size = int_param(self, 'chunk_size', DEFAULT_CHUNK_SIZE, 1024, 1 << 30,
                               'bytes of messages per compressed chunk')
        flush_period = float_param(self, 'flush_period', 1.0, 0.05, 3600.0,
                                   's; the chunk in progress is written at least this often')
        discovery_period = float_param(self, 'discovery_period', 0.5, 0.01, 60.0,
                                       's between looks at the graph for new topics')
        append = param(self, 'append', False,
                       'continue the bag in output (the next file of the same bag)')
        self.flush_topics = set(string_list(
            self, 'flush_topics', 'topics after each message of which the chunk is written'))
        enclave = param(self, 'run_enclave', '',
                        "the run's ROS enclave: every recorded publisher must be of it "
                        "('' = no check)")
        try:
            self.exclude = [re.compile(x) for x in exclude]
        except re.error as err:
            raise BagError(f'bad exclude regex: {err}') from None
        try:
            run_info = json.loads(text) if text else None
        except ValueError as err:
            raise BagError(f'run_info is not JSON: {err}') from None
        self.sim_time = self.get_parameter('use_sim_time').value
        self.writer = SequentialWriter(chunk_size=chunk_size, append=append)
        self.writer.open(StorageOptions(output, custom_data={} if run_info is None
                                        else run_custom_data(run_info)))
        previous = self.writer.previous
        #: what the earlier files hold on latched topics, and those topics: not written again
        self.written_before = set() if previous is None else latched_messages(previous)
        self.topics_before = {key[0] for key in self.written_before}
        self.not_again = 0
        if previous is not None:
            self.get_logger().info(
                f'continuing the bag in {self.writer.file_name}: '
                f'{len(previous.relative_file_paths)} earlier file(s), '
                f'{previous.message_count} messages, {len(self.written_before)} of them on '
                f'latched topics'
                + (f'; sealed {", ".join(self.writer.sealed)}' if self.writer.sealed else ''))
        self.done = False
        self.exit_code = 0
        self._subscriptions_by_topic = {}
        self.get_logger().info(f'recording to {self.writer.path} '
                               f'({"all topics" if not self.topics else sorted(self.topics)})')
        self.create_timer(flush_period, lambda: self.guarded(self.writer.flush))
        self.foreign = None
        if enclave:
            self.foreign = ForeignPublishers(self, enclave, lambda: list(self.writer.topics))
            if previous is not None:     # what the recorder before this one found
                self.foreign.foreign = json.loads(
                    previous.custom_data.get('foreign_publishers') or '[]')
            self.writer.custom_data.update(run_enclave=enclave, foreign_publishers=json.dumps(
                self.foreign.foreign, sort_keys=True))
            self.create_timer(discovery_period, lambda: self.check_publishers(full=False))
        #: the nodes whose /diagnostics this recorder has received (module doc)
        self.heard: set[str] = set()
        if param(self, 'diagnostics', False,
                 'report on /diagnostics every second: messages, pid, the nodes heard'):
            self._diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
            self.create_timer(1.0, self.report, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.discovery = TopicDiscovery(self, self.subscribe, self.selected, discovery_period)

    def report(self) -> None:
        """This recorder's counters on /diagnostics (module doc)."""
        self._diagnostics_pub.publish(diagnostics(self, {
            'messages': self.writer.message_count, 'pid': os.getpid(),
            'heard': ','.join(sorted(self.heard))}))

    def check_publishers(self, *_, full: bool = True) -> None:
        """Every publisher of a recorded topic is of the run (run_enclave), or it is logged
        and listed in the bag (called on every match, at the end, and every
        ``discovery_period`` for the topics whose publishers changed: ForeignPublishers.look).
        """
        if self.foreign is None:
            return
        for f in self.foreign.look(full):
            self.get_logger().warning(
                f'{f["topic"]}: a publisher of node {f["node"]} is not of this run '
                f'({self.foreign.enclave}; that node name is in the enclave(s) {f["enclaves"]})'
                '; its messages may be in the bag')
        self.writer.custom_data['foreign_publishers'] = json.dumps(self.foreign.foreign,
                                                                   sort_keys=True)

    def selected(self, topic: str) -> bool:
        if self.topics and topic not in self.topics:
            return False
        return not any(x.fullmatch(topic) for x in self.exclude)

    def subscribe(self, topic: str, type_name: str, offered: list) -> bool:
        """Record a new topic (:class:`TopicDiscovery` hands it over); False if it cannot be."""
        try:
            msg_type = import_message_type(type_name)
            self.writer.create_topic(TopicMetadata(0, topic, type_name, MESSAGE_ENCODING,
                                                   [qos_dict(q) for q in offered]))
        except BagError as err:
            self.get_logger().error(f'not recording {topic}: {err}')
            return False
        stamped = self.sim_time and header_first(
            self.writer.definitions[self.writer.topics[topic].topic_metadata.type])
        self._subscriptions_by_topic[topic] = subscribe_with_info(
            self, msg_type, topic, lambda data, info: self.on_message(topic, stamped, data, info),
            request_qos(offered, RECORD_DEPTH), raw=True, background=True,
            event_callbacks=SubscriptionEventCallbacks(matched=self.check_publishers))
        self.get_logger().info(f'recording {topic} [{type_name}]')
        return True

    def on_message(self, topic: str, stamped: bool, data: bytes, info: dict) -> None:
        if self.done:
            return
        if topic == DIAGNOSTICS:
            try:
                report = deserialize_message(data, DiagnosticArray)
                self.heard.update(status.name for status in report.status)
            except Exception:  # noqa: BLE001 -- a malformed one is recorded as it came
                pass
        publish_time = info.get('source_timestamp') or time.time_ns()
        if topic in self.topics_before:     # a latched topic's history, handed over again?
            key = message_key(topic, publish_time, data)
            if key in self.written_before:
                self.written_before.discard(key)
                self.not_again += 1
                return
        if not self.sim_time:
            log_time = info.get('received_timestamp') or time.time_ns()
        elif stamped:
            log_time = cdr_stamp(data)
        else:
            log_time = self.get_clock().now().nanoseconds
        self.guarded(lambda: self.writer.write(topic, data, log_time, publish_time))
        if topic in self.flush_topics:
            self.guarded(self.writer.flush)

    def guarded(self, write) -> None:
        """Run a write of the bag; if the bag cannot be written, stop recording (exit 1)."""
        if self.done:
            return
        try:
            write()
        except BagError as err:    # the writer has closed the bag as well as it could
            print(f'recorder: error: {err}; recording stopped', file=sys.stderr, flush=True)
            self.done = True
            self.exit_code = 1

    def drain(self) -> None:
        """Write the messages the subscriptions hold but have not handed over yet."""
        if not self.context.ok():
            return
        executor = self.executor       # the one cr_common.node.run spins this node with
        if executor is None:
            executor = make_executor(context=self.context, nodes=[self])
            executor.add_node(self)
        start = quiet_since = time.monotonic()
        count = self.writer.message_count
        while time.monotonic() - quiet_since < DRAIN_QUIET and \
                time.monotonic() - start < DRAIN_LIMIT:
            spin_once(executor, DRAIN_QUIET / 4)
            if self.writer.message_count != count:
                count, quiet_since = self.writer.message_count, time.monotonic()

    def on_shutdown(self) -> None:
        """Called by :func:`cr_common.node.run` after SIGINT/SIGTERM: drain, close."""
        if self.done:              # stopped by a write that failed: the bag is closed
            return
        self.drain()
        self.check_publishers()
        self.guarded(self.writer.close)
        if not self.done:
            rclpy.logging.get_logger('recorder').info(
                f'closed {self.writer.path}: {self.writer.message_count} messages on '
                f'{len(self.writer.topics)} topics'
                + (f'; {self.not_again} messages of latched topics handed over again were in '
                   'the bag already, not written twice' if self.not_again else ''))


def main(args=None):
    try:
        return run(Recorder, args)
    except BagError as err:
        print(f'recorder: error: {err}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
