"""Joint trajectories as ros2_controllers' joint_trajectory_controller follows them (Jazzy,
velocity command interface), without ROS: checking, interpolation, input shaping, sampling,
tolerances, stops, forward commands.

The trajectory controller node (crane_sim.nodes.trajectory_controller) turns messages into the
plain data here (Goal, Point) and the follower's commands into crane/command messages; offline
runs (crane-sim simulate --commander trajectory) sample the same plan.

Interpolation, segment by segment, by what both of its points hold (as the controller's
Trajectory::interpolate_between_points): positions only, linear; positions and velocities,
cubic; positions, velocities and accelerations, quintic. Before the first point the trajectory
starts from the crane's state when it arrives (positions, the commanded rates, zero
acceleration). A header stamp of zero starts it at that time, a later one then; the points of a
trajectory whose start lies in the past that are already past are skipped (the crane goes from
where it is to the first point still ahead), and one that ends in the past is refused
(OLD_HEADER_TIMESTAMP).

Times are integer nanoseconds where they are stored; the polynomials are evaluated in seconds
from the trajectory's start.
"""
from __future__ import annotations

import bisect
import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from enum import IntEnum
from typing import Any

import numpy as np
import numpy.typing as npt

from crane_sim.errors import CraneSimError, ParameterError
from crane_sim.model._jit import python_function
from crane_sim.model.drives import ACCEL_TOLERANCE, limit_rate
from crane_sim.model.enums import Body, InputShaper
from crane_sim.model.schema import ACTUATOR_UNITS, ACTUATORS
from crane_sim.timebase import NS

Vec = npt.NDArray[np.float64]

JOINTS: tuple[str, ...] = ACTUATORS
"""The controller's joints: the crane's four actuated joints as joint_states names them."""

POSITION_UNITS: tuple[str, ...] = ('rad', 'm', 'm', 'm')
"""Units of the joints' positions, in the order of JOINTS."""

MAX_POINTS = 10_000
"""The most points a trajectory may have."""

MAX_SAMPLES = 2_000_000
"""The most command periods a trajectory may last (its duration times rate_hz, the shaper's
delay included): at 50 Hz about 11 hours; the same bound as an offline run's output rows."""

MAX_START_DELAY_S = 86_400.0
"""The latest a header stamp may start a trajectory after now, s (a day): a later one is a
clock mistake, not a plan."""


class ResultCode(IntEnum):
    """control_msgs/action/FollowJointTrajectory's result codes."""

    SUCCESSFUL = 0
    INVALID_GOAL = -1
    INVALID_JOINTS = -2
    OLD_HEADER_TIMESTAMP = -3
    PATH_TOLERANCE_VIOLATED = -4
    GOAL_TOLERANCE_VIOLATED = -5


class TrajectoryRefused(CraneSimError):
    """A trajectory or command that cannot be followed: its result code and why."""

    def __init__(self, code: ResultCode, message: str) -> None:
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class Point:
    """One trajectory_msgs/JointTrajectoryPoint: arrays in the goal's joint order (empty: not
    given), time_from_start in ns."""

    positions: tuple[float, ...]
    velocities: tuple[float, ...] = ()
    accelerations: tuple[float, ...] = ()
    effort: tuple[float, ...] = ()
    time_from_start_ns: int = 0


@dataclass(frozen=True)
class Tolerance:
    """One control_msgs/JointTolerance: 0 unspecified (the default), -1 erased (no check),
    > 0 the bound (rad or m, /s, /s^2)."""

    name: str
    position: float = 0.0
    velocity: float = 0.0
    acceleration: float = 0.0


@dataclass(frozen=True)
class Goal:
    """A FollowJointTrajectory goal (a bare JointTrajectory: no tolerances)."""

    joint_names: tuple[str, ...]
    points: tuple[Point, ...]
    stamp_ns: int = 0
    path_tolerance: tuple[Tolerance, ...] = ()
    goal_tolerance: tuple[Tolerance, ...] = ()
    goal_time_tolerance_ns: int = 0
    multi_dof_joints: int = 0


@dataclass(frozen=True)
class Limits:
    """The actuators' limits (4,) in the order of JOINTS: positions (rad or m), rates (/s),
    accelerations (/s^2)."""

    q_low: Vec
    q_high: Vec
    max_rate: Vec
    max_accel: Vec

    @functools.cached_property
    def rate_list(self) -> list[float]:
        """max_rate as floats (the follower's per-tick arithmetic)."""
        return [float(x) for x in self.max_rate]

    @functools.cached_property
    def accel_list(self) -> list[float]:
        """max_accel as floats."""
        return [float(x) for x in self.max_accel]

    @functools.cached_property
    def low_list(self) -> list[float]:
        """q_low as floats."""
        return [float(x) for x in self.q_low]

    @functools.cached_property
    def high_list(self) -> list[float]:
        """q_high as floats."""
        return [float(x) for x in self.q_high]


