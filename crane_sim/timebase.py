"""Time in crane_sim: integer nanoseconds, as ROS stamps and bags keep it. The one home of the
nanoseconds per second and of the conversions between seconds, stamps and nanoseconds."""
from __future__ import annotations

from typing import Any

NS = 1_000_000_000
"""Nanoseconds per second."""
WALL_CLOCK_FLOOR_NS = 946_684_800 * NS
"""2000-01-01 00:00 UTC, ns since the epoch: a time at or after it is on the wall clock, one
before it on simulation time (a simulated run would have to last 30 years to reach it). The
recorder holds a message stamped so late until the first clock; bag info and bag repair tell
the two clocks apart in a bag's log times by it."""


def on_wall_clock(t_ns: int) -> bool:
    """Whether a time (ns) is a wall-clock time rather than a simulation time."""
    return t_ns >= WALL_CLOCK_FLOOR_NS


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
