"""Test-session set-up shared by every package's tests.

Every test run holds its own ROS_DOMAIN_ID (a lock file per id) with localhost-only discovery,
so two runs on one machine never see each other; node processes started by the tests inherit
it. Under pytest-xdist (scripts/test.sh) every worker holds one of its own. rclpy is always installed by scripts/setup.sh: a ROS test never skips for lack of it.
"""
import os
from pathlib import Path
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


def pytest_collection_modifyitems(config, items):
    """Tests that share a fixture of a wider scope than the function (one graph run of a
    module, a batch of experiments) run in one pytest-xdist worker (``--dist loadgroup``):
    the fixture is made once. Every other test goes to whichever worker is free.
    """
    for item in items:
        info = getattr(item, '_fixtureinfo', None)
        if info is None:
            continue
        shared = sorted(name for name in info.names_closure
                        for d in info.name2fixturedefs.get(name, ())
                        if d.scope != 'function' and d.baseid)
        if shared:
            module = item.nodeid.split('::')[0]
            item.add_marker(pytest.mark.xdist_group(f'{module}:{",".join(shared)}'))
