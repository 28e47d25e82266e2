"""Log lines at most once a period that still account for every event they stand for.

rclpy's throttle_duration_sec drops the lines inside the period without a trace; a Throttle
counts them, and the next line it lets through says how many it stands for.
"""
from __future__ import annotations


class Throttle:
    """Counts events of one kind and lets a log line through at most once every period_s.

    Args:
        period_s: the shortest time between two lines, s (of whatever clock `now` reads).
    """

    def __init__(self, period_s: float = 1.0) -> None:
        self.period_s = period_s
        self.total = 0
        """Every event noted."""
        self._unsaid = 0
        self._said_at: float | None = None

    def note(self, line: str, now_s: float) -> str | None:
        """Count one event; the line to log now (None: inside the period, counted for the
        next line).

        Args:
            line: what the event was.
            now_s: the time now, s.
        Returns:
            line, with how many events it stands for when it is more than this one, or None.
        """
        self.total += 1
        self._unsaid += 1
        if self._said_at is not None and now_s - self._said_at < self.period_s:
            return None
        count, self._unsaid, self._said_at = self._unsaid, 0, now_s
        if count == 1:
            return f'{line} ({self.total} so far)'
        return (f'{line} (this line stands for {count}: {count - 1} more since the last line; '
                f'{self.total} so far)')
