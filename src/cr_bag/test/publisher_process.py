"""A test's publisher in a process of its own, driven line by line over a pipe.

The recorder tests kill the recorder (SIGKILL, a full disk) while a test publisher still
holds samples that recorder has not acknowledged. Tearing such a reliable writer down in the
test process crashed it once (a segmentation fault in ``Node.destroy_node``, inside the
middleware, on a loaded machine), and with it the whole test run. Here the writer lives in a
child process that ends with ``os._exit`` after its last command: no teardown runs in a
process whose crash could take the tests with it.

Commands (one per line; each answered with one line):
  ``match N TIMEOUT``  spin until the publisher has matched N subscriptions -> ``matched``
                       (``unmatched`` after TIMEOUT s)
  ``send N PERIOD``     publish N messages, PERIOD s apart -> ``sent <total so far>``
"""
from __future__ import annotations

from pathlib import Path
import subprocess
import sys

#: The child: messages come from ``factory(k)`` of module ``streams`` beside this file.
CHILD = r"""
import importlib, os, sys, time
sys.path.insert(0, sys.argv[1])
import rclpy
from rclpy.node import Node
factory = getattr(importlib.import_module('streams'), sys.argv[2])
rclpy.init(args=['--ros-args', '--enclave', sys.argv[6]] if sys.argv[6] else None)
node = Node(sys.argv[3])
pub = node.create_publisher(type(factory(0)), sys.argv[4], int(sys.argv[5]))
sent = 0
print('ready', flush=True)
for line in sys.stdin:
    words = line.split()
    if not words:
        break
    if words[0] == 'match':
        deadline = time.monotonic() + float(words[2])
        while pub.get_subscription_count() < int(words[1]) and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        matched = pub.get_subscription_count() >= int(words[1])
        print('matched' if matched else 'unmatched', flush=True)
    elif words[0] == 'send':
        n, period = int(words[1]), float(words[2])
        for _ in range(n):
            pub.publish(factory(sent))
            sent += 1
            if period > 0:
                time.sleep(period)
        print(f'sent {sent}', flush=True)
sys.stdout.flush()
os._exit(0)
"""


class PublisherProcess:
    """``factory`` (a function name in ``streams.py``) publishing on ``topic`` from a child
    (a node of the ROS ``enclave``, if one is given).
    """

    def __init__(self, factory: str, topic: str, depth: int = 100, name: str = 'streamer',
                 timeout: float = 60.0, enclave: str = ''):
        self.timeout = timeout
        self.proc = subprocess.Popen(
            [sys.executable, '-c', CHILD, str(Path(__file__).parent), factory, name, topic,
             str(depth), enclave], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        self._expect('ready')

    def _expect(self, word: str) -> str:
        line = self.proc.stdout.readline()
        assert line.startswith(word), f'the publisher process said {line!r}, not {word!r}'
        return line

    def _ask(self, command: str, answer: str) -> str:
        self.proc.stdin.write(command + '\n')
        self.proc.stdin.flush()
        return self._expect(answer)

    def wait_for_subscriber(self, count: int = 1) -> None:
        self._ask(f'match {count} {self.timeout}', 'matched')

    def send(self, n: int, period: float = 0.002) -> int:
        """Publish ``n`` messages; the total sent so far."""
        line = self._ask(f'send {n} {period}', 'sent')
        return int(line.split()[1])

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
