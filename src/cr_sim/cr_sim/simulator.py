"""The simulated hardware of one experiment, free of ROS: what the simulator node (and the
PettingZoo environment) run, the same pieces the batch engine's trial procedure runs.

:class:`Simulator` holds the arena and both bodies (``cr_sim.world``), both cameras
(``cr_sim.camera``), the IR channel (``cr_ir_link.geometry``) and the trial clock. It knows
nothing of learning, rewards or the handshake: it renders what each robot sees, passes or
drops each IR frame by geometry and chance, drives the wheels it is given, and counts the
control steps of each trial. Its random draws are addressed exactly as the batch engine's
(``cr_sim.trial``): placement by trial index, camera nuisances by the robot's frame index, the
IR channel by the sender's step index and the sending robot, so the lockstep graph with the
same (seed, experiment) sees the same world.
"""
from __future__ import annotations

import json
import os
from typing import Mapping, Optional

from cr_common.observation import VisualState
from cr_common.robots import RECEIVER, SENDER
from cr_ir_link.geometry import frame_passes
from cr_sim.camera import observe, render
from cr_sim.trial import TaskConfig
from cr_sim.world import World
from cr_vision.visual_state import visual_state
import numpy as np

#: The run's numbers the simulator takes (its parameters' ranges; the launcher refuses
#: anything else before it starts a node): trials (0 = no limit), seed, experiment (the
#: real-time factor's: cr_common.robots.REAL_TIME_FACTORS).
MAX_TRIALS = 10 ** 9
MAX_SEED = 2 ** 62
MAX_EXPERIMENT = 2 ** 32 - 1

#: The phases a simulator's state file is written in (sim_node: at each START and END).
STATE_PHASES = ('running', 'between_trials')
#: What a state file must hold, by phase (``trials`` and ``replaced`` may be missing).
_STATE_FIELDS = {'running': ('clock_ns', 'trial', 'step', 'frames'),
                 'between_trials': ('clock_ns', 'trial', 'step', 'frames', 'steps',
                                    'truncated')}
_MAX_COUNT = 2 ** 63 - 1


class Simulator:
    """One experiment's world side (see the module doc); ``trials`` 0 = no limit."""

    def __init__(self, task: TaskConfig, seed: int, experiment: int = 0, trials: int = 0):
        from cr_common.seeding import check_key
        check_key(int(seed), int(experiment))
        self.task = task
        self.seed = int(seed)
        self.experiment = int(experiment)
        self.trials = int(trials)
        self.world = World(task.world)
        self.cameras = task.camera_records()
        self.ir = task.ir.record()
        self.max_steps = task.max_steps_per_trial
        self.trial = -1            #: the trial in progress
        self.trial_steps = 0       #: sender frames of the trial in progress
        self.step = 0              #: sender frames since the start (the IR channel's index)
        self.frames = [0, 0]       #: each robot's frames since the start (its camera's index)
        self._at_trial_start = (0, [0, 0])
        self._scratch = (np.zeros((3, 4)), np.zeros((2, 5)), np.zeros(2, dtype=np.int64))

    # -- trials -------------------------------------------------------------------------------
    def begin_trial(self, poses=None) -> None:
        """Start the next trial: the robots placed (as the trial procedure places them for this
        trial index), or at ``poses`` (2 x 3) when given.
        """
        self.trial += 1
        self.trial_steps = 0
        self._at_trial_start = (self.step, list(self.frames))
        if poses is not None:
            self.world.set_poses(poses)
        else:
            self.world.reset(self.seed, self.experiment, self.trial)

    def counters(self) -> dict:
        """Where the draws are: the trial in progress and, at its start, the step and frame
        indices (what :meth:`restore` takes).
        """
        step, frames = self._at_trial_start
        return {'trial': self.trial, 'step': step, 'frames': list(frames)}

    def restore(self, trial: int, step: int, frames, begin: bool = True,
                start=(None, None)) -> None:
        """Be at the start of ``trial`` with the draw indices it began with (``begin``: the
        robots placed as the trial places them), or just after it ended with these indices
        (a simulator started again), ``start`` being the step and frame indices it began with
        (so that :meth:`replace_trial` can place it again).
        """
        self.step, self.frames = int(step), [int(f) for f in frames]
        self.trial = int(trial) - (1 if begin else 0)
        if begin:
            self.begin_trial()
        elif start[0] is not None and start[1] is not None:
            self._at_trial_start = (int(start[0]), [int(f) for f in start[1]])

    def replace_trial(self) -> None:
        """Abort the trial in progress and begin it again from its start: the same placement
        and the same draws (the step and frame indices it began with).
        """
        step, frames = self._at_trial_start
        self.restore(self.trial, step, frames)

    @property
    def at_step_cap(self) -> bool:
        """The trial in progress has run its ``max_steps_per_trial`` control steps."""
        return self.trial_steps >= self.max_steps

    @property
    def finished(self) -> bool:
        """Every trial of a limited run has ended."""
        return self.trials > 0 and self.trial + 1 >= self.trials

    # -- one control step -------------------------------------------------------------------------
    def image(self, robot: int) -> np.ndarray:
        """Robot ``robot``'s camera image of its next frame at the current poses."""
        return render(self.world.array, robot, self.task.camera, self.seed, self.experiment,
                      self.frames[robot])

    def state(self, robot: int) -> VisualState:
        """Robot ``robot``'s visual state of its next frame, without an image (analytic)."""
        return visual_state(*observe(self.world.array, robot, self.cameras[robot], self.seed,
                                     self.experiment, self.frames[robot], *self._scratch))

    def frame_taken(self, robot: int) -> None:
        """Robot ``robot``'s frame was taken; a sender frame is one control step."""
        self.frames[robot] += 1
        if robot == SENDER:
            self.step += 1
            self.trial_steps += 1

    def passes(self, tx: int, step: Optional[int] = None) -> bool:
        """Does a frame from robot ``tx`` reach the other robot at control step ``step`` (by
        default the step in progress: the last sender frame)?
        """
        if tx not in (SENDER, RECEIVER):
            raise ValueError(f'tx must be {SENDER} or {RECEIVER}, got {tx!r}')
        return bool(frame_passes(self.world.array, tx, self.ir, self.seed, self.experiment,
                                 max(0, self.step - 1) if step is None else int(step)))

    def drive(self, commands, dt: float) -> None:
        """Move both robots ``dt`` s with wheel commands ((vR0, vL0), (vR1, vL1)), m/s."""
        self.world.step(commands, dt)

    @property
    def poses(self) -> np.ndarray:
        return self.world.poses

    def warm_up(self) -> None:
        """Render both cameras, draw both IR frames and move a copy of the world, once: the
        first frames of a node would otherwise be late by numba loading the kernels from its
        cache. Nothing of this simulator changes (the draws are addressed, not consumed).
        """
        for robot in (SENDER, RECEIVER):
            self.image(robot)
            self.state(robot)
            self.passes(robot, 0)
        World(self.world.config, self.world.poses.copy()).step(((0.1, 0.2), (0.2, 0.1)), 0.2)


