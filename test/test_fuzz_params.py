"""Property-based checks of the parameter boundary (issue 8): every bad value of every schema
parameter and every damaged params file is refused with one line naming what is wrong (the
parameter, or the file), never another exception, and quickly; `-p` values are typed as ROS 2
itself (rcl) types them."""
from __future__ import annotations

import difflib
import math
import time
import warnings
from pathlib import Path
from typing import Any

import pytest
import yaml
from conftest import CONFIG
from fuzz_cases import (
    BAD_FILES,
    NUMERIC_BY_NODE,
    SPECS_BY_NODE,
    bad_values,
    in_range,
    is_one_line,
    misspelt,
    names_a_parameter,
    start,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crane_sim.errors import ParameterError, ParamsFileWarning
from crane_sim.model.params import DutyCycle, DynamicsParams
from crane_sim.model.scenario import load_scenario
from crane_sim.model.schema import NODES, ParamSpec
from crane_sim.model.stability import check_integrable
from crane_sim.params_file import parse_value, read_params_file, ros_scalar


def dynamics(given: dict[str, Any]) -> None:
    """What the builders of a run or a node check: the parameters, then the RK4 step."""
    check_integrable(DynamicsParams.from_parameters(given))


BUILD = {'crane_dynamics': dynamics, 'control_profiles': DutyCycle.from_parameters}
ALL = [(node, spec) for node, specs in SPECS_BY_NODE.items() for spec in specs]
FAST = settings(max_examples=150, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow])


def refused(node: str, spec: ParamSpec, value: Any) -> str:
    """The message with which the node's parameter set refuses value for spec."""
    with pytest.raises(ParameterError) as info:
        BUILD[node]({spec.name: value})
    message = str(info.value)
    assert spec.name in message and is_one_line(message) and 'allowed' in message, message
    return message


@pytest.mark.parametrize('node, spec', ALL, ids=[f'{n}:{s.name}' for n, s in ALL])
def test_every_bad_value_is_refused_naming_the_parameter(node: str, spec: ParamSpec) -> None:
    for _, value in bad_values(spec):
        message = refused(node, spec, value)
        if spec.unit and not isinstance(value, dict):
            assert spec.unit in message, message


def out_of_range(spec: ParamSpec) -> st.SearchStrategy[Any]:
    """Numbers spec refuses: beyond its bounds, non-finite, or (for ints) fractions."""
    options = [st.sampled_from([math.nan, math.inf, -math.inf])]
    if math.isfinite(spec.high):
        options.append(st.floats(min_value=spec.high, exclude_min=True, allow_infinity=False))
    if math.isfinite(spec.low):
        options.append(st.floats(max_value=spec.low, exclude_max=not spec.low_open,
                                 allow_infinity=False).filter(
                                     lambda x: not (spec.or_zero and x == 0)))
    if spec.kind.startswith('int'):
        options.append(st.floats(allow_nan=False, allow_infinity=False).filter(
            lambda x: x != int(x)))
    return st.one_of(options)


@st.composite
def bad_parameter(draw: st.DrawFn) -> tuple[str, ParamSpec, Any]:
    node, spec = draw(st.sampled_from(ALL))
    wrong_type = st.one_of(st.text(max_size=8), st.dictionaries(st.text(max_size=3),
                                                                 st.integers(), min_size=1))
    if spec.kind in ('int', 'float'):
        value = draw(st.one_of(out_of_range(spec), wrong_type.filter(lambda v: v != {}),
                               st.booleans()))
    elif spec.kind.endswith('_array') and spec.kind != 'str_array':
        size = spec.length or draw(st.integers(1, 4))
        good = st.floats(max(spec.low, -1e3), min(spec.high, 1e3))
        elements = draw(st.lists(good, min_size=size, max_size=size))
        elements[draw(st.integers(0, size - 1))] = draw(out_of_range(spec))
        value = draw(st.one_of(st.just(elements), st.text(max_size=5)))
    elif spec.kind == 'str' and spec.choices:
        value = draw(st.one_of(st.text(max_size=12).filter(lambda t: t not in spec.choices),
                               st.floats(), st.booleans()))
    elif spec.kind == 'bool':
        value = draw(st.one_of(st.integers(), st.floats(), st.text(max_size=5)))
    else:   # free strings and string arrays: anything but a string (list)
        value = draw(st.one_of(st.integers(), st.floats(), st.booleans()))
    return node, spec, value


