"""ros2 launch cr_bringup colony.launch.py [robots:=4] [seed:=0] [steps:=2000] [config:=FILE]

A colony's graph in lockstep (cr_colony, docs/evolution.md): ``colony_sim`` (the colony's
world) and, for each of the N robots, the nodes of a robot in its namespace /cr1 ... /crN
(``vision``, ``colony_agent``, ``wheels``, ``colony_ir_link``), all with the same
configuration (``config:=FILE``, a colony study's, cr_evolution.config; default the
defaults), seed and colony, so that the graph runs the array engine's colony of that seed.
The nodes are those of ``cr_bringup.colony_graph.colony_nodes``; ``run_dir`` receives the
world's arrays (``world.npz``), each agent's learners (``cr<i>_agent.npz``) and each IR
link's counters (``cr<i>_ir_link.npz``) at the end.
The launch ends when the simulator has run its steps. ``composed:=true`` runs every node in
one process (``cr_bringup container``, as mating.launch.py's ``composed``); ``foxglove:=true``
(or a port) adds the live view (config/foxglove_colony_layout.json); ``mode:=realtime``
steps the colony every 0.2 s / ``real_time_factor`` of wall time, whatever the agents have
answered by then (a late robot keeps its last action). The mating task's
two-robot graph is ``mating.launch.py``. Every argument:
``ros2 launch cr_bringup colony.launch.py --show-args``.
"""
import os
import tempfile

from cr_bringup.colony_graph import colony_nodes, SIMULATOR
from cr_bringup.container import container_arguments
from cr_bringup.foxglove_bridge import DEFAULT_PORT
from cr_bringup.graph import config_file
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, RegisterEventHandler, Shutdown
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

ARGUMENTS = (
    ('robots', '4', 'robots in the colony: namespaces /cr1 ... /crN'),
    ('seed', '0', "the study's seed"),
    ('colony', '0', 'which colony of the study (its draws)'),
    ('steps', '2000', 'control steps to run (0.2 s each), then the launch ends'),
    ('config', '', "the colony study's configuration, YAML (default: the defaults)"),
    ('run_dir', '', "folder for the world's and the agents' state files (default: a new "
                    'temporary folder)'),
    ('composed', 'false', 'every node in one process (cr_bringup container)'),
    ('mode', 'lockstep', 'lockstep (the array engine, step for step) or realtime'),
    ('real_time_factor', '1.0', "realtime: the colony's clock runs this many times the wall's"),
    ('foxglove', 'false', 'live view in Foxglove (config/foxglove_colony_layout.json): true '
                          f'(port {DEFAULT_PORT}) or a port'),
)


def _nodes(context):
    arg = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
    run_dir = arg['run_dir'] or tempfile.mkdtemp(prefix='cr_colony_')
    os.makedirs(run_dir, exist_ok=True)          # the state files go there at the end
    fox = arg['foxglove'].strip().lower()
    port = int(fox) if fox.isdigit() else DEFAULT_PORT if fox in ('1', 'true', 'yes', 'on') \
        else None
    specs = colony_nodes(int(arg['robots']), int(arg['seed']), int(arg['steps']), run_dir,
                         colony=int(arg['colony']), config=arg['config'], foxglove_port=port,
                         mode=arg['mode'], real_time_factor=float(arg['real_time_factor']))
    params_file = str(config_file('colony.yaml'))
    if arg['composed'].strip().lower() in ('1', 'true', 'yes', 'on'):
        composition, *ros_arguments = container_arguments(run_dir, specs, params_file)
        container = Node(package='cr_bringup', executable='container', output='screen',
                         arguments=[composition], ros_arguments=ros_arguments[1:] or None)
        return [container, RegisterEventHandler(OnProcessExit(
            target_action=container, on_exit=[Shutdown(reason='the colony has run its steps')]))]
    nodes = [Node(package=spec.package, executable=spec.executable, name=spec.node_name,
                  namespace=spec.namespace or None, parameters=[params_file, spec.params],
                  output='screen') for spec in specs]
    simulator = nodes[[s.name for s in specs].index(SIMULATOR)]
    return nodes + [RegisterEventHandler(OnProcessExit(
        target_action=simulator, on_exit=[Shutdown(reason='the colony has run its steps')]))]


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, default, text in ARGUMENTS] + [OpaqueFunction(function=_nodes)])
