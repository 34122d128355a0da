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

import math

from cr_common.jit import jit
from cr_common.observation import column_to_bearing
from cr_sim.camera import (BODY, DEFAULT_CAMERA, FACE_BOX, LED_BOX, partner_boxes,
                           perturb_boxes, pixel_box, view_nuisances)
from cr_sim.colony import battery_box
from cr_vision.colony_sight import FEATURE_LEVEL
import numpy as np

#: RGB rows: floor, wall, ceiling, body (neutral: the mating camera's), face, LED, pack.
PALETTE = np.array([(96, 96, 96), (176, 176, 170), (48, 48, 56), (120, 112, 104),
                    (220, 30, 30), (40, 220, 60), (40, 60, 220)], dtype=np.uint8)
FLOOR, WALL, CEILING, BODY_RGB, FACE_RGB, LED_RGB, PACK_RGB = range(7)
#: The height of the arena's walls (m): the mating camera's.
WALL_HEIGHT = DEFAULT_CAMERA.wall_height
assert int(PALETTE[:4].max()) < FEATURE_LEVEL <= int(PALETTE[4:].max(axis=1).min())


@jit
def _background(img, x, y, yaw, side, c, wall_height):
    """Floor, walls and ceiling: each column's ray to the square ``side`` x ``side``."""
    H = c.height
    for col in range(c.width):
        th = yaw - column_to_bearing(col, c.width, c.horizontal_fov)
        cos, sin = math.cos(th), math.sin(th)
        t = math.inf
        if cos > 1e-12:
            t = (side - x) / cos
        elif cos < -1e-12:
            t = -x / cos
        if sin > 1e-12:
            t = min(t, (side - y) / sin)
        elif sin < -1e-12:
            t = min(t, -y / sin)
        t = max(t, 1e-6)
        top = math.atan2(wall_height - c.camera_height, t)
        bottom = math.atan2(-c.camera_height, t)
        for row in range(H):
            e = (0.5 - (row + 0.5) / H) * c.vertical_fov
            k = CEILING if e > top else (WALL if e > bottom else FLOOR)
            img[row, col, 0] = PALETTE[k, 0]
            img[row, col, 1] = PALETTE[k, 1]
            img[row, col, 2] = PALETTE[k, 2]


@jit
def _paint(img, c0, c1, r0, r1, k, over):
    """Box [c0, c1) x [r0, r1) in colour ``k``: painted, or ``over`` (a colour feature) as the
    maximum of each channel.
    """
    for row in range(r0, r1):
        for col in range(c0, c1):
            for ch in range(3):
                v = PALETTE[k, ch]
                img[row, col, ch] = max(img[row, col, ch], v) if over else v


@jit
def render_view(poses, i, seen, batteries, cp, c, seed, colony, frame, boxes, img):
    """The image (H, W, 3) uint8 robot ``i`` sees, into ``img``: ``seen`` is its row of
    ``look`` (the robot seen, index 0; the pack seen, index 4; -1 none) at ``frame`` of colony
    ``colony`` of a run with ``seed``; ``boxes`` (3, 4) is scratch.
    """
    _background(img, poses[i, 0], poses[i, 1], poses[i, 2], cp.arena_size, c, WALL_HEIGHT)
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
                        _paint(img, c0, c1, r0, r1, k, row != BODY)
    b = int(seen[4])
    if b >= 0:
        found, _, c0, c1, r0, r1 = battery_box(poses, i, batteries[b, 0], batteries[b, 1], c,
                                               cp.battery_radius, cp.battery_height, boxes)
        if found:
            _paint(img, c0, c1, r0, r1, PACK_RGB, True)


def new_image(camera) -> np.ndarray:
    """An image of the camera record ``camera`` (``cr_sim.camera.PARAMS_DTYPE``) to render into."""
    return np.zeros((int(camera['height']), int(camera['width']), 3), dtype=np.uint8)
