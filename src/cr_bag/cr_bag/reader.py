"""Reading a bag: :class:`SequentialReader` (rosbag2_py's API), MCAP files walked record by record.

A directory with ``metadata.yaml`` is a *closed* bag: its files must be whole, and a damaged
record is an error (:class:`~cr_bag.schema.BagError`, one line, naming ``cr_bag reindex``). A
directory with ``.mcap`` files and no ``metadata.yaml`` is a bag whose writer died: it is read
up to its last complete chunk, skipping any damaged chunk (``problem`` says what was skipped).

The files are walked record by record (:func:`walk`), with a check of every chunk (its
CRC after decompression). A chunk that fails is skipped by its length, and what it held is
told by the message indexes after it; a record whose frame is broken is passed over up to the
next intact chunk. Each unreadable region becomes a :class:`~cr_bag.info.Damage`. Messages
come in file order (rosbag2's ``ReadOrder`` File), the CDR bytes as recorded.

Extras beyond rosbag2_py: :meth:`SequentialReader.decode` (a message object from the bag's
own schema, with mcap_ros2: no workspace needed), :meth:`SequentialReader.get_metadata` with
``verify=True`` (every chunk checked: what ``cr_bag info`` shows), ``closed``, ``problem``.
"""
from __future__ import annotations

import io
import mmap
import os
from pathlib import Path
import struct
from typing import Iterator, Optional, Sequence

from cr_bag.info import BagInfo, Damage, mcap_files, read_metadata_yaml, TopicInformation
from cr_bag.schema import (BagError, ConverterOptions, MCAP_MAGIC, MESSAGE_ENCODING, METADATA_FILE,
                           parse_qos_profiles, ROSBAG2_RECORD, RUN_INFO_KEY, RUN_RECORD,
                           STORAGE_ID, StorageFilter, StorageOptions, TopicMetadata)
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk, CRCValidationError, StreamReader
import yaml

_HEAD = struct.Struct('<BQ')
_KNOWN = frozenset(int(op) for op in Opcode)
_CHUNK_FIXED = 8 + 8 + 8 + 4 + 4 + 8   #: a chunk record's fixed fields, bytes
_COMPRESSIONS = ('zstd', 'lz4', '')


# -- walking a file -------------------------------------------------------------------------
def _parse(buf: bytes):
    """The one record whose bytes (opcode, length, content) are ``buf``."""
    return next(StreamReader(io.BytesIO(buf), skip_magic=True, emit_chunks=True).records)


def _open_chunk(buf: bytes) -> tuple[Chunk, list]:
    """A chunk record and its records; an exception if it is not an intact chunk."""
    chunk = _parse(buf)
    if not isinstance(chunk, Chunk) or chunk.compression not in _COMPRESSIONS:
        raise ValueError('not a chunk')
    return chunk, breakup_chunk(chunk, validate_crc=True)


def _reason(err: Exception) -> str:
    if isinstance(err, CRCValidationError):
        return 'CRC mismatch'
    text = str(err).split('\n', 1)[0][:60]
    return f'{type(err).__name__}: {text}' if text else type(err).__name__


def _next_chunk(mm, start: int, size: int) -> Optional[tuple[int, Chunk]]:
    """The offset and header of the first intact chunk (CRC checked) at or after ``start``."""
    pos = mm.find(b'\x06', start)
    while pos != -1 and pos + 9 + _CHUNK_FIXED <= size:
        (length,) = struct.unpack_from('<Q', mm, pos + 1)
        if _CHUNK_FIXED <= length <= size - pos - 9:
            try:
                chunk, _ = _open_chunk(mm[pos:pos + 9 + length])
            except Exception:  # noqa: BLE001 -- any failure: not a chunk start
                pass
            else:
                if chunk.uncompressed_crc:
                    return pos, chunk
        pos = mm.find(b'\x06', pos + 1)
    return None


