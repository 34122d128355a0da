"""The nodes under the real ROS 2 command-line tools, as a full ROS 2 install drives them:
``ros2 pkg executables``, ``ros2 run``, ``ros2 param``, ``ros2 node``. The product needs none
of them; where they are not installed these tests are skipped, saying so. ``.ci/run`` builds
the tools and runs these tests (and the ``launch_test`` launch tests, test_*.launch.py).
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time

from cr_bringup.graph import default_params_file, graph_nodes
from cr_evolution.colony import ColonyBatch
from cr_evolution.config import load
import numpy as np
import pytest

#: Set by .ci/run: the tools must be there, a missing one fails instead of skipping.
REQUIRED = bool(os.environ.get('CR_REQUIRE_ROS2_TOOLS'))
pytestmark = [pytest.mark.ros, pytest.mark.skipif(
    shutil.which('ros2') is None and not REQUIRED,
    reason='the ROS 2 command-line tools (ros2) are not installed here; .ci/run builds them '
           'and runs these tests')]


def ros2(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """One ``ros2`` command (never through the ros2 daemon: nothing is left running)."""
    return subprocess.run(['ros2', *args, '--no-daemon'] if args[0] in ('param', 'node')
                          else ['ros2', *args], capture_output=True, text=True, timeout=timeout)


def until(*args: str, want: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    """``ros2 ARGS`` again until its output holds ``want`` (the node is up and discovered:
    without the daemon each command discovers the graph anew).
    """
    deadline = time.monotonic() + timeout
    while True:
        out = ros2(*args)
        if (out.returncode == 0 and want in out.stdout) or time.monotonic() > deadline:
            return out
        time.sleep(1.0)


def test_ros2_pkg_executables_lists_every_node_of_the_graph(tmp_path):
    out = ros2('pkg', 'executables')
    assert out.returncode == 0, out.stderr
    listed = set(out.stdout.split('\n'))
    for spec in graph_nodes(record=True, run_dir=tmp_path):
        assert f'{spec.package} {spec.executable}' in listed
    assert 'cr_bringup experiment' in listed


def test_ros2_run_and_ros2_param_drive_a_learner(tmp_path):
    log = open(tmp_path / 'learner.log', 'wb')
    learner = subprocess.Popen(
        ['ros2', 'run', 'cr_learner', 'learner', '--ros-args', '-r', '__ns:=/cr1',
         '--params-file', str(default_params_file()), '-p', 'alpha:=0.25'],
        stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        alpha = until('param', 'get', '/cr1/learner', 'alpha', want='Double value is: 0.25')
        assert 'Double value is: 0.25' in alpha.stdout, alpha.stdout + alpha.stderr
        role = until('param', 'get', '/cr1/learner', 'role', want='String value')
        assert 'String value is: sender' in role.stdout         # from the parameter file
        listed = until('param', 'list', '/cr1/learner', want='alpha').stdout.split()
        assert {'alpha', 'gamma', 'lam', 'role', 'seed'} <= set(listed)
        described = until('param', 'describe', '/cr1/learner', 'alpha', want='alpha').stdout
        assert 'learning rate' in described
        nodes = until('node', 'list', want='/cr1/learner').stdout.split()
        assert '/cr1/learner' in nodes
        info = until('node', 'info', '/cr1/learner', want='Publishers').stdout
        assert '/cr1/learner/decision' in info and '/cr1/vision/state' in info
        assert learner.poll() is None, 'the learner ended while ros2 param queried it'
    finally:
        os.killpg(learner.pid, signal.SIGINT)     # Ctrl-C: to ros2 run and the node alike
        code = learner.wait(120)
        log.close()
    text = (tmp_path / 'learner.log').read_text(errors='replace')
    assert code == 0, text[-3000:]
    assert 'Traceback' not in text and 'KeyboardInterrupt' not in text, text[-3000:]


def test_ros2_launch_composed_runs_every_node_in_one_process(tmp_path):
    """``composed:=true``: ros2 node and ros2 param see the nodes of the separate processes."""
    log = open(tmp_path / 'launch.log', 'wb')
    launch = subprocess.Popen(
        ['ros2', 'launch', 'cr_bringup', 'mating.launch.py', 'composed:=true', 'seed:=2',
         f'run_dir:={tmp_path}'],
        stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        expected = [s.fully_qualified_name for s in graph_nodes()]
        nodes = until('node', 'list', want=expected[-1]).stdout.split()
        assert set(expected) <= set(nodes), nodes
        seed = until('param', 'get', '/cr2/learner', 'seed', want='Integer value')
        assert 'Integer value is: 2' in seed.stdout, seed.stdout + seed.stderr
        role = until('param', 'get', '/cr2/learner', 'role', want='String value')
        assert 'String value is: receiver' in role.stdout
        assert launch.poll() is None, 'the launch ended while ros2 node and param queried it'
        containers = [line for line in (tmp_path / 'launch.log').read_text().splitlines()
                      if 'process started' in line]
        assert len(containers) == 1 and 'container' in containers[0], containers
    finally:
        os.killpg(launch.pid, signal.SIGINT)     # Ctrl-C
        code = launch.wait(120)
        log.close()
    text = (tmp_path / 'launch.log').read_text(errors='replace')
    assert code == 0, text[-3000:]
    assert 'Traceback' not in text, text[-3000:]


@pytest.mark.parametrize('composed', ['false', 'true'])
def test_ros2_launch_colony_runs_four_robots_as_the_array_engine_does(tmp_path, composed):
    """``colony.launch.py robots:=4``: the colony's graph runs its steps, the launch ends by
    itself, and the world it leaves is the array engine's colony of the same seed; the same
    with every node in one process (``composed:=true``).
    """
    steps = 1000
    run_dir = tmp_path / 'not' / 'made' / 'yet'        # the launch makes it
    out = ros2('launch', 'cr_bringup', 'colony.launch.py', 'robots:=4', 'seed:=3',
               f'steps:={steps}', f'run_dir:={run_dir}', f'composed:={composed}', timeout=300)
    text = out.stdout + out.stderr
    assert out.returncode == 0, text[-3000:]
    assert f'{steps} steps done' in text and 'Traceback' not in text, text[-3000:]
    world = np.load(run_dir / 'world.npz')
    batch = ColonyBatch(load(sets=['colony.robots=4']), 3, [0], steps).run(chunk=steps)
    for name in ('poses', 'RI', 'CI', 'genomes'):
        assert np.array_equal(world[name], getattr(batch, name)), name
