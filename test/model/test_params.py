"""Parameter checking: every bad parameter is refused with a message naming it, its value and
what is allowed; the paper's literal initial condition is reachable from the configuration."""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from model_helpers import CONFIG, K_ROPE, MASS, PAPER, G

from crane_sim.errors import CraneSimError, ParameterError
from crane_sim.model.enums import HookDepth
from crane_sim.model.params import DutyCycle, DynamicsParams
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import simulate
from crane_sim.params_file import read_params_files

# (given, regexes the message must contain: the parameter, the value, the allowed range).
BAD_DYNAMICS = [
    ({'rope.stiffness_n_per_m': 'stiff'},
     ['rope.stiffness_n_per_m', "'stiff'", 'N/m', 'not a number', r'\(0, 1e\+12\]']),
    ({'substeps': 2.5}, ['substeps', '2.5', 'not an integer', r'\[1, 10000\]']),
    ({'publish_tf': 1}, ['publish_tf', '= 1', 'not a bool']),
    ({'crane.heel_pivot_m': [0.3, 0.0]},
     [r'crane.heel_pivot_m', r'\[0.3, 0.0\]', '2 elements', 'list of 3 numbers']),
    ({'load.mass_kg': -5.0}, ['load.mass_kg', '-5.0', 'kg', 'out of range', r'\(0, 1e\+06\]']),
    ({'rope.damping_n_s_per_m': math.inf}, ['rope.damping_n_s_per_m', 'inf', 'not finite']),
    ({'load.size_m': [0.5, -0.5, 0.5]}, ['load.size_m', r'-0.5', r'\[0.001, 100\]']),
    ({'load.model': 'fluid'}, ['load.model', "'fluid'", "'particle', 'rigid_body'"]),
    ({'rope.stifness_n_per_m': 1.0},
     ['unknown parameter rope.stifness_n_per_m', '= 1.0', 'known: .*rope.stiffness_n_per_m']),
    ({'crane.luff_cylinder_limits_m': [0.2, 2.0]},
     ['crane.luff_cylinder_limits_m', r'\[0.2, 2.0\]', 'pin triangle', r'\(0.3, 2.1\) m']),
    ({'crane.luff_cylinder_limits_m': [1.2, 2.2]},
     ['crane.luff_cylinder_limits_m', r'\[1.2, 2.2\]', 'pin triangle', r'\(0.3, 2.1\) m']),
    ({'crane.cylinder_boom_distance_m': 0.5},  # a + d = 1.4 m: the 2.0 m stroke is impossible
     ['crane.luff_cylinder_limits_m', 'd = 0.5 m', r'\(0.4, 1.4\) m']),
    ({'crane.winch_limits_m': [3.0, 0.3]},
     ['crane.winch_limits_m', r'\[3.0, 0.3\]', 'low < high']),
    ({'crane.initial_boom_angle_deg': 85.0},
     ['crane.initial_boom_angle_deg', '85.0', 'cylinder length 2.0048', r'\[1.2, 2\] m']),
    ({'crane.initial_telescope_m': 5.0},
     ['crane.initial_telescope_m', '5.0', 'crane.telescope_limits_m', r'\[1.8, 3.2\] m']),
    ({'crane.initial_rope_length_m': 0.2},
     ['crane.initial_rope_length_m', '0.2', 'crane.winch_limits_m', r'\[0.3, 3\] m']),
    ({'initial_load.eta_m': 1.2, 'initial_load.xi_m': 1.0},
     ['initial_load.eta_m', '1.2', 'xi = 1.0', 'offset 1.56205 m', r'< 1.5 m']),
    ({'initial_load.eta_m': 1.5},
     ['initial_load.eta_m', '1.5 m', 'not shorter than the rope', r'< 1.5 m']),
    ({'initial_load.bryant_angles_rad': [0.0, math.pi / 2, 0.0]},
     ['initial_load.bryant_angles_rad', '1.5707963', 'singularity', '>= .*0.01']),
]


@pytest.mark.parametrize('given, parts', BAD_DYNAMICS,
                         ids=[next(iter(g)) for g, _ in BAD_DYNAMICS])
def test_bad_dynamics_parameter(given: dict, parts: list[str]) -> None:
    with pytest.raises(ParameterError) as info:
        DynamicsParams.from_parameters(given)
    assert isinstance(info.value, CraneSimError) and isinstance(info.value, ValueError)
    for part in parts:
        assert re.search(part, str(info.value)), (part, str(info.value))


