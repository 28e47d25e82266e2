"""metadata.yaml of a rosbag2 bag, version 9, as rosbag2 for ROS 2 Jazzy writes it.

Offered QoS profiles are plain mappings in rosbag2's version-9 form::

    {'history': 'keep_last', 'depth': 10, 'reliability': 'reliable', 'durability': 'volatile',
     'deadline': {'sec': 9223372036, 'nsec': 854775807}, 'lifespan': {...},
     'liveliness': 'automatic', 'liveliness_lease_duration': {...},
     'avoid_ros_namespace_conventions': False}

In metadata.yaml they are a YAML sequence; in an MCAP channel's `offered_qos_profiles` metadata
entry the same sequence is dumped to a YAML string.

metadata.yaml wraps the bag's metadata mapping under `rosbag2_bagfile_information:`; the
`serialized_metadata` of each .mcap file's `rosbag2` metadata record holds the same mapping at
the root, as rosbag2_storage_mcap writes and decodes it (YAML::convert<BagMetadata>). Neither
ever holds a YAML anchor or alias.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from crane_sim.bag.errors import BagReaderError, BagWriterError

METADATA_FILE = 'metadata.yaml'
METADATA_ROOT = 'rosbag2_bagfile_information'
RECORD_NAME = 'rosbag2'
"""Name of the MCAP metadata record rosbag2's MCAP plugin reads; its one key follows."""
RECORD_KEY = 'serialized_metadata'
METADATA_VERSION = 9
STORAGE_ID = 'mcap'
ROS_DISTRO = 'jazzy'

# RMW_DURATION_INFINITE as rmw_time_t (seconds, nanoseconds), as rosbag2 writes it.
INFINITE_DURATION = {'sec': 9223372036, 'nsec': 854775807}

QOS_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions')


def default_qos_profile(*, reliability: str = 'reliable', durability: str = 'volatile',
                        depth: int = 10) -> dict[str, Any]:
    """An offered QoS profile in rosbag2's version-9 form (infinite deadline and lifespan)."""
    return {
        'history': 'keep_last', 'depth': depth, 'reliability': reliability,
        'durability': durability, 'deadline': dict(INFINITE_DURATION),
        'lifespan': dict(INFINITE_DURATION), 'liveliness': 'automatic',
        'liveliness_lease_duration': dict(INFINITE_DURATION),
        'avoid_ros_namespace_conventions': False,
    }


# libyaml's parser and emitter where PyYAML was built with them (much faster), else PyYAML's.
_Loader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
_BaseDumper = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


class _Dumper(_BaseDumper):  # type: ignore[misc, valid-type]
    """A safe dumper that never writes anchors or aliases (rosbag2 never does)."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def dump_yaml(data: Any, *, sort_keys: bool = False) -> str:
    """Block-style YAML, keys in the given order (or sorted), no anchors or aliases."""
    return yaml.dump(data, Dumper=_Dumper, sort_keys=sort_keys, default_flow_style=False,
                     allow_unicode=True)


def dump_qos_profiles(profiles: list[dict[str, Any]]) -> str:
    """The YAML string of an MCAP channel's `offered_qos_profiles` entry ('[]' if none)."""
    return dump_yaml(list(profiles))


def parse_qos_profiles(value: str | list[dict[str, Any]] | None) -> list[dict[str, Any]]:
    """Offered QoS profiles from a channel entry (YAML string) or metadata.yaml (a list).

    Integer policies of metadata version 8 and older are kept as they are.
    """
    if not value:
        return []
    if isinstance(value, str):
        loaded = load_yaml(value, 'offered_qos_profiles')
    else:
        loaded = value
    if not isinstance(loaded, list) or not all(isinstance(x, dict) for x in loaded):
        msg = 'offered_qos_profiles is not a list of QoS mappings'
        raise BagReaderError(msg)
    return loaded


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag.

    Attributes:
        name: topic name, e.g. '/joint_states'.
        msgtype: type name, e.g. 'sensor_msgs/msg/JointState'.
        serialization_format: 'cdr'.
        offered_qos_profiles: QoS profiles the publishers offered (rosbag2 version-9 mappings).
        type_description_hash: 'RIHS01_...' or '' if unknown.
        message_count: messages of this topic in the bag.
    """

    name: str
    msgtype: str
    serialization_format: str = 'cdr'
    offered_qos_profiles: tuple[dict[str, Any], ...] = ()
    type_description_hash: str = ''
    message_count: int = 0


@dataclass(frozen=True)
class FileInfo:
    """One storage file of a bag; times in nanoseconds since the epoch of the recorded clock."""

    path: str
    starting_time_ns: int
    duration_ns: int
    message_count: int


@dataclass(frozen=True)
class BagMetadata:
    """What metadata.yaml holds; times in nanoseconds."""

    files: tuple[FileInfo, ...]
    topics: tuple[TopicInfo, ...]
    starting_time_ns: int
    duration_ns: int
    message_count: int
    storage_identifier: str = STORAGE_ID
    version: int = METADATA_VERSION
    compression_format: str = ''
    compression_mode: str = ''
    ros_distro: str = ROS_DISTRO
    custom_data: dict[str, str] = field(default_factory=dict)


def combine_files(files: list[FileInfo]) -> tuple[int, int, int]:
    """(starting time ns, duration ns, message count) over the files that hold messages."""
    used = [f for f in files if f.message_count]
    if not used:
        return 0, 0, 0
    start = min(f.starting_time_ns for f in used)
    end = max(f.starting_time_ns + f.duration_ns for f in used)
    return start, end - start, sum(f.message_count for f in used)


def to_record_mapping(meta: BagMetadata) -> dict[str, Any]:
    """The bag's metadata mapping, keys in the order rosbag2 (Jazzy) writes them."""
    return {
        'version': meta.version,
        'storage_identifier': meta.storage_identifier,
        'duration': {'nanoseconds': meta.duration_ns},
        'starting_time': {'nanoseconds_since_epoch': meta.starting_time_ns},
        'message_count': meta.message_count,
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': t.name,
                    'type': t.msgtype,
                    'serialization_format': t.serialization_format,
                    'offered_qos_profiles': list(t.offered_qos_profiles),
                    'type_description_hash': t.type_description_hash,
                },
                'message_count': t.message_count,
            }
            for t in meta.topics
        ],
        'compression_format': meta.compression_format,
        'compression_mode': meta.compression_mode,
        'relative_file_paths': [f.path for f in meta.files],
        'files': [
            {
                'path': f.path,
                'starting_time': {'nanoseconds_since_epoch': f.starting_time_ns},
                'duration': {'nanoseconds': f.duration_ns},
                'message_count': f.message_count,
            }
            for f in meta.files
        ],
        'custom_data': dict(meta.custom_data) or None,
        'ros_distro': meta.ros_distro,
    }


