"""Frozen parameter sets built from ROS 2 params files, checked on construction."""
from __future__ import annotations

import math
import re
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml

from crane_sim.errors import ParameterError
from crane_sim.model import schema
from crane_sim.model.loads import four_slings
from crane_sim.model.schema import ACTUATORS
from crane_sim.model.wind import WindParams

DYNAMICS_NODE = 'crane_dynamics'
CONTROL_NODE = 'control_profiles'

Vec = npt.NDArray[np.float64]


MAX_FILE_BYTES = 1 << 20
"""Largest params file read (bytes); ROS 2 params files are a few kB."""

MAX_YAML_NODES = 100_000
"""Most YAML nodes (scalars, lists, mappings) a params file may hold."""

MAX_YAML_DEPTH = 50
"""Deepest nesting of lists and mappings a params file may have."""

_PLAIN = 'tag:crane_sim,2025:ros_scalar'
_NO_VALUE = object()
"""What an empty plain scalar (``key:`` with nothing after it) reads as; refused later."""

_INT = re.compile(r'[ \t\n\v\f\r]*[-+]?(?:0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)')
_DOUBLE = re.compile(
    r'[ \t\n\v\f\r]*[-+]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?'
    r'|0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][-+]?[0-9]+)?'
    r'|inf(?:inity)?|nan(?:\([0-9A-Za-z_]*\))?)', re.IGNORECASE)
_TRUE = frozenset('Y y yes Yes YES true True TRUE on On ON'.split())
_FALSE = frozenset('N n no No NO false False FALSE off Off OFF'.split())
_SPECIAL = {'.nan': math.nan, '.NaN': math.nan, '.NAN': math.nan}
_SPECIAL.update({f'{s}{inf}': (-math.inf if s == '-' else math.inf)
                 for s in ('', '+', '-') for inf in ('.inf', '.Inf', '.INF')})


def ros_scalar(text: str) -> bool | int | float | str:
    """An unquoted YAML scalar as ROS 2 types it (rcl_yaml_param_parser's rules).

    The first that matches the whole text: a bool word (true, yes, on, y and their capitalised
    forms; false, no, off, n); an integer as C's strtol reads it (0x1f, 017 octal, in int64);
    a double as strtod reads it (1.0e12, 1e5, inf, nan, .inf, .nan), not overflowing; else the
    text itself, a string. Quoted scalars are always strings.
    """
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    if _INT.fullmatch(text):
        body = text.strip().lstrip('+')
        sign = -1 if body.startswith('-') else 1
        digits = body.lstrip('-')
        if digits[:2].lower() == '0x':
            value = sign * int(digits[2:], 16)
        else:
            value = sign * int(digits, 8 if digits.startswith('0') and len(digits) > 1 else 10)
        if -(1 << 63) <= value < (1 << 63):
            return value
    if text in _SPECIAL:
        return _SPECIAL[text]
    if _DOUBLE.fullmatch(text):
        body = text.strip()
        word = body.lstrip('+-').lower()
        if word.startswith(('inf', 'nan')):
            return float(body[:len(body) - len(word)] + word[:3])
        hexa = word.startswith('0x')
        number = float.fromhex(body) if hexa else float(body)
        mantissa = re.split('[pP]' if hexa else '[eE]', word[2:] if hexa else word)[0]
        if (math.isinf(number) or 0.0 < abs(number) < sys.float_info.min
                or (number == 0.0 and mantissa.strip('0.') != '')):
            return text   # strtod reports ERANGE: rcl keeps the text, a string
        return number
    return text


class _Refused(yaml.MarkedYAMLError):
    """Something in a params file that ROS 2 does not accept, or a file too big to read."""


