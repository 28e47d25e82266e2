"""The crane FMU's pythonfmu class: a thin adapter from FMI calls to fmu.stepper.CoSimCrane.

The FMU's resources hold the params files it was built from (build.BUILD_FILE lists them, with
the -p overrides); its parameters start from them. What a master sets is checked on the set
(the schema's range of that parameter) and, for what depends on several parameters, when the
crane is built (leaving initialization mode, or the first output read): a refusal raises, and
pythonfmu answers fmi2Fatal with the message in the log. A refused step returns False, which
pythonfmu answers with fmi2Discard; the message goes to the log first.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from pythonfmu import (  # type: ignore[import-untyped]
    Boolean,
    DefaultExperiment,
    Fmi2Causality,
    Fmi2Slave,
    Fmi2Variability,
    Integer,
    Real,
    String,
)
from pythonfmu.enums import Fmi2Status  # type: ignore[import-untyped]

from crane_sim.control.loop import controller_settings
from crane_sim.errors import ParameterError
from crane_sim.fmu.stepper import CoSimCrane, StepRefused
from crane_sim.fmu.variables import (
    COMMAND_INPUTS,
    COMMANDERS,
    WIND_INPUTS,
    FmuVariable,
    variables,
)
from crane_sim.model import kernels as kn
from crane_sim.model.scenario import Scenario, load_scenario
from crane_sim.model.schema import DYNAMICS, DYNAMICS_NODE_ONLY, resolve

BUILD_FILE = 'crane_sim_fmu.json'
"""In the FMU's resources: {'params': [params files, in order], 'overrides': {name: value},
'commander': the default commander, 'wind_drag': whether the wind is an input}."""

MODEL_IDENTIFIER = 'crane_sim'

_TYPES = {'float': Real, 'int': Integer, 'bool': Boolean, 'str': String}


def start_values(scenario: Scenario, commander: str, wind_drag: bool) -> dict[str, Any]:
    """Every variable's start value by FMU name: parameters from the scenario's params files
    over the schema's defaults, inputs at rest, the commander."""
    given = resolve(DYNAMICS + DYNAMICS_NODE_ONLY, scenario.parameters, 'crane_dynamics')
    out: dict[str, Any] = {}
    for v in variables(wind_drag):
        if v.spec is not None:
            value = given.raw(v.spec.name)
            out[v.name] = value[v.index] if isinstance(value, list) else value
        elif v.causality == 'input':
            out[v.name] = 0.0
    out['commander'] = commander
    return out


