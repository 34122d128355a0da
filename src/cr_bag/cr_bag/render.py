"""Trial videos and trajectory pictures drawn from a recorded bag (``cr_bag render``); no ROS.

One video frame per control step of a trial (the sender's ground-truth poses): on the left the
arena from above (``cr_sim.world``: a 2.5 m square, bodies of radius 0.11 m, +y up) with both
robots, their headings, their IR ports and cones (``cr_ir_link.geometry``: port 0.10 m ahead
and 25 mm right, half angle pi/9, range 0.9 m, or the hardware profile when the simulator
ran with it) and the trace of the trial so far; on the right both robots' camera images; below,
the trial, the step, each robot's action or option, reward and beta. :func:`render_pngs`
draws one picture per trial instead: its whole trajectory, start (hollow) to end.

What it reads: ``/trial_event`` (START and END: the steps of trial n are the stamps in
[START, END)), ``/cr1/pose`` and ``/cr2/pose`` (PoseStamped, frame ``map``),
``<robot>/camera/image_raw`` (rgb8), ``<robot>/learner/decision`` (Decision) and the
simulator's configuration (its ``ir.*`` parameters) from ``/parameter_events``. Messages are placed by their header
stamps; each frame shows the last image and decision of each robot at or before its stamp.
Trials are read one at a time (their images are held only while the trial is drawn).
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Optional, Sequence

import cv2
import numpy as np

from cr_bag.analysis import TRIAL_END, TRIAL_EVENT_TOPIC, TRIAL_START
from cr_bag.reader import SequentialReader, open_bag
from cr_bag.schema import BagError, StorageFilter
from cr_common.robots import NAMESPACES, ROLES, STEP_NS
from cr_ir_link.geometry import IrProfile, port_pose
from cr_learner.actions import ACTION_NAMES
from cr_sim.config import ENTRIES, Config, defaults, load
from cr_sim.world import WorldConfig

#: The configuration's keys (cr_sim.config), as the simulator declares them as parameters.
CONFIG_KEYS = frozenset(e.key for e in ENTRIES)

ARENA_PX = 480                 #: the arena panel, pixels square
MARGIN_PX = 14
CAMERA_SCALE = 2               #: camera images drawn at twice their 160 x 120 pixels
CAMERA_SIZE = (160, 120)
OVERLAY_PX = 72                #: the text strip below
FRAME_SIZE = (ARENA_PX + CAMERA_SCALE * CAMERA_SIZE[0], ARENA_PX + OVERLAY_PX)  #: (w, h)
#: Robot colours, BGR: the sender blue, the receiver orange.
COLOURS = ((220, 120, 30), (30, 140, 245))
#: A trial not read whole is drawn anyway once a message stamped this long after its END has
#: been read: a reliable sample comes at most the graph's history depth late
#: (``cr_common.node.STEP_QUEUE``, 1000 steps).
SETTLE_NS = 1050 * STEP_NS
FONT = cv2.FONT_HERSHEY_SIMPLEX


@dataclass
class TrialSpan:
    """A trial of the bag: its START and END stamps (ns) and how it ended."""

    trial: int
    start: int
    end: Optional[int] = None      #: None: the trial never ended in the bag
    steps: int = 0
    truncated: bool = False


@dataclass
class Act:
    """What a robot decided at a step (the fields of cr_interfaces/Decision drawn)."""

    action: int
    option: int
    reward: float
    beta: float
    attempt: bool
    searching: bool

    def text(self) -> str:
        what = ACTION_NAMES[self.action] if 0 <= self.action < len(ACTION_NAMES) \
            else f'action {self.action}'
        if 0 <= self.option < len(ACTION_NAMES):
            what = f'{ACTION_NAMES[self.option]} > {what}'
        if self.searching:
            what = f'search > {what}'
        if self.attempt:
            what += ' (attempt)'
        return f'{what}   reward {self.reward:+.0f}   beta {self.beta:.2f}'


class Series:
    """Values by stamp (ns), read back in stamp order or as "the last at or before"."""

    def __init__(self):
        self._values: dict = {}
        self._keys: Optional[list] = None

    def __setitem__(self, stamp: int, value) -> None:
        self._values[stamp] = value
        self._keys = None

    def __len__(self) -> int:
        return len(self._values)

    def stamps(self) -> list[int]:
        if self._keys is None:
            self._keys = sorted(self._values)
        return self._keys

    def values(self) -> list:
        return [self._values[k] for k in self.stamps()]

    def count_upto(self, stamp: int) -> int:
        """How many values are stamped at or before ``stamp``."""
        return bisect.bisect_right(self.stamps(), stamp)

    def at(self, stamp: int):
        """The value of the last stamp at or before ``stamp`` (None if there is none)."""
        i = self.count_upto(stamp)
        return self._values[self.stamps()[i - 1]] if i else None


@dataclass
class TrialData:
    """Everything drawn of one trial, per robot: poses (x, y, yaw), RGB images, Acts."""

    span: TrialSpan
    poses: tuple = field(default_factory=lambda: (Series(), Series()))
    images: tuple = field(default_factory=lambda: (Series(), Series()))
    acts: tuple = field(default_factory=lambda: (Series(), Series()))

    @property
    def stamps(self) -> list[int]:
        """The frames: the sender's pose stamps."""
        return self.poses[0].stamps()


