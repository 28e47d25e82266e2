"""The RK4 stability bound (crane_sim.model.stability) against RK4 itself, and the cost limits."""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest
from model_helpers import CONFIG, K_ROPE, MASS, G, at_rest, dynamics

from crane_sim.errors import ParameterError
from crane_sim.model import kernels as kn
from crane_sim.model import stability
from crane_sim.model.enums import Orientation
from crane_sim.model.scenario import load_scenario
from crane_sim.model.stability import rk4_gain
from crane_sim.model.system import simulate


def test_growth_factor_of_rk4() -> None:
    # RK4's region meets the negative real axis at -2.785 and the imaginary axis at 2.828.
    assert rk4_gain(-2.78) < 1.0 < rk4_gain(-2.79)
    assert rk4_gain(2.82j) <= 1.0 < rk4_gain(2.84j)


def test_single_rope_bound_is_the_rope_mode() -> None:
    # The particle on the rope: the stiffest mode is axial, omega = sqrt(k/m), damping
    # c/(2m); the bound follows from it alone.
    params = dynamics(**{'load__model': 'particle'})
    omega = math.sqrt(K_ROPE / MASS)
    eigen = np.linalg.eigvals(stability.jacobian(params))
    assert np.abs(eigen).max() == pytest.approx(omega, rel=1e-6)
    lam = complex(-500.0 / (2 * MASS), math.sqrt(omega ** 2 - (500.0 / (2 * MASS)) ** 2))
    h = stability.rk4_max_step(params)
    # On the boundary of RK4's region (to the finite-difference Jacobian's ~1e-8).
    assert rk4_gain(h * lam) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize('factor', [0.95, 1.05])
def test_four_slings_rk4_is_stable_just_below_the_bound(factor: float) -> None:
    # Hanging at rest with a small swing, one RK4 step per output. Just inside the bound the
    # rope and sling tensions follow the swing (about 1.5 %); just outside it the stiff block
    # mode grows until the slings go slack and chatter (the tension-only law bounds it).
    base = dynamics(**{'load__coupling': 'full', 'load__suspension': 'four_slings',
                       'initial_load__hook_depth': 'static', 'initial_load__eta_m': 0.05})
    h_max = stability.rk4_max_step(base)
    assert 0.005 < h_max < 0.02
    params = dataclasses.replace(base, rate_hz=1.0 / (factor * h_max), substeps=1)
    run = simulate(params, at_rest(), duration_s=20.0, method='fixed_step')
    assert run.status == kn.OK
    slings = np.column_stack([run[f'sling_tension_{i}'] for i in range(1, 5)])
    weight = (MASS + 5.0) * G
    if factor < 1.0:
        assert 0.95 * weight < run['tension'].min() <= run['tension'].max() < 1.05 * weight
        assert slings.min() > 0.9 * MASS * G / 4
    else:
        assert slings.min() == 0.0


def test_required_substeps_for_the_shipped_four_slings() -> None:
    params = dynamics(**{'load__coupling': 'full', 'load__suspension': 'four_slings'})
    need = stability.required_substeps(params)
    # 50 Hz: 20 ms per output step over SAFETY x ~9.9 ms.
    assert need == math.ceil(0.02 / (stability.SAFETY * stability.rk4_max_step(params)))
    assert need == 3


def test_unstable_substeps_are_refused_with_the_reason() -> None:
    """The builders' check refuses four slings at substeps the node's RK4 cannot integrate."""
    slung = {'load__coupling': 'full', 'load__suspension': 'four_slings'}
    with pytest.raises(ParameterError) as err:
        stability.check_integrable(dynamics(**slung, substeps=2))
    message = str(err.value)
    assert 'substeps = 2' in message and 'allowed: substeps >= 3' in message
    stability.check_substeps(dynamics(**slung, substeps=3))


def test_bryant_and_quaternion_agree_on_four_slings() -> None:
    sc = load_scenario([CONFIG / 'scenarios' / 'four_slings_body_1.yaml'])
    bryant = dataclasses.replace(sc.dynamics, load=dataclasses.replace(
        sc.dynamics.load, orientation=Orientation.BRYANT))
    a = simulate(sc.dynamics, sc.cycle, duration_s=20.0)
    b = simulate(bryant, sc.cycle, duration_s=20.0)
    assert a.status == b.status == kn.OK
    # Two formulations of the same motion, rtol 1e-9 each: agree to integration error
    # (measured 4e-13 m at the hook, 5e-8 N in the slings over 20 s).
    assert np.abs(a.vector('hook') - b.vector('hook')).max() < 1e-9
    assert np.abs(a['sling_tension_1'] - b['sling_tension_1']).max() < 1e-5


def test_a_run_of_absurd_cost_is_refused_before_it_runs() -> None:
    """Issue 18: rate_hz 1e4 with 1e4 substeps asks for 5e9 RK4 steps over the 50 s cycle."""
    sc = load_scenario([CONFIG / 'paper_cycle.yaml'],
                       overrides={'rate_hz': 1e4, 'substeps': 10000})
    start = time.perf_counter()
    with pytest.raises(ParameterError) as info:
        simulate(sc.dynamics, sc.cycle, method='fixed_step')
    assert time.perf_counter() - start < 1.0   # refused, not started
    message = str(info.value)
    for said in ('cycle_duration_s = 50 s', 'rate_hz = 10000 Hz', 'substeps = 10000',
                 '5e+09 RK4 steps', f'({stability.MAX_RK4_STEPS:.0e}', 'allowed: at most'):
        assert said in message, message
    with pytest.raises(ParameterError, match='--duration = 5 s'):
        simulate(sc.dynamics, sc.cycle, duration_s=5.0, method='fixed_step')
    # The adaptive integrator takes no RK4 steps: the same set runs (a short piece of it).
    assert simulate(sc.dynamics, sc.cycle, duration_s=0.01).status == kn.OK
    # The limit itself: one step fewer than the limit allows runs, one more is refused.
    params = dataclasses.replace(sc.dynamics, substeps=20)
    longest_ns = stability.MAX_RK4_STEPS // 20 * params.step_ns
    stability.check_run_cost(params, longest_ns, 1.0)
    with pytest.raises(ParameterError):
        stability.check_run_cost(params, longest_ns + params.step_ns, 1.0)


def test_a_node_of_absurd_cost_per_simulated_second_is_refused() -> None:
    sc = load_scenario([CONFIG / 'paper_cycle.yaml'],
                       overrides={'rate_hz': 1e4, 'substeps': 10000})
    with pytest.raises(ParameterError) as info:
        stability.check_node_cost(sc.dynamics)
    message = str(info.value)
    assert 'rate_hz = 10000 Hz and substeps = 10000' in message
    assert '1e+08 RK4 steps per simulated second' in message and 'substeps <= 100' in message
    from crane_sim.nodes.dynamics import startable  # what the node builds its stepper with
    with pytest.raises(ParameterError, match='per simulated second'):
        startable(sc.dynamics)
    # The defaults: 1,000 steps per simulated second; a one-hour run at 50 Hz, offline or a
    # paced node, fits inside both limits with room to spare.
    default = load_scenario([CONFIG / 'paper_cycle.yaml']).dynamics
    stability.check_node_cost(default)
    stability.check_run_cost(default, 3600 * 10 ** 9, 3600.0)
    assert default.rate_hz * default.substeps * 1000 == stability.MAX_RK4_STEPS_PER_S
