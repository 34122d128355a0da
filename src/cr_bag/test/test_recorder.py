"""The recorder node in its own process, over real DDS, into a bag read back with cr_bag."""
import json
import signal
import time

from cr_bag.reader import open_bag
from cr_bag.reindex import Reindexer
from cr_bag.schema import BagError, StorageOptions
from cr_bag.writer import SequentialWriter
from cr_common.link_check_node import MESSAGE_TYPES, sample_messages
from cr_common.processes import ProcessGroup, ros_args
from cr_interfaces.msg import IrFrame, VisualState
from publisher_process import PublisherProcess
import pytest
from rclpy.serialization import deserialize_message

pytestmark = pytest.mark.ros

RUN_INFO = {'seed': 42, 'condition': 'macros', 'trials': 3}


def wait_for(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f'timed out waiting for {what}')


def start_recorder(group, name, output, **params):
    params = {'output': str(output), 'discovery_period': 0.1, **params}
    group.start(name, 'cr_bag', 'recorder', ros_args(params=params))
    wait_for(lambda: 'recording to' in group.log_text(name) or group.exited(), 30.0,
             'the recorder to start')


def state(k: int) -> VisualState:
    """A face state numbered k (header.stamp.sec)."""
    msg = VisualState(feature=VisualState.FACE, angle=0.5, size=0.25)
    msg.header.stamp.sec = k
    return msg


def messages(reader) -> list:
    """(topic, CDR bytes, log time) of every message left in a reader."""
    out = []
    while reader.has_next():
        out.append(reader.read_next())
    return out


def readable_count(path, topic=None) -> int:
    """Messages (of ``topic``, if given: a bag of every topic has the nodes' /rosout and
    /parameter_events too) readable so far from a bag being recorded (complete chunks only).
    """
    try:
        return sum(topic in (None, t) for t, _, _ in messages(open_bag(path)))
    except BagError:
        return 0


def test_records_both_link_check_namespaces(tmp_path):
    out = tmp_path / 'bags' / 'run1'
    with ProcessGroup(tmp_path / 'logs') as group:
        # /cr2 waits for an absent partner, so both keep their latched samples up until
        # stopped; the recorder joins late and must still get every sample (transient local)
        for robot_id, ns, partner in ((1, '/cr1', '/cr2'), (2, '/cr2', '/nobody')):
            group.start(ns, 'cr_common', 'link_check', ros_args(
                namespace=ns, params={'robot_id': robot_id, 'partner': partner,
                                      'timeout': 300.0}))
        start_recorder(group, 'recorder', out, topics=[
            f'{ns}/link_check/{t.__name__}' for ns in ('/cr1', '/cr2') for t in MESSAGE_TYPES],
            run_info=json.dumps(RUN_INFO), flush_period=0.1)
        wait_for(lambda: readable_count(out) >= 2 * len(MESSAGE_TYPES), 60.0,
                 'every sample of both namespaces in the bag')
        group.kill('recorder', signal.SIGINT)
        assert group.processes['recorder'].returncode == 0, group.log_text('recorder')
        assert not {'/cr1', '/cr2'} & set(group.exited()), 'a link_check ended early'

    reader = open_bag(out)
    info = reader.get_metadata()
    assert info.closed and info.message_count == 2 * len(MESSAGE_TYPES)
    assert info.run_info == RUN_INFO
    topics = {t.topic_metadata.name: t for t in info.topics_with_message_count}
    for robot_id, ns in ((1, '/cr1'), (2, '/cr2')):
        for msg_type in MESSAGE_TYPES:
            topic = topics[f'{ns}/link_check/{msg_type.__name__}']
            assert topic.topic_metadata.type == f'cr_interfaces/msg/{msg_type.__name__}'
            assert topic.message_count == 1
            assert topic.topic_metadata.offered_qos_profiles[0]['durability'] == \
                'transient_local'
            assert topic.topic_metadata.type_description_hash.startswith('RIHS01_')
    while reader.has_next():
        topic, data, log_time = reader.read_next()
        robot_id = int(topic[3])
        msg_type = next(t for t in MESSAGE_TYPES if topic.endswith('/' + t.__name__))
        assert deserialize_message(data, msg_type) == sample_messages(robot_id)[msg_type]
        assert abs(log_time - time.time_ns()) < 600e9  # receive time, wall clock
        if topic == '/cr2/link_check/IrFrame':
            assert reader.decode(topic, data).sequence == sample_messages(2)[IrFrame].sequence


