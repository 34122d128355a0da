"""Camera rendering: geometry of what a robot sees, occlusion, nuisances, validation."""
import math

from cr_common.observation import column_to_bearing, Feature
from cr_sim.camera import (analytic_blobs, CameraConfig, DEFAULT_CAMERA, draw_background,
                           palette, render)
from cr_sim.world import World
from cr_vision.blobs import extract_blobs
import numpy as np
import pytest

C = DEFAULT_CAMERA


def poses_facing(d, observer_yaw=0.0, partner_yaw=math.pi, lateral=0.0):
    return np.array(((1.0, 1.25, observer_yaw), (1.0 + d, 1.25 + lateral, partner_yaw)))


def by_kind(blobs):
    out = {}
    for b in blobs:
        out.setdefault(b.feature, b)
    return out


def test_image_format():
    img = render(poses_facing(0.9), 0, C)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8


def test_straight_ahead_is_centre_column():
    b = by_kind(extract_blobs(render(poses_facing(0.9), 0, C)))
    assert set(b) == {Feature.FACE, Feature.LED}
    for blob in b.values():
        assert blob.cx == pytest.approx((C.width - 1) / 2)
        assert blob.bearing == pytest.approx(0.0, abs=1e-12)


def test_partner_on_the_left_gives_negative_bearing():
    # partner at +y (CCW of the heading = left), facing the observer
    p = np.array(((1.0, 1.0, 0.0), (1.5, 1.5, -3 * math.pi / 4)))
    b = by_kind(extract_blobs(render(p, 0, C)))
    assert b[Feature.FACE].bearing < 0 and b[Feature.LED].bearing < 0
    assert b[Feature.LED].bearing == pytest.approx(-math.pi / 4, abs=C.horizontal_fov / C.width)
    assert b[Feature.LED].cx < C.width / 2
    # and on the right
    p = np.array(((1.0, 1.0, 0.0), (1.5, 0.5, 3 * math.pi / 4)))
    b = by_kind(extract_blobs(render(p, 0, C)))
    assert b[Feature.LED].bearing == pytest.approx(math.pi / 4, abs=C.horizontal_fov / C.width)


def test_bearing_linear_in_column():
    for bearing in np.linspace(-1.4, 1.4, 15):
        th = -bearing  # world direction for an observer with yaw 0
        p = np.array(((1.25, 1.25, 0.0), (1.25 + 0.8 * math.cos(th), 1.25 + 0.8 * math.sin(th),
                                          th + math.pi)))
        led = by_kind(extract_blobs(render(p, 0, C)))[Feature.LED]
        assert led.bearing == pytest.approx(bearing, abs=0.5 * math.pi / C.width + 1e-9)


def test_behind_is_not_seen():
    p = poses_facing(0.9, observer_yaw=math.pi)
    assert extract_blobs(render(p, 0, C)) == []


def test_face_hidden_when_partner_turned_away():
    for partner_yaw in (0.0, 0.5, -0.5, math.pi / 2 + 0.1, -(math.pi / 2 + 0.1)):
        b = by_kind(extract_blobs(render(poses_facing(0.9, partner_yaw=partner_yaw), 0, C)))
        assert Feature.FACE not in b and Feature.LED in b


def test_face_visibility_edge_at_60_degrees():
    # observer direction seen from the partner: psi = pi - partner_yaw (partner at +x)
    for psi, seen in ((math.radians(59), True), (math.radians(61), False),
                      (math.radians(-59), True), (math.radians(-61), False)):
        b = by_kind(extract_blobs(render(poses_facing(0.9, partner_yaw=math.pi - psi), 0, C)))
        assert (Feature.FACE in b) == seen


def test_oblique_face_is_narrower():
    head_on = by_kind(extract_blobs(render(poses_facing(0.9), 0, C)))[Feature.FACE]
    oblique = by_kind(extract_blobs(render(poses_facing(0.9, partner_yaw=math.pi - 0.9), 0, C)))
    assert oblique[Feature.FACE].area < head_on.area


