"""`crane-sim bag repair BAG`: give each .mcap file of a bag the `rosbag2` record rosbag2 reads.

rosbag2's MCAP plugin decodes a file's `rosbag2` metadata record as the bag's metadata mapping
at the root (version 9 keys). Bags written by crane_sim before that was fixed hold the
metadata.yaml form (`rosbag2_bagfile_information:` around the mapping), on which the plugin
fails. Repair rewrites, in place, each file whose record is not right: the messages are copied
byte for byte in their order into a new file beside it, checked against the old file with
mcap's reader, and only then renamed over it.

It also mends a bag whose log times mix two clocks (a recorder on simulation time that logged
the messages received before the first clock, rosout and parameter events, at their wall-clock
stamps: bag info warns about it): each message logged at a wall-clock time
(timebase.on_wall_clock) is logged at the first simulation time instead (the first /clock
message's log time, else the earliest simulation log time), as the recorder logs them now;
its bytes, publish time and order are kept. Only then are metadata.yaml's start and durations
rewritten, from the files.
"""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader

from crane_sim.bag.errors import BagReaderError, BagWriterError
from crane_sim.bag.metadata import (
    METADATA_ROOT,
    BagMetadata,
    bag_folder,
    combine_files,
    dump_record,
    file_record,
    load_yaml,
    parse_metadata,
    read_metadata,
    to_record_mapping,
    write_metadata,
)
from crane_sim.bag.scan import Scan, scan_mcap, write_mcap
from crane_sim.bag.writer import DEFAULT_CHUNK_SIZE_BYTES, PROFILE, library_name
from crane_sim.timebase import on_wall_clock

ROOT_KEYS = tuple(to_record_mapping(BagMetadata(files=(), topics=(), starting_time_ns=0,
                                                duration_ns=0, message_count=0)))
"""The root keys of a version-9 record, in rosbag2's order."""


@dataclass(frozen=True)
class RepairReport:
    """What repair_bag() did: the files rewritten and those whose record was right already;
    relogged messages moved from wall-clock log times to first_clock_ns (ns)."""

    path: Path
    rewritten: tuple[str, ...]
    unchanged: tuple[str, ...]
    relogged: int = 0
    first_clock_ns: int = 0


def record_problem(text: str, where: str) -> str | None:
    """Why a `serialized_metadata` text is not what rosbag2's plugin decodes (None: it is)."""
    try:
        doc = load_yaml(text, where)
    except BagReaderError as err:
        return str(err)
    if not isinstance(doc, dict):
        return f'{where} is not a mapping'
    if METADATA_ROOT in doc:
        return f'{where} wraps the metadata under {METADATA_ROOT}: (the metadata.yaml form)'
    missing = [k for k in ROOT_KEYS if k not in doc]
    if missing:
        return f'{where} lacks {", ".join(missing)}'
    try:
        parse_metadata(doc, where)
    except BagReaderError as err:
        return str(err)
    return None


def topic_counts(scan: Scan) -> dict[str, int]:
    """Messages per topic of every channel of a scanned file (0 for one without messages)."""
    by_channel = {cid: 0 for cid in scan.channels}
    for message in scan.messages:
        by_channel[message.channel_id] = by_channel.get(message.channel_id, 0) + 1
    counts: dict[str, int] = {}
    for cid, count in by_channel.items():
        channel = scan.channels.get(cid)
        if channel is not None:
            counts[channel.topic] = counts.get(channel.topic, 0) + count
    return counts


def _message_list(path: Path) -> list[tuple[str, int, int, int, bytes]]:
    """(topic, log time, publish time, sequence, bytes) in file order, by mcap's own reader."""
    with path.open('rb') as stream:
        return [(channel.topic, m.log_time, m.publish_time, m.sequence, m.data)
                for _s, channel, m in make_reader(stream).iter_messages(log_time_order=False)]


def rewrite_with_record(path: Path, scan: Scan, record: str,
                        relogged: dict[int, int] | None = None) -> None:
    """Replace an intact .mcap file by the same messages with a new `rosbag2` record.

    The new file is written beside the old one, its messages are compared with the old
    file's (topic, times, sequence, bytes, order), and only then is it renamed over it.
    relogged: the new log time (ns) of the messages at those positions in the file (the
    scan's messages carry it already); every other field must stay.

    Raises:
        BagWriterError: the new file cannot be written or differs; the old file is untouched.
    """
    tmp = path.with_name(path.name + '.repair.tmp')
    tmp.unlink(missing_ok=True)
    write_mcap(tmp, scan, record, chunk_size_bytes=DEFAULT_CHUNK_SIZE_BYTES, profile=PROFILE,
               library=library_name())
    try:
        expected = _message_list(path)
        for i, log_time in (relogged or {}).items():
            expected[i] = (expected[i][0], log_time, *expected[i][2:])
        same = _message_list(tmp) == expected
    except (McapError, OSError, ValueError) as err:
        tmp.unlink(missing_ok=True)
        msg = f'{path}: the rewritten file does not read back ({err}); nothing was changed'
        raise BagWriterError(msg) from err
    if not same:
        tmp.unlink(missing_ok=True)
        msg = f'{path}: the rewritten file holds other messages; nothing was changed'
        raise BagWriterError(msg)
    tmp.replace(path)
    _sync_folder(path.parent)


