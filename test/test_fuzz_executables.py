"""A sample of bad inputs through the real executables (issue 8): crane-sim simulate and the
four nodes, each in a process of its own (run in parallel, with deadlines, every child
stopped). Each must exit with status 2 and one error line that names what is wrong, without a
traceback; Ctrl-C stops a long offline run within a second."""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import CONFIG
from fuzz_cases import BOMB, params_file

from crane_sim.launcher import stop_process

PAPER = CONFIG / 'paper_cycle.yaml'
DEADLINE_S = 60.0


def node(name: str, *args: str) -> list[str]:
    return [sys.executable, '-m', f'crane_sim.nodes.{name}', '--ros-args', *args]


def cli(*args: str) -> list[str]:
    return [sys.executable, '-m', 'crane_sim.cli', *args]


def cases(folder: Path) -> list[tuple[str, list[str], str]]:
    """(label, command line, what the one error line must contain)."""
    (folder / 'file').write_text('not a folder')
    (folder / 'misspelt.yaml').write_text(params_file('crane_dynamic', 'rate_hz: 50.0'))
    (folder / 'bomb.yaml').write_text(BOMB)
    out = str(folder / 'out')
    return [
        ('simulate --duration nan', cli('simulate', str(PAPER), '-o', out, '--duration', 'nan'),
         "--duration = 'nan' s"),
        ('simulate --duration -1', cli('simulate', str(PAPER), '-o', out, '--duration', '-1'),
         "--duration = '-1' s"),
        ('simulate --duration 1e300',
         cli('simulate', str(PAPER), '-o', out, '--duration', '1e300'), "--duration = '1e300'"),
        ('simulate --output file', cli('simulate', str(PAPER), '-o', str(folder / 'file')),
         'it is a file, and a folder is wanted'),
        ('simulate -p stiffness 1.0e12',
         cli('simulate', str(PAPER), '-o', out, '-p', 'rope.stiffness_n_per_m:=1.0e12'),
         'rope.stiffness_n_per_m = 1000000000000.0 N/m'),
        ('simulate -p rate_hz:=50', cli('simulate', str(PAPER), '-o', out, '-p', 'rate_hz:=50'),
         'parameter rate_hz = 50 Hz: an integer'),
        ('simulate misspelt section', cli('simulate', str(folder / 'misspelt.yaml'), '-o', out),
         "sections found: '/**/crane_dynamic'"),
        ('simulate alias bomb', cli('simulate', str(folder / 'bomb.yaml'), '-o', out),
         'aliases'),
        ('dynamics misspelt section', node('dynamics', '--params-file',
                                           str(folder / 'misspelt.yaml')),
         "'/**/crane_dynamic'"),
        ('dynamics -p stiffness 1.0e12', node('dynamics', '--params-file', str(PAPER), '-p',
                                              'rope.stiffness_n_per_m:=1.0e12'),
         'rope.stiffness_n_per_m = 1000000000000.0 N/m'),
        ('control_profiles repeat', node('control_profiles', '--params-file', str(PAPER),
                                         '-p', 'repeat:=true'), 'repetition 2'),
        ('recorder unknown parameter', node('recorder', '--params-file',
                                            str(CONFIG / 'recorder.yaml'), '-p', 'outptu:=x'),
         'unknown parameter outptu'),
        ('replay unknown parameter', node('replay', '--params-file',
                                          str(CONFIG / 'replay.yaml'), '-p', 'bagg:=x'),
         'unknown parameter bagg'),
        ('recorder given the crane file', node('recorder', '--params-file', str(PAPER), '-p',
                                               f'output:={out}'),
         'no params file has a section for /recorder'),
    ]


def error_lines(stderr: str) -> list[str]:
    """stderr without rcl's log lines ([INFO] [...], [ERROR] [rcl]: ...) and crane-sim's
    warnings (a params file's: 'crane-sim: warning: ...')."""
    return [line for line in stderr.splitlines() if line.strip() and not line.startswith('[')
            and not line.startswith('crane-sim: warning: ')]


