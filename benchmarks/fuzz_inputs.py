"""Bad inputs of every class through crane_sim's parameter boundary: prints, per input class,
how many were tried and how many ended in a clear one-line error, a traceback (any other
exception, or 'Traceback' on stderr), a hang (over 1 s in-process, 60 s for a process) or a
silent acceptance. Issue 18's rows: (a) finite values in range, which must start or be refused
naming the parameter (a start counts as clear); (b) runs over the RK4 cost limits, refused
before they run; (c) params files that are valid but likely not what was meant, which must
warn naming the section or parameter (no warning counts as silent).

    python benchmarks/fuzz_inputs.py [--processes N] [--only CLASSES]
        N: parallel children, default 4; CLASSES: comma-separated of params, outputs, live,
        stored (default all)

outputs: every command that writes, and the recorder, told to write where it cannot (under
/proc, a file where a folder is wanted, a folder where a file is, a read-only file system, an
immutable folder). live: every value of live_values set through SetParameters on running
nodes (crane_dynamics running and paused, control_profiles, the recorder), each compared with
what the same value at start gives. stored: bags whose stored parameters were edited, read by
bag info, export, plot, metrics and animate.
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import difflib
import io
import math
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'test'))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ.setdefault('ROS_DOMAIN_ID', '87')

from fuzz_cases import (  # noqa: E402
    BAD_FILES,
    SPECS_BY_NODE,
    bad_values,
    is_one_line,
    live_values,
    misspelt,
    names_a_parameter,
    start,
)
from test_fuzz_executables import cases, cli, error_lines, node  # noqa: E402
from test_fuzz_params import SCALARS, _examples, _ours, _rcl_values, _same  # noqa: E402

from crane_sim.errors import ParameterError, ParamsFileWarning  # noqa: E402
from crane_sim.launcher import stop_process  # noqa: E402
from crane_sim.model.params import DutyCycle, DynamicsParams  # noqa: E402
from crane_sim.model.scenario import load_scenario  # noqa: E402
from crane_sim.model.schema import NODES  # noqa: E402
from crane_sim.model.stability import (  # noqa: E402
    MAX_RK4_STEPS,
    MAX_RK4_STEPS_PER_S,
    check_integrable,
)
from crane_sim.model.system import simulate  # noqa: E402
from crane_sim.nodes.dynamics import startable  # noqa: E402
from crane_sim.params_file import read_params_file  # noqa: E402

PAPER = REPO / 'config' / 'paper_cycle.yaml'
BUILD = {'crane_dynamics': lambda given: check_integrable(DynamicsParams.from_parameters(given)),
         'control_profiles': DutyCycle.from_parameters}
OUTCOMES = ('clear error', 'traceback', 'hang', 'silent acceptance')


def in_process(call: Callable[[], Any], must_name: str) -> str:
    """The outcome of call, which must raise a one-line ParameterError containing must_name."""
    start = time.perf_counter()
    try:
        call()
        outcome = 'silent acceptance'
    except ParameterError as err:
        outcome = ('clear error' if is_one_line(str(err)) and must_name in str(err)
                   else 'traceback')   # an unclear message counts with the failures
    except Exception:  # noqa: BLE001 (what the table counts)
        outcome = 'traceback'
    return 'hang' if time.perf_counter() - start > 1.0 else outcome


def with_value(node_name: str, name: str, value: Any, folder: Path) -> Path:
    """The paper's params file with one parameter set to value."""
    doc = yaml.safe_load(PAPER.read_text())
    section = doc[f'/**/{node_name}']['ros__parameters']
    *path, leaf = name.split('.')
    for key in path:
        section = section.setdefault(key, {})
    section[leaf] = value
    out = folder / f'{abs(hash((name, repr(value))))}.yaml'
    out.write_text(yaml.safe_dump(doc))
    return out


