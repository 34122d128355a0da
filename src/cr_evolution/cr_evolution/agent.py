"""One colony robot's agent, on its own: what a robot's learner node runs. ROS-free.

The array engine (``cr_evolution.engine``) keeps every agent of a colony in one bank of
learners. On a robot, the agent is alone: :class:`ColonyAgent` holds its two learners (forage
and mate) in a bank of its own and runs the engine's own compiled code on it --
``engine.decide`` (stages 2 and 3: the behaviour its energy selects, the shaping reward, the
learner's step), ``engine.agent_mated``, ``engine.agent_captured`` and
``engine.birth_learners`` -- with the colony's seed and colony number and the agent's id as
the engine has them, so its draws, its learning and its decisions are those of the same agent
in the array engine, given the same energy and the same view.

Only Darwinian inheritance runs this way: a Lamarckian offspring starts from its parent's
weights, which are in another robot.
"""
from __future__ import annotations

import dataclasses

from cr_learner.actions import WHEELS_M_S
from cr_learner.sarsa import LearnerBank
from cr_sim.config import Config
import numpy as np

from . import engine
from .colony import settings_array
from .genome import check_genome, N_GENES


class ColonyAgent:
    """The agent of one robot of colony ``colony`` of a run with ``seed`` under ``config``
    (``cr_evolution.config.load``); :meth:`born` gives it its genome and id.
    """

    def __init__(self, config: Config, seed: int, colony: int):
        if config['evolution.inheritance'] != 'darwinian':
            raise ValueError('a robot alone runs Darwinian inheritance only (a Lamarckian '
                             "offspring starts from its parent's weights, in another robot)")
        mate = config.learners(True)[0]                      # the sender: action 0 sends
        forage = dataclasses.replace(mate, role='receiver')  # action 0 stops
        self.bank = LearnerBank([forage, mate], [int(seed)] * 2, [int(colony)] * 2,
                                [engine.LEARNER_OWNER] * 2)
        self.settings = settings_array(config)
        self.RF = np.zeros((1, 1, engine.ROBOT_FLOATS))
        self.RI = np.zeros((1, 1, engine.ROBOT_INTS), dtype=np.int64)
        self.genomes = np.zeros((1, 1, N_GENES))
        self.commands = np.zeros((1, 1, 2))
        self.agent = -1

    @property
    def genome(self) -> np.ndarray:
        return self.genomes[0, 0]

    @property
    def behaviour(self) -> int:
        """The behaviour taken up (``engine.FORAGE``, ``engine.MATE``; -1: none yet)."""
        return int(self.RI[0, 0, engine.MODULE])

    def born(self, genes, agent: int) -> None:
        """Agent ``agent`` with ``genes`` starts in this robot: zero weights and visit counts."""
        reason = check_genome(genes)
        if reason is not None:
            raise ValueError(f'genome refused ({reason}): {list(genes)!r}')
        genes = np.asarray(genes, dtype=float)
        self.genomes[0, 0] = genes
        self.agent = int(agent)
        engine.birth_learners(0, 0, self.genomes[0, 0], -1, self.agent, self.bank.arrays(),
                              self.RF, self.RI, self.settings, 1)

    def step(self, energy: float, seen) -> tuple[int, bool, int]:
        """One control step with the robot's ``energy`` and what it sees (the 8 values of
        ``cr_sim.colony.look``): (action, attempt, behaviour).
        """
        if self.agent < 0:
            raise RuntimeError('no agent born in this robot yet')
        view = np.asarray(seen, dtype=float)
        if view.shape != (8,) or not 0.0 <= energy <= 1.0:
            raise ValueError(f'a step needs an energy in [0, 1] and the 8 values of a view, '
                             f'got {energy!r} and shape {view.shape}')
        self.RF[0, 0, engine.ENERGY] = energy
        self.RI[0, 0, engine.ATTEMPT] = 0
        m = engine.decide(0, 0, self.bank.arrays(), self.RF, self.RI, self.genomes,
                          view, WHEELS_M_S, self.commands)
        action = int(self.bank.state[m]['action'])
        return action, bool(self.RI[0, 0, engine.ATTEMPT]), int(m)

    def mated(self) -> None:
        """The robot mated: the mate learner, when active, gets its +1 (terminal)."""
        engine.agent_mated(0, 0, self.bank.arrays(), self.RF, self.RI, 1)

    def captured(self) -> None:
        """The robot captured a pack: the forage learner, when active, gets its +1."""
        engine.agent_captured(0, 0, self.bank.arrays(), self.RF, self.RI, 1)
