#!/usr/bin/env bash
# The calibration of the hardware-like profile (issue 18, item 2) on the paper's with-macro
# hardware run only, then the held-out test on the no-macro run. One worker, the batch engine.
#
#   studies/hardware/calibrate.sh [OUT]       (default: OUT=runs/calibration; a few minutes)
#
# 1. search: Optuna TPE (seed 0, 20 random points, then multivariate TPE), 200 evaluations of
#    24 experiments x 300 trials with macros, seed 1, trials capped at 600 steps;
# 2. select: the best 8 of the search again on 50 experiments of seed 2 (5000-step cap); the
#    lowest loss is OUT/point.json. Its values, rounded, were written by hand into the
#    'hardware' profile (cr_sim/config.py, PROFILES);
# 3. sensitivity: the profile's values and each moved -step and +step alone, 50 x 300 of seed 2;
# 4. predict (only after the profile was committed): the profile with macros, 50 x 300, and
#    without, 50 x 83 as the paper's hardware run, seed 0; OUT/prediction/prediction.json.
# The summaries committed under studies/hardware/calibration/ are these outputs (not the
# optuna journal, which lets a stopped search resume).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
OUT=${1:-$ROOT/runs/calibration}
set +u; source "$ROOT/install/setup.bash"; set -u
python -m cr_study.calibrate search --out "$OUT" --budget 200 --runs 24 --startup 20 --sampler-seed 0
python -m cr_study.calibrate select --out "$OUT" --top 8 --runs 50
python -m cr_study.calibrate sensitivity --out "$OUT" --runs 50
python -m cr_study.calibrate predict --out "$OUT/prediction" --runs 50
