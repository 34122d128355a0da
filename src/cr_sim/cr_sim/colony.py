"""The world of a colony: N Cyber Rodents, battery packs and energy, free of ROS.

The same world as the mating task (``cr_sim.world``: bodies, exact-arc drive, collisions;
``cr_sim.camera``: what a robot sees of another; ``cr_ir_link.geometry``: the IR cone) with
N = 2..200 bodies and what survival adds (Elfwing et al. 2011):

Arena
    A walled square of side ``sqrt(N * area_per_robot)`` (:func:`arena_side`): the density of
    robots stays fixed as the colony grows, so the work per robot-step does too.

Battery packs
    ``max(1, round(N * batteries_per_robot))`` small cylinders on the floor (``battery_radius``,
    ``battery_height``), a second blob colour for the camera (blue; the robots' LED is green and
    their face red). A robot captures a pack by driving into it: the pack's centre comes within
    ``body_radius + battery_radius`` of the robot's centre, within ``capture_half_angle`` of its
    heading (:func:`capture`). A captured pack reappears at a uniformly random place (the
    world's BATTERY stream at (pack, n-th placement), ``cr_common.seeding``). Packs are not
    obstacles.

Energy
    Each robot's battery holds 1 (full). Per control step of ``dt`` it drains
    ``drain_per_second * dt + drain_per_metre * (|v_R| + |v_L|) / 2 * dt`` (time and wheel
    work, :func:`energy_drain`); a capture adds ``capture_energy`` (at most full). A robot whose
    energy reaches 0 is dead: its agent dies, its LED goes out (no one sees it), it stops, and
    its body stays where it is until an offspring takes it over (``cr_evolution``).

Vision (:func:`look`)
    Each robot sees the nearest live robot and the nearest pack within ``vision_range`` whose
    centres lie in its field of view, found by a uniform grid of cells of ``vision_range``
    (``cr_sim.world.build_cells``): each robot checks 9 cells, so the cost per robot does not
    grow with N. What it sees of that robot is the mating task's state
    (``cr_sim.camera.observe_partner``: face, else LED); of the pack, the angle and the size
    state ``exp(-A / A0)`` of its blob (:func:`battery_blob`, A0 such that a pack at
    ``battery_reference_distance`` gives 0.6). Bodies do not occlude each other (the vision
    of the mating task has one partner and no occlusion either); only the analytic path
    exists for colonies (no rendered images).
"""
from __future__ import annotations

import math

from cr_common.jit import jit
from cr_common.observation import column_to_bearing, normalized_angle, wrap_angle
from cr_common.seeding import BATTERY, uniform, WORLD
from cr_sim.camera import observe_partner, pixel_box
from cr_sim.world import build_cells
from cr_vision.visual_state import size_state
import numpy as np

PARAMS_DTYPE = np.dtype([
    ('robots', 'i8'), ('batteries', 'i8'), ('arena_size', 'f8'), ('body_radius', 'f8'),
    ('battery_radius', 'f8'), ('battery_height', 'f8'), ('battery_a0', 'f8'),
    ('capture_half_angle', 'f8'), ('vision_range', 'f8'), ('vision_cells', 'i8'),
    ('initial_energy', 'f8'), ('drain_per_second', 'f8'), ('drain_per_metre', 'f8'),
    ('capture_energy', 'f8'), ('mating_cost', 'f8'), ('mating_refractory', 'i8'),
    ('half_fov', 'f8'), ('pack_bearing', 'i8'),
], align=True)
#: ``colony.pack_bearing``: the bearing of a pack seen is its centre's, or its blob's centroid
#: column's, what a camera image gives (:func:`look`).
PACK_BEARINGS = ('centre', 'blob')


def arena_side(robots: int, area_per_robot: float, body_radius: float) -> float:
    """The side of the square arena of ``robots`` bodies at ``area_per_robot`` m^2 each."""
    return max(math.sqrt(robots * area_per_robot), 6.0 * body_radius)


def battery_area(distance: float, camera, radius: float, height: float) -> float:
    """The pixel area of a pack's blob at ``distance`` (centre to centre), head-on."""
    poses = np.array([[0.0, 0.0, 0.0]])
    return float(battery_blob(poses, 0, distance, 0.0, camera, radius, height,
                              np.zeros((3, 4)))[2])


