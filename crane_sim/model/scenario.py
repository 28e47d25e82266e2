"""A scenario: the dynamics parameters and the duty cycle that drives them, from params files."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from crane_sim.model.params import (CONTROL_NODE, DYNAMICS_NODE, DutyCycle, DynamicsParams,
                                    node_parameters, read_params_files)
from crane_sim.model.profiles import check_cycle_limits


@dataclass(frozen=True)
class Scenario:
    """A dynamics parameter set and the duty cycle that drives it."""

    dynamics: DynamicsParams
    cycle: DutyCycle


def load_scenario(paths: list[str | Path] | tuple[str | Path, ...]) -> Scenario:
    """Read params files and build the checked scenario (the duty cycle checked on the crane).

    Raises:
        ParameterError: as DynamicsParams, DutyCycle, or an actuator driven past its limit.
    """
    sections = read_params_files(paths)
    dynamics = DynamicsParams.from_parameters(node_parameters(sections, DYNAMICS_NODE))
    cycle = DutyCycle.from_parameters(node_parameters(sections, CONTROL_NODE))
    check_cycle_limits(dynamics, cycle)
    return Scenario(dynamics, cycle)
