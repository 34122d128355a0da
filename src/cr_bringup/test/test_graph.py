"""Launch tests of the whole node graph: real processes, real DDS, an isolated domain.

The simulator and, in /cr1 and /cr2, vision, learner, wheels and ir_link run as the installed
executables, started exactly as the experiment launcher starts them. One 100-trial lockstep
run with macros serves the checks that only watch: it runs composed (every node in one
process, cr_bringup.container: the same nodes, a third of the CPU; the separate processes'
trials are checked against the batch engine in test_determinism.py and test_supervision.py).
The tests that break things (a NaN, forged IR frames) have short runs of their own; a learner
killed and resumed from its checkpoint is test_supervision's.
"""
from __future__ import annotations

from collections import Counter
from concurrent.futures import ProcessPoolExecutor
import math
import multiprocessing
from pathlib import Path
import time

from cr_bringup.graph import graph_nodes, ROBOTS
from cr_bringup.graph_run import CONTAINER, GraphRun
from cr_interfaces.msg import IrFrame, TrialEvent, VisualState
from cr_ir_link import protocol
from cr_ir_link.ir_link_node import frame_to_msg
from cr_learner import checkpoint
from cr_learner.config import LearnerConfig
from cr_sim.config import load
from cr_sim.trial import run_trials
import graph_fuzz as fuzz
import pytest
from rclpy.parameter_client import AsyncParameterClient

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SEED = 1
#: Every topic of a robot namespace, with its type.
ROBOT_TOPICS = (('camera/image_raw', 'sensor_msgs/msg/Image'),
                ('camera/camera_info', 'sensor_msgs/msg/CameraInfo'),
                ('odom', 'nav_msgs/msg/Odometry'),
                ('pose', 'geometry_msgs/msg/PoseStamped'),
                ('vision/blobs', 'cr_interfaces/msg/Blobs'),
                ('vision/state', 'cr_interfaces/msg/VisualState'),
                ('learner/decision', 'cr_interfaces/msg/Decision'),
                ('learner/trial', 'cr_interfaces/msg/TrialBooks'),
                ('cmd_vel', 'geometry_msgs/msg/TwistStamped'),
                ('ir/tx', 'cr_interfaces/msg/IrFrame'),
                ('ir/rx', 'cr_interfaces/msg/IrFrame'),
                ('ir/status', 'cr_interfaces/msg/IrStatus'),
                ('mating_result', 'cr_interfaces/msg/MatingResult'))


def graph_seen(run: GraphRun) -> bool:
    """The observer sees every node of the graph and every topic of both robots (kept in
    ``run.nodes`` and ``run.topics``).
    """
    expected = {('/', 'simulator')} | {(ns, name) for ns, _, _ in ROBOTS
                                       for name in ('vision', 'learner', 'wheels', 'ir_link')}
    run.nodes = {(ns, name) for name, ns in run.node.get_node_names_and_namespaces()}
    run.topics = dict(run.node.get_topic_names_and_types())
    return expected <= run.nodes and all(
        f'{ns}/{topic}' in run.topics for ns, _, _ in ROBOTS for topic, _ in ROBOT_TOPICS)


def graph_run(run_dir: Path, trials: int, seed: int = SEED, observers: int = 1,
              composed: bool = False) -> GraphRun:
    """A lockstep run with macros, with this test as an observer of every trial (the first
    trial starts once ``observers`` subscriptions of this test to /trial_event are there).
    """
    return GraphRun(graph_nodes(seed=seed, trials=trials, use_macros=True, run_dir=run_dir,
                                observers=observers), run_dir, composed=composed)


