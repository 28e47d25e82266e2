"""What `ros2 bag info` shows about a bag: files, size, storage, duration, start, end, topics;
and whether metadata.yaml agrees with the .mcap files (counts, times, types, files, records)."""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from crane_sim.bag.metadata import METADATA_FILE, RECORD_KEY, RECORD_NAME, BagMetadata, TopicInfo
from crane_sim.bag.reader import CORRUPTION_ERRORS, BagReader, McapFile
from crane_sim.timebase import NS, on_wall_clock


@dataclass(frozen=True)
class BagInfo:
    """Summary of a bag; times in ns since the epoch of the recorded clock, sizes in bytes."""

    path: Path
    files: tuple[str, ...]
    size_bytes: int
    storage_identifier: str
    ros_distro: str
    start_ns: int
    end_ns: int
    duration_ns: int
    message_count: int
    topics: tuple[TopicInfo, ...]
    problems: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()


def bag_info(path: str | Path) -> BagInfo:
    """Read the summary of a bag folder or .mcap file, and check metadata.yaml against it.

    Raises:
        BagError: missing, truncated or corrupted bag (one-line message).
    """
    with BagReader(path) as reader:
        meta = reader.metadata
        files = reader.open_files()
        problems = metadata_problems(reader.path, meta, files) if reader.path.is_dir() else []
        warnings = []
        mixed = mixed_clocks(reader.start_time_ns, reader.end_time_ns)
        if mixed:
            warnings.append(mixed)
        return BagInfo(
            path=reader.path, files=tuple(p.name for p in reader.files),
            size_bytes=sum(p.stat().st_size for p in reader.files),
            storage_identifier=meta.storage_identifier, ros_distro=meta.ros_distro,
            start_ns=reader.start_time_ns, end_ns=reader.end_time_ns,
            duration_ns=reader.duration_ns, message_count=reader.message_count,
            topics=reader.topics, problems=tuple(problems), warnings=tuple(warnings))


def mixed_clocks(start_ns: int, end_ns: int) -> str | None:
    """Why a bag's log times from start_ns to end_ns mix the simulation clock and the wall
    clock (timebase.WALL_CLOCK_FLOOR_NS between them), or None: one clock.

    A recorder on simulation time that logged the messages received before the first clock
    (rosout, parameter events) at their wall-clock stamps leaves such a bag: its duration
    then spans decades.
    """
    if on_wall_clock(start_ns) or not on_wall_clock(end_ns):
        return None
    return (f'the log times mix two clocks: from {start_ns / NS:.3f} s (simulation time) to '
            f'{format_time(end_ns)} (wall clock), so the duration means nothing; '
            'run: crane-sim bag repair (it logs the wall-clock messages at the first '
            'simulation time)')


def _record_problem(file: McapFile) -> str | None:
    from crane_sim.bag.repair import record_problem
    where = f'{file.path.name}: rosbag2 record'
    try:
        records = [m for m in file.reader.iter_metadata() if m.name == RECORD_NAME]
    except CORRUPTION_ERRORS as err:
        return f'{where} does not read ({type(err).__name__})'
    if not records:
        return f'{file.path.name} has no rosbag2 record (rosbag2 then reads no metadata)'
    problem = record_problem(records[-1].metadata.get(RECORD_KEY, ''), where)
    return None if problem is None else f'{problem} (run: crane-sim bag repair)'


