"""The crane FMU in fmpy, a master nobody here wrote: validation, the paper's cycle, two
instances side by side, inputs from a CSV, roll-back, reset and the errors.

fmpy loads the FMU into the process that drives it; that process is a child
(fmpy_checks.py), so a crash of the FMU fails these tests rather than pytest. This process
compares what the child recorded with the offline runs.
"""
from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from conftest import CONFIG, REPO

from crane_sim.control.loop import closed_loop, controller_settings
from crane_sim.fmu.variables import variables
from crane_sim.model.commanded import simulate_commands, write_commands
from crane_sim.model.scenario import load_scenario
from crane_sim.model.schema import max_accels
from crane_sim.model.system import simulate

FIXED = {'integrator.method': 'fixed_step'}
DEMO = CONFIG / 'benchmarks' / 'antisway_demo.yaml'


@pytest.fixture(scope='module')
def fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('fmu') / 'crane.fmu'
    subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'fmu', str(CONFIG / 'paper_cycle.yaml'),
                    '--output', str(out)], check=True, cwd=REPO, timeout=300)
    return out


@pytest.fixture(scope='module')
def checks(fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    demo = tmp_path_factory.mktemp('fmu') / 'demo.fmu'
    subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'fmu', str(DEMO), '--output',
                    str(demo)], check=True, cwd=REPO, timeout=300)
    folder = tmp_path_factory.mktemp('fmpy')
    t = np.arange(400) * 0.02
    rates = np.column_stack([0.2 * np.sin(2 * np.pi * t / 10), 0.03 * np.sin(2 * np.pi * t / 5),
                             0.05 * np.sin(2 * np.pi * t / 4), 0.05 * np.sin(2 * np.pi * t / 3)])
    commands = write_commands(folder / 'commands.csv', t, rates)
    child = subprocess.run([sys.executable, str(Path(__file__).with_name('fmpy_checks.py')),
                            str(fmu), str(commands), str(folder), str(demo)], cwd=REPO,
                           timeout=600, capture_output=True, text=True)
    # The child's exit status 0: no crash while running, nor when the process ends (pythonfmu
    # 0.7 crashed at exit until build.script_text kept its namespace alive).
    assert child.returncode == 0, child.stdout[-2000:] + child.stderr[-4000:]
    results = json.loads((folder / 'results.json').read_text())
    with np.load(folder / 'runs.npz') as runs:
        results.update({key: runs[key] for key in runs.files})
    results['commands'] = commands
    return results


def test_model_description(fmu: Path) -> None:
    """Units on every Real that has one, each defined; outputs are InitialUnknowns; state
    can be got and set; every schema parameter of the crane is there with its start value."""
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read('modelDescription.xml'))
        assert 'resources/params_1_paper_cycle.yaml' in z.namelist()
    assert root.find('CoSimulation').get('canGetAndSetFMUstate') == 'true'
    defined = {u.get('name') for u in root.iter('Unit')}
    by_name = {v.get('name'): v for v in root.iter('ScalarVariable')}
    assert [v.name for v in variables(False)] == list(by_name)
    for v in variables(False):
        real = by_name[v.name].find('Real')
        if real is not None and v.unit:
            assert real.get('unit') == v.unit and v.unit in defined
    outputs = [u.get('index') for u in root.find('ModelStructure/Outputs')]
    initial = [u.get('index') for u in root.find('ModelStructure/InitialUnknowns')]
    assert outputs == initial and len(outputs) == sum(v.causality == 'output'
                                                      for v in variables(False))
    assert by_name['load.mass_kg'].find('Real').get('start') == '50'
    assert by_name['crane.winch_limits_m[2]'].find('Real').get('start') == '3'
    assert by_name['commander'].find('String').get('start') == 'duty_cycle'
    assert by_name['max_rate.slew_rad_per_s'].get('variability') == 'tunable'
    assert by_name['load.mass_kg'].get('variability') == 'fixed'


def test_fmpy_validates_it(checks: dict[str, Any]) -> None:
    assert checks['validation'] == []


def test_paper_cycle_in_fmpy_is_the_offline_run(checks: dict[str, Any]) -> None:
    """simulate_fmu at 20 ms steps, commander duty_cycle: the hook of crane-sim simulate
    --method fixed_step within 1e-6 m (measured: 0, the same arithmetic)."""
    scenario = load_scenario([CONFIG / 'paper_cycle.yaml'])
    ref = simulate(scenario.dynamics, scenario.cycle, method='fixed_step')
    assert np.allclose(checks['cycle_t'], ref.t, rtol=0, atol=1e-9)
    assert np.abs(checks['cycle_hook'] - ref.vector('hook')).max() < 1e-6


def test_feedback_commander_in_fmpy_is_the_offline_closed_loop(checks: dict[str, Any]) -> None:
    """simulate_fmu of the demo's FMU at 20 ms steps, commander feedback: the hook of crane-sim
    simulate --commander feedback (closed_loop, fixed-step) within 1e-9 m (the same
    measurements, commands and RK4 substeps: rounding only)."""
    files = [DEMO]
    scenario = load_scenario(files, overrides=FIXED)
    ref = closed_loop(scenario, controller_settings(files), name='feedback', duration_s=10.0)
    assert np.allclose(checks['feedback_t'], ref.t, rtol=0, atol=1e-9)
    assert np.abs(checks['feedback_hook'] - ref.vector('hook')).max() < 1e-9