class _ParamsLoader(yaml.SafeLoader):
    """YAML as ROS 2 reads a params file: unquoted scalars typed by ros_scalar, quoted ones
    strings; no aliases; no duplicate keys; at most MAX_YAML_NODES nodes."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._nodes = 0
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise _Refused(None, None, f'alias *{event.anchor}: ROS 2 params files do not '
                           'support anchors and aliases', event.start_mark)
        self._nodes += 1
        self._depth += 1
        if self._nodes > MAX_YAML_NODES or self._depth > MAX_YAML_DEPTH:
            raise _Refused(None, None, f'more than {MAX_YAML_NODES} YAML nodes or nested more '
                           f'than {MAX_YAML_DEPTH} deep', self.peek_event().start_mark)
        node = super().compose_node(parent, index)
        self._depth -= 1
        return node

    def compose_scalar_node(self, anchor: Any) -> Any:
        event = self.get_event()
        tag = 'tag:yaml.org,2002:str' if event.style in ("'", '"') else _PLAIN
        return yaml.ScalarNode(tag, event.value, event.start_mark, event.end_mark,
                               style=event.style)

    def construct_mapping(self, node: Any, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, Any] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if not isinstance(key, (str, int, float, bool)):
                raise _Refused(None, None, f'a key that is not a name: {key!r}',
                               key_node.start_mark)
            if key in seen:
                raise _Refused(None, None, f'duplicate key {key!r} (first at line '
                               f'{seen[key].line + 1})', key_node.start_mark)
            seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep=True)


_ParamsLoader.add_constructor(
    _PLAIN, lambda loader, node: ros_scalar(node.value) if node.value else _NO_VALUE)


def parse_value(text: str, name: str = 'value') -> Any:
    """A ``-p name:=value`` value as ROS 2 reads it: a YAML scalar or list, typed by ros_scalar.

    Raises:
        ParameterError: not YAML, a mapping, an empty value, or a list ROS 2 refuses.
    """
    try:
        value = yaml.load(text, Loader=_ParamsLoader)  # noqa: S506 (a SafeLoader)
    except yaml.YAMLError as err:
        raise ParameterError(f'parameter {name} = {text!r}: not a ROS 2 parameter value '
                             f'({_one_line(err)})') from err
    return _checked_value(name, _NO_VALUE if value is None else value, f'-p {name}')


def _one_line(err: Exception) -> str:
    return ' '.join(str(err).split())


def _checked_value(name: str, value: Any, where: str) -> Any:
    """value if ROS 2 accepts it as a parameter value, else a ParameterError."""
    if value is _NO_VALUE:
        raise ParameterError(f'{where}: parameter {name} has no value; allowed: a bool, '
                             'number, string or list of one of them')
    if isinstance(value, dict):
        raise ParameterError(f'{where}: parameter {name} = {value!r}: a mapping is not a '
                             'value; allowed: a bool, number, string or list of one of them')
    if isinstance(value, list):
        kinds = {type(v) for v in value}
        if any(v is _NO_VALUE or isinstance(v, (list, dict)) for v in value) or len(kinds) > 1:
            shown = [None if v is _NO_VALUE else v for v in value]
            raise ParameterError(
                f'{where}: parameter {name} = {shown!r}: ROS 2 accepts only lists of one kind'
                ' of scalar (write every number of a list of doubles with a decimal point, '
                'e.g. [1.0, 2.5]); allowed: a list of bools, integers, doubles or strings')
    return value


def read_params_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read one ROS 2 params file.

    Args:
        path: a YAML file in the params-file format (``node: ros__parameters: ...``, node
            keys optionally nested under namespaces).
    Returns:
        The node sections: the key as written (``crane_dynamics``, ``/**/crane_dynamics``,
        ``/**``, ``ns/node`` for nested keys) to its flattened parameters.
    Raises:
        ParameterError: the file is missing, a folder, too big, binary or not UTF-8, not YAML
            as ROS 2 reads it (aliases, duplicate keys...), empty, or not in the params-file
            format, or a value is empty or a mapping.
    """
    where = f'params file {path}'
    try:
        with open(path, 'rb') as stream:
            data = stream.read(MAX_FILE_BYTES + 1)
    except OSError as err:
        raise ParameterError(f'{where}: cannot read: {err.strerror}') from err
    if len(data) > MAX_FILE_BYTES:
        raise ParameterError(f'{where}: larger than {MAX_FILE_BYTES} bytes; allowed: a params '
                             'file of at most 1 MiB')
    if b'\0' in data:
        raise ParameterError(f'{where}: a binary file (it holds NUL bytes); allowed: a YAML '
                             'params file')
    try:
        text = data.decode('utf-8')
    except UnicodeDecodeError as err:
        raise ParameterError(f'{where}: not UTF-8 text (byte {err.start}); allowed: a YAML '
                             'params file in UTF-8') from err
    try:
        doc = yaml.load(text, Loader=_ParamsLoader)  # noqa: S506 (a SafeLoader)
    except yaml.YAMLError as err:
        raise ParameterError(f'{where}: not a ROS 2 params file: {_one_line(err)}') from err
    example = '(e.g. /**/crane_dynamics: ros__parameters: {rate_hz: 50.0})'
    if doc is None or doc is _NO_VALUE:
        raise ParameterError(f'{where}: empty; allowed: node sections {example}')
    if not isinstance(doc, dict):
        raise ParameterError(f'{where}: a {type(doc).__name__}, not a mapping of node names; '
                             f'allowed: node sections {example}')
    sections: dict[str, dict[str, Any]] = {}
    _sections(doc, '', sections, where)
    return sections


