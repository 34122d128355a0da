"""A bag of several files: a recorder that died and was started again goes on in the next file
of the same bag directory, and ``metadata.yaml`` lists every file (as rosbag2 lists the files
of a split bag)::

    <bag>/
        metadata.yaml          # relative_file_paths: [<bag>_0.mcap, <bag>_1.mcap]
        <bag>_0.mcap           # the first recorder's file, sealed after it died
        <bag>_1.mcap           # the restarted recorder's file

* :func:`seal_file` ends, in place, an MCAP file whose writer died: the file is cut after its
  last complete record and ended with a DataEnd record and a footer without a summary section
  (readers then scan it, as the MCAP spec allows). Nothing is copied, so a full disk only
  needs room for the footer, after the cut-off bytes and the dead writer's reserve
  (:data:`cr_bag.schema.RESERVE_FILE`) are freed.
* :func:`continue_bag` is what :class:`cr_bag.writer.SequentialWriter` with ``append`` starts
  from: every unfinished file sealed, and a :class:`~cr_bag.info.BagInfo` of what the files
  already there hold (one :class:`~cr_bag.info.FileInformation` each); :func:`merge` adds the
  new file's info to it, for the whole bag's metadata.
* :func:`close_bag` closes a bag whose recorder cannot go on (killed with no restart): every
  file sealed, ``metadata.yaml`` written. The bag is then closed and readable.
* :func:`latched_messages` is what the earlier files hold on the bag's latched topics (every
  offered profile transient local): a recorder started again is handed those topics' history
  once more by DDS (the learners' books, ``/rosout``), and writes only what is not there yet,
  each message told by :func:`message_key`.

ROS-free, like the rest of :mod:`cr_bag`.
"""
from __future__ import annotations

import os
from pathlib import Path
import struct
import zlib

from cr_bag.info import (BagInfo, file_index, FileInformation, mcap_files, read_metadata_yaml,
                         TopicInformation, write_metadata_yaml)
from cr_bag.reader import BagScan, open_bag
from cr_bag.schema import (BagError, MCAP_MAGIC, METADATA_FILE, parse_qos_profiles, RESERVE_FILE,
                           TopicMetadata)

_OP_FOOTER = 0x02
_OP_DATA_END = 0x0F
_RECORD = struct.Struct('<BQ')             # opcode, content length
_FOOTER_CONTENT = 20                       # summary start, summary offset start, summary CRC


def is_complete(path: Path) -> bool:
    """The file ends with an MCAP footer and the closing magic."""
    size = path.stat().st_size
    tail = len(MCAP_MAGIC) + _RECORD.size + _FOOTER_CONTENT
    if size < len(MCAP_MAGIC) + tail:
        return False
    with open(path, 'rb') as f:
        f.seek(size - tail)
        opcode, length = _RECORD.unpack(f.read(_RECORD.size))
        f.seek(size - len(MCAP_MAGIC))
        return opcode == _OP_FOOTER and length == _FOOTER_CONTENT and f.read() == MCAP_MAGIC


def seal_file(path: str | os.PathLike) -> bool:
    """End an unfinished MCAP file in place (module doc); False when it was complete already.

    Raises :class:`~cr_bag.schema.BagError` when the file is not MCAP, OSError when it cannot
    be written.
    """
    path = Path(path)
    if is_complete(path):
        return False
    size = path.stat().st_size
    with open(path, 'r+b') as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise BagError(f'{path} is not an MCAP file')
        end = offset = len(MCAP_MAGIC)
        while offset + _RECORD.size <= size:
            f.seek(offset)
            opcode, length = _RECORD.unpack(f.read(_RECORD.size))
            if opcode == _OP_DATA_END or offset + _RECORD.size + length > size:
                break          # the summary was being written, or the record is cut off
            offset += _RECORD.size + length
            end = offset
        f.truncate(end)
        f.seek(end)
        f.write(_RECORD.pack(_OP_DATA_END, 4) + struct.pack('<I', 0)
                + _RECORD.pack(_OP_FOOTER, _FOOTER_CONTENT) + struct.pack('<QQI', 0, 0, 0)
                + MCAP_MAGIC)
        f.flush()
        os.fsync(f.fileno())
    return True


def _empty(path: Path) -> BagInfo:
    return BagInfo(path, [], 0, 0, 0, 0, [])


def _read_files(path: Path, files) -> BagInfo:
    """The info of a bag's files, each read whole (a file that has no metadata.yaml)."""
    info = _empty(path)
    for f in files:
        info = merge(info, open_bag(f).get_metadata())
    return info


