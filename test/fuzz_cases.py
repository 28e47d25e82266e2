"""Bad inputs of every class (issue 8), shared by test/test_fuzz_*.py and
benchmarks/fuzz_inputs.py: values outside each schema parameter's allowed set, damaged params
files, and what a one-line error must say."""
from __future__ import annotations

import math
from typing import Any

from crane_sim.model import schema
from crane_sim.model.schema import ParamSpec

SPECS_BY_NODE: dict[str, tuple[ParamSpec, ...]] = {
    'crane_dynamics': schema.DYNAMICS + schema.DYNAMICS_NODE_ONLY,
    'control_profiles': schema.CONTROL_PROFILES,
}


def bad_values(spec: ParamSpec) -> list[tuple[str, Any]]:
    """(label, value) pairs spec.check must refuse: wrong types, non-finite and out-of-range
    numbers, wrong array lengths, unknown choices, empty mappings."""
    out: list[tuple[str, Any]] = [('mapping', {'a': 1.0})]
    if spec.kind == 'bool':
        return out + [('int', 1), ('string', 'true'), ('list', [True])]
    if spec.kind == 'str':
        out += [('number', 1.5), ('list', ['a'])]
        return out + ([('unknown choice', spec.choices[0] + '_x')] if spec.choices else [])
    if spec.kind == 'str_array':
        return out + [('string', 'a'), ('numbers', [1.0])]
    scalar = spec.kind in ('int', 'float')
    numbers: list[tuple[str, Any]] = [('nan', math.nan), ('inf', math.inf), ('-inf', -math.inf)]
    if math.isfinite(spec.low):
        numbers.append(('below range', spec.low - max(1.0, abs(spec.low))))
        if spec.low_open:
            numbers.append(('at open bound', spec.low))
    if math.isfinite(spec.high):
        numbers.append(('above range', spec.high + max(1.0, abs(spec.high))))
    numbers.append(('huge', 1e308 if spec.high < 1e308 else -1e308))
    if spec.kind.startswith('int'):
        numbers.append(('fraction', 2.5))
    if scalar:
        out += numbers + [('string', 'x'), ('bool', True), ('list', [1.0])]
    else:
        length = spec.length or 1
        out += [(f'element {label}', [value] * length) for label, value in numbers]
        out += [('string', 'x'), ('scalar', 1.0), ('strings', ['x'] * length),
                ('nested', [[1.0] for _ in range(length)])]
        if spec.length:
            out += [('too short', [1.0] * (spec.length - 1)),
                    ('too long', [1.0] * (spec.length + 1))]
    return out


def live_values(spec: ParamSpec) -> list[tuple[str, Any]]:
    """(label, value) pairs to set live on a running node: the bad values a ROS parameter can
    hold (no mappings), the edges of the allowed range, and the smallest and largest floats
    inside it; whether each must be accepted is for the start-up check to say."""
    out = [(label, value) for label, value in bad_values(spec) if not isinstance(value, dict)]
    if spec.kind in ('int', 'float'):
        edges = [v for v in (spec.low, spec.high) if math.isfinite(v)]
        out += [(f'edge {v:g}', float(v) if spec.kind == 'float' else int(v)) for v in edges]
        if spec.kind == 'float':
            out += [('tiny', 1e-300), ('huge in range', min(spec.high, 1e300)), ('zero', 0.0)]
    return out


def params_file(node: str, body: str) -> str:
    """A params file with one section for node holding the YAML body (indented for it)."""
    lines = ''.join(f'    {line}\n' for line in body.splitlines())
    return f'/**/{node}:\n  ros__parameters:\n{lines}'


BOMB = ('a: &a ["x", "x", "x", "x", "x", "x", "x", "x", "x"]\n'
        + ''.join(f'{chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)}, *{chr(97 + i)}, '
                  f'*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, '
                  f'*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}]\n' for i in range(8)))
"""The billion laughs in YAML: 9^9 strings if the aliases were expanded."""

