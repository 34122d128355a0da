#!/usr/bin/env bash
# The whole test suite, set-up included:  scripts/test.sh [pytest args]
# Test files run side by side in CR_TEST_WORKERS pytest-xdist workers (default 3; 0 = one
# process), each worker in a ROS domain of its own (conftest.py); the tests that share a
# module's fixture (e.g. one graph run) stay together in one worker, the others go to
# whichever worker is free.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
scripts/setup.sh
set +u; source install/setup.bash; set -u
exec python -m pytest -n "${CR_TEST_WORKERS:-3}" --dist loadgroup "$@"
