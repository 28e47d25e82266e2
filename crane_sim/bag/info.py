"""What `ros2 bag info` shows about a bag: files, size, storage, duration, start, end, topics."""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from crane_sim.bag.metadata import TopicInfo
from crane_sim.bag.reader import BagReader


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


def bag_info(path: str | Path) -> BagInfo:
    """Read the summary of a bag folder or .mcap file.

    Raises:
        BagError: missing, truncated or corrupted bag (one-line message).
    """
    with BagReader(path) as reader:
        meta = reader.metadata
        return BagInfo(
            path=reader.path, files=tuple(p.name for p in reader.files),
            size_bytes=sum(p.stat().st_size for p in reader.files),
            storage_identifier=meta.storage_identifier, ros_distro=meta.ros_distro,
            start_ns=reader.start_time_ns, end_ns=reader.end_time_ns,
            duration_ns=reader.duration_ns, message_count=reader.message_count,
            topics=reader.topics)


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
    sec, nsec = divmod(ns, 1_000_000_000)
    date = time.strftime('%b %e %Y %H:%M:%S', time.localtime(sec))
    return f'{date}.{nsec:09d} ({sec}.{nsec:09d})'


def format_bag_info(info: BagInfo) -> str:
    """The text of `ros2 bag info` for a bag."""
    pad = ' ' * 19
    sec, nsec = divmod(info.duration_ns, 1_000_000_000)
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
    return '\n'.join(lines)
