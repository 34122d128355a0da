#!/usr/bin/env python3
r"""Supervision under fire: every node type killed outright (SIGKILL) at random moments.

For each node type -- simulator, learner, vision, wheels, ir_link, recorder -- one recorded
lockstep run of the experiment launcher (``python -m cr_bringup.experiment``, supervision on)
with ``--trials`` trials, in which a node of that type (for the robots' nodes, either robot's,
drawn) is killed ``--kills`` times: each time once the simulator has begun a drawn trial, after
a drawn delay of up to ``--max-delay`` s of wall time. Per type it reports:

* kills, node restarts and trials placed again (the launcher's ``summary.json``);
* trials completed (rows of ``trials.csv``), and trials lost (asked for minus completed);
* whether the bag is readable: closed, every chunk checked (``get_metadata(verify=True)``),
  no damage, and its trials (``cr_bag.analysis``) are those of ``trials.csv``; its files;
* whether those trials are the batch engine's (``cr_sim.trial.run_trials``), bit for bit;
* the launcher's exit code, and the node processes left behind once it has exited (orphans).

The moments are drawn from ``--seed`` (the same plan each time); the machine's load decides
where in a trial each kill lands. No figure here depends on speed.

    source install/setup.bash
    python benchmarks/bench_supervision.py --trials 20 --kills 3 \
        --out benchmarks/results/supervision.json
"""
from __future__ import annotations

import argparse
import csv
import json
import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import tempfile
import time

from cr_bag.analysis import trial_records
from cr_bag.reader import open_bag
from cr_bag.schema import BagError
from cr_bringup.graph_run import processes_of
from cr_learner.config import LearnerConfig
from cr_sim.config import load
from cr_sim.trial import run_trials

#: node type -> (package, executable, namespaces it runs in)
TYPES = {'simulator': ('cr_sim', 'simulator', ('',)),
         'learner': ('cr_learner', 'learner', ('/cr1', '/cr2')),
         'vision': ('cr_vision', 'vision', ('/cr1', '/cr2')),
         'wheels': ('cr_learner', 'wheels', ('/cr1', '/cr2')),
         'ir_link': ('cr_ir_link', 'ir_link', ('/cr1', '/cr2')),
         'recorder': ('cr_bag', 'recorder', ('',))}
SEED = 9


def node_pid(out: Path, package: str, executable: str, namespace: str):
    """The pid of the live node ``executable`` of ``namespace`` in the run, or None."""
    for pid, cmdline in processes_of(out).items():
        if f'/{package}/lib/{package}/{executable} ' not in cmdline:
            continue
        if namespace and f'__ns:={namespace} ' not in cmdline + ' ':
            continue
        return pid
    return None


def trial_begun(out: Path) -> int:
    """The trial the simulator is in or last ended (its state file), -1 before the first."""
    try:
        state = json.loads((out / 'macros' / 'simulator_state.json').read_text())
    except (OSError, ValueError):
        return -1
    return int(state.get('trial', -1))


def campaign(kind: str, trials: int, kills: int, max_delay: float, rng: random.Random,
             out: Path, log) -> dict:
    """One launcher run with ``kills`` kills of a node of type ``kind``."""
    package, executable, namespaces = TYPES[kind]
    moments = sorted(rng.sample(range(1, trials - 1), kills))
    plan = [(t, rng.uniform(0.0, max_delay), rng.choice(namespaces)) for t in moments]
    args = [sys.executable, '-m', 'cr_bringup.experiment', '--trials', str(trials),
            '--seed', str(SEED), '--conditions', 'macros', '--out', str(out),
            '--no-progress', '--max-restarts', str(kills + 2), '--isolated-domain']
    launcher = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL)
    done = []
    try:
        for trial, delay, namespace in plan:
            while launcher.poll() is None and trial_begun(out) < trial:
                time.sleep(0.05)
            time.sleep(delay)
            pid = None
            while launcher.poll() is None and pid is None:  # (a restart still under way)
                pid = node_pid(out, package, executable, namespace)
                if pid is None:
                    time.sleep(0.05)
            if pid is None:
                break
            os.kill(pid, signal.SIGKILL)
            done.append({'trial': trial_begun(out), 'delay_s': round(delay, 2),
                         'node': f'{namespace.strip("/")}/{executable}'.strip('/')})
        code = launcher.wait(timeout=3600)
    finally:
        if launcher.poll() is None:
            launcher.send_signal(signal.SIGTERM)
            launcher.wait()
    time.sleep(1.0)
    return {'code': code, 'kills': done, 'orphans': sorted(processes_of(out))}


