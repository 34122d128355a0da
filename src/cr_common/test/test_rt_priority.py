"""The real-time scheduler option of the process group (cr_common.processes.check_rt_priority).

A robot's nodes run under SCHED_FIFO so that the machine's other work cannot delay a control
period: each node process's own thread, from the moment its nodes are made, while the
middleware's threads made before keep the normal scheduler (cr_common.node.real_time);
``rt_priority`` is refused, with its reason, where the user may not have it.
"""
import os
import resource
import sys
import time

from cr_common import processes
from cr_common.processes import check_rt_priority, ProcessGroup
import pytest


@pytest.mark.parametrize('value', [-1, 99, True, 2.0, '5'])
def test_a_priority_out_of_range_is_refused(value):
    with pytest.raises(ValueError, match='rt_priority must be an integer in'):
        check_rt_priority(value)


def test_without_the_right_a_priority_is_refused_with_its_reason(monkeypatch):
    monkeypatch.setattr(processes.os, 'geteuid', lambda: 1000)
    monkeypatch.setattr(resource, 'getrlimit', lambda which: (0, 0))
    check_rt_priority(0)                                 # the normal scheduler: always
    with pytest.raises(ValueError, match=r'RLIMIT_RTPRIO of at least 10 \(ulimit -r is 0\)'):
        check_rt_priority(10)
    with pytest.raises(ValueError, match='RLIMIT_RTPRIO'):
        ProcessGroup('/nonexistent/never/made', rt_priority=10)
    monkeypatch.setattr(resource, 'getrlimit', lambda which: (20, 20))
    check_rt_priority(10)


def _may_use_fifo() -> bool:
    try:
        check_rt_priority(5)
        return True
    except ValueError:
        return False


#: A stand-in for a node process: what cr_common.node.run_nodes does once its nodes are made.
NODE = ('from cr_common.node import real_time; import threading, time; '
        't = threading.Thread(target=time.sleep, args=(60,), daemon=True); t.start(); '
        'real_time(); print(t.native_id, flush=True); time.sleep(60)')


def _node_thread_scheduler(group) -> tuple[int, int, int]:
    """(policy, priority of its node thread, policy of a thread it made before) of a node."""
    proc = group._spawn('node', [sys.executable, '-c', NODE])
    log = group.log_path('node')
    deadline = time.monotonic() + 60.0
    while not log.read_text().strip() and time.monotonic() < deadline:
        time.sleep(0.05)        # until it has switched (a poll with a bound, not a guess)
    before = int(log.read_text().split()[0])
    return (os.sched_getscheduler(proc.pid), os.sched_getparam(proc.pid).sched_priority,
            os.sched_getscheduler(before))


@pytest.mark.skipif(not _may_use_fifo(), reason='this user may not use SCHED_FIFO')
def test_the_group_runs_each_node_thread_under_sched_fifo_once_its_nodes_are_made(tmp_path):
    with ProcessGroup(tmp_path, rt_priority=5) as group:
        assert group.env['CR_RT_PRIORITY'] == '5'
        assert _node_thread_scheduler(group) == (os.SCHED_FIFO, 5, os.SCHED_OTHER)
    with ProcessGroup(tmp_path / 'normal') as group:
        assert 'CR_RT_PRIORITY' not in group.env
        assert _node_thread_scheduler(group)[0] == os.SCHED_OTHER
