"""The simulated CR camera: what a robot sees of its partner, as an image or analytically.

Camera model
    The real CR has an omnidirectional camera; we model the paper's visual angle range
    [-pi/2, pi/2] (section III) as a panoramic (cylindrical, equirectangular) image taken at the
    body centre, ``camera_height`` above the floor: column is linear in bearing
    (:func:`cr_common.observation.column_to_bearing`; bearing positive to the right, the
    image's left half shows the robot's left) and row is linear in elevation over
    ``vertical_fov`` (row 0 at the top). Image: RGB uint8, (height, width, 3) = (120, 160, 3).

What the robot sees of its partner (:func:`partner_boxes`, the one geometry of both paths)
    * the partner's body, a neutral cylinder (``body_radius``, ``body_height``);
    * its face, a red area on the front of the shell: the arc of azimuths within
      ``face_half_angle`` of its heading, heights [``face_bottom``, ``face_top``]. Only the
      part of the arc on the observer's side of the cylinder is seen, and only while the
      observer is within ``face_visible_half_angle`` (60 deg) of the partner's heading: a
      partner facing away hides its face behind its own body;
    * its LED, a green cylinder on top at the centre (``led_radius``, heights
      [``led_bottom``, ``led_top``]), visible from any bearing (or only while the observer is
      within ``led_visible_half_angle`` of the partner's heading).
    Each is an *angular box*: the bearings of its silhouette (for the face: of the ends of its
    visible arc) by the elevations of its top and bottom (LED: the cylinder's silhouette;
    face: at its visible point nearest to the observer). Apparent width and height both fall
    like 1/distance, so blob areas fall like 1/d^2. A pixel belongs to a box when its centre's
    (bearing, elevation) lies inside (:func:`pixel_box`).

Two paths over that geometry
    * :func:`render` draws floor, walls (ray-cast per column) and ceiling, all neutral (low
      saturation: segmentation ignores them), then the pixel boxes of body, face and LED; the
      vision node and ``--vision rendered`` extract blobs from it with OpenCV.
    * :func:`observe` (compiled; the batch engine's) computes the same pixel boxes' blobs
      (kind, area, centroid, bearing) and the paper's state from them without an image. With
      no image noise the two paths give identical blobs (test_camera_analytic.py).

Nuisances (zero in the default simulation profile), drawn from the robot's CAMERA stream at
``(frame, j)`` (``cr_common.seeding``), so both paths draw the same:
    ``loss_probability``: the frame is blank (vision lost), draw j = 0;
    ``bearing_noise_std`` (rad) and ``scale_noise_std`` (log scale): the partner is seen as if
    it stood in direction ``b + delta`` at distance ``d / k`` (every box's angles about the
    partner's centre bearing and the horizon scaled by k), ``delta = bearing_noise_std * n1``,
    ``k = exp(scale_noise_std * n2)``, n1, n2 standard normal draws j = 1, 2;
    ``noise_std`` (rendered path only): Gaussian noise on every channel of the image, drawn
    from the IMAGE_NOISE stream at ``(frame, pixel)``.

Size constant
    ``CameraConfig.a0`` defaults to :data:`cr_common.robots.SIMULATION_A0`, the result of
    :func:`calibrate_a0` for the default camera (a partner face at 0.9 m gives s = 0.6).
"""
from __future__ import annotations

from dataclasses import dataclass
import functools
import math
from typing import Optional

from cr_common.jit import jit
from cr_common.observation import Blob, column_to_bearing, Feature, VisualState, wrap_angle
from cr_common.robots import SIMULATION_A0
from cr_common.seeding import CAMERA, IMAGE_NOISE, normal, normals, uniform
from cr_vision.visual_state import paper_state, visual_state
import numpy as np

_RGB = tuple[int, int, int]
NONE, LED, FACE = int(Feature.NONE), int(Feature.LED), int(Feature.FACE)
#: Rows of the boxes of :func:`partner_boxes`, and their bits in its result.
BODY, FACE_BOX, LED_BOX = 0, 1, 2

