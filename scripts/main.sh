#!/usr/bin/env bash
# The main job, set-up included:
#
#   scripts/main.sh [--runs N] [--trials N] [--graph-trials N] [--full] [--out DIR]
#
# 1. the paper's simulation study with the batch engine (the learner and vision cores of the
#    nodes, both cores of the machine): N seeded experiments of T trials, with and without
#    macros; the claims table, Fig 3 / Fig 4 analogues, actions per mating;
# 2. the same task on the ROS 2 node graph (9 processes over DDS, lockstep sim time), each
#    condition recorded to an MCAP bag, then the bags analysed without the graph.
# Defaults: 50 runs x 300 trials (the paper's), 40 graph trials per condition: a few minutes.
# --full runs the graph for 300 trials per condition as well.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
RUNS=50; TRIALS=300; GRAPH_TRIALS=40; OUT="runs/$(date +%Y%m%d-%H%M%S)"
while [ $# -gt 0 ]; do
  case "$1" in
    --runs) RUNS=$2; shift 2;;
    --trials) TRIALS=$2; shift 2;;
    --graph-trials) GRAPH_TRIALS=$2; shift 2;;
    --full) GRAPH_TRIALS=300; shift;;
    --out) OUT=$2; shift 2;;
    -h|--help) sed -n 2,13p "$0"; exit 0;;
    *) echo "main.sh: unknown argument $1 (see --help)" >&2; exit 2;;
  esac
done
scripts/setup.sh
set +u; source install/setup.bash; set -u
t0=$(date +%s)

echo; echo "== 1/3 batch engine: $RUNS runs x $TRIALS trials per condition -> $OUT/batch"
python -m cr_study.reproduce --runs "$RUNS" --trials "$TRIALS" --out "$OUT/batch"

echo; echo "== 2/3 node graph: $GRAPH_TRIALS lockstep trials per condition -> $OUT/graph"
status=0
python -m cr_bringup.experiment --trials "$GRAPH_TRIALS" --out "$OUT/graph" || status=$?

echo; echo "== 3/3 the recorded bags, analysed without the graph -> $OUT/graph/from_bags"
python -m cr_bag.cli analyze "$OUT/graph/macros/bag" "$OUT/graph/no_macros/bag" \
  --out "$OUT/graph/from_bags" || status=$?

echo; echo "main job done in $(( $(date +%s) - t0 )) s; results under $OUT:"
find "$OUT" -maxdepth 3 \( -name '*.png' -o -name 'summary.json' -o -name 'trials.csv' \) | sort | sed 's/^/  /'
exit $status
