"""World physics: kinematics against hand numbers, collisions, placement, validation."""
import math

from cr_sim.world import drive, MAX_SUBSTEPS, World, WorldConfig
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

TABLE_I = [(0.0, 0.0), (0.075, -0.075), (0.100, 0.200), (0.150, 0.150), (0.200, 0.100),
           (-0.075, 0.075), (-0.100, -0.200), (-0.150, -0.150), (-0.200, -0.100)]
STILL = (0.0, 0.0)


def far_world(p0=(0.5, 0.5, 0.0)):
    return World(WorldConfig(), poses=(p0, (2.0, 2.0, 0.0)))


def test_straight_150mm_s_moves_30mm():
    w = far_world((1.0, 0.5, 0.0))
    res = w.step(((0.15, 0.15), STILL))
    assert w.poses[0] == pytest.approx([1.03, 0.5, 0.0], abs=1e-12)
    assert not res.touched


def test_straight_along_heading():
    w = far_world((1.0, 0.5, math.pi / 2))
    w.step(((0.15, 0.15), STILL))
    assert w.poses[0] == pytest.approx([1.0, 0.53, math.pi / 2], abs=1e-12)


def test_rotate_left_is_ccw_0_03_over_b():
    w = far_world((1.0, 1.0, 0.0))
    w.step(((0.075, -0.075), STILL))
    assert w.poses[0] == pytest.approx([1.0, 1.0, 0.03 / 0.12], abs=1e-12)
    w.step(((-0.075, 0.075), STILL))
    assert w.poses[0] == pytest.approx([1.0, 1.0, 0.0], abs=1e-12)


def test_curve_right_is_exact_arc():
    # (100, 200): right slower than left -> clockwise (curve right)
    w = far_world((1.0, 1.0, 0.0))
    w.step(((0.1, 0.2), STILL))
    v, om = 0.15, (0.1 - 0.2) / 0.12
    th = om * 0.2
    x = 1.0 + v / om * math.sin(th)
    y = 1.0 - v / om * (math.cos(th) - 1.0)
    assert w.poses[0] == pytest.approx([x, y, th], abs=1e-12)
    assert th < 0 and y < 1.0


def test_substeps_equal_single_arc_without_collision():
    a = World(WorldConfig(), poses=((1.0, 1.0, 0.3), (2.2, 2.2, 0.0)))
    b = World(WorldConfig(max_substep_distance=0.001), poses=((1.0, 1.0, 0.3), (2.2, 2.2, 0.0)))
    for _ in range(5):
        a.step(((0.2, 0.1), (0.0, 0.0)))
        b.step(((0.2, 0.1), (0.0, 0.0)))
    np.testing.assert_allclose(a.poses, b.poses, atol=1e-9)


def test_wall_stops_and_reports():
    w = World(WorldConfig(), poses=((2.37, 1.0, 0.0), (1.0, 2.0, 0.0)))
    res = w.step(((0.15, 0.15), STILL))
    assert res.wall == (True, False) and not res.robots
    assert w.poses[0, 0] == pytest.approx(2.5 - 0.11)


def test_head_on_robots_stop_at_contact():
    w = World(WorldConfig(), poses=((1.0, 1.0, 0.0), (1.25, 1.0, math.pi)))
    res = w.step(((0.15, 0.15), (0.15, 0.15)))
    assert res.robots
    d = math.dist(w.poses[0, :2], w.poses[1, :2])
    assert d == pytest.approx(0.22, abs=1e-6) and d >= 0.22 - 1e-9
    for _ in range(20):
        w.step(((0.15, 0.15), (0.15, 0.15)))
        assert math.dist(w.poses[0, :2], w.poses[1, :2]) >= 0.22 - 1e-9


def test_no_tunnelling_at_huge_speed():
    cfg = WorldConfig(max_substep_distance=10.0, max_wheel_speed=100.0)  # only the sweep protects
    w = World(cfg, poses=((0.5, 1.0, 0.0), (2.0, 1.0, math.pi)))
    res = w.step(((50.0, 50.0), (50.0, 50.0)))  # 10 m per step each
    assert res.robots
    p = w.poses
    assert p[0, 0] < p[1, 0]  # never passed through each other
    assert math.dist(p[0, :2], p[1, :2]) >= 0.22 - 1e-9