def process_outcomes(runs: list[tuple[list[str], str]], parallel: int,
                     folder: Path) -> Counter[str]:
    """Run command lines (parallel at a time); each must exit 2 with one error line holding
    its expected text."""
    counts: Counter[str] = Counter()
    pending = list(runs)
    active: list[tuple[subprocess.Popen[str], Any, str, float]] = []
    while pending or active:
        while pending and len(active) < parallel:
            argv, expected = pending.pop()
            err = tempfile.TemporaryFile('w+', dir=folder)
            proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=err, text=True,
                                    cwd=REPO)
            active.append((proc, err, expected, time.monotonic()))
        for item in list(active):
            proc, err, expected, started = item
            if proc.poll() is None and time.monotonic() - started < 60.0:
                continue
            active.remove(item)
            if proc.poll() is None:
                stop_process(proc)
                counts['hang'] += 1
                continue
            err.seek(0)
            stderr = err.read()
            lines = error_lines(stderr)
            if 'Traceback' in stderr:
                counts['traceback'] += 1
            elif proc.returncode == 0:
                counts['silent acceptance'] += 1
            elif len(lines) == 1 and expected in lines[0]:
                counts['clear error'] += 1
            else:
                counts['traceback'] += 1   # not one clear line: counted as a failure
                print(f'  unclear: {argv[2:]} -> {stderr!r}', file=sys.stderr)
        time.sleep(0.05)
    return counts


def place_paths(folder: Path) -> dict[str, Path]:
    """Places nothing can be written to, by kind (a read-only tmpfs and an immutable folder
    where this machine allows them: mount and chattr need root)."""
    (folder / 'a_file').write_text('a file')
    places = {'under /proc': Path('/proc/crane_sim_fuzz/x'),
              'a file where a folder is wanted': folder / 'a_file' / 'x',
              'deep under a file': folder / 'a_file' / 'a' / 'b'}
    ro = folder / 'ro'
    ro.mkdir()
    if subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=64k,ro', 'tmpfs', str(ro)],
                      capture_output=True, check=False).returncode == 0:
        places['read-only file system'] = ro / 'x'
    immutable = folder / 'immutable'
    immutable.mkdir()
    if subprocess.run(['chattr', '+i', str(immutable)], capture_output=True,
                      check=False).returncode == 0:
        places['no permission (immutable folder)'] = immutable / 'x'
    elif os.geteuid() != 0:
        immutable.chmod(0o500)
        places['no permission'] = immutable / 'x'
    return places


def release_places(folder: Path) -> None:
    subprocess.run(['umount', '-l', str(folder / 'ro')], capture_output=True, check=False)
    subprocess.run(['chattr', '-i', str(folder / 'immutable')], capture_output=True,
                   check=False)


def output_classes(folder: Path, processes: int) -> dict[str, Counter[str]]:
    """Every command that writes, and the recorder, told to write where it cannot."""
    from crane_sim.cli import main as crane_sim
    base = folder / 'outputs'
    base.mkdir()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        crane_sim(['simulate', str(PAPER), '--output', str(base / 'src'), '--duration', '1'])
    bag = base / 'src' / 'bag'
    damaged = base / 'damaged'
    shutil.copytree(bag, damaged)
    (damaged / 'metadata.yaml').unlink()
    (base / 'a_dir').mkdir()
    places = place_paths(base)
    study = str(REPO / 'config' / 'studies' / 'slew_ramp.yaml')
    recorder = str(REPO / 'config' / 'recorder.yaml')
    folders = {'simulate': lambda p: cli('simulate', str(PAPER), '-o', p, '--duration', '1'),
               'paper': lambda p: cli('paper', '-o', p),
               'run': lambda p: cli('run', str(PAPER), '-o', p),
               'plot': lambda p: cli('plot', str(bag), '-o', p),
               'bag recover': lambda p: cli('bag', 'recover', str(damaged), '-o', p),
               'sweep': lambda p: cli('sweep', study, '-o', p),
               'cosim': lambda p: cli('cosim', str(REPO / 'config' / 'cosim' /
                                                   'OspSystemStructure.xml'), '-o', p),
               'recorder node': lambda p: node('recorder', '--params-file', recorder, '-p',
                                               f'output:={p}')}
    files = {'bag export --csv': lambda p: cli('bag', 'export', str(bag), '--csv', p),
             'metrics --json': lambda p: cli('metrics', str(bag), '--json', p),
             'animate': lambda p: cli('animate', str(bag), '-o', p + '.gif'),
             'fmu': lambda p: cli('fmu', str(PAPER), '-o', p + '.fmu')}
    runs = []
    for path in places.values():
        runs += [(make(str(path)), str(path)) for make in folders.values()]
        runs += [(make(str(path)), str(path)) for make in files.values()]
    runs += [(make(str(base / 'a_dir')), str(base / 'a_dir'))
             for name, make in files.items() if name not in ('animate', 'fmu')]
    runs.append((cli('animate', str(bag), '-o', str(base / 'a_dir.gif')),
                 str(base / 'a_dir.gif')))
    (base / 'a_dir.gif').mkdir()
    try:
        counts = process_outcomes(runs, processes, folder)
    finally:
        release_places(base)
    print(f'  outputs: {len(folders) + len(files)} writers x {", ".join(places)}; and a '
          'folder given as a file', file=sys.stderr)
    return {f'output that cannot be written ({len(folders) + len(files)} writers x '
            f'{len(places) + 1} kinds of place)': counts}


