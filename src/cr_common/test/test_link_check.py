"""Issue 2's first integration test: /cr1 and /cr2 exchange every cr_interfaces type over DDS.

Both link_check nodes run as the installed executables in their own processes; each checks
the samples of the other field by field against :func:`sample_messages` and calls the other's
``reset_trial`` service, and exits 0 only when all of it arrived intact.
"""
from cr_common.link_check_node import MESSAGE_TYPES
from cr_common.processes import ProcessGroup, ros_args
import pytest

pytestmark = pytest.mark.ros


def test_two_namespaces_exchange_every_message(tmp_path):
    with ProcessGroup(tmp_path) as group:
        for robot_id, ns, partner in ((1, '/cr1', '/cr2'), (2, '/cr2', '/cr1')):
            group.start(ns, 'cr_common', 'link_check', ros_args(
                namespace=ns, params={'robot_id': robot_id, 'partner': partner, 'timeout': 60.0}))
        for ns in ('/cr1', '/cr2'):
            code = group.wait(ns, timeout=90.0)
            assert code == 0, group.log_text(ns)
            assert f'verified {len(MESSAGE_TYPES)} message types' in group.log_text(ns)


def test_a_mismatched_sample_fails_the_check(tmp_path):
    """The partner of /cr1 claims to be robot 1 too: its samples differ from robot 2's."""
    with ProcessGroup(tmp_path) as group:
        for ns, partner in (('/cr1', '/cr2'), ('/cr2', '/cr1')):
            group.start(ns, 'cr_common', 'link_check', ros_args(
                namespace=ns, params={'robot_id': 1, 'partner': partner, 'timeout': 30.0}))
        # each waits for the other to take its samples before it goes, so both see the mismatch
        for ns in ('/cr1', '/cr2'):
            assert group.wait(ns, timeout=60.0) == 1, group.log_text(ns)
            assert 'expected' in group.log_text(ns), group.log_text(ns)