def walk(path: Path) -> Iterator[object]:
    """The records of one MCAP file in file order, and a Damage for each unreadable region.

    Yields each intact Chunk, then the Schema, Channel and Message records inside it; the
    records outside chunks (Header, Schema, Channel, Metadata, DataEnd, summary records) but
    not the message indexes; and a :class:`~cr_bag.info.Damage` where something cannot be
    read. Damage counts messages by channel id in ``topics``. Ends at the Footer.
    """
    with open(path, 'rb') as f:
        size = os.fstat(f.fileno()).st_size
        if size <= len(MCAP_MAGIC):
            return
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            yield from _walk(mm, size, path.name)


def _merge(lost: Optional[Damage], region: Damage) -> bool:
    """Extend ``lost`` by ``region`` when it starts where ``lost`` ends; True if it did."""
    if lost is None or lost.offset + lost.length != region.offset \
            or lost.unfinished != region.unfinished:
        return False
    lost.length += region.length
    lost.chunks += region.chunks
    lost.messages = None if lost.messages is None or region.messages is None \
        else lost.messages + region.messages
    lost.end_time = region.end_time
    for key, n in region.topics.items():
        lost.topics[key] = lost.topics.get(key, 0) + n
    return True


def _walk(mm, size: int, name: str) -> Iterator[object]:
    finished = mm[size - len(MCAP_MAGIC):size] == MCAP_MAGIC
    pos = len(MCAP_MAGIC)
    lost: Optional[Damage] = None   # the region being gathered, yielded at the next good record
    counting = False                # the message indexes that follow belong to a lost chunk
    last_end: Optional[int] = None  # log time end of the last intact chunk
    while pos < size:
        region = None
        reason = 'a record header cut short'
        if size - pos >= _HEAD.size:
            opcode, length = _HEAD.unpack_from(mm, pos)
            end = pos + _HEAD.size + length
            reason = f'record 0x{opcode:02x} of {length} bytes'
            if opcode in _KNOWN and end <= size:
                buf = mm[pos:end]
                if opcode == Opcode.MESSAGE_INDEX:
                    if counting:
                        try:
                            index = _parse(buf)
                            lost.messages = (lost.messages or 0) + len(index.records)
                            lost.topics[index.channel_id] = \
                                lost.topics.get(index.channel_id, 0) + len(index.records)
                        except Exception:  # noqa: BLE001 -- the count stays unknown
                            counting = False
                    pos = end
                    continue
                try:
                    if opcode == Opcode.CHUNK:
                        record, inner = _open_chunk(buf)
                    else:
                        record, inner = _parse(buf), ()
                except Exception as err:  # noqa: BLE001 -- zstd, CRC, struct, unicode...
                    reason = _reason(err)
                    if opcode == Opcode.CHUNK:  # a frame around damaged content: skip it
                        try:
                            header = _parse(buf)
                        except Exception:  # noqa: BLE001
                            header = None
                        timed = isinstance(header, Chunk)
                        region = Damage(
                            name, pos, end - pos, reason, chunks=1,
                            start_time=header.message_start_time if timed else last_end,
                            end_time=header.message_end_time if timed else None)
                else:
                    if lost is not None:
                        yield lost
                    lost, counting = None, False
                    if isinstance(record, Footer):
                        return
                    if record is not None:
                        yield record
                        yield from inner
                    if isinstance(record, Chunk):
                        last_end = record.message_end_time
                    pos = end
                    continue
        if region is not None:      # one chunk lost; its message indexes follow
            next_pos, counting = end, True
        else:                       # a broken frame: go on at the next intact chunk
            counting = False
            found = _next_chunk(mm, pos + 1, size)
            if found is None:
                region = Damage(name, pos, size - pos, reason, unfinished=not finished,
                                start_time=last_end)
                next_pos = size
            else:
                next_pos = found[0]
                region = Damage(name, pos, next_pos - pos, reason, start_time=last_end,
                                end_time=found[1].message_start_time)
        if not _merge(lost, region):
            if lost is not None:
                yield lost
            lost = region
        pos = next_pos
    if lost is not None:
        yield lost


