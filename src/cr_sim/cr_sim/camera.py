"""The simulated CR camera: what a robot sees of its partner, as an image or analytically.

Camera model
    The real CR has an omnidirectional camera; we model the paper's visual angle range
    [-pi/2, pi/2] (section III) as a panoramic (cylindrical, equirectangular) image taken at the
    body centre, ``camera_height`` above the floor: column is linear in bearing
    (:func:`cr_common.observation.column_to_bearing`; bearing positive to the right, the
    image's left half shows the robot's left) and row is linear in elevation over
    ``vertical_fov`` (row 0 at the top). Image: RGB uint8, (height, width, 3) = (120, 160, 3).

What is drawn (painter's order)
    * floor, walls (``wall_height``, square arena ``arena_size``, ray-cast per column) and
      ceiling, all neutral (low saturation: segmentation ignores them);
    * the partner's body, a neutral cylinder (``body_radius``, ``body_height``), hiding the
      walls behind it;
    * its face, a red area on the front of the shell: the arc of azimuths within
      ``face_half_angle`` of its heading, heights [``face_bottom``, ``face_top``]. Only the
      part of the arc on the observer's side of the cylinder is seen, and only while the
      observer is within ``face_visible_half_angle`` (60 deg) of the partner's heading
      (NOTES.md): a partner facing away hides its face behind its own body;
    * its LED, a green cylinder on top at the centre (``led_radius``, heights
      [``led_bottom``, ``led_top``]), visible from any bearing.
    Each feature is drawn as its *angular bounding rectangle*: the bearings of its silhouette
    (for the face: of the ends of its visible arc) by the elevations of its top and bottom
    (LED: the cylinder's silhouette; face: at its visible point nearest to the observer).
    Apparent width and height both fall like 1/distance, so blob areas fall like 1/d^2.
    A pixel belongs to a feature when its centre's (bearing, elevation) lies inside.

Analytic path
    :func:`analytic_blobs` computes the blobs :func:`cr_vision.blobs.extract_blobs` finds in
    :func:`render`'s image -- kind, pixel area, centroid and bearing -- from the same
    geometry, by counting the pixel centres inside each rectangle instead of drawing it, in
    plain Python (a few microseconds). Without noise the two paths agree to rounding at pixel
    boundaries; the test ``test_camera_analytic.py`` checks |d angle| <= 0.01 and
    |d size| <= 0.02 with the same feature, for >= 99.5 % of 3000 random poses (measured:
    100 %). Image noise is not modelled analytically (vision loss is).

Nuisances (zero in the default simulation profile)
    ``noise_std``: Gaussian noise (std, in 0..255 intensity units) added to every channel;
    ``loss_probability``: probability that a frame is blank (all black: vision lost).
    Draws from the ``rng`` passed in, only when the parameter is > 0: first one
    ``rng.random()`` for the loss (if ``loss_probability`` > 0), then, unless lost, one
    ``rng.normal(size=(H, W, 3))`` for the noise (if ``noise_std`` > 0).

Size constant
    ``CameraConfig.a0`` defaults to :data:`SIMULATION_A0`, the result of
    :func:`calibrate_a0` for the default camera (a partner face at 0.9 m gives s = 0.6).
"""
from __future__ import annotations

import functools
import math
from bisect import bisect_left
from dataclasses import dataclass
from typing import NamedTuple, Optional

import numpy as np

from cr_sim.world import World
from cr_common.observation import NOTHING_SEEN, Blob, Feature, VisualState, column_to_bearing
from cr_vision.visual_state import make_state

#: A0 (pixels) of the default CameraConfig: ``calibrate_a0(CameraConfig(a0=None))``, i.e. the
#: power-law fit of the rendered face area head-on at 0.5..1.3 m (17 distances x 5 sub-pixel
#: yaw phases) and A0 = -A(0.9 m) / ln 0.6. Regenerate after changing any camera default with
#: ``PYTHONPATH=src/cr_sim:src/cr_vision .venv/bin/python -m cr_sim.camera``;
#: test_camera_calibration.py checks that recalibration reproduces it within 1 %.
SIMULATION_A0 = 261.0

_RGB = tuple[int, int, int]


