"""Writing a bag: :class:`SequentialWriter`, rosbag2_py's API over the ``mcap`` library.

A bag is a directory as ``ros2 bag record -s mcap`` (ROS 2 Jazzy) leaves it::

    <bag>/metadata.yaml        # rosbag2_bagfile_information, version 9; written on close
    <bag>/<bag name>_0.mcap    # MCAP, profile "ros2", zstd chunks

In the MCAP file: one ``ros2msg`` schema per type (``cr_bag.schema.message_definition``), one
channel per topic with ``offered_qos_profiles`` and ``topic_type_hash``, the CDR bytes as
received (log time = receive time, publish time = the publisher's), the record ``cr_run``
(the run info) first and the record ``rosbag2`` (the metadata as YAML) last.

Never overwrites a bag (:class:`~cr_bag.schema.BagExistsError`), but with ``append`` (extra)
continues one: the files already there are sealed if their writer died, this writer adds the
next file ``<bag name>_<n>.mcap``, and its ``metadata.yaml`` lists every file
(:mod:`cr_bag.segments`). :meth:`flush` ends the chunk in progress and hands it to the OS, so
a crash loses only that chunk. A write that fails
(a full disk: ENOSPC) loses nothing already written: the bytes go to the file through a sink
that keeps what the OS refused, the writer then frees the space it reserved at open
(:data:`RESERVE_EXTRA` plus one chunk) and closes the bag with what it holds, or, if even
that fails, cuts the file back to its last complete record (a bag readable up to its last
chunk). Either way the error (:class:`~cr_bag.schema.BagError`) names the cause in one line.
"""
from __future__ import annotations

import collections
import concurrent.futures
import contextlib
import os
from pathlib import Path
import struct
import time
from typing import Optional, Sequence
import zlib

from cr_bag import segments
from cr_bag.info import bag_files_in, BagInfo, metadata_yaml, TopicInformation, write_metadata_yaml
from cr_bag.schema import (BagError, BagExistsError, BagWriteError, ConverterOptions,
                           DEFAULT_CHUNK_SIZE, dump_yaml, full_type_name, message_definition,
                           MESSAGE_ENCODING, PROFILE, qos_profiles_yaml, RESERVE_FILE, ROS_DISTRO,
                           ROSBAG2_RECORD, RUN_INFO_KEY, RUN_RECORD, SCHEMA_ENCODING,
                           StorageOptions, TopicMetadata, type_description_hash)
import lz4.frame
from mcap.opcode import Opcode
from mcap.records import Chunk, ChunkIndex, MessageIndex
from mcap.writer import CompressionType, IndexType, Writer
import zstandard

#: Bytes kept free for closing the bag after a full disk, beyond one chunk: the summary (chunk
#: indexes, schemas), the last metadata record and metadata.yaml.
RESERVE_EXTRA = 1024 * 1024
COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
               '': CompressionType.NONE}


#: A Message record's opcode, length and fields before its data (the MCAP specification).
_MESSAGE = struct.Struct('<BQHIQQ')


