#!/usr/bin/env python3
"""How fast can the realtime graph's clock run and still keep up? (issue 14, item 3)

For each real-time factor k, the full realtime graph (hardware-like profile by default: its
240 ms computational delay, asynchronous cameras, stochastic IR) runs for ``--seconds`` of
wall time; the simulator measures, on the graph's clock (sim time):

* the latency from a camera frame's stamp to the wheel command it caused, minus the
  profile's computational delay: the graph's own processing time, in sim ms (p50, p99);
* the jitter of each robot's 200 ms command period (p99 of |period - 200 ms|), sim ms.

At k, a wall-clock delay of d ms becomes k * d ms of sim time, so both figures grow with k
until the graph no longer keeps up. It keeps up while the excess latency p99 and the jitter
p99 stay within ``--budget-ms`` (10 ms, the realtime goal at 1x: 5 % of a control period).
The largest such k is the one to run long realtime studies at.

    source install/setup.bash
    python benchmarks/bench_realtime_factor.py [--factors 1 2 4 8] [--seconds 40] [--profile hardware]
"""
import argparse
import json
import tempfile
import time
from pathlib import Path

from cr_bringup.graph import graph_nodes
from cr_bringup.graph_run import GraphRun
from cr_common.processes import claim_domain_id
from cr_sim.config import load


def realtime_window(factor: float, seconds: float, config, seed: int, run_dir: Path) -> dict:
    """The simulator's command timing after ``seconds`` of wall time at real-time factor k."""
    run = GraphRun(graph_nodes(seed=seed, trials=0, mode='realtime', use_macros=True,
                               config=config, run_dir=run_dir, observers=1,
                               real_time_factor=factor), run_dir)
    try:
        end = time.monotonic() + seconds
        run.spin_until(lambda: time.monotonic() > end, seconds + 120, 'the realtime window')
        fresh = time.monotonic() + 1.5      # one more diagnostics period
        run.spin_until(lambda: time.monotonic() > fresh and '/simulator' in run.diagnostics,
                       60, 'the simulator diagnostics')
        return dict(run.diagnostics['/simulator'])
    finally:
        run.close()


def figures(d: dict, delay_ms: float) -> dict:
    """Excess latency and jitter over both robots (the worse of the two)."""
    out = {}
    for name in ('latency_p50_ms', 'latency_p99_ms', 'period_jitter_p99_ms', 'commands'):
        values = [float(d[f'{r}_{name}']) for r in ('cr1', 'cr2') if f'{r}_{name}' in d]
        out[name] = max(values) if values and name != 'commands' else sum(values)
    out['excess_p50_ms'] = out['latency_p50_ms'] - delay_ms
    out['excess_p99_ms'] = out['latency_p99_ms'] - delay_ms
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--factors', type=float, nargs='+', default=[1.0, 2.0, 4.0, 8.0])
    p.add_argument('--seconds', type=float, default=40.0, help='wall seconds per factor (40)')
    p.add_argument('--profile', default='hardware', help='configuration profile (hardware)')
    p.add_argument('--seed', type=int, default=1)
    p.add_argument('--budget-ms', type=float, default=10.0,
                   help='sim ms of excess latency p99 and jitter p99 that still keep up (10)')
    p.add_argument('--json', type=Path, default=None, help='also write the figures here')
    args = p.parse_args()
    config = load(data={'profile': args.profile})
    delay_ms = 1000.0 * config['control.delay']
    domain, _lock = claim_domain_id()
    print(f'realtime real-time factor benchmark, profile {args.profile} (computational delay '
          f'{delay_ms:.0f} ms), {args.seconds:.0f} s wall per factor, ROS_DOMAIN_ID={domain}')
    print(f'{"k":>5} {"commands":>8} {"excess p50":>11} {"excess p99":>11} {"jitter p99":>11}'
          '  (sim ms)')
    rows, best = [], None
    with tempfile.TemporaryDirectory() as tmp:
        for k in args.factors:
            d = figures(realtime_window(k, args.seconds, config, args.seed, Path(tmp) / f'k{k:g}'),
                        delay_ms)
            keeps = d['excess_p99_ms'] <= args.budget_ms and \
                d['period_jitter_p99_ms'] <= args.budget_ms
            best = k if keeps else best
            rows.append({'factor': k, **d, 'keeps_up': keeps})
            print(f'{k:5g} {d["commands"]:8.0f} {d["excess_p50_ms"]:11.2f} '
                  f'{d["excess_p99_ms"]:11.2f} {d["period_jitter_p99_ms"]:11.2f}  '
                  f'{"keeps up" if keeps else "falls behind"}', flush=True)
    print(f'largest real-time factor that keeps up (p99 <= {args.budget_ms:g} sim ms): '
          f'{best if best is not None else "none"}')
    if args.json:
        args.json.write_text(json.dumps({'profile': args.profile, 'seconds': args.seconds,
                                         'budget_ms': args.budget_ms, 'rows': rows,
                                         'largest_keeping_up': best}, indent=1))


if __name__ == '__main__':
    main()
