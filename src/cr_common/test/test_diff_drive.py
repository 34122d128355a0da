"""cr_common.diff_drive: wheel speeds <-> twist, the pose algebra and odometry."""
import math

from cr_common.diff_drive import (arc, compose, invert, Odometry, Pose2D, twist_from_wheels,
                                  wheels_from_twist, yaw_quaternion)
from cr_common.robots import WHEEL_BASE
import pytest

TABLE_I_M_S = [(r / 1000.0, left / 1000.0) for r, left in (
    (0, 0), (75, -75), (100, 200), (150, 150), (200, 100), (-75, 75), (-100, -200),
    (-150, -150), (-200, -100))]


def test_a_turn_to_the_left_is_a_positive_angular_speed():
    v, w = twist_from_wheels(0.075, -0.075, WHEEL_BASE)   # Table I 'rotate left'
    assert v == 0.0 and w == pytest.approx(0.15 / WHEEL_BASE) and w > 0
    assert twist_from_wheels(0.15, 0.15, WHEEL_BASE) == (0.15, 0.0)


@pytest.mark.parametrize('wheel_base', [0.05, WHEEL_BASE, 0.13, 0.5])
def test_table_i_wheel_speeds_come_back_exactly_from_their_twist(wheel_base):
    # the lockstep graph's commands travel as twists: the world must get Table I's numbers
    for right, left in TABLE_I_M_S + [(0.25, -0.25), (0.25, 0.2)]:
        assert wheels_from_twist(*twist_from_wheels(right, left, wheel_base),
                                 wheel_base) == (right, left)


def test_twist_to_wheels_and_back():
    for v, w in [(0.1, 0.0), (0.0, 1.0), (-0.05, -0.7), (0.2, 2.5)]:
        right, left = wheels_from_twist(v, w, WHEEL_BASE)
        assert twist_from_wheels(right, left, WHEEL_BASE) == pytest.approx((v, w), abs=1e-8)


def test_non_finite_twist_gives_non_finite_wheels():
    assert not all(math.isfinite(x) for x in wheels_from_twist(math.nan, 0.0, WHEEL_BASE))
    assert not all(math.isfinite(x) for x in wheels_from_twist(0.0, math.inf, WHEEL_BASE))


def test_pose_algebra():
    a = Pose2D(1.0, 2.0, 0.5)
    b = Pose2D(-0.3, 0.4, -2.0)
    identity = compose(a, invert(a))
    assert identity == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    ab = compose(a, b)
    assert compose(invert(a), ab) == pytest.approx(b, abs=1e-12)
    assert compose(Pose2D(0, 0, math.pi / 2), Pose2D(1, 0, 0)) == pytest.approx(
        (0, 1, math.pi / 2), abs=1e-12)


def test_arc_is_the_exact_unicycle():
    # a quarter circle of radius 1 counter-clockwise from the origin, heading +x
    end = arc(Pose2D(0.0, 0.0, 0.0), math.pi / 2, math.pi / 2, 1.0)
    assert end == pytest.approx((1.0, 1.0, math.pi / 2), abs=1e-12)
    assert arc(Pose2D(0.0, 0.0, math.pi), 0.5, 0.0, 2.0) == pytest.approx((-1.0, 0.0, math.pi))


def test_odometry_integrates_wheel_speeds():
    odom = Odometry(WHEEL_BASE)
    for _ in range(5):
        odom.drive(0.15, 0.15, 0.2)
    assert odom.pose == pytest.approx((0.15, 0.0, 0.0))
    assert odom.twist == (0.15, 0.0)
    odom.drive(0.075, -0.075, 0.2)
    assert odom.pose.yaw == pytest.approx(0.2 * 0.15 / WHEEL_BASE)
    before = odom.pose
    odom.drive(math.nan, 0.0, 0.2)            # not integrated
    assert odom.pose == before


def test_yaw_quaternion():
    assert yaw_quaternion(0.0) == (0.0, 0.0, 0.0, 1.0)
    x, y, z, w = yaw_quaternion(math.pi)
    assert (x, y) == (0.0, 0.0) and z == pytest.approx(1.0) and w == pytest.approx(0.0, abs=1e-15)
