"""A colony robot's camera image: what ``cr_sim.colony.look`` sees, drawn. ROS-free, compiled.

The colony's graph gives each robot its camera image, as the mating task's simulator does,
and the robot's own vision node finds in it what the array engine's ``look`` computes
without one (``cr_vision.colony_sight``). The image is the mating task's panorama
(``cr_sim.camera``: column linear in bearing, row in elevation, 160 x 120 RGB) of the
colony's square arena, and on it what the colony's vision model sees:

* the nearest live robot in view (``look``'s robot): its body, its red face and its green
  LED, the boxes of ``cr_sim.camera.partner_boxes`` with the frame's nuisances
  (``view_nuisances``: a lost frame shows no robot, as ``observe_partner`` sees none);
* the nearest battery pack in view: a blue box (``cr_sim.colony.battery_box``).

The colony's vision has no occlusion (``cr_sim.colony``: bodies do not hide each other), and
the image keeps it so: each colour feature lives in a channel of its own -- face in red, LED in
green, pack in blue, each drawn as the maximum of its colour and what is under it -- and every
neutral colour (floor, walls, ceiling, bodies) stays below :data:`FEATURE_LEVEL` in all three.
Where a pack and a face overlap, both masks keep their whole boxes, so the blobs have exactly
the areas and centroids ``look`` computes. Other robots and packs, which ``look`` does not
report, are not drawn; image noise (``camera.image_noise``) is not modelled in a colony.
"""
from __future__ import annotations

from cr_common.jit import jit
from cr_sim.camera import (BODY, BODY_RGB, DEFAULT_CAMERA, draw_background, FACE_BOX, FACE_RGB,
                           LED_BOX, LED_RGB, paint_box, palette, partner_boxes, perturb_boxes,
                           pixel_box, view_nuisances)
from cr_sim.colony import battery_box
from cr_vision.colony_sight import FEATURE_LEVEL
import numpy as np

#: RGB rows: the mating camera's palette (cr_sim.camera.palette: floor, wall, ceiling, body,
#: face, LED), then the packs' blue.
PALETTE = np.vstack([palette(DEFAULT_CAMERA), np.array([(40, 60, 220)], dtype=np.uint8)])
PACK_RGB = len(PALETTE) - 1
#: The height of the arena's walls (m): the mating camera's.
WALL_HEIGHT = DEFAULT_CAMERA.wall_height
assert int(PALETTE[:4].max()) < FEATURE_LEVEL <= int(PALETTE[4:].max(axis=1).min())


@jit
def render_view(poses, i, seen, batteries, cp, c, seed, colony, frame, boxes, img):
    """The image (H, W, 3) uint8 robot ``i`` sees, into ``img``: ``seen`` is its row of
    ``look`` (the robot seen, index 0; the pack seen, index 4; -1 none) at ``frame`` of colony
    ``colony`` of a run with ``seed``; ``boxes`` (3, 4) is scratch.
    """
    draw_background(img, poses[i, 0], poses[i, 1], poses[i, 2], cp.arena_size, WALL_HEIGHT, c,
                    PALETTE)
    j = int(seen[0])
    if j >= 0:
        lost, shift, scale = view_nuisances(c, seed, colony, i, frame)
        if not lost:
            found, centre = partner_boxes(poses, i, j, c, boxes, 7)
            perturb_boxes(boxes, found, centre, shift, scale)
            for row, k in ((BODY, BODY_RGB), (FACE_BOX, FACE_RGB), (LED_BOX, LED_RGB)):
                if found & (1 << row):
                    c0, c1, r0, r1 = pixel_box(boxes, row, c)
                    if c0 < c1 and r0 < r1:
                        paint_box(img, c0, c1, r0, r1, PALETTE, k, row != BODY)
    b = int(seen[4])
    if b >= 0:
        found, _, c0, c1, r0, r1 = battery_box(poses, i, batteries[b, 0], batteries[b, 1], c,
                                               cp.battery_radius, cp.battery_height, boxes)
        if found:
            paint_box(img, c0, c1, r0, r1, PALETTE, PACK_RGB, True)


def new_image(camera) -> np.ndarray:
    """An image of the camera record ``camera`` (``cr_sim.camera.PARAMS_DTYPE``) to render into."""
    return np.zeros((int(camera['height']), int(camera['width']), 3), dtype=np.uint8)