def _sections(doc: dict[Any, Any], prefix: str, out: dict[str, dict[str, Any]],
              where: str) -> None:
    for key, body in doc.items():
        name = f'{prefix}{key}'
        if isinstance(body, dict) and 'ros__parameters' in body:
            params = body['ros__parameters']
            if params is _NO_VALUE:
                params = {}
            if not isinstance(params, dict) or set(body) != {'ros__parameters'}:
                raise ParameterError(
                    f'{where}: section {name!r}: expected only a ros__parameters mapping; '
                    f'found {sorted(map(str, body))!r}')
            flat = schema.flatten(params)
            for param, value in flat.items():
                _checked_value(param, value, f'{where}: section {name!r}')
            for param, value in _empty_mappings(params):
                raise ParameterError(
                    f'{where}: section {name!r}: parameter {param} = {value!r}: a mapping is '
                    'not a value; allowed: a bool, number, string or list of one of them')
            out.setdefault(name, {}).update(flat)
        elif isinstance(body, dict) and body and all(isinstance(b, dict) for b in body.values()):
            _sections(body, f'{name}/', out, where)   # a namespace holding node sections
        else:
            found = (f'keys {sorted(map(str, body))!r}' if isinstance(body, dict)
                     else repr(None if body is _NO_VALUE else body))
            raise ParameterError(f'{where}: section {name!r} has no ros__parameters mapping; '
                                 f'found {found}; allowed: {name}: ros__parameters: ...')


def _empty_mappings(params: dict[Any, Any], prefix: str = '') -> list[tuple[str, Any]]:
    found: list[tuple[str, Any]] = []
    for key, value in params.items():
        if isinstance(value, dict):
            found += [(f'{prefix}{key}', value)] if not value else _empty_mappings(
                value, f'{prefix}{key}.')
    return found


def read_params_files(paths: list[str | Path] | tuple[str | Path, ...]) -> dict[str, dict]:
    """Read ROS 2 params files (read_params_file), later files overriding earlier ones.

    Returns:
        The sections of every file merged in order.
    Raises:
        ParameterError: as read_params_file.
    """
    sections: dict[str, dict[str, Any]] = {}
    for path in paths:
        for key, values in read_params_file(path).items():
            sections.setdefault(key, {}).update(values)
    return sections


def section_matches(key: str, node: str) -> bool:
    """Whether the params-file section key applies to a node named node, in any namespace."""
    return key in ('/**', node) or key.endswith('/' + node)


def node_parameters(sections: dict[str, dict], node: str) -> dict[str, Any]:
    """The parameters a node named ``node`` (in any namespace) receives from these sections."""
    merged: dict[str, Any] = {}
    for key, values in sections.items():
        if section_matches(key, node):
            merged.update(values)
    return merged


def require_section(sections: dict[str, dict], nodes: tuple[str, ...], where: str) -> None:
    """Refuse sections none of which is for one of nodes, listing the sections found.

    Raises:
        ParameterError: naming where the sections came from, the nodes and the sections.
    """
    if not any(section_matches(key, node) for key in sections for node in nodes):
        found = ', '.join(repr(k) for k in sections) or 'none'
        raise ParameterError(
            f'{where}: no section for {" or ".join(nodes)}; sections found: {found}; allowed: '
            + ' or '.join(f'{n}, /**/{n} or /**' for n in nodes))


def _vec3(values: tuple[float, ...]) -> tuple[float, float, float]:
    return values[0], values[1], values[2]


@dataclass(frozen=True)
class CraneGeometry:
    """Boom heel, luffing cylinder pins, as in docs/model.md section 2 (m, rad)."""

    heel_pivot_m: tuple[float, float, float]
    cylinder_base_distance_m: float
    cylinder_base_angle_rad: float
    cylinder_boom_distance_m: float

    def cylinder_length(self, boom_angle_rad: float) -> float:
        """Luffing cylinder length s (m) giving the boom angle alpha (rad)."""
        a, d = self.cylinder_base_distance_m, self.cylinder_boom_distance_m
        gamma = boom_angle_rad + self.cylinder_base_angle_rad
        return math.sqrt(a * a + d * d - 2.0 * a * d * math.cos(gamma))

    def boom_angle(self, cylinder_length_m: float) -> float:
        """Boom angle alpha (rad) above horizontal for a cylinder length s (m)."""
        a, d = self.cylinder_base_distance_m, self.cylinder_boom_distance_m
        cos_gamma = (a * a + d * d - cylinder_length_m ** 2) / (2.0 * a * d)
        return math.acos(cos_gamma) - self.cylinder_base_angle_rad

    def cylinder_range_m(self) -> tuple[float, float]:
        """Open interval of cylinder lengths the pin triangle allows (m)."""
        a, d = self.cylinder_base_distance_m, self.cylinder_boom_distance_m
        return abs(a - d), a + d


