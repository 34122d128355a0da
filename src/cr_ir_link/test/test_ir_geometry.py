"""IR port geometry and cone: in/out, range, symmetry, the 25 mm offset, randomness."""
import dataclasses
import math

from cr_common import seeding
from cr_ir_link.geometry import (frame_passes, HARDWARE_PROFILE, in_cone, IrProfile, port_pose,
                                 SIMULATION_PROFILE, transmit)
import numpy as np
import pytest

P = SIMULATION_PROFILE
NO_OFFSET = dataclasses.replace(P, right_offset=0.0)


def facing(d, lateral=0.0):
    """Two robots facing each other along x, ports aligned when lateral = 0.05 (see below)."""
    return (0.0, 0.0, 0.0), (d, lateral, math.pi)


def test_port_pose():
    assert port_pose((1.0, 2.0, 0.0)) == pytest.approx((1.1, 1.975, 0.0))
    assert port_pose((1.0, 2.0, math.pi / 2)) == pytest.approx((1.025, 2.1, math.pi / 2))


def test_ports_aligned_pass():
    # A's port at (0.1, -0.025); B (yaw pi) has its port at (d - 0.1, lateral + 0.025)
    a, b = facing(0.8, lateral=-0.05)
    assert in_cone(a, b) and in_cone(b, a)
    assert transmit(a, b, P) and transmit(b, a, P)


def test_range():
    # port distance = d - 0.2 with aligned ports
    assert in_cone(*facing(1.1 - 1e-9, -0.05))
    assert not in_cone(*facing(1.1 + 1e-6, -0.05))
    assert in_cone(*facing(1.2 - 1e-9, -0.05), HARDWARE_PROFILE)
    assert not in_cone(*facing(1.2 + 1e-6, -0.05), HARDWARE_PROFILE)


def test_cone_edges_emit_and_accept():
    a = (0.0, 0.0, 0.0)
    pa = port_pose(a)
    for ang, ok in ((math.pi / 9 - 0.01, True), (math.pi / 9 + 0.01, False)):
        # B's port on a ray at `ang` from A's port axis, B facing back at A's port
        bx, by = pa[0] + 0.5 * math.cos(ang), pa[1] + 0.5 * math.sin(ang)
        byaw = ang + math.pi
        # place B's centre so that its port lands at (bx, by)
        c, s = math.cos(byaw), math.sin(byaw)
        b = (bx - 0.1 * c - 0.025 * s, by - 0.1 * s + 0.025 * c, byaw)
        assert port_pose(b)[:2] == pytest.approx((bx, by))
        assert in_cone(a, b) == ok
        assert in_cone(b, a) == ok  # symmetric profile: both directions agree
        # the receiver turned away by more than the accept angle kills it
        b_turned = (b[0], b[1], b[2] + 0.5)
        assert not in_cone(a, b_turned)


def test_back_to_back_and_side_by_side_fail():
    assert not in_cone((0.0, 0.0, math.pi), (0.5, 0.0, 0.0))
    assert not in_cone((0.0, 0.0, 0.0), (0.0, 0.5, math.pi))


def test_offset_matters():
    # perfectly head-on centres at 0.3 m: ports 0.1 m apart along x but 0.05 m apart sideways,
    # atan(0.05 / 0.1) = 26.6 deg > 20 deg: fails; without the offset it would pass
    a, b = facing(0.3)
    assert not in_cone(a, b) and in_cone(a, b, NO_OFFSET)
    # shifting B 50 mm to A's right aligns the ports again
    a, b = facing(0.3, lateral=-0.05)
    assert in_cone(a, b)
    # and at 0.8 m the same 50 mm offset is inside the cone (atan(0.05 / 0.6) = 4.8 deg)
    assert in_cone(*facing(0.8))


def test_symmetry_random_poses():
    rng = np.random.default_rng(0)
    passed = 0
    for _ in range(3000):
        a = (rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(-math.pi, math.pi))
        b = (rng.uniform(0, 1), rng.uniform(0, 1), rng.uniform(-math.pi, math.pi))
        assert in_cone(a, b) == in_cone(b, a)
        assert in_cone(a, b) <= in_cone(a, b, HARDWARE_PROFILE)  # wider profile contains it
        passed += in_cone(a, b)
    assert passed > 0


def test_asymmetric_profile_is_directional():
    prof = IrProfile(emit_half_angle=math.pi / 3, accept_half_angle=math.pi / 18)
    a = (0.0, 0.0, 0.5)  # A's axis rotated 0.5 rad (28.6 deg) away from B
    pa = port_pose(a, prof)
    byaw = math.pi  # B looks back along -x
    b = (pa[0] + 0.6 + 0.1, pa[1] - 0.025, byaw)  # B's right is +y
    assert port_pose(b, prof)[1] == pytest.approx(pa[1])
    assert in_cone(a, b, prof) and not in_cone(b, a, prof)


def test_stochastic_transmit_and_draws():
    a, b = facing(0.8, -0.05)
    draws = [seeding.uniform(1, 0, seeding.WORLD, seeding.IR_CHANNEL, step, 0)
             for step in range(2000)]
    ok = sum(transmit(a, b, HARDWARE_PROFILE, u) for u in draws)
    assert 0.65 < ok / 2000 < 0.75
    assert not transmit((0.0, 0.0, math.pi), (0.5, 0.0, 0.0), HARDWARE_PROFILE, 0.0)
    # the deterministic profile needs no draw
    assert transmit(a, b, P) and transmit(a, b, P, 0.99)
    with pytest.raises(ValueError):
        transmit(a, b, HARDWARE_PROFILE)


def test_frame_passes_draws_once_per_step_and_direction():
    a, b = facing(0.8, -0.05)
    poses = np.array((a, b))
    record = HARDWARE_PROFILE.record()
    for step in range(200):
        for tx in (0, 1):
            u = seeding.uniform(5, 2, seeding.WORLD, seeding.IR_CHANNEL, step, tx)
            expected = transmit(poses[tx], poses[1 - tx], HARDWARE_PROFILE, u)
            assert frame_passes(poses, tx, record, 5, 2, step) == expected
            assert frame_passes(poses, tx, record, 5, 2, step) == expected   # same step: same


def test_bad_inputs():
    with pytest.raises(ValueError):
        in_cone((math.nan, 0.0, 0.0), (0.5, 0.0, math.pi))
    with pytest.raises(ValueError):
        port_pose((0.0, 0.0))
    with pytest.raises(ValueError):
        port_pose('abc')
    for kw in ({'emit_half_angle': 0.0}, {'accept_half_angle': 4.0}, {'max_range': -1.0},
               {'success_probability': 1.5}, {'right_offset': math.inf}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            IrProfile(**kw)


def test_numpy_rows_accepted():
    poses = np.array((facing(0.8, -0.05)[0], facing(0.8, -0.05)[1]))
    assert transmit(poses[0], poses[1], P)
