"""The world core with N bodies: the mating task's world is its N = 2 case."""
import math

from cr_sim.world import (all_pairs, drive, drive_pairs, neighbour_pairs, place_uniform,
                          WORK_COLUMNS, WorldConfig)
import numpy as np
import pytest


def _placed(n, arena, seed=1):
    p = WorldConfig(arena_size=arena).record()
    poses = np.zeros((n, 3))
    assert place_uniform(poses, p, seed, 0, 0)
    return poses, p


def _min_gap(poses):
    d = np.hypot(*(poses[:, None, :2] - poses[None, :, :2]).transpose(2, 0, 1))
    d[np.diag_indices(len(poses))] = np.inf
    return d.min()


@pytest.mark.parametrize('n', [3, 10, 40])
def test_many_bodies_never_overlap_nor_leave_the_arena(n):
    poses, p = _placed(n, math.sqrt(n) * 0.8)
    rng = np.random.default_rng(n)
    for _ in range(300):
        drive(poses, rng.uniform(-0.25, 0.25, (n, 2)), 0.2, p)
        assert _min_gap(poses) >= 0.22 - 1e-9
        assert poses[:, :2].min() >= 0.11 - 1e-9
        assert poses[:, :2].max() <= p['arena_size'] - 0.11 + 1e-9


def test_neighbour_pairs_are_the_close_pairs():
    poses, p = _placed(60, 8.0)
    reach = 0.8
    side = int(math.ceil(p['arena_size'] / reach))
    pairs = np.zeros((60 * 59 // 2, 2), dtype=np.int64)
    m = neighbour_pairs(poses, reach, np.zeros(60, np.int64), np.zeros(60, np.int64),
                        np.zeros(side * side + 1, np.int64), pairs)
    found = {tuple(x) for x in pairs[:m]}
    brute = {(i, j) for i, j in all_pairs(60)
             if np.hypot(*(poses[i, :2] - poses[j, :2])) < reach}
    assert found == brute


def test_drive_over_neighbour_pairs_equals_all_pairs():
    poses, p = _placed(30, 4.0)
    other = poses.copy()
    rng = np.random.default_rng(0)
    reach = 2 * 0.11 + 2 * 0.25 * 0.2 + 1e-6
    side = int(math.ceil(p['arena_size'] / reach))
    pairs = np.zeros((30 * 29 // 2, 2), dtype=np.int64)
    scratch = (np.zeros(30, np.int64), np.zeros(30, np.int64),
               np.zeros(side * side + 1, np.int64))
    for _ in range(200):
        c = rng.uniform(-0.25, 0.25, (30, 2))
        drive(poses, c, 0.2, p)
        m = neighbour_pairs(other, reach, *scratch, pairs)
        drive_pairs(other, c, 0.2, p, pairs, m, np.empty((30, WORK_COLUMNS)))
        assert np.array_equal(poses, other)


def test_two_body_placement_is_the_mating_tasks():
    """Robot 0 takes draws 0..2, then robot 1 three per attempt: as with two robots alone."""
    poses, _ = _placed(2, 2.5, seed=7)
    again, _ = _placed(5, 2.5, seed=7)
    assert np.array_equal(poses, again[:2])
