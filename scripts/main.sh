#!/usr/bin/env bash
# The main job, set-up included:  scripts/main.sh [ARGS]
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
scripts/setup.sh
set +u; source install/setup.bash; set -u
exec python -m cr_sim.link_check_demo "$@"
