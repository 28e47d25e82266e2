"""Interpolation and the plan: a checked goal's points joined segment by segment (linear, cubic
or quintic, as joint_trajectory_controller's interpolate_between_points) from the crane's state
now, shaped, sampled, and checked against the rate and position limits; the rate limiter and the
brake the follower commands through.
"""
from __future__ import annotations

import bisect
import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from crane_sim.errors import ParameterError
from crane_sim.model._jit import python_function
from crane_sim.model.drives import ACCEL_TOLERANCE, limit_rate
from crane_sim.model.enums import Body, InputShaper
from crane_sim.model.schema import ACTUATOR_UNITS
from crane_sim.runtime.trajectory.goals import (
    JOINTS,
    MAX_SAMPLES,
    MAX_START_DELAY_S,
    POSITION_UNITS,
    Goal,
    Limits,
    ResultCode,
    Settings,
    TrajectoryRefused,
    Vec,
    check_goal_shape,
)
from crane_sim.runtime.trajectory.tolerances import _tolerances
from crane_sim.timebase import NS

ShaperTable = tuple[tuple[tuple[float, ...], tuple[float, ...]], ...]
"""Per joint, the shaper's impulse (amplitudes, times s); ((1.0,), (0.0,)) is no shaping."""

NO_SHAPING: ShaperTable = (((1.0,), (0.0,)),) * 4


def _hermite_coefficients(dt: float, p0: Vec, v0: Vec, a0: Vec, p1: Vec, v1: Vec,
                          a1: Vec, degree: int) -> Vec:
    """Coefficients c (k, 6) of p(tau) = sum c_j tau^j on [0, dt] matching the ends (as
    joint_trajectory_controller: degree 1 positions, 3 with velocities, 5 with accelerations).
    """
    c = np.zeros((len(p0), 6))
    c[:, 0] = p0
    if degree == 1:
        c[:, 1] = (p1 - p0) / dt
    elif degree == 3:
        c[:, 1] = v0
        c[:, 2] = (-3.0 * p0 + 3.0 * p1 - 2.0 * v0 * dt - v1 * dt) / dt ** 2
        c[:, 3] = (2.0 * p0 - 2.0 * p1 + v0 * dt + v1 * dt) / dt ** 3
    else:
        c[:, 1] = v0
        c[:, 2] = 0.5 * a0
        c[:, 3] = (-20.0 * p0 + 20.0 * p1 - 3.0 * a0 * dt ** 2 + a1 * dt ** 2
                   - 12.0 * v0 * dt - 8.0 * v1 * dt) / (2.0 * dt ** 3)
        c[:, 4] = (30.0 * p0 - 30.0 * p1 + 3.0 * a0 * dt ** 2 - 2.0 * a1 * dt ** 2
                   + 16.0 * v0 * dt + 14.0 * v1 * dt) / (2.0 * dt ** 4)
        c[:, 5] = (-12.0 * p0 + 12.0 * p1 - a0 * dt ** 2 + a1 * dt ** 2
                   - 6.0 * v0 * dt - 6.0 * v1 * dt) / (2.0 * dt ** 5)
    return c