BAD_FILES: list[tuple[str, bytes, str]] = [
    ('empty file', b'', 'empty'),
    ('comments only', b'# nothing\n', 'empty'),
    ('misspelt section', params_file('crane_dynamic', 'rate_hz: 50.0').encode(),
     "'/**/crane_dynamic'"),
    ('another node only', params_file('recorder', 'output: x').encode(), "'/**/recorder'"),
    ('no ros__parameters', b'/**/crane_dynamics:\n  rate_hz: 50.0\n', 'ros__parameters'),
    ('flat mapping', b'rate_hz: 50.0\n', 'rate_hz'),
    ('a list', b'- 1\n- 2\n', 'not a mapping'),
    ('a scalar', b'hello\n', 'not a mapping'),
    ('empty value', params_file('crane_dynamics', 'rate_hz:').encode(), 'rate_hz'),
    ('empty mapping value', params_file('crane_dynamics', 'rope: {}').encode(), 'rope'),
    ('null word', params_file('crane_dynamics', 'rate_hz: null').encode(), 'rate_hz'),
    ('duplicate key', params_file('crane_dynamics', 'rate_hz: 50.0\nrate_hz: 60.0').encode(),
     'duplicate key'),
    ('mixed list', params_file('crane_dynamics',
                               'crane: {heel_pivot_m: [0, 0.0, 1.5]}').encode(), 'heel_pivot_m'),
    ('integer for a double', params_file('crane_dynamics', 'rate_hz: 50').encode(), 'rate_hz'),
    ('alias bomb', BOMB.encode(), 'alias'),
    ('one alias', params_file('crane_dynamics', 'gravity_m_per_s2: &g 9.81\n'
                              'rate_hz: *g').encode(), 'alias'),
    ('not UTF-8', params_file('crane_dynamics', 'frame_prefix: caf\xe9').encode('latin-1'),
     'UTF-8'),
    ('binary', bytes(range(256)) * 4, 'binary'),
    ('not YAML', b'/**/crane_dynamics: [\n', 'not a ROS 2 params file'),
    ('tab indentation', b'/**/crane_dynamics:\n\tros__parameters:\n\t\trate_hz: 1.0\n',
     'not a ROS 2 params file'),
    ('unknown parameter', params_file('crane_dynamics', 'rope: {stifness_n_per_m: 1.0e5}')
     .encode(), 'rope.stifness_n_per_m'),
    ('deep nesting', params_file('crane_dynamics', 'a: ' + '[' * 5000 + ']' * 5000).encode(),
     'nested more than'),
    ('huge file', b'# ' + b'x' * (2 << 20) + b'\n', 'larger than'),
]
"""(class, file bytes, what the one-line error must contain) of params files crane-sim
simulate must refuse when given as its only file."""


def is_one_line(message: str) -> bool:
    """A message of exactly one non-empty line."""
    return len([line for line in message.splitlines() if line.strip()]) == 1


# Issue 18: values in range that a check must still handle (any finite value either passes or
# is refused), a run's cost, and params files that are valid but likely not what was meant.

NUMERIC_BY_NODE: dict[str, tuple[ParamSpec, ...]] = {
    node: tuple(s for s in specs if s.kind in ('int', 'float', 'float_array'))
    for node, specs in SPECS_BY_NODE.items()}
"""The numeric parameters of each node, whose every finite value in range must be handled."""


def in_range(spec: ParamSpec) -> Any:
    """A hypothesis strategy of the finite values spec accepts (its extremes, subnormals and
    huge values included: hypothesis draws those first)."""
    from hypothesis import strategies as st
    low, high = max(spec.low, -1e308), min(spec.high, 1e308)
    if spec.kind == 'int':
        return st.integers(int(max(low, -2 ** 63)), int(min(high, 2 ** 63 - 1)))
    element = st.floats(low, high, exclude_min=spec.low_open, allow_nan=False,
                        allow_infinity=False)
    if spec.kind == 'float_array':
        size = spec.length or 2
        return st.lists(element, min_size=size, max_size=size)
    return element


def names_a_parameter(message: str) -> bool:
    """A refusal as the issue asks: one line naming a parameter (or option) with its value and
    what is allowed."""
    names = {s.name for specs in SPECS_BY_NODE.values() for s in specs} | {
        '--duration', 'cycle_duration_s'}
    return (is_one_line(message) and 'allowed' in message and '=' in message
            and any(name in message for name in names))


def start(node: str, values: dict[str, Any]) -> None:
    """What crane-sim simulate and crane_dynamics build from config/paper_cycle.yaml with
    values set for node: the scenario, the node's cost check, its stepper's first step and two
    output steps of each offline integrator.

    A run that the values tip off its pads (a hook thrown out at 6 m/s, say) stops with
    TippingError, one line naming the time, the edge and how far outside: a clear end of the
    run, returned here.

    Raises:
        ParameterError: the values are refused (anything else is a failure of a check).
    """
    import warnings
    from pathlib import Path

    import numpy as np

    from crane_sim.errors import ParamsFileWarning, TippingError
    from crane_sim.model.scenario import load_scenario
    from crane_sim.model.stability import check_node_cost
    from crane_sim.model.system import CraneSimulator, simulate
    paper = Path(__file__).resolve().parents[1] / 'config' / 'paper_cycle.yaml'
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', ParamsFileWarning)
        sc = load_scenario([paper], overrides=values if node == 'crane_dynamics' else {},
                           control_overrides=values if node == 'control_profiles' else {})
    check_node_cost(sc.dynamics)
    try:
        CraneSimulator(sc.dynamics).step(np.zeros(4))
        for method in ('fixed_step', 'adaptive'):
            simulate(sc.dynamics, sc.cycle, duration_s=2 * sc.dynamics.step_ns / 1e9,
                     method=method)
    except TippingError as err:
        assert is_one_line(str(err)) and 'the crane tips at t = ' in str(err), str(err)


def misspelt(name: str, cut: int, letter: str) -> str:
    """name with the character at cut (mod its length) replaced by letter: a section key a
    hand could write for a node."""
    at = cut % len(name)
    return name[:at] + letter + name[at + 1:]