def handshake(run: GraphRun, probed, timeout: float = 120.0) -> dict:
    """Each node of ``probed`` ((publisher, topic, node) of this test, one node each) has
    matched the publisher from its own side: a message it must refuse
    (``graph_fuzz.probe``), again every 0.5 s, until its count of refusals rose. DDS
    matching is not symmetric: a publisher may count a subscription that has not matched it
    yet, and a volatile reader drops what an unmatched writer sends, so a message sent once
    as soon as the publisher counts the subscription can be lost. Returns each node's
    /diagnostics once two reports in a row agree on its refusals (the probes all counted).
    """
    deadline = time.monotonic() + timeout

    def total(node):
        return fuzz.rejected_total(run.diagnostics.get(node, {}))
    before = {node: total(node) for _, _, node in probed}
    waiting = list(probed)
    while waiting:
        for pub, topic, _ in waiting:
            pub.publish(fuzz.probe(topic, 0))
        fuzz._spin(run, 0.5)
        waiting = [w for w in waiting if total(w[2]) <= before[w[2]]]
        assert not waiting or time.monotonic() < deadline, f'no probe counted by {waiting}'
    fuzz._settled(run, list(before), deadline)
    return {node: dict(run.diagnostics[node]) for node in before}


def learner_parameters(run: GraphRun) -> dict:
    """Each learner's ``role`` and ``seed`` as its parameter service gives them."""
    found = {}
    for ns, _, _ in ROBOTS:
        client = AsyncParameterClient(run.node, f'{ns}/learner')
        run.spin_until(lambda: client.services_are_ready(), 60, f'{ns}/learner parameters')
        future = client.get_parameters(['role', 'seed'])
        run.spin_until(future.done, 60, f'{ns}/learner parameters')
        values = future.result().values
        found[ns] = (values[0].string_value, values[1].integer_value)
    return found


@pytest.fixture(scope='module')
def macros_run(tmp_path_factory):
    """100 lockstep trials with macros, composed; what the graph looked like while it ran.
    ``run.batch``: the batch engine's 100 trials (a future), run by a process of its own
    while the graph runs (after the run, in the loaded suite, they took 15 s more).
    """
    learners = tuple(LearnerConfig(role=role, use_macros=True) for role in ('sender', 'receiver'))
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context('spawn')) as engine:
        run_dir = tmp_path_factory.mktemp('macros')
        batch = engine.submit(run_trials, load().task('rendered'), learners, SEED, [0], 100)
        run = graph_run(run_dir, trials=100, composed=True)
        run.batch = batch
        try:
            run.processes = list(run.group.processes)
            run.spin_until(lambda: graph_seen(run), 120, 'every node and topic of the graph')
            run.parameters = learner_parameters(run)
            run.wait_finished(timeout=900)
            mated = sum(1 for e in run.ends.values() if not e.truncated)
            run.spin_until(lambda: all(run.counter(f'{ns}/{node}', 'matings') >= mated
                                       for ns, _, _ in ROBOTS
                                       for node in ('learner', 'ir_link')),
                           10, 'the last diagnostics')
        finally:
            run.codes = run.close(check=False)
    return run


def test_graph_has_every_node_and_topic_in_both_namespaces(macros_run):
    for ns, _, _ in ROBOTS:
        for name in ('vision', 'learner', 'wheels', 'ir_link'):
            assert (ns, name) in macros_run.nodes
        for topic, type_name in ROBOT_TOPICS:
            assert macros_run.topics.get(f'{ns}/{topic}') == [type_name], f'{ns}/{topic}'
    assert ('/', 'simulator') in macros_run.nodes
    assert macros_run.topics['/clock'] == ['rosgraph_msgs/msg/Clock']
    assert macros_run.topics['/trial_event'] == ['cr_interfaces/msg/TrialEvent']
    for topic in ('/tf', '/tf_static'):
        assert macros_run.topics[topic] == ['tf2_msgs/msg/TFMessage'], topic
    assert macros_run.topics['/simulator/markers'] == ['visualization_msgs/msg/MarkerArray']


def test_run_completes_and_every_node_stops_cleanly(macros_run):
    assert sorted(macros_run.ends) == list(range(100))
    assert sorted(macros_run.records) == list(range(100))     # both learners' books too
    assert all(code == 0 for code in macros_run.codes.values()), macros_run.codes


