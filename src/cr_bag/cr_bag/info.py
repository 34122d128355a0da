"""What a bag holds: :class:`BagInfo` (rosbag2_py's BagMetadata, plus our extras), metadata.yaml.

* :class:`BagInfo` carries the fields of rosbag2_py's ``BagMetadata`` under its names
  (``topics_with_message_count`` of :class:`TopicInformation`, ``bag_size``,
  ``relative_file_paths``, ``files`` of :class:`FileInformation` for a bag of several files,
  ``starting_time`` / ``duration`` as datetime / timedelta...) with
  exact nanoseconds beside them, and this project's extras: chunk compression and count,
  whether the writer closed the bag, the run info, and every :class:`Damage` found;
* :func:`metadata_yaml` / :func:`read_metadata_yaml`: the body of ``metadata.yaml``
  (``rosbag2_bagfile_information``, version 9) to and from a BagInfo;
* :func:`bag_files_in` / :func:`mcap_files`: a bag directory's files (the ``.mcap`` ones in
  the order they were written: ``<bag>_0.mcap``, ``<bag>_1.mcap``...);
* :func:`format_info` (``ros2 bag info``'s layout) and :func:`format_summary` (one line).
"""
from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import Optional

import yaml

from cr_bag.schema import (METADATA_FILE, METADATA_VERSION, RUN_INFO_KEY, STORAGE_ID, BagError,
                           TopicMetadata, dump_yaml, json_object, parse_qos_profiles)


@dataclass
class TopicInformation:
    """A topic and how many messages of it the bag holds (rosbag2_py's TopicInformation)."""

    topic_metadata: TopicMetadata
    message_count: int = 0


@dataclass
class FileInformation:
    """One file of a bag and what it holds (rosbag2_py's FileInformation), times in ns."""

    path: str
    start_ns: int
    duration_ns: int
    message_count: int

    @property
    def starting_time(self) -> datetime:
        return datetime.fromtimestamp(self.start_ns / 1e9, tz=timezone.utc)

    @property
    def duration(self) -> timedelta:
        return timedelta(microseconds=self.duration_ns / 1000)


@dataclass
class Damage:
    """A region of a bag file that cannot be read back, and what it held when that is known.

    ``unfinished``: the end of a file whose writer died while writing it (the chunk in
    progress), not damage to data the writer had finished. A region that is one chunk knows
    its log times and, from the message indexes after it, its messages per topic.
    """

    file: str
    offset: int                       #: first byte of the region
    length: int                       #: bytes
    reason: str
    unfinished: bool = False
    chunks: int = 0                   #: chunk records lost in the region (0: not known)
    messages: Optional[int] = None    #: messages lost in the region (None: not known)
    topics: dict = field(default_factory=dict)   #: topic -> messages lost, when known
    start_time: Optional[int] = None  #: ns, log time range of what the region held
    end_time: Optional[int] = None

    def describe(self, origin: int = 0) -> str:
        """One line: where, why, and what was lost (log times in s after ``origin``, ns)."""
        what = [f'{self.chunks} chunk{"s" if self.chunks != 1 else ""}'] if self.chunks else []
        if self.messages is not None:
            what.append(f'{self.messages} messages')
        if self.start_time is not None and self.end_time is not None:
            what.append(f'log time {(self.start_time - origin) / 1e9:.3f}-'
                        f'{(self.end_time - origin) / 1e9:.3f} s'
                        + (' into the bag' if origin else ''))
        kind = 'unfinished end' if self.unfinished else 'damaged'
        return (f'{self.file} bytes {self.offset}-{self.offset + self.length} {kind} '
                f'({self.reason})' + (f': {", ".join(what)}' if what else ''))


@dataclass
class BagInfo:
    """A bag's metadata under rosbag2_py's names, exact times in ns, and this project's extras."""

    path: Path
    relative_file_paths: list
    bag_size: int                   #: bytes of the bag's files
    start_ns: int                   #: log time of the first message
    duration_ns: int                #: last minus first log time
    message_count: int
    topics_with_message_count: list
    version: int = METADATA_VERSION
    storage_identifier: str = STORAGE_ID
    compression_format: str = ''
    compression_mode: str = ''
    custom_data: dict = field(default_factory=dict)
    ros_distro: str = ''
    chunk_compression: str = ''     #: MCAP chunk compression ('zstd', '' = none)
    chunks: int = 0
    closed: bool = True             #: metadata.yaml present (the writer closed the bag)
    problem: str = ''               #: why the readable part ends early, if it does
    damage: list = field(default_factory=list)   #: every :class:`Damage` found, in file order
    #: each file's :class:`FileInformation` ([]: one file, which holds the whole bag)
    files: list = field(default_factory=list)

    @property
    def starting_time(self) -> datetime:
        return datetime.fromtimestamp(self.start_ns / 1e9, tz=timezone.utc)

    @property
    def duration(self) -> timedelta:
        return timedelta(microseconds=self.duration_ns / 1000)

    @property
    def end_ns(self) -> int:
        return self.start_ns + self.duration_ns

    @property
    def run_info(self) -> dict:
        """The run's parameters and seed (custom_data ``run_info``), {} if none."""
        return json_object(self.custom_data.get(RUN_INFO_KEY, ''))

    @property
    def damaged(self) -> list:
        """The damage that is not just the unfinished end of a file whose writer died."""
        return [d for d in self.damage if not d.unfinished]


