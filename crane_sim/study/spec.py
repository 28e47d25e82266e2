"""A study file: base params files, the parameters to vary, constraints, metrics.

Every combination is built and checked (schema, parameter sets, the duty cycle on the crane)
before anything runs; a bad name or value stops the study with one line naming it.

    name: slew_ramp                     # optional, default the file's stem
    params: [../paper_cycle.yaml]       # base params files, relative to the study file
    set: {initial_load.eta_m: 0.0, winch.start_s: []}   # fixed changes to every run
    vary:                               # a grid: the product of every entry
      crane.initial_rope_length_m: {range: [0.5, 2.5], count: 9}   # linspace (scale: log)
      control_profiles.ramp_time_s: [0.5, 1.0, 2.0]                 # a list of values
      slew.peak_velocity[0]: [0.1, 0.2]                             # one element of an array
    sample:                             # optional: crossed with the grid
      method: latin_hypercube           # or random
      count: 20
      seed: 1
      parameters: {rope.stiffness_n_per_m: [1.0e4, 1.0e6]}         # bounds [low, high]
    constraints: ['crane.initial_rope_length_m < crane.initial_telescope_m']
    metrics: [after_cycle.residual_rope_angle_deg, max.tension, final.rope_angle]
    threshold_deg: 1.0                  # the settle threshold of the sway metrics, deg
    duration_s: 30.0                    # optional, default the cycle's
    keep_bags: false                    # also write each run's bag under OUTPUT/bags/
"""
from __future__ import annotations

import difflib
import hashlib
import itertools
import json
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from crane_sim.errors import CraneSimError, ParameterError
from crane_sim.model import kernels as kn
from crane_sim.model import schema
from crane_sim.model.params import DutyCycle, DynamicsParams
from crane_sim.model.profiles import check_cycle_limits
from crane_sim.model.schema import CONTROL_NODE, DYNAMICS_NODE
from crane_sim.model.stability import check_integrable
from crane_sim.params_file import node_parameters, read_params_files
from crane_sim.report.metrics import WindowMetrics

NODES: dict[str, tuple[schema.ParamSpec, ...]] = {
    DYNAMICS_NODE: schema.DYNAMICS + schema.DYNAMICS_NODE_ONLY,
    CONTROL_NODE: schema.CONTROL_PROFILES,
}
WINDOW_FIELDS = tuple(f.name for f in fields(WindowMetrics)
                      if f.name not in ('label', 'actuator', 'notes'))
OUTPUT_STATS = ('max', 'min', 'final')
DEFAULT_METRICS = ('after_cycle.residual_rope_angle_deg', 'after_cycle.settle_time_s',
                   'max.rope_angle', 'max.tension')
KEYS = ('name', 'description', 'params', 'set', 'vary', 'sample', 'constraints', 'metrics',
        'threshold_deg', 'duration_s', 'keep_bags')


@dataclass(frozen=True)
class Parameter:
    """A varied parameter: its name in the study, node, schema name and array index."""

    name: str
    node: str
    spec: schema.ParamSpec
    index: int | None


@dataclass(frozen=True)
class RunSpec:
    """One combination: its key (hash of the full parameter set) and what the model gets."""

    index: int
    key: str
    values: dict[str, Any]
    dynamics: dict[str, Any]
    control: dict[str, Any]


@dataclass(frozen=True)
class Study:
    """A study read from its file, every combination checked."""

    name: str
    path: Path
    parameters: tuple[Parameter, ...]
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    metrics: tuple[str, ...]
    threshold_deg: float
    duration_s: float | None
    keep_bags: bool
    runs: tuple[RunSpec, ...]
    dropped: int
    """Combinations the constraints dropped."""


def _fail(path: Path, what: str) -> ParameterError:
    return ParameterError(f'study {path}: {what}')


