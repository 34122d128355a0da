"""rosbag2-compatible MCAP bags, free of ROS: write, read, inspect and rebuild them.

A *bag* is a directory as ``ros2 bag record -s mcap`` (ROS 2 Jazzy) leaves it::

    bags/<run-id>/
        metadata.yaml          # rosbag2_bagfile_information, version 9; written on close
        <run-id>_0.mcap        # MCAP, profile "ros2"

Inside the MCAP file, as rosbag2_storage_mcap writes it:

* one schema per message type, encoding ``ros2msg``, named ``pkg/msg/Type``; its text is the
  type's ``.msg`` followed, for every dependency (depth first, sorted, each once), by a line of
  80 ``=``, a line ``MSG: pkg/Type`` and that type's ``.msg`` (:func:`message_definition`);
* one channel per topic, message encoding ``cdr``, with channel metadata
  ``offered_qos_profiles`` (a YAML sequence of QoS maps, policy names as strings: metadata
  version 9) and ``topic_type_hash`` (``RIHS01_...``, from ``share/<pkg>/msg/<Type>.json``);
* messages: CDR bytes exactly as received; log time = receive time, publish time = the
  publisher's source time (see the recorder for sim time), in zstd-compressed chunks;
* a metadata record ``rosbag2`` with ``serialized_metadata`` (the bag's metadata as YAML, so
  the MCAP storage plugin knows the metadata version when it decodes the QoS strings), and
  this project's record ``cr_run`` with ``run_info`` (the run's parameters and seed as JSON).

A bag whose writer died (SIGKILL) has no summary and no ``metadata.yaml``: :class:`BagReader`
reads it up to its last complete chunk, and :func:`reindex` rebuilds a proper file and
``metadata.yaml`` from everything readable. A closed bag whose file is damaged is an error.

No rclpy here; the recorder and replay nodes and the ``cr_bag`` tool are thin shells on this.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import struct
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Iterable, Iterator, Mapping, Optional, Sequence

import yaml
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

METADATA_FILE = 'metadata.yaml'
METADATA_VERSION = 9          #: rosbag2_storage BagMetadata version written by Jazzy
STORAGE_ID = 'mcap'
PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
ROS_DISTRO = 'jazzy'
RUN_RECORD = 'cr_run'          #: MCAP metadata record holding the run's parameters
RUN_INFO_KEY = 'run_info'      #: its key, and the key in metadata.yaml custom_data
DEFAULT_CHUNK_SIZE = 1024 * 1024
SEPARATOR = '=' * 80
MCAP_MAGIC = b'\x89MCAP0\r\n'
#: RMW_DURATION_INFINITE as rosbag2 writes it
INFINITE = {'sec': 9223372036, 'nsec': 854775807}

PRIMITIVE_TYPES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'))
_TYPE_NAME = re.compile(r'^([A-Za-z][A-Za-z0-9_]*)/(?:(msg|srv|action)/)?([A-Za-z][A-Za-z0-9_]*)$')


class BagError(Exception):
    """A bag that cannot be written or read; the message is one line for the user."""


class BagExistsError(BagError):
    """The output directory already holds a bag: bags are never overwritten."""


# -- message definitions -----------------------------------------------------------------
def _prefixes(prefixes: Optional[Sequence[str]]) -> list[str]:
    if prefixes is None:
        prefixes = os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
    return [p for p in prefixes if p]


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``'pkg/msg/Type'`` or ``'pkg/Type'`` -> ``('pkg', 'msg', 'Type')``."""
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise BagError(f'not a ROS 2 type name: {type_name!r}')
    return match.group(1), match.group(2) or 'msg', match.group(3)


def _interface_file(type_name: str, suffix: str, prefixes: Optional[Sequence[str]]) -> Path:
    pkg, ns, name = split_type_name(type_name)
    for prefix in _prefixes(prefixes):
        candidate = Path(prefix) / 'share' / pkg / ns / (name + suffix)
        if candidate.is_file():
            return candidate
    raise BagError(f'no {ns}/{name}{suffix} of package {pkg!r} under AMENT_PREFIX_PATH')


