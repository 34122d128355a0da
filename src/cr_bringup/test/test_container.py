"""The composed mode (cr_bringup.container): every node of the graph in one process, with the
names, topics and parameters it has in a process of its own (a running composed graph's:
test_graph.py, whose lockstep run is composed); a composition it cannot run is refused in one
line.
"""
from __future__ import annotations

import os
import stat
import subprocess

from cr_bringup import container
from cr_bringup.graph import default_params_file, graph_nodes
from cr_bringup.graph_run import GraphRun
from cr_common.processes import find_executable
import pytest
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