@dataclass(frozen=True)
class CameraConfig:
    """Camera, partner-appearance and nuisance parameters (SI units, rad, pixels)."""

    width: int = 160                      #: image columns
    height: int = 120                     #: image rows
    horizontal_fov: float = math.pi       #: [-pi/2, pi/2] (section III)
    vertical_fov: float = math.pi / 3     #: [-pi/6, pi/6] around the horizon
    camera_height: float = 0.12           #: above the floor, m (above the body top)
    body_radius: float = 0.11             #: m; must match WorldConfig.body_radius
    body_height: float = 0.10             #: m
    face_half_angle: float = math.pi / 3  #: the face arc spans heading +- this on the shell
    face_bottom: float = 0.01             #: m
    face_top: float = 0.09                #: m
    face_visible_half_angle: float = math.pi / 3  #: face seen only within +-60 deg (NOTES.md)
    led_radius: float = 0.02              #: m
    led_bottom: float = 0.10              #: m (on top of the body)
    led_top: float = 0.14                 #: m
    arena_size: float = 2.5               #: m; must match WorldConfig.arena_size (walls)
    wall_height: float = 0.30             #: m
    noise_std: float = 0.0                #: Gaussian image noise, intensity units
    loss_probability: float = 0.0         #: probability of a blank frame
    a0: Optional[float] = SIMULATION_A0   #: size mapping constant; None = calibrate on demand
    floor_rgb: _RGB = (96, 96, 96)
    wall_rgb: _RGB = (176, 176, 170)
    ceiling_rgb: _RGB = (48, 48, 56)
    body_rgb: _RGB = (120, 112, 104)
    face_rgb: _RGB = (220, 30, 30)
    led_rgb: _RGB = (40, 220, 60)

    def __post_init__(self):
        for name in ('width', 'height'):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 2):
                raise ValueError(f'{name} must be an int >= 2, got {v!r}')
        for name, hi in (('horizontal_fov', 2 * math.pi), ('vertical_fov', math.pi * 0.999)):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 < v <= hi):
                raise ValueError(f'{name} must be in (0, {hi:.4g}], got {v!r}')
        for name in ('camera_height', 'body_radius', 'body_height', 'led_radius', 'arena_size',
                     'wall_height', 'face_top', 'led_top'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f'{name} must be finite and > 0, got {v!r}')
        for name in ('face_bottom', 'led_bottom', 'noise_std'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f'{name} must be finite and >= 0, got {v!r}')
        if not self.face_bottom < self.face_top <= self.body_height:
            raise ValueError('face_bottom < face_top <= body_height required '
                             f'(face_bottom={self.face_bottom!r}, face_top={self.face_top!r})')
        if not self.led_bottom < self.led_top:
            raise ValueError(f'led_bottom must be < led_top, got {self.led_bottom!r}')
        if not self.camera_height >= self.body_height:
            raise ValueError('camera_height must be >= body_height (the camera sits on top), '
                             f'got {self.camera_height!r}')
        if not self.led_radius < self.body_radius:
            raise ValueError(f'led_radius must be < body_radius, got {self.led_radius!r}')
        for name in ('face_half_angle', 'face_visible_half_angle'):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 < v <= math.pi):
                raise ValueError(f'{name} must be in (0, pi], got {v!r}')
        if not (math.isfinite(self.loss_probability) and 0.0 <= self.loss_probability <= 1.0):
            raise ValueError(f'loss_probability must be in [0, 1], got {self.loss_probability!r}')
        if self.a0 is not None and not (math.isfinite(self.a0) and self.a0 > 0.0):
            raise ValueError(f'a0 must be None or finite and > 0, got {self.a0!r}')
        for name in ('floor_rgb', 'wall_rgb', 'ceiling_rgb', 'body_rgb', 'face_rgb', 'led_rgb'):
            v = getattr(self, name)
            if not (len(v) == 3 and all(isinstance(c, int) and 0 <= c <= 255 for c in v)):
                raise ValueError(f'{name} must be three ints in [0, 255], got {v!r}')
        # derived constants for the fast path (not dataclass fields)
        ku, kv = self.width / self.horizontal_fov, self.height / self.vertical_fov
        object.__setattr__(self, '_ku', ku)
        object.__setattr__(self, '_kv', kv)
        h = self.camera_height
        object.__setattr__(self, '_k', (
            self.body_radius, self.face_visible_half_angle, self.face_half_angle,
            self.face_bottom - h, self.face_top - h, self.led_radius, self.led_bottom - h,
            self.led_top - h, self.width, self.height, ku, kv, 0.5 * self.width - 0.5,
            0.5 * self.height - 0.5))


