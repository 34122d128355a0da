"""The bag core (cr_bag.schema, writer, reader, info, reindex): rosbag2-compatible MCAP bags
written, read back, repaired; and code written against rosbag2_py, run on them.
"""
import json
import shutil

import cr_bag as rosbag2_py
from cr_bag import schema
from cr_bag.info import format_info
from cr_bag.reader import open_bag, SequentialReader
from cr_bag.reindex import Reindexer
from cr_bag.schema import (BagError, BagExistsError, qos_profile, StorageFilter, StorageOptions,
                           TopicMetadata)
from cr_bag.writer import SequentialWriter
from cr_interfaces.msg import Blob, Blobs, Decision, TrialEvent, VisualState
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from rcl_interfaces.msg import Log
from rclpy.serialization import deserialize_message, serialize_message
import yaml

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


def write_bag(path, n=50, close=True, chunk_size=schema.DEFAULT_CHUNK_SIZE, run_info=None):
    """A bag with n messages per topic, 10 ms apart; returns (writer, the CDR data written)."""
    w = SequentialWriter(chunk_size=chunk_size)
    w.open(StorageOptions(str(path), custom_data=schema.run_custom_data(run_info)
                          if run_info is not None else {}))
    for topic, cls in TYPES.items():
        w.create_topic(TopicMetadata(0, topic, type_name(cls), 'cdr', [qos_profile(depth=7)]))
    written = []
    for i in range(n):
        for k, (topic, cls) in enumerate(TYPES.items()):
            data = serialize_message(sample(cls, i))
            t = 1_700_000_000_000_000_000 + i * 10_000_000 + k
            w.write(topic, data, t, send_timestamp=t - 1)
            written.append((topic, t, data))
    if close:
        w.close()
    return w, written


def read_all(reader):
    """(topic, log time, CDR bytes) of every message left in a reader."""
    out = []
    while reader.has_next():
        topic, data, t = reader.read_next()
        out.append((topic, t, data))
    return out


def test_round_trip_with_both_decoders(tmp_path):
    _, written = write_bag(tmp_path / 'run', run_info={'seed': 7, 'condition': 'macros'})
    reader = open_bag(tmp_path / 'run')
    got = []
    # rclpy's deserializer and mcap_ros2's (from the schema text alone) agree with the source
    while reader.has_next():
        topic, data, t = reader.read_next()
        got.append((topic, t, data))
        obj = reader.decode(topic, data)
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
    assert got == written
    assert reader.get_metadata().run_info == {'seed': 7, 'condition': 'macros'}
    with open(tmp_path / 'run' / 'run_0.mcap', 'rb') as f:   # the publish times as written
        assert all(m.publish_time == m.log_time - 1 for _, _, m in make_reader(f).iter_messages())


def test_rosbag2_py_code_runs_on_our_bags(tmp_path):
    """rosbag2_py's own writer and reader tests, as written for rosbag2_py, on cr_bag."""
    from std_msgs.msg import String
    storage_options = rosbag2_py.StorageOptions(uri=str(tmp_path / 'talker'), storage_id='mcap')
    converter_options = rosbag2_py.ConverterOptions('', '')
    writer = rosbag2_py.SequentialWriter()
    writer.open(storage_options, converter_options)
    for topic_name, type_name in (('/topic', 'std_msgs/msg/String'),
                                  ('/rosout', 'rcl_interfaces/msg/Log')):
        writer.create_topic(rosbag2_py.TopicMetadata(
            id=0, name=topic_name, type=type_name, serialization_format='cdr'))
    for i in range(10):
        writer.write('/topic', serialize_message(String(data=f'Hello, world! {i}')), 1000 + i)
        writer.write('/rosout', serialize_message(Log(msg=f'log {i}')), 1000 + i)
    writer.close()

    reader = rosbag2_py.SequentialReader()
    reader.open(storage_options, converter_options)
    topic_types = reader.get_all_topics_and_types()
    type_map = {topic_types[i].name: topic_types[i].type for i in range(len(topic_types))}
    assert type_map == {'/topic': 'std_msgs/msg/String', '/rosout': 'rcl_interfaces/msg/Log'}
    reader.set_filter(rosbag2_py.StorageFilter(topics=['/topic']))
    msg_counter = 0
    while reader.has_next():
        (topic, data, t) = reader.read_next()
        msg = deserialize_message(data, String)
        assert topic == '/topic' and msg.data == f'Hello, world! {msg_counter}'
        assert t == 1000 + msg_counter
        msg_counter += 1
    assert msg_counter == 10
    reader.reset_filter()
    metadata = reader.get_metadata()
    assert metadata.message_count == 20 and metadata.storage_identifier == 'mcap'
    assert {t.topic_metadata.name: t.message_count
            for t in metadata.topics_with_message_count} == {'/topic': 10, '/rosout': 10}
    assert metadata.duration.total_seconds() == pytest.approx(9e-9, abs=1e-6)
    with pytest.raises(BagError, match="storage 'sqlite3' is not supported"):
        rosbag2_py.SequentialReader().open(
            rosbag2_py.StorageOptions(uri=str(tmp_path / 'talker'), storage_id='sqlite3'),
            converter_options)