def _summary(path: Path):
    """The MCAP summary of a file (schemas, channels, statistics), None if it has none."""
    try:
        with open(path, 'rb') as f:
            return make_reader(f).get_summary()
    except Exception:  # noqa: BLE001 -- unfinished or damaged: no summary to lean on
        return None


class BagScan:
    """Every readable record of a bag's files, in file order, with what could not be read.

    Iterating yields ``(record, channel, schema)`` for each Message whose channel is known,
    and ``(record, None, None)`` for each Metadata record. ``strict``: the first damage
    raises BagError (a closed bag). After iterating: ``chunks``, ``compression``, ``damage``
    (every :class:`~cr_bag.info.Damage`, topics named) and ``orphans`` (messages whose
    channel record was lost).
    """

    def __init__(self, path: Path, files: Sequence[Path], strict: bool):
        self.path = path
        self.files = list(files)
        self.strict = strict
        self.chunks = 0
        self.compression: set[str] = set()
        self.damage: list[Damage] = []
        self.orphans = 0
        self.expected: Optional[int] = 0   #: messages the files' summaries count (None: unknown)

    def __iter__(self) -> Iterator[tuple]:
        for f in self.files:
            schemas: dict[int, Schema] = {}
            channels: dict[int, Channel] = {}
            summary = _summary(f)
            if summary is not None:
                schemas.update(summary.schemas)
                channels.update(summary.channels)
            if summary is None or summary.statistics is None:
                self.expected = None
            elif self.expected is not None:
                self.expected += summary.statistics.message_count
            for record in walk(f):
                if isinstance(record, Message):
                    channel = channels.get(record.channel_id)
                    if channel is None:
                        self.orphans += 1
                        continue
                    yield record, channel, schemas.get(channel.schema_id)
                elif isinstance(record, Chunk):
                    self.chunks += 1
                    self.compression.add(record.compression)
                elif isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Metadata):
                    yield record, None, None
                elif isinstance(record, Damage):
                    record.topics = {channels[c].topic if c in channels else f'channel {c}': n
                                     for c, n in record.topics.items()}
                    if self.strict:
                        raise BagError(f'{self.path}: {record.describe()}: the bag is corrupt; '
                                       f'`cr_bag reindex {self.path}` keeps every intact chunk')
                    self.damage.append(record)

    def problem(self, closed: bool) -> str:
        """Why the readable part is not the whole bag ('' when it is)."""
        notes = [] if closed else ['the bag was not closed (no metadata.yaml); read up to '
                                   'its last complete chunk']
        damaged = [d for d in self.damage if not d.unfinished]
        if damaged:
            notes.append(f'{len(damaged)} damaged region{"s" if len(damaged) > 1 else ""} '
                         f'skipped ({damaged[0].describe()}'
                         + (', ...)' if len(damaged) > 1 else ')'))
        unfinished = [d for d in self.damage if d.unfinished]
        if unfinished:
            notes.append(f'{unfinished[0].file} ends in an unfinished record '
                         f'({unfinished[0].length} bytes)')
        if self.orphans:
            notes.append(f'{self.orphans} messages of channels whose definition was lost')
        return '; '.join(notes)


# -- the reader -----------------------------------------------------------------------------
def check_mcap_file(path: Path, complete: bool) -> None:
    """Raise BagError unless ``path`` starts (and, if ``complete``, ends) like an MCAP file."""
    try:
        size = path.stat().st_size
        with open(path, 'rb') as f:
            if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                raise BagError(f'{path} is not an MCAP file')
            if complete:
                f.seek(max(0, size - len(MCAP_MAGIC)))
                if size < 2 * len(MCAP_MAGIC) or f.read() != MCAP_MAGIC:
                    raise BagError(f'{path} is truncated (no MCAP footer); cr_bag reindex '
                                   f'{path.parent} recovers its complete chunks')
    except OSError as err:
        raise BagError(f'cannot read {path}: {err.strerror}') from None