DEFAULT_CAMERA = CameraConfig()


# -- poses ------------------------------------------------------------------------------------
def _flat(world_or_poses) -> list:
    """[x0, y0, yaw0, x1, y1, yaw1] of a World, a (2, 3) array or two (x, y, yaw) triples."""
    fp = getattr(world_or_poses, 'flat_poses', None)
    if fp is not None:
        return fp()
    if isinstance(world_or_poses, np.ndarray):
        if world_or_poses.shape != (2, 3):
            raise ValueError(f'poses must have shape (2, 3), got {world_or_poses.shape}')
        s = world_or_poses.ravel().tolist()
    else:
        try:
            (a, b, c), (d, e, f) = world_or_poses
            s = [float(a), float(b), float(c), float(d), float(e), float(f)]
        except (TypeError, ValueError):
            raise ValueError('poses must be a World, a (2, 3) array or two (x, y, yaw)') from None
    if not math.isfinite(s[0] + s[1] + s[2] + s[3] + s[4] + s[5]):
        raise ValueError(f'poses must be finite, got {s}')
    return s


def _observer_index(observer) -> int:
    if observer == 0 or observer == 1:
        return int(observer)
    raise ValueError(f'observer must be 0 or 1, got {observer!r}')


# -- geometry shared by both paths --------------------------------------------------------------
def _boxes(s, o: int, cfg: CameraConfig, with_body: bool):
    """Angular boxes (bearing_lo, bearing_hi, elev_lo, elev_hi) of body, face and LED (or None)
    of the partner of robot ``o`` seen by robot ``o``; bearings continuous around the
    partner's centre bearing (may exceed pi in magnitude: then out of view)."""
    if o == 0:
        ox, oy, oyaw, px, py, pyaw = s
    else:
        px, py, pyaw, ox, oy, oyaw = s
    dx = px - ox
    dy = py - oy
    d = math.hypot(dx, dy)
    R = cfg.body_radius
    if d <= R:
        return None, None, None  # inside the partner: not physical, see nothing
    th = math.atan2(dy, dx)                       # world direction observer -> partner
    bc = math.remainder(oyaw - th, 2.0 * math.pi)  # bearing of the partner's centre
    h = cfg.camera_height
    body = None
    if with_body:
        a = math.asin(R / d)
        body = (bc - a, bc + a, math.atan2(-h, d - R),
                max(math.atan2(cfg.body_height - h, d - R), math.atan2(cfg.body_height - h, d + R)))
    # LED: a cylinder of radius rl at the centre
    rl = cfg.led_radius
    a = math.asin(rl / d)
    zt = cfg.led_top - h
    zb = cfg.led_bottom - h
    led = (bc - a, bc + a,
           min(math.atan2(zb, d - rl), math.atan2(zb, d + rl)),
           max(math.atan2(zt, d - rl), math.atan2(zt, d + rl)))
    # face: visible arc of the shell within face_half_angle of the partner's heading
    face = None
    psi = math.remainder(th + math.pi - pyaw, 2.0 * math.pi)  # observer seen from the partner
    if -cfg.face_visible_half_angle <= psi <= cfg.face_visible_half_angle:
        g = math.acos(R / d)
        fa = cfg.face_half_angle
        lo = psi - g if psi - g > -fa else -fa
        hi = psi + g if psi + g < fa else fa
        if lo < hi:
            a1 = pyaw + lo
            a2 = pyaw + hi
            q1x = px + R * math.cos(a1) - ox
            q1y = py + R * math.sin(a1) - oy
            q2x = px + R * math.cos(a2) - ox
            q2y = py + R * math.sin(a2) - oy
            b1 = bc + math.remainder(th - math.atan2(q1y, q1x), 2.0 * math.pi)
            b2 = bc + math.remainder(th - math.atan2(q2y, q2x), 2.0 * math.pi)
            # nearest visible point: azimuth closest to psi within [lo, hi]
            an = pyaw + (psi if lo <= psi <= hi else (lo if psi < lo else hi))
            dn = math.hypot(px + R * math.cos(an) - ox, py + R * math.sin(an) - oy)
            face = (b1 if b1 < b2 else b2, b2 if b1 < b2 else b1,
                    math.atan2(cfg.face_bottom - h, dn), math.atan2(cfg.face_top - h, dn))
    return body, face, led


