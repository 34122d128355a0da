"""Median per-call cost (us) of the world, camera and vision cores.

``--old REV`` runs the same calls in that revision's built workspace (``baseline.workspace``)
too, alternately with this tree's, each in a process of its own: the two columns and their
ratio.

    source install/setup.bash
    python benchmarks/bench_world.py [--repeats N] [--old REV]
"""
import argparse
import json
import math
import os
from pathlib import Path
import statistics
import subprocess
import sys
import timeit

from cr_ir_link.geometry import SIMULATION_PROFILE, transmit
from cr_sim.camera import analytic_blobs, analytic_visual_state, DEFAULT_CAMERA, render
from cr_sim.world import World
from cr_vision.blobs import extract_blobs
from cr_vision.visual_state import state_from_blobs
import numpy as np

TABLE_I = [(0.0, 0.0), (0.075, -0.075), (0.100, 0.200), (0.150, 0.150), (0.200, 0.100),
           (-0.075, 0.075), (-0.100, -0.200), (-0.150, -0.150), (-0.200, -0.100)]


def per_call_us(fn, number, repeats):
    times = timeit.repeat(fn, number=number, repeat=repeats)
    return statistics.median(times) / number * 1e6, min(times) / number * 1e6


def measure(repeats: int) -> dict:
    """Median us per call of each row, in this process's workspace."""
    rng = np.random.default_rng(0)
    w = World()
    w.reset(0)
    cmds = [(TABLE_I[i], TABLE_I[j]) for i, j in rng.integers(0, 9, size=(1024, 2))]
    k = [0]

    def step():
        k[0] = (k[0] + 1) & 1023
        w.step(cmds[k[0]])

    near = World(poses=((1.0, 1.25, 0.05), (1.8, 1.3, math.pi - 0.2)))  # face visible
    img = render(near, 0, DEFAULT_CAMERA)
    a0 = DEFAULT_CAMERA.a0
    poses = near.poses
    rows = [
        ('World.step (both robots)', step, 20000),
        ('render (one robot, 160x120)', lambda: render(near, 0, DEFAULT_CAMERA), 300),
        ('extract_blobs', lambda: extract_blobs(img), 300),
        ('extract_blobs + state_from_blobs',
         lambda: state_from_blobs(extract_blobs(img), a0), 300),
        ('render + extract + state', lambda: state_from_blobs(
            extract_blobs(render(near, 0, DEFAULT_CAMERA)), a0), 300),
        ('analytic_blobs (World)', lambda: analytic_blobs(near, 0, DEFAULT_CAMERA), 20000),
        ('analytic_blobs (ndarray poses)',
         lambda: analytic_blobs(poses, 0, DEFAULT_CAMERA), 20000),
        ('analytic_blobs + state_from_blobs', lambda: state_from_blobs(
            analytic_blobs(near, 0, DEFAULT_CAMERA), a0), 20000),
        ('analytic_visual_state (fused)', lambda: analytic_visual_state(near, 0, DEFAULT_CAMERA),
         20000),
        ('IR transmit (sim profile)', lambda: transmit(poses[0], poses[1], SIMULATION_PROFILE),
         20000),
    ]

    def control_step():
        analytic_visual_state(w, 0, DEFAULT_CAMERA)
        analytic_visual_state(w, 1, DEFAULT_CAMERA)
        step()
    rows.append(('world step + fused analytic vision x2', control_step, 20000))
    for _, fn, _ in rows:
        fn()                      # compiled (or loaded from the cache) before it is timed
    return {name: per_call_us(fn, n, repeats)[0] for name, fn, n in rows}


def run_in(tree: Path, repeats: int) -> dict:
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import baseline
    command = [sys.executable, str(Path(__file__).resolve()), '--worker', '--repeats',
               str(repeats)]
    out = subprocess.run(baseline.sourced(tree, command), capture_output=True, text=True,
                         cwd=tree, timeout=1800)
    if out.returncode != 0:
        raise RuntimeError(f'the run in {tree} failed:\n{out.stderr[-3000:]}')
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--repeats', type=int, default=7)
    ap.add_argument('--old', default=None, metavar='REV',
                    help='also the same calls in this revision, side by side')
    ap.add_argument('--worker', action='store_true', help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        print(json.dumps(measure(args.repeats)))
        return
    if args.old is None:
        res = measure(args.repeats)
        print(f'{"call":40s} {"median us":>10s}')
        for name, med in res.items():
            print(f'{name:40s} {med:10.2f}')
    else:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        import baseline
        root = Path(__file__).resolve().parents[1]
        trees = {args.old: baseline.workspace(args.old), 'this tree': root}
        runs = {name: [] for name in trees}
        for _ in range(2):                # alternately, twice: the better of each
            for name, tree in trees.items():
                runs[name].append(run_in(tree, args.repeats))
        best = {name: {k: min(r[k] for r in rs) for k in rs[0]} for name, rs in runs.items()}
        old, res = best[args.old], best['this tree']
        print(f'{"call":40s} {args.old:>10s} {"this tree":>10s} {"ratio":>7s}   (median us, '
              'the better of 2 runs)')
        for name, med in res.items():
            before = old.get(name, math.nan)
            print(f'{name:40s} {before:10.2f} {med:10.2f} {before / med:6.2f}x')
    med = res['world step + fused analytic vision x2']
    print(f'  -> {0.2 / (med * 1e-6):,.0f}x real time per core for the world side alone')


if __name__ == '__main__':
    main()
