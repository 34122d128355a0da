"""PettingZoo ``ParallelEnv`` of the mating task, over the same world as the batch engine.

Agents ``"sender"`` and ``"receiver"`` act simultaneously, one 200 ms control step per
:meth:`MatingEnv.step`, through :class:`cr_sim.simulator.Simulator` (the same world, cameras,
IR channel, draws and step order as the batch engine; the policies replace the learners).

Action space: ``Discrete(9)`` -- the primitives of Table I (0 = the paper's action 1 =
stop / sending). The hand-coded search and the options are *not* part of the environment: a
policy may implement them itself.

Observation space: ``Box(0, 1, (5,), float32)``::

    [none, led, face, angle, size]

the one-hot state type of the paper's visual state (nothing seen / LED / face), then the
normalized angle (0.5 = straight ahead, < 0.5 = target on the left) and the normalized
distance-like size; angle and size are 0 when nothing is seen (the one-hot says so).

Rewards, per the task: +1 to both when the sender's action 0 is a mating attempt (face
visible, |bearing| <= pi/4) and the IR link works in both directions at the current poses; -1
to a robot on each loss of all visual information (its observation goes from LED / face to
none). Episode = one trial: terminated on a mating, truncated at ``max_steps_per_trial`` of
the task config. ``reset()`` starts the next trial (the robots placed as the batch engine
places trial n); ``reset(seed=s)`` starts experiment (s, 0) from its first trial.

``infos[agent]`` holds the raw visual state (``feature``, ``angle``, ``size``, ``bearing``;
None when nothing is seen), and on the sender ``attempt``, ``ir_forward``, ``ir_backward``.
"""
from __future__ import annotations

import functools
from typing import Optional

from cr_common.observation import Feature, normalized_angle, VisualState
from cr_common.robots import N_PRIMITIVES, RECEIVER, ROLES, SENDER
from cr_learner.actions import is_sending_attempt, WHEELS_M_S
from cr_learner.config import LearnerConfig
from gymnasium import spaces
import numpy as np
from pettingzoo import ParallelEnv

from .simulator import Simulator
from .trial import TaskConfig

AGENTS = ROLES
AGENTS_I = (SENDER, RECEIVER)
#: The sending range of the attempt rule, normalized (the learners' default, [-pi/4, pi/4]).
_SEND = (normalized_angle(-LearnerConfig().send_angle_limit),
         normalized_angle(LearnerConfig().send_angle_limit))


def encode(state: VisualState) -> np.ndarray:
    """The observation vector [none, led, face, angle, size] (float32) of a visual state."""
    obs = np.zeros(5, dtype=np.float32)
    obs[int(state.feature)] = 1.0
    if state.feature != Feature.NONE:
        obs[3] = min(1.0, max(0.0, state.angle))
        obs[4] = min(1.0, max(0.0, state.size))
    return obs


class MatingEnv(ParallelEnv):
    metadata = {'name': 'cr_mating_v0', 'render_modes': ['rgb_array'],
                'is_parallelizable': True}

    def __init__(self, config: TaskConfig = TaskConfig(max_steps_per_trial=1000),
                 seed: Optional[int] = None, render_mode: Optional[str] = None):
        if render_mode is not None and render_mode not in self.metadata['render_modes']:
            raise ValueError(f'render_mode must be None or one of '
                             f'{self.metadata["render_modes"]}, got {render_mode!r}')
        self.config = config
        self.render_mode = render_mode
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self._seed = seed
        self._sim: Optional[Simulator] = None
        self._states = None

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return spaces.Box(0.0, 1.0, shape=(5,), dtype=np.float32)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return spaces.Discrete(N_PRIMITIVES)

    # -----------------------------------------------------------------------------------
    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        if seed is not None or self._sim is None:
            if seed is None:
                seed = self._seed if self._seed is not None else int(
                    np.random.SeedSequence().entropy % (2 ** 62))
            self._sim = Simulator(self.config, int(seed))
        self._sim.begin_trial(None if not options else options.get('poses'))
        self.agents = list(AGENTS)
        self._observe()
        return self._observations(), self._infos()

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError('step() after the end of the trial: call reset()')
        prev = self._states
        chosen = [actions.get(ag, 0) for ag in AGENTS]
        for a in chosen:
            if isinstance(a, bool) or not isinstance(a, (int, np.integer)) \
                    or not 0 <= a < N_PRIMITIVES:
                raise ValueError(f'actions must be in [0, {N_PRIMITIVES - 1}], got {actions!r}')
        s = prev[SENDER]
        attempt = bool(is_sending_attempt(int(chosen[SENDER]), True, int(s.feature),
                                          float(s.angle), *_SEND))
        forward = backward = None
        mated = False
        if attempt:
            forward = self._sim.passes(SENDER)
            backward = self._sim.passes(RECEIVER) if forward else None
            mated = bool(forward and backward)
        rewards = dict.fromkeys(AGENTS, 0.0)
        truncated = False
        if mated:
            rewards = dict.fromkeys(AGENTS, 1.0)
        else:
            self._sim.drive(WHEELS_M_S[[int(a) for a in chosen]], 0.2)
            truncated = self._sim.at_step_cap
            if not truncated:
                self._observe()
                for i, ag in enumerate(AGENTS):
                    if prev[i].visible and not self._states[i].visible:
                        rewards[ag] = -1.0
        obs = self._observations()
        infos = self._infos()
        infos['sender'].update(attempt=attempt, ir_forward=forward, ir_backward=backward)
        term = {ag: mated for ag in AGENTS}
        trunc = {ag: truncated for ag in AGENTS}
        if mated or truncated:
            self.agents = []
        return obs, rewards, term, trunc, infos

    def render(self):
        if self.render_mode != 'rgb_array' or self._sim is None:
            return None
        from cr_sim.camera import render
        return np.concatenate([render(self._sim.world, i, self.config.camera) for i in AGENTS_I],
                              axis=0)

    def close(self):
        self._sim = None

    def state(self):
        """The global state: both poses (x, y, yaw), sender first, float32 (6,)."""
        return np.asarray(self._sim.poses, dtype=np.float32).ravel()

    # -----------------------------------------------------------------------------------
    def _observe(self):
        self._states = tuple(self._sim.state(i) for i in AGENTS_I)
        for i in AGENTS_I:
            self._sim.frame_taken(i)

    def _observations(self):
        return {ag: encode(s) for ag, s in zip(AGENTS, self._states)}

    def _infos(self):
        def value(x):
            return None if x != x else float(x)      # NaN (nothing seen) as None
        return {ag: {'feature': int(s.feature), 'angle': value(s.angle), 'size': value(s.size),
                     'bearing': value(s.bearing)} for ag, s in zip(AGENTS, self._states)}


def parallel_env(**kwargs) -> MatingEnv:
    return MatingEnv(**kwargs)
