"""Gradient-descent Sarsa(lambda) with options, for N learners at once (paper section IV).

Read beside section IV of the paper. A *bank* holds N learners as arrays: one record per
learner (:data:`STATE_DTYPE`: the transition in progress, the option in progress, the search,
counters, the last decision and the trial's books), one parameter record per learner
(:data:`PARAMS_DTYPE`), and dense arrays ``theta`` (N, F, A), ``traces`` (N, F, 9), ``visits``
(N, B, k, k), ``phis`` (N, 3, C), ``q`` (N, A) and ``rbf`` (N, C, 3). The batch engine steps
thousands of learners in one compiled loop; the learner node is a bank of one (N = 1,
``cr_learner.agent.Agent``). There is no other copy of these equations.

One call of :func:`learner_step` is one 200 ms control step of learner ``n``: it learns from
the previous transition and decides. Per visible step, with theta_t the weights at the start
of the step and s' the new state:

1. phi(s') by eq (2) and Q_t(s', .) by eq (1), for all selectable actions;
2. beta by eq (7) from the visits n(s') to the state's cell (counted before this visit);
3. if the running option ends in s' (timeout or termination), its SMDP update, eq (8);
4. the primitive a' to execute: the running option's policy, or a new choice by eq (6) over
   all selectable actions (the 9 primitives, plus the 3 options with macros); a chosen option
   executes its first primitive at once;
5. the Sarsa update of the previous primitive transition (s, a) -> s', eqs (4) and (3);
6. the traces, eq (5): decay, then the gradient of Q(s', a') for the primitive a' executed.

Design decisions where the paper is not explicit (documented here once):

* Primitive values learn from the stream of *executed* primitives, whoever chose them ("during
  the time a macro action is executed, the action value functions of the primitive actions are
  updated, in the usual way, each time step according to equation 3"). The Sarsa target of
  eq (4) bootstraps on Q(s', a') of the primitive a' executed at s' -- inside an option the
  option's next primitive; at an option boundary the primitive executed next. An option's own
  value never enters a primitive's target.
* Eligibility traces (eq 5) live in primitive columns only (shape (F, 9)) and follow that
  stream; an option starting or ending neither resets nor decays them beyond the usual
  gamma * lambda per step.
* An option's value is updated only when it ends, by eq (8) with the trace taken as the
  gradient of Q(s_t, o) alone: theta(., o) += alpha * delta * phi(s_t). R = sum_{i=1..T}
  gamma^(i-1) r_(t+i) over the T primitives it ran; the bootstrap is gamma^T max over all
  selectable actions at the end state s_(t+T), or 0 when it ends in a terminal transition
  (a loss of vision or a mating). An option always ends at a loss of vision (its policy needs
  a target).
* Every Q in one step (targets, selection, telemetry) uses theta_t, as in Sarsa where the
  next action is chosen before the update; the updates of one step touch disjoint columns
  (primitives by eq 4, the ended option by eq 8), so their order does not matter.
* Rewards (sections III, V-A): +1 for the transition that ends in a mating
  (:func:`learner_mated`), ``loss_reward`` (-1) for the transition into a loss of all visual
  information, 0 otherwise. With ``loss_reward_mode = 'per_search_step'`` every further step of
  the search that follows a loss gives ``loss_reward`` again. With ``loss_terminal`` (the
  default) a loss ends the episode: delta = r - Q(s, a), and the search that follows learns
  nothing; the next visible step starts afresh. Without it the search is part of one long
  transition of T steps: when vision returns, delta = R + gamma^T Q(s', a') - Q(s, a), and the
  traces decay by gamma^T lambda (the SMDP form of eq 5). ``trace_reset_on_loss`` (default)
  resets the traces at a loss (to the pending pair's gradient alone when the loss is not
  terminal); without it they keep decaying. While blind the hand-coded search turns in one
  direction (rotate left or right, random per search, or toward the side the partner was last
  seen on) until something is seen.
* The sender's action 0 is a mating attempt only by :func:`cr_learner.actions.is_sending_attempt`
  (the face seen, the angle within [-pi/4, pi/4]); otherwise it acts as stop. The receiver's
  action 0 is stop.
* Policies other than learning: a ``frozen`` learner learns for ``freeze_after`` trials, then
  changes neither weights nor visit counts (its softmax keeps its beta); a ``random`` one
  executes a uniformly random primitive every visible step and learns nothing.
* Books (the trial's reward, losses, learning steps, search steps, attempts and face-visible
  state cells of Fig 4) are kept by the learner itself, from its own decisions.

Determinism: every random number is a counter-based draw of ``cr_common.seeding`` addressed by
the learner's (seed, experiment, robot) and a counter of its own: the i-th Boltzmann choice is
draw (SOFTMAX, i), the i-th search direction draw (SEARCH, i). Same observations, same
decisions and weights, bit for bit, alone or in a bank of any size.
"""
from __future__ import annotations