@FAST
@given(bad_parameter())
def test_generated_bad_values_are_refused(case: tuple[str, ParamSpec, Any]) -> None:
    node, spec, value = case
    refused(node, spec, value)


HANG_CPU_S = 5.0
"""CPU time beyond which reading a params file counts as hung, s."""


@pytest.mark.parametrize('label, data, expected', BAD_FILES, ids=[c[0] for c in BAD_FILES])
def test_damaged_params_files_are_refused_quickly(label: str, data: bytes, expected: str,
                                                  tmp_path: Path) -> None:
    path = tmp_path / 'params.yaml'
    path.write_bytes(data)
    start = time.process_time()
    with pytest.raises(ParameterError) as info:
        load_scenario([path])
    # Refused, not hung: CPU seconds of this process, with a margin for a loaded machine
    # (PyYAML's scanner alone takes ~0.4 s on 5000 nested brackets; a parse that blows up
    # takes minutes). The 1 s figure is benchmarks/fuzz_inputs.py's, measured there.
    assert time.process_time() - start < HANG_CPU_S, label
    message = str(info.value)
    assert expected in message and is_one_line(message), message


def test_a_directory_and_a_missing_file_are_refused(tmp_path: Path) -> None:
    for path, why in ((tmp_path, 'Is a directory'), (tmp_path / 'none.yaml', 'No such file')):
        with pytest.raises(ParameterError, match=why):
            load_scenario([path])


PAPER_TEXT = (CONFIG / 'paper_cycle.yaml').read_text()


@settings(max_examples=150, deadline=None, derandomize=True)
@given(st.data())
def test_mutated_params_files_fail_only_with_a_parameter_error(data: st.DataObject) -> None:
    """Cut, insert and flip characters of the paper's params file: whatever comes out is
    accepted or refused with a ParameterError, nothing else, and none hangs."""
    text = PAPER_TEXT
    for _ in range(data.draw(st.integers(1, 4))):
        at = data.draw(st.integers(0, len(text)))
        op = data.draw(st.sampled_from(['cut', 'insert', 'replace']))
        junk = data.draw(st.text(alphabet=st.sampled_from(list(':-[]{}&*!|>\'"#% \n\t,.0e1')
                                                           + ['\x00', '\xe9', '\ufeff']),
                                 max_size=6))
        end = min(len(text), at + data.draw(st.integers(0, 20)))
        text = {'cut': text[:at] + text[end:], 'insert': text[:at] + junk + text[at:],
                'replace': text[:at] + junk + text[end:]}[op]
    start = time.process_time()
    try:
        sections = read_params_file_text(text)
    except ParameterError as err:
        assert is_one_line(str(err)), str(err)
    else:
        assert isinstance(sections, dict)
    assert time.process_time() - start < HANG_CPU_S


_TMP: list[Path] = []


def read_params_file_text(text: str) -> dict[str, dict[str, Any]]:
    """read_params_file of a file holding text (one scratch file, rewritten)."""
    if not _TMP:
        import tempfile
        _TMP.append(Path(tempfile.mkdtemp()) / 'mutated.yaml')
    _TMP[0].write_text(text, encoding='utf-8', errors='surrogatepass')
    return read_params_file(_TMP[0])


@settings(max_examples=100, deadline=None, derandomize=True)
@given(case=st.sampled_from(ALL), data=st.data())
def test_bad_values_in_a_params_file_name_the_parameter(case: tuple[str, ParamSpec],
                                                        data: st.DataObject,
                                                        tmp_path_factory: Any) -> None:
    """A bad value written into the paper's params file (as YAML) is refused by the offline
    reader naming the parameter."""
    node, spec = case
    value = data.draw(st.sampled_from([v for _, v in bad_values(spec)]))
    doc = yaml.safe_load(PAPER_TEXT)
    section = doc[f'/**/{node}']['ros__parameters']
    *path, leaf = spec.name.split('.')
    for key in path:
        section = section.setdefault(key, {})
    section[leaf] = value
    folder = tmp_path_factory.mktemp('bad')
    (folder / 'p.yaml').write_text(yaml.safe_dump(doc))
    with pytest.raises(ParameterError) as info:
        load_scenario([folder / 'p.yaml'])
    message = str(info.value)
    assert is_one_line(message), message
    assert spec.name in message or (value == {} and spec.name.split('.')[-1] in message), message


