"""Ctrl-C in a terminal, without the ROS 2 tools: SIGINT to every process of a running graph,
twice (under ``ros2 launch`` a node gets the terminal's and launch's), stops each node with exit
code 0 and no traceback, with either executor of :func:`cr_common.node.run`; the recorder's
bag is closed. The same with the real ``ros2 launch``: test_mating_ctrl_c.launch.py.
"""
from __future__ import annotations

import os
import signal
import time

import pytest

from cr_bag.reader import open_bag
from cr_bringup.graph import graph_nodes
from cr_bringup.graph_run import GraphRun

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.mark.parametrize('executor', ['events', 'single'])
def test_sigint_twice_to_every_node_stops_the_graph_cleanly(tmp_path, monkeypatch, executor):
    monkeypatch.setenv('CR_EXECUTOR', executor)
    run = GraphRun(graph_nodes(seed=2, trials=0, run_dir=tmp_path, record=True, observers=1),
                   tmp_path)
    try:
        run.spin_until(lambda: 0 in run.ends, 600, 'the first trial to end')
        processes = dict(run.group.processes)
        assert len(processes) == 10
        for _ in range(2):              # the terminal's SIGINT, then launch's
            for proc in processes.values():
                os.killpg(proc.pid, signal.SIGINT)
            time.sleep(0.05)
        codes = {name: proc.wait(120) for name, proc in processes.items()}
    finally:
        run.close(check=False)
    for name in processes:
        log = run.group.log_text(name)
        assert codes[name] == 0, (name, log[-3000:])
        assert 'Traceback' not in log and 'KeyboardInterrupt' not in log, (name, log[-3000:])
    assert open_bag(tmp_path / 'bag').closed
