"""What every node of the graph shares: QoS, parameters, diagnostics, stamps, a main loop.

It sits in cr_vision only because that is the lowest package every node package depends on;
it holds no vision logic.

* ``STEP_QUEUE``, ``LATCHED``, ``LATCHED_HISTORY`` and ``EVENT_HISTORY``: the kinds of QoS
  the graph uses;
* :func:`float_param`, :func:`int_param`, :func:`param` declare a parameter with a
  descriptor (and a range); a refused value raises :class:`ParameterError` naming it;
* :class:`GraphNode`: a node with counters, reported on ``/diagnostics`` every second of wall
  time and once more, marked final, at shutdown; :meth:`GraphNode.reject` counts a refused
  input (the checks are :mod:`cr_common.validate`);
* :func:`stamp_ns`, :func:`ns_stamp`: header stamps to and from integer nanoseconds;
* :func:`run` is the whole ``main()`` of a node: init, construct, spin until SIGINT, SIGTERM
  or the node sets ``done``; call the node's ``on_shutdown()`` (flush what it holds) and exit
  with the node's ``exit_code`` (default 0). A node that cannot start (an invalid parameter,
  an unparsable command line) stops with one line saying why, and exit code 2.

The executor of :func:`run`: ``CR_EXECUTOR`` = ``events`` (default; rclpy's
``experimental.EventsExecutor``: no wait set rebuilt per callback; a node with a guard
condition, which it does not support, keeps the other) or ``single`` (rclpy's
``SingleThreadedExecutor``). ``CR_PROFILE=DIR``: each node writes a cProfile of its spin to
``DIR/<namespace>_<node>.<pid>.prof``.
"""
from __future__ import annotations

import faulthandler
import functools
import heapq
import itertools
import os
import signal
import sys
import threading
import time
from typing import Callable, Optional, Sequence

from builtin_interfaces.msg import Time
from cr_common import intra
from cr_common.processes import exit_later, RT_PRIORITY_ENV
from cr_common.validate import FUTURE_TOLERANCE, validate_clock
from cr_common.validate import stamp_ns  # noqa: F401 -- the nodes' one way to read a stamp
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Header

#: Depth of the per-step topics of the graph (reliable, volatile): images, states, decisions,
#: wheel commands, IR frames. A reliable writer can repair a sample a reader missed (a recorder
#: starved of CPU for a moment on a loaded machine) only while the sample is in its history:
#: 1000 steps, 2 s of the lockstep graph at 500 steps/s (100 steps, 0.2 s at that speed, lost
#: a step's /clock and poses from bags under load). Samples every reader has acknowledged are
#: freed: the depth costs memory only while a reader lags.
STEP_QUEUE = 1000
#: A topic whose last message a late joiner must still get.
LATCHED = QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                     durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
#: A latched topic of which a reader must get every message, not only the last (the trials'
#: books: an observer slower than a short trial would otherwise lose one): the last 100, on
#: both sides. Compatible with LATCHED readers.
LATCHED_HISTORY = QoSProfile(depth=100, reliability=QoSReliabilityPolicy.RELIABLE,
                             durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
#: The trial events (/trial_event): reliable, deep enough that no observer misses one, and the
#: last of them kept for a late joiner that asks for them: a recorder started again gets the
#: events sent while it was down (cr_bag.segments keeps it from writing one twice). Readers
#: that ask for volatile (the learners, an observer) get only the new ones.
EVENT_HISTORY = QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.RELIABLE,
                           durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)


#: s the middleware may take to tear a node down before the process ends regardless.
TEARDOWN_TIMEOUT = 5.0
#: s the nodes of a process wait, together, for their final diagnostics to be acknowledged.
FINAL_ACKS_WAIT = 1.0
#: time.monotonic() when that wait ends, while run_nodes stops its nodes (None otherwise: a
#: node stopped on its own waits FINAL_ACKS_WAIT)
_acks_deadline: Optional[float] = None


class ParameterError(ValueError):
    """A parameter value a node refuses (the message names the parameter)."""


def _declare(node: Node, name: str, default, descriptor: ParameterDescriptor):
    try:
        return node.declare_parameter(name, default, descriptor).value
    except (ParameterException, InvalidParameterValueException,
            InvalidParameterTypeException) as err:
        raise ParameterError(f"parameter '{name}': {err}") from None


