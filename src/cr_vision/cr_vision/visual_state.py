"""The paper's visual state (section III), free of ROS and of OpenCV.

"If the face of the other agent is visible the state is the angle and blob size of the
colour feature for the face. Otherwise if the LED of the other agent is visible the state is
the angle and blob size of the colour feature for the LED."

The state is two-dimensional and normalized to [0, 1]:

* angle: the bearing of the blob, the linear map of [-pi/2, pi/2] to [0, 1]. A negative
  bearing (target on the left, NOTES.md item 3) maps below 0.5.
* size: a distance-like value s = exp(-A / A0) of the blob area A in pixels (NOTES.md,
  "distance state"); it rises as the robots move apart. A0 is calibrated per robot.

The numeric values of ``Feature`` are those of ``cr_interfaces/msg/VisualState``.

This module also holds what the camera simulator and the OpenCV extraction share without
OpenCV: the :class:`Blob` record, the panoramic camera model (column <-> bearing) and
:func:`state_from_blobs`, the paper's priority face > LED > nothing.
"""
from __future__ import annotations

import math
from enum import IntEnum
from typing import Iterable, NamedTuple

#: Half of the camera's horizontal visual angle range, [-pi/2, pi/2] (section III).
HALF_FIELD_OF_VIEW = math.pi / 2


class Feature(IntEnum):
    """Which colour feature the state describes (the "state type")."""

    NONE = 0  #: all visual information lost: no learning, hand-coded search
    LED = 1   #: the partner's green LED (detection)
    FACE = 2  #: the partner's red face (positioning for mating)


class VisualState(NamedTuple):
    """One observation of the learner: the feature seen and its normalized state."""

    feature: Feature
    angle: float  #: normalized angle in [0, 1]; 0.5 is straight ahead (NaN when NONE)
    size: float   #: normalized distance-like size in [0, 1] (NaN when NONE)
    bearing: float = math.nan  #: raw bearing of the blob, rad, positive to the right
    area: float = math.nan     #: raw blob area, pixels

    @property
    def visible(self) -> bool:
        return self.feature != Feature.NONE


#: The observation when nothing is seen.
NOTHING_SEEN = VisualState(Feature.NONE, math.nan, math.nan)


def normalized_angle(bearing: float) -> float:
    """Linear map of the bearing [-pi/2, pi/2] (rad) to [0, 1], clipped (section III)."""
    value = (bearing + HALF_FIELD_OF_VIEW) / (2.0 * HALF_FIELD_OF_VIEW)
    return min(1.0, max(0.0, value))


def bearing_of_normalized_angle(angle: float) -> float:
    """Inverse of :func:`normalized_angle`: the bearing in rad of a normalized angle."""
    return angle * 2.0 * HALF_FIELD_OF_VIEW - HALF_FIELD_OF_VIEW


def normalized_size(area: float, a0: float) -> float:
    """The exponential size mapping s = exp(-A / A0) of a blob area A (pixels).

    "The relation between the blob size and the distance to the colour feature is non-linear
    and is mapped to the normalized interval using an exponential function approximator
    tuned for each robot" (section III). ``a0`` is that robot's calibrated constant.
    """
    if not a0 > 0.0:
        raise ValueError(f'size mapping constant a0 must be > 0, got {a0!r}')
    return math.exp(-max(area, 0.0) / a0)


class Blob(NamedTuple):
    """One connected colour region of a camera image (or its analytic equivalent).

    ``cx``, ``cy`` are the centroid in pixel-index coordinates (OpenCV convention: pixel
    ``(c, r)`` has its centre at ``(c, r)``); ``bearing`` is the bearing of the column ``cx``
    under the camera model (:func:`column_to_bearing`), rad, positive to the right.
    """

    feature: Feature
    bearing: float  #: rad, positive to the right
    area: float     #: pixels
    cx: float       #: centroid column, pixel-index units
    cy: float       #: centroid row, pixel-index units


def column_to_bearing(column: float, width: int, fov: float = 2.0 * HALF_FIELD_OF_VIEW) -> float:
    """Bearing (rad, positive right) of a column of a panoramic (cylindrical) image.

    The image of ``width`` columns spans the horizontal field of view ``fov`` linearly in
    bearing: column index ``c`` (pixel centre at ``c``, left edge of the image at -0.5) sees
    ``((c + 0.5) / width - 0.5) * fov``. So the centre of the image (``(width - 1) / 2``) is
    straight ahead and columns to the left give negative bearings.
    """
    return ((column + 0.5) / width - 0.5) * fov


def bearing_to_column(bearing: float, width: int, fov: float = 2.0 * HALF_FIELD_OF_VIEW) -> float:
    """Inverse of :func:`column_to_bearing`: the (fractional) column index of a bearing."""
    return (bearing / fov + 0.5) * width - 0.5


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