def test_filter_applies_from_where_reading_is(tmp_path):
    _, written = write_bag(tmp_path / 'run', n=5)
    reader = open_bag(tmp_path / 'run')
    first = reader.read_next()
    reader.set_filter(StorageFilter(topics=['/trial_event']))
    assert {t for t, _, _ in read_all(reader)} == {'/trial_event'}
    reader.reset_filter()
    assert not reader.has_next()    # the end stays the end
    reader = open_bag(tmp_path / 'run')
    assert reader.read_next() == first and len(read_all(reader)) == len(written) - 1
    with pytest.raises(BagError, match='no more messages'):
        reader.read_next()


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
    text = schema.message_definition('cr_interfaces/msg/Blobs')
    sections = text.split('\n' + '=' * 80 + '\n')
    assert sections[0].startswith('# All colour blobs')
    # depth first, sorted, each once -- as rosbag2_storage_mcap orders them
    assert [s.splitlines()[0] for s in sections[1:]] == [
        'MSG: cr_interfaces/Blob', 'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time']
    assert 'uint8 kind' in sections[1] and 'string frame_id' in sections[2]
    assert schema.message_definition('cr_interfaces/Blob').count('=' * 80) == 0
    with pytest.raises(BagError, match='no msg/Nope.msg'):
        schema.message_definition('cr_interfaces/msg/Nope')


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
        assert tm['type_description_hash'] == schema.type_description_hash(tm['type'])
        assert tm['offered_qos_profiles'][0] == qos_profile(depth=7)


def topic_rows(info):
    return [(t.topic_metadata.name, t.topic_metadata.type, t.message_count,
             t.topic_metadata.offered_qos_profiles) for t in info.topics_with_message_count]


def test_info_matches_what_was_written(tmp_path):
    write_bag(tmp_path / 'run', n=10)
    info = open_bag(tmp_path / 'run').get_metadata()
    assert info.closed and info.message_count == 30 and info.chunk_compression == 'zstd'
    assert {t.topic_metadata.name: t.message_count for t in info.topics_with_message_count} \
        == dict.fromkeys(TYPES, 10)
    text = format_info(info)
    assert 'Storage id:          mcap' in text and 'Messages:            30' in text
    assert 'Topic: /trial_event' in text and 'cr_interfaces/msg/TrialEvent' in text
    assert 'Damaged' not in text
    (tmp_path / 'run' / 'metadata.yaml').unlink()   # the same, by reading every record
    scanned = open_bag(tmp_path / 'run').get_metadata()
    assert not scanned.closed and not scanned.damage
    assert (scanned.message_count, scanned.start_ns, scanned.duration_ns) == (
        info.message_count, info.start_ns, info.duration_ns)
    assert topic_rows(scanned) == topic_rows(info)


def test_refuses_to_overwrite(tmp_path):
    write_bag(tmp_path / 'run', n=1)
    before = (tmp_path / 'run' / 'run_0.mcap').read_bytes()
    with pytest.raises(BagExistsError, match='refusing to overwrite'):
        SequentialWriter().open(StorageOptions(str(tmp_path / 'run')))
    assert (tmp_path / 'run' / 'run_0.mcap').read_bytes() == before
    (tmp_path / 'empty').mkdir()
    w = SequentialWriter()
    w.open(StorageOptions(str(tmp_path / 'empty')))  # an empty directory may receive a bag
    w.close()
    assert sorted(p.name for p in (tmp_path / 'empty').iterdir()) == [
        'empty_0.mcap', 'metadata.yaml']