def continue_bag(path: str | os.PathLike) -> tuple[BagInfo, list[str]]:
    """Make the bag at ``path`` ready for its next file (module doc): what its files hold, and
    the names of the files this sealed. Its ``metadata.yaml`` is removed (the bag is not
    closed while the next file is written; its writer's close lists every file).
    """
    path = Path(path)
    (path / RESERVE_FILE).unlink(missing_ok=True)     # the dead writer's, if it left one
    meta_path = path / METADATA_FILE
    info, sealed = None, []
    if meta_path.is_file():
        try:
            info = read_metadata_yaml(meta_path)
        except BagError:
            info = None
        if info is not None:
            named = [path / p for p in info.relative_file_paths]
            if not all(f.is_file() and is_complete(f) for f in named) or \
                    {f.name for f in mcap_files(path)} != {f.name for f in named}:
                info = None         # metadata.yaml does not tell the files as they are
            elif not named:
                info = _empty(path)
            elif len(named) > 1 and len(info.files) != len(named):
                info = _read_files(path, named)
            else:
                info.files = info.files or [FileInformation(
                    named[0].name, info.start_ns, info.duration_ns, info.message_count)]
    if info is None:
        files = []
        for f in mcap_files(path):
            if f.stat().st_size < len(MCAP_MAGIC):    # died before its first bytes: empty
                f.unlink()
                continue
            files.append(f)
        for f in files:
            if seal_file(f):
                sealed.append(f.name)
        info = _read_files(path, files)
    info.path = path
    info.bag_size = sum((path / f.path).stat().st_size for f in info.files)
    meta_path.unlink(missing_ok=True)
    return info, sealed


def next_file_index(info: BagInfo) -> int:
    """The index of the file that follows the files of ``info``."""
    return max([file_index(f.path) for f in info.files] + [-1]) + 1


def merge(previous: BagInfo, current: BagInfo) -> BagInfo:
    """The info of the whole bag: the files of ``previous``, then the one of ``current`` (a
    writer's info of its own file).
    """
    topics: dict[str, TopicInformation] = {}
    for t in (*previous.topics_with_message_count, *current.topics_with_message_count):
        known = topics.get(t.topic_metadata.name)
        if known is None:
            m = t.topic_metadata
            topics[m.name] = TopicInformation(TopicMetadata(
                len(topics) + 1, m.name, m.type, m.serialization_format,
                list(m.offered_qos_profiles), m.type_description_hash), t.message_count)
        else:
            known.message_count += t.message_count
    own = current.files or [FileInformation(p, current.start_ns, current.duration_ns,
                                            current.message_count)
                            for p in current.relative_file_paths]
    files = [*previous.files, *own]
    counted = [f for f in files if f.message_count]
    start = min((f.start_ns for f in counted), default=0)
    end = max((f.start_ns + f.duration_ns for f in counted), default=start)
    custom = {**previous.custom_data, **current.custom_data}
    return BagInfo(
        path=current.path, relative_file_paths=[f.path for f in files],
        bag_size=previous.bag_size + current.bag_size, start_ns=start, duration_ns=end - start,
        message_count=sum(f.message_count for f in files),
        topics_with_message_count=list(topics.values()), custom_data=custom,
        ros_distro=current.ros_distro or previous.ros_distro,
        chunk_compression=current.chunk_compression or previous.chunk_compression,
        chunks=previous.chunks + current.chunks, closed=current.closed, files=files)


def close_bag(path: str | os.PathLike) -> BagInfo:
    """Close the bag at ``path`` whose writer is gone (module doc); its info.

    A bag already closed is left as it is. BagError when there is no bag there; OSError when
    it cannot be written.
    """
    path = Path(path)
    if (path / METADATA_FILE).is_file():
        return open_bag(path).get_metadata()
    if not mcap_files(path):
        raise BagError(f'{path} is not a bag: no .mcap file in it')
    info, _ = continue_bag(path)
    info.closed = True
    write_metadata_yaml(info)
    return info


def message_key(topic: str, publish_time: int, data: bytes) -> tuple[str, int, int, int]:
    """What tells one recorded message from every other: its topic, publish time (the
    publisher's source timestamp, which a sample delivered again keeps), size and CRC-32.
    """
    return topic, int(publish_time), len(data), zlib.crc32(data)


def latched_messages(info: BagInfo) -> set[tuple[str, int, int, int]]:
    """The :func:`message_key` of every message the files of ``info`` (a continued bag's
    earlier files, :func:`continue_bag`) hold on a latched topic: one whose channel's offered
    profiles are all transient local.
    """
    latched: dict[tuple[str, str], bool] = {}
    keys = set()
    files = [Path(info.path) / f.path for f in info.files]
    for record, channel, _ in BagScan(Path(info.path), files, strict=False):
        if channel is None:
            continue
        offered = channel.metadata.get('offered_qos_profiles', '')
        known = latched.get((channel.topic, offered))
        if known is None:
            profiles = parse_qos_profiles(offered)
            known = latched[channel.topic, offered] = bool(profiles) and all(
                p.get('durability') == 'transient_local' for p in profiles)
        if known:
            keys.add(message_key(channel.topic, record.publish_time, record.data))
    return keys