def live_classes(folder: Path) -> dict[str, Counter[str]]:
    """Values set live through SetParameters, each compared with the start check."""
    sys.path.insert(0, str(REPO / 'test' / 'nodes'))
    from conftest import _claim_domain
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    from ros_helpers import Observer
    from std_srvs.srv import SetBool

    from crane_sim.model import schema
    from crane_sim.model.schema import DYNAMICS_NODE
    from crane_sim.nodes.control_profiles import checked_cycle, crane_parameters
    from crane_sim.nodes.dynamics import LIVE_PARAMETERS, checked, startable
    from crane_sim.nodes.recorder import RecorderOptions
    from crane_sim.params_file import node_parameters, read_params_files

    domain, lock = _claim_domain()
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain), 'PYTHONUNBUFFERED': '1'}
    logs = folder / 'live'
    logs.mkdir()
    from crane_sim.cli import main as crane_sim
    from crane_sim.nodes.replay import ReplayOptions
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        crane_sim(['simulate', str(PAPER), '--output', str(logs / 'src'), '--duration', '1'])
    argv = {'replay': node('replay', '--params-file', str(REPO / 'config' / 'replay.yaml'),
                           '-p', f'bag:={logs / "src" / "bag"}', '-p', 'loop:=true'),
            'crane_dynamics': node('dynamics', '--params-file', str(PAPER), '-p',
                                   'real_time_factor:=1.0'),
            'control_profiles': node('control_profiles', '--params-file', str(PAPER)),
            'recorder': node('recorder', '--params-file', str(REPO / 'config' / 'recorder.yaml'),
                             '-p', f'output:={logs / "bag"}')}
    procs: dict[str, subprocess.Popen[bytes]] = {}

    def start(name: str) -> None:
        log = (logs / f'{name}.log').open('ab')
        procs[name] = subprocess.Popen(argv[name], env=env, stdout=log, stderr=log)
        log.close()

    for name in argv:
        start(name)
    observer = Observer(env, 'live_fuzz')
    file = node_parameters(read_params_files([PAPER]), DYNAMICS_NODE)
    flat = {s.name: file.get(s.name, s.default) for s in schema.DYNAMICS}
    own = {s.name: s.default for s in schema.DYNAMICS_NODE_ONLY}
    crane = crane_parameters([str(PAPER)])
    control = node_parameters(read_params_files([PAPER]), 'control_profiles')
    control_flat = {s.name: control.get(s.name, s.default) for s in schema.CONTROL_PROFILES}
    kinds = {'float': float, 'int': int, 'bool': bool, 'str': str}

    def typed(spec: Any, value: Any) -> bool:
        """Whether rclpy would take value for spec's declared type (else it refuses it)."""
        if spec.kind in kinds:
            return type(value) is kinds[spec.kind]
        element = {'float_array': float, 'int_array': int, 'str_array': str}[spec.kind]
        return (isinstance(value, list) and bool(value)
                and all(type(v) is element for v in value))

    def at_start(check: Callable[[], Any], spec: Any, value: Any) -> tuple[str, str]:
        """What the start does with value: ('accept', ''), ('refuse', its one-line error;
        '' for a type rclpy refuses), or ('raise', the exception: a start-up traceback)."""
        if not typed(spec, value):
            return 'refuse', ''
        try:
            check()
        except ParameterError as err:
            return 'refuse', str(err)
        except Exception as err:  # noqa: BLE001 - the start check itself is not total
            return 'raise', f'{type(err).__name__}: {err}'
        return 'accept', ''

    def dynamics_start(spec: Any, value: Any, model: bool) -> tuple[str, str]:
        f, o = dict(flat), dict(own)
        (o if spec.name in o else f)[spec.name] = value

        def check() -> None:
            new, _ = checked(f, o)
            if model:
                startable(new, [spec.name])
        return at_start(check, spec, value)

    def control_start(spec: Any, value: Any) -> tuple[str, str]:
        return at_start(lambda: checked_cycle({**control_flat, spec.name: value}, crane),
                        spec, value)

    def try_set(name: str, spec_name: str, value: Any, start: tuple[str, str] | None,
                restore: Any) -> str:
        """Set value live; its outcome: clear when the node does what the start does (the
        same refusal, word for word), a hang without an answer in 30 s, a traceback when the
        node dies or answers otherwise, silent when it accepts what the start refuses (start
        None: an option read at start only, which must be refused as read-only)."""
        try:
            msg = Parameter(spec_name, value=value).to_parameter_msg()
        except (TypeError, ValueError, AttributeError):
            return ''   # no ROS parameter can hold it: nothing to send
        if start is not None and start[0] == 'raise':
            print(f'  the start check raises for {name} {spec_name} = {value!r}: {start[1]}',
                  file=sys.stderr)
            try_set(name, spec_name, value, ('refuse', ''), restore)   # must be refused
            return 'traceback'   # at start: counted with the start-up classes
        req = SetParameters.Request(parameters=[msg])
        try:
            result = observer.call(SetParameters, f'/{name}/set_parameters', req,
                                   timeout=30.0).results[0]
        except AssertionError:
            outcome = 'hang'
        else:
            if start is None:   # a read-only option: refused, saying so
                outcome = 'silent acceptance' if result.successful else (
                    'clear error' if 'read-only' in result.reason else 'traceback')
            elif result.successful and start[0] != 'accept':
                outcome = 'silent acceptance'
            elif result.successful:
                outcome = 'clear error'   # accepted, as at start: correct
                observer.call(SetParameters, f'/{name}/set_parameters', SetParameters.Request(
                    parameters=[Parameter(spec_name, value=restore).to_parameter_msg()]))
            elif start[0] == 'accept':
                print(f'  refused live, accepted at start: {name} {spec_name} = {value!r}: '
                      f'{result.reason}', file=sys.stderr)
                outcome = 'traceback'
            else:
                same = start[1] in result.reason if start[1] else 'type' in result.reason
                outcome = 'clear error' if same and '\n' not in result.reason else 'traceback'
                if outcome == 'traceback':
                    print(f'  refused otherwise than at start: {name} {spec_name} = '
                          f'{value!r}: {result.reason!r} (at start: {start[1]!r})',
                          file=sys.stderr)
        if procs[name].poll() is not None:
            print(f'  {name} died after {spec_name} = {value!r}', file=sys.stderr)
            start(name)
            outcome = 'traceback'
        return outcome

    table: dict[str, Counter[str]] = {}
    try:
        observer.spin_until(lambda: observer.node.count_publishers('/clock') > 0, 120.0,
                            'the crane')
        counts: Counter[str] = Counter()
        for spec in schema.DYNAMICS + schema.DYNAMICS_NODE_ONLY:
            if spec.name in LIVE_PARAMETERS:
                for _, value in live_values(spec):
                    outcome = try_set('crane_dynamics', spec.name, value,
                                      dynamics_start(spec, value, False),
                                      (own if spec.name in own else flat)[spec.name])
                    counts[outcome] += bool(outcome)
        table['live change, crane_dynamics running (SetParameters)'] = counts
        pause = observer.call(SetBool, '/crane_dynamics/pause', SetBool.Request(data=True))
        assert pause.success, pause.message
        counts = Counter()
        for spec in schema.DYNAMICS:
            if spec.name not in LIVE_PARAMETERS:
                for _, value in live_values(spec):
                    outcome = try_set('crane_dynamics', spec.name, value,
                                      dynamics_start(spec, value, True), flat[spec.name])
                    counts[outcome] += bool(outcome)
        table['model change, crane_dynamics paused (SetParameters)'] = counts
        counts = Counter()
        for spec in schema.CONTROL_PROFILES:
            for _, value in live_values(spec):
                outcome = try_set('control_profiles', spec.name, value,
                                  control_start(spec, value), control_flat[spec.name])
                counts[outcome] += bool(outcome)
        table['live change, control_profiles (SetParameters)'] = counts
        counts = Counter()
        for node_name, options in (('recorder', RecorderOptions), ('replay', ReplayOptions)):
            for name, field in options.__dataclass_fields__.items():
                default = field.default if field.default is not dataclasses.MISSING else ['x']
                for value in (default, 1e-300, 'x', -1):
                    outcome = try_set(node_name, name, list(value) if isinstance(value, tuple)
                                      else value, None, None)
                    counts[outcome] += bool(outcome)
        table['live change, recorder and replay (options read at start)'] = counts
    finally:
        observer.close()
        for proc in procs.values():
            stop_process(proc)
        lock.close()
    for name in procs:
        if 'Traceback' in (logs / f'{name}.log').read_text(errors='replace'):
            print(f'  Traceback in the log of {name}', file=sys.stderr)
    return table


