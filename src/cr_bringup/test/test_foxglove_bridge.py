"""The live view: the whole lockstep graph with ``foxglove_bridge``, watched over the Foxglove
WebSocket protocol by two real clients (cr_bringup.foxglove_client, on the websockets
package): one subscribed to every channel and reading everything, one subscribed to both
cameras that never reads. Composed (every node and the bridge in one real process,
cr_bringup.container), real DDS, an isolated domain.

The first trial starts only once the reading client has subscribed to every channel (the
simulator counts the bridge's subscription to /trial_event, made on its behalf, among the
observers it waits for), so it sees the run from its first step whatever the machine's speed.
The live run's bridge queues more messages per client than the whole run sends
(``LIVE_BACKLOG``), so the reading client loses none however slowly it reads on a loaded
machine; what a server does with a client whose queue is full is tested without the graph.
"""
from __future__ import annotations

from collections import defaultdict
import json
import re
import threading
import time

from cr_bag.discovery import import_message_type
from cr_bag.schema import message_definition
from cr_bringup.colony_graph import colony_nodes, run_colony
from cr_bringup.experiment_args import parse_args
from cr_bringup.foxglove_bridge import DEFAULT_PORT, FoxgloveError, FoxgloveServer
from cr_bringup.foxglove_client import decoder, FoxgloveClient, Message
from cr_bringup.foxglove_layout import COLONY_LAYOUT_FILE, LAYOUT_FILE, layout_json
from cr_bringup.graph import config_file, graph_nodes, ROBOTS, step_topics
from cr_bringup.graph_run import GraphRun
from cr_evolution import engine
from cr_evolution.genome import HIGH, LOW
from cr_interfaces.msg import TrialEvent, VisualState
from cr_learner.config import LearnerConfig
from cr_sim.config import load
from cr_sim.trial import run_trials
import numpy as np
import pytest
from rclpy.serialization import deserialize_message

SEED = 28         # its first trials are short (the batch engine: 286 steps for 5)
TRIALS = 5
BRIDGE = '/foxglove_bridge'
#: The live bridge's queue per client: more than the messages of the whole run (about 25 a
#: step), so that no message the reading client checks is ever dropped.
LIVE_BACKLOG = 100_000
CAMERAS = [f'{ns}/camera/image_raw' for ns, _, _ in ROBOTS]
#: Every topic of the graph's steps and trials, and the diagnostics.
GRAPH_TOPICS = step_topics('lockstep') + ['/diagnostics']
#: Topics with a message in every step, and the latched books: each must reach the client.
EVERY_STEP = ['/clock', '/trial_event', '/diagnostics'] + [
    f'{ns}/{t}' for ns, _, _ in ROBOTS for t in (
        'camera/image_raw', 'pose', 'vision/blobs', 'vision/state', 'learner/decision',
        'learner/trial', 'cmd_vel', 'ir/status')]


class Reader(threading.Thread):
    """Watches every channel of a client until its connection closes, counting the messages
    and keeping the first ones of each topic, and every trial event.
    """

    def __init__(self, client: FoxgloveClient):
        super().__init__(daemon=True)
        self.client = client
        self.counts: dict[str, int] = defaultdict(int)
        self.first: dict[str, list] = defaultdict(list)

    def run(self) -> None:
        self.client.watch(self.keep)

    def keep(self, msg: Message) -> None:
        self.counts[msg.topic] += 1
        if len(self.first[msg.topic]) < 3 or msg.topic == '/trial_event':
            self.first[msg.topic].append(msg)


def first_frames(client: FoxgloveClient, topics, timeout: float) -> None:
    """Read until a message of each of ``topics`` came: the client's subscriptions stand."""
    missing = set(topics)
    deadline = time.monotonic() + timeout
    while missing:
        assert time.monotonic() < deadline and not client.closed, f'no message on {missing}'
        msg = client.receive(timeout=1.0)
        if msg is not None:
            missing.discard(msg.topic)


