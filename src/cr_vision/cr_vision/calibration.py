"""Calibration of the size mapping constant A0 of one robot (section III; docs/paper.md, reading 2).

"The relation between the blob size and the distance to the colour feature is non-linear and
is mapped to the normalized interval using an exponential function approximator tuned for
each robot." The state is s = exp(-A / A0) of the blob area A (pixels); A0 is chosen so that
a partner at the reference distance (0.9 m, the IR range) gives s = 0.6 (docs/paper.md):

1. show the robot its partner's face at known distances and extract the blob areas;
2. fit the power law A(d) = k * d**(-p) by least squares on log A vs log d (a pinhole camera
   gives p close to 2; the fit smooths the pixel quantization of single images);
3. A0 = -A(d_ref) / ln(s_ref).

This works on images and blobs only; the simulator provides the images
(:func:`cr_sim.camera.calibrate_a0`), a real robot would provide camera frames.
"""
from __future__ import annotations

import math
from typing import Iterable, NamedTuple, Sequence

import numpy as np

from cr_vision.blobs import DEFAULT_BLOB_CONFIG, BlobConfig, extract_blobs
from cr_common.observation import Blob, Feature

#: The partner distance (m) that maps to REFERENCE_SIZE: the IR range (docs/paper.md).
REFERENCE_DISTANCE = 0.9
#: The size state at REFERENCE_DISTANCE (docs/paper.md): the move-forward option target.
REFERENCE_SIZE = 0.6


class CalibrationResult(NamedTuple):
    a0: float              #: the size mapping constant, pixels
    coefficient: float     #: k of A(d) = k d^-p, pixels * m^p
    exponent: float        #: p of A(d) = k d^-p
    reference_area: float  #: A(d_ref) of the fit, pixels
    samples: int           #: number of (distance, area) pairs used


def fit_power_law(distances: Sequence[float], areas: Sequence[float]) -> tuple[float, float]:
    """Least-squares fit of A = k d^-p on logs; returns (k, p). Needs >= 2 distinct distances."""
    d = np.asarray(distances, dtype=float)
    a = np.asarray(areas, dtype=float)
    if d.shape != a.shape or d.ndim != 1:
        raise ValueError('distances and areas must be 1-D sequences of the same length')
    if not (np.all(np.isfinite(d)) and np.all(d > 0) and np.all(np.isfinite(a)) and np.all(a > 0)):
        raise ValueError('distances and areas must be finite and > 0')
    if np.unique(d).size < 2:
        raise ValueError('need at least two distinct distances')
    slope, intercept = np.polyfit(np.log(d), np.log(a), 1)
    return float(math.exp(intercept)), float(-slope)


def a0_from_reference_area(area: float, reference_size: float = REFERENCE_SIZE) -> float:
    """A0 such that exp(-area / A0) = reference_size."""
    if not (area > 0 and 0.0 < reference_size < 1.0):
        raise ValueError('need area > 0 and 0 < reference_size < 1')
    return -area / math.log(reference_size)


def largest_blob(blobs: Iterable[Blob], feature: Feature):
    """The largest blob of ``feature`` in ``blobs``, or None."""
    best = None
    for b in blobs:
        if b.feature == feature and (best is None or b.area > best.area):
            best = b
    return best


def calibrate_a0_from_areas(distances: Sequence[float], areas: Sequence[float],
                            reference_distance: float = REFERENCE_DISTANCE,
                            reference_size: float = REFERENCE_SIZE) -> CalibrationResult:
    """Fit A(d) to (distance, area) samples and return A0 with s(reference_distance) = s_ref."""
    k, p = fit_power_law(distances, areas)
    ref_area = k * reference_distance ** (-p)
    return CalibrationResult(a0_from_reference_area(ref_area, reference_size), k, p, ref_area,
                             len(distances))


def calibrate_a0(images: Iterable[np.ndarray], distances: Sequence[float],
                 feature: Feature = Feature.FACE,
                 reference_distance: float = REFERENCE_DISTANCE,
                 reference_size: float = REFERENCE_SIZE,
                 config: BlobConfig = DEFAULT_BLOB_CONFIG) -> CalibrationResult:
    """Calibrate A0 from images of the partner at known centre distances (m).

    ``images[i]`` shows the partner at ``distances[i]`` (several images per distance are
    welcome: they average the pixel quantization). The largest ``feature`` blob of each image
    is used; images without one are skipped. Raises ValueError when fewer than two distinct
    distances show the feature.
    """
    ds, areas = [], []
    images = list(images)
    if len(images) != len(distances):
        raise ValueError('need one distance per image')
    for img, d in zip(images, distances):
        b = largest_blob(extract_blobs(img, config), feature)
        if b is not None:
            ds.append(float(d))
            areas.append(b.area)
    return calibrate_a0_from_areas(ds, areas, reference_distance, reference_size)