def stored_classes(folder: Path) -> Counter[str]:
    """Bags whose stored parameters were edited (each crane_dynamics number set to another
    value in its range; the text reformatted; the digest garbled or left alone with the
    parameters removed), read by every reader; each must refuse in one line."""
    from crane_sim.bag.metadata import read_metadata, write_metadata
    from crane_sim.cli import main as crane_sim
    from crane_sim.model import schema
    from crane_sim.runs.trajectory import PARAMETERS_KEY, PARAMETERS_SHA256_KEY

    base = folder / 'stored'
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        crane_sim(['simulate', str(PAPER), '--output', str(base / 'src'), '--duration', '1'])
    bag = base / 'src' / 'bag'
    meta = read_metadata(bag)
    text = meta.custom_data[PARAMETERS_KEY]
    doc = yaml.safe_load(text)
    section = next(iter(doc.values()))['ros__parameters']
    edits: list[dict[str, str]] = []
    for spec in schema.DYNAMICS:
        if spec.kind != 'float' or spec.name not in section:
            continue
        value = float(section[spec.name])
        other = value * 1.5 if value else 1.0
        if not spec.low <= other <= spec.high or other == value:
            other = (max(spec.low, -1e3) + min(spec.high, 1e3)) / 2
        if other == value:
            continue
        changed = yaml.safe_load(text)
        next(iter(changed.values()))['ros__parameters'][spec.name] = other
        edits.append({PARAMETERS_KEY: yaml.safe_dump(changed, sort_keys=True)})
    edits += [{PARAMETERS_KEY: text + '# edited\n'}, {PARAMETERS_KEY: text.replace(': ', ':  ')},
              {PARAMETERS_SHA256_KEY: 'abc'}, {PARAMETERS_SHA256_KEY: '0' * 64},
              {PARAMETERS_KEY: None}]   # parameters removed, the digest left
    readers = {'info': lambda b: ['bag', 'info', b],
               'export': lambda b: ['bag', 'export', b, '--csv', str(base / 'x.csv')],
               'plot': lambda b: ['plot', b, '--output', str(base / 'figures')],
               'metrics': lambda b: ['metrics', b],
               'animate': lambda b: ['animate', b, '--output', str(base / 'x.gif')]}
    counts: Counter[str] = Counter()
    for k, edit in enumerate(edits):
        copy = base / f'edited_{k}'
        shutil.copytree(bag, copy)
        custom = {**meta.custom_data, **edit}
        write_metadata(copy, dataclasses.replace(meta, custom_data={
            key: v for key, v in custom.items() if v is not None}))
        for argv in readers.values():
            err = io.StringIO()
            start = time.perf_counter()
            try:
                with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
                    code = crane_sim(argv(str(copy)))
            except Exception:  # noqa: BLE001 (what the table counts)
                counts['traceback'] += 1
                continue
            lines = err.getvalue().strip().splitlines()
            if time.perf_counter() - start > 30.0:
                counts['hang'] += 1
            elif code == 0:
                counts['silent acceptance'] += 1
            elif len(lines) == 1 and ('disagrees' in lines[0] or 'removed' in lines[0]):
                counts['clear error'] += 1
            else:
                counts['traceback'] += 1
                print(f'  unclear: {argv(str(copy))[:2]} -> {lines}', file=sys.stderr)
        shutil.rmtree(copy)
    return counts


