"""Every learning parameter in one validated, frozen dataclass (Table II and our readings).

Defaults are the paper's Table II values and, where the paper is silent, our reading of it
(docs/paper.md): the RBF layout, the option targets of section IV-B, the sending range of
section III, and how a loss of vision is learned from. An out-of-range value is refused at
construction with a ValueError naming the parameter and its allowed range; construction
happens once, never per control step.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import math
from typing import Any, Mapping, Union

from cr_common.robots import N_OPTIONS, N_PRIMITIVES, ROLES

#: The default RBF centres of one state type: a 3 x 3 grid over (angle, size) in {0, 0.5, 1}^2,
#: angle-major.
GRID_3X3: tuple[tuple[float, float], ...] = tuple(
    (a, s) for a in (0.0, 0.5, 1.0) for s in (0.0, 0.5, 1.0))

#: The state types with their own block of RBFs, in feature-vector order (the face and the
#: LED give different states; only the face permits sending). Values are
#: ``cr_common.observation.Feature`` names.
STATE_TYPES: tuple[str, ...] = ('FACE', 'LED')

#: How the reward of a loss of vision is given: once, for the transition into the loss, or
#: also for every further step of the search that follows it.
LOSS_REWARD_MODES = ('once', 'per_search_step')
#: The visit counts of eq (7): one k_beta x k_beta grid per state type, or one shared grid.
BETA_GRIDS = ('per_type', 'shared')
#: The hand-coded search: rotate in a random direction (section V-A), or toward the side on
#: which the partner was last seen.
SEARCHES = ('random', 'toward_last_seen')
#: How the robot acts: learning (the paper), frozen (learns for ``freeze_after`` trials, then
#: acts with its weights and visit counts fixed), or uniformly random over the 9 primitives
#: (no learning). Freezing or randomizing the partner isolates the paper's argument that
#: macros make a learner more predictable to the other.
POLICIES = ('learning', 'frozen', 'random')


#: The allowed range of every number of a LearnerConfig, (low, high) inclusive: the one
#: place they are written (the configuration of an experiment, cr_sim.config, uses them too).
RANGES: dict[str, tuple] = {
    'alpha': (0.001, 1.0), 'gamma': (0.0, 1.0), 'lam': (0.0, 1.0), 'c_beta': (0.0, 1e6),
    'beta_max': (1.0, 1e6), 'k_beta': (1, 1000), 'rbf_sigma': (1e-3, 10.0),
    'option_timeout': (1, 1000), 'send_angle_limit': (1e-3, math.pi / 2),
    'rotate_target_half_angle': (1e-3, math.pi / 2), 'move_back_target': (0.0, 1.0),
    'move_forward_target': (0.0, 1.0), 'loss_reward': (-10.0, 0.0), 'freeze_after': (0, 10 ** 9),
}
#: The allowed values of every choice of a LearnerConfig.
CHOICES: dict[str, tuple] = {'beta_grid': BETA_GRIDS, 'role': ROLES,
                             'loss_reward_mode': LOSS_REWARD_MODES, 'search': SEARCHES,
                             'policy': POLICIES}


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


def _choice(name: str, value: Any, choices: tuple) -> None:
    if value not in choices:
        raise ValueError(f'{name} must be one of {choices}, got {value!r}')


def _boolean(name: str, value: Any) -> None:
    if not isinstance(value, bool):
        raise ValueError(f'{name} must be a bool (True or False), got {value!r}')


@dataclass(frozen=True)
class LearnerConfig:
    """Parameters of one learner. Angles are raw bearings in rad (REP-103 units)."""

    alpha: float = 0.125          #: learning rate, eq (3)                          (Table II)
    gamma: float = 0.95           #: discount factor, eqs (4), (5), (8)             (Table II)
    lam: float = 0.4              #: trace decay lambda, eq (5)                     (Table II)
    c_beta: float = 0.05          #: speed of the increase of beta, eq (7)          (Table II)
    beta_max: float = 100.0       #: upper bound of beta, eq (7)                    (Table II)
    k_beta: int = 5               #: intervals per state dimension for n(s), eq (7) (Table II)
    beta_grid: str = 'per_type'   #: n(s) per state type or shared, eq (7)          (ours)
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
    loss_reward: float = -1.0          #: reward of a loss of vision                (V-A)
    loss_reward_mode: str = 'once'     #: see LOSS_REWARD_MODES                    (ours)
    #: a loss of vision ends the episode (delta = r - Q(s, a)); else the search is part of
    #: one long transition, bootstrapped when vision returns                     (ours)
    loss_terminal: bool = True
    #: eligibility traces are reset by a loss of vision (else they decay through it) (ours)
    trace_reset_on_loss: bool = True
    search: str = 'random'             #: see SEARCHES                             (V-A, ours)
    policy: str = 'learning'           #: see POLICIES                             (ours)
    freeze_after: int = 0              #: trials learned before a 'frozen' policy freezes

    def __post_init__(self) -> None:
        for name, (lo, hi) in RANGES.items():
            if name == 'rbf_sigma':
                continue
            check = _integer if isinstance(lo, int) and not isinstance(lo, float) else _real
            check(name, getattr(self, name), lo, hi)
        for name, choices in CHOICES.items():
            _choice(name, getattr(self, name), choices)
        for name in ('use_macros', 'loss_terminal', 'trace_reset_on_loss'):
            _boolean(name, getattr(self, name))
        centres = self.rbf_centres
        if not (isinstance(centres, tuple) and 1 <= len(centres) <= 1000 and all(
                isinstance(c, tuple) and len(c) == 2 for c in centres)):
            raise ValueError('rbf_centres must be a tuple of 1 to 1000 (angle, size) pairs '
                             f'in [0, 1], got {centres!r}')
        for i, (a, s) in enumerate(centres):
            _real(f'rbf_centres[{i}].angle', a, 0.0, 1.0)
            _real(f'rbf_centres[{i}].size', s, 0.0, 1.0)
        lo, hi = RANGES['rbf_sigma']
        if isinstance(self.rbf_sigma, tuple):
            if len(self.rbf_sigma) != len(centres):
                raise ValueError(f'rbf_sigma must be one number or {len(centres)} numbers '
                                 f'(one per centre) in [{lo}, {hi}], got {self.rbf_sigma!r}')
            for i, sigma in enumerate(self.rbf_sigma):
                _real(f'rbf_sigma[{i}]', sigma, lo, hi)
        else:
            _real('rbf_sigma', self.rbf_sigma, lo, hi)

    @property
    def n_actions(self) -> int:
        """Selectable actions: 9 primitives, plus the 3 options with macros."""
        return N_PRIMITIVES + N_OPTIONS if self.use_macros else N_PRIMITIVES

    @property
    def n_features(self) -> int:
        """Length of the feature vector: one block of RBFs per state type."""
        return len(STATE_TYPES) * len(self.rbf_centres)

    @property
    def n_visit_types(self) -> int:
        """Grids of visit counts of eq (7): one per state type, or one shared."""
        return len(STATE_TYPES) if self.beta_grid == 'per_type' else 1

    @property
    def rbf_sigmas(self) -> tuple[float, ...]:
        """sigma_i of eq (2), one per centre of a block."""
        if isinstance(self.rbf_sigma, tuple):
            return tuple(float(s) for s in self.rbf_sigma)
        return (float(self.rbf_sigma),) * len(self.rbf_centres)

    def shape(self) -> tuple:
        """What the arrays of a learner depend on: learners of one bank must agree on it."""
        return (self.n_features, self.n_actions, self.n_visit_types, self.k_beta)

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
