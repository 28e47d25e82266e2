"""The crane FMU's pythonfmu class: a thin adapter from FMI calls to fmu.stepper.CoSimCrane.

The FMU's resources hold the params files it was built from (build.BUILD_FILE lists them, with
the -p overrides); its parameters start from them. What a master sets is checked on the set
(the schema's range of that parameter) and, for what depends on several parameters, when the
crane is built (leaving initialization mode, or the first output read): a refusal raises, and
pythonfmu answers fmi2Fatal with the message in the log. A refused step returns False, which
pythonfmu answers with fmi2Discard; the message goes to the log first. Either way the reason is
also the String output last_error.

Every call pythonfmu makes into the class goes through _fmi_call, which checks it against FMI
2.0's state machine (a call in a state that does not allow it raises) and, when it raises,
takes back the references pythonfmu 0.7 is about to drop: its C wrapper
(src/pythonfmu/PySlaveInstance.cpp, handle_py_exception) releases the class, the instance and
its log queue at every Python exception and keeps using them, and releases them once more when
the instance is freed; without one reference each taken here, the instance is freed under the
wrapper and the master's process crashes (the crash at exit of issue 27).
"""
from __future__ import annotations

import atexit
import ctypes
import functools
import hashlib
import io
import json
import os
import pickle
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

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
from crane_sim.errors import CraneSimError, ParameterError
from crane_sim.fmu.stepper import CoSimCrane, FmiCallError, StepRefused
from crane_sim.fmu.variables import (
    COMMAND_INPUTS,
    COMMANDERS,
    LAST_ERROR,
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

INSTANTIATED, INITIALIZATION, STEP_COMPLETE, STEP_FAILED, TERMINATED = (
    'instantiated', 'initialization mode', 'step complete', 'step failed', 'terminated')
"""FMI 2.0's co-simulation states an instance passes through (fmi2Reset: INSTANTIATED)."""

ANY_STATE = (INSTANTIATED, INITIALIZATION, STEP_COMPLETE, STEP_FAILED, TERMINATED)
READABLE = (INITIALIZATION, STEP_COMPLETE, STEP_FAILED, TERMINATED)
"""Where FMI 2.0 allows fmi2GetReal and the others."""

STATE_MAGIC = b'crane_sim FMU state v1\n'
REFUSED_MAGIC = b'crane_sim FMU state refused\n'
"""The first bytes of a serialized FMU state: the state (then its SHA-256, then the pickle),
or a state that could not be serialized (then the reason, UTF-8)."""

F = TypeVar('F', bound=Callable[..., Any])


def _hold(*objects: object) -> None:
    """Take one reference to each object that nothing releases (pythonfmu releases it)."""
    for obj in objects:
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))


_RELEASED_AT_EXIT: set[str] = set()
"""The FMU binaries whose global interpreter state is released at the interpreter's exit."""


def _release_at_exit(resources: Path) -> None:
    """Have the interpreter's exit release pythonfmu's global PyState of this FMU's binary
    (its exported finalizePythonInterpreter), once per binary, when the master is a Python
    process (sys.orig_argv set; not where the binary started the interpreter itself).

    pythonfmu 0.7's binary holds that state in a global std::shared_ptr and sets it to nullptr
    again in a function marked __attribute__((destructor)). Its std::regex makes the library
    impossible to unload (GNU unique symbols), so both run at the process's exit: first the
    shared_ptr's static destructor (it frees the state and its reference count), then the
    destructor function, whose assignment releases the freed count once more (a decrement of
    4 bytes in freed memory: malloc's list pointers there, the process aborting later with
    "corrupted double-linked list"). Released here, before both, the pointer is null and
    neither releases anything."""
    binary = resources.parent / 'binaries' / 'linux64' / f'{MODEL_IDENTIFIER}.so'
    key = str(binary)
    if key in _RELEASED_AT_EXIT or not sys.orig_argv or not sys.platform.startswith('linux'):
        return
    try:
        library = ctypes.CDLL(key, mode=os.RTLD_NOLOAD | os.RTLD_LOCAL)
        release = library.finalizePythonInterpreter
    except (OSError, AttributeError):
        return
    release.restype, release.argtypes = None, []
    _RELEASED_AT_EXIT.add(key)
    atexit.register(release)