BAD_CYCLE = [
    ({'slew.start_s': [0.0], 'slew.stop_s': [0.8], 'slew.peak_velocity': [0.1]},
     [r'slew.stop_s\[0\] = 0.8 s', 'shorter than its two ramps', '>= .* = 1 s']),
    ({'winch.start_s': [0.0, 3.0], 'winch.stop_s': [2.0, 3.9], 'winch.peak_velocity': [1, 1]},
     [r'winch.stop_s\[1\] = 3.9 s', 'from 3.0 s', 'shorter than its two ramps', '= 4 s']),
    ({'slew.start_s': [0.0, 1.0], 'slew.stop_s': [5.0], 'slew.peak_velocity': [0.1]},
     [r'slew.start_s = \[0.0, 1.0\] s, .stop_s = \[5.0\] s', '2, 1, 1 elements',
      'one of each per pulse']),
    ({'telescope.start_s': [0.0], 'telescope.stop_s': [5.0], 'telescope.peak_velocity': []},
     ['telescope.start_s', '1, 1, 0 elements']),
    ({'slew.start_s': [0.0], 'slew.stop_s': [60.0], 'slew.peak_velocity': [0.1]},
     [r'slew.stop_s\[0\] = 60.0 s', 'after the end', '<= cycle_duration_s = 50 s']),
    ({'ramp_time_s': 0.0}, ['ramp_time_s', '0.0', r'\(0, 1000\]']),
    ({'slew.start_s': -1.0}, ['slew.start_s', '-1.0', 'not a list']),
    ({'slew.start_s': [-1.0], 'slew.stop_s': [5.0], 'slew.peak_velocity': [0.1]},
     ['slew.start_s', r'\[-1.0\]', r'\[0, 1e\+07\]']),
    ({'winch.peak_velocity': ['fast']}, ['winch.peak_velocity', 'not a number']),
    ({'luff_cylinder.speed': [0.1]}, ['unknown parameter luff_cylinder.speed']),
]


@pytest.mark.parametrize('given, parts', BAD_CYCLE, ids=[str(i) for i in range(len(BAD_CYCLE))])
def test_bad_duty_cycle_parameter(given: dict, parts: list[str]) -> None:
    with pytest.raises(ParameterError) as info:
        DutyCycle.from_parameters(given)
    for part in parts:
        assert re.search(part, str(info.value)), (part, str(info.value))


def write_params(path: Path, dynamics: str = '', control: str = '') -> Path:
    text = ''
    if dynamics:
        text += '/**/crane_dynamics:\n  ros__parameters:\n' + dynamics
    if control:
        text += '/**/control_profiles:\n  ros__parameters:\n' + control
    path.write_text(text)
    return path


def test_duty_cycle_past_an_actuator_limit(tmp_path: Path) -> None:
    # Pays out 0.2 m/s * 9.5 s = 1.9 m of rope from 1.5 m: 3.4 m > 3.0 m (winch limit).
    over = write_params(tmp_path / 'winch.yaml', control=(
        '    winch:\n      peak_velocity: [0.2]\n'))
    with pytest.raises(ParameterError) as info:
        load_scenario([PAPER, over])
    msg = str(info.value)
    # The actuator's parameters, where and when the limit is passed, and the allowed range.
    for part in ('winch.peak_velocity', 'winch.stop_s', 'past its limit 3 m',
                 r'crane.winch_limits_m = \[0.3, 3\] m'):
        assert re.search(part, msg), (part, msg)
    # It passes 3.0 m at 37.75 s (1.5 + 0.05 + 0.2 (t - 30.5) = 3), the crossing time it
    # reports, and would reach 3.35 m by the end of that segment.
    assert re.search(r'at t = 37\.750 s \(to 3\.35 m\)', msg), msg
    # Reeling in past the lower limit: 1.5 - 0.15 * 9.5 = 0.075 m < 0.3 m.
    under = write_params(tmp_path / 'in.yaml', control=(
        '    winch:\n      peak_velocity: [-0.15]\n'))
    with pytest.raises(ParameterError, match=r'past its limit 0\.3 m'):
        load_scenario([PAPER, under])
    # The luffing cylinder past 2.0 m: 1.369277 + 0.07 * 9.5 = 2.034 m.
    luff = write_params(tmp_path / 'luff.yaml', control=(
        '    luff_cylinder:\n      peak_velocity: [0.07]\n'))
    with pytest.raises(ParameterError, match=r'luff_cylinder.* past its limit 2 m'):
        load_scenario([PAPER, luff])