@dataclass(frozen=True)
class RopeParams:
    """Rope model and constants (N/m, N s/m, rad/s)."""

    model: str
    stiffness_n_per_m: float
    damping_n_s_per_m: float
    constraint_stabilisation_rad_per_s: float


@dataclass(frozen=True)
class LoadParams:
    """The load: model, coupling, orientation coordinates, mass (kg) and cuboid size (m)."""

    model: str
    coupling: str
    orientation: str
    mass_kg: float
    size_m: tuple[float, float, float]
    min_cos_theta: float

    def inertia_centre(self) -> Vec:
        """J_C (kg m^2), 3x3, about the centre of mass in the body frame."""
        a, b, c = self.size_m
        m = self.mass_kg
        return np.diag([m / 12 * (b * b + c * c), m / 12 * (a * a + c * c),
                        m / 12 * (a * a + b * b)])

    def hook_offset(self) -> Vec:
        """r_h (m): the hook-up point, centre of the top face, in the body frame."""
        return np.array([0.0, 0.0, self.size_m[2] / 2.0])

    def inertia_hook(self) -> Vec:
        """J_H (kg m^2), 3x3, about the hook-up point in the body frame."""
        r = self.hook_offset()
        return self.inertia_centre() + self.mass_kg * (r @ r * np.eye(3) - np.outer(r, r))


@dataclass(frozen=True)
class InitialLoad:
    """Initial placement and motion of the load (docs/model.md section 6)."""

    eta_m: float
    xi_m: float
    hook_depth: str
    zeta_m: float
    hook_velocity_m_per_s: tuple[float, float, float]
    bryant_angles_rad: tuple[float, float, float]
    angular_velocity_rad_per_s: tuple[float, float, float]


