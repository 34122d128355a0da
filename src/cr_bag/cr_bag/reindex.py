"""Rebuilding a bag: :class:`Reindexer` (rosbag2_py's name), which never destroys what it cannot
rebuild.

``Reindexer().reindex(StorageOptions(uri))``, for a bag closed or not:

1. reads every intact chunk of the bag's files (:class:`cr_bag.reader.BagScan`): a damaged
   chunk is skipped and reading goes on with the later ones;
2. writes what it read -- topics, schemas, QoS, hashes, log and publish times, sequence
   numbers, the run record and custom data -- as a new bag in a temporary directory beside
   it (``.<name>.reindex-*/<name>``);
3. reads the new bag back, strictly, and checks that it holds exactly what was written
   (messages per topic, and a CRC-32 over every topic, time and byte);
4. only then moves the original files out and the new ones in. When a damaged region was
   skipped, the original files are kept beside the bag in ``<name>.damaged`` (or
   ``.damaged-2``...); otherwise -- at most the unfinished end of a killed writer's file was
   dropped -- they are deleted.

Any failure before step 4 leaves the original untouched and removes the temporary directory.
The :class:`ReindexReport` says what the new bag holds and what was lost: regions, chunks,
messages per topic, log-time ranges.
"""
from __future__ import annotations

import shutil
import struct
import tempfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import yaml
from mcap.records import Message

from cr_bag.info import BagInfo, bag_files_in, mcap_files
from cr_bag.reader import BagScan, SequentialReader, bag_paths, check_mcap_file
from cr_bag.schema import (DEFAULT_CHUNK_SIZE, ROSBAG2_RECORD, RUN_INFO_KEY, RUN_RECORD,
                           BagError, BagWriteError, StorageOptions, TopicMetadata,
                           parse_qos_profiles)
from cr_bag.writer import RESERVE_FILE, SequentialWriter


@dataclass
class ReindexReport:
    """What :meth:`Reindexer.reindex` rebuilt and what it could not."""

    info: BagInfo                    #: the rebuilt bag
    lost: list = field(default_factory=list)   #: every Damage skipped, in file order
    lost_messages: Optional[int] = None        #: from the old summary's count, when it had one
    orphans: int = 0                 #: messages dropped because their channel record was lost
    kept: Optional[Path] = None      #: where the original files were kept

    @property
    def damaged(self) -> list:
        return [d for d in self.lost if not d.unfinished]

    def lines(self) -> list[str]:
        """The report for a user: one line per fact."""
        info = self.info
        out = [f'rebuilt {info.path}: {info.message_count} messages on '
               f'{len(info.topics_with_message_count)} topics, {info.duration_ns / 1e9:.3f} s']
        for d in self.lost:
            topics = ', '.join(f'{t} {n}' for t, n in sorted(d.topics.items()))
            out.append(f'lost: {d.describe(info.start_ns)}' + (f' [{topics}]' if topics else ''))
        if self.lost_messages:
            out.append(f'lost in all: {self.lost_messages} of '
                       f'{self.lost_messages + info.message_count} messages')
        if self.orphans:
            out.append(f'lost: {self.orphans} messages whose channel record was in a lost chunk')
        if self.kept is not None:
            out.append(f'the original files are kept in {self.kept}')
        return out


def _digest(crc: int, topic: str, data: bytes, timestamp: int) -> int:
    crc = zlib.crc32(topic.encode(), crc)
    crc = zlib.crc32(struct.pack('<q', timestamp), crc)
    return zlib.crc32(data, crc)


