"""foxglove_bridge: the running graph, live in Foxglove (app or web), over its WebSocket protocol.

A thin shell on :class:`cr_bringup.foxglove_bridge.FoxgloveServer`: it finds the graph's
topics as the recorder does (:class:`cr_bag.discovery.TopicDiscovery`) and offers each as a
channel with the bag writer's ``ros2msg`` schema and ``cdr`` encoding. It subscribes in ROS
only to the topics some client watches (raw subscriptions: the CDR bytes go out as received;
best effort except for latched topics), and drops them when no client watches them any more.
A client that reads too slowly, or not at all, loses its oldest messages; the graph never
waits for it (see the core's doc). The log time of a message is the node's clock at receipt,
the graph's clock (``use_sim_time``: /clock, in both modes), so Foxglove's timeline is the
run's.

Parameters:
  port              TCP port (default 8765; 0 = any free port, reported on /diagnostics)
  address           address to listen on (default 127.0.0.1: this machine only)
  client_backlog    messages queued per client before its oldest are dropped (default 256)
  discovery_period  s of wall time between looks at the graph for new topics (default 0.5)

Diagnostics: ``port``, ``channels``, ``clients``, ``subscriptions``, ``forwarded`` (messages
sent to the server), ``outbox_full`` (reports of a client's full queue: its oldest messages
were dropped) and ``dropping_clients`` (their addresses).

    ros2 run cr_bringup foxglove_bridge --ros-args -p port:=8765 -p use_sim_time:=true
"""
import logging
import sys

from cr_bag.discovery import import_message_type, request_qos, TopicDiscovery
from cr_bag.schema import BagError, message_definition
from cr_bringup.foxglove_bridge import (DEFAULT_BACKLOG, DEFAULT_PORT, FoxgloveError,
                                        FoxgloveServer, STOP_TIMEOUT)
from cr_common.node import float_param, GraphNode, int_param, param, run

#: Depth of the bridge's subscriptions: a viewer keeps only the latest messages.
VIEW_DEPTH = 10


class FoxgloveBridge(GraphNode):
    """Offers every topic of the graph to Foxglove clients and forwards what they watch."""

    def __init__(self, **kwargs):
        super().__init__('foxglove_bridge', **kwargs)
        port = int_param(self, 'port', DEFAULT_PORT, 0, 65535, 'TCP port (0 = any free port)')
        address = param(self, 'address', '127.0.0.1', 'address to listen on')
        backlog = int_param(self, 'client_backlog', DEFAULT_BACKLOG, 1, 1_000_000,
                            'messages queued per client before its oldest are dropped')
        period = float_param(self, 'discovery_period', 0.5, 0.01, 60.0,
                             's between looks at the graph for new topics')
        self.topics: dict[str, tuple] = {}         # topic -> (message class, QoS)
        self.ros_subscriptions: dict = {}          # topic -> raw subscription
        self.interest = self.create_guard_condition(self.follow_interest)
        self.server = FoxgloveServer(address, port, backlog, on_interest=self.interest.trigger,
                                     log=self.sdk_log)
        self.get_logger().info(f'Foxglove WebSocket server on {self.server.url}')
        self.discovery = TopicDiscovery(self, self.offer, period=period)

    def offer(self, topic: str, type_name: str, offered: list) -> bool:
        """Offer a new topic as a channel (:class:`TopicDiscovery` hands it over)."""
        try:
            msg_type = import_message_type(type_name)
            definition = message_definition(type_name)
        except BagError as err:
            self.get_logger().error(f'not offering {topic}: {err}')
            return False
        self.topics[topic] = (msg_type, request_qos(offered, VIEW_DEPTH, best_effort=True))
        self.server.add_channel(topic, type_name, definition)
        return True

    def follow_interest(self) -> None:
        """Subscribe to the topics clients watch, and only to those (the executor's thread)."""
        wanted = self.server.subscribed_topics()
        for topic in sorted(wanted - self.ros_subscriptions.keys()):
            msg_type, qos = self.topics[topic]
            self.ros_subscriptions[topic] = self.create_subscription(
                msg_type, topic, lambda data, topic=topic: self.server.forward(
                    topic, data, self.get_clock().now().nanoseconds), qos, raw=True,
                background=True)
        for topic in sorted(self.ros_subscriptions.keys() - wanted):
            self.destroy_subscription(self.ros_subscriptions.pop(topic))

    def sdk_log(self, level: int, text: str) -> None:
        """The SDK's log, in this node's log."""
        logger = self.get_logger()
        if level >= logging.ERROR:
            logger.error(text)
        elif level >= logging.WARNING:
            logger.warning(text)
        else:
            logger.info(text)

    def diagnostic_values(self) -> dict:
        return self.server.stats()

    def on_shutdown(self) -> None:
        super().on_shutdown()
        if not self.server.stop():
            self.get_logger().warning(
                f'a client had not closed its connection after {STOP_TIMEOUT:.0f} s (it reads '
                'nothing): left to the exit of the process')


def main(args=None):
    try:
        return run(FoxgloveBridge, args)
    except FoxgloveError as err:
        print(f'foxglove_bridge: error: {err}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
