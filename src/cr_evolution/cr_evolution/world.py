"""A colony's world with its agents elsewhere: what the colony's simulator runs. ROS-free.

:class:`ColonyWorld` is one colony of the array engine (a ``ColonyBatch`` of one) without
its agents' decisions: each step it runs the engine's own stages -- ``engine.observe`` (what
every robot sees), then the agents' decisions it is given (:meth:`ColonyWorld.decisions`),
``engine.matings`` and ``engine.world_after`` (drive, energy, captures, deaths, births, the
report) -- and returns, in order, what happened to each agent (:data:`engine.EV_MATED`,
``EV_BORN``, ``EV_CAPTURED``), for the agents to learn from. The engine's bank of learners is
kept as a shadow that nothing reads: the agents' learners are theirs
(``cr_evolution.agent.ColonyAgent``).

With agents that are ``ColonyAgent`` s given those events in order, a colony run this way is
the array engine's run of the same seed and colony, step for step (Darwinian inheritance:
the agents' learning never depends on another robot's weights, so the order in which the
agents hear of their events within a step does not matter).
"""
from __future__ import annotations

from typing import Sequence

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
        self.events[0, 0] = 0
        engine.observe(0, b.poses, b.commands, b.batteries, b.RI, b.seen, b.cp, b.camera,
                       b.seed, b.CI, self.scratch)
        return [(i, float(b.RF[0, i, engine.ENERGY]), b.seen[0, i].copy())
                for i in range(b.n_robots) if b.RI[0, i, engine.ALIVE]]

    def decisions(self, decided: Sequence[tuple[int, int, bool, int]]) -> list[tuple]:
        """Stages 2 to 5 with the agents' (robot, action, attempt, behaviour) of this step,
        one for every live robot; what happened to the agents, in order: (kind, robot,
        agent, other) rows of the engine's event log (a birth's genome is
        :meth:`genome` of its robot).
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
        for robot, action, attempt, behaviour in decided:
            b.commands[0, robot] = WHEELS_M_S[action]
            b.RI[0, robot, engine.ATTEMPT] = int(attempt)
            b.RI[0, robot, engine.MODULE] = behaviour
            if behaviour == engine.FORAGE:
                b.CI[0, engine.W_FORAGE_STEPS] += 1
        bank = b.bank.arrays()
        engine.matings(0, bank, b.poses, b.RF, b.RI, b.CI, b.genomes, b.seen, b.settings, b.cp,
                       b.ir, b.seed, self.scratch, self.events)
        engine.world_after(0, bank, b.poses, b.commands, b.batteries, b.placements, b.RF,
                           b.RI, b.CI, b.CF, b.genomes, b.seen, b.reports, b.wp, b.cp,
                           b.settings, b.seed, self.scratch, self.events)
        n = int(self.events[0, 0])
        return [tuple(int(v) for v in row) for row in self.events[1:n + 1]]

    def genome(self, robot: int) -> np.ndarray:
        return self.batch.genomes[0, robot].copy()