def params(config, camera) -> np.void:
    """The compiled functions' record of a colony (:data:`PARAMS_DTYPE`) from a validated
    ``cr_sim.config.Config`` holding the ``colony.*`` keys and the camera's record.
    """
    c = config
    n = c['colony.robots']
    r = np.zeros(1, dtype=PARAMS_DTYPE)[0]
    r['robots'] = n
    r['batteries'] = max(1, int(round(n * c['colony.batteries_per_robot'])))
    r['body_radius'] = c['world.body_radius']
    r['arena_size'] = arena_side(n, c['colony.area_per_robot'], c['world.body_radius'])
    r['battery_radius'] = c['colony.battery_radius']
    r['battery_height'] = c['colony.battery_height']
    area = battery_area(c['colony.battery_reference_distance'], camera,
                        c['colony.battery_radius'], c['colony.battery_height'])
    r['battery_a0'] = -area / math.log(0.6)
    r['capture_half_angle'] = c['colony.capture_half_angle']
    r['vision_range'] = c['colony.vision_range']
    r['vision_cells'] = max(1, int(math.ceil(r['arena_size'] / c['colony.vision_range'])))
    for name in ('initial_energy', 'drain_per_second', 'drain_per_metre', 'capture_energy',
                 'mating_cost', 'mating_refractory'):
        r[name] = c[f'colony.{name}']
    r['half_fov'] = 0.5 * c['camera.field_of_view']
    r['pack_bearing'] = PACK_BEARINGS.index(c['colony.pack_bearing'])
    return r


# -- battery packs -------------------------------------------------------------------------------
@jit
def battery_box(poses, o, bx, by, c, radius, height, box):
    """(in view, centre bearing, c0, c1, r0, r1): the pixel box of a pack at (bx, by) seen by
    robot ``o``.

    The pack is a cylinder on the floor: an angular box as the camera's LED (the bearings of
    its silhouette by the elevations of its top and bottom), its pixels by
    ``cr_sim.camera.pixel_box``; ``box`` is scratch (its row 0). Not in view: the observer is
    inside it, or the box holds no pixel centre.
    """
    ox, oy, oyaw = poses[o, 0], poses[o, 1], poses[o, 2]
    dx = bx - ox
    dy = by - oy
    d = math.hypot(dx, dy)
    if d <= radius:
        return False, 0.0, 0, 0, 0, 0
    bc = wrap_angle(oyaw - math.atan2(dy, dx))
    a = math.asin(radius / d)
    h = c.camera_height
    box[0, 0] = bc - a
    box[0, 1] = bc + a
    box[0, 2] = min(math.atan2(-h, d - radius), math.atan2(-h, d + radius))
    box[0, 3] = max(math.atan2(height - h, d - radius), math.atan2(height - h, d + radius))
    c0, c1, r0, r1 = pixel_box(box, 0, c)
    return c0 < c1 and r0 < r1, bc, c0, c1, r0, r1


@jit
def battery_blob(poses, o, bx, by, c, radius, height, box, blob_bearing=False):
    """(found, bearing, area) of the blob of a pack at (bx, by) seen by robot ``o``
    (:func:`battery_box`): the bearing of its centre, or with ``blob_bearing`` that of its
    blob's centroid column, as ``cr_vision.blobs`` finds it in an image.
    """
    found, bc, c0, c1, r0, r1 = battery_box(poses, o, bx, by, c, radius, height, box)
    if not found:
        return False, bc, 0.0
    if blob_bearing:
        bc = column_to_bearing(0.5 * (c0 + c1 - 1), c.width, c.horizontal_fov)
    return True, bc, float((c1 - c0) * (r1 - r0))


@jit
def place_battery(batteries, b, cp, seed, colony, count):
    """Pack ``b`` at a uniformly random place: draw (BATTERY, count, 2 b) and (.., 2 b + 1)."""
    lo = cp.battery_radius
    span = cp.arena_size - 2.0 * cp.battery_radius
    batteries[b, 0] = lo + span * uniform(seed, colony, WORLD, BATTERY, count, 2 * b)
    batteries[b, 1] = lo + span * uniform(seed, colony, WORLD, BATTERY, count, 2 * b + 1)