import math
from typing import Sequence

from cr_common.jit import jit
from cr_common.observation import Feature
from cr_common.robots import N_PRIMITIVES
from cr_common.seeding import SEARCH, SOFTMAX, uniform
import numpy as np

from .actions import is_sending_attempt, ROTATE_LEFT, ROTATE_RIGHT
from .config import LearnerConfig, POLICIES, STATE_TYPES
from .options import can_start, option_ends, option_policy
from .policy import beta_schedule, boltzmann_select, visit_cell
from .rbf import q_value, q_values, rbf_features, rbf_table

NONE, LED, FACE = int(Feature.NONE), int(Feature.LED), int(Feature.FACE)
FACE_BLOCK = STATE_TYPES.index('FACE')
LED_BLOCK = STATE_TYPES.index('LED')
#: Fig 4: five equidistant intervals per state dimension, for the books of face-visible states.
FACE_BINS = 5
LEARNING, FROZEN, RANDOM = (POLICIES.index(p) for p in ('learning', 'frozen', 'random'))
#: Rows of ``phis``: phi(s') of this step, phi(s) of the pending transition, phi(s_t) of the
#: running option's first state.
PHI_NOW, PHI_PREV, PHI_OPTION = 0, 1, 2

PARAMS_DTYPE = np.dtype([
    ('alpha', 'f8'), ('gamma', 'f8'), ('lam', 'f8'),                 # eqs (3)-(5), (8)
    ('c_beta', 'f8'), ('beta_max', 'f8'), ('k_beta', 'i8'), ('shared_grid', 'b1'),   # eq (7)
    ('n_actions', 'i8'), ('n_centres', 'i8'), ('option_timeout', 'i8'),
    ('sender', 'b1'), ('send_lo', 'f8'), ('send_hi', 'f8'),          # the attempt rule (III)
    ('rotate_lo', 'f8'), ('rotate_hi', 'f8'), ('back_target', 'f8'), ('forward_target', 'f8'),
    ('loss_reward', 'f8'), ('loss_per_search_step', 'b1'), ('loss_terminal', 'b1'),
    ('trace_reset_on_loss', 'b1'), ('search_toward_last_seen', 'b1'),
    ('policy', 'i8'), ('freeze_after', 'i8'),
    ('seed', 'i8'), ('experiment', 'i8'), ('robot', 'i8'),           # the learner's streams
], align=True)

STATE_DTYPE = np.dtype([
    # the pending primitive transition (s, a): its reward R and discount gamma^T so far
    ('prev_block', 'i8'), ('prev_action', 'i8'), ('prev_angle', 'f8'), ('prev_size', 'f8'),
    ('pending_return', 'f8'), ('pending_discount', 'f8'),
    # the option in progress (-1: none): steps T, R and gamma^T so far, its first state s_t
    ('option', 'i8'), ('option_steps', 'i8'), ('option_block', 'i8'), ('option_return', 'f8'),
    ('option_discount', 'f8'), ('option_angle', 'f8'), ('option_size', 'f8'),
    # the hand-coded search
    ('searching', 'b1'), ('search_action', 'i8'), ('search_after_loss', 'b1'),
    ('last_seen_angle', 'f8'),
    # counters (the draws' addresses among them)
    ('n_steps', 'i8'), ('n_learning_steps', 'i8'), ('n_trials', 'i8'), ('n_choices', 'i8'),
    ('n_searches', 'i8'),
    # the decision of the last step (Q_t(s', .) is in ``q``)
    ('action', 'i8'), ('attempt', 'b1'), ('beta', 'f8'), ('td_error', 'f8'), ('reward', 'f8'),
    ('option_td_error', 'f8'),
    # the books of the trial in progress
    ('trial_reward', 'f8'), ('trial_losses', 'i8'), ('trial_learning_steps', 'i8'),
    ('trial_search_steps', 'i8'), ('trial_attempts', 'i8'),
    ('trial_face', 'i8', (FACE_BINS, FACE_BINS)),
], align=True)


