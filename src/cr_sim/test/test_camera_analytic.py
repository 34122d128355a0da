"""The analytic vision path against rendering + OpenCV extraction: one geometry, so the
same blobs (kind, area, centroid, bearing) and the same state, for every random pose.
"""
import math

from cr_common.observation import Feature
from cr_sim.camera import analytic_blobs, analytic_visual_state, DEFAULT_CAMERA, render
from cr_sim.world import World, WorldConfig
from cr_vision.blobs import extract_blobs
from cr_vision.visual_state import state_from_blobs
import numpy as np

A0 = DEFAULT_CAMERA.a0
N = 3000


def random_near_poses(rng, n):
    """Random poses biased to the interesting range: partner 0.23..1.1 m, anywhere in view."""
    w = World(WorldConfig())
    out = []
    while len(out) < n:
        if rng.random() < 0.5:
            out.append(w.reset(seed=int(rng.integers(2 ** 31))))
            continue
        d = rng.uniform(0.23, 1.1)
        th = rng.uniform(-math.pi, math.pi)
        p = np.array(((1.25, 1.25, rng.uniform(-math.pi, math.pi)),
                      (1.25 + d * math.cos(th), 1.25 + d * math.sin(th),
                       rng.uniform(-math.pi, math.pi))))
        out.append(p)
    return out


def _close(a, b):
    if a.feature != b.feature:
        return False
    if a.feature == Feature.NONE:
        return True
    return abs(a.angle - b.angle) <= 0.01 and abs(a.size - b.size) <= 0.02


def test_analytic_equals_rendered_over_random_poses():
    rng = np.random.default_rng(2024)
    kinds = dict.fromkeys(Feature, 0)
    for p in random_near_poses(rng, N):
        for o in (0, 1):
            rendered = extract_blobs(render(p, o, DEFAULT_CAMERA))
            analytic = analytic_blobs(p, o, DEFAULT_CAMERA)
            assert [(b.feature, b.area, b.cx, b.cy, b.bearing) for b in rendered] == \
                [(b.feature, b.area, b.cx, b.cy, b.bearing) for b in analytic], (p, o)
            sr, sa = state_from_blobs(rendered, A0), state_from_blobs(analytic, A0)
            assert sr == sa or (sr.feature == sa.feature == Feature.NONE)
            kinds[sr.feature] += 1
    assert all(kinds[f] > N // 5 for f in Feature), kinds   # all three cases well represented


def test_fused_state_equals_blobs_then_state():
    rng = np.random.default_rng(7)
    for p in random_near_poses(rng, 500):
        w = World(poses=p)
        for o in (0, 1):
            a = state_from_blobs(analytic_blobs(w, o), A0)
            b = analytic_visual_state(w, o)
            assert a.feature == b.feature
            if a.visible:
                assert (a.angle, a.size, a.bearing, a.area) == (b.angle, b.size, b.bearing, b.area)
            c = analytic_visual_state(p, o, a0=A0)
            assert c.feature == b.feature and (not c.visible or c.size == b.size)


def test_analytic_accepts_world_array_and_tuples():
    p = np.array(((1.0, 1.25, 0.0), (1.9, 1.25, math.pi)))
    w = World(poses=p)
    ref = analytic_blobs(w, 0)
    assert analytic_blobs(p, 0) == ref
    assert analytic_blobs([tuple(p[0]), tuple(p[1])], 0) == ref
    assert [b.feature for b in ref] == [Feature.FACE, Feature.LED]
