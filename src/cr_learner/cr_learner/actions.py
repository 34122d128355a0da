"""The agent's actions: the nine primitives of Table I, the three options (section IV-B), and
the sender's attempt rule (section III).

Indices in code are 0-based: index ``i`` is the paper's action ``i + 1``. Options follow the
primitives as indices 9, 10, 11 (rotate-to-target, move-back, move-forward).

Table I lists wheel velocities in mm/s as (right wheel, left wheel) pairs: "(75, -75) rotate
left" turns counter-clockwise only if the first number is the right wheel.
"""
from __future__ import annotations

import operator

from cr_common.jit import jit
from cr_common.observation import Feature
from cr_common.robots import N_OPTIONS, N_PRIMITIVES
import numpy as np

#: Table I, in paper order: (right, left) wheel velocities in mm/s.
TABLE_I_MM_S: tuple[tuple[int, int], ...] = (
    (0, 0),         # 1 stop / sending
    (75, -75),      # 2 rotate left
    (100, 200),     # 3 curve right
    (150, 150),     # 4 straight ahead
    (200, 100),     # 5 curve left
    (-75, 75),      # 6 rotate right
    (-100, -200),   # 7 back left
    (-150, -150),   # 8 straight back
    (-200, -100),   # 9 back right
)
assert len(TABLE_I_MM_S) == N_PRIMITIVES

STOP_OR_SEND = 0    #: sender: the sending action (an attempt to mate, section III); receiver: stop
ROTATE_LEFT = 1
CURVE_RIGHT = 2
STRAIGHT_AHEAD = 3
CURVE_LEFT = 4
ROTATE_RIGHT = 5
BACK_LEFT = 6
STRAIGHT_BACK = 7
BACK_RIGHT = 8

ROTATE_TO_TARGET = 9
MOVE_BACK = 10
MOVE_FORWARD = 11
assert MOVE_FORWARD == N_PRIMITIVES + N_OPTIONS - 1

ACTION_NAMES: tuple[str, ...] = (
    'stop_or_send', 'rotate_left', 'curve_right', 'straight_ahead', 'curve_left',
    'rotate_right', 'back_left', 'straight_back', 'back_right',
    'rotate_to_target', 'move_back', 'move_forward',
)

FACE_FEATURE = int(Feature.FACE)

#: Table I in SI units: row ``a`` is (v_right, v_left) of primitive ``a`` in m/s.
WHEELS_M_S = np.array(TABLE_I_MM_S, dtype=float) / 1000.0
WHEELS_M_S.flags.writeable = False


def wheel_velocities(action: int) -> tuple[float, float]:
    """(v_right, v_left) in m/s of primitive ``action`` (0..8); ValueError for anything else."""
    try:
        index = operator.index(action)
    except TypeError:
        raise ValueError(f'action must be a primitive index in [0, {N_PRIMITIVES - 1}], '
                         f'got {action!r}') from None
    if isinstance(action, bool) or not 0 <= index < N_PRIMITIVES:
        raise ValueError(f'action must be a primitive index in [0, {N_PRIMITIVES - 1}], '
                         f'got {action!r}')
    right, left = WHEELS_M_S[index]
    return float(right), float(left)


@jit
def is_sending_attempt(action, sender, feature, angle, send_lo, send_hi):
    """The paper's attempt rule (section III), the one place it is written.

    "For the sender CR action 1 is the sending action. If this action is selected, the agent
    has got visual information from the face of the mating partner and the angle is within a
    reasonable range, [-pi/4, pi/4], the sender CR performs an attempt to mate." ``angle`` is
    the normalized angle and [send_lo, send_hi] the sending range in it ([0.25, 0.75]).
    """
    return (sender and action == STOP_OR_SEND and feature == FACE_FEATURE
            and send_lo <= angle <= send_hi)
