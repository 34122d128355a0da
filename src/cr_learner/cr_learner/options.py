"""The three options of section IV-B, after Sutton, Precup and Singh's option framework.

An option is (initiation set I, policy pi, termination condition). Here all three have I equal
to the whole state space and a timeout of ``config.option_timeout`` (5) primitive steps:

* rotate-to-target: rotate left (index 1, the paper's action 2) when the target's angle is
  negative (normalized < 0.5), otherwise rotate right (index 5); terminates when the angle is
  within [-pi/10, pi/10], i.e. normalized [0.4, 0.6].
* move-back: straight back (index 7); terminates when the size state is > 0.35.
* move-forward: straight ahead (index 3); terminates when the size state is < 0.6.

The state is that of whichever target is seen (face, else LED), normalized to [0, 1].
How an option is run -- at least one primitive step, the termination condition checked in the
states after each step, the timeout, the end on a loss of vision -- is :meth:`Option.ends`
together with ``cr_learner.agent.Agent``.
"""
from __future__ import annotations

from cr_common.observation import normalized_angle

from .actions import (MOVE_BACK, MOVE_FORWARD, ROTATE_LEFT, ROTATE_RIGHT, ROTATE_TO_TARGET,
                      STRAIGHT_AHEAD, STRAIGHT_BACK)
from .config import LearnerConfig


class Option:
    """Base of the three options: ``index`` is its action index (9..11) in the Q table."""

    index: int = -1
    name: str = ''

    def __init__(self, timeout: int) -> None:
        self.timeout = timeout

    def can_start(self, angle: float, size: float) -> bool:
        """Initiation set I: the whole state space for all three options (section IV-B)."""
        return True

    def policy(self, angle: float, size: float) -> int:
        """The pre-designed policy pi: the primitive action to execute in state s."""
        raise NotImplementedError

    def terminates(self, angle: float, size: float) -> bool:
        """The termination condition in state s (without the timeout)."""
        raise NotImplementedError

    def ends(self, steps: int, angle: float, size: float) -> bool:
        """Does the option end in state s after ``steps`` (>= 1) primitive steps?

        True on the timeout or the termination condition; never checked before the first
        step, so an option always executes at least one primitive action.
        """
        return steps >= self.timeout or self.terminates(angle, size)


class RotateToTarget(Option):
    index = ROTATE_TO_TARGET
    name = 'rotate_to_target'

    def __init__(self, timeout: int, half_angle: float) -> None:
        super().__init__(timeout)
        self.lo = normalized_angle(-half_angle)   # 0.4 for pi/10
        self.hi = normalized_angle(half_angle)    # 0.6

    def policy(self, angle: float, size: float) -> int:
        # Negative angle (target on the left, below 0.5) -> rotate left; else rotate right.
        return ROTATE_LEFT if angle < 0.5 else ROTATE_RIGHT

    def terminates(self, angle: float, size: float) -> bool:
        return self.lo <= angle <= self.hi


class MoveBack(Option):
    index = MOVE_BACK
    name = 'move_back'

    def __init__(self, timeout: int, target: float) -> None:
        super().__init__(timeout)
        self.target = target

    def policy(self, angle: float, size: float) -> int:
        return STRAIGHT_BACK

    def terminates(self, angle: float, size: float) -> bool:
        return size > self.target


class MoveForward(Option):
    index = MOVE_FORWARD
    name = 'move_forward'

    def __init__(self, timeout: int, target: float) -> None:
        super().__init__(timeout)
        self.target = target

    def policy(self, angle: float, size: float) -> int:
        return STRAIGHT_AHEAD

    def terminates(self, angle: float, size: float) -> bool:
        return size < self.target


def make_options(config: LearnerConfig) -> tuple[Option, ...]:
    """The three options in index order 9, 10, 11, parameterized by ``config``."""
    return (RotateToTarget(config.option_timeout, config.rotate_target_half_angle),
            MoveBack(config.option_timeout, config.move_back_target),
            MoveForward(config.option_timeout, config.move_forward_target))