def _chunk_summary(files: Sequence[Path]) -> tuple[str, int]:
    """Chunk compression and count from the summaries of complete MCAP files."""
    kinds, chunks = set(), 0
    for f in files:
        try:
            with open(f, 'rb') as stream:
                summary = make_reader(stream).get_summary()
        except Exception as err:  # noqa: BLE001 -- a damaged summary: the file is corrupt
            raise BagError(f'{f} has a damaged summary ({type(err).__name__}: {err}); '
                           f'cr_bag reindex {f.parent} rebuilds it') from None
        if summary is None:
            continue
        chunks += len(summary.chunk_indexes)
        kinds.update(c.compression for c in summary.chunk_indexes)
    return ','.join(sorted(kinds)), chunks


def bag_paths(path: Path) -> tuple[Optional[BagInfo], list[Path]]:
    """The metadata (None: not closed) and the MCAP files of a bag directory or file."""
    if path.is_file():
        return None, [path]
    if not path.is_dir():
        raise BagError(f'no bag at {path}: no such file or directory')
    if (path / METADATA_FILE).is_file():
        meta = read_metadata_yaml(path / METADATA_FILE)
        files = [path / p for p in meta.relative_file_paths]
        for f in files:
            if not f.is_file():
                raise BagError(f'{path}: {METADATA_FILE} names {f.name}, which does not exist')
        return meta, files
    files = mcap_files(path)
    if not files:
        raise BagError(f'{path} is not a bag: no {METADATA_FILE} and no .mcap file in it')
    return None, files


def open_bag(path) -> 'SequentialReader':
    """A SequentialReader open on the bag at ``path`` (a directory or one .mcap file)."""
    reader = SequentialReader()
    reader.open(StorageOptions(str(path)))
    return reader