@dataclass(frozen=True)
class DynamicsParams:
    """Everything crane_dynamics and the offline runs need to build and step the model."""

    rate_hz: float
    substeps: int
    diagnostics_rate_hz: float
    real_time_factor: float
    lockstep: bool
    publish_tf: bool
    frame_prefix: str
    gravity_m_per_s2: float
    crane: CraneGeometry
    q0: tuple[float, float, float, float]
    q_low: tuple[float, float, float, float]
    q_high: tuple[float, float, float, float]
    rope: RopeParams
    load: LoadParams
    initial: InitialLoad
    method: str
    rtol: float
    atol: float
    suspension: four_slings.SlingParams = four_slings.SlingParams()
    wind: WindParams = WindParams()

    @property
    def step_ns(self) -> int:
        """Output (and command) period in integer nanoseconds."""
        return int(round(1e9 / self.rate_hz))

    @classmethod
    def from_parameters(cls, given: dict[str, Any]) -> DynamicsParams:
        """Build from dotted parameter names (a flattened ros__parameters mapping).

        Raises:
            ParameterError: a value is of the wrong type, out of range, or geometrically
                infeasible (cylinder triangle, limits, initial state).
        """
        v = schema.resolve(schema.DYNAMICS + schema.DYNAMICS_NODE_ONLY, given, DYNAMICS_NODE)
        crane = CraneGeometry(
            heel_pivot_m=_vec3(v.vec('crane.heel_pivot_m')),
            cylinder_base_distance_m=v.num('crane.cylinder_base_distance_m'),
            cylinder_base_angle_rad=math.radians(v.num('crane.cylinder_base_angle_deg')),
            cylinder_boom_distance_m=v.num('crane.cylinder_boom_distance_m'),
        )
        limits: dict[str, tuple[float, float]] = {}
        for name in ('luff_cylinder', 'telescope', 'winch'):
            key = f'crane.{name}_limits_m'
            low, high = v.vec(key)
            if not low < high:
                raise ParameterError(
                    f'parameter {key} = {v.raw(key)!r} m: lower limit not below upper limit; '
                    'allowed: [low, high] with low < high')
            limits[name] = (low, high)
        s_min, s_max = crane.cylinder_range_m()
        s_low, s_high = limits['luff_cylinder']
        if not (s_min < s_low and s_high < s_max):
            raise ParameterError(
                f'parameter crane.luff_cylinder_limits_m = {[s_low, s_high]!r} m: outside the '
                f'pin triangle of a = {crane.cylinder_base_distance_m:g} m, '
                f'd = {crane.cylinder_boom_distance_m:g} m; allowed: limits strictly inside '
                f'({s_min:g}, {s_max:g}) m')
        alpha0 = math.radians(v.num('crane.initial_boom_angle_deg'))
        s0 = crane.cylinder_length(alpha0)
        q0 = (v.num('crane.initial_slew_rad'), s0, v.num('crane.initial_telescope_m'),
              v.num('crane.initial_rope_length_m'))
        names = ('crane.initial_boom_angle_deg', 'crane.initial_telescope_m',
                 'crane.initial_rope_length_m')
        for i, (name, key) in enumerate(zip(('luff_cylinder', 'telescope', 'winch'), names)):
            low, high = limits[name]
            if not low <= q0[i + 1] <= high:
                shown = (f'{v.raw(key)!r} (cylinder length {s0:.6f} m)' if i == 0
                         else repr(v.raw(key)))
                raise ParameterError(
                    f'parameter {key} = {shown}: initial {name} outside its limits; allowed: '
                    f'crane.{name}_limits_m = [{low:g}, {high:g}] m')
        load = LoadParams(
            model=v.text('load.model'), coupling=v.text('load.coupling'),
            orientation=v.text('load.orientation'), mass_kg=v.num('load.mass_kg'),
            size_m=_vec3(v.vec('load.size_m')), min_cos_theta=v.num('load.min_cos_theta'))
        initial = InitialLoad(
            eta_m=v.num('initial_load.eta_m'), xi_m=v.num('initial_load.xi_m'),
            hook_depth=v.text('initial_load.hook_depth'), zeta_m=v.num('initial_load.zeta_m'),
            hook_velocity_m_per_s=_vec3(v.vec('initial_load.hook_velocity_m_per_s')),
            bryant_angles_rad=_vec3(v.vec('initial_load.bryant_angles_rad')),
            angular_velocity_rad_per_s=_vec3(v.vec('initial_load.angular_velocity_rad_per_s')))
        l0 = q0[3]
        offset = math.hypot(initial.eta_m, initial.xi_m)
        if initial.hook_depth != 'given' and not offset < l0:
            raise ParameterError(
                f'parameter initial_load.eta_m = {initial.eta_m!r} m (with xi = '
                f'{initial.xi_m!r} m): horizontal hook offset {offset:g} m not shorter than the '
                f'rope (crane.initial_rope_length_m = {l0!r} m); allowed: sqrt(eta^2 + xi^2) '
                f'< {l0!r} m')
        theta0 = initial.bryant_angles_rad[1]
        if abs(math.cos(theta0)) < load.min_cos_theta:
            raise ParameterError(
                f'parameter initial_load.bryant_angles_rad = {list(initial.bryant_angles_rad)!r}'
                f' rad: Theta at the Bryant-angle singularity; allowed: |cos(Theta)| >= '
                f'load.min_cos_theta = {load.min_cos_theta:g}')
        suspension, wind = _suspension_and_wind(v, load)
        params = cls(
            suspension=suspension, wind=wind,
            rate_hz=v.num('rate_hz'), substeps=v.integer('substeps'),
            diagnostics_rate_hz=v.num('diagnostics_rate_hz'),
            real_time_factor=v.num('real_time_factor'), lockstep=v.flag('lockstep'),
            publish_tf=v.flag('publish_tf'), frame_prefix=v.text('frame_prefix'),
            gravity_m_per_s2=v.num('gravity_m_per_s2'),
            crane=crane, q0=q0,
            q_low=(-math.inf, limits['luff_cylinder'][0], limits['telescope'][0],
                   limits['winch'][0]),
            q_high=(math.inf, limits['luff_cylinder'][1], limits['telescope'][1],
                    limits['winch'][1]),
            rope=RopeParams(
                model=v.text('rope.model'), stiffness_n_per_m=v.num('rope.stiffness_n_per_m'),
                damping_n_s_per_m=v.num('rope.damping_n_s_per_m'),
                constraint_stabilisation_rad_per_s=v.num(
                    'rope.constraint_stabilisation_rad_per_s')),
            load=load, initial=initial,
            method=v.text('integrator.method'), rtol=v.num('integrator.rtol'),
            atol=v.num('integrator.atol'))
        check_integrable(params)
        return params


