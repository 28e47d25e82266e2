"""Boom tip kinematics (docs/model.md section 2) against the position formula itself."""
from __future__ import annotations

import math

import numpy as np
import pytest
from model_helpers import dynamics

from crane_sim.model.params import CraneGeometry
from crane_sim.model.system import parameter_vector, tip_state

A, BETA, D = 0.90, math.radians(60.0), 1.20
HEEL = np.array([0.30, 0.0, 1.50])


def tip_position(q: np.ndarray) -> np.ndarray:
    """Section 2 written out independently: the boom angle from the two pin positions.

    The lower pin A = h + a (cos beta, 0, -sin beta), the upper pin B = h + d u(alpha);
    alpha solves |B - A| = s (the cosine rule), then p_tip = Rz(phi) (h + L u(alpha)).
    """
    phi, s, boom = q[0], q[1], q[2]
    gamma = math.acos((A * A + D * D - s * s) / (2 * A * D))
    alpha = gamma - BETA
    u = np.array([math.cos(alpha), 0.0, math.sin(alpha)])
    pin_a = HEEL + A * np.array([math.cos(BETA), 0.0, -math.sin(BETA)])
    pin_b = HEEL + D * u
    # The cylinder really spans the two pins (1e-12 m: rounding of acos/cos only).
    assert abs(np.linalg.norm(pin_b - pin_a) - s) < 1e-12
    b = HEEL + boom * u
    c, sn = math.cos(phi), math.sin(phi)
    return np.array([c * b[0] - sn * b[1], sn * b[0] + c * b[1], b[2]])


def motion(t: float, q0: np.ndarray, v: np.ndarray, acc: np.ndarray,
           jerk: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A smooth actuator motion q(t) (cubic) with its exact derivatives."""
    return (q0 + v * t + acc * t * t / 2 + jerk * t ** 3 / 6, v + acc * t + jerk * t * t / 2,
            acc + jerk * t)


CASES = [
    # q0 (phi, s, L, l), q', q'' ; an arbitrary jerk makes q'' vary so the FD sees it.
    (np.array([0.0, 1.369277, 2.0, 1.5]), np.array([0.2, 0.0, 0.0, 0.0]),
     np.array([0.4, 0.0, 0.0, 0.0])),
    (np.array([0.7, 1.5, 2.4, 1.5]), np.array([0.0, 0.04, 0.0, 0.0]),
     np.array([0.0, 0.08, 0.0, 0.0])),
    (np.array([-1.3, 1.8, 3.0, 1.0]), np.array([0.3, -0.05, 0.1, 0.1]),
     np.array([-0.4, 0.08, -0.2, 0.2])),
]


@pytest.mark.parametrize('q0, v, acc', CASES)
def test_tip_against_central_differences(q0: np.ndarray, v: np.ndarray,
                                         acc: np.ndarray) -> None:
    p = parameter_vector(dynamics())
    jerk = np.array([0.3, -0.02, 0.05, 0.0])
    h = 1e-4
    # Central differences of the position formula: truncation error h^2/6 |p'''| ~ 1e-8 m/s
    # for the velocity, h^2/12 |p''''| ~ 1e-8 m/s^2 for the acceleration, whose rounding error
    # is eps |p| / h^2 ~ 3e-16 * 3 / 1e-8 ~ 1e-7 m/s^2: tolerances 1e-7 and 1e-5 leave margin.
    for t in (0.0, 0.37, 1.1):
        q, qd, qdd = motion(t, q0, v, acc, jerk)
        out = tip_state(p, q, qd, qdd)
        pos = [tip_position(motion(t + k * h, q0, v, acc, jerk)[0]) for k in (-1, 0, 1)]
        # Position: same formula two ways, rounding only (1e-12 m).
        np.testing.assert_allclose(out[:3], pos[1], rtol=0, atol=1e-12)
        np.testing.assert_allclose(out[3:6], (pos[2] - pos[0]) / (2 * h), rtol=0, atol=1e-7)
        np.testing.assert_allclose(out[6:9], (pos[2] - 2 * pos[1] + pos[0]) / h ** 2,
                                   rtol=0, atol=1e-5)


def test_initial_cylinder_length_for_20_deg() -> None:
    params = dynamics()
    # Section 2: s0 = sqrt(a^2 + d^2 - 2 a d cos 80 deg) = 1.369277 m (printed to 1e-6 m).
    assert params.q0[1] == pytest.approx(1.369277, abs=5e-7)
    assert params.crane.cylinder_length(math.radians(20.0)) == pytest.approx(
        math.sqrt(A * A + D * D - 2 * A * D * math.cos(math.radians(80.0))), abs=1e-15)
    out = tip_state(parameter_vector(params), np.array(params.q0), np.zeros(4), np.zeros(4))
    # The kernel inverts the same cosine rule: alpha0 back to 1e-12 rad.
    assert out[9] == pytest.approx(math.radians(20.0), abs=1e-12)


def test_boom_angle_after_the_luffing_pulse() -> None:
    params = dynamics()
    # The paper's luffing pulse: V = 0.04 m/s from 10 s to 20 s, tr = 0.5 s -> 0.38 m.
    s1 = params.q0[1] + 0.04 * (20.0 - 10.0 - 0.5)
    alpha1 = math.degrees(params.crane.boom_angle(s1))
    # Section 3: "alpha 20 -> about 52 deg"; the exact value is 52.02 deg, 0.1 deg covers it.
    assert alpha1 == pytest.approx(52.0, abs=0.1)
    out = tip_state(parameter_vector(params), np.array([0.0, s1, 2.0, 1.5]), np.zeros(4),
                    np.zeros(4))
    assert math.degrees(out[9]) == pytest.approx(alpha1, abs=1e-10)


@pytest.mark.parametrize('s, sd, sdd', [(1.25, 0.04, 0.08), (1.369277, -0.03, 0.5),
                                        (1.95, 0.1, -0.2)])
def test_law_of_cosines_identities(s: float, sd: float, sdd: float) -> None:
    p = parameter_vector(dynamics())
    out = tip_state(p, np.array([0.0, s, 2.0, 1.5]), np.array([0.0, sd, 0.0, 0.0]),
                    np.array([0.0, sdd, 0.0, 0.0]))
    gamma, gd, gdd = out[9] + BETA, out[10], out[11]
    # The three identities of section 2; the residuals are rounding only (1e-12 in m^2,
    # m^2/s, m^2/s^2 with every term of order 1).
    assert s * s == pytest.approx(A * A + D * D - 2 * A * D * math.cos(gamma), abs=1e-12)
    assert s * sd == pytest.approx(A * D * math.sin(gamma) * gd, abs=1e-12)
    assert sd * sd + s * sdd == pytest.approx(
        A * D * (math.cos(gamma) * gd * gd + math.sin(gamma) * gdd), abs=1e-12)


def test_geometry_round_trip() -> None:
    crane = CraneGeometry((0.3, 0.0, 1.5), A, BETA, D)
    for deg in (-30.0, 0.0, 20.0, 52.0, 75.0):
        # cylinder_length and boom_angle are inverses (1e-12 rad: acos near its ends).
        assert crane.boom_angle(crane.cylinder_length(math.radians(deg))) == pytest.approx(
            math.radians(deg), abs=1e-12)
    assert crane.cylinder_range_m() == pytest.approx((0.30, 2.10), abs=1e-15)
