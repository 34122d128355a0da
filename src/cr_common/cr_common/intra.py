"""Intra-process delivery for the composed mode: rclcpp's intra-process communication, which
rclpy lacks.

In one composed process (cr_bringup.container) every node shares one DDS participant, yet a
message from one node to another still goes through the middleware: serialized by the
publisher, handed over by Fast DDS, taken and deserialized by the executor. Once
:func:`enable` has been called (the container does, before it makes its nodes), a publisher of
a volatile topic hands each message to the subscriptions of the same process directly, as the
Python object it published (a raw subscription, the recorder's, gets it serialized, once for
all of them, by cr_common.cdr: the middleware's bytes at a third of rclpy's cost), and
publishes it to the middleware only while a subscription outside the process listens
(``get_subscription_count()`` above the matching local subscriptions): a recorder or a
Foxglove bridge in the process costs no middleware traffic; RViz, ``ros2 topic echo`` or a
test's observer in another process see every message as before. Every topic,
publisher, subscription, QoS and parameter stays what it is in separate processes.

What rclcpp guarantees, this does too:

* **Order.** Local deliveries wait in one FIFO queue and are made by the executor's loop
  (:func:`spin_once`) between callbacks, never from within ``publish``: a callback never runs
  inside another. An observer's subscriptions (``background``: the recorder's, the Foxglove
  bridge's) have a FIFO queue of their own, served once the graph's is empty or
  :data:`LATER_KEPT` deliveries wait in it: what a chain of callbacks publishes is recorded
  after the chain, not in the middle of it (a recorder's chunk, written in the middle of a
  camera frame's chain, delayed its wheel command).
* **Each message once.** A local subscription also exists in the middleware (a publisher in
  another process reaches it there), so a message published to the middleware for an outside
  reader comes back to it: rclcpp's subscriptions ignore their own participant's
  publications (``ignore_local_publications``), an option rclpy does not expose. Here a
  local subscription drops a middleware message that is the copy of one it was handed
  directly (:attr:`LocalSubscription.expected`): its source timestamp lies within that
  ``publish`` call and its publication sequence number is that publisher's count of
  messages it gave the middleware (content cannot tell: a NaN is not equal to itself).
* **QoS.** Only volatile publishers deliver locally, to volatile subscriptions the middleware
  would match (the same type; a reliable subscription only from a reliable publisher), each
  keeping at most its ``depth`` undelivered messages (keep-last; keep-all keeps every one).
  Transient-local topics (the latched books, /tf_static, /trial_event) stay in the
  middleware entirely: a late joiner gets their history there.
* **Threads.** A publish from a thread other than the executor's goes to the middleware only.

A published message is shared, not copied (rclcpp's ``unique_ptr`` publish): a node must not
change a message after publishing it, nor one it received.
"""
from __future__ import annotations

from collections import deque
import math
import threading
import time
from typing import Callable, Optional

from cr_common.cdr import serializer
from rclpy.publisher import Publisher
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.utilities import get_default_context

#: Deliveries to background subscriptions that may wait behind the graph's own
#: (IntraProcess.drain).
LATER_KEPT = 64
#: Messages a local subscription remembers it was handed while they also went to the
#: middleware (their copies from there are dropped); a copy that never comes back (a reader
#: the middleware did not match) is forgotten after that many more.
EXPECTED_KEPT = 1000