PARAMS_DTYPE = np.dtype([
    ('width', 'i8'), ('height', 'i8'), ('horizontal_fov', 'f8'), ('vertical_fov', 'f8'),
    ('camera_height', 'f8'), ('body_radius', 'f8'), ('body_height', 'f8'),
    ('face_half_angle', 'f8'), ('face_bottom', 'f8'), ('face_top', 'f8'),
    ('face_visible_half_angle', 'f8'), ('led_visible_half_angle', 'f8'),
    ('led_radius', 'f8'), ('led_bottom', 'f8'),
    ('led_top', 'f8'), ('loss_probability', 'f8'), ('bearing_noise_std', 'f8'),
    ('scale_noise_std', 'f8'), ('a0', 'f8'),
    ('ku', 'f8'), ('kv', 'f8'), ('cu', 'f8'), ('cv', 'f8'),   # pixels per rad, centre offsets
], align=True)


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
    face_visible_half_angle: float = math.pi / 3  #: face seen only within +-60 deg (ours)
    #: the LED is seen while the observer is within this of the partner's heading (pi: from
    #: any bearing, ours; the paper only says it is used to detect the other agent)
    led_visible_half_angle: float = math.pi
    led_radius: float = 0.02              #: m
    led_bottom: float = 0.10              #: m (on top of the body)
    led_top: float = 0.14                 #: m
    arena_size: float = 2.5               #: m; must match WorldConfig.arena_size (walls)
    wall_height: float = 0.30             #: m
    noise_std: float = 0.0                #: Gaussian image noise, intensity units (rendered)
    loss_probability: float = 0.0         #: probability of a blank frame
    bearing_noise_std: float = 0.0        #: rad, noise on the partner's apparent direction
    scale_noise_std: float = 0.0          #: log-scale noise on the partner's apparent size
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
        for name in ('face_bottom', 'led_bottom', 'noise_std', 'bearing_noise_std',
                     'scale_noise_std'):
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
        for name in ('face_half_angle', 'face_visible_half_angle', 'led_visible_half_angle'):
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

    def record(self, a0: Optional[float] = None) -> np.void:
        """The compiled functions' parameters (a record of :data:`PARAMS_DTYPE`); ``a0``
        defaults to ``self.a0``, or the calibration when that is None.
        """
        r = np.zeros(1, dtype=PARAMS_DTYPE)[0]
        for name in PARAMS_DTYPE.names[:-5]:
            r[name] = getattr(self, name)
        r['a0'] = a0 if a0 is not None else (self.a0 if self.a0 is not None
                                             else calibrated_a0(self))
        r['ku'], r['kv'], r['cu'], r['cv'] = self.intrinsics()
        return r

    def intrinsics(self) -> tuple[float, float, float, float]:
        """(ku, kv, cu, cv) of the panoramic model: pixels per radian of bearing and of
        elevation, and the pixel (column, row) of bearing 0 on the horizon -- a CameraInfo's
        fx, fy, cx, cy (the simulator's ``camera/camera_info``).
        """
        return (self.width / self.horizontal_fov, self.height / self.vertical_fov,
                0.5 * self.width - 0.5, 0.5 * self.height - 0.5)


DEFAULT_CAMERA = CameraConfig()