def total_check(node_name: str, values: dict[str, Any]) -> str:
    """Issue 18 (a): values in range either start (clear: a correct acceptance) or are refused
    with one line naming a parameter, its value and what is allowed; a hang past 10 s (each
    start takes about 0.1 s: the bound is for a loaded machine)."""
    begin = time.perf_counter()
    try:
        start(node_name, values)
        outcome = 'clear error'
    except ParameterError as err:
        outcome = 'clear error' if names_a_parameter(str(err)) else 'traceback'
    except Exception:  # noqa: BLE001 (what the table counts)
        outcome = 'traceback'
    wall = time.perf_counter() - begin
    if wall > 10.0:
        print(f'  over 10 s ({wall:.1f} s): {node_name} {values}', file=sys.stderr)
    return 'hang' if wall > 10.0 else outcome


def warned(text: str, folder: Path, must: list[str]) -> str:
    """Issue 18 (c): reading a params file holding text must warn once, with every piece of
    must in the warning; silent acceptance if it does not."""
    path = folder / 'warn.yaml'
    path.write_text(text)
    try:
        with warnings.catch_warnings(record=True) as said:
            warnings.simplefilter('always')
            read_params_file(path)
    except Exception:  # noqa: BLE001 (what the table counts)
        return 'traceback'
    lines = [str(w.message) for w in said if issubclass(w.category, ParamsFileWarning)]
    return ('clear error' if len(lines) == 1 and all(m in lines[0] for m in must)
            else 'silent acceptance')