class SequentialReader:
    """rosbag2_py's SequentialReader over our bags; see the module doc for what it extends."""

    def __init__(self):
        self.path: Optional[Path] = None     #: set once open() has succeeded
        self.files: list[Path] = []
        self.problem = ''

    # -- rosbag2_py's API --------------------------------------------------------------------
    def open(self, storage_options: StorageOptions,  # noqa: A003 (rosbag2_py's name)
             converter_options: Optional[ConverterOptions] = None) -> None:
        """Open a bag directory (or one .mcap file) for reading from its first message."""
        self.path = None                     # not open until the bag's files are checked
        path = storage_options.check()
        (converter_options or ConverterOptions()).check()
        metadata, files = bag_paths(path)
        for f in files:
            check_mcap_file(f, complete=metadata is not None)
        self._metadata, self.files = metadata, files
        self.path = path
        self.problem = ''
        self._info: Optional[BagInfo] = None
        self._verified = False
        self._filter: Optional[set] = None
        self._scan: Optional[BagScan] = None
        self._stream: Optional[Iterator] = None
        self._next: Optional[tuple] = None
        self._schemas: dict[str, Schema] = {}
        self._decoders: dict[str, tuple] = {}

    def has_next(self) -> bool:
        """True while a message (that passes the filter) is left."""
        self._require_open()
        if self._next is None:
            if self._stream is None:
                self._scan = BagScan(self.path, self.files, strict=self.closed)
                self._stream = iter(self._scan)
            for record, channel, schema in self._stream:
                if channel is None or (self._filter is not None
                                       and channel.topic not in self._filter):
                    continue
                self._next = (channel.topic, record.data, record.log_time, schema)
                break
            else:
                self.problem = self._scan.problem(self.closed)
        return self._next is not None

    def read_next(self) -> tuple[str, bytes, int]:
        """The next message: (topic name, CDR bytes, log time in ns)."""
        if not self.has_next():
            raise BagError(f'{self.path}: no more messages')
        topic, data, timestamp, schema = self._next
        self._next = None
        self._schemas[topic] = schema
        return topic, data, timestamp

    def get_all_topics_and_types(self) -> list[TopicMetadata]:
        return [t.topic_metadata for t in self.get_metadata().topics_with_message_count]

    def get_metadata(self, verify: bool = False) -> BagInfo:
        """What the bag holds: from metadata.yaml when closed, else from reading it all.

        ``verify`` (extra): also check every chunk of a closed bag, so that ``damage`` lists
        what a reader would fail on (a bag not closed is always read whole).
        """
        self._require_open()
        if self._info is None:
            if self._metadata is None:
                self._info = self._scan_info()
            else:
                info = self._metadata
                info.bag_size = sum(f.stat().st_size for f in self.files)
                info.chunk_compression, info.chunks = _chunk_summary(self.files)
                self._info = info
        if verify and self.closed and not self._verified:
            scanned = self._scan_info()
            self._info.damage = scanned.damage
            self._info.problem = scanned.problem
            self._verified = True
        return self._info

    def set_filter(self, storage_filter: StorageFilter) -> None:
        """Only the given topics from here on (an empty list: every topic)."""
        self._require_open()
        self._filter = set(storage_filter.topics) or None
        if self._next is not None and self._filter is not None \
                and self._next[0] not in self._filter:
            self._next = None

    def reset_filter(self) -> None:
        self._filter = None

    def close(self) -> None:
        self._stream = None
        self._next = None

    # -- extras ------------------------------------------------------------------------------
    @property
    def closed(self) -> bool:
        """The writer closed the bag (metadata.yaml present)."""
        self._require_open()
        return self._metadata is not None

    def decode(self, topic: str, data: bytes):
        """The message object of ``data`` just read on ``topic``, from the bag's own schema."""
        self._require_open()
        schema = self._schemas.get(topic)
        if schema is None:
            raise BagError(f'{self.path}: topic {topic} has no schema; cannot decode')
        cached = self._decoders.get(topic)
        if cached is None or cached[0] is not schema:
            from mcap_ros2.decoder import DecoderFactory
            decoder = DecoderFactory().decoder_for(MESSAGE_ENCODING, schema)
            if decoder is None:
                raise BagError(f'{self.path}: cannot decode {schema.name} of {topic}')
            cached = self._decoders[topic] = (schema, decoder)
        return cached[1](data)

    # -- inside ------------------------------------------------------------------------------
    def _require_open(self) -> None:
        if self.path is None:
            raise BagError('the reader is not open')

    def _scan_info(self) -> BagInfo:
        """The bag's info computed by reading every readable record (damage skipped)."""
        scan = BagScan(self.path, self.files, strict=False)
        topics: dict[str, TopicInformation] = {}
        custom: dict[str, str] = {}
        distro = ''
        start = end = None
        count = 0
        for record, channel, schema in scan:
            if channel is not None:
                info = topics.get(channel.topic)
                if info is None:
                    info = topics[channel.topic] = TopicInformation(TopicMetadata(
                        channel.id, channel.topic, schema.name if schema else '',
                        channel.message_encoding,
                        parse_qos_profiles(channel.metadata.get('offered_qos_profiles', '')),
                        channel.metadata.get('topic_type_hash', '')))
                info.message_count += 1
                count += 1
                start = record.log_time if start is None else min(start, record.log_time)
                end = record.log_time if end is None else max(end, record.log_time)
            elif record.name == RUN_RECORD and RUN_INFO_KEY in record.metadata:
                custom[RUN_INFO_KEY] = record.metadata[RUN_INFO_KEY]
            elif record.name == ROSBAG2_RECORD:
                try:
                    meta = yaml.safe_load(record.metadata.get('serialized_metadata', '')) or {}
                except yaml.YAMLError:
                    meta = {}
                distro = str(meta.get('ros_distro', distro))
                for k, v in (meta.get('custom_data') or {}).items():
                    custom.setdefault(str(k), str(v))
        start = start or 0
        return BagInfo(
            path=self.path, relative_file_paths=[f.name for f in self.files],
            bag_size=sum(f.stat().st_size for f in self.files), start_ns=start,
            duration_ns=(end or start) - start, message_count=count,
            topics_with_message_count=list(topics.values()), storage_identifier=STORAGE_ID,
            custom_data=custom,
            ros_distro=distro or (self._metadata.ros_distro if self._metadata else ''),
            chunk_compression=','.join(sorted(scan.compression)), chunks=scan.chunks,
            closed=self.closed, problem=scan.problem(self.closed), damage=scan.damage)
