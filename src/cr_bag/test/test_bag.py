"""The bag core (cr_bag.bag): rosbag2-compatible MCAP bags written, read back, repaired."""
import json
import shutil

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message, serialize_message

from cr_interfaces.msg import Blob, Blobs, Decision, TrialEvent, VisualState
from cr_bag import bag
from cr_bag.bag import BagError, BagExistsError, BagReader, BagWriter

TYPES = {'/cr1/vision/blobs': Blobs, '/cr1/learner/decision': Decision,
         '/trial_event': TrialEvent}


def type_name(cls) -> str:
    return f'cr_interfaces/msg/{cls.__name__}'


def sample(cls, i: int):
    if cls is Blobs:
        m = Blobs(blobs=[Blob(kind=Blob.FACE, bearing=0.01 * i, area=10.0 + i)])
    elif cls is Decision:
        m = Decision(trial=i // 10, step=i, action=i % 9, learning=True,
                     q_values=[0.5 * i, -1.0], td_error=float('nan'))
    else:
        m = TrialEvent(kind=TrialEvent.END, trial=i, steps=3 * i + 1, truncated=i % 2 == 1)
    m.header.stamp.sec, m.header.stamp.nanosec = i, 500
    m.header.frame_id = f'frame{i}'
    return m


def write_bag(path, n=50, close=True, chunk_size=bag.DEFAULT_CHUNK_SIZE, run_info=None):
    """A bag with n messages per topic, 10 ms apart; returns (writer, the CDR data written)."""
    w = BagWriter(path, chunk_size=chunk_size, run_info=run_info)
    for topic, cls in TYPES.items():
        w.add_topic(topic, type_name(cls), [bag.qos_profile(depth=7)])
    written = []
    for i in range(n):
        for k, (topic, cls) in enumerate(TYPES.items()):
            data = serialize_message(sample(cls, i))
            t = 1_700_000_000_000_000_000 + i * 10_000_000 + k
            w.write(topic, data, t, t - 1)
            written.append((topic, t, data))
    if close:
        w.close()
    return w, written


def test_round_trip_with_both_decoders(tmp_path):
    _, written = write_bag(tmp_path / 'run', run_info={'seed': 7, 'condition': 'macros'})
    reader = BagReader(tmp_path / 'run')
    got = list(reader.messages())
    assert [(m.topic, m.log_time, m.data) for m in got] == written
    assert all(m.publish_time == m.log_time - 1 for m in got)
    # rclpy's deserializer and mcap_ros2's (from the schema text alone) agree with the source
    for (msg, obj), (topic, _, data) in zip(reader.decoded(), written):
        cls = TYPES[topic]
        ros = deserialize_message(data, cls)
        i = ros.header.stamp.sec
        assert ros == sample(cls, i) or cls is Decision  # NaN != NaN
        assert obj.header.frame_id == ros.header.frame_id == f'frame{i}'
        if cls is Blobs:
            assert obj.blobs[0].bearing == ros.blobs[0].bearing
        elif cls is TrialEvent:
            assert obj.steps == ros.steps and obj.truncated == ros.truncated
        else:
            assert list(obj.q_values) == list(ros.q_values)
    assert reader.run_info() == {'seed': 7, 'condition': 'macros'}


def test_mcap_file_follows_the_ros2_profile(tmp_path):
    write_bag(tmp_path / 'run', run_info={'seed': 7})
    path = tmp_path / 'run' / 'run_0.mcap'
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert {c.compression for c in summary.chunk_indexes} == {'zstd'}
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {type_name(c) for c in TYPES.values()}
        for channel in summary.channels.values():
            assert channel.message_encoding == 'cdr'
            assert schemas[type_name(TYPES[channel.topic])].id == channel.schema_id
            qos = yaml.safe_load(channel.metadata['offered_qos_profiles'])
            assert qos[0]['reliability'] == 'reliable' and qos[0]['depth'] == 7
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        assert summary.statistics.message_count == 150
        records = {m.name: m.metadata for m in reader.iter_metadata()}
        assert json.loads(records['cr_run']['run_info']) == {'seed': 7}
        inner = yaml.safe_load(records['rosbag2']['serialized_metadata'])
        assert inner['version'] == 9 and inner['message_count'] == 150
        assert sum(1 for _ in reader.iter_decoded_messages()) == 150


