"""The launch file names only packages, executables and parameter files that exist, and it
starts exactly the launcher's processes (namespaces, parameters, remappings).

The product needs neither ``launch`` nor ``launch_ros``, so this test gives the launch file
minimal stand-ins for the names it imports and records what it asks them for. The same file
under the real ``ros2 launch`` and ``launch_test``: test_ros2_tools.py and
test_mating*.launch.py (run by .ci/run, which builds the tools).
"""
import importlib.util
import json
from pathlib import Path
import sys
import types

from cr_bringup.graph import AUTH_KEY_BYTES, default_params_file, graph_nodes, ROBOTS
from cr_common.processes import find_executable
import pytest
import yaml

LAUNCH_FILE = Path(__file__).resolve().parent.parent / 'launch' / 'mating.launch.py'


class _Recorder:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _Node(_Recorder):
    pass


class _RegisterEventHandler(_Recorder):
    pass


class _LaunchConfiguration:
    values = {}

    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context.get(self.name, self.values[self.name])


@pytest.fixture
def launch_module(monkeypatch):
    fake = {name: types.ModuleType(name) for name in (
        'launch', 'launch.actions', 'launch.event_handlers', 'launch.substitutions',
        'launch_ros', 'launch_ros.actions')}
    fake['launch'].LaunchDescription = _Recorder
    for name in ('DeclareLaunchArgument', 'OpaqueFunction', 'Shutdown'):
        setattr(fake['launch.actions'], name, type(name, (_Recorder,), {}))
    fake['launch.actions'].RegisterEventHandler = _RegisterEventHandler
    fake['launch.event_handlers'].OnProcessExit = type('OnProcessExit', (_Recorder,), {})
    fake['launch.substitutions'].LaunchConfiguration = _LaunchConfiguration
    fake['launch_ros.actions'].Node = _Node
    for name, module in fake.items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location('mating_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _launch_actions(module, **overrides):
    description = module.generate_launch_description()
    actions = description.args[0]
    defaults = {a.args[0]: a.kwargs['default_value'] for a in actions[:-1]}
    assert set(overrides) <= set(defaults), 'not a launch argument'
    _LaunchConfiguration.values = {**defaults, **overrides}
    return actions[-1].kwargs['function'](context={})


def _nodes_of(actions) -> list:
    return [a for a in actions if isinstance(a, _Node)]


def _launch_nodes(module, **overrides):
    return _nodes_of(_launch_actions(module, **overrides))


def _by_name(nodes) -> dict:
    return {(n.kwargs['namespace'] or '') + '/' + n.kwargs['name']: n for n in nodes}


@pytest.mark.parametrize('overrides, foxglove_port', [
    ({}, None), ({'seed': '7', 'trials': '20', 'use_macros': 'false'}, None),
    ({'mode': 'realtime'}, None), ({'foxglove': 'true'}, 8765), ({'foxglove': '9001'}, 9001)])
def test_launch_file_starts_the_launchers_processes(launch_module, overrides, foxglove_port):
    nodes = _launch_nodes(launch_module, **overrides)
    specs = graph_nodes(seed=int(overrides.get('seed', 0)), trials=int(overrides.get('trials', 0)),
                        mode=overrides.get('mode', 'lockstep'),
                        use_macros=overrides.get('use_macros', 'true') == 'true',
                        foxglove_port=foxglove_port)
    assert len(nodes) == len(specs)
    keys = set()
    for node, spec in zip(nodes, specs):
        kw = node.kwargs
        assert (kw['package'], kw['executable']) == (spec.package, spec.executable)
        assert kw['name'] == spec.node_name        # named: the run's parameters outrank the file
        assert (kw['namespace'] or '') == spec.namespace
        params, expected = dict(kw['parameters'][1]), dict(spec.params)
        if spec.executable == 'ir_link':   # each launch its own key, the same for both links
            keys.add(params.pop('auth_key'))
            assert expected.pop('auth_key') not in keys
        assert params == expected
        assert dict(kw['remappings']) == spec.remaps
        assert Path(kw['parameters'][0]) == default_params_file()
    (key,) = keys
    assert len(bytes.fromhex(key)) == AUTH_KEY_BYTES


def test_every_package_executable_and_parameter_file_exists(launch_module):
    for node in _launch_nodes(launch_module, foxglove='true'):
        assert find_executable(node.kwargs['package'], node.kwargs['executable']).is_file()
        assert Path(node.kwargs['parameters'][0]).is_file()
    assert {ns for ns, _, _ in ROBOTS} == {n.kwargs['namespace']
                                           for n in _launch_nodes(launch_module)
                                           if n.kwargs['namespace']}


def test_a_configuration_file_reaches_the_nodes(launch_module, tmp_path):
    config = tmp_path / 'config.yaml'
    config.write_text('learner:\n  alpha: 0.2\nir:\n  range: 1.1\n')
    nodes = {n.kwargs['name'] if not n.kwargs['namespace'] else
             n.kwargs['namespace'] + '/' + n.kwargs['name']: n.kwargs['parameters'][1]
             for n in _launch_nodes(launch_module, config=str(config))}
    assert nodes['simulator']['ir.range'] == 1.1
    assert nodes['/cr1/learner']['alpha'] == nodes['/cr2/learner']['alpha'] == 0.2


def test_parameter_file_covers_both_robots():
    params = yaml.safe_load(default_params_file().read_text())
    assert params['/cr1/learner']['ros__parameters']['role'] == 'sender'
    assert params['/cr2/learner']['ros__parameters']['role'] == 'receiver'
    for ns, robot_id, role in ROBOTS:
        ir = params[f'{ns}/ir_link']['ros__parameters']
        assert (ir['robot_id'], ir['partner_id'], ir['role']) == (robot_id, 3 - robot_id, role)


def _params(module, **overrides) -> dict:
    return {name: node.kwargs['parameters'][1]
            for name, node in _by_name(_launch_nodes(module, **overrides)).items()}


def test_every_launch_argument_takes_effect(launch_module, tmp_path):
    """Each argument, given a value other than its default, changes what the nodes get, as
    graph_nodes gives it.
    """
    base = _params(launch_module)
    assert '/recorder' not in base
    changed = {
        'seed': ('7', lambda p: p['/simulator']['seed'] == p['/cr1/learner']['seed'] == 7),
        'experiment': ('3', lambda p: p['/simulator']['experiment'] == 3
                       and p['/cr2/learner']['experiment'] == 3),
        'trials': ('12', lambda p: p['/simulator']['trials'] == 12),
        'mode': ('realtime', lambda p: p['/simulator']['mode'] == 'realtime'),
        'use_macros': ('false', lambda p: p['/cr1/learner'] != base['/cr1/learner']),
        'run_dir': (str(tmp_path), lambda p: p['/cr1/learner']['checkpoint'].startswith(
            str(tmp_path))),
        'record': ('true', lambda p: p['/recorder']['output'].endswith('/macros/bag')),
        'observers': ('2', lambda p: p['/simulator']['trial_event_subscribers']
                      == base['/simulator']['trial_event_subscribers'] + 2),
        'foxglove': ('9001', lambda p: '/foxglove_bridge' in p and '/foxglove_bridge' not in base),
        'sim': ('false', lambda p: '/simulator' not in p
                and p['/cr1/vision']['use_sim_time'] is False),
    }
    for name, (value, took_effect) in changed.items():
        assert took_effect(_params(launch_module, **{name: value})), name
    realtime = _params(launch_module, mode='realtime', real_time_factor='4.0')
    assert realtime['/simulator']['real_time_factor'] == 4.0
    params_file = tmp_path / 'params.yaml'
    params_file.write_text(default_params_file().read_text())
    for node in _launch_nodes(launch_module, params_file=str(params_file)):
        assert node.kwargs['parameters'][0] == str(params_file)
    arguments = {a.args[0] for a in launch_module.generate_launch_description().args[0][:-1]}
    assert arguments == set(changed) | {'real_time_factor', 'params_file', 'config',
                                        'composed', 'rt_priority'}


def test_a_recorded_launch_has_the_launchers_run_info(launch_module, tmp_path):
    params = _params(launch_module, record='true', seed='5', trials='4', run_dir=str(tmp_path))
    assert params['/recorder']['output'] == str(tmp_path / 'bag')
    assert json.loads(params['/recorder']['run_info']) == {
        'condition': 'macros', 'seed': 5, 'experiment': 0, 'trials': 4, 'mode': 'lockstep'}


def test_a_boolean_argument_that_is_neither_true_nor_false_is_refused(launch_module):
    with pytest.raises(ValueError, match='true or false'):
        _launch_nodes(launch_module, record='ture')


def test_the_launch_ends_when_the_simulator_exits(launch_module):
    actions = _launch_actions(launch_module, trials='3')
    (handler,) = [a for a in actions if isinstance(a, _RegisterEventHandler)]
    (on_exit,) = handler.args
    assert on_exit.kwargs['target_action'] is _by_name(_nodes_of(actions))['/simulator']
    (shutdown,) = on_exit.kwargs['on_exit']
    assert type(shutdown).__name__ == 'Shutdown'


def test_sim_false_starts_every_node_but_the_simulator_on_the_wall_clock(launch_module):
    actions = _launch_actions(launch_module, sim='false')
    assert not [a for a in actions if isinstance(a, _RegisterEventHandler)]   # runs on
    nodes = _by_name(_nodes_of(actions))
    expected = {f'{ns}/{n}' for ns, _, _ in ROBOTS for n in ('vision', 'learner', 'wheels',
                                                             'ir_link')}
    assert set(nodes) == expected
    for node in nodes.values():
        assert node.kwargs['parameters'][1]['use_sim_time'] is False
    learner = nodes['/cr1/learner'].kwargs['parameters'][1]
    assert 'compute_delay' in learner and 'delay_steps' not in learner     # realtime
    assert nodes['/cr1/wheels'].kwargs['parameters'][1].get('watchdog_timeout', 1.0) > 0


def test_each_run_gives_both_ir_links_one_new_key():
    def keys(**kwargs):
        return {s.namespace: s.params['auth_key'] for s in graph_nodes(**kwargs)
                if s.executable == 'ir_link'}
    first, second = keys(), keys(mode='realtime')
    assert set(first) == {ns for ns, _, _ in ROBOTS}
    assert len(set(first.values())) == len(set(second.values())) == 1
    assert first != second
    assert len(bytes.fromhex(first['/cr1'])) == AUTH_KEY_BYTES
    assert set(keys(auth_key='').values()) == {''}                     # no authentication
    assert set(keys(auth_key='ab' * 16).values()) == {'ab' * 16}


def test_composed_runs_the_same_nodes_in_one_container_that_ends_the_launch(
        launch_module, tmp_path):
    actions = _launch_actions(launch_module, composed='true', seed='4', trials='3',
                              run_dir=str(tmp_path), record='true')
    (node,) = _nodes_of(actions)
    kw = node.kwargs
    assert (kw['package'], kw['executable']) == ('cr_bringup', 'container')
    assert find_executable('cr_bringup', 'container').is_file()
    assert kw['ros_arguments'][0] == '--enclave'
    (composition,) = kw['arguments']
    assert Path(composition).parent == tmp_path / 'params'
    nodes = yaml.safe_load(Path(composition).read_text())['nodes']
    specs = graph_nodes(seed=4, trials=3, run_dir=tmp_path, record=True)
    assert sorted(n['name'] for n in nodes) == sorted(s.name for s in specs)
    learner = next(n for n in nodes if n['name'] == 'cr1/learner')
    files = [learner['arguments'][i + 1] for i, a in enumerate(learner['arguments'])
             if a == '--params-file']
    params = yaml.safe_load(Path(files[1]).read_text())['/cr1/learner']['ros__parameters']
    assert (params['seed'], params['role']) == (4, 'sender')
    (handler,) = [a for a in actions if isinstance(a, _RegisterEventHandler)]
    assert handler.args[0].kwargs['target_action'] is node


def test_rt_priority_runs_every_process_under_sched_fifo(launch_module, monkeypatch):
    import cr_common.processes as processes
    monkeypatch.setattr(processes.os, 'geteuid', lambda: 0)      # as root: allowed
    assert {n.kwargs.get('additional_env') is None for n in _launch_nodes(launch_module)} == \
        {True}
    nodes = _launch_nodes(launch_module, rt_priority='10')
    assert len(nodes) == 9 and all(n.kwargs['additional_env'] == {'CR_RT_PRIORITY': '10'}
                                   for n in nodes)
    (container,) = _launch_nodes(launch_module, rt_priority='10', composed='true')
    assert container.kwargs['additional_env'] == {'CR_RT_PRIORITY': '10'}
    with pytest.raises(ValueError, match='rt_priority must be an integer in'):
        _launch_nodes(launch_module, rt_priority='99')


def test_the_learners_delay_runs_at_the_realtime_clocks_pace(launch_module):
    nodes = _by_name(_launch_nodes(launch_module, mode='realtime', real_time_factor='2.5'))
    for ns, _, _ in ROBOTS:
        assert nodes[f'{ns}/learner'].kwargs['parameters'][1]['real_time_factor'] == 2.5
    lockstep = _by_name(_launch_nodes(launch_module))
    assert 'real_time_factor' not in lockstep['/cr1/learner'].kwargs['parameters'][1]