def _pixel_box(box, cfg: CameraConfig):
    """Pixel ranges [c0, c1) x [r0, r1) whose centres lie in an angular box, or None."""
    W, H = cfg.width, cfg.height
    ku, kv = cfg._ku, cfg._kv
    c0 = math.ceil(box[0] * ku + 0.5 * W - 0.5)
    c1 = math.ceil(box[1] * ku + 0.5 * W - 0.5)
    if c0 < 0:
        c0 = 0
    if c1 > W:
        c1 = W
    if c1 <= c0:
        return None
    r0 = math.ceil(0.5 * H - box[3] * kv - 0.5)
    r1 = math.ceil(0.5 * H - box[2] * kv - 0.5)
    if r0 < 0:
        r0 = 0
    if r1 > H:
        r1 = H
    if r1 <= r0:
        return None
    return c0, c1, r0, r1


# -- analytic path ------------------------------------------------------------------------------
_FACE = Feature.FACE
_LED = Feature.LED
_new = tuple.__new__
_remainder = math.remainder
_atan2 = math.atan2
_hypot = math.hypot
_ceil = math.ceil
_cos = math.cos
_sin = math.sin
_TWO_PI = 2.0 * math.pi
_PI = math.pi
_acos = math.acos
_asin = math.asin
_exp = math.exp
_FEATURES = (Feature.NONE, Feature.LED, Feature.FACE)


def _analytic(s, o: int, k: tuple, need_led: bool):
    """Fast scalar twin of ``_boxes`` + ``_pixel_box``: pixel boxes (c0, c1, r0, r1) of the
    face and of the LED (None when not in the image). The LED is skipped (None) when the face
    is visible and ``need_led`` is False."""
    if o == 0:
        ox, oy, oyaw, px, py, pyaw = s
    else:
        px, py, pyaw, ox, oy, oyaw = s
    (R, gate, fa, fzb, fzt, rl, lzb, lzt, W, H, ku, kv, cu, cv) = k
    dx = px - ox
    dy = py - oy
    d = _hypot(dx, dy)
    if d <= R:
        return None, None
    th = _atan2(dy, dx)
    bc = _remainder(oyaw - th, _TWO_PI)
    face = None
    psi = _remainder(th + _PI - pyaw, _TWO_PI)
    if -gate <= psi <= gate:
        g = _acos(R / d)
        lo = psi - g
        if lo < -fa:
            lo = -fa
        hi = psi + g
        if hi > fa:
            hi = fa
        if lo < hi:
            a1 = pyaw + lo
            a2 = pyaw + hi
            b1 = bc + _remainder(th - _atan2(py + R * _sin(a1) - oy, px + R * _cos(a1) - ox),
                                 _TWO_PI)
            b2 = bc + _remainder(th - _atan2(py + R * _sin(a2) - oy, px + R * _cos(a2) - ox),
                                 _TWO_PI)
            if b2 < b1:
                b1, b2 = b2, b1
            c0 = _ceil(b1 * ku + cu)
            c1 = _ceil(b2 * ku + cu)
            if c0 < 0:
                c0 = 0
            if c1 > W:
                c1 = W
            if c0 < c1:
                an = pyaw + (psi if lo <= psi <= hi else (lo if psi < lo else hi))
                dn = _hypot(px + R * _cos(an) - ox, py + R * _sin(an) - oy)
                r0 = _ceil(cv - _atan2(fzt, dn) * kv)
                r1 = _ceil(cv - _atan2(fzb, dn) * kv)
                if r0 < 0:
                    r0 = 0
                if r1 > H:
                    r1 = H
                if r0 < r1:
                    face = (c0, c1, r0, r1)
    if face is not None and not need_led:
        return face, None
    led = None
    a = _asin(rl / d)
    c0 = _ceil((bc - a) * ku + cu)
    c1 = _ceil((bc + a) * ku + cu)
    if c0 < 0:
        c0 = 0
    if c1 > W:
        c1 = W
    if c0 < c1:
        e_hi = _atan2(lzt, d - rl) if lzt >= 0.0 else _atan2(lzt, d + rl)
        e_lo = _atan2(lzb, d - rl) if lzb <= 0.0 else _atan2(lzb, d + rl)
        r0 = _ceil(cv - e_hi * kv)
        r1 = _ceil(cv - e_lo * kv)
        if r0 < 0:
            r0 = 0
        if r1 > H:
            r1 = H
        if r0 < r1:
            led = (c0, c1, r0, r1)
    return face, led


