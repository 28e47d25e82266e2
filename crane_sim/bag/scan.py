"""A record-by-record scan of an .mcap file that survives damage, and the rewrite of what it found.

`scan_mcap` reads every record it can: a record that does not parse (a torn end, a flipped byte
in a length, a chunk whose CRC or compression fails) is skipped, and the scan goes on at the next
record whose framing holds, searching the bytes for the next valid chunk when the framing is lost.
What it found (schemas, channels, messages in file order, metadata records, attachments) and
what it could not read (`Damage`) come back as a `Scan`. `write_mcap` writes a Scan as a complete
.mcap file (header, chunks, summary, footer) with a new `rosbag2` record; message bytes, times and
order are kept exactly. Used by `bag recover` (damaged files) and `bag repair` (intact files with
an outdated record).
"""
from __future__ import annotations

import io
import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    ChunkIndex,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
    Statistics,
)
from mcap.stream_reader import get_chunk_data_stream
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from crane_sim.bag.errors import BagReaderError, BagWriterError
from crane_sim.bag.metadata import RECORD_KEY, RECORD_NAME

MCAP_MAGIC = b'\x89MCAP0\r\n'
_COMPRESSIONS = {'': CompressionType.NONE, 'none': CompressionType.NONE,
                 'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4}
# Chunk fields before the compressed records: start, end, size (u64), crc (u32), name (u32).
_CHUNK_HEAD = struct.Struct('<QQQII')
_FOOTER_BYTES = 1 + 8 + 20
# A chunk holds at most this much uncompressed (mcap writers use 1 to 4 MiB), bytes.
_MAX_CHUNK_BYTES = 1 << 31
_OPCODES = frozenset(int(op) for op in Opcode)


class _Short(Exception):
    """A record's content ended before its fields did."""


class _Exact(ReadDataStream):
    """A ReadDataStream that refuses short reads (mcap's returns what there is)."""

    def read(self, length: int) -> bytes:
        data = super().read(length)
        if len(data) != length:
            raise _Short
        return data


@dataclass(frozen=True)
class Damage:
    """A stretch of a file that could not be read.

    Attributes:
        offset: where it starts, bytes from the start of the file.
        length: its length, bytes.
        reason: what was wrong, one line.
        messages: messages known lost in it (from message indexes), None if unknown.
    """

    offset: int
    length: int
    reason: str
    messages: int | None = None


@dataclass
class Scan:
    """What scan_mcap found in one .mcap file."""

    path: Path
    size_bytes: int
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    statistics: Statistics | None = None
    compression: str = ''
    chunks: int = 0
    damage: list[Damage] = field(default_factory=list)
    complete: bool = False

    @property
    def intact(self) -> bool:
        """Every byte read, up to a valid footer and closing magic."""
        return self.complete and not self.damage

    def rosbag2_records(self) -> list[str]:
        """The `serialized_metadata` texts of the file's `rosbag2` records, in file order."""
        return [m.metadata.get(RECORD_KEY, '') for m in self.metadata if m.name == RECORD_NAME]

    def lost_messages(self) -> int | None:
        """Messages the file's statistics count beyond those found (None: no statistics)."""
        if self.statistics is None:
            return None
        return max(0, self.statistics.message_count - len(self.messages))


def _records(data: bytes, start: int, end: int) -> list[tuple[int, int, bytes]]:
    """(opcode, offset, content) of the records in data[start:end], which must frame exactly."""
    out = []
    pos = start
    while pos < end:
        if pos + 9 > end:
            raise _Short
        opcode = data[pos]
        (length,) = struct.unpack_from('<Q', data, pos + 1)
        if pos + 9 + length > end:
            raise _Short
        out.append((opcode, pos, data[pos + 9:pos + 9 + length]))
        pos += 9 + length
    return out


def _chunk_records(chunk: Chunk) -> list[tuple[int, int, bytes]]:
    """The records inside a chunk, decompressed and checked against the chunk's CRC."""
    if chunk.compression not in ('', 'none', 'zstd', 'lz4'):
        msg = f'unknown chunk compression {chunk.compression!r}'
        raise ValueError(msg)
    stream, length = get_chunk_data_stream(chunk, validate_crc=False)
    raw = stream.read(length)
    if len(raw) != chunk.uncompressed_size:
        msg = f'chunk holds {len(raw)} bytes, its header says {chunk.uncompressed_size}'
        raise ValueError(msg)
    if chunk.uncompressed_crc and zlib.crc32(raw) != chunk.uncompressed_crc:
        msg = 'chunk CRC mismatch'
        raise ValueError(msg)
    return _records(raw, 0, len(raw))


def _parse(opcode: int, content: bytes) -> object:
    stream = _Exact(io.BytesIO(content))
    readers = {
        Opcode.HEADER: Header.read, Opcode.FOOTER: Footer.read, Opcode.SCHEMA: Schema.read,
        Opcode.CHANNEL: Channel.read, Opcode.CHUNK: Chunk.read,
        Opcode.CHUNK_INDEX: ChunkIndex.read, Opcode.ATTACHMENT: Attachment.read,
        Opcode.STATISTICS: Statistics.read, Opcode.METADATA: Metadata.read,
    }
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(content))
    reader = readers.get(opcode)
    if reader is None:
        return None
    record = reader(stream)
    if stream.count != len(content):
        raise _Short   # a length that does not fit the fields: the framing is off
    return record


