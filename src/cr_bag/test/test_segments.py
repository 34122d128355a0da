"""A bag continued after its writer died (cr_bag.segments): the dead file sealed in place, the
next file written, metadata.yaml listing both; a bag closed after its writer is gone.
"""
import subprocess
import sys

from cr_bag import segments
from cr_bag.info import read_metadata_yaml
from cr_bag.reader import open_bag
from cr_bag.reindex import Reindexer
from cr_bag.schema import qos_profile, RESERVE_FILE, StorageOptions, TopicMetadata
from cr_bag.writer import SequentialWriter
from cr_interfaces.msg import TrialEvent
from mcap.reader import make_reader
from rclpy.serialization import serialize_message

TOPIC, TYPE = '/trial_event', 'cr_interfaces/msg/TrialEvent'
T0 = 1_700_000_000_000_000_000


def event(i: int) -> bytes:
    return serialize_message(TrialEvent(kind=TrialEvent.END, trial=i, steps=i))


def open_writer(path, append=True) -> SequentialWriter:
    w = SequentialWriter(append=append)
    w.open(StorageOptions(str(path)))
    w.create_topic(TopicMetadata(0, TOPIC, TYPE, 'cdr'))
    return w


def die_writing(path, first: int, n: int, flushed: int) -> None:
    """A writer process that writes n events, ends a chunk after ``flushed`` of them, and is
    killed (os._exit) with the rest in its chunk in progress (and its reserve left behind).
    """
    code = f"""
import os
from cr_bag.schema import StorageOptions, TopicMetadata
from cr_bag.writer import SequentialWriter
from rclpy.serialization import serialize_message
from cr_interfaces.msg import TrialEvent
w = SequentialWriter(append=True)
w.open(StorageOptions({str(path)!r}))
w.create_topic(TopicMetadata(0, {TOPIC!r}, {TYPE!r}, 'cdr'))
for i in range({first}, {first + n}):
    w.write({TOPIC!r}, serialize_message(TrialEvent(kind=2, trial=i, steps=i)), {T0} + i)
    if i == {first + flushed - 1}:
        w.flush()
os._exit(0)
"""
    subprocess.run([sys.executable, '-c', code], check=True)


def trials(path) -> list:
    reader = open_bag(path)
    out = []
    while reader.has_next():
        topic, data, _ = reader.read_next()
        out.append(reader.decode(topic, data).trial)
    return out


def test_a_bag_continued_after_its_writer_died_lists_both_files(tmp_path):
    path = tmp_path / 'run'
    die_writing(path, 0, 10, flushed=6)      # trials 6..9 die in the chunk in progress
    assert (path / RESERVE_FILE).exists()
    dead = open_bag(path)
    assert not dead.closed and trials(path) == list(range(6))
    w = open_writer(path)
    assert w.file_name == 'run_1.mcap' and w.sealed == ['run_0.mcap']
    assert w.previous.message_count == 6
    for i in range(6, 12):
        w.write(TOPIC, event(i), T0 + i)
    info = w.close()
    assert info.relative_file_paths == ['run_0.mcap', 'run_1.mcap']
    assert [f.message_count for f in info.files] == [6, 6]
    assert info.message_count == 12
    assert info.topics_with_message_count[0].message_count == 12
    assert not (path / RESERVE_FILE).exists()
    meta = read_metadata_yaml(path / 'metadata.yaml')
    assert meta.relative_file_paths == ['run_0.mcap', 'run_1.mcap']
    assert [(f.path, f.message_count) for f in meta.files] == [('run_0.mcap', 6),
                                                               ('run_1.mcap', 6)]
    assert meta.files[1].start_ns == T0 + 6 and meta.files[1].duration_ns == 5
    reader = open_bag(path)
    assert reader.closed and trials(path) == list(range(12))
    checked = reader.get_metadata(verify=True)
    assert checked.message_count == 12 and not checked.damage
    assert checked.start_ns == T0 and checked.duration_ns == 11
    # the sealed file is a complete MCAP file: the mcap library reads it too
    with open(path / 'run_0.mcap', 'rb') as f:
        assert [m.log_time - T0 for _, _, m in make_reader(f).iter_messages()] == list(range(6))


def test_a_closed_bag_continued_keeps_its_counts_and_a_dead_second_file_is_closed(tmp_path):
    path = tmp_path / 'run'
    with open_writer(path, append=False) as w:
        for i in range(3):
            w.write(TOPIC, event(i), T0 + i)
    die_writing(path, 3, 5, flushed=5)
    info = segments.close_bag(path)
    assert info.relative_file_paths == ['run_0.mcap', 'run_1.mcap']
    assert info.message_count == 8
    reader = open_bag(path)
    assert reader.closed and trials(path) == list(range(8))
    assert reader.get_metadata().message_count == 8
    assert segments.close_bag(path).message_count == 8     # closed: left as it is


def test_sealing_a_file_cut_in_a_record_keeps_every_complete_record(tmp_path):
    path = tmp_path / 'run'
    die_writing(path, 0, 4, flushed=4)
    f = path / 'run_0.mcap'
    with open(f, 'ab') as out:
        out.write(b'\x06' + (10**6).to_bytes(8, 'little') + b'partial chunk')
    assert segments.seal_file(f) and not segments.seal_file(f)
    assert segments.is_complete(f)
    assert trials(f) == list(range(4))
    assert open_bag(path).get_metadata().message_count == 4


def test_eleven_files_in_the_order_they_were_written_and_reindexed_into_one(tmp_path):
    path = tmp_path / 'run'
    for k in range(11):       # run_10.mcap sorts before run_2.mcap by name
        die_writing(path, k, 1, flushed=1)
    assert trials(path) == list(range(11))
    info = segments.close_bag(path)
    assert info.relative_file_paths == [f'run_{k}.mcap' for k in range(11)]
    assert trials(path) == list(range(11))
    report = Reindexer().reindex(StorageOptions(str(path)))
    assert report.info.message_count == 11 and not report.damaged
    assert trials(path) == list(range(11))


def test_latched_messages_are_the_earlier_files_messages_on_latched_topics(tmp_path):
    """What a restarted recorder must not write again: the keys of the messages on the topics
    whose every offered profile is transient local, whatever file they are in.
    """
    books = '/cr1/learner/trial'
    latched = [qos_profile(durability='transient_local', depth=100)]
    for first in (0, 3):                  # two files: a writer, then its successor
        w = open_writer(tmp_path / 'bag')
        w.create_topic(TopicMetadata(0, books, TYPE, 'cdr', latched))
        for i in range(first, first + 3):
            w.write(TOPIC, event(i), T0 + i, send_timestamp=T0 + i - 1)
            w.write(books, event(i), T0 + i, send_timestamp=T0 + i - 2)
        w.close()
    previous, _ = segments.continue_bag(tmp_path / 'bag')
    keys = segments.latched_messages(previous)
    assert keys == {segments.message_key(books, T0 + i - 2, event(i)) for i in range(6)}
    assert segments.message_key(books, T0 + 3, event(3)) not in keys     # another publish time
    assert segments.message_key(books, T0 + 1, event(1)) != segments.message_key(
        books, T0 + 1, event(2))
