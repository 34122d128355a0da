#!/usr/bin/env python3
"""The README's test command, run again and again: does it ever flake, and how long does it take?

Runs ``scripts/test.sh`` ``--quiet-runs`` times on the machine as it is, then ``--load-runs``
times with every core kept busy by a load generator (``stress-ng --cpu N`` when it is
installed, else N Python processes spinning), and prints one line per run (exit code, the
pytest summary line, wall time, and the CPU time the hypervisor of a virtual machine took
for others, steal) and a summary; ``--out`` writes them as JSON too. A run is
green when its exit code is 0.

    python benchmarks/suite_repeat.py --quiet-runs 10 --load-runs 3
        --out benchmarks/results/suite_repeat.json [-- extra pytest args]
"""
from __future__ import annotations

import argparse
import json
import multiprocessing
import os
from pathlib import Path
import re
import shutil
import subprocess
import sys
import time

ROOT = Path(__file__).resolve().parents[1]
#: pytest's last line, framed in '=' or not (-q)
SUMMARY = re.compile(r'^=*\s*(\d+ .*\b(passed|failed|error)\b.*) in [0-9.]+s\b.*$')


def _spin() -> None:
    while True:
        pass


class Load:
    """Every core busy while the context is open."""

    def __init__(self, cores: int):
        self.cores = cores
        self.procs: list = []
        self.kind = 'stress-ng' if shutil.which('stress-ng') else 'python'

    def __enter__(self):
        if self.kind == 'stress-ng':
            self.procs = [subprocess.Popen(['stress-ng', '--cpu', str(self.cores), '--quiet'],
                                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
        else:
            for _ in range(self.cores):
                p = multiprocessing.Process(target=_spin, daemon=True)
                p.start()
                self.procs.append(p)
        return self

    def __exit__(self, *exc):
        for p in self.procs:
            p.terminate()
        for p in self.procs:
            p.wait() if self.kind == 'stress-ng' else p.join()


def cpu_times() -> tuple[int, int] | None:
    """(steal, total) jiffies of every CPU since boot (Linux), or None."""
    try:
        with open('/proc/stat') as f:
            fields = [int(v) for v in f.readline().split()[1:9]]
    except (OSError, ValueError):
        return None
    return fields[7], sum(fields)


def steal_percent(before, after) -> float | None:
    """The share of CPU time the hypervisor took for other guests between two cpu_times():
    a virtual machine's runs are slower by it, whatever the suite does.
    """
    if before is None or after is None or after[1] == before[1]:
        return None
    return round(100.0 * (after[0] - before[0]) / (after[1] - before[1]), 1)


def one_run(k: int, loaded: bool, extra: list[str], log_dir: Path) -> dict:
    log = log_dir / f'run_{k:02d}{"_load" if loaded else ""}.log'
    cpu = cpu_times()
    t0 = time.monotonic()
    with open(log, 'wb') as f:
        code = subprocess.call([str(ROOT / 'scripts' / 'test.sh'), '-q', *extra], cwd=ROOT,
                               stdout=f, stderr=subprocess.STDOUT)
    wall = time.monotonic() - t0
    summary = ''
    for line in log.read_text(errors='replace').splitlines():
        m = SUMMARY.match(line.strip())
        if m:
            summary = m.group(1)
    return {'run': k, 'load': loaded, 'code': code, 'summary': summary,
            'wall_s': round(wall, 1), 'load_average': os.getloadavg()[0],
            'steal_percent': steal_percent(cpu, cpu_times()), 'log': log.name}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--quiet-runs', type=int, default=10)
    p.add_argument('--load-runs', type=int, default=3)
    p.add_argument('--cores', type=int, default=os.cpu_count() or 2,
                   help='load generator processes (default: every core)')
    p.add_argument('--out', type=Path, default=None)
    p.add_argument('--logs', type=Path, default=Path('/tmp/cr_suite_repeat'))
    p.add_argument('extra', nargs='*', help='after --: passed to pytest')
    args = p.parse_args(argv)
    args.logs.mkdir(parents=True, exist_ok=True)
    runs = []
    plan = [False] * args.quiet_runs + [True] * args.load_runs
    for k, loaded in enumerate(plan, 1):
        if loaded:
            with Load(args.cores):
                r = one_run(k, True, args.extra, args.logs)
        else:
            r = one_run(k, False, args.extra, args.logs)
        runs.append(r)
        print(f'run {k:2d} {"load " if loaded else "quiet"} exit {r["code"]}  '
              f'{r["wall_s"]:7.1f} s  load avg {r["load_average"]:.1f}  steal '
              f'{r["steal_percent"]} %  {r["summary"]}',
              flush=True)
    green = [r for r in runs if r['code'] == 0]
    quiet = [r['wall_s'] for r in runs if not r['load']]
    print(f'\n{len(green)} of {len(runs)} runs green '
          f'({sum(not r["load"] for r in green)}/{args.quiet_runs} quiet, '
          f'{sum(r["load"] for r in green)}/{args.load_runs} under load)'
          + (f'; quiet wall time {min(quiet):.0f}-{max(quiet):.0f} s' if quiet else ''))
    if args.out:
        args.out.write_text(json.dumps({'runs': runs, 'green': len(green),
                                        'total': len(runs)}, indent=1) + '\n')
    return 0 if len(green) == len(runs) else 1


if __name__ == '__main__':
    sys.exit(main())
