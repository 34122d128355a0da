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
"""
from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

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