class _McapWriter(Writer):
    """The ``mcap`` library's writer with a message path of one ``struct`` call.

    ``Writer.add_message`` builds a ``Message`` record object, writes its five fields one
    ``struct.pack`` and one seek at a time and keeps statistics: about 12 us a message, 20
    messages a lockstep step. :meth:`add_message` writes the same
    bytes into the chunk in progress (the message index, the chunk's and the file's
    statistics kept as the library keeps them).

    A full chunk (``chunk_size``, 1 MiB: about nine lockstep steps of two camera images) is
    compressed and its CRC computed by a thread of the writer's own (both release the GIL),
    not in the call that filled it: that took about 1 ms of the recording thread (5 ms under
    load), a stall of the realtime graph. The chunk's records are written to the file, in
    order, by the next call that finishes a chunk or by :meth:`flush`, :meth:`finish`,
    :meth:`add_metadata` and :meth:`add_attachment`, which wait for every chunk before them:
    the file's bytes and their order are the library's, and a crash loses at most the chunk
    being compressed besides the one in progress. Everything else -- indexes, the summary --
    is the library's. It reaches the library's private state (its name-mangled attributes,
    mcap 1.6 as pinned); ``test_bag.py`` checks that its files are byte for byte the
    library's own.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._compressor = concurrent.futures.ThreadPoolExecutor(1, 'mcap-chunk')
        self._chunks: collections.deque = collections.deque()   # compressing, in file order

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        builder = self._Writer__chunk_builder
        if builder is None:
            return super().add_message(channel_id, log_time, data, publish_time, sequence)
        stats = self._Writer__statistics
        if stats.message_count == 0 or log_time < stats.message_start_time:
            stats.message_start_time = log_time
        if log_time > stats.message_end_time:
            stats.message_end_time = log_time
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        if builder.num_messages == 0 or log_time < builder.message_start_time:
            builder.message_start_time = log_time
        if log_time > builder.message_end_time:
            builder.message_end_time = log_time
        index = builder.message_indices.get(channel_id)
        if index is None:
            index = builder.message_indices[channel_id] = MessageIndex(channel_id, [])
        out = builder.record_writer._buffer
        index.records.append((log_time, out.tell()))
        builder.num_messages += 1
        out.write(_MESSAGE.pack(Opcode.MESSAGE, 22 + len(data), channel_id, sequence, log_time,
                                publish_time))
        out.write(data)
        if out.tell() > self._Writer__chunk_size:
            self._Writer__finalize_chunk()

    def _Writer__finalize_chunk(self) -> None:   # noqa: N802 -- the library's own method
        """End the chunk in progress: compressed by the thread, written when done."""
        builder = self._Writer__chunk_builder
        if not builder or builder.num_messages == 0:
            return
        self._Writer__statistics.chunk_count += 1
        data = builder.end()
        indices, builder.message_indices = builder.message_indices, {}
        chunk = (self._compressor.submit(_compress, data, self._Writer__compression,
                                         self._Writer__enable_crcs),
                 len(data), builder.message_start_time, builder.message_end_time, indices)
        builder.reset()
        self._chunks.append(chunk)
        self._write_chunks(wait=False)

    def _write_chunks(self, wait: bool) -> None:
        """Write the compressed chunks, in order, while the next is done (``wait``: every
        one), as the library's ``__finalize_chunk`` writes a chunk and its message indexes.
        """
        while self._chunks and (wait or self._chunks[0][0].done()):
            done, size, start, end, indices = self._chunks.popleft()
            compression, compressed, crc = done.result()
            chunk = Chunk(compression=compression, data=compressed, message_start_time=start,
                          message_end_time=end, uncompressed_crc=crc, uncompressed_size=size)
            self._Writer__flush()
            stream, records = self._Writer__stream, self._Writer__record_builder
            chunk_start_offset = stream.tell()
            chunk.write(records)
            chunk_index = ChunkIndex(
                message_start_time=start, message_end_time=end,
                chunk_start_offset=chunk_start_offset, chunk_length=records.count,
                message_index_offsets={}, message_index_length=0, compression=compression,
                compressed_size=len(compressed), uncompressed_size=size)
            self._Writer__flush()
            message_index_start_offset = stream.tell()
            if self._Writer__index_types & IndexType.MESSAGE:
                for channel_id, index in indices.items():
                    chunk_index.message_index_offsets[channel_id] = (
                        message_index_start_offset + records.count)
                    index.write(records)
            chunk_index.message_index_length = records.count
            self._Writer__flush()
            self._Writer__chunk_indices.append(chunk_index)

    def _written(self) -> None:
        """Finish the chunk in progress and write every chunk (before the file's other
        records).
        """
        self._Writer__finalize_chunk()
        self._write_chunks(wait=True)

    def flush(self) -> None:
        self._written()
        super().flush()

    def finish(self) -> None:
        self._written()
        super().finish()
        self._compressor.shutdown()

    def add_metadata(self, name: str, data) -> None:
        self._written()
        super().add_metadata(name, data)

    def add_attachment(self, *args, **kwargs) -> None:
        self._written()
        super().add_attachment(*args, **kwargs)


def _compress(data: bytes, compression: CompressionType, crcs: bool) -> tuple:
    """A chunk's compression name, compressed bytes and CRC, as the mcap library makes them."""
    if compression == CompressionType.LZ4:
        return 'lz4', lz4.frame.compress(data), zlib.crc32(data) if crcs else 0
    if compression == CompressionType.ZSTD:
        return 'zstd', zstandard.compress(data), zlib.crc32(data) if crcs else 0
    return '', data, zlib.crc32(data) if crcs else 0


