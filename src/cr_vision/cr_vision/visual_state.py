"""The paper's visual state (section III) from colour blobs, free of ROS and of OpenCV.

"If the face of the other agent is visible the state is the angle and blob size of the
colour feature for the face. Otherwise if the LED of the other agent is visible the state is
the angle and blob size of the colour feature for the LED."

The state is two-dimensional and normalized to [0, 1]:

* angle: the bearing of the blob, the linear map of [-pi/2, pi/2] to [0, 1]
  (:func:`cr_common.observation.normalized_angle`); a target on the left maps below 0.5;
* size: a distance-like value s = exp(-A / A0) of the blob area A in pixels
  (:func:`normalized_size`); it rises as the robots move apart. A0 is calibrated per robot.

:func:`state_from_blobs` is the paper's priority face > LED > nothing; the types it works on
(:class:`~cr_common.observation.Blob`, :class:`~cr_common.observation.VisualState`) live in
``cr_common.observation``.
"""
from __future__ import annotations

import math
from typing import Iterable

from cr_common.jit import jit
from cr_common.observation import Blob, Feature, normalized_angle, NOTHING_SEEN, VisualState
import numpy as np

NONE, LED, FACE = int(Feature.NONE), int(Feature.LED), int(Feature.FACE)


@jit
def size_state(area, a0):
    """The exponential size mapping s = exp(-A / A0) of a blob area A (pixels).

    "The relation between the blob size and the distance to the colour feature is non-linear
    and is mapped to the normalized interval using an exponential function approximator
    tuned for each robot" (section III). ``a0`` is that robot's calibrated constant.
    """
    return math.exp(-max(area, 0.0) / a0)


def normalized_size(area: float, a0: float) -> float:
    """:func:`size_state` with ``a0`` checked (> 0)."""
    if not a0 > 0.0:
        raise ValueError(f'size mapping constant a0 must be > 0, got {a0!r}')
    return size_state(float(area), float(a0))


@jit
def paper_state(features, bearings, areas, n, a0, led_a0):
    """The paper's visual state of ``n`` blobs, given as arrays: (feature, angle, size).

    "If the face of the other agent is visible the state is the angle and blob size of the
    colour feature for the face. Otherwise if the LED of the other agent is visible the state
    is the angle and blob size of the colour feature for the LED" (section III): the largest
    face blob, else the largest LED blob, else nothing (feature 0, NaN). ``led_a0`` maps an
    LED blob's area. Returns (feature, angle, size, bearing, area).
    """
    face = -1
    led = -1
    for i in range(n):
        if features[i] == FACE:
            if face < 0 or areas[i] > areas[face]:
                face = i
        elif features[i] == LED:
            if led < 0 or areas[i] > areas[led]:
                led = i
    if face >= 0:
        return (FACE, normalized_angle(bearings[face]), size_state(areas[face], a0),
                bearings[face], areas[face])
    if led >= 0:
        return (LED, normalized_angle(bearings[led]), size_state(areas[led], led_a0),
                bearings[led], areas[led])
    return NONE, math.nan, math.nan, math.nan, math.nan


def state_from_blobs(blobs: Iterable[Blob], a0: float, led_a0: float | None = None
                     ) -> VisualState:
    """The paper's visual state of a list of blobs: :func:`paper_state` (section III).

    ``angle`` is :func:`~cr_common.observation.normalized_angle` of the chosen blob's bearing,
    ``size`` :func:`size_state` of its area with the robot's constant ``a0`` (pixels);
    ``led_a0``, when given, is used instead for an LED blob (default: the same ``a0``).
    """
    if not a0 > 0.0:
        raise ValueError(f'size mapping constant a0 must be > 0, got {a0!r}')
    if led_a0 is not None and not led_a0 > 0.0:
        raise ValueError(f'size mapping constant led_a0 must be > 0, got {led_a0!r}')
    blobs = list(blobs)
    if not blobs:
        return NOTHING_SEEN
    features = np.array([int(b[0]) for b in blobs], dtype=np.int64)
    bearings = np.array([float(b[1]) for b in blobs])
    areas = np.array([float(b[2]) for b in blobs])
    return visual_state(*paper_state(features, bearings, areas, len(blobs), float(a0),
                                     float(a0 if led_a0 is None else led_a0)))


_FEATURES = (Feature.NONE, Feature.LED, Feature.FACE)


def visual_state(feature: int, angle: float, size: float, bearing: float, area: float
                 ) -> VisualState:
    """The :class:`~cr_common.observation.VisualState` of the numbers :func:`paper_state` gives."""
    if feature == NONE:
        return NOTHING_SEEN
    return VisualState(_FEATURES[feature], angle, size, bearing, area)