# -- the state file of a simulator started again (sim_node's ``state_file``) -----------------
def write_state(path: str, state: Mapping) -> None:
    """Write ``state`` (JSON-able) to ``path`` atomically: a process killed outright leaves the
    last one whole.
    """
    tmp = f'{path}.tmp'
    with open(tmp, 'w') as f:
        json.dump(state, f)
    os.replace(tmp, path)


def read_state(path: str) -> dict:
    """The state :func:`write_state` wrote to ``path`` (a phase of :data:`STATE_PHASES`, sim
    time, the trial and its draw indices), checked whole before anything uses it: ValueError
    saying what is wrong (unreadable, truncated or not JSON, a field missing or out of range).
    """
    try:
        with open(path, 'rb') as f:
            raw = f.read()
    except OSError as err:
        raise ValueError(f'cannot be read: {err.strerror or err}') from None
    try:
        state = json.loads(raw)
    except ValueError as err:            # JSONDecodeError, UnicodeDecodeError
        raise ValueError(f'is not a state file (truncated or corrupt): {err}') from None
    if not isinstance(state, dict):
        raise ValueError(f'is not a state file: a JSON {type(state).__name__}, not an object')
    phase = state.get('phase')
    if phase not in STATE_PHASES:
        raise ValueError(f'has phase {phase!r}, not one of {", ".join(STATE_PHASES)}')
    missing = [k for k in _STATE_FIELDS[phase] if k not in state]
    if missing:
        raise ValueError(f'lacks {", ".join(missing)} (phase {phase})')

    def count(key, value):
        if type(value) is not int or not 0 <= value <= _MAX_COUNT:
            raise ValueError(f'has {key} {value!r}, not a count (an integer >= 0)')

    for key in ('clock_ns', 'trial', 'step', 'steps', 'trials', 'replaced', 'start_step'):
        if key in state:
            count(key, state[key])
    for key in ('frames', 'start_frames'):
        frames = state.get(key, [0, 0])
        if not isinstance(frames, list) or len(frames) != 2:
            raise ValueError(f'has {key} {frames!r}, not one count per robot')
        for f in frames:
            count(key, f)
    if phase == 'between_trials' and type(state['truncated']) is not bool:
        raise ValueError(f"has truncated {state['truncated']!r}, not true or false")
    last = state.get('last_end')      # the END before a running trial (optional)
    if last is not None:
        if not isinstance(last, dict) or set(last) != {'trial', 'steps', 'truncated',
                                                       'stamp_ns'}:
            raise ValueError(f'has last_end {last!r}, not an END (trial, steps, truncated, '
                             'stamp_ns)')
        for key in ('trial', 'steps', 'stamp_ns'):
            count(f'last_end {key}', last[key])
        if type(last['truncated']) is not bool:
            raise ValueError(f"has last_end truncated {last['truncated']!r}, not true or "
                             'false')
    return state