def metadata_problems(folder: Path, meta: BagMetadata, files: list[McapFile]) -> list[str]:
    """Where metadata.yaml disagrees with the .mcap files' summaries, one line each.

    Checked: each file's message count, start and duration; each topic's count and type;
    topics in one but not the other; the totals; .mcap files metadata.yaml does not name;
    each file's `rosbag2` record.
    """
    out = []
    where = METADATA_FILE
    topic_counts: dict[str, int] = {}
    topic_types: dict[str, str] = {}
    for info, file in zip(meta.files, files, strict=True):
        stats = file.summary.statistics
        if stats is None:
            out.append(f'{info.path} has no statistics record')
            continue
        found = (stats.message_count, stats.message_start_time if stats.message_count else 0,
                 stats.message_end_time - stats.message_start_time if stats.message_count
                 else 0)
        given = (info.message_count, info.starting_time_ns, info.duration_ns)
        for label, a, b in zip(('message_count', 'starting_time', 'duration'), given, found,
                               strict=True):
            if a != b and not (label != 'message_count' and info.message_count == 0):
                out.append(f'{where}: {info.path} {label} {a}, but the file holds {b}')
        for cid, channel in file.summary.channels.items():
            count = stats.channel_message_counts.get(cid, 0)
            topic_counts[channel.topic] = topic_counts.get(channel.topic, 0) + count
            schema = file.summary.schemas.get(channel.schema_id)
            topic_types.setdefault(channel.topic, schema.name if schema else '')
        problem = _record_problem(file)
        if problem:
            out.append(problem)
    for topic in meta.topics:
        if topic.name not in topic_counts:
            out.append(f'{where}: topic {topic.name} is in no .mcap file')
            continue
        if topic.message_count != topic_counts[topic.name]:
            out.append(f'{where}: {topic.name} message_count {topic.message_count}, but the '
                       f'files hold {topic_counts[topic.name]}')
        if topic.msgtype != topic_types[topic.name]:
            out.append(f'{where}: {topic.name} type {topic.msgtype}, but the files hold '
                       f'{topic_types[topic.name] or "no schema"}')
    named = {t.name for t in meta.topics}
    out += [f'{where}: topic {t} of the files is not listed' for t in topic_counts
            if t not in named]
    total = sum(f.message_count for f in meta.files)
    if meta.message_count != total or meta.message_count != sum(topic_counts.values()):
        out.append(f'{where}: message_count {meta.message_count}, but the files hold '
                   f'{sum(topic_counts.values())}')
    used = [f for f in meta.files if f.message_count]
    if used:
        start = min(f.starting_time_ns for f in used)
        end = max(f.starting_time_ns + f.duration_ns for f in used)
        if (meta.starting_time_ns, meta.duration_ns) != (start, end - start):
            out.append(f'{where}: starting_time {meta.starting_time_ns} and duration '
                       f'{meta.duration_ns} disagree with its files ({start}, {end - start})')
    listed = {folder / f.path for f in meta.files}
    out += [f'{p.name} is in the bag folder but not in {where}' for p in
            sorted(folder.glob('*.mcap')) if p not in listed]
    return out


def format_size(size_bytes: int) -> str:
    """A size as rosbag2 prints it: '16.8 KiB'."""
    if size_bytes < 1024:
        return f'{size_bytes} B'
    value = size_bytes / 1024
    for unit in ('KiB', 'MiB'):
        if value < 1024:
            return f'{value:.1f} {unit}'
        value /= 1024
    return f'{value:.1f} GiB'


def format_time(ns: int) -> str:
    """A time as rosbag2 prints it: 'May  2 2024 10:09:34.042131958 (1714637374.042131958)'."""
    sec, nsec = divmod(ns, NS)
    date = time.strftime('%b %e %Y %H:%M:%S', time.localtime(sec))
    return f'{date}.{nsec:09d} ({sec}.{nsec:09d})'


def format_bag_info(info: BagInfo) -> str:
    """The text of `ros2 bag info` for a bag."""
    pad = ' ' * 19
    sec, nsec = divmod(info.duration_ns, NS)
    lines = [
        f'Files:             {(chr(10) + pad).join(info.files)}',
        f'Bag size:          {format_size(info.size_bytes)}',
        f'Storage id:        {info.storage_identifier}',
        f'ROS Distro:        {info.ros_distro or "unknown"}',
        f'Duration:          {sec}.{nsec:09d}s',
        f'Start:             {format_time(info.start_ns)}',
        f'End:               {format_time(info.end_ns)}',
        f'Messages:          {info.message_count}',
    ]
    topics = [f'Topic: {t.name} | Type: {t.msgtype} | Count: {t.message_count} | '
              f'Serialization Format: {t.serialization_format}' for t in info.topics]
    lines.append('Topic information: ' + (('\n' + pad).join(topics)))
    lines.append('Services:          0')
    lines.append('Service information: ')
    for warning in info.warnings:
        lines.append(f'Warning:           {warning}')
    if info.problems:
        lines.append(f'Disagreements:     {len(info.problems)} (metadata.yaml against the files)')
        lines += [pad + p for p in info.problems]
    return '\n'.join(lines)