# -- the equations ------------------------------------------------------------------------
@jit
def td_error(reward_return, discount, q_next, q_prev):
    """eq. (4): delta_t = r_(t+1) + gamma Q_t(s_(t+1), a_(t+1)) - Q_t(s_t, a_t).

    In its SMDP form for a transition of T steps: R + gamma^T Q_t(s', a') - Q_t(s, a), with
    ``discount`` = gamma^T (gamma for one step) and ``reward_return`` = R (r_(t+1) for one).
    A terminal transition has ``discount`` 0.
    """
    return reward_return + discount * q_next - q_prev


@jit
def update_weights(theta, traces, step):
    """eq. (3): theta_(t+1) = theta_t + alpha delta_t e_t, with ``step`` = alpha delta_t.

    The traces live in the primitive columns of theta; the option columns are not touched.
    """
    for f in range(traces.shape[0]):
        for a in range(traces.shape[1]):
            theta[f, a] += traces[f, a] * step


@jit
def update_traces(traces, decay, phi, first_row, action):
    """eq. (5): e_t = gamma lambda e_(t-1) + grad_theta Q_t(s_t, a_t).

    The gradient of the linear Q of eq (1) is phi(s_t) in the rows of the state's block and the
    column of the executed primitive; ``decay`` is gamma lambda (gamma^T lambda after a
    transition of T steps).
    """
    for f in range(traces.shape[0]):
        for a in range(traces.shape[1]):
            traces[f, a] *= decay
    for i in range(phi.shape[0]):
        traces[first_row + i, action] += phi[i]


@jit
def option_td_error(option_return, bootstrap, q_start):
    """eq. (8): delta = R + gamma^T max_i Q_t(s_(t+T), a_i) - Q_t(s_t, a_t) of an option.

    ``bootstrap`` is gamma^T max_i Q_t(s_(t+T), a_i), or 0 when the option ends in a terminal
    transition (the paper writes s_(t+k); it is the state where the option ended).
    """
    return option_return + bootstrap - q_start


# -- one control step -------------------------------------------------------------------------
@jit
def _learns(s, p):
    if p.policy == LEARNING:
        return True
    if p.policy == FROZEN:
        return s.n_trials <= p.freeze_after
    return False


@jit
def _clear_episode(s, traces, reset_traces):
    if reset_traces:
        traces[:, :] = 0.0
    s.prev_block = -1
    s.prev_action = -1
    s.prev_angle = math.nan
    s.prev_size = math.nan
    s.pending_return = 0.0
    s.pending_discount = 1.0
    s.option = -1
    s.option_steps = 0
    s.option_block = -1
    s.option_return = 0.0
    s.option_discount = 1.0
    s.option_angle = math.nan
    s.option_size = math.nan
    s.searching = False
    s.search_after_loss = False


@jit
def _end_option(s, p, theta, phis, bootstrap, learns):
    """The SMDP update of the running option, eqs (8) and (3); returns its delta."""
    phi0 = phis[PHI_OPTION]
    first = s.option_block * p.n_centres
    q_start = q_value(phi0, theta, first, s.option)                 # Q_t(s_t, o)
    delta = option_td_error(s.option_return, bootstrap, q_start)    # eq. (8)
    if learns:
        step = p.alpha * delta
        for i in range(phi0.shape[0]):
            theta[first + i, s.option] += step * phi0[i]             # eq. (3), e = grad Q(s_t, o)
    s.option = -1
    s.option_steps = 0
    s.option_block = -1
    s.option_return = 0.0
    s.option_discount = 1.0
    s.option_angle = math.nan
    s.option_size = math.nan
    return delta


