"""The FMU's variables, from the schema: parameters, inputs and outputs with units.

A float-array parameter of the schema becomes one scalar per element, named as FMI's structured
naming convention writes an array (``crane.heel_pivot_m[1]``, 1-based). Nothing here imports
pythonfmu: the docs table (``python -m crane_sim.param_docs``) and the tests read it without
the FMU extra.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from crane_sim.errors import ParameterError
from crane_sim.model.schema import (
    ACTUATOR_UNITS,
    ACTUATORS,
    DYNAMICS,
    DYNAMICS_NODE_ONLY,
    MAX_ACCEL_PREFIX,
    MAX_RATE_PREFIX,
    ParamSpec,
)

NODE_ONLY = ('diagnostics_rate_hz', 'real_time_factor', 'lockstep', 'publish_tf',
             'frame_prefix', 'wind.live_timeout_s')
"""crane_dynamics parameters of the ROS node alone: not FMU parameters."""

WIND_INPUTS = ('wind.mean_speed_m_per_s', 'wind.direction_deg')
"""Parameters that are inputs instead when the FMU is built with wind.drag on."""

COMMANDERS = ('duty_cycle', 'inputs')
"""What drives the crane: the params files' duty cycle (shaped by its shaper), or the four
rate inputs held over each communication step; or else a closed-loop controller by name
(crane_sim.control.controller_factory)."""

COMMAND_INPUTS = tuple(f'command.{a}_{ACTUATOR_UNITS[a].replace("/", "_per_")}'
                       for a in ACTUATORS)
"""The rate inputs, in the order of ACTUATORS: command.slew_rad_per_s, ... (rad/s, m/s)."""


@dataclass(frozen=True)
class FmuVariable:
    """One scalar variable of the FMU.

    name: the FMI name; spec: the schema parameter behind it (None for outputs and the
    commander); index: the element of an array parameter (0-based; -1 for a scalar);
    column: the output column (kernels.OUTPUT_COLUMNS name) of an output.
    """

    name: str
    causality: str
    kind: str
    unit: str
    description: str
    spec: ParamSpec | None = None
    index: int = -1
    column: str = ''

    @property
    def tunable(self) -> bool:
        """May change between communication steps: the command limits only (the crane's
        geometry, the load and the rope fix the initial state and the state's layout)."""
        return self.causality == 'parameter' and self.name.startswith(MAX_RATE_PREFIX)

    def check(self, value: object) -> object:
        """value checked against the schema's type and range (elements one by one).

        Raises:
            ParameterError: naming the variable, the value, its unit and what is allowed.
        """
        if self.spec is None:
            if self.name == 'commander' and value not in COMMANDERS:
                _check_controller(value)
            return value
        if self.index < 0:
            return self.spec.check(value)
        element = ParamSpec(self.name, self.spec.kind.removesuffix('_array'), 0.0,
                            self.spec.unit, '', self.spec.low, self.spec.high)
        return element.check(value)


def _parameter(spec: ParamSpec, causality: str = 'parameter') -> list[FmuVariable]:
    if spec.kind == 'float_array':
        return [FmuVariable(f'{spec.name}[{i + 1}]', causality, 'float', spec.unit,
                            f'{spec.description} (element {i + 1})', spec, i)
                for i in range(spec.length)]
    return [FmuVariable(spec.name, causality, spec.kind, spec.unit, spec.description, spec)]


_OUTPUTS: tuple[tuple[str, str, str], ...] = (
    ('slew', 'rad', 'phi: platform slew angle'),
    ('luff_cylinder', 'm', 's: luffing cylinder length'),
    ('telescope', 'm', 'L: telescopic boom length'),
    ('winch', 'm', 'l: unstretched rope length paid out'),
    ('slew_rate', 'rad/s', 'slew rate over the last step (the held input with commander'
     ' inputs, once max_accel.* lets the drive reach it)'),
    ('luff_cylinder_rate', 'm/s', 'luffing cylinder rate over the last step'),
    ('telescope_rate', 'm/s', 'telescope rate over the last step'),
    ('winch_rate', 'm/s', 'winch rate over the last step'),
    ('boom_angle', 'rad', 'alpha: boom angle above the horizontal'),
) + tuple((f'tip_{c}', 'm', f'boom tip {c}, world') for c in 'xyz') + tuple(
    (f'hook_{c}', 'm', f'hook (the rope-load joint) {c}, world') for c in 'xyz') + tuple(
    (f'block_{c}', 'm', f"the rope's end {c}, world: the hook block with four slings, else"
     ' the hook') for c in 'xyz') + tuple(
    (f'com_{c}', 'm', f'load centre of mass {c}, world') for c in 'xyz') + tuple(
    (f'quat_{c}', '', f'load attitude quaternion, {c} part (body to world)') for c in 'wxyz'
) + (
    ('psi', 'rad', 'Psi: Bryant angle about x (wrapped to (-pi, pi])'),
    ('theta', 'rad', 'Theta: Bryant angle about y'),
    ('phi', 'rad', 'Phi: Bryant angle about z (wrapped to (-pi, pi])'),
    ('rope_angle', 'rad', 'rope angle from the vertical'),
    ('sway_radial', 'rad', 'rope angle in the boom plane (radial part)'),
    ('sway_tangential', 'rad', 'rope angle across the boom plane (tangential part)'),
    ('tension', 'N', 'rope tension'),
) + tuple((f'sling_tension_{i}', 'N', f'tension of sling {i} (0 with a single rope)')
          for i in range(1, 5)) + tuple(
    (f'drag_{c}', 'N', f'air drag on the load {c}, world (0 with wind.drag off)')
    for c in 'xyz')


def _check_controller(value: object) -> None:
    """Refuse (ParameterError) a commander that is neither of COMMANDERS nor a controller."""
    from crane_sim.control.interface import CONTROLLER_NAMES, controller_factory
    allowed = (f'allowed: {", ".join(map(repr, COMMANDERS))}, a controller '
               f'({", ".join(CONTROLLER_NAMES)}), or module:attribute of a controller class')
    if not isinstance(value, str):
        raise ParameterError(f'parameter commander = {value!r}: unknown value; {allowed}')
    try:
        controller_factory(value)
    except ParameterError as err:
        raise ParameterError(f'parameter commander = {value!r}: unknown value ({err}); '
                             f'{allowed}') from err


def parameters() -> list[FmuVariable]:
    """The FMU's parameters: the schema's crane, rope, load, initial state, integration and
    command limits (not the node's own), then commander."""
    specs = [s for s in DYNAMICS + DYNAMICS_NODE_ONLY
             if s.name not in NODE_ONLY and (s in DYNAMICS or s.name.startswith(
                 (MAX_RATE_PREFIX, MAX_ACCEL_PREFIX)))]
    out = [v for spec in specs for v in _parameter(spec)]
    out.append(FmuVariable('commander', 'parameter', 'str', '',
                           "what drives the crane: duty_cycle (the params files' cycle, shaped"
                           ' by their shaper), inputs (the command.* rates, held over each'
                           ' communication step), or a closed-loop controller by name (feedback,'
                           ' or module:attribute) following the duty cycle'))
    return out


def inputs(wind_drag: bool) -> list[FmuVariable]:
    """The rate inputs, and the mean wind (speed, direction) where wind.drag is on."""
    rates = [FmuVariable(name, 'input', 'float', ACTUATOR_UNITS[a],
                         f'{a} rate command, held over the communication step (commander'
                         ' inputs)')
             for name, a in zip(COMMAND_INPUTS, ACTUATORS)]
    wind = [v for spec in DYNAMICS if spec.name in WIND_INPUTS
            for v in _parameter(spec, 'input')] if wind_drag else []
    return rates + wind


def _stability_outputs() -> tuple[tuple[str, str, str], ...]:
    """The stability columns (model.outriggers.COLUMNS), generated from that layout: each
    entry an output with its unit ('-' there: none)."""
    from crane_sim.model.outriggers import COLUMNS
    out = []
    for f in COLUMNS.fields:
        for i, (name, unit) in enumerate(zip(f.entry_names(), f.entry_units())):
            part = f' (entry {i + 1} of {f.width})' if f.width > 1 else ''
            out.append((name, '' if unit == '-' else unit, f.doc + part))
    return tuple(out)


def outputs() -> list[FmuVariable]:
    """The outputs, each a column of the core's output table: those listed here, then the
    stability columns as their layout declares them."""
    return [FmuVariable(name, 'output', 'float', unit, text, column=name)
            for name, unit, text in _OUTPUTS + _stability_outputs()]


LAST_ERROR = 'last_error'
"""The String output holding the reason of the instance's last refusal ('' if none)."""


def diagnostics() -> list[FmuVariable]:
    """The String output last_error: what the logger says, readable with fmi2GetString."""
    return [FmuVariable(LAST_ERROR, 'output', 'str', '',
                        "the reason of this instance's last refused call or step (fmi2Fatal, "
                        "fmi2Discard), '' if none: the log message, readable without the "
                        'logger; fmi2GetString answers it in every state')]


def variables(wind_drag: bool) -> list[FmuVariable]:
    """Every variable of an FMU built with wind.drag = wind_drag, in value-reference order."""
    params = [v for v in parameters() if not (wind_drag and v.name in WIND_INPUTS)]
    return params + inputs(wind_drag) + outputs() + diagnostics()


UNITS: dict[str, tuple[dict[str, int], float]] = {
    'm': ({'m': 1}, 1.0), 'kg': ({'kg': 1}, 1.0), 's': ({'s': 1}, 1.0),
    'rad': ({'rad': 1}, 1.0), 'deg': ({'rad': 1}, math.pi / 180.0), 'Hz': ({'s': -1}, 1.0),
    'm/s': ({'m': 1, 's': -1}, 1.0), 'm/s^2': ({'m': 1, 's': -2}, 1.0),
    'rad/s': ({'rad': 1, 's': -1}, 1.0), 'rad/s^2': ({'rad': 1, 's': -2}, 1.0),
    'N': ({'kg': 1, 'm': 1, 's': -2}, 1.0),
    'N/m': ({'kg': 1, 's': -2}, 1.0), 'N s/m': ({'kg': 1, 's': -1}, 1.0),
    'kg/m^3': ({'kg': 1, 'm': -3}, 1.0),
    'N m/rad': ({'kg': 1, 'm': 2, 's': -2, 'rad': -1}, 1.0),
    'N m s/rad': ({'kg': 1, 'm': 2, 's': -1, 'rad': -1}, 1.0),
}
"""Every unit the FMU's variables use, as FMI 2.0 BaseUnit exponents and factor to SI."""


def markdown_table() -> str:
    """The variables as a Markdown table (docs/fmu.md), FMU built with wind.drag off; the
    two wind rows say where they turn into inputs."""
    rows = ['| name | causality | type | unit | start | description |',
            '|---|---|---|---|---|---|']
    for v in parameters() + inputs(False) + outputs() + diagnostics():
        causality = v.causality
        if v.name in WIND_INPUTS:
            causality = 'parameter (input with wind.drag on)'
        start = ''
        if v.spec is not None:
            default = v.spec.default
            value = default[v.index] if isinstance(default, list) else default
            start = f'`{str(value).lower() if isinstance(value, bool) else value!r}`'
        elif v.name == 'commander':
            start = '`duty_cycle` (`inputs` without pulses)'
        elif v.causality == 'input':
            start = '`0.0`'
        text = v.description.replace('|', '\\|')
        rows.append(f'| `{v.name}` | {causality}{", tunable" if v.tunable else ""} | {v.kind} |'
                    f' {v.unit} | {start} | {text} |')
    return '\n'.join(rows) + '\n'