def float_param(node: Node, name: str, default: float, lo: float, hi: float,
                description: str) -> float:
    """Declare a float parameter in [lo, hi] and return its value."""
    return float(_declare(node, name, float(default), ParameterDescriptor(
        description=description,
        floating_point_range=[FloatingPointRange(from_value=float(lo), to_value=float(hi))])))


def int_param(node: Node, name: str, default: int, lo: int, hi: int, description: str) -> int:
    """Declare an integer parameter in [lo, hi] and return its value."""
    return int(_declare(node, name, int(default), ParameterDescriptor(
        description=description,
        integer_range=[IntegerRange(from_value=lo, to_value=hi, step=1)])))


def param(node: Node, name: str, default, description: str, choices=None):
    """Declare a parameter of ``default``'s type; a str may be limited to ``choices``."""
    value = _declare(node, name, default, ParameterDescriptor(
        description=description + (f' (one of {", ".join(choices)})' if choices else '')))
    if choices is not None and value not in choices:
        raise ParameterError(f"parameter '{name}' must be one of {list(choices)}, got {value!r}")
    return value


def ns_stamp(ns: int) -> Time:
    """Integer nanoseconds as a header stamp."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def diagnostics(node: Node, counters: dict, rejected_prefix: str = 'rejected',
                final: bool = False) -> DiagnosticArray:
    """A DiagnosticArray with one status named after the node, one value per counter."""
    rejected = sum(v for k, v in counters.items() if k.startswith(rejected_prefix))
    return DiagnosticArray(
        header=Header(stamp=node.get_clock().now().to_msg()),
        status=[DiagnosticStatus(
            level=DiagnosticStatus.WARN if rejected else DiagnosticStatus.OK,
            name=node.get_fully_qualified_name(),
            message=f'{rejected} inputs rejected' + (' (final)' if final else ''),
            values=[KeyValue(key=k, value=str(v)) for k, v in counters.items()])])


class OneShots:
    """Callbacks due at given times of one clock, called in time order (FIFO at one time) by
    one timer, set each time to the earliest that is due.
    """

    #: ns a call waits at least (it is never made from within :meth:`add`)
    MIN_WAIT_NS = 100_000

    def __init__(self, node: Node, clock: Clock):
        self.clock = clock
        #: (due ns, order, callback), earliest first
        self.pending: list = []
        self._order = itertools.count()
        self.timer = node.create_timer(1.0, self.call_due, clock=clock, autostart=False)

    def add(self, delay: float, callback: Callable[[], None]) -> None:
        due = self.clock.now().nanoseconds + int(max(delay, 0.0) * 1e9)
        heapq.heappush(self.pending, (due, next(self._order), callback))
        if self.pending[0][0] == due:
            self._arm()

    def call_due(self) -> None:
        """Make every call that is due; the timer then waits for the next."""
        now = self.clock.now().nanoseconds
        while self.pending and self.pending[0][0] <= now:
            _, _, callback = heapq.heappop(self.pending)
            callback()
        self._arm()

    def _arm(self) -> None:
        self.timer.cancel()
        if self.pending:
            wait = self.pending[0][0] - self.clock.now().nanoseconds
            self.timer.timer_period_ns = max(wait, self.MIN_WAIT_NS)
            self.timer.reset()


class GraphNode(Node):
    """A node of the graph: ``counters`` on ``/diagnostics`` (1 s of wall time, and at exit).

    Subclasses fill ``self.counters`` (or override :meth:`diagnostic_values`); counters whose
    name starts with ``rejected_prefix`` count refused input and raise the level to WARN.
    """

    rejected_prefix = 'rejected'

    def __init__(self, name: str, **kwargs):
        super().__init__(name, **kwargs)
        self.counters: dict = {}
        #: the wall's steady clock (the node's own clock is the graph's: sim time)
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(1.0, self.publish_diagnostics, clock=self.wall)

    # The per-step topics carry hundreds of messages a second; rclpy's default QoS event
    # handlers (incompatible QoS/type warnings) add two entities each to every wait of the
    # executor. The graph's QoS are fixed in this module, so the nodes go without them.
    def create_publisher(self, *args, **kwargs):
        kwargs.setdefault('event_callbacks', PublisherEventCallbacks(use_default_callbacks=False))
        return intra.attach_publisher(self, super().create_publisher(*args, **kwargs))

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        kwargs.setdefault('event_callbacks',
                          SubscriptionEventCallbacks(use_default_callbacks=False))
        if topic == '/clock' and not kwargs.get('raw', False):
            callback = self._checked_clock(callback)
        return _subscribe(super().create_subscription, self, msg_type, topic, callback,
                          qos_profile, **kwargs)

    def destroy_subscription(self, subscription) -> bool:
        local = getattr(subscription, 'local', None)
        if local is not None:
            intra.active().remove(local)
        return super().destroy_subscription(subscription)

    def _checked_clock(self, callback):
        """Feed rclpy's time source (use_sim_time) only well-formed clock messages: one with
        negative seconds would raise in it and end the node. Refused ones are counted.
        """
        def checked(msg):
            if validate_clock(msg) is not None:
                self.reject('clock', f'/clock {msg.clock.sec} s {msg.clock.nanosec} ns')
                return
            self._clock_heard = True
            callback(msg)
        return checked

    def clock_ns(self) -> Optional[int]:
        """The node's clock now (ns) to judge input stamps by; None on sim time before the
        first /clock (such a node has no present: it judges no stamp as one from the
        future).
        """
        if not getattr(self, '_clock_heard', False) and self.get_parameter(
                'use_sim_time').value:
            return None
        return self.get_clock().now().nanoseconds

    def declare_camera_frame(self, inputs: str) -> str:
        """Parameter ``camera_frame``: the header.frame_id that ``inputs`` must carry, '' for
        this robot's camera (``<namespace>/camera``); a frame from another robot is refused.
        """
        frame = param(self, 'camera_frame', '',
                      f"expected header.frame_id of the {inputs} ('' = <namespace>/camera)")
        return frame or f'{self.get_namespace().strip("/")}/camera'.lstrip('/')

    def declare_future_tolerance(self, what: str) -> float:
        """Parameter ``future_tolerance``: s that ``what`` may be stamped ahead of the clock."""
        return float_param(self, 'future_tolerance', FUTURE_TOLERANCE, 0.0, 3600.0,
                           f's {what} may be stamped ahead of the node clock')

    def create_oneshot(self, delay: float, callback, clock=None) -> None:
        """Call ``callback`` once, ``delay`` s from now (on ``clock``, default the node's).

        The calls wait in one :class:`OneShots` queue per clock, served by one timer: a timer
        per call, destroyed once it fired, is never freed under the EventsExecutor (10 000
        of them grew a node by 500 MB).
        """
        clock = clock or self.get_clock()
        queues = self.__dict__.setdefault('_oneshots', {})
        if id(clock) not in queues:
            queues[id(clock)] = OneShots(self, clock)
        queues[id(clock)].add(delay, callback)

    def diagnostic_values(self) -> dict:
        return self.counters

    def reject(self, why: str, detail: str = '') -> None:
        """Count one refused input as ``rejected_<why>`` (cr_common.validate) and say so in
        the log (at most every 5 s).
        """
        key = f'rejected_{why}'
        self.counters[key] = self.counters.get(key, 0) + 1
        self.get_logger().warn(f'input rejected ({why}){": " + detail if detail else ""}',
                               throttle_duration_sec=5.0)

    def publish_diagnostics(self, final: bool = False) -> None:
        self._diagnostics_pub.publish(diagnostics(
            self, self.diagnostic_values(), self.rejected_prefix, final))

    def on_shutdown(self) -> None:
        """The final diagnostics, acknowledged by their readers: 1 s at most for all the nodes
        of a process (a composed process's nodes waited 1 s each, in turn, for readers the
        middleware acknowledges only at its next heartbeat).
        """
        self.publish_diagnostics(final=True)
        now = time.monotonic()
        deadline = now + FINAL_ACKS_WAIT if _acks_deadline is None else _acks_deadline
        self._diagnostics_pub.wait_for_all_acked(Duration(nanoseconds=int(
            max(deadline - now, 0.0) * 1e9)))


#: The executors :func:`run` can spin a node with (``CR_EXECUTOR``), the default first.
EXECUTORS = ('events', 'single')


def executor_kind() -> str:
    """The executor ``CR_EXECUTOR`` names (module doc); ValueError for an unknown one."""
    kind = os.environ.get('CR_EXECUTOR', '') or EXECUTORS[0]
    if kind not in EXECUTORS:
        raise ValueError(f'CR_EXECUTOR must be one of {list(EXECUTORS)}, got {kind!r}')
    return kind


def make_executor(context=None, kind: str | None = None, nodes: Sequence[Node] = ()):
    """A new executor of ``kind`` (default :func:`executor_kind`) for ``context``.

    rclpy's EventsExecutor does not support guard conditions: ``nodes`` of which one has one
    (the Foxglove bridge wakes its executor with one) get the SingleThreadedExecutor.
    """
    kind = kind or executor_kind()
    if kind == 'events' and not any(list(node.guards) for node in nodes):
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def _subscribe(create, node: Node, msg_type, topic: str, callback, qos, raw: bool = False,
               with_info: bool = False, background: bool = False, **kwargs):
    """``create(msg_type, topic, callback, qos, raw=raw, **kwargs)`` (a Node's
    create_subscription), with its local side when intra-process delivery is on
    (cr_common.intra; the subscription's ``local``; ``background``: an observer's, such as
    the recorder's, whose deliveries wait while the graph's own are queued).
    """
    qos = qos if isinstance(qos, QoSProfile) else QoSProfile(depth=qos)
    callback, local = intra.local_callback(node, node.resolve_topic_name(topic), msg_type,
                                           callback, qos, raw=raw, with_info=with_info,
                                           background=background)
    sub = create(msg_type, topic, callback, qos, raw=raw, **kwargs)
    sub.local = local
    if local is not None:      # the local side tells its middleware copies by their info
        sub._callback_type = sub.CallbackType.WithMessageInfo   # noqa: SLF001
    return sub


def subscribe_with_info(node: Node, msg_type, topic: str, callback, qos, raw: bool = False,
                        event_callbacks=None, background: bool = False):
    """A subscription whose ``callback(msg, info)`` gets the message info (timestamps).

    rclpy 7.1.6's EventsExecutor passes such a callback one argument, the (msg, info) tuple,
    where the other executors pass two: this subscription takes either.
    """
    def both(msg, info=None):
        callback(*intra.message_and_info(msg, info))
    sub = _subscribe(functools.partial(Node.create_subscription, node), node, msg_type, topic,
                     both, qos, raw=raw, with_info=True, event_callbacks=event_callbacks,
                     background=background)
    sub._callback_type = sub.CallbackType.WithMessageInfo   # noqa: SLF001 -- see the doc
    return sub


def spin_once(executor, timeout_sec: float) -> None:
    """One turn of a node's loop: the queued intra-process deliveries (cr_common.intra), then
    one callback of ``executor``, waiting at most ``timeout_sec`` for one if none are queued.
    """
    executor.spin_once(timeout_sec=0.0 if intra.drain() else timeout_sec)


class _Profile:
    """cProfile of the spin when ``CR_PROFILE`` names a folder (module doc)."""

    def __init__(self):
        self.folder = os.environ.get('CR_PROFILE', '')
        self.profile = None
        if self.folder:
            import cProfile
            self.profile = cProfile.Profile()

    def __enter__(self):
        if self.profile is not None:
            self.profile.enable()
        return self

    def __exit__(self, *exc):
        if self.profile is not None:
            self.profile.disable()

    def dump(self, nodes: Sequence[Node]) -> None:
        if self.profile is None or not nodes:
            return
        os.makedirs(self.folder, exist_ok=True)
        name = ('container' if len(nodes) > 1
                else nodes[0].get_fully_qualified_name().strip('/').replace('/', '_'))
        self.profile.dump_stats(os.path.join(self.folder, f'{name}.{os.getpid()}.prof'))


def run(make_node: Callable[[], Node], args=None) -> int:
    """Run one node until shutdown; see the module doc and :func:`run_nodes`."""
    return run_nodes(lambda nodes: nodes.append(make_node()), args)


def real_time() -> None:
    """SCHED_FIFO for this thread, the one that spins the nodes, at the priority of
    ``$CR_RT_PRIORITY`` (cr_common.processes.RT_PRIORITY_ENV; none: nothing changes), once
    the nodes are made.

    Only this thread, and only now: the middleware's threads, made with the nodes, keep the
    normal scheduler. With the whole process under SCHED_FIFO from its start, a node's thread
    and Fast DDS's ``dds.asyn`` thread were seen spinning against each other at start-up (each
    at 90 % of a core, in two processes at once), starving every other process of the graph,
    which then never started (2 starts of separate processes in 13, docs/results.md).
    """
    priority = os.environ.get(RT_PRIORITY_ENV, '')
    if priority:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))


def run_nodes(make_nodes: Callable[[list], None], args=None) -> int:
    """Run the nodes ``make_nodes(nodes)`` creates (appending each to ``nodes``, so that those
    made before one that fails are shut down too), in one executor, until shutdown; see the module
    doc. Ends the process with the exit code (an exception from ``make_nodes`` other than
    ParameterError propagates instead). Several nodes are one composed process
    (cr_bringup.container): the first node that sets ``done`` ends them all; each node's
    ``on_shutdown`` runs in the order the nodes were made; the exit code is the first
    non-zero ``exit_code`` among them (0 if none).

    SIGINT and SIGTERM end the loop (within 0.1 s) while the ROS context is still valid, so
    ``on_shutdown`` may still publish. The stop is never cut short by the signals that follow:
    under ``ros2 launch`` a Ctrl-C reaches a node twice (from the terminal and from launch),
    and launch or a ProcessGroup escalate to SIGTERM while a node (the recorder closing its bag)
    may still be writing. Only a third SIGINT, a user who insists, ends the process at once
    (exit code 130). From the first signal on, a SIGTERM also dumps every thread's stack to
    stderr, so that a stop that hangs says where. The handlers stay until the process ends,
    so that a late copy of the Ctrl-C finds them.
    """
    stop = []

    def on_signal(signum, frame):
        stop.append(signum)
        if stop.count(signal.SIGINT) >= 3:
            sys.stderr.flush()
            os._exit(128 + signal.SIGINT)
        if len(stop) == 1:
            faulthandler.register(signal.SIGTERM, all_threads=True, chain=True)

    def handle_signals():
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, on_signal)
        if stop:
            faulthandler.register(signal.SIGTERM, all_threads=True, chain=True)

    handle_signals()
    try:
        executor_kind()
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as err:  # noqa: BLE001 -- e.g. an unparsable -p rule: one line, no traceback
        print(f'[FATAL] cannot start: {err}; a string parameter holding YAML or JSON must be '
              "quoted: -p name:=\"'...'\"", file=sys.stderr)
        return 2
    nodes: list = []
    executor = None
    code = 0
    profile = _Profile()
    try:
        make_nodes(nodes)
        executor = make_executor(nodes=nodes)
        handle_signals()     # the EventsExecutor takes SIGINT and SIGTERM for itself
        for node in nodes:
            executor.add_node(node)
        real_time()
        with profile:
            while rclpy.ok() and not stop and not any(getattr(n, 'done', False) for n in nodes):
                spin_once(executor, 0.1)
        code = next((c for c in (getattr(n, 'exit_code', 0) for n in nodes) if c), 0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterError as err:
        print(f'[FATAL] invalid {err}', file=sys.stderr)
        code = 2
    finally:
        profile.dump(nodes)
        global _acks_deadline
        _acks_deadline = time.monotonic() + FINAL_ACKS_WAIT     # one wait for all the nodes
        for node in nodes:
            on_shutdown = getattr(node, 'on_shutdown', None)
            if on_shutdown is not None and rclpy.ok():
                intra.drain()        # what the nodes before it sent, for the recorder's last
                on_shutdown()
            for timer in list(node.timers):
                timer.cancel()       # a node stopped sends nothing more: a composed process's
                # recorder, draining last, spins every node's timers (diagnostics, /clock)
        delivery = intra.active()
        if delivery is not None:
            print(f'intra-process: {delivery.delivered} messages handed over directly, '
                  f'{delivery.published} of them also to the middleware (a reader outside)',
                  file=sys.stderr, flush=True)
        # what the node holds is flushed: should the middleware's teardown hang (seen, rarely,
        # when a whole graph stops at once, inside Node.destroy_node with the GIL held), end the
        # process with its code anyway, every thread's stack on stderr first (where it hung).
        # The exit comes from a POSIX timer's own thread (exit_later), which needs no GIL.
        faulthandler.dump_traceback_later(TEARDOWN_TIMEOUT, exit=False)
        guard = None
        try:
            exit_later(TEARDOWN_TIMEOUT + 0.5, code)
        except OSError:       # no POSIX timers: a Python timer (not if the GIL is held)
            guard = threading.Timer(TEARDOWN_TIMEOUT + 0.5,
                                    lambda: (sys.stderr.flush(), os._exit(code)))
            guard.daemon = True
            guard.start()
        if executor is not None:
            executor.shutdown()
            executor = None      # an EventsExecutor gone resets SIGINT, SIGTERM to the default
            handle_signals()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
        if guard is not None:
            guard.cancel()
        faulthandler.cancel_dump_traceback_later()
    # Everything is flushed and closed: end here. The interpreter's own teardown (numba, numpy,
    # OpenCV, the middleware's objects) takes seconds on a loaded machine, longer than the 5 s
    # ros2 launch grants between SIGINT and SIGTERM, and it runs with the default handlers.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
