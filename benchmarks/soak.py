#!/usr/bin/env python3
"""Soak: many lockstep trials in one run; every node's memory over the run, and no stall.

Starts the whole graph (as the experiment launcher does, through ``GraphRun``) for
``--trials`` lockstep trials with macros and samples the resident set size (RSS) of every node
process every ``--every`` s (psutil when installed, else ``/proc/<pid>/status``). Prints per
node: the RSS after warm-up (when ``--warmup`` of the trials have ended), the final RSS (the
last sample before the simulator is done), the peak and the growth in percent; and the
longest time without a new trial (a stall: no trial for ``--stall`` s fails the run).

    source install/setup.bash
    nohup python benchmarks/soak.py --trials 3000 --out benchmarks/results/soak.json &

Goal (issue 12): RSS of every node grows by at most 10 % after warm-up; no stall. The summary
(``--out``, JSON) and a table are written; per-sample data go to ``<out>.samples.csv``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from cr_bringup.graph import graph_nodes
from cr_bringup.graph_run import GraphRun
from cr_common.processes import claim_domain_id

try:
    import psutil
except ImportError:          # /proc is enough on Linux
    psutil = None


def rss_bytes(pid: int) -> int | None:
    """The resident set size of process ``pid`` in bytes (None when it is gone)."""
    try:
        if psutil is not None:
            return psutil.Process(pid).memory_info().rss
        with open(f'/proc/{pid}/status') as f:
            for line in f:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError) if psutil is None else (OSError, psutil.Error):
        return None
    return None


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--trials', type=int, default=3000, help='lockstep trials (3000)')
    p.add_argument('--seed', type=int, default=1, help="the study's seed (1)")
    p.add_argument('--every', type=float, default=10.0, help='s between RSS samples (10)')
    p.add_argument('--warmup', type=float, default=0.1,
                   help='fraction of the trials after which the warm-up RSS is taken (0.1)')
    p.add_argument('--stall', type=float, default=600.0,
                   help='s without a new trial that count as a stall (600)')
    p.add_argument('--record', action='store_true', help='record the run (bag in --run-dir)')
    p.add_argument('--run-dir', type=Path, default=None, help='run folder (a temporary one)')
    p.add_argument('--out', type=Path, default=Path('benchmarks/results/soak.json'),
                   help='summary JSON (benchmarks/results/soak.json)')
    args = p.parse_args()
    domain, _lock = claim_domain_id()
    run_dir = args.run_dir or Path(tempfile.mkdtemp(prefix='soak_'))
    warm_trial = max(1, int(args.trials * args.warmup))
    print(f'soak: {args.trials} lockstep trials, seed {args.seed}, ROS_DOMAIN_ID={domain}, '
          f'run dir {run_dir}, RSS every {args.every:g} s, warm-up at trial {warm_trial}',
          flush=True)
    run = GraphRun(graph_nodes(seed=args.seed, trials=args.trials, use_macros=True,
                               run_dir=run_dir, observers=1, record=args.record,
                               run_info={'soak': True, 'seed': args.seed}), run_dir)
    names = list(run.group.processes)
    samples = []          # (wall s, trials ended, {name: rss})
    warm = None
    t0 = time.monotonic()
    last_trial_wall, last_count, longest_gap = t0, 0, 0.0
    next_sample = t0
    stalled = False
    try:
        while 'simulator' not in run.group.exited():
            now = time.monotonic()
            if len(run.ends) != last_count:
                last_count, last_trial_wall = len(run.ends), now
            longest_gap = max(longest_gap, now - last_trial_wall) if last_count else longest_gap
            if last_count and now - last_trial_wall > args.stall:
                stalled = True
                print(f'soak: STALL: no trial for {args.stall:g} s after {last_count}',
                      flush=True)
                break
            if now >= next_sample:
                next_sample = now + args.every
                rss = {n: rss_bytes(run.group.processes[n].pid) for n in names}
                samples.append((round(now - t0, 1), len(run.ends), rss))
                if warm is None and len(run.ends) >= warm_trial:
                    warm = samples[-1]
                if len(samples) % 30 == 1:
                    print(f'soak: {now - t0:7.0f} s, {len(run.ends)} trials, RSS MiB '
                          + ' '.join(f'{n}={(v or 0) / 2**20:.0f}' for n, v in rss.items()),
                          flush=True)
            failed = run.failed()
            if failed:
                print(f'soak: FAILED: {failed}', flush=True)
                break
            run.executor.spin_once(timeout_sec=0.05)
        wall = time.monotonic() - t0
        retransmits = run.counter('/simulator', 'retransmits')
    finally:
        codes = run.close(check=False)
    final = samples[-1] if samples else None
    nodes = {}
    for n in names:
        w = warm[2].get(n) if warm else None
        f = final[2].get(n) if final else None
        peak = max((s[2].get(n) or 0) for s in samples) if samples else None
        nodes[n] = {'warmup_rss_mib': w and round(w / 2**20, 1),
                    'final_rss_mib': f and round(f / 2**20, 1),
                    'peak_rss_mib': peak and round(peak / 2**20, 1),
                    'growth_pct': round(100.0 * (f - w) / w, 2) if w and f else None}
    growths = [v['growth_pct'] for v in nodes.values() if v['growth_pct'] is not None]
    summary = {
        'trials_requested': args.trials, 'trials_ended': len(run.ends), 'seed': args.seed,
        'recorded': args.record, 'wall_s': round(wall, 1),
        'steps': int(sum(e.steps for e in run.ends.values())),
        'warmup_at_trial': warm_trial, 'warmup_at_s': warm and warm[0],
        'final_at_trial': final and final[1], 'final_at_s': final and final[0],
        'longest_s_without_a_trial': round(longest_gap, 1), 'stalled': stalled,
        'retransmits': retransmits, 'exit_codes': codes,
        'max_growth_pct': max(growths) if growths else None,
        'goal': 'every node RSS growth <= 10 % after warm-up; no stall',
        'nodes': nodes}
    ok = (not stalled and len(run.ends) == args.trials and growths
          and max(growths) <= 10.0 and all(c == 0 for c in codes.values()))
    summary['passed'] = bool(ok)
    print(f'\n{"node":<14}{"warm-up MiB":>12}{"final MiB":>11}{"peak MiB":>10}{"growth %":>10}')
    for n, v in nodes.items():
        print(f'{n:<14}{v["warmup_rss_mib"]!s:>12}{v["final_rss_mib"]!s:>11}'
              f'{v["peak_rss_mib"]!s:>10}{v["growth_pct"]!s:>10}')
    print(f'\n{len(run.ends)}/{args.trials} trials, {summary["steps"]} steps in {wall:.0f} s; '
          f'longest gap between trials {longest_gap:.1f} s; retransmits {retransmits:.0f}; '
          f'{"PASSED" if ok else "FAILED"}', flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(summary, indent=1) + '\n')
    with open(str(args.out) + '.samples.csv', 'w') as f:
        f.write('wall_s,trials,' + ','.join(names) + '\n')
        for t, k, rss in samples:
            f.write(f'{t},{k},' + ','.join(str(rss.get(n) or '') for n in names) + '\n')
    print(f'written {args.out}', flush=True)
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