def test_composed_nodes_have_the_parameters_of_separate_ones(macros_run):
    """One process (cr_bringup.container) holds every node -- with the names and topics of
    separate processes (above) and their parameters: each learner's role from the shared
    parameter file, its seed from the run's own.
    """
    assert macros_run.processes == [CONTAINER]
    assert macros_run.codes == {CONTAINER: 0}, macros_run.group.log_text(CONTAINER)[-3000:]
    assert macros_run.parameters == {ns: (role, SEED) for ns, _, role in ROBOTS}
    log = macros_run.group.log_text(CONTAINER)
    assert 'Traceback' not in log, log[-3000:]


def test_a_mating_gives_both_learners_plus_one(macros_run):
    mated = [r for r in macros_run.records.values() if r['mated']]
    assert mated
    for ns, _, _ in ROBOTS:
        assert macros_run.counter(f'{ns}/learner', 'matings') == len(mated)
        assert macros_run.counter(f'{ns}/ir_link', 'matings') == len(mated)
    # the +1 is in each robot's books: +1 minus one per loss of vision
    assert all(r['reward'][0] <= 1.0 and r['reward'][1] <= 1.0 for r in mated)
    assert any(r['reward'][0] == 1.0 and r['reward'][1] == 1.0 for r in mated)


def test_learning_improves_over_100_trials(macros_run):
    rewards = [float(macros_run.records[t]['reward'][0]) for t in range(100)]
    first, last = sum(rewards[:20]) / 20, sum(rewards[-20:]) / 20
    assert last > first, (first, last)


def test_first_100_trials_equal_the_batch_engine(macros_run):
    batch = macros_run.batch.result()[0]
    graph = macros_run.record_array()[0]
    assert graph.tobytes() == batch.tobytes()


