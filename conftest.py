"""Test-session set-up shared by every package's tests.

Every test run holds its own ROS_DOMAIN_ID (a lock file per id) with localhost-only discovery,
so two runs on one machine never see each other; node processes started by the tests inherit
it. Under pytest-xdist (scripts/test.sh) every worker holds one of its own. rclpy is always
installed by scripts/setup.sh: a ROS test never skips for lack of it.
"""
import functools
import os
from pathlib import Path
import re
import sys

import pytest

ROOT = Path(__file__).resolve().parent
_DOMAIN_LOCK = None
#: launch_testing's launch tests (test_*.launch.py) are run by ``launch_test`` (.ci/run), not
#: by pytest: they need the ROS 2 launch tools, which the product does not.
collect_ignore_glob = ['*.launch.py']


def pytest_configure(config):
    global _DOMAIN_LOCK
    # the ROS-free cores import each other; make them importable even without colcon
    for pkg in ('cr_common', 'cr_learner', 'cr_vision', 'cr_ir_link', 'cr_sim', 'cr_evolution',
                'cr_bag', 'cr_study', 'cr_bringup'):
        path = str(ROOT / 'src' / pkg)
        if path not in sys.path:
            sys.path.append(path)
    from cr_common.processes import claim_domain_id
    if os.environ.get('PYTEST_XDIST_WORKER'):
        # each worker of pytest-xdist claims a domain of its own: one given for the run
        # (CR_ROS_DOMAIN_ID) is the controller's
        os.environ.pop('CR_ROS_DOMAIN_ID', None)
    domain, _DOMAIN_LOCK = claim_domain_id()
    os.environ.setdefault('MPLBACKEND', 'Agg')
    config.stash[DOMAIN_KEY] = domain


DOMAIN_KEY = pytest.StashKey[int]()


def pytest_report_header(config):
    return (f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')} "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')}")


#: A fixture made once for a whole module (or session): its module's tests share it.
_SHARED_FIXTURE = re.compile(r"@pytest\.fixture\(scope='(module|package|session)'")


@functools.lru_cache(maxsize=None)
def _shares_fixtures(path: str) -> bool:
    """Whether the test file ``path`` (relative to the root) defines a fixture of a wider scope
    than the function.
    """
    try:
        return bool(_SHARED_FIXTURE.search((ROOT / path).read_text()))
    except OSError:
        return False


@functools.lru_cache(maxsize=None)
def _cost(scope: str) -> int:
    """How long a unit of scheduling takes, roughly: 3 for a module sharing a slow fixture
    (a graph run), 2 for a test of a module with slow or ROS tests, 1 for the rest.
    """
    path = scope.split('::', 1)[0]
    try:
        text = (ROOT / path).read_text()
    except OSError:
        return 1
    if scope == path and 'pytest.mark.slow' in text:
        return 3
    return 2 if 'pytest.mark.slow' in text or 'pytest.mark.ros' in text else 1


def _scope(nodeid: str) -> str:
    """The unit of scheduling of a test: its module when the module shares a fixture, else
    the test itself.
    """
    path = nodeid.split('::', 1)[0]
    return path if _shares_fixtures(path) else nodeid


@pytest.hookimpl(optionalhook=True)     # a hook of pytest-xdist: without it, unused
def pytest_xdist_make_scheduler(config, log):
    """pytest-xdist's workers (scripts/test.sh): the tests of a module that defines a shared
    fixture (one graph run, one batch of experiments) go to one worker together, so that the
    fixture is made once; every other test goes alone to whichever worker is free. (xdist's own
    ``loadgroup`` would do this with marks, but it does not group under pytest 9.) The longest
    units go first (:func:`_cost`), so that the short ones fill the end and no worker is left
    with a graph run when the others are done.
    """
    from xdist.scheduler import LoadScopeScheduling

    class SharedFixtureScheduling(LoadScopeScheduling):
        ordered = False

        def _split_scope(self, nodeid: str) -> str:
            return _scope(nodeid)

        def _assign_work_unit(self, node) -> None:
            if not self.ordered:        # the queue is whole: longest first, else xdist's order
                self.ordered = True
                units = sorted(self.workqueue.items(), key=lambda unit: -_cost(unit[0]))
                self.workqueue.clear()
                self.workqueue.update(units)
            super()._assign_work_unit(node)
    return SharedFixtureScheduling(config, log)