def _suspension_and_wind(v: schema.Values,
                         load: LoadParams) -> tuple[four_slings.SlingParams, WindParams]:
    """load.suspension, hook_block.*, slings.* and wind.*, checked (four_slings.check)."""
    slings = four_slings.SlingParams(
        suspension=v.text('load.suspension'), hook_mass_kg=v.num('hook_block.mass_kg'),
        stiffness_n_per_m=v.num('slings.stiffness_n_per_m'),
        damping_n_s_per_m=v.num('slings.damping_n_s_per_m'), length_m=v.num('slings.length_m'))
    four_slings.check(slings, load.model, load.coupling, v.text('rope.model'), load.size_m)
    wind = WindParams(
        drag=v.flag('wind.drag'), mean_speed_m_per_s=v.num('wind.mean_speed_m_per_s'),
        direction_rad=math.radians(v.num('wind.direction_deg')),
        gust_speed_m_per_s=v.num('wind.gust_speed_m_per_s'),
        gust_start_s=v.num('wind.gust_start_s'), gust_duration_s=v.num('wind.gust_duration_s'),
        air_density_kg_per_m3=v.num('wind.air_density_kg_per_m3'),
        drag_coefficient=v.num('wind.drag_coefficient'),
        block_drag_coefficient=v.num('hook_block.drag_coefficient'),
        block_diameter_m=v.num('hook_block.diameter_m'),
        live_timeout_s=v.num('wind.live_timeout_s'))
    return slings, wind


@dataclass(frozen=True)
class Pulse:
    """One trapezoid velocity pulse: start t0, stop t1 (s), peak V (rad/s or m/s), ramp tr (s)."""

    start_s: float
    stop_s: float
    peak_velocity: float
    ramp_s: float


@dataclass(frozen=True)
class DutyCycle:
    """The pulses of each actuator, in the order of ACTUATORS, and the cycle's timing.

    duration_s includes the return leg (return_leg_s long, after cycle_duration_s) that
    return_to_start adds.
    """

    pulses: tuple[tuple[Pulse, ...], ...]
    duration_s: float
    rate_hz: float
    repeat: bool
    return_leg_s: float = 0.0

    def travel(self) -> tuple[float, ...]:
        """Net travel of each actuator over one cycle (rad or m), in the order of ACTUATORS."""
        return tuple(sum(p.peak_velocity * (p.stop_s - p.start_s - p.ramp_s) for p in own)
                     for own in self.pulses)

    @classmethod
    def from_parameters(cls, given: dict[str, Any]) -> DutyCycle:
        """Build from dotted control_profiles parameter names.

        Raises:
            ParameterError: lists of unequal length, a pulse shorter than its two ramps, or a
                pulse outside the cycle.
        """
        v = schema.resolve(schema.CONTROL_PROFILES, given, CONTROL_NODE)
        ramp = v.num('ramp_time_s')
        duration = v.num('cycle_duration_s')
        pulses = []
        for actuator in ACTUATORS:
            starts, stops, peaks = (v.vec(f'{actuator}.{k}') for k in
                                    ('start_s', 'stop_s', 'peak_velocity'))
            if not len(starts) == len(stops) == len(peaks):
                raise ParameterError(
                    f'parameters {actuator}.start_s = {list(starts)!r} s, .stop_s = '
                    f'{list(stops)!r} s, .peak_velocity = {list(peaks)!r}: {len(starts)}, '
                    f'{len(stops)}, {len(peaks)} elements; allowed: one of each per pulse')
            own = []
            for i, (t0, t1, peak) in enumerate(zip(starts, stops, peaks)):
                if t1 - t0 < 2.0 * ramp:
                    raise ParameterError(
                        f'parameter {actuator}.stop_s[{i}] = {t1!r} s: pulse from {t0!r} s '
                        f'shorter than its two ramps; allowed: stop_s >= start_s + '
                        f'2 * ramp_time_s = {t0 + 2 * ramp:g} s')
                if t1 > duration:
                    raise ParameterError(
                        f'parameter {actuator}.stop_s[{i}] = {t1!r} s: after the end of the '
                        f'cycle; allowed: <= cycle_duration_s = {duration:g} s')
                own.append(Pulse(float(t0), float(t1), float(peak), ramp))
            pulses.append(tuple(own))
        cycle = cls(tuple(pulses), duration, v.num('rate_hz'), v.flag('repeat'))
        return cycle.with_return_leg(ramp) if v.flag('return_to_start') else cycle

    def with_return_leg(self, ramp_s: float) -> DutyCycle:
        """This cycle followed by a return leg: from its end, each actuator that travelled
        drives back by one trapezoid pulse (ramps ramp_s) at its largest peak velocity, so
        that the cycle ends where it starts; the cycle lasts until the slowest is back."""
        pulses, longest = [], 0.0
        for own, travel in zip(self.pulses, self.travel()):
            if travel == 0.0:
                pulses.append(own)
                continue
            speed = max(abs(p.peak_velocity) for p in own)
            length = max(abs(travel) / speed + ramp_s, 2.0 * ramp_s)
            back = Pulse(self.duration_s, self.duration_s + length,
                         -travel / (length - ramp_s), ramp_s)
            pulses.append(own + (back,))
            longest = max(longest, length)
        return DutyCycle(tuple(pulses), self.duration_s + longest, self.rate_hz, self.repeat,
                         longest)


