"""A colony of separate agents (cr_evolution.world + cr_evolution.agent, what the colony's
graph runs: a world and one agent per robot, each with learners of its own) is the array
engine's colony, step for step: the same poses, energies, captures, matings, births and
genomes, and each agent's learners those of the engine's bank.
"""
from cr_evolution import engine
from cr_evolution.agent import ColonyAgent
from cr_evolution.colony import ColonyBatch
from cr_evolution.config import load
from cr_evolution.world import ColonyWorld
import numpy as np
import pytest

STEPS = 3000
SETS = ['colony.robots=4', 'colony.mating_refractory=100', 'evolution.report_steps=500']


def run_separately(config, seed, colony, steps):
    """The world and one ColonyAgent per robot, told what happened to them, in order."""
    world = ColonyWorld(config, seed, colony, steps)
    agents = [ColonyAgent(config, seed, colony) for _ in range(world.n_robots)]
    for robot, agent, genes in world.agents_born():
        agents[robot].born(genes, agent)
    counts = {engine.EV_MATED: 0, engine.EV_BORN: 0, engine.EV_CAPTURED: 0}
    for _ in range(steps):
        decided = [(i, *agents[i].step(energy, view)) for i, energy, view in world.observe()]
        for kind, robot, agent, _ in world.decisions(decided):
            counts[kind] += 1
            if kind == engine.EV_MATED:
                agents[robot].mated()
            elif kind == engine.EV_BORN:
                agents[robot].born(world.genome(robot), agent)
            else:
                agents[robot].captured()
    return world, agents, counts


@pytest.mark.parametrize('seed, colony, sets', [
    (4, 0, []), (7, 3, ['evolution.selection=centralized', 'colony.drain_per_second=0.003']),
    (5, 1, ['evolution.payload_corruption=0.5'])])
def test_separate_agents_are_the_array_engine_step_for_step(seed, colony, sets):
    config = load(sets=SETS + sets)
    world, agents, counts = run_separately(config, seed, colony, STEPS)
    batch = ColonyBatch(config, seed, [colony], STEPS).run(chunk=STEPS)
    b = world.batch
    for name in ('poses', 'commands', 'batteries', 'placements', 'RI', 'CI', 'CF', 'genomes',
                 'reports'):
        assert np.array_equal(getattr(b, name), getattr(batch, name), equal_nan=True), name
    assert np.array_equal(b.RF[..., engine.ENERGY], batch.RF[..., engine.ENERGY])
    theta, state = batch.bank.theta, batch.bank.state
    for i, agent in enumerate(agents):
        assert agent.agent == batch.RI[0, i, engine.AGENT]
        assert np.array_equal(agent.genome, batch.genomes[0, i])
        for m in (engine.FORAGE, engine.MATE):
            n = engine.learner_index(0, i, m, world.n_robots)
            assert np.array_equal(agent.bank.theta[m], theta[n]), (i, m)
            assert agent.bank.state[m]['n_steps'] == state[n]['n_steps'], (i, m)
    totals = batch.totals()
    assert counts[engine.EV_MATED] == 2 * totals['matings'][0] > 0
    assert counts[engine.EV_CAPTURED] == totals['captures'][0] > 0
    assert counts[engine.EV_BORN] == totals['births'][0]


def test_lamarckian_inheritance_needs_the_array_engine():
    config = load(sets=SETS + ['evolution.inheritance=lamarckian'])
    with pytest.raises(ValueError, match='Darwinian'):
        ColonyWorld(config, 1, 0, 10)
    with pytest.raises(ValueError, match='Darwinian'):
        ColonyAgent(config, 1, 0)


def test_bad_input_is_refused_with_its_reason():
    config = load(sets=SETS)
    world = ColonyWorld(config, 1, 0, 10)
    agent = ColonyAgent(config, 1, 0)
    robot, agent_id, genes = world.agents_born()[0]
    bad = genes.copy()
    bad[0] = 5.0                                           # alpha out of its range
    with pytest.raises(ValueError, match='out_of_range'):
        agent.born(bad, agent_id)
    with pytest.raises(RuntimeError, match='no agent'):
        agent.step(0.5, np.zeros(8))
    agent.born(genes, agent_id)
    with pytest.raises(ValueError, match='8 values'):
        agent.step(0.5, np.zeros(5))
    with pytest.raises(ValueError, match='energy'):
        agent.step(float('nan'), np.zeros(8))
    views = world.observe()
    decided = [(i, 0, False, engine.FORAGE) for i, _, _ in views]
    decided[0] = (decided[0][0], -1, False, engine.FORAGE)
    with pytest.raises(ValueError, match='action must be'):
        world.decisions(decided)
    with pytest.raises(ValueError, match='one decision per live robot'):
        world.decisions(decided[1:])
    good = [(i, 0, False, engine.FORAGE) for i, _, _ in views]
    with pytest.raises(ValueError, match='one wheel command per live robot'):
        world.begin(good, {good[0][0]: (0.1, 0.1)})


def test_a_robot_is_driven_by_its_wheels_command_when_given():
    world = ColonyWorld(load(sets=SETS), 1, 0, 10)
    views = world.observe()
    decided = [(i, 0, False, engine.FORAGE) for i, _, _ in views]
    world.begin(decided, {i: (0.05 * (i + 1), -0.02) for i, _, _, _ in decided})
    for i, _, _, _ in decided:
        assert tuple(world.batch.commands[0, i]) == (0.05 * (i + 1), -0.02)
