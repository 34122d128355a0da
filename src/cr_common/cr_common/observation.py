"""What a robot observes, as plain data shared by every package: no ROS, no OpenCV.

* :class:`Feature` -- the state type: nothing, the partner's LED, or its face (the numeric
  values are those of ``cr_interfaces/msg/VisualState``);
* :class:`VisualState` -- the paper's two-dimensional state (section III), normalized angle
  and size, with the raw bearing and blob area it came from;
* :class:`Blob` -- one colour region of a camera image (or its analytic twin);
* the panoramic camera model: column <-> bearing, and bearing <-> normalized angle;
* :func:`wrap_angle`, the one way a heading or bearing is wrapped to [-pi, pi].

A bearing is positive to the right of the robot's heading and negative to its left (the
paper's "negative angle = target on the left"); the camera sees [-pi/2, pi/2].
"""
from __future__ import annotations

from enum import IntEnum
import math
from typing import NamedTuple

from cr_common.jit import jit
import numpy as np

_TWO_PI = 2.0 * math.pi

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


@jit
def normalized_angle(bearing: float) -> float:
    """Linear map of the bearing [-pi/2, pi/2] (rad) to [0, 1], clipped (section III)."""
    value = (bearing + HALF_FIELD_OF_VIEW) / (2.0 * HALF_FIELD_OF_VIEW)
    return min(1.0, max(0.0, value))


@jit
def bearing_of_normalized_angle(angle: float) -> float:
    """Inverse of :func:`normalized_angle`: the bearing in rad of a normalized angle."""
    return angle * 2.0 * HALF_FIELD_OF_VIEW - HALF_FIELD_OF_VIEW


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


@jit
def column_to_bearing(column: float, width: int, fov: float = 2.0 * HALF_FIELD_OF_VIEW) -> float:
    """Bearing (rad, positive right) of a column of a panoramic (cylindrical) image.

    The image of ``width`` columns spans the horizontal field of view ``fov`` linearly in
    bearing: column index ``c`` (pixel centre at ``c``, left edge of the image at -0.5) sees
    ``((c + 0.5) / width - 0.5) * fov``. So the centre of the image (``(width - 1) / 2``) is
    straight ahead and columns to the left give negative bearings.
    """
    return ((column + 0.5) / width - 0.5) * fov


@jit
def bearing_to_column(bearing: float, width: int, fov: float = 2.0 * HALF_FIELD_OF_VIEW) -> float:
    """Inverse of :func:`column_to_bearing`: the (fractional) column index of a bearing."""
    return (bearing / fov + 0.5) * width - 0.5


@jit
def wrap_angle(angle):
    """``angle`` (rad) wrapped to [-pi, pi]: the IEEE remainder of angle by 2 pi, exactly.

    Equal, bit for bit, to ``math.remainder(angle, 2 * math.pi)`` (which numba lacks): fmod is
    exact, and the one correction by 2 pi is exact by Sterbenz's lemma.
    """
    r = np.fmod(angle, _TWO_PI)
    if r > math.pi:
        r -= _TWO_PI
    elif r < -math.pi:
        r += _TWO_PI
    return r
