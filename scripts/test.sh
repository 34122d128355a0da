#!/usr/bin/env bash
# The whole test suite, set-up included:  scripts/test.sh [pytest args]
# Test files run side by side in CR_TEST_WORKERS pytest-xdist workers (default 3; 0 = one
# process), each worker in a ROS domain of its own; the tests of a module that makes a fixture
# once for all of them (e.g. one graph run) go to one worker, every other test to whichever
# worker is free (conftest.py, pytest_xdist_make_scheduler).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
scripts/setup.sh
set +u; source install/setup.bash; set -u
exec python -m pytest -n "${CR_TEST_WORKERS:-3}" --dist load "$@"