def find_parameter(name: str, path: Path, *, whole_arrays: bool = False) -> Parameter:
    """The node and schema entry of a study's parameter name (``[i]`` picks an element).

    An array parameter takes an index unless whole_arrays (the fixed changes of ``set``).
    """
    base, sep, rest = name.partition('[')
    index = None
    if sep:
        if not rest.endswith(']') or not rest[:-1].isdigit():
            raise _fail(path, f'parameter {name!r}: an index is written [0], [1], ...')
        index = int(rest[:-1])
    node_given, dot, plain = base.partition('.')
    nodes = [node_given] if dot and node_given in NODES else list(NODES)
    plain = plain if dot and node_given in NODES else base
    found = [(node, spec) for node in nodes for spec in NODES[node] if spec.name == plain]
    if not found:
        known = [s.name for specs in NODES.values() for s in specs]
        close = difflib.get_close_matches(plain, known, n=1)
        hint = f'; did you mean {close[0]}?' if close else ''
        raise _fail(path, f'unknown parameter {name}{hint}')
    if len(found) > 1:
        raise _fail(path, f'parameter {name} is in both nodes: write '
                    f'{DYNAMICS_NODE}.{plain} or {CONTROL_NODE}.{plain}')
    node, spec = found[0]
    if (index is not None) != spec.kind.endswith('_array') and not (
            whole_arrays and index is None):
        want = 'an array: vary one element, as name[0]' if index is None else 'not an array'
        raise _fail(path, f'parameter {name}: {spec.name} is {want}')
    return Parameter(name, node, spec, index)


def _values(entry: Any, name: str, path: Path) -> tuple[Any, ...]:
    """A vary entry: a list of values, or {range: [lo, hi], count: n[, scale: log]}."""
    if isinstance(entry, list) and entry:
        return tuple(entry)
    if isinstance(entry, dict) and set(entry) <= {'range', 'count', 'scale'} \
            and 'range' in entry and 'count' in entry:
        bounds, count, scale = entry['range'], entry['count'], entry.get('scale', 'linear')
        ok = (isinstance(bounds, list) and len(bounds) == 2
              and all(isinstance(b, (int, float)) and not isinstance(b, bool) for b in bounds)
              and isinstance(count, int) and count >= 1 and scale in ('linear', 'log'))
        if ok and scale == 'log' and min(bounds) <= 0:
            ok = False
        if not ok:
            raise _fail(path, f'vary {name} = {entry!r}: allowed: range [low, high] of numbers, '
                        'count an integer >= 1, scale linear or log (bounds > 0)')
        lo, hi = float(bounds[0]), float(bounds[1])
        grid = (np.geomspace(lo, hi, count) if scale == 'log' else np.linspace(lo, hi, count))
        return tuple(float(v) for v in grid)
    raise _fail(path, f'vary {name} = {entry!r}: allowed: a non-empty list of values, or '
                '{range: [low, high], count: n}')


def _samples(entry: Any, path: Path) -> tuple[list[str], list[tuple[float, ...]]]:
    """The sample entry: random or Latin-hypercube points in the given bounds."""
    from scipy.stats import qmc
    required = {'method', 'count', 'parameters'}
    if not isinstance(entry, dict) or not required <= set(entry) <= required | {'seed'}:
        raise _fail(path, f'sample = {entry!r}: allowed: a mapping of method (random or '
                    'latin_hypercube), count, seed, parameters {name: [low, high]}')
    method, count, seed, bounds = (entry['method'], entry['count'], entry.get('seed', 0),
                                   entry['parameters'])
    if method not in ('random', 'latin_hypercube'):
        raise _fail(path, f'sample.method = {method!r}: allowed: random, latin_hypercube')
    if not isinstance(count, int) or count < 1 or not isinstance(seed, int):
        raise _fail(path, f'sample.count = {count!r}, seed = {seed!r}: allowed: integers, '
                    'count >= 1')
    if not isinstance(bounds, dict) or not bounds:
        raise _fail(path, 'sample.parameters: allowed: a mapping of name to [low, high]')
    names = list(bounds)
    for name, b in bounds.items():
        if not (isinstance(b, list) and len(b) == 2 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in b)
                and b[0] < b[1]):
            raise _fail(path, f'sample.parameters.{name} = {b!r}: allowed: [low, high], '
                        'numbers, low < high')
    rng = np.random.default_rng(seed)
    unit = (qmc.LatinHypercube(d=len(names), rng=rng).random(count)
            if method == 'latin_hypercube' else rng.random((count, len(names))))
    points = qmc.scale(unit, [bounds[n][0] for n in names], [bounds[n][1] for n in names])
    return names, [tuple(float(v) for v in row) for row in points]


