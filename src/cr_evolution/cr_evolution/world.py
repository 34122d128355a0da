"""A colony's world with its agents elsewhere: what the colony's simulator runs. ROS-free.

:class:`ColonyWorld` is one colony of the array engine (a ``ColonyBatch`` of one) without
its agents' decisions: each step it runs the engine's own stages -- ``engine.observe`` (what
every robot sees), then the agents' decisions it is given (:meth:`ColonyWorld.decisions`),
``engine.matings`` and ``engine.world_after`` (drive, energy, captures, deaths, births, the
report) -- and returns, in order, what happened to each agent (:data:`engine.EV_MATED`,
``EV_BORN``, ``EV_CAPTURED``), for the agents to learn from. A step also runs in its phases
(:meth:`ColonyWorld.begin`, then :meth:`~ColonyWorld.next_mating` and
:meth:`~ColonyWorld.mate` for each mating, then :meth:`~ColonyWorld.end`), so that each
partner's genome can be the one the other received over IR (the colony's graph). The
engine's bank of learners is kept as a shadow that nothing reads: the agents' learners are
theirs (``cr_evolution.agent.ColonyAgent``).

With agents that are ``ColonyAgent`` s given those events in order, a colony run this way is
the array engine's run of the same seed and colony, step for step (Darwinian inheritance:
the agents' learning never depends on another robot's weights, so the order in which the
agents hear of their events within a step does not matter).
"""
from __future__ import annotations

from typing import Mapping, Sequence

from cr_learner.actions import WHEELS_M_S
from cr_sim.config import Config
import numpy as np

from . import engine
from .colony import ColonyBatch


