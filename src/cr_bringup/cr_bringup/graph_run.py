"""One running node graph, watched from outside: the experiment launcher's, tests' and
benchmarks' single way to start a graph, follow its trials and stop it.

:class:`GraphRun` starts every process of a list of :class:`cr_bringup.graph.NodeSpec` (the
shared parameter file, then the run's own parameters keyed by each node's name), and owns an
rclpy node in a context of its own that follows ``/trial_event`` and ``/diagnostics``.

Supervision (``max_restarts`` > 0), as launch's ``respawn``: a node that dies is started
again, at most ``max_restarts`` times each, and the graph goes on with the trial it was in:

1. the simulator is held (``/simulator/hold``: no further step) -- unless it is the one that
   died;
2. the node is started again with ``resume:=true`` (a learner from its checkpoint, the start of
   the trial in progress; the simulator from its state file; the recorder with ``append``: the
   next file of the same bag; an ir_link alone: its new session epoch makes its partner accept
   its frames, cr_ir_link.protocol);
3. once the new process has an endpoint (of its own, not the dead one's, which DDS still lists
   for a while) on each step topic the node had -- a recorder: and it has received the
   /diagnostics of every running node, which proves they all matched it --, the simulator is
   released: the trial that was
   stopped is placed again from its start (cr_sim.sim_node), the learners back where they were
   at its START -- the trial runs as it would have, and is counted (:attr:`replaced`). A
   restarted node that is not up within ``start_again_after`` s is stopped and started once
   more (:attr:`started_again`): a new process sometimes fails to hear, or to be heard by,
   one that lives on, and another new one does not.

A node that lives on but is deaf to the simulator -- the open step sent again and again, the
other robot's vision counting each repeat and this one's none (cr_bringup.deafness) -- is
killed and goes the same way.

A node that cannot start (exit code 2: its parameters are refused), that failed for want of
disk space, or that died more than ``max_restarts`` times fails the run: :class:`NodeFailed`,
whose message names the cause (``cr_common.processes.exit_cause``).
"""
from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Callable, Optional, Sequence

from cr_bringup.container import container_arguments, node_arguments
from cr_bringup.deafness import DeafWatch
from cr_bringup.graph import default_params_file, NodeSpec, ROBOTS, step_topics
from cr_common.node import LATCHED_HISTORY
from cr_common.processes import check_rt_priority, exit_cause, ProcessGroup
from cr_interfaces.msg import TrialBooks, TrialEvent
from cr_sim.trial import TRIAL_DTYPE
from cr_study.results import trial_record
from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import SetBool
import yaml


class NodeFailed(RuntimeError):
    """A node of the graph exited while the run needed it, or did not stop cleanly.

    ``cause``: one line (``simulator exited with code -9 (SIGKILL)``); the message adds the
    tail of the node's log.
    """

    def __init__(self, message: str, cause: str = ''):
        super().__init__(message)
        self.cause = cause or message.split('\n')[0]


class TimedOut(NodeFailed):
    """The run did not end within its timeout."""


#: What a log line says when a node failed for want of disk space (never restarted).
NO_SPACE = 'No space left on device'
#: s a restarted node has to come up (its endpoints seen) before the run fails.
READY_TIMEOUT = 120.0
#: s after which a restarted node that is not up yet is started once more: a new process can
#: fail to hear, or to be heard by, a process that lives on (cr_bringup.deafness), and a
#: second new one does (a restarted recorder missed one ir_link's /diagnostics for 120 s).
START_AGAIN_AFTER = 20.0
#: Bytes free below which the run folder counts as full.
FULL_BELOW = 64 * 1024
#: The process name of the composed mode's one process (every node of the graph).
CONTAINER = 'container'


def start_graph(group: ProcessGroup, specs: Sequence[NodeSpec], run_dir: Path,
                params_file: Optional[Path] = None, composed: bool = False) -> None:
    """Start every process of ``specs``: the shared parameter file, then the run's own (in
    ``<run_dir>/params``, cr_bringup.container.write_run_params). ``composed``: every node in
    one process, :data:`CONTAINER` (cr_bringup.container), each with the arguments it has in
    a process of its own.
    """
    params_file = params_file or default_params_file()
    if composed:
        group.start(CONTAINER, 'cr_bringup', 'container',
                    container_arguments(run_dir, specs, params_file))
        return
    for spec in specs:
        group.start(spec.name, spec.package, spec.executable,
                    node_arguments(spec, run_dir, params_file))


