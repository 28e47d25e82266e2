"""Recovery of a bag whose recording was killed (SIGKILL, power loss): no metadata.yaml, and
the last .mcap file without its summary and footer.

Each damaged .mcap file is read record by record up to the last complete chunk; the messages
found are written to a complete .mcap file that replaces it. Then metadata.yaml is written from
the summaries of all files. Messages of the chunk being filled when the recorder died are lost
(the recorder flushes its chunk every `flush_period_s`, so at most that much).
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import IO

from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from crane_sim.bag.errors import BagReaderError
from crane_sim.bag.metadata import METADATA_FILE, ROS_DISTRO, write_metadata
from crane_sim.bag.reader import CORRUPTION_ERRORS, MCAP_MAGIC, metadata_from_summaries, open_mcap
from crane_sim.bag.writer import COMPRESSIONS, DEFAULT_CHUNK_SIZE_BYTES, PROFILE, library_name

_INDEX = re.compile(r'_(\d+)\.mcap$')


@dataclass(frozen=True)
class RecoveryReport:
    """What recover_bag() did.

    Attributes:
        path: the bag folder.
        rebuilt_files: .mcap files that were truncated or damaged and were rewritten.
        message_count: messages in the bag after recovery.
        dropped_bytes: bytes of the damaged files past their last complete record.
        already_complete: the bag needed nothing (metadata.yaml and every file were fine).
    """

    path: Path
    rebuilt_files: tuple[str, ...]
    message_count: int
    dropped_bytes: int
    already_complete: bool


@dataclass
class _Salvage:
    header: Header | None
    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    messages: list[Message]
    compression: str
    good_bytes: int


def _mcap_files(folder: Path) -> list[Path]:
    files = [p for p in folder.iterdir() if p.suffix == '.mcap' and p.is_file()]

    def order(path: Path) -> tuple[int, str]:
        match = _INDEX.search(path.name)
        return (int(match.group(1)) if match else -1, path.name)

    return sorted(files, key=order)


def _salvage(stream: IO[bytes]) -> _Salvage:
    """Read complete records until the first incomplete or damaged one."""
    found = _Salvage(header=None, schemas={}, channels={}, messages=[], compression='zstd',
                     good_bytes=0)
    if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        return found
    found.good_bytes = len(MCAP_MAGIC)
    records = StreamReader(stream, skip_magic=True, emit_chunks=True, validate_crcs=True)
    try:
        for record in records.records:
            if isinstance(record, Chunk):
                inner = breakup_chunk(record, validate_crc=True)
                found.compression = record.compression or 'none'
            elif isinstance(record, DataEnd | Footer):
                break
            else:
                inner = [record]
            for item in inner:
                if isinstance(item, Header):
                    found.header = item
                elif isinstance(item, Schema):
                    found.schemas[item.id] = item
                elif isinstance(item, Channel):
                    found.channels[item.id] = item
                elif isinstance(item, Message):
                    found.messages.append(item)
            found.good_bytes = stream.tell()
    except (*CORRUPTION_ERRORS, OSError):
        pass  # the end of what survived: keep everything before it
    return found


def _rebuild(path: Path) -> int:
    """Rewrite a damaged .mcap file from its complete records; returns the bytes dropped."""
    size = path.stat().st_size
    with path.open('rb') as stream:
        found = _salvage(stream)
    tmp = path.with_name(path.name + '.recovering')
    with tmp.open('wb') as out:
        writer = McapWriter(out, chunk_size=DEFAULT_CHUNK_SIZE_BYTES,
                            compression=COMPRESSIONS.get(found.compression,
                                                         CompressionType.ZSTD))
        writer.start(profile=found.header.profile if found.header else PROFILE,
                     library=found.header.library if found.header else library_name())
        schema_ids = {old: writer.register_schema(s.name, s.encoding, s.data)
                      for old, s in sorted(found.schemas.items())}
        channel_ids = {
            old: writer.register_channel(c.topic, c.message_encoding,
                                         schema_ids.get(c.schema_id, 0), dict(c.metadata))
            for old, c in sorted(found.channels.items())}
        for message in found.messages:
            channel_id = channel_ids.get(message.channel_id)
            if channel_id is not None:
                writer.add_message(channel_id, message.log_time, message.data,
                                   message.publish_time, message.sequence)
        writer.finish()
        out.flush()
        os.fsync(out.fileno())
    tmp.replace(path)
    return size - found.good_bytes


def recover_bag(path: str | Path) -> RecoveryReport:
    """Make a killed recording a complete bag again (see the module docstring).

    Args:
        path: the bag folder (holding NAME_0.mcap, NAME_1.mcap, ...).

    Returns:
        what was rebuilt and how many messages the bag holds now.

    Raises:
        BagReaderError: the folder does not exist or holds no .mcap file.
    """
    folder = Path(path)
    if not folder.is_dir():
        msg = f'bag folder {folder} does not exist' if not folder.exists() else \
            f'{folder} is not a bag folder (recover takes the folder of metadata.yaml)'
        raise BagReaderError(msg)
    files = _mcap_files(folder)
    if not files:
        msg = f'{folder} holds no .mcap file: nothing to recover'
        raise BagReaderError(msg)
    rebuilt = []
    dropped = 0
    opened = []
    try:
        for file in files:
            try:
                opened.append(open_mcap(file))
            except BagReaderError:
                dropped += _rebuild(file)
                rebuilt.append(file.name)
                opened.append(open_mcap(file))
        meta = metadata_from_summaries(opened)
    finally:
        for file in opened:
            file.stream.close()
    has_metadata = (folder / METADATA_FILE).is_file()
    if not rebuilt and has_metadata:
        return RecoveryReport(path=folder, rebuilt_files=(), message_count=meta.message_count,
                              dropped_bytes=0, already_complete=True)
    final = replace(meta, ros_distro=ROS_DISTRO,
                    custom_data={'recovered_files': ','.join(rebuilt)} if rebuilt else {})
    write_metadata(folder, final)
    return RecoveryReport(path=folder, rebuilt_files=tuple(rebuilt),
                          message_count=final.message_count, dropped_bytes=dropped,
                          already_complete=False)