def test_inputs_from_a_csv_are_the_offline_held_run(checks: dict[str, Any]) -> None:
    """fmpy sets each CSV row at its communication point; the FMU holds it over the step.
    The rates start from rest and change by less than max_accel.* allows a step, so the rates
    it received (its rate outputs after each step) are the CSV's (to fmpy's interpolation at
    float times, 1e-15), and the hook is the offline run of the rates it received, held
    within the same limits (crane-sim simulate --commands --hold), to 1e-9 m."""
    received = checks['inputs_received'][1:]
    t_ns = np.round(checks['inputs_t'][:-1] * 1e9).astype(np.int64)
    csv_rates = np.loadtxt(checks['commands'], delimiter=',', skiprows=1)[:, 1:]
    assert len(csv_rates) == 400 and len(received) == 400
    assert np.abs(received - csv_rates).max() < 1e-15
    scenario = load_scenario([CONFIG / 'paper_cycle.yaml'], overrides=FIXED)
    ref = simulate_commands(scenario.dynamics, t_ns, received, hold=True,
                            duration_s=float(checks['inputs_t'][-1]),
                            max_accel=np.array([a for _, a in max_accels(scenario.parameters)]))
    assert np.abs(checks['inputs_hook'] - ref.vector('hook')).max() < 1e-9


def test_held_run_takes_the_steps_the_fmu_took(checks: dict[str, Any], tmp_path: Path) -> None:
    """crane-sim simulate --commands FILE --hold, as a user runs it, on the CSV fmpy fed the
    FMU with a stop time one step after its last row: as many steps as the FMU's doSteps
    (400 rows, 400 steps: each row held over one 20 ms step, the last one too), said so on
    stdout, its trajectory.csv at the FMU's communication points."""
    out = tmp_path / 'held'
    child = subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'simulate',
                            str(CONFIG / 'paper_cycle.yaml'), '--commands',
                            str(checks['commands']), '--hold', '--csv', '--output', str(out),
                            '-p', 'integrator.method:=fixed_step'],
                           cwd=REPO, capture_output=True, text=True, timeout=300)
    assert child.returncode == 0, child.stderr[-2000:]
    fmu_steps = len(checks['inputs_t']) - 1
    assert fmu_steps == 400
    assert f'({fmu_steps} steps, ' in child.stdout
    header = (out / 'trajectory.csv').read_text().splitlines()[0].split(',')
    table = np.loadtxt(out / 'trajectory.csv', delimiter=',', skiprows=1)
    assert np.allclose(table[:, 0], checks['inputs_t'], rtol=0, atol=1e-9)
    hook = table[:, [header.index(f'hook_{c}') for c in 'xyz']]
    # The CSV prints 10 significant digits: the FMU's hook to that (the files' rates are
    # within max_accel, so the FMU received them as written).
    assert np.abs(hook - checks['inputs_hook']).max() < 1e-8


def test_two_instances_each_their_own_run(checks: dict[str, Any]) -> None:
    """Two instances in one process (pythonfmu's known failure is the second instantiation),
    stepped in turn with different loads: each gives its own offline run, to 1e-6 m."""
    for columns, overrides in ((slice(0, 3), {'load.mass_kg': 80.0}),
                               (slice(3, 6), {'rope.stiffness_n_per_m': 5.0e4})):
        scenario = load_scenario([CONFIG / 'paper_cycle.yaml'], overrides=FIXED | overrides)
        ref = simulate(scenario.dynamics, scenario.cycle, duration_s=10.0, method='fixed_step')
        assert np.abs(checks['pair_hook'][:, columns] - ref.vector('hook')[1:]).max() < 1e-6
    assert np.abs(checks['pair_hook'][:, :3] - checks['pair_hook'][:, 3:]).max() > 1e-4


def test_rollback_and_reset(checks: dict[str, Any]) -> None:
    """fmi2GetFMUstate, 50 steps, fmi2SetFMUstate, the same 50 steps: the same hook, bit for
    bit; fmi2Reset: back to the initial hook."""
    assert np.array_equal(checks['rollback_first'], checks['rollback_second'])
    assert checks['reset_hook'] == checks['initial_hook']


@pytest.mark.parametrize(('case', 'status', 'said'), [
    ('parameter', 4, 'parameter load.mass_kg = -5.0 kg: out of range; allowed: a number in '
     '(0, 1e+06]'),
    ('nan_input', 2, 'input command.slew_rad_per_s = nan rad/s: allowed: a finite rate'),
    ('rate_beyond', 2, 'input command.slew_rad_per_s = 0.9 rad/s: beyond the actuator'),
    ('zero_step', 2, 'communication step size = 0.0 s: allowed: > 0 s'),
    ('negative_step', 2, 'communication step size = -0.02 s: allowed: > 0 s'),
])
def test_errors_give_a_status_and_a_message(checks: dict[str, Any], case: str, status: int,
                                            said: str) -> None:
    """A parameter out of range is a raised error: fmi2Fatal (pythonfmu); a refused step is
    fmi2Discard, and so is every step after it. Each logs what it refused; the master's
    process went on (the child ran every case and exited 0)."""
    found = checks['errors'][case]
    assert found['status'] == status
    assert any(said in message for message in found['log']), found['log']
    if 'after' in found:
        assert found['after'] == 2
        assert any('an earlier step was refused' in m for m in found['after_log'])
