"""A damaged bag: info flags it, the reader refuses it, reindex keeps every intact chunk.

A bag of about 100 chunks gets 4 bytes flipped inside its chunk 5 (in the compressed data, or
in the record's length field), closed or as a killed writer leaves it.
"""
import shutil

import pytest
from mcap.reader import make_reader
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from cr_bag import cli
from cr_bag.reader import open_bag
from cr_bag.reindex import Reindexer
from cr_bag.schema import BagError, StorageOptions, TopicMetadata, qos_profile, run_custom_data
from cr_bag.writer import SequentialWriter

TOPICS = ('/a', '/b')
T0 = 1_000_000_000_000


def write_bag(path, n=1200):
    """n messages of ~300 bytes on two topics, log times T0 + i (ms): ~100 chunks of 4 KiB."""
    w = SequentialWriter(chunk_size=4096)
    w.open(StorageOptions(str(path), custom_data=run_custom_data({'seed': 3})))
    for topic in TOPICS:
        w.create_topic(TopicMetadata(0, topic, 'std_msgs/msg/String', 'cdr', [qos_profile()]))
    written = []
    for i in range(n):
        topic = TOPICS[i % 2]
        data = serialize_message(String(data=f'{i:06d} ' + 'xyz' * 100 + str(i * 7919 % 1000)))
        w.write(topic, data, T0 + i * 1_000_000)
        written.append((topic, data, T0 + i * 1_000_000))
    w.close()
    return written


def chunk_indexes(mcap):
    with open(mcap, 'rb') as f:
        return sorted(make_reader(f).get_summary().chunk_indexes,
                      key=lambda c: c.chunk_start_offset)


def flip(mcap, offset, n=4):
    data = bytearray(mcap.read_bytes())
    for k in range(offset, offset + n):
        data[k] ^= 0xFF
    mcap.write_bytes(bytes(data))


def read_all(path):
    reader = open_bag(path)
    out = []
    while reader.has_next():
        out.append(reader.read_next())
    return out


@pytest.mark.parametrize('where', ['data', 'length'])
@pytest.mark.parametrize('closed', [True, False])
def test_reindex_keeps_every_intact_chunk_and_reports_the_loss(tmp_path, capsys, where,
                                                               closed):
    bag = tmp_path / 'run'
    written = write_bag(bag)
    mcap = bag / 'run_0.mcap'
    chunks = chunk_indexes(mcap)
    assert 90 <= len(chunks) <= 130, len(chunks)
    five = chunks[5]
    lost = [m for m in written if five.message_start_time <= m[2] <= five.message_end_time]
    kept = [m for m in written if m not in lost]
    assert 0 < len(lost) < 30
    # inside chunk 5: in the middle of its compressed data, or in its record length field
    flip(mcap, five.chunk_start_offset + (five.chunk_length // 2 if where == 'data' else 1))
    if not closed:   # as a killed writer leaves it: no metadata.yaml, no summary
        (bag / 'metadata.yaml').unlink()
        mcap.write_bytes(mcap.read_bytes()[:chunks[-1].chunk_start_offset
                                           + chunks[-1].chunk_length])
    damaged = {p.name: p.read_bytes() for p in bag.iterdir()}

    # info flags it (exit 1), naming the region and what it held
    assert cli.main(['info', str(bag)]) == 1
    out = capsys.readouterr().out
    assert 'Damaged:             YES' in out and f'cr_bag reindex {bag}' in out
    info = open_bag(bag).get_metadata(verify=True)
    assert len(info.damaged) == 1
    region = info.damaged[0]
    assert region.offset == five.chunk_start_offset
    if where == 'data':
        assert (region.chunks, region.messages) == (1, len(lost))
        assert region.topics == {t: sum(m[0] == t for m in lost) for t in TOPICS}
        assert (region.start_time, region.end_time) == (five.message_start_time,
                                                        five.message_end_time)
    else:             # the frame is broken: the region runs to the next intact chunk
        assert region.offset + region.length == chunks[6].chunk_start_offset
    if closed:        # a closed bag claims to be whole: reading it is an error
        with pytest.raises(BagError, match='corrupt.*cr_bag reindex'):
            read_all(bag)
    else:             # a bag not closed is read as far as it goes, the damage skipped
        reader = open_bag(bag)
        got = []
        while reader.has_next():
            got.append(reader.read_next())
        assert got == kept and 'damaged region skipped' in reader.problem

    assert cli.main(['reindex', str(bag)]) == 0
    report = capsys.readouterr().out
    assert f'rebuilt {bag}: {len(kept)} messages on 2 topics' in report
    assert 'lost: run_0.mcap bytes' in report
    if closed:        # the old summary counted every message: the loss is exact
        assert f'lost in all: {len(lost)} of {len(written)} messages' in report
    assert read_all(bag) == kept               # every message of every other chunk, in order
    rebuilt = open_bag(bag).get_metadata(verify=True)
    assert rebuilt.closed and not rebuilt.damage and rebuilt.run_info == {'seed': 3}
    # the originals, untouched, kept beside the bag
    assert f'the original files are kept in {tmp_path / "run.damaged"}' in report
    assert {p.name: p.read_bytes() for p in (tmp_path / 'run.damaged').iterdir()} == damaged
    assert sorted(p.name for p in tmp_path.iterdir()) == ['run', 'run.damaged']


def test_reindex_of_a_bag_that_is_not_one_changes_nothing(tmp_path):
    bag = tmp_path / 'run'
    write_bag(bag, n=100)
    (bag / 'other_0.mcap').write_bytes(b'not an mcap file at all')
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    shutil.copy(bag / 'metadata.yaml', tmp_path / 'metadata.yaml')
    (bag / 'metadata.yaml').unlink()
    with pytest.raises(BagError, match='is not an MCAP file'):
        Reindexer().reindex(StorageOptions(str(bag)))
    shutil.copy(tmp_path / 'metadata.yaml', bag / 'metadata.yaml')
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ['metadata.yaml', 'run']
