"""The composed mode: every node of a graph in one process, as a ROS 2 component container.

    container COMPOSITION.yaml [--ros-args --enclave /cr_run_...]

``COMPOSITION.yaml`` (written by :func:`write_composition`, from the same
:class:`cr_bringup.graph.NodeSpec` list the separate processes are started from) lists the
nodes::

    nodes:
    - name: cr1/vision                          # the run's name of the node
      component: cr_vision.vision_node:VisionNode
      arguments: [--ros-args, -r, '__ns:=/cr1', --params-file, ..., -r, 'from:=to']

Each node is made with its own ``arguments`` (namespace, parameter files, remappings; the
process's own arguments are not applied to it), so it has exactly the names, topics and
parameters it has in a process of its own. The process's ``--ros-args`` (the run's enclave)
are its ROS context's: every node shares one context, one DDS participant, one executor
(cr_common.node.run_nodes) -- and one thread, so a step of the lockstep graph passes from node
to node without a context switch. The process ends when one of its nodes is done (the
simulator has run its trials) or on SIGINT/SIGTERM, each node's ``on_shutdown`` in the order
of the file (the simulator first, the recorder last: it drains what the others sent).

rclpy has no intra-process transport; the container adds one (cr_common.intra, rclcpp's
intra-process communication): a message of a volatile topic goes to the process's own
subscriptions as the object it was published, and to the middleware only while a reader
in another process (RViz, a test's observer) listens, so that such readers see every topic as
before. ``CR_INTRA=0`` turns it off: every message through the middleware.
"""
from __future__ import annotations

from importlib import import_module
import os
from pathlib import Path
import sys
from typing import Sequence

from cr_bringup.graph import NodeSpec
from cr_common import intra
from cr_common.node import ParameterError, run_nodes
from cr_common.processes import ros_args
from rclpy.utilities import remove_ros_args
import yaml

#: (package, executable) of each node of the graph -> the class that is the node.
COMPONENTS = {
    ('cr_sim', 'simulator'): 'cr_sim.sim_node:SimulatorNode',
    ('cr_vision', 'vision'): 'cr_vision.vision_node:VisionNode',
    ('cr_learner', 'learner'): 'cr_learner.learner_node:LearnerNode',
    ('cr_learner', 'wheels'): 'cr_learner.wheels_node:WheelsNode',
    ('cr_ir_link', 'ir_link'): 'cr_ir_link.ir_link_node:IrLinkNode',
    ('cr_bag', 'recorder'): 'cr_bag.recorder_node:Recorder',
    ('cr_bringup', 'foxglove_bridge'): 'cr_bringup.foxglove_bridge_node:FoxgloveBridge',
    ('cr_common', 'fault_proxy'): 'cr_common.fault_proxy_node:FaultProxyNode',
    ('cr_colony', 'colony_sim'): 'cr_colony.world_node:ColonySimNode',
    ('cr_colony', 'colony_agent'): 'cr_colony.agent_node:ColonyAgentNode',
    ('cr_colony', 'colony_ir_link'): 'cr_colony.ir_link_node:ColonyIrLinkNode',
}
#: Executables that run last (their on_shutdown drains what the others sent).
LAST = ('recorder',)


def component(package: str, executable: str) -> str:
    """``module:Class`` of a node of the graph; ValueError for one that cannot be composed."""
    try:
        return COMPONENTS[package, executable]
    except KeyError:
        raise ValueError(f'{package}/{executable} is not a node the container can run; those '
                         f'are {", ".join("/".join(k) for k in COMPONENTS)}') from None


def write_run_params(spec: NodeSpec, folder: os.PathLike) -> Path:
    """``<folder>/params/<name>.yaml``: the run's own parameters of ``spec`` (given after the
    shared parameter file), readable by the owner only (the ir_links' hold the run's IR key).
    """
    path = Path(folder) / 'params' / f'{spec.name.replace("/", "_")}.yaml'
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    os.fchmod(fd, 0o600)     # also when the file was there before
    with os.fdopen(fd, 'w') as out:
        out.write(yaml.safe_dump(spec.params_yaml()))
    return path


def node_arguments(spec: NodeSpec, folder: os.PathLike, params_file: os.PathLike,
                   enclave: bool = True) -> list[str]:
    """The ``--ros-args`` of ``spec``: namespace, the shared parameter file then the run's
    (:func:`write_run_params`), remappings, and (``enclave``) the run's enclave, which in a
    composed process is the process's, not a node's.
    """
    return ros_args(namespace=spec.namespace or None,
                    params_files=[params_file, write_run_params(spec, folder)],
                    remaps=spec.remaps, enclave=(spec.enclave or None) if enclave else None)


def write_composition(folder: os.PathLike, specs: Sequence[NodeSpec],
                      params_file: os.PathLike) -> Path:
    """``<folder>/params/composition.yaml`` of ``specs`` (the recorder last), with their
    parameter files; what the container is started with.
    """
    order = sorted(specs, key=lambda spec: spec.executable in LAST)
    entries = [{'name': spec.name, 'component': component(spec.package, spec.executable),
                'arguments': node_arguments(spec, folder, params_file, enclave=False)}
               for spec in order]
    path = Path(folder) / 'params' / 'composition.yaml'
    path.write_text(yaml.safe_dump({'nodes': entries}, sort_keys=False))
    return path


def container_arguments(folder: os.PathLike, specs: Sequence[NodeSpec],
                        params_file: os.PathLike) -> list[str]:
    """The container's command-line arguments for ``specs``: the composition file
    (:func:`write_composition`) and the run's enclave.
    """
    enclave = next((spec.enclave for spec in specs if spec.enclave), None)
    return [str(write_composition(folder, specs, params_file)), *ros_args(enclave=enclave)]


def read_composition(path: os.PathLike) -> list[dict]:
    """The nodes of a composition file; ValueError naming what is wrong with it."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as err:
        why = ' '.join(str(err).split())       # YAML's errors span lines: one line
        raise ValueError(f'cannot read the composition {path}: {why}') from None
    nodes = data.get('nodes') if isinstance(data, dict) else None
    if not isinstance(nodes, list) or not nodes:
        raise ValueError(f'the composition {path} lists no nodes (a "nodes:" list)')
    known = set(COMPONENTS.values())
    for i, entry in enumerate(nodes):
        if not (isinstance(entry, dict) and entry.get('component') in known
                and isinstance(entry.get('arguments', []), list)):
            raise ValueError(f'node {i} of the composition {path} is not one of the '
                             f"graph's components with a list of arguments: {entry!r}")
    return nodes


def make(entry: dict):
    """The node of one composition entry."""
    module, cls = entry['component'].split(':')
    return getattr(import_module(module), cls)(
        cli_args=list(entry.get('arguments', [])), use_global_arguments=False)


def main(args=None) -> int:
    argv = list(sys.argv if args is None else args)
    rest = remove_ros_args(argv)[1:]
    if len(rest) != 1:
        print('usage: container COMPOSITION.yaml [--ros-args ...]', file=sys.stderr)
        return 2
    try:
        entries = read_composition(rest[0])
    except ValueError as err:
        print(f'[FATAL] {err}', file=sys.stderr)
        return 2

    if os.environ.get('CR_INTRA', '1') != '0':
        intra.enable()

    def make_nodes(nodes: list) -> None:
        for entry in entries:
            try:
                nodes.append(make(entry))
            except ParameterError as err:
                raise ParameterError(f'{err} (node {entry.get("name", "?")})') from None
    return run_nodes(make_nodes, argv)


if __name__ == '__main__':
    sys.exit(main())