class ColonyWorld:
    """Colony ``colony`` of ``seed`` under ``config``, for up to ``steps`` steps."""

    def __init__(self, config: Config, seed: int, colony: int, steps: int):
        if config['evolution.inheritance'] != 'darwinian':
            raise ValueError('a colony of separate agents runs Darwinian inheritance only')
        self.batch = b = ColonyBatch(config, seed, [colony], steps)
        self.scratch = engine.new_scratch(b.n_robots, int(b.cp['vision_cells']),
                                          b.batteries.shape[1], b.grid_cells)
        self.events = engine.new_events(b.n_robots)
        self._next = 0          # stage 4 goes on from this robot
        self._read = 0          # events of the step's log handed out so far

    @property
    def n_robots(self) -> int:
        return self.batch.n_robots

    def agents_born(self) -> list[tuple[int, int, np.ndarray]]:
        """(robot, agent, genome) of every live agent: the colony's first agents."""
        b = self.batch
        return [(i, int(b.RI[0, i, engine.AGENT]), b.genomes[0, i].copy())
                for i in range(b.n_robots) if b.RI[0, i, engine.ALIVE]]

    def observe(self) -> list[tuple[int, float, np.ndarray]]:
        """Stage 1: (robot, energy, what it sees) of every live robot, in robot order."""
        b = self.batch
        self.events[0, 0] = 0              # the step's event log, none handed out yet
        self._read = 0
        engine.observe(0, b.poses, b.commands, b.batteries, b.RI, b.seen, b.cp, b.camera,
                       b.seed, b.CI, self.scratch)
        return [(i, float(b.RF[0, i, engine.ENERGY]), b.seen[0, i].copy())
                for i in range(b.n_robots) if b.RI[0, i, engine.ALIVE]]

    def decisions(self, decided: Sequence[tuple[int, int, bool, int]]) -> list[tuple]:
        """Stages 2 to 5 with the agents' (robot, action, attempt, behaviour) of this step,
        one for every live robot, each mating's partners receiving each other's genome as
        it is; what happened to the agents, in order: (kind, robot, agent, other) rows of
        the engine's event log (a birth's genome is :meth:`genome` of its robot).
        """
        self.begin(decided)
        events = []
        while (pair := self.next_mating(events)) is not None:
            i, j = pair
            self.mate(i, j, self.genome(j), self.genome(i), events=events)
        return self.end(events)

    # -- a step in its phases, for genomes that travel (the colony's graph: over IR) ------
    def begin(self, decided: Sequence[tuple[int, int, bool, int]],
              drives: Mapping[int, tuple[float, float]] | None = None) -> None:
        """Stages 2 and 3: the agents' decisions of this step (:meth:`decisions`); ``drives``:
        each robot's (right, left) wheel speeds, m/s, as its wheels commanded them (a robot's
        driver), instead of its action's (Table I).
        """
        b = self.batch
        alive = {i for i in range(b.n_robots) if b.RI[0, i, engine.ALIVE]}
        if sorted(r for r, _, _, _ in decided) != sorted(alive):
            raise ValueError(f'one decision per live robot {sorted(alive)}, got '
                             f'{sorted(r for r, _, _, _ in decided)}')
        for robot, action, attempt, behaviour in decided:
            if not (isinstance(action, (int, np.integer)) and 0 <= action < len(WHEELS_M_S)
                    and behaviour in (engine.FORAGE, engine.MATE)):
                raise ValueError(f'robot {robot}: action must be in 0..{len(WHEELS_M_S) - 1} '
                                 f'and behaviour forage (0) or mate (1), got {action!r}, '
                                 f'{behaviour!r}')
        if drives is not None and sorted(drives) != sorted(alive):
            raise ValueError(f'one wheel command per live robot {sorted(alive)}, got '
                             f'{sorted(drives)}')
        for robot, action, attempt, behaviour in decided:
            b.commands[0, robot] = WHEELS_M_S[action] if drives is None else drives[robot]
            b.RI[0, robot, engine.ATTEMPT] = int(attempt)
            b.RI[0, robot, engine.MODULE] = behaviour
            if behaviour == engine.FORAGE:
                b.CI[0, engine.W_FORAGE_STEPS] += 1
        self._next = 0          # stage 4 goes on from this robot

    def next_mating(self, events: list) -> tuple[int, int] | None:
        """Stage 4, one mating at a time, in robot order: the next (i, j) that mate (i
        attempted), their counts and +1 done (``engine.mate_begin``), their MATED events
        appended to ``events``; None when this step has no more. Each must be finished by
        :meth:`mate` before the next is asked for.
        """
        b = self.batch
        for i in range(self._next, b.n_robots):
            j = engine.mating_of(0, i, b.poses, b.RI, b.CI, b.seen, b.ir, b.seed)
            if j >= 0:
                self._next = i + 1
                engine.mate_begin(0, i, j, b.bank.arrays(), b.RF, b.RI, b.CI, b.cp,
                                  b.n_robots, self.events)
                events.extend(self._new_events())
                return i, j
        self._next = b.n_robots
        return None

    def mate(self, i: int, j: int, received_by_i, received_by_j, taken_by_i: bool = True,
             taken_by_j: bool = True, events: list | None = None) -> None:
        """The genomes of the mating (i, j): what each partner received from the other
        (``taken_by_*``: its link and learner accepted it; a refused one is counted as the
        engine counts a corrupt one); the births it gives are appended to ``events``.
        """
        b = self.batch
        bank = b.bank.arrays()
        scratch = self.scratch[6]
        for p, received, taken in ((i, received_by_i, taken_by_i),
                                   (j, received_by_j, taken_by_j)):
            genes = scratch[0]
            genes[:] = received if taken else np.nan
            engine.mate_side(0, p, i, j, genes, bool(taken), bank, b.RF, b.RI, b.CI,
                             b.genomes, b.settings, b.cp, b.seed, b.n_robots, scratch[1],
                             self.events)
        if events is not None:
            events.extend(self._new_events())

    def end(self, events: list | None = None) -> list[tuple]:
        """Stage 5 (drive, energy, captures, deaths, births, the report): ``events`` (what
        the step's matings gave) and then what happened in it, in order.
        """
        b = self.batch
        engine.world_after(0, b.bank.arrays(), b.poses, b.commands, b.batteries, b.placements,
                           b.RF, b.RI, b.CI, b.CF, b.genomes, b.seen, b.reports, b.wp, b.cp,
                           b.settings, b.seed, self.scratch, self.events)
        return [*(events or []), *self._new_events()]

    def _new_events(self) -> list[tuple]:
        n = int(self.events[0, 0])
        rows = [tuple(int(v) for v in row) for row in self.events[self._read + 1:n + 1]]
        self._read = n
        return rows

    def genome(self, robot: int) -> np.ndarray:
        return self.batch.genomes[0, robot].copy()
