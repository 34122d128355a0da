"""Every input of the graph's nodes checked against physical bounds, free of ROS.

One ``validate_<kind>`` per message kind. Each takes the message (a ROS message, or any
object with its fields) and the bounds of the node that receives it, and returns ``None``
when the message may be used, else why it is refused: a short word that the node counts as
``rejected_<why>`` on ``/diagnostics`` (``GraphNode.reject``). A node checks the fields
first, then the frame and the stamp, and only then whether the message is stale or repeated,
so a message with a bad field is always counted, whatever its stamp.

What is checked:

* numbers: finite, and within a physical bound (a wheel's speed within the configured
  maximum, a normalized state in [0, 1], no Q-value or reward beyond :data:`VALUE_LIMIT`);
  NaN only where the message says "NaN when none";
* enumerations: within their constants (a state's feature, a decision's action and option,
  a trial event's kind, an IR status's input and frame kinds);
* stamps (:func:`validate_stamp`): well formed, and not further ahead of the receiving node's
  clock than a tolerance, so that a stamp from the future never becomes a node's reference;
  the clock itself well formed (:func:`validate_clock`);
* frames (:func:`validate_frame`): ``header.frame_id`` is the receiving robot's camera
  frame, not another robot's;
* sequence windows: a trial number moves on by at most one (:func:`validate_trial_event`,
  :func:`validate_books`), a handshake count by at most one per status
  (:func:`validate_matings`);
* sizes: an image within ``max_pixels``, an IR status with at most :data:`MAX_TX` frames.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

from cr_common.diff_drive import wheels_from_twist
from cr_common.robots import N_OPTIONS, N_PRIMITIVES

#: No Q-value, TD error, reward or inverse temperature of a learner comes near this: rewards
#: are in [-10, 1] per step, beta at most 1e6 (cr_learner.config.RANGES).
VALUE_LIMIT = 1e6
#: The most frames an IR link sends for one input (a handshake answers with one frame).
MAX_TX = 4
#: s a stamp may be ahead of the receiving node's clock by default (the lockstep learner,
#: which holds a reference stamp, is given less than one control step).
FUTURE_TOLERANCE = 1.0

# the constants of cr_interfaces (VisualState, Decision, TrialEvent, IrFrame, IrStatus)
_FEATURES = (0, 1, 2)
_NO_OPTION = -1
_OPTIONS = tuple(range(N_PRIMITIVES, N_PRIMITIVES + N_OPTIONS))
_START, _END = 1, 2
_FRAME_KINDS = (1, 2, 3)
_STATUS_INPUTS = (1, 2, 3)

#: The reasons each validator gives (a node declares a ``rejected_<why>`` counter for each).
STAMP_REASONS = ('stamp', 'future')
STATE_REASONS = ('state', 'frame', *STAMP_REASONS)
DECISION_REASONS = ('action', 'decision', 'frame', *STAMP_REASONS)
COMMAND_REASONS = ('command', 'frame', *STAMP_REASONS)
CAMERA_INFO_REASONS = ('camera_info',)
IMAGE_REASONS = ('frame', 'encoding', 'shape', 'size', *STAMP_REASONS)
EVENT_REASONS = ('event', *STAMP_REASONS)
RESULT_REASONS = STAMP_REASONS
BOOKS_REASONS = ('books',)
STATUS_REASONS = ('status', 'matings')
CLOCK_REASONS = ('clock',)


def stamp_ns(stamp) -> int:
    """A header stamp (``sec``, ``nanosec``) as integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _finite(x, limit: float = VALUE_LIMIT) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x) and abs(x) <= limit


def _nan_or_finite(x, limit: float = VALUE_LIMIT) -> bool:
    return isinstance(x, (int, float)) and (math.isnan(x) or _finite(x, limit))


def _malformed(stamp) -> bool:
    return stamp.sec < 0 or not 0 <= stamp.nanosec < 1_000_000_000


def validate_stamp(stamp, now_ns: Optional[int],
                   tolerance: float = FUTURE_TOLERANCE) -> Optional[str]:
    """'stamp' for a malformed stamp, 'future' for one more than ``tolerance`` s ahead of
    ``now_ns`` (the receiving node's clock; None: it has none yet, as a node on sim time
    before its first /clock, and no stamp is from its future).
    """
    if _malformed(stamp):
        return 'stamp'
    if now_ns is not None and stamp_ns(stamp) > now_ns + int(round(tolerance * 1e9)):
        return 'future'
    return None


def validate_clock(msg) -> Optional[str]:
    """'clock' for a /clock message whose time is malformed (negative seconds end rclpy's
    time source with an exception, and the node with it).
    """
    return 'clock' if _malformed(msg.clock) else None


def validate_frame(header, expected: str) -> Optional[str]:
    """'frame' unless ``header.frame_id`` is ``expected`` (a message from another robot)."""
    return None if header.frame_id == expected else 'frame'


def validate_visual_state(msg) -> Optional[str]:
    """'state' unless the feature is NONE, LED or FACE and, when one is seen, angle and size
    are in [0, 1], the bearing in [-pi, pi] and the area >= 0 (finite). A NONE state's
    numbers are not used (NaN by the message's definition).
    """
    if msg.feature not in _FEATURES:
        return 'state'
    if msg.feature == 0:
        return None
    if not (_finite(msg.angle) and 0.0 <= msg.angle <= 1.0
            and _finite(msg.size) and 0.0 <= msg.size <= 1.0
            and _finite(msg.bearing) and abs(msg.bearing) <= math.pi
            and _finite(msg.area) and msg.area >= 0.0):
        return 'state'
    return None