@jit
def capture(poses, i, bx, by, cp):
    """Does robot ``i`` touch the pack at (bx, by) with its front (module doc)?"""
    dx = bx - poses[i, 0]
    dy = by - poses[i, 1]
    reach = cp.body_radius + cp.battery_radius
    if dx * dx + dy * dy > reach * reach:
        return False
    return abs(wrap_angle(math.atan2(dy, dx) - poses[i, 2])) <= cp.capture_half_angle


@jit
def energy_drain(cp, v_right, v_left, dt):
    """The energy one control step of ``dt`` seconds costs: time plus wheel work."""
    return cp.drain_per_second * dt + cp.drain_per_metre * 0.5 * (abs(v_right) + abs(v_left)) * dt


# -- vision --------------------------------------------------------------------------------------
@jit
def look(poses, alive, batteries, i, cp, cam, seed, colony, frame, grids, boxes, blobs,
         features, out):
    """What robot ``i`` sees (module doc): fills ``out`` (8,) with (robot, feature, angle,
    size, battery, battery angle, battery size, -) -- the index of the robot seen (-1 none)
    and its state as ``observe_partner`` gives it; the index of the pack seen (-1 none) and
    its normalized angle and size state.

    ``grids`` = (robot cell of each robot, robot order, robot starts, pack cell of each pack,
    pack order, pack starts): the cells of :func:`build_grids` at the step's poses.
    """
    cell_of, order, starts, bcell_of, border, bstarts = grids
    side = cp.vision_cells
    reach2 = cp.vision_range * cp.vision_range
    x = poses[i, 0]
    y = poses[i, 1]
    yaw = poses[i, 2]
    c = cell_of[i]
    cx = c % side
    cy = c // side
    best = -1
    best_d2 = reach2
    bbest = -1
    bbest_d2 = reach2
    for gy in range(max(0, cy - 1), min(side, cy + 2)):
        for gx in range(max(0, cx - 1), min(side, cx + 2)):
            g = gy * side + gx
            for s in range(starts[g], starts[g + 1]):
                j = order[s]
                if j == i or not alive[j]:
                    continue
                dx = poses[j, 0] - x
                dy = poses[j, 1] - y
                d2 = dx * dx + dy * dy
                if d2 < best_d2 and abs(wrap_angle(yaw - math.atan2(dy, dx))) <= cp.half_fov:
                    best = j
                    best_d2 = d2
            for s in range(bstarts[g], bstarts[g + 1]):
                b = border[s]
                dx = batteries[b, 0] - x
                dy = batteries[b, 1] - y
                d2 = dx * dx + dy * dy
                if d2 < bbest_d2 and abs(wrap_angle(yaw - math.atan2(dy, dx))) <= cp.half_fov:
                    bbest = b
                    bbest_d2 = d2
    out[0] = best
    out[1] = 0.0
    out[2] = math.nan
    out[3] = math.nan
    if best >= 0:
        feature, angle, size, _, _ = observe_partner(poses, i, best, cam, seed, colony, frame,
                                                     boxes, blobs, features)
        out[1] = feature
        out[2] = angle
        out[3] = size
    out[4] = -1.0
    out[5] = math.nan
    out[6] = math.nan
    if bbest >= 0:
        found, bearing, area = battery_blob(poses, i, batteries[bbest, 0], batteries[bbest, 1],
                                            cam, cp.battery_radius, cp.battery_height,
                                            boxes, cp.pack_bearing == 1)
        if found:
            out[4] = bbest
            out[5] = normalized_angle(bearing)
            out[6] = size_state(area, cp.battery_a0)


@jit
def build_grids(poses, batteries, cp, grids):
    """The cells of robots and packs for :func:`look` (cells of ``vision_range``)."""
    cell_of, order, starts, bcell_of, border, bstarts = grids
    build_cells(poses, cp.vision_range, cp.vision_cells, cell_of, order, starts)
    build_cells(batteries, cp.vision_range, cp.vision_cells, bcell_of, border, bstarts)


def new_grids(cp) -> tuple:
    """Scratch arrays of :func:`build_grids` for one colony."""
    n, b, cells = int(cp['robots']), int(cp['batteries']), int(cp['vision_cells']) ** 2
    return (np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(cells + 1, np.int64),
            np.zeros(b, np.int64), np.zeros(b, np.int64), np.zeros(cells + 1, np.int64))