def _sync_folder(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def expected_records(meta: BagMetadata, scans: list[Scan]) -> list[str]:
    """The `serialized_metadata` each file of the bag should hold (see metadata.file_record)."""
    counts = [topic_counts(s) for s in scans]
    return [dump_record(file_record(meta, i, counts)) for i in range(len(scans))]


def repair_bag(path: str | Path, *, only_last: bool = False) -> RepairReport:
    """Rewrite the `rosbag2` record of each file of a bag that lacks the right one.

    A file's record is right when it decodes as rosbag2's plugin decodes it; the last file's
    must also equal metadata.yaml.

    Args:
        path: the bag folder (with metadata.yaml).
        only_last: check only the last file (after metadata.yaml was changed).
    Raises:
        BagReaderError: no bag, no metadata.yaml, or a damaged file (then run bag recover).
        BagWriterError: a file cannot be rewritten (nothing is changed then).
    """
    folder = bag_folder(path, 'repair')
    meta = read_metadata(folder)
    if not meta.files:
        msg = f'{folder}: metadata.yaml names no storage files'
        raise BagReaderError(msg)
    scans = []
    for info in meta.files:
        file = folder / info.path
        if not file.is_file():
            msg = f'{file} is missing: run: crane-sim bag recover {folder}'
            raise BagReaderError(msg)
        scan = scan_mcap(file)
        if not scan.intact:
            first = scan.damage[0] if scan.damage else None
            what = f'{first.reason} at byte {first.offset}' if first else 'not complete'
            msg = f'{file} is damaged ({what}): run: crane-sim bag recover {folder}'
            raise BagReaderError(msg)
        scans.append(scan)
    relogged, first_clock_ns = mend_clocks(scans)
    if relogged:
        meta = _meta_from_files(meta, scans)
    records = expected_records(meta, scans)
    rewritten, unchanged = [], []
    last = len(scans) - 1
    for i, scan in enumerate(scans):
        if relogged.get(i):
            rewrite_with_record(scan.path, scan, records[i], relogged[i])
            rewritten.append(scan.path.name)
            continue
        found = scan.rosbag2_records()
        where = f'{scan.path.name}: rosbag2 record'
        if i == last:
            good = bool(found) and record_problem(found[-1], where) is None and \
                parse_metadata(load_yaml(found[-1], where), where) == meta
        else:
            good = only_last or (bool(found) and record_problem(found[-1], where) is None)
        if good:
            unchanged.append(scan.path.name)
        else:
            rewrite_with_record(scan.path, scan, records[i])
            rewritten.append(scan.path.name)
    if relogged:
        write_metadata(folder, meta)
    return RepairReport(path=folder, rewritten=tuple(rewritten), unchanged=tuple(unchanged),
                        relogged=sum(len(r) for r in relogged.values()),
                        first_clock_ns=first_clock_ns)


def mend_clocks(scans: list[Scan]) -> tuple[dict[int, dict[int, int]], int]:
    """Move the messages logged at a wall-clock time to the first simulation time, in the
    scans, when a bag's log times mix the two clocks.

    Returns:
        by file index, {message position: new log time ns} of the messages moved (empty: one
        clock, nothing moved); and the first simulation time, ns (the first /clock message's
        log time, else the earliest simulation log time; 0 when nothing moved).
    """
    times = [m.log_time for scan in scans for m in scan.messages]
    if not times or not on_wall_clock(max(times)) or on_wall_clock(min(times)):
        return {}, 0
    clocks = [m.log_time for scan in scans for m in scan.messages
              if not on_wall_clock(m.log_time) and
              scan.channels.get(m.channel_id) is not None and
              scan.channels[m.channel_id].topic.endswith('/clock')]
    first = min(clocks) if clocks else min(t for t in times if not on_wall_clock(t))
    moved: dict[int, dict[int, int]] = {}
    for i, scan in enumerate(scans):
        for k, message in enumerate(scan.messages):
            if on_wall_clock(message.log_time):
                scan.messages[k] = dataclasses.replace(message, log_time=first)
                moved.setdefault(i, {})[k] = first
    return moved, first


def _meta_from_files(meta: BagMetadata, scans: list[Scan]) -> BagMetadata:
    """meta with each file's start and duration, and the bag's, from the scans' log times."""
    files = []
    for info, scan in zip(meta.files, scans, strict=True):
        times = [m.log_time for m in scan.messages]
        start = min(times) if times else info.starting_time_ns
        files.append(dataclasses.replace(info, starting_time_ns=start,
                                         duration_ns=max(times) - start if times else 0))
    start, duration, _count = combine_files(files)
    return dataclasses.replace(meta, files=tuple(files), starting_time_ns=start,
                               duration_ns=duration)
