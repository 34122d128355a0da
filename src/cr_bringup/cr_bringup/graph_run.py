"""One running node graph, watched from outside: the experiment launcher's, tests' and
benchmarks' single way to start a graph, follow its trials and stop it.

:class:`GraphRun` starts every process of a list of :class:`cr_bringup.graph.NodeSpec` (the
shared parameter file, then the run's own parameters keyed by each node's name), and owns an
rclpy node in a context of its own that follows ``/trial_event`` and ``/diagnostics``.
"""
from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np
import rclpy
import yaml
from cr_interfaces.msg import TrialBooks, TrialEvent
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from cr_bringup.graph import ROBOTS, NodeSpec, default_params_file
from cr_common.node import LATCHED
from cr_common.processes import ProcessGroup, ros_args
from cr_sim.trial import TRIAL_DTYPE
from cr_study.results import trial_record


class NodeFailed(RuntimeError):
    """A node of the graph exited while the run needed it, or did not stop cleanly."""


def start_graph(group: ProcessGroup, specs: Sequence[NodeSpec], run_dir: Path,
                params_file: Optional[Path] = None) -> None:
    """Start every process of ``specs``: the shared parameter file, then the run's own (in
    ``<run_dir>/params``, readable by the owner only: the ir_links' hold the run's IR key)."""
    params_file = params_file or default_params_file()
    for spec in specs:
        overrides = Path(run_dir) / 'params' / f'{spec.name.replace("/", "_")}.yaml'
        overrides.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(overrides, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        os.fchmod(fd, 0o600)     # also when the file was there before
        with os.fdopen(fd, 'w') as out:
            out.write(yaml.safe_dump(spec.params_yaml()))
        group.start(spec.name, spec.package, spec.executable, ros_args(
            namespace=spec.namespace or None, params_files=[params_file, overrides],
            remaps=spec.remaps))


class GraphRun:
    """The processes of one run plus an observer node in its own rclpy context."""

    def __init__(self, specs: Sequence[NodeSpec], run_dir: Path,
                 params_file: Optional[Path] = None,
                 on_record: Optional[Callable[[np.void], None]] = None):
        self.specs = list(specs)
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.on_record = on_record
        self.ends: dict[int, TrialEvent] = {}
        self.books: list[dict[int, TrialBooks]] = [{}, {}]
        self.records: dict[int, np.void] = {}
        self._cumulative = [0.0, 0.0]
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node('graph_observer', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.node.create_subscription(TrialEvent, '/trial_event', self._on_event, 1000)
        for i, (ns, _, _) in enumerate(ROBOTS):
            self.node.create_subscription(TrialBooks, f'{ns}/learner/trial',
                                          lambda m, i=i: self._on_books(i, m), LATCHED)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 100)
        self.group = ProcessGroup(self.run_dir / 'logs')
        self.started = time.monotonic()
        start_graph(self.group, self.specs, self.run_dir, params_file)

    def _on_event(self, msg: TrialEvent) -> None:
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

    def failed(self) -> dict[str, int]:
        """Processes that ended although the run needs them (all but a simulator that is done)."""
        return {n: c for n, c in self.group.exited().items() if n != 'simulator' or c != 0}

    def spin_until(self, predicate: Callable[[], bool], timeout: float, what: str) -> None:
        """Spin the observer until ``predicate()``; NodeFailed when a node dies or on timeout."""
        deadline = time.monotonic() + timeout if timeout else None
        while not predicate():
            failed = self.failed()
            if failed:
                name, code = next(iter(failed.items()))
                raise NodeFailed(f'{name} exited with code {code} during the run; its log:\n'
                                 + self.group.log_text(name)[-3000:])
            if deadline is not None and time.monotonic() > deadline:
                raise NodeFailed(f'timed out after {timeout:.0f} s waiting for {what}')
            self.executor.spin_once(timeout_sec=0.05)

    def wait_finished(self, timeout: float = 0.0) -> None:
        """Until the simulator has run its trials and exited 0 (``timeout`` 0: no limit)."""
        self.spin_until(lambda: 'simulator' in self.group.exited(), timeout, 'the run to end')
        end = time.monotonic() + 5.0       # the last trial's records and diagnostics
        while time.monotonic() < end and len(self.records) < len(self.ends):
            self.executor.spin_once(timeout_sec=0.05)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def counter(self, node: str, key: str) -> float:
        """A value the node ``node`` (fully qualified name) reported on /diagnostics."""
        return float(self.diagnostics.get(node, {}).get(key, 0))

    def close(self, check: bool = True) -> dict[str, int]:
        """Stop every process (SIGINT, SIGTERM, SIGKILL); NodeFailed if one did not exit 0."""
        codes = self.group.stop()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        bad = {n: c for n, c in codes.items() if c != 0}
        if check and bad:
            name = next(iter(bad))
            raise NodeFailed(f'{name} did not stop cleanly (exit {bad[name]}); its log:\n'
                             + self.group.log_text(name)[-3000:])
        return codes