def msg_dependencies(text: str, package: str) -> list[str]:
    """The non-primitive field types of a .msg text as ``pkg/Type``, sorted, each once."""
    deps = set()
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        token = line.split()[0]
        token = re.split(r'[\[<]', token, maxsplit=1)[0]  # strip array and bound suffixes
        if token in PRIMITIVE_TYPES:
            continue
        if '/' in token:
            pkg, _, name = split_type_name(token)
            deps.add(f'{pkg}/{name}')
        else:
            deps.add(f'{package}/{token}')
    return sorted(deps)


def message_definition(type_name: str, prefixes: Optional[Sequence[str]] = None) -> str:
    """The ``ros2msg`` schema text of a message type, as rosbag2_storage_mcap builds it."""
    seen: set[str] = set()

    def text_of(name: str) -> str:
        pkg, _, _ = split_type_name(name)
        text = _interface_file(name, '.msg', prefixes).read_text()
        for dep in msg_dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                text += f'\n{SEPARATOR}\nMSG: {dep}\n' + text_of(dep)
        return text

    return text_of(type_name)


def type_description_hash(type_name: str, prefixes: Optional[Sequence[str]] = None) -> str:
    """The type's ``RIHS01_...`` hash from its generated ``.json``; '' when there is none."""
    try:
        path = _interface_file(type_name, '.json', prefixes)
        pkg, ns, name = split_type_name(type_name)
        for entry in json.loads(path.read_text()).get('type_hashes', []):
            if entry.get('type_name') == f'{pkg}/{ns}/{name}':
                return str(entry.get('hash_string', ''))
    except (BagError, OSError, ValueError):
        pass
    return ''


def header_first(definition: str) -> bool:
    """True when the first field of a schema text is a std_msgs/Header or a Time stamp.

    The CDR bytes of such a message then hold its stamp (int32 sec, uint32 nanosec) right
    after the 4-byte encapsulation header: :func:`cdr_stamp` reads it without decoding.
    """
    for line in definition.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        if line.startswith(SEPARATOR[:3]):
            return False
        parts = line.split()
        if len(parts) >= 2 and '=' not in line:
            return parts[0] in ('std_msgs/Header', 'std_msgs/msg/Header',
                                'builtin_interfaces/Time', 'builtin_interfaces/msg/Time')
    return False


def cdr_stamp(data: bytes) -> int:
    """The stamp in ns of a CDR message whose first field is a Header or a Time."""
    order = '<' if data[1] & 1 else '>'
    sec, nsec = struct.unpack_from(order + 'iI', data, 4)
    return sec * 1_000_000_000 + nsec