@jit
def _visible_step(s, p, theta, traces, visits, phis, q, rbf, feature, angle, size):
    learns = _learns(s, p)
    gamma = p.gamma
    block = FACE_BLOCK if feature == FACE else LED_BLOCK
    first = block * p.n_centres
    s.n_learning_steps += 1
    s.trial_learning_steps += 1
    s.searching = False
    s.search_after_loss = False
    s.last_seen_angle = angle
    if block == FACE_BLOCK:                     # the books of Fig 4 (face-visible states)
        s.trial_face[min(FACE_BINS - 1, int(angle * FACE_BINS)),
                     min(FACE_BINS - 1, int(size * FACE_BINS))] += 1

    phi = phis[PHI_NOW]
    rbf_features(angle, size, rbf, phi)                             # eq. (2)
    q_values(phi, theta, first, q)                                  # eq. (1): Q_t(s', .)
    grid = 0 if p.shared_grid else block
    i, j = visit_cell(angle, size, p.k_beta)
    n_visits = visits[grid, i, j]
    if learns:
        visits[grid, i, j] = n_visits + 1
    beta = beta_schedule(n_visits, p.c_beta, p.beta_max)           # eq. (7)

    has_prev = s.prev_action >= 0
    q_prev = math.nan
    if has_prev:                     # Q_t(s, a) of the pending transition, before any update
        q_prev = q_value(phis[PHI_PREV], theta, s.prev_block * p.n_centres, s.prev_action)

    option_delta = math.nan
    if s.option >= 0 and option_ends(s.option, s.option_steps, angle, size, p):
        top = q[0]
        for a in range(1, p.n_actions):
            top = max(top, q[a])
        # r = 0 on this transition and s' is not terminal: R of eq (8) is unchanged
        option_delta = _end_option(s, p, theta, phis, s.option_discount * gamma * top, learns)

    if s.option < 0:
        u = uniform(p.seed, p.experiment, p.robot, SOFTMAX, s.n_choices, 0)
        s.n_choices += 1
        if p.policy == RANDOM:
            action = min(N_PRIMITIVES - 1, int(u * N_PRIMITIVES))
        else:
            chosen = boltzmann_select(q, p.n_actions, beta, u)       # eq. (6)
            if chosen >= N_PRIMITIVES and can_start(chosen, angle, size):
                s.option = chosen
                s.option_steps = 1               # its first primitive is executed at once
                s.option_return = 0.0            # R of eq (8)
                s.option_discount = 1.0          # gamma^(i-1) for the reward of its step i
                s.option_block = block
                s.option_angle = angle
                s.option_size = size
                phis[PHI_OPTION, :] = phi
                action = option_policy(chosen, angle, size)
            else:
                action = chosen
    else:
        action = option_policy(s.option, angle, size)
        s.option_steps += 1
        s.option_discount *= gamma

    delta = math.nan
    s.pending_discount *= gamma          # r = 0 on this step: R unchanged, one step of gamma
    if has_prev:
        delta = td_error(s.pending_return, s.pending_discount, q[action], q_prev)   # eq. (4)
        if learns:
            update_weights(theta, traces, p.alpha * delta)           # eq. (3)
    update_traces(traces, s.pending_discount * p.lam, phi, first, action)   # eq. (5)

    s.prev_block = block
    s.prev_action = action
    s.prev_angle = angle
    s.prev_size = size
    s.pending_return = 0.0
    s.pending_discount = 1.0
    phis[PHI_PREV, :] = phi
    attempt = is_sending_attempt(action, p.sender, feature, angle, p.send_lo, p.send_hi)
    if attempt:
        s.trial_attempts += 1
    s.action = action
    s.attempt = attempt
    s.beta = beta
    s.td_error = delta
    s.reward = 0.0
    s.option_td_error = option_delta


