"""One learning agent of the mating task: a bank of one learner (``cr_learner.sarsa``).

The learner node and the tests use this view; the batch engine steps banks of thousands with
the same compiled kernels. One call of :meth:`Agent.step` is one 200 ms control step: it
refuses an invalid state before anything changes, runs :func:`cr_learner.sarsa.learner_step`
and returns the :class:`Decision`.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

from cr_common.observation import Feature, NOTHING_SEEN, VisualState
from cr_common.robots import N_PRIMITIVES, ROLES
import numpy as np

from .config import LearnerConfig
from .rbf import rbf_features
from .sarsa import (FACE_BINS, learner_begin_trial, learner_mated, learner_step, LearnerBank,
                    PHI_OPTION, PHI_PREV, STATE_DTYPE)

_NAN = math.nan
_NONE, _LED, _FACE = int(Feature.NONE), int(Feature.LED), int(Feature.FACE)


@dataclass(frozen=True)
class Decision:
    """The decision of one control step, as plain data (telemetry)."""

    action: int               #: primitive 0..8 to execute now
    option: int               #: the option producing ``action`` (9..11), or -1
    searching: bool           #: the hand-coded search runs (nothing seen)
    learning: bool            #: this step counts as learning time (= not searching)
    attempt: bool             #: the sender's mating attempt (action 0, face, angle in range)
    beta: float               #: inverse temperature of eq (7) at this state (NaN when blind)
    q_values: tuple[float, ...]  #: Q_t(s, a) of every selectable action (NaN when blind)
    td_error: float           #: delta of the primitive update at this step (NaN if none)
    reward: float             #: the reward learned from at this step (0.0 or -1.0)
    option_td_error: float = _NAN  #: delta of eq (8) if an option ended here, else NaN


_new_object = object.__new__


def _decision(action: int, option: int, searching: bool, learning: bool, attempt: bool,
              beta: float, q_values: tuple[float, ...], td_error: float, reward: float,
              option_td_error: float) -> Decision:
    """Decision(...) without the frozen dataclass's ten object.__setattr__ calls.

    The result is an ordinary Decision (equality, repr, no attribute assignment); this costs
    about 40 % of the constructor, which matters once per control step.
    """
    decision = _new_object(Decision)
    decision.__dict__.update({
        'action': action, 'option': option, 'searching': searching, 'learning': learning,
        'attempt': attempt, 'beta': beta, 'q_values': q_values, 'td_error': td_error,
        'reward': reward, 'option_td_error': option_td_error})
    return decision


#: Scalar fields of a learner's record that a checkpoint holds (every field but the books of
#: Fig 4, which it holds as a nested list).
_SCALARS = tuple(name for name in STATE_DTYPE.names if name != 'trial_face')


class Agent:
    """Sarsa(lambda) learner over normalized RBFs with Boltzmann selection and options.

    Its random draws are addressed by ``(seed, experiment, robot)``; the robot index is the
    role's (0 sender, 1 receiver).
    """

    def __init__(self, config: LearnerConfig, seed: int, experiment: int = 0) -> None:
        if not isinstance(config, LearnerConfig):
            raise TypeError(f'config must be a LearnerConfig, got {type(config).__name__}')
        self._config = config
        self.seed = int(seed)
        self.experiment = int(experiment)
        self.robot = ROLES.index(config.role)
        self.bank = LearnerBank([config], [self.seed], [self.experiment], [self.robot])
        (self._S, self._P, self._theta, self._traces, self._visits, self._phis, self._q,
         self._rbf) = self.bank.arrays()
        self._record = self._S[0:1]
        self._n_actions = config.n_actions

    # ----------------------------------------------------------------- public API
    @property
    def config(self) -> LearnerConfig:
        return self._config

    @property
    def theta(self) -> np.ndarray:
        """The weight matrix theta of eq (1), shape (n_features, n_actions); live, not a copy."""
        return self._theta[0]

    @property
    def traces(self) -> np.ndarray:
        """Eligibility traces of eq (5), shape (n_features, 9): the primitive columns."""
        return self._traces[0]

    @property
    def visit_counts(self) -> np.ndarray:
        """n(s) of eq (7): a copy, shape (grids, k_beta, k_beta) indexed [type, angle, size]."""
        return self._visits[0].copy()

    @property
    def record(self) -> np.void:
        """The learner's record, a ``cr_learner.sarsa.STATE_DTYPE``: books, counters, decision."""
        return self._S[0]

    @property
    def option_in_progress(self) -> int:
        """Index (9..11) of the running option, or -1."""
        return int(self._S[0]['option'])

    @property
    def searching(self) -> bool:
        return bool(self._S[0]['searching'])

    @property
    def n_steps(self) -> int:
        return int(self._S[0]['n_steps'])

    @property
    def n_learning_steps(self) -> int:
        return int(self._S[0]['n_learning_steps'])

    @property
    def n_trials(self) -> int:
        return int(self._S[0]['n_trials'])

    def books(self) -> dict:
        """The trial's books so far: reward, losses, learning and search steps, attempts,
        and the (5, 5) face-visible state cells of Fig 4 [angle bin, size bin].
        """
        s = self._S[0]
        return {'reward': float(s['trial_reward']), 'losses': int(s['trial_losses']),
                'learning_steps': int(s['trial_learning_steps']),
                'search_steps': int(s['trial_search_steps']),
                'attempts': int(s['trial_attempts']),
                'face': np.array(s['trial_face'], dtype=np.int64)}

    def begin_trial(self) -> None:
        """Start a trial: traces, option and previous step reset; weights and n(s) kept."""
        learner_begin_trial(self._S, self._traces, 0)

    def mated(self) -> None:
        """The last decision led to a mating: reward +1, terminal update, traces reset."""
        learner_mated(self._S, self._P, self._theta, self._traces, self._phis, 0)

    def step(self, state: VisualState) -> Decision:
        """One 200 ms control step: learn from the previous transition, then decide.

        A visible state with an angle or size that is not a finite number in [0, 1] is
        refused with ValueError before anything changes.
        """
        feature = state[0]
        if feature == _FACE or feature == _LED:
            try:
                angle = float(state[1])
                size = float(state[2])
            except (TypeError, ValueError):
                raise ValueError(f'angle and size of a visible state must be numbers, got '
                                 f'{state[1]!r}, {state[2]!r}') from None
            if not (0.0 <= angle <= 1.0 and 0.0 <= size <= 1.0):   # also refuses NaN
                raise ValueError(f'angle and size of a visible state must be finite and in '
                                 f'[0, 1], got angle={angle!r}, size={size!r}')
            learner_step(self._S, self._P, self._theta, self._traces, self._visits, self._phis,
                         self._q, self._rbf, 0, int(feature), angle, size)
        elif feature == _NONE:
            learner_step(self._S, self._P, self._theta, self._traces, self._visits, self._phis,
                         self._q, self._rbf, 0, _NONE, _NAN, _NAN)
        else:
            raise ValueError(f'unknown state type {feature!r}; expected one of {list(Feature)}')
        s = self._record[0]
        searching = bool(s['searching'])
        return _decision(int(s['action']), int(s['option']), searching, not searching,
                         bool(s['attempt']), float(s['beta']), tuple(self._q[0].tolist()),
                         float(s['td_error']), float(s['reward']), float(s['option_td_error']))

    # ----------------------------------------------------------------- state for checkpoints
    def get_state(self) -> dict[str, Any]:
        """The whole mutable state: arrays (copies) and plain JSON-able values (NaN as None)."""
        s = self._S[0]
        record = {}
        for name in _SCALARS:
            value = s[name].item()
            record[name] = None if isinstance(value, float) and math.isnan(value) else value
        record['trial_face'] = s['trial_face'].tolist()
        return {'theta': self._theta[0].copy(), 'traces': self._traces[0].copy(),
                'visits': self._visits[0].copy(), 'record': record}

    def set_state(self, state: dict[str, Any]) -> None:
        """Install a state from :meth:`get_state`; ValueError (nothing changed) if it does not
        fit.
        """
        def array(name: str, like: np.ndarray) -> np.ndarray:
            value = np.asarray(state[name])
            if value.shape != like.shape or value.dtype != like.dtype or (
                    value.dtype.kind == 'f' and not np.isfinite(value).all()) or (
                    value.dtype.kind == 'i' and (value < 0).any()):
                raise ValueError(f'{name} must be {like.dtype} of shape {like.shape} '
                                 f'(finite, counts >= 0), got {value.dtype} {value.shape}')
            return value

        try:
            theta = array('theta', self._theta[0])
            traces = array('traces', self._traces[0])
            visits = array('visits', self._visits[0])
            record = state['record']
            if set(record) != set(STATE_DTYPE.names):
                raise ValueError(f'record fields {sorted(record)} differ from '
                                 f'{sorted(STATE_DTYPE.names)}')
            new = np.zeros(1, dtype=STATE_DTYPE)
            for name in STATE_DTYPE.names:
                new[0][name] = _NAN if record[name] is None else record[name]
            _check_record(new[0], self._config)
        except (KeyError, TypeError, OverflowError) as exc:
            raise ValueError(f'incomplete or malformed agent state: {exc!r}') from None

        # Everything checked: install, and recompute phi(s) and phi(s_t) from their states.
        self._theta[0] = theta
        self._traces[0] = traces
        self._visits[0] = visits
        self._S[0] = new[0]
        s = self._S[0]
        for row, angle, size in ((PHI_PREV, s['prev_angle'], s['prev_size']),
                                 (PHI_OPTION, s['option_angle'], s['option_size'])):
            if math.isfinite(angle):
                rbf_features(float(angle), float(size), self._rbf[0], self._phis[0, row])


