"""The feedback controller on its linear model (crane_sim.control.feedback): the exact
discretisation against the matrix exponential, the closed-loop poles where the design puts
them, the radial split, and the rate limits held."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from crane_sim.control.feedback import (
    Feedback,
    discretise,
    pendulum_model,
    pole_pair,
    tip_radius,
)
from crane_sim.control.loop import closed_loop, control_setup, controller_settings
from crane_sim.model.scenario import load_scenario
from crane_sim.model.shaping import sway_modes

REPO = Path(__file__).resolve().parents[2]
DEMO = REPO / 'config' / 'benchmarks' / 'antisway_demo.yaml'


def feedback(**over: object) -> Feedback:
    scenario = load_scenario([DEMO], overrides={'load.model': 'particle'})
    settings = controller_settings([DEMO], {k.replace('__', '.'): v for k, v in over.items()})
    return Feedback(control_setup(scenario, settings))


@pytest.mark.parametrize('omega, gain', [(2.45, 2.2), (1.2, 1.0), (4.0, 0.5)])
def test_the_held_input_discretisation_is_the_matrix_exponentials(omega, gain):
    # Two formulations: the closed form against expm of the augmented continuous model.
    dt = 0.02
    a, b = pendulum_model(omega, gain, 9.81)
    m = np.zeros((5, 5))
    m[:4, :4], m[:4, 4] = a, b
    e = expm(m * dt)
    ad, bd = discretise(omega, gain, 9.81, dt)
    assert np.allclose(ad, e[:4, :4], rtol=0, atol=1e-13)
    assert np.allclose(bd, e[:4, 4], rtol=0, atol=1e-13)


@pytest.mark.parametrize('over', [
    {},
    {'feedback__sway_damping_ratio': 0.5, 'feedback__sway_frequency_factor': 1.5},
    {'feedback__tracking_frequency_factor': 0.3, 'feedback__tracking_damping_ratio': 0.7},
    {'feedback__tuning_rope_length_factor': 2.0},
])
def test_closed_loop_poles_of_the_linear_model_are_where_the_design_puts_them(over):
    fb = feedback(**over)
    rope = 1.5
    for radial, gain in ((False, 2.2), (True, 1.0)):
        omega = fb.sway_frequency(rope, radial)
        # The model: the particle's pendulum on the (possibly mistuned) rope and its stretch.
        length = fb.length_factor * rope + 50.0 * 9.81 / 1e5
        assert omega == pytest.approx(math.sqrt(9.81 / length), rel=1e-12)
        a, b, k = fb.plane(omega, gain)
        # The closed loop built independently: expm of the continuous model, then A - B K.
        m = np.zeros((5, 5))
        m[:4, :4], m[:4, 4] = pendulum_model(omega, gain, 9.81)
        e = expm(m * fb.dt)
        poles = np.sort_complex(np.linalg.eigvals(e[:4, :4] - np.outer(e[:4, 4], k)))
        sway_f, sway_z = fb.sway
        track_f, track_z = fb.tracking
        wanted = np.exp(np.concatenate([pole_pair(sway_f * omega, sway_z),
                                        pole_pair(track_f * omega, track_z)]) * fb.dt)
        # Repeated poles (damping ratio 1) split by sqrt(rounding): 1e-7 in z.
        assert np.allclose(poles, np.sort_complex(wanted), rtol=0, atol=1e-6)
        # Back in s: every mode damped at the ratios asked for (the sway's, the tracking's).
        s = np.log(poles.astype(complex)) / fb.dt
        ratios = sorted(-s.real / np.abs(s))
        assert ratios == pytest.approx(sorted([sway_z] * 2 + [track_z] * 2), abs=1e-4)


def test_the_radial_split_moves_the_radius_by_one_and_zero():
    fb = feedback()
    d = fb._gains((1.5, 1.60, 2.00))
    _, slope = tip_radius(fb.params, 1.60, 2.00)
    # (s, L) = split @ (e_R, e_N): the first column changes the radius by 1 m, the second not.
    assert float(slope @ d.split[:, 0]) == pytest.approx(1.0, abs=1e-12)
    assert float(slope @ d.split[:, 1]) == pytest.approx(0.0, abs=1e-12)
    # dR/ds and dR/dL against differences of the radius.
    h = 1e-6
    for i, (s, length) in enumerate(((1.60 + h, 2.0), (1.60, 2.0 + h))):
        numeric = (tip_radius(fb.params, s, length)[0] - tip_radius(fb.params, 1.60, 2.0)[0])
        assert numeric / h == pytest.approx(slope[i], rel=1e-5)


def test_the_rigid_body_is_designed_on_its_slowest_mode():
    scenario = load_scenario([DEMO])
    fb = Feedback(control_setup(scenario, controller_settings([DEMO])))
    slowest = min(sway_modes(scenario.dynamics, 1.5, axis)[0]
                  for axis in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)))
    assert min(fb.sway_frequency(1.5, r) for r in (False, True)) == pytest.approx(slowest)


def test_feedback_holds_the_rate_margin_of_the_limits():
    # A tight slew limit (0.21 rad/s against the demo's 0.2 peak) and margin 0.95: the
    # controller clips at 0.1995 rad/s and the run goes through (a rate beyond 0.21 would stop
    # it).
    scenario = load_scenario([DEMO], overrides={'load.model': 'particle',
                                                'max_rate.slew_rad_per_s': 0.21},
                             control_overrides={'cycle_duration_s': 14.0,
                                                'luff_cylinder.start_s': [], 'luff_cylinder.'
                                                'stop_s': [], 'luff_cylinder.peak_velocity': [],
                                                'telescope.start_s': [], 'telescope.stop_s': [],
                                                'telescope.peak_velocity': [],
                                                'winch.start_s': [], 'winch.stop_s': [],
                                                'winch.peak_velocity': []})
    run = closed_loop(scenario, controller_settings([DEMO]), name='feedback')
    peak = np.max(np.abs(run['slew_rate']))
    assert peak == pytest.approx(0.95 * 0.21, abs=1e-12)


def test_feedback_holds_the_margin_of_the_acceleration_limits():
    # The drives' limits at the duty cycle's own accelerations (0.4 rad/s^2, 0.08, 0.2 and
    # 0.2 m/s^2) and margin 0.45: the ZV-shaped reference alone asks for half of each, so the
    # margin binds on all four. The crane's drives allow up to max_accel: a controller past
    # its margin would show between 0.45 and 1 (without the bound it reaches 0.50).
    accels = np.array([0.4, 0.08, 0.2, 0.2])
    scenario = load_scenario([DEMO], overrides={
        'load.model': 'particle', 'max_accel.slew_rad_per_s2': 0.4,
        'max_accel.luff_cylinder_m_per_s2': 0.08, 'max_accel.telescope_m_per_s2': 0.2,
        'max_accel.winch_m_per_s2': 0.2})
    run = closed_loop(scenario, controller_settings([DEMO], {'feedback.rate_margin': 0.45}),
                      name='feedback')
    actuators = ('slew', 'luff_cylinder', 'telescope', 'winch')
    peak = np.array([np.max(np.abs(run[f'{a}_accel'])) for a in actuators]) / accels
    assert np.all(peak <= 0.45 * (1 + 1e-9)) and np.all(peak >= 0.45 * (1 - 1e-6))
    rates = np.array([np.max(np.abs(run[f'{a}_rate'])) for a in actuators])
    assert np.all(rates <= 0.45 * np.array([0.5, 0.2, 0.5, 1.0]) * (1 + 1e-12))
