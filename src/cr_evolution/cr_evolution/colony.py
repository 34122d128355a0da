"""K colonies x N robots as arrays: :class:`ColonyBatch` builds, runs, saves and resumes them.

Colony ``k`` of a batch with seed ``s`` draws every random number from the streams of
``(s, k)`` (``cr_common.seeding``), so its history depends only on (configuration, s, k): the
same alone or in a batch of any size, in any process, and however the steps are cut into
calls (:meth:`ColonyBatch.run` runs ``chunk`` steps per call of the compiled
``cr_evolution.engine.run_colonies``). Every agent has two learners in one
``cr_learner.sarsa.LearnerBank`` (forage and mate; ``learner_index``).

:meth:`ColonyBatch.save` writes every array to one ``.npz`` (no pickle) with the
configuration's digest; :meth:`ColonyBatch.load` refuses a file of another configuration,
seed or colonies, so a resumed run goes on exactly as if it had never stopped.
"""
from __future__ import annotations

import dataclasses
import math
import os
from typing import Callable, Optional, Sequence

from cr_common.seeding import check_key, WORLD
from cr_learner.actions import WHEELS_M_S
from cr_learner.sarsa import LearnerBank
from cr_sim import colony as colony_world
from cr_sim.config import Config
from cr_sim.world import place_uniform
import numpy as np

from . import engine
from .genome import (GENE_NAMES, HIGH, LOW, N_GENES, random_genome, TABLE_II, W_FORAGE,
                     W_MATE)

#: Arrays of a batch's state, in :meth:`ColonyBatch.save` order.
_STATE = ('poses', 'commands', 'batteries', 'placements', 'RF', 'RI', 'CI', 'CF', 'genomes',
          'seen', 'reports')
_BANK = ('S', 'P', 'theta', 'traces', 'visits', 'phis', 'q', 'rbf')


def settings_array(config: Config) -> np.ndarray:
    """The evolution's settings as the kernel takes them (``engine.SETTINGS_NAMES``)."""
    c = config
    values = {'embodied': c['evolution.selection'] == 'embodied',
              'lamarckian': c['evolution.inheritance'] == 'lamarckian',
              'crossover_rate': c['evolution.crossover_rate'],
              'mutation_rate': c['evolution.mutation_rate'],
              'mutation_scale': c['evolution.mutation_scale'],
              'energy_dependent': c['evolution.energy_dependent'],
              'birth_energy': c['evolution.birth_energy'],
              'tournament_size': c['evolution.tournament_size'],
              'report_steps': c['evolution.report_steps'],
              'payload_corruption': c['evolution.payload_corruption']}
    return np.array([float(values[n]) for n in engine.SETTINGS_NAMES])