@dataclass(frozen=True)
class Settings:
    """The controller's parameters (schema.TRAJECTORY_CONTROLLER) that planning needs."""

    rate_hz: float = 50.0
    allow_partial_joints_goal: bool = False
    allow_nonzero_velocity_at_trajectory_end: bool = False
    path_position: Vec = field(default_factory=lambda: np.zeros(4))
    goal_position: Vec = field(default_factory=lambda: np.zeros(4))
    stopped_velocity_tolerance: float = 0.01
    goal_time_s: float = 0.0
    position_gain: Vec = field(default_factory=lambda: np.zeros(4))
    """k_p (4,), 1/s: the command adds k_p (desired - measured position) to the desired
    velocity (0: feed-forward only)."""
    cmd_timeout_s: float = 0.0
    """Crane time after the last forward command after which the follower stops and holds,
    s (0: off)."""
    unchecked_goal_warning: float = 0.01
    """A joint without a goal tolerance that ends farther than this from its target makes the
    SUCCESSFUL outcome say so, rad or m (0: never)."""

    @property
    def period_ns(self) -> int:
        """The command period, ns."""
        return int(round(NS / self.rate_hz))


ShaperTable = tuple[tuple[tuple[float, ...], tuple[float, ...]], ...]
"""Per joint, the shaper's impulse (amplitudes, times s); ((1.0,), (0.0,)) is no shaping."""

NO_SHAPING: ShaperTable = (((1.0,), (0.0,)),) * 4


def settings_from_parameters(values: Any) -> Settings:
    """Settings of checked trajectory controller parameters (a schema.Values)."""
    return Settings(
        rate_hz=values.num('rate_hz'),
        allow_partial_joints_goal=values.flag('allow_partial_joints_goal'),
        allow_nonzero_velocity_at_trajectory_end=values.flag(
            'allow_nonzero_velocity_at_trajectory_end'),
        path_position=np.array([values.num(f'constraints.{j}.trajectory') for j in JOINTS]),
        goal_position=np.array([values.num(f'constraints.{j}.goal') for j in JOINTS]),
        stopped_velocity_tolerance=values.num('constraints.stopped_velocity_tolerance'),
        goal_time_s=values.num('constraints.goal_time'),
        position_gain=np.array([values.num(f'gains.{j}.p') for j in JOINTS]),
        cmd_timeout_s=values.num('cmd_timeout'),
        unchecked_goal_warning=values.num('constraints.unchecked_goal_warning'))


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


def _finite(values: Sequence[float], what: str, index: int, joints: Sequence[str]) -> None:
    for name, value in zip(joints, values):
        if not math.isfinite(value):
            raise TrajectoryRefused(
                ResultCode.INVALID_GOAL,
                f'point {index}: {what} of {name!r} is {value!r}; allowed: finite numbers')


def _tolerances(given: tuple[Tolerance, ...], default: Vec, kind: str) -> tuple[Vec, Vec]:
    """Per-joint (position, velocity) tolerances (4,) of a goal's JointTolerance list over the
    defaults: 0 keeps the default, -1 erases (0: no check), > 0 sets it."""
    position = default.copy()
    velocity = np.full(4, np.nan)
    for tol in given:
        if tol.name not in JOINTS:
            raise TrajectoryRefused(
                ResultCode.INVALID_JOINTS,
                f'{kind} names joint {tol.name!r}; allowed: {", ".join(JOINTS)}')
        i = JOINTS.index(tol.name)
        for value, what in ((tol.position, 'position'), (tol.velocity, 'velocity'),
                            (tol.acceleration, 'acceleration')):
            if not math.isfinite(value) or (value < 0.0 and value != -1.0):
                raise TrajectoryRefused(
                    ResultCode.INVALID_GOAL,
                    f'{kind} of {tol.name!r}: {what} = {value!r}; allowed: 0 (the default), '
                    '-1 (no check) or a finite bound > 0')
        if tol.position != 0.0:
            position[i] = max(tol.position, 0.0)
        if tol.velocity != 0.0:
            velocity[i] = max(tol.velocity, 0.0)
    return position, velocity


