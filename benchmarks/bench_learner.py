#!/usr/bin/env python3
"""Cost of one decide-and-update step of the learner (``Agent.step``).

A realistic stream of visual states is first recorded from a small closed-loop toy (the
target's bearing and distance respond to the agent's own actions, the face and the LED
alternate, vision is lost when the target leaves the field of view, the sender's attempts
sometimes mate), so options run and end, searches start and stop. The stream is then
replayed into fresh agents and only the replay is timed.

Prints, per configuration, the median cost of one step in microseconds and as a fraction of
the 200 ms control period, with the spread over the repeats (min, max, interquartile range),
both in wall-clock and in process CPU time (less sensitive to other load on the machine).

    source install/setup.bash
    python benchmarks/bench_learner.py [--steps N] [--repeats R]
"""
from __future__ import annotations

import argparse
import statistics
import time

from cr_common.observation import Feature, NOTHING_SEEN, VisualState
from cr_learner import actions as A
from cr_learner.agent import Agent
from cr_learner.config import LearnerConfig
import numpy as np

CONTROL_PERIOD_S = 0.2
# How each primitive moves the target in the normalized state (angle, size) for one step.
_EFFECT = {A.STOP_OR_SEND: (0.0, 0.0), A.ROTATE_LEFT: (0.07, 0.0), A.CURVE_RIGHT: (-0.03, -0.02),
           A.STRAIGHT_AHEAD: (0.0, -0.03), A.CURVE_LEFT: (0.03, -0.02),
           A.ROTATE_RIGHT: (-0.07, 0.0), A.BACK_LEFT: (-0.03, 0.02),
           A.STRAIGHT_BACK: (0.0, 0.03), A.BACK_RIGHT: (0.03, 0.02)}


def record_stream(n_steps: int, seed: int = 0) -> list:
    """States seen by a sender learning in the toy loop; 'mated' marks the end of a trial."""
    rng = np.random.default_rng(seed)
    agent = Agent(LearnerConfig(), seed=seed)
    angle, size, face, blind = 0.5, 0.5, True, 0
    stream = []
    while len(stream) < n_steps:
        if blind > 0:
            state = NOTHING_SEEN
        else:
            state = VisualState(Feature.FACE if face else Feature.LED, angle, size)
        stream.append(state)
        d = agent.step(state)
        if d.attempt and abs(angle - 0.5) < 0.1 and 0.35 < size < 0.6 and rng.random() < 0.5:
            stream.append('mated')
            agent.mated()
            agent.begin_trial()
            angle, size, face, blind = rng.random(), rng.random(), bool(rng.random() < 0.5), 0
            continue
        da, ds = _EFFECT[d.action]
        angle += da + rng.normal(0.0, 0.02)
        size = min(1.0, max(0.0, size + ds + rng.normal(0.0, 0.01)))
        if rng.random() < 0.05:
            face = not face
        if blind > 0:
            blind -= 1
            if blind == 0:
                angle = rng.uniform(0.05, 0.95)
        elif not 0.0 <= angle <= 1.0:
            blind = int(rng.integers(1, 6))
    return stream[:n_steps]


def replay(config: LearnerConfig, stream: list, seed: int) -> tuple[float, float, int, int]:
    """Wall and CPU seconds per step of a fresh agent on ``stream``; option and search steps."""
    agent = Agent(config, seed=seed)
    step, mated, begin = agent.step, agent.mated, agent.begin_trial
    n = 0
    options = searching = 0
    t_wall, t_cpu = time.perf_counter(), time.process_time()
    for item in stream:
        if item == 'mated':
            mated()
            begin()
        else:
            step(item)
            n += 1
    t_wall, t_cpu = time.perf_counter() - t_wall, time.process_time() - t_cpu
    # Count what happened (untimed second pass with an identical agent).
    agent = Agent(config, seed=seed)
    for item in stream:
        if item == 'mated':
            agent.mated()
            agent.begin_trial()
        else:
            d = agent.step(item)
            options += d.option >= 0
            searching += d.searching
    return t_wall / n, t_cpu / n, options, searching


def _summary(values_us: list[float]) -> str:
    q = statistics.quantiles(values_us, n=4) if len(values_us) > 1 else values_us * 3
    med = statistics.median(values_us)
    return (f'median {med:6.2f} us = {med * 1e-6 / CONTROL_PERIOD_S:.2e} of 200 ms   '
            f'(min {min(values_us):.2f}, max {max(values_us):.2f}, IQR {q[2] - q[0]:.2f} us)')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--steps', type=int, default=20000, help='steps per repeat')
    parser.add_argument('--repeats', type=int, default=9)
    args = parser.parse_args()
    stream = record_stream(args.steps)
    n = sum(1 for s in stream if s != 'mated')
    print(f'stream: {n} steps, {sum(1 for s in stream if s == "mated")} matings, '
          f'{args.repeats} repeats')
    for name, config in (('with macros', LearnerConfig()),
                         ('without macros', LearnerConfig(use_macros=False))):
        walls, cpus = [], []
        for r in range(args.repeats):
            wall, cpu, options, searching = replay(config, stream, seed=r)
            walls.append(wall * 1e6)
            cpus.append(cpu * 1e6)
        print(f'{name}: {100 * options / n:.0f}% option steps, '
              f'{100 * searching / n:.0f}% search steps')
        print(f'  Agent.step wall {_summary(walls)}')
        print(f'  Agent.step cpu  {_summary(cpus)}')


if __name__ == '__main__':
    main()
