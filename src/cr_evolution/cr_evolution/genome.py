"""The genome of a colony agent: what it inherits, how it travels over IR, how it changes.

Genes (version :data:`GENOME_VERSION`), each a real number in its range (:data:`GENES`): the
learning meta-parameters of both behaviours' Sarsa(lambda) learners -- alpha (eq 3), gamma
(eqs 4, 5, 8), lambda (eq 5), C_beta and beta_max (eq 7) -- the weights of the two shaping
rewards (forage, mate) and the energy above which the agent pursues mates
(``mate_threshold``, the top-level selector's one parameter). The ranges are part of the
genome's schema, not of an experiment: a genome outside them is malformed wherever it comes
from.

Over IR (:func:`encode_genome`, :func:`decode_genome`)
    The payload of a mating's REQUEST and ACKNOWLEDGE (``cr_ir_link.protocol``) is compact
    UTF-8 JSON ``{"v": 1, "genes": [alpha, gamma, ...]}`` in the order of :data:`GENE_NAMES`,
    at most :data:`MAX_PAYLOAD_BYTES` bytes. :func:`decode_genome` refuses, with its reason
    (:data:`REJECT_REASONS`), a payload too large, not JSON, of another version, with the wrong
    number of genes, a gene not a finite number, or out of its range; a refused genome is
    counted and never enters the colony. The array engine moves genomes as arrays and checks
    each with the same ranges (:func:`genome_ok`).

Reproduction (compiled; draws from the EVOLUTION stream of ``cr_common.seeding``)
    :func:`crossover`: uniform crossover, each gene taken from the partner with probability
    ``crossover_rate``; :func:`mutate`: each gene with probability ``mutation_rate`` gets a
    Gaussian step of ``mutation_scale`` x its range, reflected back into the range.
"""
from __future__ import annotations

import json
import math
from typing import Optional, Sequence

from cr_common.jit import jit
from cr_common.seeding import EVOLUTION, normal, uniform
from cr_learner.config import LearnerConfig
import numpy as np

GENOME_VERSION = 1
#: The largest payload accepted, bytes (a genome is about 150).
MAX_PAYLOAD_BYTES = 512

#: (name, low, high, Table II / hand-set value, what it is).
GENES: tuple[tuple[str, float, float, float, str], ...] = (
    ('alpha', 0.01, 0.5, 0.125, 'learning rate, eq (3)'),
    ('gamma', 0.5, 0.999, 0.95, 'discount factor, eqs (4), (5), (8)'),
    ('lam', 0.0, 1.0, 0.4, 'trace decay, eq (5)'),
    ('c_beta', 0.001, 1.0, 0.05, 'speed of the increase of beta, eq (7)'),
    ('beta_max', 1.0, 200.0, 100.0, 'upper bound of beta, eq (7)'),
    ('w_forage', 0.0, 2.0, 0.0, 'weight of the forage shaping reward'),
    ('w_mate', 0.0, 2.0, 0.0, 'weight of the mate shaping reward'),
    ('mate_threshold', 0.0, 1.0, 0.5, 'energy above which the agent pursues mates'),
)
GENE_NAMES = tuple(g[0] for g in GENES)
N_GENES = len(GENES)
ALPHA, GAMMA, LAM, C_BETA, BETA_MAX, W_FORAGE, W_MATE, MATE_THRESHOLD = range(N_GENES)
LOW = np.array([g[1] for g in GENES])
HIGH = np.array([g[2] for g in GENES])
#: Table II's meta-parameters, no shaping, mate above half a battery: the hand-set genome.
TABLE_II = np.array([g[3] for g in GENES])
for _a in (LOW, HIGH, TABLE_II):
    _a.flags.writeable = False

REJECT_REASONS = ('too_large', 'not_json', 'bad_version', 'bad_length', 'not_finite',
                  'out_of_range')


