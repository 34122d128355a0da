"""PettingZoo ``ParallelEnv`` of the mating task, over the same world as the batch engine.

Agents ``"sender"`` and ``"receiver"`` act simultaneously, one 200 ms control step per
:meth:`MatingEnv.step`, through :class:`cr_sim.mating_task.MatingTask` (same world, cameras,
vision, IR link and step order as the batch engine; the policies replace the learners).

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
the task config. ``reset()`` starts the next trial (world re-placed from the world stream);
``reset(seed=s)`` restarts the world stream from seed ``s``.

``infos[agent]`` holds the raw visual state (``feature``, ``angle``, ``size``, ``bearing``),
and on the sender ``attempt``, ``ir_forward``, ``ir_backward``.
"""
from __future__ import annotations

import functools
from typing import Optional

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from cr_common.observation import Feature, VisualState

from .mating_task import MatingTask, TaskConfig, is_sending_attempt

AGENTS = ('sender', 'receiver')
N_PRIMITIVES = 9


def encode(state: VisualState) -> np.ndarray:
    """The observation vector [none, led, face, angle, size] (float32) of a visual state."""
    obs = np.zeros(5, dtype=np.float32)
    obs[int(state.feature)] = 1.0
    if state.feature != Feature.NONE:
        obs[3] = min(1.0, max(0.0, state.angle))
        obs[4] = min(1.0, max(0.0, state.size))
    return obs


class _Decision:
    """What MatingTask.apply needs of a decision made by an external policy."""

    __slots__ = ('action', 'attempt', 'learning', 'searching', 'reward')

    def __init__(self, action, attempt, visible, reward):
        self.action = int(action)
        self.attempt = attempt
        self.learning = visible
        self.searching = not visible
        self.reward = reward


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
        self._task: Optional[MatingTask] = None
        self._states = None

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return spaces.Box(0.0, 1.0, shape=(5,), dtype=np.float32)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return spaces.Discrete(N_PRIMITIVES)

    # -----------------------------------------------------------------------------------
    def reset(self, seed: Optional[int] = None, options: Optional[dict] = None):
        if seed is not None or self._task is None:
            if seed is None:
                seed = self._seed if self._seed is not None else int(
                    np.random.SeedSequence().entropy % (2 ** 63))
            self._task = MatingTask(int(seed), self.config)
        else:
            self._task.begin_trial()
        if options and 'poses' in options:
            self._task.set_poses(options['poses'])
        self.agents = list(AGENTS)
        self._states = self._task.observe()
        return self._observations(), self._infos()

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError('step() after the end of the trial: call reset()')
        prev = self._states
        a_s = int(actions.get('sender', 0))
        a_r = int(actions.get('receiver', 0))
        for a in (a_s, a_r):
            if not 0 <= a < N_PRIMITIVES:
                raise ValueError(f'actions must be in [0, {N_PRIMITIVES - 1}], got {actions!r}')
        attempt = is_sending_attempt(a_s, prev[0])
        out = self._task.apply((_Decision(a_s, attempt, prev[0].visible, 0.0),
                                _Decision(a_r, False, prev[1].visible, 0.0)))
        rewards = {ag: 0.0 for ag in AGENTS}
        if out.mated:
            rewards = {ag: 1.0 for ag in AGENTS}
        else:
            self._states = self._task.observe()
            for i, ag in enumerate(AGENTS):
                if prev[i].visible and not self._states[i].visible:
                    rewards[ag] = -1.0
        obs = self._observations()
        infos = self._infos()
        infos['sender'].update(attempt=attempt, ir_forward=out.ir_forward,
                               ir_backward=out.ir_backward)
        term = {ag: bool(out.mated) for ag in AGENTS}
        trunc = {ag: bool(out.truncated) for ag in AGENTS}
        if out.trial_over:
            self.agents = []
        return obs, rewards, term, trunc, infos

    def render(self):
        if self.render_mode != 'rgb_array' or self._task is None:
            return None
        from cr_sim import camera as cam
        cfg = self._task.config.camera if self._task.config.camera is not None \
            else cam.CameraConfig()
        images = [cam.render(self._task.world, i, cfg) for i in (0, 1)]
        return np.concatenate(images, axis=0)

    def close(self):
        self._task = None

    def state(self):
        """The global state: both poses (x, y, yaw), sender first, float32 (6,)."""
        return np.asarray(self._task.poses, dtype=np.float32).ravel()

    # -----------------------------------------------------------------------------------
    def _observations(self):
        return {ag: encode(s) for ag, s in zip(AGENTS, self._states)}

    def _infos(self):
        return {ag: {'feature': int(s.feature), 'angle': s.angle, 'size': s.size,
                     'bearing': s.bearing} for ag, s in zip(AGENTS, self._states)}


def parallel_env(**kwargs) -> MatingEnv:
    return MatingEnv(**kwargs)
