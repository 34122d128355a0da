"""Issue 2's first integration test: /cr1 and /cr2 exchange every cr_interfaces type over DDS.

Both link_check nodes run as the installed executables in their own processes; this test's
own node also reads both robots' samples and checks them field by field.
"""
import time

import pytest
import rclpy
from rclpy.node import Node

from cr_sim.link_check_node import LATCHED, MESSAGE_TYPES, sample_messages
from cr_sim.processes import ProcessGroup, ros_args

pytestmark = pytest.mark.ros


def test_two_namespaces_exchange_every_message(tmp_path):
    with ProcessGroup(tmp_path) as group:
        for robot_id, ns, partner in ((1, '/cr1', '/cr2'), (2, '/cr2', '/cr1')):
            group.start(ns, 'cr_sim', 'link_check', ros_args(
                namespace=ns, params={'robot_id': robot_id, 'partner': partner, 'timeout': 60.0}))

        rclpy.init()
        try:
            node = Node('link_check_observer')
            received = {}
            for ns in ('/cr1', '/cr2'):
                for msg_type in MESSAGE_TYPES:
                    node.create_subscription(
                        msg_type, f'{ns}/link_check/{msg_type.__name__}',
                        lambda m, key=(ns, msg_type): received.__setitem__(key, m), LATCHED)
            deadline = time.monotonic() + 60.0
            while len(received) < 2 * len(MESSAGE_TYPES) and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.1)
            node.destroy_node()
        finally:
            rclpy.shutdown()

        for robot_id, ns in ((1, '/cr1'), (2, '/cr2')):
            expected = sample_messages(robot_id)
            for msg_type in MESSAGE_TYPES:
                assert received.get((ns, msg_type)) == expected[msg_type], (ns, msg_type.__name__)

        for ns in ('/cr1', '/cr2'):
            code = group.wait(ns, timeout=60.0)
            assert code == 0, group.log_text(ns)
            assert 'verified 8 message types' in group.log_text(ns)
