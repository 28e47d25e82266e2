"""The tolerance checks, as joint_trajectory_controller's: a goal's JointTolerance lists over the
controller's defaults, the path check while a goal runs and the goal check after its end.
"""
from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from crane_sim.model.schema import ACTUATOR_UNITS
from crane_sim.runtime.trajectory.goals import (
    JOINTS,
    POSITION_UNITS,
    Outcome,
    ResultCode,
    Tolerance,
    TrajectoryRefused,
    Vec,
)
from crane_sim.timebase import NS


class PlanTolerances(Protocol):
    """What the checks read of an interpolation.Plan (its tolerances and its end)."""

    @property
    def path_tolerance(self) -> Vec: ...

    @property
    def goal_tolerance(self) -> Vec: ...

    @property
    def goal_velocity_tolerance(self) -> Vec: ...

    @property
    def goal_time_tolerance_s(self) -> float: ...

    @property
    def end_ns(self) -> int: ...

    @property
    def end_s(self) -> float: ...

    @property
    def raw_end_s(self) -> float: ...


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




def path_violation(plan_: PlanTolerances, error: Vec, t_ns: int) -> Outcome | None:
    """PATH_TOLERANCE_VIOLATED when a joint's error (desired - measured, (4,)) at t_ns is
    beyond its path tolerance (0: not checked); None otherwise."""
    bad = (plan_.path_tolerance > 0) & (np.abs(error) > plan_.path_tolerance)
    if not bad.any():
        return None
    i = int(np.argmax(bad))
    return Outcome(ResultCode.PATH_TOLERANCE_VIOLATED, (
        f'path tolerance violated: {JOINTS[i]!r} is {error[i]:+.6g} '
        f'{POSITION_UNITS[i]} off the trajectory at t = {t_ns / NS:.3f} s; '
        f'allowed: {plan_.path_tolerance[i]:g} {POSITION_UNITS[i]}'))


def goal_outcome(plan_: PlanTolerances, error: Vec, v: Vec, t_ns: int,
                 unchecked_goal_warning: float) -> Outcome | None:
    """At or after the plan's end: SUCCESSFUL once every joint is within its goal position and
    velocity tolerances (saying so when a joint without one ends farther than
    unchecked_goal_warning from its target), GOAL_TOLERANCE_VIOLATED when not within them
    goal_time_tolerance after the end, None while it may still get there.

    Args:
        plan_: the plan followed.
        error: desired - measured positions (4,), rad or m.
        v: the measured rates (4,), /s.
        t_ns: the clock now, ns.
        unchecked_goal_warning: rad or m (0: never warn).
    """
    p = plan_
    outside = ((p.goal_tolerance > 0) & (np.abs(error) > p.goal_tolerance)) | (
        (p.goal_velocity_tolerance > 0) & (np.abs(v) > p.goal_velocity_tolerance))
    late = (t_ns - p.end_ns) / NS
    if not outside.any():
        shaped = (f' (shaped: the trajectory ended at {p.end_s:.3f} s from its '
                  f'start, {p.end_s - p.raw_end_s:.3f} s after its last point)'
                  if p.end_s > p.raw_end_s else '')
        errors = ', '.join(f'{JOINTS[i]} {error[i]:+.3g} {POSITION_UNITS[i]}'
                           for i in range(4))
        warn = unchecked_goal_warning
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
        return Outcome(ResultCode.SUCCESSFUL, f'Goal successfully reached{shaped}{caveat}; '
                       f'joint errors: {errors}', warn=bool(far))
    if p.goal_time_tolerance_s > 0 and late > p.goal_time_tolerance_s:
        i = int(np.argmax(outside))
        return Outcome(ResultCode.GOAL_TOLERANCE_VIOLATED, (
            f'Aborted due to goal_time_tolerance exceeding by {late:.3f} seconds: '
            f'{JOINTS[i]!r} is {error[i]:+.6g} {POSITION_UNITS[i]} off the goal, '
            f'moving at {v[i]:+.6g} {ACTUATOR_UNITS[JOINTS[i]]}; allowed: '
            f'{p.goal_tolerance[i]:g} {POSITION_UNITS[i]}, '
            f'{p.goal_velocity_tolerance[i]:g} {ACTUATOR_UNITS[JOINTS[i]]}'))
    return None
