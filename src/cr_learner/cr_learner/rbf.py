"""Normalized Gaussian RBF features (eq 2) and the linear action values (eq 1), section IV-A.

Layout: the feature vector has one block of RBFs per state type (``config.STATE_TYPES``:
face, then LED), each block with the same centres ``config.rbf_centres`` over the 2-D state
(normalized angle, normalized size). Only the block of the state type seen is non-zero: its
entries are the normalized Gaussians of eq (2) over that block's centres, so they sum to 1.
With the default 3 x 3 grid that is 18 features.

Because the other block is zero, eq (1) over all features equals the dot product of the seen
block's features with that block's rows of the weight matrix: :func:`q_values` takes the
block's first row. :func:`feature_vector` gives the full vector (for tests and telemetry).

A block's layout is an array ``rbf`` of shape (C, 3): per centre ``(c_angle, c_size,
-1 / (2 sigma_i^2))`` (:func:`rbf_table`).
"""
from __future__ import annotations

import math
from typing import Sequence

from cr_common.jit import jit
from cr_common.observation import Feature
import numpy as np

from .config import STATE_TYPES

#: Below this sum of Gaussians eq (2) is evaluated with shifted exponents (no 0 / 0).
_TINY = 1e-150

_BLOCK_OF_FEATURE = {Feature[name]: block for block, name in enumerate(STATE_TYPES)}


def state_block(feature: Feature) -> int:
    """Index of the RBF block of a visible state type (0 face, 1 LED); ValueError otherwise."""
    try:
        return _BLOCK_OF_FEATURE[Feature(feature)]
    except (KeyError, ValueError):
        raise ValueError(f'no RBF block for state type {feature!r}: a visible state is one of '
                         f'{STATE_TYPES}') from None


def rbf_table(centres: Sequence[tuple[float, float]], sigmas: Sequence[float]) -> np.ndarray:
    """The (C, 3) layout of one block: ``(c_angle, c_size, -1 / (2 sigma_i^2))`` per centre."""
    if len(centres) != len(sigmas) or not centres:
        raise ValueError('need one sigma per RBF centre and at least one centre')
    return np.array([(float(ca), float(cs), -1.0 / (2.0 * float(sigma) ** 2))
                     for (ca, cs), sigma in zip(centres, sigmas)])


@jit
def rbf_features(angle, size, rbf, out):
    """eq. (2): phi(i, s) = exp(-|s - c_i|^2 / (2 sigma_i^2))
    / sum_j exp(-|s - c_j|^2 / (2 sigma_j^2)).

    Fills ``out`` (C,) with the block at state s = (angle, size); the entries sum to 1.
    """
    n = rbf.shape[0]
    total = 0.0
    for i in range(n):
        da = angle - rbf[i, 0]
        ds = size - rbf[i, 1]
        out[i] = math.exp((da * da + ds * ds) * rbf[i, 2])
        total += out[i]
    if total < _TINY:
        # Narrow RBFs far from s: shift every exponent by the largest before exp (the ratio
        # is unchanged), so that the Gaussians cannot all underflow to 0 / 0.
        top = -math.inf
        for i in range(n):
            da = angle - rbf[i, 0]
            ds = size - rbf[i, 1]
            out[i] = (da * da + ds * ds) * rbf[i, 2]
            top = max(top, out[i])
        total = 0.0
        for i in range(n):
            out[i] = math.exp(out[i] - top)
            total += out[i]
    for i in range(n):
        out[i] = out[i] / total
    return out


@jit
def q_values(phi, theta, first_row, out):
    """eq. (1): Q(s, a) = sum_i phi(i, s) theta(i, a), for every action a (columns of theta).

    ``phi`` is one block (C,), ``theta`` the whole weight matrix; the block's rows start at
    ``first_row``. Fills ``out`` (one entry per column of theta).
    """
    n = out.shape[0]
    for a in range(n):
        out[a] = 0.0
    for i in range(phi.shape[0]):            # row by row: the same sums, in the same order
        p = phi[i]
        for a in range(n):
            out[a] += p * theta[first_row + i, a]
    return out


@jit
def q_value(phi, theta, first_row, action):
    """eq. (1) for one action: Q(s, a) = sum_i phi(i, s) theta(i, a)."""
    total = 0.0
    for i in range(phi.shape[0]):
        total += phi[i] * theta[first_row + i, action]
    return total


class RBFLayout:
    """The centres and widths of one block, for eq (2) outside the learner (tests, plots)."""

    def __init__(self, centres: Sequence[tuple[float, float]], sigmas: Sequence[float]) -> None:
        self.table = rbf_table(centres, sigmas)
        self.n_centres = len(centres)
        self.n_features = len(STATE_TYPES) * self.n_centres

    def features(self, angle: float, size: float) -> np.ndarray:
        """The block of eq (2) at state s = (angle, size): normalized Gaussians summing to 1."""
        return rbf_features(float(angle), float(size), self.table, np.empty(self.n_centres))


def feature_vector(layout: RBFLayout, feature: Feature, angle: float, size: float) -> np.ndarray:
    """The full feature vector phi(., s) of eq (2): the seen type's block, zeros elsewhere."""
    block = state_block(feature)
    phi = np.zeros(layout.n_features)
    phi[block * layout.n_centres:(block + 1) * layout.n_centres] = layout.features(angle, size)
    return phi
