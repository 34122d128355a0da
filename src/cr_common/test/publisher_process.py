"""Test publishers in a process of their own, driven line by line over a pipe.

Some tests kill (SIGKILL) the node their publishers write to: the recorder, an IR link. Tearing
down, in the test process, a reliable writer that holds samples a killed reader will never
acknowledge crashed that process once (a segmentation fault in ``Node.destroy_node``, inside
the middleware, on a loaded machine), and with it the whole test run. These writers live in a
child process that ends with ``os._exit`` when the test is done with it: no teardown runs in a
process whose crash could take the tests with it. The tests of every package import this one
module (their conftest.py puts this folder on ``sys.path``).

:class:`PublisherProcess` holds one publisher per ``(message type, topic)``;
``publishers[i]`` stands in for an rclpy publisher (``publish``, ``get_subscription_count``).
The parent serializes each message; the child publishes the CDR bytes as they come.
"""
from __future__ import annotations

import subprocess
import sys
import time

from rclpy.serialization import serialize_message

#: The child: argv node name, QoS depth, ROS enclave ('' = none), then module:Type:topic per
#: publisher. Lines on stdin: ``pub I HEX`` (publish those CDR bytes on publisher I), ``count
#: I`` (answered with its subscription count), ``sync`` (answered ``ok`` once every line
#: before it was handled); stdin closed: ``os._exit(0)``.
CHILD = r"""
import importlib, os, sys
import rclpy
from rclpy.node import Node
rclpy.init(args=['--ros-args', '--enclave', sys.argv[3]] if sys.argv[3] else None)
node = Node(sys.argv[1])
pubs = []
for spec in sys.argv[4:]:
    module, name, topic = spec.split(':', 2)
    pubs.append(node.create_publisher(getattr(importlib.import_module(module), name), topic,
                                      int(sys.argv[2])))
print('ready', flush=True)
for line in sys.stdin:
    words = line.split()
    if not words:
        break
    if words[0] == 'pub':
        pubs[int(words[1])].publish(bytes.fromhex(words[2]))
    elif words[0] == 'count':
        print(pubs[int(words[1])].get_subscription_count(), flush=True)
    elif words[0] == 'sync':
        print('ok', flush=True)
sys.stdout.flush()
os._exit(0)
"""


class PublisherProcess:
    """Publishers of ``specs`` ((message type, topic), ...) in a child process (module doc),
    a node named ``name`` in the ROS ``enclave`` (if one is given).
    """

    def __init__(self, specs, name: str = 'test_publishers', depth: int = 100,
                 enclave: str = '', timeout: float = 60.0):
        self.timeout = timeout
        self.proc = subprocess.Popen(
            [sys.executable, '-c', CHILD, name, str(depth), enclave,
             *(f'{t.__module__}:{t.__name__}:{topic}' for t, topic in specs)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()
        assert line.startswith('ready'), f'the publisher process said {line!r}'
        self.publishers = [_Publisher(self, i) for i in range(len(specs))]

    def ask(self, line: str, answer: bool = False):
        self.proc.stdin.write(line + '\n')
        self.proc.stdin.flush()
        return self.proc.stdout.readline() if answer else None

    def sync(self) -> None:
        """Until the child has published everything sent to it so far."""
        assert self.ask('sync', answer=True).startswith('ok')

    def wait_for_subscriber(self, index: int = 0, count: int = 1) -> None:
        """Until publisher ``index`` counts ``count`` subscriptions (its side of the match)."""
        deadline = time.monotonic() + self.timeout
        while self.publishers[index].get_subscription_count() < count:
            assert time.monotonic() < deadline, 'the subscriber never matched'
            time.sleep(0.05)

    def send(self, make, first: int, n: int, period: float = 0.002, index: int = 0) -> int:
        """Publish ``make(k)`` for k in [first, first + n), ``period`` s apart, on publisher
        ``index``; returns first + n once the child has published them.
        """
        for k in range(first, first + n):
            self.publishers[index].publish(make(k))
            if period > 0:
                time.sleep(period)
        self.sync()
        return first + n

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()
            except BrokenPipeError:
                pass
            try:
                self.proc.wait(self.timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc.stdout.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class _Publisher:
    def __init__(self, owner: PublisherProcess, index: int):
        self.owner, self.index = owner, index

    def publish(self, msg) -> None:
        self.owner.ask(f'pub {self.index} {serialize_message(msg).hex()}')

    def get_subscription_count(self) -> int:
        return int(self.owner.ask(f'count {self.index}', answer=True))