@dataclass(frozen=True)
class Plan:
    """A checked trajectory of the four joints, ready to sample.

    knots_s (m,) are the segment ends in s from start_ns (the first is where the trajectory
    begins, at or after 0); coefficients (m - 1, 4, 6) the segments' polynomials in the time
    since their start; shapers the per-joint impulses convolved with it. Joints the goal does
    not name hold where they were.
    """

    start_ns: int
    knots_s: Vec
    coefficients: Vec
    shapers: ShaperTable
    start_velocity: Vec
    end_velocity: Vec
    path_tolerance: Vec
    goal_tolerance: Vec
    goal_velocity_tolerance: Vec
    goal_time_tolerance_s: float
    joints_named: tuple[str, ...]

    @property
    def raw_end_s(self) -> float:
        """The unshaped trajectory's end, s after start_ns."""
        return float(self.knots_s[-1])

    @functools.cached_property
    def end_s(self) -> float:
        """The followed (shaped) trajectory's end, s after start_ns."""
        return self.raw_end_s + max(times[-1] for _, times in self.shapers)

    @functools.cached_property
    def end_ns(self) -> int:
        """The followed trajectory's end, ns (the clock's)."""
        return self.start_ns + int(round(self.end_s * NS))

    def _raw(self, tau: Vec) -> tuple[Vec, Vec, Vec]:
        """Unshaped q, q', q'' (n, 4) at tau (n,) s after start_ns; held outside the knots
        (before: the first knot's position and velocity extrapolated; after: the last point)."""
        knots = self.knots_s
        j = np.clip(np.searchsorted(knots, tau, side='right') - 1, 0, len(knots) - 2)
        u = np.clip(tau - knots[j], 0.0, knots[j + 1] - knots[j])[:, None]
        c = self.coefficients[j]          # (n, 4, 6)
        q = c[..., 5]
        for k in (4, 3, 2, 1, 0):
            q = q * u + c[..., k]
        v = c[..., 5] * 5.0
        for k in (4, 3, 2, 1):
            v = v * u + c[..., k] * k
        a = c[..., 5] * 20.0
        for k in (4, 3, 2):
            a = a * u + c[..., k] * k * (k - 1)
        before = tau < knots[0]
        if before.any():
            v0 = self.start_velocity
            q = np.where(before[:, None], self.coefficients[0, :, 0]
                         + v0 * (tau - knots[0])[:, None], q)
            v = np.where(before[:, None], v0, v)
            a = np.where(before[:, None], 0.0, a)
        after = tau >= knots[-1]
        if after.any():   # the last point held: its velocities (zero if it has none)
            v = np.where(after[:, None], self.end_velocity, v)
            a = np.where(after[:, None], 0.0, a)
        return q, v, a

    def _raw_at(self, tau: float) -> tuple[list[float], list[float], list[float]]:
        """Unshaped q, q', q'' (4 floats each) at one tau (s after start_ns), as _raw, in
        plain floats: a tick's few numbers cost less so than as arrays."""
        knots = self._knot_list
        if tau < knots[0]:
            v0 = self._start_velocity_list
            return ([c0 + v * (tau - knots[0]) for c0, v in zip(self._first_positions, v0)],
                    list(v0), [0.0] * 4)
        j = min(bisect.bisect_right(knots, tau) - 1, len(knots) - 2)
        u = min(tau - knots[j], knots[j + 1] - knots[j])
        q, v, a = [], [], []
        for c0, c1, c2, c3, c4, c5 in self._coefficient_list[j]:
            q.append(c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5)))))
            v.append(c1 + u * (2.0 * c2 + u * (3.0 * c3 + u * (4.0 * c4 + u * 5.0 * c5))))
            a.append(2.0 * c2 + u * (6.0 * c3 + u * (12.0 * c4 + u * 20.0 * c5)))
        if tau >= knots[-1]:   # the last point held, as _raw
            return q, list(self._end_velocity_list), [0.0] * 4
        return q, v, a

    def at(self, t_ns: int) -> tuple[Vec, Vec, Vec]:
        """The followed (shaped) q, q', q'' (4,) at one clock time t_ns (ns): sample() for
        one time, without its array overhead (the follower's every tick)."""
        tau = (t_ns - self.start_ns) / NS
        if self.shapers == NO_SHAPING:
            q, v, a = self._raw_at(tau)
            return np.array(q), np.array(v), np.array(a)
        q, v, a = [0.0] * 4, [0.0] * 4, [0.0] * 4
        for i, (amps, times) in enumerate(self.shapers):
            for amp, delay in zip(amps, times):
                rq, rv, ra = self._raw_at(tau - delay)
                q[i] += amp * rq[i]
                v[i] += amp * rv[i]
                a[i] += amp * ra[i]
        return np.array(q), np.array(v), np.array(a)

    @functools.cached_property
    def _knot_list(self) -> list[float]:
        return [float(k) for k in self.knots_s]

    @functools.cached_property
    def _coefficient_list(self) -> list[list[list[float]]]:
        return self.coefficients.tolist()   # type: ignore[no-any-return]

    @functools.cached_property
    def _first_positions(self) -> list[float]:
        return [float(x) for x in self.coefficients[0, :, 0]]

    @functools.cached_property
    def _start_velocity_list(self) -> list[float]:
        return [float(x) for x in self.start_velocity]

    @functools.cached_property
    def _end_velocity_list(self) -> list[float]:
        return [float(x) for x in self.end_velocity]

    def sample(self, t_ns: Sequence[int] | npt.NDArray[np.int64]) -> tuple[Vec, Vec, Vec]:
        """The followed (shaped) q, q', q'' (n, 4) at clock times t_ns (ns), each joint's
        profile convolved with its shaper's impulses."""
        tau = (np.asarray(t_ns, dtype=np.int64) - self.start_ns) / NS
        q, v, a = (np.zeros((len(tau), 4)) for _ in range(3))
        for amps, times in {s for s in self.shapers}:
            rq, rv, ra = None, None, None
            joints = [i for i, s in enumerate(self.shapers) if s == (amps, times)]
            for amp, delay in zip(amps, times):
                rq, rv, ra = self._raw(tau - delay)
                q[:, joints] += amp * rq[:, joints]
                v[:, joints] += amp * rv[:, joints]
                a[:, joints] += amp * ra[:, joints]
        return q, v, a