def parse_trials(text: Optional[str]) -> Optional[tuple[int, int]]:
    """``'A-B'`` or ``'A'`` -> (A, B), trials from 0; None for all. ValueError if malformed."""
    if text is None:
        return None
    first, sep, last = text.partition('-')
    try:
        a, b = int(first), int(last) if sep else int(first)
    except ValueError:
        raise ValueError(f'--trials must read A-B or A (trial numbers from 0), got {text!r}') \
            from None
    if a < 0 or b < a:
        raise ValueError(f'--trials must have 0 <= A <= B, got {text!r}')
    return a, b


def _stamp(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def _yaw(orientation) -> float:
    return 2.0 * math.atan2(orientation.z, orientation.w)


def _rgb(image) -> Optional[np.ndarray]:
    """A sensor_msgs/Image as an RGB array, None for an encoding not drawn."""
    channels = {'rgb8': 3, 'bgr8': 3, 'mono8': 1}.get(image.encoding)
    if channels is None or image.height * image.step > len(image.data):
        return None
    rows = np.frombuffer(bytes(image.data), np.uint8, image.height * image.step)
    pixels = rows.reshape(image.height, image.step)[:, :image.width * channels]
    pixels = pixels.reshape(image.height, image.width, channels)
    if image.encoding == 'bgr8':
        return pixels[:, :, ::-1]
    return np.repeat(pixels, 3, axis=2) if channels == 1 else pixels


# -- reading --------------------------------------------------------------------------------
def _parameter_value(value):
    """An rcl_interfaces ParameterValue as Python (bool, int, float or str; else None)."""
    return {1: value.bool_value, 2: value.integer_value, 3: value.double_value,
            4: value.string_value}.get(value.type)


def read_trials(reader: SequentialReader) -> tuple[list[TrialSpan], Config]:
    """The trials of a bag (from its START events) and the simulator's configuration (its
    parameters on ``/parameter_events``, cr_sim.config): the arena and the IR cones."""
    spans: dict[int, TrialSpan] = {}
    values = {}
    reader.set_filter(StorageFilter(topics=[TRIAL_EVENT_TOPIC, '/parameter_events']))
    while reader.has_next():
        topic, data, _ = reader.read_next()
        msg = reader.decode(topic, data)
        if topic == TRIAL_EVENT_TOPIC:
            if msg.kind == TRIAL_START:
                spans.setdefault(int(msg.trial), TrialSpan(int(msg.trial), _stamp(msg.header)))
            elif msg.kind == TRIAL_END and int(msg.trial) in spans:
                span = spans[int(msg.trial)]
                span.end, span.steps, span.truncated = _stamp(msg.header), int(msg.steps), \
                    bool(msg.truncated)
        elif msg.node == '/simulator':
            for p in list(msg.new_parameters) + list(msg.changed_parameters):
                if p.name in CONFIG_KEYS:
                    values[p.name] = _parameter_value(p.value)
    try:
        config = load(data={k: v for k, v in values.items() if v is not None})
    except ValueError:
        config = defaults()      # a bag of another version: the default cones
    return [spans[t] for t in sorted(spans)], config


def _complete(trial: Optional[TrialData]) -> bool:
    """Every pose, image and decision of an ended trial read (one per step and robot)."""
    return trial is not None and trial.span.end is not None and all(
        len(series[r]) >= trial.span.steps for series in (trial.poses, trial.images, trial.acts)
        for r in (0, 1))


def read_trial_data(reader: SequentialReader, spans: Sequence[TrialSpan]
                    ) -> Iterator[TrialData]:
    """The poses, images and decisions of each of ``spans``, in trial order, one at a time.

    A trial is handed over once all its steps are read, or once messages stamped
    :data:`SETTLE_NS` after its END have been (what comes later is not drawn).
    """
    spans = sorted(spans, key=lambda s: s.start)
    starts = [s.start for s in spans]
    topics = {}
    for robot, ns in enumerate(NAMESPACES):
        topics.update({f'{ns}/pose': 'poses', f'{ns}/camera/image_raw': 'images',
                       f'{ns}/learner/decision': 'acts'})
    robots = {topic: int(topic.startswith(NAMESPACES[1] + '/')) for topic in topics}
    reader.set_filter(StorageFilter(topics=list(topics)))
    pending: dict[int, TrialData] = {}
    done = 0                    # spans[:done] are handed over
    latest = None
    while reader.has_next():
        topic, data, _ = reader.read_next()
        msg = reader.decode(topic, data)
        stamp = _stamp(msg.header)
        latest = stamp if latest is None else max(latest, stamp)
        i = bisect.bisect_right(starts, stamp) - 1
        if done <= i and (spans[i].end is None or stamp < spans[i].end):
            trial = pending.setdefault(i, TrialData(spans[i]))
            kind, robot = topics[topic], robots[topic]
            if kind == 'poses':
                p = msg.pose
                trial.poses[robot][stamp] = (p.position.x, p.position.y, _yaw(p.orientation))
            elif kind == 'images':
                image = _rgb(msg)
                if image is not None:
                    trial.images[robot][stamp] = image
            else:
                trial.acts[robot][stamp] = Act(int(msg.action), int(msg.option),
                                               float(msg.reward), float(msg.beta),
                                               bool(msg.attempt), bool(msg.searching))
        while done < len(spans) and (
                _complete(pending.get(done)) or (spans[done].end is not None
                                                 and latest >= spans[done].end + SETTLE_NS)):
            yield pending.pop(done, None) or TrialData(spans[done])
            done += 1
    for i in range(done, len(spans)):
        yield pending.pop(i, None) or TrialData(spans[i])


# -- drawing --------------------------------------------------------------------------------
class Arena:
    """The arena panel: world metres to pixels (+y up) and what is drawn on it."""

    def __init__(self, world: WorldConfig, profile: IrProfile):
        self.size = world.arena_size
        self.radius = world.body_radius
        self.profile = profile
        self.scale = (ARENA_PX - 2 * MARGIN_PX) / self.size
        self._background = self._draw_background()

    def px(self, x: float, y: float) -> tuple[int, int]:
        return (int(round(MARGIN_PX + x * self.scale)),
                int(round(MARGIN_PX + (self.size - y) * self.scale)))

    def _draw_background(self) -> np.ndarray:
        img = np.full((ARENA_PX, ARENA_PX, 3), 250, np.uint8)
        cv2.rectangle(img, self.px(0, 0), self.px(self.size, self.size), (200, 200, 200), -1)
        for k in range(1, int(self.size / 0.5) + 1):   # a grid every 0.5 m
            v = 0.5 * k
            if v < self.size:
                cv2.line(img, self.px(v, 0), self.px(v, self.size), (215, 215, 215), 1)
                cv2.line(img, self.px(0, v), self.px(self.size, v), (215, 215, 215), 1)
        cv2.rectangle(img, self.px(0, 0), self.px(self.size, self.size), (60, 60, 60), 2)
        return img

    def canvas(self) -> np.ndarray:
        return self._background.copy()

    def points(self, poses: Sequence) -> np.ndarray:
        """Pixel positions (n, 2) of poses."""
        return np.array([self.px(x, y) for x, y, _ in poses], np.int32).reshape(-1, 2)

    @staticmethod
    def trace(img: np.ndarray, points: np.ndarray, colour) -> None:
        if len(points) > 1:
            cv2.polylines(img, [points], False, colour, 1, cv2.LINE_AA)

    def start_mark(self, img: np.ndarray, pose, colour) -> None:
        cv2.circle(img, self.px(pose[0], pose[1]), max(2, int(self.radius * self.scale)),
                   colour, 1, cv2.LINE_AA)

    def cones(self, img: np.ndarray, poses: Sequence, attempts: Sequence[bool]) -> None:
        """Both IR cones, translucent (stronger while the robot attempts to mate), clipped to
        the arena."""
        (x0, y0), (x1, y1) = self.px(0, self.size), self.px(self.size, 0)
        for robot, pose in enumerate(poses):
            if pose is None:
                continue
            x, y, yaw = port_pose(pose, self.profile)
            half, reach = self.profile.emit_half_angle, self.profile.max_range
            arc = [self.px(x + reach * math.cos(yaw + a), y + reach * math.sin(yaw + a))
                   for a in np.linspace(-half, half, 17)]
            sector = np.array([self.px(x, y)] + arc, np.int32)
            layer = img.copy()
            cv2.fillPoly(layer, [sector], COLOURS[robot], cv2.LINE_AA)
            cv2.polylines(layer, [sector], True, COLOURS[robot], 1, cv2.LINE_AA)
            alpha = 0.45 if attempts[robot] else 0.22
            inside = (slice(y0, y1 + 1), slice(x0, x1 + 1))
            img[inside] = cv2.addWeighted(layer[inside], alpha, img[inside], 1 - alpha, 0)

    def robot(self, img: np.ndarray, pose, colour, label: str) -> None:
        x, y, yaw = pose
        centre = self.px(x, y)
        r = max(3, int(round(self.radius * self.scale)))
        cv2.circle(img, centre, r, colour, -1, cv2.LINE_AA)
        cv2.circle(img, centre, r, (40, 40, 40), 1, cv2.LINE_AA)
        nose = self.px(x + self.radius * math.cos(yaw), y + self.radius * math.sin(yaw))
        cv2.line(img, centre, nose, (255, 255, 255), 2, cv2.LINE_AA)
        px, py, _ = port_pose(pose, self.profile)
        cv2.circle(img, self.px(px, py), 2, (20, 20, 20), -1, cv2.LINE_AA)
        cv2.putText(img, label, (centre[0] + r + 2, centre[1] - r), FONT, 0.4, (40, 40, 40), 1,
                    cv2.LINE_AA)

    def scene(self, poses: Sequence, traces: Sequence[np.ndarray], attempts: Sequence[bool],
              starts: Sequence = (None, None)) -> np.ndarray:
        """The arena with both traces (pixel points), start marks, cones and robots."""
        img = self.canvas()
        self.cones(img, poses, attempts)
        for robot in (0, 1):
            self.trace(img, traces[robot], COLOURS[robot])
            if starts[robot] is not None:
                self.start_mark(img, starts[robot], COLOURS[robot])
        for robot in (0, 1):
            if poses[robot] is not None:
                self.robot(img, poses[robot], COLOURS[robot], NAMESPACES[robot].strip('/'))
        return img


def _text(img: np.ndarray, text: str, at: tuple[int, int], colour=(235, 235, 235),
          size: float = 0.45) -> None:
    cv2.putText(img, text, at, FONT, size, colour, 1, cv2.LINE_AA)


def frames(arena: Arena, trial: TrialData) -> Iterator[np.ndarray]:
    """The video frames of ``trial``, one per step (BGR, :data:`FRAME_SIZE`)."""
    stamps = trial.stamps
    traces = [arena.points(trial.poses[r].values()) for r in (0, 1)]
    w, h = CAMERA_SCALE * CAMERA_SIZE[0], CAMERA_SCALE * CAMERA_SIZE[1]
    span = trial.span
    for k, stamp in enumerate(stamps):
        poses = [trial.poses[r].at(stamp) for r in (0, 1)]
        acts = [trial.acts[r].at(stamp) for r in (0, 1)]
        img = np.zeros((FRAME_SIZE[1], FRAME_SIZE[0], 3), np.uint8)
        img[:ARENA_PX, :ARENA_PX] = arena.scene(
            poses, [traces[r][:trial.poses[r].count_upto(stamp)] for r in (0, 1)],
            [bool(a and a.attempt) for a in acts])
        for r in (0, 1):
            image = trial.images[r].at(stamp)
            top = r * h
            if image is not None:
                img[top:top + h, ARENA_PX:ARENA_PX + w] = cv2.resize(
                    image[:, :, ::-1], (w, h), interpolation=cv2.INTER_NEAREST)
            _text(img, f'{NAMESPACES[r].strip("/")} camera', (ARENA_PX + 6, top + 16),
                  COLOURS[r])
        last = k == len(stamps) - 1 and span.end is not None
        ending = ('   MATED' if not span.truncated else '   truncated') if last else ''
        y0 = ARENA_PX + 20
        _text(img, f'trial {span.trial}   step {k + 1}/{len(stamps)}   time in trial '
                   f'{(stamp - stamps[0]) / 1e9:5.1f} s{ending}', (8, y0), size=0.5)
        for r in (0, 1):
            act = acts[r].text() if acts[r] is not None else '-'
            _text(img, f'{NAMESPACES[r].strip("/")} {ROLES[r]:<8}  {act}',
                  (8, y0 + 20 * (r + 1)), COLOURS[r])
        yield img


def trajectory(arena: Arena, trial: TrialData) -> np.ndarray:
    """One trial's picture: the whole trajectory, start (hollow) to end (robots, cones)."""
    poses = [trial.poses[r].values() for r in (0, 1)]
    ends = [p[-1] if p else None for p in poses]
    starts = [p[0] if p else None for p in poses]
    last = trial.stamps[-1] if trial.stamps else 0
    attempts = [bool(a and a.attempt) for a in (trial.acts[r].at(last) for r in (0, 1))]
    scene = arena.scene(ends, [arena.points(p) for p in poses], attempts, starts)
    strip = np.full((28, ARENA_PX, 3), 250, np.uint8)
    span = trial.span
    how = 'not ended' if span.end is None else ('truncated' if span.truncated else 'mated')
    _text(strip, f'trial {span.trial}: {len(trial.stamps)} steps, {how}', (8, 19), (40, 40, 40),
          0.5)
    return np.vstack([strip, scene])


# -- the command ----------------------------------------------------------------------------
def _selected(path, trials: Optional[tuple[int, int]]
              ) -> tuple[list[TrialSpan], Arena]:
    spans, config = read_trials(open_bag(path))
    if not spans:
        raise BagError(f'{path}: no trial in the bag (no START on {TRIAL_EVENT_TOPIC})')
    if trials is not None:
        chosen = [s for s in spans if trials[0] <= s.trial <= trials[1]]
        if not chosen:
            raise BagError(f'{path}: no trial in {trials[0]}-{trials[1]}; the bag has trials '
                           f'{spans[0].trial}-{spans[-1].trial}')
        spans = chosen
    task = config.task()
    return spans, Arena(task.world, task.ir)


def _trials(path, spans: Sequence[TrialSpan]) -> Iterator[TrialData]:
    for trial in read_trial_data(open_bag(path), spans):
        if not trial.poses[0]:
            raise BagError(f'{path}: trial {trial.span.trial} has no {NAMESPACES[0]}/pose: '
                           f'nothing to draw')
        yield trial


def render_video(path, out, trials: Optional[tuple[int, int]] = None,
                 fps: float = 10.0) -> dict:
    """Write the video of the trials (all, or ``trials`` = (A, B)); returns what it wrote."""
    if not (math.isfinite(fps) and 0 < fps <= 1000):
        raise BagError(f'--fps must be in (0, 1000], got {fps!r}')
    spans, arena = _selected(path, trials)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    video = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*'mp4v'), fps, FRAME_SIZE)
    if not video.isOpened():
        raise BagError(f'cannot write {out}: OpenCV has no mp4v encoder for it')
    count, drawn = 0, []
    try:
        for trial in _trials(path, spans):
            for img in frames(arena, trial):
                video.write(img)
                count += 1
            drawn.append(trial.span.trial)
    finally:
        video.release()
    return {'out': out, 'frames': count, 'trials': drawn, 'size': FRAME_SIZE, 'fps': fps}


def render_pngs(path, out_dir, trials: Optional[tuple[int, int]] = None) -> list[Path]:
    """Write ``trial_NNNN.png`` (the trajectory of each trial) into ``out_dir``."""
    spans, arena = _selected(path, trials)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for trial in _trials(path, spans):
        target = out_dir / f'trial_{trial.span.trial:04d}.png'
        if not cv2.imwrite(str(target), trajectory(arena, trial),
                           [cv2.IMWRITE_PNG_COMPRESSION, 9]):
            raise BagError(f'cannot write {target}')
        written.append(target)
    return written
