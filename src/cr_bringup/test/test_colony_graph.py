"""A colony's graph (cr_colony: the simulator and one agent node per robot, in lockstep over
DDS) runs the array engine's colony of the same seed: the same poses, energies, captures,
matings, births and genomes, and each agent's learners those of the engine's bank -- with
forged input all through the run (a newborn's genome out of range, a view for another agent
and one with an impossible energy, a decision for a step not sent yet), which is refused,
counted, and changes nothing. The run is recorded: ``cr_bag analyze`` turns its bag into the array
engine's table of the colony. ``benchmarks/bench_colony_graph.py --check`` repeats the
comparison for every run it times (N = 2, 4, 8), optionally under load. The composed mode
(every node in one process, cr_bringup.container) runs the same colony.
"""
import csv
import json

from cr_bag.analysis import analyze
from cr_bag.reader import open_bag
from cr_bringup.colony_graph import colony_nodes, run_colony
from cr_common.node import EVENT_HISTORY, STEP_QUEUE
from cr_evolution import engine
from cr_evolution.colony import ColonyBatch
from cr_evolution.config import load
from cr_evolution.genome import N_GENES
from cr_interfaces.msg import ColonyDecision, ColonyEvent, ColonyGenome, ColonyView, IrFrame
import numpy as np
import pytest
import rclpy
from rclpy.node import Node

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROBOTS, SEED, COLONY, STEPS = 4, 4, 0, 2000
SETS = ['colony.mating_refractory=100', 'evolution.report_steps=500']
ARRAYS = ('poses', 'commands', 'batteries', 'placements', 'RI', 'CI', 'CF', 'genomes',
          'reports')


@pytest.fixture(scope='module')
def engine_run():
    config = load(sets=[f'colony.robots={ROBOTS}', *SETS])
    return ColonyBatch(config, SEED, [COLONY], STEPS).run(chunk=STEPS)


class Forger:
    """Publishes forged colony input every 0.2 s: a BORN with genes out of range for each of
    /cr2's next event numbers, a view to /cr3 for agent 999 and one with energy 2, a decision
    of agent 999 from /cr1 for a step not sent yet, an IR frame to /cr2 with a genome out of
    range and no valid MAC, a report to the simulator of a genome out of range from /cr4.
    """

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node('forger', context=self.context)
        self.born = self.node.create_publisher(ColonyEvent, '/cr2/colony/event', EVENT_HISTORY)
        self.view = self.node.create_publisher(ColonyView, '/cr3/colony/view', STEP_QUEUE)
        self.decision = self.node.create_publisher(ColonyDecision, '/cr1/colony/decision',
                                                   STEP_QUEUE)
        self.rx = self.node.create_publisher(IrFrame, '/cr2/ir/rx', STEP_QUEUE)
        self.report = self.node.create_publisher(ColonyGenome, '/cr4/colony/genome', STEP_QUEUE)
        self.ticks = 0

    def __call__(self):
        self.ticks += 1
        if self.ticks % 4:
            return
        bad = [1e6] * N_GENES
        for seq in range(1, 200):
            self.born.publish(ColonyEvent(sequence=seq, kind=ColonyEvent.BORN, agent=999,
                                          other=-1, genome=bad))
        self.view.publish(ColonyView(step=10 ** 9, agent=999, energy=0.5, robot_seen=-1,
                                     battery_seen=-1))
        self.view.publish(ColonyView(step=10 ** 9 + 1, agent=0, energy=2.0, robot_seen=-1,
                                     battery_seen=-1))
        self.decision.publish(ColonyDecision(step=10 ** 9, agent=999, action=3))
        payload = json.dumps({'v': 1, 'genes': bad}).encode()
        self.rx.publish(IrFrame(from_id=1, to_id=0, epoch=1, sequence=self.ticks,
                                kind=IrFrame.REQUEST, payload=list(payload), mac=[0] * 32))
        self.report.publish(ColonyGenome(step=0, agent=0, partner=0, accepted=True,
                                         genome=bad))

    def close(self):
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def counters(path) -> dict:
    return json.loads(str(np.load(path)['counters']))


