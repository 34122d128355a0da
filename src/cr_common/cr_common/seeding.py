"""Seeded random streams, counter-based: a draw is a pure function of what it is for.

An experiment is identified by ``(seed, experiment)``. Every random number of it -- placement
between trials, stochastic IR, camera nuisances, Boltzmann selection, search direction -- is

    uniform(seed, experiment, owner, purpose, i, j)

where ``owner`` is the sender (0), the receiver (1) or the world (2), ``purpose`` one of the
constants below, and ``(i, j)`` says which draw it is (e.g. the learner's i-th choice; the
n-th trial's placement, attempt j). Nothing is consumed from a shared generator, so an
experiment's draws are the same whether it runs alone, as one of K in a batch, in any worker
process, or spread over the nodes of the graph (each node computes the draws it owns).

The generator is Philox4x32-10 (Salmon, Moraes, Dror and Shaw, "Parallel random numbers: as
easy as 1, 2, 3", SC 2011): ten rounds of a bijection of a 128-bit counter under a 64-bit
key. Here the key is the seed and the counter is ``(i, j, experiment, owner << 8 | purpose)``
(``i < 2**44``, ``j < 2**20``, ``experiment < 2**32``). ``test_seeding.py`` checks the
published known-answer vectors of Random123.
"""
from __future__ import annotations

import math

from cr_common.jit import jit
import numpy as np

#: Owners of streams: the two robots (robot index, docs/architecture.md) and the world.
SENDER, RECEIVER, WORLD = 0, 1, 2

#: Purposes of draws (the low byte of the fourth counter word).
PLACEMENT = 1      #: world: placement of the robots before a trial
IR_CHANNEL = 2     #: world: success of a stochastic IR frame
CAMERA = 3         #: robot's camera: a lost frame, noise on angle and size
SOFTMAX = 4        #: robot's learner: Boltzmann selection (eq 6) or a random policy
SEARCH = 5         #: robot's learner: direction of the hand-coded search
IMAGE_NOISE = 6    #: robot's camera: per-pixel noise of a rendered image
FAULTS = 7         #: world: message faults between nodes (cr_common.faults; not a result)
BATTERY = 8        #: colony world: where a battery pack (re)appears (cr_sim.colony)
EVOLUTION = 9      #: colony: offspring chance, crossover, mutation, genomes (cr_evolution)

_M0 = np.uint64(0xD2511F53)
_M1 = np.uint64(0xCD9E8D57)
_W0 = np.uint64(0x9E3779B9)
_W1 = np.uint64(0xBB67AE85)
_MASK = np.uint64(0xFFFFFFFF)
_S32 = np.uint64(32)
_S20 = np.uint64(20)
_S8 = np.uint64(8)
_S5 = np.uint64(5)
_S6 = np.uint64(6)
_2_POW_M53 = 1.0 / 9007199254740992.0


@jit
def philox4x32(c0, c1, c2, c3, k0, k1):
    """Philox4x32-10 of the counter (c0, c1, c2, c3) under the key (k0, k1).

    Every argument and result is a 32-bit word held in a ``np.uint64``.
    """
    for _ in range(10):
        p0 = _M0 * c0
        p1 = _M1 * c2
        c0, c1, c2, c3 = ((p1 >> _S32) ^ c1 ^ k0, p1 & _MASK,
                          (p0 >> _S32) ^ c3 ^ k1, p0 & _MASK)
        k0 = (k0 + _W0) & _MASK       # the Weyl key schedule (bumped before the next round)
        k1 = (k1 + _W1) & _MASK
    return c0, c1, c2, c3


@jit
def _block(seed, experiment, owner, purpose, i, j):
    s = np.uint64(seed)
    ii = np.uint64(i)
    return philox4x32(ii & _MASK, ((ii >> _S32) << _S20) | np.uint64(j),
                      np.uint64(experiment) & _MASK,
                      (np.uint64(owner) << _S8) | np.uint64(purpose),
                      s & _MASK, s >> _S32)


@jit
def _unit(hi, lo):
    """53 random bits of two words as a float in [0, 1)."""
    return ((hi >> _S5) * 67108864.0 + (lo >> _S6)) * _2_POW_M53


@jit
def uniform(seed, experiment, owner, purpose, i, j):
    """The draw ``(i, j)`` of stream ``(seed, experiment, owner, purpose)``: a float in [0, 1)."""
    x0, x1, _, _ = _block(seed, experiment, owner, purpose, i, j)
    return _unit(x0, x1)


@jit
def normal(seed, experiment, owner, purpose, i, j):
    """A standard normal draw (Box-Muller on the two uniforms of one Philox block)."""
    x0, x1, x2, x3 = _block(seed, experiment, owner, purpose, i, j)
    u1 = _unit(x0, x1)
    u2 = _unit(x2, x3)
    return math.sqrt(-2.0 * math.log(1.0 - u1)) * math.cos(2.0 * math.pi * u2)


@jit
def normals(seed, experiment, owner, purpose, i, out):
    """Fill ``out`` (1-D float64) with the standard normal draws (i, 0), (i, 1), ..."""
    for j in range(out.shape[0]):
        out[j] = normal(seed, experiment, owner, purpose, i, j)
    return out


def check_key(seed: int, experiment: int) -> None:
    """Raise ValueError unless ``seed`` and ``experiment`` fit the counter layout."""
    for name, value, top in (('seed', seed, 2 ** 63 - 1), ('experiment', experiment, 2 ** 32 - 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                or not 0 <= value <= top:
            raise ValueError(f'{name} must be an integer in [0, {top}], got {value!r}')