def _fast_flat(world_or_poses):
    if type(world_or_poses) is World:
        return world_or_poses._s
    return _flat(world_or_poses)


def analytic_blobs(world_or_poses, observer: int, config: CameraConfig = DEFAULT_CAMERA,
                   rng: Optional[np.random.Generator] = None) -> list[Blob]:
    """The blobs robot ``observer`` would extract from its rendered image, without rendering.

    Same order as :func:`cr_vision.blobs.extract_blobs` (face, then LED). With
    ``loss_probability`` > 0 an ``rng`` is required and one ``rng.random()`` is drawn, as in
    :func:`render`; image noise is not modelled. Accepts a World (fastest), a (2, 3) array or
    two (x, y, yaw) triples; NaN poses raise ValueError.
    """
    if config.loss_probability > 0.0:
        if rng is None:
            raise ValueError('loss_probability > 0 needs an rng')
        if rng.random() < config.loss_probability:
            return []
    if observer != 0 and observer != 1:
        raise ValueError(f'observer must be 0 or 1, got {observer!r}')
    k = config._k
    face, led = _analytic(_fast_flat(world_or_poses), observer, k, True)
    out = []
    W = k[8]
    fov = config.horizontal_fov
    if face is not None:
        c0, c1, r0, r1 = face
        cx = 0.5 * (c0 + c1 - 1)
        out.append(_new(Blob, (_FACE, ((cx + 0.5) / W - 0.5) * fov,
                               float((c1 - c0) * (r1 - r0)), cx, 0.5 * (r0 + r1 - 1))))
    if led is not None:
        c0, c1, r0, r1 = led
        cx = 0.5 * (c0 + c1 - 1)
        out.append(_new(Blob, (_LED, ((cx + 0.5) / W - 0.5) * fov,
                               float((c1 - c0) * (r1 - r0)), cx, 0.5 * (r0 + r1 - 1))))
    return out


def analytic_visual_state(world_or_poses, observer: int, config: CameraConfig = DEFAULT_CAMERA,
                          a0: Optional[float] = None, rng: Optional[np.random.Generator] = None,
                          led_a0: Optional[float] = None) -> VisualState:
    """``state_from_blobs(analytic_blobs(...), a0, led_a0)`` in one fast call (the batch
    engine's hot path); ``a0`` defaults to ``config.a0``. Same random draws as analytic_blobs."""
    if config.loss_probability > 0.0:
        if rng is None:
            raise ValueError('loss_probability > 0 needs an rng')
        if rng.random() < config.loss_probability:
            return NOTHING_SEEN
    if observer != 0 and observer != 1:
        raise ValueError(f'observer must be 0 or 1, got {observer!r}')
    if a0 is None:
        a0 = config.a0
        if a0 is None:
            raise ValueError('a0 is None: pass a0 or calibrate (calibrate_a0)')
    elif not a0 > 0.0:
        raise ValueError(f'a0 must be > 0, got {a0!r}')
    k = config._k
    face, led = _analytic(world_or_poses._s if type(world_or_poses) is World
                          else _flat(world_or_poses), observer, k, False)
    if face is not None:
        feature = 2
        c0, c1, r0, r1 = face
    elif led is not None:
        feature = 1
        c0, c1, r0, r1 = led
        if led_a0 is not None:
            if not led_a0 > 0.0:
                raise ValueError(f'led_a0 must be > 0, got {led_a0!r}')
            a0 = led_a0
    else:
        return NOTHING_SEEN
    # make_state inlined: angle = (bearing + pi/2) / pi, size = exp(-area / a0)
    bearing = ((0.5 * (c0 + c1) / k[8]) - 0.5) * config.horizontal_fov
    angle = bearing / _PI + 0.5
    angle = 1.0 if angle > 1.0 else (0.0 if angle < 0.0 else angle)
    area = float((c1 - c0) * (r1 - r0))
    return _new(VisualState, (_FEATURES[feature], angle, _exp(-area / a0), bearing, area))