def rk4_gain(z: complex) -> float:
    """|R(z)| of classic RK4, R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24: the factor by which one
    step of size h multiplies the linear mode y' = lambda y, z = h lambda (stable: <= 1)."""
    try:
        return abs(1 + z * (1 + z / 2 * (1 + z / 3 * (1 + z / 4))))
    except OverflowError:
        return math.inf


def rk4_stable_step(lams: Iterable[complex]) -> float:
    """Largest step h (s) with |R(h lambda)| <= 1 (to 1e-12) for every lambda: along each ray
    h lambda, bisection to the edge of RK4's region (which lies inside |z| < 2.97); 0 when a
    lambda is infinite, inf when every lambda is zero."""
    best = math.inf
    for lam in lams:
        if not (math.isfinite(lam.real) and math.isfinite(lam.imag)):
            return 0.0
        if abs(lam) < 1e-9:
            continue
        low, high = 0.0, 4.0 / abs(lam)
        for _ in range(60):
            mid = 0.5 * (low + high)
            low, high = (mid, high) if rk4_gain(mid * lam) <= 1.0 + 1e-12 else (low, mid)
        best = min(best, low)
    return best


def _oscillator(mass: float, damping: float, stiffness: float) -> list[complex]:
    """Eigenvalues of m x'' + c x' + k x = 0 (1/s); infinite for a zero mass."""
    if not (mass > 0.0 and math.isfinite(stiffness / mass) and math.isfinite(damping / mass)):
        return [complex(math.inf, 0.0)]
    a, b = damping / (2.0 * mass), stiffness / mass
    disc = complex(a * a - b) ** 0.5
    return [-a + disc, -a - disc]


Mode = tuple[str, str, Callable[[float], list[complex]], float]
"""(parameter to blame, what the mode is, eigenvalues (1/s) as a function of that parameter's
value, its value)."""


def fast_modes(params: DynamicsParams) -> list[Mode]:
    """The fastest linear modes of the model, slowest parameter first.

    The body swinging about its hook, sqrt(m g |r_h| / min eig J_H); the elastic rope's axial
    spring-damper on the hook's effective mass (the load's mass, less for the full rigid body:
    1/m_eff <= 1/m + |r_h|^2 / min eig J_C); the rigid rope's Baumgarte error dynamics, a
    double root at -w; the pendulum on the shortest rope, sqrt(g / l_min).
    """
    load, g = params.load, params.gravity_m_per_s2
    modes: list[Mode] = []
    rigid_body = load.model == 'rigid_body'
    r = load.size_m[2] / 2.0
    inv = 1.0 / load.mass_kg
    if rigid_body:
        j_c = float(np.linalg.eigvalsh(load.inertia_centre()).min())
        j_h = float(np.linalg.eigvalsh(load.inertia_hook()).min())
        if load.coupling == 'full':
            inv += r * r / j_c if j_c > 0.0 else math.inf
        modes.append(('load.size_m', 'the body swinging about its hook', lambda _: [complex(
            0.0, math.sqrt(load.mass_kg * g * r / j_h) if j_h > 0.0 else math.inf)], 0.0))
    k, c = params.rope.stiffness_n_per_m, params.rope.damping_n_s_per_m
    m_eff = 1.0 / inv if math.isfinite(inv) else 0.0
    if params.rope.model == 'elastic':
        mode = "the elastic rope's axial mode"
        if k * inv >= (c * inv / 2.0) ** 2:
            modes.append(('rope.stiffness_n_per_m', mode,
                          lambda x: _oscillator(m_eff, c, x), k))
        else:
            modes.append(('rope.damping_n_s_per_m', mode,
                          lambda x: _oscillator(m_eff, x, k), c))
    else:
        modes.append(('rope.constraint_stabilisation_rad_per_s',
                      "the rigid rope's constraint stabilisation", lambda x: [complex(-x, 0.0)],
                      params.rope.constraint_stabilisation_rad_per_s))
    l_min = min(params.q_low[3], params.q0[3])
    modes.append(('crane.winch_limits_m', 'the pendulum on the shortest rope', lambda x: [
        complex(0.0, math.sqrt(g / x) if x > 0.0 else math.inf)], l_min))
    return modes


