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

from cr_common.observation import (HALF_FIELD_OF_VIEW, NOTHING_SEEN, Blob, Feature,
                                   VisualState)


def normalized_size(area: float, a0: float) -> float:
    """The exponential size mapping s = exp(-A / A0) of a blob area A (pixels).

    "The relation between the blob size and the distance to the colour feature is non-linear
    and is mapped to the normalized interval using an exponential function approximator
    tuned for each robot" (section III). ``a0`` is that robot's calibrated constant.
    """
    if not a0 > 0.0:
        raise ValueError(f'size mapping constant a0 must be > 0, got {a0!r}')
    return math.exp(-max(area, 0.0) / a0)


def state_from_blobs(blobs: Iterable[Blob], a0: float, led_a0: float | None = None
                     ) -> VisualState:
    """The paper's visual state of a list of blobs (section III).

    The largest face blob if there is one, else the largest LED blob, else
    :data:`NOTHING_SEEN`. ``angle`` is :func:`normalized_angle` of the blob's bearing, ``size``
    :func:`normalized_size` of its area with the robot's constant ``a0`` (pixels);
    ``led_a0``, when given, is used instead for an LED blob (default: the same ``a0``).
    """
    if not a0 > 0.0:
        raise ValueError(f'size mapping constant a0 must be > 0, got {a0!r}')
    face = led = None
    for b in blobs:
        f = b[0]
        if f == 2:      # Feature.FACE
            if face is None or b[2] > face[2]:
                face = b
        elif f == 1:    # Feature.LED
            if led is None or b[2] > led[2]:
                led = b
    if face is not None:
        best = face
    elif led is not None:
        best = led
        if led_a0 is not None:
            if not led_a0 > 0.0:
                raise ValueError(f'size mapping constant led_a0 must be > 0, got {led_a0!r}')
            a0 = led_a0
    else:
        return NOTHING_SEEN
    return make_state(best[0], best[1], best[2], a0)


_FEATURES = (Feature.NONE, Feature.LED, Feature.FACE)
_new = tuple.__new__


def make_state(feature: int, bearing: float, area: float, a0: float) -> VisualState:
    """The VisualState of one blob (``feature``, ``bearing`` rad, ``area`` px) -- fast path.

    angle = :func:`normalized_angle` (bearing), size = :func:`normalized_size` (area, a0);
    ``a0`` is not validated here.
    """
    angle = (bearing + HALF_FIELD_OF_VIEW) / (2.0 * HALF_FIELD_OF_VIEW)
    angle = 1.0 if angle > 1.0 else (0.0 if angle < 0.0 else angle)
    return _new(VisualState, (_FEATURES[feature], angle,
                              math.exp(-(area if area > 0.0 else 0.0) / a0), bearing, area))
