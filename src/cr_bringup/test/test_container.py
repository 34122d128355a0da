"""The composed mode (cr_bringup.container): every node of the graph in one process, with the
names, topics and parameters it has in a process of its own; a composition it cannot run is
refused in one line.
"""
from __future__ import annotations

import os
import stat
import subprocess

from cr_bringup import container
from cr_bringup.graph import default_params_file, graph_nodes, ROBOTS
from cr_bringup.graph_run import CONTAINER, GraphRun
from cr_common.processes import find_executable
import pytest
from rclpy.parameter_client import AsyncParameterClient
from test_graph import graph_seen, ROBOT_TOPICS   # the separate processes' test
import yaml


def test_the_composition_holds_every_node_with_its_own_arguments(tmp_path):
    specs = graph_nodes(trials=3, run_dir=tmp_path, record=True, foxglove_port=0)
    args = container.container_arguments(tmp_path, specs, default_params_file())
    nodes = container.read_composition(args[0])
    assert args[1:] == ['--ros-args', '--enclave', specs[0].enclave]
    assert [n['name'] for n in nodes] == [s.name for s in specs if s.name != 'recorder'] + [
        'recorder']                       # the recorder last: it drains what the others sent
    by_name = {s.name: s for s in specs}
    for node in nodes:
        spec = by_name[node['name']]
        module, cls = node['component'].split(':')
        assert module.split('.')[0] == spec.package
        arguments = node['arguments']
        assert '--enclave' not in arguments       # the process's, not a node's
        files = [arguments[i + 1] for i, a in enumerate(arguments) if a == '--params-file']
        assert files[0] == str(default_params_file())
        assert yaml.safe_load(open(files[1])) == spec.params_yaml()
        assert stat.S_IMODE(os.stat(files[1]).st_mode) == 0o600     # the IR key is in it
        assert (f'__ns:={spec.namespace}' in arguments) == bool(spec.namespace)
    assert find_executable('cr_bringup', 'container').is_file()


@pytest.mark.parametrize('text, why', [
    (None, 'cannot read'), ('nodes: []', 'lists no nodes'), ('[1, 2]', 'lists no nodes'),
    ('nodes: [{component: "os:system", arguments: []}]', "not one of the graph's components"),
    ('nodes: [{component: "cr_vision.vision_node:VisionNode", arguments: 3}]', 'arguments'),
    (': : :', 'cannot read')])
def test_a_composition_it_cannot_run_is_refused_in_one_line(tmp_path, text, why):
    path = tmp_path / 'composition.yaml'
    if text is not None:
        path.write_text(text)
    with pytest.raises(ValueError, match=why):
        container.read_composition(path)
    out = subprocess.run([str(find_executable('cr_bringup', 'container')), str(path)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    assert out.stderr.startswith('[FATAL]') and len(out.stderr.splitlines()) == 1, out.stderr
    assert container.main(['container']) == 2        # no composition file: the usage


def test_a_node_that_cannot_be_composed_is_named():
    with pytest.raises(ValueError, match='cr_bag/replay is not a node the container can run'):
        container.component('cr_bag', 'replay')


def test_supervision_is_refused_in_the_composed_mode(tmp_path):
    with pytest.raises(ValueError, match='max_restarts must be 0'):
        GraphRun(graph_nodes(trials=1), tmp_path, max_restarts=1, composed=True)


@pytest.mark.ros
@pytest.mark.slow
def test_composed_nodes_have_the_names_topics_and_parameters_of_separate_ones(tmp_path):
    run = GraphRun(graph_nodes(seed=3, trials=2, run_dir=tmp_path, observers=1), tmp_path,
                   composed=True)
    try:
        assert list(run.group.processes) == [CONTAINER]
        run.spin_until(lambda: graph_seen(run), 120, 'every node and topic of the graph')
        for ns, _, _ in ROBOTS:
            for topic, type_name in ROBOT_TOPICS:
                assert run.topics[f'{ns}/{topic}'] == [type_name], f'{ns}/{topic}'
        for ns, _, role in ROBOTS:      # role from the shared file, seed from the run's own
            client = AsyncParameterClient(run.node, f'{ns}/learner')
            run.spin_until(lambda: client.services_are_ready(), 60, f'{ns}/learner parameters')
            future = client.get_parameters(['role', 'seed'])
            run.spin_until(future.done, 60, f'{ns}/learner parameters')
            values = future.result().values
            assert (values[0].string_value, values[1].integer_value) == (role, 3)
        run.wait_finished(timeout=600)
    finally:
        codes = run.close(check=False)
    assert codes == {CONTAINER: 0}, run.group.log_text(CONTAINER)[-3000:]
    assert sorted(run.records) == [0, 1]
    log = run.group.log_text(CONTAINER)
    assert 'Traceback' not in log, log[-3000:]
