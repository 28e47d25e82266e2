"""Input shapers (crane_sim.model.shaping): impulses, residual vibration, sway frequencies, the
shaped duty cycle, and the parameters refused."""
from __future__ import annotations

import math

import numpy as np
import pytest
from model_helpers import CONFIG, L_STATIC, dynamics, zero_crossings
from scipy.integrate import solve_ivp

from crane_sim.errors import ParameterError
from crane_sim.model.enums import Coupling, HookDepth, InputShaper
from crane_sim.model.params import DutyCycle
from crane_sim.model.profiles import actuator_state, check_cycle_limits
from crane_sim.model.rotations import matrix_to_bryant
from crane_sim.model.scenario import load_scenario
from crane_sim.model.schema import ACTUATORS, SHAPERS, max_rates
from crane_sim.model.shaping import (
    commanded_cycle,
    design,
    ei,
    move_modes,
    shape_cycle,
    sway_modes,
    zv,
    zvd,
)
from crane_sim.model.system import bryant_matrix, simulate

DEMO = CONFIG / 'antisway_demo.yaml'
OMEGA = 2.5
"""Design frequency of the formula checks, rad/s."""

SLEW = {'slew.start_s': [0.0], 'slew.stop_s': [4.0], 'slew.peak_velocity': [0.2],
        'cycle_duration_s': 20.0}


@pytest.mark.parametrize('name', SHAPERS)
@pytest.mark.parametrize('omegas', [(2.5,), (2.3, 8.3), (1.8, 2.6)])
def test_impulses_are_positive_sum_to_one_and_start_at_zero(name, omegas):
    if name == 'zvd2' and len(omegas) < 2:
        return
    kind = InputShaper.from_text(name)
    for shaper in (design(kind, omegas, 0.05), design(kind, omegas, 0.05, 0.02)):
        assert math.isclose(sum(shaper.amplitudes), 1.0, abs_tol=1e-12)
        assert all(a > 0 for a in shaper.amplitudes)
        assert shaper.times_s[0] == 0.0
        assert list(shaper.times_s) == sorted(set(shaper.times_s))


@pytest.mark.parametrize('ratio', [0.8, 1.0, 1.2])
def test_zv_and_zvd_residual_vibration_formulas(ratio):
    # Undamped: V_ZV = |cos(pi r / 2)|, V_ZVD = cos^2(pi r / 2), r = w / w_d; both 0 at r = 1.
    w = ratio * OMEGA
    half = math.cos(math.pi * ratio / 2)
    assert zv(OMEGA).residual_vibration(w) == pytest.approx(abs(half), abs=1e-12)
    assert zvd(OMEGA).residual_vibration(w) == pytest.approx(half * half, abs=1e-12)
    if ratio == 1.0:
        assert zv(OMEGA).residual_vibration(w) < 1e-12
        assert zvd(OMEGA).residual_vibration(w) < 1e-12
    else:   # +-20 %: ZV leaves 31 %, ZVD 9.5 % (the textbook figures)
        assert zv(OMEGA).residual_vibration(w) == pytest.approx(0.309, abs=1e-3)
        assert zvd(OMEGA).residual_vibration(w) == pytest.approx(0.0955, abs=1e-3)


def test_ei_holds_its_tolerance_at_the_design_frequency_and_is_more_robust():
    shaper = ei(OMEGA, 0.05)
    assert shaper.residual_vibration(OMEGA) == pytest.approx(0.05, abs=1e-12)
    # Zero on both sides of w_d, and below the tolerance over a wider band than ZVD's.
    band = np.linspace(0.75, 1.25, 201) * OMEGA
    values = np.array([shaper.residual_vibration(w) for w in band])
    assert values[:100].min() < 1e-3 and values[101:].min() < 1e-3
    zvd_values = np.array([zvd(OMEGA).residual_vibration(w) for w in band])
    assert (values <= 0.05 + 1e-12).sum() > (zvd_values <= 0.05).sum()