@jit
def _blind_step(s, p, theta, traces, phis, q):
    learns = _learns(s, p)
    s.trial_search_steps += 1
    reward = 0.0
    delta = math.nan
    option_delta = math.nan
    if not s.searching:
        if s.prev_action >= 0:
            # the transition into the loss of all visual information
            reward = p.loss_reward
            s.trial_losses += 1
            q_prev = q_value(phis[PHI_PREV], theta, s.prev_block * p.n_centres, s.prev_action)
            s.pending_return += s.pending_discount * reward
            s.pending_discount *= p.gamma
            if s.option >= 0:
                s.option_return += s.option_discount * reward
                option_delta = _end_option(s, p, theta, phis, 0.0, learns)
            if p.loss_terminal:
                delta = td_error(s.pending_return, 0.0, 0.0, q_prev)   # eq. (4), terminal
                if learns:
                    update_weights(theta, traces, p.alpha * delta)      # eq. (3)
                _clear_episode(s, traces, p.trace_reset_on_loss)
            elif p.trace_reset_on_loss:
                traces[:, :] = 0.0          # the pending pair's own gradient stays
                prev = phis[PHI_PREV]
                for i in range(prev.shape[0]):
                    traces[s.prev_block * p.n_centres + i, s.prev_action] = prev[i]
            s.search_after_loss = True
        # else: blind from the start of a trial: no loss, no reward
    else:
        if s.search_after_loss and p.loss_per_search_step:
            reward = p.loss_reward
        if s.prev_action >= 0:              # not terminal: the long transition goes on
            s.pending_return += s.pending_discount * reward
            s.pending_discount *= p.gamma
    s.trial_reward += reward

    if not s.searching:
        s.searching = True
        if p.search_toward_last_seen and not math.isnan(s.last_seen_angle):
            s.search_action = ROTATE_LEFT if s.last_seen_angle < 0.5 else ROTATE_RIGHT
        else:
            u = uniform(p.seed, p.experiment, p.robot, SEARCH, s.n_searches, 0)
            s.search_action = ROTATE_LEFT if u < 0.5 else ROTATE_RIGHT
        s.n_searches += 1
    q[:] = math.nan
    s.action = s.search_action
    s.attempt = False
    s.beta = math.nan
    s.td_error = delta
    s.reward = reward
    s.option_td_error = option_delta


@jit
def learner_step(S, P, theta, traces, visits, phis, q, rbf, n, feature, angle, size):
    """One 200 ms control step of learner ``n``: learn from the last transition, then decide.

    ``feature`` is a ``Feature`` value; ``angle`` and ``size`` the normalized state (finite,
    in [0, 1]; checked by the caller). The decision is left in ``S[n]`` (action, attempt,
    beta, td_error, reward, option_td_error, option, searching) and ``q[n]``.
    """
    s = S[n]
    s.n_steps += 1
    if feature == NONE:
        _blind_step(s, P[n], theta[n], traces[n], phis[n], q[n])
    else:
        _visible_step(s, P[n], theta[n], traces[n], visits[n], phis[n], q[n], rbf[n], feature,
                      angle, size)


@jit
def learner_mated(S, P, theta, traces, phis, n):
    """The last decision of learner ``n`` led to a mating: reward +1, terminal, traces reset."""
    s = S[n]
    p = P[n]
    learns = _learns(s, p)
    s.trial_reward += 1.0
    delta = math.nan
    if s.prev_action >= 0:
        q_prev = q_value(phis[n, PHI_PREV], theta[n], s.prev_block * p.n_centres, s.prev_action)
        delta = td_error(s.pending_return + s.pending_discount * 1.0, 0.0, 0.0, q_prev)
        if learns:
            update_weights(theta[n], traces[n], p.alpha * delta)     # eq. (3)
        if s.option >= 0:
            s.option_return += s.option_discount * 1.0
            _end_option(s, p, theta[n], phis[n], 0.0, learns)
    _clear_episode(s, traces[n], True)
    return delta


@jit
def learner_reward(S, n, reward):
    """A reward of the transition in progress of learner ``n`` from outside the learner (a
    shaping reward, a battery captured): added to R of the pending primitive transition and
    of the running option, and to the trial's books; learned from at the next step.
    """
    s = S[n]
    s.pending_return += s.pending_discount * reward
    if s.option >= 0:
        s.option_return += s.option_discount * reward
    s.trial_reward += reward


@jit
def learner_begin_trial(S, traces, n):
    """Start a trial: traces, option and pending transition reset, books cleared; the weights
    and the visit counts are kept.
    """
    s = S[n]
    s.n_trials += 1
    _clear_episode(s, traces[n], True)
    s.trial_reward = 0.0
    s.trial_losses = 0
    s.trial_learning_steps = 0
    s.trial_search_steps = 0
    s.trial_attempts = 0
    s.trial_face[:, :] = 0


@jit
def learner_reset(S, traces, n):
    """A fresh learner ``n``: no transition, option or search; counters and books at 0."""
    s = S[n]
    _clear_episode(s, traces[n], True)
    s.search_action = -1
    s.last_seen_angle = math.nan
    s.action = -1
    s.beta = math.nan
    s.td_error = math.nan
    s.option_td_error = math.nan


