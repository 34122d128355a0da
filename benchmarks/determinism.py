#!/usr/bin/env python3
"""Determinism of the lockstep graph: consecutive same-seed recorded runs, some under CPU stress.

Runs the whole graph ``--runs`` times in a row with the same seed (``--trials`` trials each,
recorded to MCAP), then ``--stressed`` times more with a busy process (a spin loop) on every
core, and optionally ``--faulty`` times with message faults on every topic (``--fault``).
Every run's trial records -- as the launcher follows them and as ``cr_bag analyze`` reads them
from the bag -- must be byte-identical to each other and to the batch engine's
(``cr_sim.trial.run_trials``) for the same seed.

    source install/setup.bash
    python benchmarks/determinism.py --runs 10 --stressed 5 --trials 12 \\
        --out benchmarks/results/determinism.json
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from cr_bag.analysis import trial_records
from cr_bag.reader import open_bag
from cr_bringup.graph import faultable_topics, graph_nodes
from cr_bringup.graph_run import GraphRun
from cr_common.faults import parse_faults
from cr_common.processes import claim_domain_id
from cr_learner.config import LearnerConfig
from cr_sim.config import load
from cr_sim.trial import run_trials


def batch_records(seed: int, trials: int):
    learners = tuple(LearnerConfig(role=r, use_macros=True) for r in ('sender', 'receiver'))
    return run_trials(load().task('rendered'), learners, seed, [0], trials)[0]


def spin_loops(n: int) -> list[subprocess.Popen]:
    """``n`` busy processes (one per core: the CPU stress)."""
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(n)]


def graph_run(seed: int, trials: int, run_dir: Path, faults=None) -> dict:
    """One recorded lockstep run: its records (launcher, bag) and simulator counters."""
    t0 = time.monotonic()
    run = GraphRun(graph_nodes(seed=seed, trials=trials, use_macros=True, run_dir=run_dir,
                               observers=1, record=True, faults=faults,
                               retransmit_after=0.1 if faults else None,
                               run_info={'seed': seed, 'condition': 'macros'}), run_dir)
    try:
        run.wait_finished(timeout=3600)
    finally:
        codes = run.close(check=False)
    bag = trial_records(open_bag(run_dir / 'bag'))
    return {'records': run.record_array()[0], 'bag': bag, 'codes': codes,
            'wall_s': time.monotonic() - t0,
            'retransmits': run.counter('/simulator', 'retransmits'),
            'steps_retransmitted': run.counter('/simulator', 'steps_retransmitted')}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--runs', type=int, default=10, help='unstressed runs (10)')
    p.add_argument('--stressed', type=int, default=5, help='runs under CPU stress (5)')
    p.add_argument('--faulty', type=int, default=0, help='runs with message faults (0)')
    p.add_argument('--fault', action='append', default=None,
                   help='faults of the faulty runs (drop=0.05,duplicate=0.05,jitter=0.01)')
    p.add_argument('--trials', type=int, default=12, help='trials per run (12)')
    p.add_argument('--seed', type=int, default=28, help='seed (28: short first trials)')
    p.add_argument('--out', type=Path, default=None, help='summary JSON')
    args = p.parse_args()
    domain, _lock = claim_domain_id()
    faults = parse_faults(args.fault or ['drop=0.05,duplicate=0.05,jitter=0.01'],
                          faultable_topics())
    expected = batch_records(args.seed, args.trials)
    cores = os.cpu_count() or 1
    print(f'determinism: seed {args.seed}, {args.trials} trials ({int(expected["steps"].sum())} '
          f'steps), {args.runs} runs + {args.stressed} with {cores} spin loops + '
          f'{args.faulty} with faults, ROS_DOMAIN_ID={domain}', flush=True)
    rows = []
    plan = ([('plain', None)] * args.runs + [('stressed', None)] * args.stressed
            + [('faults', faults)] * args.faulty)
    with tempfile.TemporaryDirectory(prefix='determinism_') as tmp:
        for k, (kind, f) in enumerate(plan):
            busy = spin_loops(cores) if kind == 'stressed' else []
            try:
                r = graph_run(args.seed, args.trials, Path(tmp) / f'run{k}', f)
            finally:
                for proc in busy:
                    proc.kill()
                    proc.wait()
            same = (r['records'].tobytes() == expected.tobytes()
                    and r['bag'].tobytes() == expected.tobytes())
            clean = all(c == 0 for c in r['codes'].values())
            rows.append({'run': k, 'kind': kind, 'identical_to_batch': same,
                         'bag_identical': r['bag'].tobytes() == expected.tobytes(),
                         'clean_exit': clean, 'wall_s': round(r['wall_s'], 1),
                         'retransmits': r['retransmits'],
                         'steps_retransmitted': r['steps_retransmitted']})
            print(f'run {k:2d} {kind:<9} identical={same} clean={clean} '
                  f'wall={r["wall_s"]:.0f}s retransmits={r["retransmits"]:.0f}', flush=True)
    ok = all(r['identical_to_batch'] and r['clean_exit'] for r in rows)
    summary = {'seed': args.seed, 'trials': args.trials,
               'steps': int(expected['steps'].sum()), 'cores_stressed': cores,
               'faults': {t: s.text() for t, s in list(faults.items())[:1]} if args.faulty
               else {}, 'runs': rows, 'all_identical': ok}
    print(f'{sum(r["identical_to_batch"] for r in rows)}/{len(rows)} runs identical to the '
          f'batch engine (launcher records and bag): {"PASSED" if ok else "FAILED"}')
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(summary, indent=1) + '\n')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