def plan(goal: Goal, now_ns: int, q_now: Vec, v_now: Vec, settings: Settings, limits: Limits,
         shapers_for: Callable[[Vec], ShaperTable] | None = None) -> Plan:
    """Check a goal and build the plan the controller follows from now.

    Args:
        goal: the goal (or a JointTrajectory as a goal without tolerances).
        now_ns: the clock now, ns: a zero stamp starts the trajectory then.
        q_now: the joints' positions now (4,), rad or m.
        v_now: the joints' commanded rates now (4,), /s.
        settings: the controller's parameters.
        limits: the actuators' position, rate and acceleration limits.
        shapers_for: per joint the shaper convolved with its velocity, of the joints'
            positions at the middle of the unshaped trajectory (None: no shaping).
    Returns:
        The plan; its commanded rates, sampled every command period, stay within the rate
        limits and the positions they reach within the position limits.
    Raises:
        TrajectoryRefused: as check_goal_shape; OLD_HEADER_TIMESTAMP for a trajectory that
            ends before now; INVALID_GOAL for a start too far ahead, one too long, or one that
            drives a joint past a position or rate limit (naming the joint, the point and the
            limit).
    """
    index = check_goal_shape(goal, settings)
    start_ns = goal.stamp_ns if goal.stamp_ns > 0 else now_ns
    end_ns = start_ns + goal.points[-1].time_from_start_ns
    if end_ns <= now_ns and goal.stamp_ns <= 0:
        raise TrajectoryRefused(
            ResultCode.INVALID_GOAL,
            'the last point has time_from_start 0: a velocity-commanded crane cannot be at '
            'a position at once; allowed: a last point with time_from_start > 0')
    if end_ns <= now_ns:
        raise TrajectoryRefused(
            ResultCode.OLD_HEADER_TIMESTAMP,
            f'the trajectory starts at {start_ns / NS:.9g} s and ends at {end_ns / NS:.9g} s, '
            f'before now ({now_ns / NS:.9g} s); allowed: a stamp of 0 (start now) or one whose '
            'trajectory ends after now')
    if start_ns - now_ns > MAX_START_DELAY_S * NS:
        raise TrajectoryRefused(
            ResultCode.INVALID_GOAL,
            f'header stamp {start_ns / NS:.9g} s starts the trajectory '
            f'{(start_ns - now_ns) / NS:.6g} s from now ({now_ns / NS:.9g} s); allowed: at '
            f'most {MAX_START_DELAY_S:g} s ahead')
    periods = (end_ns - now_ns) / NS * settings.rate_hz
    if periods > MAX_SAMPLES:
        raise TrajectoryRefused(
            ResultCode.INVALID_GOAL,
            f'the trajectory lasts {(end_ns - now_ns) / NS:.6g} s from now, '
            f'{periods:.6g} command periods at rate_hz = {settings.rate_hz:g}; allowed: at most '
            f'{MAX_SAMPLES} periods ({MAX_SAMPLES / settings.rate_hz:g} s)')
    rows = np.array(index)
    held = np.array([i not in index for i in range(4)])
    # Knots: the state now, then the points still ahead (those already past are skipped).
    now_s = (now_ns - start_ns) / NS
    times = [now_s]
    pos, vel, acc = [np.array(q_now, dtype=float)], [np.array(v_now, dtype=float)], [
        np.zeros(4)]
    has_v, has_a = [True], [True]
    for p in goal.points:
        t = p.time_from_start_ns / NS
        if t <= now_s:
            continue
        q = np.array(q_now, dtype=float)
        q[rows] = p.positions
        v, a = np.zeros(4), np.zeros(4)
        if p.velocities:
            v[rows] = p.velocities
        if p.accelerations:
            a[rows] = p.accelerations
        times.append(t)
        pos.append(q)
        vel.append(v)
        acc.append(a)
        has_v.append(bool(p.velocities))
        has_a.append(bool(p.accelerations))
    first_has_v, first_has_a = has_v[1], has_a[1]
    has_v[0], has_a[0] = first_has_v, first_has_a
    if not first_has_v:
        vel[0] = np.zeros(4)   # linear: the first point's segment starts from rest
    knots = np.array(times)
    coefficients = np.zeros((len(knots) - 1, 4, 6))
    for j in range(len(knots) - 1):
        degree = 5 if has_a[j] and has_a[j + 1] else 3 if has_v[j] and has_v[j + 1] else 1
        c = _hermite_coefficients(knots[j + 1] - knots[j], pos[j], vel[j], acc[j],
                                  pos[j + 1], vel[j + 1], acc[j + 1], degree)
        c[held] = 0.0
        c[held, 0] = np.asarray(q_now, dtype=float)[held]
        coefficients[j] = c
    path_pos, _ = _tolerances(goal.path_tolerance, settings.path_position, 'path_tolerance')
    goal_pos, goal_vel = _tolerances(goal.goal_tolerance, settings.goal_position,
                                     'goal_tolerance')
    goal_vel = np.where(np.isnan(goal_vel), settings.stopped_velocity_tolerance, goal_vel)
    goal_time = (goal.goal_time_tolerance_ns / NS if goal.goal_time_tolerance_ns > 0
                 else settings.goal_time_s)
    end_velocity = vel[-1] if has_v[-1] else np.zeros(4)
    result = Plan(start_ns, knots, coefficients, NO_SHAPING, np.array(v_now, dtype=float),
                  np.where(held, 0.0, end_velocity), path_pos, goal_pos, goal_vel, goal_time,
                  goal.joint_names)
    if shapers_for is not None:
        middle = result.start_ns + int(0.5 * (knots[0] + knots[-1]) * NS)
        result = replace(result, shapers=shapers_for(result.sample([middle])[0][0]))
    check_limits(result, goal, now_ns, q_now, np.asarray(v_now, dtype=float), settings,
                 limits)
    return result