def check_goal_shape(goal: Goal, settings: Settings) -> tuple[int, ...]:
    """Check what a goal holds, without the crane's state: joints, points, lengths, numbers,
    times. Returns the index in JOINTS of each of the goal's joints.

    Raises:
        TrajectoryRefused: INVALID_JOINTS (no joint, an unknown or repeated one, a missing one
            without allow_partial_joints_goal) or INVALID_GOAL (what is wrong, which point).
    """
    names = goal.joint_names
    if goal.multi_dof_joints:
        raise TrajectoryRefused(
            ResultCode.INVALID_JOINTS,
            f'multi_dof_trajectory names {goal.multi_dof_joints} joints; the crane has no '
            'multi-DOF joint: allowed: an empty multi_dof_trajectory')
    if not names:
        raise TrajectoryRefused(ResultCode.INVALID_JOINTS,
                                f'no joint_names; allowed: {", ".join(JOINTS)}, each once')
    for name in names:
        if name not in JOINTS:
            raise TrajectoryRefused(
                ResultCode.INVALID_JOINTS,
                f'unknown joint {name!r}; allowed: {", ".join(JOINTS)}, each once')
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise TrajectoryRefused(ResultCode.INVALID_JOINTS,
                                f'joint {repeated[0]!r} named {names.count(repeated[0])} '
                                f'times; allowed: {", ".join(JOINTS)}, each once')
    if len(names) != len(JOINTS) and not settings.allow_partial_joints_goal:
        missing = [j for j in JOINTS if j not in names]
        raise TrajectoryRefused(
            ResultCode.INVALID_JOINTS,
            f'the goal leaves out {", ".join(missing)}; allowed: all of '
            f'{", ".join(JOINTS)} (or allow_partial_joints_goal: true)')
    points = goal.points
    if not points:
        raise TrajectoryRefused(ResultCode.INVALID_GOAL, 'the trajectory has no points')
    if len(points) > MAX_POINTS:
        raise TrajectoryRefused(ResultCode.INVALID_GOAL,
                                f'{len(points)} points; allowed: at most {MAX_POINTS}')
    previous = -1
    for i, p in enumerate(points):
        if len(p.positions) != len(names):
            raise TrajectoryRefused(
                ResultCode.INVALID_GOAL,
                f'point {i}: {len(p.positions)} positions for {len(names)} joints; allowed: '
                'one position per joint')
        for values, what in ((p.velocities, 'velocities'), (p.accelerations, 'accelerations')):
            if values and len(values) != len(names):
                raise TrajectoryRefused(
                    ResultCode.INVALID_GOAL,
                    f'point {i}: {len(values)} {what} for {len(names)} joints; allowed: none '
                    f'or one per joint')
        if p.effort:
            raise TrajectoryRefused(
                ResultCode.INVALID_GOAL,
                f'point {i}: effort given; the crane is commanded by velocity: allowed: '
                'an empty effort')
        if p.accelerations and not p.velocities:
            raise TrajectoryRefused(
                ResultCode.INVALID_GOAL,
                f'point {i}: accelerations without velocities; allowed: velocities with them')
        _finite(p.positions, 'position', i, names)
        _finite(p.velocities, 'velocity', i, names)
        _finite(p.accelerations, 'acceleration', i, names)
        if p.time_from_start_ns < 0:
            raise TrajectoryRefused(
                ResultCode.INVALID_GOAL,
                f'point {i}: time_from_start = {p.time_from_start_ns / NS:g} s; allowed: >= 0')
        if p.time_from_start_ns <= previous:
            raise TrajectoryRefused(
                ResultCode.INVALID_GOAL,
                f'points {i - 1} and {i}: time_from_start {previous / NS:g} s then '
                f'{p.time_from_start_ns / NS:g} s; allowed: strictly increasing times')
        previous = p.time_from_start_ns
    if not settings.allow_nonzero_velocity_at_trajectory_end:
        for name, v in zip(names, points[-1].velocities):
            if abs(v) > 1.2e-7:   # as the controller: float epsilon
                raise TrajectoryRefused(
                    ResultCode.INVALID_GOAL,
                    f'the last point has velocity {v!r} for {name!r}; allowed: 0 at the end '
                    '(or allow_nonzero_velocity_at_trajectory_end: true)')
    return tuple(JOINTS.index(n) for n in names)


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


def check_forward_command(data: Sequence[float], joints: Sequence[str],
                          limits: Limits) -> Vec:
    """The rates (4,) in the order of JOINTS of a crane_velocity_controller/commands message.

    Args:
        data: the message's data, one rate per joint of joints.
        joints: the controller's joints parameter.
        limits: the rate limits.
    Raises:
        ValueError: a wrong length, a non-finite value or a rate beyond its limit, naming it.
    """
    if len(data) != len(joints):
        raise ValueError(f'{len(data)} values; allowed: {len(joints)}, one rate per joint of '
                         f'the joints parameter ({", ".join(joints)})')
    rates = np.zeros(4)
    for name, value in zip(joints, data):
        unit = ACTUATOR_UNITS[name]
        i = JOINTS.index(name)
        if not math.isfinite(value):
            raise ValueError(f'rate of {name!r} is {value!r}; allowed: a finite number')
        if abs(value) > limits.max_rate[i]:
            raise ValueError(f'rate of {name!r} is {value!r} {unit}; allowed: |rate| <= '
                             f'{limits.max_rate[i]:g} {unit} (max_rate of {name})')
        rates[i] = value
    return rates


