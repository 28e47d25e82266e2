"""crane_sim.model.drives and max_accel.*: a drive ramps at its largest acceleration; the shipped
duty cycles are within the limits, so they run unchanged; a cycle beyond them is refused."""
from __future__ import annotations

import numpy as np
import pytest
from conftest import CONFIG

from crane_sim.errors import ParameterError
from crane_sim.model.drives import limit_rates
from crane_sim.model.params import DutyCycle, DynamicsParams
from crane_sim.model.profiles import actuator_state, check_cycle_limits
from crane_sim.model.scenario import load_scenario
from crane_sim.model.schema import SHAPERS, max_accels, max_rates
from crane_sim.model.system import CraneSimulator

NS = 1_000_000_000
DEFAULT_ACCEL = np.array([value for _, value in max_accels({})])


def test_defaults_are_the_max_rates_reached_in_the_papers_ramp_time():
    """docs/model.md: each drive reaches its max_rate in 0.5 s."""
    assert [name for name, _ in max_accels({})] == [
        'max_accel.slew_rad_per_s2', 'max_accel.luff_cylinder_m_per_s2',
        'max_accel.telescope_m_per_s2', 'max_accel.winch_m_per_s2']
    rates = np.array([value for _, value in max_rates({})])
    assert DEFAULT_ACCEL == pytest.approx(rates / 0.5, rel=1e-15)


def test_within_the_limit_the_command_passes_as_it_is():
    previous = np.array([0.1, -0.02, 0.0, 0.05])
    commanded = previous + DEFAULT_ACCEL * 0.02 * np.array([1.0, -1.0, 0.5, 0.0])
    out = limit_rates(previous, commanded, 0.02, DEFAULT_ACCEL)
    assert out.tobytes() == commanded.tobytes()
    assert out is not commanded


def test_beyond_the_limit_the_rate_ramps_at_it_until_it_gets_there():
    """The issue's command: slew 0 to 0.27 rad/s in one 20 ms step (13.5 rad/s^2). At
    1 rad/s^2 the drive takes 0.27 s: 13 steps of 0.02 rad/s and a last of 0.01 rad/s."""
    step_s, target = 0.02, np.array([0.27, 0.0, -0.3, 0.0])
    rates, history = np.zeros(4), []
    for _ in range(20):
        rates = limit_rates(rates, target, step_s, DEFAULT_ACCEL)
        history.append(rates)
    slew = np.array([r[0] for r in history])
    assert np.diff(np.concatenate([[0.0], slew])).max() <= 1.0 * step_s * (1 + 1e-12)
    assert slew[:13] == pytest.approx(0.02 * np.arange(1, 14), abs=1e-15)
    assert np.all(slew[13:] == 0.27)
    telescope = np.array([r[2] for r in history])   # 1 m/s^2 down to -0.3 m/s: 15 steps
    assert telescope[:15] == pytest.approx(-0.02 * np.arange(1, 16), abs=1e-15)
    assert np.all(telescope[15:] == -0.3)


def test_the_stepper_ramps_as_the_drive_does_and_integrates_it_exactly():
    """CraneSimulator.step under a jump to 0.27 rad/s: the rate rises at 1 rad/s^2, so the
    slew angle is 0.5 a t^2 while it accelerates (constant acceleration, exact)."""
    params = DynamicsParams.from_parameters({'load.model': 'particle'})
    sim = CraneSimulator(params, max_accel=DEFAULT_ACCEL)
    reached = [sim.step(np.array([0.27, 0.0, 0.0, 0.0])) for _ in range(10)]
    assert [r[0] for r in reached] == pytest.approx(0.02 * np.arange(1, 11), abs=1e-15)
    t = 10 * params.step_ns / NS
    assert sim.q[0] - params.q0[0] == pytest.approx(0.5 * 1.0 * t * t, rel=1e-12)
    assert sim.rates[0] == pytest.approx(0.2, abs=1e-15)
    unlimited = CraneSimulator(params)   # no max_accel: the command is followed in one step
    assert unlimited.step(np.array([0.27, 0.0, 0.0, 0.0]))[0] == 0.27


def test_the_papers_cycle_steps_bit_for_bit_as_without_limits():
    """The paper's 50 s cycle through the stepper, with the default limits and without: the
    same states to the bit, since no command exceeds them."""
    scenario = load_scenario([CONFIG / 'paper_cycle.yaml'])
    params, cycle = scenario.dynamics, scenario.cycle
    limited, free = CraneSimulator(params, max_accel=DEFAULT_ACCEL), CraneSimulator(params)
    for k in range(1, round(cycle.duration_s * params.rate_hz) + 1):
        rates = actuator_state(cycle, params.q0, k * params.step_ns / NS)[1]
        assert limited.step(rates).tobytes() == np.asarray(rates, dtype=float).tobytes()
        free.step(rates)
    assert limited.y.tobytes() == free.y.tobytes()


@pytest.mark.parametrize('shaper', SHAPERS)
def test_the_antisway_demo_with_every_shaper_is_within_the_limits(shaper):
    """Every command the demo's (shaped) cycle sends on the 20 ms grid passes the limiter
    unchanged: its runs through ROS are those without limits, bit for bit."""
    scenario = load_scenario([CONFIG / 'antisway_demo.yaml'],
                             control_overrides={'shaper': shaper})
    params, cycle = scenario.dynamics, scenario.cycle
    step_s = params.step_ns / NS
    rates = np.zeros(4)
    for k in range(1, round(cycle.duration_s * params.rate_hz) + 1):
        commanded = np.asarray(actuator_state(cycle, params.q0, k * step_s)[1], dtype=float)
        assert limit_rates(rates, commanded, step_s, DEFAULT_ACCEL).tobytes() == \
            commanded.tobytes(), (shaper, k)
        rates = commanded


def test_a_cycle_beyond_the_limit_is_refused_up_front():
    params = DynamicsParams.from_parameters({})
    hard = DutyCycle.from_parameters({'ramp_time_s': 0.02, 'slew.start_s': [0.0],
                                      'slew.stop_s': [2.0], 'slew.peak_velocity': [0.27]})
    check_cycle_limits(params, hard, max_rates({}))   # within max_rate: the rate check passes
    with pytest.raises(ParameterError, match=(
            r'slew\.peak_velocity / ramp_time_s: .*accelerates slew at 13\.5 rad/s\^2 from '
            r't = 0\.000 s, harder than max_accel\.slew_rad_per_s2 = 1 rad/s\^2; allowed: '
            r'\|acceleration\| <= 1 rad/s\^2')):
        check_cycle_limits(params, hard, max_rates({}), max_accels({}))
    check_cycle_limits(params, hard, max_rates({}),
                       max_accels({'max_accel.slew_rad_per_s2': 13.5}))


def test_offline_runs_refuse_it_too(tmp_path):
    extra = tmp_path / 'hard.yaml'
    extra.write_text('/**/control_profiles:\n  ros__parameters:\n    ramp_time_s: 0.05\n')
    with pytest.raises(ParameterError, match=r'accelerates slew at 4 rad/s\^2 .*'
                                             r'max_accel\.slew_rad_per_s2 = 1 rad/s\^2'):
        load_scenario([CONFIG / 'paper_cycle.yaml', extra])
    load_scenario([CONFIG / 'paper_cycle.yaml', extra],
                  overrides={'max_accel.slew_rad_per_s2': 4.0,
                             'max_accel.luff_cylinder_m_per_s2': 0.8,
                             'max_accel.telescope_m_per_s2': 2.0,
                             'max_accel.winch_m_per_s2': 2.0})
