"""A colony robot's camera image and its vision: exactly what the array engine's look sees."""
import math

from cr_evolution import engine
from cr_evolution.colony import ColonyBatch
from cr_evolution.config import load
from cr_sim.colony_camera import new_image, render_view
from cr_vision.blobs import BlobConfig
from cr_vision.colony_sight import colony_sight, FEATURE_LEVEL
import numpy as np
import pytest

NUISANCES = ['camera.bearing_noise=0.05', 'camera.scale_noise=0.2', 'camera.loss_probability=0.2']


def _same(a, b):
    return a == b or (math.isnan(a) and math.isnan(b))


@pytest.mark.parametrize('sets', [[], NUISANCES], ids=['plain', 'nuisances'])
def test_the_vision_of_the_rendered_image_is_look_bit_for_bit(sets):
    b = ColonyBatch(load(sets=['colony.robots=8', 'colony.area_per_robot=0.5',
                               'colony.batteries_per_robot=1', 'colony.pack_bearing=blob',
                               *sets]), 3, [0], 10)
    scratch = engine.new_scratch(b.n_robots, int(b.cp['vision_cells']), b.batteries.shape[1],
                                 b.grid_cells)
    rng = np.random.default_rng(0)
    side = float(b.cp['arena_size'])
    image, boxes = new_image(b.camera), np.zeros((3, 4))
    a0, pack_a0 = float(b.camera['a0']), float(b.cp['battery_a0'])
    config = BlobConfig(fov=float(b.camera['horizontal_fov']))
    seen = {'robot': 0, 'face': 0, 'led': 0, 'pack': 0, 'both': 0}
    for frame in range(150):
        b.poses[0, :, :2] = rng.uniform(0.1, side - 0.1, (b.n_robots, 2))
        b.poses[0, :, 2] = rng.uniform(-math.pi, math.pi, b.n_robots)
        b.batteries[0] = rng.uniform(0.05, side - 0.05, b.batteries[0].shape)
        b.CI[0, engine.STEP] = frame
        engine.observe(0, b.poses, b.commands, b.batteries, b.RI, b.seen, b.cp, b.camera,
                       b.seed, b.CI, scratch)
        for i in range(b.n_robots):
            out = b.seen[0, i]
            render_view(b.poses[0], i, out, b.batteries[0], b.cp, b.camera, b.seed, 0, frame,
                        boxes, image)
            sight = colony_sight(image, a0, pack_a0, config, FEATURE_LEVEL)
            expected = (int(out[1]), out[2], out[3], out[4] >= 0, out[5], out[6])
            assert all(_same(x, y) for x, y in zip(sight, expected)), (frame, i, sight, out)
            seen['robot'] += out[0] >= 0
            seen['face'] += out[1] == 2
            seen['led'] += out[1] == 1
            seen['pack'] += out[4] >= 0
            seen['both'] += out[1] > 0 and out[4] >= 0
    assert min(seen.values()) >= 50, seen            # every case came up, many times


def test_a_pack_over_a_face_keeps_both_blobs_whole():
    b = ColonyBatch(load(sets=['colony.robots=2', 'colony.pack_bearing=blob']), 0, [0], 10)
    scratch = engine.new_scratch(2, int(b.cp['vision_cells']), b.batteries.shape[1],
                                 b.grid_cells)
    b.poses[0] = [(1.0, 1.0, 0.0), (1.5, 1.0, math.pi)]     # face to face, 0.5 m
    b.batteries[0, :] = (1.2, 1.0)                            # between them
    engine.observe(0, b.poses, b.commands, b.batteries, b.RI, b.seen, b.cp, b.camera, b.seed,
                   b.CI, scratch)
    out = b.seen[0, 0]
    assert out[1] == 2 and out[4] >= 0
    image = new_image(b.camera)
    render_view(b.poses[0], 0, out, b.batteries[0], b.cp, b.camera, b.seed, 0, 0,
                np.zeros((3, 4)), image)
    overlap = (image[:, :, 0] >= FEATURE_LEVEL) & (image[:, :, 2] >= FEATURE_LEVEL)
    assert overlap.any()
    sight = colony_sight(image, float(b.camera['a0']), float(b.cp['battery_a0']),
                         BlobConfig(fov=float(b.camera['horizontal_fov'])), FEATURE_LEVEL)
    assert sight == (2, out[2], out[3], True, out[5], out[6])


def test_the_engine_s_pack_bearing_is_its_centre_s_by_default():
    sets = ['colony.robots=4', 'colony.mating_refractory=100']
    centre = ColonyBatch(load(sets=sets), 1, [0], 600).run()
    blob = ColonyBatch(load(sets=sets + ['colony.pack_bearing=blob']), 1, [0], 600).run()
    same = ColonyBatch(load(sets=sets + ['colony.pack_bearing=centre']), 1, [0], 600).run()
    assert np.array_equal(centre.poses, same.poses)
    assert not np.array_equal(centre.poses, blob.poses)