def check_joints_parameter(joints: Sequence[str]) -> tuple[str, ...]:
    """The joints parameter, checked: the four joints, each once.

    Raises:
        ParameterError: naming the value and what is allowed.
    """
    if sorted(joints) != sorted(JOINTS):
        raise ParameterError(f'parameter joints = {list(joints)!r}: allowed: the four joints '
                             f'{", ".join(JOINTS)}, each once, in any order')
    return tuple(joints)


class Mode(IntEnum):
    """What the follower does."""

    HOLD = 0
    FOLLOW = 1
    STOP = 2
    FORWARD = 3


@dataclass
class Outcome:
    """How a followed goal ended: its result code (None: canceled) and error_string."""

    code: ResultCode | None
    message: str
    warn: bool = False
    """A SUCCESSFUL outcome that the log should still show as a warning."""


@dataclass
class Tick:
    """One command period's output: the command for the next tick and the state now."""

    rates: Vec
    desired_q: Vec
    desired_v: Vec
    desired_a: Vec
    actual_q: Vec
    actual_v: Vec
    outcome: Outcome | None = None
    limit_stops: tuple[int, ...] = ()
    """Indices in JOINTS of the joints this tick began to hold back at a position limit (the
    command would have driven them past it)."""
    note: str = ''
    """Something the follower did of its own this tick (a forward command timed out)."""