# -- the geometry of both paths ---------------------------------------------------------------
@jit
def partner_boxes(poses, o, j, c, boxes, want):
    """Angular boxes (bearing_lo, bearing_hi, elev_lo, elev_hi) of robot ``j`` seen by robot
    ``o`` (the mating task: its partner, the other of two; a colony: any robot).

    Fills those of rows BODY, FACE_BOX, LED_BOX of ``boxes`` (3, 4) whose bit (1 << row) is in
    ``want``; returns (the bits of the boxes that exist -- the face only while the observer is
    within its visibility cone --, the bearing of the partner's centre). Bearings are
    continuous around the centre bearing (beyond pi in magnitude: out of view).
    """
    ox, oy, oyaw = poses[o, 0], poses[o, 1], poses[o, 2]
    px, py, pyaw = poses[j, 0], poses[j, 1], poses[j, 2]
    dx = px - ox
    dy = py - oy
    d = math.hypot(dx, dy)
    R = c.body_radius
    if d <= R:
        return 0, 0.0  # inside the partner: not physical, see nothing
    th = math.atan2(dy, dx)                       # world direction observer -> partner
    bc = wrap_angle(oyaw - th)                    # bearing of the partner's centre
    psi = wrap_angle(th + math.pi - pyaw)         # the observer seen from the partner
    h = c.camera_height
    found = 0
    if want & (1 << BODY):
        a = math.asin(R / d)
        boxes[BODY, 0] = bc - a
        boxes[BODY, 1] = bc + a
        boxes[BODY, 2] = math.atan2(-h, d - R)
        boxes[BODY, 3] = max(math.atan2(c.body_height - h, d - R),
                             math.atan2(c.body_height - h, d + R))
        found |= 1 << BODY
    if want & (1 << LED_BOX) and abs(psi) <= c.led_visible_half_angle:
        # a cylinder of radius rl at the centre
        rl = c.led_radius
        a = math.asin(rl / d)
        zt = c.led_top - h
        zb = c.led_bottom - h
        boxes[LED_BOX, 0] = bc - a
        boxes[LED_BOX, 1] = bc + a
        boxes[LED_BOX, 2] = min(math.atan2(zb, d - rl), math.atan2(zb, d + rl))
        boxes[LED_BOX, 3] = max(math.atan2(zt, d - rl), math.atan2(zt, d + rl))
        found |= 1 << LED_BOX
    if not want & (1 << FACE_BOX):
        return found, bc
    # face: the visible arc of the shell within face_half_angle of the partner's heading
    if -c.face_visible_half_angle <= psi <= c.face_visible_half_angle:
        g = math.acos(R / d)
        fa = c.face_half_angle
        lo = max(psi - g, -fa)
        hi = min(psi + g, fa)
        if lo < hi:
            a1 = pyaw + lo
            a2 = pyaw + hi
            b1 = bc + wrap_angle(th - math.atan2(py + R * math.sin(a1) - oy,
                                                 px + R * math.cos(a1) - ox))
            b2 = bc + wrap_angle(th - math.atan2(py + R * math.sin(a2) - oy,
                                                 px + R * math.cos(a2) - ox))
            # nearest visible point: the azimuth closest to psi within [lo, hi]
            an = pyaw + min(max(psi, lo), hi)
            dn = math.hypot(px + R * math.cos(an) - ox, py + R * math.sin(an) - oy)
            boxes[FACE_BOX, 0] = min(b1, b2)
            boxes[FACE_BOX, 1] = max(b1, b2)
            boxes[FACE_BOX, 2] = math.atan2(c.face_bottom - h, dn)
            boxes[FACE_BOX, 3] = math.atan2(c.face_top - h, dn)
            found |= 1 << FACE_BOX
    return found, bc


@jit
def perturb_boxes(boxes, found, centre, shift, scale):
    """The nuisances: every box seen in direction +``shift`` and at 1/``scale`` the distance
    (angles scaled by ``scale`` about the partner's centre bearing and the horizon).
    """
    if found == 0 or (shift == 0.0 and scale == 1.0):
        return
    for row in range(3):
        if found & (1 << row):
            boxes[row, 0] = centre + shift + scale * (boxes[row, 0] - centre)
            boxes[row, 1] = centre + shift + scale * (boxes[row, 1] - centre)
            boxes[row, 2] = scale * boxes[row, 2]
            boxes[row, 3] = scale * boxes[row, 3]


@jit
def pixel_box(boxes, row, c):
    """Pixel ranges [c0, c1) x [r0, r1) whose centres lie in a box: columns with
    b_lo <= bearing < b_hi, rows with e_lo < elevation <= e_hi. Empty when c1 <= c0 or
    r1 <= r0.
    """
    c0 = max(0, int(math.ceil(boxes[row, 0] * c.ku + c.cu)))
    c1 = min(c.width, int(math.ceil(boxes[row, 1] * c.ku + c.cu)))
    r0 = max(0, int(math.ceil(c.cv - boxes[row, 3] * c.kv)))
    r1 = min(c.height, int(math.ceil(c.cv - boxes[row, 2] * c.kv)))
    return c0, c1, r0, r1


