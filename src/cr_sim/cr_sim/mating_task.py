"""The mating trial procedure (paper section V-A), free of ROS.

A *trial* ends when the sender attempts to mate and the IR link works in both directions:

1. the sender executes the sending action (action 0) with the partner's face visible and its
   bearing within [-pi/4, pi/4] -- ``Decision.attempt``, decided by the sender's learner;
2. a frame from the sender's IR port reaches the receiver's port
   (``transmit(sender_pose, receiver_pose, profile, rng)``);
3. a frame from the receiver's port reaches the sender's port
   (``transmit(receiver_pose, sender_pose, profile, rng)``), checked only when 2 succeeded
   (the receiver verifies the link by answering the sender's frame).

Both checks happen at the poses at which the decisions were made, *before* the world moves.
A mating gives +1 to both robots (``Agent.mated()``, terminal). Each loss of all visual
information gives -1 to the robot that lost it; the learner does that itself and reports it
in ``Decision.reward``. Learning time counts learning steps only (``Decision.learning``),
200 ms each, per robot (NOTES.md item 7).

One control step (docs/architecture.md), split so that a simulator node receiving the
decisions from elsewhere can reuse it unchanged:

* :meth:`MatingTask.observe` -- render / compute each robot's view at the current poses and
  turn it into a :class:`~cr_common.observation.VisualState` (sender first, then receiver);
* the two learners decide (in-process ``Agent.step`` in the batch engine, learner nodes in the
  node graph);
* :meth:`MatingTask.apply` -- given both decisions: check the attempt and the IR link at the
  current poses; mate, or drive the world one 200 ms step with both wheel commands; or end the
  trial as *truncated* when the safety cap of steps per trial is reached;
* when ``apply`` reports ``trial_over`` the caller tells the learners (``mated()`` when
  mated, then ``begin_trial()``) and calls :meth:`MatingTask.begin_trial`, which re-places the
  robots with the world stream.

Random numbers: everything the world side draws -- placements, image noise of the rendered
camera, stochastic IR -- comes from ``make_rng(seed, WORLD_STREAM)`` in this order within a
step: sender image, receiver image (rendered vision only), IR sender->receiver, IR
receiver->sender (only on an attempt). The learners draw from their own streams. The same seed
therefore gives the same trials wherever the steps run.

:func:`run_trials` is the in-process driver used by the batch engine.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Sequence

import numpy as np

from cr_common.seeding import WORLD_STREAM, make_rng
from cr_common.observation import Feature, VisualState, bearing_of_normalized_angle

#: Duration of one control step, s (Table II).
STEP_SECONDS = 0.2
#: Robot indices (docs/architecture.md).
SENDER, RECEIVER = 0, 1
ROLES = ('sender', 'receiver')
#: The sending action (the paper's action 1).
SENDING_ACTION = 0
#: The sender may attempt only with the face within this bearing, rad (section III).
SENDING_HALF_ANGLE = math.pi / 4
#: Fig. 4: five equidistant intervals per state dimension.
FACE_BINS = 5
#: Default safety cap on control steps per trial (a trial that reaches it is *truncated*).
DEFAULT_MAX_STEPS = 5000
VISION_MODES = ('analytic', 'rendered')
_FACE = Feature.FACE


def is_sending_attempt(action: int, state: VisualState) -> bool:
    """The paper's attempt rule: sending action, face visible, |bearing| <= pi/4.

    The learner makes this decision itself (``Decision.attempt``); this function is for
    policies that are not :class:`cr_learner.agent.Agent`, e.g. the PettingZoo environment.
    """
    if int(action) != SENDING_ACTION or state.feature != Feature.FACE:
        return False
    return abs(bearing_of_normalized_angle(state.angle)) <= SENDING_HALF_ANGLE + 1e-12


def face_bin(state: VisualState) -> Optional[tuple[int, int]]:
    """(angle bin, size bin) of a face-visible state on the 5 x 5 grid of Fig. 4, else None.

    Angle bins are the five equidistant intervals of [-pi/2, pi/2] (normalized [0, 1]), i.e.
    edges [-pi/2, -3pi/10, -pi/10, pi/10, 3pi/10, pi/2]; size bins the five of [0, 1]. The
    value 1.0 falls in the last bin.
    """
    if state.feature != Feature.FACE:
        return None
    a = min(FACE_BINS - 1, max(0, int(state.angle * FACE_BINS)))
    s = min(FACE_BINS - 1, max(0, int(state.size * FACE_BINS)))
    return a, s


@dataclass(frozen=True)
class TaskConfig:
    """Parameters of the trial procedure and of the world side of a control step.

    ``world``, ``camera`` and ``ir_profile`` default to the world engineer's defaults
    (``WorldConfig()``, ``CameraConfig()``, ``SIMULATION_PROFILE``). ``a0`` is the size mapping
    constant per robot (sender, receiver); ``None`` takes it from the camera calibration.
    ``face_visits`` books the sender's face-visible states for Fig 4; a simulator node turns
    it off (its vision nodes compute the states, and the bag analysis counts them).
    """

    vision: str = 'analytic'
    max_steps_per_trial: int = DEFAULT_MAX_STEPS
    world: Any = None
    camera: Any = None
    ir_profile: Any = None
    a0: Optional[tuple[float, float]] = None
    face_visits: bool = True

    def __post_init__(self):
        if self.vision not in VISION_MODES:
            raise ValueError(f'vision must be one of {VISION_MODES}, got {self.vision!r}')
        if int(self.max_steps_per_trial) < 1:
            raise ValueError(f'max_steps_per_trial must be >= 1, got {self.max_steps_per_trial}')


@dataclass
class TrialRecord:
    """What one trial produced. Per-robot values are (sender, receiver)."""

    trial: int                     #: trial index, from 0
    steps: int                     #: control steps of the trial (learning + search)
    mated: bool                    #: the trial ended with a mating
    truncated: bool                #: the trial hit the step cap without a mating
    reward: tuple[float, float]    #: +1 for the mating, -1 per loss of vision
    losses: tuple[int, int]        #: losses of vision
    actions: tuple[int, int]       #: learning decisions (one per learning step)
    learning_steps: tuple[int, int]
    learning_time: tuple[float, float]             #: s, learning steps x 0.2 s
    cumulative_learning_time: tuple[float, float]  #: s, over this and all earlier trials
    search_steps: tuple[int, int]  #: steps of the hand-coded search
    attempts: int                  #: sender attempts (the last one mates, if any)
    face_visits: np.ndarray = field(repr=False)    #: (5, 5) int, sender, [angle bin, size bin]


@dataclass
class StepOutcome:
    """What :meth:`MatingTask.apply` did in one control step."""

    attempt: bool                 #: the sender attempted to mate
    ir_forward: Optional[bool]    #: sender -> receiver frame passed (None: not tried)
    ir_backward: Optional[bool]   #: receiver -> sender frame passed (None: not tried)
    mated: bool                   #: attempt and both directions passed: the trial ends
    truncated: bool               #: the step cap was reached: the trial ends without mating
    record: Optional[TrialRecord] = None  #: the finished trial, when the trial is over

    @property
    def trial_over(self) -> bool:
        return self.mated or self.truncated


class MatingTask:
    """The world side of the mating task: world, cameras, vision, IR link and bookkeeping.

    ``decisions`` given to :meth:`apply` may be any objects with ``action`` (primitive 0..8)
    and ``attempt``; ``learning`` and ``reward`` are used for the trial record when present
    (a decision without them counts as a learning step with reward 0).
    """

    def __init__(self, seed: int, config: TaskConfig = TaskConfig()):
        from cr_sim import world as world_mod
        from cr_ir_link import geometry as ir_mod
        from cr_learner.actions import wheel_velocities

        self.seed = int(seed)
        self.config = config
        self.rng = make_rng(self.seed, WORLD_STREAM)
        self.world_config = config.world if config.world is not None else world_mod.WorldConfig()
        self.world = world_mod.World(self.world_config)
        self.ir_profile = config.ir_profile if config.ir_profile is not None \
            else ir_mod.SIMULATION_PROFILE
        self._transmit = ir_mod.transmit
        self._in_cone = ir_mod.in_cone
        #: wheel pair of each primitive; indexing refuses anything but an int 0..8
        self._wheels = {a: tuple(float(v) for v in wheel_velocities(a)) for a in range(9)}
        self.vision = _make_vision(config, self.world_config)
        cam = self.vision.camera_config
        for name, w_name in (('arena_size', 'arena_size'), ('body_radius', 'body_radius')):
            if abs(getattr(cam, name) - getattr(self.world_config, w_name)) > 1e-12:
                raise ValueError(f'CameraConfig.{name} ({getattr(cam, name)}) differs from '
                                 f'WorldConfig.{w_name} ({getattr(self.world_config, w_name)})')
        self.trial = -1
        self.cumulative_learning_time = [0.0, 0.0]
        self._states: Optional[tuple[VisualState, VisualState]] = None
        self._images: list = [None, None]
        self.begin_trial()

    # -- trial boundaries ------------------------------------------------------------------
    def begin_trial(self, poses: Optional[np.ndarray] = None) -> None:
        """Start the next trial: re-place the robots (world stream), clear the counters.

        ``poses`` (2 x 3, sender first) places the robots by hand instead (tests, scenarios);
        then no random number is drawn.
        """
        if poses is None:
            self.world.reset(self.rng)
        else:
            self.world.set_poses(np.asarray(poses, dtype=float))
        self.trial += 1
        self._steps = 0
        self._losses = [0, 0]
        self._learning = [0, 0]
        self._search = [0, 0]
        self._attempts = 0
        self._face = [0] * (FACE_BINS * FACE_BINS)   # [angle bin * 5 + size bin]
        self._states = None
        self._images = [None, None]

    @property
    def poses(self) -> np.ndarray:
        return self.world.poses

    def set_poses(self, poses) -> None:
        """Move the robots by hand within the current trial (no random number drawn)."""
        self.world.set_poses(np.asarray(poses, dtype=float))
        self._states = None

    # -- one control step ------------------------------------------------------------------
    def observe(self) -> tuple[VisualState, VisualState]:
        """Each robot's visual state at the current poses: (sender, receiver)."""
        self._states = self.vision(self.world, self.rng)
        return self._states

    def apply(self, decisions: Sequence[Any], wheels: Optional[Sequence] = None,
              ir: Optional[Sequence[Optional[bool]]] = None) -> StepOutcome:
        """Apply both robots' decisions for this step (sender first); see the module doc.

        For a simulator node: ``wheels`` -- the two (v_right, v_left) commands actually
        received, used instead of Table I of the decisions' actions; ``ir`` -- (forward,
        backward) outcomes of the IR handshake already run with :meth:`transmit` at this
        step's poses (None: not tried), used instead of running it here. The step's states
        come from :meth:`observe`, or from the images of :meth:`render_images`.
        """
        states = self._states
        if states is None and self.config.face_visits:
            states = self._states_of_images()
        self._states = None
        self._images = [None, None]
        d_s, d_r = decisions
        self._steps += 1
        self._count(0, d_s)
        self._count(1, d_r)
        st = states[SENDER] if states is not None else None
        if st is not None and st.feature == _FACE:   # face_bin(), inlined: runs every step
            a = int(st.angle * FACE_BINS)
            z = int(st.size * FACE_BINS)
            self._face[(a if a < FACE_BINS else FACE_BINS - 1) * FACE_BINS
                       + (z if z < FACE_BINS else FACE_BINS - 1)] += 1

        if getattr(d_s, 'attempt', False):
            self._attempts += 1
            if ir is None:
                fwd = self.transmit(SENDER, RECEIVER)
                bwd = self.transmit(RECEIVER, SENDER) if fwd else None
            else:
                fwd, bwd = (None if v is None else bool(v) for v in ir)
            if fwd and bwd:
                outcome = StepOutcome(True, True, True, True, False)
                outcome.record = self._record(True, False)
                return outcome
            outcome = StepOutcome(True, fwd, bwd, False, False)
        else:
            outcome = None
        if wheels is None:
            w = self._wheels
            self.world.step((w[d_s.action], w[d_r.action]))
        else:
            self.world.step(wheels)
        if self._steps >= self.config.max_steps_per_trial:
            outcome = outcome or StepOutcome(False, None, None, False, False)
            outcome.truncated = True
            outcome.record = self._record(False, True)
            return outcome
        return outcome if outcome is not None else StepOutcome(False, None, None, False, False)

    def _count(self, i: int, d) -> None:
        if getattr(d, 'learning', True):
            self._learning[i] += 1
        if getattr(d, 'searching', False):
            self._search[i] += 1
        r = getattr(d, 'reward', 0.0)
        if r is not None and r < 0.0:
            self._losses[i] += 1

    # -- pieces for a simulator node (images go out, decisions and IR frames come in) -------
    def render_image(self, i: int) -> np.ndarray:
        """Robot ``i``'s camera image at the current poses (world stream for the nuisances)."""
        from cr_sim import camera as cam
        img = cam.render(self.world, i, self.vision.camera_config, self.rng)
        self._images[i] = img
        return img

    def render_images(self) -> list:
        """Both camera images at the current poses, sender first (the 'rendered' order)."""
        return [self.render_image(SENDER), self.render_image(RECEIVER)]

    def _states_of_images(self) -> tuple:
        if self._images[SENDER] is None or self._images[RECEIVER] is None:
            raise RuntimeError('observe() or render_images() must be called before apply() in '
                               'every step')
        from cr_vision.blobs import BlobConfig, extract_blobs
        from cr_vision.visual_state import state_from_blobs
        bc = BlobConfig(fov=self.vision.camera_config.horizontal_fov)
        return tuple(state_from_blobs(extract_blobs(self._images[i], bc), self.vision.a0[i])
                     for i in (SENDER, RECEIVER))

    def transmit(self, i: int, j: int) -> bool:
        """One IR frame from robot ``i`` to robot ``j`` at the current poses (world stream)."""
        return bool(self._transmit(self.world.pose(i), self.world.pose(j), self.ir_profile,
                                   self.rng))

    def in_cone(self, i: int, j: int) -> bool:
        """IR geometry only, robot ``i`` to ``j`` at the current poses (no random number)."""
        return bool(self._in_cone(self.world.pose(i), self.world.pose(j), self.ir_profile))

    def count(self, i: int, decision) -> None:
        """Realtime mode: book one decision of robot ``i`` into the trial record."""
        self._count(i, decision)
        if i == SENDER and self._images[SENDER] is not None and self.config.face_visits:
            from cr_vision.blobs import BlobConfig, extract_blobs
            from cr_vision.visual_state import state_from_blobs
            st = state_from_blobs(extract_blobs(self._images[SENDER], BlobConfig(
                fov=self.vision.camera_config.horizontal_fov)), self.vision.a0[SENDER])
            b = face_bin(st)
            if b is not None:
                self._face[b[0] * FACE_BINS + b[1]] += 1
            self._images[SENDER] = None
        if i == SENDER and getattr(decision, 'attempt', False):
            self._attempts += 1

    def advance_world(self, commands) -> bool:
        """Realtime mode: one 200 ms world step with ``commands``; True at the step cap."""
        self.world.step(commands)
        self._steps += 1
        return self._steps >= self.config.max_steps_per_trial

    def finish_trial(self, mated: bool, truncated: bool = False) -> TrialRecord:
        """End the current trial now (realtime mating, aborted trial) and return its record."""
        self._states = None
        self._images = [None, None]
        return self._record(bool(mated), bool(truncated))

    def _record(self, mated: bool, truncated: bool) -> TrialRecord:
        lt = tuple(n * STEP_SECONDS for n in self._learning)
        for i in range(2):
            self.cumulative_learning_time[i] += lt[i]
        bonus = 1.0 if mated else 0.0
        return TrialRecord(
            trial=self.trial, steps=self._steps, mated=mated, truncated=truncated,
            reward=(bonus - self._losses[0], bonus - self._losses[1]),
            losses=tuple(self._losses), actions=tuple(self._learning),
            learning_steps=tuple(self._learning), learning_time=lt,
            cumulative_learning_time=tuple(self.cumulative_learning_time),
            search_steps=tuple(self._search), attempts=self._attempts,
            face_visits=np.array(self._face, dtype=np.int64).reshape(FACE_BINS, FACE_BINS))