def _fmi_call(call: str, states: tuple[str, ...]) -> Callable[[F], F]:
    """Wrap a method pythonfmu calls for call: refused (FmiCallError) outside states, or after
    an earlier refusal; on any exception the reason goes to last_error and the references
    pythonfmu drops are taken back (module docstring)."""
    def wrap(method: F) -> F:
        @functools.wraps(method)
        def guarded(self: CraneSimFmu, *args: Any) -> Any:
            try:
                if self._fatal:
                    raise FmiCallError(f'{call}: refused, this instance failed earlier '
                                       f'({self._fatal}); allowed: fmi2Reset (then start '
                                       'again) or fmi2FreeInstance')
                if self._mode not in states:
                    raise FmiCallError(f'{call} in state {self._mode!r}: not allowed by FMI '
                                       f'2.0; allowed in: {", ".join(states)}')
                return method(self, *args)
            except BaseException as err:
                self._refused(err)
                raise
        return guarded  # type: ignore[return-value]
    return wrap


@dataclass
class FmuState:
    """What fmi2GetFMUstate hands the master: the instance's variables, FMI state and crane.

    data: the state (None for one that cannot be used); refused: why not; build: the SHA-256
    of the FMU's resources it belongs to; cached: its serialized bytes, once asked for.
    """

    data: dict[str, Any] | None
    refused: str = ''
    build: str = ''
    cached: bytes | None = None

    def to_bytes(self) -> bytes:
        """The state as bytes that a new process reads back (from_bytes); never raises: a
        state that cannot be pickled gives the bytes of a refusal, with the reason."""
        if self.cached is None:
            if self.data is None:
                self.cached = REFUSED_MAGIC + self.refused.encode()
            else:
                try:
                    body = pickle.dumps({'build': self.build, 'data': self.data}, protocol=5)
                    self.cached = STATE_MAGIC + hashlib.sha256(body).digest() + body
                except Exception as err:  # noqa: BLE001 (a controller's own objects)
                    self.cached = REFUSED_MAGIC + (f'the FMU state could not be serialized: '
                                                   f'{type(err).__name__}: {err}').encode()
        return self.cached

    @classmethod
    def from_bytes(cls, raw: bytes) -> FmuState:
        """A state read from to_bytes' bytes; never raises: damaged or foreign bytes give a
        state whose fmi2SetFMUstate is refused with the reason."""
        if raw.startswith(REFUSED_MAGIC):
            return cls(None, raw[len(REFUSED_MAGIC):].decode(errors='replace'))
        digest, body = raw[len(STATE_MAGIC):][:32], raw[len(STATE_MAGIC) + 32:]
        if not raw.startswith(STATE_MAGIC) or hashlib.sha256(body).digest() != digest:
            return cls(None, f'the {len(raw)} bytes given to fmi2DeSerializeFMUstate are not a '
                             'serialized crane_sim FMU state (wrong header or SHA-256); '
                             'allowed: bytes from fmi2SerializeFMUstate of this FMU')
        try:
            saved = _StateUnpickler(io.BytesIO(body)).load()
            return cls(saved['data'], build=saved['build'], cached=raw)
        except Exception as err:  # noqa: BLE001 (bytes from outside)
            return cls(None, f'the serialized FMU state does not load: {type(err).__name__}: '
                             f'{err}')


