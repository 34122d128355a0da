"""IR port geometry and the channel model of one frame (paper sections III and V-B).

"The IR-port is located in front of the CR, approximately 25 mm to right of the center of the
robot ... As the IR-port is directed forward, the two CRs have to face each other in a
relatively small angle range for successful mating." The port sits ``forward_offset`` ahead of
the body centre and ``right_offset`` to its right, pointing along the heading.

A frame from port A to port B passes the geometry (:func:`cone`) when

* B's port lies within ``emit_half_angle`` of A's port axis,
* A's port lies within ``accept_half_angle`` of B's port axis, and
* the ports are at most ``max_range`` apart;

and then gets through with ``success_probability`` (:func:`frame_passes`): the channel of one
direction is drawn once per control step -- the world's IR_CHANNEL stream at (step, sending
robot), ``cr_common.seeding`` -- so every frame sent the same way in the same step shares the
outcome, whatever order frames arrive in.

Profiles: :data:`SIMULATION_PROFILE` (paper Fig. 2: +-pi/9, 0.9 m, deterministic) and
:data:`HARDWARE_PROFILE` (ours: a wider cone +-pi/6, 1.0 m, and each attempt succeeds with
probability 0.7 -- "in certain situations the IR communication works after repeated
communication attempts"), the IR values of the hardware-like profile before its calibration;
kept as a wide, stochastic example for the tests. The calibrated values are those of
``cr_sim.config.PROFILES['hardware']``, which the batch engine and the graph use. Poses are
(x, y, yaw), m and rad, yaw CCW from +x.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional

from cr_common.jit import jit
from cr_common.observation import wrap_angle
from cr_common.seeding import IR_CHANNEL, uniform, WORLD
import numpy as np

PARAMS_DTYPE = np.dtype([
    ('emit_half_angle', 'f8'), ('accept_half_angle', 'f8'), ('max_range', 'f8'),
    ('success_probability', 'f8'), ('forward_offset', 'f8'), ('right_offset', 'f8'),
], align=True)


@dataclass(frozen=True)
class IrProfile:
    """IR channel parameters; out-of-range values raise ValueError naming the parameter."""

    emit_half_angle: float = math.pi / 9    #: receiver must lie within this of the tx axis
    accept_half_angle: float = math.pi / 9  #: transmitter must lie within this of the rx axis
    max_range: float = 0.9                  #: port-to-port distance, m
    success_probability: float = 1.0        #: per step and direction, given the geometry
    forward_offset: float = 0.10            #: port ahead of the body centre, m
    right_offset: float = 0.025             #: port to the right of the centre line, m

    def __post_init__(self):
        for name in ('emit_half_angle', 'accept_half_angle'):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 < v <= math.pi):
                raise ValueError(f'{name} must be in (0, pi], got {v!r}')
        if not (math.isfinite(self.max_range) and self.max_range > 0.0):
            raise ValueError(f'max_range must be finite and > 0, got {self.max_range!r}')
        if not (math.isfinite(self.success_probability)
                and 0.0 <= self.success_probability <= 1.0):
            raise ValueError(f'success_probability must be in [0, 1], got '
                             f'{self.success_probability!r}')
        for name in ('forward_offset', 'right_offset'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'{name} must be finite, got {getattr(self, name)!r}')

    def record(self) -> np.void:
        """The compiled functions' parameters: a record of :data:`PARAMS_DTYPE`."""
        r = np.zeros(1, dtype=PARAMS_DTYPE)
        for name in PARAMS_DTYPE.names:
            r[0][name] = getattr(self, name)
        return r[0]


SIMULATION_PROFILE = IrProfile()
HARDWARE_PROFILE = IrProfile(emit_half_angle=math.pi / 6, accept_half_angle=math.pi / 6,
                             max_range=1.0, success_probability=0.7)


@jit
def port(x, y, yaw, p):
    """(x, y, yaw) of the IR port of a robot at (x, y, yaw); the port points along the heading."""
    c = math.cos(yaw)
    s = math.sin(yaw)
    # right of the heading (c, s) is (s, -c)
    return (x + p.forward_offset * c + p.right_offset * s,
            y + p.forward_offset * s - p.right_offset * c, yaw)