# -- QoS ---------------------------------------------------------------------------------
def qos_profile(reliability: str = 'reliable', durability: str = 'volatile',
                history: str = 'keep_last', depth: int = 10,
                deadline: Mapping = INFINITE, lifespan: Mapping = INFINITE,
                liveliness: str = 'automatic', liveliness_lease_duration: Mapping = INFINITE,
                avoid_ros_namespace_conventions: bool = False) -> dict:
    """One offered QoS profile as rosbag2 (metadata version 9) writes it."""
    return {'history': history, 'depth': int(depth), 'reliability': reliability,
            'durability': durability, 'deadline': dict(deadline), 'lifespan': dict(lifespan),
            'liveliness': liveliness, 'liveliness_lease_duration': dict(liveliness_lease_duration),
            'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions)}


def duration_dict(nanoseconds: int) -> dict:
    """A duration in ns as rosbag2's ``{sec, nsec}``."""
    return {'sec': int(nanoseconds) // 1_000_000_000, 'nsec': int(nanoseconds) % 1_000_000_000}


class _Dumper(yaml.SafeDumper):
    """Block style with sequences indented under their key, as yaml-cpp writes them."""

    def increase_indent(self, flow=False, indentless=False):
        return super().increase_indent(flow, False)


def _dump(data) -> str:
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, default_flow_style=False,
                     allow_unicode=True, width=100000)


def qos_profiles_yaml(profiles: Sequence[Mapping]) -> str:
    """The ``offered_qos_profiles`` channel metadata string: a YAML sequence of profiles."""
    return _dump([dict(p) for p in profiles]) if profiles else ''


def parse_qos_profiles(text: str) -> list[dict]:
    return list(yaml.safe_load(text) or []) if text else []


# -- what a bag holds --------------------------------------------------------------------
@dataclass
class TopicInfo:
    name: str
    type: str
    serialization_format: str = MESSAGE_ENCODING
    offered_qos_profiles: list = field(default_factory=list)
    type_description_hash: str = ''
    message_count: int = 0


@dataclass
class BagInfo:
    """What ``ros2 bag info`` shows, and whether the bag was closed properly."""

    path: Path
    files: list[str]
    size: int                       #: bytes of the bag's files
    storage_identifier: str
    ros_distro: str
    starting_time: int              #: ns, log time of the first message
    duration: int                   #: ns, last minus first log time
    message_count: int
    topics: list[TopicInfo]
    compression_format: str = ''
    compression_mode: str = ''
    custom_data: dict = field(default_factory=dict)
    chunk_compression: str = ''     #: MCAP chunk compression ('zstd', '' = none)
    chunks: int = 0
    closed: bool = True             #: metadata.yaml present (the writer closed the bag)
    problem: str = ''               #: why the readable part ends early, if it does

    @property
    def end_time(self) -> int:
        return self.starting_time + self.duration

    @property
    def run_info(self) -> dict:
        return _json_or_empty(self.custom_data.get(RUN_INFO_KEY, ''))


def _json_or_empty(text: str) -> dict:
    try:
        value = json.loads(text) if text else {}
    except ValueError:
        return {'unparsed': text}
    return value if isinstance(value, dict) else {'value': value}


def _metadata_dict(file_name: str, topics: Iterable[TopicInfo], start: int, end: int,
                   count: int, custom_data: Mapping[str, str], distro: str) -> dict:
    duration = {'nanoseconds': max(0, end - start)}
    starting = {'nanoseconds_since_epoch': start}
    return {
        'version': METADATA_VERSION,
        'storage_identifier': STORAGE_ID,
        'duration': duration,
        'starting_time': starting,
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': t.name, 'type': t.type,
                                'serialization_format': t.serialization_format,
                                'offered_qos_profiles': list(t.offered_qos_profiles),
                                'type_description_hash': t.type_description_hash},
             'message_count': t.message_count} for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{'path': file_name, 'starting_time': dict(starting),
                   'duration': dict(duration), 'message_count': count}],
        'custom_data': {str(k): str(v) for k, v in custom_data.items()},
        'ros_distro': distro,
    }


def bag_files_in(path: Path) -> list[Path]:
    """The bag files a directory holds (metadata.yaml and .mcap files)."""
    if not path.is_dir():
        return []
    return sorted(p for p in path.iterdir()
                  if p.name == METADATA_FILE or p.suffix == '.mcap')