class _StateUnpickler(pickle.Unpickler):
    """Loads numpy's arrays and crane_sim's classes only: a serialized state is bytes a master
    kept on disk, not code to run."""

    _NUMPY = ('numpy', 'numpy.core.multiarray', 'numpy._core.multiarray', 'numpy.dtypes',
              'numpy.core.numeric', 'numpy._core.numeric', 'numpy.random._pickle')
    _BUILTINS = ('set', 'frozenset', 'complex', 'slice', 'range', 'bytearray')

    def find_class(self, module: str, name: str) -> Any:
        found = None
        if module in self._NUMPY or (module == 'builtins' and name in self._BUILTINS):
            found = super().find_class(module, name)
        elif module == 'crane_sim' or module.startswith('crane_sim.'):
            found = super().find_class(module, name)
            found = found if isinstance(found, type) else None
        if found is None:
            raise pickle.UnpicklingError(f'{module}.{name}: not a class of crane_sim or '
                                         "numpy's arrays; a state of a controller from "
                                         'elsewhere is not deserialized')
        return found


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
        self._mode = INSTANTIATED
        self._fatal = ''
        """Why an earlier call raised (fmi2Fatal): every later call but fmi2Reset is refused."""
        self.last_error = ''
        self.modelName = MODEL_IDENTIFIER
        resources = Path(self.resources)
        _release_at_exit(resources)
        build = json.loads((resources / BUILD_FILE).read_text())
        self._files = [resources / name for name in build['params']]
        self._build_id = hashlib.sha256(b''.join(
            f.read_bytes() for f in [resources / BUILD_FILE] + self._files)).hexdigest()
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
        self._by_vr: dict[int, FmuVariable] = {}
        for v in self._vars:
            var = self._scalar(v)
            self.register_variable(var)
            self._by_vr[var.value_reference] = v
            if v.causality == 'output' and v.column:
                self._columns[var.value_reference] = kn.OUTPUT_COLUMNS.index(v.column)
        self._last_error_vr = next(vr for vr, v in self._by_vr.items() if v.name == LAST_ERROR)

    def _Fmi2Slave__apply_start_value(self, var: Any) -> None:  # noqa: N802
        """pythonfmu's writing of a start value into modelDescription.xml (at the build), read
        by the getter: the FMI calls refuse reading values in state instantiated."""
        var.start = var.getter()

    def _refused(self, err: BaseException) -> None:
        """An exception is on its way to pythonfmu: its reason in last_error, the instance
        refusing from now on, and the references pythonfmu will drop taken back."""
        reason = str(err) if isinstance(err, CraneSimError) else f'{type(err).__name__}: {err}'
        self.last_error = reason
        self._fatal = self._fatal or reason
        _hold(type(self), self, self.log_queue)

    def _scalar(self, v: FmuVariable) -> Any:
        """The pythonfmu variable of v, with its getter and setter."""
        if v.name == LAST_ERROR:
            return String(v.name, causality=Fmi2Causality.output,
                          variability=Fmi2Variability.discrete, description=v.description,
                          getter=lambda: self.last_error)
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

    def _variables(self, vrs: list[int], kind: str, call: str) -> list[FmuVariable]:
        """The variables of value references vrs, each of type kind (FmiCallError if not)."""
        out = []
        for vr in vrs:
            v = self._by_vr.get(vr)
            if v is None or v.kind != kind:
                what = 'no variable' if v is None else f'variable {v.name} of type {v.kind}'
                raise FmiCallError(f'{call}: value reference {vr}: {what}; allowed: a '
                                   f'{kind} variable of this FMU')
            out.append(v)
        return out

    def _get(self, vrs: list[int], kind: str, call: str) -> list[Any]:
        return [self.vars[vr].getter() for vr, _ in zip(vrs, self._variables(vrs, kind, call))]

    @_fmi_call('fmi2GetReal', READABLE)
    def get_real(self, vrs: list[int]) -> list[float]:
        """fmi2GetReal: outputs from one row, the rest by their getters."""
        self._variables(vrs, 'float', 'fmi2GetReal')
        row = self._outputs().tolist()
        columns = self._columns
        return [row[columns[vr]] if vr in columns else float(self.vars[vr].getter())
                for vr in vrs]

    @_fmi_call('fmi2GetInteger', READABLE)
    def get_integer(self, vrs: list[int]) -> list[int]:
        return [int(x) for x in self._get(vrs, 'int', 'fmi2GetInteger')]

    @_fmi_call('fmi2GetBoolean', READABLE)
    def get_boolean(self, vrs: list[int]) -> list[bool]:
        return [bool(x) for x in self._get(vrs, 'bool', 'fmi2GetBoolean')]

    def get_string(self, vrs: list[int]) -> list[str]:
        """fmi2GetString; last_error alone is answered in every state, after a refusal too."""
        if vrs and all(vr == self._last_error_vr for vr in vrs):
            return [self.last_error] * len(vrs)
        return self._get_string(vrs)

    @_fmi_call('fmi2GetString', READABLE)
    def _get_string(self, vrs: list[int]) -> list[str]:
        return [str(x) for x in self._get(vrs, 'str', 'fmi2GetString')]

    def _set(self, vrs: list[int], values: list[Any], kind: str, call: str) -> None:
        """Set the variables vrs (parameters and inputs only; after initialization, inputs and
        tunable parameters, fixed ones only to their value; none once terminated)."""
        if self._mode == TERMINATED:
            raise FmiCallError(f'{call} in state {self._mode!r}: not allowed by FMI 2.0; '
                               f'allowed in: {", ".join(ANY_STATE[:-1])}')
        for vr, v, value in zip(vrs, self._variables(vrs, kind, call), values):
            if v.causality == 'output':
                raise FmiCallError(f'{call}: variable {v.name} is an output; allowed: a '
                                   'parameter or an input')
            self.vars[vr].setter(value)

    @_fmi_call('fmi2SetReal', ANY_STATE)
    def set_real(self, vrs: list[int], values: list[float]) -> None:
        self._set(vrs, values, 'float', 'fmi2SetReal')

    @_fmi_call('fmi2SetInteger', ANY_STATE)
    def set_integer(self, vrs: list[int], values: list[int]) -> None:
        self._set(vrs, values, 'int', 'fmi2SetInteger')

    @_fmi_call('fmi2SetBoolean', ANY_STATE)
    def set_boolean(self, vrs: list[int], values: list[bool]) -> None:
        self._set(vrs, values, 'bool', 'fmi2SetBoolean')

    @_fmi_call('fmi2SetString', ANY_STATE)
    def set_string(self, vrs: list[int], values: list[str]) -> None:
        self._set(vrs, values, 'str', 'fmi2SetString')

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
        """The crane of the current parameters (ParameterError names what is refused). The
        duty cycle is checked on the crane only where the commander follows it."""
        commander = str(self._values['commander'])
        scenario = load_scenario(self._files, overrides=self._overrides_now(),
                                 check_cycle=commander != 'inputs')
        if commander == 'duty_cycle' and not any(scenario.cycle.pulses):
            raise ParameterError("parameter commander = 'duty_cycle': the params files hold "
                                 "no pulses; allowed: 'inputs'")
        settings = None if commander in COMMANDERS else controller_settings(
            self._files, {'controller': commander})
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

    @_fmi_call('fmi2SetupExperiment', (INSTANTIATED,))
    def setup_experiment(self, start_time: float, stop_time: float | None,
                         tolerance: float | None) -> None:
        """The crane's t = 0 is the master's start time."""
        self._t0 = float(start_time)
        self._stop = None if stop_time is None else float(stop_time) - self._t0

    @_fmi_call('fmi2EnterInitializationMode', (INSTANTIATED,))
    def enter_initialization_mode(self) -> None:
        self._mode = INITIALIZATION

    @_fmi_call('fmi2ExitInitializationMode', (INITIALIZATION,))
    def exit_initialization_mode(self) -> None:
        """Build the crane from the parameters set (ParameterError: fmi2Fatal)."""
        self._crane = self._build()
        self._mode = STEP_COMPLETE

    @_fmi_call('fmi2DoStep', (STEP_COMPLETE, STEP_FAILED))
    def do_step(self, current_time: float, step_size: float) -> bool:
        """One communication step; False (fmi2Discard) with a log message and last_error if
        refused."""
        assert self._crane is not None
        try:
            if self._wind_drag:
                self._wind(self._crane)
            rates = None
            if self._crane.commander == 'inputs':
                rates = np.array([float(self._values[n]) for n in COMMAND_INPUTS])
            self._crane.step(current_time - self._t0, step_size, rates)
        except StepRefused as err:
            self.last_error = (f'{self.instance_name}: fmi2DoStep at t = {current_time!r} s '
                               f'refused: {err}')
            self.log(self.last_error, Fmi2Status.discard)
            self._mode = STEP_FAILED
            self._out = self._crane.outputs()
            return False
        self._out = self._crane.outputs()
        return True

    @_fmi_call('fmi2Terminate', (STEP_COMPLETE, STEP_FAILED))
    def terminate(self) -> None:
        self._mode = TERMINATED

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

    @_fmi_call('fmi2GetFMUstate', ANY_STATE)
    def _get_fmu_state(self) -> FmuState:
        """fmi2GetFMUstate: the variables, the FMI state and the crane's whole stepping
        state (a crane only once initialized)."""
        crane = self._crane
        return FmuState({'values': dict(self._values), 'mode': self._mode, 't0': self._t0,
                         'stop': self._stop, 'last_error': self.last_error,
                         'crane': None if crane is None else crane.snapshot(),
                         'out': self._out.copy(), 'out_current': self._out_current},
                        build=self._build_id)

    @_fmi_call('fmi2SetFMUstate', ANY_STATE)
    def _set_fmu_state(self, state: FmuState) -> None:
        """fmi2SetFMUstate: back to a state from _get_fmu_state (or fmi2DeSerializeFMUstate)."""
        if not isinstance(state, FmuState):
            raise FmiCallError(f'fmi2SetFMUstate: {type(state).__name__} is not an FMU state '
                               'of this FMU; allowed: one from fmi2GetFMUstate or '
                               'fmi2DeSerializeFMUstate')
        if state.data is None:
            raise FmiCallError(f'fmi2SetFMUstate: {state.refused}')
        if state.build != self._build_id:
            raise FmiCallError('fmi2SetFMUstate: the state is of an FMU built from other '
                               'params files or overrides; allowed: a state of this FMU')
        data = state.data
        self._t0, self._stop = data['t0'], data['stop']
        if data['crane'] is None:
            self._crane = None
        else:
            if self._crane is None or data['values'] != self._values:
                self._values = dict(data['values'])
                self._crane = self._build()
            self._crane.restore(data['crane'])
        self._values = dict(data['values'])
        self._mode = data['mode']
        self.last_error = data['last_error']
        self._out, self._out_current = data['out'].copy(), data['out_current']

    @staticmethod
    def _fmu_state_to_bytes(state: Any) -> bytes:
        """fmi2SerializedFMUstateSize and fmi2SerializeFMUstate (pythonfmu calls them on the
        class, so they must not raise: a failure is a refusal in the bytes)."""
        if not isinstance(state, FmuState):
            return FmuState(None, f'{type(state).__name__} is not an FMU state of this FMU'
                            ).to_bytes()
        return state.to_bytes()

    @staticmethod
    def _fmu_state_from_bytes(raw: bytes) -> FmuState:
        """fmi2DeSerializeFMUstate (on the class: never raises; bytes that are not a state
        give one that fmi2SetFMUstate refuses with the reason)."""
        return FmuState.from_bytes(bytes(raw))