class LocalSubscription:
    """A subscription of this process as the intra-process queue delivers to it."""

    __slots__ = ('topic', 'msg_type', 'callback', 'raw', 'with_info', 'reliable', 'depth',
                 'expected', 'pending', 'received', 'dropped', 'alive', 'background')

    def __init__(self, topic: str, msg_type, callback: Callable, qos, raw: bool,
                 with_info: bool, background: bool = False):
        self.topic = topic
        self.background = background   # an observer's: its deliveries wait (IntraProcess)
        self.msg_type = msg_type
        self.callback = callback
        self.raw = raw
        self.with_info = with_info
        self.reliable = qos.reliability == QoSReliabilityPolicy.RELIABLE
        self.depth = (math.inf if qos.history == QoSHistoryPolicy.KEEP_ALL
                      else max(1, int(qos.depth or 1)))
        #: what was handed over directly and also published to the middleware
        self.expected: deque = deque(maxlen=EXPECTED_KEPT)
        self.pending = 0          # deliveries queued for it
        self.received = 0         # deliveries made (the reception sequence number)
        self.dropped = 0          # queued deliveries over its depth, dropped (keep-last)
        self.alive = True

    def from_middleware(self, info: Optional[dict]) -> bool:
        """False for the middleware copy (its message ``info``) of a message handed over
        already (drop it), and forget that copy; True for any other message.
        """
        if not self.expected or not info:
            return True
        sent = info.get('source_timestamp', 0)
        sequence = info.get('publication_sequence_number', 0)
        for i, (number, start, end) in enumerate(self.expected):
            if start <= sent <= end and (sequence == number or not sequence):
                del self.expected[i]
                return False
        return True


class IntraProcess:
    """The process's local subscriptions, by topic, and the queue of their deliveries."""

    def __init__(self, context):
        #: the ROS context (one participant) whose nodes deliver to each other
        self.context = context
        self.subscriptions: dict[str, list[LocalSubscription]] = {}
        #: changes of the subscriptions: a publisher's readers are looked up again after one
        self.version = 0
        self.queue: deque = deque()
        #: the deliveries to background subscriptions (observers: the recorder, the bridge)
        self.later: deque = deque()
        self.thread = threading.get_ident()
        #: messages handed over directly / also published to the middleware
        self.delivered = 0
        self.published = 0

    def add(self, local: LocalSubscription) -> None:
        self.subscriptions.setdefault(local.topic, []).append(local)
        self.version += 1

    def remove(self, local: LocalSubscription) -> None:
        local.alive = False
        subs = self.subscriptions.get(local.topic, [])
        if local in subs:
            subs.remove(local)
        self.version += 1

    def readers(self, publisher: 'IntraPublisher') -> list[LocalSubscription]:
        """The local subscriptions ``publisher``'s messages go to (module doc: QoS)."""
        if publisher.readers_version != self.version:
            reliable = publisher.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE
            publisher.readers = [
                s for s in self.subscriptions.get(publisher.resolved_topic, ())
                if s.msg_type is publisher.msg_type and (reliable or not s.reliable)]
            publisher.readers_version = self.version
        return publisher.readers

    def publish(self, publisher: Publisher, msg) -> None:
        """Hand ``msg`` (a message, or its serialization) to the local readers; publish it to
        the middleware too if a reader outside the process listens.
        """
        if threading.get_ident() != self.thread:
            Publisher.publish(publisher, msg)     # (its sequence number is never expected)
            publisher.written += 1
            return
        readers = self.readers(publisher)
        outside = publisher.get_subscription_count() > len(readers)
        if not readers:
            if outside:
                Publisher.publish(publisher, msg if isinstance(msg, bytes)
                                  else serializer(publisher.msg_type)(msg))
                publisher.written += 1
            return
        data = msg if isinstance(msg, bytes) else None
        if data is None and (outside or any(s.raw for s in readers)):
            data = serializer(publisher.msg_type)(msg)     # rclpy's bytes, faster
        if isinstance(msg, bytes) and not all(s.raw for s in readers):
            msg = deserialize_message(msg, publisher.msg_type)
        stamp = time.time_ns()
        if outside:
            Publisher.publish(publisher, data)
            publisher.written += 1
            self.published += 1
            copy = (publisher.written, stamp, time.time_ns())
        for s in readers:
            value = data if s.raw else msg
            if outside:
                s.expected.append(copy)
            if s.pending >= s.depth:
                self._drop_oldest(s)
            s.pending += 1
            (self.later if s.background else self.queue).append((s, value, stamp))

    def _drop_oldest(self, local: LocalSubscription) -> None:
        queue = self.later if local.background else self.queue
        for i, (s, _, _) in enumerate(queue):
            if s is local:
                del queue[i]
                local.pending -= 1
                local.dropped += 1
                return

    def drain(self) -> int:
        """Make every queued delivery (and those they cause), in order; how many.

        A background subscription's deliveries (an observer's) wait while the graph's own
        are queued, so that a chain of callbacks (camera, vision, learner, wheels) is not
        held up by what it publishes being recorded; they are made, in their order, once the
        graph's queue is empty, or as soon as :data:`LATER_KEPT` of them wait (far below any
        observer's depth: none is dropped).
        """
        made = 0
        queue, later = self.queue, self.later
        while queue or later:
            if later and (not queue or len(later) >= LATER_KEPT):
                local, value, stamp = later.popleft()
            else:
                local, value, stamp = queue.popleft()
            local.pending -= 1
            if not local.alive:
                continue
            local.received += 1
            made += 1
            if local.with_info:
                local.callback(value, {'source_timestamp': stamp,
                                       'received_timestamp': time.time_ns(),
                                       'publication_sequence_number': 0,
                                       'reception_sequence_number': local.received})
            else:
                local.callback(value)
        self.delivered += made
        return made


