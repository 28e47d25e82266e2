"""Offline runs driven by a rate table (crane-sim simulate --commands [--hold])."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import CONFIG, REPO

from crane_sim.errors import ModelError, ParameterError
from crane_sim.model.commanded import (
    COMMAND_COLUMNS,
    read_commands,
    simulate_commands,
    write_commands,
)
from crane_sim.model.profiles import actuator_state
from crane_sim.model.scenario import load_scenario
from crane_sim.model.schema import max_accels
from crane_sim.model.system import simulate

FIXED = {'integrator.method': 'fixed_step'}


def _table(n: int = 300) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) * 0.02
    return t, np.column_stack([0.2 * np.sin(t), 0.03 * np.sin(2 * t), 0.05 * np.cos(t),
                               0.05 * np.sin(3 * t)])


def test_csv_round_trip(tmp_path: Path) -> None:
    t, rates = _table()
    t_ns, back = read_commands(write_commands(tmp_path / 'c.csv', t, rates))
    assert np.array_equal(back, rates) and np.array_equal(t_ns, np.arange(300) * 20_000_000)


@pytest.mark.parametrize(('text', 'said'), [
    ('t_s,slew\n0,0\n', 'header'),
    (','.join(COMMAND_COLUMNS) + '\n0,0,0,0,nan\n', "row 2, winch_m_per_s = 'nan'"),
    (','.join(COMMAND_COLUMNS) + '\n0,0,0,0\n', 'row 2, winch_m_per_s = None'),
    (','.join(COMMAND_COLUMNS) + '\n0.1,0,0,0,0\n', 'allowed: from 0 s, strictly increasing'),
    (','.join(COMMAND_COLUMNS) + '\n0,0,0,0,0\n0,0,0,0,0\n', 'strictly increasing'),
])
def test_bad_tables_are_refused(tmp_path: Path, text: str, said: str) -> None:
    path = tmp_path / 'c.csv'
    path.write_text(text)
    with pytest.raises(ParameterError, match='.*'.join(map(_escape, said.split('.*')))):
        read_commands(path)


def _escape(text: str) -> str:
    import re
    return re.escape(text)


def test_ramped_samples_of_the_cycle_are_the_cycle() -> None:
    """The duty cycle's velocities sampled every 20 ms and ramped between samples are the
    cycle itself (its ramps start and end on the grid): the same hook as crane-sim simulate
    --method fixed_step, to 1e-9 m (two formulations of one motion)."""
    scenario = load_scenario([CONFIG / 'paper_cycle.yaml'], overrides=FIXED)
    t = np.arange(1001) * 0.02
    rates = np.array([actuator_state(scenario.cycle, scenario.dynamics.q0, s)[1] for s in t])
    t_ns = np.arange(1001, dtype=np.int64) * 20_000_000
    run = simulate_commands(scenario.dynamics, t_ns, rates, hold=False, duration_s=20.0)
    ref = simulate(scenario.dynamics, scenario.cycle, duration_s=20.0, method='fixed_step')
    assert np.abs(run.vector('hook') - ref.vector('hook')).max() < 1e-9


def test_held_rates_move_the_actuators_by_their_sums() -> None:
    """Held rates: each actuator's position is q0 plus the sum of rate times step (exact, to
    rounding), and its rate output the row's rate."""
    scenario = load_scenario([CONFIG / 'paper_cycle.yaml'], overrides=FIXED)
    _, rates = _table()
    t_ns = np.arange(300, dtype=np.int64) * 20_000_000
    run = simulate_commands(scenario.dynamics, t_ns, rates, hold=True)
    q = np.column_stack([run[name] for name in ('slew', 'luff_cylinder', 'telescope', 'winch')])
    expected = np.array(scenario.dynamics.q0) + np.vstack([np.zeros(4),
                                                           np.cumsum(rates * 0.02, axis=0)])
    assert np.abs(q - expected).max() < 1e-13
    assert np.array_equal(run['slew_rate'][:-1], rates[:, 0])


def test_a_table_past_a_limit_is_refused() -> None:
    scenario = load_scenario([CONFIG / 'paper_cycle.yaml'], overrides=FIXED)
    rates = np.array([[0.0, 0.0, 0.4, 0.0]])
    with pytest.raises(ModelError, match='telescope commanded past its limit 3.2 m'):
        simulate_commands(scenario.dynamics, np.array([0], dtype=np.int64), rates, hold=True,
                          duration_s=5.0)


def test_cli(tmp_path: Path) -> None:
    """crane-sim simulate --commands --hold writes the run (within the drives' max_accel.*); a
    rate beyond max_rate.* is refused with exit status 2 and the actuator, the row and the limit
    named."""
    t, rates = _table(100)
    table = write_commands(tmp_path / 'c.csv', t, rates)
    out = tmp_path / 'run'
    cli = [sys.executable, '-m', 'crane_sim.cli', 'simulate', str(CONFIG / 'paper_cycle.yaml')]
    done = subprocess.run(cli + ['--commands', str(table), '--hold', '--csv', '--output',
                                 str(out)], cwd=REPO, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    csv = np.genfromtxt(out / 'trajectory.csv', delimiter=',', names=True)
    scenario = load_scenario([CONFIG / 'paper_cycle.yaml'])
    ref = simulate_commands(scenario.dynamics, np.arange(100, dtype=np.int64) * 20_000_000,
                            rates, hold=True, max_accel=np.array(
                                [value for _, value in max_accels(scenario.parameters)]))
    assert np.abs(csv['hook_x'] - ref['hook_x']).max() < 1e-10   # the CSV's 12 digits
    rates[40, 0] = 0.7
    write_commands(table, t, rates)
    bad = subprocess.run(cli + ['--commands', str(table), '--output', str(out)], cwd=REPO,
                         capture_output=True, text=True)
    assert bad.returncode == 2
    assert 'slew rate 0.7 rad/s at row 40: allowed: |rate| <= max_rate.slew_rad_per_s = 0.5' \
        in bad.stderr