def test_schema_text_has_every_dependency_once():
    text = bag.message_definition('cr_interfaces/msg/Blobs')
    sections = text.split('\n' + '=' * 80 + '\n')
    assert sections[0].startswith('# All colour blobs')
    # depth first, sorted, each once -- as rosbag2_storage_mcap orders them
    assert [s.splitlines()[0] for s in sections[1:]] == [
        'MSG: cr_interfaces/Blob', 'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
    assert 'uint8 kind' in sections[1] and 'string frame_id' in sections[2]
    assert bag.message_definition('cr_interfaces/Blob').count('=' * 80) == 0
    with pytest.raises(BagError, match='no msg/Nope.msg'):
        bag.message_definition('cr_interfaces/msg/Nope')


def test_metadata_yaml_is_rosbag2_version_9(tmp_path):
    write_bag(tmp_path / 'run', n=20, run_info={'seed': 3})
    meta = yaml.safe_load((tmp_path / 'run' / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['run_0.mcap']
    assert info['message_count'] == 60
    start = 1_700_000_000_000_000_000
    assert info['starting_time'] == {'nanoseconds_since_epoch': start}
    assert info['duration'] == {'nanoseconds': 19 * 10_000_000 + 2}
    assert info['files'] == [{'path': 'run_0.mcap', 'starting_time': info['starting_time'],
                              'duration': info['duration'], 'message_count': 60}]
    assert info['compression_format'] == '' and info['compression_mode'] == ''
    assert json.loads(info['custom_data']['run_info']) == {'seed': 3}
    assert info['ros_distro'] == 'jazzy'
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert set(topics) == set(TYPES)
    for name, entry in topics.items():
        tm = entry['topic_metadata']
        assert entry['message_count'] == 20
        assert tm['type'] == type_name(TYPES[name]) and tm['serialization_format'] == 'cdr'
        assert tm['type_description_hash'] == bag.type_description_hash(tm['type'])
        assert tm['offered_qos_profiles'][0] == bag.qos_profile(depth=7)


def test_info_matches_what_was_written(tmp_path):
    write_bag(tmp_path / 'run', n=10)
    info = BagReader(tmp_path / 'run').info()
    assert info.closed and info.message_count == 30 and info.chunk_compression == 'zstd'
    assert {t.name: t.message_count for t in info.topics} == {t: 10 for t in TYPES}
    text = bag.format_info(info)
    assert 'Storage id:          mcap' in text and 'Messages:            30' in text
    assert 'Topic: /trial_event' in text and 'cr_interfaces/msg/TrialEvent' in text
    scanned = BagReader(tmp_path / 'run').scan_info()  # the same, by reading every record
    assert (scanned.message_count, scanned.starting_time, scanned.duration) == (
        info.message_count, info.starting_time, info.duration)
    assert [(t.name, t.type, t.message_count, t.offered_qos_profiles) for t in scanned.topics] \
        == [(t.name, t.type, t.message_count, t.offered_qos_profiles) for t in info.topics]


def test_refuses_to_overwrite(tmp_path):
    write_bag(tmp_path / 'run', n=1)
    before = (tmp_path / 'run' / 'run_0.mcap').read_bytes()
    with pytest.raises(BagExistsError, match='refusing to overwrite'):
        BagWriter(tmp_path / 'run')
    assert (tmp_path / 'run' / 'run_0.mcap').read_bytes() == before
    (tmp_path / 'empty').mkdir()
    BagWriter(tmp_path / 'empty').close()  # an empty directory may receive a bag


def test_unclosed_bag_reads_to_last_chunk_and_reindex_rebuilds_it(tmp_path):
    w, written = write_bag(tmp_path / 'run', n=200, close=False, chunk_size=4096)
    w.flush()
    for k in range(5):  # written after the last flush: in the chunk in progress
        w.write('/trial_event', serialize_message(sample(TrialEvent, 1000 + k)), 2 ** 62 + k)
    w._file.flush()     # what a SIGKILL leaves: no summary, no metadata.yaml
    path = tmp_path / 'run' / 'run_0.mcap'
    # and a half-written chunk at the end
    path.write_bytes(path.read_bytes() + b'\x06' + (5000).to_bytes(8, 'little') + b'\0' * 100)
    reader = BagReader(tmp_path / 'run')
    assert not reader.closed
    got = [(m.topic, m.log_time, m.data) for m in reader.messages()]
    assert got == written and 'not closed' in reader.problem
    info = reader.info()
    assert not info.closed and info.message_count == len(written)
    assert 'cr_bag reindex' in bag.format_info(info)

    rebuilt = bag.reindex(tmp_path / 'run')
    assert rebuilt.closed and rebuilt.message_count == len(written)
    assert sorted(p.name for p in (tmp_path / 'run').iterdir()) == ['metadata.yaml',
                                                                     'run_0.mcap']
    again = BagReader(tmp_path / 'run')
    assert [(m.topic, m.log_time, m.data) for m in again.messages()] == written
    assert again.topics()['/trial_event'].offered_qos_profiles == [bag.qos_profile(depth=7)]
    assert again.run_info() == {}


def test_reindex_keeps_the_run_record(tmp_path):
    w, _ = write_bag(tmp_path / 'run', n=3, close=False, run_info={'seed': 11})
    w.flush()
    info = bag.reindex(tmp_path / 'run')
    assert info.run_info == {'seed': 11}
    assert BagReader(tmp_path / 'run').run_info() == {'seed': 11}


def test_truncated_closed_bag_is_a_clear_error(tmp_path):
    write_bag(tmp_path / 'run', n=100)
    path = tmp_path / 'run' / 'run_0.mcap'
    path.write_bytes(path.read_bytes()[:-300])
    with pytest.raises(BagError, match='truncated') as err:
        BagReader(tmp_path / 'run')
    assert '\n' not in str(err.value) and 'reindex' in str(err.value)
    assert bag.reindex(tmp_path / 'run').message_count == 300  # the chunks are all intact


def test_garbage_and_unknown_paths_are_clear_errors(tmp_path):
    (tmp_path / 'junk').mkdir()
    (tmp_path / 'junk' / 'junk_0.mcap').write_bytes(b'this is not an mcap file at all')
    with pytest.raises(BagError, match='is not an MCAP file'):
        BagReader(tmp_path / 'junk')
    with pytest.raises(BagError, match='no such file or directory'):
        BagReader(tmp_path / 'nowhere')
    (tmp_path / 'plain').mkdir()
    with pytest.raises(BagError, match='is not a bag'):
        BagReader(tmp_path / 'plain')
    write_bag(tmp_path / 'run', n=2)
    (tmp_path / 'run' / 'metadata.yaml').write_text('rosbag2_bagfile_information: 3\n')
    with pytest.raises(BagError, match='not a rosbag2 metadata file'):
        BagReader(tmp_path / 'run')
    shutil.rmtree(tmp_path / 'run')
    write_bag(tmp_path / 'run', n=50)
    path = tmp_path / 'run' / 'run_0.mcap'
    data = bytearray(path.read_bytes())
    data[200:400] = bytes(200)  # damage inside the first chunk
    path.write_bytes(bytes(data))
    with pytest.raises(BagError, match='corrupt'):
        list(BagReader(tmp_path / 'run').messages())


def test_header_stamp_of_cdr():
    m = VisualState()
    m.header.stamp.sec, m.header.stamp.nanosec = 12, 345
    assert bag.cdr_stamp(serialize_message(m)) == 12_000_000_345
    assert bag.header_first(bag.message_definition('cr_interfaces/msg/VisualState'))
    assert bag.header_first(bag.message_definition('rosgraph_msgs/msg/Clock'))
    assert not bag.header_first(bag.message_definition('cr_interfaces/msg/Blob'))