@jit
def cone(tx_x, tx_y, tx_yaw, rx_x, rx_y, rx_yaw, p):
    """The geometry of one frame from the robot at tx to the robot at rx (module doc)."""
    ax, ay, ayaw = port(tx_x, tx_y, tx_yaw, p)
    bx, by, byaw = port(rx_x, rx_y, rx_yaw, p)
    dx = bx - ax
    dy = by - ay
    if dx * dx + dy * dy > p.max_range * p.max_range:
        return False
    if dx == 0.0 and dy == 0.0:
        return True  # coincident ports (not physical for discs): treat as in contact
    th = math.atan2(dy, dx)
    if abs(wrap_angle(th - ayaw)) > p.emit_half_angle:
        return False
    return abs(wrap_angle(th + math.pi - byaw)) <= p.accept_half_angle


@jit
def passes(geometric, draw, p):
    """The channel: the geometry, and a draw below ``success_probability`` when it is < 1."""
    return geometric and (p.success_probability >= 1.0 or draw < p.success_probability)


@jit
def link_passes(poses, tx, rx, p, seed, experiment, step):
    """Does a frame from robot ``tx`` to robot ``rx`` get through at control step ``step``?

    ``poses`` is the (N, 3) array of the robots; the draw is (IR_CHANNEL, step, tx): a robot
    sends to one robot per step, so each direction of a step has its own draw.
    """
    geometric = cone(poses[tx, 0], poses[tx, 1], poses[tx, 2],
                     poses[rx, 0], poses[rx, 1], poses[rx, 2], p)
    draw = uniform(seed, experiment, WORLD, IR_CHANNEL, step, tx)
    return passes(geometric, draw, p)


@jit
def frame_passes(poses, tx, p, seed, experiment, step):
    """:func:`link_passes` of the mating task: from robot ``tx`` to the other of two."""
    return link_passes(poses, tx, 1 - tx, p, seed, experiment, step)


@jit
def mating_link(poses, a, b, p, seed, experiment, step):
    """The project's one mating rule over IR (section V-A): robot ``a`` attempted, its frame
    reached ``b`` and ``b``'s answer reached ``a`` in the same step (the handshake's REQUEST
    and ACKNOWLEDGE; :mod:`cr_ir_link.protocol` carries them between nodes).
    """
    return (link_passes(poses, a, b, p, seed, experiment, step)
            and link_passes(poses, b, a, p, seed, experiment, step))


# -- from Python ----------------------------------------------------------------------------------
def _pose(pose) -> tuple[float, float, float]:
    try:
        x, y, yaw = pose
        x = float(x)
        y = float(y)
        yaw = float(yaw)
    except (TypeError, ValueError):
        raise ValueError(f'pose must be (x, y, yaw), got {pose!r}') from None
    if not math.isfinite(x + y + yaw):
        raise ValueError(f'pose must be finite, got {pose!r}')
    return x, y, yaw


def port_pose(pose, profile: IrProfile = SIMULATION_PROFILE) -> tuple[float, float, float]:
    """(x, y, yaw) of the IR port of a robot at ``pose``."""
    return port(*_pose(pose), profile.record())


def in_cone(tx_pose, rx_pose, profile: IrProfile = SIMULATION_PROFILE) -> bool:
    """The geometry of one frame from the robot at ``tx_pose`` to the robot at ``rx_pose``."""
    return bool(cone(*_pose(tx_pose), *_pose(rx_pose), profile.record()))


def transmit(tx_pose, rx_pose, profile: IrProfile = SIMULATION_PROFILE,
             draw: Optional[float] = None) -> bool:
    """One frame: :func:`in_cone` and, when ``success_probability`` < 1, ``draw`` < it.

    ``draw`` is the step's uniform draw of the direction (``cr_common.seeding``); the
    deterministic profile needs none.
    """
    if profile.success_probability < 1.0 and draw is None:
        raise ValueError('success_probability < 1 needs the draw of the step')
    return bool(passes(in_cone(tx_pose, rx_pose, profile), 0.0 if draw is None else float(draw),
                       profile.record()))
