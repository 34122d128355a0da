"""What a colony robot's vision finds in its camera image: the robot and the pack it sees.

A colony robot's state (``cr_sim.colony.look``, the array engine's) is the paper's visual
state of the robot it sees -- its face, else its LED (section III, ``paper_state``) -- and the
angle and size state of the battery pack it sees. The colony's camera
(``cr_sim.colony_camera``) keeps each colour feature in a channel of its own, since the
colony's vision has no occlusion: a pixel belongs to the face where its red channel is at
least ``level``, to the LED where its green is, to a pack where its blue is. Each mask's
connected components are the blobs (``cr_vision.blobs.blobs_of_mask``: area, centroid, the
centroid column's bearing); the robot's state is the paper's of its face and LED blobs
(``state_from_blobs``), and the largest pack blob is the pack seen.

With the camera's image, :func:`colony_sight` gives exactly ``look``'s numbers under
``colony.pack_bearing: blob`` (the engine's option of a pack's bearing as a camera gives it):
``src/cr_evolution/test/test_colony_camera.py``.
"""
from __future__ import annotations

import math
from typing import NamedTuple

from cr_common.observation import Feature, normalized_angle
from cr_vision.blobs import BlobConfig, blobs_of_mask, check_image, DEFAULT_BLOB_CONFIG
from cr_vision.visual_state import size_state, state_from_blobs
import cv2
import numpy as np


#: A channel at or above this is a colour feature's (the colony camera,
#: ``cr_sim.colony_camera``, keeps its neutral colours below it).
FEATURE_LEVEL = 200


class ColonySight(NamedTuple):
    """What a colony robot sees: the robot (feature 0 none, 1 LED, 2 face; its normalized
    angle and size state, NaN when none) and the pack (seen or not; its angle and size).
    """

    feature: int
    angle: float
    size: float
    pack_seen: bool
    pack_angle: float
    pack_size: float


def colony_sight(image: np.ndarray, a0: float, pack_a0: float,
                 config: BlobConfig = DEFAULT_BLOB_CONFIG,
                 level: int = FEATURE_LEVEL) -> ColonySight:
    """The sight of an RGB uint8 image (module doc): ``a0`` maps the robot's blob areas
    (face and LED, as ``cr_sim.camera.observe_partner``), ``pack_a0`` the pack's; ``config``
    holds the image's horizontal field of view, ``level`` is the channel level of a colour
    feature. ValueError for anything but a (H, W, 3) uint8 image.
    """
    image = check_image(image)
    masks = cv2.split(cv2.threshold(image, level - 1, 255, cv2.THRESH_BINARY)[1])  # >= level
    robot = state_from_blobs(blobs_of_mask(masks[0], Feature.FACE, config)
                             + blobs_of_mask(masks[1], Feature.LED, config), a0)
    packs = blobs_of_mask(masks[2], Feature.NONE, config)   # a pack is no robot's feature
    if not packs:
        return ColonySight(int(robot.feature), robot.angle, robot.size, False, math.nan,
                           math.nan)
    return ColonySight(int(robot.feature), robot.angle, robot.size, True,
                       normalized_angle(packs[0].bearing), size_state(packs[0].area, pack_a0))
