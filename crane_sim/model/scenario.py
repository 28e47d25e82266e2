"""A scenario: the dynamics parameters and the duty cycle that drives them, from params files."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crane_sim.model.params import DutyCycle, DynamicsParams, NodeOptions
from crane_sim.model.profiles import check_cycle_limits
from crane_sim.model.schema import (
    CONTROL_NODE,
    CONTROL_PROFILES,
    DYNAMICS,
    DYNAMICS_NODE,
    DYNAMICS_NODE_ONLY,
    check_ros_types,
    max_accels,
    max_rates,
)
from crane_sim.model.shaping import commanded_cycle
from crane_sim.model.stability import check_integrable
from crane_sim.params_file import node_parameters, read_params_file, require_section


@dataclass(frozen=True)
class Scenario:
    """A dynamics parameter set, the duty cycle that drives it and the node's options (which an
    offline bag follows: diagnostics rate, /tf, frame prefix)."""

    dynamics: DynamicsParams
    cycle: DutyCycle
    parameters: dict[str, Any]
    """The crane_dynamics parameters as given (dotted names), to record beside a run."""
    options: NodeOptions


def load_scenario(paths: list[str | Path] | tuple[str | Path, ...], *,
                  overrides: dict[str, Any] | None = None,
                  control_overrides: dict[str, Any] | None = None,
                  check_cycle: bool = True) -> Scenario:
    """Read params files and build the checked scenario: the duty cycle as control_profiles
    commands it (shaped by its shaper), checked on the crane; the fixed RK4 step checked on the
    model (stability.check_integrable).

    Args:
        paths: ROS 2 params files, later ones overriding earlier ones.
        overrides: crane_dynamics parameters (dotted names) applied last, like ``-p name:=v``.
        control_overrides: control_profiles parameters applied last (``--shaper``).
        check_cycle: check the duty cycle on the crane's limits (False where nothing follows
            it: an FMU whose commander is its inputs).
    Raises:
        ParameterError: a file without a section for crane_dynamics or control_profiles, none
            for crane_dynamics at all, a value ROS 2 would type otherwise (an integer for a
            double), as DynamicsParams, NodeOptions, check_integrable, DutyCycle, or an
            actuator driven past its position, rate or acceleration limit (with repeat: in any
            repetition), or a shaper the load cannot take (shaping.shape_cycle).
    """
    sections: dict[str, dict[str, Any]] = {}
    for path in paths:
        own = read_params_file(path)
        require_section(own, (DYNAMICS_NODE, CONTROL_NODE), f'params file {path}')
        for key, values in own.items():
            sections.setdefault(key, {}).update(values)
    require_section(sections, (DYNAMICS_NODE,), 'params files ' + ', '.join(map(str, paths)))
    given = node_parameters(sections, DYNAMICS_NODE) | (overrides or {})
    control = node_parameters(sections, CONTROL_NODE) | (control_overrides or {})
    check_ros_types(DYNAMICS + DYNAMICS_NODE_ONLY, given, DYNAMICS_NODE)
    check_ros_types(CONTROL_PROFILES, control, CONTROL_NODE)
    dynamics = DynamicsParams.from_parameters(given)
    options = NodeOptions.from_parameters(given)
    check_integrable(dynamics)
    cycle = commanded_cycle(control, dynamics)
    if check_cycle:
        check_cycle_limits(dynamics, cycle, max_rates(given), max_accels(given))
    return Scenario(dynamics, cycle, given, options)
