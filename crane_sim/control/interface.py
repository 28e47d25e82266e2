"""The controller interface: what a controller returns, the controllers known by name, and how a
host checks a command (what a controller is given: control.measurement).

A controller is an object built from a ControlSetup with one method, ``command(measurement)``,
called once per control period with the Measurement stamped t_k; it returns the four actuator
rates (rad/s, m/s, m/s, m/s, in the order of schema.ACTUATORS) that the command stamped
t_k + period holds. Hosts (the offline loop, the antisway_controller node) call it the same way
and check what it returns with checked_command: NaN, infinity, a wrong length, a rate beyond
the actuator's max_rate.* limit, or an exception stop the run (the node holds and reports
ERROR), naming the controller and what it returned. The crane is never moved by such a command.

A user's controller may declare parameters of its own: a class attribute PARAMETERS, a sequence
of parameter(name, default, unit, description, low, high, choices) records, each then an
antisway_controller parameter NAME.name (NAME: the class attribute NAME, default the last part
of its module's name), set by params files and `-c NAME.name:=VALUE` and checked as every
other parameter (controller_parameters); the controller reads it from setup.settings.
"""
from __future__ import annotations

import dataclasses
import importlib
import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from crane_sim.control.feedback import Feedback
from crane_sim.control.measurement import CONTROLLER_NODE, ControlSetup, Measurement
from crane_sim.errors import CraneSimError, ParameterError
from crane_sim.model.schema import ACTUATOR_UNITS, ACTUATORS, ANTISWAY_CONTROLLER, ParamSpec

Vec = npt.NDArray[np.float64]


class ControllerError(CraneSimError):
    """A controller returned what the crane must not be commanded, or raised."""


class Controller(Protocol):
    """A controller: built from a ControlSetup, asked for a command once per period."""

    def command(self, measurement: Measurement) -> Sequence[float] | Vec:
        """The actuator rates (4,) the command stamped measurement.t_ns + period holds."""


ControllerFactory = Callable[[ControlSetup], Controller]


class Profiles:
    """The reference motion itself, open loop: the rates of the duty cycle at the command's
    stamp (what control_profiles publishes)."""

    def __init__(self, setup: ControlSetup) -> None:
        del setup

    def command(self, measurement: Measurement) -> Vec:
        """The reference rates at the command's stamp."""
        return measurement.reference_next.rate


CONTROLLERS: dict[str, ControllerFactory] = {'profiles': Profiles, 'feedback': Feedback}
"""The controllers known by name (controller_factory)."""
CONTROLLER_NAMES = tuple(CONTROLLERS)


def controller_factory(name: str) -> ControllerFactory:
    """The controller class called name: one of CONTROLLER_NAMES, or module:attribute of a
    class (or function of a ControlSetup) importable from the Python path.

    Raises:
        ParameterError: an unknown name, or one that cannot be imported.
    """
    if name in CONTROLLERS:
        return CONTROLLERS[name]
    module, sep, attr = name.partition(':')
    allowed = (f'allowed: one of {", ".join(CONTROLLER_NAMES)}, or module:attribute of a '
               'controller class on the Python path (PYTHONPATH=FOLDER for a module in FOLDER)')
    if not sep or not module or not attr:
        raise ParameterError(f'{CONTROLLER_NODE}: parameter controller = {name!r}: unknown '
                             f'controller; {allowed}')
    try:
        found: Any = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as err:
        raise ParameterError(f'{CONTROLLER_NODE}: parameter controller = {name!r}: cannot '
                             f'import it ({err}); {allowed}') from err
    if not callable(found):
        raise ParameterError(f'{CONTROLLER_NODE}: parameter controller = {name!r}: not a '
                             f'class or function; {allowed}')
    return found  # type: ignore[no-any-return]


def parameter(name: str, default: bool | int | float | str | list[float], unit: str = '',
              description: str = '', low: float = -math.inf, high: float = math.inf,
              choices: tuple[str, ...] = ()) -> ParamSpec:
    """A parameter a controller declares (its class attribute PARAMETERS): the kind follows the
    default (bool, int, float, str, or a list of floats); low and high bound a number (every
    element of a list), choices a string.

    Raises:
        ParameterError: a default of another kind, or outside the bounds it declares.
    """
    kinds = {bool: 'bool', int: 'int', float: 'float', str: 'str', list: 'float_array'}
    kind = kinds.get(type(default))
    if kind is None:
        raise ParameterError(f'controller parameter {name} = {default!r}: a default of kind '
                             f'{type(default).__name__}; allowed: a bool, int, float, str or '
                             'list of floats')
    spec = ParamSpec(name, kind, default, unit, description, low, high, choices=choices)
    spec.check(default)
    return spec


