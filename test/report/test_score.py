"""Controller scores (crane_sim.report.score) on runs whose answers are known, and through
crane-sim score on an offline bag."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from crane_sim.cli import main
from crane_sim.model import kernels as kn
from crane_sim.model.params import DutyCycle, DynamicsParams
from crane_sim.model.system import Trajectory
from crane_sim.report.score import score_run, slowest_period

REPO = Path(__file__).resolve().parents[2]
PARAMS = DynamicsParams.from_parameters({'load.model': 'particle'})
REFERENCE = DutyCycle.from_parameters({
    'cycle_duration_s': 30.0, 'slew.start_s': [0.0], 'slew.stop_s': [10.0],
    'slew.peak_velocity': [0.2]})


def run_of(t: np.ndarray, slew: np.ndarray, slew_rate: np.ndarray,
           angle: np.ndarray) -> Trajectory:
    """A run of the given slew and rope angle; the other actuators at their start."""
    table = np.zeros((len(t), kn.N_OUT))
    col = {n: i for i, n in enumerate(kn.OUTPUT_COLUMNS)}
    table[:, col['luff_cylinder']] = PARAMS.q0[1]
    table[:, col['telescope']] = PARAMS.q0[2]
    table[:, col['winch']] = PARAMS.q0[3]
    table[:, col['slew']], table[:, col['slew_rate']] = slew, slew_rate
    table[:, col['slew_accel']] = np.gradient(slew_rate, t)
    table[:, col['rope_angle']] = angle
    return Trajectory(np.round(t * 1e9).astype(np.int64), table)


def test_a_run_that_does_nothing_asked_nothing_scores_zero():
    t = np.arange(0, 1501) * 0.02
    still = DutyCycle.from_parameters({'cycle_duration_s': 30.0, 'slew.start_s': [0.0],
                                       'slew.stop_s': [10.0], 'slew.peak_velocity': [0.0]})
    zero = np.zeros_like(t)
    (w,) = score_run(run_of(t, zero, zero, zero), PARAMS, still)
    assert (w.peak_sway_deg, w.residual_sway_deg, w.settle_time_s, w.penalty_s) == (0, 0, 0, 0)
    assert w.arrival_s == 10.0 and w.move_time_s == 10.0
    assert w.final_error == [0.0] * 4 and w.effort_accel_integral == [0.0] * 4
    assert w.peak_rate == [0.0] * 4 and w.limits_reached == []


@pytest.mark.parametrize('amplitude_deg', [0.5, 3.0])
def test_a_free_pendulum_after_the_move_leaves_its_amplitude(amplitude_deg):
    # The reference's slew carried out exactly, then a free swing A |sin(w (t - 10))|: the
    # residual is A (the envelope's refined peaks: within 1e-4 of A at 50 Hz), settled at once
    # below 1 deg, never above.
    t = np.arange(0, 1501) * 0.02
    from crane_sim.model.profiles import actuator_state
    q = np.array([actuator_state(REFERENCE, PARAMS.q0, x) for x in t], dtype=object)
    slew = np.array([s[0][0] for s in q])
    rate = np.array([s[1][0] for s in q])
    period = slowest_period(PARAMS, PARAMS.q0[3])
    swing = np.where(t >= 10.0, amplitude_deg * np.abs(np.sin(2 * math.pi / period
                                                              * (t - 10.0))), 0.0)
    (w,) = score_run(run_of(t, slew, rate, np.radians(swing)), PARAMS, REFERENCE)
    assert w.arrival_s == pytest.approx(10.0)
    assert w.residual_sway_deg == pytest.approx(amplitude_deg, rel=1e-4)
    assert w.peak_sway_deg == pytest.approx(amplitude_deg, rel=1e-3)
    assert abs(w.final_error[0]) < 1e-12
    # Two ramps of 0.2 rad/s each (np.gradient smears the corners by a sample: 1 %).
    assert w.effort_accel_integral[0] == pytest.approx(0.4, rel=0.02)
    if amplitude_deg < 1.0:
        assert (w.settle_time_s, w.penalty_s) == (0.0, pytest.approx(0.0))
    else:
        assert w.settle_time_s is None and w.penalty_s is None


def test_crane_sim_score_of_an_offline_bag(tmp_path, capsys):
    out = tmp_path / 'run'
    params = REPO / 'config' / 'benchmarks' / 'gust_at_rest.yaml'
    assert main(['simulate', str(params), '--output', str(out), '-p', 'load.model:=particle',
                 '--duration', '20']) == 0
    assert main(['score', str(out), '--json', str(tmp_path / 's.json')]) == 0
    (entry,) = json.loads((tmp_path / 's.json').read_text())
    (gust,) = entry['windows']
    assert gust['kind'] == 'disturbance' and (gust['start_s'], gust['stop_s']) == (5.0, 9.0)
    assert 1.0 < gust['peak_sway_deg'] < 3.0
    assert 'gust #1' in capsys.readouterr().out


def _exact_slew(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from crane_sim.model.profiles import actuator_state
    q = [actuator_state(REFERENCE, PARAMS.q0, x) for x in t]
    return np.array([s[0][0] for s in q]), np.array([s[1][0] for s in q])


def test_the_residual_splits_into_its_radial_and_tangential_parts():
    # A swing of amplitude A in a plane at 53.13 deg from the radial: radial 0.6 A, tangential
    # 0.8 A (the envelope within 1e-4 of the amplitude, as above).
    t = np.arange(0, 1501) * 0.02
    slew, rate = _exact_slew(t)
    period = slowest_period(PARAMS, PARAMS.q0[3])
    swing = np.where(t >= 10.0, np.radians(0.5) * np.sin(2 * math.pi / period * (t - 10.0)),
                     0.0)
    run = run_of(t, slew, rate, np.abs(swing))
    col = {n: i for i, n in enumerate(kn.OUTPUT_COLUMNS)}
    run.table[:, col['sway_radial']] = 0.6 * swing
    run.table[:, col['sway_tangential']] = 0.8 * swing
    (w,) = score_run(run, PARAMS, REFERENCE)
    assert w.residual_sway_deg == pytest.approx(0.5, rel=1e-4)
    assert w.residual_radial_deg == pytest.approx(0.3, rel=1e-4)
    assert w.residual_tangential_deg == pytest.approx(0.4, rel=1e-4)


@pytest.mark.parametrize('last_deg, said, not_said', [
    (0.041, 'sway below 1 deg at the end of the window (0.041 deg), but only for the last '
            '0.50 s', 'still above'),
    (3.0, 'sway still above 1 deg at the end of the window (3.000 deg)', 'only for the last'),
])
def test_the_settle_note_says_what_is_true(last_deg, said, not_said):
    # 3 deg of sway until 10.5 s, then last_deg to the run's end at 11 s: shorter than a sway
    # period (2.46 s) below 1 deg, so the settle time is not measured either way.
    t = np.arange(0, 551) * 0.02
    slew, rate = _exact_slew(t)
    angle = np.radians(np.where(t < 10.5, 3.0, last_deg))
    (w,) = score_run(run_of(t, slew, rate, angle), PARAMS, REFERENCE)
    assert w.settle_time_s is None
    text = ' '.join(w.notes)
    assert said in text and not_said not in text, text


def test_crane_sim_score_side_by_side_with_the_raw_run(tmp_path, capsys):
    params = REPO / 'config' / 'benchmarks' / 'rope_mistuned.yaml'
    over = ('-p', 'load.model:=particle', '-s', 'tuning_rope_length_factor:=1.0')
    for name, extra in (('raw', ()), ('zvd', ('--shaper', 'zvd'))):
        assert main(['simulate', str(params), '--output', str(tmp_path / name), *over,
                     *extra]) == 0
    capsys.readouterr()
    assert main(['score', str(tmp_path / 'zvd'), str(tmp_path / 'raw'), '--raw',
                 str(tmp_path / 'raw')]) == 0
    out = capsys.readouterr().out
    assert "share: of the raw run's residual" in out and 'arrive' in out
    assert 'effort slew' in out and 'peak slew' in out
    # The raw run against itself is 100 %; ZVD leaves 2.5 % of it on the particle
    # (docs/control.md's table: 0.234 of 9.191 deg).
    side = out[out.index('side by side'):]
    row = next(line for line in side.splitlines() if line.startswith('slew #1'))
    assert '0.234 (2.5 %)' in row and '9.191 (100.0 %)' in row, side