# -- writing -----------------------------------------------------------------------------
class BagWriter:
    """Writes one bag directory: ``<dir>/<dir name>_0.mcap`` and, on close, ``metadata.yaml``.

    Refuses (:class:`BagExistsError`) when the directory already holds a bag file; an empty
    existing directory is fine. With ``append``, a bag there is continued instead: its
    unfinished files are sealed and this writer adds the next file ``<dir name>_<n>.mcap``;
    ``metadata.yaml`` then lists every file (:mod:`cr_bag.segments`). Messages are CDR bytes;
    times are ns since the epoch (or of sim time). :meth:`flush` ends the current chunk and
    hands it to the OS, so a crash loses only the chunk in progress.
    """

    def __init__(self, path: str | os.PathLike, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 compression: str = 'zstd', run_info: Optional[Mapping] = None,
                 custom_data: Optional[Mapping[str, str]] = None,
                 ros_distro: Optional[str] = None, prefixes: Optional[Sequence[str]] = None,
                 append: bool = False):
        self.path = Path(path)
        existing = bag_files_in(self.path)
        if existing and not append:
            raise BagExistsError(f'{self.path} already holds a bag ({existing[0].name}); '
                                 f'refusing to overwrite it')
        #: the earlier files of a continued bag (cr_bag.segments.Continuation), else None
        self.previous = None
        if existing:
            from cr_bag.segments import Continuation
            self.previous = Continuation.of(self.path)
        if self.path.exists() and not self.path.is_dir():
            raise BagExistsError(f'{self.path} exists and is not a directory')
        if compression not in ('zstd', 'lz4', ''):
            raise BagError(f'compression must be zstd, lz4 or empty, got {compression!r}')
        self.path.mkdir(parents=True, exist_ok=True)
        from cr_bag.segments import free_reserve, make_reserve
        self._free_reserve = free_reserve
        make_reserve(self.path)    # room to close the bag, should the disk run full
        index = self.previous.next_index if self.previous is not None else 0
        self.file_name = f'{self.path.name}_{index}.mcap'
        self.prefixes = prefixes
        self.ros_distro = ros_distro or os.environ.get('ROS_DISTRO') or ROS_DISTRO
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        if run_info is not None:
            self.custom_data[RUN_INFO_KEY] = json.dumps(run_info, sort_keys=True)
        self.topics: dict[str, TopicInfo] = {}
        self.definitions: dict[str, str] = {}
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self.message_count = 0
        self.bytes_written = 0
        self.start_time: Optional[int] = None
        self.end_time: Optional[int] = None
        self.closed = False
        self._file = open(self.path / self.file_name, 'xb')
        self._mcap = Writer(self._file, chunk_size=int(chunk_size), compression={
            'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
            '': CompressionType.NONE}[compression])
        self._mcap.start(profile=PROFILE, library='cr_bag.bag (python mcap)')
        if RUN_INFO_KEY in self.custom_data:
            self._mcap.add_metadata(RUN_RECORD, {RUN_INFO_KEY: self.custom_data[RUN_INFO_KEY]})
        self._mcap.flush()

    def add_topic(self, name: str, type_name: str, qos_profiles: Sequence[Mapping] = (),
                  definition: Optional[str] = None, type_hash: Optional[str] = None) -> None:
        """Declare a topic before writing its messages; the schema comes from the .msg files.

        Raises :class:`BagError` when the type's definition cannot be found; pass
        ``definition=''`` to record such a topic anyway (readers then cannot decode it).
        """
        if name in self.topics:
            if self.topics[name].type != type_name:
                raise BagError(f'topic {name} already recorded as {self.topics[name].type}')
            return
        pkg, ns, short = split_type_name(type_name)
        full_type = f'{pkg}/{ns}/{short}'
        if full_type not in self._schemas:
            text = message_definition(full_type, self.prefixes) if definition is None \
                else definition
            self.definitions[full_type] = text
            self._schemas[full_type] = self._mcap.register_schema(
                full_type, SCHEMA_ENCODING if text else '', text.encode())
        if type_hash is None:
            type_hash = type_description_hash(full_type, self.prefixes)
        info = TopicInfo(name, full_type, MESSAGE_ENCODING, [dict(p) for p in qos_profiles],
                         type_hash)
        self._channels[name] = self._mcap.register_channel(
            name, MESSAGE_ENCODING, self._schemas[full_type],
            {'offered_qos_profiles': qos_profiles_yaml(info.offered_qos_profiles),
             'topic_type_hash': type_hash})
        self.topics[name] = info

    def write(self, topic: str, data: bytes, log_time: int,
              publish_time: Optional[int] = None, sequence: int = 0) -> None:
        """Append one message (CDR bytes) of a declared topic."""
        channel = self._channels.get(topic)
        if channel is None:
            raise BagError(f'topic {topic} was not declared with add_topic')
        log_time = int(log_time)
        self._mcap.add_message(channel, log_time=log_time, data=bytes(data),
                               publish_time=log_time if publish_time is None
                               else int(publish_time), sequence=int(sequence))
        self.topics[topic].message_count += 1
        self.message_count += 1
        self.bytes_written += len(data)
        self.start_time = log_time if self.start_time is None else min(self.start_time, log_time)
        self.end_time = log_time if self.end_time is None else max(self.end_time, log_time)

    def flush(self) -> None:
        """End the chunk in progress and pass everything written so far to the OS."""
        if not self.closed:
            self._mcap.flush()

    def metadata(self) -> dict:
        """The bag's metadata as rosbag2 writes it (the body of metadata.yaml)."""
        start = self.start_time or 0
        meta = _metadata_dict(self.file_name, self.topics.values(), start,
                              self.end_time or start, self.message_count, self.custom_data,
                              self.ros_distro)
        return meta if self.previous is None else self.previous.merge(meta)

    def close(self) -> dict:
        """Write the summary and metadata.yaml; the bag is then complete. Idempotent."""
        if self.closed:
            return self.metadata()
        self._free_reserve(self.path)
        meta = self.metadata()
        self._mcap.flush()  # the last chunk first: the metadata record follows the data
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': _dump(meta)})
        self._mcap.finish()
        self._file.close()
        self.closed = True
        tmp = self.path / (METADATA_FILE + '.tmp')
        tmp.write_text(_dump({'rosbag2_bagfile_information': meta}))
        os.replace(tmp, self.path / METADATA_FILE)
        return meta

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# -- reading -----------------------------------------------------------------------------
@dataclass
class BagMessage:
    topic: str
    type: str
    log_time: int
    publish_time: int
    data: bytes
    schema: Optional[Schema] = field(default=None, repr=False)