def issue_18_classes(folder: Path, parallel: int) -> dict[str, Counter[str]]:
    """The rows of issue 18's classes (a) to (c) (generated with hypothesis, reproducibly)."""
    from hypothesis import strategies as st
    from test_fuzz_params import in_range_set
    table: dict[str, Counter[str]] = {}

    counts: Counter[str] = Counter()
    for node_name, values in _examples(in_range_set(), 600):
        counts[total_check(node_name, values)] += 1
    table['(a) finite values in range, 1-3 at once (start or refuse)'] = counts

    counts = Counter()
    costly = st.tuples(st.floats(100.0, 1e4), st.integers(1000, 10000), st.floats(1.0, 1e5))
    for rate, substeps, duration in _examples(costly, 200):
        steps = math.ceil(duration * rate - 1e-9) * substeps
        if steps <= MAX_RK4_STEPS:
            continue
        values = {'rate_hz': rate, 'substeps': substeps}
        begin = time.perf_counter()
        try:
            sc = load_scenario([PAPER], overrides=values)
            simulate(sc.dynamics, sc.cycle, duration_s=duration, method='fixed_step')
            outcome = 'silent acceptance'
        except ParameterError as err:
            outcome = 'clear error' if names_a_parameter(str(err)) else 'traceback'
        except Exception:  # noqa: BLE001
            outcome = 'traceback'
        counts['hang' if time.perf_counter() - begin > 1.0 else outcome] += 1
        if rate * substeps > MAX_RK4_STEPS_PER_S:
            counts[in_process(lambda v=values: startable(
                load_scenario([PAPER], overrides=v).dynamics), 'per simulated second')] += 1
    table['(b) run cost over the limit, offline and node (in-process)'] = counts
    runs = [(cli('simulate', str(PAPER), '-o', str(folder / 'out'), '--method', 'fixed_step',
                 '-p', f'rate_hz:={rate!r}', '-p', f'substeps:={substeps}'), 'RK4 steps')
            for rate, substeps in ((1e4, 10000), (5e3, 2000), (1e3, 5000))]
    runs += [(node('dynamics', '--params-file', str(PAPER), '-p', f'rate_hz:={rate!r}', '-p',
                   f'substeps:={substeps}'), 'per simulated second')
             for rate, substeps in ((1e4, 10000), (2e3, 1000))]
    table['(b) run cost over the limit (process)'] = process_outcomes(runs, parallel, folder)

    counts = Counter()
    paper = PAPER.read_text()
    for body in ('null', '~', '{}', ''):
        for name in NODES:
            counts[warned(f'{name}:\n  ros__parameters: {body}\n', folder,
                          [name, 'sets nothing'])] += 1
    names = st.tuples(st.sampled_from(NODES), st.integers(0, 40),
                      st.sampled_from('abcdefghijklmnopqrstuvwxyz_'))
    for node_name, cut, letter in _examples(names, 300):
        name = misspelt(node_name, cut, letter)
        if name in NODES:
            continue
        near = difflib.get_close_matches(name, NODES, n=1)
        counts[warned(paper + f'/**/{name}:\n  ros__parameters:\n    rate_hz: 50.0\n', folder,
                      [name, f'did you mean {near[0]}?' if near else 'crane_sim nodes'])] += 1
    for spec in SPECS_BY_NODE['crane_dynamics'] + SPECS_BY_NODE['control_profiles']:
        *path, leaf = spec.name.split('.')
        section = '/**/crane_dynamics' if spec in SPECS_BY_NODE['crane_dynamics'] \
            else '/**/control_profiles'
        for word in ('null', '~'):
            nested = ''.join(f'{"  " * (i + 2)}{key}:\n' for i, key in enumerate(path))
            text = (f'{section}:\n  ros__parameters:\n{nested}'
                    f'{"  " * (len(path) + 2)}{leaf}: {word}\n')
            counts[warned(text, folder, [f'parameter {spec.name} =', 'quote'])] += 1
    table['(c) params file valid but likely wrong (warns)'] = counts

    misspelt_file = folder / 'misspelt_control.yaml'
    misspelt_file.write_text(paper.replace('/**/control_profiles:', '/**/control_profile:'))
    proc = subprocess.run(cli('simulate', str(misspelt_file), '-o', str(folder / 'out_c'),
                              '--duration', '0.1'), cwd=REPO, capture_output=True, text=True,
                          timeout=120)
    said = [line for line in proc.stderr.splitlines() if 'warning:' in line]
    table['(c) misspelt section through crane-sim (process)'] = Counter(
        {'traceback' if 'Traceback' in proc.stderr else 'clear error' if proc.returncode == 0
         and len(said) == 1 and 'did you mean control_profiles?' in said[0]
         else 'silent acceptance': 1})
    return table