_PROCESS: Optional[IntraProcess] = None


def enable(context=None) -> IntraProcess:
    """Turn intra-process delivery on for the nodes of ``context`` (default: the default
    context), from the thread that will spin them.
    """
    global _PROCESS
    if _PROCESS is None:
        _PROCESS = IntraProcess(context or get_default_context())
    return _PROCESS


def active(node=None) -> Optional[IntraProcess]:
    """The process's intra-process delivery (for ``node``: if it is of its context), None when
    it is off (separate processes).
    """
    if _PROCESS is None or (node is not None and node.context is not _PROCESS.context):
        return None
    return _PROCESS


class IntraPublisher(Publisher):
    """A publisher whose messages go to the process's subscriptions directly (module doc)."""

    #: messages it gave the middleware: the publication sequence number of the last
    written = 0
    #: its readers (IntraProcess.readers) as of the subscriptions' version
    readers: list = []
    readers_version = -1

    def publish(self, msg) -> None:
        if not isinstance(msg, (self.msg_type, bytes)):
            raise TypeError(f'Expected {self.msg_type}, got {type(msg)}')
        _PROCESS.publish(self, msg)


def attach_publisher(node, publisher: Publisher) -> Publisher:
    """``node``'s ``publisher``, delivering locally if intra-process delivery is on for the
    node and its topic is volatile (module doc).
    """
    if active(node) is not None and \
            publisher.qos_profile.durability == QoSDurabilityPolicy.VOLATILE:
        publisher.__class__ = IntraPublisher
        publisher.resolved_topic = publisher.topic_name      # a call into rcl each time
    return publisher


def local_callback(node, topic: str, msg_type, callback: Callable, qos, raw: bool = False,
                   with_info: bool = False, background: bool = False
                   ) -> tuple[Callable, Optional[LocalSubscription]]:
    """The middleware callback of a new subscription of ``node`` and its local side (None if
    it has none): with intra-process delivery on for the node, a volatile subscription is
    also handed the process's publications directly, and drops their copies from the
    middleware. ``topic`` is the subscription's resolved name.
    """
    if active(node) is None or qos.durability != QoSDurabilityPolicy.VOLATILE:
        return callback, None
    local = LocalSubscription(topic, msg_type, callback, qos, raw, with_info, background)
    _PROCESS.add(local)

    def filtered(msg, info=None):     # taken with its info (see cr_common.node._subscribe)
        msg, info = message_and_info(msg, info)
        if local.from_middleware(info):
            if with_info:
                callback(msg, info)
            else:
                callback(msg)
    return filtered, local


def message_and_info(msg, info=None) -> tuple:
    """(message, info) of a callback of a subscription taken with its info: rclpy 7.1.6's
    EventsExecutor passes it one argument, the (message, info) tuple; the other executors two.
    """
    if info is None and isinstance(msg, tuple):
        return msg
    return msg, info


def drain() -> int:
    """Make the queued local deliveries (0 when intra-process delivery is off)."""
    return _PROCESS.drain() if _PROCESS is not None else 0
