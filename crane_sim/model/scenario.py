"""A scenario: the dynamics parameters and the duty cycle that drives them, from params files."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crane_sim.model.params import (
    CONTROL_NODE,
    DYNAMICS_NODE,
    DutyCycle,
    DynamicsParams,
    node_parameters,
    read_params_files,
)
from crane_sim.model.profiles import check_cycle_limits


@dataclass(frozen=True)
class Scenario:
    """A dynamics parameter set and the duty cycle that drives it."""

    dynamics: DynamicsParams
    cycle: DutyCycle
    parameters: dict[str, Any]
    """The crane_dynamics parameters as given (dotted names), to record beside a run."""


def load_scenario(paths: list[str | Path] | tuple[str | Path, ...], *,
                  overrides: dict[str, Any] | None = None) -> Scenario:
    """Read params files and build the checked scenario (the duty cycle checked on the crane).

    Args:
        paths: ROS 2 params files, later ones overriding earlier ones.
        overrides: crane_dynamics parameters (dotted names) applied last, like ``-p name:=v``.
    Raises:
        ParameterError: as DynamicsParams, DutyCycle, or an actuator driven past its limit.
    """
    sections = read_params_files(paths)
    given = node_parameters(sections, DYNAMICS_NODE) | (overrides or {})
    dynamics = DynamicsParams.from_parameters(given)
    cycle = DutyCycle.from_parameters(node_parameters(sections, CONTROL_NODE))
    check_cycle_limits(dynamics, cycle)
    return Scenario(dynamics, cycle, given)