class Follower:
    """The controller's state machine, one command period at a time.

    Each tick at t_k it takes the joints' measured state there, checks the tolerances, and
    returns the command (rates at t_{k+1}) limited to the rate and acceleration limits: while
    following a plan, the plan's velocity at t_{k+1}; while stopping (a cancel, a violated
    tolerance, an empty trajectory), zero reached at max_accel; a forward command's rates;
    holding, zero.
    """

    def __init__(self, limits: Limits, settings: Settings, q0: Vec) -> None:
        self.limits = limits
        self.settings = settings
        self.mode = Mode.HOLD
        self.plan: Plan | None = None
        self.rates = np.zeros(4)
        self.q_hold = np.array(q0, dtype=float)
        self.forward = np.zeros(4)
        self._stop_outcome: Outcome | None = None
        self._first = False
        self.q_commanded = np.array(q0, dtype=float)
        """Where the commands drive the joints (4,): the measured state's stand-in until
        joint_states arrive."""
        self.forward_at_ns: int | None = None
        self.held_at_limit = np.zeros(4, dtype=bool)
        self._held_sign = np.zeros(4)
        """Joints whose command the position limits hold back now (4,)."""
        self.limit_stops = 0
        """How many times a joint began to be held back at a position limit."""

    def follow(self, new_plan: Plan) -> None:
        """Follow a plan from the next tick (replacing whatever was followed)."""
        self.plan, self.mode, self._first = new_plan, Mode.FOLLOW, True
        self._stop_outcome = None

    def stop(self, outcome: Outcome | None = None) -> None:
        """Stop within the acceleration limits and hold; outcome is reported once stopped
        (a cancel's), or None."""
        self.mode, self.plan, self._stop_outcome = Mode.STOP, None, outcome

    def command(self, rates: Vec, at_ns: int | None = None) -> None:
        """Follow a forward command's rates (4,) from the next tick; at_ns: the crane's time
        when it arrived (ns), from which Settings.cmd_timeout_s counts (None: no timeout)."""
        self.mode, self.plan, self.forward = Mode.FORWARD, None, np.array(rates, dtype=float)
        self.forward_at_ns = at_ns

    def tick(self, t_ns: int, q: Vec, v: Vec) -> Tick:
        """The command for t_k + period of the measured positions q and rates v (4,) at t_ns."""
        dt_ns = self.settings.period_ns
        dt = dt_ns / NS
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        outcome: Outcome | None = None
        note = ''
        wanted = np.zeros(4)
        desired_q, desired_v, desired_a = self.q_hold.copy(), np.zeros(4), np.zeros(4)
        if self.mode == Mode.FOLLOW and self.plan is not None:
            p = self.plan
            desired_q, desired_v, desired_a = p.at(t_ns)
            error = desired_q - q
            wanted = p.at(t_ns + dt_ns)[1] + self.settings.position_gain * error
            if t_ns < p.end_ns or self._first:
                bad = (p.path_tolerance > 0) & (np.abs(error) > p.path_tolerance)
                if bad.any():
                    i = int(np.argmax(bad))
                    outcome = Outcome(ResultCode.PATH_TOLERANCE_VIOLATED, (
                        f'path tolerance violated: {JOINTS[i]!r} is {error[i]:+.6g} '
                        f'{POSITION_UNITS[i]} off the trajectory at t = {t_ns / NS:.3f} s; '
                        f'allowed: {p.path_tolerance[i]:g} {POSITION_UNITS[i]}'))
                    self.stop()
            self._first = False
            if outcome is None and t_ns >= p.end_ns:
                outside = ((p.goal_tolerance > 0) & (np.abs(error) > p.goal_tolerance)) | (
                    (p.goal_velocity_tolerance > 0) & (np.abs(v) > p.goal_velocity_tolerance))
                late = (t_ns - p.end_ns) / NS
                if not outside.any():
                    shaped = (f' (shaped: the trajectory ended at {p.end_s:.3f} s from its '
                              f'start, {p.end_s - p.raw_end_s:.3f} s after its last point)'
                              if p.end_s > p.raw_end_s else '')
                    errors = ', '.join(f'{JOINTS[i]} {error[i]:+.3g} {POSITION_UNITS[i]}'
                                       for i in range(4))
                    warn = self.settings.unchecked_goal_warning
                    far = [i for i in range(4) if p.goal_tolerance[i] <= 0 and warn > 0
                           and abs(error[i]) > warn]
                    caveat = ''
                    if far:
                        caveat = (
                            ' BUT FAR FROM ITS TARGET: '
                            + ', '.join(f'{JOINTS[i]} {error[i]:+.6g} {POSITION_UNITS[i]}'
                                        for i in far)
                            + f' off (beyond constraints.unchecked_goal_warning {warn:g}); '
                            'no goal tolerance was set for '
                            + ', '.join(JOINTS[i] for i in far)
                            + ', so this was not checked (set constraints.JOINT.goal or the '
                            "goal's goal_tolerance to make it fail)")
                    outcome = Outcome(ResultCode.SUCCESSFUL,
                                      f'Goal successfully reached{shaped}{caveat}; joint '
                                      f'errors: {errors}', warn=bool(far))
                    self.mode, self.plan = Mode.HOLD, None
                    self.q_hold = desired_q.copy()
                elif p.goal_time_tolerance_s > 0 and late > p.goal_time_tolerance_s:
                    i = int(np.argmax(outside))
                    outcome = Outcome(ResultCode.GOAL_TOLERANCE_VIOLATED, (
                        f'Aborted due to goal_time_tolerance exceeding by {late:.3f} seconds: '
                        f'{JOINTS[i]!r} is {error[i]:+.6g} {POSITION_UNITS[i]} off the goal, '
                        f'moving at {v[i]:+.6g} {ACTUATOR_UNITS[JOINTS[i]]}; allowed: '
                        f'{p.goal_tolerance[i]:g} {POSITION_UNITS[i]}, '
                        f'{p.goal_velocity_tolerance[i]:g} {ACTUATOR_UNITS[JOINTS[i]]}'))
                    self.stop()
        elif self.mode == Mode.FORWARD:
            timeout_ns = int(round(self.settings.cmd_timeout_s * NS))
            if (timeout_ns > 0 and self.forward_at_ns is not None
                    and t_ns - self.forward_at_ns > timeout_ns):
                note = (f'no forward command for {(t_ns - self.forward_at_ns) / NS:.3f} s '
                        f'(cmd_timeout {self.settings.cmd_timeout_s:g} s): stopping and holding')
                self.stop()
                wanted = np.zeros(4)
                desired_q = q.copy()
            else:
                wanted = self.forward
                desired_q, desired_v = q.copy(), self.forward.copy()
        elif self.mode in (Mode.STOP, Mode.HOLD):
            desired_q = q.copy() if self.mode == Mode.STOP else self.q_hold.copy()
        previous = self.rates
        limited = limit_rates(previous, wanted, self.limits, dt)
        self.rates = brake_for_limits(q, previous, limited, self.limits, dt)
        # Held back: braked this tick, or braked before and still pushed the same way (the
        # brake lets go a tick now and then as it settles: one stop, counted once).
        pushed = np.sign(wanted) == self._held_sign
        held = (np.abs(self.rates) < np.abs(limited)) | (self.held_at_limit & pushed
                                                          & (wanted != 0.0))
        stops = tuple(int(i) for i in np.nonzero(held & ~self.held_at_limit)[0])
        self._held_sign = np.where(held & ~self.held_at_limit, np.sign(wanted),
                                   np.where(held, self._held_sign, 0.0))
        self.held_at_limit = held
        self.limit_stops += len(stops)
        self.q_commanded = self.q_commanded + 0.5 * dt * (previous + self.rates)
        if self.mode == Mode.STOP and not self.rates.any():
            if self._stop_outcome is not None:
                outcome, self._stop_outcome = self._stop_outcome, None
            self.mode = Mode.HOLD
            self.q_hold = q + 0.5 * dt * v
        return Tick(self.rates.copy(), desired_q, desired_v, desired_a, q, v, outcome, stops,
                    note)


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


