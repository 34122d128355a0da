#!/usr/bin/env bash
# The hardware-like profile on the realtime node graph (issue 14, item 3): 3 experiments x 100
# trials with macros and 3 x 83 without (the paper's hardware stop), recorded, at real-time
# factor K; then each bag analysed alone (cr_bag analyze) and compared with the batch study of
# the same profile (compare --bands).
#
#   studies/hardware/realtime.sh [K] [OUT] [EXPERIMENT ARGUMENTS...]
#       defaults: K=2, OUT=runs/hardware_realtime; the arguments go to every run of
#       cr_bringup.experiment, e.g. --rt-priority 10 (every node under SCHED_FIFO, so that
#       the machine's other work does not delay a control period) or --composed
#
# The batch study it is compared with:
#   python -m cr_study.reproduce --profile hardware --runs 50 --trials 300 --out OUT/batch
# At K the runs take about (100 trials ~ 1900 s + 83 trials ~ 4900 s of sim time) x 3 / K of
# wall time; benchmarks/bench_realtime_factor.py tells the largest K the machine keeps up with.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
K=${1:-2}
OUT=${2:-$ROOT/runs/hardware_realtime}
shift $(( $# < 2 ? $# : 2 ))
set +u; source "$ROOT/install/setup.bash"; set -u
mkdir -p "$OUT"
[ -f "$OUT/batch/trials.csv" ] || python -m cr_study.reproduce --profile hardware --runs 50 \
  --trials 300 --out "$OUT/batch" --quiet
for e in 0 1 2; do                     # interleaved: both conditions have runs early
  for spec in macros:100 no_macros:83; do
    cond=${spec%%:*}; trials=${spec##*:}
    run="$OUT/${cond}_e$e"
    [ -f "$run/trials.csv" ] && continue
    python -m cr_bringup.experiment --mode realtime --profile hardware --real-time-factor "$K" --conditions "$cond" \
      --trials "$trials" --seed 0 --experiment "$e" --out "$run" --no-progress --isolated-domain \
      "$@"
  done
done
for run in "$OUT"/macros_e* "$OUT"/no_macros_e*; do
  [ -d "$run" ] || continue
  python -m cr_bag.cli analyze "$run"/*/bag --out "$run/from_bag" >/dev/null || true
done
python -m cr_study.compare --bands "$OUT/batch" "$OUT"/macros_e*/from_bag "$OUT"/no_macros_e*/from_bag \
  --out "$OUT/bands" || true
# each run's command timing as its simulator last reported it (sim ms; latency = camera frame
# stamp -> the wheel command it caused, the computational delay included)
python - "$OUT" <<'PY'
import json, pathlib, sys
out = pathlib.Path(sys.argv[1])
timing = {}
for summary in sorted(out.glob('*_e*/summary.json')):
    for condition, report in json.loads(summary.read_text()).get('supervision', {}).items():
        timing[summary.parent.name] = {k: v for k, v in report.get('simulator', {}).items()
                                       if 'latency' in k or 'jitter' in k
                                       or k in ('steps', 'trials', 'clock_jumps')}
(out / 'latency.json').write_text(json.dumps(timing, indent=1, sort_keys=True) + '\n')
PY
