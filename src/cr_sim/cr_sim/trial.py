"""The mating trial procedure (paper section V-A) for K experiments at once, free of ROS.

A *trial* ends when the sender attempts to mate and the IR link works in both directions:

1. the sender executes the sending action with the partner's face visible and its bearing
   within [-pi/4, pi/4] (``cr_learner.actions.is_sending_attempt``, decided by its learner);
2. a frame from the sender's IR port reaches the receiver's port, and
3. a frame from the receiver's port reaches the sender's port (the receiver verifies the link
   by answering), both by ``cr_ir_link.geometry.frame_passes`` at the poses of the attempt.

A mating gives +1 to both learners (``learner_mated``), then the trial's record is written,
both learners begin the next trial and the world places the robots again. A trial that
reaches ``max_steps_per_trial`` control steps ends *truncated*. The learners keep the books
(reward: +1 for the mating and ``loss_reward`` per loss of vision; learning and search steps;
attempts; the face-visible states of Fig 4); learning time = learning steps x 200 ms.

Time (:data:`TIMING_DTYPE`): each robot takes a camera frame every ``period`` (200 ms),
robot r at ``phase[r]`` after the start of a trial; its learner decides on the frame at once,
and the command it chooses starts ``delay[r]`` later (the paper's computational delay; until
then the previous command keeps driving; an attempt happens when its command starts). The
world moves continuously between these events (``cr_sim.world.drive``). Events at the same
instant go in a fixed order: first every due robot observes (all at the same poses), then
each learns and decides in robot order, then due commands start in robot order (the sender's
attempt first). With the defaults (phases 0, delays 0) that is the paper's synchronous
simulator: both robots observe, both decide, the attempt is checked, the world steps 200 ms.
A trial's steps are the sender's frames.

Random draws, all counter-based (``cr_common.seeding``) and addressed by (seed, experiment):
placement of trial n at (PLACEMENT, n, j); robot r's frame f at (CAMERA, f, j); the IR
channel at (IR_CHANNEL, s, sending robot), s the step in progress when the attempt's command
starts (the last sender frame's index); the learners' own. So an
experiment's trials are the same alone or as one of K, in any process, and in the node graph.

Vision: ``analytic`` computes each frame's state inside the loop (``cr_sim.camera.observe``);
``rendered`` returns to Python at every frame, which renders the image, extracts blobs with
OpenCV and hands the state back (:class:`TrialBatch` does both).
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Callable, Optional, Sequence

from cr_common.jit import jit
from cr_common.robots import RECEIVER, SENDER, STEP_SECONDS
from cr_ir_link.geometry import IrProfile, mating_link, SIMULATION_PROFILE
from cr_learner.actions import WHEELS_M_S
from cr_learner.config import LearnerConfig
from cr_learner.sarsa import (FACE_BINS, learner_begin_trial, learner_mated, learner_step,
                              LearnerBank)
from cr_sim.camera import CameraConfig, observe_partner
from cr_sim.world import all_pairs, drive_pairs, place, WORK_COLUMNS, WorldConfig
import numpy as np

#: Default safety cap on control steps per trial (a trial that reaches it is *truncated*).
DEFAULT_MAX_STEPS = 5000
VISION_MODES = ('analytic', 'rendered')
#: Pending command starts per robot (a delay of up to 7 periods).
MAX_PENDING = 8
_PERIOD_US = int(round(STEP_SECONDS * 1e6))

TIMING_DTYPE = np.dtype([
    ('period_us', 'i8'), ('phase_us', 'i8', (2,)), ('delay_us', 'i8', (2,)),
    ('max_steps', 'i8'), ('n_trials', 'i8'), ('external_vision', 'b1'),
], align=True)

EXPERIMENT_DTYPE = np.dtype([
    ('seed', 'i8'), ('experiment', 'i8'),
    ('poses', 'f8', (2, 3)), ('commands', 'f8', (2, 2)), ('scratch', 'f8', (2, 2)),
    ('time_us', 'i8'), ('next_frame_us', 'i8', (2,)),
    ('pending_us', 'i8', (2, MAX_PENDING)), ('pending_action', 'i8', (2, MAX_PENDING)),
    ('pending_attempt', 'u1', (2, MAX_PENDING)),
    ('n_pending', 'i8', (2,)),
    ('trial', 'i8'), ('trial_steps', 'i8'), ('frames', 'i8', (2,)), ('steps', 'i8'),
    ('cumulative_learning_time', 'f8', (2,)),
    ('waiting', 'i8'),      # rendered vision: bits of the robots whose frame's state is asked
    ('observed', 'f8', (2, 3)),   # rendered vision: (feature, angle, size) handed back
    ('done', 'b1'), ('failed', 'b1'),
], align=True)

TRIAL_DTYPE = np.dtype([
    ('trial', 'i8'), ('steps', 'i8'), ('mated', 'b1'), ('truncated', 'b1'),
    ('reward', 'f8', (2,)), ('losses', 'i8', (2,)), ('learning_steps', 'i8', (2,)),
    ('search_steps', 'i8', (2,)), ('attempts', 'i8'),
    ('learning_time', 'f8', (2,)), ('cumulative_learning_time', 'f8', (2,)),
    ('face', 'i8', (FACE_BINS, FACE_BINS)),
])   # packed: no padding bytes, so equal records are equal bytes


@dataclass(frozen=True)
class Timing:
    """When the robots see and act (module doc): s, per robot (sender, receiver)."""

    period: float = STEP_SECONDS                      #: camera frame period (Table II)
    phase: tuple[float, float] = (0.0, 0.0)           #: first frame after a trial starts
    delay: tuple[float, float] = (0.0, 0.0)           #: frame -> command start (Table II: 0.24)

    def __post_init__(self):
        if not (math.isfinite(self.period) and 0.01 <= self.period <= 10.0):
            raise ValueError(f'period must be in [0.01, 10] s, got {self.period!r}')
        for name in ('phase', 'delay'):
            v = getattr(self, name)
            if not (len(v) == 2 and all(math.isfinite(x) and x >= 0 for x in v)):
                raise ValueError(f'{name} must be two finite values >= 0 s, got {v!r}')
        if max(self.phase) >= self.period:
            raise ValueError(f'phase must be < period ({self.period} s), got {self.phase!r}')
        if max(self.delay) >= (MAX_PENDING - 1) * self.period:
            raise ValueError(f'delay must be < {(MAX_PENDING - 1) * self.period} s, got '
                             f'{self.delay!r}')

    @property
    def synchronous(self) -> bool:
        return self.phase == (0.0, 0.0) and self.delay == (0.0, 0.0)


@dataclass(frozen=True)
class TaskConfig:
    """The world side of an experiment: world, cameras (per robot), IR, timing, trial cap."""

    world: WorldConfig = field(default_factory=WorldConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    #: the robots' size constants A0 (sender, receiver); None takes the camera's
    a0: Optional[tuple[float, float]] = None
    ir: IrProfile = SIMULATION_PROFILE
    timing: Timing = field(default_factory=Timing)
    max_steps_per_trial: int = DEFAULT_MAX_STEPS
    vision: str = 'analytic'

    def __post_init__(self):
        if self.vision not in VISION_MODES:
            raise ValueError(f'vision must be one of {VISION_MODES}, got {self.vision!r}')
        if not (isinstance(self.max_steps_per_trial, int) and
                1 <= self.max_steps_per_trial <= 10 ** 9):
            raise ValueError(f'max_steps_per_trial must be an int in [1, 1e9], got '
                             f'{self.max_steps_per_trial!r}')
        for name in ('arena_size', 'body_radius'):
            if abs(getattr(self.camera, name) - getattr(self.world, name)) > 1e-12:
                raise ValueError(f'camera.{name} ({getattr(self.camera, name)}) differs from '
                                 f'world.{name} ({getattr(self.world, name)})')
        if self.a0 is not None and not (len(self.a0) == 2 and all(
                math.isfinite(a) and a > 0 for a in self.a0)):
            raise ValueError(f'a0 must be two finite values > 0, got {self.a0!r}')

    def camera_records(self) -> np.ndarray:
        """(2,) camera parameter records, the robots' own A0 in each."""
        records = np.zeros(2, dtype=self.camera.record(a0=1.0).dtype)
        for r in (SENDER, RECEIVER):
            records[r] = self.camera.record(None if self.a0 is None else self.a0[r])
        return records

    def timing_record(self, n_trials: int) -> np.void:
        t = np.zeros(1, dtype=TIMING_DTYPE)[0]
        t['period_us'] = int(round(self.timing.period * 1e6))
        t['phase_us'] = [int(round(x * 1e6)) for x in self.timing.phase]
        t['delay_us'] = [int(round(x * 1e6)) for x in self.timing.delay]
        t['max_steps'] = self.max_steps_per_trial
        t['n_trials'] = n_trials
        t['external_vision'] = self.vision == 'rendered'
        return t


