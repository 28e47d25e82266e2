"""The controller interface offline (crane_sim.control): the measurement record and the rope
angles' rates, the sensors' noise and delay, the closed loop against the feed-forward run, and
what a host refuses."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from crane_sim.control.interface import ControllerError, controller_factory
from crane_sim.control.loop import ControllerRunError, closed_loop, controller_settings
from crane_sim.control.measurement import sway_rates
from crane_sim.errors import ParameterError
from crane_sim.model import kernels as kn
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import simulate

REPO = Path(__file__).resolve().parents[2]
SLEW = REPO / 'config' / 'benchmarks' / 'rope_mistuned.yaml'
SHORT = {'cycle_duration_s': 3.0, 'slew.stop_s': [2.0], 'tuning_rope_length_factor': 1.0}


def scenario(**over: object):  # type: ignore[no-untyped-def]
    return load_scenario([SLEW], overrides={'load.model': 'particle', **over},
                         control_overrides=SHORT)


def settings(**over: object):  # type: ignore[no-untyped-def]
    return controller_settings([SLEW], {k.replace('__', '.'): v for k, v in over.items()})


def test_sway_rates_are_the_time_derivatives_of_the_sway_angles():
    # Two formulations: the core's analytic rates against central differences of the angle
    # columns of a run (rigid body, full coupling, a slew: all three angles move). The
    # difference quotient's error is h^2/6 |theta'''|: under 1e-5 rad/s at 1 ms.
    sc = load_scenario([SLEW], overrides={'rate_hz': 1000.0, 'substeps': 2},
                       control_overrides=SHORT)
    run = simulate(sc.dynamics, sc.cycle, duration_s=3.0, method='adaptive')
    rates = sway_rates(run.table)
    angles = np.column_stack([run['sway_radial'], run['sway_tangential'], run['rope_angle']])
    h = run.t[1] - run.t[0]
    numeric = (angles[2:] - angles[:-2]) / (2 * h)
    assert np.max(np.abs(rates[1:-1])) > 0.05          # the load does swing
    # Away from the slew's breakpoints (0, 0.5, 1.5, 2 s), where the tip's acceleration
    # jumps and with it theta'': a central difference across a jump errs by h |jump| / 4.
    t = run.t[1:-1]
    smooth = np.min(np.abs(t[:, None] - np.array([0.0, 0.5, 1.5, 2.0])), axis=1) > 1.5 * h
    assert np.max(np.abs(rates[1:-1, :2] - numeric[:, :2])[smooth]) < 1e-5
    # The rope angle (a magnitude) has a kink where the rope passes the vertical: compare it
    # away from there, where its third derivative still reaches some 100 rad/s^3 (h^2/6 of it:
    # 2e-5 rad/s).
    away = smooth & (angles[1:-1, 2] > 0.03)
    assert away.sum() > 500
    assert np.max(np.abs(rates[1:-1, 2] - numeric[:, 2])[away]) < 5e-5
    assert np.array_equal(sway_rates(run.table[5]), rates[5])   # one row as a table's


def test_profiles_in_the_loop_is_the_feed_forward_run():
    # The open-loop controller through the interface commands what control_profiles does: the
    # loop and the offline fixed-step run integrate the same RK4 steps (2e-12 m: rounding).
    sc = scenario()
    fed = simulate(sc.dynamics, sc.cycle, method='fixed_step')
    loop = closed_loop(sc, settings(), name='profiles')
    assert np.array_equal(loop.t_ns, fed.t_ns)
    assert np.max(np.abs(loop.vector('hook') - fed.vector('hook'))) < 2e-12
    assert np.max(np.abs(loop['slew_rate'] - fed['slew_rate'])) < 1e-15


@pytest.mark.parametrize('delay', [1, 3])
def test_a_delay_of_k_periods_shifts_the_commands_by_k(delay):
    sc = scenario()
    now = closed_loop(sc, settings(), name='profiles')
    late = closed_loop(sc, settings(delay_periods=delay), name='profiles')
    # The rate at t_j is the command computed at t_(j-1) from the record stamped t_(j-1-k)
    # (the first record until there is one that old). The output's rates are rebuilt from the
    # ramp (v + a dt): equal to the commands to rounding, 1e-16 rad/s.
    rates, shifted = now['slew_rate'], late['slew_rate']
    assert rates[1] > 0.0
    assert np.allclose(shifted[delay + 1:], rates[1:-delay], rtol=0.0, atol=1e-15)
    assert np.allclose(shifted[1:delay + 1], rates[1], rtol=0.0, atol=1e-15)


def test_seeded_noise_repeats_and_another_seed_differs():
    sc = scenario()
    noisy = {'noise__sway_std_rad': 1e-3, 'noise__sway_rate_std_rad_per_s': 1e-3,
             'noise__position_std': 1e-4, 'noise__rate_std': 1e-4, 'noise__hook_std_m': 1e-3}
    a = closed_loop(sc, settings(**noisy, noise__seed=7), name='feedback')
    b = closed_loop(sc, settings(**noisy, noise__seed=7), name='feedback')
    c = closed_loop(sc, settings(**noisy, noise__seed=8), name='feedback')
    clean = closed_loop(sc, settings(), name='feedback')
    assert np.array_equal(a.table, b.table)
    assert not np.array_equal(a['slew_rate'], c['slew_rate'])
    assert not np.array_equal(a['slew_rate'], clean['slew_rate'])


class _Returns:
    """A controller returning a fixed value from t = 0.1 s on (the reference before)."""

    value: object = None

    def __init__(self, setup: object) -> None:
        del setup

    def command(self, m):  # type: ignore[no-untyped-def]
        if m.t_s >= 0.1 - 1e-9:
            if isinstance(self.value, Exception):
                raise self.value
            return self.value
        return m.reference_next.rate


@pytest.mark.parametrize('value, said', [
    ([float('nan'), 0.0, 0.0, 0.0], 'slew rate nan'),
    ([0.0, 0.0, 0.0, 2.0], 'winch rate 2 m/s at t = 0.100 s, beyond max_rate.winch_m_per_s = 1'),
    ([0.0, 0.0], '2 rates'),
    (ZeroDivisionError('my bug'), 'raised ZeroDivisionError at t = 0.100 s: my bug'),
])
def test_a_bad_command_stops_the_run_before_the_crane_moves(monkeypatch, value, said):
    module = type(sys)('bad_controllers')
    bad = type('Bad', (_Returns,), {'value': value})
    module.Bad = bad  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, 'bad_controllers', module)
    with pytest.raises(ControllerRunError) as caught:
        closed_loop(scenario(), settings(), name='bad_controllers:Bad')
    text = str(caught.value)
    assert "controller 'bad_controllers:Bad'" in text and said in text
    assert 'the crane was not moved by it' in text
    # The run holds every good step: the state at 0.1 s is the last, the command refused.
    assert caught.value.trajectory.t_ns[-1] == 100_000_000
    assert isinstance(caught.value, ControllerError)


def test_a_users_controller_from_a_module_runs(tmp_path, monkeypatch):
    (tmp_path / 'my_damper.py').write_text(DAMPER)
    monkeypatch.syspath_prepend(str(tmp_path))
    sc = scenario()
    run = closed_loop(sc, settings(controller='my_damper:Damper'))
    raw = closed_loop(sc, settings(), name='profiles')
    assert run.status == kn.OK
    # It damps: less tangential sway in the last second than the raw cycle leaves.
    last = run.t > 2.0
    assert np.max(np.abs(run['sway_tangential'][last])) < \
        0.8 * np.max(np.abs(raw['sway_tangential'][last]))


DAMPER = '''
import numpy as np


class Damper:
    """The reference's rates, the slew's plus gain times the tangential sway: the tip then
    accelerates with the sway's rate, which damps it."""

    def __init__(self, setup):
        self.gain = 1.0   # rad/s of slew per rad of sway

    def command(self, m):
        rates = np.array(m.reference_next.rate)
        rates[0] += self.gain * m.sway[1]
        return rates
