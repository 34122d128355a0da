"""Benchmark of the batch engine: simulated learning time per wall-clock second.

    PYTHONPATH=src/cr_sim:src/cr_vision:src/cr_ir_link:src/cr_learner \\
        .venv/bin/python benchmarks/bench_batch.py [--repeat 3] [--full] [--workers 2]

Default: a scaled-down reproduction whose per-step cost is representative of the full one --
both conditions x 4 runs x 300 trials (whole learning curves, so early long trials and late
short ones are both in), analytic vision, ``--workers`` processes. ``--full`` runs the
paper's 2 x 50 x 300. Prints, per repetition and as the median over ``--repeat``
repetitions: wall time, control steps per second, and the sender's learning time simulated
per wall second (the paper's "learning time", learning steps x 200 ms, summed over all
experiments of both conditions). Goal: >= 10 000 x on a 2-core machine.

``--profile`` instead runs one experiment per condition in this process under cProfile and
prints the top functions by internal time.
"""
from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import statistics
import sys
import time

from cr_study.batch import BatchSettings, run_experiment, run_experiments
from cr_sim.mating_task import STEP_SECONDS


def once(settings: BatchSettings) -> dict:
    t0 = time.perf_counter()
    results = run_experiments(settings, progress=False)
    wall = time.perf_counter() - t0
    steps = sum(r.steps for r in results)
    learning = sum(r.records[-1].cumulative_learning_time[0] for r in results)
    return {'wall': wall, 'steps': steps, 'steps_per_s': steps / wall,
            'learning_s': learning, 'ratio': learning / wall,
            'sim_ratio': steps * STEP_SECONDS / wall}


def profile(trials: int, top: int) -> None:
    for cond in ('macros', 'no_macros'):
        pr = cProfile.Profile()
        t0 = time.perf_counter()
        pr.enable()
        r = run_experiment(cond, 0, BatchSettings(runs=1, trials=trials, workers=1))
        pr.disable()
        wall = time.perf_counter() - t0
        s = io.StringIO()
        pstats.Stats(pr, stream=s).sort_stats('tottime').print_stats(top)
        print(f'== {cond}: {r.steps} steps in {wall:.2f} s under cProfile '
              f'({r.steps / wall:.0f} steps/s)')
        print(s.getvalue())


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--full', action='store_true', help='2 conditions x 50 runs x 300 trials')
    p.add_argument('--runs', type=int, default=4)
    p.add_argument('--trials', type=int, default=300)
    p.add_argument('--workers', type=int, default=2)
    p.add_argument('--repeat', type=int, default=3)
    p.add_argument('--vision', choices=('analytic', 'rendered'), default='analytic')
    p.add_argument('--profile', action='store_true')
    a = p.parse_args(argv)
    if a.profile:
        profile(a.trials, 25)
        return 0
    runs = 50 if a.full else a.runs
    settings = BatchSettings(runs=runs, trials=a.trials, workers=a.workers, vision=a.vision)
    print(f'bench_batch: 2 conditions x {runs} runs x {a.trials} trials, vision={a.vision}, '
          f'{a.workers} workers, {a.repeat} repetition(s)')
    out = []
    for k in range(a.repeat):
        m = once(settings)
        out.append(m)
        print(f"  run {k + 1}: wall {m['wall']:.2f} s, {m['steps']} steps, "
              f"{m['steps_per_s']:.0f} steps/s, learning time {m['learning_s']:.0f} s "
              f"-> {m['ratio']:.0f} x real time (all simulated time: {m['sim_ratio']:.0f} x)",
              flush=True)
    med = {k: statistics.median(m[k] for m in out) for k in out[0]}
    print(f"median: wall {med['wall']:.2f} s, {med['steps_per_s']:.0f} steps/s, "
          f"{med['ratio']:.0f} x real time (learning time per wall second; goal >= 10000 x)")
    if not a.full:
        # the full run has 50/runs times the work of this one
        print(f"extrapolated full reproduction (2 x 50 x {a.trials}): "
              f"{med['wall'] * 50 / runs:.0f} s wall")
    return 0


if __name__ == '__main__':
    sys.exit(main())
