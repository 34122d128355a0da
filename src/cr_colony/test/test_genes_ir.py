"""Genes over the IR link (cr_colony.genes_ir), ROS-free: a colony whose partners get each
other's genomes only through the authenticated handshake, the world relaying the frames, is
the array engine's colony bit for bit; forged frames change nothing; a genome out of its
ranges is refused by the robot that receives it and counted, and never enters the colony.
"""
from cr_colony.genes_ir import GenomeLink
from cr_common.robots import STEP_NS
from cr_evolution import engine
from cr_evolution.agent import ColonyAgent
from cr_evolution.colony import ColonyBatch
from cr_evolution.config import load
from cr_evolution.genome import HIGH, LOW, N_GENES
from cr_evolution.world import ColonyWorld
from cr_ir_link.protocol import BROADCAST, Frame, REQUEST, sign
import numpy as np

STEPS = 2500
SETS = ['colony.robots=4', 'colony.mating_refractory=60', 'evolution.report_steps=500']
KEY = bytes(range(32))


def run_over_ir(config, seed, colony, steps, forge=False, bad_robot=None):
    """The world, a ColonyAgent and a GenomeLink per robot; each mating's genomes cross
    over the links' frames, which the world relays between the two partners.
    """
    world = ColonyWorld(config, seed, colony, steps)
    n = world.n_robots
    agents = [ColonyAgent(config, seed, colony) for _ in range(n)]
    links = [GenomeLink(r, n, KEY, epoch=1000 + r) for r in range(n)]
    applied = [0]

    def apply(events):
        for kind, robot, agent, _ in events[applied[0]:]:
            if kind == engine.EV_MATED:
                agents[robot].mated()
            elif kind == engine.EV_BORN:
                agents[robot].born(world.genome(robot), agent)
                links[robot].carry(agents[robot].genome)
            else:
                agents[robot].captured()
        applied[0] = len(events)

    for robot, agent, genes in world.agents_born():
        agents[robot].born(genes, agent)
        links[robot].carry(genes)
    if bad_robot is not None:       # its link sends genes out of range, authentically signed
        links[bad_robot].carry = lambda genes: None
        links[bad_robot].link.payload = (b'{"v":1,"genes":[' +
                                         b','.join([b'1000000.0'] * N_GENES) + b']}')
    for step in range(steps):
        stamp = step * STEP_NS
        world.begin([(i, *agents[i].step(energy, view)) for i, energy, view in world.observe()])
        events, applied[0] = [], 0
        while (pair := world.next_mating(events)) is not None:
            apply(events)
            i, j = pair
            got = {}
            queue = [(j, f) for f in links[i].initiate(stamp)]
            while queue:
                to, frame = queue.pop(0)
                if forge:      # a forger's frames first: no MAC, and another key's
                    partner = (i if to == j else j) + 1
                    for fake in (Frame(9, BROADCAST, 1, 0, 1, REQUEST, b'{}', stamp, bytes(32)),
                                 sign(Frame(partner, to + 1, 5, 0, 1, REQUEST, b'{}', stamp),
                                      bytes(range(1, 33)))):
                        assert links[to].on_frame(fake, stamp) == ([], None)
                replies, received = links[to].on_frame(frame, stamp)
                if forge:
                    assert links[to].on_frame(frame, stamp) == ([], None)     # replayed
                if received is not None:
                    got[to] = received
                queue += [(i if to == j else j, f) for f in replies]
            assert set(got) == {i, j} and got[i].partner == j and got[j].partner == i
            world.mate(i, j, got[i].genes, got[j].genes, not got[i].reason, not got[j].reason,
                       events)
            apply(events)
        apply(world.end(events))
    return world, agents, links


def test_genomes_that_cross_over_ir_give_the_array_engines_colony():
    config = load(sets=SETS)
    world, agents, links = run_over_ir(config, 4, 0, STEPS, forge=True)
    batch = ColonyBatch(config, 4, [0], STEPS).run(chunk=STEPS)
    b = world.batch
    for name in ('poses', 'RI', 'CI', 'CF', 'genomes', 'reports'):
        assert np.array_equal(getattr(b, name), getattr(batch, name), equal_nan=True), name
    for i, agent in enumerate(agents):
        assert np.array_equal(agent.genome, batch.genomes[0, i])
    totals = batch.totals()
    assert totals['matings'][0] > 0 and totals['births'][0] > 0, totals
    matings = sum(link.counters()['matings'] for link in links)
    assert matings == 2 * totals['matings'][0]                 # every mating, both sides
    forged = sum(link.counters()['frames_rejected_forged'] for link in links)
    replayed = sum(link.counters()['frames_rejected_replayed'] for link in links)
    assert forged >= 3 * totals['matings'][0] and replayed >= 3 * totals['matings'][0]


def test_a_genome_out_of_range_is_refused_by_its_receiver_and_never_enters():
    config = load(sets=SETS)
    world, agents, links = run_over_ir(config, 4, 0, STEPS, bad_robot=2)
    batch = ColonyBatch(config, 4, [0], STEPS).run(chunk=STEPS)
    refused = sum(link.counters().get('genome_out_of_range', 0) for link in links)
    assert refused > 0
    assert int(world.batch.CI[0, engine.REJECTED]) == refused
    assert int(batch.CI[0, engine.REJECTED]) == 0
    genomes = world.batch.genomes[0]
    assert np.all((genomes >= LOW) & (genomes <= HIGH))