def bag_files_in(path: Path) -> list[Path]:
    """The bag files a directory holds (metadata.yaml and .mcap files)."""
    path = Path(path)
    if not path.is_dir():
        return []
    return sorted(p for p in path.iterdir()
                  if p.name == METADATA_FILE or p.suffix == '.mcap')


def file_index(path) -> int:
    """The index ``n`` of a bag file ``<name>_<n>.mcap`` (-1 when its name has none)."""
    match = re.search(r'_(\d+)\.mcap$', Path(path).name)
    return int(match.group(1)) if match else -1


def mcap_files(path: Path) -> list[Path]:
    """The ``.mcap`` files of a bag directory in the order they were written (by index)."""
    return sorted(Path(path).glob('*.mcap'), key=lambda f: (file_index(f), f.name))


# -- metadata.yaml --------------------------------------------------------------------------
def metadata_yaml(info: BagInfo) -> dict:
    """The body of metadata.yaml (``rosbag2_bagfile_information``); ``files`` from
    ``info.files``, or, for a one-file bag, the whole bag's times and count."""
    duration = {'nanoseconds': max(0, info.duration_ns)}
    starting = {'nanoseconds_since_epoch': info.start_ns}
    files = [{'path': f.path, 'starting_time': {'nanoseconds_since_epoch': f.start_ns},
              'duration': {'nanoseconds': max(0, f.duration_ns)},
              'message_count': f.message_count} for f in info.files] or \
        [{'path': name, 'starting_time': dict(starting), 'duration': dict(duration),
          'message_count': info.message_count} for name in info.relative_file_paths]
    topics = [t.topic_metadata for t in info.topics_with_message_count]
    return {
        'version': METADATA_VERSION,
        'storage_identifier': STORAGE_ID,
        'duration': duration,
        'starting_time': starting,
        'message_count': info.message_count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': t.name, 'type': t.type,
                                'serialization_format': t.serialization_format,
                                'offered_qos_profiles': list(t.offered_qos_profiles),
                                'type_description_hash': t.type_description_hash},
             'message_count': n.message_count}
            for t, n in zip(topics, info.topics_with_message_count)],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': list(info.relative_file_paths),
        'files': files,
        'custom_data': {str(k): str(v) for k, v in info.custom_data.items()},
        'ros_distro': info.ros_distro,
    }


def write_metadata_yaml(info: BagInfo) -> None:
    """Write ``<bag>/metadata.yaml`` atomically (a temporary file renamed over it)."""
    tmp = info.path / (METADATA_FILE + '.tmp')
    try:
        tmp.write_text(dump_yaml({'rosbag2_bagfile_information': metadata_yaml(info)}))
        os.replace(tmp, info.path / METADATA_FILE)
    except OSError:
        tmp.unlink(missing_ok=True)
        raise


