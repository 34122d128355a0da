"""IR port geometry and the cone test of one frame (paper sections III and V-B).

"The IR-port is located in front of the CR, approximately 25 mm to right of the center of the
robot ... As the IR-port is directed forward, the two CRs have to face each other in a
relatively small angle range for successful mating." The port sits ``forward_offset`` ahead of
the body centre and ``right_offset`` to its right, pointing along the heading.

A frame from port A to port B passes (:func:`in_cone`) when

* B's port lies within ``emit_half_angle`` of A's port axis,
* A's port lies within ``accept_half_angle`` of B's port axis, and
* the ports are at most ``max_range`` apart.

Profiles: :data:`SIMULATION_PROFILE` (paper Fig. 2: +-pi/9, 0.9 m, deterministic) and
:data:`HARDWARE_PROFILE` (ours: a wider cone +-pi/6, 1.0 m, and each attempt succeeds with
probability 0.7 -- "in certain situations the IR communication works after repeated
communication attempts"). Poses are (x, y, yaw), m and rad, yaw CCW from +x.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class IrProfile:
    """IR channel parameters; out-of-range values raise ValueError naming the parameter."""

    emit_half_angle: float = math.pi / 9    #: receiver must lie within this of the tx axis
    accept_half_angle: float = math.pi / 9  #: transmitter must lie within this of the rx axis
    max_range: float = 0.9                  #: port-to-port distance, m
    success_probability: float = 1.0        #: per attempt, given the geometry passes
    forward_offset: float = 0.10            #: port ahead of the body centre, m
    right_offset: float = 0.025             #: port to the right of the centre line, m

    def __post_init__(self):
        for name in ('emit_half_angle', 'accept_half_angle'):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 < v <= math.pi):
                raise ValueError(f'{name} must be in (0, pi], got {v!r}')
        if not (math.isfinite(self.max_range) and self.max_range > 0.0):
            raise ValueError(f'max_range must be finite and > 0, got {self.max_range!r}')
        if not (math.isfinite(self.success_probability) and 0.0 <= self.success_probability <= 1.0):
            raise ValueError(f'success_probability must be in [0, 1], got '
                             f'{self.success_probability!r}')
        for name in ('forward_offset', 'right_offset'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'{name} must be finite, got {getattr(self, name)!r}')


SIMULATION_PROFILE = IrProfile()
HARDWARE_PROFILE = IrProfile(emit_half_angle=math.pi / 6, accept_half_angle=math.pi / 6,
                             max_range=1.0, success_probability=0.7)


def _pose(pose) -> tuple[float, float, float]:
    try:
        x, y, yaw = pose
        x = float(x); y = float(y); yaw = float(yaw)
    except (TypeError, ValueError):
        raise ValueError(f'pose must be (x, y, yaw), got {pose!r}') from None
    if not math.isfinite(x + y + yaw):
        raise ValueError(f'pose must be finite, got {pose!r}')
    return x, y, yaw


def port_pose(pose, profile: IrProfile = SIMULATION_PROFILE) -> tuple[float, float, float]:
    """(x, y, yaw) of the IR port of a robot at ``pose``; the port points along the heading."""
    x, y, yaw = _pose(pose)
    c, s = math.cos(yaw), math.sin(yaw)
    f, r = profile.forward_offset, profile.right_offset
    # right of the heading (c, s) is (s, -c)
    return (x + f * c + r * s, y + f * s - r * c, yaw)


def in_cone(tx_pose, rx_pose, profile: IrProfile = SIMULATION_PROFILE) -> bool:
    """Geometry of one frame from the robot at ``tx_pose`` to the robot at ``rx_pose``."""
    tx, ty, tyaw = port_pose(tx_pose, profile)
    rx, ry, ryaw = port_pose(rx_pose, profile)
    dx, dy = rx - tx, ry - ty
    if dx * dx + dy * dy > profile.max_range * profile.max_range:
        return False
    if dx == 0.0 and dy == 0.0:
        return True  # coincident ports (not physical for discs): treat as in contact
    th = math.atan2(dy, dx)
    if abs(math.remainder(th - tyaw, _TWO_PI)) > profile.emit_half_angle:
        return False
    return abs(math.remainder(th + math.pi - ryaw, _TWO_PI)) <= profile.accept_half_angle


def transmit(tx_pose, rx_pose, profile: IrProfile = SIMULATION_PROFILE,
             rng: Optional[np.random.Generator] = None) -> bool:
    """One frame attempt: :func:`in_cone` and, when ``success_probability`` < 1, a draw.

    Random numbers: exactly one ``rng.random()`` per call when ``success_probability`` < 1
    (whether or not the geometry passes, so the stream does not depend on the poses), none
    otherwise (the deterministic simulation profile needs no rng).
    """
    geometric = in_cone(tx_pose, rx_pose, profile)
    p = profile.success_probability
    if p >= 1.0:
        return geometric
    if rng is None:
        raise ValueError('success_probability < 1 needs an rng')
    u = rng.random()
    return geometric and u < p