# -- the compiled procedure ---------------------------------------------------------------------
@jit
def partner_of(r):
    """The mating task's partner of robot ``r``: the other of its two robots."""
    return 1 - r


@jit
def _begin_trial(e, S, traces, k, wp, wheels, tp):
    """Both learners begin a trial; the world places the robots; the clocks restart."""
    robots = e.poses.shape[0]
    for r in range(robots):
        learner_begin_trial(S, traces, robots * k + r)
    period = tp.period_us / 1e6
    if not place(e.poses, wp, wheels, period, e.seed, e.experiment, e.trial, e.scratch):
        e.failed = True
        e.done = True
    e.commands[:, :] = 0.0
    for r in range(robots):
        e.next_frame_us[r] = e.time_us + tp.phase_us[r]
        e.n_pending[r] = 0
    e.trial_steps = 0
    e.waiting = 0


@jit
def _end_trial(e, S, traces, results, k, wp, wheels, tp, mated):
    """Write the trial's record from the world's and the learners' books; begin the next."""
    rec = results[k, e.trial]
    rec.trial = e.trial
    rec.steps = e.trial_steps
    rec.mated = mated
    rec.truncated = not mated
    period = tp.period_us / 1e6
    robots = e.poses.shape[0]
    for r in range(robots):
        s = S[robots * k + r]
        rec.reward[r] = s.trial_reward
        rec.losses[r] = s.trial_losses
        rec.learning_steps[r] = s.trial_learning_steps
        rec.search_steps[r] = s.trial_search_steps
        rec.learning_time[r] = s.trial_learning_steps * period
        e.cumulative_learning_time[r] += rec.learning_time[r]
        rec.cumulative_learning_time[r] = e.cumulative_learning_time[r]
    rec.attempts = S[robots * k + SENDER].trial_attempts
    rec.face[:, :] = S[robots * k + SENDER].trial_face
    e.trial += 1
    if e.trial >= tp.n_trials:
        e.done = True
        return
    _begin_trial(e, S, traces, k, wp, wheels, tp)


