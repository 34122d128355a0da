"""Median per-call cost (us) of the world, camera and vision cores.

Run: .venv/bin/python benchmarks/bench_world.py [--repeats N]
"""
import argparse
import math
import statistics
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


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--repeats', type=int, default=7)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    w = World()
    w.reset(rng)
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
    print(f'{"call":40s} {"median us":>10s} {"min us":>10s}')
    res = {}
    for name, fn, n in rows:
        med, mn = per_call_us(fn, n, args.repeats)
        res[name] = med
        print(f'{name:40s} {med:10.2f} {mn:10.2f}')

    def control_step():
        analytic_visual_state(w, 0, DEFAULT_CAMERA)
        analytic_visual_state(w, 1, DEFAULT_CAMERA)
        step()
    med, mn = per_call_us(control_step, 20000, args.repeats)
    print(f'{"world step + fused analytic vision x2":40s} {med:10.2f} {mn:10.2f}')
    print(f'  -> {0.2 / (med * 1e-6):,.0f}x real time per core for the world side alone')


if __name__ == '__main__':
    main()