def _point_at(goal: Goal, t_s: float) -> int:
    """Index of the goal's point ending the segment that holds t_s (s after start)."""
    ends = [p.time_from_start_ns / NS for p in goal.points]
    return min(int(np.searchsorted(ends, t_s - 1e-12)), len(ends) - 1)


MAX_LIMITED_SAMPLES = 250_000
"""The most command periods a trajectory whose velocities the acceleration limits must
smooth may last (its commands are then worked out one period at a time to check them)."""


def commanded_rates(v_des: Vec, v_now: Vec, limits: Limits, dt_s: float) -> Vec:
    """The rates (n + k, 4) the follower commands for the wanted rates v_des (n, 4), one a
    command period from now, starting at the rates v_now (4,): each within the rate limits and
    reached within max_accel; after the end, the stop to rest (k periods)."""
    v_cmd = np.vstack([v_now, v_des[1:]])
    step = limits.max_accel * dt_s * (1.0 + ACCEL_TOLERANCE)
    if len(v_cmd) > 1 and not np.any(np.abs(np.diff(v_cmd, axis=0)) > step) and not np.any(
            v_cmd[-1]):
        return v_cmd    # the limiter never acts: the wanted rates are the commands
    if len(v_cmd) > MAX_LIMITED_SAMPLES:
        raise TrajectoryRefused(
            ResultCode.INVALID_GOAL,
            f'the trajectory needs its velocities smoothed within max_accel (a velocity step, '
            f'as positions-only points give) and lasts {len(v_cmd)} command periods; allowed: '
            f'at most {MAX_LIMITED_SAMPLES} then, or velocities at its points')
    out = [np.asarray(v_now, dtype=float)]
    for wanted in v_des[1:]:
        out.append(limit_rates(out[-1], wanted, limits, dt_s))
    zero = np.zeros(4)
    while out[-1].any() and len(out) < len(v_des) + MAX_LIMITED_SAMPLES:
        out.append(limit_rates(out[-1], zero, limits, dt_s))
    return np.array(out)


