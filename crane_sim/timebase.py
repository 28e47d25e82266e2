"""Time in crane_sim: integer nanoseconds, as ROS stamps and bags keep it. The one home of the
nanoseconds per second and of the conversions between seconds, stamps and nanoseconds."""
from __future__ import annotations

from typing import Any

NS = 1_000_000_000
"""Nanoseconds per second."""


def to_ns(t_s: float) -> int:
    """Seconds to integer nanoseconds, rounded."""
    return int(round(t_s * NS))


def stamp_ns(stamp: Any) -> int:
    """A builtin_interfaces/Time (sec, nanosec) as integer nanoseconds."""
    return int(stamp.sec) * NS + int(stamp.nanosec)


def ns_stamp(t_ns: int) -> dict[str, int]:
    """Integer nanoseconds as the fields of a builtin_interfaces/Time."""
    sec, nanosec = divmod(int(t_ns), NS)
    return {'sec': sec, 'nanosec': nanosec}