@pytest.fixture(scope='module')
def live(tmp_path_factory):
    """A lockstep run with the bridge and its two clients; what each side saw."""
    run_dir = tmp_path_factory.mktemp('live')
    # observers: GraphRun's own, and the bridge's /trial_event for the reading client
    specs = graph_nodes(seed=SEED, trials=TRIALS, use_macros=True, run_dir=run_dir,
                        observers=2, foxglove_port=0)
    specs[-1].params['client_backlog'] = LIVE_BACKLOG
    run = GraphRun(specs, run_dir, composed=True)
    reader = stalled = None
    try:
        run.spin_until(lambda: run.counter(BRIDGE, 'port') > 0, 120, "the bridge's port")
        url = f'ws://127.0.0.1:{int(run.counter(BRIDGE, "port"))}'
        stalled = FoxgloveClient(url, max_queue=1)
        stalled.wait_for_topics(CAMERAS, 120)
        stalled.subscribe(CAMERAS)
        watcher = FoxgloveClient(url)
        watcher.wait_for_topics(GRAPH_TOPICS, 120)
        watcher.subscribe(t for t in watcher.topics() if t != '/trial_event')
        watcher.subscribe(['/trial_event'])       # the last one: the first trial may start
        reader = Reader(watcher)
        reader.start()
        first_frames(stalled, CAMERAS, 300)       # then it reads nothing more until the end

        def graph_topics():     # while the graph runs (composed, it ends with the simulator)
            run.topics = dict(run.node.get_topic_names_and_types())
            return set(GRAPH_TOPICS) <= set(run.topics)
        run.spin_until(graph_topics, 120, "the graph's topics")
        run.wait_finished(timeout=900)
        run.bridge = dict(run.diagnostics[BRIDGE])
        run.stalled_images = 0            # what it can still read, now that it reads
        while stalled.receive(timeout=1.0) is not None:
            run.stalled_images += 1
    finally:
        run.codes = run.close(check=False)
        for client in (stalled, reader and reader.client):
            if client is not None:
                client.close()
        if reader is not None:
            reader.join(timeout=10)
    run.reader = reader
    return run


@pytest.mark.slow      # (the module's graph run: its scope is scheduled first, conftest.py)
def test_the_run_completes_and_every_node_stops_cleanly(live):
    assert sorted(live.records) == list(range(TRIALS))
    assert all(code == 0 for code in live.codes.values()), live.codes


def test_every_topic_is_a_channel_with_the_bag_writers_schema(live):
    channels = live.reader.client.topics()
    assert set(GRAPH_TOPICS) <= set(live.topics)
    for topic, (type_name,) in live.topics.items():
        channel = channels[topic]
        assert channel['encoding'] == 'cdr' and channel['schemaEncoding'] == 'ros2msg', channel
        assert channel['schemaName'] == type_name
        assert channel['schema'] == message_definition(type_name)


def test_every_channel_decodes_to_what_was_published(live):
    channels = live.reader.client.topics()
    assert set(EVERY_STEP) <= set(live.reader.first), sorted(live.reader.first)
    for topic, msgs in live.reader.first.items():
        decode = decoder(channels[topic])
        msg_type = import_message_type(channels[topic]['schemaName'])
        for msg in msgs:
            decoded = decode(msg.data)
            assert type(decoded).__name__ == msg_type.__name__
            # the very bytes a ROS subscriber gets: rclpy reads the same message from them
            ros = deserialize_message(msg.data, msg_type)
            for name in ros.get_fields_and_field_types():
                if name == 'header':
                    assert decoded.header.frame_id == ros.header.frame_id
                elif isinstance(getattr(ros, name), (bool, int, float, str)):
                    a, b = getattr(decoded, name), getattr(ros, name)
                    assert a == b or (a != a and b != b), (topic, name, a, b)   # NaN == NaN


def test_images_states_and_decisions_as_the_graph_made_them(live):
    channels = live.reader.client.topics()

    def first(topic):
        """The first message the reading client received on ``topic``, decoded."""
        return decoder(channels[topic])(live.reader.first[topic][0].data)
    for ns, _, _ in ROBOTS:
        image = first(f'{ns}/camera/image_raw')
        assert (image.width, image.height, image.encoding) == (160, 120, 'rgb8')
        assert len(image.data) == 160 * 120 * 3
        assert image.header.frame_id == f'{ns.strip("/")}/camera'
        state = first(f'{ns}/vision/state')
        assert state.header.frame_id == f'{ns.strip("/")}/camera'
        assert (state.header.stamp.sec, state.header.stamp.nanosec) == (0, 0)   # step 0
        assert state.feature in (VisualState.NONE, VisualState.LED, VisualState.FACE)
        decision = first(f'{ns}/learner/decision')
        assert (decision.trial, decision.step) == (0, 0)     # the run from its first step
        assert len(decision.q_values) == 12                  # 9 primitives, 3 options
    # the log time is the run's sim time: the first step's messages are stamped 0
    assert live.reader.first['/cr1/learner/decision'][0].log_time < 1_000_000_000


