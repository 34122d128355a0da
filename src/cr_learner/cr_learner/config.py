"""Every learning parameter in one validated, frozen dataclass (Table II and NOTES.md).

Defaults are the paper's Table II values, and where the paper is silent our reading in
NOTES.md (RBF layout, option targets from section IV-B, sending range from section III).
An out-of-range value is refused at construction with a ValueError naming the parameter and
its allowed range; construction happens once, never per control step.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping, Union

from .actions import N_OPTIONS, N_PRIMITIVES

#: The default RBF centres of one state type: a 3 x 3 grid over (angle, size) in {0, 0.5, 1}^2,
#: angle-major (NOTES.md, "RBF layout").
GRID_3X3: tuple[tuple[float, float], ...] = tuple(
    (a, s) for a in (0.0, 0.5, 1.0) for s in (0.0, 0.5, 1.0))

#: The state types with their own block of RBFs, in feature-vector order (NOTES.md: "2 state
#: types, face and LED"). Values are ``cr_common.observation.Feature`` names.
STATE_TYPES: tuple[str, ...] = ('FACE', 'LED')

ROLES = ('sender', 'receiver')


def _real(name: str, value: Any, lo: float, hi: float, lo_open: bool = False,
          hi_open: bool = False) -> None:
    """Refuse ``value`` unless it is a finite real number in the interval [lo, hi] (or open)."""
    allowed = f"{'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        ok = (value > lo if lo_open else value >= lo) and (value < hi if hi_open else value <= hi)
    if not ok:
        raise ValueError(f'{name} must be a finite number in {allowed}, got {value!r}')


def _integer(name: str, value: Any, lo: int, hi: int) -> None:
    if not (isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi):
        raise ValueError(f'{name} must be an integer in [{lo}, {hi}], got {value!r}')


@dataclass(frozen=True)
class LearnerConfig:
    """Parameters of one learner. Angles are raw bearings in rad (REP-103 units)."""

    alpha: float = 0.125          #: learning rate, eq (3)                          (Table II)
    gamma: float = 0.95           #: discount factor, eqs (4), (5), (8)             (Table II)
    lam: float = 0.4              #: trace decay lambda, eq (5)                     (Table II)
    c_beta: float = 0.05          #: speed of the increase of beta, eq (7)          (Table II)
    beta_max: float = 100.0       #: upper bound of beta, eq (7)                    (Table II)
    k_beta: int = 5               #: intervals per state dimension for n(s), eq (7) (Table II)
    #: RBF centres (angle, size) of ONE state type; each state type gets this layout, so the
    #: number of RBFs is len(STATE_TYPES) * len(rbf_centres) = 18 by default  (Table II, ours)
    rbf_centres: tuple[tuple[float, float], ...] = GRID_3X3
    #: RBF width sigma_i of eq (2): one number for all centres, or one per centre  (ours)
    rbf_sigma: Union[float, tuple[float, ...]] = 0.25
    option_timeout: int = 5       #: maximum primitive steps of an option          (section IV-B)
    use_macros: bool = True       #: the three options are selectable (12 actions) or not (9)
    role: str = 'sender'          #: 'sender' (action 0 sends) or 'receiver' (action 0 stops)
    send_angle_limit: float = math.pi / 4          #: |bearing| for a mating attempt (III)
    rotate_target_half_angle: float = math.pi / 10  #: rotate-to-target ends within (IV-B)
    move_back_target: float = 0.35     #: move-back ends when size > this           (IV-B)
    move_forward_target: float = 0.6   #: move-forward ends when size < this        (IV-B)

    def __post_init__(self) -> None:
        _real('alpha', self.alpha, 0.0, 1.0, lo_open=True)
        _real('gamma', self.gamma, 0.0, 1.0)
        _real('lam', self.lam, 0.0, 1.0)
        _real('c_beta', self.c_beta, 0.0, 1e6)
        _real('beta_max', self.beta_max, 1.0, 1e6)
        _integer('k_beta', self.k_beta, 1, 1000)
        centres = self.rbf_centres
        if not (isinstance(centres, tuple) and 1 <= len(centres) <= 1000 and all(
                isinstance(c, tuple) and len(c) == 2 for c in centres)):
            raise ValueError('rbf_centres must be a tuple of 1 to 1000 (angle, size) pairs '
                             f'in [0, 1], got {centres!r}')
        for i, (a, s) in enumerate(centres):
            _real(f'rbf_centres[{i}].angle', a, 0.0, 1.0)
            _real(f'rbf_centres[{i}].size', s, 0.0, 1.0)
        if isinstance(self.rbf_sigma, tuple):
            if len(self.rbf_sigma) != len(centres):
                raise ValueError(f'rbf_sigma must be one number or {len(centres)} numbers '
                                 f'(one per centre) in (0, 10], got {self.rbf_sigma!r}')
            for i, sigma in enumerate(self.rbf_sigma):
                _real(f'rbf_sigma[{i}]', sigma, 0.0, 10.0, lo_open=True)
        else:
            _real('rbf_sigma', self.rbf_sigma, 0.0, 10.0, lo_open=True)
        _integer('option_timeout', self.option_timeout, 1, 1000)
        if not isinstance(self.use_macros, bool):
            raise ValueError(f'use_macros must be a bool (True or False), got {self.use_macros!r}')
        if self.role not in ROLES:
            raise ValueError(f'role must be one of {ROLES}, got {self.role!r}')
        _real('send_angle_limit', self.send_angle_limit, 0.0, math.pi / 2, lo_open=True)
        _real('rotate_target_half_angle', self.rotate_target_half_angle, 0.0, math.pi / 2,
              lo_open=True)
        _real('move_back_target', self.move_back_target, 0.0, 1.0)
        _real('move_forward_target', self.move_forward_target, 0.0, 1.0)

    @property
    def n_actions(self) -> int:
        """Selectable actions: 9 primitives, plus the 3 options with macros."""
        return N_PRIMITIVES + N_OPTIONS if self.use_macros else N_PRIMITIVES

    @property
    def n_features(self) -> int:
        """Length of the feature vector: one block of RBFs per state type."""
        return len(STATE_TYPES) * len(self.rbf_centres)

    @property
    def rbf_sigmas(self) -> tuple[float, ...]:
        """sigma_i of eq (2), one per centre of a block."""
        if isinstance(self.rbf_sigma, tuple):
            return tuple(float(s) for s in self.rbf_sigma)
        return (float(self.rbf_sigma),) * len(self.rbf_centres)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able data (tuples become lists)."""
        out = dataclasses.asdict(self)
        out['rbf_centres'] = [list(c) for c in self.rbf_centres]
        if isinstance(self.rbf_sigma, tuple):
            out['rbf_sigma'] = list(self.rbf_sigma)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> 'LearnerConfig':
        """Inverse of :meth:`to_dict`; unknown keys are refused, missing keys take defaults."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f'unknown LearnerConfig parameter(s): {unknown}; '
                             f'known: {sorted(known)}')
        kwargs = dict(data)
        if 'rbf_centres' in kwargs and isinstance(kwargs['rbf_centres'], (list, tuple)):
            kwargs['rbf_centres'] = tuple(
                tuple(c) if isinstance(c, (list, tuple)) else c for c in kwargs['rbf_centres'])
        if 'rbf_sigma' in kwargs and isinstance(kwargs['rbf_sigma'], list):
            kwargs['rbf_sigma'] = tuple(kwargs['rbf_sigma'])
        return cls(**kwargs)