@jit
def view_nuisances(c, seed, experiment, robot, frame):
    """(lost, shift, scale) of robot ``robot``'s ``frame`` (the module doc's draws)."""
    lost = c.loss_probability > 0.0 and \
        uniform(seed, experiment, robot, CAMERA, frame, 0) < c.loss_probability
    shift = 0.0
    scale = 1.0
    if c.bearing_noise_std > 0.0:
        shift = c.bearing_noise_std * normal(seed, experiment, robot, CAMERA, frame, 1)
    if c.scale_noise_std > 0.0:
        scale = math.exp(c.scale_noise_std * normal(seed, experiment, robot, CAMERA, frame, 2))
    return lost, shift, scale


@jit
def view_blobs(poses, o, j, c, shift, scale, boxes, blobs, want):
    """The blobs robot ``o`` sees of robot ``j``'s features in ``want`` (face, then LED) as rows
    (feature, bearing, area, cx, cy) of ``blobs`` (2, 5), as OpenCV finds them in
    :func:`render`'s image; returns their number.
    """
    found, centre = partner_boxes(poses, o, j, c, boxes, want)
    perturb_boxes(boxes, found, centre, shift, scale)
    n = 0
    for row, feature in ((FACE_BOX, FACE), (LED_BOX, LED)):
        if found & (1 << row):
            c0, c1, r0, r1 = pixel_box(boxes, row, c)
            if c0 < c1 and r0 < r1:
                cx = 0.5 * (c0 + c1 - 1)
                blobs[n, 0] = feature
                blobs[n, 1] = column_to_bearing(cx, c.width, c.horizontal_fov)
                blobs[n, 2] = (c1 - c0) * (r1 - r0)
                blobs[n, 3] = cx
                blobs[n, 4] = 0.5 * (r0 + r1 - 1)
                n += 1
    return n


@jit
def observe(poses, o, c, seed, experiment, frame, boxes, blobs, features):
    """:func:`observe_partner` of the mating task: robot ``o`` looks at the other of two."""
    return observe_partner(poses, o, 1 - o, c, seed, experiment, frame, boxes, blobs, features)


@jit
def observe_partner(poses, o, j, c, seed, experiment, frame, boxes, blobs, features):
    """Robot ``o``'s visual state of robot ``j`` at ``frame`` without an image: (feature,
    angle, size, bearing, area) of :func:`cr_vision.visual_state.paper_state` of
    :func:`view_blobs` -- the LED is looked at only when no face is seen (the state would not
    use it).
    """
    lost, shift, scale = view_nuisances(c, seed, experiment, o, frame)
    n = 0
    if not lost:
        n = view_blobs(poses, o, j, c, shift, scale, boxes, blobs, 1 << FACE_BOX)
        if n == 0:
            n = view_blobs(poses, o, j, c, shift, scale, boxes, blobs, 1 << LED_BOX)
    for i in range(n):
        features[i] = int(blobs[i, 0])
    return paper_state(features, blobs[:, 1], blobs[:, 2], n, c.a0, c.a0)


# -- from Python --------------------------------------------------------------------------------
def _poses(world_or_poses) -> np.ndarray:
    """The (2, 3) poses of a World, a (2, 3) array or two (x, y, yaw) triples."""
    array = getattr(world_or_poses, 'array', None)
    a = np.asarray(array if array is not None else world_or_poses, dtype=float)
    if a.shape != (2, 3):
        raise ValueError(f'poses must be a World, a (2, 3) array or two (x, y, yaw), got shape '
                         f'{a.shape}')
    if not np.isfinite(a).all():
        raise ValueError(f'poses must be finite, got {a.tolist()}')
    return a


def _observer(observer) -> int:
    if observer == 0 or observer == 1:
        return int(observer)
    raise ValueError(f'observer must be 0 or 1, got {observer!r}')