@jit
def _next_event(e):
    t = e.next_frame_us[0]
    for r in range(e.poses.shape[0]):
        t = min(t, e.next_frame_us[r])
        if e.n_pending[r] > 0:
            t = min(t, e.pending_us[r, 0])
    return t


@jit
def _advance_one(E, S, P, theta, traces, visits, phis, q, rbf, results, k, wp, cams, irp, tp,
                 wheels, boxes, blobs, features, pairs, work, budget):
    """Run experiment ``k`` for up to ``budget`` sender frames (or until it must wait for a
    rendered frame, or is done); returns the number of trials it finished.
    """
    e = E[k]
    robots = e.poses.shape[0]
    finished = 0
    frames = 0
    while not e.done and frames < budget:
        t = _next_event(e)
        if t > e.time_us:
            drive_pairs(e.poses, e.commands, (t - e.time_us) / 1e6, wp, pairs, pairs.shape[0],
                        work)
            e.time_us = t
        # 1. the frames due now: the cap, then observe (all at the same poses), then learn
        due = 0
        for r in range(robots):
            if e.next_frame_us[r] == t:
                due |= 1 << r
        if due & 1 and e.trial_steps >= tp.max_steps:
            _end_trial(e, S, traces, results, k, wp, wheels, tp, False)
            finished += 1
            continue
        if due:
            if tp.external_vision and e.waiting != due:
                e.waiting = due         # Python renders these frames and resumes
                return finished
            for r in range(robots):
                if due & (1 << r):
                    if tp.external_vision:
                        feature = int(e.observed[r, 0])
                        angle = e.observed[r, 1]
                        size = e.observed[r, 2]
                    else:
                        feature, angle, size, _, _ = observe_partner(
                            e.poses, r, partner_of(r), cams[r], e.seed, e.experiment,
                            e.frames[r], boxes, blobs, features)
                    e.observed[r, 0] = feature
                    e.observed[r, 1] = angle
                    e.observed[r, 2] = size
            e.waiting = 0
            for r in range(robots):
                if due & (1 << r):
                    n = robots * k + r
                    learner_step(S, P, theta, traces, visits, phis, q, rbf, n,
                                 int(e.observed[r, 0]), e.observed[r, 1], e.observed[r, 2])
                    j = e.n_pending[r]
                    e.pending_us[r, j] = t + tp.delay_us[r]
                    e.pending_action[r, j] = S[n].action
                    e.pending_attempt[r, j] = S[n].attempt
                    e.n_pending[r] = j + 1
                    e.frames[r] += 1
                    e.next_frame_us[r] = t + tp.period_us
            if due & 1:
                e.trial_steps += 1
                e.steps += 1
                frames += 1
        # 2. the commands that start now, in robot order; an attempt is checked at once
        for r in range(robots):
            while e.n_pending[r] > 0 and e.pending_us[r, 0] <= t:
                action = e.pending_action[r, 0]
                attempt = e.pending_attempt[r, 0]
                for j in range(1, e.n_pending[r]):
                    e.pending_us[r, j - 1] = e.pending_us[r, j]
                    e.pending_action[r, j - 1] = e.pending_action[r, j]
                    e.pending_attempt[r, j - 1] = e.pending_attempt[r, j]
                e.n_pending[r] -= 1
                e.commands[r, 0] = wheels[action, 0]
                e.commands[r, 1] = wheels[action, 1]
                # the IR channel of the step in progress (the last sender frame's)
                step = e.steps - 1
                if attempt and mating_link(e.poses, r, partner_of(r), irp, e.seed,
                                           e.experiment, step):
                    learner_mated(S, P, theta, traces, phis, robots * k + r)
                    learner_mated(S, P, theta, traces, phis, robots * k + partner_of(r))
                    _end_trial(e, S, traces, results, k, wp, wheels, tp, True)
                    finished += 1      # the next trial began: nothing is pending any more
                    break
    return finished