def test_unclosed_bag_reads_to_last_chunk_and_reindex_rebuilds_it(tmp_path):
    w, written = write_bag(tmp_path / 'run', n=200, close=False, chunk_size=4096)
    w.flush()
    for k in range(5):  # written after the last flush: in the chunk in progress
        w.write('/trial_event', serialize_message(sample(TrialEvent, 1000 + k)), 2 ** 62 + k)
    # what a SIGKILL leaves: no summary, no metadata.yaml (the writer's file is unbuffered)
    path = tmp_path / 'run' / 'run_0.mcap'
    # and a half-written chunk at the end
    path.write_bytes(path.read_bytes() + b'\x06' + (5000).to_bytes(8, 'little') + b'\0' * 100)
    reader = open_bag(tmp_path / 'run')
    assert not reader.closed
    assert read_all(reader) == written and 'not closed' in reader.problem
    assert 'unfinished' in reader.problem
    info = reader.get_metadata()
    assert not info.closed and info.message_count == len(written) and not info.damaged
    assert 'cr_bag reindex' in format_info(info)

    report = Reindexer().reindex(StorageOptions(str(tmp_path / 'run')))
    rebuilt = report.info
    assert rebuilt.closed and rebuilt.message_count == len(written)
    assert [d.unfinished for d in report.lost] == [True] and report.kept is None
    assert sorted(p.name for p in tmp_path.iterdir()) == ['run']
    assert sorted(p.name for p in (tmp_path / 'run').iterdir()) == [
        'metadata.yaml', 'run_0.mcap']
    again = open_bag(tmp_path / 'run')
    assert read_all(again) == written
    topics = {t.name: t for t in again.get_all_topics_and_types()}
    assert topics['/trial_event'].offered_qos_profiles == [qos_profile(depth=7)]
    assert again.get_metadata().run_info == {}


def test_reindex_keeps_the_run_record(tmp_path):
    w, _ = write_bag(tmp_path / 'run', n=3, close=False, run_info={'seed': 11})
    w.flush()
    info = Reindexer().reindex(StorageOptions(str(tmp_path / 'run'))).info
    assert info.run_info == {'seed': 11}
    assert open_bag(tmp_path / 'run').get_metadata().run_info == {'seed': 11}


def test_truncated_closed_bag_is_a_clear_error(tmp_path):
    write_bag(tmp_path / 'run', n=100)
    path = tmp_path / 'run' / 'run_0.mcap'
    path.write_bytes(path.read_bytes()[:-300])
    with pytest.raises(BagError, match='truncated') as err:
        open_bag(tmp_path / 'run')
    assert '\n' not in str(err.value) and 'reindex' in str(err.value)
    report = Reindexer().reindex(StorageOptions(str(tmp_path / 'run')))
    assert report.info.message_count == 300 and not report.damaged  # the chunks are intact


def test_garbage_and_unknown_paths_are_clear_errors(tmp_path):
    (tmp_path / 'junk').mkdir()
    (tmp_path / 'junk' / 'junk_0.mcap').write_bytes(b'this is not an mcap file at all')
    with pytest.raises(BagError, match='is not an MCAP file'):
        open_bag(tmp_path / 'junk')
    with pytest.raises(BagError, match='no such file or directory'):
        open_bag(tmp_path / 'nowhere')
    (tmp_path / 'plain').mkdir()
    with pytest.raises(BagError, match='is not a bag'):
        open_bag(tmp_path / 'plain')
    write_bag(tmp_path / 'run', n=2)
    (tmp_path / 'run' / 'metadata.yaml').write_text('rosbag2_bagfile_information: 3\n')
    with pytest.raises(BagError, match='not a rosbag2 metadata file'):
        open_bag(tmp_path / 'run')
    shutil.rmtree(tmp_path / 'run')
    write_bag(tmp_path / 'run', n=50)
    path = tmp_path / 'run' / 'run_0.mcap'
    data = bytearray(path.read_bytes())
    data[200:400] = bytes(200)  # damage inside the first chunk
    path.write_bytes(bytes(data))
    with pytest.raises(BagError, match='corrupt') as err:
        read_all(open_bag(tmp_path / 'run'))
    assert '\n' not in str(err.value) and 'cr_bag reindex' in str(err.value)


