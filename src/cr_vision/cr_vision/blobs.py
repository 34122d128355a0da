"""Colour-blob extraction with OpenCV: RGB image -> list of :class:`Blob` (section III).

The pipeline is the classic one of the Cyber Rodent vision: convert to HSV, threshold the two
colour features (red face, green LED), label the connected components of each mask
(``cv2.connectedComponentsWithStats``, 8-connectivity) and report each component of at least
``min_area`` pixels with its area, centroid and bearing. The bearing of a blob is that of its
centroid column under the panoramic camera model
(:func:`~cr_common.observation.column_to_bearing`): bearing is linear in column over the
horizontal field of view ``fov``.

Thresholds use OpenCV's HSV ranges: H in [0, 180), S and V in [0, 255]. Red wraps around
H = 0, so the face mask is the union of [0, red_hue_high] and [red_hue_low_wrap, 180).
Neutral colours (saturation below ``min_saturation``) are never segmented, which is how the
simulated camera's floor, walls and robot bodies are ignored.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from cr_common.observation import Blob, column_to_bearing, Feature, VisualState
from cr_vision.visual_state import state_from_blobs
import cv2
import numpy as np


@dataclass(frozen=True)
class BlobConfig:
    """HSV thresholds, minimum blob size and camera model of the extraction.

    Defaults match the simulated camera (:mod:`cr_sim.camera`): face colour (220, 30, 30),
    LED colour (40, 220, 60), neutral background.
    """

    red_hue_high: int = 10          #: face: H in [0, red_hue_high] ...
    red_hue_low_wrap: int = 170     #: ... or H in [red_hue_low_wrap, 179]
    green_hue_low: int = 40         #: LED: H in [green_hue_low, green_hue_high]
    green_hue_high: int = 85
    min_saturation: int = 100       #: S >= this for both features
    min_value: int = 80             #: V >= this for both features
    min_area: int = 1               #: components smaller than this (pixels) are dropped
    fov: float = math.pi            #: horizontal field of view of the image, rad

    def __post_init__(self):
        for name in ('red_hue_high', 'red_hue_low_wrap', 'green_hue_low', 'green_hue_high'):
            v = getattr(self, name)
            if not 0 <= v <= 179:
                raise ValueError(f'{name} must be in [0, 179], got {v!r}')
        if self.green_hue_low > self.green_hue_high:
            raise ValueError('green_hue_low must be <= green_hue_high')
        for name in ('min_saturation', 'min_value'):
            v = getattr(self, name)
            if not 0 <= v <= 255:
                raise ValueError(f'{name} must be in [0, 255], got {v!r}')
        if not self.min_area >= 1:
            raise ValueError(f'min_area must be >= 1, got {self.min_area!r}')
        if not (math.isfinite(self.fov) and 0.0 < self.fov <= 2.0 * math.pi):
            raise ValueError(f'fov must be in (0, 2*pi], got {self.fov!r}')


DEFAULT_BLOB_CONFIG = BlobConfig()


def check_image(image) -> np.ndarray:
    if not isinstance(image, np.ndarray):
        raise ValueError(f'image must be a numpy array, got {type(image).__name__}')
    if image.ndim != 3 or image.shape[2] != 3 or image.shape[0] < 1 or image.shape[1] < 1:
        raise ValueError(f'image must have shape (H, W, 3), got {image.shape}')
    if image.dtype != np.uint8:
        raise ValueError(f'image must be uint8 RGB, got dtype {image.dtype}')
    return np.ascontiguousarray(image)


def feature_masks(image: np.ndarray, config: BlobConfig = DEFAULT_BLOB_CONFIG
                  ) -> dict[Feature, np.ndarray]:
    """The binary (uint8 0/255) masks of the face and LED colours of an RGB uint8 image."""
    image = check_image(image)
    return _hsv_masks(cv2.cvtColor(image, cv2.COLOR_RGB2HSV), config)


def _hsv_masks(hsv: np.ndarray, c: BlobConfig) -> dict[Feature, np.ndarray]:
    face = cv2.bitwise_or(
        cv2.inRange(hsv, (0, c.min_saturation, c.min_value), (c.red_hue_high, 255, 255)),
        cv2.inRange(hsv, (c.red_hue_low_wrap, c.min_saturation, c.min_value), (179, 255, 255)))
    led = cv2.inRange(hsv, (c.green_hue_low, c.min_saturation, c.min_value),
                      (c.green_hue_high, 255, 255))
    return {Feature.FACE: face, Feature.LED: led}


def blobs_of_mask(mask: np.ndarray, feature: Feature,
                  config: BlobConfig = DEFAULT_BLOB_CONFIG) -> list[Blob]:
    """Connected components (8-connectivity) of one binary mask as blobs, largest first."""
    return _blobs_in_window(mask, 0, 0, mask.shape[1], feature, config)


def _blobs_in_window(mask: np.ndarray, x0: int, y0: int, width: int, feature: Feature,
                     config: BlobConfig) -> list[Blob]:
    """:func:`blobs_of_mask` of an image of ``width`` columns that is zero outside the window
    ``mask`` whose top-left pixel is (x0, y0).
    """
    x, y, w, h = cv2.boundingRect(mask)  # of the non-zero pixels: label only that window
    if w == 0 or h == 0:
        return []
    n, _, stats, centroids = cv2.connectedComponentsWithStats(
        np.ascontiguousarray(mask[y:y + h, x:x + w]), connectivity=8)
    x += x0
    y += y0
    out = []
    for i in range(1, n):  # 0 is the background
        area = int(stats[i, cv2.CC_STAT_AREA])
        if area < config.min_area:
            continue
        cx, cy = float(centroids[i, 0]) + x, float(centroids[i, 1]) + y
        out.append(Blob(feature, column_to_bearing(cx, width, config.fov), float(area), cx, cy))
    out.sort(key=lambda b: -b.area)
    return out


def extract_blobs(image: np.ndarray, config: BlobConfig = DEFAULT_BLOB_CONFIG) -> list[Blob]:
    """All face and LED blobs of an RGB uint8 image (H, W, 3): faces first, each largest first.

    Raises ValueError for anything but a (H, W, 3) uint8 array.
    """
    # Both masks need S >= min_saturation and V >= min_value: find the bounding box of those
    # pixels (a few, in a simulated image) and compute feature_masks only there.
    image = check_image(image)
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
    x, y, w, h = cv2.boundingRect(
        cv2.inRange(hsv, (0, config.min_saturation, config.min_value), (255, 255, 255)))
    if w == 0 or h == 0:
        return []
    masks = _hsv_masks(hsv[y:y + h, x:x + w], config)
    width = image.shape[1]
    return (_blobs_in_window(masks[Feature.FACE], x, y, width, Feature.FACE, config)
            + _blobs_in_window(masks[Feature.LED], x, y, width, Feature.LED, config))


def visual_state_of_image(image: np.ndarray, a0: float,
                          config: BlobConfig = DEFAULT_BLOB_CONFIG) -> VisualState:
    """Shortcut: :func:`state_from_blobs` of :func:`extract_blobs` of an image."""
    return state_from_blobs(extract_blobs(image, config), a0)


def warm_up(config: BlobConfig = DEFAULT_BLOB_CONFIG, a0: float = 261.0) -> VisualState:
    """:func:`visual_state_of_image` of an image with a face and an LED blob, once.

    The first image with a blob in it would otherwise wait for numba to load the compiled
    state of :mod:`cr_vision.visual_state` from its cache (0.6 s in a node: its first frames
    late by that much). Returns the state (a face, since it is larger).
    """
    image = np.full((40, 80, 3), 128, np.uint8)
    image[10:30, 10:30] = (220, 30, 30)       # the simulated camera's face colour
    image[15:25, 50:60] = (40, 220, 60)       # its LED colour
    return visual_state_of_image(image, a0, config)
