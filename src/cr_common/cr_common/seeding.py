"""Seeded random streams: one numpy Generator per owner, reproducible across processes.

An experiment has one integer seed. The world (placement between trials, camera noise,
stochastic IR) and each learner draw from their own stream of it, so the batch engine (one
process) and the node graph (one process per node) draw exactly the same numbers.
"""
import numpy as np

#: Stream of the simulated world: placements, image noise, vision loss, stochastic IR.
WORLD_STREAM = 0
#: Stream of the sender's learner (Boltzmann selection, search direction).
SENDER_STREAM = 1
#: Stream of the receiver's learner.
RECEIVER_STREAM = 2


def make_rng(seed: int, stream: int) -> np.random.Generator:
    """The Generator of ``stream`` of experiment ``seed`` (PCG64 on a spawned SeedSequence)."""
    if seed < 0 or stream < 0:
        raise ValueError(f'seed and stream must be >= 0, got seed={seed}, stream={stream}')
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(stream,))))
