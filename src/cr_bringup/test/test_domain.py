"""The launcher runs in the ROS domain of the shell that starts it, as every ROS 2 tool does: a
separate process in that domain sees all ten nodes of the graph, one in another domain none.
``--isolated-domain`` claims a domain of its own instead.
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys

from cr_common.processes import claim_domain_id, ProcessGroup
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

#: A seed whose first trial is short (53 steps; seed 0's has 287)
SHORT_SEED = 9
#: Every node of a recorded run, as ``ros2 node list`` names them.
GRAPH_NODES = {'/simulator', '/recorder', *(f'/{ns}/{node}' for ns in ('cr1', 'cr2')
                                            for node in ('vision', 'learner', 'wheels',
                                                         'ir_link'))}

#: A separate process that lists the nodes it sees until it sees ``wanted`` or ``wait`` s
#: have passed, then prints them as JSON.
LISTER = """
import json, sys, time
import rclpy
wanted, wait = set(json.loads(sys.argv[1])), float(sys.argv[2])
rclpy.init()
node = rclpy.create_node('domain_test_lister')
deadline = time.monotonic() + wait
seen = set()
while time.monotonic() < deadline and not wanted <= seen:
    rclpy.spin_once(node, timeout_sec=0.2)
    seen = {ns.rstrip('/') + '/' + name for name, ns in node.get_node_names_and_namespaces()}
print(json.dumps(sorted(seen)))
"""


def nodes_seen(env: dict, wait: float) -> set:
    out = subprocess.run([sys.executable, '-c', LISTER, json.dumps(sorted(GRAPH_NODES)),
                          str(wait)], env=env, capture_output=True, text=True,
                         timeout=wait + 120, check=True)
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


@pytest.fixture
def other_domain(monkeypatch):
    """A domain id no other run holds, other than the test session's; the session's stays."""
    session = os.environ['ROS_DOMAIN_ID']
    monkeypatch.setenv('ROS_DOMAIN_ID', session)        # restored after the test
    domain, lock = claim_domain_id()
    env = dict(os.environ)
    monkeypatch.setenv('ROS_DOMAIN_ID', session)
    assert str(domain) != session
    yield domain, env
    lock.close()


def test_a_process_in_the_launchers_domain_sees_all_ten_nodes(tmp_path, other_domain):
    """Composed (the ten nodes in one process: what the domain is, not how many processes
    start, is tested here; about half the CPU of separate processes).
    """
    domain, env = other_domain
    session_env = dict(os.environ)
    with ProcessGroup(tmp_path / 'logs', env=env) as group:
        group.start('experiment', 'cr_bringup', 'experiment', [
            '--trials', '1000', '--conditions', 'macros', '--no-progress', '--composed',
            '--out', str(tmp_path / 'run')])
        seen = nodes_seen(env, wait=300)
        assert GRAPH_NODES <= seen, (seen, group.log_text('experiment')[-3000:])
        assert not GRAPH_NODES & nodes_seen(session_env, wait=3)
        assert group.exited() == {}, group.log_text('experiment')[-3000:]
        codes = group.stop(timeout=60)
    log = group.log_text('experiment')
    assert f'ROS_DOMAIN_ID={domain}, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST' in log, log
    assert codes['experiment'] == 130, log[-3000:]     # Ctrl-C


def test_isolated_domain_claims_a_domain_of_its_own(tmp_path):
    env = {**os.environ, 'ROS_DOMAIN_ID': '0', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}
    out = subprocess.run(
        [sys.executable, '-m', 'cr_bringup.experiment', '--isolated-domain', '--trials', '1',
         '--seed', str(SHORT_SEED), '--conditions', 'macros', '--no-record', '--no-progress',
         '--composed', '--out', str(tmp_path)],
        env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    claimed = re.search(r'ROS_DOMAIN_ID=(\d+), ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST',
                        out.stdout)
    assert claimed, out.stdout
    assert claimed[1] not in ('0', os.environ['ROS_DOMAIN_ID'])   # not the shell's, not ours
