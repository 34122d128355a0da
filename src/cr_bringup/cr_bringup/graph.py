"""The node graph of one experiment, described once (ROS-free).

Both the experiment launcher (``cr_bringup.experiment``) and the launch file
(``launch/mating.launch.py``) build their processes from :func:`graph_nodes`, so the two can
never disagree on packages, executables, namespaces, parameters or remappings.

The graph: one ``simulator`` (root namespace) and, per robot, ``vision``, ``learner``,
``wheels`` and ``ir_link`` in the robot's namespace (/cr1 the sender, /cr2 the receiver);
optionally the ``recorder`` and the ``foxglove_bridge`` (the live view; the graph never waits
for it or its clients). Every node reads the shared parameter file
(``config/mating.yaml``, ``/**`` wildcards plus per-robot sections); what varies per run
(seed, trials, mode, macros, checkpoints) is given on top of it.

When recording, the simulator also waits, before the first trial, until the recorder has
subscribed to every topic of :func:`step_topics` that it records: the bag then holds every
message of every step and trial, from the first one on.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

from cr_common.robots import IR_IDS, NAMESPACES, ROLES
from cr_learner.config import LearnerConfig

#: Namespace, IR id and role of the two robots, sender first (cr_common.robots).
ROBOTS = tuple(zip(NAMESPACES, IR_IDS, ROLES))
MODES = ('lockstep', 'realtime')
#: The per-robot nodes: (name, package, executable).
ROBOT_NODES = (('vision', 'cr_vision', 'vision'), ('learner', 'cr_learner', 'learner'),
               ('wheels', 'cr_learner', 'wheels'), ('ir_link', 'cr_ir_link', 'ir_link'))
#: Per robot (relative to its namespace), the topics of a control step and of the IR handshake.
ROBOT_STEP_TOPICS = ('camera/image_raw', 'pose', 'vision/blobs', 'vision/state',
                     'learner/decision', 'learner/trial', 'wheels/cmd', 'ir/tx', 'ir/rx',
                     'ir/status', 'mating_result')


@dataclass(frozen=True)
class NodeSpec:
    """One process of the graph."""

    name: str                 #: unique name in the run, e.g. 'cr1/learner'
    package: str
    executable: str
    namespace: str            #: '' for the root namespace
    params: dict = field(default_factory=dict)
    remaps: dict = field(default_factory=dict)

    @property
    def node_name(self) -> str:
        """The node's name: every node of the graph is named after its executable."""
        return self.executable

    @property
    def fully_qualified_name(self) -> str:
        return f'{self.namespace}/{self.node_name}'

    def params_yaml(self) -> dict:
        """The run's parameters of this node, keyed by its fully qualified name.

        As a parameter file given after the shared one it overrides it: a ``-p`` rule would
        lose to the shared file's node-specific sections.
        """
        return {self.fully_qualified_name: {'ros__parameters': dict(self.params)}}


def config_file(name: str) -> Path:
    """config/``name`` of the installed cr_bringup (or of the source tree)."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = Path(get_package_share_directory('cr_bringup')) / 'config' / name
        if path.exists():
            return path
    except (ImportError, LookupError):
        pass
    return Path(__file__).resolve().parent.parent / 'config' / name


def default_params_file() -> Path:
    """config/mating.yaml: the parameters of every node of the graph."""
    return config_file('mating.yaml')


def step_topics(mode: str = 'lockstep') -> list[str]:
    """Every topic whose messages make up the steps and trials of a run (``/clock`` only in
    lockstep mode): a recording must hold each of their messages."""
    return (['/clock'] if mode == 'lockstep' else []) + ['/trial_event'] + [
        f'{ns}/{topic}' for ns, _, _ in ROBOTS for topic in ROBOT_STEP_TOPICS]


def graph_nodes(seed: int = 0, trials: int = 0, mode: str = 'lockstep', use_macros: bool = True,
                experiment: int = 0,
                run_dir: Optional[os.PathLike] = None, resume: bool = False,
                record: bool = False, record_topics: Sequence[str] = (),
                run_info: Optional[dict] = None, compute_delay: float = 0.0,
                observers: int = 0, foxglove_port: Optional[int] = None) -> list[NodeSpec]:
    """Every process of one run. ``run_dir`` holds checkpoints (and the bag when recording).

    ``record_topics``: the topics to record (exact names; empty = every topic).
    ``observers``: nodes outside the graph (the launcher, a test) that must see every
    ``/trial_event``; the simulator waits for them and the learners, and when recording for
    the recorder's subscriptions to the recorded :func:`step_topics`.
    ``foxglove_port``: serve the live view to Foxglove on this port of localhost (0 = any
    free port); None: no bridge.
    """
    if mode not in MODES:
        raise ValueError(f'mode must be one of {MODES}, got {mode!r}')
    lockstep = mode == 'lockstep'
    recorder = None
    if record:
        if run_dir is None:
            raise ValueError('recording needs a run_dir (the bag is written there)')
        recorder = NodeSpec('recorder', 'cr_bag', 'recorder', '', {
            'output': str(Path(run_dir) / 'bag'),
            'run_info': json.dumps(run_info or {}, sort_keys=True), 'use_sim_time': False,
            **({'topics': list(record_topics)} if record_topics else {})})
    simulator = {'seed': seed, 'experiment': experiment, 'trials': trials, 'mode': mode,
                 'trial_event_subscribers': len(ROBOTS) + observers,
                 **({} if lockstep else {'ir_profile': 'hardware'})}
    recorded = [t for t in step_topics(mode) if not record_topics or t in record_topics]
    if recorder is not None and recorded:
        simulator.update(recorder=recorder.fully_qualified_name, recorded_topics=recorded)
    nodes = [NodeSpec('simulator', 'cr_sim', 'simulator', '', simulator)]
    for ns, robot_id, role in ROBOTS:
        learner = {'seed': seed, 'experiment': experiment, 'role': role,
                   'use_macros': use_macros, 'resume': resume, 'compute_delay': compute_delay}
        if run_dir is not None:
            learner['checkpoint'] = str(Path(run_dir) / f'{ns.strip("/")}_learner.npz')
        # the IR payload: this robot's learning meta-parameters (toward embodied evolution)
        payload = json.dumps(LearnerConfig(role=role, use_macros=use_macros).to_dict(),
                             sort_keys=True, separators=(',', ':'))
        ir = {'robot_id': robot_id, 'partner_id': 3 - robot_id, 'role': role,
              'payload': payload, 'use_sim_time': lockstep}
        per_node = {'vision': {}, 'learner': learner, 'wheels': {}, 'ir_link': ir}
        for name, package, executable in ROBOT_NODES:
            nodes.append(NodeSpec(f'{ns.strip("/")}/{name}', package, executable, ns,
                                  per_node[name]))
    if recorder is not None:
        nodes.append(recorder)
    if foxglove_port is not None:
        nodes.append(NodeSpec('foxglove_bridge', 'cr_bringup', 'foxglove_bridge', '',
                              {'port': int(foxglove_port), 'use_sim_time': lockstep}))
    return nodes