def test_the_colony_graph_is_the_array_engine(tmp_path, engine_run):
    forger = Forger()
    try:
        codes = run_colony(colony_nodes(ROBOTS, SEED, STEPS, tmp_path, COLONY, SETS,
                                        record=True), tmp_path, timeout=600, tick=forger)
    finally:
        forger.close()
    assert all(code == 0 for code in codes.values()), codes
    counts = {t.topic_metadata.name: t.message_count
              for t in open_bag(tmp_path / 'bag').get_metadata().topics_with_message_count}
    for topic in ('/clock', *(f'/cr{i + 1}/battery_state' for i in range(ROBOTS))):
        assert counts[topic] == STEPS, (topic, counts)      # every step's, none lost
    summary = analyze([str(tmp_path / 'bag')], str(tmp_path / 'analysis'), plots=False)
    assert summary['run']['kind'] == 'colony_bags'
    rows = list(csv.DictReader(open(tmp_path / 'analysis' / 'generations.csv')))
    engine_rows = engine_run.rows()
    assert len(rows) == len(engine_rows) == STEPS // 500
    for row, expected in zip(rows, engine_rows):
        for key, value in expected.items():
            assert row[key] == ('' if value is None else str(
                round(value, 6) if isinstance(value, float) else value)), (key, row)
    assert counters(tmp_path / 'world.npz').get('rejected_future', 0) > 0
    assert counters(tmp_path / 'cr2_agent.npz').get('rejected_genome', 0) > 0
    cr3 = counters(tmp_path / 'cr3_agent.npz')
    assert cr3.get('rejected_view', 0) > 0, cr3
    # every mating's genomes crossed over IR: three frames relayed, two genomes received
    sim = counters(tmp_path / 'world.npz')
    matings = int(engine_run.totals()['matings'][0])
    assert sim['ir_relayed'] == 3 * matings, sim
    agents = [counters(tmp_path / f'cr{i + 1}_agent.npz') for i in range(ROBOTS)]
    assert sum(a['genomes_received'] for a in agents) == 2 * matings, agents
    assert agents[1].get('rejected_frame_forged', 0) > 0, agents[1]
    assert sim['genome_reports_ignored'] > 0, sim
    assert_the_engines(tmp_path, engine_run)


def test_composed_in_one_process_it_is_the_array_engine_too(tmp_path, engine_run):
    codes = run_colony(colony_nodes(ROBOTS, SEED, STEPS, tmp_path, COLONY, SETS), tmp_path,
                       timeout=600, composed=True)
    assert codes == {'container': 0}, codes
    assert_the_engines(tmp_path, engine_run)


def assert_the_engines(run_dir, batch):
    """The run's world and every agent's genome and learners are the engine's, bit for bit."""
    world = np.load(run_dir / 'world.npz')
    for name in ARRAYS:
        assert np.array_equal(world[name], getattr(batch, name), equal_nan=True), name
    assert np.array_equal(world['energy'], batch.RF[..., engine.ENERGY])
    totals = batch.totals()
    assert totals['matings'][0] > 0 and totals['captures'][0] > 0, totals
    for i in range(ROBOTS):
        agent = np.load(run_dir / f'cr{i + 1}_agent.npz')
        assert int(agent['agent']) == batch.RI[0, i, engine.AGENT]
        assert np.array_equal(agent['genome'], batch.genomes[0, i])
        for m in (engine.FORAGE, engine.MATE):
            n = engine.learner_index(0, i, m, ROBOTS)
            assert np.array_equal(agent['theta'][m], batch.bank.theta[n]), (i, m)
            assert agent['n_steps'][m] == batch.bank.state[n]['n_steps'], (i, m)
