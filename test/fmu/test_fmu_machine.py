"""Generated FMI 2.0 call sequences (fmi_machine.py) against the crane FMU, its master in a
child process: every call answers the status FMI 2.0's state machine allows, the reason is in
last_error, reset and states give bits a fresh instance gives, and the master's process never
dies, at exit neither. A short run here (bounded examples); benchmarks/fuzz_fmu.py runs more.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from conftest import CONFIG, REPO
from fmi_machine import COUNTS, WORKER, make_machine
from hypothesis import HealthCheck, settings
from hypothesis.stateful import run_state_machine_as_test

EXAMPLES = 12
STEPS = 25
"""12 sequences of up to 25 rules (about 40 FMI calls each with the last_error reads): some
30 s on a loaded 2-core machine, most of it the child's first instantiation."""


@pytest.fixture(scope='module')
def fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('fmu') / 'crane.fmu'
    subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'fmu', str(CONFIG / 'paper_cycle.yaml'),
                    '--output', str(out)], check=True, cwd=REPO, timeout=300)
    return out


def test_generated_sequences_answer_as_fmi_allows(fmu: Path) -> None:
    COUNTS.clear()
    machine = make_machine(fmu)
    run_state_machine_as_test(machine, settings=settings(
        max_examples=EXAMPLES, stateful_step_count=STEPS, deadline=None, derandomize=True,
        database=None, suppress_health_check=list(HealthCheck)))
    worker = WORKER.pop('w')
    assert worker.close() == 0, worker.proc.stderr.read()[-2000:]
    assert COUNTS['crash'] == COUNTS['hang'] == COUNTS['silent'] == 0, COUNTS
    assert sum(COUNTS.values()) >= EXAMPLES
    assert COUNTS['clear error'] > 0, COUNTS


def sequence(*args: str) -> dict[str, Any]:
    """fmi_sequences.py run in a child: its exit status must be 0 (no crash, at exit either);
    what it printed."""
    child = subprocess.run([sys.executable, str(Path(__file__).with_name('fmi_sequences.py')),
                            *args], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert child.returncode == 0, (child.returncode, child.stderr[-3000:])
    return json.loads(child.stdout.strip().splitlines()[-1])


def test_issue_27_sequence_never_crashes(fmu: Path) -> None:
    """Logging on, get/set/serialize a state, fatal parameter errors on two more instances,
    terminate and free all: exit 139 in 5 of 9 runs before (pythonfmu dropped the instance at
    each Python error); now 5 of 5 exit 0, each refusal's reason in last_error."""
    for _ in range(5):
        found = sequence('issue27', str(fmu))
        assert found['serialized_bytes'] > 100
        for name in 'bc':
            assert found[f'{name}_set'] == 4
            assert found[f'{name}_last_error'] == ('parameter load.mass_kg = -5.0 kg: out of '
                                                   'range; allowed: a number in (0, 1e+06]')
        assert found['terminate'] == [0, 4, 4]


def test_serialized_state_survives_a_new_process(fmu: Path, tmp_path: Path) -> None:
    """50 steps, the state serialized to a file, 25 more steps; another process reads the file
    into a new instance: the same 25 steps, to the bit. A damaged byte is refused at
    fmi2SetFMUstate with the reason."""
    file = tmp_path / 'state.bin'
    saved = sequence('save', str(fmu), str(file))
    loaded = sequence('load', str(fmu), str(file))
    assert file.read_bytes().startswith(b'crane_sim FMU state v1\n')
    assert loaded['rows'] == saved['rows'] and len(saved['rows']) == 25
    assert loaded['damaged_set'] == 4
    assert 'not a serialized crane_sim FMU state (wrong header or SHA-256)' in (
        loaded['damaged_reason'])


def test_simulate_fmu_stops_at_a_refused_step_and_how_to_see_it(fmu: Path) -> None:
    """fmpy's simulate_fmu ends without an exception at a refused step (a NaN input from
    0.2 s over a 1 s run): the result's last time says so, and last_error of an instance the
    master passed in says why (docs/fmu.md)."""
    found = sequence('refused', str(fmu))
    assert found['rows'] == found['mine_rows'] == 12
    assert found['last_t'] == pytest.approx(0.2, abs=1e-12)
    assert found['last_error'] == ('mine: fmi2DoStep at t = 0.2 s refused: input '
                                   'command.slew_rad_per_s = nan rad/s: allowed: a finite rate')


def test_inputs_commander_does_not_check_the_unused_duty_cycle(fmu: Path) -> None:
    """A 2.5 m rope with commander inputs initializes (the duty cycle it does not follow would
    drive the winch past 3 m); with commander duty_cycle it is refused with that reason."""
    found = sequence('inputs', str(fmu))
    assert found['inputs'] == 0 and found['inputs_last_error'] == ''
    assert found['winch'] == 2.5
    assert found['duty_cycle'] == 4
    assert 'the duty cycle drives winch past its limit 3 m' in found['duty_cycle_last_error']


def test_the_fmu_answers_discard_at_the_tipping_step(tmp_path: Path) -> None:
    """The FMU of config/scenarios/heavy_lift_over_side.yaml in fmpy at 20 ms: fmi2Discard at
    the step to 27.60 s (the 1380th, as crane-sim simulate tips), last_error the tipping line,
    the outputs the tipping step's (its margin below zero, the hook simulate's last row to the
    bit); the next step refused too."""
    import numpy as np

    from crane_sim.errors import TippingError
    from crane_sim.model.scenario import load_scenario
    from crane_sim.model.system import simulate
    heavy = CONFIG / 'scenarios' / 'heavy_lift_over_side.yaml'
    fmu = tmp_path / 'heavy.fmu'
    subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'fmu', str(heavy), '--output',
                    str(fmu)], check=True, cwd=REPO, timeout=300, capture_output=True)
    found = sequence('tipping', str(fmu))
    scenario = load_scenario([heavy], overrides={'integrator.method': 'fixed_step'})
    with pytest.raises(TippingError) as tipped:
        simulate(scenario.dynamics, scenario.cycle)
    ref = tipped.value.trajectory
    assert found['status'] == 2 and found['steps'] == 1380 == len(ref.t_ns) - 1
    said = found['last_error']
    assert said.startswith('heavy: fmi2DoStep at t = 27.58') and f'refused: {tipped.value}' in said
    assert found['margin'] < 0.0
    hook = [float.fromhex(x) for x in found['hook']]
    assert np.array_equal(hook, ref.vector('hook')[-1])
    assert found['after'] == 2