def read_metadata_yaml(path: Path) -> BagInfo:
    """The BagInfo a metadata.yaml describes (sizes, chunks and damage are not checked here)."""
    try:
        m = yaml.safe_load(path.read_text())['rosbag2_bagfile_information']
        topics = []
        for i, entry in enumerate(m.get('topics_with_message_count') or []):
            tm = entry['topic_metadata']
            qos = tm.get('offered_qos_profiles') or []
            if isinstance(qos, str):  # metadata version < 9
                qos = parse_qos_profiles(qos)
            topics.append(TopicInformation(
                TopicMetadata(i + 1, tm['name'], tm['type'], tm.get('serialization_format', ''),
                              list(qos), tm.get('type_description_hash', '')),
                int(entry.get('message_count', 0))))
        info = BagInfo(
            path=path.parent, relative_file_paths=[str(p) for p in m['relative_file_paths']],
            bag_size=0, start_ns=int(m['starting_time']['nanoseconds_since_epoch']),
            duration_ns=int(m['duration']['nanoseconds']),
            message_count=int(m['message_count']), topics_with_message_count=topics,
            version=int(m.get('version', METADATA_VERSION)),
            storage_identifier=str(m.get('storage_identifier', '')),
            compression_format=m.get('compression_format', '') or '',
            compression_mode=m.get('compression_mode', '') or '',
            custom_data={str(k): str(v) for k, v in (m.get('custom_data') or {}).items()},
            ros_distro=str(m.get('ros_distro', '') or ''),
            files=[FileInformation(str(f['path']),
                                   int(f['starting_time']['nanoseconds_since_epoch']),
                                   int(f['duration']['nanoseconds']), int(f['message_count']))
                   for f in m.get('files') or []])
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError, AttributeError) as err:
        raise BagError(f'{path} is not a rosbag2 metadata file ({type(err).__name__}: {err})') \
            from None
    if info.storage_identifier != STORAGE_ID:
        raise BagError(f'{path.parent}: storage {info.storage_identifier!r} is not supported '
                       f'(only {STORAGE_ID})')
    return info


# -- presentation ---------------------------------------------------------------------------
def human_size(n: int) -> str:
    value = float(n)
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if value < 1024 or unit == 'GiB':
            return f'{value:.1f} {unit}' if unit != 'B' else f'{n} B'
        value /= 1024
    return f'{n} B'


def _stamp(ns: int) -> str:
    when = datetime.fromtimestamp(ns / 1e9, tz=timezone.utc)
    return (f'{when:%b %d %Y %H:%M:%S}.{ns % 1_000_000_000:09d} UTC '
            f'({ns // 1_000_000_000}.{ns % 1_000_000_000:09d})')


def format_info(info: BagInfo) -> str:
    """``ros2 bag info``'s layout, plus chunks, run info, and whether the bag is whole."""
    label = 21
    indent = '\n' + ' ' * label
    lines = [f'{"Files:":<{label}}' + indent.join(info.relative_file_paths),
             f'{"Bag size:":<{label}}{human_size(info.bag_size)}',
             f'{"Storage id:":<{label}}{info.storage_identifier}',
             f'{"ROS Distro:":<{label}}{info.ros_distro or "unknown"}',
             f'{"Duration:":<{label}}{info.duration_ns / 1e9:.9f}s',
             f'{"Start:":<{label}}{_stamp(info.start_ns)}',
             f'{"End:":<{label}}{_stamp(info.end_ns)}',
             f'{"Messages:":<{label}}{info.message_count}',
             f'{"Compression:":<{label}}'
             f'{(info.chunk_compression or "none") + " chunks" if info.chunks else "none"}'
             f' ({info.chunks} chunks)'
             + (f', {info.compression_format} {info.compression_mode}'
                if info.compression_format else '')]
    topics = [t.topic_metadata for t in info.topics_with_message_count]
    width = max([len(t.name) for t in topics] + [0])
    topic_lines = [f'Topic: {t.topic_metadata.name:<{width}} | Type: {t.topic_metadata.type} | '
                   f'Count: {t.message_count} | Serialization Format: '
                   f'{t.topic_metadata.serialization_format}'
                   for t in info.topics_with_message_count]
    lines.append(f'{"Topic information:":<{label}}' + indent.join(topic_lines))
    if info.run_info:
        lines.append(f'{"Run info:":<{label}}{json.dumps(info.run_info, sort_keys=True)}')
    if info.damaged:
        lines.append(f'{"Damaged:":<{label}}YES -- ' + indent.join(
            d.describe(info.start_ns) for d in info.damaged))
        lines.append(f'{"":<{label}}`cr_bag reindex {info.path}` keeps every intact chunk')
    if not info.closed:
        lines.append(f'{"Closed:":<{label}}NO -- {info.problem or "no metadata.yaml"}; '
                     f'`cr_bag reindex {info.path}` rebuilds it')
    return '\n'.join(lines)


def format_summary(info: BagInfo) -> str:
    """One line: the bag's path, topics, messages, size and duration (and what is wrong)."""
    return (f'{info.path}: {len(info.topics_with_message_count)} topics, '
            f'{info.message_count} messages, {human_size(info.bag_size)}, '
            f'{info.duration_ns / 1e9:.1f} s'
            + (f' (DAMAGED: {len(info.damaged)} unreadable regions; cr_bag reindex keeps the '
               f'rest)' if info.damaged else '')
            + ('' if info.closed else ' (not closed: cr_bag reindex rebuilds it)'))