def check_limits(plan_: Plan, goal: Goal, now_ns: int, q_now: Vec, v_now: Vec,
                 settings: Settings, limits: Limits) -> None:
    """Refuse a plan whose sampled commands (one per command period from now to its end)
    exceed a rate limit or reach positions past a position limit.

    The crane ramps its rates linearly between commands, so the positions it reaches are those
    of the commanded rates (commanded_rates: the acceleration limits' smoothing and the final
    stop included) integrated by the trapezoid rule.

    Raises:
        TrajectoryRefused: INVALID_GOAL naming the joint, the point and the limit.
    """
    dt_ns = settings.period_ns
    count = int(math.ceil((plan_.end_ns - now_ns) / dt_ns)) + 1
    t_ns = now_ns + dt_ns * np.arange(count, dtype=np.int64)
    q_des, v_des, _ = plan_.sample(t_ns)
    for i, name in enumerate(JOINTS):
        unit = ACTUATOR_UNITS[name]
        worst = int(np.argmax(np.abs(v_des[:, i])))
        if abs(v_des[worst, i]) > limits.max_rate[i] * (1.0 + 1e-9):
            t_s = (t_ns[worst] - plan_.start_ns) / NS
            raise TrajectoryRefused(
                ResultCode.INVALID_GOAL,
                f'joint {name!r} would move at {v_des[worst, i]:.6g} {unit} at t = {t_s:.3f} s'
                f' (towards point {_point_at(goal, t_s)}); allowed: |rate| <= '
                f'{limits.max_rate[i]:g} {unit} (max_rate of {name})')
    v_cmd = commanded_rates(v_des, v_now, limits, dt_ns / NS)
    steps = 0.5 * (v_cmd[1:] + v_cmd[:-1]) * (dt_ns / NS)
    reached = np.vstack([q_now, q_now + np.cumsum(steps, axis=0)])
    reached = np.vstack([reached, q_des])
    for i, name in enumerate(JOINTS):
        unit = POSITION_UNITS[i]
        low, high = limits.q_low[i], limits.q_high[i]
        beyond = np.nonzero((reached[:, i] < low - 1e-9) | (reached[:, i] > high + 1e-9))[0]
        if len(beyond):
            b = int(beyond[0])   # a commanded position, or (from len(v_cmd) on) a desired one
            at_ns = now_ns + b * dt_ns if b < len(v_cmd) else int(t_ns[b - len(v_cmd)])
            t_s = (at_ns - plan_.start_ns) / NS
            over = reached[beyond, i]
            worst = over.max() if over.max() > high else over.min()
            raise TrajectoryRefused(
                ResultCode.INVALID_GOAL,
                f'joint {name!r} would pass its limit at t = {t_s:.3f} s (towards point '
                f'{_point_at(goal, t_s)}) and reach {worst:.6g} {unit}; allowed: within '
                f'[{low:g}, {high:g}] {unit} (crane.{name}_limits_m)')