SCALARS = st.one_of(
    st.integers(-2 ** 70, 2 ** 70).map(str),
    st.floats(allow_nan=False).map(repr),
    st.floats(allow_nan=False, allow_infinity=False).map(lambda x: f'{x:e}'),
    st.integers(0, 2 ** 40).map(hex), st.integers(0, 4096).map(lambda i: f'0{i:o}'),
    st.sampled_from(['true', 'True', 'yes', 'y', 'Y', 'on', 'OFF', 'no', 'n', 'null', '~',
                     '.inf', '-.Inf', '.nan', 'inf', 'nan', 'Infinity', '1_000', '08', '09.5',
                     '0x', '1e999', '-1e-400', '4e-320', '1.', '.5', '+7', '0x1p3', 'abc']),
    st.text(alphabet='0123456789.eE+-xX', min_size=1, max_size=8),
)


def test_p_values_are_typed_as_rcl_types_them() -> None:
    """rcl parses `-p xN:=text` overrides (scalars in one batch; lists, which rcl refuses when
    they mix types, one by one, then the accepted ones in a batch); parse_value must refuse
    what rcl refuses and give the same type and value for the rest (NaN equals NaN)."""
    scalars = [t for t in _examples(SCALARS, 300) if not t.startswith('-') or t[1:2].isdigit()]
    lists = [f'[{a}, {b}]' for a, b in zip(scalars[::5], scalars[1::5])]
    accepted = [t for t in lists if _rcl_values([t]) is not None]
    rcl = dict(zip(scalars, _rcl_values(scalars) or []))
    rcl.update(zip(accepted, _rcl_values(accepted) or []))
    assert len(rcl) == len(set(scalars + accepted)) and len(accepted) < len(lists)
    for text in scalars + lists:
        ours, theirs = _ours(text), rcl.get(text, 'refused')
        assert _same(ours, theirs), (text, ours, theirs)


def _rcl_values(texts: list[str]) -> list[Any] | None:
    """The values rcl gives `-p xN:=texts[N]` (None: rcl refuses the command line)."""
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.context import Context
    from rclpy.node import Node
    args = ['--ros-args'] + [a for i, t in enumerate(texts) for a in ('-p', f'x{i}:={t}')]
    context = Context()
    try:
        rclpy.init(args=args, context=context)
    except RCLError:
        return None
    try:
        node = Node('fuzz_p', context=context)
        overrides = node._parameter_overrides
        values = [overrides[f'x{i}'].value if f'x{i}' in overrides else None
                  for i in range(len(texts))]
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    return [list(v) if isinstance(v, (list, tuple)) or type(v).__name__ == 'array' else v
            for v in values]


def _ours(text: str) -> Any:
    try:
        value = parse_value(text, 'x')
    except ParameterError:
        return 'refused'
    return None if value == [] else value


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    return type(a) is type(b) and a == b


def _examples(strategy: st.SearchStrategy[str], count: int) -> list[str]:
    """count distinct examples of strategy, reproducibly."""
    found: list[str] = []

    @settings(max_examples=count * 3, deadline=None, derandomize=True, database=None)
    @given(strategy)
    def collect(text: str) -> None:
        if text not in found and len(found) < count:
            found.append(text)
    collect()
    return found


def test_ros_scalar_examples_from_rcl() -> None:
    """The rules, written out (values checked against rclpy by the test above)."""
    assert ros_scalar('1.0e12') == 1e12 and isinstance(ros_scalar('1.0e12'), float)
    assert ros_scalar('1') == 1 and isinstance(ros_scalar('1'), int)
    assert ros_scalar('true') is True and ros_scalar('Off') is False
    assert ros_scalar('0x10') == 16 and ros_scalar('010') == 8 and ros_scalar('08') == 8.0
    assert ros_scalar('1e999') == '1e999' and ros_scalar('null') == 'null'


# Issue 18, every check total: any finite value in range either passes (the run and the node's
# stepper start) or is refused with one line naming the parameter, its value and what is
# allowed (a load of 1e-300 kg overflowed the stability analysis).

@st.composite
def in_range_set(draw: st.DrawFn) -> tuple[str, dict[str, Any]]:
    """One to three numeric parameters of one node, each set to a finite value in its range."""
    node = draw(st.sampled_from(sorted(NUMERIC_BY_NODE)))
    specs = draw(st.lists(st.sampled_from(NUMERIC_BY_NODE[node]), min_size=1, max_size=3,
                          unique_by=lambda s: s.name))
    return node, {s.name: draw(in_range(s)) for s in specs}


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(in_range_set())
def test_every_finite_value_in_range_passes_or_is_refused_clearly(
        case: tuple[str, dict[str, Any]]) -> None:
    try:
        start(*case)
    except ParameterError as err:
        assert names_a_parameter(str(err)), str(err)


