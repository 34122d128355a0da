"""The graph's topics as they appear, for nodes that subscribe to topics they do not know in
advance: the recorder (every topic into a bag) and the Foxglove bridge (every topic to a
WebSocket client).

* :class:`TopicDiscovery` looks at the graph every ``period`` s of wall time and hands each
  new topic once to its owner, with its type and the QoS profiles its publishers offer;
* :func:`import_message_type` is the Python class of a type name the graph reports;
* :func:`request_qos` is the subscription QoS that matches every offered profile;
* :class:`ForeignPublishers` checks that every publisher of the recorded topics belongs to a
  node of one ROS enclave (a run's, cr_bringup.graph): proof that a bag holds only its run's
  messages, or the list of what else published.

The subscriptions the owners make are raw (CDR bytes as received), so neither needs to know
the types in advance.
"""
from __future__ import annotations

import importlib
from typing import Callable, Optional, Sequence

from cr_bag.schema import BagError, split_type_name
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def import_message_type(type_name: str):
    """The Python class of ``pkg/msg/Type`` (or ``pkg/srv/Type_Event``...)."""
    pkg, ns, name = split_type_name(type_name)
    try:
        return getattr(importlib.import_module(f'{pkg}.{ns}'), name)
    except (ImportError, AttributeError):
        raise BagError(f'message type {type_name} is not installed '
                       f'(source the workspace that builds {pkg})') from None


def request_qos(offered: Sequence[QoSProfile], depth: int,
                best_effort: bool = False) -> QoSProfile:
    """The subscription QoS that matches every offered profile (rosbag2's rule): reliable and
    transient local only when all publishers offer it.

    ``best_effort``: ask for best effort on a topic that is not latched (a viewer that may
    drop samples, and costs the publishers no repairs); a latched topic stays reliable, the
    way its last sample reaches a late subscriber.
    """
    profiles = list(offered)
    latched = bool(profiles) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                     for q in profiles)
    reliable = bool(profiles) and all(q.reliability == ReliabilityPolicy.RELIABLE
                                      for q in profiles) and (latched or not best_effort)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


#: ``on_topic(topic, type_name, offered)``: take a new topic; False skips it for good.
OnTopic = Callable[[str, str, list], bool]


class TopicDiscovery:
    """Finds the topics of the graph as they appear and hands each to ``on_topic`` once.

    At construction and then every ``period`` s of wall time, ``node`` lists the graph's
    topics. A new topic that ``selected`` accepts (default: every topic), that has one type
    and at least one publisher goes to ``on_topic(topic, type_name, offered)``, ``offered``
    being its publishers' QoS profiles; a topic with several types is skipped with a warning,
    one with only subscribers so far is looked at again next time.
    """

    def __init__(self, node: Node, on_topic: OnTopic,
                 selected: Optional[Callable[[str], bool]] = None, period: float = 0.5):
        self.node = node
        self.on_topic = on_topic
        self.selected = selected or (lambda topic: True)
        self.taken: set[str] = set()
        self.skipped: set[str] = set()
        node.create_timer(period, self.look, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.look()

    def look(self) -> None:
        """Hand every topic that appeared since the last look to ``on_topic``."""
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self.taken or topic in self.skipped:
                continue
            if not self.selected(topic):
                self.skipped.add(topic)
                continue
            if len(types) != 1:
                self.node.get_logger().warning(f'skipping {topic}: it has {len(types)} types '
                                               f'{types}')
                self.skipped.add(topic)
                continue
            offered = [e.qos_profile for e in self.node.get_publishers_info_by_topic(topic)]
            if not offered:
                continue  # only subscribers so far: look again later
            if self.on_topic(topic, types[0], offered):
                self.taken.add(topic)
            else:
                self.skipped.add(topic)


class ForeignPublishers:
    """Publishers on ``topics()`` whose node is not (only) of the ROS ``enclave``.

    A message reaches a subscription only from a publisher it has matched, and every match is
    discovery the node sees: :meth:`look` (call it on every match event and periodically)
    takes each publisher endpoint once its node is known, and lists it in :attr:`foreign`
    when that node's enclave is another, or when nodes of that name exist in more than one
    enclave (another run in the same domain). An empty list at the end is the proof that
    every recorded message came from a node of the enclave.
    """

    def __init__(self, node: Node, enclave: str, topics: Callable[[], Sequence[str]]):
        self.node = node
        self.enclave = enclave
        self.topics = topics
        self.checked: set[bytes] = set()
        #: per topic, its publishers checked at the last look that looked at it
        self.known: dict[str, int] = {}
        #: one dict per foreign publisher: topic, node, enclaves
        self.foreign: list[dict] = []

    def look(self, full: bool = True) -> list[dict]:
        """Check the publishers not checked yet; the foreign ones found now. Not ``full`` (the
        periodic look): only on topics whose count of publishers is not what the last look
        checked (a publisher came or went, or its node was not known yet); a match event's
        look is full. Each look at a topic costs the graph's info on its publishers (about
        0.3 ms a topic: a periodic full look held a composed graph's thread for 10 ms).
        """
        enclaves: Optional[dict[tuple[str, str], set[str]]] = None
        found = []
        for topic in self.topics():
            if not full and self.node.count_publishers(topic) == self.known.get(topic):
                continue
            if enclaves is None:
                enclaves = {}
                for name, namespace, enclave in \
                        self.node.get_node_names_and_namespaces_with_enclaves():
                    enclaves.setdefault((namespace, name), set()).add(enclave)
            known = 0
            for endpoint in self.node.get_publishers_info_by_topic(topic):
                gid = bytes(endpoint.endpoint_gid)
                if gid in self.checked:
                    known += 1
                    continue
                seen = enclaves.get((endpoint.node_namespace, endpoint.node_name))
                if not seen:
                    continue          # its node is not known yet: the next look
                self.checked.add(gid)
                known += 1
                if seen != {self.enclave}:
                    found.append({'topic': topic, 'node': (endpoint.node_namespace.rstrip('/')
                                                           + '/' + endpoint.node_name),
                                  'enclaves': sorted(seen)})
            self.known[topic] = known
        self.foreign += found
        return found
