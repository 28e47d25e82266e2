"""BagReader: messages of a rosbag2 bag with MCAP storage (or of a single .mcap file).

Messages come in log-time order across the bag's files, as (topic, msgtype, log time, CDR)
tuples; `deserialize()` decodes them with the rosbags type store of ROS 2 Jazzy, extended with
the definitions the bag carries. Every failure is a one-line BagReaderError: a missing bag, a
truncated file (a killed recording: `crane-sim bag recover`), a corrupted one, an unknown type.
"""
from __future__ import annotations

import heapq
import struct
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any, NamedTuple, Self

import zstandard
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Schema
from mcap.summary import Summary
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.base import TypesysError
from rosbags.typesys.store import Typestore

from crane_sim.bag.errors import BagReaderError
from crane_sim.bag.metadata import (
    METADATA_FILE,
    STORAGE_ID,
    BagMetadata,
    FileInfo,
    TopicInfo,
    parse_qos_profiles,
    read_metadata,
)
from crane_sim.bag.typestore import jazzy_typestore

MCAP_MAGIC = b'\x89MCAP0\r\n'
# What the mcap library, zstd and lz4 raise on damaged data.
CORRUPTION_ERRORS = (McapError, ValueError, struct.error, zstandard.ZstdError, RuntimeError,
                     EOFError, KeyError, IndexError, TypeError, OverflowError)


class BagMessage(NamedTuple):
    """One recorded message; times in ns since the epoch of the recorded clock."""

    topic: str
    msgtype: str
    log_time_ns: int
    cdr: bytes
    publish_time_ns: int


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return f'{type(err).__name__}: {text[0]}' if text else type(err).__name__


@dataclass
class McapFile:
    """An open .mcap file with its summary."""

    path: Path
    stream: IO[bytes]
    reader: SeekingReader
    summary: Summary


def open_mcap(path: Path) -> McapFile:
    """Open one .mcap file and read its summary; BagReaderError if that is impossible."""
    try:
        stream = path.open('rb')
    except FileNotFoundError:
        msg = f'{path} does not exist'
        raise BagReaderError(msg) from None
    except OSError as err:
        msg = f'cannot open {path}: {err.strerror}'
        raise BagReaderError(msg) from err
    try:
        head = stream.read(len(MCAP_MAGIC))
        if head != MCAP_MAGIC:
            msg = f'{path} is not an MCAP file (bad magic bytes {head[:8]!r})'
            raise BagReaderError(msg)
        stream.seek(-len(MCAP_MAGIC), 2)
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            msg = (f'{path} is truncated (no MCAP footer): the recording was probably killed; '
                   f'run: crane-sim bag recover {path.parent}')
            raise BagReaderError(msg)
        stream.seek(0)
        reader = SeekingReader(stream, validate_crcs=True)
        summary = reader.get_summary()
        if summary is None:
            msg = f'{path} has no MCAP summary: run: crane-sim bag recover {path.parent}'
            raise BagReaderError(msg)
    except BagReaderError:
        stream.close()
        raise
    except (*CORRUPTION_ERRORS, OSError) as err:
        stream.close()
        msg = f'{path} is corrupted ({_first_line(err)})'
        raise BagReaderError(msg) from err
    return McapFile(path=path, stream=stream, reader=reader, summary=summary)


def metadata_from_summaries(files: list[McapFile]) -> BagMetadata:
    """Bag metadata of .mcap files without metadata.yaml (from their MCAP summaries)."""
    topics: dict[str, TopicInfo] = {}
    infos = []
    for file in files:
        stats = file.summary.statistics
        counts = stats.channel_message_counts if stats else {}
        for cid, channel in file.summary.channels.items():
            schema = file.summary.schemas.get(channel.schema_id)
            old = topics.get(channel.topic)
            topics[channel.topic] = TopicInfo(
                name=channel.topic, msgtype=schema.name if schema else '',
                serialization_format=channel.message_encoding,
                offered_qos_profiles=tuple(parse_qos_profiles(
                    channel.metadata.get('offered_qos_profiles'))),
                type_description_hash=channel.metadata.get('topic_type_hash', ''),
                message_count=counts.get(cid, 0) + (old.message_count if old else 0))
        count = stats.message_count if stats else 0
        start = stats.message_start_time if stats and count else 0
        end = stats.message_end_time if stats and count else 0
        infos.append(FileInfo(path=file.path.name, starting_time_ns=start,
                              duration_ns=end - start, message_count=count))
    used = [f for f in infos if f.message_count]
    start = min((f.starting_time_ns for f in used), default=0)
    end = max((f.starting_time_ns + f.duration_ns for f in used), default=0)
    return BagMetadata(files=tuple(infos), topics=tuple(topics.values()),
                       starting_time_ns=start, duration_ns=end - start,
                       message_count=sum(f.message_count for f in infos),
                       storage_identifier=STORAGE_ID, ros_distro='')


