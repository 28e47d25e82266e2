"""Wall-clock deadlines of a crane stepped at a real-time factor.

The step from simulation time t_k is due at the wall time anchor + (t_k + step - t_anchor) /
factor. A late step is taken at once, so the deadlines do not drift; more than CATCH_UP_STEPS
behind (a stall, a loaded machine), the pacer re-anchors instead of racing to catch up.
Waiting for a deadline serves the caller's callbacks until SPIN_MARGIN_S before it, sleeps, and
waits out the last BUSY_WAIT_S on the clock, for a low jitter.
"""
from __future__ import annotations

import time
from collections.abc import Callable

from crane_sim.timebase import NS

SPIN_MARGIN_S = 0.002
"""Callbacks are served until this long before a step's deadline, s; then the pacer sleeps."""
BUSY_WAIT_S = 0.0003
"""... and waits out the last BUSY_WAIT_S on the clock, s."""
CATCH_UP_STEPS = 10
"""More than this many steps behind its deadline, the pacer re-anchors at the present."""
MAX_SERVE_S = 0.1
"""Longest single serve or sleep of a wait, s: a long wait (a slow factor) is taken in slices,
each ending with a look at whether the step is still due, so every wait is bounded."""


class Pacer:
    """Deadlines of the steps of a run at a real-time factor (simulated s per wall s).

    Args:
        clock: wall clock, s (default time.perf_counter).
        sleep: sleeps its argument, s (default time.sleep).
    """

    def __init__(self, *, clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self._clock = clock
        self._sleep = sleep
        self._anchor: tuple[float, int] | None = None

    @property
    def anchored(self) -> bool:
        """False after restart() until the next deadline() anchors the pace again."""
        return self._anchor is not None

    def restart(self) -> None:
        """Pace afresh from the next step (start, resume, reset, a changed factor)."""
        self._anchor = None

    def deadline(self, t_ns: int, step_ns: int, factor: float) -> float:
        """The wall time (clock s) at which the step from t_ns (ns, step_ns long) is due.

        Anchors at the present when not anchored, or when the step is more than
        CATCH_UP_STEPS steps late.
        """
        if factor <= 0.0:
            raise ValueError(f'real-time factor {factor!r}: a paced run needs a factor > 0')
        now = self._clock()
        late_s = CATCH_UP_STEPS * step_ns / NS / factor
        if self._anchor is None or now - self._due(t_ns, step_ns, factor) > late_s:
            self._anchor = (now, t_ns)
        return self._due(t_ns, step_ns, factor)

    def _due(self, t_ns: int, step_ns: int, factor: float) -> float:
        assert self._anchor is not None
        wall, anchor_ns = self._anchor
        return wall + (t_ns + step_ns - anchor_ns) / NS / factor

    def wait(self, deadline: float, serve: Callable[[float], None],
             go_on: Callable[[], bool]) -> bool:
        """Wait until deadline (clock s), serving callbacks on the way.

        Args:
            deadline: from deadline().
            serve: serves callbacks for at most its argument, s (an executor's spin_once).
            go_on: whether the step is still to be taken (checked after each serve).
        Returns:
            True at the deadline; False as soon as go_on() is false or a callback called
            restart() (the caller decides afresh).

        A step already due is still preceded by one serve(0.0): a crane that cannot keep up
        with its factor keeps serving its services and parameters, as a free-running one does.
        """
        served = False
        while True:
            remaining = deadline - self._clock()
            if remaining > SPIN_MARGIN_S or not served:
                serve(max(0.0, min(remaining - SPIN_MARGIN_S, MAX_SERVE_S)))
                served = True
                if not go_on() or self._anchor is None:
                    return False
            elif remaining > BUSY_WAIT_S:
                self._sleep(min(remaining - BUSY_WAIT_S, MAX_SERVE_S))
            elif remaining <= 0.0:
                return True