def test_a_load_of_1e_300_kg_is_refused_naming_its_mass() -> None:
    """The issue's case: the stability analysis overflowed (OverflowError in fast_modes)."""
    with pytest.raises(ParameterError) as info:
        load_scenario([CONFIG / 'paper_cycle.yaml'], overrides={'load.mass_kg': 1e-300})
    message = str(info.value)
    assert 'load.mass_kg = 1e-300 kg' in message and 'allowed: load.mass_kg >= 0.167 kg' in message


# Issue 18, params files that are valid but likely not what was meant draw one warning each.

def warnings_of(text: str, tmp_path: Path) -> list[str]:
    """The ParamsFileWarning messages of reading a params file holding text."""
    path = tmp_path / 'p.yaml'
    path.write_text(text)
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter('always')
        read_params_file(path)
    return [str(w.message) for w in said if issubclass(w.category, ParamsFileWarning)]


def test_sections_that_set_nothing_warn(tmp_path: Path) -> None:
    for body in ('null', '~', '{}', ''):
        said = warnings_of(f'crane_dynamics:\n  ros__parameters: {body}\n', tmp_path)
        assert len(said) == 1 and "section 'crane_dynamics' sets nothing" in said[0], (body, said)
    assert warnings_of(PAPER_TEXT, tmp_path) == []


@settings(max_examples=60, deadline=None, derandomize=True)
@given(node=st.sampled_from(NODES), cut=st.integers(0, 40),
       letter=st.sampled_from('abcdefghijklmnopqrstuvwxyz_'), prefix=st.sampled_from(
           ['', '/**/', '/ns/']))
def test_a_section_for_no_crane_sim_node_warns_with_the_nearest_name(
        node: str, cut: int, letter: str, prefix: str, tmp_path_factory: Any) -> None:
    """ROS ignores other nodes' sections: a misspelt node name is no error, but it is said,
    with the node name difflib finds nearest."""
    name = misspelt(node, cut, letter)
    said = warnings_of(f'{prefix}{name}:\n  ros__parameters:\n    rate_hz: 50.0\n',
                       tmp_path_factory.mktemp('s'))
    if name in NODES:
        assert said == []
        return
    near = difflib.get_close_matches(name, NODES, n=1)
    assert len(said) == 1 and f"section '{prefix}{name}' is for no crane_sim node" in said[0]
    assert (f'did you mean {near[0]}?' if near else 'crane_sim nodes:') in said[0], said
    if near == [node]:
        assert f'did you mean {node}?' in said[0]


@settings(max_examples=40, deadline=None, derandomize=True)
@given(spec=st.sampled_from([s for s in SPECS_BY_NODE['crane_dynamics'] if s.kind == 'str']),
       word=st.sampled_from(['null', '~', 'Null', 'NULL']))
def test_an_unquoted_null_is_the_text_null_with_a_warning(spec: ParamSpec, word: str,
                                                          tmp_path_factory: Any) -> None:
    """rcl types an unquoted null or ~ as that text (measured with rclpy: `~` is '~', `null`
    'null'), not as no value; so does crane_sim, and it says so, naming the parameter; quoted,
    the same text draws no warning."""
    folder = tmp_path_factory.mktemp('n')
    *path, leaf = spec.name.split('.')
    nested = ''.join(f'{"  " * (i + 2)}{key}:\n' for i, key in enumerate(path))
    line = f'{"  " * (len(path) + 2)}{leaf}: {word}\n'
    said = warnings_of(f'/**/crane_dynamics:\n  ros__parameters:\n{nested}{line}', folder)
    assert len(said) == 1 and f'parameter {spec.name} = ' in said[0] and 'quote' in said[0]
    value = read_params_file(folder / 'p.yaml')['/**/crane_dynamics'][spec.name]
    assert value == word and type(value) is str
    quoted = warnings_of(f"/**/crane_dynamics:\n  ros__parameters:\n{nested}"
                         f"{'  ' * (len(path) + 2)}{leaf}: '{word}'\n", folder)
    assert quoted == []