def test_bad_inputs_through_the_executables(tmp_path: Path, ros_env: dict[str, str]) -> None:
    runs = []
    for label, argv, expected in cases(tmp_path):
        err = (tmp_path / f'{len(runs)}.err').open('w+')
        proc = subprocess.Popen(argv, env=ros_env, stdout=subprocess.DEVNULL, stderr=err,
                                text=True)
        runs.append((label, proc, err, expected))
    failures = []
    deadline = time.monotonic() + DEADLINE_S
    for label, proc, err, expected in runs:
        try:
            code = proc.wait(max(1.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            stop_process(proc)
            failures.append(f'{label}: hung')
            continue
        err.seek(0)
        stderr = err.read()
        lines = error_lines(stderr)
        if code != 2 or 'Traceback' in stderr or len(lines) != 1 or expected not in lines[0]:
            failures.append(f'{label}: exit {code}, stderr {stderr!r}')
    assert not failures, '\n'.join(failures)


NODES = ('dynamics', 'control_profiles', 'recorder', 'replay', 'trajectory_controller',
         'antisway_controller')
"""Every node of setup.py's entry points (crane-sim is the eighth executable)."""
VENV_BIN = Path(sys.executable).parent
"""Where the installed entry points are (setup.py's console_scripts in the venv)."""


BATCH = 4
"""Processes started at once by run_batched: each imports rclpy and numpy (a few s of CPU), and
two shared cores under a load of 15 or more let a few dozen at once miss DEADLINE_S."""


def run_batched(argvs: list[list[str]], env: dict[str, str]
                ) -> list[tuple[int | None, str, str]]:
    """(exit code, stdout, stderr) of each command line, BATCH at a time; the code None for
    one still running after DEADLINE_S (then stopped)."""
    results: list[tuple[int | None, str, str]] = []
    for start in range(0, len(argvs), BATCH):
        procs = [subprocess.Popen(argv, env=env, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True)
                 for argv in argvs[start:start + BATCH]]
        for proc in procs:
            try:
                out, err = proc.communicate(timeout=DEADLINE_S)
                results.append((proc.returncode, out, err))
            except subprocess.TimeoutExpired:
                stop_process(proc)
                results.append((None, '', ''))
    return results


def declared_parameters(name: str) -> list[str]:
    """The names of the parameters a node declares, from its schema or options."""
    from crane_sim.model import schema
    if name == 'dynamics':
        from crane_sim.nodes.dynamics import NODE_PARAMETERS
        return [p.name for p in schema.DYNAMICS + NODE_PARAMETERS]
    if name == 'recorder':
        from crane_sim.nodes.recorder import RecorderOptions
        return list(RecorderOptions.__dataclass_fields__)
    if name == 'replay':
        from crane_sim.nodes.replay import ReplayOptions
        return list(ReplayOptions.__dataclass_fields__)
    table = {'control_profiles': schema.CONTROL_PROFILES,
             'trajectory_controller': schema.TRAJECTORY_CONTROLLER,
             'antisway_controller': schema.ANTISWAY_CONTROLLER}[name]
    return [p.name for p in table]


def test_every_executable_prints_its_usage_ros2_run_form_and_parameters(
        ros_env: dict[str, str]) -> None:
    """Each node, as `python -m crane_sim.nodes.NAME --help` and as its installed entry point
    (the console script of setup.py, importing this tree through PYTHONPATH), prints the usage
    line, the `ros2 run crane_sim NAME` form and every parameter it declares, and exits 0;
    crane-sim (both ways) prints its usage, its commands and its ros2 run form."""
    env = dict(ros_env, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    runs = []
    for name in NODES:
        for argv in ([sys.executable, '-m', f'crane_sim.nodes.{name}', '--help'],
                     [str(VENV_BIN / name), '-h']):
            wanted = [f'usage: python -m crane_sim.nodes.{name} [-h] [--ros-args',
                      f'or: ros2 run crane_sim {name} ...'] + [
                f'  {p} (' for p in declared_parameters(name)]
            runs.append((argv, wanted))
    for argv in ([sys.executable, '-m', 'crane_sim.cli', '--help'],
                 [str(VENV_BIN / 'crane-sim'), '--help']):
        runs.append((argv, ['usage: crane-sim [-h]', 'simulate', 'trajectory',
                            'ros2 run crane_sim crane-sim']))
    failures = []
    for argv, wanted, (code, out, err) in zip(
            [r[0] for r in runs], [r[1] for r in runs], run_batched([r[0] for r in runs], env)):
        if code is None:
            failures.append(f'{argv}: still running after {DEADLINE_S:g} s')
            continue
        missing = [w for w in wanted if w not in out]
        if code != 0 or missing or not out.startswith('usage:'):
            failures.append(f'{argv}: exit {code}, missing {missing}, '
                            f'out {out[:200]!r}, err {err[-300:]!r}')
    assert not failures, '\n'.join(failures)


def test_every_executable_answers_help_and_refuses_plain_arguments(
        ros_env: dict[str, str]) -> None:
    """--help and -h print the usage with the parameters and exit 0 at once (no node starts:
    a crane would otherwise run until killed); an argument outside --ros-args is refused with
    exit 2 and one line naming it."""
    module = [sys.executable, '-m']
    runs = []
    for name in NODES:
        first = {'dynamics': 'max_accel.slew_rad_per_s2', 'control_profiles': 'ramp_time_s',
                 'recorder': 'topics', 'replay': 'start_offset_s',
                 'trajectory_controller': 'state_timeout',
                 'antisway_controller': 'controller'}[name]
        for flag in ('--help', '-h'):
            runs.append((module + [f'crane_sim.nodes.{name}', flag], 0, first))
        runs.append((module + [f'crane_sim.nodes.{name}', 'foo', '--ros-args', '-p', 'x:=1'], 2,
                     "unknown argument 'foo'"))
    runs.append((node('dynamics', '-p', 'rate_hz:=50.0', '--', 'bar'), 2,
                 "unknown argument 'bar'"))
    runs.append((cli('--help'), 0, 'simulate'))
    failures = []
    for (argv, code, text), (got, out, err) in zip(runs, run_batched([r[0] for r in runs],
                                                                     ros_env)):
        if got is None:
            failures.append(f'{argv[2:]}: still running after {DEADLINE_S:g} s')
            continue
        shown = out if code == 0 else err
        if got != code or text not in shown or (
                code == 0 and not out.startswith('usage:')) or (
                code == 2 and len(error_lines(err)) != 1):
            failures.append(f'{argv[2:]}: exit {got}, out {out[:300]!r}, '
                            f'err {err[-300:]!r}')
    assert not failures, '\n'.join(failures)


def test_ctrl_c_stops_a_long_offline_run_within_a_second(tmp_path: Path,
                                                         ros_env: dict[str, str]) -> None:
    """20,000 s of the paper's crane (a million output steps, about 10 s of integration):
    SIGINT once it reports progress; it must be gone within 1 s, with one line and status
    130, and leave no bag."""
    proc = subprocess.Popen(cli('simulate', str(PAPER), '-o', str(tmp_path / 'out'),
                                '--duration', '20000'),
                            env=ros_env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    try:
        assert proc.stderr is not None
        line = proc.stderr.readline()   # the first progress report, after 1 s of running
        assert line.startswith('simulate:'), line
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        proc.wait(DEADLINE_S)
        took = time.monotonic() - sent
        rest = proc.stderr.read()
    finally:
        if proc.poll() is None:
            stop_process(proc)
    assert proc.returncode == 130 and rest.strip() == 'crane-sim: interrupted', rest
    assert took < 1.0, f'{took:.2f} s'
    assert not (tmp_path / 'out' / 'bag').exists()


@pytest.mark.parametrize('extra', [['-p', 'repeat:=true', '-p', 'return_to_start:=true']])
def test_the_paper_cycle_repeats_with_its_return_leg(extra: list[str], tmp_path: Path,
                                                     ros_env: dict[str, str]) -> None:
    """control_profiles accepts the paper cycle with repeat and return_to_start and waits for
    the clock (the log says the cycle was checked against the crane)."""
    log = (tmp_path / 'control.err').open('w+')
    proc = subprocess.Popen(node('control_profiles', '--params-file', str(PAPER), *extra),
                            env=ros_env, stdout=log, stderr=log, text=True)
    try:
        deadline = time.monotonic() + DEADLINE_S
        text = ''
        while 'waiting for the clock' not in text and time.monotonic() < deadline:
            assert proc.poll() is None, text
            time.sleep(0.1)
            log.seek(0)
            text = log.read()
    finally:
        stop_process(proc)
    assert 'return leg 10 s' in text and 'checked against the crane limits' in text, text
