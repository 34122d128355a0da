"""A disk that fills up while recording, for real: a small tmpfs mounted for the test (root), or
a file size limit (RLIMIT_FSIZE) on the writing process.

The recorder stops with one line naming the cause, exits 1, and leaves a closed, readable bag;
reindex on a full disk leaves the original untouched; a writer that cannot even close its bag
leaves it readable up to its last chunk.
"""
import os
import subprocess
import sys
import textwrap

from cr_bag.reader import open_bag
from cr_bag.reindex import Reindexer
from cr_bag.schema import BagError, qos_profile, StorageOptions, TopicMetadata
from cr_bag.writer import RESERVE_FILE, SequentialWriter
from cr_common.processes import ProcessGroup, ros_args
import numpy as np
from publisher_process import PublisherProcess
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Image

DISK_BYTES = 3 * 1024 * 1024


@pytest.fixture
def small_disk(tmp_path):
    """A 3 MiB tmpfs mounted at tmp_path/disk for the test."""
    disk = tmp_path / 'disk'
    disk.mkdir()
    mount = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={DISK_BYTES}', 'tmpfs',
                            str(disk)], capture_output=True, text=True)
    if mount.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {mount.stderr.strip()}')
    try:
        yield disk
    finally:
        subprocess.run(['umount', '-l', str(disk)], check=False)


def noise_image(k: int, rng) -> Image:
    """A 160 x 120 rgb8 image of noise (incompressible), numbered by header.stamp.sec."""
    msg = Image(height=120, width=160, encoding='rgb8', step=480,
                data=rng.integers(0, 256, 120 * 480, dtype=np.uint8).tobytes())
    msg.header.stamp.sec = k
    return msg


def lines_with(log: str, text: str) -> list:
    return [line for line in log.splitlines() if text in line]


@pytest.mark.ros
def test_recorder_on_a_full_disk_stops_with_one_line_and_a_closed_bag(tmp_path, small_disk):
    out = small_disk / 'bag'
    rng = np.random.default_rng(0)
    with PublisherProcess([(Image, '/camera/image_raw')], 'filler') as filler, \
            ProcessGroup(tmp_path / 'logs') as group:
        group.start('recorder', 'cr_bag', 'recorder', ros_args(params={
            'output': str(out), 'discovery_period': 0.1, 'flush_period': 0.1,
            'chunk_size': 16384, 'topics': ['/camera/image_raw']}))
        filler.wait_for_subscriber()
        sent = 0
        while 'recorder' not in group.exited() and sent < 400:   # 400 x 57.6 kB
            sent = filler.send(lambda k: noise_image(k, rng), sent, 10, period=0.01)
        assert group.wait('recorder', 30.0) == 1, group.log_text('recorder')
        log = group.log_text('recorder')
    assert 'Traceback' not in log, log
    errors = lines_with(log, 'No space left on device')
    assert len(errors) == 1 and errors[0].startswith('recorder: error: '), log
    assert 'recording stopped' in errors[0] and 'closed' in errors[0]

    # what was written is a closed bag, every message in it readable, nothing left over
    assert sorted(p.name for p in out.iterdir()) == ['bag_0.mcap', 'metadata.yaml']
    reader = open_bag(out)
    numbers = []
    while reader.has_next():
        topic, data, _ = reader.read_next()
        numbers.append(deserialize_message(data, Image).header.stamp.sec)
    info = reader.get_metadata(verify=True)
    assert info.closed and not info.damage
    # every message received before the disk filled is in it, the one that filled it too (the
    # writer frees its reserve and writes what the OS refused): none lost, none after the stop
    assert 20 <= len(numbers) <= sent and numbers == list(range(len(numbers)))
    assert info.message_count == len(numbers)


def write_noise_bag(path, n, chunk_size=4096) -> int:
    rng = np.random.default_rng(1)
    w = SequentialWriter(chunk_size=chunk_size)
    w.open(StorageOptions(str(path)))
    w.create_topic(TopicMetadata(0, '/image', 'sensor_msgs/msg/Image', 'cdr', [qos_profile()]))
    for k in range(n):
        w.write('/image', serialize_message(noise_image(k, rng)), 1_000 + k)
    return w.close().bag_size


def test_reindex_on_a_full_disk_leaves_the_original_untouched(small_disk):
    bag = small_disk / 'bag'
    size = write_noise_bag(bag, 22)              # 1.3 MB: no room for a copy and a reserve
    assert 1_000_000 < size < 1_500_000
    (bag / 'metadata.yaml').unlink()             # as a killed recorder leaves it
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    with pytest.raises(BagError) as err:
        Reindexer().reindex(StorageOptions(str(bag)))
    message = str(err.value)
    assert 'No space left on device' in message and 'the original is untouched' in message
    assert '\n' not in message
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before
    assert sorted(p.name for p in small_disk.iterdir()) == ['bag']   # no copy left behind


CHILD = textwrap.dedent("""
    import resource, signal, sys
    import numpy as np
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Image
    from cr_bag.schema import BagError, StorageOptions, TopicMetadata
    from cr_bag.writer import SequentialWriter
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # EFBIG instead of a signal
    resource.setrlimit(resource.RLIMIT_FSIZE, (2 * 1024 * 1024, 2 * 1024 * 1024))
    rng = np.random.default_rng(2)
    w = SequentialWriter(chunk_size=4096)
    try:
        w.open(StorageOptions(sys.argv[1]))
        w.create_topic(TopicMetadata(0, '/image', 'sensor_msgs/msg/Image', 'cdr'))
        for k in range(100):
            img = Image(height=120, width=160, encoding='rgb8', step=480,
                        data=rng.integers(0, 256, 57600, dtype=np.uint8).tobytes())
            img.header.stamp.sec = k
            w.write('/image', serialize_message(img), 1_000 + k)
        w.close()
    except BagError as err:
        print(f'writer: error: {err}', file=sys.stderr)
        sys.exit(1)
""")


def test_a_writer_that_cannot_close_leaves_a_bag_readable_to_its_last_chunk(tmp_path):
    bag = tmp_path / 'bag'
    child = subprocess.run([sys.executable, '-c', CHILD, str(bag)], capture_output=True,
                           text=True, timeout=120, env=dict(os.environ))
    assert child.returncode == 1, child.stderr
    assert child.stderr.count('\n') == 1 and 'File too large' in child.stderr, child.stderr
    assert 'readable up to its last complete chunk' in child.stderr
    assert not (bag / 'metadata.yaml').exists() and not (bag / RESERVE_FILE).exists()
    reader = open_bag(bag)
    numbers = []
    while reader.has_next():
        numbers.append(deserialize_message(reader.read_next()[1], Image).header.stamp.sec)
    info = reader.get_metadata()
    assert not info.closed and not info.damage    # cut after its last complete record
    assert 20 <= len(numbers) < 100 and numbers == list(range(len(numbers)))
    report = Reindexer().reindex(StorageOptions(str(bag)))
    assert report.info.closed and report.info.message_count == len(numbers)
