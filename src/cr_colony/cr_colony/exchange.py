"""The colony simulator's side of genes over IR: the open matings' exchanges. ROS-free.

A mating (i, j) found at a step opens an exchange: from then on the simulator relays the
frames of i to j and of j to i (:meth:`Exchanges.partner`) and takes each one's report of the
genome it received (:meth:`Exchanges.report`); with both reports the exchange is complete and
the offspring can be made. In lockstep one exchange is open at a time (the step waits for
it); in realtime several may be, and a robot that mates again while its exchange is still
open abandons it (no offspring: the handshake of its new mating supersedes the old one, as
``cr_ir_link.peer.PeerHandshake`` does).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence

from cr_evolution.genome import check_genome
import numpy as np


@dataclass
class Exchange:
    """One mating's exchange: its step, partners, their agents, what each reported."""

    step: int
    i: int
    j: int
    agents: dict[int, int]
    received: dict[int, tuple[bool, Optional[np.ndarray]]] = field(default_factory=dict)
    #: the last frame each partner sent (sent to the other again when a report is late)
    last_frames: dict[int, object] = field(default_factory=dict)

    def other(self, robot: int) -> int:
        return self.j if robot == self.i else self.i

    @property
    def complete(self) -> bool:
        return len(self.received) == 2


class Exchanges:
    """The open exchanges, by robot."""

    def __init__(self):
        self.by_robot: dict[int, Exchange] = {}
        self.abandoned = 0

    def begin(self, step: int, i: int, j: int, agents: dict[int, int]) -> Exchange:
        """The exchange of the mating (i, j) of ``step``; one either robot still had open is
        abandoned (counted).
        """
        for r in (i, j):
            old = self.by_robot.get(r)
            if old is not None:
                self.abandoned += 1
                self.close(old)
        exchange = Exchange(int(step), int(i), int(j), {int(k): int(v) for k, v in agents.items()})
        self.by_robot[i] = self.by_robot[j] = exchange
        return exchange

    def partner(self, robot: int) -> Optional[int]:
        """Where a frame of ``robot`` goes: its open exchange's other robot, else None."""
        exchange = self.by_robot.get(robot)
        return None if exchange is None else exchange.other(robot)

    def relay(self, robot: int, frame) -> Optional[int]:
        """A frame ``robot`` sent: where it goes (None: no exchange of it is open), kept as
        its last frame, to be sent again when a report is late.
        """
        exchange = self.by_robot.get(robot)
        if exchange is None:
            return None
        exchange.last_frames[robot] = frame
        return exchange.other(robot)

    def report(self, robot: int, step: int, agent: int, partner: int, accepted: bool,
               genes: Sequence[float]) -> tuple[Optional[str], Optional[Exchange]]:
        """Robot ``robot``'s report: (why it is refused, or None; the exchange when this
        report completed it). ``'ignored'``: no exchange of it is open, or it has reported
        already (a report sent again: taken once).
        """
        exchange = self.by_robot.get(robot)
        if exchange is None or robot in exchange.received:
            return 'ignored', None
        if step != exchange.step or agent != exchange.agents[robot] or \
                partner != exchange.other(robot):
            return (f'step {step}, agent {agent}, partner {partner} (open: step '
                    f'{exchange.step}, agent {exchange.agents[robot]}, partner '
                    f'{exchange.other(robot)})'), None
        if accepted and check_genome(list(genes)) is not None:
            return f'genome {check_genome(list(genes))}: {list(genes)}', None
        exchange.received[robot] = (bool(accepted),
                                    np.array(genes, float) if accepted else None)
        if not exchange.complete:
            return None, None
        self.close(exchange)
        return None, exchange

    def close(self, exchange: Exchange) -> None:
        for r in (exchange.i, exchange.j):
            if self.by_robot.get(r) is exchange:
                del self.by_robot[r]

    @property
    def open_exchanges(self) -> list[Exchange]:
        seen = []
        for exchange in self.by_robot.values():
            if exchange not in seen:
                seen.append(exchange)
        return seen
