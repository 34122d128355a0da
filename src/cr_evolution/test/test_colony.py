"""The colony engine: deterministic, resumable, genomes checked, invariants kept."""
from cr_evolution import engine
from cr_evolution.colony import ColonyBatch
from cr_evolution.config import load
from cr_evolution.genome import HIGH, LOW
import numpy as np
import pytest

STEPS = 3000
SETS = ['colony.robots=6', 'colony.mating_refractory=100', 'evolution.report_steps=500']


def _run(colonies, sets=(), steps=STEPS, chunk=700, seed=4):
    return ColonyBatch(load(sets=SETS + list(sets)), seed, colonies, steps).run(chunk=chunk)


def _state(b, row):
    return [b.poses[row], b.RF[row], b.RI[row], b.CI[row], b.genomes[row], b.reports[row]]


def test_a_colony_is_the_same_alone_in_a_batch_and_in_any_chunks():
    alone = _run([2], chunk=STEPS)
    batch = _run([0, 2, 5], chunk=333)
    for a, b in zip(_state(alone, 0), _state(batch, 1)):
        assert np.array_equal(a, b, equal_nan=True)
    assert alone.CI[0, engine.N_MATINGS] > 0 and alone.CI[0, engine.BIRTHS] > 0


def test_a_run_resumed_from_its_checkpoint_equals_one_never_stopped(tmp_path):
    whole = _run([1])
    path = str(tmp_path / 'state.npz')
    first = ColonyBatch(load(sets=SETS), 4, [1], STEPS)
    first.total_steps = 1400
    first.run(chunk=700)
    first.total_steps = STEPS
    first.save(path)
    resumed = ColonyBatch(load(sets=SETS), 4, [1], STEPS)
    assert resumed.load(path) and resumed.step == 1400
    resumed.run(chunk=700)
    for a, b in zip(_state(whole, 0), _state(resumed, 0)):
        assert np.array_equal(a, b, equal_nan=True)
    other = ColonyBatch(load(sets=SETS + ['evolution.mutation_rate=0.2']), 4, [1], STEPS)
    assert not other.load(path)        # another configuration: not this run's state


def test_a_corrupt_genome_is_refused_counted_and_never_enters_the_colony():
    b = _run([0, 1], sets=['evolution.payload_corruption=1.0'])
    matings = b.CI[:, engine.N_MATINGS]
    assert matings.sum() > 0
    assert np.array_equal(b.CI[:, engine.REJECTED], 2 * matings)
    assert b.CI[:, engine.BIRTHS].sum() == 0
    assert ((b.genomes >= LOW) & (b.genomes <= HIGH)).all()


@pytest.mark.parametrize('selection', ['embodied', 'centralized'])
def test_invariants(selection):
    b = _run([0, 1], sets=[f'evolution.selection={selection}', 'colony.drain_per_second=0.003'])
    assert ((b.genomes >= LOW) & (b.genomes <= HIGH)).all()
    assert ((b.RF[..., engine.ENERGY] >= 0) & (b.RF[..., engine.ENERGY] <= 1)).all()
    for poses in b.poses:
        d = np.hypot(*(poses[:, None, :2] - poses[None, :, :2]).transpose(2, 0, 1))
        d[np.diag_indices(len(poses))] = np.inf
        assert d.min() >= 0.22 - 1e-9
    rows = b.rows()
    assert len(rows) == 2 * STEPS // 500 and rows[0]['step'] == 500
    if selection == 'centralized':      # every death replaced at once
        assert b.CI[:, engine.BIRTHS].sum() == b.CI[:, engine.DEATHS].sum() > 0
        assert (b.RI[..., engine.ALIVE] == 1).all()


@pytest.mark.parametrize('initial', ['table2', 'table2_shaped'])
def test_table_ii_genomes_without_mutation_stay_table_ii(initial):
    from cr_evolution.genome import TABLE_II, W_FORAGE, W_MATE
    b = _run([0], sets=[f'evolution.initial_genomes={initial}', 'evolution.mutation_rate=0'])
    assert b.CI[0, engine.BIRTHS] > 0
    expected = TABLE_II.copy()
    if initial == 'table2_shaped':
        expected[[W_FORAGE, W_MATE]] = 1.0
    assert (b.genomes[0] == expected).all()


@pytest.mark.parametrize('inheritance', ['darwinian', 'lamarckian'])
def test_weights_are_inherited_only_when_lamarckian(inheritance):
    from cr_evolution.genome import TABLE_II
    b = ColonyBatch(load(sets=SETS + [f'evolution.inheritance={inheritance}']), 0, [0], 10)
    parent, child = 1, 3
    for m in range(2):
        b.bank.theta[engine.learner_index(0, parent, m, 6)] = 0.5 + m
    events = engine.new_events(6)
    engine.birth(0, child, TABLE_II.copy(), parent, b.bank.arrays(), b.RF, b.RI, b.CI,
                 b.genomes, b.settings, 6, events)
    assert events[0, 0] == 1 and list(events[1]) == [engine.EV_BORN, child,
                                                     b.RI[0, child, engine.AGENT], parent]
    for m in range(2):
        theta = b.bank.theta[engine.learner_index(0, child, m, 6)]
        assert (theta == (0.5 + m if inheritance == 'lamarckian' else 0.0)).all()
    assert b.RI[0, child, engine.GENERATION] == 1
    assert b.bank.params['alpha'][engine.learner_index(0, child, 1, 6)] == TABLE_II[0]
