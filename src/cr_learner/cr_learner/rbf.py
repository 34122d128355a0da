"""Normalized Gaussian RBF features (eq 2) and the linear action values (eq 1), section IV-A.

Layout (NOTES.md, "RBF layout"): the feature vector has one block of RBFs per state type
(``config.STATE_TYPES``: face, then LED), each block with the same centres
``config.rbf_centres`` over the 2-D state (normalized angle, normalized size). Only the block
of the state type seen is non-zero: its entries are the normalized Gaussians of eq (2) over
that block's centres, so they sum to 1. With the default 3 x 3 grid that is 18 features.

Because the other block is zero, eq (1) over all features equals the dot product of the seen
block's features with that block's rows of the weight matrix; the learner uses the block
(``RBFLayout.features``) and :func:`feature_vector` gives the full vector.
"""
from __future__ import annotations

from math import exp
from typing import Sequence

import numpy as np

from cr_common.observation import Feature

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


class RBFLayout:
    """The centres and widths of one block, precomputed for eq (2)."""

    def __init__(self, centres: Sequence[tuple[float, float]], sigmas: Sequence[float]) -> None:
        if len(centres) != len(sigmas) or not centres:
            raise ValueError('need one sigma per RBF centre and at least one centre')
        self.n_centres = len(centres)
        self.n_features = len(STATE_TYPES) * self.n_centres
        # (c_angle, c_size, -1 / (2 sigma_i^2)) per centre, as Python floats: with 9 centres,
        # scalar math is faster than numpy's per-call overhead (measured).
        self._terms = tuple((float(ca), float(cs), -1.0 / (2.0 * float(sigma) ** 2))
                            for (ca, cs), sigma in zip(centres, sigmas))

    def features(self, angle: float, size: float) -> np.ndarray:
        """The block of eq (2) at state s = (angle, size): normalized Gaussians summing to 1."""
        # eq. (2): phi(i, s) = exp(-|s - c_i|^2 / (2 sigma_i^2)) / sum_j exp(-|s - c_j|^2 / (2 sigma_j^2))
        gauss = []
        for ca, cs, neg_k in self._terms:
            da, ds = angle - ca, size - cs
            gauss.append(exp((da * da + ds * ds) * neg_k))
        total = sum(gauss)
        if total < _TINY:
            # Narrow RBFs far from s: shift every exponent by the largest before exp (the
            # ratio is unchanged) so that the Gaussians cannot all underflow to 0 / 0.
            exponents = [((angle - ca) ** 2 + (size - cs) ** 2) * neg_k
                         for ca, cs, neg_k in self._terms]
            top = max(exponents)
            gauss = [exp(x - top) for x in exponents]
            total = sum(gauss)
        return np.array([g / total for g in gauss])


def feature_vector(layout: RBFLayout, feature: Feature, angle: float, size: float) -> np.ndarray:
    """The full feature vector phi(., s) of eq (2): the seen type's block, zeros elsewhere."""
    block = state_block(feature)
    phi = np.zeros(layout.n_features)
    phi[block * layout.n_centres:(block + 1) * layout.n_centres] = layout.features(angle, size)
    return phi


def q_values(phi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """eq. (1): Q(s, a) = sum_i phi(i, s) theta(i, a), for every action a (columns of theta).

    ``phi`` and ``theta`` are either the full vector and matrix or one block and its rows.
    """
    return phi @ theta