class Reindexer:
    """rosbag2_py's Reindexer: ``reindex(storage_options)`` (see the module doc)."""

    def __init__(self, chunk_size: int = DEFAULT_CHUNK_SIZE):
        self.chunk_size = chunk_size

    def reindex(self, storage_options: StorageOptions) -> ReindexReport:
        path = storage_options.check()
        if not path.is_dir():
            raise BagError(f'no bag directory at {path}')
        originals = bag_files_in(path)
        if not any(f.suffix == '.mcap' for f in originals):
            raise BagError(f'{path} is not a bag: no .mcap file in it')
        try:
            meta, files = bag_paths(path)
        except BagError:           # a metadata.yaml that is itself damaged: rebuilt too
            meta, files = None, mcap_files(path)
        for f in files:
            check_mcap_file(f, complete=False)
        work = Path(tempfile.mkdtemp(prefix=f'.{path.name}.reindex-', dir=path.parent))
        try:
            new = work / path.name
            scan = BagScan(path, files, strict=False)
            try:
                written = self._copy(scan, new, meta)
            except BagWriteError as err:
                raise BagError(f'{path} was not rebuilt ({err.strerror}); the original is '
                               f'untouched') from None
            self._verify(new, written)
            report = ReindexReport(info=None, lost=scan.damage, orphans=scan.orphans)
            if scan.expected is not None:
                report.lost_messages = max(0, scan.expected - written[0])
            keep = bool(report.damaged or scan.orphans)
            report.kept = self._swap(path, originals, new, work, keep)
        finally:
            shutil.rmtree(work, ignore_errors=True)
        reader = SequentialReader()
        reader.open(StorageOptions(str(path)))
        report.info = reader.get_metadata()
        return report

    def _copy(self, scan: BagScan, new: Path, meta: Optional[BagInfo]) -> tuple[int, int, dict]:
        """Write every readable message to a new bag; (count, digest, count per topic)."""
        custom = dict(meta.custom_data) if meta is not None else {}
        writer = None
        count, crc, per_topic = 0, 0, {}
        distro = meta.ros_distro if meta is not None else ''

        def open_writer():
            w = SequentialWriter(chunk_size=self.chunk_size)
            w.open(StorageOptions(str(new), custom_data=custom))
            return w

        for record, channel, schema in scan:
            if not isinstance(record, Message):
                if record.name == RUN_RECORD and RUN_INFO_KEY in record.metadata:
                    custom.setdefault(RUN_INFO_KEY, record.metadata[RUN_INFO_KEY])
                elif record.name == ROSBAG2_RECORD:
                    try:
                        inner = yaml.safe_load(record.metadata.get('serialized_metadata', ''))
                    except yaml.YAMLError:
                        inner = None
                    if isinstance(inner, dict):
                        distro = distro or str(inner.get('ros_distro') or '')
                        for k, v in (inner.get('custom_data') or {}).items():
                            custom.setdefault(str(k), str(v))
                            if writer is not None:
                                writer.custom_data.setdefault(str(k), str(v))
                continue
            if schema is None:     # no type: nothing could read it back
                scan.orphans += 1
                continue
            if writer is None:
                writer = open_writer()
            if channel.topic not in writer.topics:
                writer.create_topic(TopicMetadata(
                    0, channel.topic, schema.name, channel.message_encoding,
                    parse_qos_profiles(channel.metadata.get('offered_qos_profiles', '')),
                    channel.metadata.get('topic_type_hash', '')),
                    definition=schema.data.decode(errors='replace'))
            writer.write(channel.topic, record.data, record.log_time, record.publish_time,
                         record.sequence)
            count += 1
            crc = _digest(crc, channel.topic, record.data, record.log_time)
            per_topic[channel.topic] = per_topic.get(channel.topic, 0) + 1
        if writer is None:
            writer = open_writer()
        if distro:
            writer.ros_distro = distro
        writer.close()
        return count, crc, per_topic

    @staticmethod
    def _verify(new: Path, written: tuple[int, int, dict]) -> None:
        """BagError unless the new bag reads back, strictly, exactly as written."""
        reader = SequentialReader()
        reader.open(StorageOptions(str(new)))
        count, crc, per_topic = 0, 0, {}
        while reader.has_next():
            topic, data, timestamp = reader.read_next()
            count += 1
            crc = _digest(crc, topic, data, timestamp)
            per_topic[topic] = per_topic.get(topic, 0) + 1
        counts = {t.topic_metadata.name: t.message_count
                  for t in reader.get_metadata().topics_with_message_count}
        if (count, crc, per_topic) != written or counts != per_topic:
            raise BagError(f'the rebuilt copy of {new.name} does not read back as written '
                           f'({count} of {written[0]} messages); the original is untouched')

    @staticmethod
    def _swap(path: Path, originals: list, new: Path, work: Path, keep: bool) -> Optional[Path]:
        """The new files in place of the originals; the originals kept (or deleted)."""
        backup = work / 'original'
        backup.mkdir()
        moved, placed = [], []
        try:
            for f in originals:
                f.replace(backup / f.name)
                moved.append(f)
            for f in bag_files_in(new):
                f.replace(path / f.name)
                placed.append(path / f.name)
        except OSError as err:
            for f in placed:
                f.unlink(missing_ok=True)
            for f in moved:
                (backup / f.name).replace(f)
            raise BagError(f'cannot put the rebuilt bag in place ({err.strerror}); the '
                           f'original is untouched') from None
        (path / RESERVE_FILE).unlink(missing_ok=True)   # left by a writer that was killed
        if not keep:
            return None
        kept = path.parent / f'{path.name}.damaged'
        n = 1
        while kept.exists():
            n += 1
            kept = path.parent / f'{path.name}.damaged-{n}'
        backup.replace(kept)
        return kept
