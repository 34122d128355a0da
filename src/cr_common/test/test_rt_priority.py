"""The real-time scheduler option of the process group (cr_common.processes.check_rt_priority).

A robot's nodes run under SCHED_FIFO so that the machine's other work cannot delay a control
period; ``rt_priority`` is refused, with its reason, where the user may not have it.
"""
import os
import resource
import sys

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


@pytest.mark.skipif(not _may_use_fifo(), reason='this user may not use SCHED_FIFO')
def test_the_group_starts_its_processes_under_sched_fifo(tmp_path):
    sleeper = [sys.executable, '-c', 'import time; time.sleep(60)']    # SIGINT ends it at once
    with ProcessGroup(tmp_path, rt_priority=5) as group:
        proc = group._spawn('sleeper', sleeper)
        assert os.sched_getscheduler(proc.pid) == os.SCHED_FIFO
        assert os.sched_getparam(proc.pid).sched_priority == 5
    with ProcessGroup(tmp_path / 'normal') as group:
        proc = group._spawn('sleeper', sleeper)
        assert os.sched_getscheduler(proc.pid) == os.SCHED_OTHER