def test_zvd2_cancels_both_modes_and_convolution_multiplies_residuals():
    shaper = design(InputShaper.ZVD2, (2.3, 8.3), 0.05)
    # Merged impulse times are rounded to 1e-12 s: V(w) at a zero is then below w * 1e-12.
    assert shaper.residual_vibration(2.3) < 1e-10
    assert shaper.residual_vibration(8.3) < 1e-10
    assert shaper.duration_s == pytest.approx(math.pi / 2.3 * 2 + math.pi / 8.3 * 2)
    for w in (1.0, 3.1, 5.0):
        assert shaper.residual_vibration(w) == pytest.approx(
            zvd(2.3).residual_vibration(w) * zvd(8.3).residual_vibration(w), abs=1e-10)


@pytest.mark.parametrize('ratio', [0.8, 1.0, 1.2])
def test_shaped_pulse_leaves_an_oscillator_with_v_times_the_raw_residual(ratio):
    """The shaped cycle realises the convolution: a linear undamped oscillator driven by the
    slew's acceleration, x'' + w^2 x = -phi''(t), swings after the shaped pulse with V(w) times
    the raw amplitude (V of the grid-rounded impulses; the closed form to the rounding)."""
    params = dynamics(load__model='particle', initial_load__eta_m=0.0)
    raw = DutyCycle.from_parameters(SLEW)
    shaped = shape_cycle(raw, params, InputShaper.ZVD, 0.05)
    omega_d = sway_modes(params, params.q0[3], (1.0, 0.0, 0.0))[0]
    assert omega_d == pytest.approx(math.sqrt(9.81 / L_STATIC), rel=1e-12)
    w = ratio * omega_d

    def amplitude(cycle: DutyCycle) -> float:
        def rhs(t: float, y: np.ndarray) -> list[float]:
            return [y[1], -w * w * y[0] - float(actuator_state(cycle, params.q0, t)[2][0])]
        breaks = sorted({0.0, 20.0} | {m for p in cycle.pulses[0] for m in (
            p.start_s, p.start_s + p.ramp_s, p.stop_s - p.ramp_s, p.stop_s)})
        y = np.zeros(2)
        for a, b in zip(breaks[:-1], breaks[1:]):
            y = solve_ivp(rhs, (a, b), y, rtol=1e-12, atol=1e-14).y[:, -1]
        return math.hypot(y[0], y[1] / w)

    impulses = design(InputShaper.ZVD, (omega_d,), 0.05, 1.0 / raw.rate_hz)
    ratio_seen = amplitude(shaped) / amplitude(raw)
    assert ratio_seen == pytest.approx(impulses.residual_vibration(w), abs=1e-6)
    # The half period is rounded down to the 20 ms grid: ZVD of the frequency it stands for,
    # under 2 % above w_d, and the closed form cos^2(pi w / (2 w_eff)).
    omega_eff = math.pi / impulses.times_s[1]
    assert omega_d <= omega_eff <= 1.02 * omega_d
    assert ratio_seen == pytest.approx(math.cos(math.pi * w / (2 * omega_eff)) ** 2, abs=1e-6)


@pytest.mark.parametrize('name', ['zv', 'zvd', 'ei'])
def test_shaped_command_is_a_smooth_profile_within_the_raw_bounds(name):
    params = dynamics(load__model='particle')
    raw = commanded_cycle(SLEW, params)
    shaped = commanded_cycle(SLEW | {'shaper': name}, params)
    t = np.linspace(0.0, 20.0, 20001)
    v = np.array([actuator_state(shaped, params.q0, x)[1][0] for x in t])
    a = np.array([actuator_state(shaped, params.q0, x)[2][0] for x in t])
    assert v.min() >= 0.0 and v.max() <= 0.2 + 1e-12
    assert np.abs(a).max() <= 0.2 / 0.5 + 1e-12
    assert np.abs(np.diff(v)).max() <= 0.4 * 1e-3 + 1e-12   # continuous: |dv| <= |a| dt
    travel = [actuator_state(c, params.q0, 20.0)[0][0] for c in (raw, shaped)]
    assert travel[1] == pytest.approx(travel[0], abs=1e-12)
    assert shaped.duration_s == raw.duration_s


