#!/usr/bin/env python3
"""Message faults on every topic of the lockstep graph: trials completed, retransmissions, and
the same trials as without faults.

For each drop probability of ``--drops`` (0 first, the reference, in the same run), the whole
graph runs ``--trials`` lockstep trials with that drop on every topic a node reads (through
the fault proxy, ``cr_common.faults``; ``--duplicate`` and ``--jitter`` may be added), with
the simulator's ``retransmit_after`` at ``--retransmit-after`` s. Printed per row: trials
completed, steps, steps retransmitted (a step sent again at least once), retransmissions,
messages dropped by the proxy, wall time, and whether the trial records are byte-identical
to the batch engine's (hence to the fault-free run).

    source install/setup.bash
    python benchmarks/faults.py --drops 0 0.01 0.05 0.2 --trials 10 \\
        --out benchmarks/results/faults.json
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from cr_bringup.graph import faultable_topics, graph_nodes
from cr_bringup.graph_run import GraphRun
from cr_common.faults import FaultSpec
from cr_common.processes import claim_domain_id
from cr_learner.config import LearnerConfig
from cr_sim.config import load
from cr_sim.trial import run_trials


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--drops', type=float, nargs='+', default=[0.0, 0.01, 0.05, 0.2])
    p.add_argument('--duplicate', type=float, default=0.0, help='duplicate probability (0)')
    p.add_argument('--jitter', type=float, default=0.0, help='s of uniform delay (0)')
    p.add_argument('--trials', type=int, default=10, help='trials per row (10)')
    p.add_argument('--seed', type=int, default=28, help='seed (28)')
    p.add_argument('--retransmit-after', type=float, default=0.1, help='s (0.1)')
    p.add_argument('--timeout', type=float, default=3600.0, help='s per row (3600)')
    p.add_argument('--out', type=Path, default=None, help='summary JSON')
    args = p.parse_args()
    domain, _lock = claim_domain_id()
    learners = tuple(LearnerConfig(role=r, use_macros=True) for r in ('sender', 'receiver'))
    expected = run_trials(load().task('rendered'), learners, args.seed, [0], args.trials)[0]
    print(f'faults: seed {args.seed}, {args.trials} trials ({int(expected["steps"].sum())} '
          f'steps), retransmit_after {args.retransmit_after} s, ROS_DOMAIN_ID={domain}',
          flush=True)
    rows = []
    header = (f'{"drop":>6}{"trials":>8}{"steps":>7}{"steps retx":>11}{"retx":>7}'
              f'{"dropped":>9}{"msgs":>8}{"wall s":>8}{"s/step":>8}{"identical":>10}')
    with tempfile.TemporaryDirectory(prefix='faults_') as tmp:
        for drop in args.drops:
            spec = FaultSpec(drop=drop, duplicate=args.duplicate, jitter=args.jitter)
            faults = {t: spec for t in faultable_topics()} if spec.active else None
            run_dir = Path(tmp) / f'drop{drop:g}'
            t0 = time.monotonic()
            run = GraphRun(graph_nodes(seed=args.seed, trials=args.trials, use_macros=True,
                                       run_dir=run_dir, observers=1, faults=faults,
                                       fault_seed=1,
                                       retransmit_after=args.retransmit_after), run_dir)
            try:
                run.wait_finished(timeout=args.timeout)
                completed = True
            except Exception as err:          # noqa: BLE001 -- a row that fails is a figure
                print(f'drop {drop}: {err}', flush=True)
                completed = False
            finally:
                wall = time.monotonic() - t0
                codes = run.close(check=False)
            proxy = run.diagnostics.get('/fault_proxy', {})
            dropped = sum(int(v) for k, v in proxy.items() if k.endswith('_dropped'))
            relayed = sum(int(v) for k, v in proxy.items() if k.endswith('_relayed'))
            records = run.record_array()[0]
            n = len(records)
            steps = int(records['steps'].sum())
            row = {'drop': drop, 'duplicate': args.duplicate, 'jitter': args.jitter,
                   'trials_completed': n, 'trials': args.trials, 'steps': steps,
                   'steps_retransmitted': int(run.counter('/simulator', 'steps_retransmitted')),
                   'retransmits': int(run.counter('/simulator', 'retransmits')),
                   'messages_dropped': dropped, 'messages_relayed': relayed,
                   'wall_s': round(wall, 1), 'wall_s_per_step': round(wall / max(steps, 1), 3),
                   'identical_to_batch': completed and records.tobytes() == expected.tobytes(),
                   'clean_exit': all(c == 0 for c in codes.values())}
            rows.append(row)
            if len(rows) == 1:
                print(header)
            print(f'{drop:>6.2f}{n:>8}{steps:>7}{row["steps_retransmitted"]:>11}'
                  f'{row["retransmits"]:>7}{dropped:>9}{relayed:>8}{wall:>8.0f}'
                  f'{row["wall_s_per_step"]:>8.3f}{str(row["identical_to_batch"]):>10}',
                  flush=True)
    ok = all(r['identical_to_batch'] and r['trials_completed'] == args.trials for r in rows)
    print(('PASSED' if ok else 'FAILED') + ': every row completed its trials, identical to the '
          'batch engine (so to the fault-free row)')
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({'seed': args.seed, 'retransmit_after':
                                        args.retransmit_after, 'rows': rows,
                                        'passed': ok}, indent=1) + '\n')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
