"""A colony's graph (cr_colony: the simulator and, per robot, its vision, learner, wheels and
IR link, in lockstep over DDS) runs the array engine's colony of the same seed: the same
poses, energies, captures, matings, births and genomes, and each agent's learners those of the
engine's bank -- with forged input all through the run (a newborn's genome out of range, a
view for another agent and one with an impossible energy, a decision for a step not sent yet,
camera images of another encoding or another robot's camera, a sight with a NaN, cmd_vels
with a NaN or for a step not sent yet), which is refused, counted, and changes nothing. The
run is recorded: ``cr_bag analyze`` turns its bag into the array engine's table of the
colony. ``benchmarks/bench_colony_graph.py --check`` repeats the
comparison for every run it times (N = 2, 4, 8), optionally under load. The composed mode
(every node in one process, cr_bringup.container) runs the same colony.
"""
import csv
import json

from cr_bag.analysis import analyze
from cr_bag.reader import open_bag
from cr_bringup.colony_graph import colony_nodes, run_colony
from cr_colony.agent_node import WAITING_KEPT
from cr_common.node import EVENT_HISTORY, ns_stamp, STEP_QUEUE
from cr_evolution import engine
from cr_evolution.colony import ColonyBatch
from cr_evolution.config import load
from cr_evolution.genome import N_GENES
from cr_interfaces.msg import (ColonyDecision, ColonyEvent, ColonyGenome, ColonySight, ColonyView,
                               IrFrame)
from geometry_msgs.msg import TwistStamped
import numpy as np
import pytest
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import Image
from std_msgs.msg import Header

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROBOTS, SEED, COLONY, STEPS = 4, 4, 0, 2000
SETS = ['colony.mating_refractory=100', 'evolution.report_steps=500']
#: The graph's robots see through their cameras (cr_bringup.colony_graph).
ENGINE_SETS = ['colony.pack_bearing=blob', *SETS]
ARRAYS = ('poses', 'commands', 'batteries', 'placements', 'RI', 'CI', 'CF', 'genomes',
          'reports')


@pytest.fixture(scope='module')
def engine_run():
    config = load(sets=[f'colony.robots={ROBOTS}', *ENGINE_SETS])
    return ColonyBatch(config, SEED, [COLONY], STEPS).run(chunk=STEPS)


class Forger:
    """Publishes forged colony input every 0.2 s: a BORN with genes out of range for each of
    /cr2's next event numbers, a view to /cr3 for agent 999 and one with energy 2, a flood of
    well-formed views to /cr3 for future steps (each one new), a decision
    of agent 999 from /cr1 for a step not sent yet, an IR frame to /cr2 with a genome out of
    range and no valid MAC, a report to the simulator of a genome out of range from /cr4;
    to /cr1's vision an image in bgr8 and one of /cr2's camera, to /cr3's learner a sight with
    a NaN angle, from /cr4's wheels a cmd_vel with a NaN and one for a step not sent yet.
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
        self.image = self.node.create_publisher(Image, '/cr1/camera/image_raw', STEP_QUEUE)
        self.sight = self.node.create_publisher(ColonySight, '/cr3/colony/sight', STEP_QUEUE)
        self.cmd = self.node.create_publisher(TwistStamped, '/cr4/cmd_vel', STEP_QUEUE)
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
        for k in range(2 * WAITING_KEPT):
            self.view.publish(ColonyView(step=10 ** 9 + 2 + self.ticks * 100 + k, agent=0,
                                         energy=0.5, robot_seen=-1, battery_seen=-1))
        self.decision.publish(ColonyDecision(step=10 ** 9, agent=999, action=3))
        payload = json.dumps({'v': 1, 'genes': bad}).encode()
        self.rx.publish(IrFrame(from_id=1, to_id=0, epoch=1, sequence=self.ticks,
                                kind=IrFrame.REQUEST, payload=list(payload), mac=[0] * 32))
        self.report.publish(ColonyGenome(step=0, agent=0, partner=0, accepted=True,
                                         genome=bad))
        for encoding, frame in (('bgr8', 'cr1/camera'), ('rgb8', 'cr2/camera')):
            self.image.publish(Image(header=Header(frame_id=frame), height=2, width=2,
                                     encoding=encoding, step=6, data=bytes(12)))
        self.sight.publish(ColonySight(header=Header(frame_id='cr3/camera'), feature=2,
                                       angle=float('nan'), size=0.5))
        for stamp, speed in ((0, float('nan')), (10 ** 15, 0.0)):
            cmd = TwistStamped(header=Header(stamp=ns_stamp(stamp), frame_id='cr4/base_link'))
            cmd.twist.linear.x = speed
            self.cmd.publish(cmd)

    def close(self):
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def counters(path) -> dict:
    return json.loads(str(np.load(path)['counters']))


def diagnosed(bag) -> dict:
    """Each node's counters, the largest value it reported on /diagnostics in the bag."""
    reader = open_bag(bag)
    out: dict = {}
    while reader.has_next():
        topic, data, _ = reader.read_next()
        if topic != '/diagnostics':
            continue
        for status in reader.decode(topic, data).status:
            values = out.setdefault(status.name, {})
            for kv in status.values:
                if kv.value.isdigit():
                    values[kv.key] = max(values.get(kv.key, 0), int(kv.value))
    return out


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
    sim = counters(tmp_path / 'world.npz')
    assert sim.get('rejected_future', 0) > 0 and sim.get('rejected_command', 0) > 0, sim
    assert counters(tmp_path / 'cr2_agent.npz').get('rejected_genome', 0) > 0
    assert counters(tmp_path / 'cr2_ir_link.npz').get('rejected_genome', 0) > 0
    cr3 = counters(tmp_path / 'cr3_agent.npz')
    assert cr3.get('rejected_view', 0) > 0 and cr3.get('rejected_sight', 0) > 0, cr3
    assert cr3['dropped_ahead'] > WAITING_KEPT, cr3     # the flood of future views, bounded
    vision = diagnosed(tmp_path / 'bag')['/cr1/vision']
    assert vision['rejected_encoding'] > 0 and vision['rejected_frame'] > 0, vision
    assert vision['images'] >= STEPS, vision            # every step's image, through vision
    assert vision['camera_info_ok'] == 1, vision        # its CameraInfo matches the images
    # every mating's genomes crossed over IR: three frames relayed, two genomes received
    matings = int(engine_run.totals()['matings'][0])
    assert sim['ir_relayed'] == 3 * matings, sim
    links = [counters(tmp_path / f'cr{i + 1}_ir_link.npz') for i in range(ROBOTS)]
    assert sum(a['genomes_received'] for a in links) == 2 * matings, links
    assert links[1].get('rejected_frame_forged', 0) > 0, links[1]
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
