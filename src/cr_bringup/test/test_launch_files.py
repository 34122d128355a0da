"""The launch file names only packages, executables and parameter files that exist, and it
starts exactly the launcher's processes (namespaces, parameters, remappings).

``launch`` and ``launch_ros`` are not installable here, so this test gives the launch file
minimal stand-ins for the four names it imports and records what it asks them for; a full
ROS 2 install runs the same file with ``ros2 launch cr_bringup mating.launch.py``.
"""
import importlib.util
import sys
import types
from pathlib import Path

import pytest
import yaml

from cr_bringup.graph import AUTH_KEY_BYTES, ROBOTS, default_params_file, graph_nodes
from cr_common.processes import find_executable

LAUNCH_FILE = Path(__file__).resolve().parent.parent / 'launch' / 'mating.launch.py'


class _Recorder:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration:
    values = {}

    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context.get(self.name, self.values[self.name])


@pytest.fixture
def launch_module(monkeypatch):
    fake = {'launch': types.ModuleType('launch'), 'launch.actions': types.ModuleType('launch.actions'),
            'launch.substitutions': types.ModuleType('launch.substitutions'),
            'launch_ros': types.ModuleType('launch_ros'),
            'launch_ros.actions': types.ModuleType('launch_ros.actions')}
    fake['launch'].LaunchDescription = _Recorder
    fake['launch.actions'].DeclareLaunchArgument = _Recorder
    fake['launch.actions'].OpaqueFunction = _Recorder
    fake['launch.substitutions'].LaunchConfiguration = _LaunchConfiguration
    fake['launch_ros.actions'].Node = _Recorder
    for name, module in fake.items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location('mating_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _launch_nodes(module, **overrides):
    description = module.generate_launch_description()
    actions = description.args[0]
    defaults = {a.args[0]: a.kwargs['default_value'] for a in actions[:-1]}
    _LaunchConfiguration.values = {**defaults, **overrides}
    return actions[-1].kwargs['function'](context={})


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
    assert {ns for ns, _, _ in ROBOTS} == {n.kwargs['namespace'] for n in _launch_nodes(launch_module)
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
