"""The simulated arena: N Cyber Rodents in a walled square, differential drive, collisions.

Written like a Gymnasium classic-control environment: the whole physics is in this file. The
functions :func:`drive`, :func:`place_uniform` and :func:`place_random_moves` are compiled
(``cr_common.jit``) and work on one experiment's ``poses`` array; the batch engine calls them
for thousands of experiments in one loop, the simulator node and the tests through
:class:`World` (one experiment).

The mating task is the case N = 2 (:class:`World`); a colony (``cr_sim.colony``) is the same
world with N up to 200 bodies.

State ("observation space" of the physics)
    ``poses``: float array (N, 3), row ``i`` = ``(x, y, yaw)`` of robot ``i`` (mating task:
    0 = sender, 1 = receiver); x, y in metres in ``[r, L - r]`` (the arena spans
    ``[0, L]^2``, ``r`` the body radius), yaw in rad in ``[-pi, pi]``, counter-clockwise
    from +x (REP-103).

Commands ("action space")
    ``commands``: float array (N, 2), row ``i`` = ``(v_right, v_left)`` of robot ``i`` in m/s
    (Table I pairs are (right, left)), each wheel within ``max_wheel_speed``.

Dynamics (:func:`drive` advances ``dt`` seconds, 0.2 s per control step)
    Unicycle kinematics of a differential drive with wheel base ``b``:
    ``v = (v_R + v_L) / 2``, ``omega = (v_R - v_L) / b``, integrated exactly along the arc
    (constant wheel speeds over the interval). So 150 mm/s on both wheels moves 30 mm per step
    and (75, -75) mm/s turns +0.03 / b rad (counter-clockwise = left). An interval is split
    into sub-steps when a wheel would travel more than ``max_substep_distance``, at most
    :data:`MAX_SUBSTEPS` of them. Whatever it is given, :func:`drive` does bounded work and
    keeps the invariant: a wheel speed beyond ``max_wheel_speed`` is clipped to it, one that
    is not a number stops that wheel, and an interval that is not a finite ``dt >= 0`` moves
    nothing. (:meth:`World.step` refuses such commands outright; the simulator node rejects
    and counts them before they get here.)

Collisions (bodies are discs of radius ``r``)
    * walls: the centre is projected back into ``[r, L - r]^2`` (the robot slides along the
      wall); reported per robot.
    * robot-robot: the sub-step's displacement of both centres of a pair is swept (linear in
      time) and both motions stop at the first contact, found exactly from the quadratic
      ``|D0 + t dD| = 2r``: no tunnelling whatever the speed, no overlap. Headings still turn
      (rotation of a disc never collides). Reported as ``robots``. :func:`drive` sweeps all
      pairs; :func:`drive_pairs` the candidate pairs of a neighbour search
      (:func:`neighbour_pairs`, a uniform grid: cost linear in N at a fixed density).
    Invariant (up to 1e-9 m of rounding): every disc inside the walls, no two overlapping.

Placement between trials
    ``uniform`` (default): independent uniformly random poses, resampling each robot (in
    order) until its disc clears those placed before it (plus ``placement_clearance``).
    ``random_moves``: from the current poses, ``placement_moves`` steps in which each robot
    executes a primitive of Table I drawn uniformly, with collisions as usual. ``none``: the
    robots stay where the last trial ended.
    Draws: the n-th trial's placement uses the world's PLACEMENT stream at ``(n, j)``
    (``cr_common.seeding``), so trial n starts from the same placement in every condition.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import NamedTuple

from cr_common.jit import jit
from cr_common.observation import wrap_angle
from cr_common.robots import MAX_WHEEL_SPEED, STEP_SECONDS, WHEEL_BASE
from cr_common.seeding import PLACEMENT, uniform, WORLD
from cr_learner.actions import WHEELS_M_S
import numpy as np

PLACEMENTS = ('uniform', 'random_moves', 'none')
UNIFORM, RANDOM_MOVES, NO_PLACEMENT = range(len(PLACEMENTS))

#: The most sub-steps one call of :func:`drive` makes (60 s at the fastest wheel speed of the
#: configuration, 2 m/s, in 5 cm sub-steps, is 2400).
MAX_SUBSTEPS = 10000

#: Bits of the result of :func:`drive`.
WALL_0, WALL_1, ROBOTS = 1, 2, 4

PARAMS_DTYPE = np.dtype([
    ('arena_size', 'f8'), ('body_radius', 'f8'), ('wheel_base', 'f8'),
    ('max_wheel_speed', 'f8'), ('max_substep_distance', 'f8'), ('placement', 'i8'),
    ('placement_moves', 'i8'),
    ('placement_clearance', 'f8'), ('max_placement_attempts', 'i8'),
], align=True)


@dataclass(frozen=True)
class WorldConfig:
    """Parameters of the arena and the bodies (SI units). Out-of-range values raise
    ValueError naming the parameter.
    """

    arena_size: float = 2.5            #: side L of the walled square, m (ours)
    body_radius: float = 0.11          #: disc radius r of a CR body, m (the CR is 22 cm long)
    wheel_base: float = WHEEL_BASE     #: b, distance between the wheels, m (ours)
    max_wheel_speed: float = MAX_WHEEL_SPEED  #: bound of a wheel's speed, m/s (cr_common.robots)
    max_substep_distance: float = 0.05  #: a sub-step moves no wheel farther than this, m
    placement: str = 'uniform'         #: 'uniform', 'random_moves' or 'none' (module doc)
    placement_moves: int = 10          #: number of random moves per robot ('random_moves')
    placement_clearance: float = 0.0   #: extra gap between the discs at placement, m
    max_placement_attempts: int = 10000  #: rejection-sampling bound ('uniform')

    def __post_init__(self):
        def pos(name):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f'{name} must be a finite number > 0, got {v!r}')
        for name in ('arena_size', 'body_radius', 'wheel_base', 'max_wheel_speed',
                     'max_substep_distance'):
            pos(name)
        if not (math.isfinite(self.placement_clearance) and self.placement_clearance >= 0):
            raise ValueError(f'placement_clearance must be >= 0, got {self.placement_clearance!r}')
        if self.arena_size < 4.0 * self.body_radius + 2.0 * self.placement_clearance:
            raise ValueError(f'arena_size {self.arena_size!r} too small for two bodies of '
                             f'body_radius {self.body_radius!r}')
        if self.placement not in PLACEMENTS:
            raise ValueError(f'placement must be one of {PLACEMENTS}, got {self.placement!r}')
        if not (isinstance(self.placement_moves, int) and 0 <= self.placement_moves <= 10000):
            raise ValueError(f'placement_moves must be an int in [0, 10000], got '
                             f'{self.placement_moves!r}')
        if not (isinstance(self.max_placement_attempts, int) and self.max_placement_attempts >= 1):
            raise ValueError('max_placement_attempts must be an int >= 1, got '
                             f'{self.max_placement_attempts!r}')

    def record(self) -> np.void:
        """The compiled functions' parameters: a record of :data:`PARAMS_DTYPE`."""
        r = np.zeros(1, dtype=PARAMS_DTYPE)
        for name in PARAMS_DTYPE.names:
            r[0][name] = PLACEMENTS.index(self.placement) if name == 'placement' \
                else getattr(self, name)
        return r[0]


