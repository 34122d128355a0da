"""The node graph of one experiment, described once (ROS-free).

Both the experiment launcher (``cr_bringup.experiment``) and the launch file
(``launch/mating.launch.py``) build their processes from :func:`graph_nodes`, so the two can
never disagree on packages, executables, namespaces, parameters or remappings.

The graph: one ``simulator`` (root namespace; ``sim=False`` leaves it out, for robots whose
drivers speak the contract of docs/hardware.md) and, per robot, ``vision``, ``learner``,
``wheels`` and ``ir_link`` in the robot's namespace (/cr1 the sender, /cr2 the receiver);
optionally the ``recorder`` and the ``foxglove_bridge`` (the live view; the graph never waits
for it or its clients). Every node reads the shared parameter file
(``config/mating.yaml``: the graph's plumbing, ``/**`` wildcards plus per-robot sections); on
top of it each node gets what the run's configuration (``cr_sim.config``: the world, the
cameras, the IR channel, the learners) and the run itself (seed, experiment, trials, mode,
macros, checkpoints) say -- the same validated configuration the batch engine runs.

Each call of :func:`graph_nodes` is one run and gives both ``ir_link`` nodes the same new
key (:func:`new_auth_key`, from :mod:`secrets`): their IR frames are authenticated, and frames
of another run (another launcher, a replayed bag) are refused as forged. It also gives every
node of the run one new ROS enclave (``--enclave /cr_run_<id>``, :func:`new_run_enclave`; the
enclave is a name carried in discovery, used for keys only when DDS Security is enabled): the
recorder checks that every publisher it records belongs to a node of its run's enclave, so a
bag proves that each message it holds is its own run's (cr_bag.discovery.ForeignPublishers).

When recording, the simulator also waits, before the first trial, until the recorder has
subscribed to every topic of :func:`step_topics` that it records: the bag then holds every
message of every step and trial, from the first one on.

Message faults (``faults``, :mod:`cr_common.faults`): one ``fault_proxy`` node relays each
faulted topic of :func:`faultable_topics` to ``<topic>/faulty``, and every node of the graph
that reads the topic is remapped to read it there (observers and the recorder read the
original). The lockstep graph repairs what is lost by retransmission (``retransmit_after``)
and recognises duplicates by their step: the same seed gives the same trials with faults.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import json
import os
from pathlib import Path
import secrets
from typing import Mapping, Optional, Sequence

from cr_common.faults import FaultSpec, FAULTY_SUFFIX
from cr_common.robots import IR_IDS, NAMESPACES, REAL_TIME_FACTORS, ROLES
from cr_sim.config import Config, defaults
from cr_sim.simulator import MAX_EXPERIMENT, MAX_SEED, MAX_TRIALS

#: Namespace, IR id and role of the two robots, sender first (cr_common.robots).
ROBOTS = tuple(zip(NAMESPACES, IR_IDS, ROLES))
MODES = ('lockstep', 'realtime')
#: The per-robot nodes: (name, package, executable).
ROBOT_NODES = (('vision', 'cr_vision', 'vision'), ('learner', 'cr_learner', 'learner'),
               ('wheels', 'cr_learner', 'wheels'), ('ir_link', 'cr_ir_link', 'ir_link'))
#: Per robot (relative to its namespace), the topics of a control step and of the IR handshake.
ROBOT_STEP_TOPICS = ('camera/image_raw', 'camera/camera_info', 'pose', 'odom', 'vision/blobs',
                     'vision/state', 'learner/decision', 'learner/trial', 'cmd_vel', 'ir/tx',
                     'ir/rx', 'ir/status', 'mating_result')
#: Bytes of a run's IR key.
AUTH_KEY_BYTES = 32

#: Per robot (relative to its namespace): each topic a node of the graph reads, its type, and
#: the nodes (of the same robot; 'simulator' the root one) that read it.
ROBOT_READS = (('camera/image_raw', 'sensor_msgs/msg/Image', ('vision',)),
               ('camera/camera_info', 'sensor_msgs/msg/CameraInfo', ('vision',)),
               ('vision/state', 'cr_interfaces/msg/VisualState', ('learner',)),
               ('learner/decision', 'cr_interfaces/msg/Decision', ('wheels', 'ir_link')),
               ('learner/trial', 'cr_interfaces/msg/TrialBooks', ('simulator',)),
               ('cmd_vel', 'geometry_msgs/msg/TwistStamped', ('simulator',)),
               ('ir/tx', 'cr_interfaces/msg/IrFrame', ('simulator',)),
               ('ir/rx', 'cr_interfaces/msg/IrFrame', ('ir_link',)),
               ('ir/status', 'cr_interfaces/msg/IrStatus', ('simulator',)),
               ('mating_result', 'cr_interfaces/msg/MatingResult', ('learner',)))
#: Topics of the latched QoS among them.
LATCHED_TOPICS = ('learner/trial',)


def topic_readers() -> dict[str, tuple[str, tuple[str, ...]]]:
    """Every topic a node of the graph reads from another: its type and its readers (the
    names of :class:`NodeSpec`). ``/clock`` is read by every robot node (the simulator
    publishes it, and in realtime mode reads its own).
    """
    robot_nodes = [f'{ns.strip("/")}/{name}' for ns, _, _ in ROBOTS for name, _, _ in ROBOT_NODES]
    readers = {'/clock': ('rosgraph_msgs/msg/Clock', tuple(robot_nodes)),
               '/trial_event': ('cr_interfaces/msg/TrialEvent',
                                tuple(f'{ns.strip("/")}/learner' for ns, _, _ in ROBOTS))}
    for ns, _, _ in ROBOTS:
        for topic, type_name, nodes in ROBOT_READS:
            readers[f'{ns}/{topic}'] = (type_name, tuple(
                n if n == 'simulator' else f'{ns.strip("/")}/{n}' for n in nodes))
    return readers


def faultable_topics() -> list[str]:
    """The topics message faults may be put on (``graph_nodes(faults=...)``)."""
    return list(topic_readers())


@dataclass(frozen=True)
class NodeSpec:
    """One process of the graph."""

    name: str                 #: unique name in the run, e.g. 'cr1/learner'
    package: str
    executable: str
    namespace: str            #: '' for the root namespace
    params: dict = field(default_factory=dict)
    remaps: dict = field(default_factory=dict)
    enclave: str = ''         #: the run's ROS enclave (:func:`new_run_enclave`); '' = none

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


def new_run_enclave() -> str:
    """A new ROS enclave for the nodes of one run: ``/cr_run_`` and 12 random hex digits."""
    return '/cr_run_' + secrets.token_hex(6)


def new_auth_key() -> str:
    """A new key for the IR links of one run: AUTH_KEY_BYTES random bytes as hex."""
    return secrets.token_hex(AUTH_KEY_BYTES)


def step_topics(mode: str = 'lockstep') -> list[str]:
    """Every topic whose messages make up the steps and trials of a run (``/clock`` only in
    lockstep mode): a recording must hold each of their messages.
    """
    return (['/clock'] if mode == 'lockstep' else []) + ['/trial_event', '/tf'] + [
        f'{ns}/{topic}' for ns, _, _ in ROBOTS for topic in ROBOT_STEP_TOPICS]


def check_run(seed: int = 0, experiment: int = 0, trials: int = 0,
              real_time_factor: float = 1.0) -> None:
    """ValueError, naming the value and its range, for a run number the nodes refuse."""
    for name, value, top in (('seed', seed, MAX_SEED), ('experiment', experiment, MAX_EXPERIMENT),
                             ('trials', trials, MAX_TRIALS)):
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= top:
            raise ValueError(f'{name} must be an integer in [0, {top}], got {value!r}')
    lo, hi = REAL_TIME_FACTORS
    if not (isinstance(real_time_factor, (int, float)) and lo <= real_time_factor <= hi):
        raise ValueError(f'real_time_factor must be in [{lo}, {hi}], got {real_time_factor!r}')


def graph_nodes(seed: int = 0, trials: int = 0, mode: str = 'lockstep', use_macros: bool = True,
                experiment: int = 0, config: Optional[Config] = None,
                run_dir: Optional[os.PathLike] = None, resume: bool = False,
                record: bool = False, record_topics: Sequence[str] = (),
                run_info: Optional[dict] = None, observers: int = 0,
                real_time_factor: float = 1.0, auth_key: Optional[str] = None,
                faults: Optional[Mapping[str, FaultSpec]] = None, fault_seed: int = 0,
                retransmit_after: Optional[float] = None,
                foxglove_port: Optional[int] = None,
                enclave: Optional[str] = None, sim: bool = True) -> list[NodeSpec]:
    """Every process of one run. ``run_dir`` holds checkpoints, the simulator's state (what a
    restarted learner or simulator goes on from) and the bag when recording.

    ``config``: the run's validated configuration (default: the defaults); ValueError when the
    mode cannot run it (Config.graph_parameters). ``record_topics``: the topics to record
    (exact names; empty = every topic). ``observers``: nodes outside the graph (the launcher,
    a test) that must see every ``/trial_event``; the simulator waits for them and the
    learners, and when recording for the recorder's subscriptions to the recorded
    :func:`step_topics`. ``real_time_factor``: realtime, the graph's clock runs this many times
    faster than the wall. ``auth_key``: the IR links' key, hex; None (default): a new one
    (:func:`new_auth_key`); '': no authentication. ``faults``: topic ->
    :class:`cr_common.faults.FaultSpec`, topics of :func:`faultable_topics`
    (``cr_common.faults.parse_faults``), drawn with ``fault_seed``. ``retransmit_after``: s of
    wall time before the simulator sends an open step again and a waiting learner repeats its
    books (default: the nodes' own, 0.5 s and 1 s). ``foxglove_port``: serve the live view to
    Foxglove on this port of localhost (0 = any free port); None: no bridge. ``enclave``: the
    run's ROS enclave, given to every node (None: a new one, :func:`new_run_enclave`; '':
    none); the recorder records only what publishers of that enclave send, and says in its bag
    whether any other ever published on a recorded topic. ValueError for a number the nodes
    would refuse (:func:`check_run`). ``sim=False``: every node but the simulator, for real
    robots (docs/hardware.md): realtime mode only, every node on the wall clock (no /clock),
    the robots' drivers giving images, camera info, odometry and /tf and taking cmd_vel.
    """
    if mode not in MODES:
        raise ValueError(f'mode must be one of {MODES}, got {mode!r}')
    if not sim and mode == 'lockstep':
        raise ValueError('sim=False runs real robots: mode realtime (lockstep steps the '
                         "simulator's world)")
    check_run(seed=seed, experiment=experiment, trials=trials,
              real_time_factor=real_time_factor)
    config = config if config is not None else defaults()
    parameters = config.graph_parameters(mode)
    lockstep = mode == 'lockstep'
    if enclave is None:
        enclave = new_run_enclave()
    recorder = None
    if record:
        if run_dir is None:
            raise ValueError('recording needs a run_dir (the bag is written there)')
        # every trial event and learner's books on disk at once: a recorder killed outright
        # loses at most the trial in progress
        recorder = NodeSpec('recorder', 'cr_bag', 'recorder', '', {
            'output': str(Path(run_dir) / 'bag'),
            'run_info': json.dumps(run_info or {}, sort_keys=True), 'use_sim_time': False,
            'flush_topics': ['/trial_event'] + [f'{ns}/learner/trial' for ns, _, _ in ROBOTS],
            'run_enclave': enclave, 'diagnostics': True,     # what supervision reads
            **({'topics': list(record_topics)} if record_topics else {})})
    # every node runs on the graph's clock, which the simulator publishes (lockstep: one step
    # at a time; realtime: real_time_factor x the wall)
    simulator = {'seed': seed, 'experiment': experiment, 'trials': trials, 'mode': mode,
                 'trial_event_subscribers': len(ROBOTS) + observers,
                 'use_sim_time': not lockstep, **parameters['simulator']}
    if not lockstep:
        simulator['real_time_factor'] = real_time_factor
    if run_dir is not None:
        simulator['state_file'] = str(Path(run_dir) / 'simulator_state.json')
    recorded = [t for t in step_topics(mode) if not record_topics or t in record_topics]
    if recorder is not None and recorded:
        simulator.update(recorder=recorder.fully_qualified_name, recorded_topics=recorded)
    nodes = [NodeSpec('simulator', 'cr_sim', 'simulator', '', simulator)] if sim else []
    if auth_key is None:
        auth_key = new_auth_key()
    for (ns, robot_id, role), learner_config, learner_params in zip(
            ROBOTS, config.learners(use_macros), parameters['learner']):
        learner = {'seed': seed, 'experiment': experiment, 'role': role,
                   'use_macros': use_macros, 'resume': resume, **learner_params}
        if not lockstep:                  # its computational delay runs at the clock's pace
            learner['real_time_factor'] = real_time_factor
        if run_dir is not None:   # the start of each trial (a restarted learner begins it again)
            learner['checkpoint'] = str(Path(run_dir) / f'{ns.strip("/")}_learner.npz')
            learner['checkpoint_every'] = 0
        # the IR payload: this robot's learning meta-parameters (toward embodied evolution)
        payload = json.dumps(learner_config.to_dict(), sort_keys=True, separators=(',', ':'))
        ir = {'robot_id': robot_id, 'partner_id': 3 - robot_id, 'role': role,
              'payload': payload, 'auth_key': auth_key}
        per_node = {'vision': dict(parameters['vision']), 'learner': learner,
                    'wheels': dict(parameters['wheels']), 'ir_link': ir}
        for name, package, executable in ROBOT_NODES:
            nodes.append(NodeSpec(f'{ns.strip("/")}/{name}', package, executable, ns,
                                  {'use_sim_time': sim, **per_node[name]}))
    if recorder is not None:
        nodes.append(recorder)
    if foxglove_port is not None:
        nodes.append(NodeSpec('foxglove_bridge', 'cr_bringup', 'foxglove_bridge', '',
                              {'port': int(foxglove_port), 'use_sim_time': sim}))
    if retransmit_after is not None:
        nodes = [_with(n, params={'retransmit_after': retransmit_after}) if n.name == 'simulator'
                 else _with(n, params={'books_repeat': retransmit_after})
                 if n.executable == 'learner' else n for n in nodes]
    if faults:
        nodes = _with_faults(nodes, faults, fault_seed)
    return [_with(n, enclave=enclave) for n in nodes]


def _with(spec: NodeSpec, params=None, remaps=None, enclave=None) -> NodeSpec:
    return NodeSpec(spec.name, spec.package, spec.executable, spec.namespace,
                    {**spec.params, **(params or {})}, {**spec.remaps, **(remaps or {})},
                    spec.enclave if enclave is None else enclave)


def _with_faults(nodes: list[NodeSpec], faults: Mapping[str, FaultSpec],
                 seed: int) -> list[NodeSpec]:
    """The fault proxy relaying each faulted topic, and its readers remapped to its relay."""
    readers = topic_readers()
    unknown = sorted(set(faults) - set(readers))
    if unknown:
        raise ValueError(f'faults on {", ".join(unknown)}: not faultable topics; those are '
                         + ', '.join(readers))
    topics = sorted(t for t, s in faults.items() if s.active)
    if not topics:
        return nodes
    remaps: dict[str, dict[str, str]] = {}
    for t in topics:
        for reader in readers[t][1]:
            remaps.setdefault(reader, {})[t] = t + FAULTY_SUFFIX
    latched = [t for t in topics if any(t.endswith('/' + x) for x in LATCHED_TOPICS)]
    proxy = NodeSpec('fault_proxy', 'cr_common', 'fault_proxy', '', {
        'seed': seed, 'topics': topics, 'types': [readers[t][0] for t in topics],
        'faults': [faults[t].text() for t in topics], 'latched': latched or [''],
        'use_sim_time': False})
    out = [_with(n, params={'faulty_topics': topics}) if n.name == 'simulator' else n
           for n in nodes]
    out = [_with(n, remaps=remaps[n.name]) if n.name in remaps else n for n in out]
    return out + [proxy]
