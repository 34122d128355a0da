"""The IR channel of the ir_link tests: the two links' parameters, and the test's node that
relays /cr1/ir/tx -> /cr2/ir/rx and back (or drops frames), publishes the learners'
decisions and reads both MatingResults, the links' IrStatus and /diagnostics.

Before a test sends anything once, :meth:`Channel.handshake` makes sure that it arrives: DDS
matching is not symmetric (a publisher may count a subscription that has not matched it yet,
and a volatile reader drops what a writer it has not matched sends), so each link must answer
a probe on every topic the test writes to it, from its own side, before the test goes on.
"""
import json
import time

from builtin_interfaces.msg import Time
from cr_interfaces.msg import Decision, IrFrame, IrStatus, MatingResult
from diagnostic_msgs.msg import DiagnosticArray
from publisher_process import PublisherProcess
from rclpy.node import Node
from std_msgs.msg import Header

PAYLOADS = {'/cr1': {'alpha': 0.125, 'role': 'sender'},
            '/cr2': {'alpha': 0.25, 'role': 'receiver'}}
STAMP = Time(sec=42, nanosec=200_000_000)
STAMP_NS = 42_200_000_000
NODES = ('/cr1/ir_link', '/cr2/ir_link')
DISCOVERY_S = 30.0
KEY = bytes(range(7, 39))                   # the experiment's key (32 bytes)
OTHER_KEY = bytes(range(200, 232))          # one a forger guessed
MAX_U32 = 2**32 - 1
#: A probe frame (:meth:`Channel.handshake`) comes from this id, which no robot has; its MAC
#: is all zeros, and it is refused as forged.
PROBE_FROM = 0
PROBE_REJECT = 'frames_rejected_forged'


def compact(value) -> bytes:
    return json.dumps(value, separators=(',', ':')).encode()


def start_pair(group, tmp_path, **params):
    """Sender /cr1 (id 1) and receiver /cr2 (id 2), configured by a parameter file (with the
    key ``KEY`` unless ``auth_key`` is given); the file's path.
    """
    params.setdefault('auth_key', KEY.hex())
    config = {}
    for ns, robot_id, partner_id, role in (('/cr1', 1, 2, 'sender'), ('/cr2', 2, 1, 'receiver')):
        config[f'{ns}/ir_link'] = {'ros__parameters': dict(
            robot_id=robot_id, partner_id=partner_id, role=role,
            payload=json.dumps(PAYLOADS[ns], indent=1), **params)}
    path = tmp_path / 'ir_link.yaml'
    path.write_text(json.dumps(config))  # JSON is YAML
    for ns in ('/cr1', '/cr2'):
        start_link(group, ns, path)
    return path


def start_link(group, ns, path):
    group.start(ns, 'cr_ir_link', 'ir_link',
                ['--ros-args', '-r', f'__ns:={ns}', '--params-file', str(path)])


def to_the_other(source, msg, namespaces):
    """The mating task's channel: what one robot emits reaches the other."""
    return [ns for ns in namespaces if ns != source]