def encode_genome(genes: Sequence[float]) -> bytes:
    """The IR payload of a genome; ValueError for a genome :func:`check_genome` refuses."""
    reason = check_genome(genes)
    if reason is not None:
        raise ValueError(f'genome refused ({reason}): {list(genes)!r}')
    return json.dumps({'v': GENOME_VERSION, 'genes': [float(g) for g in genes]},
                      separators=(',', ':')).encode('utf-8')


def check_genome(genes) -> Optional[str]:
    """None for a valid genome (a sequence of :data:`N_GENES` numbers in range), else why."""
    try:
        values = list(genes)
    except TypeError:
        return 'bad_length'
    if len(values) != N_GENES:
        return 'bad_length'
    for g, lo, hi in zip(values, LOW, HIGH):
        if isinstance(g, bool) or not isinstance(g, (int, float)) or not math.isfinite(g):
            return 'not_finite'
        if not lo <= g <= hi:
            return 'out_of_range'
    return None


def decode_genome(payload: bytes) -> tuple[Optional[np.ndarray], str]:
    """(genome, '') of a valid payload, else (None, the reason of :data:`REJECT_REASONS`)."""
    data = bytes(payload)
    if len(data) > MAX_PAYLOAD_BYTES:
        return None, 'too_large'
    try:
        value = json.loads(data.decode('utf-8'))
    except (UnicodeDecodeError, ValueError):
        return None, 'not_json'
    if not isinstance(value, dict) or value.get('v') != GENOME_VERSION:
        return None, 'bad_version'
    genes = value.get('genes')
    if not isinstance(genes, list):
        return None, 'bad_length'
    reason = check_genome(genes)
    if reason is not None:
        return None, reason
    return np.array(genes, dtype=float), ''


def learner_config(genes: Sequence[float], role: str = 'sender') -> LearnerConfig:
    """The mating task's learner with a genome's meta-parameters (for the re-run)."""
    g = [float(x) for x in genes]
    return LearnerConfig(alpha=g[ALPHA], gamma=g[GAMMA], lam=g[LAM], c_beta=g[C_BETA],
                         beta_max=g[BETA_MAX], role=role)


# -- compiled ---------------------------------------------------------------------------------
@jit
def genome_ok(genes, low, high):
    """True when every gene is a finite number in its range (the array form of
    :func:`check_genome`).
    """
    for i in range(genes.shape[0]):
        g = genes[i]
        if not (g >= low[i] and g <= high[i]):     # NaN fails both
            return False
    return True


@jit
def crossover(own, other, rate, seed, colony, owner, birth, out):
    """Uniform crossover: gene i from ``other`` when draw (EVOLUTION, birth, i) < ``rate``."""
    for i in range(own.shape[0]):
        u = uniform(seed, colony, owner, EVOLUTION, birth, i)
        out[i] = other[i] if u < rate else own[i]


@jit
def mutate(genes, rate, scale, low, high, seed, colony, owner, birth):
    """Each gene, when draw (EVOLUTION, birth, 100 + i) < ``rate``: + ``scale`` x range x a
    normal draw (.., 200 + i), reflected into [low, high].
    """
    for i in range(genes.shape[0]):
        if uniform(seed, colony, owner, EVOLUTION, birth, 100 + i) < rate:
            span = high[i] - low[i]
            g = genes[i] + scale * span * normal(seed, colony, owner, EVOLUTION, birth, 200 + i)
            for _ in range(4):
                if g < low[i]:
                    g = 2.0 * low[i] - g
                elif g > high[i]:
                    g = 2.0 * high[i] - g
            genes[i] = min(high[i], max(low[i], g))


@jit
def random_genome(genes, low, high, seed, colony, owner, index):
    """A genome drawn uniformly in the ranges: draws (EVOLUTION, index, 300 + i)."""
    for i in range(genes.shape[0]):
        genes[i] = low[i] + (high[i] - low[i]) * uniform(seed, colony, owner, EVOLUTION, index,
                                                         300 + i)