def test_a_client_that_never_reads_does_not_stall_the_graph_and_the_reader_loses_nothing(live):
    """While the graph runs, the reading client loses no message; when the graph ends, the
    server's stop cuts off what it had not sent yet (a slow reader's tail).
    """
    assert sorted(live.records) == list(range(TRIALS))        # the graph ran to its end
    assert live.stalled_images > 0                               # what its queue held
    assert int(live.bridge['outbox_full']) == 0
    events = [deserialize_message(m.data, TrialEvent) for m in live.reader.first['/trial_event']]
    every = [(kind, trial) for trial in range(TRIALS) for kind in (TrialEvent.START,
                                                                   TrialEvent.END)]
    received = [(e.kind, e.trial) for e in events]
    assert received and received == every[:len(received)], received


def test_trials_equal_the_batch_engine_with_the_bridge_and_its_clients(live):
    learners = tuple(LearnerConfig(role=role, use_macros=True) for role in ('sender', 'receiver'))
    batch = run_trials(load().task('rendered'), learners, SEED, [0], TRIALS)[0]
    assert live.record_array()[0].tobytes() == batch.tobytes()


def test_the_launcher_option_and_the_graph():
    assert parse_args([]).foxglove is None
    assert parse_args(['--foxglove']).foxglove == DEFAULT_PORT
    assert parse_args(['--foxglove', '9001', '--trials', '3']).foxglove == 9001
    bridge = graph_nodes(foxglove_port=9001)[-1]
    assert (bridge.package, bridge.executable, bridge.namespace) == (
        'cr_bringup', 'foxglove_bridge', '')
    assert bridge.params == {'port': 9001, 'use_sim_time': True}
    assert all(s.executable != 'foxglove_bridge' for s in graph_nodes())


def test_a_taken_port_is_one_error():
    first = FoxgloveServer(port=0)
    try:
        with pytest.raises(FoxgloveError, match=f'127.0.0.1:{first.port}'):
            FoxgloveServer(port=first.port)
    finally:
        first.stop()


def test_a_client_that_never_reads_loses_frames_and_does_not_hold_up_the_servers_stop():
    """Its oldest frames are dropped, never waited for, and the server counts and names it.
    The SDK's own stop waits about 48 s for such a client's close handshake; the run's stop
    (the bridge's shutdown) waits for it ``timeout`` s at most.
    """
    server = FoxgloveServer(port=0)
    server.add_channel('/image', 'std_msgs/msg/String', 'string data')
    stalled = FoxgloveClient(server.url, max_queue=1)
    try:
        stalled.wait_for_topics(['/image'], 30)
        stalled.subscribe(['/image'])
        deadline = time.monotonic() + 30
        while not server.subscribed_topics():
            assert time.monotonic() < deadline, 'the client never subscribed'
            time.sleep(0.05)
        frame = bytes(160 * 120 * 3)
        for _ in range(3000):          # more than the backlog and the socket buffers hold
            server.forward('/image', frame)
        deadline = time.monotonic() + 30
        while not server.outbox_full:          # the SDK's log, from the server's thread
            assert time.monotonic() < deadline, 'no report of the full queue'
            time.sleep(0.05)
        assert server.stats()['dropping_clients']
        begun = time.monotonic()
        server.stop(timeout=1.0)   # False when the client still held its connection then
        assert time.monotonic() - begun < 20.0
    finally:
        stalled.close(timeout=1.0)