# -- vision back ends --------------------------------------------------------------------
def _make_vision(config: TaskConfig, world_config) -> Callable:
    """A function (world, rng) -> (state_sender, state_receiver) for the vision mode.

    'analytic': ``camera.analytic_blobs`` (no image; the camera engineer's tolerance test
    bounds its difference from the rendered path). 'rendered': ``camera.render`` then OpenCV
    ``cr_vision.blobs.extract_blobs``. Both then ``state_from_blobs`` with the robot's a0.
    The world stream is passed to the camera, which draws from it only for its nuisances
    (frame loss, image noise; zero in the default profile).
    """
    from cr_sim import camera as cam
    from cr_vision.visual_state import state_from_blobs

    camera_config = config.camera if config.camera is not None else cam.CameraConfig()
    a0 = config.a0 if config.a0 is not None else _calibrated_a0(cam, camera_config)
    a_s, a_r = float(a0[0]), float(a0[1])

    if config.vision == 'analytic':
        blobs = cam.analytic_blobs

        def vision(world, rng):
            return (state_from_blobs(blobs(world, SENDER, camera_config, rng), a_s),
                    state_from_blobs(blobs(world, RECEIVER, camera_config, rng), a_r))
    else:
        from cr_vision.blobs import BlobConfig, extract_blobs
        blob_config = BlobConfig(fov=camera_config.horizontal_fov)
        render = cam.render

        def vision(world, rng):
            return (state_from_blobs(extract_blobs(render(world, SENDER, camera_config, rng),
                                                   blob_config), a_s),
                    state_from_blobs(extract_blobs(render(world, RECEIVER, camera_config, rng),
                                                   blob_config), a_r))
    vision.camera_config = camera_config
    vision.a0 = (a_s, a_r)
    return vision


