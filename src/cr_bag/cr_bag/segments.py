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
  needs room for the footer, after the cut-off bytes are freed.
* :class:`Continuation` is what the files already in a bag directory hold (each unfinished one
  sealed first): :class:`cr_bag.bag.BagWriter` with ``append=True`` starts the next file from
  there, and its ``metadata.yaml`` lists the earlier files too.
* :func:`close_bag` closes a bag whose recorder cannot go on (a full disk, no restart): every
  file sealed, ``metadata.yaml`` written. The bag is then closed and readable.
* A writer keeps :data:`RESERVE_BYTES` of disk in a hidden file of the bag directory
  (:func:`make_reserve`) and gives it back when the bag is closed (:func:`free_reserve`), so
  a bag can still be closed -- footer and ``metadata.yaml`` -- after the disk ran full.

ROS-free, like :mod:`cr_bag.bag`.
"""
from __future__ import annotations

import os
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path

from cr_bag import bag

_OP_FOOTER = 0x02
_OP_DATA_END = 0x0F
_RECORD = struct.Struct('<BQ')             # opcode, content length
_MAGIC = bag.MCAP_MAGIC


#: The hidden file of disk space kept for closing the bag, and its size.
RESERVE_NAME = '.cr_bag_reserve'
RESERVE_BYTES = 256 * 1024


def make_reserve(path: str | os.PathLike) -> bool:
    """Keep :data:`RESERVE_BYTES` of disk in the bag directory (False when there is no room)."""
    reserve = Path(path) / RESERVE_NAME
    try:
        with open(reserve, 'wb') as f:
            f.write(b'\0' * RESERVE_BYTES)      # real blocks, not a sparse file
            f.flush()
            os.fsync(f.fileno())
        return True
    except OSError:
        reserve.unlink(missing_ok=True)
        return False


def free_reserve(path: str | os.PathLike) -> None:
    """Give the reserved disk back (before the bag is closed)."""
    (Path(path) / RESERVE_NAME).unlink(missing_ok=True)


def file_index(path: Path) -> int:
    """The index of a bag file ``<name>_<index>.mcap`` (-1 when it has none)."""
    m = re.search(r'_(\d+)\.mcap$', Path(path).name)
    return int(m.group(1)) if m else -1


def bag_files(path: Path) -> list[Path]:
    """The ``.mcap`` files of a bag directory, in the order they were written."""
    return sorted(Path(path).glob('*.mcap'), key=lambda f: (file_index(f), f.name))


def is_complete(path: Path) -> bool:
    """The file ends with an MCAP footer and the closing magic."""
    size = path.stat().st_size
    if size < 2 * len(_MAGIC) + _RECORD.size + 20:
        return False
    with open(path, 'rb') as f:
        f.seek(size - len(_MAGIC) - _RECORD.size - 20)
        opcode, length = _RECORD.unpack(f.read(_RECORD.size))
        f.seek(size - len(_MAGIC))
        return opcode == _OP_FOOTER and length == 20 and f.read() == _MAGIC


def seal_file(path: str | os.PathLike) -> bool:
    """End an unfinished MCAP file in place (module doc); False when it was complete already.

    Raises :class:`cr_bag.bag.BagError` when the file is not MCAP, OSError when it cannot be
    written (the error names the file)."""
    path = Path(path)
    if is_complete(path):
        return False
    size = path.stat().st_size
    with open(path, 'r+b') as f:
        if f.read(len(_MAGIC)) != _MAGIC:
            raise bag.BagError(f'{path} is not an MCAP file')
        end = offset = len(_MAGIC)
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
                + _RECORD.pack(_OP_FOOTER, 20) + struct.pack('<QQI', 0, 0, 0) + _MAGIC)
        f.flush()
        os.fsync(f.fileno())
    return True


@dataclass
class Continuation:
    """What the files already in a bag directory hold (module doc)."""

    path: Path
    files: list = field(default_factory=list)      #: metadata ``files`` entries, in order
    topics: dict = field(default_factory=dict)     #: name -> bag.TopicInfo with counts
    sealed: list = field(default_factory=list)     #: files this made complete
    custom_data: dict = field(default_factory=dict)
    ros_distro: str = ''

    @property
    def next_index(self) -> int:
        return max([file_index(Path(e['path'])) for e in self.files] + [-1]) + 1

    @classmethod
    def of(cls, path: str | os.PathLike) -> 'Continuation':
        """Seal every unfinished file of the bag at ``path`` and read what the files hold. A
        ``metadata.yaml`` found there is removed (the next close writes it anew)."""
        path = Path(path)
        free_reserve(path)
        cont = cls(path)
        meta_path = path / bag.METADATA_FILE
        closed = meta_path.is_file()
        if closed:
            meta = bag._read_metadata_yaml(meta_path)
            named = [path / p for p in meta['relative_file_paths']]
            if all(f.is_file() and is_complete(f) for f in named) and meta.get('files'):
                cont._take_metadata(meta)
            else:
                closed = False
        if not closed:
            for f in bag_files(path):
                if seal_file(f):
                    cont.sealed.append(f.name)
                cont._add_file(f)
        if meta_path.exists():
            meta_path.unlink()
        return cont

    def _take_metadata(self, meta: dict) -> None:
        self.files = [dict(e) for e in meta['files']]
        self.custom_data = {str(k): str(v) for k, v in (meta.get('custom_data') or {}).items()}
        self.ros_distro = str(meta.get('ros_distro', ''))
        for entry in meta.get('topics_with_message_count') or []:
            tm = entry['topic_metadata']
            qos = tm.get('offered_qos_profiles') or []
            if isinstance(qos, str):
                qos = bag.parse_qos_profiles(qos)
            self.topics[tm['name']] = bag.TopicInfo(
                tm['name'], tm['type'], tm.get('serialization_format', bag.MESSAGE_ENCODING),
                list(qos), tm.get('type_description_hash', ''), int(entry.get('message_count', 0)))

    def _add_file(self, f: Path) -> None:
        info = bag.BagReader(f).scan_info()
        for t in info.topics:
            known = self.topics.get(t.name)
            if known is None:
                self.topics[t.name] = t
            else:
                known.message_count += t.message_count
        for k, v in info.custom_data.items():
            self.custom_data.setdefault(k, v)
        self.ros_distro = self.ros_distro or info.ros_distro
        self.files.append({'path': f.name,
                           'starting_time': {'nanoseconds_since_epoch': info.starting_time},
                           'duration': {'nanoseconds': info.duration},
                           'message_count': info.message_count})

    def merge(self, meta: dict | None = None) -> dict:
        """The metadata of the whole bag: these files, then the one ``meta`` is the metadata
        of (a writer's, :func:`cr_bag.bag.BagWriter.metadata`), if given."""
        topics = {n: bag.TopicInfo(t.name, t.type, t.serialization_format,
                                   list(t.offered_qos_profiles), t.type_description_hash,
                                   t.message_count) for n, t in self.topics.items()}
        files = [dict(e) for e in self.files]
        custom, distro = dict(self.custom_data), self.ros_distro
        if meta is not None:
            for entry in meta['topics_with_message_count']:
                tm, count = entry['topic_metadata'], int(entry['message_count'])
                if tm['name'] in topics:
                    topics[tm['name']].message_count += count
                else:
                    topics[tm['name']] = bag.TopicInfo(
                        tm['name'], tm['type'], tm['serialization_format'],
                        list(tm['offered_qos_profiles']), tm['type_description_hash'], count)
            files += [dict(e) for e in meta['files']]
            custom.update(meta['custom_data'])
            distro = meta['ros_distro'] or distro
        counted = [e for e in files if int(e['message_count'])]
        starts = [int(e['starting_time']['nanoseconds_since_epoch']) for e in counted]
        ends = [s + int(e['duration']['nanoseconds']) for s, e in zip(starts, counted)]
        start = min(starts) if starts else 0
        merged = bag._metadata_dict(files[0]['path'] if files else '', topics.values(), start,
                                    max(ends) if ends else start,
                                    sum(int(e['message_count']) for e in files), custom,
                                    distro or bag.ROS_DISTRO)
        merged['relative_file_paths'] = [e['path'] for e in files]
        merged['files'] = files
        return merged

    def metadata(self) -> dict:
        """The metadata of the bag as its files are now."""
        return self.merge()


def close_bag(path: str | os.PathLike) -> dict:
    """Close the bag at ``path`` whose writer is gone (module doc); returns its metadata.

    A bag already closed is left as it is. Raises BagError when there is no bag there."""
    path = Path(path)
    if (path / bag.METADATA_FILE).is_file():
        return bag.BagReader(path).metadata
    if not bag_files(path):
        raise bag.BagError(f'{path} is not a bag: no .mcap file in it')
    meta = Continuation.of(path).metadata()
    tmp = path / (bag.METADATA_FILE + '.tmp')
    tmp.write_text(bag._dump({'rosbag2_bagfile_information': meta}))
    os.replace(tmp, path / bag.METADATA_FILE)
    return meta