def analytic_blobs(world_or_poses, observer: int, config: CameraConfig = DEFAULT_CAMERA,
                   seed: int = 0, experiment: int = 0, frame: int = 0) -> list[Blob]:
    """The blobs robot ``observer`` extracts from its rendered ``frame``, without rendering.

    Same order as :func:`cr_vision.blobs.extract_blobs` (face, then LED); the nuisances are
    drawn at (seed, experiment, observer, frame) as :func:`render` draws them.
    """
    o = _observer(observer)
    c = config.record(a0=1.0)
    lost, shift, scale = view_nuisances(c, seed, experiment, o, frame)
    if lost:
        return []
    blobs = np.zeros((2, 5))
    n = view_blobs(_poses(world_or_poses), o, 1 - o, c, shift, scale, np.zeros((3, 4)),
                   blobs, (1 << FACE_BOX) | (1 << LED_BOX))
    return [Blob(Feature(int(f)), float(b), float(a), float(cx), float(cy))
            for f, b, a, cx, cy in blobs[:n]]


def analytic_visual_state(world_or_poses, observer: int, config: CameraConfig = DEFAULT_CAMERA,
                          a0: Optional[float] = None, seed: int = 0, experiment: int = 0,
                          frame: int = 0) -> VisualState:
    """:func:`observe` from Python: ``state_from_blobs(analytic_blobs(...), a0)`` in one call;
    ``a0`` defaults to ``config.a0``.
    """
    if a0 is not None and not a0 > 0.0:
        raise ValueError(f'a0 must be > 0, got {a0!r}')
    return visual_state(*observe(_poses(world_or_poses), _observer(observer), config.record(a0),
                                 seed, experiment, frame, np.zeros((3, 4)), np.zeros((2, 5)),
                                 np.zeros(2, dtype=np.int64)))


# -- rendering ----------------------------------------------------------------------------------
#: Rows of a camera's palette (:func:`palette`): floor, wall, ceiling, the partner's body,
#: face and LED (the colony camera adds its battery packs).
FLOOR, WALL, CEILING, BODY_RGB, FACE_RGB, LED_RGB = range(6)


@jit
def draw_background(img, x, y, yaw, side, wall_height, c, palette):
    """Floor, walls and ceiling of a square arena ``side`` x ``side`` (walls ``wall_height``
    high) seen from (``x``, ``y``, ``yaw``), into ``img`` (H, W, 3): each column's ray meets the
    nearer wall at distance t (its x or y crossing); the rows above the wall's top edge are
    ceiling, those above its bottom edge wall, the rest floor (row elevations as in the module
    doc: row 0 at the top).
    """
    H, W = c.height, c.width
    elevations = np.empty(H)
    for row in range(H):
        elevations[row] = (0.5 - (row + 0.5) / H) * c.vertical_fov
    above_top = np.empty(W, np.int64)
    above_bottom = np.empty(W, np.int64)
    for col in range(W):
        th = yaw - column_to_bearing(col, W, c.horizontal_fov)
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
        above_top[col] = _rows_above(elevations, math.atan2(wall_height - c.camera_height, t))
        above_bottom[col] = _rows_above(elevations, math.atan2(-c.camera_height, t))
    for row in range(H):
        for col in range(W):
            k = CEILING if row < above_top[col] else (WALL if row < above_bottom[col] else FLOOR)
            img[row, col, 0] = palette[k, 0]
            img[row, col, 1] = palette[k, 1]
            img[row, col, 2] = palette[k, 2]


@jit
def _rows_above(elevations, e):
    """How many rows lie above elevation ``e``: the rows' ``elevations`` decrease, so they
    are the first n (bisection).
    """
    lo, hi = 0, len(elevations)
    while lo < hi:
        mid = (lo + hi) // 2
        if elevations[mid] > e:
            lo = mid + 1
        else:
            hi = mid
    return lo


@jit
def paint_box(img, c0, c1, r0, r1, palette, k, over):
    """Pixel box [c0, c1) x [r0, r1) in colour ``k`` of ``palette``: painted over what is
    there, or (``over``) as the maximum of each channel and what is there.
    """
    for row in range(r0, r1):
        for col in range(c0, c1):
            for ch in range(3):
                v = palette[k, ch]
                img[row, col, ch] = max(img[row, col, ch], v) if over else v