# -- rendering ----------------------------------------------------------------------------------
def _column_bearings(cfg: CameraConfig) -> np.ndarray:
    return column_to_bearing(np.arange(cfg.width, dtype=float), cfg.width, cfg.horizontal_fov)


def _row_elevations(cfg: CameraConfig) -> np.ndarray:
    return (0.5 - (np.arange(cfg.height, dtype=float) + 0.5) / cfg.height) * cfg.vertical_fov


class _RenderTables(NamedTuple):
    """Per-config constants of :func:`render` (see :func:`_render_tables`)."""

    bearings: np.ndarray       #: (W,) pixel-centre bearing of each column, increasing
    bearing_list: list         #: the same as Python floats (for bisect)
    neg_elevation_list: list   #: minus the (decreasing) row elevations, increasing
    elevations_up: np.ndarray  #: (H,) row elevations bottom row first, increasing
    wall_floor: np.ndarray     #: (H + 1, H, 3): image column k = wall above row k, floor below
    ceiling_step: np.ndarray   #: (H + 1, H, 3): ceiling - wall (mod 256) above row k, else 0
    wall_edge_heights: np.ndarray  #: (2, 1): heights of the wall's top and bottom, camera = 0
    partner_rgb: tuple         #: body, face and LED colours as uint8 arrays


@functools.lru_cache(maxsize=16)
def _render_tables(cfg: CameraConfig) -> _RenderTables:
    """Everything of :func:`render` that depends on the config only, computed once.

    Image columns are built as rows of a (W, H, 3) array (then transposed): the column of a
    floor/wall boundary at row k is ``wall_floor[k]``; adding ``ceiling_step[j]`` (uint8
    arithmetic wraps: wall + (ceiling - wall) = ceiling) turns its rows above j into ceiling.
    """
    cb = _column_bearings(cfg)
    er = _row_elevations(cfg)
    H = cfg.height
    above = (np.arange(H)[None, :] < np.arange(H + 1)[:, None])[:, :, None]
    floor, wall, ceiling = (np.array(c, dtype=np.uint8) for c in
                            (cfg.floor_rgb, cfg.wall_rgb, cfg.ceiling_rgb))
    wall_floor = np.where(above, wall, floor)
    ceiling_step = np.where(above, ceiling - wall, np.uint8(0))  # uint8: mod 256
    edges = np.array(((cfg.wall_height - cfg.camera_height,), (-cfg.camera_height,)))
    partner = tuple(np.array(c, dtype=np.uint8) for c in (cfg.body_rgb, cfg.face_rgb, cfg.led_rgb))
    for a in (cb, wall_floor, ceiling_step, edges) + partner:
        a.flags.writeable = False
    return _RenderTables(cb, cb.tolist(), (-er).tolist(), er[::-1].copy(), wall_floor,
                         ceiling_step, edges, partner)


