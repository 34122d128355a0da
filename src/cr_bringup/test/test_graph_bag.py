"""Recording the real node graph: one recorded 10-trial lockstep run, read back, replayed and
analysed; and a recorder killed with SIGKILL in the middle of a run.

The run is the experiment launcher's own (:func:`cr_bringup.experiment.run_condition` with
``record=True``), composed (every node in one process; the recorder killed is of separate
processes): every process installed, real DDS, an isolated domain.
"""
from __future__ import annotations

from collections import defaultdict
import json
import signal
import time

from cr_bag import cli as bag_tools
from cr_bag.analysis import trial_records
from cr_bag.reader import open_bag
from cr_bag.schema import BagError, StorageFilter
from cr_bringup.experiment import bag_dir, run_condition
from cr_bringup.graph import graph_nodes
from cr_bringup.graph_run import GraphRun, start_graph
from cr_common.processes import ProcessGroup, ros_args
from cr_common.robots import STEP_NS
from cr_interfaces.msg import TrialEvent, VisualState
from cr_study.results import read_trials
import cv2
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SEED = 28         #: its first trials are short (the batch engine: 564 steps for 10)
TRIALS = 10
#: The run whose recorder is killed: a first trial of 146 steps, then 108 more before its end
#: (the kill must come before the run ends)
KILLED_SEED = 1
#: Topics with exactly one message per control step and robot (up to retransmissions).
PER_STEP = {f'{ns}/{topic}': type_name for ns in ('/cr1', '/cr2') for topic, type_name in (
    ('camera/image_raw', 'sensor_msgs/msg/Image'),
    ('pose', 'geometry_msgs/msg/PoseStamped'),
    ('vision/blobs', 'cr_interfaces/msg/Blobs'),
    ('vision/state', 'cr_interfaces/msg/VisualState'),
    ('learner/decision', 'cr_interfaces/msg/Decision'),
    ('camera/camera_info', 'sensor_msgs/msg/CameraInfo'),
    ('odom', 'nav_msgs/msg/Odometry'),
    ('cmd_vel', 'geometry_msgs/msg/TwistStamped'))}