class BagReader:
    """Reads a bag: a bag directory, or one ``.mcap`` file.

    A directory with ``metadata.yaml`` is a closed bag; its files must be complete MCAP files
    (else :class:`BagError`). A directory with ``.mcap`` files but no ``metadata.yaml`` is a
    bag whose writer died: it is read up to the last complete chunk (:attr:`problem` says
    where it ends) -- :func:`reindex` turns it into a closed bag.
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.metadata: Optional[dict] = None
        self.problem = ''
        if self.path.is_file():
            self.files = [self.path]
        elif self.path.is_dir():
            meta_path = self.path / METADATA_FILE
            if meta_path.is_file():
                self.metadata = _read_metadata_yaml(meta_path)
                self.files = [self.path / p for p in self.metadata['relative_file_paths']]
                for f in self.files:
                    if not f.is_file():
                        raise BagError(f'{self.path}: {METADATA_FILE} names {f.name}, '
                                       f'which does not exist')
            else:
                self.files = sorted(self.path.glob('*.mcap'))
                if not self.files:
                    raise BagError(f'{self.path} is not a bag: no {METADATA_FILE} and no '
                                   f'.mcap file in it')
        else:
            raise BagError(f'no bag at {self.path}: no such file or directory')
        for f in self.files:
            _check_mcap_file(f, complete=self.closed)

    @property
    def closed(self) -> bool:
        return self.metadata is not None

    # -- records ---------------------------------------------------------------------------
    def _records(self) -> Iterator[tuple[object, dict, dict]]:
        """(record, schemas by id, channels by id) for every readable record, in file order."""
        self.problem = ''
        for f in self.files:
            schemas: dict[int, Schema] = {}
            channels: dict[int, Channel] = {}
            with open(f, 'rb') as stream:
                records = StreamReader(stream, validate_crcs=True).records
                while True:
                    try:
                        record = next(records)
                    except StopIteration:
                        break
                    except Exception as err:  # McapError, struct.error, ZstdError, CRC...
                        where = f'{f.name} at byte {stream.tell()}'
                        if self.closed:
                            raise BagError(f'{self.path}: {where} is truncated or corrupt '
                                           f'({type(err).__name__}: {err}); cr_bag reindex '
                                           f'recovers its complete chunks') from None
                        self.problem = (f'{where}: the bag was not closed; read up to its '
                                        f'last complete chunk')
                        break
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        channels[record.id] = record
                    yield record, schemas, channels
                    if isinstance(record, Footer):
                        break

    def messages(self, topics: Optional[Iterable[str]] = None) -> Iterator[BagMessage]:
        """Every readable message (of ``topics``, if given) in file order."""
        wanted = None if topics is None else set(topics)
        for record, schemas, channels in self._records():
            if not isinstance(record, Message):
                continue
            channel = channels.get(record.channel_id)
            if channel is None or (wanted is not None and channel.topic not in wanted):
                continue
            schema = schemas.get(channel.schema_id)
            yield BagMessage(channel.topic, schema.name if schema else '', record.log_time,
                             record.publish_time, record.data, schema)

    def decoded(self, topics: Optional[Iterable[str]] = None
                ) -> Iterator[tuple[BagMessage, object]]:
        """(message, decoded object) pairs, decoded with the bag's own schemas (mcap_ros2)."""
        from mcap_ros2.decoder import DecoderFactory
        factory = DecoderFactory()
        decoders: dict[int, object] = {}
        for msg in self.messages(topics):
            if msg.schema is None:
                raise BagError(f'{self.path}: topic {msg.topic} has no schema; cannot decode')
            decoder = decoders.get(msg.schema.id)
            if decoder is None:
                decoder = factory.decoder_for(MESSAGE_ENCODING, msg.schema)
                if decoder is None:
                    raise BagError(f'{self.path}: cannot decode {msg.type} of {msg.topic}')
                decoders[msg.schema.id] = decoder
            yield msg, decoder(msg.data)

    def run_info(self) -> dict:
        """The run's parameters recorded in the ``cr_run`` metadata record ({} if none)."""
        if self.metadata is not None:
            return _json_or_empty(str(self.metadata.get('custom_data', {}).get(RUN_INFO_KEY, '')))
        for record, _, _ in self._records():
            if isinstance(record, Metadata) and record.name == RUN_RECORD:
                return _json_or_empty(record.metadata.get(RUN_INFO_KEY, ''))
            if isinstance(record, Message):
                break
        return {}

    def topics(self) -> dict[str, TopicInfo]:
        """Topics with types, QoS and message counts."""
        return {t.name: t for t in self.info().topics}

    # -- info ------------------------------------------------------------------------------
    def info(self) -> BagInfo:
        """What the bag holds: from metadata.yaml when closed, else from reading it all."""
        size = sum(f.stat().st_size for f in self.files)
        if self.metadata is not None:
            return self._info_from_metadata(size)
        return self.scan_info()

    def _info_from_metadata(self, size: int) -> BagInfo:
        m = self.metadata
        topics = []
        for entry in m.get('topics_with_message_count') or []:
            tm = entry['topic_metadata']
            qos = tm.get('offered_qos_profiles') or []
            if isinstance(qos, str):  # metadata version < 9
                qos = parse_qos_profiles(qos)
            topics.append(TopicInfo(tm['name'], tm['type'], tm.get('serialization_format', ''),
                                    qos, tm.get('type_description_hash', ''),
                                    int(entry.get('message_count', 0))))
        compression, chunks = _chunk_summary(self.files)
        return BagInfo(
            path=self.path, files=[f.name for f in self.files], size=size,
            storage_identifier=m.get('storage_identifier', ''),
            ros_distro=m.get('ros_distro', ''),
            starting_time=int(m['starting_time']['nanoseconds_since_epoch']),
            duration=int(m['duration']['nanoseconds']), message_count=int(m['message_count']),
            topics=topics, compression_format=m.get('compression_format', ''),
            compression_mode=m.get('compression_mode', ''),
            custom_data={str(k): str(v) for k, v in (m.get('custom_data') or {}).items()},
            chunk_compression=compression, chunks=chunks, closed=True)

    def scan_info(self) -> BagInfo:
        """The bag's info computed by reading every readable record."""
        topics: dict[str, TopicInfo] = {}
        by_channel: dict[int, TopicInfo] = {}
        custom: dict[str, str] = {}
        distro = ''
        start = end = None
        count = 0
        for record, schemas, channels in self._records():
            if isinstance(record, Channel):
                schema = schemas.get(record.schema_id)
                if record.topic not in topics:
                    topics[record.topic] = TopicInfo(
                        record.topic, schema.name if schema else '', record.message_encoding,
                        parse_qos_profiles(record.metadata.get('offered_qos_profiles', '')),
                        record.metadata.get('topic_type_hash', ''))
                by_channel[record.id] = topics[record.topic]
            elif isinstance(record, Message):
                info = by_channel.get(record.channel_id)
                if info is None:
                    continue
                info.message_count += 1
                count += 1
                start = record.log_time if start is None else min(start, record.log_time)
                end = record.log_time if end is None else max(end, record.log_time)
            elif isinstance(record, Metadata):
                if record.name == RUN_RECORD and RUN_INFO_KEY in record.metadata:
                    custom[RUN_INFO_KEY] = record.metadata[RUN_INFO_KEY]
                elif record.name == 'rosbag2':
                    meta = yaml.safe_load(record.metadata.get('serialized_metadata', '')) or {}
                    distro = str(meta.get('ros_distro', distro))
                    for k, v in (meta.get('custom_data') or {}).items():
                        custom.setdefault(str(k), str(v))
        problem = self.problem
        compression, chunks = (_chunk_summary(self.files) if self.closed
                               else _chunk_scan(self.files))
        start = start or 0
        return BagInfo(
            path=self.path, files=[f.name for f in self.files],
            size=sum(f.stat().st_size for f in self.files), storage_identifier=STORAGE_ID,
            ros_distro=distro or (self.metadata or {}).get('ros_distro', ''),
            starting_time=start, duration=(end or start) - start, message_count=count,
            topics=list(topics.values()), custom_data=custom, chunk_compression=compression,
            chunks=chunks, closed=self.closed, problem=problem)


