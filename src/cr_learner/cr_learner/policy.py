"""Boltzmann action selection (eq 6) with the visit-count schedule of beta (eq 7), section IV-A.

Selection takes the uniform draw ``u`` in [0, 1) as an argument; the agent draws it from its
own seeded Generator, so selection is a pure, reproducible function of (Q, beta, u).
"""
from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from typing import Sequence

import numpy as np


def boltzmann_weights(q: Sequence[float], beta: float) -> list[float]:
    """Numerators of eq (6), each divided by exp(beta * max Q) so that none overflows."""
    top = max(q)
    return [math.exp(beta * (x - top)) for x in q]


def boltzmann_probabilities(q: Sequence[float], beta: float) -> list[float]:
    """eq. (6): P(a | s) = exp(beta Q(s, a)) / sum_i exp(beta Q(s, a_i))."""
    weights = boltzmann_weights(q, beta)
    total = sum(weights)
    return [w / total for w in weights]


def boltzmann_select(q: Sequence[float], beta: float, u: float) -> int:
    """Sample an action index from eq (6) by inverting its cumulative distribution at u."""
    # The running sums of boltzmann_weights(q, beta), in one loop (the same additions as
    # itertools.accumulate, without a list of weights in between: this runs every step).
    top = max(q)
    cumulative = []
    append, exp = cumulative.append, math.exp
    total = 0.0
    for x in q:
        total += exp(beta * (x - top))   # eq. (6): numerator exp(beta Q(s, a)) / exp(beta max Q)
        append(total)
    index = bisect_right(cumulative, u * cumulative[-1])
    if index == len(cumulative):   # u * total rounded up to the total: last non-zero weight
        index = bisect_left(cumulative, cumulative[-1])
    return index


def beta_schedule(n_visits: int, c_beta: float, beta_max: float) -> float:
    """eq. (7) with its cap: beta = min(1 + C_beta * n(s), beta_max)."""
    return min(1.0 + c_beta * n_visits, beta_max)


class VisitCounts:
    """n(s) of eq (7): visits per state type to each cell of a k_beta x k_beta grid.

    "Each state space dimension is divided into k_beta equidistant intervals"; a value of
    exactly 1 falls in the last interval. Counts are kept in a flat Python list (fast scalar
    access); :attr:`array` gives them as an array of shape (n_types, k, k), [type, angle, size].
    """

    def __init__(self, n_types: int, k: int) -> None:
        self.n_types = n_types
        self.k = k
        self._counts = [0] * (n_types * k * k)

    def cell(self, block: int, angle: float, size: float) -> int:
        """Flat index of the cell of state (angle, size) in [0, 1]^2 of state type ``block``."""
        k = self.k
        i = int(angle * k)
        j = int(size * k)
        if i == k:          # angle == 1.0 belongs to the last interval
            i -= 1
        if j == k:
            j -= 1
        return (block * k + i) * k + j

    def visit(self, block: int, angle: float, size: float) -> int:
        """Count one visit to the state's cell; return the number of visits before this one."""
        counts = self._counts
        k = self.k                # the cell as in cell(), inlined: this runs every step
        i = int(angle * k)
        j = int(size * k)
        if i == k:
            i -= 1
        if j == k:
            j -= 1
        index = (block * k + i) * k + j
        n = counts[index]
        counts[index] = n + 1
        return n

    @property
    def array(self) -> np.ndarray:
        return np.array(self._counts, dtype=np.int64).reshape(self.n_types, self.k, self.k)

    @array.setter
    def array(self, counts: np.ndarray) -> None:
        counts = np.asarray(counts)
        if counts.shape != (self.n_types, self.k, self.k) or counts.dtype.kind not in 'iu' \
                or (counts < 0).any():
            raise ValueError(f'visit counts must be non-negative integers of shape '
                             f'{(self.n_types, self.k, self.k)}, got {counts.dtype} {counts.shape}')
        self._counts = [int(c) for c in counts.ravel()]