_limit_rate = python_function(limit_rate)
"""drives.limit_rate as plain Python: the follower's tick never waits for numba to compile it
(a first compiled call from an empty cache takes longer than many 20 ms ticks)."""


def limit_rates(previous: Vec, wanted: Vec, limits: Limits, dt_s: float) -> Vec:
    """The next command: wanted rates (4,) clipped to the rate limits, reached from previous
    (4,) as the crane's drives reach a command (drives.limit_rate: at most max_accel * dt_s
    change per joint)."""
    out = []
    for p, w, top, accel in zip(previous.tolist(), np.asarray(wanted).tolist(),
                                limits.rate_list, limits.accel_list):
        out.append(_limit_rate(p, min(max(w, -top), top), accel * dt_s))
    return np.array(out)


def brake_for_limits(q: Vec, previous: Vec, rates: Vec, limits: Limits, dt_s: float) -> Vec:
    """The next rates (4,), braked at max_accel for every joint that could not otherwise stop
    before its position limit (from q (4,), at rates previous, the next command rates): what
    keeps a forward command, or a crane off its planned path, from driving a joint past it."""
    out = []
    for x, p, r, low, high, accel in zip(q.tolist(), previous.tolist(), rates.tolist(),
                                         limits.low_list, limits.high_list, limits.accel_list):
        # Where it would come to rest after this step, braking at max_accel on the command
        # grid: v^2 / 2a and half a step more.
        rest = x + 0.5 * dt_s * (p + r) + r * abs(r) / (2.0 * accel) + 0.5 * dt_s * r
        if r > 0.0 and rest > high:
            r = max(p - accel * dt_s, 0.0)
        elif r < 0.0 and rest < low:
            r = min(p + accel * dt_s, 0.0)
        out.append(r)
    return np.array(out)



def design_shapers(params: Any, shaper: InputShaper, ei_tolerance: float, rope_length_m: float,
                   slew_rad: float, rate_hz: float) -> ShaperTable:
    """Per joint the shaper of control_profiles' shaper and tuning (crane_sim.model.shaping)
    for a trajectory whose rope length is rope_length_m (its middle) at slew angle slew_rad:
    the slew's for the tangential swing, the others' for the radial one; impulse times on the
    command grid (1 / rate_hz).

    Raises:
        ParameterError: as shaping.shape_cycle (no sway to shape, zvd2 on the particle).
    """
    from crane_sim.model import shaping
    if shaper is InputShaper.NONE:
        return NO_SHAPING
    if params.gravity_m_per_s2 <= 0.0:
        raise ParameterError(f'parameter shaper = {shaper!r}: without gravity the load does '
                             'not sway; allowed: shaper none, or gravity_m_per_s2 > 0')
    if shaper in shaping.TWO_MODE and params.load.model is not Body.RIGID_BODY:
        raise ParameterError(
            f"parameter shaper = '{shaper}': a two-mode shaper, and load.model = "
            f"'{params.load.model}' sways in one mode; allowed: "
            f'{", ".join(s.text for s in InputShaper if s not in shaping.TWO_MODE)} for the '
            'particle')
    radial = (math.cos(slew_rad), math.sin(slew_rad), 0.0)
    tangential = (-math.sin(slew_rad), math.cos(slew_rad), 0.0)
    table = []
    for name in JOINTS:
        modes = shaping.sway_modes(params, rope_length_m,
                                   radial if name == 'slew' else tangential)
        s = shaping.design(shaper, modes, ei_tolerance, 1.0 / rate_hz)
        table.append((s.amplitudes, s.times_s))
    return tuple(table)