def _read_metadata_yaml(path: Path) -> dict:
    try:
        data = yaml.safe_load(path.read_text())
        meta = data['rosbag2_bagfile_information']
        meta['relative_file_paths'] = list(meta['relative_file_paths'])
        int(meta['starting_time']['nanoseconds_since_epoch'])
        int(meta['duration']['nanoseconds'])
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError) as err:
        raise BagError(f'{path} is not a rosbag2 metadata file ({type(err).__name__}: {err})') \
            from None
    if meta.get('storage_identifier') != STORAGE_ID:
        raise BagError(f'{path.parent}: storage {meta.get("storage_identifier")!r} is not '
                       f'supported (only {STORAGE_ID})')
    return meta


def _check_mcap_file(path: Path, complete: bool) -> None:
    """Raise BagError unless ``path`` starts (and, if ``complete``, ends) like an MCAP file."""
    try:
        size = path.stat().st_size
        with open(path, 'rb') as f:
            head = f.read(len(MCAP_MAGIC))
            if head != MCAP_MAGIC:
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
    from mcap.reader import make_reader
    kinds, chunks = set(), 0
    for f in files:
        try:
            with open(f, 'rb') as stream:
                summary = make_reader(stream).get_summary()
        except Exception as err:  # a damaged summary: the file is corrupt
            raise BagError(f'{f} has a damaged summary ({type(err).__name__}: {err}); '
                           f'cr_bag reindex {f.parent} rebuilds it') from None
        if summary is None:
            continue
        chunks += len(summary.chunk_indexes)
        kinds.update(c.compression for c in summary.chunk_indexes)
    return ','.join(sorted(kinds)), chunks