def test_particle_frequency_is_the_pendulum_on_the_statically_stretched_rope():
    """A small free swing of the particle model: its period is 2 pi / sqrt(g / (l + m g / k))
    (amplitude 0.5 deg: the finite-amplitude correction, theta^2 / 16, is 5e-6)."""
    params = dynamics(load__model='particle', initial_load__eta_m=1.5 * math.sin(
        math.radians(0.5)), initial_load__hook_depth='static')
    run = simulate(params, DutyCycle.from_parameters({'cycle_duration_s': 30.0}))
    crossings = zero_crossings(run.t, run['hook_x'] - run['tip_x'])
    period = 2.0 * float(np.mean(np.diff(crossings)))
    omega = sway_modes(params, params.q0[3], (0.0, 1.0, 0.0))[0]
    assert period == pytest.approx(2.0 * math.pi / omega, rel=2e-4)


def test_rigid_body_modes_of_the_compound_pendulum():
    # full coupling: det(K - w^2 M) = 0 with M = m [[l^2, l a], [l a, a^2 + J/m]],
    # K = m g diag(l, a); a thin body (J -> 0) leaves one mode, the pendulum on l + a.
    cube = dynamics(load__coupling='full')
    w1, w2 = sway_modes(cube, 1.5, (0.0, 1.0, 0.0))
    m, g, a, rope = 50.0, 9.81, 0.25, L_STATIC
    j = 50.0 / 12.0 * 0.5
    mass = np.array([[m * rope ** 2, m * rope * a], [m * rope * a, m * a * a + j]])
    for w in (w1, w2):
        assert np.linalg.det(np.diag([m * g * rope, m * g * a]) - w * w * mass) == \
            pytest.approx(0.0, abs=1e-6 * np.abs(mass).max() * w * w)
    assert w1 < math.sqrt(g / rope) < w2
    # one_way: the hook's pendulum, and the body about its moving hook-up point.
    one_way = sway_modes(dynamics(), 1.5, (0.0, 1.0, 0.0))
    assert one_way == pytest.approx(sorted((math.sqrt(g / rope), math.sqrt(
        m * g * a / (j + m * a * a)))), rel=1e-12)
    # Body 3 (1.6 x 0.5 x 0.156 m) swings more slowly about y (its long side) than about x.
    flat = dynamics(load__coupling='full', load__size_m=[1.6, 0.5, 0.15625])
    assert sway_modes(flat, 1.5, (0.0, 1.0, 0.0))[0] < sway_modes(flat, 1.5, (1.0, 0.0, 0.0))[0]


def test_bryant_angles_of_the_models_matrix():
    """The one Bryant matrix (rotations.bryant_matrix, which shaping uses) and its inverse
    (matrix_to_bryant, which the outputs and the bag reader use) agree to rounding."""
    for angles in ((0.3, -0.2, 1.1), (0.0, 0.0, 0.0), (-1.0, 0.7, 2.5)):
        np.testing.assert_allclose(matrix_to_bryant(bryant_matrix(*angles)), angles,
                                   atol=1e-14)


def test_each_move_is_tuned_at_its_start_and_the_winch_at_its_middle():
    scenario = load_scenario([DEMO], overrides={'load.model': 'particle'})
    raw = commanded_cycle({**_control(), 'shaper': 'none'}, scenario.dynamics)
    g = 9.81
    for i, actuator in enumerate(ACTUATORS):
        pulse = raw.pulses[i][0]
        t = 0.5 * (pulse.start_s + pulse.stop_s) if actuator == 'winch' else pulse.start_s
        length = actuator_state(raw, scenario.dynamics.q0, t)[0][3]
        assert move_modes(scenario.dynamics, raw, i, pulse)[0] == pytest.approx(
            math.sqrt(g / (length + 50.0 * g / 1e5)), rel=1e-12)
    # The winch pays out 0.95 m from 1.5 m: tuned to the length at its middle, 1.975 m.
    assert actuator_state(raw, scenario.dynamics.q0, 65.0)[0][3] == pytest.approx(1.975)


def _control() -> dict:
    from crane_sim.model.schema import CONTROL_NODE
    from crane_sim.params_file import node_parameters, read_params_files
    return node_parameters(read_params_files([DEMO]), CONTROL_NODE)


