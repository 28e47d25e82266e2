"""Step statistics of the crane_dynamics node, as its diagnostics report them.

Periods are the wall time between the starts of consecutive steps (a pause, a failure or a
wait that the caller leaves out with break_period() is not a period); jitter is a period's
distance from the paced period step / real_time_factor. Costs are the wall time of one step's
integration and of the whole step (integration plus publishing), collected per diagnostics
window. The wait before a step is reported in two parts: the wall time a lockstep crane waited
for the step's command (command_wait), and the wall time from then until the step's paced
deadline (pacing_wait): a crane paced at real time that has its command at once waits about a
period for the pace, not for the command. The achieved rate and real-time factor are measured
over the window since the last figures() call.
"""
from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable

import numpy as np

from crane_sim.timebase import NS

PERIOD_WINDOW = 100_000
"""Step periods kept for the period and jitter percentiles (the latest ones)."""
COST_WINDOW = 1000
"""Step costs kept per diagnostics window (the latest ones)."""


class StepStats:
    """Periods, jitter and costs of the steps, and the rate achieved.

    Args:
        clock: wall clock, s (default time.perf_counter).
    """

    def __init__(self, *, clock: Callable[[], float] = time.perf_counter) -> None:
        self._clock = clock
        self._periods: deque[float] = deque(maxlen=PERIOD_WINDOW)
        self._step_costs: deque[float] = deque(maxlen=COST_WINDOW)
        self._integrate_costs: deque[float] = deque(maxlen=COST_WINDOW)
        self._waits: deque[float] = deque(maxlen=COST_WINDOW)
        self._paced: deque[float] = deque(maxlen=COST_WINDOW)
        self.reset()

    def reset(self) -> None:
        """Forget everything: a new model from t = 0."""
        self.steps = 0
        self.achieved_rate_hz = 0.0
        self.achieved_factor = 0.0
        self._last_start: float | None = None
        self._window = (self._clock(), 0, 0)   # wall s, steps, sim ns at the window start
        self._costs = {'step_cost_ms_mean': 0.0, 'step_cost_ms_max': 0.0,
                       'integrate_cost_ms_mean': 0.0, 'command_wait_ms_mean': 0.0,
                       'command_wait_ms_max': 0.0, 'pacing_wait_ms_mean': 0.0,
                       'pacing_wait_ms_max': 0.0}   # of the last window with steps
        self._periods.clear()
        self._step_costs.clear()
        self._integrate_costs.clear()
        self._waits.clear()
        self._paced.clear()

    def break_period(self) -> None:
        """The next step start is not measured from the last one (paused, failed, resumed)."""
        self._last_start = None

    def step_started(self) -> float:
        """A step starts now; returns the clock reading (s), to pass to step_done()."""
        now = self._clock()
        if self._last_start is not None:
            self._periods.append(now - self._last_start)
        self._last_start = now
        return now

    def step_done(self, started: float, integrated: float, waited: float = 0.0,
                  paced: float = 0.0) -> None:
        """The step begun at started (clock s) was integrated at integrated and is done now;
        before it began, the crane had waited waited s for its command (lockstep), then paced s
        for its deadline (paced at a real-time factor)."""
        self.steps += 1
        self._waits.append(waited)
        self._paced.append(paced)
        self._integrate_costs.append(integrated - started)
        self._step_costs.append(self._clock() - started)

    def figures(self, t_ns: int, step_ns: int, factor: float) -> dict[str, float]:
        """The diagnostics figures; starts a new window (rates and costs).

        Args:
            t_ns: simulation time now, ns.
            step_ns: the step, ns.
            factor: the target real-time factor (0: free running, no jitter figures).
        Returns:
            achieved_rate_hz, real_time_factor, step_cost_ms_mean/max,
            integrate_cost_ms_mean and command_wait_ms_mean/max (the wall time a lockstep
            crane waited for each step's command), pacing_wait_ms_mean/max (the wall time it
            then waited for the step's paced deadline) over the window (the last window's with
            steps when no step was taken in this one: paused, waiting),
            step_period_ms_p50/p99/max, step_period_samples and
            step_jitter_ms_p50/p99/max over the latest PERIOD_WINDOW periods.
        """
        now = self._clock()
        wall0, steps0, sim0 = self._window
        if now > wall0 and self.steps > steps0:
            self.achieved_rate_hz = (self.steps - steps0) / (now - wall0)
            self.achieved_factor = (t_ns - sim0) / NS / (now - wall0)
        self._window = (now, self.steps, t_ns)
        if self._step_costs:
            costs, integ = _ms(self._step_costs), _ms(self._integrate_costs)
            waits, paced = _ms(self._waits), _ms(self._paced)
            self._costs = {'step_cost_ms_mean': float(costs.mean()),
                           'step_cost_ms_max': float(costs.max()),
                           'integrate_cost_ms_mean': float(integ.mean()),
                           'command_wait_ms_mean': float(waits.mean()),
                           'command_wait_ms_max': float(waits.max()),
                           'pacing_wait_ms_mean': float(paced.mean()),
                           'pacing_wait_ms_max': float(paced.max())}
        periods = _ms(self._periods)
        if factor > 0 and self._periods:
            jitter = np.abs(periods - step_ns / 1e6 / factor)
        else:
            jitter = np.zeros(1)
        self._step_costs.clear()
        self._integrate_costs.clear()
        self._waits.clear()
        self._paced.clear()
        return {
            'achieved_rate_hz': self.achieved_rate_hz,
            'real_time_factor': self.achieved_factor,
            **self._costs,
            'step_period_ms_p50': float(np.percentile(periods, 50)),
            'step_period_ms_p99': float(np.percentile(periods, 99)),
            'step_period_ms_max': float(periods.max()),
            'step_period_samples': float(len(self._periods)),
            'step_jitter_ms_p50': float(np.percentile(jitter, 50)),
            'step_jitter_ms_p99': float(np.percentile(jitter, 99)),
            'step_jitter_ms_max': float(jitter.max()),
        }


def _ms(seconds: deque[float]) -> np.ndarray:
    """Durations in ms; one zero when there are none (the figures read 0)."""
    return np.array(seconds) * 1e3 if seconds else np.zeros(1)
