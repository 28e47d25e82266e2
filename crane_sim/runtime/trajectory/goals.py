"""The goal handling: what a goal, a trajectory file and a forward command hold, and the checks
of what they hold that need no crane state (joints, points, numbers, times); the result codes
and outcomes control_msgs defines.
"""
from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np
import numpy.typing as npt

from crane_sim.errors import CraneSimError, ParameterError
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


def _finite(values: Sequence[float], what: str, index: int, joints: Sequence[str]) -> None:
    for name, value in zip(joints, values):
        if not math.isfinite(value):
            raise TrajectoryRefused(
                ResultCode.INVALID_GOAL,
                f'point {index}: {what} of {name!r} is {value!r}; allowed: finite numbers')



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


@dataclass
class Outcome:
    """How a followed goal ended: its result code (None: canceled) and error_string."""

    code: ResultCode | None
    message: str
    warn: bool = False
    """A SUCCESSFUL outcome that the log should still show as a warning."""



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
