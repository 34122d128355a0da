"""ros2 launch cr_bringup mating.launch.py [seed:=0] [trials:=300] [mode:=lockstep] [config:=FILE]

The whole mating-task graph for the two namespaces /cr1 (sender) and /cr2 (receiver): the
simulator and, per robot, vision, learner, wheels and ir_link, each its own process, with
config/mating.yaml and the run's configuration (``config:=FILE``, cr_sim.config; default our
reading of the paper). The processes are those of the experiment launcher
(``ros2 run cr_bringup experiment``): both come from ``cr_bringup.graph.graph_nodes``. Each
Node action is named, so that the run's parameters are given to that node by name and
outrank the file's sections. ``graph_nodes`` gives the two ir_links a new key for their
IR frames at each launch.
``foxglove:=true`` (or ``foxglove:=PORT``) adds the live view, as ``experiment --foxglove``.
``composed:=true`` runs every node in one process (``cr_bringup container``, as a ROS 2
component container: the same nodes, names, topics and parameters; the run's parameter files
go to ``run_dir`` or a new temporary folder).
``rt_priority:=P`` runs every node's thread under SCHED_FIFO at priority P from the moment its
nodes are made (``CR_RT_PRIORITY=P`` in its environment, cr_common.node.real_time;
cr_common.processes.check_rt_priority), ahead of the rest of the machine.
``sim:=false`` starts everything but the simulator, for real robots whose drivers speak the
contract of docs/hardware.md (realtime mode on the wall clock); the launch then runs until
it is shut down.

The launch ends with the run: when the simulator exits (its ``trials:=N`` done, or it failed)
launch shuts the other nodes down (SIGINT; each exits 0). ``record:=true`` records to
``<run_dir>/bag`` (``run_dir`` default:
``runs/launch__<condition>__seed<seed>__<time>/<condition>``).
Every argument: ``ros2 launch cr_bringup mating.launch.py --show-args``.
"""
from pathlib import Path
import tempfile

from cr_bringup.container import container_arguments
from cr_bringup.foxglove_bridge import DEFAULT_PORT
from cr_bringup.graph import default_params_file, graph_nodes
from cr_common.processes import check_rt_priority, RT_PRIORITY_ENV
from cr_sim.config import load
from cr_study.results import run_name
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, RegisterEventHandler, Shutdown
from launch.event_handlers import OnProcessExit
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

ARGUMENTS = (
    ('seed', '0', "the study's seed"),
    ('experiment', '0', 'the experiment of the study'),
    ('trials', '0', 'trials to run, then the launch ends (0 = until shut down)'),
    ('mode', 'lockstep', 'lockstep or realtime'),
    ('real_time_factor', '1.0', "realtime: the graph's clock runs this many times the wall's"),
    ('use_macros', 'true', 'learn with the three options'),
    ('run_dir', '', 'folder for checkpoints (and the bag when record is true)'),
    ('record', 'false', 'record the run to MCAP (<run_dir>/bag)'),
    ('params_file', '', 'parameter file (default: cr_bringup config/mating.yaml)'),
    ('config', '', "the run's configuration, YAML (cr_sim.config; default: the defaults)"),
    ('observers', '0', 'nodes outside the graph that must see every /trial_event '
                       '(the simulator waits for them before the first trial)'),
    ('foxglove', 'false', f'live view in Foxglove: true (port {DEFAULT_PORT}) or a port'),
    ('sim', 'true', 'start the simulator; false: real robots (docs/hardware.md), realtime'),
    ('composed', 'false', 'every node in one process (cr_bringup container)'),
    ('rt_priority', '0', 'every node under the real-time scheduler SCHED_FIFO at this priority '
                         '(each node thread, once made; root or ulimit -r; 0 = the normal '
                         'scheduler)'),
)


def _truthy(text: str) -> bool:
    value = text.strip().lower()
    if value not in ('1', 'true', 'yes', 'on', '0', 'false', 'no', 'off'):
        raise ValueError(f'a boolean launch argument must be true or false, got {text!r}')
    return value in ('1', 'true', 'yes', 'on')


def _foxglove_port(text: str):
    """The live view's port: None when off, the default port for 'true', else the number."""
    text = text.strip().lower()
    if text.isdigit():
        return int(text)
    return DEFAULT_PORT if _truthy(text) else None


def _nodes(context):
    arg = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
    params_file = arg['params_file'] or str(default_params_file())
    use_macros, record = _truthy(arg['use_macros']), _truthy(arg['record'])
    seed = int(arg['seed'])
    sim = _truthy(arg['sim'])
    mode = arg['mode'] if sim else 'realtime'     # real robots run on their own time
    condition = 'macros' if use_macros else 'no_macros'
    run_dir = arg['run_dir'] or None
    if record and run_dir is None:     # the launcher's layout: <run>/<condition>/bag
        run_dir = str(Path('runs') / run_name('launch', [condition], seed) / condition)
    run_info = {'condition': condition, 'seed': seed, 'experiment': int(arg['experiment']),
                'trials': int(arg['trials']), 'mode': mode}
    specs = graph_nodes(seed=seed, experiment=int(arg['experiment']),
                        trials=int(arg['trials']), mode=mode, use_macros=use_macros,
                        config=load(arg['config'] or None), run_dir=run_dir, record=record,
                        run_info=run_info, observers=int(arg['observers']),
                        real_time_factor=float(arg['real_time_factor']),
                        foxglove_port=_foxglove_port(arg['foxglove']), sim=sim)
    priority = int(arg['rt_priority'])
    check_rt_priority(priority)
    env = {RT_PRIORITY_ENV: str(priority)} if priority else None   # cr_common.node.real_time
    if _truthy(arg['composed']):
        folder = run_dir or tempfile.mkdtemp(prefix='cr_launch_')
        composition, *ros_arguments = container_arguments(folder, specs, params_file)
        container = Node(package='cr_bringup', executable='container', output='screen',
                         arguments=[composition], additional_env=env,
                         ros_arguments=ros_arguments[1:] or None)
        return [container] + ([] if not sim else [RegisterEventHandler(OnProcessExit(
            target_action=container,
            on_exit=[Shutdown(reason='the simulator has ended the run')]))])
    nodes = [Node(package=spec.package, executable=spec.executable, name=spec.node_name,
                  namespace=spec.namespace or None, parameters=[params_file, spec.params],
                  remappings=list(spec.remaps.items()), output='screen', additional_env=env,
                  ros_arguments=['--enclave', spec.enclave] if spec.enclave else None)
             for spec in specs]
    if not sim:
        return nodes
    simulator = nodes[[s.name for s in specs].index('simulator')]
    return nodes + [RegisterEventHandler(OnProcessExit(
        target_action=simulator, on_exit=[Shutdown(reason='the simulator has ended the run')]))]


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, default, text in ARGUMENTS] + [OpaqueFunction(function=_nodes)])