def _chunk_scan(files: Sequence[Path]) -> tuple[str, int]:
    """Chunk compression and count of (possibly unfinished) files, without decompressing."""
    from mcap.records import Chunk
    kinds, chunks = set(), 0
    for f in files:
        with open(f, 'rb') as stream:
            try:
                for record in StreamReader(stream, emit_chunks=True).records:
                    if isinstance(record, Chunk):
                        chunks += 1
                        kinds.add(record.compression)
            except Exception:
                pass
    return ','.join(sorted(kinds)), chunks


# -- repair ------------------------------------------------------------------------------
def reindex(path: str | os.PathLike, chunk_size: int = DEFAULT_CHUNK_SIZE) -> BagInfo:
    """Rebuild a bag whose writer died: a complete MCAP file and metadata.yaml.

    Every readable message (up to the last complete chunk) is kept, with its topic, QoS,
    schema and times, and the run record. The old files wait in a sibling directory until the
    new bag is complete, and are put back if rebuilding fails. Works on closed bags too (their
    content is then rewritten unchanged).
    """
    path = Path(path)
    if not path.is_dir():
        raise BagError(f'no bag directory at {path}')
    old_files = bag_files_in(path)
    if not any(f.suffix == '.mcap' for f in old_files):
        raise BagError(f'{path} is not a bag: no .mcap file in it')
    backup = path.parent / f'.{path.name}.reindex-{os.getpid()}-{int(time.time())}'
    backup.mkdir()
    moved = []
    try:
        for f in old_files:
            os.replace(f, backup / f.name)
            moved.append(f)
        reader = _SalvageReader(backup)
        run_info = reader.run_info_record()
        writer = BagWriter(path, chunk_size=chunk_size,
                           run_info=None if run_info is None else _json_or_empty(run_info))
        declared: set[str] = set()
        for record, schemas, channels in reader._records():
            if isinstance(record, Metadata) and record.name == 'rosbag2':
                meta = yaml.safe_load(record.metadata.get('serialized_metadata', '')) or {}
                writer.ros_distro = str(meta.get('ros_distro') or writer.ros_distro)
            if not isinstance(record, Message):
                continue
            channel = channels.get(record.channel_id)
            if channel is None:
                continue
            if channel.topic not in declared:
                schema = schemas.get(channel.schema_id)
                writer.add_topic(
                    channel.topic, schema.name if schema else '',
                    parse_qos_profiles(channel.metadata.get('offered_qos_profiles', '')),
                    definition=schema.data.decode() if schema else '',
                    type_hash=channel.metadata.get('topic_type_hash', ''))
                declared.add(channel.topic)
            writer.write(channel.topic, record.data, record.log_time, record.publish_time,
                         record.sequence)
        writer.close()
    except BaseException:
        for f in bag_files_in(path):
            f.unlink()
        for f in moved:
            os.replace(backup / f.name, f)
        shutil.rmtree(backup, ignore_errors=True)
        raise
    shutil.rmtree(backup)
    return BagReader(path).info()