def test_header_stamp_of_cdr():
    m = VisualState()
    m.header.stamp.sec, m.header.stamp.nanosec = 12, 345
    assert schema.cdr_stamp(serialize_message(m)) == 12_000_000_345
    assert schema.header_first(schema.message_definition('cr_interfaces/msg/VisualState'))
    assert schema.header_first(schema.message_definition('rosgraph_msgs/msg/Clock'))
    assert not schema.header_first(schema.message_definition('cr_interfaces/msg/Blob'))


WRITER_CALLS = {
    'create_topic': lambda w: w.create_topic(TopicMetadata(0, '/t', type_name(TrialEvent), 'cdr',
                                                           [qos_profile()])),
    'write': lambda w: w.write('/trial_event', b'\0\1\0\0', 1),
    'info': lambda w: w.info(),
}
READER_CALLS = {
    'has_next': lambda r: r.has_next(),
    'read_next': lambda r: r.read_next(),
    'get_metadata': lambda r: r.get_metadata(),
    'get_all_topics_and_types': lambda r: r.get_all_topics_and_types(),
    'set_filter': lambda r: r.set_filter(StorageFilter(topics=['/t'])),
    'closed': lambda r: r.closed,
    'decode': lambda r: r.decode('/trial_event', b''),
}


@pytest.mark.parametrize('call', list(WRITER_CALLS))
def test_a_writer_used_before_open_says_so(call):
    w = SequentialWriter()
    with pytest.raises(BagError, match='^the writer is not open$'):
        WRITER_CALLS[call](w)
    assert (w.message_count, w.bytes_written, w.topics) == (0, 0, {})
    w.flush()
    assert w.close() is None           # nothing to close: as before


@pytest.mark.parametrize('call', list(READER_CALLS))
def test_a_reader_used_before_open_says_so(call):
    r = SequentialReader()
    with pytest.raises(BagError, match='^the reader is not open$'):
        READER_CALLS[call](r)
    r.reset_filter()
    r.close()


def test_a_writer_whose_open_failed_says_it_is_not_open(tmp_path):
    write_bag(tmp_path / 'bag', n=1)
    w = SequentialWriter()
    with pytest.raises(BagExistsError):
        w.open(StorageOptions(str(tmp_path / 'bag')))
    with pytest.raises(BagError, match='^the writer is not open$'):
        w.info()
    (tmp_path / 'file').write_text('')
    with pytest.raises(BagError):
        w.open(StorageOptions(str(tmp_path / 'file' / 'bag')))
    with pytest.raises(BagError, match='^the writer is not open$'):
        w.info()


def test_a_reader_whose_open_failed_says_it_is_not_open(tmp_path):
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'bag_0.mcap').write_bytes(b'not an mcap file')
    r = SequentialReader()
    with pytest.raises(BagError):
        r.open(StorageOptions(str(tmp_path / 'bag')))
    for call in READER_CALLS.values():
        with pytest.raises(BagError, match='^the reader is not open$'):
            call(r)


@pytest.mark.parametrize('compression', ['zstd', ''])
def test_the_writers_message_path_writes_the_mcap_librarys_bytes(compression):
    """cr_bag.writer._McapWriter.add_message against mcap's own Writer.add_message: the same
    records, out-of-order log times and chunks finished on the way give the same file.
    """
    import io
    import random
    from cr_bag.writer import _McapWriter, COMPRESSION
    from mcap.writer import Writer

    def written(cls) -> bytes:
        out = io.BytesIO()
        w = cls(out, chunk_size=4096, compression=COMPRESSION[compression])
        w.start(profile='ros2', library='test')
        rng = random.Random(3)
        schema = w.register_schema('std_msgs/msg/String', 'ros2msg', b'string data')
        channels = [w.register_channel(f'/t{i}', 'cdr', schema) for i in range(3)]
        for n in range(500):
            t = 10_000 + n * 100 + rng.randrange(-300, 300)
            w.add_message(rng.choice(channels), log_time=t, publish_time=t - 7,
                          data=bytes(rng.randrange(256) for _ in range(rng.randrange(0, 300))),
                          sequence=n)
        w.finish()
        return out.getvalue()
    assert written(_McapWriter) == written(Writer)
