"""`crane-sim bag recover BAG`: a complete bag from a damaged or unfinished one, beside it.

A killed recording (SIGKILL, power loss, a full disk) leaves no metadata.yaml and a last .mcap
file without summary or footer; a damaged disk or copy leaves flipped or missing bytes anywhere.
Recovery scans every .mcap file of the bag record by record (crane_sim.bag.scan): every chunk
that is intact is kept, whatever else is damaged (the header, another chunk, the indexes, the
summary, the footer), and the scan searches the bytes for the next valid chunk when the framing
is lost. The messages found are written, byte for byte and in their order, into a NEW bag
beside the original (`BAG_recovered` unless told otherwise), with complete .mcap files, their
`rosbag2` records and metadata.yaml. The original is never changed. What could not be read is
reported (file, byte range, reason, messages lost where the file's indexes say).
"""
from __future__ import annotations

import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

from mcap.records import Channel, Schema

from crane_sim.bag.errors import BagReaderError, BagWriterError
from crane_sim.bag.metadata import (
    ROS_DISTRO,
    BagMetadata,
    FileInfo,
    TopicInfo,
    bag_folder,
    combine_files,
    dump_record,
    file_record,
    parse_qos_profiles,
    read_metadata,
    write_metadata,
)
from crane_sim.bag.reader import BagReader
from crane_sim.bag.repair import topic_counts
from crane_sim.bag.scan import Scan, scan_mcap, write_mcap
from crane_sim.bag.writer import DEFAULT_CHUNK_SIZE_BYTES, PROFILE, library_name
from crane_sim.output_path import check_output

_INDEX = re.compile(r'_(\d+)\.mcap$')
RECOVERED_SUFFIX = '_recovered'
RECOVERED_KEY = 'crane_sim.recovered_from'
"""custom_data key of a recovered bag: the bag it was recovered from, and what was dropped."""


@dataclass(frozen=True)
class RecoveryReport:
    """What recover_bag() did.

    Attributes:
        source: the damaged bag folder (unchanged).
        path: the recovered bag folder (== source when nothing needed recovery).
        rebuilt_files: files of source that were damaged or unfinished.
        message_count: messages in the recovered bag.
        dropped: one line per stretch that could not be read (file, bytes, reason, messages).
        dropped_messages: messages known lost (from the files' indexes and statistics).
        dropped_bytes: bytes of the damaged stretches.
        already_complete: the bag needed nothing (metadata.yaml and every file were fine).
    """

    source: Path
    path: Path
    rebuilt_files: tuple[str, ...]
    message_count: int
    dropped: tuple[str, ...]
    dropped_messages: int
    dropped_bytes: int
    already_complete: bool


def _mcap_files(folder: Path) -> list[Path]:
    """The bag's .mcap files: those metadata.yaml names (in its order), then any others."""
    named: list[Path] = []
    try:
        named = [folder / f.path for f in read_metadata(folder).files
                 if f.path.endswith('.mcap')]
    except BagReaderError:
        pass
    others = [p for p in folder.iterdir() if p.suffix == '.mcap' and p.is_file()
              and p not in named]

    def order(path: Path) -> tuple[int, str]:
        match = _INDEX.search(path.name)
        return (int(match.group(1)) if match else -1, path.name)

    return [p for p in named if p.is_file()] + sorted(others, key=order)


def _topics(scans: list[Scan], counts: list[dict[str, int]],
            pool: dict[int, Channel], schemas: dict[int, Schema]) -> tuple[TopicInfo, ...]:
    topics: dict[str, TopicInfo] = {}
    totals: dict[str, int] = {}
    for per_file in counts:
        for name, count in per_file.items():
            totals[name] = totals.get(name, 0) + count
    for scan in scans:
        for channel in {**pool, **scan.channels}.values():
            if channel.topic in topics or channel.topic not in totals:
                continue
            schema = scan.schemas.get(channel.schema_id) or schemas.get(channel.schema_id)
            try:
                qos = tuple(parse_qos_profiles(channel.metadata.get('offered_qos_profiles')))
            except BagReaderError:
                qos = ()
            topics[channel.topic] = TopicInfo(
                name=channel.topic, msgtype=schema.name if schema else '',
                serialization_format=channel.message_encoding, offered_qos_profiles=qos,
                type_description_hash=channel.metadata.get('topic_type_hash', ''),
                message_count=totals[channel.topic])
    return tuple(topics.values())


def _file_info(name: str, scan: Scan, known: set[int]) -> FileInfo:
    times = [m.log_time for m in scan.messages if m.channel_id in known]
    start = min(times, default=0)
    return FileInfo(path=name, starting_time_ns=start,
                    duration_ns=max(times, default=0) - start, message_count=len(times))


def _describe(scan: Scan) -> list[str]:
    lines = []
    for d in scan.damage:
        lost = 'messages lost: unknown' if d.messages is None else f'{d.messages} messages lost'
        lines.append(f'{scan.path.name}: bytes {d.offset}-{d.offset + d.length}: {d.reason} '
                     f'({lost})')
    return lines


