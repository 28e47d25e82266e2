"""The trajectory controller's setup: its checked parameters with the crane it commands, and
the plan of a trajectory file.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from crane_sim.errors import ParameterError
from crane_sim.model.enums import InputShaper
from crane_sim.runtime.trajectory.goals import (
    JOINTS,
    Goal,
    Limits,
    Settings,
    TrajectoryRefused,
    Vec,
    check_joints_parameter,
    load_trajectory_file,
    settings_from_parameters,
)
from crane_sim.runtime.trajectory.interpolation import Plan, ShaperTable, design_shapers, plan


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
    result_timeout: float = 10.0
    """Wall s the action server keeps an ended goal's status and result."""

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
                            values.text('invalid_goals'), values.num('state_timeout'),
                            values.num('result_timeout'))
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
