"""BagWriter: serialized (CDR) messages into an MCAP bag in the rosbag2 layout of ROS 2 Jazzy.

A bag is a folder `NAME/` holding `NAME_0.mcap`, `NAME_1.mcap`, ... and, once closed,
`metadata.yaml` (version 9). Schemas are in `ros2msg` encoding, channels carry `cdr` messages
and rosbag2's channel metadata (`offered_qos_profiles`, `topic_type_hash`). Chunks are
compressed with zstd (default), lz4 or not at all. Nothing here imports rclpy.

Example::

    with BagWriter('run1') as bag:
        joints = bag.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        bag.write(joints, 1_000_000_000, cdr_bytes)
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Self

from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from crane_sim.bag.errors import BagError, BagWriterError
from crane_sim.bag.metadata import (
    RECORD_KEY,
    RECORD_NAME,
    BagMetadata,
    FileInfo,
    TopicInfo,
    combine_files,
    dump_qos_profiles,
    dump_record,
    write_metadata,
)
from crane_sim.bag.typestore import msgdef_and_hash

COMPRESSIONS = {
    'zstd': CompressionType.ZSTD,
    'lz4': CompressionType.LZ4,
    'none': CompressionType.NONE,
}
# The chunk size of rosbag2's MCAP storage plugin (mcap's C++ default), bytes.
DEFAULT_CHUNK_SIZE_BYTES = 768 * 1024
PROFILE = 'ros2'


def library_name() -> str:
    """The MCAP header's library field."""
    try:
        return f'crane_sim {version("crane_sim")}; mcap {version("mcap")}'
    except PackageNotFoundError:
        return f'crane_sim; mcap {version("mcap")}'


@dataclass(frozen=True)
class BagWriterOptions:
    """Options of a BagWriter.

    Attributes:
        compression: chunk compression, 'zstd', 'lz4' or 'none'.
        max_bag_size_bytes: start a new .mcap file once the current one reaches this size, bytes
            (0: no limit). As in rosbag2, the size counts what was written to the file (whole
            compressed chunks), so a file ends at most one chunk past the limit.
        max_bag_duration_ns: start a new .mcap file before a message whose log time is this far
            from the file's first message, ns (0: no limit).
        chunk_size_bytes: uncompressed size at which a chunk is compressed and written, bytes.
        custom_data: string pairs for metadata.yaml's `custom_data`.
    """

    compression: str = 'zstd'
    max_bag_size_bytes: int = 0
    max_bag_duration_ns: int = 0
    chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES
    custom_data: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.compression not in COMPRESSIONS:
            msg = (f'compression {self.compression!r} is not one of '
                   f'{", ".join(sorted(COMPRESSIONS))}')
            raise BagWriterError(msg)
        for name in ('max_bag_size_bytes', 'max_bag_duration_ns'):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 0:
                msg = f'{name} = {value!r}: must be an integer >= 0 (0: no limit)'
                raise BagWriterError(msg)
        if not isinstance(self.chunk_size_bytes, int) or self.chunk_size_bytes < 1:
            msg = f'chunk_size_bytes = {self.chunk_size_bytes!r}: must be an integer >= 1 byte'
            raise BagWriterError(msg)
        for key, value in self.custom_data.items():
            if not isinstance(key, str) or not isinstance(value, str):
                msg = f'custom_data {key!r}: {value!r}: keys and values must be strings'
                raise BagWriterError(msg)


@dataclass
class _Topic:
    name: str
    msgtype: str
    msgdef: str
    rihs01: str
    offered_qos_profiles: list[dict[str, Any]]
    serialization_format: str
    message_count: int = 0


