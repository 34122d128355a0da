"""The tests' tooling: the IR channel (ir_channel.py, here), the publishers in a process of
their own (cr_common's test/publisher_process.py), and the ``ros`` fixture: this test's rclpy
context and executor, with ``add(node)`` and ``spin_until(predicate, timeout, what)``.
"""
from pathlib import Path
import sys
import time

import pytest

HERE = Path(__file__).resolve().parent
for folder in (HERE, HERE.parents[1] / 'cr_common' / 'test'):
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))


@pytest.fixture
def ros():
    from ir_channel import Channel
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    rclpy.init()
    executor = SingleThreadedExecutor()
    nodes = []

    def add(node):
        nodes.append(node)
        executor.add_node(node)
        return node

    def spin_until(predicate, timeout, what):
        deadline = time.monotonic() + timeout
        while not predicate():
            assert time.monotonic() < deadline, f'timed out after {timeout} s waiting for {what}'
            executor.spin_once(timeout_sec=0.05)

    yield add, spin_until
    for node in nodes:
        if isinstance(node, Channel):
            node.end_publishers()
        node.destroy_node()
    rclpy.shutdown()
