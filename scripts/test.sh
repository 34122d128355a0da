#!/usr/bin/env bash
# The whole test suite, set-up included:  scripts/test.sh [pytest args]
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
scripts/setup.sh
set +u; source install/setup.bash; set -u
exec python -m pytest "$@"