# -- a bank of learners -------------------------------------------------------------------
def params_record(config: LearnerConfig, seed: int, experiment: int, robot: int) -> np.void:
    """The kernel parameters of one learner (a record of :data:`PARAMS_DTYPE`)."""
    from cr_common.observation import normalized_angle
    r = np.zeros(1, dtype=PARAMS_DTYPE)[0]
    r['alpha'], r['gamma'], r['lam'] = config.alpha, config.gamma, config.lam
    r['c_beta'], r['beta_max'], r['k_beta'] = config.c_beta, config.beta_max, config.k_beta
    r['shared_grid'] = config.beta_grid == 'shared'
    r['n_actions'], r['n_centres'] = config.n_actions, len(config.rbf_centres)
    r['option_timeout'] = config.option_timeout
    r['sender'] = config.role == 'sender'
    r['send_lo'] = normalized_angle(-config.send_angle_limit)           # 0.25 for pi/4
    r['send_hi'] = normalized_angle(config.send_angle_limit)            # 0.75
    r['rotate_lo'] = normalized_angle(-config.rotate_target_half_angle)  # 0.4 for pi/10
    r['rotate_hi'] = normalized_angle(config.rotate_target_half_angle)   # 0.6
    r['back_target'], r['forward_target'] = config.move_back_target, config.move_forward_target
    r['loss_reward'] = config.loss_reward
    r['loss_per_search_step'] = config.loss_reward_mode == 'per_search_step'
    r['loss_terminal'] = config.loss_terminal
    r['trace_reset_on_loss'] = config.trace_reset_on_loss
    r['search_toward_last_seen'] = config.search == 'toward_last_seen'
    r['policy'], r['freeze_after'] = POLICIES.index(config.policy), config.freeze_after
    r['seed'], r['experiment'], r['robot'] = seed, experiment, robot
    return r


class LearnerBank:
    """The arrays of N learners (see the module doc), which the compiled kernels take as
    :meth:`arrays`: :func:`learner_step`, :func:`learner_mated` and :func:`learner_begin_trial`
    for learner ``n`` (``cr_learner.agent.Agent``, N = 1), ``cr_sim.trial``'s batch kernel for
    all of them.

    ``configs[n]``, ``seeds[n]``, ``experiments[n]`` and ``robots[n]`` describe learner ``n``;
    all configs must agree on :meth:`LearnerConfig.shape`.
    """

    def __init__(self, configs: Sequence[LearnerConfig], seeds: Sequence[int],
                 experiments: Sequence[int], robots: Sequence[int]) -> None:
        from cr_common.seeding import check_key
        n = len(configs)
        if not n or not (len(seeds) == len(experiments) == len(robots) == n):
            raise ValueError('need one seed, experiment and robot per config, at least one')
        shapes = {c.shape() for c in configs}
        if len(shapes) != 1:
            raise ValueError(f'the learners of one bank must agree on (features, actions, '
                             f'visit grids, k_beta); got {sorted(shapes)}')
        for seed, experiment in zip(seeds, experiments):
            check_key(int(seed), int(experiment))
        self.configs = tuple(configs)
        c0 = configs[0]
        F, A, B, k = c0.shape()
        C = len(c0.rbf_centres)
        self.params = np.zeros(n, dtype=PARAMS_DTYPE)
        for i, (c, seed, e, r) in enumerate(zip(configs, seeds, experiments, robots)):
            self.params[i] = params_record(c, int(seed), int(e), int(r))
        self.state = np.zeros(n, dtype=STATE_DTYPE)
        self.theta = np.zeros((n, F, A))            # theta(i, a) of eq (1)
        self.traces = np.zeros((n, F, N_PRIMITIVES))  # e(i, a) of eq (5), primitive columns
        self.visits = np.zeros((n, B, k, k), dtype=np.int64)   # n(s) of eq (7)
        self.phis = np.zeros((n, 3, C))
        self.q = np.full((n, A), math.nan)
        self.rbf = np.stack([rbf_table(c.rbf_centres, c.rbf_sigmas) for c in configs])
        for i in range(n):
            learner_reset(self.state, self.traces, i)

    def __len__(self) -> int:
        return len(self.state)

    def arrays(self) -> tuple:
        """(S, P, theta, traces, visits, phis, q, rbf): what the compiled kernels take."""
        return (self.state, self.params, self.theta, self.traces, self.visits, self.phis,
                self.q, self.rbf)