def check_metric(name: str, path: Path) -> str:
    """A metric name: sway_period_s, WINDOW.FIELD of crane-sim metrics, or max/min/final.COLUMN.

    WINDOW is after_cycle or an actuator's motion as slew_1, winch_2, ... (its n-th pulse).
    """
    if name == 'sway_period_s':
        return name
    head, dot, tail = name.partition('.')
    if dot and head in OUTPUT_STATS and tail in kn.OUTPUT_COLUMNS:
        return name
    actuator, _, number = head.rpartition('_')
    window_ok = head == 'after_cycle' or (actuator in schema.ACTUATORS and number.isdigit())
    if dot and window_ok and tail in WINDOW_FIELDS:
        return name
    raise _fail(path, f'metric {name!r}: allowed: sway_period_s; after_cycle.FIELD or '
                f'ACTUATOR_N.FIELD with FIELD one of {", ".join(WINDOW_FIELDS)}; or '
                'max.COLUMN, min.COLUMN, final.COLUMN of the outputs (crane-sim bag export)')


def _apply(param: Parameter, value: Any, target: dict[str, Any]) -> None:
    if param.index is None:
        target[param.spec.name] = value
        return
    current = target.get(param.spec.name, param.spec.default)
    if not isinstance(current, list) or not param.index < len(current):
        raise ParameterError(f'parameter {param.name} = {value!r}: {param.spec.name} = '
                             f'{current!r} has no element {param.index}')
    target[param.spec.name] = [*current[:param.index], value, *current[param.index + 1:]]


def _context(dynamics: dict[str, Any], control: dict[str, Any]) -> dict[str, Any]:
    """Every parameter's value (given or default) by plain and by node-qualified name."""
    out: dict[str, Any] = {}
    for node, given in ((DYNAMICS_NODE, dynamics), (CONTROL_NODE, control)):
        for spec in NODES[node]:
            value = given.get(spec.name, spec.default)
            out[f'{node}.{spec.name}'] = value
            out.setdefault(spec.name, value)
    return out


def run_key(dynamics: dict[str, Any], control: dict[str, Any], duration_s: float | None) -> str:
    """A run's key: a hash of every parameter (checked values, defaults filled) and duration."""
    full = {node: {spec.name: schema.resolve(specs, given, node).raw(spec.name)
                   for spec in specs}
            for node, specs, given in ((DYNAMICS_NODE, NODES[DYNAMICS_NODE], dynamics),
                                       (CONTROL_NODE, NODES[CONTROL_NODE], control))}
    full['duration_s'] = duration_s  # type: ignore[assignment]
    text = json.dumps(full, sort_keys=True, separators=(',', ':'))
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _describe(values: dict[str, Any]) -> str:
    return ', '.join(f'{k} = {v!r}' for k, v in values.items())