def test_retreat_from_contact_is_free():
    w = World(WorldConfig(), poses=((1.0, 1.0, 0.0), (1.22, 1.0, math.pi)))
    res = w.step(((-0.15, -0.15), STILL))
    assert not res.robots and w.poses[0, 0] == pytest.approx(0.97)


def _check_invariant(w):
    p = w.poses
    r, L = w.config.body_radius, w.config.arena_size
    assert np.all(p[:, :2] >= r - 1e-9) and np.all(p[:, :2] <= L - r + 1e-9)
    assert math.dist(p[0, :2], p[1, :2]) >= 2 * r - 1e-9
    assert np.all(np.abs(p[:, 2]) <= math.pi + 1e-12)


@pytest.mark.parametrize('seed', range(5))
def test_1000_random_steps_never_overlap_or_leave(seed):
    rng = np.random.default_rng(seed)
    w = World(WorldConfig(arena_size=1.0))  # small arena: many collisions
    w.reset(seed=seed)
    hits = 0
    for k in range(1000):
        if k % 50 < 25:  # phases of head-on driving toward each other
            p = w.poses
            c = [TABLE_I[3], TABLE_I[3]]
            for i in (0, 1):
                q = p[1 - i]
                want = math.atan2(q[1] - p[i][1], q[0] - p[i][0])
                err = math.remainder(want - p[i][2], 2 * math.pi)
                if abs(err) > 0.2:
                    c[i] = TABLE_I[1] if err > 0 else TABLE_I[5]
            res = w.step(c)
        else:
            res = w.step((TABLE_I[rng.integers(9)], TABLE_I[rng.integers(9)]))
        hits += res.robots
        _check_invariant(w)
    assert hits > 0


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-3.0, 3.0)] * 4), min_size=1, max_size=20),
       st.integers(0, 2**31))
def test_property_random_speeds_keep_invariant(cmds, seed):
    w = World(WorldConfig(arena_size=1.0, max_wheel_speed=3.0))
    w.reset(seed=seed)
    for a, b, c, d in cmds:
        w.step(((a, b), (c, d)))
        _check_invariant(w)


def test_uniform_placement_inside_and_apart():
    w = World(WorldConfig(arena_size=0.6))  # cramped: rejection sampling is exercised
    xs = []
    for trial in range(500):
        p = w.reset(seed=1, trial=trial)
        _check_invariant(w)
        xs.append(p[0, 0])
    assert min(xs) < 0.2 and max(xs) > 0.4


def test_placement_is_a_function_of_seed_experiment_and_trial():
    a, b = World(), World()
    np.testing.assert_array_equal(a.reset(7, 2, 5), b.reset(7, 2, 5))
    b.reset(7, 2, 6)                       # another trial first: no effect on trial 5
    np.testing.assert_array_equal(a.reset(7, 2, 5), b.reset(7, 2, 5))
    for other in ((8, 2, 5), (7, 3, 5), (7, 2, 4)):
        assert not np.array_equal(a.reset(7, 2, 5), b.reset(*other))


def test_random_moves_placement():
    w = World(WorldConfig(placement='random_moves', placement_moves=10))
    start = w.poses
    p = w.reset(seed=3)
    _check_invariant(w)
    assert not np.allclose(p, start)
    assert np.all(np.abs(p[:, :2] - start[:, :2]) <= 10 * 0.04 + 1e-9)   # Table I: <= 40 mm/step
    w2 = World(WorldConfig(placement='random_moves', placement_moves=10))
    np.testing.assert_array_equal(w2.reset(seed=3), p)


def test_no_placement_keeps_the_poses():
    w = World(WorldConfig(placement='none'))
    w.poses = ((1.0, 1.0, 0.5), (2.0, 2.0, -0.5))
    np.testing.assert_array_equal(w.reset(seed=3, trial=9), w.poses)
    assert w.pose(0) == (1.0, 1.0, 0.5)