def _duration_ns(value: Any, where: str) -> int:
    """A time_from_start or stamp of a trajectory file: seconds, or {sec, nanosec}."""
    if isinstance(value, dict):
        if set(value) - {'sec', 'nanosec'} or not all(
                isinstance(value.get(k, 0), int) and not isinstance(value.get(k, 0), bool)
                for k in ('sec', 'nanosec')):
            raise ParameterError(f'{where} = {value!r}: allowed: seconds, or a mapping of '
                                 'integer sec and nanosec')
        return int(value.get('sec', 0)) * NS + int(value.get('nanosec', 0))
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            value) or abs(value) > 1e9:
        raise ParameterError(f'{where} = {value!r}: allowed: a finite number of seconds '
                             '(|t| <= 1e9), or a mapping of integer sec and nanosec')
    return int(round(float(value) * NS))


def _floats(value: Any, where: str) -> tuple[float, ...]:
    if value is None:
        return ()
    if not isinstance(value, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise ParameterError(f'{where} = {value!r}: allowed: a list of numbers')
    return tuple(float(v) for v in value)


def _tolerance_list(value: Any, where: str) -> tuple[Tolerance, ...]:
    if value is None:
        return ()
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise ParameterError(f'{where} = {value!r}: allowed: a list of mappings of name, '
                             'position, velocity, acceleration')
    out = []
    for i, item in enumerate(value):
        unknown = set(item) - {'name', 'position', 'velocity', 'acceleration'}
        if unknown or not isinstance(item.get('name'), str):
            raise ParameterError(f'{where}[{i}] = {item!r}: allowed: a name (string) and '
                                 'position, velocity, acceleration (numbers)')
        nums = _floats([item.get(k, 0.0) for k in ('position', 'velocity', 'acceleration')],
                       f'{where}[{i}]')
        out.append(Tolerance(item['name'], *nums))
    return tuple(out)


def goal_from_mapping(doc: Any, where: str = 'trajectory') -> Goal:
    """A Goal of a JointTrajectory (or FollowJointTrajectory goal) written as a mapping, the
    way `ros2 topic pub` and `ros2 action send_goal` take it in YAML: joint_names, points
    (positions, velocities, accelerations, time_from_start as seconds or {sec, nanosec}),
    header.stamp; for a goal, the trajectory under `trajectory` with path_tolerance,
    goal_tolerance and goal_time_tolerance beside it.

    Raises:
        ParameterError: a key that is not one of these, or a value of the wrong kind, named.
    """
    if not isinstance(doc, dict):
        raise ParameterError(f'{where}: {type(doc).__name__}; allowed: a mapping with '
                             'joint_names and points (or trajectory)')
    goal_keys = {'trajectory', 'path_tolerance', 'goal_tolerance', 'goal_time_tolerance'}
    traj_keys = {'header', 'joint_names', 'points'}
    if 'trajectory' in doc:
        unknown = set(doc) - goal_keys
        traj = doc['trajectory']
        if not isinstance(traj, dict):
            raise ParameterError(f'{where}.trajectory = {traj!r}: allowed: a mapping')
    else:
        unknown = set(doc) - traj_keys
        traj = doc
    if unknown or set(traj) - traj_keys:
        bad = sorted(map(str, unknown or set(traj) - traj_keys))[0]
        raise ParameterError(f'{where}: unknown key {bad!r}; allowed: '
                             f'{", ".join(sorted(traj_keys | goal_keys))}')
    names = traj.get('joint_names', [])
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise ParameterError(f'{where}.joint_names = {names!r}: allowed: a list of names')
    header = traj.get('header') or {}
    if isinstance(header, dict) and set(header) - {'stamp', 'frame_id'}:
        bad = sorted(map(str, set(header) - {'stamp', 'frame_id'}))[0]
        raise ParameterError(f'{where}.header: unknown key {bad!r}; allowed: frame_id, stamp')
    if not isinstance(header, dict):
        raise ParameterError(f'{where}.header = {header!r}: allowed: a mapping of stamp')
    stamp = _duration_ns(header.get('stamp', 0), f'{where}.header.stamp')
    raw_points = traj.get('points', [])
    if not isinstance(raw_points, list):
        raise ParameterError(f'{where}.points = {raw_points!r}: allowed: a list')
    if len(raw_points) > MAX_POINTS:
        raise ParameterError(f'{where}.points: {len(raw_points)} points; allowed: at most '
                             f'{MAX_POINTS}')
    point_keys = {'positions', 'velocities', 'accelerations', 'effort', 'time_from_start'}
    points = []
    for i, raw in enumerate(raw_points):
        at = f'{where}.points[{i}]'
        if isinstance(raw, dict) and set(raw) - point_keys:
            bad = sorted(map(str, set(raw) - point_keys))[0]
            raise ParameterError(f'{at}: unknown key {bad!r}; allowed: '
                                 f'{", ".join(sorted(point_keys))}')
        if not isinstance(raw, dict):
            raise ParameterError(f'{at} = {raw!r}: allowed: a mapping of '
                                 f'{", ".join(sorted(point_keys))}')
        arrays = [_floats(raw.get(k), f'{at}.{k}') for k in (
            'positions', 'velocities', 'accelerations', 'effort')]
        points.append(Point(arrays[0], arrays[1], arrays[2], arrays[3], _duration_ns(
            raw.get('time_from_start', 0), f'{at}.time_from_start')))
    return Goal(tuple(names), tuple(points), stamp,
                _tolerance_list(doc.get('path_tolerance'), f'{where}.path_tolerance'),
                _tolerance_list(doc.get('goal_tolerance'), f'{where}.goal_tolerance'),
                _duration_ns(doc.get('goal_time_tolerance', 0), f'{where}.goal_time_tolerance'))


def load_trajectory_file(path: Any) -> Goal:
    """The Goal of a trajectory YAML file (goal_from_mapping).

    Raises:
        ParameterError: the file cannot be read, is not YAML, or is not a trajectory.
    """
    import yaml
    try:
        text = open(path, encoding='utf-8').read(2_000_001)
    except OSError as err:
        raise ParameterError(f'trajectory file {path}: cannot be read: {err.strerror}') from err
    if len(text) > 2_000_000:
        raise ParameterError(f'trajectory file {path}: over 2 MB; allowed: at most '
                             f'{MAX_POINTS} points')
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ParameterError(f'trajectory file {path}: not YAML: '
                             f'{str(err).splitlines()[0]}') from err
    return goal_from_mapping(doc, f'trajectory file {path}')


def goal_mapping(goal: Goal) -> dict[str, Any]:
    """The YAML mapping of a bare trajectory (the inverse of goal_from_mapping)."""
    def seconds(ns: int) -> float:
        return ns / NS
    points = []
    for p in goal.points:
        point: dict[str, Any] = {'positions': [float(x) for x in p.positions]}
        if p.velocities:
            point['velocities'] = [float(x) for x in p.velocities]
        if p.accelerations:
            point['accelerations'] = [float(x) for x in p.accelerations]
        point['time_from_start'] = seconds(p.time_from_start_ns)
        points.append(point)
    return {'joint_names': list(goal.joint_names), 'points': points}


def cycle_goal(cycle: Any, q0: Sequence[float]) -> Goal:
    """A duty cycle (model.params.DutyCycle) written as a trajectory: a point at every pulse
    breakpoint with the positions and velocities there. Cubic interpolation reproduces the
    trapezoid pulses exactly (positions are piecewise quadratic between breakpoints)."""
    from crane_sim.model.profiles import actuator_state, to_ns
    marks = {0, to_ns(cycle.duration_s)}
    for pulses in cycle.pulses:
        for p in pulses:
            marks.update(to_ns(m) for m in (p.start_s, p.start_s + p.ramp_s,
                                            p.stop_s - p.ramp_s, p.stop_s))
    points = []
    for t_ns in sorted(m for m in marks if 0 < m <= to_ns(cycle.duration_s)):
        q, v, _ = actuator_state(cycle, tuple(q0), t_ns / NS)
        points.append(Point(tuple(float(x) for x in q), tuple(float(x) for x in v),
                            time_from_start_ns=t_ns))
    return Goal(JOINTS, tuple(points))


def command_table(plan_: Plan, q0: Vec, limits: Limits, settings: Settings,
                  end_ns: int) -> tuple[npt.NDArray[np.int64], Vec]:
    """The commands the follower sends for plan_ (started at 0 from rest at q0), one per tick
    from 0 to end_ns: (times (n,) ns, rates (n, 4)), the table offline runs integrate with
    --commander trajectory (model.commanded.command_segments: ramped between rows, as
    crane_dynamics follows its commands)."""
    follower = Follower(limits, settings, q0)
    follower.follow(plan_)
    t_ns = np.arange(0, end_ns + 1, settings.period_ns, dtype=np.int64)
    rates = np.zeros((len(t_ns), 4))
    for k in range(len(t_ns) - 1):
        rates[k + 1] = follower.tick(int(t_ns[k]), follower.q_commanded, rates[k]).rates
    return t_ns, rates

def _per_actuator(prefix: str, given: dict[str, Any]) -> Vec:
    """The crane_dynamics parameters prefix<actuator>_<unit> (4,), given over the defaults."""
    from crane_sim.model.schema import DYNAMICS_NODE_ONLY
    out = []
    for name in JOINTS:
        spec = next(s for s in DYNAMICS_NODE_ONLY if s.name.startswith(f'{prefix}{name}_'))
        out.append(float(spec.check(given.get(spec.name, spec.default))))  # type: ignore
    return np.array(out)


@dataclass(frozen=True)
class ControllerSetup:
    """The trajectory controller's checked parameters with the crane it commands."""

    dynamics: Any
    settings: Settings
    limits: Limits
    joints: tuple[str, ...]
    shaper: InputShaper
    ei_tolerance: float
    trajectory_file: str
    wait_for_subscribers: int
    invalid_goals: str = 'reject'
    """reject: a goal that fails its checks is refused at goal time; abort: accepted, then
    aborted with its result code."""
    state_timeout: float = 2.0
    """Wall s without the crane's joint_states after which the active goal is aborted."""

    def shapers_for(self) -> Callable[[Vec], ShaperTable] | None:
        """The shaper table of a trajectory's middle positions (None: shaper none)."""
        if self.shaper is InputShaper.NONE:
            return None

        def table(q_mid: Vec) -> ShaperTable:
            return design_shapers(self.dynamics, self.shaper, self.ei_tolerance,
                                  float(q_mid[3]), float(q_mid[0]), self.settings.rate_hz)
        return table

    def plan(self, goal: Goal, now_ns: int, q_now: Vec, v_now: Vec) -> Plan:
        """plan() of a goal with this controller's settings, limits and shaper."""
        return plan(goal, now_ns, q_now, v_now, self.settings, self.limits, self.shapers_for())


def controller_setup(crane: dict[str, Any], controller: dict[str, Any]) -> ControllerSetup:
    """The trajectory controller's setup of crane_dynamics parameters (dotted names) and its
    own (schema.TRAJECTORY_CONTROLLER).

    Raises:
        ParameterError: a parameter of either that is unknown or out of range, joints not the
            four, or a shaper the load cannot take.
    """
    from crane_sim.model import schema
    from crane_sim.model.params import DynamicsParams
    dynamics = DynamicsParams.from_parameters(crane)
    values = schema.resolve(schema.TRAJECTORY_CONTROLLER, controller, schema.TRAJECTORY_NODE)
    joints = check_joints_parameter(list(values.raw('joints')))  # type: ignore[arg-type]
    limits = Limits(np.array(dynamics.q_low, dtype=float), np.array(dynamics.q_high,
                                                                    dtype=float),
                    _per_actuator('max_rate.', crane), _per_actuator('max_accel.', crane))
    setup = ControllerSetup(dynamics, settings_from_parameters(values), limits, joints,
                            values.choice('shaper', InputShaper),
                            values.num('shaper_ei_tolerance'),
                            values.text('trajectory_file'),
                            values.integer('wait_for_subscribers'),
                            values.text('invalid_goals'), values.num('state_timeout'))
    if setup.shaper is not InputShaper.NONE:   # refuse a shaper the load cannot take now
        design_shapers(dynamics, setup.shaper, setup.ei_tolerance, dynamics.q0[3],
                       dynamics.q0[0], setup.settings.rate_hz)
    return setup


def file_plan(setup: ControllerSetup, path: Any) -> Plan:
    """The plan of a trajectory file started at t = 0 from rest at the crane's initial state.

    Raises:
        ParameterError: the file is not a trajectory, or the trajectory is refused (its
            result code and why).
    """
    goal = load_trajectory_file(path)
    try:
        return setup.plan(goal, 0, np.array(setup.dynamics.q0, dtype=float), np.zeros(4))
    except TrajectoryRefused as err:
        raise ParameterError(f'trajectory file {path}: {err.code.name}: {err}') from err