def test_size_falls_with_distance():
    areas = {Feature.FACE: [], Feature.LED: []}
    for d in (0.3, 0.5, 0.7, 0.9, 1.3, 1.8):
        b = by_kind(extract_blobs(render(poses_facing(d), 0, C)))
        for f in areas:
            areas[f].append(b[f].area)
    face, led = areas[Feature.FACE], areas[Feature.LED]
    assert all(x > y for x, y in zip(face, face[1:])), face
    # the small LED quantizes (3 x 4 px at 0.7 and 0.9 m): non-increasing, falling overall
    assert all(x >= y for x, y in zip(led, led[1:])) and led[0] > 5 * led[-1], led
    # roughly 1/d^2: (0.9 -> 0.45 m) at least triples the face area
    a9 = by_kind(extract_blobs(render(poses_facing(0.9), 0, C)))[Feature.FACE].area
    a45 = by_kind(extract_blobs(render(poses_facing(0.45), 0, C)))[Feature.FACE].area
    assert a45 > 3 * a9


def panorama(x, y, yaw, cfg):
    """The background by its definition, pixel by pixel: a pixel is ceiling above the wall's
    top edge in its column, wall above the bottom edge, floor below (numpy, vectorized).
    """
    bearings = column_to_bearing(np.arange(cfg.width, dtype=float), cfg.width,
                                 cfg.horizontal_fov)
    th = yaw - bearings
    with np.errstate(divide='ignore', invalid='ignore'):
        tx = np.where(np.cos(th) > 1e-12, (cfg.arena_size - x) / np.cos(th),
                      np.where(np.cos(th) < -1e-12, -x / np.cos(th), np.inf))
        ty = np.where(np.sin(th) > 1e-12, (cfg.arena_size - y) / np.sin(th),
                      np.where(np.sin(th) < -1e-12, -y / np.sin(th), np.inf))
    t = np.maximum(np.minimum(tx, ty), 1e-6)
    top = np.arctan2(cfg.wall_height - cfg.camera_height, t)
    bottom = np.arctan2(-cfg.camera_height, t)
    e = ((0.5 - (np.arange(cfg.height) + 0.5) / cfg.height) * cfg.vertical_fov)[:, None]
    label = np.where(e > top, 2, np.where(e > bottom, 1, 0))      # ceiling, wall, floor
    return palette(cfg)[label]


WIDE = CameraConfig(width=97, height=61, horizontal_fov=2 * math.pi, floor_rgb=(1, 2, 3))


@pytest.mark.parametrize('cfg', [C, WIDE])
def test_background_is_the_panorama_of_its_definition(cfg):
    rng = np.random.default_rng(4)
    img = np.empty((cfg.height, cfg.width, 3), np.uint8)
    for x, y, yaw in zip(*rng.uniform(0.05, cfg.arena_size - 0.05, (2, 300)),
                         rng.uniform(-4.0, 4.0, 300)):
        draw_background(img, x, y, yaw, cfg.arena_size, cfg.wall_height, cfg.record(a0=1.0),
                        palette(cfg))
        assert np.array_equal(img, panorama(x, y, yaw, cfg)), (x, y, yaw)


