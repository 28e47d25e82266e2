"""Rope torsion (rope.torsion, crane_sim.model.torsion): the checks of docs/model.md, "Rope
torsion", and the worked example of docs/extending.md.

Body 3 of the paper (1.6 x 0.5 x 0.15625 m, 50 kg) hangs at rest from the centre of its top face
(r_h on the vertical through the centre of mass), the rope vertical (eta = 0, the static
stretch). Yawed by Phi0 about that vertical, it turns about it alone: nothing else is excited,
so with the torsion on the yaw is exactly the damped oscillator J_zz Phi'' + c_t Phi' + k_t Phi
= 0 (u = -e_z, omega . u = -Phi', psi = -Phi), J_zz = m (a^2 + b^2) / 12, and with it off the
yaw stays where it started.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from model_helpers import BODIES, at_rest

from crane_sim.contract import ContractMessages
from crane_sim.errors import ParameterError
from crane_sim.model import kernels as kn
from crane_sim.model.params import DynamicsParams
from crane_sim.model.scenario import load_scenario
from crane_sim.model.stability import check_integrable
from crane_sim.model.system import simulate

PHI0 = 0.2
"""Initial yaw, rad."""
MASS, A, B = 50.0, 1.6, 0.5
J_ZZ = MASS * (A * A + B * B) / 12.0
K_T = 100.0
"""N m/rad: a period 2 pi sqrt(J_zz / k_t) = 2.15 s."""
AT_REST = {'initial_load.eta_m': 0.0, 'initial_load.hook_depth': 'static',
           'initial_load.bryant_angles_rad': [0.0, 0.0, PHI0], 'load.model': 'rigid_body',
           'integrator.rtol': 1e-11, 'integrator.atol': 1e-12}
TOL_RAD = 1e-7
"""Yaw against the closed form: the integration error at rtol 1e-11 over three periods is
below 1e-9 rad; the rest is the rope's static stretch computed to rounding (the axial and
pendulum modes stay at rest to ~1e-12)."""


def body3(**over: object) -> DynamicsParams:
    return load_scenario([BODIES[2]], overrides={**AT_REST, **over}).dynamics


def yaw(params: DynamicsParams, duration_s: float = 6.5) -> tuple[np.ndarray, np.ndarray]:
    run = simulate(params, at_rest(), duration_s=duration_s)
    return run.t, run['phi']


@pytest.mark.parametrize(('coupling', 'rope'), [
    ('full', 'elastic'), ('full', 'rigid'), ('one_way', 'elastic')])
def test_torsion_spring_turns_the_yaw_at_its_frequency(coupling: str, rope: str) -> None:
    t, phi = yaw(body3(**{'load.coupling': coupling, 'rope.model': rope, 'rope.torsion': True,
                          'rope.torsion_stiffness_n_m_per_rad': K_T}))
    omega = math.sqrt(K_T / J_ZZ)
    np.testing.assert_allclose(phi, PHI0 * np.cos(omega * t), rtol=0, atol=TOL_RAD)


def test_torsion_damper_decays_the_yaw() -> None:
    zeta = 0.05
    c_t = 2.0 * zeta * math.sqrt(K_T * J_ZZ)
    t, phi = yaw(body3(**{'load.coupling': 'full', 'rope.torsion': True,
                          'rope.torsion_stiffness_n_m_per_rad': K_T,
                          'rope.torsion_damping_n_m_s_per_rad': c_t}))
    w_n = math.sqrt(K_T / J_ZZ)
    w_d = w_n * math.sqrt(1.0 - zeta * zeta)
    exact = PHI0 * np.exp(-zeta * w_n * t) * (
        np.cos(w_d * t) + zeta / math.sqrt(1.0 - zeta * zeta) * np.sin(w_d * t))
    np.testing.assert_allclose(phi, exact, rtol=0, atol=TOL_RAD)


def test_without_torsion_the_yaw_is_free() -> None:
    t, phi = yaw(body3(**{'load.coupling': 'full'}))
    assert np.abs(phi - PHI0).max() < 1e-9


def test_torsion_without_stiffness_or_damping_changes_no_state() -> None:
    # With k_t = c_t = 0 the moment is -0.0 u and x + -0.0 is x: every column but the
    # torque's is the same to the bit as with the torsion off (the switch adds only M).
    over = {'load.coupling': 'full', 'initial_load.eta_m': 0.5}
    off = simulate(body3(**over), at_rest(), duration_s=1.0).table
    on = simulate(body3(**over, **{'rope.torsion': True}), at_rest(), duration_s=1.0).table
    keep = [i for i, name in enumerate(kn.OUTPUT_COLUMNS) if not name.startswith('rope_torque')]
    assert off[:, keep].tobytes() == on[:, keep].tobytes()
    assert not np.any(off[:, kn.OUTPUTS.slice('rope_torque')])


def test_rope_wrench_carries_the_torsion() -> None:
    params = body3(**{'load.coupling': 'full', 'rope.torsion': True,
                      'rope.torsion_stiffness_n_m_per_rad': K_T})
    run = simulate(params, at_rest(), duration_s=0.1)
    torque = run.table[0, kn.OUTPUTS.slice('rope_torque')]
    # Yawed by +Phi0 about +z: the spring turns it back, M = -k_t Phi0 e_z.
    np.testing.assert_allclose(torque, [0.0, 0.0, -K_T * PHI0], rtol=0, atol=1e-9)
    wrench = ContractMessages(params).state(0, run.table[0])['rope/wrench']['wrench']
    assert [wrench['torque'][c] for c in 'xyz'] == [float(v) for v in torque]
    off = body3(**{'load.coupling': 'full'})
    plain = simulate(off, at_rest(), duration_s=0.1).table[0]
    assert ContractMessages(off).state(0, plain)['rope/wrench']['wrench']['torque'] == {
        'x': 0.0, 'y': 0.0, 'z': 0.0}


@pytest.mark.parametrize(('over', 'named'), [
    ({'load.model': 'particle'}, 'load.model = particle'),
    ({'load.coupling': 'full', 'load.suspension': 'four_slings', 'slings.length_m': 1.0},
     'load.suspension = four_slings'),
    ({'rope.torsion_stiffness_n_m_per_rad': -1.0}, 'rope.torsion_stiffness_n_m_per_rad')])
def test_refusals_name_the_parameter(over: dict[str, object], named: str) -> None:
    with pytest.raises(ParameterError, match=named):
        body3(**{'rope.torsion': True, **over})


def test_a_stiff_torsion_is_refused_for_the_fixed_step() -> None:
    # sqrt(k_t / J_zz) = 9.2e3 1/s against h = 1 ms: RK4 needs h omega <= 2 sqrt 2.
    over = {'load.coupling': 'full', 'rope.torsion': True,
            'rope.torsion_stiffness_n_m_per_rad': 1e9}
    with pytest.raises(ParameterError, match="rope.torsion_stiffness_n_m_per_rad = 1000000000.0 "
                       "N m/rad: the rope's torsion .* substeps >= "):
        check_integrable(DynamicsParams.from_parameters(
            {**AT_REST, 'load.size_m': [A, B, 0.15625], **over}))