def render(world_or_poses, observer: int, config: CameraConfig = DEFAULT_CAMERA,
           rng: Optional[np.random.Generator] = None) -> np.ndarray:
    """The RGB uint8 image (height, width, 3) robot ``observer`` sees (see module doc)."""
    import cv2  # here, not at the top: the analytic path stays OpenCV-free

    cfg = config
    o = _observer_index(observer)
    if (cfg.loss_probability > 0.0 or cfg.noise_std > 0.0) and rng is None:
        raise ValueError('noise_std > 0 or loss_probability > 0 needs an rng')
    if cfg.loss_probability > 0.0 and rng.random() < cfg.loss_probability:
        return np.zeros((cfg.height, cfg.width, 3), dtype=np.uint8)
    s = _fast_flat(world_or_poses)
    ox, oy, oyaw = s[3 * o: 3 * o + 3]
    tab = _render_tables(cfg)
    H, W = cfg.height, cfg.width
    # walls: distance t along each column's ray to the square's boundary, the nearer of its
    # x and y crossings (inf when the ray is parallel to that pair of walls)
    th = oyaw - tab.bearings
    c, sn = np.cos(th), np.sin(th)
    L = cfg.arena_size
    tx = np.full(W, np.inf)
    np.divide(L - ox, c, out=tx, where=c > 1e-12)
    np.divide(-ox, c, out=tx, where=c < -1e-12)
    ty = np.full(W, np.inf)
    np.divide(L - oy, sn, out=ty, where=sn > 1e-12)
    np.divide(-oy, sn, out=ty, where=sn < -1e-12)
    t = np.maximum(np.minimum(tx, ty), 1e-6)
    # elevations of the wall's top and bottom edges in each column; the rows above an edge
    # (elevation > edge) are the column's first n, as elevation decreases down the image
    edges = np.arctan2(tab.wall_edge_heights, t)
    n_top, n_bot = H - np.searchsorted(tab.elevations_up, edges, side='right')
    # ceiling above both edges, wall between, floor below (label = (r < n_bot) + (r < n_top))
    cols = tab.wall_floor.take(np.maximum(n_bot, n_top), axis=0)           # (W, H, 3)
    cols += tab.ceiling_step.take(np.minimum(n_bot, n_top), axis=0)
    img = cv2.transpose(cols)                                                # (H, W, 3)
    # the partner: body, face, LED, each filled where pixel centres fall inside its box:
    # columns with b_lo <= bearing < b_hi, rows with e_lo < elevation <= e_hi
    body, face, led = _boxes(s, o, cfg, True)
    for box, rgb in zip((body, face, led), tab.partner_rgb):
        if box is None or not (box[0] < box[1] and box[2] < box[3]):
            continue
        c0 = bisect_left(tab.bearing_list, box[0])
        c1 = bisect_left(tab.bearing_list, box[1])
        r0 = bisect_left(tab.neg_elevation_list, -box[3])
        r1 = bisect_left(tab.neg_elevation_list, -box[2])
        if c0 < c1 and r0 < r1:
            img[r0:r1, c0:c1] = rgb
    if cfg.noise_std > 0.0:
        noisy = rng.normal(0.0, cfg.noise_std, size=img.shape)
        noisy += img
        np.rint(noisy, out=noisy)
        img = np.clip(noisy, 0, 255, out=noisy).astype(np.uint8)
    return img


# -- calibration --------------------------------------------------------------------------------
#: Distances (m, centre to centre) and sub-pixel yaw phases of the default calibration.
CALIBRATION_DISTANCES = tuple(float(d) for d in np.round(np.linspace(0.5, 1.3, 17), 6))
CALIBRATION_PHASES = 5


def calibration_views(config: CameraConfig = DEFAULT_CAMERA,
                      distances=CALIBRATION_DISTANCES, phases: int = CALIBRATION_PHASES):
    """Poses (observer 0) and distances of the calibration images: partner head-on at each
    distance, observer yaw shifted by ``k / phases`` of a pixel (k = 0..phases-1)."""
    L = config.arena_size
    pix = config.horizontal_fov / config.width
    out = []
    for d in distances:
        for k in range(phases):
            out.append((np.array(((0.5 * L - 0.5 * d, 0.5 * L, k * pix / phases),
                                  (0.5 * L + 0.5 * d, 0.5 * L, math.pi))), float(d)))
    return out


def calibrate_a0(config: CameraConfig = DEFAULT_CAMERA, distances=CALIBRATION_DISTANCES,
                 phases: int = CALIBRATION_PHASES, reference_distance: float = 0.9,
                 reference_size: float = 0.6) -> float:
    """A0 for ``config``: render the partner's face head-on at known distances, extract the
    blobs with OpenCV and fit (:func:`cr_vision.calibration.calibrate_a0`). Noise-free."""
    import dataclasses

    from cr_vision.calibration import calibrate_a0 as fit

    clean = dataclasses.replace(config, noise_std=0.0, loss_probability=0.0)
    views = calibration_views(clean, distances, phases)
    images = [render(p, 0, clean) for p, _ in views]
    return fit(images, [d for _, d in views], Feature.FACE, reference_distance,
               reference_size).a0


if __name__ == '__main__':  # regenerate SIMULATION_A0
    print(f'SIMULATION_A0 = {calibrate_a0(CameraConfig(a0=None)):.1f}')