def processes_of(run_dir: os.PathLike | str) -> dict[int, str]:
    """``pid`` -> command line of every live process (but this one) whose command line names
    ``run_dir``: the nodes of the graph started there (:func:`start_graph`: their parameter
    files lie in it) -- after a stop, the orphans -- but not an experiment launcher, whose
    ``--out`` names it too.
    """
    found = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmdline = (entry / 'cmdline').read_bytes().replace(b'\0', b' ').decode()
        except OSError:
            continue
        if str(run_dir) in cmdline and 'cr_bringup.experiment' not in cmdline:
            found[int(entry.name)] = cmdline
    return found


class GraphRun:
    """The processes of one run plus an observer node in its own rclpy context."""

    def __init__(self, specs: Sequence[NodeSpec], run_dir: Path,
                 params_file: Optional[Path] = None,
                 on_record: Optional[Callable[[np.void], None]] = None,
                 max_restarts: int = 0, interrupt: Optional[Callable[[], None]] = None,
                 composed: bool = False, start_again_after: float = START_AGAIN_AFTER,
                 rt_priority: int = 0):
        check_rt_priority(rt_priority)        # before anything is made
        if composed and max_restarts:
            raise ValueError('supervision restarts one node at a time, but the composed mode '
                             'runs every node in one process: max_restarts must be 0')
        #: every node in one process (cr_bringup.container), named CONTAINER
        self.composed = bool(composed)
        self.specs = list(specs)
        #: called at every turn of the loops that wait on the graph; raises to stop waiting
        #: (the launcher's SIGINT/SIGTERM)
        self.interrupt = interrupt
        self.by_name = {spec.name: spec for spec in self.specs}
        self.max_restarts = int(max_restarts)
        self.start_again_after = float(start_again_after)
        #: every restart: node, its exit code, the cause, the trial in progress
        self.restarts: list[dict] = []
        #: every restarted node started once more because it did not come up (_start_again)
        self.started_again: list[dict] = []
        #: the stamps of each trial's STARTs (one per placement; a START sent again has its
        #: placement's stamp)
        self.starts: dict[int, set] = {}
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.on_record = on_record
        self.ends: dict[int, TrialEvent] = {}
        self.books: list[dict[int, TrialBooks]] = [{}, {}]
        self.records: dict[int, np.void] = {}
        self._cumulative = [0.0, 0.0]
        self.diagnostics: dict[str, dict[str, str]] = {}
        #: per node, how many /diagnostics reports of it have arrived
        self.diagnostics_seen: dict[str, int] = {}
        self.context = rclpy.Context()
        # the observer is of the run: its enclave (what it publishes, e.g. a test's input, is
        # the run's own for the recorder's check)
        enclave = next((spec.enclave for spec in self.specs if spec.enclave), '')
        rclpy.init(context=self.context,
                   args=['--ros-args', '--enclave', enclave] if enclave else None)
        self.node = Node('graph_observer', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.node.create_subscription(TrialEvent, '/trial_event', self._on_event, 1000)
        for i, (ns, _, _) in enumerate(ROBOTS):
            self.node.create_subscription(TrialBooks, f'{ns}/learner/trial',
                                          lambda m, i=i: self._on_books(i, m),
                                          LATCHED_HISTORY)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        self.hold_client = self.node.create_client(SetBool, '/simulator/hold')
        #: supervision: the vision nodes that hear none of the simulator's repeats of a step
        self._deaf = DeafWatch({s.fully_qualified_name: 'images' for s in self.specs
                                if s.executable == 'vision'}) if self.max_restarts else None
        self._deaf_check = 0.0
        self._deafened: dict[str, str] = {}     # name -> why it was killed, until restarted
        # rt_priority: every node under SCHED_FIFO (cr_common.processes.check_rt_priority)
        self.group = ProcessGroup(self.run_dir / 'logs', rt_priority=rt_priority)
        self.started = time.monotonic()
        self._topics: dict[str, set] = {}       # per node: the step topics it has endpoints on
        self._learned: set[int] = set()
        self._step_topics = set(step_topics('lockstep')) | set(step_topics('realtime'))
        try:
            start_graph(self.group, self.specs, self.run_dir, params_file, composed)
        except BaseException:
            self.close(check=False)
            raise

    @property
    def replaced(self) -> int:
        """Trials placed again (begun again from their start after a node was restarted)."""
        return sum(len(stamps) - 1 for stamps in self.starts.values())

    def _on_event(self, msg: TrialEvent) -> None:
        if msg.kind == TrialEvent.START:
            self.starts.setdefault(msg.trial, set()).add(
                (msg.header.stamp.sec, msg.header.stamp.nanosec))
        if msg.kind == TrialEvent.END and msg.trial not in self.ends:
            self.ends[msg.trial] = msg
            self._complete()

    def _on_books(self, i: int, msg: TrialBooks) -> None:
        if msg.trial >= 0:
            self.books[i].setdefault(msg.trial, msg)
            self._complete()

    def _complete(self) -> None:
        """The records of every trial whose END and books are in, in trial order."""
        trial = len(self.records)
        while trial in self.ends and all(trial in b for b in self.books):
            record = trial_record(self.ends[trial], [b[trial] for b in self.books],
                                  self._cumulative)
            self.records[trial] = record
            if self.on_record is not None:
                self.on_record(record)
            trial += 1

    def record_array(self) -> np.ndarray:
        """The complete trials' records as one experiment's (1, T) array."""
        out = np.zeros((1, len(self.records)), dtype=TRIAL_DTYPE)
        for t, r in self.records.items():
            out[0, t] = r
        return out

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.diagnostics[status.name] = {kv.key: kv.value for kv in status.values}
            self.diagnostics_seen[status.name] = self.diagnostics_seen.get(status.name, 0) + 1

    def failed(self) -> dict[str, int]:
        """Processes that ended although the run needs them (all but a simulator that is done;
        composed, the container unless its simulator is done).
        """
        done = CONTAINER if self.composed else 'simulator'
        return {n: c for n, c in self.group.exited().items() if n != done or c != 0}

    def simulator_exited(self) -> Optional[int]:
        """The simulator's exit code (composed: the container's); None while it runs."""
        return self.group.exited().get(CONTAINER if self.composed else 'simulator')

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        """Spin the observer until ``predicate()``. A node that dies is started again
        (supervision, module doc) or raises NodeFailed; TimedOut after ``timeout`` s.
        """
        deadline = time.monotonic() + timeout if timeout else None
        while not predicate():
            if self.interrupt is not None:
                self.interrupt()
            failed = self.failed()
            if failed:
                self.recover(failed, deadline)
                continue
            self._kill_deaf()
            if deadline is not None and time.monotonic() > deadline:
                raise TimedOut(f'timed out after {timeout:.0f} s waiting for {what}')
            self.executor.spin_once(timeout_sec=0.05)
            if len(self.starts) not in self._learned and len(self.starts) <= 3:
                self._learned.add(len(self.starts))
                self._learn_topics()

    # -- supervision -------------------------------------------------------------------------
    def _kill_deaf(self) -> None:
        """Kill a reader deaf to the simulator (cr_bringup.deafness), for :meth:`recover` to
        start it again; at most every 0.5 s.
        """
        if self._deaf is None or time.monotonic() < self._deaf_check:
            return
        self._deaf_check = time.monotonic() + 0.5
        sim = self.by_name.get('simulator')
        report = self.diagnostics.get(sim.fully_qualified_name, {}) if sim else {}
        for fqn in self._deaf.update(report, self.diagnostics):
            name = next(s.name for s in self.specs if s.fully_qualified_name == fqn)
            if self.group.processes[name].poll() is not None:
                continue
            why = (f'{name} heard none of the {self._deaf.repeats} repeats of the open step '
                   "that the other robot's vision heard (deaf to the simulator)")
            print(f'graph: {why}; killing it', file=sys.stderr, flush=True)
            self._deafened[name] = why
            self.group.kill(name, signal.SIGKILL)

    def _node_of(self, name: str) -> tuple[str, str]:
        spec = self.by_name[name]
        return spec.node_name, spec.namespace or '/'

    def _all_endpoints(self) -> dict[tuple[str, str], dict[tuple[str, str], set]]:
        """Every node's endpoints on the step topics, by (node name, namespace):
        (topic, 'pub'|'sub') -> endpoint GIDs.
        """
        out: dict = {}
        for topic in self._step_topics:
            for kind, infos in (('pub', self.node.get_publishers_info_by_topic(topic)),
                                ('sub', self.node.get_subscriptions_info_by_topic(topic))):
                for info in infos:
                    node = out.setdefault((info.node_name, info.node_namespace), {})
                    node.setdefault((topic, kind), set()).add(bytes(info.endpoint_gid))
        return out

    def _endpoints(self, name: str) -> dict[tuple[str, str], set]:
        """The endpoints of node ``name`` on the step topics (see :meth:`_all_endpoints`)."""
        return self._all_endpoints().get(self._node_of(name), {})

    def _learn_topics(self) -> None:
        """In the first trials: which step topics each node has endpoints on."""
        every = self._all_endpoints()
        for name in self.by_name:
            self._topics.setdefault(name, set()).update(every.get(self._node_of(name), {}))

    def hold(self, on: bool, timeout: float = 10.0) -> bool:
        """Hold or release the simulator (False when it does not answer)."""
        if self.simulator_exited() is not None or not self.hold_client.service_is_ready():
            return False
        future = self.hold_client.call_async(SetBool.Request(data=on))
        end = time.monotonic() + timeout
        while not future.done() and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)
        return future.done()

    def restartable(self, name: str, code: int, log: str) -> bool:
        return (self.max_restarts > 0 and code != 2 and NO_SPACE not in log
                and not self.disk_full()
                and sum(r['node'] == name for r in self.restarts) < self.max_restarts)

    def disk_full(self) -> bool:
        """The run folder's file system has no room left (a node's log may then say nothing:
        it could not be written either).
        """
        try:
            st = os.statvfs(self.run_dir)
        except OSError:
            return False
        return st.f_bavail * st.f_frsize < FULL_BELOW

    def _failure(self, name: str, code: int) -> NodeFailed:
        log = self.group.last_run_log(name)
        cause = exit_cause(name, code, log)
        if name in self._deafened:
            cause = f'{self._deafened[name]}, then {cause}'
        if NO_SPACE not in cause and self.disk_full():
            cause += f': {NO_SPACE} (the file system of {self.run_dir} is full)'
        return NodeFailed(f'{cause}\n(during the run; the end of its log:)\n{log[-3000:]}', cause)

    def recover(self, failed: dict[str, int], deadline: Optional[float] = None) -> None:
        """Start the dead nodes again and let the graph go on (module doc); NodeFailed when
        one of them may not be restarted or does not come up.
        """
        held = False
        dead: dict[str, dict] = {}          # name -> the endpoints its dead processes had
        pending = dict(failed)
        while pending:
            for name, code in pending.items():
                log = self.group.last_run_log(name)
                if not self.restartable(name, code, log):
                    if held:
                        self.hold(False)
                    raise self._failure(name, code)
                cause = exit_cause(name, code, log)
                deaf = self._deafened.pop(name, '')
                if deaf:
                    cause = f'{deaf}, then {cause}'
                trial = max(self.starts) if self.starts else -1
                self.restarts.append({'node': name, 'code': code, 'cause': cause,
                                      'trial': trial, 'deaf': bool(deaf),
                                      'at_s': round(time.monotonic() - self.started, 1)})
                print(f'graph: {cause}; starting it again (trial {trial}, restart '
                      f'{sum(r["node"] == name for r in self.restarts)} of at most '
                      f'{self.max_restarts})', file=sys.stderr, flush=True)
                if not held and name != 'simulator':
                    held = self.hold(True)
                for key, gids in self._endpoints(name).items():
                    dead.setdefault(name, {}).setdefault(key, set()).update(gids)
                dead.setdefault(name, {})
                try:
                    self._restart(name)
                except OSError as err:
                    if held:
                        self.hold(False)
                    cause = f'{cause}, and it could not be started again: {err}'
                    raise NodeFailed(cause, cause) from None
            # until every restarted node is up (its own endpoints on its topics), or one dies
            end = time.monotonic() + READY_TIMEOUT
            again = {n: time.monotonic() + self.start_again_after for n in dead}
            pending = {}
            while not pending and not all(self._ready(n, g) for n, g in dead.items()):
                if self.interrupt is not None:
                    self.interrupt()
                pending = self.failed()
                for n in [n for n in dead if time.monotonic() > again[n]]:
                    if not pending and not self._ready(n, dead[n]):
                        self._start_again(n, dead[n])
                    # twice as long each time: a node that is only slow to come up does
                    times = sum(r['node'] == n for r in self.started_again)
                    again[n] = time.monotonic() + self.start_again_after * 2 ** times
                if time.monotonic() > end or (deadline is not None
                                              and time.monotonic() > deadline):
                    names = [n for n, g in dead.items() if not self._ready(n, g)]
                    if held:
                        self.hold(False)
                    raise NodeFailed(f'{", ".join(names)} did not come up again within '
                                     f'{READY_TIMEOUT:.0f} s of being restarted: '
                                     + '; '.join(self._not_ready(n, dead[n]) for n in names))
                self.executor.spin_once(timeout_sec=0.05)
        settle = time.monotonic() + 0.5     # let the publishers match the new subscriptions
        while time.monotonic() < settle:
            self.executor.spin_once(timeout_sec=0.05)
        if held:
            self.hold(False)

    def _start_again(self, name: str, dead_gids: dict) -> None:
        """A restarted node that is not up ``start_again_after`` s on (a recorder that has not
        heard every node, a node without its endpoints; :data:`START_AGAIN_AFTER`, twice as
        long after each time): stop it (SIGINT, and SIGCONT for one that is stopped; SIGKILL
        after 5 s) and start it once more, as a new DDS participant. Not counted against
        ``max_restarts``; listed in :attr:`started_again`.
        """
        why = self._not_ready(name, dead_gids)
        self.started_again.append({'node': name, 'why': why,
                                   'trial': max(self.starts) if self.starts else -1})
        print(f'graph: {name} is not up {self.start_again_after:.0f} s after it was started again '
              f'({why}); starting it once more', file=sys.stderr, flush=True)
        for key, gids in self._endpoints(name).items():
            dead_gids.setdefault(key, set()).update(gids)
        proc = self.group.processes[name]
        proc.send_signal(signal.SIGINT)
        proc.send_signal(signal.SIGCONT)
        try:
            proc.wait(5.0)
        except subprocess.TimeoutExpired:
            self.group.kill(name, signal.SIGKILL)
        self._restart(name)

    def _ready(self, name: str, dead_gids: dict) -> bool:
        """The restarted node has an endpoint of its own on each step topic it had; a
        recorder has also heard every running node (:meth:`_recorder_heard_all`).
        """
        if name == 'simulator':
            return True         # it waits for the graph itself
        if self.by_name[name].executable == 'recorder' and not self._recorder_heard_all(name):
            return False
        now = self._endpoints(name)
        known = self._topics.get(name) or set(dead_gids)
        if not known:       # died before its topics were known: any endpoint of its own
            return any(gids - dead_gids.get(key, set()) for key, gids in now.items())
        return all(now.get(key, set()) - dead_gids.get(key, set())
                   for key in self._wanted(known))

    def _recorder_heard_all(self, name: str) -> bool:
        """The restarted recorder ``name`` reports (cr_bag.recorder_node, from its new process)
        that it has received the /diagnostics of every node that runs: each of them has
        matched it from its own side, so what they publish from now on reaches the bag. Seeing
        the recorder's subscriptions from here proves only that this observer matched them
        (after a restart, a publisher took seconds to, and the bag missed what it sent).
        """
        spec = self.by_name[name]
        topics = spec.params.get('topics') or []
        if not spec.params.get('diagnostics') or (topics and '/diagnostics' not in topics):
            return True          # it does not report, or records no /diagnostics
        report = self.diagnostics.get(spec.fully_qualified_name, {})
        process = self.group.processes.get(name)
        if process is None or report.get('pid') != str(process.pid):
            return False
        exited = self.group.exited()
        running = {s.fully_qualified_name for s in self.specs
                   if s.name != name and s.name not in exited}
        return running <= set(report.get('heard', '').split(','))

    def _wanted(self, keys: set) -> set:
        """Of a node's (topic, kind) endpoints, those it can have now: a subscription on a
        topic that no process publishes any more (the simulator has ended) is none that a
        recorder, which subscribes to the topics it finds published, could make.
        """
        return {(topic, kind) for topic, kind in keys
                if kind != 'sub' or self.node.count_publishers(topic) > 0}

    def _not_ready(self, name: str, dead_gids: dict) -> str:
        """Why :meth:`_ready` is False: the step topics where ``name`` has no endpoint of its
        new process, and which nodes the graph names on each (for the failure's message).
        """
        wanted = self._wanted(self._topics.get(name) or set(dead_gids))
        now = self._endpoints(name)
        missing = sorted(k for k in wanted if not now.get(k, set()) - dead_gids.get(k, set()))
        seen = {}
        for topic, kind in missing:
            infos = (self.node.get_publishers_info_by_topic(topic) if kind == 'pub'
                     else self.node.get_subscriptions_info_by_topic(topic))
            seen[f'{topic} ({kind})'] = sorted(f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                                               for i in infos)
        why = [f'{name} lacks {seen}'] if seen else []
        if self.by_name[name].executable == 'recorder' and not self._recorder_heard_all(name):
            report = self.diagnostics.get(self.by_name[name].fully_qualified_name, {})
            why.append(f'{name} has heard only {report.get("heard") or "no node"} on '
                       '/diagnostics (its new process)')
        return '; '.join(why) or f'{name} lacks an endpoint on any step topic'

    def _restart(self, name: str) -> None:
        """Start ``name`` again with ``resume:=true`` (``append`` for the recorder)."""
        spec = self.by_name[name]
        extra = {'append': True} if spec.executable == 'recorder' else {'resume': True}
        if spec.executable not in ('recorder', 'learner', 'simulator'):
            extra = {}
        path = self.run_dir / 'params' / f'{name.replace("/", "_")}.restart.yaml'
        path.write_text(yaml.safe_dump({spec.fully_qualified_name: {'ros__parameters': extra}}))
        args = self.group.commands[name][1:]
        if extra and str(path) not in args:
            args = [*args, '--params-file', str(path)]
        self.group.restart(name, args)

    def wait_finished(self, timeout: float = 0.0) -> None:
        """Until the simulator has run its trials and exited 0 (``timeout`` 0: no limit)."""
        self.spin_until(lambda: self.simulator_exited() == 0, timeout,
                        'the run to end')
        end = time.monotonic() + 5.0       # the last trial's records and diagnostics
        while time.monotonic() < end and len(self.records) < len(self.ends):
            self.executor.spin_once(timeout_sec=0.05)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def drain(self, seconds: float = 10.0, quiet: float = 1.0) -> None:
        """Spin until every ended trial's records are in (the books follow the END) and no
        END or books have come for ``quiet`` s, or for ``seconds``: what a run that is being
        stopped still finished. The simulator is held first: a fast graph would otherwise go
        on ending trials (into the bag) while the launcher drains. An observer lagging on a
        loaded machine may hold ENDs it has not taken yet, beyond what the simulator last
        reported (a killed simulator reports nothing more): the quiet period takes them.
        """
        end = time.monotonic() + seconds
        self.hold(True, timeout=min(seconds, 2.0))

        def ended() -> int:
            # the ENDs seen, or the trials the simulator says it ended: an END still in flight
            # to this observer counts too
            return max(len(self.ends), int(self.counter('/simulator', 'trials')))

        def heard() -> int:
            return len(self.ends) + sum(len(b) for b in self.books)
        last, since = heard(), time.monotonic()
        while self.context.ok() and time.monotonic() < end:
            if len(self.records) >= ended() and time.monotonic() - since >= quiet:
                break
            self.executor.spin_once(timeout_sec=0.05)
            if heard() != last:
                last, since = heard(), time.monotonic()

    def counter(self, node: str, key: str) -> float:
        """A value the node ``node`` (fully qualified name) reported on /diagnostics."""
        return float(self.diagnostics.get(node, {}).get(key, 0))

    def close(self, check: bool = True) -> dict[str, int]:
        """Stop every process (SIGINT, SIGTERM, SIGKILL); NodeFailed if one did not exit 0."""
        codes = self.group.stop()
        if self.context.ok():
            self.node.destroy_node()
            rclpy.shutdown(context=self.context)
        bad = {n: c for n, c in codes.items() if c != 0}
        if check and bad:
            name = next(iter(bad))
            log = self.group.last_run_log(name)
            cause = exit_cause(name, bad[name], log)
            raise NodeFailed(f'{name} did not stop cleanly ({cause}); the end of its log:\n'
                             + log[-3000:], f'{name} did not stop cleanly ({cause})')
        return codes