class CraneSimFmu(Fmi2Slave):  # type: ignore[misc]
    """crane_sim's crane and load as an FMI 2.0 co-simulation slave."""

    author = 'crane_sim developers'
    description = ('The load carried by a mobile crane (crane_sim): slew, luffing cylinder, '
                   'telescope and winch driving a load on an elastic rope')

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.modelName = MODEL_IDENTIFIER
        resources = Path(self.resources)
        build = json.loads((resources / BUILD_FILE).read_text())
        self._files = [resources / name for name in build['params']]
        self._overrides: dict[str, Any] = build['overrides']
        self._wind_drag = bool(build['wind_drag'])
        scenario = load_scenario(self._files, overrides=self._overrides)
        self._start = start_values(scenario, build['commander'], self._wind_drag)
        self._values = dict(self._start)
        self._vars = variables(self._wind_drag)
        self._t0 = 0.0
        self._stop: float | None = None
        self._crane: CoSimCrane | None = None
        self._out = np.zeros(kn.N_OUT)
        self._out_current = False
        """Before initialization ends: whether _out is the crane of the parameters as set."""
        self.default_experiment = DefaultExperiment(
            start_time=0.0, stop_time=scenario.cycle.duration_s,
            step_size=1.0 / scenario.dynamics.rate_hz)
        self._columns: dict[int, int] = {}
        """Value reference of each output -> its column in the output row."""
        for v in self._vars:
            var = self._scalar(v)
            self.register_variable(var)
            if v.causality == 'output':
                self._columns[var.value_reference] = kn.OUTPUT_COLUMNS.index(v.column)

    def _scalar(self, v: FmuVariable) -> Any:
        """The pythonfmu variable of v, with its getter and setter."""
        if v.causality == 'output':
            col = kn.OUTPUT_COLUMNS.index(v.column)
            return Real(v.name, causality=Fmi2Causality.output,
                        variability=Fmi2Variability.continuous, description=v.description,
                        getter=lambda: float(self._outputs()[col]))
        if v.causality == 'input':
            return Real(v.name, causality=Fmi2Causality.input,
                        variability=Fmi2Variability.continuous, description=v.description,
                        getter=lambda: self._values[v.name],
                        setter=lambda value: self._values.__setitem__(v.name, value))
        variability = Fmi2Variability.tunable if v.tunable else Fmi2Variability.fixed
        return _TYPES[v.kind](v.name, causality=Fmi2Causality.parameter,
                              variability=variability, description=v.description,
                              getter=lambda: self._values[v.name],
                              setter=lambda value: self._set_parameter(v, value))

    def get_real(self, vrs: list[int]) -> list[float]:
        """fmi2GetReal: outputs from one row, the rest by their getters."""
        row = self._outputs().tolist()
        columns = self._columns
        return [row[columns[vr]] if vr in columns else super(CraneSimFmu, self).get_real([vr])[0]
                for vr in vrs]

    def _set_parameter(self, v: FmuVariable, value: Any) -> None:
        """Set a parameter, checked (ParameterError: pythonfmu answers fmi2Fatal)."""
        value = v.check(value)
        if self._crane is not None and value != self._values[v.name] and not v.tunable:
            raise ParameterError(f'parameter {v.name} = {value!r}: fixed once initialized; '
                                 f'allowed: its value {self._values[v.name]!r} (fmi2Reset, '
                                 'then set it)')
        self._values[v.name] = value
        self._out_current = False
        if self._crane is not None:
            self._crane.limits = self._limits()

    def _limits(self) -> tuple[tuple[str, float], ...]:
        assert self._crane is not None
        return tuple((name, float(self._values[name])) for name, _ in self._crane.limits)

    def _overrides_now(self) -> dict[str, Any]:
        """The crane_dynamics parameters the master changed, as -p overrides."""
        out = dict(self._overrides)
        arrays: dict[str, list[Any]] = {}
        for v in self._vars:
            if v.spec is None or v.causality != 'parameter':
                continue
            value = self._values[v.name]
            if v.index >= 0:
                arrays.setdefault(v.spec.name, []).append(float(value))
            elif value != self._start[v.name]:
                out[v.spec.name] = float(value) if v.kind == 'float' else value
        for name, elements in arrays.items():
            starts = [self._start[f'{name}[{i + 1}]'] for i in range(len(elements))]
            if elements != starts:
                out[name] = elements
        return out

    def _build(self) -> CoSimCrane:
        """The crane of the current parameters (ParameterError names what is refused)."""
        scenario = load_scenario(self._files, overrides=self._overrides_now())
        commander = str(self._values['commander'])
        if commander == 'duty_cycle' and not any(scenario.cycle.pulses):
            raise ParameterError("parameter commander = 'duty_cycle': the params files hold "
                                 "no pulses; allowed: 'inputs'")
        settings = None if commander in COMMANDERS else controller_settings(self._files)
        crane = CoSimCrane(scenario, commander, self._stop, settings)
        self._out = crane.outputs()
        return crane

    def _outputs(self) -> Any:
        """The output row; before initialization ends, of a crane built from the parameters
        as set (once per change)."""
        if self._crane is None and not self._out_current:
            self._out = self._build().outputs()
            self._out_current = True
        return self._out

    def setup_experiment(self, start_time: float, stop_time: float | None,
                         tolerance: float | None) -> None:
        """The crane's t = 0 is the master's start time."""
        self._t0 = float(start_time)
        self._stop = None if stop_time is None else float(stop_time) - self._t0

    def exit_initialization_mode(self) -> None:
        """Build the crane from the parameters set (ParameterError: fmi2Fatal)."""
        self._crane = self._build()

    def do_step(self, current_time: float, step_size: float) -> bool:
        """One communication step; False (fmi2Discard) with a log message if refused."""
        try:
            if self._crane is None:
                self._crane = self._build()
            if self._wind_drag:
                self._wind(self._crane)
            rates = None
            if self._crane.commander == 'inputs':
                rates = np.array([float(self._values[n]) for n in COMMAND_INPUTS])
            self._crane.step(current_time - self._t0, step_size, rates)
        except StepRefused as err:
            self.log(f'{self.instance_name}: fmi2DoStep at t = {current_time!r} s refused: '
                     f'{err}', Fmi2Status.discard)
            return False
        self._out = self._crane.outputs()
        return True

    def _wind(self, crane: CoSimCrane) -> None:
        """Pass the wind inputs on (StepRefused for one out of its range)."""
        for v in self._vars:
            if v.causality == 'input' and v.name in WIND_INPUTS:
                try:
                    v.check(self._values[v.name])
                except ParameterError as err:
                    crane.failed = f'input {v.name}: {err}'
                    raise StepRefused(crane.failed) from err
        crane.set_wind(*(float(self._values[name]) for name in WIND_INPUTS))

    def _get_fmu_state(self) -> dict[str, Any]:
        """fmi2GetFMUstate: the variables and the crane's whole stepping state."""
        crane = self._crane or self._build()
        return {'values': dict(self._values), 'crane': crane.snapshot(),
                'out': self._out.copy(), 'initialized': self._crane is not None}

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        """fmi2SetFMUstate: back to a state from _get_fmu_state."""
        same = state['values'] == self._values
        self._values = dict(state['values'])
        if self._crane is None or not same:
            self._crane = self._build()
        self._crane.restore(state['crane'])
        self._out, self._out_current = state['out'].copy(), True
        if not state['initialized']:
            self._crane = None