class BagReader:
    """Reads a bag: a rosbag2 folder (metadata.yaml and .mcap files) or one .mcap file.

    Args:
        path: the bag folder, or an .mcap file.

    Raises (from open()):
        BagReaderError: missing, not a bag, truncated, corrupted, or not MCAP storage.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._files: list[McapFile] = []
        self._metadata: BagMetadata | None = None
        self._store: Typestore | None = None
        self._schemas: dict[str, Schema] = {}

    def open(self) -> None:
        """Open the bag and read its metadata and the summaries of its files."""
        if not self.path.exists():
            msg = f'bag {self.path} does not exist'
            raise BagReaderError(msg)
        try:
            if self.path.is_dir():
                meta = read_metadata(self.path)
                if meta.storage_identifier != STORAGE_ID:
                    msg = (f'{self.path} uses storage {meta.storage_identifier!r}; only '
                           f'{STORAGE_ID!r} bags are read')
                    raise BagReaderError(msg)
                if meta.compression_mode:
                    msg = (f'{self.path} uses rosbag2 {meta.compression_mode} compression, '
                           'which is not read (MCAP chunk compression is)')
                    raise BagReaderError(msg)
                if not meta.files:
                    msg = f'{self.path / METADATA_FILE} names no storage files'
                    raise BagReaderError(msg)
                for info in meta.files:
                    self._files.append(open_mcap(self.path / info.path))
            else:
                self._files.append(open_mcap(self.path))
                meta = metadata_from_summaries(self._files)
        except BagReaderError:
            self.close()
            raise
        self._metadata = meta
        for file in self._files:
            for schema in file.summary.schemas.values():
                self._schemas.setdefault(schema.name, schema)

    def close(self) -> None:
        """Close the bag's files; a second call does nothing."""
        for file in self._files:
            file.stream.close()
        self._files = []

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()

    # -- what the bag holds -----------------------------------------------------------------
    @property
    def metadata(self) -> BagMetadata:
        """metadata.yaml's content (for a lone .mcap file: built from its summary)."""
        if self._metadata is None:
            msg = f'bag {self.path} is not open'
            raise BagReaderError(msg)
        return self._metadata

    @property
    def topics(self) -> tuple[TopicInfo, ...]:
        """The topics: name, type, message count, offered QoS, type hash."""
        return self.metadata.topics

    @property
    def message_count(self) -> int:
        """Messages in the bag."""
        return self.metadata.message_count

    @property
    def start_time_ns(self) -> int:
        """Log time of the first message, ns."""
        return self.metadata.starting_time_ns

    @property
    def end_time_ns(self) -> int:
        """Log time of the last message, ns."""
        return self.metadata.starting_time_ns + self.metadata.duration_ns

    @property
    def duration_ns(self) -> int:
        """Log time from the first message to the last, ns."""
        return self.metadata.duration_ns

    @property
    def files(self) -> list[Path]:
        """The .mcap files."""
        return [f.path for f in self._files]

    def open_files(self) -> list[McapFile]:
        """The open .mcap files with their summaries, in metadata.yaml's order."""
        return list(self._files)

    # -- messages ---------------------------------------------------------------------------
    def messages(self, *, topics: Collection[str] | None = None, start_ns: int | None = None,
                 end_ns: int | None = None) -> Iterator[BagMessage]:
        """Messages in log-time order.

        Args:
            topics: only these topics (None: all).
            start_ns: only messages logged at or after this time, ns.
            end_ns: only messages logged before this time, ns.

        Raises:
            BagReaderError: a chunk is corrupted.
        """
        if self._metadata is None:
            msg = f'bag {self.path} is not open'
            raise BagReaderError(msg)
        wanted = None if topics is None else list(topics)
        streams = [self._file_messages(f, wanted, start_ns, end_ns) for f in self._files]
        yield from heapq.merge(*streams, key=lambda m: m.log_time_ns)

    def _file_messages(self, file: McapFile, topics: list[str] | None, start_ns: int | None,
                       end_ns: int | None) -> Iterator[BagMessage]:
        iterator = file.reader.iter_messages(topics=topics, start_time=start_ns,
                                             end_time=end_ns, log_time_order=True)
        while True:
            try:
                schema, channel, message = next(iterator)
            except StopIteration:
                return
            except (*CORRUPTION_ERRORS, OSError) as err:
                msg = f'{file.path} is corrupted ({_first_line(err)})'
                raise BagReaderError(msg) from err
            yield BagMessage(channel.topic, schema.name if schema else '', message.log_time,
                             message.data, message.publish_time)

    def deserialize(self, cdr: bytes, msgtype: str) -> Any:
        """Decode CDR bytes into a rosbags message object.

        Raises:
            BagReaderError: the type is unknown (not in the Jazzy store, no definition in the
                bag), or the bytes do not decode as that type.
        """
        store = self._typestore_for(msgtype)
        try:
            return store.deserialize_cdr(cdr, msgtype)
        except (*CORRUPTION_ERRORS, TypesysError, AssertionError) as err:
            msg = f'{self.path}: a {msgtype} message does not decode ({_first_line(err)})'
            raise BagReaderError(msg) from err

    def _typestore_for(self, msgtype: str) -> Typestore:
        store = self._store or jazzy_typestore()
        if msgtype in store.fielddefs:
            return store
        schema = self._schemas.get(msgtype)
        if schema is None or not schema.data or schema.encoding != 'ros2msg':
            msg = (f'{self.path}: unknown message type {msgtype!r}: not in the ROS 2 Jazzy type '
                   'store and the bag holds no ros2msg definition of it')
            raise BagReaderError(msg)
        if self._store is None:
            self._store = get_typestore(Stores.ROS2_JAZZY)
            store = self._store
        try:
            store.register(get_types_from_msg(schema.data.decode('utf-8'), msgtype))
        except (TypesysError, UnicodeDecodeError) as err:
            msg = f'{self.path}: the definition of {msgtype!r} in the bag does not parse ' \
                f'({_first_line(err)})'
            raise BagReaderError(msg) from err
        return store
