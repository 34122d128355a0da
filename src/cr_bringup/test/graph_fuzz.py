"""Generated input for every topic a node of the graph subscribes to, and the injector that
publishes it into a running graph: the graph's fuzz test and the fuzz campaign
(``scripts/fuzz_graph.py``) share them. Test tooling: it lives with the tests and installs
nothing users run.

:func:`message_specs` is a hypothesis strategy of ``(topic, spec)``: for each subscribed topic
(:data:`TARGETS`), a message of its type whose every field is drawn from the values that
break things (NaN, infinities, 1e308, the bounds of the wire type, an empty or another robot's
frame) mixed with plausible ones. Fields are found from the message type itself, so the
strategies follow the interface definitions. A stamp is drawn relative to the graph's clock
(the step in progress, one step ahead or behind, 1e6 s ahead) or absolute, a trial number
relative to the simulator's trial in progress, both resolved when the message is published
(:meth:`Injector.publish`), so that generated input reaches the nodes' checks instead of
their stale filters. Half the messages are plausible ones (the values a node of the graph
would send) with one or two fields replaced by any value of their type; images come whole (a
size, a row step and data that agree, or not) as well as field by field.

:func:`must_reject` says, with the same checks the nodes run (``cr_common.validate``), which
node must count a published message as rejected whatever the state of the graph (stamp
windows aside); :meth:`Injector.required` sums that up per node: what the fuzz test checks on
``/diagnostics``.

:meth:`Injector.handshake` comes first: DDS matching is not symmetric. A publisher may count a
subscription (``get_subscription_count``) before that subscription has matched the publisher,
and a volatile reader drops what it gets from a writer it has not matched yet, so a message
published once at that moment never reaches the node (the cause of a flaky fuzz test: a single
wheel command of 1e9 m/s was never counted). The handshake publishes, on each topic, a message
its subscribers must refuse, again until every one of them has counted it; after that every
message is delivered (reliable, ``STEP_QUEUE`` deep), and the counts the test checks are taken
from the baseline it leaves.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
import re
import time
from typing import Optional


from cr_common import validate as v
from cr_common.node import LATCHED, ns_stamp, STEP_QUEUE
from cr_common.robots import NAMESPACES, STEP_NS
from cr_sim.config import defaults
from hypothesis import strategies as st
from rclpy.qos import QoSProfile

SEC = 1_000_000_000

#: Per robot namespace: the topics its nodes subscribe to, their type and the subscriber.
ROBOT_TARGETS = (
    ('camera/image_raw', 'sensor_msgs.msg.Image', 'vision'),
    ('camera/camera_info', 'sensor_msgs.msg.CameraInfo', 'vision'),
    ('vision/state', 'cr_interfaces.msg.VisualState', 'learner'),
    ('mating_result', 'cr_interfaces.msg.MatingResult', 'learner'),
    ('learner/decision', 'cr_interfaces.msg.Decision', 'wheels'),   # and the ir_link
    ('ir/rx', 'cr_interfaces.msg.IrFrame', 'ir_link'),
    ('cmd_vel', 'geometry_msgs.msg.TwistStamped', 'simulator'),
    ('ir/tx', 'cr_interfaces.msg.IrFrame', 'simulator'),
    ('ir/status', 'cr_interfaces.msg.IrStatus', 'simulator'),
    ('learner/trial', 'cr_interfaces.msg.TrialBooks', 'simulator'),
)
#: Topics of the root namespace: the trial events (the learners) and the clock (every node
#: on sim time).
GLOBAL_TARGETS = (('/trial_event', 'cr_interfaces.msg.TrialEvent', 'learner'),
                  ('/clock', 'rosgraph_msgs.msg.Clock', ''))
#: (topic, type, fully qualified subscriber) of every input; '' = no one node.
TARGETS = tuple((f'{ns}/{t}', ty, f'{ns}/{node}' if node != 'simulator' else '/simulator')
                for ns in NAMESPACES for t, ty, node in ROBOT_TARGETS) + tuple(
    (t, ty, '') for t, ty, _ in GLOBAL_TARGETS)
#: The nodes of each robot (all on the graph's clock).
ROBOT_NODES = ('vision', 'learner', 'wheels', 'ir_link')
#: Topics whose subscriptions keep one message (a burst may replace one unseen).
LATCHED_TOPICS = {f'{ns}/learner/trial' for ns in NAMESPACES}
#: Topics the nodes take best effort, keeping one message (rclpy's time source: /clock): the
#: simulator's next clock may replace every forged one unseen, the faster the more often (a
#: composed graph, thousands of steps a second). Their refusals are never required here;
#: test_fuzz_graph's forged clocks are sent until every node has counted one.
BEST_EFFORT_TOPICS = {'/clock'}

#: The graph's bound of a wheel command (the default configuration's).
MAX_WHEEL_SPEED = defaults()['world.max_wheel_speed']
WHEEL_BASE = defaults()['world.wheel_base']
FRAMES = ('cr1/camera', 'cr2/camera', '', 'map', 'cr1/camera ', 'ÿ' * 3)


def import_type(name: str):
    """The message class of 'package.msg.Type'."""
    module, _, cls = name.rpartition('.')
    return getattr(__import__(module, fromlist=[cls]), cls)


# -- values -------------------------------------------------------------------------------------
_INT_RANGES = {'uint8': (0, 255), 'byte': (0, 255), 'char': (0, 255), 'int8': (-128, 127),
               'uint16': (0, 2**16 - 1), 'int16': (-2**15, 2**15 - 1),
               'uint32': (0, 2**32 - 1), 'int32': (-2**31, 2**31 - 1),
               'uint64': (0, 2**64 - 1), 'int64': (-2**63, 2**63 - 1)}
_SPECIAL_FLOATS = (math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, -0.0, 0.5, 1.0, -1.0,
                   5e-324, 2.0, 0.2)


def _integers(lo: int, hi: int):
    edges = sorted(x for x in {lo, hi, -1, 0, 1, 2, 3, 9, 11} if lo <= x <= hi)
    return st.one_of(st.sampled_from(edges), st.integers(lo, hi))


_floats = st.one_of(st.sampled_from(_SPECIAL_FLOATS), st.floats(-2.0, 2.0),
                    st.floats(allow_nan=True, allow_infinity=True))


@dataclass(frozen=True)
class Stamp:
    """A stamp to resolve at publication: ``offset`` ns from the graph's clock (relative) or
    the absolute ``sec``, ``nanosec`` (which may be malformed).
    """

    relative: bool
    offset: int = 0
    sec: int = 0
    nanosec: int = 0

    def resolve(self, now_ns: int):
        from builtin_interfaces.msg import Time
        if self.relative:
            return ns_stamp(max(0, now_ns + self.offset))
        return Time(sec=self.sec, nanosec=self.nanosec)


@dataclass(frozen=True)
class Trial:
    """A trial number to resolve at publication: the simulator's trial in progress plus
    ``offset``.
    """

    offset: int

    def resolve(self, trial: int) -> int:
        return max(0, trial + self.offset)


_now = st.sampled_from([Stamp(True, 0), Stamp(True, 0), Stamp(True, 0), Stamp(True, STEP_NS),
                        Stamp(True, -STEP_NS)])
_stamps = st.one_of(
    st.sampled_from([Stamp(True, 0), Stamp(True, 0), Stamp(True, 0), Stamp(True, STEP_NS),
                     Stamp(True, -STEP_NS), Stamp(True, 10**6 * SEC), Stamp(True, 5 * SEC)]),
    st.builds(Stamp, st.just(False), st.just(0), _integers(-2**31, 2**31 - 1),
              _integers(0, 2**32 - 1)))


def _field(type_name: str, name: str):
    """A strategy for one field of a message (a plain value, a Stamp, or a nested spec)."""
    m = re.fullmatch(r'sequence<(.+?)(?:, ?(\d+))?>', type_name)
    if m:
        inner, bound = m.group(1), int(m.group(2) or 16)
        if inner in ('uint8', 'byte', 'char'):
            return st.binary(max_size=min(bound, 64))
        return st.lists(_field(inner, name), max_size=min(bound, 16))
    m = re.fullmatch(r'(.+)\[(\d+)\]', type_name)
    if m:
        n = int(m.group(2))
        return st.lists(_field(m.group(1), name), min_size=n, max_size=n)
    if type_name in _INT_RANGES:
        return _integers(*_INT_RANGES[type_name])
    if type_name in ('double', 'float', 'float64', 'float32'):
        return _floats
    if type_name == 'boolean':
        return st.booleans()
    if type_name == 'string' or type_name.startswith('string<'):
        return st.sampled_from(FRAMES) if name == 'frame_id' else st.text(max_size=24)
    if type_name == 'builtin_interfaces/Time':
        return _stamps
    return fields_of(type_name.replace('/', '.msg.'))


@st.composite
def _fields(draw, type_name: str):
    cls = import_type(type_name)
    return (type_name, {name: draw(_field(t, name))
                        for name, t in cls.get_fields_and_field_types().items()})


def fields_of(type_name: str):
    """A spec of a message of ``type_name``: every field generated."""
    return _fields(type_name)


@st.composite
def _whole_image(draw, frame: str):
    """An Image whose size, step and data agree (or disagree by a little), mostly rgb8 of
    the robot's camera frame, any content.
    """
    h = draw(st.sampled_from([1, 2, 120, 120, 1025]) | st.integers(1, 130))
    w = draw(st.sampled_from([1, 160, 160, 1025]) | st.integers(1, 170))
    pad = draw(st.sampled_from([0, 0, 0, 1, 4, -1]))
    step = max(0, 3 * w + pad)
    short = draw(st.sampled_from([0, 0, 0, 1, -1]))
    return ('sensor_msgs.msg.Image', {
        'header': ('std_msgs.msg.Header', {'stamp': draw(_now | _stamps),
                                           'frame_id': draw(st.sampled_from([frame] * 4
                                                                            + list(FRAMES)))}),
        'height': h, 'width': w, 'step': step,
        'encoding': draw(st.sampled_from(['rgb8', 'rgb8', 'rgb8', 'bgr8', 'mono8', ''])),
        'is_bigendian': draw(st.integers(0, 255)),
        'data': ('fill', max(0, h * step - short), draw(st.integers(0, 255)))})


def _plausible(type_name: str, frame: str) -> dict:
    """Strategies of the fields of a message as a node of the graph would send it."""
    unit, small = st.floats(0.0, 1.0), st.integers(0, 20)
    header = st.builds(lambda stamp: ('std_msgs.msg.Header', {'stamp': stamp, 'frame_id': frame}),
                       _now)
    kinds = st.sampled_from([1, 2, 3])
    tx = st.lists(st.tuples(small, kinds), max_size=2)
    return {
        'cr_interfaces.msg.VisualState': {
            'header': header, 'feature': st.sampled_from([0, 1, 2]), 'angle': unit,
            'size': unit, 'bearing': st.floats(-1.5, 1.5), 'area': st.floats(0.0, 5000.0)},
        'cr_interfaces.msg.MatingResult': {
            'header': header, 'sequence': small, 'success': st.booleans(),
            'partner_id': st.sampled_from([1, 2]), 'partner_payload': st.just(b'{}'),
            'reason': st.sampled_from(['', 'timeout'])},
        'cr_interfaces.msg.Decision': {
            'header': header, 'trial': small, 'step': st.integers(0, 10**4),
            'action': st.integers(0, 8), 'option': st.sampled_from([-1, 9, 10, 11]),
            'searching': st.just(False), 'learning': st.booleans(), 'attempt': st.booleans(),
            'beta': st.floats(0.0, 100.0), 'q_values': st.lists(st.floats(-2.0, 2.0),
                                                                min_size=12, max_size=12),
            'td_error': st.floats(-1.0, 1.0), 'reward': st.sampled_from([0.0, -1.0])},
        'geometry_msgs.msg.TwistStamped': {
            'header': header, 'twist': st.builds(lambda x, z: ('geometry_msgs.msg.Twist', {
                'linear': ('geometry_msgs.msg.Vector3', {'x': x}),
                'angular': ('geometry_msgs.msg.Vector3', {'z': z})}),
                st.floats(-0.1, 0.1), st.floats(-1.0, 1.0))},
        'sensor_msgs.msg.CameraInfo': {
            'header': header, 'width': st.just(160), 'height': st.just(120),
            'k': st.builds(lambda f: [f, 0.0, 79.5, 0.0, f, 59.5, 0.0, 0.0, 1.0],
                           st.floats(1.0, 500.0))},
        'cr_interfaces.msg.IrStatus': {
            'header': header, 'input': st.sampled_from([1, 2, 3]), 'rx_kind': kinds,
            'rx_from': st.sampled_from([1, 2]), 'rx_sequence': small, 'matings': small,
            'frames_sent': small, 'frames_received': small, 'pending': st.booleans(),
            ('tx_sequences', 'tx_kinds'): tx.map(lambda t: ([s for s, _ in t],
                                                            [k for _, k in t]))},
        'cr_interfaces.msg.IrFrame': {
            'header': header, 'from_id': st.sampled_from([1, 2]),
            'to_id': st.sampled_from([1, 2]), 'sequence': small, 'kind': kinds,
            'payload': st.just(b'{}')},
        'cr_interfaces.msg.TrialBooks': {
            'header': header, ('trial', 'next_trial'): st.sampled_from(
                [-1, 0, 0, 1, 2]).map(lambda k: (Trial(k - 1), Trial(k))),
            'mated': st.booleans(), 'reward': st.sampled_from([0.0, 1.0, -1.0, -3.0]),
            'losses': small, 'learning_steps': small, 'search_steps': small,
            'attempts': small},
        'cr_interfaces.msg.TrialEvent': {
            'header': header, 'kind': st.sampled_from([1, 2]),
            'trial': st.sampled_from([-1, 0, 0, 1, 2]).map(Trial), 'steps': small,
            'truncated': st.booleans()},
        'rosgraph_msgs.msg.Clock': {'clock': _stamps},
    }.get(type_name, {})


@st.composite
def _mutated(draw, type_name: str, frame: str):
    """A plausible message with up to two fields replaced by any value of their type."""
    cls = import_type(type_name)
    types = cls.get_fields_and_field_types()
    plausible = _plausible(type_name, frame)
    fields = {}
    for names, strategy in plausible.items():
        value = draw(strategy)
        if isinstance(names, tuple):
            fields.update(zip(names, value))
        else:
            fields[names] = value
    for name, t in types.items():
        if name not in fields:
            fields[name] = draw(_field(t, name))
    for name in draw(st.lists(st.sampled_from(sorted(types)), max_size=2, unique=True)):
        fields[name] = draw(_field(types[name], name))
    return (type_name, fields)


def message_specs():
    """(topic, spec) of any subscribed topic (module doc)."""
    per_topic = []
    for topic, type_name, _ in TARGETS:
        ns = topic[1:].partition('/')[0]
        frame = '' if ns not in ('cr1', 'cr2') else (
            f'{ns}/base_link' if topic.endswith('/cmd_vel') else f'{ns}/camera')
        spec = st.one_of(fields_of(type_name), _mutated(type_name, frame))
        if type_name == 'sensor_msgs.msg.Image':
            spec = st.one_of(spec, _whole_image(frame))
        per_topic.append(st.tuples(st.just(topic), spec))
    return st.one_of(per_topic)


def materialize(spec, now_ns: int, trial: int = 0):
    """The ROS message of a spec, stamps resolved against ``now_ns`` and trial numbers
    against ``trial``.
    """
    if isinstance(spec, Stamp):
        return spec.resolve(now_ns)
    if isinstance(spec, Trial):
        return spec.resolve(trial)
    if isinstance(spec, tuple) and len(spec) == 3 and spec[0] == 'fill':
        return bytes([spec[2]]) * spec[1]
    if isinstance(spec, tuple) and len(spec) == 2 and isinstance(spec[1], dict):
        cls = import_type(spec[0])
        msg = cls()
        for name, value in spec[1].items():
            setattr(msg, name, materialize(value, now_ns, trial))
        return msg
    if isinstance(spec, list):
        return [materialize(x, now_ns, trial) for x in spec]
    return spec


# -- what must be rejected ----------------------------------------------------------------------
def _malformed(stamp) -> bool:
    return v.validate_stamp(stamp, 2**62) == 'stamp'


def must_reject(topic: str, msg) -> Optional[str]:
    """The node that must count ``msg`` on ``topic`` as rejected whatever the graph's state
    (its stale filters and clock aside), or None; 'learners', 'robots' (every robot node) and
    '<ns>/decision' (the wheels and the IR link of ``ns``) stand for several.
    """
    ns, _, rel = topic[1:].partition('/')
    ns = f'/{ns}'
    camera = f'{ns.strip("/")}/camera'
    if rel == 'camera/image_raw':
        bad = (v.validate_frame(msg.header, camera) or v.validate_image(msg, 1 << 20)
               or _malformed(msg.header.stamp))
        return f'{ns}/vision' if bad else None
    if rel == 'vision/state':
        bad = (v.validate_visual_state(msg) or v.validate_frame(msg.header, camera)
               or _malformed(msg.header.stamp))
        return f'{ns}/learner' if bad else None
    if rel == 'mating_result':
        return f'{ns}/learner' if _malformed(msg.header.stamp) else None
    if rel == 'learner/decision':
        bad = (v.validate_decision(msg) or v.validate_frame(msg.header, camera)
               or _malformed(msg.header.stamp))
        return f'{ns}/decision' if bad else None    # the wheels and the IR link
    if rel == 'ir/rx':
        return f'{ns}/ir_link'        # no frame made up here carries a valid check value
    if rel == 'camera/camera_info':     # its size against the images': over-counted at most
        bad = v.validate_frame(msg.header, camera) or v.validate_camera_info(msg, msg.width,
                                                                             msg.height)
        return f'{ns}/vision' if bad else None
    if rel == 'cmd_vel':
        bad = (v.validate_twist(msg, MAX_WHEEL_SPEED, WHEEL_BASE)
               or v.validate_frame(msg.header, f'{ns.strip("/")}/base_link'))
        return '/simulator' if bad else None
    if rel == 'ir/status':
        return '/simulator' if v.validate_ir_status(msg) else None
    if rel == 'learner/trial':
        bad = msg.trial < -1 or (msg.trial != -1 and msg.next_trial != msg.trial + 1) or not (
            math.isfinite(msg.reward) and abs(msg.reward) <= v.VALUE_LIMIT)
        return '/simulator' if bad else None
    if topic == '/trial_event':
        return 'learners' if msg.kind not in (1, 2) or _malformed(msg.header.stamp) else None
    if topic == '/clock':
        return 'robots' if v.validate_clock(msg) else None     # every node on sim time
    return None


def probe(topic: str, now_ns: int):
    """A message on ``topic`` that its subscribers must refuse (:func:`must_reject`) and that
    changes nothing: another frame, a malformed stamp, an unknown kind; None for a topic that
    no node must refuse anything of (the IR channel's input) or that is best effort (/clock).
    """
    from builtin_interfaces.msg import Time
    from std_msgs.msg import Header
    header = Header(stamp=ns_stamp(now_ns), frame_id='fuzz/probe')
    rel = topic[1:].partition('/')[2]
    cls = {t: ty for t, ty, _ in TARGETS}[topic]
    msg = import_type(cls)()
    if hasattr(msg, 'header'):
        msg.header = header
    if rel == 'vision/state':
        msg.feature, msg.angle, msg.size, msg.bearing, msg.area = 2, 0.5, 0.5, 0.0, 100.0
    elif rel == 'mating_result':
        msg.header.stamp = Time(sec=0, nanosec=1_500_000_000)        # malformed
    elif rel == 'ir/status':
        msg.input = 0                                                  # unknown
    elif rel == 'learner/trial':
        msg.trial, msg.next_trial, msg.reward = -1, 0, math.nan
    elif topic == '/trial_event':
        msg.kind = 0
    elif rel == 'ir/tx' or topic == '/clock':
        return None
    assert must_reject(topic, msg) is not None, topic
    return msg


def rejected_total(values: dict) -> int:
    """The sum of a node's counters of refused input (its /diagnostics values)."""
    return sum(int(x) for k, x in values.items()
               if k.startswith(('rejected', 'frames_rejected')))


class Injector:
    """Publishers on every topic of :data:`TARGETS` from ``node`` (an rclpy node), stamps
    resolved against the graph's time as the node last heard it: the stamp of the robots'
    poses, which only the simulator publishes (not /clock, which the injector forges too: one
    forged /clock of 2**31 s would make every later stamp one from the future).
    """

    def __init__(self, node):
        from geometry_msgs.msg import PoseStamped
        self.node = node
        self.now_ns = 0
        self.trial = 0            #: the simulator's trial in progress, as the caller knows it
        self.sent: dict[str, int] = {topic: 0 for topic, _, _ in TARGETS}
        #: messages each node must reject, by (node, topic)
        self.expected: dict[tuple[str, str], int] = {}
        self.publishers = {}
        #: per node, its count of refusals when the handshake ended (:meth:`handshake`)
        self.baseline: dict[str, int] = {}
        for topic, type_name, _ in TARGETS:
            qos = LATCHED if topic in LATCHED_TOPICS else QoSProfile(depth=STEP_QUEUE)
            self.publishers[topic] = node.create_publisher(import_type(type_name), topic, qos)
        for ns in NAMESPACES:
            node.create_subscription(PoseStamped, f'{ns}/pose', self._on_pose, STEP_QUEUE)

    def _on_pose(self, msg) -> None:
        self.now_ns = max(self.now_ns, v.stamp_ns(msg.header.stamp))

    def matched(self) -> bool:
        """Every publisher but /clock's has matched every subscriber the graph has for it (a
        topic two nodes read, a decision: the wheels and the IR link; one of them matched is
        not enough, the other would miss the first messages it must count).
        """
        me = (self.node.get_namespace().rstrip('/'), self.node.get_name())
        for topic, pub in self.publishers.items():
            if topic == '/clock':
                continue
            others = sum(1 for e in self.node.get_subscriptions_info_by_topic(topic)
                         if (e.node_namespace.rstrip('/'), e.node_name) != me)
            if others == 0 or pub.get_subscription_count() < others:
                return False
        return True

    def nodes_of(self, who: str) -> list[str]:
        """The nodes that :func:`must_reject`'s answer ``who`` stands for."""
        if who in ('learners', 'robots'):
            return [f'{ns}/{n}' for ns in NAMESPACES
                    for n in (('learner',) if who == 'learners' else ROBOT_NODES)]
        if who.endswith('/decision'):
            ns = who.rpartition('/')[0]
            return [f'{ns}/wheels', f'{ns}/ir_link']
        return [who]

    def handshake(self, run, topics=None, timeout: float = 120.0) -> None:
        """Every subscriber of ``topics`` (default: every target) has matched its publisher
        here from its own side (module doc): on each topic, a :func:`probe` again every
        0.5 s until each subscriber has counted one more refusal. A node takes one topic's
        probes at a time, so an increase of its count is that topic's. Then, once every node
        that took probes has reported the same count twice on /diagnostics, those counts are
        :attr:`baseline`: what the checks of :meth:`short` start from. ``run`` is a GraphRun.
        """
        pending = [t for t in (topics or [t for t, _, _ in TARGETS])
                   if probe(t, self.now_ns) is not None]
        nodes = {t: self.nodes_of(must_reject(t, probe(t, self.now_ns))) for t in pending}
        deadline = time.monotonic() + timeout
        touched: set[str] = set()

        def total(node: str) -> int:
            return rejected_total(run.diagnostics.get(node, {}))
        while pending:
            batch, busy = [], set()
            for t in pending:            # one topic per node at a time
                if not busy & set(nodes[t]):
                    batch.append(t)
                    busy |= set(nodes[t])
            before = {n: total(n) for n in busy}
            touched |= busy
            waiting = list(batch)
            while waiting:
                for t in waiting:
                    self.publishers[t].publish(probe(t, self.now_ns))
                _spin(run, 0.5)
                waiting = [t for t in waiting if any(total(n) <= before[n] for n in nodes[t])]
                if waiting and time.monotonic() > deadline:
                    raise AssertionError(f'the subscribers of {waiting} never counted a probe')
            pending = [t for t in pending if t not in batch]
        self.baseline = _settled(run, touched, deadline)

    def short(self, run) -> dict[str, tuple[int, int]]:
        """The nodes that counted fewer refusals since the handshake than they must:
        node -> (counted, required).
        """
        out = {}
        for node, n in self.required().items():
            counted = rejected_total(run.diagnostics.get(node, {})) - self.baseline.get(node, 0)
            if counted < n:
                out[node] = (counted, n)
        return out

    def publish(self, topic: str, spec) -> None:
        msg = materialize(spec, self.now_ns, self.trial)
        self.publishers[topic].publish(msg)
        self.sent[topic] += 1
        who = must_reject(topic, msg)
        if who is None:
            return
        for node in self.nodes_of(who):
            self.expected[node, topic] = self.expected.get((node, topic), 0) + 1

    def required(self) -> dict[str, int]:
        """Per node, the rejections it must have counted: every message it must refuse, but
        of a latched topic, whose subscription may lose a message in a burst
        (:data:`LATCHED_TOPICS`), one at least, and of a best-effort one
        (:data:`BEST_EFFORT_TOPICS`) none.
        """
        out: dict[str, int] = {}
        for (node, topic), n in self.expected.items():
            if topic in BEST_EFFORT_TOPICS:
                n = 0
            elif topic in LATCHED_TOPICS:
                n = min(n, 1)
            if n:
                out[node] = out.get(node, 0) + n
        return out


def _spin(run, seconds: float) -> None:
    """Spin the GraphRun's observer for ``seconds``."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        run.executor.spin_once(timeout_sec=0.05)


def _settled(run, nodes, deadline: float) -> dict[str, int]:
    """Each node's refusal count once two /diagnostics reports of it in a row agree."""
    seen = dict(run.diagnostics_seen)
    last: dict[str, int] = {}
    settled: dict[str, int] = {}
    while len(settled) < len(nodes):
        _spin(run, 0.1)
        for n in nodes:
            if n in settled or run.diagnostics_seen.get(n, 0) == seen.get(n, 0):
                continue
            seen[n] = run.diagnostics_seen[n]
            total = rejected_total(run.diagnostics.get(n, {}))
            if last.get(n) == total:
                settled[n] = total
            last[n] = total
        if time.monotonic() > deadline:
            raise AssertionError(f'the refusals of {sorted(set(nodes) - set(settled))} '
                                 'never settled')
    return settled