@jit
def advance(E, S, P, theta, traces, visits, phis, q, rbf, results, wp, cams, irp, tp, wheels,
            budget):
    """Run every experiment that is not done for up to ``budget`` sender frames each; returns
    the number of trials finished. Finished experiments cost one test each (masked).
    """
    boxes = np.zeros((3, 4))
    blobs = np.zeros((2, 5))
    features = np.zeros(2, dtype=np.int64)
    robots = E[0].poses.shape[0]
    pairs = all_pairs(robots)
    work = np.empty((robots, WORK_COLUMNS))
    finished = 0
    for k in range(E.shape[0]):
        if not E[k].done:
            finished += _advance_one(E, S, P, theta, traces, visits, phis, q, rbf, results, k, wp,
                                     cams, irp, tp, wheels, boxes, blobs, features, pairs, work,
                                     budget)
    return finished


@jit
def start(E, S, traces, results, wp, tp, wheels):
    """Begin trial 0 of every experiment."""
    for k in range(E.shape[0]):
        e = E[k]
        e.trial = 0
        e.time_us = 0
        _begin_trial(e, S, traces, k, wp, wheels, tp)


# -- from Python ----------------------------------------------------------------------------------
class TrialBatch:
    """K experiments of one condition as arrays; :meth:`run` steps them all to ``n_trials``.

    Experiment ``experiments[i]`` of ``seed`` has the sender ``learners[0]`` and the receiver
    ``learners[1]`` (learner 2i and 2i + 1 of :attr:`bank`). Its trial records end up in
    ``results[i]`` (:data:`TRIAL_DTYPE`).
    """

    def __init__(self, task: TaskConfig, learners: Sequence[LearnerConfig], seed: int,
                 experiments: Sequence[int], n_trials: int) -> None:
        if not (isinstance(n_trials, int) and 1 <= n_trials <= 10 ** 7):
            raise ValueError(f'n_trials must be an int in [1, 1e7], got {n_trials!r}')
        sender, receiver = learners
        if (sender.role, receiver.role) != ('sender', 'receiver'):
            raise ValueError(f'learners must be (sender, receiver), got roles '
                             f'{(sender.role, receiver.role)}')
        experiments = [int(e) for e in experiments]
        if not experiments or len(set(experiments)) != len(experiments):
            raise ValueError('experiments must be distinct and at least one')
        self.task = task
        self.seed = int(seed)
        self.experiments = experiments
        self.n_trials = n_trials
        k = len(experiments)
        self.bank = LearnerBank([sender, receiver] * k, [self.seed] * (2 * k),
                                [e for e in experiments for _ in range(2)], [SENDER, RECEIVER] * k)
        self.experiment_state = np.zeros(k, dtype=EXPERIMENT_DTYPE)
        self.experiment_state['seed'] = self.seed
        self.experiment_state['experiment'] = experiments
        self.results = np.zeros((k, n_trials), dtype=TRIAL_DTYPE)
        self._world = task.world.record()
        self._cameras = task.camera_records()
        self._ir = task.ir.record()
        self._timing = task.timing_record(n_trials)
        start(self.experiment_state, self.bank.state, self.bank.traces, self.results, self._world,
              self._timing, WHEELS_M_S)
        self._check()

    @property
    def done(self) -> bool:
        return bool(self.experiment_state['done'].all())

    def run(self, on_trials: Optional[Callable[[int], None]] = None,
            budget: int = 2000) -> np.ndarray:
        """Step until every experiment has run its trials; ``on_trials(n)`` is told how many
        trials ended after each batch of at most ``budget`` frames per experiment.
        """
        while not self.done:
            if self.task.vision == 'rendered':
                self._render_waiting()
            n = advance(self.experiment_state, *self.bank.arrays(), self.results, self._world,
                        self._cameras, self._ir, self._timing, WHEELS_M_S, budget)
            self._check()
            if on_trials is not None and n:
                on_trials(int(n))
        return self.results

    def _check(self) -> None:
        failed = self.experiment_state['failed']
        if failed.any():
            i = int(np.flatnonzero(failed)[0])
            raise RuntimeError(f'experiment {self.experiments[i]}: no non-overlapping placement '
                               f'found (arena too small for the bodies?)')

    def _render_waiting(self) -> None:
        """Rendered vision: the images of the frames the kernel asks for, through OpenCV."""
        from cr_sim.camera import render
        from cr_vision.blobs import BlobConfig, extract_blobs
        from cr_vision.visual_state import state_from_blobs
        blob_config = BlobConfig(fov=self.task.camera.horizontal_fov)
        for e in self.experiment_state:
            if e['done'] or not e['waiting']:
                continue
            for r in (SENDER, RECEIVER):
                if e['waiting'] & (1 << r):
                    image = render(e['poses'], r, self.task.camera, self.seed,
                                   int(e['experiment']), int(e['frames'][r]))
                    state = state_from_blobs(extract_blobs(image, blob_config),
                                             float(self._cameras[r]['a0']))
                    e['observed'][r] = (int(state.feature), state.angle, state.size)


def run_trials(task: TaskConfig, learners: Sequence[LearnerConfig], seed: int,
               experiments: Sequence[int], n_trials: int,
               on_trials: Optional[Callable[[int], None]] = None) -> np.ndarray:
    """The trial records (len(experiments), n_trials) of :class:`TrialBatch` run to the end."""
    return TrialBatch(task, learners, seed, experiments, n_trials).run(on_trials)