def bag_figures(path: Path, rows: list) -> tuple[dict, object]:
    """Whether the bag is readable (closed, no damage, the trials of trials.csv), and its
    trial records.
    """
    try:
        reader = open_bag(path)
        info = reader.get_metadata(verify=True)
        records = trial_records(open_bag(path))
    except BagError as err:
        return {'readable': False, 'error': str(err)}, None
    same = [int(t) for t in records['trial']] == rows
    return {'readable': reader.closed and not info.damaged and same, 'closed': reader.closed,
            'damaged': len(info.damaged), 'files': list(info.relative_file_paths),
            'trials': int(records.shape[0]), 'messages': info.message_count}, records


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--trials', type=int, default=20, help='trials per run (20)')
    p.add_argument('--kills', type=int, default=3, help='kills per node type (3)')
    p.add_argument('--max-delay', type=float, default=2.0,
                   help='s after a trial began, at most, of a kill (2)')
    p.add_argument('--types', nargs='+', default=list(TYPES), choices=list(TYPES))
    p.add_argument('--seed', type=int, default=0, help='seed of the kill plan (0)')
    p.add_argument('--out', type=Path, default=None, help='summary JSON')
    args = p.parse_args()
    rng = random.Random(args.seed)
    learners = tuple(LearnerConfig(role=r, use_macros=True) for r in ('sender', 'receiver'))
    batch = run_trials(load().task('rendered'), learners, SEED, [0], args.trials)[0]
    print(f'supervision: {args.kills} SIGKILLs per node type, {args.trials} trials per run '
          f'(seed {SEED}), kill plan seed {args.seed}', flush=True)
    rows = []
    with tempfile.TemporaryDirectory(prefix='supervision_') as tmp:
        for kind in args.types:
            out = Path(tmp) / kind
            t0 = time.monotonic()
            with open(Path(tmp) / f'{kind}.log', 'wb') as log:
                result = campaign(kind, args.trials, args.kills, args.max_delay, rng, out, log)
            wall = time.monotonic() - t0
            summary = {}
            if (out / 'summary.json').exists():
                summary = json.loads((out / 'summary.json').read_text())
            sup = summary.get('supervision', {}).get('macros', {})
            done = []
            if (out / 'trials.csv').exists():
                with open(out / 'trials.csv', newline='') as f:
                    done = [int(r['trial']) for r in csv.DictReader(f)]
            bag, records = bag_figures(out / 'macros' / 'bag', done)
            row = {'type': kind, 'kills': len(result['kills']),
                   'restarts': len(sup.get('restarts', [])),
                   'placed_again': sup.get('replaced'),
                   'trials_completed': len(done), 'trials_lost': args.trials - len(done),
                   'identical_to_batch': records is not None
                   and records.tobytes() == batch.tobytes(),
                   'bag': bag, 'exit_code': result['code'], 'orphans': result['orphans'],
                   'stop': summary.get('stop', {}), 'killed': result['kills'],
                   'wall_s': round(wall, 1)}
            rows.append(row)
            print(f'{kind:<9} kills={row["kills"]} restarts={row["restarts"]} '
                  f'placed_again={row["placed_again"]} completed={row["trials_completed"]}/'
                  f'{args.trials} lost={row["trials_lost"]} '
                  f'batch_identical={row["identical_to_batch"]} '
                  f'bag_readable={bag["readable"]} files={len(bag.get("files", []))} '
                  f'exit={row["exit_code"]} orphans={len(row["orphans"])} wall={wall:.0f}s',
                  flush=True)
            if row['exit_code'] != 0 or not bag['readable']:
                print((Path(tmp) / f'{kind}.log').read_text(errors='replace')[-3000:])
    ok = all(r['kills'] == args.kills and r['trials_lost'] <= r['kills']
             and r['bag']['readable'] and not r['orphans'] and r['exit_code'] == 0
             for r in rows)
    kills = sum(r['kills'] for r in rows)
    print(f'{kills} kills, {sum(r["trials_lost"] for r in rows)} trials lost, '
          f'{sum(r["placed_again"] or 0 for r in rows)} placed again, '
          f'{sum(r["identical_to_batch"] for r in rows)}/{len(rows)} runs identical to the '
          f'batch engine, {sum(r["bag"]["readable"] for r in rows)}/{len(rows)} bags readable, '
          f'{sum(len(r["orphans"]) for r in rows)} orphans: {"PASSED" if ok else "FAILED"}')
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({'trials': args.trials, 'kills_per_type': args.kills,
                                        'seed': SEED, 'plan_seed': args.seed,
                                        'max_delay_s': args.max_delay, 'runs': rows,
                                        'passed': ok}, indent=1) + '\n')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