TYPES = {**PER_STEP, '/clock': 'rosgraph_msgs/msg/Clock',
         '/trial_event': 'cr_interfaces/msg/TrialEvent', '/tf': 'tf2_msgs/msg/TFMessage',
         '/tf_static': 'tf2_msgs/msg/TFMessage',
         '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """The launcher's recorded run: its trial records, the bag, and what the bag holds."""
    out = tmp_path_factory.mktemp('recorded')
    results = run_condition('macros', TRIALS, SEED, 'lockstep', out, record=True,
                            progress=False, timeout=900, composed=True)
    path = bag_dir(out, 'macros')
    reader = open_bag(path)
    events, diagnostics = [], {}
    copies = defaultdict(lambda: defaultdict(list))   # topic -> stamp -> [CDR bytes]
    while reader.has_next():
        topic, data, _ = reader.read_next()
        obj = reader.decode(topic, data)
        if topic == '/trial_event':
            events.append(obj)
        elif topic == '/diagnostics':
            diagnostics.update({s.name: {kv.key: kv.value for kv in s.values}
                                for s in obj.status})
        elif topic == '/clock':
            copies[topic][stamp_ns(obj.clock)].append(data)
        elif topic in PER_STEP:
            copies[topic][stamp_ns(obj.header.stamp)].append(data)
    return {'out': out, 'path': path, 'results': results, 'info': reader.get_metadata(),
            'events': events, 'simulator': diagnostics['/simulator'], 'copies': copies}


def test_the_bag_is_closed_with_the_run_info_and_the_right_types(recorded):
    info = recorded['info']
    assert info.closed and info.storage_identifier == 'mcap'
    assert info.run_info == {'condition': 'macros', 'seed': SEED, 'experiment': 0,
                             'trials': TRIALS, 'mode': 'lockstep'}
    topics = {t.topic_metadata.name: t.topic_metadata.type
              for t in info.topics_with_message_count}
    for topic, type_name in TYPES.items():
        assert topics[topic] == type_name, topic
    # every publisher the recorder recorded was a node of the run (its enclave)
    assert info.custom_data['run_enclave'].startswith('/cr_run_')
    assert json.loads(info.custom_data['foreign_publishers']) == []


def test_every_trial_has_its_start_and_end(recorded):
    kinds = sorted((e.trial, e.kind) for e in recorded['events'])
    assert kinds == [(t, k) for t in range(TRIALS) for k in (TrialEvent.START, TrialEvent.END)]


def test_every_step_of_both_robots_is_in_the_bag(recorded):
    ends = [e for e in recorded['events'] if e.kind == TrialEvent.END]
    steps = sum(e.steps for e in ends)
    assert steps == int(recorded['simulator']['steps'])
    every_step = {k * STEP_NS for k in range(steps)}
    copies = recorded['copies']
    retransmits = int(recorded['simulator']['retransmits'])
    for topic in ('/clock', *PER_STEP):
        assert set(copies[topic]) == every_step, topic
        # a step sent again (retransmission) is the same message again, bytes and all
        extra = 0
        for stamp, data in copies[topic].items():
            assert all(d == data[0] for d in data), (topic, stamp)
            extra += len(data) - 1
        assert extra <= retransmits, (topic, extra, retransmits)


def test_cr_bag_analyze_gives_the_launchers_trial_records(recorded, tmp_path):
    assert bag_tools.main(['analyze', str(recorded['path']), '--out', str(tmp_path),
                           '--no-plots']) == 0
    seed, experiments, records = read_trials(str(tmp_path / 'trials.csv'))['macros']
    assert (seed, experiments) == (SEED, [0])
    assert records.shape == recorded['results'].shape == (1, TRIALS)
    for field in records.dtype.names:
        if records.dtype[field].base.kind == 'f':
            np.testing.assert_allclose(records[field], recorded['results'][field], atol=1e-6)
        else:
            np.testing.assert_array_equal(records[field], recorded['results'][field], field)
    ends = {e.trial: e for e in recorded['events'] if e.kind == TrialEvent.END}
    assert [int(r['steps']) for r in records[0]] == [ends[t].steps for t in range(TRIALS)]


def test_cr_bag_render_draws_a_frame_per_step_of_the_recorded_trials(recorded, tmp_path):
    out = tmp_path / 'trials.mp4'
    assert bag_tools.main(['render', str(recorded['path']), '--trials', '1-3', '--out',
                           str(out)]) == 0
    ends = {e.trial: e.steps for e in recorded['events'] if e.kind == TrialEvent.END}
    video = cv2.VideoCapture(str(out))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == sum(ends[t] for t in (1, 2, 3))
    assert (video.get(cv2.CAP_PROP_FRAME_WIDTH), video.get(cv2.CAP_PROP_FRAME_HEIGHT)) == \
        (800, 552)


def test_replayed_images_give_a_fresh_vision_node_the_recorded_states(recorded, tmp_path):
    """Only /cr1/camera/image_raw, at the recorded pace, into a vision node started alone.

    The replay loops until every image's state has come, then is stopped: it plays once its
    publisher counts the vision node's subscription, which may not have matched the
    publisher yet (DDS matching is not symmetric) and then drops the first images, as this
    test's subscription may drop the first states. A state never depends on an earlier
    image, so an image played again gives its state again.
    """
    images = set(recorded['copies']['/cr1/camera/image_raw'])
    recorded_states = {t: s for t, s in _states(open_bag(recorded['path'])).items()
                       if t in images}
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node('replay_listener', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    replayed = defaultdict(set)
    sub = node.create_subscription(VisualState, '/cr1/vision/state', lambda m: replayed[
        stamp_ns(m.header.stamp)].add(_fields(m)), 1000)

    def spin_until(predicate, timeout, what):
        deadline = time.monotonic() + timeout
        while not predicate():
            assert time.monotonic() < deadline, f'timed out waiting for {what}'
            executor.spin_once(timeout_sec=0.05)

    group = ProcessGroup(tmp_path / 'logs')
    try:
        vision = next(s for s in graph_nodes(seed=SEED) if s.name == 'cr1/vision')
        start_graph(group, [vision], tmp_path)
        spin_until(lambda: sub.get_publisher_count() >= 1, 60, 'the vision node')
        group.start('replay', 'cr_bag', 'replay', ros_args(params={
            'bag': str(recorded['path']), 'topics': ['/cr1/camera/image_raw'], 'rate': 1.0,
            'wait_for_subscribers': 1, 'loop': True}))
        spin_until(lambda: set(recorded_states) <= set(replayed) or group.exited(), 900,
                   'a state of every replayed image')
        assert not group.exited(), {n: group.log_text(n)[-3000:] for n in group.exited()}
    finally:
        codes = group.stop()
        node.destroy_node()
        rclpy.shutdown(context=context)
    assert codes == {'cr1/vision': 0, 'replay': 0}
    assert set(replayed) == set(recorded_states)
    for stamp, states in replayed.items():
        assert states == {recorded_states[stamp]}, stamp


def _fields(state) -> tuple:
    """What a state says, exactly (repr: a float's shortest exact text, and NaN == NaN)."""
    return (state.header.frame_id, int(state.feature),
            *(repr(float(v)) for v in (state.angle, state.size, state.bearing, state.area)))


def _states(reader) -> dict:
    states = {}
    reader.set_filter(StorageFilter(topics=['/cr1/vision/state']))
    while reader.has_next():
        topic, data, _ = reader.read_next()
        state = reader.decode(topic, data)
        fields = _fields(state)
        assert states.setdefault(stamp_ns(state.header.stamp), fields) == fields
    return states


def test_a_recorder_killed_during_a_run_leaves_a_bag_the_tools_read(tmp_path):
    run = GraphRun(graph_nodes(seed=KILLED_SEED, trials=3, run_dir=tmp_path, record=True,
                               observers=1), tmp_path)
    path = tmp_path / 'bag'
    try:
        run.spin_until(lambda: 0 in _trials_on_disk(path), 300, 'trial 0 in the bag on disk')
        run.group.kill('recorder', signal.SIGKILL)
        run.group.forget('recorder')
        run.wait_finished(timeout=300)
    finally:
        run.close()
    assert not (path / 'metadata.yaml').exists()
    killed = open_bag(path)
    assert not killed.get_metadata().closed
    # read to its last complete chunk: at least the trial seen on disk before the kill
    trials = [int(r['trial']) for r in trial_records(killed)]
    assert trials[:1] == [0] and trials == list(range(len(trials))), trials
    assert bag_tools.main(['reindex', str(path)]) == 0
    rebuilt = open_bag(path)
    assert rebuilt.closed
    assert [int(r['trial']) for r in trial_records(rebuilt)] == trials


def _trials_on_disk(path) -> list:
    """The ended trials readable from a bag being written (its complete chunks)."""
    try:
        return [int(r['trial']) for r in trial_records(open_bag(path))]
    except BagError:
        return []