@pytest.mark.parametrize('kw', [{'arena_size': 0.0}, {'arena_size': float('nan')},
                                {'body_radius': -1.0}, {'wheel_base': 0.0},
                                {'max_wheel_speed': -0.2},
                                {'arena_size': 0.3}, {'placement': 'teleport'},
                                {'placement_moves': -1}, {'max_wheel_speed': 0.0},
                                {'max_substep_distance': 0.0}, {'placement_clearance': -1.0}])
def test_config_validation(kw):
    name = next(iter(kw))
    with pytest.raises(ValueError, match=name.split('_')[0]):
        WorldConfig(**kw)


def test_bad_poses_and_commands_raise():
    w = World()
    with pytest.raises(ValueError):
        w.set_poses(((float('nan'), 1.0, 0.0), (2.0, 2.0, 0.0)))
    with pytest.raises(ValueError):
        w.set_poses(((1.0, 1.0, 0.0), (1.1, 1.0, 0.0)))  # overlap
    with pytest.raises(ValueError):
        w.set_poses(((0.05, 1.0, 0.0), (2.0, 2.0, 0.0)))  # through the wall
    with pytest.raises(ValueError):
        w.set_poses(np.zeros((3, 3)))
    with pytest.raises(ValueError):
        w.step(((float('nan'), 0.0), STILL))
    with pytest.raises(ValueError):
        w.step(((0.0, 0.0),))
    with pytest.raises(ValueError):
        w.step((('a', 0.0), STILL))
    with pytest.raises(ValueError, match='within'):
        w.step(((1e9, 0.0), STILL))      # a runaway command is refused, never simulated


@pytest.mark.parametrize('v', [1e9, -1e12, math.inf, -math.inf, math.nan, 1e308])
def test_the_kernel_does_bounded_work_whatever_the_command(v):
    """The compiled drive() (the batch engine's, not guarded by World.step) clips a runaway
    speed to max_wheel_speed and stops a wheel given NaN: it used to split the step into
    ceil(|v| dt / 5 cm) sub-steps (4e9 for 1e9 m/s: a hang).
    """
    w = far_world((1.0, 1.0, 0.0))
    commands = np.array([[v, v], [0.0, 0.0]])
    drive(w.array, commands, 0.2, w.params)
    top = w.config.max_wheel_speed
    clipped = 0.0 if math.isnan(v) else math.copysign(top, v)
    assert w.poses[0] == pytest.approx([1.0 + clipped * 0.2, 1.0, 0.0], abs=1e-12)
    _check_invariant(w)


@pytest.mark.parametrize('dt', [math.nan, math.inf, -1.0])
def test_the_kernel_moves_nothing_for_an_interval_that_is_not_one(dt):
    w = far_world((1.0, 1.0, 0.0))
    before = w.poses
    assert drive(w.array, np.full((2, 2), 0.1), dt, w.params) == 0
    np.testing.assert_array_equal(w.poses, before)


def test_the_kernel_caps_its_substeps():
    """A huge interval (1e6 s in 1 mm sub-steps would be 1e9 of them) is at most MAX_SUBSTEPS
    sub-steps, and the invariant holds.
    """
    w = World(WorldConfig(max_substep_distance=1e-3), poses=((0.5, 0.5, 0.0), (2.0, 2.0, 0.0)))
    assert 1.0 * 1e6 / 1e-3 > 1000 * MAX_SUBSTEPS
    drive(w.array, np.array([[1.0, 0.9], [1.0, 1.0]]), 1e6, w.params)
    _check_invariant(w)


def test_poses_is_a_copy_and_settable():
    w = World()
    p = w.poses
    assert p.shape == (2, 3) and p.dtype == float
    p[0, 0] = 99.0
    assert w.poses[0, 0] != 99.0
    w.poses = ((1.0, 1.0, 0.5), (2.0, 2.0, -0.5))
    assert w.pose(1) == (2.0, 2.0, -0.5)