def recover_bag(path: str | Path, output: str | Path | None = None) -> RecoveryReport:
    """Write a complete bag of every readable message of a damaged bag (module docstring).

    Args:
        path: the bag folder (holding NAME_0.mcap, NAME_1.mcap, ...); never changed.
        output: the new bag folder; default `path` + '_recovered' beside it. Must not exist.

    Returns:
        what was recovered and what was dropped.

    Raises:
        BagReaderError: no such folder, or it holds no .mcap file.
        BagWriterError: output exists already, or cannot be written (a full disk): then
            nothing of it is left behind and the original is untouched.
        OutputError: output cannot be written at all (a read-only place, a file in the way).
    """
    folder = bag_folder(path, 'recover')
    files = _mcap_files(folder)
    if not files:
        msg = f'{folder} holds no .mcap file: nothing to recover'
        raise BagReaderError(msg)
    scans = [scan_mcap(f) for f in files]
    damaged = tuple(s.path.name for s in scans if not s.intact)
    dropped = tuple(line for s in scans for line in _describe(s))
    lost_known = sum(d.messages or 0 for s in scans for d in s.damage)
    lost_known = max(lost_known, sum(s.lost_messages() or 0 for s in scans))
    dropped_bytes = sum(d.length for s in scans for d in s.damage)
    if not damaged and _complete(folder, scans):
        return RecoveryReport(source=folder, path=folder, rebuilt_files=(),
                              message_count=sum(len(s.messages) for s in scans), dropped=(),
                              dropped_messages=0, dropped_bytes=0, already_complete=True)
    target = Path(output) if output is not None else \
        folder.with_name(folder.name + RECOVERED_SUFFIX)
    if target.exists():
        msg = (f'{target} exists already: not overwriting it (remove it, or give another '
               'output folder)')
        raise BagWriterError(msg)
    check_output(target, 'the recovered bag (--output)', folder=True)
    pool = {cid: c for s in scans for cid, c in s.channels.items()}
    schemas = {sid: sc for s in scans for sid, sc in s.schemas.items()}
    kept: list[tuple[Path, Scan]] = []
    for scan in scans:
        known = {cid for cid in {**pool, **scan.channels}}
        scan.messages = [m for m in scan.messages if m.channel_id in known]
        scan.channels = {**{cid: c for cid, c in pool.items() if any(
            m.channel_id == cid for m in scan.messages)}, **scan.channels}
        if scan.messages or scan.channels:
            kept.append((target / scan.path.name, scan))
    if not any(s.messages for _, s in kept):
        first = dropped[0] if dropped else 'no messages'
        msg = (f'{folder}: not one readable message in its .mcap files ({first}): nothing to '
               'recover')
        raise BagReaderError(msg)
    counts = [topic_counts(s) for _, s in kept]
    infos = [_file_info(p.name, s, set(s.channels)) for p, s in kept]
    start, duration, count = combine_files(infos)
    custom = {}
    try:
        custom = dict(read_metadata(folder).custom_data)
    except BagReaderError:
        pass
    custom[RECOVERED_KEY] = (f'{folder.name}: rebuilt {", ".join(damaged) or "metadata.yaml"}'
                             f'; {len(dropped)} damaged stretch(es), {dropped_bytes} bytes, '
                             f'{lost_known} messages known lost')
    meta = BagMetadata(files=tuple(infos), topics=_topics([s for _, s in kept], counts, pool,
                                                            schemas),
                       starting_time_ns=start, duration_ns=duration, message_count=count,
                       ros_distro=ROS_DISTRO, custom_data=custom)
    _write(target, kept, meta, counts, pool, schemas)
    return RecoveryReport(source=folder, path=target, rebuilt_files=damaged,
                          message_count=count, dropped=dropped, dropped_messages=lost_known,
                          dropped_bytes=dropped_bytes, already_complete=False)


def _complete(folder: Path, scans: list[Scan]) -> bool:
    """metadata.yaml is there and agrees with the (intact) files' message counts."""
    try:
        meta = read_metadata(folder)
    except BagReaderError:
        return False
    by_name = {s.path.name: len(s.messages) for s in scans}
    return {f.path: f.message_count for f in meta.files} == by_name and \
        meta.message_count == sum(by_name.values())


def _write(target: Path, kept: list[tuple[Path, Scan]], meta: BagMetadata,
           counts: list[dict[str, int]], pool: dict[int, Channel],
           schemas: dict[int, Schema]) -> None:
    """Write the recovered bag; on any failure remove it whole and raise BagWriterError."""
    try:
        target.mkdir(parents=True)
    except OSError as err:
        msg = f'cannot create {target}: {err.strerror}; the original bag is untouched'
        raise BagWriterError(msg) from err
    try:
        for i, (path, scan) in enumerate(kept):
            record = dump_record(file_record(meta, i, counts))
            write_mcap(path, scan, record, chunk_size_bytes=DEFAULT_CHUNK_SIZE_BYTES,
                       channels=pool, schemas=schemas, profile=PROFILE, library=library_name())
        write_metadata(target, meta)
        with BagReader(target) as check:
            found = sum(1 for _ in check.messages())
        if found != meta.message_count:
            msg = f'{target} reads back {found} messages, not {meta.message_count}'
            raise BagWriterError(msg)
    except (BagWriterError, BagReaderError, OSError) as err:
        shutil.rmtree(target, ignore_errors=True)
        reason = err.strerror if isinstance(err, OSError) else str(err)
        msg = f'cannot write the recovered bag {target}: {reason}; nothing of it is left, ' \
            'the original bag is untouched'
        raise BagWriterError(msg) from err
    fd = os.open(target, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)