def test_nan_state_and_forged_ir_frames_are_rejected(tmp_path):
    """Visual states with NaN, and IR frames forged without the run's key -- fresh sequence
    numbers, the MAC anyone can compute (as a CRC was), the 2**32-1 REQUEST that once blocked
    every later mating -- are refused and counted; the run goes on mating.
    """
    run = graph_run(tmp_path, trials=4, observers=2,    # the second: once shaken hands
                    composed=True)
    try:
        far = 10**6   # a stamp newer than any real one, so the state is not merely stale
        bad_state = run.node.create_publisher(VisualState, '/cr1/vision/state', 10)
        forged = {ns: run.node.create_publisher(IrFrame, f'{ns}/ir/rx', 10)
                  for ns in ('/cr1', '/cr2')}
        probed = [(bad_state, '/cr1/vision/state', '/cr1/learner')] + [
            (pub, f'{ns}/ir/rx', f'{ns}/ir_link') for ns, pub in forged.items()]
        run.spin_until(lambda: all(p.get_subscription_count() > 0 for p, _, _ in probed)
                       and all(n in run.diagnostics for _, _, n in probed)
                       and all('epoch' in run.diagnostics.get(f'{ns}/ir_link', {})
                               for ns in ('/cr1', '/cr2')), 120, 'the injection subscribers')
        # every message below is sent once: each node must have matched its publisher from
        # its side first. The graph waits for that (its first trial waits for the second
        # observer): a handshake that takes seconds cannot let a 4-trial run end first.
        baseline = handshake(run, probed)
        # everything is injected before the first trial (it waits for the second observer,
        # below): the composed graph runs its 4 trials in about a second, and a loaded
        # machine could deliver what came during them only after the last
        for k in range(3):
            msg = VisualState(feature=VisualState.FACE, angle=math.nan, size=0.5)
            msg.header.stamp.sec = far + k
            msg.header.frame_id = 'cr1/camera'
            bad_state.publish(msg)
        sender_epoch, receiver_epoch = (int(run.diagnostics[f'{ns}/ir_link']['epoch'])
                                        for ns in ('/cr1', '/cr2'))
        run_key = bytes.fromhex(next(s.params['auth_key'] for s in run.specs
                                     if s.executable == 'ir_link'))
        guessed = bytes(range(32))
        frames = [   # (key, frame, why it is refused)
            (b'', protocol.Frame(1, 2, sender_epoch, 0, 1000, protocol.REQUEST, b'{}'),
             'forged'),
            (b'', protocol.Frame(1, 2, sender_epoch, receiver_epoch, 1001, protocol.CONFIRM),
             'forged'),
            (guessed, protocol.Frame(1, 2, 2**64 - 1, 0, 2**32 - 1, protocol.REQUEST, b'{}'),
             'forged'),
            (guessed, protocol.Frame(2, 1, receiver_epoch, sender_epoch, 77,
                                     protocol.ACKNOWLEDGE, b'{}'), 'forged'),
            # a third robot of this run, with the key: not the partner
            (run_key, protocol.Frame(3, 2, 1, 0, 1, protocol.REQUEST, b'{}'), 'foreign'),
        ]
        for key, frame, _ in frames:
            forged[f'/cr{frame.to_id}'].publish(frame_to_msg(protocol.sign(frame, key)))
        injected_in = len(run.ends)      # the trial running while the frames came: none
        run.spin_until(lambda: run.counter('/cr1/learner', 'rejected_state') >= 3, 60,
                       'the NaN states to be counted')
        run.node.create_subscription(TrialEvent, '/trial_event', lambda msg: None, 10)
        run.wait_finished(timeout=600)
        mated = sum(1 for e in run.ends.values() if not e.truncated)
        # the counters checked below from reports after the last mating: the IR links' too
        run.spin_until(lambda: all(run.counter(f'{ns}/{node}', 'matings') >= mated
                                   for ns, _, _ in ROBOTS for node in ('learner', 'ir_link')),
                       10, 'the last diagnostics')
        assert sorted(run.ends) == list(range(4)) and injected_in == 0
        # every trial after the forged frames mated (the 2**32-1 REQUEST blocked nothing)
        assert all(not run.ends[t].truncated for t in range(4)), run.ends
        for ns, _, _ in ROBOTS:
            assert run.counter(f'{ns}/learner', 'matings') == mated
            assert run.counter(f'{ns}/ir_link', 'matings') == mated
        for ns, robot_id, _ in ROBOTS:   # each refusal counted, and nothing else refused
            probes = {k: int(v) for k, v in baseline[f'{ns}/ir_link'].items()
                      if k.startswith('frames_rejected_') and int(v)}
            assert set(probes) == {'frames_rejected_forged'}, (ns, probes)   # the probes only
            want = Counter(f'frames_rejected_{why}' for _, f, why in frames if f.to_id == robot_id)
            got = {k: int(v) for k, v in run.diagnostics[f'{ns}/ir_link'].items()
                   if k.startswith('frames_rejected_') and int(v)}
            assert got == dict(want + Counter(probes)), (ns, got, probes)
        final = checkpoint.load(tmp_path / 'cr1_learner.npz')
        assert all(math.isfinite(v) for v in final.theta.flat)
    finally:
        codes = run.close(check=False)
    assert all(code == 0 for code in codes.values()), codes


def test_realtime_graph_runs_asynchronously_and_mates(tmp_path):
    """Wall clock, each robot's camera on its own 200 ms timer 130 ms apart, the hardware-like
    profile (stochastic IR over a wider cone, the 240 ms computational delay).
    """
    run = GraphRun(graph_nodes(seed=SEED, trials=2, mode='realtime', use_macros=True,
                               config=load(sets=['profile=hardware']),
                               run_dir=tmp_path, observers=1), tmp_path)
    try:
        run.wait_finished(timeout=900)
        assert sorted(run.ends) == [0, 1]
        run.spin_until(lambda: run.counter('/simulator', 'cr1_commands') > 0, 10,
                       'the realtime timing diagnostics')
        sim = run.diagnostics['/simulator']
        for robot in ('cr1', 'cr2'):
            assert 150.0 < float(sim[f'{robot}_period_mean_ms']) < 260.0, sim
            assert float(sim[f'{robot}_latency_p50_ms']) >= 0.0
        mated = sum(1 for e in run.ends.values() if not e.truncated)
        assert mated >= 1
    finally:
        codes = run.close(check=False)
    assert all(code == 0 for code in codes.values()), codes
