"""A bag continued after its writer died (cr_bag.segments): the dead file sealed in place, the
next file written, metadata.yaml listing both; a bag closed after its writer is gone."""
import subprocess
import sys

from mcap.reader import make_reader
from rclpy.serialization import serialize_message

from cr_interfaces.msg import TrialEvent
from cr_bag import bag, segments
from cr_bag.bag import BagReader, BagWriter

TOPIC, TYPE = '/trial_event', 'cr_interfaces/msg/TrialEvent'
T0 = 1_700_000_000_000_000_000


def event(i: int) -> bytes:
    return serialize_message(TrialEvent(kind=TrialEvent.END, trial=i, steps=i))


def die_writing(path, first: int, n: int, flushed: int) -> None:
    """A writer process that writes n events, ends a chunk after ``flushed`` of them, and is
    killed (os._exit) with the rest in its chunk in progress."""
    code = f'''
import os
from cr_bag.bag import BagWriter
from rclpy.serialization import serialize_message
from cr_interfaces.msg import TrialEvent
w = BagWriter({str(path)!r}, append=True)
w.add_topic({TOPIC!r}, {TYPE!r})
for i in range({first}, {first + n}):
    w.write({TOPIC!r}, serialize_message(TrialEvent(kind=2, trial=i, steps=i)), {T0} + i)
    if i == {first + flushed - 1}:
        w.flush()
w._file.flush()
os._exit(0)
'''
    subprocess.run([sys.executable, '-c', code], check=True)


def trials(reader) -> list:
    return [obj.trial for _, obj in reader.decoded([TOPIC])]


def test_a_bag_continued_after_its_writer_died_lists_both_files(tmp_path):
    path = tmp_path / 'run'
    die_writing(path, 0, 10, flushed=6)      # trials 6..9 die in the chunk in progress
    dead = BagReader(path)
    assert not dead.closed and trials(dead) == list(range(6))
    w = BagWriter(path, append=True)
    assert w.file_name == 'run_1.mcap' and w.previous.sealed == ['run_0.mcap']
    w.add_topic(TOPIC, TYPE)
    for i in range(6, 12):
        w.write(TOPIC, event(i), T0 + i)
    meta = w.close()
    assert meta['relative_file_paths'] == ['run_0.mcap', 'run_1.mcap']
    assert [f['message_count'] for f in meta['files']] == [6, 6]
    assert meta['message_count'] == 12
    assert meta['topics_with_message_count'][0]['message_count'] == 12
    reader = BagReader(path)
    assert reader.closed and trials(reader) == list(range(12))
    info = reader.info()
    assert info.message_count == 12 and info.files == ['run_0.mcap', 'run_1.mcap']
    assert info.starting_time == T0 and info.duration == 11
    # the sealed file is a complete MCAP file: the mcap library reads it too
    with open(path / 'run_0.mcap', 'rb') as f:
        assert [m.log_time - T0 for _, _, m in make_reader(f).iter_messages()] == list(range(6))


def test_a_closed_bag_continued_keeps_its_counts_and_a_dead_second_file_is_closed(tmp_path):
    path = tmp_path / 'run'
    with BagWriter(path) as w:
        w.add_topic(TOPIC, TYPE)
        for i in range(3):
            w.write(TOPIC, event(i), T0 + i)
    die_writing(path, 3, 5, flushed=5)
    meta = segments.close_bag(path)
    assert meta['relative_file_paths'] == ['run_0.mcap', 'run_1.mcap']
    assert meta['message_count'] == 8
    reader = BagReader(path)
    assert reader.closed and trials(reader) == list(range(8))


def test_sealing_a_file_cut_in_a_record_keeps_every_complete_record(tmp_path):
    path = tmp_path / 'run'
    die_writing(path, 0, 4, flushed=4)
    f = path / 'run_0.mcap'
    with open(f, 'ab') as out:
        out.write(b'\x06' + (10**6).to_bytes(8, 'little') + b'partial chunk')
    assert segments.seal_file(f) and not segments.seal_file(f)
    assert segments.is_complete(f)
    assert trials(BagReader(f)) == list(range(4))
    assert bag.BagReader(path).info().message_count == 4