def test_the_layout_file_is_the_layout_and_shows_graph_topics():
    text = config_file(LAYOUT_FILE).read_text()
    assert text == layout_json()
    topics = set()

    def walk(node):
        if isinstance(node, dict):
            for key, value in node.items():
                if key in ('value', 'xValuePath', 'imageTopic', 'topicToRender'):
                    topics.add(value.split('.')[0])
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)
    walk(json.loads(text))
    graph = set(GRAPH_TOPICS)
    assert topics and topics <= graph, topics - graph
    assert set(CAMERAS) | {'/cr1/pose', '/cr2/pose', '/cr1/learner/decision',
                           '/cr2/learner/decision', '/diagnostics'} <= topics


#: What a colony's live view shows (cr_bringup.foxglove_layout.colony_layout, 4 robots).
COLONY_TOPICS = ['/colony/markers', '/colony/population', '/diagnostics'] + [
    f'/cr{i}/{t}' for i in range(1, 5) for t in ('battery_state', 'colony/event')]


def test_the_colony_layout_file_is_the_layout_of_four_robots_and_their_topics():
    text = config_file(COLONY_LAYOUT_FILE).read_text()
    assert text == layout_json(4)
    shown = set()

    def walk(node):
        if isinstance(node, dict):
            for key, value in node.items():
                if key in ('value', 'xValuePath', 'topicPath', 'topicToRender'):
                    shown.add(value.split('{')[0].split('.')[0])
                walk(value)
            shown.update(node.get('topics', {}) if isinstance(node.get('topics'), dict) else [])
        elif isinstance(node, list):
            for value in node:
                walk(value)
    walk(json.loads(text))
    assert shown == set(COLONY_TOPICS), shown ^ set(COLONY_TOPICS)


def test_a_realtime_colony_of_four_is_seen_live_in_foxglove(tmp_path):
    """A 4-robot colony in realtime (a step every 13 ms: k = 15; 20 s), composed with the bridge:
    its matings' genomes cross over IR while the colony's clock runs on; a client gets the
    markers of the robots, packs and matings (drawn while recent, cr_colony.markers) and the
    robots' battery states.
    """
    steps = 1500
    specs = colony_nodes(4, 4, steps, tmp_path, sets=['colony.mating_refractory=100'],
                         foxglove_port=0, mode='realtime', real_time_factor=15.0)
    done = {}
    runner = threading.Thread(target=lambda: done.update(codes=run_colony(
        specs, tmp_path, timeout=600, composed=True)))
    runner.start()
    client = None
    try:
        deadline = time.monotonic() + 120
        log = tmp_path / 'logs' / 'container.log'
        url = None
        while url is None:
            assert time.monotonic() < deadline and runner.is_alive(), 'no bridge came up'
            found = re.search(r'Foxglove WebSocket server on (ws://\S+)',
                              log.read_text() if log.exists() else '')
            url = found and found.group(1)
            time.sleep(0.1)
        client = FoxgloveClient(url)
        client.wait_for_topics(COLONY_TOPICS[:1] + COLONY_TOPICS[3:], 120)
        client.subscribe(['/colony/markers', '/cr1/battery_state', '/cr4/battery_state'])
        seen = defaultdict(list)
        while len(seen) < 3 or len(seen['/colony/markers']) < 5:
            assert time.monotonic() < deadline + 120 and runner.is_alive(), sorted(seen)
            msg = client.receive(timeout=1.0)
            if msg is not None:
                seen[msg.topic].append(decoder(client.topics()[msg.topic])(msg.data))
        markers = seen['/colony/markers'][-1].markers
        assert {m.ns for m in markers} >= {'arena', 'robots', 'labels', 'batteries', 'matings'}
        assert 0.0 <= seen['/cr4/battery_state'][-1].percentage <= 1.0
    finally:
        if client is not None:
            client.close()
        runner.join(timeout=700)
    assert done['codes'] == {'container': 0}, done
    world = np.load(tmp_path / 'world.npz')
    sim = json.loads(str(world['counters']))
    assert sim['steps'] == steps and int(world['CI'][0, engine.STEP]) == steps, sim
    assert sim['matings'] > 0 and sim['exchanges_done'] > 0, sim     # genomes crossed
    assert sim['ir_relayed'] >= 3 * sim['exchanges_done'], sim
    genomes = world['genomes'][0]
    assert np.all((genomes >= LOW) & (genomes <= HIGH))