def test_shaped_cycle_is_lengthened_to_its_last_shaped_pulse():
    params = dynamics(load__model='particle')
    late = {'slew.start_s': [0.0], 'slew.stop_s': [4.0], 'slew.peak_velocity': [0.2],
            'cycle_duration_s': 4.0, 'shaper': 'zvd'}
    cycle = commanded_cycle(late, params)
    last = max(p.stop_s for p in cycle.pulses[0])
    assert cycle.duration_s == last > 4.0 + 2.4


def test_the_limit_check_sees_the_shaped_profile():
    """Two back-to-back hoists at the winch's largest rate: the raw rate never exceeds it, but
    the shaper of the second (on the shorter rope, a shorter period) starts its impulses while
    the first's last ones still run, and the shaped rates add up past the limit."""
    params = dynamics(load__model='particle', crane__initial_rope_length_m=3.0)
    hoists = {'ramp_time_s': 0.1, 'cycle_duration_s': 12.0,
              'winch.start_s': [0.0, 3.0], 'winch.stop_s': [3.0, 5.0],
              'winch.peak_velocity': [-0.5, -0.5]}
    rates = max_rates({'max_rate.winch_m_per_s': 0.5})
    check_cycle_limits(params, commanded_cycle(hoists, params), rates)
    with pytest.raises(ParameterError, match=r'winch\.peak_velocity.*faster than '
                       r'max_rate\.winch_m_per_s'):
        check_cycle_limits(params, commanded_cycle(hoists | {'shaper': 'zvd'}, params), rates)


@pytest.mark.parametrize('given, match', [
    ({'shaper': 'zvdd'}, r"parameter shaper = 'zvdd'.*unknown value.*'zvd2'"),
    ({'shaper': 3}, r'parameter shaper = 3.*not a string'),
    ({'shaper': 'ei', 'shaper_ei_tolerance': 0.0},
     r'parameter shaper_ei_tolerance = 0\.0.*out of range.*\(0, 0\.5\]'),
    ({'shaper': 'ei', 'shaper_ei_tolerance': 0.7}, r'shaper_ei_tolerance = 0\.7.*out of range'),
])
def test_bad_shaper_parameters_are_refused(given, match):
    with pytest.raises(ParameterError, match=match):
        commanded_cycle(SLEW | given, dynamics())


def test_a_shaper_the_model_cannot_support_is_refused_with_the_reason():
    with pytest.raises(ParameterError, match=r"shaper = 'zvd2': a two-mode shaper.*load\.model "
                       r"= 'particle' sways in one mode; allowed: none, zv, zvd, ei"):
        commanded_cycle(SLEW | {'shaper': 'zvd2'}, dynamics(load__model='particle'))
    with pytest.raises(ParameterError, match=r'gravity_m_per_s2 = 0 m/s\^2 the load does not '
                       'sway'):
        commanded_cycle(SLEW | {'shaper': 'zv'}, dynamics(gravity_m_per_s2=0.0))
    with pytest.raises(ParameterError, match=r'no crane_dynamics section'):
        commanded_cycle(SLEW | {'shaper': 'zv'}, None)
    # Without a shaper, neither the load nor the crane matters.
    assert commanded_cycle(SLEW, None) == DutyCycle.from_parameters(SLEW)


def test_demo_file_runs_offline_with_every_shaper_and_the_cli_overrides_it(tmp_path):
    from crane_sim.cli import main
    for name in SHAPERS:
        overrides = {'load.model': 'particle'} if name != 'zvd2' else {}
        scenario = load_scenario([DEMO], overrides=overrides, control_overrides={'shaper': name})
        impulses = design(InputShaper.from_text(name), (2.3, 8.3), 0.05)
        assert len(scenario.cycle.pulses[0]) == len(impulses.amplitudes)
    # The demo: the load at rest below the tip, the rope at its static stretch, body 1 full.
    assert (scenario.dynamics.initial.eta_m, scenario.dynamics.initial.hook_depth,
            scenario.dynamics.load.coupling) == (0.0, HookDepth.STATIC, Coupling.FULL)
    assert main(['simulate', str(DEMO), '--output', str(tmp_path), '--shaper', 'zvd2',
                 '-p', 'load.model:=particle', '--duration', '1.0']) == 2
    assert main(['simulate', str(DEMO), '--output', str(tmp_path), '--shaper', 'zvd',
                 '--duration', '1.0']) == 0
