#!/usr/bin/env bash
# The main job, set-up included:
#
#   scripts/main.sh [--runs N] [--trials N] [--graph-trials N] [--full] [--seed N]
#
# 1. the paper's simulation study with the batch engine (the compiled learner, world and
#    camera cores, both cores of the machine): N experiments of T trials, with and without
#    macros; the claims table, Fig 3 / Fig 4 analogues, actions per mating;
# 2. the same task on the ROS 2 node graph (9 processes over DDS, lockstep sim time), each
#    condition recorded to an MCAP bag; its trials are checked against the batch engine's
#    (same seed: the same trials);
# 3. the recorded bags analysed without the graph (the same results again).
# Each part writes one run folder under runs/, named after what ran (kind, conditions, seed,
# time). Defaults: 50 runs x 300 trials (the paper's), 40 graph trials per condition: a few
# minutes. --full runs the graph for 300 trials per condition as well.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
RUNS=50; TRIALS=300; GRAPH_TRIALS=40; SEED=0
while [ $# -gt 0 ]; do
  case "$1" in
    --runs) RUNS=$2; shift 2;;
    --trials) TRIALS=$2; shift 2;;
    --graph-trials) GRAPH_TRIALS=$2; shift 2;;
    --full) GRAPH_TRIALS=300; shift;;
    --seed) SEED=$2; shift 2;;
    -h|--help) sed -n 2,16p "$0"; exit 0;;
    *) echo "main.sh: unknown argument $1 (see --help)" >&2; exit 2;;
  esac
done
scripts/setup.sh
set +u; source install/setup.bash; set -u
t0=$(date +%s)
STAMP=$(date +%Y%m%d-%H%M%S)
BATCH=runs/batch__macros+no_macros__seed${SEED}__$STAMP
GRAPH=runs/graph__macros+no_macros__seed${SEED}__$STAMP
BAGS=runs/bags__macros+no_macros__seed${SEED}__$STAMP

echo; echo "== 1/3 batch engine: $RUNS runs x $TRIALS trials per condition -> $BATCH"
python -m cr_study.reproduce --runs "$RUNS" --trials "$TRIALS" --seed "$SEED" --out "$BATCH"

echo; echo "== 2/3 node graph: $GRAPH_TRIALS lockstep trials per condition -> $GRAPH"
status=0
python -m cr_bringup.experiment --isolated-domain --trials "$GRAPH_TRIALS" --seed "$SEED" --out "$GRAPH" || status=$?
if [ $status -eq 0 ]; then
  python -m cr_study.compare "$GRAPH" || status=$?
fi

echo; echo "== 3/3 the recorded bags, analysed without the graph -> $BAGS"
python -m cr_bag.cli analyze "$GRAPH/macros/bag" "$GRAPH/no_macros/bag" --out "$BAGS" || status=$?

echo; echo "main job done in $(( $(date +%s) - t0 )) s; results:"
find "$BATCH" "$GRAPH" "$BAGS" -maxdepth 1 \( -name '*.png' -o -name 'summary.json' -o -name 'trials.csv' \) 2>/dev/null | sort | sed 's/^/  /'
exit $status