def validate_decision(msg, n_actions: int = N_PRIMITIVES + N_OPTIONS) -> Optional[str]:
    """'action' for a primitive action outside Table I (0..8); 'decision' for any other field
    out of its bounds: the option (-1 or 9..11), beta (NaN while searching, else in
    [0, VALUE_LIMIT]), the Q-values (at most ``n_actions``; NaN while searching), the TD error
    (NaN when none) and the reward (finite), each within :data:`VALUE_LIMIT`.
    """
    if not 0 <= msg.action < N_PRIMITIVES:
        return 'action'
    if msg.option != _NO_OPTION and msg.option not in _OPTIONS:
        return 'decision'
    q = msg.q_values
    if len(q) > n_actions:
        return 'decision'
    if msg.searching:
        if not (_nan_or_finite(msg.beta) and all(_nan_or_finite(v) for v in q)):
            return 'decision'
    elif not (_finite(msg.beta) and msg.beta >= 0.0 and all(_finite(v) for v in q)):
        return 'decision'
    if not (_nan_or_finite(msg.td_error, 2 * VALUE_LIMIT) and _finite(msg.reward)):
        return 'decision'
    return None


def validate_colony_decision(msg) -> Optional[str]:
    """A colony agent's decision (cr_interfaces/ColonyDecision): 'action' for a primitive
    action outside Table I (0..8), 'decision' for a behaviour other than forage (0) or mate (1).
    """
    if not 0 <= msg.action < N_PRIMITIVES:
        return 'action'
    if msg.behaviour not in (0, 1):
        return 'decision'
    return None


def validate_wheels(msg, max_speed: float) -> Optional[str]:
    """'command' unless both wheel speeds are finite and within ``max_speed`` (m/s)."""
    if not all(_finite(v, max_speed) for v in (msg.right, msg.left)):
        return 'command'
    return None


def validate_twist(msg, max_speed: float, wheel_base: float) -> Optional[str]:
    """'command' unless a TwistStamped's body twist is one a differential drive can follow:
    every component finite, all but ``linear.x`` and ``angular.z`` zero, and both wheel
    speeds it needs (:func:`cr_common.diff_drive.wheels_from_twist`) within ``max_speed``.
    """
    lin, ang = msg.twist.linear, msg.twist.angular
    values = (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
    if not all(_finite(v) for v in values) or any(v != 0.0 for v in (lin.y, lin.z, ang.x,
                                                                     ang.y)):
        return 'command'
    if not all(_finite(w, max_speed) for w in wheels_from_twist(lin.x, ang.z, wheel_base)):
        return 'command'
    return None


def validate_camera_info(msg, width: int, height: int) -> Optional[str]:
    """'camera_info' unless a CameraInfo describes an image of ``width`` x ``height`` (the
    image it goes with) with finite intrinsics, fx and fy > 0.
    """
    k = list(msg.k)
    if msg.width != width or msg.height != height or len(k) != 9 or min(width, height) < 1:
        return 'camera_info'
    if not all(_finite(v) for v in k) or not (k[0] > 0.0 and k[4] > 0.0):
        return 'camera_info'
    return None


def validate_image(msg, max_pixels: int, encodings: Sequence[str] = ('rgb8',)) -> Optional[str]:
    """'encoding' for an encoding other than ``encodings``; 'shape' when the size, the row
    step (>= 3 bytes per pixel) and the data disagree; 'size' beyond ``max_pixels``.
    """
    if msg.encoding not in encodings:
        return 'encoding'
    h, w, step = msg.height, msg.width, msg.step
    if h < 1 or w < 1 or step < 3 * w or len(msg.data) != h * step:
        return 'shape'
    if h * w > max_pixels:
        return 'size'
    return None


def validate_trial_event(msg, current_trial: int, catching_up: bool = False) -> Optional[str]:
    """'event' for a kind other than START and END, or a trial more than one beyond
    ``current_trial`` (the receiver's): a learner restarted from its checkpoint is behind by
    one at most. ``catching_up``: the receiver has seen no event yet (a learner started
    without a checkpoint may be any number of trials behind).
    """
    if msg.kind not in (_START, _END):
        return 'event'
    if not catching_up and msg.trial > current_trial + 1:
        return 'event'
    return None


def validate_books(msg, current_trial: int) -> Optional[str]:
    """'books' unless a learner's books say trial n and next trial n + 1 (or trial -1, no
    trial ended yet, and any next trial: a learner started again from its checkpoint), with
    the next trial at most one beyond ``current_trial`` (the simulator's; -1 before the
    first), and a finite reward.
    """
    if msg.trial < -1 or (msg.trial != -1 and msg.next_trial != msg.trial + 1):
        return 'books'
    if msg.next_trial > current_trial + 1:
        return 'books'
    if not _finite(msg.reward):
        return 'books'
    return None


def validate_ir_status(msg) -> Optional[str]:
    """'status' unless the input is DECISION, FRAME or TIMER and the frames sent for it are at
    most :data:`MAX_TX`, each with its sequence and a kind REQUEST, ACKNOWLEDGE or CONFIRM.
    """
    if msg.input not in _STATUS_INPUTS:
        return 'status'
    if len(msg.tx_sequences) != len(msg.tx_kinds) or len(msg.tx_kinds) > MAX_TX:
        return 'status'
    if any(k not in _FRAME_KINDS for k in msg.tx_kinds):
        return 'status'
    return None


def validate_matings(epoch: int, matings: int, known_epoch, known_matings: int) -> Optional[str]:
    """'matings' when, in the session ``known_epoch`` of an IR link, its count of matings
    rises by more than one (it counts each handshake as it ends, and one mating ends the
    trial); a lower count is an older status come late, and a new epoch (the link
    restarted) starts a new count.
    """
    if epoch != known_epoch:
        return None
    if matings > known_matings + 1:
        return 'matings'
    return None