def to_yaml_mapping(meta: BagMetadata) -> dict[str, Any]:
    """metadata.yaml's content: the mapping under `rosbag2_bagfile_information`."""
    return {METADATA_ROOT: to_record_mapping(meta)}


def dump_metadata(meta: BagMetadata) -> str:
    """metadata.yaml's text."""
    return dump_yaml(to_yaml_mapping(meta))


def dump_record(meta: BagMetadata) -> str:
    """The `serialized_metadata` of an .mcap file's `rosbag2` record: the mapping at the root."""
    return dump_yaml(to_record_mapping(meta))


def file_record(meta: BagMetadata, index: int,
                topic_counts: list[dict[str, int]]) -> BagMetadata:
    """The metadata the `rosbag2` record of file `index` holds: the bag up to that file.

    Args:
        meta: the whole bag's metadata (metadata.yaml).
        index: position of the file in meta.files.
        topic_counts: per file of meta.files (at least up to index), messages per topic of
            every channel the file holds (0 for a channel without messages).
    Returns:
        meta for the last file; for an earlier one, its files up to `index`, the topics seen
        so far with their counts so far, and the start, duration and count of those files.
    """
    files = list(meta.files[:index + 1])
    counts: dict[str, int] = {}
    for per_file in topic_counts[:index + 1]:
        for name, count in per_file.items():
            counts[name] = counts.get(name, 0) + count
    topics = tuple(replace(t, message_count=counts[t.name]) for t in meta.topics
                   if t.name in counts)
    start, duration, count = combine_files(files)
    return replace(meta, files=tuple(files), topics=topics, starting_time_ns=start,
                   duration_ns=duration, message_count=count)


def write_metadata(folder: Path, meta: BagMetadata) -> Path:
    """Write `folder/metadata.yaml` atomically (a temporary file, then a rename).

    Raises:
        BagWriterError: it cannot be written (a full disk, ...); the old file is kept.
    """
    target = folder / METADATA_FILE
    tmp = target.with_name(METADATA_FILE + '.tmp')
    try:
        with tmp.open('w', encoding='utf-8') as stream:
            stream.write(dump_metadata(meta))
            stream.flush()
            os.fsync(stream.fileno())
        tmp.replace(target)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        msg = f'cannot write {target}: {err.strerror}'
        raise BagWriterError(msg) from err
    return target


def _get(mapping: Any, *keys: str, where: str = METADATA_FILE) -> Any:
    value = mapping
    for key in keys:
        if not isinstance(value, dict) or key not in value:
            msg = f'{where} lacks {".".join(keys)}'
            raise BagReaderError(msg)
        value = value[key]
    return value


# metadata.yaml of a long recording is a few kB; anything this large is not a bag's.
MAX_METADATA_BYTES = 16 * 1024 * 1024


def load_yaml(text: str, where: str) -> Any:
    """Parse YAML text that must hold no anchors or aliases (rosbag2 never writes them).

    Raises:
        BagReaderError: not YAML, or an alias (which could also expand without bound).
    """
    try:
        for event in yaml.parse(text, Loader=_Loader):
            if isinstance(event, yaml.AliasEvent):
                msg = f'{where} holds a YAML alias (*{event.anchor}): rosbag2 never writes one'
                raise BagReaderError(msg)
        return yaml.load(text, Loader=_Loader)  # noqa: S506 (a safe loader)
    except yaml.YAMLError as err:
        msg = f'{where} is not valid YAML: {str(err).splitlines()[0]}'
        raise BagReaderError(msg) from err