def test_body_occludes_walls_and_is_neutral():
    p = poses_facing(0.5, partner_yaw=0.0)  # partner faces away: body and LED only
    img = render(p, 0, C)
    col = img[:, C.width // 2]
    assert (col == C.body_rgb).all(axis=1).sum() > 10  # body pixels hide the wall behind it
    empty = render(poses_facing(0.5, observer_yaw=math.pi), 0, C)
    assert not (empty == C.body_rgb).all(axis=2).any()
    assert [b.feature for b in extract_blobs(img)] == [Feature.LED]


def test_face_drawn_on_body_front_below_led():
    b = by_kind(extract_blobs(render(poses_facing(0.6), 0, C)))
    assert b[Feature.FACE].cy > b[Feature.LED].cy  # face lower in the image than the LED


def test_observer_one_and_world_input():
    w = World(poses=poses_facing(0.9))
    b1 = extract_blobs(render(w, 1, C))
    assert {b.feature for b in b1} == {Feature.FACE, Feature.LED}
    assert render(w, 0, C).tobytes() == render(w.poses, 0, C).tobytes()


def test_loss_probability_draws_per_frame():
    cfg = CameraConfig(loss_probability=1.0)
    img = render(poses_facing(0.9), 0, cfg)
    assert not img.any() and extract_blobs(img) == []
    assert analytic_blobs(poses_facing(0.9), 0, cfg) == []
    half = CameraConfig(loss_probability=0.5)
    lost = [not render(poses_facing(0.9), 0, half, seed=5, frame=k).any() for k in range(400)]
    assert 150 < sum(lost) < 250
    # both paths lose the same frames
    assert lost == [analytic_blobs(poses_facing(0.9), 0, half, seed=5, frame=k) == []
                    for k in range(400)]


def test_noise_std():
    cfg = CameraConfig(noise_std=8.0)
    clean = render(poses_facing(0.9), 0, C).astype(float)
    noisy = render(poses_facing(0.9), 0, cfg, seed=1).astype(float)
    assert np.std(noisy - clean) == pytest.approx(8.0, rel=0.1)
    # the features survive moderate noise and nothing else is segmented
    b = extract_blobs(render(poses_facing(0.9), 0, cfg, seed=1, frame=1))
    assert {x.feature for x in b} == {Feature.FACE, Feature.LED}
    assert max(x.area for x in b if x.feature == Feature.FACE) >= 100
    # the same frame, the same image; another frame, other noise
    a = render(poses_facing(0.9), 0, cfg, seed=3, frame=7)
    assert a.tobytes() == render(poses_facing(0.9), 0, cfg, seed=3, frame=7).tobytes()
    assert a.tobytes() != render(poses_facing(0.9), 0, cfg, seed=3, frame=8).tobytes()


def test_bearing_and_scale_noise_move_and_resize_the_partner():
    p = poses_facing(0.9)
    clean = {b.feature: b for b in analytic_blobs(p, 0, C)}
    shifted = CameraConfig(bearing_noise_std=0.1)
    scaled = CameraConfig(scale_noise_std=0.2)
    moves = [analytic_blobs(p, 0, shifted, frame=k)[0].bearing for k in range(200)]
    assert 0.05 < np.std(moves) < 0.15 and abs(np.mean(moves)) < 0.03
    areas = [analytic_blobs(p, 0, scaled, frame=k)[0].area for k in range(200)]
    assert np.std(np.log(areas)) == pytest.approx(0.4, rel=0.3)    # area ~ k^2
    # the rendered image shows the same perturbed partner
    for k in range(20):
        rendered = extract_blobs(render(p, 0, scaled, frame=k))
        analytic = analytic_blobs(p, 0, scaled, frame=k)
        assert [(b.feature, b.area, b.cx) for b in rendered] == \
            [(b.feature, b.area, b.cx) for b in analytic]
    assert clean[Feature.FACE].area > 100


def test_bad_inputs():
    with pytest.raises(ValueError):
        render(np.array(((np.nan, 1, 0), (2, 2, 0.0))), 0, C)
    with pytest.raises(ValueError):
        analytic_blobs(np.array(((np.nan, 1, 0), (2, 2, 0.0))), 0, C)
    with pytest.raises(ValueError):
        render(np.zeros((3, 3)), 0, C)
    with pytest.raises(ValueError):
        render(poses_facing(0.9), 2, C)
    for kw in ({'width': 1}, {'horizontal_fov': 0.0}, {'loss_probability': 1.5},
               {'noise_std': -1.0}, {'face_top': 0.2}, {'camera_height': 0.05},
               {'bearing_noise_std': -0.1}, {'scale_noise_std': math.nan},
               {'a0': -1.0}, {'face_rgb': (300, 0, 0)}):
        with pytest.raises(ValueError, match=next(iter(kw)).split('_')[0]):
            CameraConfig(**kw)


def test_column_bearing_consistency():
    assert column_to_bearing(-0.5, 160) == pytest.approx(-math.pi / 2)
    assert column_to_bearing(159.5, 160) == pytest.approx(math.pi / 2)
    assert column_to_bearing(79.5, 160) == 0.0