@dataclass
class _File:
    """The .mcap file being written."""

    path: Path
    stream: IO[bytes]
    mcap: McapWriter
    schema_ids: dict[str, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    message_count: int = 0

    def info(self) -> FileInfo:
        return FileInfo(path=self.path.name, starting_time_ns=self.start_ns,
                        duration_ns=self.end_ns - self.start_ns,
                        message_count=self.message_count)


class BagWriter:
    """Writes CDR messages into a new rosbag2 bag with MCAP storage.

    Args:
        path: the bag folder to create; it must not exist (a bag is never overwritten).
        compression, max_bag_size_bytes, max_bag_duration_ns, chunk_size_bytes, custom_data:
            see BagWriterOptions.

    Raises:
        BagWriterError: an option is invalid, or `path` exists already.
    """

    def __init__(self, path: str | Path, *, compression: str = 'zstd',
                 max_bag_size_bytes: int = 0, max_bag_duration_ns: int = 0,
                 chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES,
                 custom_data: dict[str, str] | None = None) -> None:
        self.path = Path(path)
        self.options = BagWriterOptions(
            compression=compression, max_bag_size_bytes=max_bag_size_bytes,
            max_bag_duration_ns=max_bag_duration_ns, chunk_size_bytes=chunk_size_bytes,
            custom_data=dict(custom_data or {}))
        if self.path.exists():
            msg = f'{self.path} exists already: not overwriting a bag'
            raise BagWriterError(msg)
        self._custom_data = dict(self.options.custom_data)
        self._topics: list[_Topic] = []
        self._topic_ids: dict[str, int] = {}
        self._files: list[FileInfo] = []
        self._file: _File | None = None
        self._split_pending = False
        self._closed = False
        self._failure: str | None = None

    # -- life cycle -----------------------------------------------------------------------
    def open(self) -> None:
        """Create the bag folder and its first .mcap file.

        Raises:
            BagWriterError: the folder exists already, or it cannot be created.
        """
        if self._file is not None or self._closed:
            msg = f'{self.path}: a BagWriter opens once'
            raise BagWriterError(msg)
        try:
            self.path.mkdir(parents=True)
        except FileExistsError:
            msg = f'{self.path} exists already: not overwriting a bag'
            raise BagWriterError(msg) from None
        except OSError as err:
            msg = f'cannot create bag folder {self.path}: {err.strerror}'
            raise BagWriterError(msg) from err
        self._open_file()

    def close(self) -> None:
        """Finish the current .mcap file and write metadata.yaml; a second call does nothing.

        Raises:
            BagWriterError: the file system refused a write (a full disk, an I/O error): the
                bag is then left as after a kill (`crane-sim bag recover` rebuilds it from
                the chunks that reached the file).
        """
        if self._file is None:
            self._closed = True
            return
        if self._failure is not None:
            self.abort()
            return
        try:
            self._guard(self._finish_file)
        except BagWriterError:
            self.abort()
            raise
        finally:
            self._closed = True
        write_metadata(self.path, self.metadata())

    def abort(self) -> None:
        """Close the open .mcap file without finishing it (after a failed write); no
        metadata.yaml. What was flushed before stays in the file, for `bag recover`."""
        file, self._file = self._file, None
        self._closed = True
        if file is not None:
            try:
                file.stream.close()
            except OSError:
                pass   # the buffered bytes are lost; the flushed chunks are on disk

    @property
    def failure(self) -> str | None:
        """Why the bag cannot be written any more (None: it can)."""
        return self._failure

    def _guard(self, action: Any, *args: Any) -> Any:
        """Run a write on the open file; an OSError becomes one BagWriterError, and the bag
        refuses further writes."""
        if self._failure is not None:
            raise BagWriterError(self._failure)
        try:
            return action(*args)
        except OSError as err:
            where = self._file.path if self._file is not None else self.path
            self._failure = (f'cannot write {where}: {err.strerror or err} (errno {err.errno})'
                             f'; the chunks written before are kept: run crane-sim bag '
                             f'recover {self.path}')
            raise BagWriterError(self._failure) from err
        except BagWriterError as err:
            self._failure = str(err)
            raise

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.close()

    # -- topics and messages ----------------------------------------------------------------
    def add_topic(self, name: str, msgtype: str, *, msgdef: str | None = None,
                  rihs01: str | None = None,
                  offered_qos_profiles: list[dict[str, Any]] | None = None,
                  serialization_format: str = 'cdr') -> int:
        """Register a topic; returns its id for write().

        Args:
            name: topic name, e.g. '/joint_states'.
            msgtype: type name, e.g. 'sensor_msgs/msg/JointState'.
            msgdef: ros2msg definition; None takes it from the Jazzy type store (or from the
                .msg files of AMENT_PREFIX_PATH).
            rihs01: RIHS01 type hash; None takes it from the type store when the type is known
                there, else ''.
            offered_qos_profiles: the publishers' QoS in rosbag2's version-9 form (see
                crane_sim.bag.metadata.default_qos_profile).
            serialization_format: 'cdr'.

        Raises:
            BagWriterError: the bag is not open, the topic exists already, or no definition
                is given for a type that is not known.
        """
        if self._file is None:
            msg = f'{self.path}: add_topic() on a bag that is not open'
            raise BagWriterError(msg)
        if name in self._topic_ids:
            known = self._topics[self._topic_ids[name] - 1].msgtype
            msg = f'topic {name!r} is in the bag already (type {known})'
            raise BagWriterError(msg)
        if msgdef is None or rihs01 is None:
            try:
                known_def, known_hash = msgdef_and_hash(msgtype)
            except BagError as err:
                if msgdef is None:
                    msg = f'topic {name!r}: {err}; pass msgdef='
                    raise BagWriterError(msg) from err
                known_def, known_hash = msgdef, ''
            msgdef = known_def if msgdef is None else msgdef
            rihs01 = known_hash if rihs01 is None else rihs01
        topic = _Topic(name=name, msgtype=msgtype, msgdef=msgdef, rihs01=rihs01,
                       offered_qos_profiles=list(offered_qos_profiles or []),
                       serialization_format=serialization_format)
        self._guard(self._register, self._file, topic)
        self._topics.append(topic)
        self._topic_ids[name] = len(self._topics)
        return len(self._topics)

    def write(self, topic_id: int, log_time_ns: int, cdr: bytes, *,
              publish_time_ns: int | None = None) -> None:
        """Write one serialized message.

        Args:
            topic_id: what add_topic() returned.
            log_time_ns: receive (log) time, ns since the epoch of the recorded clock.
            cdr: the serialized message, as on the wire.
            publish_time_ns: publish (send) time, ns; None: the log time.

        Raises:
            BagWriterError: the bag is not open, or the topic id is unknown.
        """
        file = self._file
        if file is None:
            msg = f'{self.path}: write() on a bag that is not open'
            raise BagWriterError(msg)
        if not 0 < topic_id <= len(self._topics):
            msg = f'{self.path}: unknown topic id {topic_id!r}'
            raise BagWriterError(msg)
        max_duration = self.options.max_bag_duration_ns
        if file.message_count and (self._split_pending or (
                max_duration and log_time_ns - file.start_ns >= max_duration)):
            file = self._guard(self._next_file)
        self._guard(file.mcap.add_message, topic_id, log_time_ns, cdr,
                    log_time_ns if publish_time_ns is None else publish_time_ns)
        if file.message_count == 0:
            file.start_ns = file.end_ns = log_time_ns
        elif log_time_ns < file.start_ns:
            file.start_ns = log_time_ns
        elif log_time_ns > file.end_ns:
            file.end_ns = log_time_ns
        file.message_count += 1
        self._topics[topic_id - 1].message_count += 1
        max_size = self.options.max_bag_size_bytes
        if max_size and file.stream.tell() >= max_size:
            self._split_pending = True

    def split(self) -> None:
        """Start a new .mcap file now (if the current one holds a message)."""
        if self._file is not None and self._file.message_count:
            self._guard(self._next_file)

    def flush(self) -> None:
        """Compress and write the open chunk and flush the file to the operating system.

        What is flushed survives a SIGKILL of the writing process (crane_sim.bag.recover).

        Raises:
            BagWriterError: the file system refused the write (see close()).
        """
        if self._file is not None:
            file = self._file
            self._guard(lambda: (file.mcap.flush(), file.stream.flush()))

    def set_custom_data(self, key: str, value: str) -> None:
        """Set a string pair of metadata.yaml's `custom_data`."""
        if not isinstance(key, str) or not isinstance(value, str):
            msg = f'custom_data {key!r}: {value!r}: keys and values must be strings'
            raise BagWriterError(msg)
        self._custom_data[key] = value

    # -- what was written -----------------------------------------------------------------------
    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(t.message_count for t in self._topics)

    @property
    def files(self) -> list[Path]:
        """The .mcap files of the bag so far."""
        paths = [self.path / f.path for f in self._files]
        if self._file is not None:
            paths.append(self._file.path)
        return paths

    def metadata(self) -> BagMetadata:
        """metadata.yaml's content for what was written so far."""
        files = list(self._files)
        if self._file is not None:
            files.append(self._file.info())
        start, duration, count = combine_files(files)
        return BagMetadata(
            files=tuple(files),
            topics=tuple(
                TopicInfo(name=t.name, msgtype=t.msgtype,
                          serialization_format=t.serialization_format,
                          offered_qos_profiles=tuple(t.offered_qos_profiles),
                          type_description_hash=t.rihs01, message_count=t.message_count)
                for t in self._topics),
            starting_time_ns=start, duration_ns=duration, message_count=count,
            custom_data=dict(self._custom_data))

    # -- files ------------------------------------------------------------------------------
    def _open_file(self) -> _File:
        index = len(self._files)
        path = self.path / f'{self.path.name}_{index}.mcap'
        try:
            stream = path.open('xb')
        except OSError as err:
            msg = f'cannot create {path}: {err.strerror}'
            raise BagWriterError(msg) from err
        mcap = McapWriter(stream, chunk_size=self.options.chunk_size_bytes,
                          compression=COMPRESSIONS[self.options.compression])
        mcap.start(profile=PROFILE, library=library_name())
        file = _File(path=path, stream=stream, mcap=mcap)
        for topic in self._topics:
            self._register(file, topic)
        self._file = file
        self._split_pending = False
        return file

    def _register(self, file: _File, topic: _Topic) -> None:
        schema_id = file.schema_ids.get(topic.msgtype)
        if schema_id is None:
            schema_id = file.mcap.register_schema(
                name=topic.msgtype, encoding='ros2msg', data=topic.msgdef.encode('utf-8'))
            file.schema_ids[topic.msgtype] = schema_id
        file.mcap.register_channel(
            topic=topic.name, message_encoding=topic.serialization_format, schema_id=schema_id,
            metadata={'offered_qos_profiles': dump_qos_profiles(topic.offered_qos_profiles),
                      'topic_type_hash': topic.rihs01})

    def _finish_file(self) -> None:
        file = self._file
        assert file is not None
        meta = self.metadata()   # the bag up to and with this file
        file.mcap.add_metadata(RECORD_NAME, {RECORD_KEY: dump_record(meta)})
        file.mcap.finish()
        file.stream.flush()
        os.fsync(file.stream.fileno())
        file.stream.close()
        self._file = None
        self._files.append(file.info())

    def _next_file(self) -> _File:
        self._finish_file()
        return self._open_file()
