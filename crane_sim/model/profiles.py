"""Trapezoid velocity pulses, their exact integrals, and the piecewise-constant-acceleration
segments the integrators step through.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from crane_sim.errors import ParameterError
from crane_sim.model.params import DutyCycle, DynamicsParams, Pulse
from crane_sim.model.schema import ACTUATORS

Vec = npt.NDArray[np.float64]
NS = 1_000_000_000


def to_ns(t_s: float) -> int:
    """Seconds to integer nanoseconds, rounded."""
    return int(round(t_s * NS))


def pulse_state(pulse: Pulse, t: float) -> tuple[float, float, float]:
    """Travel, velocity and acceleration of one pulse at time t (s).

    Acceleration is the right limit at a breakpoint (the value on [t, t + dt)).
    """
    t0, t1, peak, ramp = pulse.start_s, pulse.stop_s, pulse.peak_velocity, pulse.ramp_s
    up_end, down_start = t0 + ramp, t1 - ramp
    if t < t0:
        return 0.0, 0.0, 0.0
    if t < up_end:
        tau = t - t0
        return peak * tau * tau / (2 * ramp), peak * tau / ramp, peak / ramp
    if t < down_start:
        return peak * ramp / 2 + peak * (t - up_end), peak, 0.0
    if t < t1:
        tau = t - down_start
        travel = peak * ramp / 2 + peak * (down_start - up_end) + peak * (
            tau - tau * tau / (2 * ramp))
        return travel, peak * (t1 - t) / ramp, -peak / ramp
    return peak * (t1 - t0 - ramp), 0.0, 0.0


def actuator_state(cycle: DutyCycle, q0: tuple[float, ...] | Vec,
                   t: float) -> tuple[Vec, Vec, Vec]:
    """q, q', q'' (4,) of the actuators at time t (s), pulses summed; q'' is the right limit."""
    q, qd, qdd = np.array(q0, dtype=float), np.zeros(4), np.zeros(4)
    for i, pulses in enumerate(cycle.pulses):
        for pulse in pulses:
            x, v, a = pulse_state(pulse, t)
            q[i] += x
            qd[i] += v
            qdd[i] += a
    return q, qd, qdd


@dataclass(frozen=True)
class SegmentTable:
    """Intervals of constant actuator acceleration.

    Segment j spans [t[j], t[j+1]) s; on it q(t) = q[j] + v[j] tau + a[j] tau^2 / 2 with
    tau = t - t[j]. t_ns (n+1,) are the boundaries in integer nanoseconds and t their values
    in seconds; q, v, a are (n, 4).
    """

    t_ns: npt.NDArray[np.int64]
    t: Vec
    q: Vec
    v: Vec
    a: Vec

    def state_at(self, t_s: float) -> tuple[Vec, Vec, Vec]:
        """q, q', q'' (4,) at t_s, q'' as the right limit at a boundary."""
        j = int(np.clip(np.searchsorted(self.t, t_s, side='right') - 1, 0, len(self.q) - 1))
        tau = t_s - self.t[j]
        return (self.q[j] + self.v[j] * tau + 0.5 * self.a[j] * tau * tau,
                self.v[j] + self.a[j] * tau, self.a[j].copy())


def cycle_segments(cycle: DutyCycle, q0: tuple[float, ...], end_ns: int) -> SegmentTable:
    """Segments of a duty cycle from t = 0 to end_ns, breaking at every pulse breakpoint."""
    marks = {0, end_ns}
    for pulses in cycle.pulses:
        for p in pulses:
            for mark in (p.start_s, p.start_s + p.ramp_s, p.stop_s - p.ramp_s, p.stop_s):
                if 0 < to_ns(mark) < end_ns:
                    marks.add(to_ns(mark))
    t_ns = np.array(sorted(marks), dtype=np.int64)
    times: Vec = t_ns / NS
    n = len(times) - 1
    q, v, a = np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 4))
    for j in range(n):
        q[j], v[j], _ = actuator_state(cycle, q0, float(times[j]))
        # The acceleration is constant on the segment: read it at the middle, not at its
        # start, which (rounded to ns) may fall a hair before the breakpoint it stands for.
        a[j] = actuator_state(cycle, q0, 0.5 * float(times[j] + times[j + 1]))[2]
    return SegmentTable(t_ns, times, q, v, a)


def command_segment(q: Vec, v_start: Vec, v_end: Vec, start_ns: int,
                    step_ns: int) -> SegmentTable:
    """One step driven by a velocity command: the rate ramps linearly from v_start to v_end.

    Args:
        q: actuator positions at start_ns (4,).
        v_start, v_end: actuator rates at the start and end of the step (4,).
        start_ns, step_ns: the step's start and length, ns.
    """
    dt = step_ns / NS
    t_ns = np.array([start_ns, start_ns + step_ns], dtype=np.int64)
    return SegmentTable(t_ns, t_ns / NS, np.array([q], dtype=float),
                        np.array([v_start], dtype=float),
                        np.array([(np.asarray(v_end) - v_start) / dt], dtype=float))


def limit_violation(table: SegmentTable, q_low: tuple[float, ...],
                    q_high: tuple[float, ...]) -> tuple[int, float, float, float] | None:
    """First (actuator, time s, furthest position, limit) where the motion leaves its limits.

    Positions are piecewise quadratic: on each segment the extremes lie at its ends or at the
    turning point, and the crossing time is a root of the quadratic.
    """
    for j in range(len(table.q)):
        dt = table.t[j + 1] - table.t[j]
        hits: list[tuple[float, int, float, float]] = []
        for i in range(4):
            q0, v, a = table.q[j, i], table.v[j, i], table.a[j, i]
            taus = [0.0, dt]
            if a != 0.0 and 0.0 < -v / a < dt:
                taus.append(-v / a)
            xs = [q0 + v * tau + 0.5 * a * tau * tau for tau in taus]
            for limit, beyond in ((q_low[i], min(xs) < q_low[i] - 1e-12),
                                  (q_high[i], max(xs) > q_high[i] + 1e-12)):
                if beyond:
                    worst = min(xs) if limit == q_low[i] else max(xs)
                    roots = np.roots([0.5 * a, v, q0 - limit]) if (a or v) else np.array([])
                    real = [r.real for r in np.atleast_1d(roots)
                            if abs(r.imag) < 1e-12 and -1e-12 <= r.real <= dt + 1e-12]
                    hits.append((table.t[j] + max(0.0, min(real, default=0.0)), i, worst,
                                 limit))
        if hits:
            t, i, x, limit = min(hits)
            return i, t, x, limit
    return None


def check_cycle_limits(dynamics: DynamicsParams, cycle: DutyCycle) -> None:
    """Refuse a duty cycle that drives an actuator past its limit at any time of the cycle.

    Raises:
        ParameterError: naming the actuator's pulse parameters, the time and the limit.
    """
    table = cycle_segments(cycle, dynamics.q0, to_ns(cycle.duration_s))
    hit = limit_violation(table, dynamics.q_low, dynamics.q_high)
    if hit is not None:
        i, t, x, limit = hit
        name = ACTUATORS[i]
        unit = 'rad' if i == 0 else 'm'
        raise ParameterError(
            f'parameters {name}.peak_velocity / {name}.stop_s: the duty cycle drives {name} past '
            f'its limit {limit:g} {unit} at t = {t:.3f} s (to {x:.6g} {unit}); allowed: within '
            f'crane.{name}_limits_m = [{dynamics.q_low[i]:g}, {dynamics.q_high[i]:g}] {unit}')