# -- dynamics ---------------------------------------------------------------------------------
@jit
def _arc(x, y, t, v, w, h):
    """Exact integration of the unicycle (v, omega) over h seconds from (x, y, t)."""
    if -1e-12 < w < 1e-12:
        return x + v * h * math.cos(t), y + v * h * math.sin(t), t
    nt = t + w * h
    k = v / w
    return x + k * (math.sin(nt) - math.sin(t)), y - k * (math.cos(nt) - math.cos(t)), nt


@jit
def _wheel(v, top):
    """A wheel speed within [-top, top]; 0 for one that is not a number."""
    if not v == v:
        return 0.0
    return min(top, max(-top, v))


@jit
def all_pairs(n):
    """The (n (n - 1) / 2, 2) index pairs (i, j), i < j, of ``n`` bodies, in order."""
    pairs = np.empty((n * (n - 1) // 2, 2), dtype=np.int64)
    k = 0
    for i in range(n):
        for j in range(i + 1, n):
            pairs[k, 0] = i
            pairs[k, 1] = j
            k += 1
    return pairs


@jit
def drive(poses, commands, dt, p):
    """Advance every robot ``dt`` seconds with wheel velocities ``commands`` (N, 2), m/s.

    All pairs of bodies are candidates for contact (:func:`drive_pairs` with
    :func:`all_pairs`). Returns the bits ``WALL_0 | WALL_1 | ROBOTS`` of what was touched
    (robots 0 and 1 against the walls; any two robots). Bounded work whatever the input.
    """
    n = poses.shape[0]
    return drive_pairs(poses, commands, dt, p, all_pairs(n), n * (n - 1) // 2,
                       np.empty((n, WORK_COLUMNS)))


#: Columns of the scratch array of :func:`drive_pairs`, one row per robot.
WORK_COLUMNS = 6
_V, _W, _NX, _NY, _NT, _TC = range(WORK_COLUMNS)


@jit
def drive_pairs(poses, commands, dt, p, pairs, n_pairs, work):
    """:func:`drive` over the candidate pairs ``pairs[:n_pairs]`` of bodies that may touch
    within ``dt`` (a neighbour search's: :func:`neighbour_pairs`); ``work`` (N, 6) scratch.

    Each sub-step moves every robot along its exact arc, projects it back inside the walls,
    then sweeps each candidate pair and stops both bodies of a pair at its first contact
    (the earliest over all of a body's pairs). With more than two bodies a body stopped by
    one contact may still reach a third: any pair that then overlaps goes back to the
    sub-step's start (the start poses never overlap), until none does.
    """
    if not (dt >= 0.0 and dt < math.inf):
        return 0
    n = poses.shape[0]
    top = p.max_wheel_speed
    m = 0.0
    b = p.wheel_base
    for i in range(n):
        r = _wheel(commands[i, 0], top)
        left = _wheel(commands[i, 1], top)
        m = max(m, max(abs(r), abs(left)))
        work[i, _V] = 0.5 * (r + left)
        work[i, _W] = (r - left) / b
    m *= dt
    if m <= p.max_substep_distance:
        steps = 1
        h = dt
    else:
        steps = int(min(float(MAX_SUBSTEPS), math.ceil(m / p.max_substep_distance)))
        h = dt / steps
    lo = p.body_radius
    hi = p.arena_size - p.body_radius
    min_d2 = (2.0 * p.body_radius) ** 2
    wall0 = wall1 = hit = False
    for _ in range(steps):
        for i in range(n):
            nx, ny, nt = _arc(poses[i, 0], poses[i, 1], poses[i, 2], work[i, _V], work[i, _W],
                              h)
            # walls: project the centre back inside [r, L - r]^2
            if nx < lo or nx > hi or ny < lo or ny > hi:
                if i == 0:
                    wall0 = True
                elif i == 1:
                    wall1 = True
                nx = min(hi, max(lo, nx))
                ny = min(hi, max(lo, ny))
            work[i, _NX] = nx
            work[i, _NY] = ny
            work[i, _NT] = nt
            work[i, _TC] = 1.0
        # robots: sweep D(t) = D0 + t dD of each pair, stop both at the first |D| = 2r
        any_hit = False
        for k in range(n_pairs):
            i = pairs[k, 0]
            j = pairs[k, 1]
            x0 = poses[i, 0]
            y0 = poses[i, 1]
            x1 = poses[j, 0]
            y1 = poses[j, 1]
            dx = x1 - x0
            dy = y1 - y0
            ddx = work[j, _NX] - x1 - work[i, _NX] + x0
            ddy = work[j, _NY] - y1 - work[i, _NY] + y0
            bq = dx * ddx + dy * ddy
            if bq < 0.0:  # approaching
                aq = ddx * ddx + ddy * ddy
                cq = dx * dx + dy * dy - min_d2
                disc = bq * bq - aq * cq
                if disc > 0.0:
                    tc = cq / (math.sqrt(disc) - bq)  # first root, stable form
                    if tc < 1.0:
                        any_hit = True
                        tc = 0.0 if tc <= 0.0 else tc * (1.0 - 1e-9)
                        work[i, _TC] = min(work[i, _TC], tc)
                        work[j, _TC] = min(work[j, _TC], tc)
        if any_hit:
            hit = True
            for i in range(n):
                tc = work[i, _TC]
                if tc < 1.0:
                    work[i, _NX] = poses[i, 0] + tc * (work[i, _NX] - poses[i, 0])
                    work[i, _NY] = poses[i, 1] + tc * (work[i, _NY] - poses[i, 1])
            if n > 2:
                _separate(poses, pairs, n_pairs, work, min_d2)
        for i in range(n):
            poses[i, 0] = work[i, _NX]
            poses[i, 1] = work[i, _NY]
            poses[i, 2] = work[i, _NT]
    for i in range(n):
        t = poses[i, 2]
        if t > math.pi or t < -math.pi:
            poses[i, 2] = wrap_angle(t)
    return (WALL_0 if wall0 else 0) | (WALL_1 if wall1 else 0) | (ROBOTS if hit else 0)


@jit
def _separate(poses, pairs, n_pairs, work, min_d2):
    """Send both bodies of any pair that overlaps after a sub-step back to the sub-step's
    start, until no pair overlaps (at most one pass per body).
    """
    tol = min_d2 * (1.0 - 1e-6)
    for _ in range(poses.shape[0]):
        moved = False
        for k in range(n_pairs):
            i = pairs[k, 0]
            j = pairs[k, 1]
            dx = work[j, _NX] - work[i, _NX]
            dy = work[j, _NY] - work[i, _NY]
            if dx * dx + dy * dy < tol:
                for b in (i, j):
                    if work[b, _NX] != poses[b, 0] or work[b, _NY] != poses[b, 1]:
                        work[b, _NX] = poses[b, 0]
                        work[b, _NY] = poses[b, 1]
                        moved = True
        if not moved:
            return


@jit
def neighbour_pairs(poses, reach, cell_of, order, starts, pairs):
    """The pairs of bodies closer than ``reach`` (centre to centre), by a uniform grid of
    cells of side ``reach`` (each body checks its own and the 8 neighbouring cells): cost
    linear in the number of bodies at a fixed density. Fills ``pairs`` (i < j, at most its
    length) and returns their number; ``cell_of`` (N,), ``order`` (N,) and ``starts``
    (cells + 1,) are scratch, ``starts`` sized for the grid of an arena of side
    ``(len(starts) - 1) ** 0.5 * reach``.
    """
    n = poses.shape[0]
    side = int(math.sqrt(starts.shape[0] - 1) + 0.5)
    build_cells(poses, reach, side, cell_of, order, starts)
    r2 = reach * reach
    count = 0
    for i in range(n):
        c = cell_of[i]
        cx = c % side
        cy = c // side
        for gy in range(max(0, cy - 1), min(side, cy + 2)):
            for gx in range(max(0, cx - 1), min(side, cx + 2)):
                g = gy * side + gx
                for s in range(starts[g], starts[g + 1]):
                    j = order[s]
                    if j <= i:
                        continue
                    dx = poses[j, 0] - poses[i, 0]
                    dy = poses[j, 1] - poses[i, 1]
                    if dx * dx + dy * dy < r2 and count < pairs.shape[0]:
                        pairs[count, 0] = i
                        pairs[count, 1] = j
                        count += 1
    return count


@jit
def build_cells(points, cell, side, cell_of, order, starts):
    """Counting sort of ``points`` (N, >= 2) into a ``side`` x ``side`` grid of cells of
    ``cell`` metres: the points of cell g are ``order[starts[g]:starts[g + 1]]``.
    """
    n = points.shape[0]
    starts[:] = 0
    for i in range(n):
        gx = min(side - 1, max(0, int(points[i, 0] / cell)))
        gy = min(side - 1, max(0, int(points[i, 1] / cell)))
        g = gy * side + gx
        cell_of[i] = g
        starts[g + 1] += 1
    cells = side * side
    for g in range(cells):
        starts[g + 1] += starts[g]          # starts[g + 1]: the end of cell g
    for i in range(n - 1, -1, -1):
        g = cell_of[i]
        starts[g + 1] -= 1
        order[starts[g + 1]] = i            # now starts[g + 1]: the beginning of cell g
    for g in range(cells):
        starts[g] = starts[g + 1]
    starts[cells] = n


# -- placement --------------------------------------------------------------------------------
@jit
def place_uniform(poses, p, seed, experiment, trial):
    """Independent uniformly random non-overlapping poses for ``trial``; False if none found.

    Robots are placed in order, each resampled (at most ``max_placement_attempts`` times)
    until its disc clears those placed before it. Draws (PLACEMENT, trial, j), 3 per attempt
    (x, y, yaw) in sequence: with two robots j = 0..2 the sender, then 3 per receiver attempt.
    """
    lo = p.body_radius
    span = p.arena_size - 2.0 * p.body_radius
    min_d2 = (2.0 * p.body_radius + p.placement_clearance) ** 2
    j = 0
    for i in range(poses.shape[0]):
        placed = False
        for _ in range(p.max_placement_attempts):
            x = lo + span * uniform(seed, experiment, WORLD, PLACEMENT, trial, j)
            y = lo + span * uniform(seed, experiment, WORLD, PLACEMENT, trial, j + 1)
            t = math.pi * (2.0 * uniform(seed, experiment, WORLD, PLACEMENT, trial, j + 2) - 1.0)
            j += 3
            clear = True
            for k in range(i):
                if (x - poses[k, 0]) ** 2 + (y - poses[k, 1]) ** 2 < min_d2:
                    clear = False
                    break
            if clear:
                poses[i, 0], poses[i, 1], poses[i, 2] = x, y, t
                placed = True
                break
        if not placed:
            return False
    return True


@jit
def place_random_moves(poses, p, wheels, dt, seed, experiment, trial, commands):
    """``placement_moves`` steps of uniformly drawn rows of ``wheels`` (Table I) per robot.

    Draws (PLACEMENT, trial, N m + i) for robot i's m-th move; ``commands`` (N, 2) is scratch.
    """
    n = wheels.shape[0]
    robots = poses.shape[0]
    for move in range(p.placement_moves):
        for i in range(robots):
            u = uniform(seed, experiment, WORLD, PLACEMENT, trial, robots * move + i)
            row = min(n - 1, int(u * n))
            commands[i, 0] = wheels[row, 0]
            commands[i, 1] = wheels[row, 1]
        drive(poses, commands, dt, p)


@jit
def place(poses, p, wheels, dt, seed, experiment, trial, commands):
    """The placement of ``p.placement`` before ``trial``; False if 'uniform' found none."""
    if p.placement == UNIFORM:
        return place_uniform(poses, p, seed, experiment, trial)
    if p.placement == RANDOM_MOVES:
        place_random_moves(poses, p, wheels, dt, seed, experiment, trial, commands)
    return True


# -- one experiment, from Python ----------------------------------------------------------------
class StepResult(NamedTuple):
    """What happened in one :meth:`World.step`."""

    wall: tuple[bool, bool]  #: robot i touched a wall (its motion was projected back)
    robots: bool             #: the robots touched each other (their motion stopped)

    @property
    def touched(self) -> bool:
        return self.robots or self.wall[0] or self.wall[1]


_RESULTS = tuple(StepResult((bool(k & WALL_0), bool(k & WALL_1)), bool(k & ROBOTS))
                 for k in range(8))


class World:
    """Two CR bodies in a walled square arena, one experiment (see the module doc)."""

    def __init__(self, config: WorldConfig = WorldConfig(), poses=None):
        if not isinstance(config, WorldConfig):
            raise ValueError('config must be a WorldConfig')
        self.config = config
        self.params = config.record()
        self._poses = np.zeros((2, 3))
        self._commands = np.zeros((2, 2))
        self.steps = 0  #: number of calls of step() since construction
        if poses is None:
            L = config.arena_size
            poses = ((0.25 * L, 0.5 * L, 0.0), (0.75 * L, 0.5 * L, math.pi))
        self.set_poses(poses)

    @property
    def poses(self) -> np.ndarray:
        """A fresh (2, 3) float array of the poses, rows (x, y, yaw); assigning it calls
        set_poses.
        """
        return self._poses.copy()

    @poses.setter
    def poses(self, value) -> None:
        self.set_poses(value)

    @property
    def array(self) -> np.ndarray:
        """The live (2, 3) poses array the compiled functions work on (do not resize)."""
        return self._poses

    def pose(self, i: int) -> tuple[float, float, float]:
        """Pose of robot ``i`` as a tuple of Python floats."""
        x, y, yaw = self._poses[i].tolist()
        return (x, y, yaw)

    def flat_poses(self) -> list[float]:
        """``[x0, y0, yaw0, x1, y1, yaw1]`` as Python floats (a copy)."""
        return self._poses.ravel().tolist()

    def set_poses(self, poses) -> None:
        """Place both robots; ValueError if not (2, 3) finite, outside the walls or overlapping."""
        a = np.asarray(poses, dtype=float)
        if a.shape != (2, 3):
            raise ValueError(f'poses must have shape (2, 3), got {a.shape}')
        if not np.all(np.isfinite(a)):
            raise ValueError(f'poses must be finite, got {a.tolist()}')
        c, tol = self.config, 1e-9
        lo, hi = c.body_radius, c.arena_size - c.body_radius
        if a[:, :2].min() < lo - tol or a[:, :2].max() > hi + tol:
            raise ValueError(f'poses put a body outside the arena: {a.tolist()}')
        d2 = (a[0, 0] - a[1, 0]) ** 2 + (a[0, 1] - a[1, 1]) ** 2
        if d2 < (2.0 * c.body_radius) ** 2 - tol:
            raise ValueError(f'poses overlap the bodies (distance {math.sqrt(d2):.4f} m < 2r)')
        a = a.copy()
        a[:, :2] = np.clip(a[:, :2], lo, hi)
        a[:, 2] = [wrap_angle(float(t)) for t in a[:, 2]]
        self._poses[...] = a

    def reset(self, seed: int = 0, experiment: int = 0, trial: int = 0) -> np.ndarray:
        """Place the robots for ``trial`` of experiment (seed, experiment); the new poses."""
        if not place(self._poses, self.params, WHEELS_M_S, STEP_SECONDS, int(seed),
                     int(experiment), int(trial), self._commands):
            raise RuntimeError('no non-overlapping placement found; arena too small?')
        return self.poses

    def step(self, commands, dt: float = STEP_SECONDS) -> StepResult:
        """Advance ``dt`` s with wheel velocities ``((vR0, vL0), (vR1, vL1))`` in m/s.

        ValueError for anything but two pairs of finite speeds within ``max_wheel_speed``.
        """
        try:
            c = np.array(commands, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f'commands must be two (v_right, v_left) pairs, got {commands!r}'
                             ) from None
        if c.shape != (2, 2):
            raise ValueError(f'commands must be two (v_right, v_left) pairs, got {commands!r}')
        top = self.config.max_wheel_speed
        if not (np.isfinite(c).all() and np.abs(c).max() <= top):
            raise ValueError(f'commands must be finite wheel speeds within {top} m/s, '
                             f'got {c.tolist()}')
        if not (math.isfinite(dt) and 0.0 <= dt <= 60.0):
            raise ValueError(f'dt must be in [0, 60] s, got {dt!r}')
        self._commands[...] = c
        self.steps += 1
        return _RESULTS[drive(self._poses, self._commands, float(dt), self.params)]