def _check_record(s: np.void, config: LearnerConfig) -> None:
    """Raise ValueError unless a learner record is consistent with ``config``."""
    n_actions = config.n_actions
    n_blocks = config.n_features // len(config.rbf_centres)

    def integer(name, lo, hi):
        if not lo <= int(s[name]) <= hi:
            raise ValueError(f'{name} must be in [{lo}, {hi}], got {s[name]!r}')

    def unit_or_nan(name):
        v = float(s[name])
        if not (math.isnan(v) or 0.0 <= v <= 1.0):
            raise ValueError(f'{name} must be NaN or in [0, 1], got {v!r}')

    integer('prev_action', -1, N_PRIMITIVES - 1)
    integer('prev_block', -1, n_blocks - 1)
    integer('option', -1, n_actions - 1)
    if 0 <= int(s['option']) < N_PRIMITIVES:
        raise ValueError(f'option must be -1 or an option index, got {s["option"]!r}')
    integer('option_steps', 0, config.option_timeout)
    integer('option_block', -1, n_blocks - 1)
    integer('search_action', -1, N_PRIMITIVES - 1)
    integer('action', -1, N_PRIMITIVES - 1)
    for name in ('n_steps', 'n_learning_steps', 'n_trials', 'n_choices', 'n_searches',
                 'trial_losses', 'trial_learning_steps', 'trial_search_steps',
                 'trial_attempts'):
        integer(name, 0, 2 ** 62)
    for name in ('prev_angle', 'prev_size', 'option_angle', 'option_size', 'last_seen_angle'):
        unit_or_nan(name)
    if (int(s['prev_action']) >= 0) != math.isfinite(float(s['prev_angle'])):
        raise ValueError('prev_angle must be set exactly when a transition is pending')
    if (int(s['option']) >= 0) != math.isfinite(float(s['option_angle'])):
        raise ValueError('option_angle must be set exactly when an option runs')
    for name in ('pending_return', 'pending_discount', 'option_return', 'option_discount',
                 'trial_reward'):
        if not math.isfinite(float(s[name])):
            raise ValueError(f'{name} must be finite, got {s[name]!r}')
    if (np.asarray(s['trial_face']) < 0).any() or np.asarray(s['trial_face']).shape != (
            FACE_BINS, FACE_BINS):
        raise ValueError('trial_face must be (5, 5) counts >= 0')


def warm_up(config: LearnerConfig) -> None:
    """Decisions, a mating and a new trial of a throwaway agent of ``config``, once.

    The first decision of an agent would otherwise wait for numba to load every kernel it
    uses from its cache (0.3 s in a node: its first decisions late by that much). The agent
    that learns is not touched: its draws are its own, addressed by its seed.
    """
    agent = Agent(config, 0)
    agent.begin_trial()
    seen = (NOTHING_SEEN, VisualState(Feature.FACE, 0.5, 0.5),
            VisualState(Feature.LED, 0.3, 0.8))
    for k in range(12):
        agent.step(seen[k % 3])
    agent.mated()
    agent.begin_trial()
    agent.step(seen[1])