def load_study(path: str | Path) -> Study:
    """Read a study file and build every combination, each checked as an offline run is.

    Raises:
        ParameterError: one line naming the study key, parameter or combination at fault.
    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as err:
        raise _fail(path, f'cannot read: {err.strerror}') from err
    except yaml.YAMLError as err:
        raise _fail(path, f'not valid YAML: {str(err).splitlines()[0]}') from err
    if not isinstance(doc, dict):
        raise _fail(path, 'expected a mapping (params, vary, metrics, ...)')
    unknown = sorted(set(doc) - set(KEYS))
    if unknown:
        raise _fail(path, f'unknown key {unknown[0]!r}; allowed: {", ".join(KEYS)}')
    params = doc.get('params')
    if not isinstance(params, list) or not params or not all(isinstance(p, str) for p in params):
        raise _fail(path, f'params = {params!r}: allowed: a list of params files')
    sections = read_params_files([path.parent / p for p in params])
    base_dyn = node_parameters(sections, DYNAMICS_NODE)
    base_ctl = node_parameters(sections, CONTROL_NODE)
    fixed = doc.get('set') or {}
    if not isinstance(fixed, dict):
        raise _fail(path, f'set = {fixed!r}: allowed: a mapping of parameter to value')
    for name, value in fixed.items():
        param = find_parameter(str(name), path, whole_arrays=True)
        try:
            _apply(param, value, base_dyn if param.node == DYNAMICS_NODE else base_ctl)
        except ParameterError as err:
            raise _fail(path, f'set: {err}') from err

    vary = doc.get('vary') or {}
    if not isinstance(vary, dict):
        raise _fail(path, f'vary = {vary!r}: allowed: a mapping of parameter to values')
    grid = tuple((str(name), _values(entry, str(name), path)) for name, entry in vary.items())
    names, points = _samples(doc['sample'], path) if doc.get('sample') else ([], [()])
    parameters = tuple(find_parameter(n, path) for n in [*(g[0] for g in grid), *names])
    if not parameters:
        raise _fail(path, 'nothing varies: give vary or sample')
    repeated = [n for n in {p.name for p in parameters} if
                sum(q.name == n for q in parameters) > 1]
    if repeated:
        raise _fail(path, f'parameter {repeated[0]} is varied twice')

    from crane_sim.study.expr import Constraint
    texts = doc.get('constraints') or []
    if not isinstance(texts, list) or not all(isinstance(t, str) for t in texts):
        raise _fail(path, f'constraints = {texts!r}: allowed: a list of expressions')
    try:
        constraints = [Constraint(t) for t in texts]
    except ParameterError as err:
        raise _fail(path, str(err)) from err
    metrics = tuple(check_metric(str(m), path) for m in (doc.get('metrics') or DEFAULT_METRICS))
    threshold = doc.get('threshold_deg', 1.0)
    duration = doc.get('duration_s')
    keep_bags = doc.get('keep_bags', False)
    if not isinstance(threshold, (int, float)) or not threshold > 0:
        raise _fail(path, f'threshold_deg = {threshold!r} deg: allowed: a number > 0')
    if duration is not None and (not isinstance(duration, (int, float)) or not duration > 0):
        raise _fail(path, f'duration_s = {duration!r} s: allowed: a number > 0')
    if not isinstance(keep_bags, bool):
        raise _fail(path, f'keep_bags = {keep_bags!r}: allowed: true or false')

    runs: list[RunSpec] = []
    seen: set[str] = set()
    dropped = 0
    for combo in itertools.product(*(g[1] for g in grid), points):
        flat = (*combo[:-1], *combo[-1])
        values = {p.name: v for p, v in zip(parameters, flat)}
        dyn, ctl = dict(base_dyn), dict(base_ctl)
        try:
            for p, v in zip(parameters, flat):
                _apply(p, v, dyn if p.node == DYNAMICS_NODE else ctl)
            context = _context(dyn, ctl) | values
            if not all(c.holds(context) for c in constraints):
                dropped += 1
                continue
            dynamics = DynamicsParams.from_parameters(dyn)
            check_integrable(dynamics)
            cycle = DutyCycle.from_parameters(ctl)
            check_cycle_limits(dynamics, cycle)
            key = run_key(dyn, ctl, duration)
        except (CraneSimError, TypeError, ValueError) as err:
            raise _fail(path, f'combination {len(runs) + dropped + 1} '
                        f'({_describe(values)}): {err}') from err
        if key not in seen:
            seen.add(key)
            runs.append(RunSpec(len(runs), key, values, dyn, ctl))
    if not runs:
        raise _fail(path, f'the constraints drop all {dropped} combinations')
    return Study(str(doc.get('name') or path.stem), path, parameters, grid, metrics,
                 float(threshold), None if duration is None else float(duration), keep_bags,
                 tuple(runs), dropped)


def is_two_parameter_grid(study: Study) -> bool:
    """True when the study is a grid of two parameters without samples (a heat map shows it;
    combinations the constraints dropped are blank cells)."""
    return len(study.grid) == 2 == len(study.parameters)