def test_params_files_merge_and_refuse(tmp_path: Path) -> None:
    stiff = write_params(tmp_path / 'stiff.yaml', dynamics=(
        '    rope:\n      stiffness_n_per_m: 2e5\n'))
    scenario = load_scenario([PAPER, stiff])
    # 2e5 (no dot) is a float as in ROS 2's parser; later files override earlier ones.
    assert scenario.dynamics.rope.stiffness_n_per_m == 2e5
    assert scenario.dynamics.rope.damping_n_s_per_m == 500.0
    typo = write_params(tmp_path / 'typo.yaml', dynamics='    rope:\n      stiffnes: 1.0\n')
    with pytest.raises(ParameterError, match='unknown parameter rope.stiffnes = 1.0'):
        load_scenario([PAPER, typo])
    (tmp_path / 'flat.yaml').write_text('crane_dynamics:\n  rate_hz: 10.0\n')
    with pytest.raises(ParameterError, match='flat.yaml.*no ros__parameters'):
        read_params_files([tmp_path / 'flat.yaml'])
    with pytest.raises(ParameterError, match='missing.yaml.*cannot read'):
        read_params_files([tmp_path / 'missing.yaml'])


def test_paper_literal_initial_condition() -> None:
    scenario = load_scenario([PAPER, CONFIG / 'paper_literal_start.yaml'])
    params = scenario.dynamics
    assert params.initial.hook_depth is HookDepth.GIVEN and params.initial.zeta_m == 1.5
    tr = simulate(params, scenario.cycle, duration_s=5.0)
    assert tr.status == 0, tr.message
    # Hook 0.5 m out, 1.5 m down: the rope is stretched by sqrt(1.5^2 + 0.5^2) - 1.5 m.
    e0 = math.hypot(1.5, 0.5) - 1.5
    assert e0 == pytest.approx(0.0811, abs=1e-4)
    assert tr['stretch'][0] == pytest.approx(e0, abs=1e-12)
    # At rest, e' = 0, so T = k e = 8.11 kN (to rounding), 16.5 times the load's weight.
    assert tr['tension'][0] == pytest.approx(K_ROPE * e0, rel=1e-12)
    assert tr['tension'][0] == pytest.approx(8.1e3, rel=0.01)
    assert tr['tension'][0] / (MASS * G) == pytest.approx(16.5, abs=0.1)
    # Slack for a good part of the first 5 s (section 6: "about a third"); sampled at the
    # output rate, so the fraction is good to about 1 %; accept 20 % .. 50 %.
    slack = float(np.mean(tr['tension'] == 0.0))
    assert 0.2 < slack < 0.5, slack
    # ... in several episodes: the load is thrown up, falls back and is caught again.
    episodes = np.count_nonzero(np.diff((tr['tension'] == 0.0).astype(int)) == 1)
    assert episodes >= 2, episodes


def test_stability_bound_is_the_integrators() -> None:
    """The refused stiffness is where RK4 at the node's step really goes unstable: the axial
    mode of a 50 kg particle at h = 1 ms is stable up to k = m (2 sqrt 2 / h)^2 = 4.0e8 N/m.
    Just below it a small axial oscillation (3.5e-8 m, well inside the static stretch of
    1.2e-6 m) stays that small; just above it (the check bypassed) it grows by
    |R(h lambda)| ~ 1.4 per substep until the tension-only rope goes slack: the run does not
    fail, it chatters at the size of the static stretch, 10 times the true motion and more."""
    import dataclasses

    from crane_sim.model import kernels as kn
    from crane_sim.model.params import DutyCycle
    from crane_sim.model.stability import check_integrable

    k_crit = MASS * (2.0 * math.sqrt(2.0) / 1e-3) ** 2
    with pytest.raises(ParameterError, match=r'rope.stiffness_n_per_m <= 4\.0\de\+08 N/m'):
        check_integrable(DynamicsParams.from_parameters({'rope.stiffness_n_per_m': 1.01 * k_crit}))
    base = {'load.model': 'particle', 'rope.damping_n_s_per_m': 0.0, 'initial_load.eta_m': 0.0,
            'initial_load.hook_depth': 'static',
            'initial_load.hook_velocity_m_per_s': [0.0, 0.0, 1e-4]}
    stable = DynamicsParams.from_parameters({**base, 'rope.stiffness_n_per_m': 0.97 * k_crit})
    run = simulate(stable, DutyCycle.from_parameters({}), duration_s=1.0, method='fixed_step')
    assert run.status == kn.OK
    amplitude = 1e-4 / math.sqrt(0.97 * k_crit / MASS)   # v0 / omega
    assert np.abs(run['stretch'] - run['stretch'][0]).max() < 2.0 * amplitude
    unstable = dataclasses.replace(stable, rope=dataclasses.replace(
        stable.rope, stiffness_n_per_m=1.05 * k_crit))
    with pytest.raises(ParameterError):
        check_integrable(unstable)
    run = simulate(unstable, DutyCycle.from_parameters({}), duration_s=1.0,
                   method='fixed_step')
    assert np.abs(run['stretch'] - run['stretch'][0]).max() > 10.0 * amplitude