def default_bag_name(now: Optional[float] = None) -> str:
    """``rosbag2_YYYY_MM_DD-HH_MM_SS``, the name ``ros2 bag record`` picks."""
    return time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S', time.localtime(now))


class _Sink:
    """The MCAP writer's output file: what the OS refuses is kept, never half-dropped.

    The mcap Writer must never see a failed write (its indexes would no longer match the
    file), so :meth:`write` always succeeds: each call's bytes are one group, and the groups
    the OS refused wait in ``pending`` (``error`` says why) until :meth:`retry` writes them.
    ``complete`` is the end of the last group written whole, where :meth:`cut` ends the file
    when it cannot be finished.
    """

    def __init__(self, path: Path):
        self.path = path
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self.written = 0
        self.complete = 0
        self.pending: list[bytes] = []
        self.error: Optional[OSError] = None

    def write(self, data) -> int:
        if data:
            self.pending.append(bytes(data))
            if self.error is None:
                self._drain()
        return len(data)

    def _drain(self) -> None:
        while self.pending:
            group = memoryview(self.pending[0])
            done = 0
            try:
                while done < len(group):
                    done += os.write(self.fd, group[done:])
            except OSError as err:
                self.error = err
                self.pending[0] = bytes(group[done:])
                self.written += done
                return
            self.written += done
            self.pending.pop(0)
            self.complete = self.written

    def retry(self) -> bool:
        """Write what is pending; True when all of it went out."""
        self.error = None
        self._drain()
        return self.error is None

    def tell(self) -> int:
        return self.written + sum(len(group) for group in self.pending)

    def flush(self) -> None:
        """Nothing is buffered here: every group goes to the OS when it is written."""

    def cut(self) -> None:
        """End the file after its last group written whole; drop what is pending."""
        self.pending = []
        os.ftruncate(self.fd, self.complete)
        self.written = self.complete

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


