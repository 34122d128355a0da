"""The simulated arena: two Cyber Rodents in a walled square, differential drive, collisions.

Written like a Gymnasium classic-control environment: the whole physics is in this file, in
plain Python ``math`` (two bodies: numpy overhead would dominate).

State ("observation space" of the physics)
    ``poses``: float array (2, 3), row ``i`` = ``(x, y, yaw)`` of robot ``i`` (0 = sender,
    1 = receiver); x, y in metres in ``[r, L - r]`` (the arena spans ``[0, L]^2``, ``r`` the
    body radius), yaw in rad in ``[-pi, pi]``, counter-clockwise from +x (REP-103).

Commands ("action space")
    A sequence of two ``(v_right, v_left)`` wheel velocity pairs, m/s, one per robot (Table I
    pairs are (right, left), NOTES.md item 1). Any finite values are accepted.

Dynamics (one call of :meth:`World.step` advances ``dt`` = 0.2 s)
    Unicycle kinematics of a differential drive with wheel base ``b``:
    ``v = (v_R + v_L) / 2``, ``omega = (v_R - v_L) / b``, integrated exactly along the arc
    (constant wheel speeds over the step). So 150 mm/s on both wheels moves 30 mm per step and
    (75, -75) mm/s turns +0.03 / b rad (counter-clockwise = left) (NOTES.md item 8). A step is
    split into sub-steps when a wheel would travel more than ``max_substep_distance``.

Collisions (bodies are discs of radius ``r``)
    * walls: the centre is projected back into ``[r, L - r]^2`` (the robot slides along the
      wall); reported per robot.
    * robot-robot: the sub-step's displacement of both centres is swept (linear in time) and
      both motions stop at the first contact, found exactly from the quadratic
      ``|D0 + t dD| = 2r``: no tunnelling whatever the speed, no overlap. Headings still turn
      (rotation of a disc never collides). Reported as ``robots``.
    Invariant (up to 1e-9 m of rounding): both discs inside the walls and not overlapping.

Placement between trials (:meth:`World.reset`, NOTES.md "between trials")
    ``placement='uniform'`` (default): independent uniformly random poses, resampling the
    receiver until the discs do not overlap (plus ``placement_clearance``).
    ``placement='random_moves'``: from the current poses, ``placement_moves`` steps in which
    each robot executes a wheel pair drawn uniformly from ``placement_commands`` (or the
    ``commands`` argument of ``reset``), e.g. Table I; with collisions as usual.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Optional, Sequence

import numpy as np

_TWO_PI = 2.0 * math.pi
_PI = math.pi
_cos, _sin, _sqrt, _ceil, _remainder = math.cos, math.sin, math.sqrt, math.ceil, math.remainder
PLACEMENTS = ('uniform', 'random_moves')


@dataclass(frozen=True)
class WorldConfig:
    """Parameters of the arena and the bodies (SI units). Out-of-range values raise
    ValueError naming the parameter."""

    arena_size: float = 2.5            #: side L of the walled square, m (NOTES.md, ours)
    body_radius: float = 0.11          #: disc radius r of a CR body, m (NOTES.md, ours)
    wheel_base: float = 0.12           #: b, distance between the wheels, m (NOTES.md, ours)
    dt: float = 0.2                    #: control step, s (Table II)
    max_substep_distance: float = 0.05  #: a sub-step moves no wheel farther than this, m
    placement: str = 'uniform'         #: 'uniform' or 'random_moves' (see module doc)
    placement_moves: int = 10          #: number of random moves per robot ('random_moves')
    #: candidate (v_right, v_left) pairs, m/s, for 'random_moves' (e.g. Table I)
    placement_commands: Optional[tuple[tuple[float, float], ...]] = None
    placement_clearance: float = 0.0   #: extra gap between the discs at placement, m
    max_placement_attempts: int = 10000  #: rejection-sampling bound ('uniform')

    def __post_init__(self):
        def pos(name):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f'{name} must be a finite number > 0, got {v!r}')
        for name in ('arena_size', 'body_radius', 'wheel_base', 'dt', 'max_substep_distance'):
            pos(name)
        if not (math.isfinite(self.placement_clearance) and self.placement_clearance >= 0):
            raise ValueError(f'placement_clearance must be >= 0, got {self.placement_clearance!r}')
        if self.arena_size < 4.0 * self.body_radius + 2.0 * self.placement_clearance:
            raise ValueError(f'arena_size {self.arena_size!r} too small for two bodies of '
                             f'body_radius {self.body_radius!r}')
        if self.placement not in PLACEMENTS:
            raise ValueError(f'placement must be one of {PLACEMENTS}, got {self.placement!r}')
        if not (isinstance(self.placement_moves, int) and self.placement_moves >= 0):
            raise ValueError(f'placement_moves must be an int >= 0, got {self.placement_moves!r}')
        if not (isinstance(self.max_placement_attempts, int) and self.max_placement_attempts >= 1):
            raise ValueError('max_placement_attempts must be an int >= 1, got '
                             f'{self.max_placement_attempts!r}')
        if self.placement_commands is not None:
            _check_candidates(self.placement_commands, 'placement_commands')


def _check_candidates(commands, name='commands') -> tuple[tuple[float, float], ...]:
    try:
        out = tuple((float(a), float(b)) for a, b in commands)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a sequence of (v_right, v_left) pairs') from None
    if not out or not all(math.isfinite(a) and math.isfinite(b) for a, b in out):
        raise ValueError(f'{name} must be a non-empty sequence of finite (v_right, v_left) pairs')
    return out


class StepResult(NamedTuple):
    """What happened in one :meth:`World.step`."""

    wall: tuple[bool, bool]  #: robot i touched a wall (its motion was projected back)
    robots: bool             #: the robots touched each other (their motion stopped)

    @property
    def any(self) -> bool:
        return self.robots or self.wall[0] or self.wall[1]


#: the eight possible results, shared (StepResult is immutable)
_RESULTS = tuple(StepResult((bool(k & 1), bool(k & 2)), bool(k & 4)) for k in range(8))


class World:
    """Two CR bodies in a walled square arena. See the module docstring for the physics."""

    def __init__(self, config: WorldConfig = WorldConfig(), poses=None):
        if not isinstance(config, WorldConfig):
            raise ValueError('config must be a WorldConfig')
        self.config = config
        self._r = config.body_radius
        self._lo = config.body_radius
        self._hi = config.arena_size - config.body_radius
        self._b = config.wheel_base
        self._dt = config.dt
        self._min_d2 = (2.0 * config.body_radius) ** 2
        self._max_sub = config.max_substep_distance
        self.steps = 0  #: number of calls of step() since construction
        if poses is None:
            L = config.arena_size
            poses = ((0.25 * L, 0.5 * L, 0.0), (0.75 * L, 0.5 * L, math.pi))
        self.set_poses(poses)

    # -- state -------------------------------------------------------------------------------
    @property
    def poses(self) -> np.ndarray:
        """A fresh (2, 3) float array of the poses (x, y, yaw); assigning it calls set_poses."""
        s = self._s
        return np.array(((s[0], s[1], s[2]), (s[3], s[4], s[5])))

    @poses.setter
    def poses(self, value) -> None:
        self.set_poses(value)

    def pose(self, i: int) -> tuple[float, float, float]:
        """Pose of robot ``i`` as a tuple of Python floats (fast)."""
        s = self._s
        return (s[3 * i], s[3 * i + 1], s[3 * i + 2])

    def flat_poses(self) -> list[float]:
        """``[x0, y0, yaw0, x1, y1, yaw1]`` as Python floats (a copy; fast)."""
        return list(self._s)

    def set_poses(self, poses) -> None:
        """Place both robots; ValueError if not (2, 3) finite, outside the walls or overlapping."""
        a = np.asarray(poses, dtype=float)
        if a.shape != (2, 3):
            raise ValueError(f'poses must have shape (2, 3), got {a.shape}')
        if not np.all(np.isfinite(a)):
            raise ValueError(f'poses must be finite, got {a.tolist()}')
        tol = 1e-9
        if a[:, :2].min() < self._lo - tol or a[:, :2].max() > self._hi + tol:
            raise ValueError(f'poses put a body outside the arena: {a.tolist()}')
        d2 = (a[0, 0] - a[1, 0]) ** 2 + (a[0, 1] - a[1, 1]) ** 2
        if d2 < self._min_d2 - tol:
            raise ValueError(f'poses overlap the bodies (distance {math.sqrt(d2):.4f} m < 2r)')
        s = a.ravel().tolist()
        for k in (0, 1, 3, 4):
            s[k] = min(self._hi, max(self._lo, s[k]))
        s[2] = math.remainder(s[2], _TWO_PI)
        s[5] = math.remainder(s[5], _TWO_PI)
        self._s = s

    # -- placement ---------------------------------------------------------------------------
    def reset(self, rng: np.random.Generator, commands=None) -> np.ndarray:
        """Re-place both robots for a new trial (see module doc); returns the new poses.

        Draws, 'uniform': ``rng.random(3)`` for the sender, then ``rng.random(3)`` for the
        receiver until it does not overlap. 'random_moves': one
        ``rng.integers(0, len(commands), size=(placement_moves, 2))``.
        """
        c = self.config
        if c.placement == 'uniform':
            lo, span = self._lo, self._hi - self._lo
            min_d2 = (2.0 * self._r + c.placement_clearance) ** 2
            u = rng.random(3)
            p0 = (lo + span * u[0], lo + span * u[1], math.pi * (2.0 * u[2] - 1.0))
            for _ in range(c.max_placement_attempts):
                u = rng.random(3)
                p1 = (lo + span * u[0], lo + span * u[1], math.pi * (2.0 * u[2] - 1.0))
                if (p1[0] - p0[0]) ** 2 + (p1[1] - p0[1]) ** 2 >= min_d2:
                    self._s = [float(v) for v in p0 + p1]
                    return self.poses
            raise RuntimeError('no non-overlapping placement found; arena too small?')
        cands = commands if commands is not None else c.placement_commands
        if cands is None:
            raise ValueError("placement 'random_moves' needs placement_commands or commands")
        cands = _check_candidates(cands)
        idx = rng.integers(0, len(cands), size=(c.placement_moves, 2)).tolist()
        for i0, i1 in idx:
            self.step((cands[i0], cands[i1]))
        return self.poses

    # -- dynamics ----------------------------------------------------------------------------
    def step(self, commands: Sequence[Sequence[float]]) -> StepResult:
        """Advance ``dt`` with wheel velocities ``((vR0, vL0), (vR1, vL1))`` in m/s."""
        try:
            (vr0, vl0), (vr1, vl1) = commands
            ok = math.isfinite(vr0 + vl0 + vr1 + vl1)
        except (TypeError, ValueError):
            raise ValueError(f'commands must be two (v_right, v_left) pairs, got {commands!r}'
                             ) from None
        if not ok:
            raise ValueError(f'commands must be finite, got {commands!r}')
        dt = self._dt
        m = (vr0 if vr0 > -vr0 else -vr0)
        if vl0 > m or -vl0 > m:
            m = vl0 if vl0 > -vl0 else -vl0
        if vr1 > m or -vr1 > m:
            m = vr1 if vr1 > -vr1 else -vr1
        if vl1 > m or -vl1 > m:
            m = vl1 if vl1 > -vl1 else -vl1
        m *= dt
        if m <= self._max_sub:
            n = 1
            h = dt
        else:
            n = int(_ceil(m / self._max_sub))
            h = dt / n
        b = self._b
        v0 = 0.5 * (vr0 + vl0); w0 = (vr0 - vl0) / b
        v1 = 0.5 * (vr1 + vl1); w1 = (vr1 - vl1) / b
        lo, hi, min_d2 = self._lo, self._hi, self._min_d2
        x0, y0, t0, x1, y1, t1 = self._s
        wall0 = wall1 = hit = False
        for _ in range(n):
            # exact arc integration of each body over the sub-step
            if -1e-12 < w0 < 1e-12:
                nx0 = x0 + v0 * h * _cos(t0); ny0 = y0 + v0 * h * _sin(t0); nt0 = t0
            else:
                nt0 = t0 + w0 * h; k = v0 / w0
                nx0 = x0 + k * (_sin(nt0) - _sin(t0))
                ny0 = y0 - k * (_cos(nt0) - _cos(t0))
            if -1e-12 < w1 < 1e-12:
                nx1 = x1 + v1 * h * _cos(t1); ny1 = y1 + v1 * h * _sin(t1); nt1 = t1
            else:
                nt1 = t1 + w1 * h; k = v1 / w1
                nx1 = x1 + k * (_sin(nt1) - _sin(t1))
                ny1 = y1 - k * (_cos(nt1) - _cos(t1))
            # walls: project the centres back inside [r, L - r]^2
            if nx0 < lo: nx0 = lo; wall0 = True
            elif nx0 > hi: nx0 = hi; wall0 = True
            if ny0 < lo: ny0 = lo; wall0 = True
            elif ny0 > hi: ny0 = hi; wall0 = True
            if nx1 < lo: nx1 = lo; wall1 = True
            elif nx1 > hi: nx1 = hi; wall1 = True
            if ny1 < lo: ny1 = lo; wall1 = True
            elif ny1 > hi: ny1 = hi; wall1 = True
            # robots: sweep D(t) = D0 + t dD, stop both at the first |D| = 2r in [0, 1]
            dx = x1 - x0; dy = y1 - y0
            ddx = nx1 - x1 - nx0 + x0; ddy = ny1 - y1 - ny0 + y0
            bq = dx * ddx + dy * ddy
            if bq < 0.0:  # approaching
                aq = ddx * ddx + ddy * ddy
                cq = dx * dx + dy * dy - min_d2
                disc = bq * bq - aq * cq
                if disc > 0.0:
                    tc = cq / (_sqrt(disc) - bq)  # first root, stable form
                    if tc < 1.0:
                        hit = True
                        tc = 0.0 if tc <= 0.0 else tc * (1.0 - 1e-9)
                        nx0 = x0 + tc * (nx0 - x0); ny0 = y0 + tc * (ny0 - y0)
                        nx1 = x1 + tc * (nx1 - x1); ny1 = y1 + tc * (ny1 - y1)
            x0 = nx0; y0 = ny0; t0 = nt0; x1 = nx1; y1 = ny1; t1 = nt1
        if t0 > _PI or t0 < -_PI:
            t0 = _remainder(t0, _TWO_PI)
        if t1 > _PI or t1 < -_PI:
            t1 = _remainder(t1, _TWO_PI)
        self._s = [x0, y0, t0, x1, y1, t1]
        self.steps += 1
        return _RESULTS[wall0 + 2 * wall1 + 4 * hit]
