"""The Cyber Rodent as a differential-drive base: wheel speeds <-> body twist, and odometry.

The one place where a robot's two wheel speeds (right, left; m/s, the pairs of Table I) and
the body twist of a standard ``cmd_vel`` (geometry_msgs/Twist: ``linear.x`` forward, m/s;
``angular.z`` counter-clockwise, rad/s; REP-103) are turned into each other, and where a
base's odometry is integrated from its wheels. ROS-free: the wheels node, the simulator and
any driver use these functions, so the graph has one kinematic model.

With ``b`` the wheel base (the distance between the wheels):

    v = (right + left) / 2,  w = (right - left) / b
    right = v + w b / 2,     left = v - w b / 2

Floating point makes the round trip inexact by an ulp (0.1 m/s comes back as
0.10000000000000002): :func:`wheels_from_twist` rounds each wheel to
:data:`WHEEL_SPEED_RESOLUTION`, far below any motor driver's resolution, so a twist made from
wheel speeds that are multiples of it (Table I's are whole mm/s) gives exactly those wheel
speeds back, and the lockstep graph, whose commands travel as twists, drives the world with
the batch engine's very numbers.
"""
from __future__ import annotations

import math
from typing import NamedTuple

#: m/s: wheel speeds from a twist are rounded to this (module doc).
WHEEL_SPEED_RESOLUTION = 1e-9
_DIGITS = 9
assert 10.0 ** -_DIGITS == WHEEL_SPEED_RESOLUTION


def twist_from_wheels(right: float, left: float, wheel_base: float) -> tuple[float, float]:
    """(linear m/s, angular rad/s) of a body whose wheels turn at ``right``, ``left`` m/s."""
    return 0.5 * (right + left), (right - left) / wheel_base


def wheels_from_twist(linear: float, angular: float, wheel_base: float) -> tuple[float, float]:
    """(right, left) wheel speeds, m/s, that give the body twist ``linear`` (m/s, forward)
    and ``angular`` (rad/s, counter-clockwise), each rounded to WHEEL_SPEED_RESOLUTION (module
    doc). Not finite in, not finite out: callers validate first.
    """
    half = 0.5 * angular * wheel_base
    right, left = linear + half, linear - half
    if not (math.isfinite(right) and math.isfinite(left)):
        return right, left
    return round(right, _DIGITS) + 0.0, round(left, _DIGITS) + 0.0


class Pose2D(NamedTuple):
    """A planar pose: x, y (m) and yaw (rad, counter-clockwise from +x)."""

    x: float
    y: float
    yaw: float


def compose(a: Pose2D, b: Pose2D) -> Pose2D:
    """The pose ``b`` (given in frame ``a``) in ``a``'s parent frame: a * b."""
    c, s = math.cos(a.yaw), math.sin(a.yaw)
    return Pose2D(a.x + c * b.x - s * b.y, a.y + s * b.x + c * b.y,
                  math.remainder(a.yaw + b.yaw, 2.0 * math.pi))


def invert(a: Pose2D) -> Pose2D:
    """The inverse pose: composed with ``a`` it gives the identity."""
    c, s = math.cos(a.yaw), math.sin(a.yaw)
    return Pose2D(-c * a.x - s * a.y, s * a.x - c * a.y, -a.yaw)


def arc(pose: Pose2D, linear: float, angular: float, dt: float) -> Pose2D:
    """The pose after ``dt`` s along the exact arc of a constant twist (a straight line when
    ``angular`` is 0).
    """
    x, y, yaw = pose
    if abs(angular) < 1e-12:
        return Pose2D(x + linear * dt * math.cos(yaw), y + linear * dt * math.sin(yaw), yaw)
    r = linear / angular
    yaw2 = yaw + angular * dt
    return Pose2D(x + r * (math.sin(yaw2) - math.sin(yaw)),
                  y - r * (math.cos(yaw2) - math.cos(yaw)),
                  math.remainder(yaw2, 2.0 * math.pi))


class Odometry:
    """A base's odometry: its pose in its ``odom`` frame integrated from the wheel speeds it
    drove with (dead reckoning, as wheel encoders report: a push or a collision the wheels do
    not feel is drift), and its latest twist. Starts at the origin of ``odom``.
    """

    def __init__(self, wheel_base: float):
        self.wheel_base = wheel_base
        self.pose = Pose2D(0.0, 0.0, 0.0)
        self.twist = (0.0, 0.0)

    def drive(self, right: float, left: float, dt: float) -> Pose2D:
        """Integrate ``dt`` s at the wheel speeds (right, left), m/s; the new pose."""
        self.twist = twist_from_wheels(right, left, self.wheel_base)
        if dt > 0.0 and all(math.isfinite(v) for v in (right, left, dt)):
            self.pose = arc(self.pose, *self.twist, dt)
        return self.pose


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the rotation by ``yaw`` about +z."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)