RESERVED_PREFIXES = tuple(sorted({s.name.partition('.')[0] for s in ANTISWAY_CONTROLLER
                                  if '.' in s.name}))
"""Prefixes of antisway_controller's own parameters, which no user's controller may take."""


def controller_prefix(name: str) -> str:
    """The prefix NAME of controller name's parameters NAME.PARAM: its class attribute NAME,
    else the last part of its module's name ('' for a built-in controller)."""
    if name in CONTROLLERS:
        return ''
    factory = controller_factory(name)
    own = getattr(factory, 'NAME', None)
    return str(own) if own else name.partition(':')[0].rpartition('.')[2]


def controller_parameters(name: str) -> tuple[ParamSpec, ...]:
    """The parameters controller name declares (its PARAMETERS), named NAME.PARAM: extra
    antisway_controller parameters, checked as the others (none for a built-in controller,
    whose parameters are in schema.ANTISWAY_CONTROLLER).

    Raises:
        ParameterError: as controller_factory; PARAMETERS not a sequence of parameter()
            records, a name twice, or a prefix antisway_controller's own parameters use.
    """
    if name in CONTROLLERS:
        return ()
    declared: Any = getattr(controller_factory(name), 'PARAMETERS', ())
    prefix = controller_prefix(name)
    where = f'{CONTROLLER_NODE}: controller {name!r}: PARAMETERS'
    if isinstance(declared, (str, bytes)) or not isinstance(declared, Sequence) or not all(
            isinstance(spec, ParamSpec) for spec in declared):
        raise ParameterError(f'{where} = {declared!r}; allowed: a tuple of '
                             'crane_sim.control.interface.parameter(...) records')
    if declared and prefix in RESERVED_PREFIXES:
        raise ParameterError(f"{where}: prefix {prefix!r} (its NAME, or its module's name) is "
                             f"taken by antisway_controller's own parameters; allowed: any "
                             f'but {", ".join(RESERVED_PREFIXES)} (set the class attribute '
                             'NAME)')
    names = [spec.name for spec in declared]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ParameterError(f'{where}: {twice[0]!r} declared twice; allowed: each name once')
    return tuple(dataclasses.replace(spec, name=f'{prefix}.{spec.name}') for spec in declared)


def build_controller(name: str, setup: ControlSetup) -> Controller:
    """The controller called name built for setup.

    Raises:
        ParameterError: as controller_factory, or a controller that refuses its settings.
        ControllerError: one that raised anything else while being built.
    """
    factory = controller_factory(name)
    try:
        return factory(setup)
    except CraneSimError:
        raise
    except Exception as err:  # a user's controller: whatever it raises stops the run
        raise ControllerError(f'controller {name!r} raised {type(err).__name__} while being '
                              f'built: {err}') from err


def checked_command(name: str, controller: Controller, measurement: Measurement,
                    max_rates: tuple[float, ...]) -> Vec:
    """The controller's command for measurement, checked.

    Returns:
        The rates (4,), rad/s or m/s.
    Raises:
        ControllerError: the controller raised, or returned other than four finite rates each
            within its max_rate.* limit; the message names the controller, the time and what
            it returned.
    """
    when = f'at t = {measurement.t_s:.3f} s'
    try:
        raw = controller.command(measurement)
    except Exception as err:  # a user's controller: whatever it raises stops the run
        raise ControllerError(f'controller {name!r} raised {type(err).__name__} {when}: '
                              f'{err}') from err
    try:
        rates = np.array(raw, dtype=float).reshape(-1)
    except (TypeError, ValueError) as err:
        raise ControllerError(f'controller {name!r} returned {raw!r} {when}: not four '
                              'numbers') from err
    if rates.shape != (4,):
        raise ControllerError(f'controller {name!r} returned {raw!r} {when}: {rates.size} '
                              'rates; allowed: four (slew, luff_cylinder, telescope, winch)')
    for i, (rate, limit) in enumerate(zip(rates, max_rates)):
        unit = ACTUATOR_UNITS[ACTUATORS[i]]
        if not math.isfinite(rate):
            raise ControllerError(f'controller {name!r} returned {ACTUATORS[i]} rate '
                                  f'{float(rate)!r} {when}; allowed: a finite number')
        if abs(rate) > limit * (1.0 + 1e-12):
            raise ControllerError(
                f'controller {name!r} returned {ACTUATORS[i]} rate {rate:.6g} {unit} {when}, '
                f'beyond max_rate.{ACTUATORS[i]}_{unit.replace("/", "_per_")} = {limit:g} '
                f'{unit}; allowed: |rate| <= {limit:g} {unit}')
    return rates
