"""Start link_check in /cr1 and /cr2 as separate processes and report whether they talk."""
import sys
import tempfile
import time

from cr_sim.processes import ProcessGroup, claim_domain_id, ros_args


def main() -> int:
    domain, _lock = claim_domain_id()
    print(f'link check: ROS_DOMAIN_ID={domain}, localhost-only discovery')
    with tempfile.TemporaryDirectory() as logs, ProcessGroup(logs) as group:
        t0 = time.monotonic()
        for robot_id, ns, partner in ((1, '/cr1', '/cr2'), (2, '/cr2', '/cr1')):
            group.start(ns, 'cr_sim', 'link_check',
                        ros_args(namespace=ns, params={'robot_id': robot_id, 'partner': partner}))
        codes = {ns: group.wait(ns, timeout=60.0) for ns in ('/cr1', '/cr2')}
        for ns, code in codes.items():
            print(f'{ns}: exit {code}: {group.log_text(ns).strip().splitlines()[-1]}')
        print(f'done in {time.monotonic() - t0:.1f} s')
        return 0 if all(c == 0 for c in codes.values()) else 1


if __name__ == '__main__':
    sys.exit(main())