class SequentialWriter:
    """rosbag2_py's SequentialWriter: open, create_topic, write, close (see the module doc).

    Extras: ``chunk_size`` (bytes of messages per chunk) and ``compression`` ('zstd', 'lz4'
    or ''), ``append`` (continue a bag that is there: module doc; ``previous`` is then the info
    of its earlier files and ``sealed`` the names of those this sealed), :meth:`flush`,
    ``message_count`` / ``bytes_written`` (of this writer's file), :meth:`close` returning the
    bag's :class:`~cr_bag.info.BagInfo`, and use as a context manager.
    """

    def __init__(self, chunk_size: int = DEFAULT_CHUNK_SIZE, compression: str = 'zstd',
                 prefixes: Optional[Sequence[str]] = None, append: bool = False):
        if compression not in COMPRESSION:
            raise BagError(f'compression must be zstd, lz4 or empty, got {compression!r}')
        self.chunk_size = int(chunk_size)
        self.compression = compression
        self.prefixes = prefixes
        self.append = bool(append)
        self.path: Optional[Path] = None     #: set once open() has succeeded
        self.previous: Optional[BagInfo] = None
        self.sealed: list[str] = []
        self.closed = True
        self.topics: dict[str, TopicInformation] = {}
        self.message_count = 0
        self.bytes_written = 0

    # -- rosbag2_py's API --------------------------------------------------------------------
    def open(self, storage_options: StorageOptions,  # noqa: A003 (rosbag2_py's name)
             converter_options: Optional[ConverterOptions] = None) -> None:
        """Create the bag directory's MCAP file; BagExistsError if it holds a bag already
        (unless ``append``: then the next file of that bag).
        """
        self.path = None                     # not open until its file is there
        path = storage_options.check()
        (converter_options or ConverterOptions()).check()
        if path.exists() and not path.is_dir():
            raise BagExistsError(f'{path} exists and is not a directory')
        existing = bag_files_in(path)
        if existing and not self.append:
            raise BagExistsError(f'{path} already holds a bag ({existing[0].name}); '
                                 f'refusing to overwrite it')
        self.previous, self.sealed = None, []
        if existing:
            try:
                self.previous, self.sealed = segments.continue_bag(path)
            except OSError as err:
                raise BagWriteError(f'cannot continue the bag in {path}: {err.strerror}',
                                    err.strerror) from None
        self.custom_data = {str(k): str(v) for k, v in storage_options.custom_data.items()}
        self.ros_distro = os.environ.get('ROS_DISTRO') or ROS_DISTRO
        index = 0 if self.previous is None else segments.next_file_index(self.previous)
        self.file_name = f'{path.name}_{index}.mcap'
        self.topics: dict[str, TopicInformation] = {}
        self.definitions: dict[str, str] = {}
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self.message_count = 0
        self.bytes_written = 0
        self.start_time: Optional[int] = None
        self.end_time: Optional[int] = None
        self._reserve = path / RESERVE_FILE
        try:
            path.mkdir(parents=True, exist_ok=True)
            with open(self._reserve, 'wb') as f:
                os.posix_fallocate(f.fileno(), 0, self.chunk_size + RESERVE_EXTRA)
            self._sink = _Sink(path / self.file_name)
        except OSError as err:
            with contextlib.suppress(OSError):   # e.g. ENOTDIR: no directory to clean up
                self._reserve.unlink(missing_ok=True)
            raise BagWriteError(f'cannot create a bag in {path}: {err.strerror}',
                                err.strerror) from None
        self.path = path
        self.closed = False
        self._mcap = _McapWriter(self._sink, chunk_size=self.chunk_size,
                                 compression=COMPRESSION[self.compression])
        self._mcap.start(profile=PROFILE, library='cr_bag (python mcap)')
        if RUN_INFO_KEY in self.custom_data:
            self._mcap.add_metadata(RUN_RECORD, {RUN_INFO_KEY: self.custom_data[RUN_INFO_KEY]})
        self._mcap.flush()
        self._check()

    def create_topic(self, topic_metadata: TopicMetadata,
                     definition: Optional[str] = None) -> None:
        """Declare a topic before writing its messages; its schema comes from the .msg files.

        BagError when the type's definition cannot be found. ``definition`` (extra): the
        schema text to store instead, with the hash of ``topic_metadata`` as it is (a copy of
        a recorded topic); ``''`` records a topic whose readers then cannot decode it.
        """
        self._require_open()
        name = topic_metadata.name
        full_type = full_type_name(topic_metadata.type)
        if name in self.topics:
            if self.topics[name].topic_metadata.type != full_type:
                raise BagError(f'topic {name} already recorded as '
                               f'{self.topics[name].topic_metadata.type}')
            return
        if topic_metadata.serialization_format not in ('', MESSAGE_ENCODING):
            raise BagError(f'topic {name}: serialization format '
                           f'{topic_metadata.serialization_format!r} is not supported '
                           f'(only {MESSAGE_ENCODING})')
        if full_type not in self._schemas:
            text = message_definition(full_type, self.prefixes) if definition is None \
                else definition
            self.definitions[full_type] = text
            self._schemas[full_type] = self._mcap.register_schema(
                full_type, SCHEMA_ENCODING if text else '', text.encode())
        type_hash = topic_metadata.type_description_hash
        if definition is None and not type_hash:
            type_hash = type_description_hash(full_type, self.prefixes)
        qos = [dict(p) for p in topic_metadata.offered_qos_profiles]
        self._channels[name] = self._mcap.register_channel(
            name, MESSAGE_ENCODING, self._schemas[full_type],
            {'offered_qos_profiles': qos_profiles_yaml(qos), 'topic_type_hash': type_hash})
        self.topics[name] = TopicInformation(TopicMetadata(
            self._channels[name], name, full_type, MESSAGE_ENCODING, qos, type_hash))
        self._check()

    def write(self, topic_name: str, data: bytes, timestamp: int,
              send_timestamp: Optional[int] = None, sequence_number: int = 0) -> None:
        """Append one message (CDR bytes) of a created topic at log time ``timestamp`` (ns).

        ``send_timestamp`` (the publish time; default ``timestamp``) and ``sequence_number``
        as in rosbag2_py's later releases.
        """
        self._require_open()
        channel = self._channels.get(topic_name)
        if channel is None:
            raise BagError(f'topic {topic_name} was not created with create_topic')
        timestamp = int(timestamp)
        self._mcap.add_message(channel, log_time=timestamp,
                               data=data if data.__class__ is bytes else bytes(data),
                               publish_time=timestamp if send_timestamp is None
                               else int(send_timestamp), sequence=int(sequence_number))
        self.topics[topic_name].message_count += 1
        self.message_count += 1
        self.bytes_written += len(data)
        self.start_time = timestamp if self.start_time is None else min(self.start_time,
                                                                        timestamp)
        self.end_time = timestamp if self.end_time is None else max(self.end_time, timestamp)
        self._check()

    def close(self) -> Optional[BagInfo]:
        """Write the summary and metadata.yaml; the bag is then complete. Idempotent.

        Returns the bag's info (extra); BagError if the OS refuses the last writes (the file is
        then cut after its last complete record: readable up to its last chunk).
        """
        if self.closed:
            return None
        error = self._finish()
        if error is not None:
            raise BagWriteError(f'{error.strerror}: cannot close {self.path}; it is readable '
                                f'up to its last complete chunk (`cr_bag reindex` rebuilds it)',
                                error.strerror)
        return self.info()

    # -- extras ------------------------------------------------------------------------------
    def flush(self) -> None:
        """End the chunk in progress and pass everything written so far to the OS."""
        if not self.closed:
            self._mcap.flush()
            self._check()

    def info(self) -> BagInfo:
        """What the bag holds so far (what metadata.yaml says once closed): with ``append``,
        its earlier files too.
        """
        if self.path is None:
            raise BagError('the writer is not open')
        start = self.start_time or 0
        own = BagInfo(
            path=self.path, relative_file_paths=[self.file_name],
            bag_size=self._sink.written, start_ns=start,
            duration_ns=(self.end_time or start) - start, message_count=self.message_count,
            topics_with_message_count=list(self.topics.values()),
            custom_data=dict(self.custom_data), ros_distro=self.ros_distro,
            chunk_compression=self.compression, closed=self.closed)
        return own if self.previous is None else segments.merge(self.previous, own)

    def __enter__(self) -> 'SequentialWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- inside ------------------------------------------------------------------------------
    def _require_open(self) -> None:
        if self.closed:
            raise BagError('the writer is not open' if self.path is None
                           else f'{self.path} is closed')

    def _room(self) -> bool:
        """After the OS refused a write: free the space reserved at open, write what waits."""
        self._reserve.unlink(missing_ok=True)
        return self._sink.retry()

    def _finish(self) -> Optional[OSError]:
        """Last chunk, the ``rosbag2`` record, summary, footer, then metadata.yaml.

        Returns the OS error that stopped it, if any; the file then ends after its last
        complete record.
        """
        self._mcap.flush()      # the last chunk first: the metadata record follows the data
        self._mcap.add_metadata(ROSBAG2_RECORD, {
            'serialized_metadata': dump_yaml(metadata_yaml(self.info()))})
        self._mcap.finish()
        error = self._sink.error
        if error is not None and self._room():
            error = None
        if error is not None:
            self._sink.cut()
        self._sink.close()
        self.closed = True
        self._reserve.unlink(missing_ok=True)
        if error is None:
            try:
                write_metadata_yaml(self.info())
            except OSError as err:
                error = err
        return error

    def _check(self) -> None:
        """After every MCAP operation: if the OS refused a write, close the bag and raise."""
        error = self._sink.error
        if error is None:
            return
        if self._room():        # the reserve made room for what was refused: close now
            failed = self._finish()
        else:
            self._sink.cut()
            self._sink.close()
            self.closed = True
            failed = error
        state = (f'closed with its {self.message_count} messages' if failed is None else
                 'readable up to its last complete chunk (`cr_bag reindex` rebuilds it once '
                 'there is room)')
        raise BagWriteError(f'{error.strerror}: writing {self._sink.path}; the bag is {state}',
                            error.strerror)
