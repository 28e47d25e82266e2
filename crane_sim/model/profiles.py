"""Trapezoid velocity pulses, their exact integrals, and the piecewise-constant-acceleration
segments the integrators step through.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from crane_sim.errors import ParameterError
from crane_sim.model.drives import ACCEL_TOLERANCE
from crane_sim.model.params import DutyCycle, DynamicsParams, Pulse
from crane_sim.model.schema import ACTUATORS
from crane_sim.timebase import NS, to_ns

Vec = npt.NDArray[np.float64]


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


REPEAT_TOLERANCE = 1e-9
"""Largest net travel per cycle (rad or m) a repeating cycle may have: rounding, not motion."""


def position_range(table: SegmentTable) -> tuple[Vec, Vec]:
    """Lowest and highest position (4,) of each actuator over the segments (rad or m)."""
    low, high = table.q[0].copy(), table.q[0].copy()
    for j in range(len(table.q)):
        dt = table.t[j + 1] - table.t[j]
        for i in range(4):
            q0, v, a = table.q[j, i], table.v[j, i], table.a[j, i]
            taus = [dt] + ([-v / a] if a != 0.0 and 0.0 < -v / a < dt else [])
            for tau in taus:
                x = q0 + v * tau + 0.5 * a * tau * tau
                low[i], high[i] = min(low[i], x), max(high[i], x)
    return low, high


def check_cycle_limits(dynamics: DynamicsParams, cycle: DutyCycle,
                       max_rates: tuple[tuple[str, float], ...] = (),
                       max_accels: tuple[tuple[str, float], ...] = ()) -> None:
    """Refuse a duty cycle the crane cannot follow: an actuator driven past its position limit
    at any time of the cycle (with repeat: of any repetition), faster than its max_rates, or
    accelerated harder than its max_accels (so that the drives follow the cycle as it is).

    Args:
        dynamics: the crane (initial positions and limits).
        cycle: the duty cycle, its return leg included.
        max_rates: (parameter name, largest rate) per actuator (schema.max_rates); () skips
            the rate check.
        max_accels: (parameter name, largest acceleration) per actuator (schema.max_accels);
            () skips the acceleration check.
    Raises:
        ParameterError: naming the actuator's parameters, the time or repetition, and the
            limit.
    """
    table = cycle_segments(cycle, dynamics.q0, to_ns(cycle.duration_s))
    hit = limit_violation(table, dynamics.q_low, dynamics.q_high)
    units = ('rad', 'm', 'm', 'm')
    if hit is not None:
        i, t, x, limit = hit
        name, unit = ACTUATORS[i], units[i]
        raise ParameterError(
            f'parameters {name}.peak_velocity / {name}.stop_s: the duty cycle drives {name} past '
            f'its limit {limit:g} {unit} at t = {t:.3f} s (to {x:.6g} {unit}); allowed: within '
            f'crane.{name}_limits_m = [{dynamics.q_low[i]:g}, {dynamics.q_high[i]:g}] {unit}')
    ends = np.abs(np.vstack([table.v, table.v + table.a * np.diff(table.t)[:, None]]))
    for i, (param, fastest) in enumerate(max_rates):
        if ends[:, i].max() > fastest * (1.0 + 1e-12):
            j = int(np.argmax(ends[:, i])) % len(table.q)
            raise ParameterError(
                f'parameter {ACTUATORS[i]}.peak_velocity: the duty cycle drives {ACTUATORS[i]} '
                f'at {ends[:, i].max():.6g} {units[i]}/s near t = {table.t[j]:.3f} s, faster '
                f'than {param} = {fastest:g} {units[i]}/s; allowed: |rate| <= {fastest:g} '
                f'{units[i]}/s (overlapping pulses add up)')
    for i, (param, hardest) in enumerate(max_accels):
        accel = np.abs(table.a[:, i])
        if accel.max() > hardest * (1.0 + ACCEL_TOLERANCE):
            j = int(np.argmax(accel))
            raise ParameterError(
                f'parameters {ACTUATORS[i]}.peak_velocity / ramp_time_s: the duty cycle '
                f'accelerates {ACTUATORS[i]} at {accel.max():.6g} {units[i]}/s^2 from t = '
                f'{table.t[j]:.3f} s, harder than {param} = {hardest:g} {units[i]}/s^2; '
                f'allowed: |acceleration| <= {hardest:g} {units[i]}/s^2 (a pulse accelerates '
                'at peak_velocity / ramp_time_s; overlapping pulses add up)')
    if not cycle.repeat:
        return
    low, high = position_range(table)
    for i, travel in enumerate(cycle.travel()):
        limit = dynamics.q_high[i] if travel > 0 else dynamics.q_low[i]
        if abs(travel) <= REPEAT_TOLERANCE or not math.isfinite(limit):
            continue
        # Repetition n (from 0) spans q0 + n travel + [low - q0, high - q0].
        n = math.floor(((limit - high[i]) if travel > 0 else (low[i] - limit)) / abs(travel)) + 1
        name, unit = ACTUATORS[i], units[i]
        raise ParameterError(
            f'parameter repeat = True: the duty cycle moves {name} by {travel:+.6g} {unit} per '
            f'cycle, so repetition {n + 1} drives it past its limit {limit:g} {unit} '
            f'(crane.{name}_limits_m); allowed: a cycle that ends where it starts '
            f'(return_to_start: true adds a return leg), or repeat: false')
