"""What a bag's records are made of: constants, errors, option types, schemas, QoS, CDR stamps.

* the constants of the on-disk format (rosbag2 Jazzy metadata version 9, MCAP ``ros2``
  profile) and :class:`BagError` / :class:`BagExistsError`;
* rosbag2_py's option and description types, ROS-free: :class:`StorageOptions`,
  :class:`ConverterOptions`, :class:`TopicMetadata` (offered QoS as rosbag2's YAML maps,
  :func:`qos_profile`), :class:`StorageFilter`;
* :func:`message_definition`: the ``ros2msg`` schema text of a type, as rosbag2_storage_mcap
  builds it (the type's ``.msg``, then every dependency, depth first, sorted, each once, after
  a line of 80 ``=`` and ``MSG: pkg/Type``); :func:`type_description_hash`: its ``RIHS01_``
  hash from ``share/<pkg>/msg/<Type>.json``;
* :func:`header_first` / :func:`cdr_stamp`: the stamp of a CDR message that starts with a
  Header or a Time, read without decoding it.
"""
from __future__ import annotations

import json
import os
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Optional, Sequence

import yaml

METADATA_FILE = 'metadata.yaml'
METADATA_VERSION = 9          #: rosbag2_storage BagMetadata version written by Jazzy
STORAGE_ID = 'mcap'
PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
ROS_DISTRO = 'jazzy'
RUN_RECORD = 'cr_run'          #: MCAP metadata record holding the run's parameters
RUN_INFO_KEY = 'run_info'      #: its key, and the key in metadata.yaml custom_data
ROSBAG2_RECORD = 'rosbag2'     #: MCAP metadata record holding the bag's metadata as YAML
DEFAULT_CHUNK_SIZE = 1024 * 1024
SEPARATOR = '=' * 80
MCAP_MAGIC = b'\x89MCAP0\r\n'
#: The hidden file of a bag directory that keeps disk space for closing the bag (cr_bag.writer)
RESERVE_FILE = '.cr_bag_reserve'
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


class BagWriteError(BagError):
    """The OS refused to write a bag (a full disk...); ``strerror`` names why."""

    def __init__(self, message: str, strerror: str):
        super().__init__(message)
        self.strerror = strerror


# -- rosbag2_py's option and description types ----------------------------------------------
@dataclass
class StorageOptions:
    """Where a bag is (``uri``: its directory, or one ``.mcap`` file to read) and its storage.

    ``custom_data`` (str -> str) goes into metadata.yaml; the run's parameters are its
    ``run_info`` entry (JSON text), also written as the MCAP record ``cr_run``.
    """

    uri: str
    storage_id: str = STORAGE_ID
    custom_data: dict = field(default_factory=dict)

    def check(self) -> Path:
        """The bag's path; BagError for a storage other than MCAP."""
        if self.storage_id not in ('', STORAGE_ID):
            raise BagError(f'{self.uri}: storage {self.storage_id!r} is not supported '
                           f'(only {STORAGE_ID})')
        return Path(self.uri)


@dataclass
class ConverterOptions:
    """Serialization formats in and out: CDR only (no conversion); '' means CDR."""

    input_serialization_format: str = MESSAGE_ENCODING
    output_serialization_format: str = MESSAGE_ENCODING

    def check(self) -> None:
        for name in ('input_serialization_format', 'output_serialization_format'):
            if getattr(self, name) not in ('', MESSAGE_ENCODING):
                raise BagError(f'{name} {getattr(self, name)!r} is not supported (only '
                               f'{MESSAGE_ENCODING})')


@dataclass
class TopicMetadata:
    """A topic of a bag: name, type (``pkg/msg/Type``), QoS offered by its publishers.

    ``offered_qos_profiles`` are maps as rosbag2 writes them (:func:`qos_profile`).
    ``id`` is the topic's MCAP channel id (given by the writer; ignored by create_topic).
    """

    id: int
    name: str
    type: str
    serialization_format: str
    offered_qos_profiles: list = field(default_factory=list)
    type_description_hash: str = ''


@dataclass
class StorageFilter:
    """The topics a reader returns; empty = every topic."""

    topics: list = field(default_factory=list)


# -- message definitions --------------------------------------------------------------------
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


def full_type_name(type_name: str) -> str:
    """``'pkg/Type'`` or ``'pkg/msg/Type'`` -> ``'pkg/msg/Type'``."""
    pkg, ns, name = split_type_name(type_name)
    return f'{pkg}/{ns}/{name}'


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
        wanted = full_type_name(type_name)
        for entry in json.loads(path.read_text()).get('type_hashes', []):
            if entry.get('type_name') == wanted:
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


# -- QoS and YAML ---------------------------------------------------------------------------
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


def dump_yaml(data) -> str:
    """YAML as rosbag2 (yaml-cpp) writes metadata: block style, keys in the given order."""
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, default_flow_style=False,
                     allow_unicode=True, width=100000)


def qos_profiles_yaml(profiles: Sequence[Mapping]) -> str:
    """The ``offered_qos_profiles`` channel metadata string: a YAML sequence of profiles."""
    return dump_yaml([dict(p) for p in profiles]) if profiles else ''


def parse_qos_profiles(text: str) -> list[dict]:
    """The profiles of an ``offered_qos_profiles`` string ([] when empty or unreadable)."""
    try:
        value = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return []
    return [dict(p) for p in value if isinstance(p, dict)] if isinstance(value, list) else []


def run_custom_data(run_info: Mapping) -> dict:
    """The ``custom_data`` of a bag holding a run's parameters and seed (``run_info``, JSON)."""
    return {RUN_INFO_KEY: json.dumps(dict(run_info), sort_keys=True)}


def json_object(text: str) -> dict:
    """A JSON object from text ({} when empty; the text itself under 'unparsed' if not JSON)."""
    try:
        value = json.loads(text) if text else {}
    except ValueError:
        return {'unparsed': text}
    return value if isinstance(value, dict) else {'value': value}