def _stable(lams: list[complex], h: float) -> float:
    """The largest |R(h lambda)| over lams (inf for an infinite lambda)."""
    if not all(math.isfinite(lam.real) and math.isfinite(lam.imag) for lam in lams):
        return math.inf
    return max(rk4_gain(h * lam) for lam in lams)


def check_integrable(params: DynamicsParams) -> None:
    """Refuse a parameter set the node's fixed step cannot integrate (docs/model.md).

    The node steps RK4 with h = 1 / (rate_hz substeps); a linear mode of eigenvalue lambda is
    stable only while |R(h lambda)| <= 1 (for an undamped oscillation: h omega <= 2 sqrt 2, for
    a decaying one h |lambda| <= 2.785).

    Raises:
        ParameterError: naming the parameter behind the unstable mode, its value and unit, the
            mode's rate, the largest (or smallest) value that is stable at this step, and the
            substeps that would integrate the given value.
    """
    h = 1.0 / (params.rate_hz * params.substeps)
    units = {'rope.stiffness_n_per_m': 'N/m', 'rope.damping_n_s_per_m': 'N s/m',
             'rope.constraint_stabilisation_rad_per_s': 'rad/s', 'crane.winch_limits_m': 'm',
             'load.size_m': 'm'}
    shown = {'crane.winch_limits_m': [params.q_low[3], params.q_high[3]],
             'load.size_m': list(params.load.size_m)}
    for name, mode, eigen, value in fast_modes(params):
        lams = eigen(value)
        gain = _stable(lams, h)
        if gain <= 1.0:
            continue
        unit = units[name]
        allowed = []
        h_max = rk4_stable_step(lams)
        if h_max > 0.0 and 1.0 / (params.rate_hz * h_max) <= 1e4:
            allowed.append(f'substeps >= {math.ceil(1.0 / (params.rate_hz * h_max))}')
        if name == 'crane.winch_limits_m':
            allowed.append(f'a shortest rope (lower winch limit and initial rope length) '
                           f'>= {params.gravity_m_per_s2 * h * h / 8.0:.3g} m')
        elif name == 'load.size_m':
            allowed.append('a larger box')
        else:
            low, high = 0.0, value
            for _ in range(200):
                mid = 0.5 * (low + high)
                low, high = (mid, high) if _stable(eigen(mid), h) <= 1.0 else (low, mid)
            allowed.append(f'{name} <= {low:.3g} {unit}')
        rate = max(abs(lam) for lam in lams)
        raise ParameterError(
            f'parameter {name} = {shown.get(name, value)!r} {unit}: {mode} (|lambda| = '
            f'{rate:.3g} 1/s, load.mass_kg = {params.load.mass_kg:g} kg) is unstable for the '
            f'fixed RK4 step h = 1 / (rate_hz substeps) = {h:.3g} s (rate_hz = '
            f'{params.rate_hz:g} Hz, substeps = {params.substeps}); allowed: '
            + ' or '.join(allowed) + ' (|R(h lambda)| <= 1, docs/model.md)')
    if params.suspension.suspension == 'four_slings':
        # The block between rope and slings couples their axial modes: linearise the model.
        from crane_sim.model.stability import check_substeps
        check_substeps(params)


MAX_OUTPUT_STEPS = 2_000_000
"""Most output steps of one offline run (about 1.5 GB of tables; 11 h at 50 Hz)."""


def check_output_steps(end_ns: int, step_ns: int, duration_s: float | None) -> None:
    """Refuse an offline run longer than MAX_OUTPUT_STEPS output steps.

    Raises:
        ParameterError: naming the duration (--duration, or cycle_duration_s), rate_hz and the
            longest run allowed.
    """
    steps = end_ns // step_ns + 1
    if steps > MAX_OUTPUT_STEPS:
        name = '--duration' if duration_s is not None else 'cycle_duration_s'
        longest = (MAX_OUTPUT_STEPS - 1) * step_ns / 1e9
        raise ParameterError(
            f'{name} = {end_ns / 1e9:g} s: {steps} output steps at rate_hz = '
            f'{1e9 / step_ns:g} Hz, more than an offline run holds ({MAX_OUTPUT_STEPS}); '
            f'allowed: at most {longest:g} s at this rate')