'''


@pytest.mark.parametrize('name, said', [
    ('pid', "parameter controller = 'pid': unknown controller; allowed: one of profiles, "
            'feedback, or module:attribute'),
    ('no_such_module:X', "controller = 'no_such_module:X': cannot import it"),
])
def test_unknown_controllers_are_refused_with_the_reason(name, said):
    with pytest.raises(ParameterError, match='antisway_controller') as caught:
        controller_factory(name)
    assert said in str(caught.value)


@pytest.mark.parametrize('name, value, said', [
    ('feedback.sway_damping_ratio', 5.0, 'out of range; allowed: a number in [0.05, 2]'),
    ('feedback.tuning_rope_length_factor', 0.0, 'out of range; allowed: a number in (0.1, 10]'),
    ('delay_periods', -1, 'out of range'),
    ('noise.sway_std_rad', 1, 'an integer where ROS 2 expects a double'),
    ('feedback.reference_shaper', 'zzz', 'unknown value'),
    ('feedback.gain', 1.0, 'unknown parameter feedback.gain'),
])
def test_bad_controller_parameters_are_refused_with_the_reason(name, value, said):
    with pytest.raises(ParameterError) as caught:
        controller_settings([SLEW], {name: value})
    assert name in str(caught.value) and said in str(caught.value)
