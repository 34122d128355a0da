"""Boltzmann action selection (eq 6) with the visit-count schedule of beta (eq 7), section IV-A.

Selection takes the uniform draw ``u`` in [0, 1) as an argument; the learner draws it from its
own counter-based stream (``cr_common.seeding``), so selection is a pure, reproducible
function of (Q, beta, u).
"""
from __future__ import annotations

import math

from cr_common.jit import jit
import numpy as np


@jit
def boltzmann_select(q, n_actions, beta, u):
    """eq. (6): sample a from P(a | s) = exp(beta Q(s, a)) / sum_i exp(beta Q(s, a_i)).

    The first ``n_actions`` entries of ``q`` are the selectable actions. The numerators are
    divided by exp(beta max Q) so that none overflows; the action is found by inverting the
    cumulative distribution at ``u`` (a weight that rounds to 0 is never chosen).
    """
    top = q[0]
    for a in range(1, n_actions):
        top = max(top, q[a])
    cumulative = np.empty(n_actions)
    total = 0.0
    for a in range(n_actions):
        total += math.exp(beta * (q[a] - top))   # eq. (6): exp(beta Q(s, a)) / exp(beta max Q)
        cumulative[a] = total
    target = u * total
    for a in range(n_actions):
        if target < cumulative[a]:
            return a
    a = n_actions - 1         # u * total rounded up to the total: the last non-zero weight
    while a > 0 and cumulative[a - 1] == total:
        a -= 1
    return a


def boltzmann_probabilities(q, beta: float) -> list[float]:
    """eq. (6) written out: the probabilities of every action (for tests and telemetry)."""
    q = np.asarray(q, dtype=float)
    weights = np.exp(beta * (q - q.max()))
    return list(weights / weights.sum())


@jit
def beta_schedule(n_visits, c_beta, beta_max):
    """eq. (7) with its cap: beta = min(1 + C_beta * n(s), beta_max)."""
    return min(1.0 + c_beta * n_visits, beta_max)


@jit
def visit_cell(angle, size, k):
    """The cell (i, j) of state (angle, size) on the k x k grid of eq (7).

    "Each state space dimension is divided into k_beta equidistant intervals"; a value of
    exactly 1 falls in the last interval.
    """
    i = int(angle * k)
    j = int(size * k)
    return (i - 1 if i == k else i), (j - 1 if j == k else j)


class VisitCounts:
    """n(s) of eq (7) outside a learner: visits per state type to each cell (for tests)."""

    def __init__(self, n_types: int, k: int) -> None:
        self.k = k
        self.array = np.zeros((n_types, k, k), dtype=np.int64)

    def visit(self, block: int, angle: float, size: float) -> int:
        """Count one visit to the state's cell; return the number of visits before this one."""
        i, j = visit_cell(angle, size, self.k)
        n = int(self.array[block, i, j])
        self.array[block, i, j] = n + 1
        return n