class ColonyBatch:
    """Colonies ``colonies`` of ``seed`` under one validated configuration
    (``cr_evolution.config.load``), to be run for ``steps`` control steps in all.
    """

    def __init__(self, config: Config, seed: int, colonies: Sequence[int], steps: int) -> None:
        if not (isinstance(steps, int) and 1 <= steps <= 10 ** 9):
            raise ValueError(f'steps must be an int in [1, 1e9], got {steps!r}')
        colonies = [int(c) for c in colonies]
        if not colonies or len(set(colonies)) != len(colonies):
            raise ValueError('colonies must be distinct and at least one')
        for c in colonies:
            check_key(int(seed), c)
        self.config = config
        self.seed = int(seed)
        self.colonies = colonies
        self.total_steps = steps
        task = config.task()
        self.camera = task.camera.record()
        self.cp = colony_world.params(config, self.camera)
        n = self.n_robots = int(self.cp['robots'])
        k = len(colonies)
        world = dataclasses.replace(task.world, arena_size=float(self.cp['arena_size']),
                                    placement='uniform')
        self.wp = world.record()
        self.ir = task.ir.record()
        self.settings = settings_array(config)
        self.grid_cells = max(1, int(math.ceil(
            self.cp['arena_size'] / (2 * self.cp['body_radius'] + 2 * self.wp['max_wheel_speed']
                                     * 0.2))))
        mate = config.learners(True)[0]                      # the sender: action 0 sends
        forage = dataclasses.replace(mate, role='receiver')  # action 0 stops
        owners = [engine.LEARNER_OWNER + j for j in range(2 * n)]
        self.bank = LearnerBank([forage, mate] * (k * n), [self.seed] * (2 * k * n),
                                [c for c in colonies for _ in range(2 * n)], owners * k)
        b = int(self.cp['batteries'])
        reports = steps // int(config['evolution.report_steps'])
        self.poses = np.zeros((k, n, 3))
        self.commands = np.zeros((k, n, 2))
        self.batteries = np.zeros((k, b, 2))
        self.placements = np.zeros((k, b), dtype=np.int64)
        self.RF = np.zeros((k, n, engine.ROBOT_FLOATS))
        self.RI = np.zeros((k, n, engine.ROBOT_INTS), dtype=np.int64)
        self.CI = np.zeros((k, engine.COLONY_INTS), dtype=np.int64)
        self.CF = np.zeros((k, engine.COLONY_FLOATS))
        self.genomes = np.zeros((k, n, N_GENES))
        self.seen = np.zeros((k, n, 8))
        self.reports = np.full((k, reports, len(engine.REPORT_NAMES) + 2 * N_GENES), np.nan)
        self._start(config['evolution.initial_genomes'])

    def _start(self, initial: str) -> None:
        genes = np.zeros(N_GENES)
        events = engine.new_events(self.n_robots)
        self.CI[:, engine.COLONY] = self.colonies
        for row, colony in enumerate(self.colonies):
            if not place_uniform(self.poses[row], self.wp, self.seed, colony, 0):
                raise RuntimeError(f'colony {colony}: no non-overlapping placement of '
                                   f'{self.n_robots} robots (arena too small?)')
            for b in range(self.batteries.shape[1]):
                colony_world.place_battery(self.batteries[row], b, self.cp, self.seed, colony, 0)
            for i in range(self.n_robots):
                if initial.startswith('table2'):
                    genes[:] = TABLE_II
                    if initial == 'table2_shaped':
                        genes[W_FORAGE] = genes[W_MATE] = 1.0
                else:
                    random_genome(genes, LOW, HIGH, self.seed, colony, WORLD, i)
                self.RF[row, i, engine.ENERGY] = self.config['colony.initial_energy']
                engine.birth(row, i, genes, -1, self.bank.arrays(), self.RF, self.RI, self.CI,
                             self.genomes, self.settings, self.n_robots, events)
        # the learners' draws are addressed by their colony, not by the row in this batch
        self.bank.params['experiment'] = np.repeat(self.colonies, 2 * self.n_robots)
        self.CI[:, engine.W_ALIVE_STEPS] = 0

    @property
    def step(self) -> int:
        """Control steps run so far (every colony runs the same)."""
        return int(self.CI[0, engine.STEP])

    @property
    def done(self) -> bool:
        return self.step >= self.total_steps

    def run(self, on_steps: Optional[Callable[[int], None]] = None, chunk: int = 1000,
            on_chunk: Optional[Callable[['ColonyBatch'], None]] = None) -> 'ColonyBatch':
        """Run to ``steps``; ``on_steps(n)`` gets the colony-steps of each chunk, ``on_chunk``
        the batch after it (to save a checkpoint).
        """
        while not self.done:
            n = min(chunk, self.total_steps - self.step)
            engine.run_colonies(self.bank.arrays(), self.poses, self.commands, self.batteries,
                                self.placements, self.RF, self.RI, self.CI, self.CF,
                                self.genomes, self.seen, self.reports, self.wp, self.cp,
                                self.camera, self.ir, WHEELS_M_S, self.settings, self.seed, n,
                                self.grid_cells)
            if on_steps is not None:
                on_steps(n * len(self.colonies))
            if on_chunk is not None:
                on_chunk(self)
        return self

    # -- what it did ----------------------------------------------------------------------------
    def rows(self) -> list[dict]:
        """One row per colony and report window: :data:`engine.REPORT_NAMES`, then
        ``<gene>_mean`` and ``<gene>_sd`` of every gene over the live agents.
        """
        names = list(engine.REPORT_NAMES) + [f'{g}_mean' for g in GENE_NAMES] + [
            f'{g}_sd' for g in GENE_NAMES]
        out = []
        for row, colony in enumerate(self.colonies):
            for r in range(int(self.CI[row, engine.REPORTS])):
                values = self.reports[row, r]
                d = {'colony': colony, 'seed': self.seed, 'window': r}
                for name, v in zip(names, values):
                    d[name] = None if not math.isfinite(v) else float(v)
                out.append(d)
        return out

    def totals(self) -> dict:
        """Whole-run counts of every colony (lists in colony order)."""
        c = self.CI
        return {'colonies': self.colonies,
                'births': c[:, engine.BIRTHS].tolist(), 'deaths': c[:, engine.DEATHS].tolist(),
                'captures': c[:, engine.N_CAPTURES].tolist(),
                'matings': c[:, engine.N_MATINGS].tolist(),
                'rejected_genomes': c[:, engine.REJECTED].tolist(),
                'population': self.RI[:, :, engine.ALIVE].sum(axis=1).tolist()}

    def living_genomes(self) -> list[np.ndarray]:
        """The genomes of the live agents of each colony, (alive, genes) each."""
        return [self.genomes[row][self.RI[row, :, engine.ALIVE] == 1]
                for row in range(len(self.colonies))]

    # -- checkpoints ------------------------------------------------------------------------------
    def _identity(self) -> np.ndarray:
        return np.array([self.config.digest(), str(self.seed),
                         ','.join(map(str, self.colonies)), str(self.total_steps)])

    def save(self, path: str) -> None:
        """Every array to ``path`` (.npz), atomically."""
        arrays = {name: getattr(self, name) for name in _STATE}
        arrays.update({f'bank_{n}': a for n, a in zip(_BANK, self.bank.arrays())})
        tmp = path + '.tmp.npz'
        np.savez(tmp, identity=self._identity(), **arrays)
        os.replace(tmp, path)

    def load(self, path: str) -> bool:
        """The state saved at ``path`` if it is this batch's (True), else nothing (False)."""
        if not os.path.isfile(path):
            return False
        with np.load(path, allow_pickle=False) as z:
            if list(z['identity']) != list(self._identity()):
                return False
            for name in _STATE:
                getattr(self, name)[...] = z[name]
            for name, a in zip(_BANK, self.bank.arrays()):
                a[...] = z[f'bank_{name}']
        return True