def main() -> None:
    cli_args = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    cli_args.add_argument('--processes', type=int, default=4)
    cli_args.add_argument('--only', default='params,outputs,live,stored')
    options = cli_args.parse_args()
    folder = Path(tempfile.mkdtemp(prefix='fuzz_inputs_'))
    table: dict[str, Counter[str]] = {}
    only = set(options.only.split(','))
    if 'params' in only:
        parameter_classes(table, folder, options.processes)
    if 'outputs' in only:
        table.update(output_classes(folder, options.processes))
    if 'live' in only:
        table.update(live_classes(folder))
    if 'stored' in only:
        table['edited stored parameters (bag readers)'] = stored_classes(folder)
    print_table(table)


def parameter_classes(table: dict[str, Counter[str]], folder: Path, processes: int) -> None:
    """The classes of issue 8: bad values, params files and command lines."""

    counts: Counter[str] = Counter()
    for node_name, specs in SPECS_BY_NODE.items():
        for spec in specs:
            for _, value in bad_values(spec):
                counts[in_process(lambda n=node_name, s=spec, v=value: BUILD[n]({s.name: v}),
                                  spec.name)] += 1
    table['bad value of a schema parameter (in-process)'] = counts

    counts = Counter()
    for node_name, specs in SPECS_BY_NODE.items():
        for spec in specs:
            for _, value in bad_values(spec):
                path = with_value(node_name, spec.name, value, folder)
                leaf = spec.name if value != {} else spec.name.split('.')[-1]
                counts[in_process(lambda p=path: load_scenario([p]), leaf)] += 1
    table['bad value in a params file (offline reader)'] = counts

    counts = Counter()
    for _, data, expected in BAD_FILES:
        path = folder / 'damaged.yaml'
        path.write_bytes(data)
        counts[in_process(lambda p=path: load_scenario([p]), expected)] += 1
    for path, expected in ((folder, 'Is a directory'), (folder / 'none.yaml', 'No such')):
        counts[in_process(lambda p=path: load_scenario([p]), expected)] += 1
    table['damaged params file (offline reader)'] = counts

    counts = Counter()
    rng = random.Random(8)
    text = PAPER.read_text()
    junk = list(':-[]{}&*!|>\'"#% \n\t,.0e1') + ['\x00', '\xe9', '\ufeff']
    valid = 0
    for _ in range(500):
        mutated = text
        for _ in range(rng.randint(1, 4)):
            at, length = rng.randrange(len(mutated) + 1), rng.randint(0, 20)
            piece = ''.join(rng.choice(junk) for _ in range(rng.randint(0, 6)))
            mutated = mutated[:at] + piece + mutated[at + length:]
        path = folder / 'mutated.yaml'
        path.write_text(mutated, encoding='utf-8', errors='surrogatepass')
        outcome = in_process(lambda p=path: read_params_file(p), '')
        if outcome == 'silent acceptance':
            # Still a params file: the whole scenario must be valid or refused clearly.
            outcome = in_process(lambda p=path: load_scenario([p]), '')
            if outcome == 'silent acceptance':
                outcome, valid = 'clear error', valid + 1   # a valid scenario: correct
        counts[outcome] += 1
    table[f'mutated params file ({valid} still valid)'] = counts

    counts = Counter()
    scalars = [t for t in _examples(SCALARS, 400) if not t.startswith('-') or t[1:2].isdigit()]
    lists = [f'[{a}, {b}]' for a, b in zip(scalars[::4], scalars[1::4])]
    accepted = [t for t in lists if _rcl_values([t]) is not None]
    batch = _rcl_values(scalars)
    if batch is None:   # rcl refuses one of them, and with it the whole command line
        rcl = {t: got[0] for t in scalars if (got := _rcl_values([t])) is not None}
    else:
        rcl = dict(zip(scalars, batch))
    rcl.update(zip(accepted, _rcl_values(accepted) or []))
    for text in scalars + lists:
        same = _same(_ours(text), rcl.get(text, 'refused'))
        counts['clear error' if same else 'silent acceptance'] += 1
    table['-p value typed as rcl types it (agree / differ)'] = counts

    table.update(issue_18_classes(folder, processes))

    runs = [(argv, expected) for label, argv, expected in cases(folder)
            if label.startswith('simulate')]
    out = str(folder / 'out')
    for duration in ('0', 'inf', '-inf', '1e7', 'abc', '', '-0'):
        runs.append((cli('simulate', str(PAPER), '-o', out, '--duration', duration),
                     '--duration'))
    for spec in SPECS_BY_NODE['crane_dynamics']:
        value = bad_values(spec)[-1][1]
        shown = yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...')
        runs.append((cli('simulate', str(PAPER), '-o', out, '-p',
                         f'{spec.name}:={shown.strip()}'), spec.name))
    table['crane-sim simulate command line (process)'] = process_outcomes(
        runs, processes, folder)

    runs = [(argv, expected) for label, argv, expected in cases(folder)
            if not label.startswith('simulate')]
    for name, file in (('dynamics', PAPER), ('control_profiles', PAPER)):
        specs = SPECS_BY_NODE['crane_dynamics' if name == 'dynamics' else 'control_profiles']
        for spec in specs[::4]:
            value = bad_values(spec)[-2][1]
            shown = yaml.safe_dump(value, default_flow_style=True).strip().removesuffix('...')
            runs.append((node(name, '--params-file', str(file), '-p',
                              f'{spec.name}:={shown.strip()}'), spec.name))
    for name in ('recorder', 'replay'):
        runs.append((node(name, '--params-file', str(REPO / 'config' / f'{name}.yaml'), '-p',
                          'unknown_option:=1'), 'unknown parameter unknown_option'))
        runs.append((node(name, '--params-file', str(folder / 'misspelt.yaml')),
                     'no params file has a section'))
    recorder = str(REPO / 'config' / 'recorder.yaml')
    for option, value in (('flush_period_s', '.nan'), ('max_bag_duration_s', '.inf'),
                          ('qos_depth', '1.5'), ('compression', 'zip')):
        runs.append((node('recorder', '--params-file', recorder, '-p', f'output:={folder}/r',
                          '-p', f'{option}:={value}'), option))
    table['node command line (process)'] = process_outcomes(runs, processes, folder)


def print_table(table: dict[str, Counter[str]]) -> None:
    width = max(len(k) for k in table)
    print(f'{"input class":{width}}  {"tried":>6}  ' + '  '.join(f'{o:>17}' for o in OUTCOMES))
    total: Counter[str] = Counter()
    for label, counts in table.items():
        total.update(counts)
        print(f'{label:{width}}  {sum(counts.values()):6d}  '
              + '  '.join(f'{counts[o]:17d}' for o in OUTCOMES))
    print(f'{"total":{width}}  {sum(total.values()):6d}  '
          + '  '.join(f'{total[o]:17d}' for o in OUTCOMES))


if __name__ == '__main__':
    main()