_A0_CACHE: dict = {}


def _calibrated_a0(cam, camera_config) -> tuple[float, float]:
    """(a0, a0): ``CameraConfig.a0``, or the camera's calibration when it is None (cached)."""
    v = getattr(camera_config, 'a0', None)
    if v is None:
        if camera_config not in _A0_CACHE:
            _A0_CACHE[camera_config] = float(cam.calibrate_a0(camera_config))
        v = _A0_CACHE[camera_config]
    return float(v), float(v)


# -- in-process driver -------------------------------------------------------------------
def run_trials(task: MatingTask, agents: Sequence[Any], n_trials: int,
               on_trial: Optional[Callable[[TrialRecord], None]] = None) -> list[TrialRecord]:
    """Run ``n_trials`` trials with in-process agents (sender, receiver); the batch engine.

    Per step: observe, both ``Agent.step``, ``apply``; on a finished trial ``mated()`` to both
    (when mated), ``begin_trial()`` to both, then the task re-places the world. The task must
    be at the start of a trial (as constructed); the agents are told ``begin_trial()`` first.
    """
    records = []
    for a in agents:
        a.begin_trial()
    s_agent, r_agent = agents
    while len(records) < n_trials:
        st_s, st_r = task.observe()
        outcome = task.apply((s_agent.step(st_s), r_agent.step(st_r)))
        if outcome.record is not None:
            if outcome.mated:
                s_agent.mated()
                r_agent.mated()
            records.append(outcome.record)
            if on_trial is not None:
                on_trial(outcome.record)
            if len(records) < n_trials:
                task.begin_trial()
                for a in agents:
                    a.begin_trial()
    return records
