"""A reader deaf to the simulator: the lockstep step sent again and again, and a node that
hears none of it (ROS-free; cr_bringup.graph_run acts on it).

A node process that lives on when a writer it reads is SIGKILLed and started again sometimes
never hears the new writer: Fast DDS's shared-memory transport can leave a live reader deaf to
a participant that replaced a killed one (eProsima/Fast-DDS issues 5053 and 5469; the suite
caught ``/cr2/vision`` deaf to a restarted simulator for 600 s while ``/cr1/vision`` and the
recorder heard it). Nothing inside the deaf process can tell: no message is late, none comes.
Outside it the sign is plain: the simulator sends the open step's images again and again
(cr_sim.lockstep), the other robot's vision counts each repeat, and this one counts none.

:class:`DeafWatch` reads the /diagnostics reports (string values, as they arrive) and names
such a reader once per stalled step; the supervisor kills it and starts it again, as it would
a node that died.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

#: repeats of one open step (the simulator's ``step_retransmits``) that a reader must have
#: heard none of, while another reader heard them, to be deaf: with the simulator's default
#: ``retransmit_after`` of 0.5 s (0.5, 1.0, 1.5 ... s apart) 5 s of silence or more.
DEAF_REPEATS = 4


def _int(report: Mapping[str, str], key: str) -> int:
    try:
        return int(float(report.get(key, 0)))
    except (TypeError, ValueError):
        return 0


@dataclass
class _Stall:
    step: tuple          # which step is open: (trials, steps) of the simulator's report
    repeats: int         # its step_retransmits when the stall was first seen
    counts: dict         # reader -> its counter then
    blamed: set = field(default_factory=set)


class DeafWatch:
    """Which readers heard none of the repeats of a stalled step.

    ``readers``: node (fully qualified name) -> the /diagnostics counter that rises with each
    message it hears from the simulator (a vision node's ``images``).
    """

    def __init__(self, readers: Mapping[str, str], repeats: int = DEAF_REPEATS):
        if repeats < 1:
            raise ValueError(f'repeats must be at least 1, got {repeats}')
        self.readers = dict(readers)
        self.repeats = int(repeats)
        self.stall: _Stall | None = None

    def update(self, simulator: Mapping[str, str],
               reports: Mapping[str, Mapping[str, str]]) -> list[str]:
        """The readers deaf as of these reports (each named once per stalled step): the
        simulator has repeated its open step ``repeats`` times since the stall was first
        seen, another reader's counter rose meanwhile, and theirs did not change.
        """
        repeats = _int(simulator, 'step_retransmits')
        if _int(simulator, 'step_open') != 1 or repeats == 0:
            self.stall = None
            return []
        counts = {r: _int(reports.get(r, {}), key) for r, key in self.readers.items()}
        step = (_int(simulator, 'trials'), _int(simulator, 'steps'))
        if self.stall is None or self.stall.step != step or repeats < self.stall.repeats:
            self.stall = _Stall(step, repeats, counts)
            return []
        if repeats - self.stall.repeats < self.repeats:
            return []
        heard = {r for r in self.readers if counts[r] != self.stall.counts[r]}
        if not heard:
            return []            # nobody hears the repeats: the simulator's side, not a reader's
        deaf = sorted(r for r in self.readers if r not in heard and r not in self.stall.blamed)
        self.stall.blamed.update(deaf)
        return deaf
