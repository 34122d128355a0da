"""The order of a colony robot's inputs: ROS-free.

A robot hears two streams from the colony's simulator: its views, one per step, and its
events (mated, captured, born), numbered from 1. DDS keeps each stream in order but not the
two against each other, and a view's decision depends on every event before it (a newborn
decides with its new genome, a learner that mated has ended its episode). Each view therefore
says how many events came before it (``ColonyView.events``); :class:`Inbox` applies the
events strictly in sequence, once each, and tells when a view may be acted on.

:class:`Barrier` is the simulator's side of a step: the agent each live robot carries, the
decisions and wheel commands in, and why one is refused.
"""
from __future__ import annotations

from typing import Callable, Optional

from cr_evolution.genome import check_genome

#: The behaviours of a decision (ColonyDecision.FORAGE, .MATE; cr_evolution.engine).
BEHAVIOURS = (0, 1)
#: Primitive actions (cr_learner.actions: the paper's 9).
N_ACTIONS = 9


def newborn_genes(event, reject: Callable[[str, str], None]) -> Optional[list]:
    """The genes of a BORN event (cr_interfaces/ColonyEvent), or None when they are out of
    their ranges or malformed (cr_evolution.genome.check_genome): then ``reject('genome',
    detail)`` has counted it.
    """
    genes = list(event.genome)
    reason = check_genome(genes)
    if reason is not None:
        reject('genome', f'agent {event.agent}: {reason}: {genes}')
        return None
    return genes


class Inbox:
    """Events applied in sequence, each once; later ones wait their turn.

    ``apply(event)`` returns whether it took the event: one it refused (a forged genome, say)
    does not use up its sequence number, so the simulator's event of that number still comes
    through; only an event taken is counted as applied.
    """

    def __init__(self, apply: Callable[[object], bool]):
        self.apply = apply
        self.applied = 0
        self.waiting: dict[int, list] = {}
        self.repeated = 0

    def put(self, sequence: int, event) -> None:
        if sequence <= self.applied:
            self.repeated += 1          # the simulator's history handed again: applied once
            return
        self.waiting.setdefault(sequence, []).append(event)
        while self.applied + 1 in self.waiting:
            candidates = self.waiting[self.applied + 1]
            took = False
            while candidates and not took:
                took = bool(self.apply(candidates.pop(0)))
            if not took:
                del self.waiting[self.applied + 1]
                return                  # refused: the simulator's own of that number comes
            self.applied += 1
            self.repeated += len(self.waiting.pop(self.applied))

    def ready_for(self, events_before: int) -> bool:
        """Every event sent before a view that says ``events_before`` has been applied."""
        return self.applied >= events_before


class Barrier:
    """One step of the colony's lockstep: from each live robot, its agent's decision and, when
    ``drives``, its wheels' command of the step.
    """

    def __init__(self, drives: bool = False):
        self.step = -1
        self.with_drives = drives
        self.agents: dict[int, int] = {}        # robot -> the agent expected to decide
        self.decided: dict[int, tuple] = {}     # robot -> (action, attempt, behaviour)
        self.drives: dict[int, tuple] = {}      # robot -> (right, left) wheel speeds, m/s

    def begin(self, step: int, agents: dict[int, int]) -> None:
        self.step, self.agents, self.decided, self.drives = int(step), dict(agents), {}, {}

    def answered(self, robot: int) -> bool:
        return robot in self.decided and (not self.with_drives or robot in self.drives)

    @property
    def missing(self) -> list[int]:
        return [r for r in self.agents if not self.answered(r)]

    @property
    def complete(self) -> bool:
        return bool(self.agents) and not self.missing

    def offer(self, robot: int, step: int, agent: int, action: int, attempt: bool,
              behaviour: int) -> Optional[str]:
        """Take robot ``robot``'s decision; the reason it is refused, or None.

        Reasons: ``stale`` (an earlier step's: a retransmission answered twice, not a fault),
        ``future`` (a step not sent yet), ``foreign`` (no live robot of the colony),
        ``wrong_agent`` (not the agent living in it), ``action`` / ``behaviour`` (out of
        range). A decision repeated for the open step is taken once (``None``, the first
        stays).
        """
        why = self._turn(robot, step)
        if why is not None:
            return why
        if agent != self.agents[robot]:
            return 'wrong_agent'
        if not 0 <= action < N_ACTIONS:
            return 'action'
        if behaviour not in BEHAVIOURS:
            return 'behaviour'
        self.decided.setdefault(robot, (int(action), bool(attempt), int(behaviour)))
        return None

    def drive(self, robot: int, step: int, right: float, left: float) -> Optional[str]:
        """Take robot ``robot``'s wheel command of step ``step`` (checked by the caller);
        ``stale``, ``future`` or ``foreign`` as :meth:`offer`; a repeat is taken once.
        """
        why = self._turn(robot, step)
        if why is not None:
            return why
        self.drives.setdefault(robot, (float(right), float(left)))
        return None

    def _turn(self, robot: int, step: int) -> Optional[str]:
        """Why an answer of ``robot`` for ``step`` is not one of the open step's, or None."""
        if step < self.step:
            return 'stale'
        if step > self.step:
            return 'future'
        if robot not in self.agents:
            return 'foreign'
        return None

    def decisions(self) -> list[tuple[int, int, bool, int]]:
        """(robot, action, attempt, behaviour) of every live robot, in robot order."""
        return [(r, *self.decided[r]) for r in sorted(self.agents)]