def test_sigkill_leaves_a_readable_bag_that_reindex_rebuilds(tmp_path):
    out = tmp_path / 'killed'
    with PublisherProcess([(VisualState, '/stream/state')], 'streamer') as streamer, \
            ProcessGroup(tmp_path / 'logs') as group:
        start_recorder(group, 'recorder', out, chunk_size=4096, flush_period=0.1)
        streamer.wait_for_subscriber()
        sent = streamer.send(state, 0, 600)
        # everything sent so far is in complete chunks before the last burst
        wait_for(lambda: readable_count(out, '/stream/state') >= 600, 60.0,
                 'the first 600 messages in the bag')
        streamer.send(state, sent, 50, period=0.0)
        group.kill('recorder', signal.SIGKILL)

    assert not (out / 'metadata.yaml').exists()

    def numbers(reader):
        return [deserialize_message(data, VisualState).header.stamp.sec
                for topic, data, _ in messages(reader) if topic == '/stream/state']

    reader = open_bag(out)
    assert not reader.closed
    recorded = numbers(reader)
    assert recorded == list(range(len(recorded)))      # a prefix, in order, nothing skipped
    assert 600 <= len(recorded) <= 650, len(recorded)
    info = reader.get_metadata()
    assert not info.closed and 'not closed' in info.problem and not info.damaged
    assert {t.topic_metadata.name: t.message_count for t in info.topics_with_message_count}[
        '/stream/state'] == len(recorded)

    rebuilt = Reindexer().reindex(StorageOptions(str(out))).info
    assert rebuilt.closed and (out / 'metadata.yaml').is_file()
    again = open_bag(out)
    assert numbers(again) == recorded
    assert {t.name: t.type for t in again.get_all_topics_and_types()}['/stream/state'] == \
        'cr_interfaces/msg/VisualState'


def test_sigterm_closes_the_bag(tmp_path):
    out = tmp_path / 'term'
    with PublisherProcess([(VisualState, '/stream/state')], 'streamer') as streamer, \
            ProcessGroup(tmp_path / 'logs') as group:
        start_recorder(group, 'recorder', out, exclude=['/rosout', '/parameter_events'],
                       flush_period=0.1)
        streamer.wait_for_subscriber()
        streamer.send(state, 0, 100)
        wait_for(lambda: readable_count(out) >= 100, 60.0, 'the 100 messages in the bag')
        group.kill('recorder', signal.SIGTERM)
        assert group.processes['recorder'].returncode == 0, group.log_text('recorder')
    info = open_bag(out).get_metadata()
    assert info.closed
    assert [t.topic_metadata.name for t in info.topics_with_message_count] == ['/stream/state']
    assert info.message_count == 100


def test_the_bag_says_whether_a_publisher_outside_the_run_was_recorded(tmp_path):
    """run_enclave: a publisher of the run's enclave is the run's own; one of another enclave
    (another run in the same domain) is logged and listed in the bag's custom_data.
    """
    out = tmp_path / 'bag'
    with PublisherProcess([(VisualState, '/own/state')], 'own', enclave='/cr_run_a') as own, \
            PublisherProcess([(VisualState, '/other/state')], 'intruder',
                             enclave='/cr_run_b') as other, \
            ProcessGroup(tmp_path / 'logs') as group:
        group.start('recorder', 'cr_bag', 'recorder', ros_args(
            params={'output': str(out), 'discovery_period': 0.1, 'flush_period': 0.1,
                    'topics': ['/own/state', '/other/state'], 'run_enclave': '/cr_run_a'},
            enclave='/cr_run_a'))
        own.wait_for_subscriber()
        other.wait_for_subscriber()
        own.send(state, 0, 5)
        other.send(state, 0, 5)
        wait_for(lambda: readable_count(out) >= 10, 60.0, 'both streams in the bag')
        wait_for(lambda: 'not of this run' in group.log_text('recorder'), 60.0,
                 'the foreign publisher logged')
        group.kill('recorder', signal.SIGINT)
        log = group.log_text('recorder')
    info = open_bag(out).get_metadata()
    assert info.closed and info.custom_data['run_enclave'] == '/cr_run_a'
    foreign = json.loads(info.custom_data['foreign_publishers'])
    assert foreign == [{'topic': '/other/state', 'node': '/intruder',
                        'enclaves': ['/cr_run_b']}], (foreign, log)


def test_refuses_to_overwrite_an_existing_bag(tmp_path):
    out = tmp_path / 'existing'
    writer = SequentialWriter()
    writer.open(StorageOptions(str(out)))
    writer.close()
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with ProcessGroup(tmp_path / 'logs') as group:
        group.start('recorder', 'cr_bag', 'recorder', ros_args(params={'output': str(out)}))
        assert group.wait('recorder', timeout=30.0) == 1
        log = group.log_text('recorder')
    assert 'refusing to overwrite' in log and 'Traceback' not in log
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
