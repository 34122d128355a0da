"""The three options of section IV-B, after Sutton, Precup and Singh's option framework.

An option is (initiation set I, policy pi, termination condition). Here all three have I equal
to the whole state space and a timeout of ``option_timeout`` (5) primitive steps:

* rotate-to-target: rotate left (index 1, the paper's action 2) when the target's angle is
  negative (normalized < 0.5), otherwise rotate right (index 5); terminates when the angle is
  within [-pi/10, pi/10], i.e. normalized [0.4, 0.6].
* move-back: straight back (index 7); terminates when the size state is > 0.35.
* move-forward: straight ahead (index 3); terminates when the size state is < 0.6.

The state is that of whichever target is seen (face, else LED), normalized to [0, 1]. An
option always executes at least one primitive: its termination is checked in the states after
each of its steps (:func:`option_ends`); how it starts, runs and ends inside a learner (and
on a loss of vision) is ``cr_learner.sarsa``.

The thresholds come from the learner's parameter record (``cr_learner.sarsa.PARAMS_DTYPE``):
``rotate_lo``, ``rotate_hi``, ``back_target``, ``forward_target``, ``option_timeout``.
"""
from __future__ import annotations

from cr_common.jit import jit

from .actions import (MOVE_BACK, MOVE_FORWARD, ROTATE_LEFT, ROTATE_RIGHT, ROTATE_TO_TARGET,
                      STRAIGHT_AHEAD, STRAIGHT_BACK)

OPTION_NAMES = {ROTATE_TO_TARGET: 'rotate_to_target', MOVE_BACK: 'move_back',
                MOVE_FORWARD: 'move_forward'}


@jit
def can_start(option, angle, size):
    """Initiation set I: the whole state space for all three options (section IV-B)."""
    return True


@jit
def option_policy(option, angle, size):
    """The pre-designed policy pi of ``option``: the primitive action to execute in state s."""
    if option == ROTATE_TO_TARGET:
        # a negative angle (target on the left, below 0.5) -> rotate left; else rotate right
        return ROTATE_LEFT if angle < 0.5 else ROTATE_RIGHT
    if option == MOVE_BACK:
        return STRAIGHT_BACK
    return STRAIGHT_AHEAD


@jit
def option_terminates(option, angle, size, p):
    """The termination condition of ``option`` in state s (without the timeout)."""
    if option == ROTATE_TO_TARGET:
        return p.rotate_lo <= angle <= p.rotate_hi
    if option == MOVE_BACK:
        return size > p.back_target
    return size < p.forward_target


@jit
def option_ends(option, steps, angle, size, p):
    """Does ``option`` end in state s after ``steps`` (>= 1) primitive steps?

    True on the timeout or the termination condition; never checked before the first step.
    """
    return steps >= p.option_timeout or option_terminates(option, angle, size, p)
