"""The validated configuration of a colony study: the experiment's keys (``cr_sim.config``),
the colony's world (``cr_sim.config.COLONY_ENTRIES``) and the evolution's (:data:`ENTRIES`).

``python -m cr_evolution.config [FILE] [--set KEY=VALUE]`` checks a configuration and prints
what it changes; ``--table`` prints the table of the colony's and the evolution's entries
(docs/configuration.md). A key unknown or out of its range is refused before anything runs,
in one line naming the key and its range (``--set colony.robots=1``: ``colony.robots: must be
in [2, 200] robots, got 1``).
"""
from __future__ import annotations

import sys
from typing import Mapping, Optional, Sequence

from cr_sim.config import COLONY_ENTRIES, Config, config_command, Entry, load as load_config

SELECTIONS = ('embodied', 'centralized')
INHERITANCES = ('darwinian', 'lamarckian')
INITIAL_GENOMES = ('random', 'table2', 'table2_shaped')

ENTRIES: tuple[Entry, ...] = (
    Entry('evolution.selection', 'embodied', 'reproduction only by mating (2011)',
          choices=SELECTIONS,
          reason='embodied: an offspring only from a mating; centralized: the baseline, every '
                 'dead agent replaced at once by the offspring of two tournament winners'),
    Entry('evolution.inheritance', 'darwinian', 'learned weights are not inherited (2011)',
          choices=INHERITANCES,
          reason="lamarckian: an offspring starts from its parent's learned weights"),
    Entry('evolution.initial_genomes', 'random', None, choices=INITIAL_GENOMES,
          reason="random: uniform in the genes' ranges; table2: every agent Table II's "
                 '(with mutation 0: the hand-set baseline); table2_shaped: the same with both '
                 'shaping weights 1 (the mean of the random ones)'),
    Entry('evolution.crossover_rate', 0.5, 'crossover and mutation (2011)', 0.0, 1.0,
          reason='uniform crossover: the chance that a gene comes from the partner'),
    Entry('evolution.mutation_rate', 0.1, 'crossover and mutation (2011)', 0.0, 1.0,
          reason='the chance that a gene mutates: about one of the 8 genes per birth'),
    Entry('evolution.mutation_scale', 0.05, None, 0.0, 1.0,
          reason="a mutation's standard deviation, a fraction of the gene's range"),
    Entry('evolution.energy_dependent', True, 'offspring chance depends on energy (2011)',
          reason="a parent's offspring is born with probability = the parent's energy"),
    Entry('evolution.birth_energy', 0.75, None, 0.01, 1.0,
          reason="a newborn's energy (its body's battery after the take-over)"),
    Entry('evolution.tournament_size', 2, None, 1, 20,
          reason='centralized selection: agents per tournament (fitness = captures + matings '
                 'per hour of life)'),
    Entry('evolution.report_steps', 3000, None, 100, 10 ** 7, unit='steps',
          reason='one row of the output per 10 min of robot time'),
    Entry('evolution.payload_corruption', 0.0, None, 0.0, 1.0,
          reason='fault injection: the chance that a genome arrives with a gene out of range '
                 '(it must be refused and counted)'),
)
ALL_ENTRIES = tuple(COLONY_ENTRIES) + ENTRIES


def load(path: Optional[str] = None, sets: Sequence[str] = (),
         data: Optional[Mapping] = None) -> Config:
    """The validated configuration of a colony study (``cr_sim.config.load`` with the colony's
    and the evolution's keys); ValueError naming every bad key with its range.
    """
    return load_config(path, sets, data=data, extra=ALL_ENTRIES)


def main(argv: Optional[Sequence[str]] = None) -> int:
    def changed(config: Config) -> str:
        return ''.join(f'{key}: {value}\n' for key, value in sorted(config.changed().items()))
    return config_command(argv, 'cr_evolution.config', __doc__.split('\n')[0], load,
                          ALL_ENTRIES, changed)


if __name__ == '__main__':
    sys.exit(main())