class _SalvageReader(BagReader):
    """A reader over files that may end anywhere, whatever metadata.yaml says."""

    def __init__(self, path: Path):
        self.path = path
        self.metadata = None
        self.problem = ''
        self.files = sorted(path.glob('*.mcap'))
        for f in self.files:
            _check_mcap_file(f, complete=False)

    def run_info_record(self) -> Optional[str]:
        for record, _, _ in self._records():
            if isinstance(record, Metadata) and record.name == RUN_RECORD:
                return record.metadata.get(RUN_INFO_KEY)
            if isinstance(record, Message):  # BagWriter puts the record before any message
                break
        return None


# -- presentation ------------------------------------------------------------------------
def _human_size(n: int) -> str:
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
    """``ros2 bag info``'s layout, plus chunk compression and whether the bag was closed."""
    label = 21
    lines = [f'{"Files:":<{label}}' + ('\n' + ' ' * label).join(info.files),
             f'{"Bag size:":<{label}}{_human_size(info.size)}',
             f'{"Storage id:":<{label}}{info.storage_identifier}',
             f'{"ROS Distro:":<{label}}{info.ros_distro or "unknown"}',
             f'{"Duration:":<{label}}{info.duration / 1e9:.9f}s',
             f'{"Start:":<{label}}{_stamp(info.starting_time)}',
             f'{"End:":<{label}}{_stamp(info.end_time)}',
             f'{"Messages:":<{label}}{info.message_count}',
             f'{"Compression:":<{label}}'
             f'{(info.chunk_compression or "none") + " chunks" if info.chunks else "none"}'
             f' ({info.chunks} chunks)'
             + (f', {info.compression_format} {info.compression_mode}'
                if info.compression_format else '')]
    width = max([len(t.name) for t in info.topics] + [0])
    topic_lines = [f'Topic: {t.name:<{width}} | Type: {t.type} | Count: {t.message_count} | '
                   f'Serialization Format: {t.serialization_format}' for t in info.topics]
    lines.append(f'{"Topic information:":<{label}}' + ('\n' + ' ' * label).join(topic_lines))
    if info.run_info:
        lines.append(f'{"Run info:":<{label}}{json.dumps(info.run_info, sort_keys=True)}')
    if not info.closed:
        lines.append(f'{"Closed:":<{label}}NO -- {info.problem or "no metadata.yaml"}; '
                     f'`cr_bag reindex {info.path}` rebuilds it')
    return '\n'.join(lines)


def format_summary(info: BagInfo) -> str:
    """One line: the bag's path, topics, messages, size and duration (and if not closed)."""
    return (f'{info.path}: {len(info.topics)} topics, {info.message_count} messages, '
            f'{_human_size(info.size)}, {info.duration / 1e9:.1f} s'
            + ('' if info.closed else ' (not closed: cr_bag reindex rebuilds it)'))


def default_bag_name(now: Optional[float] = None) -> str:
    """``rosbag2_YYYY_MM_DD-HH_MM_SS``, the name ``ros2 bag record`` picks."""
    return time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S', time.localtime(now))
