"""The commander FMU of config/cosim: control_profiles as a pythonfmu slave.

Its outputs are the four actuator rates of the params files' duty cycle, shaped by their
shaper, at each communication point (the profile's value there, which a master holds over the
crane's next step). A master couples them to the crane FMU's command.* inputs.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from pythonfmu import (  # type: ignore[import-untyped]
    DefaultExperiment,
    Fmi2Causality,
    Fmi2Slave,
    Fmi2Variability,
    Real,
)

from crane_sim.fmu.variables import COMMAND_INPUTS
from crane_sim.model.profiles import actuator_state
from crane_sim.model.scenario import load_scenario
from crane_sim.model.schema import ACTUATOR_UNITS, ACTUATORS

BUILD_FILE = 'crane_sim_commander.json'
"""In the FMU's resources: {'params': [params files, in order]}."""

MODEL_IDENTIFIER = 'crane_sim_commander'


class CommanderFmu(Fmi2Slave):  # type: ignore[misc]
    """The duty cycle of params files (shaped) as four rate outputs."""

    author = 'crane_sim developers'
    description = "crane_sim's control_profiles: the duty cycle's actuator rates, shaped"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.modelName = MODEL_IDENTIFIER
        resources = Path(self.resources)
        build = json.loads((resources / BUILD_FILE).read_text())
        scenario = load_scenario([resources / name for name in build['params']])
        self._cycle, self._q0 = scenario.cycle, scenario.dynamics.q0
        self._t0 = 0.0
        self._t = 0.0
        self.default_experiment = DefaultExperiment(
            start_time=0.0, stop_time=self._cycle.duration_s,
            step_size=1.0 / scenario.dynamics.rate_hz)
        for i, (name, actuator) in enumerate(zip(COMMAND_INPUTS, ACTUATORS)):
            self.register_variable(Real(
                name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                description=f'{actuator} rate of the duty cycle, {ACTUATOR_UNITS[actuator]}',
                getter=lambda i=i: float(actuator_state(self._cycle, self._q0, self._t)[1][i])))

    def setup_experiment(self, start_time: float, stop_time: float | None,
                         tolerance: float | None) -> None:
        """The cycle's t = 0 is the master's start time."""
        self._t0, self._t = float(start_time), 0.0

    def do_step(self, current_time: float, step_size: float) -> bool:
        """Move to the next communication point."""
        self._t = current_time + step_size - self._t0
        return True
