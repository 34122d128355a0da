"""Genes over the IR link: one colony robot's side of a mating's handshake. ROS-free.

When the colony's simulator has found a mating -- robot i's mate learner attempted towards
robot j, and the IR link works both ways (``cr_evolution.engine.mating_of``) -- it tells
both robots (their MATED events, i's marked as the initiator), and the two exchange their
genomes over IR with the colony's handshake (``cr_ir_link.peer.PeerHandshake``)::

    initiator i                          responder j
      | REQUEST(seq, i's genome)  --->     |
      |     <--- ACKNOWLEDGE(seq, j's genome)
      | CONFIRM(seq)              --->     |     success on both sides

Each frame is authenticated with the colony's key (HMAC-SHA256) and carries its sender's
session epoch and sequence (no replay); its payload is the sender's genome as
``cr_evolution.genome.encode_genome`` gives it: versioned, at most ``MAX_PAYLOAD_BYTES``.
The simulator is only the channel: it relays the frames between the two robots of the
mating and nothing else. When a robot's handshake succeeds it decodes the partner's genome
(``decode_genome``); what it received -- the genes, or the reason it refused them (too
large, not JSON, another version, the wrong length, not finite, out of range) -- it reports
to the simulator, which makes the offspring from it (``ColonyWorld.mate``): a refused genome
is counted as the array engine counts a corrupt one and never enters the colony. A forged,
replayed or misaddressed frame is refused by the handshake, counted
(``frames_rejected_<reason>``), and changes nothing.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

from cr_evolution.genome import decode_genome, encode_genome
from cr_ir_link.peer import PeerHandshake
from cr_ir_link.protocol import Frame
import numpy as np

#: s a half-finished exchange waits for the partner's next frame (of the step's time: the
#: lockstep clock stands still while a mating's frames are relayed).
TIMEOUT_S = 1.0


def ir_id(robot: int) -> int:
    """The IR id of robot index ``robot`` (/cr1 is robot 0, IR id 1)."""
    return robot + 1


@dataclass(frozen=True)
class Received:
    """What a robot received over IR in one mating: the partner's genome, or why not."""

    partner: int                      #: the partner's robot index
    genes: Optional[np.ndarray]       #: None when refused
    reason: str                       #: '' when taken, else decode_genome's reason
    stamp_ns: int                     #: the mating's step (the handshake's attempt stamp)


class GenomeLink:
    """Robot ``robot``'s IR link in a colony of ``n_robots``, carrying its genome."""

    def __init__(self, robot: int, n_robots: int, key: bytes, epoch: int):
        self.robot = robot
        self.link = PeerHandshake(ir_id(robot), [ir_id(r) for r in range(n_robots)],
                                  TIMEOUT_S, b'{}', 0.0, key=key, epoch=epoch)
        self.refused: dict[str, int] = {}

    def carry(self, genes: Sequence[float]) -> None:
        """From now on the payload is this genome (an agent born in the robot)."""
        self.link.payload = encode_genome(genes)

    def initiate(self, stamp_ns: int) -> list[Frame]:
        """The REQUEST of this robot's mating stamped ``stamp_ns`` (its step)."""
        frames, _ = self.link.on_attempt(stamp_ns, stamp_ns)
        return frames

    def on_frame(self, frame: Frame, now_ns: int) -> tuple[list[Frame], Optional[Received]]:
        """A frame the channel delivered: the frames to send back, and what was received
        when the handshake has succeeded with it (None otherwise).
        """
        frames, outcomes = self.link.on_frame(frame, now_ns)
        received = None
        for outcome in outcomes:
            if not outcome.success:
                continue
            genes, reason = decode_genome(outcome.partner_payload)
            if reason:
                self.refused[reason] = self.refused.get(reason, 0) + 1
            received = Received(outcome.partner_id - 1, genes, reason, outcome.stamp_ns)
        return frames, received

    def counters(self) -> dict[str, int]:
        """The handshake's counts and the genomes refused, by reason (``genome_<reason>``)."""
        return {**self.link.counters.as_dict(),
                **{f'genome_{k}': v for k, v in self.refused.items()}}