def check_file_path(name: str, where: str) -> str:
    """A storage file's relative path, refused unless it stays inside the bag folder.

    Raises:
        BagReaderError: an absolute path, a '..' component, or not a string.
    """
    if not isinstance(name, str) or not name:
        msg = f'{where}: file path {name!r} is not a file name'
        raise BagReaderError(msg)
    parts = Path(name).parts
    if Path(name).is_absolute() or '..' in parts or '\\' in name:
        msg = (f'{where}: file path {name!r} leaves the bag folder: only files inside it are '
               'read')
        raise BagReaderError(msg)
    return name


def bag_folder(path: str | Path, command: str) -> Path:
    """The bag folder path names, for the bag command `command` (recover, repair).

    Raises:
        BagReaderError: path does not exist or is not a folder.
    """
    folder = Path(path)
    if not folder.is_dir():
        msg = f'bag folder {folder} does not exist' if not folder.exists() else \
            f'{folder} is not a bag folder ({command} takes the folder of metadata.yaml)'
        raise BagReaderError(msg)
    return folder


def read_metadata(folder: Path) -> BagMetadata:
    """Parse `folder/metadata.yaml` (versions 4 to 9; QoS of older versions stay as parsed).

    Raises:
        BagReaderError: missing, not YAML, lacking a field, or naming a file outside folder.
    """
    path = folder / METADATA_FILE
    try:
        if path.stat().st_size > MAX_METADATA_BYTES:
            msg = f"{path} is larger than {MAX_METADATA_BYTES} bytes: not a bag's metadata"
            raise BagReaderError(msg)
        text = path.read_text(encoding='utf-8')
    except FileNotFoundError:
        msg = (f'{folder} has no {METADATA_FILE}: not a bag, or its recording was killed '
               f'(run: crane-sim bag recover {folder})')
        raise BagReaderError(msg) from None
    except UnicodeDecodeError as err:
        msg = f'{path} is not UTF-8 text: {err.reason} at byte {err.start}'
        raise BagReaderError(msg) from err
    except OSError as err:
        msg = f'cannot read {path}: {err.strerror}'
        raise BagReaderError(msg) from err
    doc = load_yaml(text, str(path))
    return parse_metadata(_get(doc, METADATA_ROOT, where=str(path)), str(path))


def parse_record(text: str, where: str) -> BagMetadata:
    """Parse the `serialized_metadata` of a `rosbag2` record (the mapping at the root)."""
    return parse_metadata(load_yaml(text, where), where)


def parse_metadata(info: Any, where: str) -> BagMetadata:
    """The bag metadata mapping (metadata.yaml's `rosbag2_bagfile_information`, or a record).

    Raises:
        BagReaderError: lacking a field, a field of the wrong type, or a file outside the bag.
    """
    def get(mapping: Any, *keys: str) -> Any:
        return _get(mapping, *keys, where=where)

    try:
        topics = tuple(
            TopicInfo(
                name=str(get(t, 'topic_metadata', 'name')),
                msgtype=str(get(t, 'topic_metadata', 'type')),
                serialization_format=t['topic_metadata'].get('serialization_format', 'cdr'),
                offered_qos_profiles=tuple(parse_qos_profiles(
                    t['topic_metadata'].get('offered_qos_profiles'))),
                type_description_hash=t['topic_metadata'].get('type_description_hash') or '',
                message_count=int(t.get('message_count', 0)),
            )
            for t in info.get('topics_with_message_count') or []
        )
        files_raw = info.get('files') or [
            {'path': p, 'starting_time': info['starting_time'], 'duration': info['duration'],
             'message_count': 0} for p in info.get('relative_file_paths') or []]
        files = tuple(
            FileInfo(path=check_file_path(get(f, 'path'), where),
                     starting_time_ns=int(get(f, 'starting_time', 'nanoseconds_since_epoch')),
                     duration_ns=int(get(f, 'duration', 'nanoseconds')),
                     message_count=int(f.get('message_count', 0)))
            for f in files_raw
        )
        for name in info.get('relative_file_paths') or []:
            check_file_path(name, where)
        return BagMetadata(
            files=files, topics=topics,
            starting_time_ns=int(get(info, 'starting_time', 'nanoseconds_since_epoch')),
            duration_ns=int(get(info, 'duration', 'nanoseconds')),
            message_count=int(get(info, 'message_count')),
            storage_identifier=str(get(info, 'storage_identifier')),
            version=int(get(info, 'version')),
            compression_format=info.get('compression_format') or '',
            compression_mode=info.get('compression_mode') or '',
            ros_distro=info.get('ros_distro') or '',
            custom_data={str(k): str(v) for k, v in (info.get('custom_data') or {}).items()},
        )
    except (TypeError, ValueError, AttributeError, KeyError) as err:
        msg = f'{where} is malformed: {type(err).__name__}: {err}'
        raise BagReaderError(msg) from err