@jit
def render_partner_view(poses, o, c, side, wall_height, palette, seed, experiment, frame,
                        boxes, img):
    """Robot ``o``'s image of the mating task's arena and its partner at ``frame`` into
    ``img``, without image noise (:func:`render`); ``boxes`` (3, 4) is scratch. False for a
    lost frame (a blank image).
    """
    lost, shift, scale = view_nuisances(c, seed, experiment, o, frame)
    if lost:
        img[:] = 0
        return False
    draw_background(img, poses[o, 0], poses[o, 1], poses[o, 2], side, wall_height, c,
                    palette)
    found, centre = partner_boxes(poses, o, 1 - o, c, boxes, 7)
    perturb_boxes(boxes, found, centre, shift, scale)
    for row, k in ((BODY, BODY_RGB), (FACE_BOX, FACE_RGB), (LED_BOX, LED_RGB)):  # painter's
        if found & (1 << row):
            c0, c1, r0, r1 = pixel_box(boxes, row, c)
            if c0 < c1 and r0 < r1:
                paint_box(img, c0, c1, r0, r1, palette, k, False)
    return True


def palette(cfg: CameraConfig) -> np.ndarray:
    """The colours of ``cfg``'s image, rows :data:`FLOOR` ... :data:`LED_RGB` (uint8 RGB)."""
    return np.array((cfg.floor_rgb, cfg.wall_rgb, cfg.ceiling_rgb, cfg.body_rgb, cfg.face_rgb,
                     cfg.led_rgb), dtype=np.uint8)


@functools.lru_cache(maxsize=16)
def _render_constants(cfg: CameraConfig) -> tuple:
    """What :func:`render` needs of ``cfg`` alone: its record (a0 = 1: unused) and palette."""
    record, colours = cfg.record(a0=1.0), palette(cfg)
    colours.flags.writeable = False
    return record, colours


def render(world_or_poses, observer: int, config: CameraConfig = DEFAULT_CAMERA,
           seed: int = 0, experiment: int = 0, frame: int = 0) -> np.ndarray:
    """The RGB uint8 image (height, width, 3) robot ``observer`` sees at ``frame`` (module
    doc); the nuisances are drawn at (seed, experiment, observer, frame).
    """
    cfg = config
    o = _observer(observer)
    record, colours = _render_constants(cfg)
    img = np.empty((cfg.height, cfg.width, 3), dtype=np.uint8)
    seen = render_partner_view(_poses(world_or_poses), o, record, cfg.arena_size,
                               cfg.wall_height, colours, seed, experiment, frame,
                               np.zeros((3, 4)), img)
    if seen and cfg.noise_std > 0.0:        # a lost frame is blank, without noise
        noisy = normals(seed, experiment, o, IMAGE_NOISE, frame, np.empty(img.size))
        noisy = noisy.reshape(img.shape) * cfg.noise_std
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
    distance, observer yaw shifted by ``k / phases`` of a pixel (k = 0..phases-1).
    """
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
    blobs with OpenCV and fit (:func:`cr_vision.calibration.calibrate_a0`). Noise-free.
    """
    import dataclasses

    from cr_vision.calibration import calibrate_a0 as fit

    clean = dataclasses.replace(config, noise_std=0.0, loss_probability=0.0,
                                bearing_noise_std=0.0, scale_noise_std=0.0, a0=1.0)
    views = calibration_views(clean, distances, phases)
    images = [render(p, 0, clean) for p, _ in views]
    return fit(images, [d for _, d in views], Feature.FACE, reference_distance,
               reference_size).a0


@functools.lru_cache(maxsize=64)
def calibrated_a0(config: CameraConfig, reference_distance: float = 0.9) -> float:
    """:func:`calibrate_a0` of ``config`` (s = 0.6 at ``reference_distance``), computed once
    per configuration.
    """
    return float(calibrate_a0(config, reference_distance=reference_distance))


if __name__ == '__main__':  # regenerate SIMULATION_A0
    print(f'SIMULATION_A0 = {calibrate_a0(CameraConfig(a0=None)):.1f}')