class Channel(Node):
    """The IR channel between the robots of ``namespaces`` (the two of the mating task by
    default), their learners and an observer. ``route(source, msg, namespaces)``: the
    namespaces that hear a frame emitted in ``source``.

    ``remote``: its publishers (and those of ``extra``: (type, topic), in :attr:`extra`) live
    in a :class:`PublisherProcess`, for a test that kills a link (:meth:`end_publishers`).
    """

    def __init__(self, drop=lambda source, msg: False, remote: bool = False, extra=(),
                 namespaces=('/cr1', '/cr2'), route=to_the_other):
        super().__init__('ir_channel')
        self.drop, self.route, self.namespaces = drop, route, tuple(namespaces)
        n = len(self.namespaces)
        self.frames = {ns: [] for ns in self.namespaces}    # what each robot transmitted
        self.results = {ns: [] for ns in self.namespaces}
        self.diagnostics = {}                     # status name -> last DiagnosticStatus
        self.diagnostic_stamps = {}
        specs = [*((IrFrame, f'{ns}/ir/rx') for ns in self.namespaces),
                 *((Decision, f'{ns}/learner/decision') for ns in self.namespaces), *extra]
        self.remote = PublisherProcess(specs, 'ir_channel_writers', depth=10) if remote else None
        publishers = self.remote.publishers if remote else [
            self.create_publisher(t, topic, 10) for t, topic in specs]
        self.extra = publishers[2 * n:]
        self.rx = dict(zip(self.namespaces, publishers[:n]))
        self.tx = [self.create_subscription(IrFrame, f'{ns}/ir/tx',
                                            lambda m, ns=ns: self._relay(ns, m), 10)
                   for ns in self.namespaces]
        self.result_subs = [self.create_subscription(
            MatingResult, f'{ns}/mating_result', lambda m, ns=ns: self.results[ns].append(m), 10)
            for ns in self.namespaces]
        #: each link's decisions: the sender learner's (``decision``), and the others' for
        #: the handshake's probes (and a colony's attempts)
        self.decisions = dict(zip(self.namespaces, publishers[n:2 * n]))
        self.decision = self.decisions[self.namespaces[0]]
        self.probes_sent = 0
        self.statuses = {ns: [] for ns in self.namespaces}
        self.status_subs = [self.create_subscription(
            IrStatus, f'{ns}/ir/status', lambda m, ns=ns: self.statuses[ns].append(m), 10)
            for ns in self.namespaces]
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)

    def _relay(self, source, msg):
        self.frames[source].append(msg)
        if not self.drop(source, msg):
            for ns in self.route(source, msg, self.namespaces):
                self.rx[ns].publish(msg)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            self.diagnostics[status.name] = status
            self.diagnostic_stamps[status.name] = msg.header.stamp

    def end_publishers(self) -> None:
        """End the publisher process, if any."""
        if self.remote is not None:
            self.remote.close()

    def counters(self, node_name):
        status = self.diagnostics.get(node_name)
        return {} if status is None else {kv.key: int(kv.value) for kv in status.values}

    def connected(self):
        publishers = [*self.rx.values(), *self.decisions.values()]
        subscriptions = [*self.tx, *self.result_subs]
        return (all(p.get_subscription_count() >= 1 for p in publishers)
                and all(s.get_publisher_count() >= 1 for s in subscriptions)
                and all(f'{ns}/ir_link' in self.diagnostics for ns in self.namespaces))

    def handshake(self, spin_until, extra=(), namespaces=None):
        """Once :meth:`connected`: every link in ``namespaces`` (default: every one of the
        channel) has matched, from its own side,
        each publisher that writes to it here (this channel's decisions and ir/rx, and
        ``extra``: (namespace, publisher, 'decision' | 'frame')), and its ir/status publisher
        has matched this channel's subscription. Each publisher sends a probe again every
        0.1 s until the link's IrStatus for one of them came.

        A decision probe is a decision without an attempt stamped a few ns after 0 (the link
        answers it with a status only; never send one to a link that has handled a real
        decision: it would be stale). A frame probe has a MAC of zeros: the link refuses it
        as forged and answers with a status (:meth:`probes_answered` counts them; frames are
        probed after the decisions, so that the status of every probe the link handles
        reaches this channel). The readers of ir/tx and mating_result
        were announced before the one of ir/status: a link that matched the latter (its
        status came) has matched those too, as DDS discovery is reliable and in order.
        """
        spin_until(self.connected, DISCOVERY_S, 'discovery')
        namespaces = self.namespaces if namespaces is None else namespaces
        writers = [(ns, self.decisions[ns], 'decision') for ns in namespaces]
        writers += [(ns, self.rx[ns], 'frame') for ns in namespaces]
        writers += [w for w in extra if w[0] in namespaces]
        for kind in ('decision', 'frame'):
            pending = {i: set() for i, w in enumerate(writers) if w[2] == kind}
            deadline = time.monotonic() + DISCOVERY_S
            while pending:
                for i, sent in pending.items():
                    ns, publisher, _ = writers[i]
                    self.probes_sent += 1
                    sent.add(self.probes_sent)
                    if kind == 'decision':
                        publisher.publish(Decision(
                            header=Header(stamp=Time(nanosec=self.probes_sent),
                                          frame_id=f'{ns[1:]}/camera'),
                            attempt=False, action=0, option=Decision.NO_OPTION))
                    else:
                        msg = IrFrame(from_id=PROBE_FROM, to_id=int(ns[-1]),
                                      sequence=self.probes_sent, kind=IrFrame.REQUEST)
                        publisher.publish(msg)
                end = time.monotonic() + 0.1
                spin_until(lambda: time.monotonic() > end, 1.0, 'the probes')
                for i in list(pending):
                    if any(self._answers(writers[i][0], m, kind, pending[i])
                           for m in self.statuses[writers[i][0]]):
                        del pending[i]
                assert time.monotonic() < deadline, (
                    f'no {kind} probe answered by the links of {[writers[i] for i in pending]}')

    @staticmethod
    def _answers(ns, status, kind, sent) -> bool:
        if kind == 'decision':
            return (status.input == IrStatus.DECISION and status.header.stamp.sec == 0
                    and status.header.stamp.nanosec in sent)
        return (status.input == IrStatus.FRAME and status.rx_from == PROBE_FROM
                and status.rx_sequence in sent)

    def probes_answered(self, ns) -> int:
        """The frame probes the link in ``ns`` (its current process) refused as forged."""
        epoch = self.counters(f'{ns}/ir_link').get('epoch')
        return sum(1 for m in self.statuses[ns] if m.input == IrStatus.FRAME
                   and m.rx_from == PROBE_FROM and m.epoch == epoch)

    def with_probes(self, ns, rejected: dict) -> dict:
        """``rejected`` (frames_rejected_<why> -> count) plus the handshake's frame probes
        to the link in ``ns``: what its counters must say.
        """
        n = self.probes_answered(ns) + rejected.get(PROBE_REJECT, 0)
        return {**rejected, PROBE_REJECT: n} if n else dict(rejected)

    def attempt(self, stamp=STAMP, attempt=True, ns='/cr1'):
        header = Header(stamp=stamp, frame_id=f'{ns[1:]}/camera')
        self.decisions[ns].publish(Decision(header=header, attempt=attempt, action=0,
                                            option=Decision.NO_OPTION))

    def endpoints(self, ns):
        """Per topic of the ir_link in ``ns``, the gids of its DDS readers or writers."""
        found = {t: self.get_subscriptions_info_by_topic(f'{ns}/{t}')
                 for t in ('ir/rx', 'learner/decision')}
        found.update({t: self.get_publishers_info_by_topic(f'{ns}/{t}')
                      for t in ('ir/tx', 'ir/status', 'mating_result')})
        return {t: {bytes(e.endpoint_gid) for e in infos if e.node_name == 'ir_link'}
                for t, infos in found.items()}


def assert_clean_exit(group):
    codes = group.stop()
    for name, code in codes.items():
        log = group.log_path(name).read_text()
        assert code == 0, (name, code, log)
        assert 'Traceback' not in log, log