def _plausible_chunk(data: bytes, pos: int) -> bool:
    """Whether a chunk record could start at pos (cheap checks before decompressing)."""
    n = len(data)
    if pos + 9 + _CHUNK_HEAD.size > n or data[pos] != Opcode.CHUNK:
        return False
    (length,) = struct.unpack_from('<Q', data, pos + 1)
    if length < _CHUNK_HEAD.size + 8 or pos + 9 + length > n:
        return False
    start, end, size, _crc, name_len = _CHUNK_HEAD.unpack_from(data, pos + 9)
    if start > end or size > _MAX_CHUNK_BYTES or name_len > 8:
        return False
    name_at = pos + 9 + _CHUNK_HEAD.size
    if data[name_at:name_at + name_len] not in (b'', b'zstd', b'lz4', b'none'):
        return False
    (records_len,) = struct.unpack_from('<Q', data, name_at + name_len)
    return records_len == length - _CHUNK_HEAD.size - name_len - 8


class _Scanner:
    def __init__(self, path: Path, data: bytes) -> None:
        self.data = data
        self.scan = Scan(path=path, size_bytes=len(data))
        self._lost_chunk = False
        self._lost_index: int | None = None
        self._trusted = len(MCAP_MAGIC)   # end of the last chunk that checked out

    def run(self) -> Scan:
        data = self.data
        pos = len(MCAP_MAGIC)
        if data[:len(MCAP_MAGIC)] != MCAP_MAGIC:
            self._damage(0, len(MCAP_MAGIC), 'bad magic bytes at the start')
        while pos < len(data):
            pos = self._step(pos)
            if pos < 0:
                break
        self._read_summary()
        return self.scan

    def _damage(self, offset: int, length: int, reason: str, messages: int | None = None) -> None:
        self.scan.damage.append(Damage(offset, length, reason, messages))

    def _step(self, pos: int) -> int:
        """Read the record at pos; returns where the next one starts (-1: the end)."""
        data = self.data
        if pos + 9 > len(data):
            return self._resync(pos, 'a torn record at the end')
        opcode = data[pos]
        (length,) = struct.unpack_from('<Q', data, pos + 1)
        end = pos + 9 + length
        if opcode not in _OPCODES or end > len(data):
            what = 'a torn record' if end > len(data) else f'an unknown record (0x{opcode:02x})'
            return self._resync(pos, what)
        content = data[pos + 9:end]
        try:
            record = _parse(opcode, content)
        except (_Short, UnicodeDecodeError, struct.error, ValueError) as err:
            return self._resync(pos, f'a record that does not parse ({type(err).__name__})')
        if isinstance(record, Chunk):
            self._chunk(pos, end - pos, record)
        elif opcode == Opcode.MESSAGE_INDEX:
            self._count_index(content)
        else:
            self._keep(record)
        if isinstance(record, Footer):
            if data[end:] == MCAP_MAGIC:
                self.scan.complete = True
                return -1
            return self._resync(end, 'bytes after the footer')
        if opcode == Opcode.DATA_END:
            return -1   # the summary follows: read it from the footer's offset
        return end

    def _chunk(self, pos: int, length: int, chunk: Chunk) -> None:
        scan = self.scan
        self._lost_chunk = False
        try:
            records = [(op, _parse(op, content)) for op, _, content in _chunk_records(chunk)]
        except (_Short, UnicodeDecodeError, struct.error, ValueError, zstandard.ZstdError,
                RuntimeError) as err:
            text = str(err).splitlines()[0] if str(err) else type(err).__name__
            self._damage(pos, length, f'a damaged chunk ({text})', 0)
            self._lost_chunk = True
            self._lost_index = len(scan.damage) - 1
            return
        scan.chunks += 1
        self._trusted = pos + length
        if not scan.compression:
            scan.compression = chunk.compression or 'none'
        for _op, record in records:
            self._keep(record)

    def _count_index(self, content: bytes) -> None:
        """A message index after a damaged chunk tells how many messages it held."""
        if not self._lost_chunk or self._lost_index is None or len(content) < 6:
            return
        (records_len,) = struct.unpack_from('<I', content, 2)
        old = self.scan.damage[self._lost_index]
        self.scan.damage[self._lost_index] = Damage(
            old.offset, old.length, old.reason, (old.messages or 0) + records_len // 16)

    def _keep(self, record: object) -> None:
        scan = self.scan
        if isinstance(record, Header):
            scan.header = record
        elif isinstance(record, Schema):
            scan.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            scan.channels.setdefault(record.id, record)
        elif isinstance(record, Message):
            scan.messages.append(record)
        elif isinstance(record, Metadata):
            scan.metadata.append(record)
        elif isinstance(record, Attachment):
            scan.attachments.append(record)
        elif isinstance(record, Statistics):
            scan.statistics = record

    def _resync(self, pos: int, reason: str) -> int:
        """Find the next valid chunk after the last good one; record what is skipped.

        The search starts at the end of the last chunk that checked out, not at pos: a
        damaged length before pos may have sent the scan past a good chunk.
        """
        data = self.data
        self._lost_chunk = False
        probe = self._trusted
        while True:
            probe = data.find(bytes([Opcode.CHUNK]), probe)
            if probe < 0:
                break
            if _plausible_chunk(data, probe):
                (length,) = struct.unpack_from('<Q', data, probe + 1)
                try:
                    chunk = _parse(Opcode.CHUNK, data[probe + 9:probe + 9 + length])
                    assert isinstance(chunk, Chunk)
                    _chunk_records(chunk)
                except (_Short, UnicodeDecodeError, struct.error, ValueError,
                        zstandard.ZstdError, RuntimeError):
                    pass
                else:
                    if probe >= pos:
                        self._damage(pos, probe - pos, reason)
                    else:
                        self._damage(probe, 0, reason)
                    return probe
            probe += 1
        summary = self._summary_start()
        end = summary if summary is not None and summary > pos else len(data)
        self._damage(pos, end - pos, reason)
        return -1

    def _footer(self) -> tuple[int, Footer] | None:
        """(offset, record) of a footer that parses before the closing magic, else None."""
        data = self.data
        if len(data) < len(MCAP_MAGIC) * 2 + _FOOTER_BYTES or data[-8:] != MCAP_MAGIC:
            return None
        at = len(data) - len(MCAP_MAGIC) - _FOOTER_BYTES
        if data[at] != Opcode.FOOTER:
            return None
        try:
            footer = _parse(Opcode.FOOTER, data[at + 9:at + _FOOTER_BYTES])
        except (_Short, struct.error):
            return None
        assert isinstance(footer, Footer)
        return at, footer

    def _summary_start(self) -> int | None:
        found = self._footer()
        if found is None:
            return None
        at, footer = found
        start = footer.summary_start
        return start if len(MCAP_MAGIC) <= start <= at else (at if start == 0 else None)

    def _read_summary(self) -> None:
        """Schemas, channels and statistics of the summary section, if it and the footer hold."""
        data = self.data
        start = self._summary_start()
        if start is None:
            if not self.scan.complete:
                self._damage(len(data), 0, 'no footer: the file was not closed')
            return
        end = len(data) - len(MCAP_MAGIC) - _FOOTER_BYTES
        footer = self._footer()
        assert footer is not None
        crc = footer[1].summary_crc
        if crc and zlib.crc32(data[start:end + 1 + 8 + 8 + 8]) != crc:
            self._damage(start, len(data) - start, 'summary CRC mismatch')
            return
        try:
            records = _records(data, start, end)
            parsed = [_parse(op, content) for op, _, content in records]
        except (_Short, UnicodeDecodeError, struct.error, ValueError):
            self._damage(start, end - start, 'a damaged summary section')
            return
        for record in parsed:
            if isinstance(record, Schema | Channel | Statistics):
                self._keep(record)
        self.scan.complete = not self.scan.damage or self.scan.complete


def scan_mcap(path: Path) -> Scan:
    """Read every record of an .mcap file that can be read (see the module docstring).

    Raises:
        BagReaderError: the file cannot be opened or read (an OS error, not damage).
    """
    try:
        data = path.read_bytes()
    except OSError as err:
        msg = f'cannot read {path}: {err.strerror}'
        raise BagReaderError(msg) from err
    scan = _Scanner(path, data).run()
    if scan.damage:
        scan.complete = False
    scan.damage = [d if d.messages != 0 else Damage(d.offset, d.length, d.reason, None)
                   for d in scan.damage]
    return scan


def write_mcap(path: Path, scan: Scan, record: str, *, chunk_size_bytes: int,
               channels: dict[int, Channel] | None = None,
               schemas: dict[int, Schema] | None = None, profile: str = 'ros2',
               library: str = '') -> int:
    """Write what a scan found as a complete .mcap file with one new `rosbag2` record.

    Args:
        path: the file to create (it must not exist); synced to disk when written.
        scan: what to write; messages in its order, exactly as found.
        record: the new `serialized_metadata` (the scan's own rosbag2 records are not kept).
        chunk_size_bytes: uncompressed chunk size, bytes.
        channels, schemas: definitions for channel and schema ids the scan lacks.
        profile, library: the header, when the scan found none.
    Returns:
        the number of messages written (those whose channel is known).
    Raises:
        BagWriterError: the file cannot be written (no space left, ...); nothing is left.
    """
    all_schemas = {**(schemas or {}), **scan.schemas}
    all_channels = {**(channels or {}), **scan.channels}
    written = 0
    try:
        out = path.open('xb')
    except OSError as err:
        msg = f'cannot create {path}: {err.strerror}'
        raise BagWriterError(msg) from err
    try:
        with out:
            writer = McapWriter(out, chunk_size=chunk_size_bytes,
                                compression=_COMPRESSIONS.get(scan.compression,
                                                              CompressionType.ZSTD))
            header = scan.header
            writer.start(profile=header.profile if header else profile,
                         library=header.library if header else library)
            schema_ids: dict[int, int] = {}
            channel_ids: dict[int, int] = {}
            for old, channel in sorted(all_channels.items()):
                schema = all_schemas.get(channel.schema_id)
                if channel.schema_id and schema is None:
                    continue
                if schema is not None and channel.schema_id not in schema_ids:
                    schema_ids[channel.schema_id] = writer.register_schema(
                        schema.name, schema.encoding, schema.data)
                channel_ids[old] = writer.register_channel(
                    channel.topic, channel.message_encoding,
                    schema_ids.get(channel.schema_id, 0), dict(channel.metadata))
            for message in scan.messages:
                new = channel_ids.get(message.channel_id)
                if new is not None:
                    writer.add_message(new, message.log_time, message.data,
                                       message.publish_time, message.sequence)
                    written += 1
            for attachment in scan.attachments:
                writer.add_attachment(attachment.create_time, attachment.log_time,
                                      attachment.name, attachment.media_type, attachment.data)
            for meta in scan.metadata:
                if meta.name != RECORD_NAME:
                    writer.add_metadata(meta.name, dict(meta.metadata))
            writer.add_metadata(RECORD_NAME, {RECORD_KEY: record})
            writer.finish()
            out.flush()
            os.fsync(out.fileno())
    except OSError as err:
        path.unlink(missing_ok=True)
        msg = f'cannot write {path}: {err.strerror}'
        raise BagWriterError(msg) from err
    return written
