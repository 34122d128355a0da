"""ros2 launch cr_bringup mating.launch.py [seed:=0] [trials:=300] [mode:=lockstep] [use_macros:=true]

The whole mating-task graph for the two namespaces /cr1 (sender) and /cr2 (receiver): the
simulator and, per robot, vision, learner, wheels and ir_link, each its own process, with
config/mating.yaml. The processes are those of the experiment launcher
(``ros2 run cr_bringup experiment``): both come from ``cr_bringup.graph.graph_nodes``.
``foxglove:=true`` (or ``foxglove:=PORT``) adds the live view, as ``experiment --foxglove``.
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from cr_bringup.foxglove_bridge import DEFAULT_PORT
from cr_bringup.graph import default_params_file, graph_nodes

ARGUMENTS = (
    ('seed', '0', 'experiment seed'),
    ('trials', '0', 'trials to run (0 = until shut down)'),
    ('mode', 'lockstep', 'lockstep or realtime'),
    ('use_macros', 'true', 'learn with the three options'),
    ('run_dir', '', 'folder for checkpoints (and the bag when record is true)'),
    ('record', 'false', 'record the run to MCAP'),
    ('params_file', '', 'parameter file (default: cr_sim config/mating.yaml)'),
    ('foxglove', 'false', f'live view in Foxglove: true (port {DEFAULT_PORT}) or a port'),
)


def _truthy(text: str) -> bool:
    return text.strip().lower() in ('1', 'true', 'yes', 'on')


def _foxglove_port(text: str):
    """The live view's port: None when off, the default port for 'true', else the number."""
    text = text.strip().lower()
    if text.isdigit():
        return int(text)
    return DEFAULT_PORT if _truthy(text) else None


def _nodes(context):
    arg = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
    params_file = arg['params_file'] or str(default_params_file())
    specs = graph_nodes(seed=int(arg['seed']), trials=int(arg['trials']), mode=arg['mode'],
                        use_macros=_truthy(arg['use_macros']), run_dir=arg['run_dir'] or None,
                        record=_truthy(arg['record']),
                        foxglove_port=_foxglove_port(arg['foxglove']))
    return [Node(package=spec.package, executable=spec.executable,
                 namespace=spec.namespace or None, parameters=[params_file, spec.params],
                 remappings=list(spec.remaps.items()), output='screen')
            for spec in specs]


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, default, text in ARGUMENTS] + [OpaqueFunction(function=_nodes)])
