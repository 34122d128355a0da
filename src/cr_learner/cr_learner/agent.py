"""One learning agent of the mating task: gradient-descent Sarsa(lambda) with options.

Read beside section IV of the paper. One call of :meth:`Agent.step` is one 200 ms control step:
it learns from the previous transition and returns the :class:`Decision` for this step.

Per visible step, with theta_t the weights at the start of the step and s' the new state:

1. phi(s') by eq (2) and Q_t(s', .) by eq (1), for all selectable actions;
2. beta by eq (7) from the visits n(s') to the state's cell (counted before this visit);
3. the primitive a' to execute: the running option's policy, or -- if no option runs or the
   running one ends in s' -- a new choice by eq (6) over all selectable actions (the 9
   primitives, plus the 3 options with macros); a chosen option executes its first primitive
   at once;
4. the Sarsa update of the previous primitive transition (s, a) -> s', eqs (4) and (3);
5. if an option ended in s', its SMDP update, eqs (8) and (3);
6. the traces, eq (5): decay, then the gradient of Q(s', a') for the primitive a' executed now.

Design decisions where the paper is not explicit (documented here once):

* Primitive values learn from the stream of *executed* primitives, whoever chose them ("during
  the time a macro action is executed, the action value functions of the primitive actions are
  updated, in the usual way, each time step according to equation 3"). So the Sarsa target of
  eq (4) always bootstraps on Q(s', a') of the primitive a' executed at s' -- inside an option
  that is the option's next primitive; at an option boundary it is the primitive executed
  next: the new choice if that is a primitive, or the first primitive of a newly chosen option.
  An option's own value never enters a primitive's target.
* Eligibility traces (eq 5) are non-zero in primitive columns only and follow that stream;
  an option starting or ending neither resets nor decays them beyond the usual gamma*lambda
  per step. They are reset on the terminal transitions (vision loss, mating) and at
  :meth:`Agent.begin_trial`.
* An option's value is updated only when it ends, by eq (8) with the trace of eq (3) taken as
  the gradient of Q(s_t, o) alone: theta(., o) += alpha * delta * phi(s_t). No trace carries
  option credit across options, and the option's delta never touches primitive columns.
  R = sum_{i=1..T} gamma^(i-1) r_(t+i) over the T primitives it ran; the bootstrap is
  gamma^T max over all selectable actions at the end state s_(t+T) (NOTES.md item 5), or 0
  when the option ends in a terminal transition (a loss of vision or a mating).
* Every Q in one step (targets, selection, telemetry) uses theta_t, as in standard Sarsa where
  the next action is chosen before the update; the updates of one step touch disjoint
  columns (primitives by eq 4, the ended option by eq 8), so their order does not matter.
* Rewards (sections III, V-A): +1 for the transition ending in a mating (:meth:`Agent.mated`),
  -1 for the transition into a loss of all visual information, 0 otherwise. Both are terminal
  updates: delta = r - Q(s, a). While blind nothing is learned and the hand-coded search turns
  in one direction (rotate left or right, drawn with the agent's Generator when the search
  starts) until something is seen; the next visible step starts afresh (no transition to learn
  from, traces zero).
* The sender's action 0 is a mating attempt only when the face is seen and the angle is within
  [-pi/4, pi/4] (section III); otherwise it acts as stop. The receiver's action 0 is stop.

Determinism: the only randomness is the agent's own Generator (``make_rng(seed, stream)``):
one draw per Boltzmann choice, one per search start. Same seed and observations give the same
decisions and weights, bit for bit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from cr_common.observation import Feature, VisualState, normalized_angle

from .actions import N_PRIMITIVES, ROTATE_LEFT, ROTATE_RIGHT, STOP_OR_SEND
from .config import STATE_TYPES, LearnerConfig
from .options import Option, make_options
from .policy import VisitCounts, beta_schedule, boltzmann_select
from .rbf import RBFLayout
from cr_common.seeding import RECEIVER_STREAM, SENDER_STREAM, make_rng

_NAN = math.nan
# The ufuncs of the per-step updates, called with a positional ``out`` (cheaper than ``out=``).
_multiply, _add = np.multiply, np.add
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


class Agent:
    """Sarsa(lambda) learner over normalized RBFs with Boltzmann selection and options."""

    def __init__(self, config: LearnerConfig, seed: int, stream: Optional[int] = None) -> None:
        """``stream`` defaults to the role's stream (seeding.SENDER_STREAM / RECEIVER_STREAM)."""
        if not isinstance(config, LearnerConfig):
            raise TypeError(f'config must be a LearnerConfig, got {type(config).__name__}')
        if stream is None:
            stream = SENDER_STREAM if config.role == 'sender' else RECEIVER_STREAM
        self._config = config
        self.seed = int(seed)
        self.stream = int(stream)
        self._rng = make_rng(self.seed, self.stream)
        self._rbf = RBFLayout(config.rbf_centres, config.rbf_sigmas)
        self._options: tuple[Option, ...] = make_options(config) if config.use_macros else ()
        self._visits = VisitCounts(len(STATE_TYPES), config.k_beta)
        self._face_block = STATE_TYPES.index('FACE')
        self._led_block = STATE_TYPES.index('LED')

        n, n_blocks = self._rbf.n_centres, len(STATE_TYPES)
        self._theta = np.zeros((self._rbf.n_features, config.n_actions))   # theta(i, a), eq (1)
        # e(i, a) of eq (5), the shape of theta; only primitive columns ever become non-zero
        # (an option's update uses its own gradient, see above), so eq (3) is one contiguous
        # operation on the whole matrix.
        self._traces = np.zeros_like(self._theta)
        # Views into theta and e, made once; both arrays are only ever changed in place.
        self._theta_blocks = tuple(self._theta[b * n:(b + 1) * n] for b in range(n_blocks))
        self._theta_columns = tuple(tuple(block[:, a] for a in range(config.n_actions))
                                    for block in self._theta_blocks)
        self._trace_columns = tuple(tuple(self._traces[b * n:(b + 1) * n, a]
                                          for a in range(N_PRIMITIVES)) for b in range(n_blocks))
        self._scratch = np.empty_like(self._traces)
        self._option_scratch = np.empty(n)
        # Scalars of the in-place updates as 0-d arrays: a ufunc is cheaper with an array
        # operand than with a Python float, and the products are the same IEEE products.
        self._step_size = np.zeros(())                         # alpha * delta of eq (3)
        self._decay = np.full((), float(config.gamma) * float(config.lam))   # gamma lambda, eq (5)

        self._alpha = float(config.alpha)
        self._gamma = float(config.gamma)
        self._c_beta = float(config.c_beta)
        self._beta_max = float(config.beta_max)
        self._sender = config.role == 'sender'
        self._send_lo = normalized_angle(-config.send_angle_limit)   # 0.25 for pi/4
        self._send_hi = normalized_angle(config.send_angle_limit)    # 0.75
        self._blind_q = (_NAN,) * config.n_actions

        self.n_steps = 0            #: calls of step() that were accepted
        self.n_learning_steps = 0   #: of which visible (learning time)
        self.n_trials = 0           #: calls of begin_trial()
        self._search_action = -1
        self._clear_episode()

    # ----------------------------------------------------------------- public API
    @property
    def config(self) -> LearnerConfig:
        return self._config

    @property
    def theta(self) -> np.ndarray:
        """The weight matrix theta of eq (1), shape (n_features, n_actions); live, not a copy."""
        return self._theta

    @property
    def traces(self) -> np.ndarray:
        """Eligibility traces of eq (5), the shape of theta; option columns stay 0."""
        return self._traces

    @property
    def visit_counts(self) -> np.ndarray:
        """n(s) of eq (7): a copy, shape (2, k_beta, k_beta) indexed [state type, angle, size]."""
        return self._visits.array

    @property
    def rng(self) -> np.random.Generator:
        return self._rng

    @property
    def option_in_progress(self) -> int:
        """Index (9..11) of the running option, or -1."""
        return -1 if self._option is None else self._option.index

    @property
    def searching(self) -> bool:
        return self._searching

    def begin_trial(self) -> None:
        """Start a trial: traces, option and previous step reset; weights and n(s) kept."""
        self.n_trials += 1
        self._clear_episode()

    def mated(self) -> None:
        """The last decision led to a mating: reward +1, terminal update, traces reset."""
        if self._prev_action >= 0:
            self._terminal_update(1.0)
        else:
            self._clear_episode()

    def step(self, state: VisualState) -> Decision:
        """One 200 ms control step: learn from the previous transition, then decide.

        A visible state with an angle or size that is not a finite number in [0, 1] is
        refused with ValueError before anything changes.
        """
        feature = state.feature
        if feature == _FACE or feature == _LED:
            try:
                angle = float(state.angle)
                size = float(state.size)
            except (TypeError, ValueError):
                raise ValueError(f'angle and size of a visible state must be numbers, got '
                                 f'{state.angle!r}, {state.size!r}') from None
            if not (0.0 <= angle <= 1.0 and 0.0 <= size <= 1.0):   # also refuses NaN
                raise ValueError(f'angle and size of a visible state must be finite and in '
                                 f'[0, 1], got angle={angle!r}, size={size!r}')
            block = self._face_block if feature == _FACE else self._led_block
            return self._learning_step(block, angle, size)
        if feature == _NONE:
            return self._blind_step()
        raise ValueError(f'unknown state type {feature!r}; expected one of {list(Feature)}')

    # ----------------------------------------------------------------- the learning step
    def _learning_step(self, block: int, angle: float, size: float) -> Decision:
        self.n_steps += 1
        self.n_learning_steps += 1
        self._searching = False
        gamma = self._gamma

        phi = self._rbf.features(angle, size)                      # eq (2), the seen block
        q = phi.dot(self._theta_blocks[block]).tolist()            # eq (1): Q_t(s', .)
        beta = beta_schedule(self._visits.visit(block, angle, size),   # eq (7)
                             self._c_beta, self._beta_max)

        # The previous primitive's value Q_t(s, a), before any update of this step.
        a_prev = self._prev_action
        if a_prev >= 0:
            q_prev = self._prev_phi.dot(self._theta_columns[self._prev_block][a_prev])

        # Does the running option end in s'? (never before its first step; timeout or
        # termination condition). Then its SMDP update, eq (8), with Q_t(s', .).
        option = self._option
        option_td = _NAN
        if option is not None:
            # (r = 0 on this transition, s' is not terminal: R of eq (8) is unchanged)
            if option.ends(self._option_steps, angle, size):
                option_td = self._end_option(self._option_discount * gamma * max(q))
                option = None

        # The primitive a' executed now: the option's, or a new choice by eq (6).
        if option is None:
            chosen = boltzmann_select(q, beta, self._rng.random())   # eq (6)
            if chosen >= N_PRIMITIVES:
                option = self._start_option(chosen, block, angle, size, phi)
                action = option.policy(angle, size)
            else:
                action = chosen
        else:
            action = option.policy(angle, size)
            self._option_steps += 1
            self._option_discount *= gamma      # gamma^(i-1) for the reward of the i-th step

        td = _NAN
        traces = self._traces
        if a_prev >= 0:
            td = 0.0 + gamma * q[action] - float(q_prev)            # eq. (4), r_(t+1) = 0
            step_size, scratch = self._step_size, self._scratch
            step_size[()] = self._alpha * td
            _multiply(traces, step_size, scratch)
            _add(self._theta, scratch, self._theta)                 # eq. (3): theta += alpha delta e
        _multiply(traces, self._decay, traces)                      # eq. (5): gamma lambda e
        column = self._trace_columns[block][action]
        _add(column, phi, column)                                   # eq. (5): + grad Q(s', a')

        self._prev_block = block
        self._prev_phi = phi
        self._prev_action = action
        self._prev_angle = angle
        self._prev_size = size
        attempt = (action == STOP_OR_SEND and self._sender and block == self._face_block
                   and self._send_lo <= angle <= self._send_hi)
        return _decision(action, -1 if option is None else option.index, False, True, attempt,
                         beta, tuple(q), td, 0.0, option_td)

    def _start_option(self, index: int, block: int, angle: float, size: float,
                      phi: np.ndarray) -> Option:
        option = self._options[index - N_PRIMITIVES]
        if not option.can_start(angle, size):        # initiation set I: always, here
            raise AssertionError(f'{option.name} selected outside its initiation set')
        self._option = option
        self._option_steps = 1          # its first primitive is executed at once
        self._option_return = 0.0       # R of eq (8)
        self._option_discount = 1.0     # gamma^(i-1) for the reward of step i
        self._option_block, self._option_phi = block, phi
        self._option_angle, self._option_size = angle, size
        return option

    def _end_option(self, bootstrap: float) -> float:
        """SMDP update of the running option; ``bootstrap`` is gamma^T max Q, or 0 if terminal."""
        column = self._theta_columns[self._option_block][self._option.index]
        phi, step_size, scratch = self._option_phi, self._step_size, self._option_scratch
        q_start = float(phi.dot(column))                            # Q_t(s_t, o)
        td = self._option_return + bootstrap - q_start              # eq. (8)
        step_size[()] = self._alpha * td
        _multiply(phi, step_size, scratch)
        _add(column, scratch, column)                               # eq. (3), e = grad Q(s_t, o)
        self._option = None
        return td

    # ----------------------------------------------------------------- terminal transitions
    def _terminal_update(self, reward: float) -> tuple[float, float]:
        """Reward ``reward`` for the last decision, ending the episode: Q(terminal) = 0."""
        q_prev = float(self._prev_phi.dot(self._theta_columns[self._prev_block][self._prev_action]))
        td = reward - q_prev                                        # eq. (4) at a terminal
        self._step_size[()] = self._alpha * td
        _multiply(self._traces, self._step_size, self._scratch)
        _add(self._theta, self._scratch, self._theta)               # eq. (3)
        option_td = _NAN
        if self._option is not None:
            self._option_return += self._option_discount * reward
            option_td = self._end_option(0.0)
        self._clear_episode()
        return td, option_td

    def _blind_step(self) -> Decision:
        """No visual information: -1 for the last transition if it was learned, then search."""
        self.n_steps += 1
        td = option_td = _NAN
        reward = 0.0
        if self._prev_action >= 0:
            reward = -1.0
            td, option_td = self._terminal_update(reward)
        if not self._searching:
            self._searching = True
            self._search_action = ROTATE_LEFT if self._rng.random() < 0.5 else ROTATE_RIGHT
        return _decision(self._search_action, -1, True, False, False, _NAN, self._blind_q,
                         td, reward, option_td)

    def _clear_episode(self) -> None:
        self._traces.fill(0.0)
        self._option: Optional[Option] = None
        self._option_steps = 0
        self._option_return = 0.0
        self._option_discount = 1.0
        self._option_block, self._option_phi = -1, None
        self._option_angle = self._option_size = _NAN
        self._prev_block, self._prev_phi, self._prev_action = -1, None, -1
        self._prev_angle = self._prev_size = _NAN
        self._searching = False

    # ----------------------------------------------------------------- state for checkpoints
    def get_state(self) -> dict[str, Any]:
        """The whole mutable state: arrays (copies) and plain JSON-able scalars."""
        option = None
        if self._option is not None:
            option = {'index': self._option.index, 'steps': self._option_steps,
                      'return': self._option_return, 'discount': self._option_discount,
                      'block': self._option_block, 'angle': self._option_angle,
                      'size': self._option_size}
        previous = None
        if self._prev_action >= 0:
            previous = {'block': self._prev_block, 'action': self._prev_action,
                        'angle': self._prev_angle, 'size': self._prev_size}
        return {
            'theta': self._theta.copy(), 'traces': self._traces.copy(),
            'visits': self._visits.array, 'rng': self._rng.bit_generator.state,
            'option': option, 'previous': previous, 'searching': self._searching,
            'search_action': self._search_action, 'n_steps': self.n_steps,
            'n_learning_steps': self.n_learning_steps, 'n_trials': self.n_trials,
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Install a state from :meth:`get_state`; ValueError (nothing changed) if it does not fit."""
        n_blocks = len(STATE_TYPES)

        def array(name: str, shape: tuple[int, ...]) -> np.ndarray:
            value = np.asarray(state[name])
            if value.shape != shape or value.dtype != np.float64 or not np.isfinite(value).all():
                raise ValueError(f'{name} must be finite float64 of shape {shape}, '
                                 f'got {value.dtype} {value.shape}')
            return value

        def integer(name: str, value: Any, lo: int, hi: int) -> int:
            if not (isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi):
                raise ValueError(f'{name} must be an integer in [{lo}, {hi}], got {value!r}')
            return value

        def unit(name: str, value: Any) -> float:
            if not (isinstance(value, float) and 0.0 <= value <= 1.0):
                raise ValueError(f'{name} must be a float in [0, 1], got {value!r}')
            return value

        try:
            theta = array('theta', self._theta.shape)
            traces = array('traces', self._traces.shape)
            visits = VisitCounts(n_blocks, self._config.k_beta)
            visits.array = state['visits']
            rng_state = state['rng']
            probe = type(self._rng.bit_generator)()
            probe.state = rng_state                    # validates the bit generator's state
            option, previous = state['option'], state['previous']
            if option is not None:
                integer('option.index', option['index'], N_PRIMITIVES, self._config.n_actions - 1)
                integer('option.steps', option['steps'], 1, self._config.option_timeout)
                integer('option.block', option['block'], 0, n_blocks - 1)
                unit('option.angle', option['angle'])
                unit('option.size', option['size'])
                for key in ('return', 'discount'):
                    if not (isinstance(option[key], float) and math.isfinite(option[key])):
                        raise ValueError(f'option.{key} must be a finite float')
            if previous is not None:
                integer('previous.block', previous['block'], 0, n_blocks - 1)
                integer('previous.action', previous['action'], 0, N_PRIMITIVES - 1)
                unit('previous.angle', previous['angle'])
                unit('previous.size', previous['size'])
            if not isinstance(state['searching'], bool):
                raise ValueError('searching must be a bool')
            search_action = integer('search_action', state['search_action'], -1, N_PRIMITIVES - 1)
            counters = {k: integer(k, state[k], 0, 2 ** 63 - 1)
                        for k in ('n_steps', 'n_learning_steps', 'n_trials')}
        except (KeyError, TypeError) as exc:
            raise ValueError(f'incomplete or malformed agent state: {exc!r}') from None

        # Everything checked: install.
        self._theta[...] = theta
        self._visits = visits
        self._rng.bit_generator.state = rng_state
        self._clear_episode()
        self._traces[...] = traces
        if option is not None:
            self._option = self._options[option['index'] - N_PRIMITIVES]
            self._option_steps = option['steps']
            self._option_return = option['return']
            self._option_discount = option['discount']
            self._option_block = option['block']
            self._option_angle, self._option_size = option['angle'], option['size']
            self._option_phi = self._rbf.features(option['angle'], option['size'])
        if previous is not None:
            self._prev_block, self._prev_action = previous['block'], previous['action']
            self._prev_angle, self._prev_size = previous['angle'], previous['size']
            self._prev_phi = self._rbf.features(previous['angle'], previous['size'])
        self._searching = state['searching']
        self._search_action = search_action
        self.n_steps = counters['n_steps']
        self.n_learning_steps = counters['n_learning_steps']
        self.n_trials = counters['n_trials']
