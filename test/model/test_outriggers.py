"""The crane on its outriggers (stability.*): the checks of docs/model.md, "The crane on its
outriggers"."""
from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from model_helpers import CONFIG, PAPER, REPO, at_rest, dynamics

from crane_sim.bag.reader import BagReader
from crane_sim.errors import ParameterError, TippingError
from crane_sim.model import drives, outriggers
from crane_sim.model import kernels as kn
from crane_sim.model.commanded import simulate_commands
from crane_sim.model.outputs import OUTPUTS
from crane_sim.model.params import DutyCycle
from crane_sim.model.profiles import actuator_state
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import CraneSimulator, Trajectory, parameter_vector, simulate
from crane_sim.runs.offline import FAILURE_KEY

STABILITY = OUTPUTS.slice('pad_force').start
HEAVY = CONFIG / 'scenarios' / 'heavy_lift_over_side.yaml'


def test_worked_value_at_t0_of_the_paper_cycle() -> None:
    # The section's worked value, printed to 5 or 6 significant digits: compared to half a
    # unit of the last printed digit (0.005 N, 5e-6 m).
    sc = load_scenario([PAPER])
    run = simulate(sc.dynamics, sc.cycle, duration_s=0.04)
    row = run.table[0]
    # The rope starts unstretched: T = 0 up to the rounding of the initial hook (2e-11 N).
    assert abs(run['tension'][0]) < 1e-9
    assert row[OUTPUTS.slice('support_load')][0] == pytest.approx(6033.15, abs=0.005)
    np.testing.assert_allclose(row[OUTPUTS.slice('cop')], [-0.15825, -0.00311], atol=5e-6)
    np.testing.assert_allclose(row[OUTPUTS.slice('pad_force')],
                               [1304.16, 1701.98, 1712.42, 1314.60], atol=0.005)
    assert run['tipping_margin'][0] == pytest.approx(0.89689, abs=5e-6)
    assert outriggers.EDGES[int(run['critical_edge'][0]) - 1] == '3-4'
    assert run['tipping_load'][0] == pytest.approx(8367.03, abs=0.005)
    assert abs(run['utilisation'][0]) < 1e-12


@pytest.mark.parametrize('method', ['adaptive', 'fixed_step'])
def test_other_outputs_bit_identical_with_stability_off(method: str) -> None:
    # One-way: switching the outputs off changes no other column by a bit, and leaves the
    # stability columns zero.
    on = load_scenario([PAPER], overrides={'load.coupling': 'full'})
    off = load_scenario([PAPER], overrides={'load.coupling': 'full',
                                            'stability.outputs': False})
    a = simulate(on.dynamics, on.cycle, duration_s=3.0, method=method)
    b = simulate(off.dynamics, off.cycle, duration_s=3.0, method=method)
    np.testing.assert_array_equal(a.table[:, :STABILITY], b.table[:, :STABILITY])
    assert not np.any(b.table[:, STABILITY:])
    assert np.all(a.table[:, OUTPUTS.slice('support_load')] > 0.0)


# --- helpers: section 11 in plain numpy, from its formulas (independent of the kernels) ---

G = 9.81
PADS = np.array([[1.2, 0.9], [-1.2, 0.9], [-1.2, -0.9], [1.2, -0.9]])
PART_MASS = np.array([400.0, 160.0, 30.0, 15.0, 10.0])
HEEL = np.array([0.30, 0.0, 1.50])
A_PIN, BETA, D_PIN = 0.90, math.radians(60.0), 1.20


def _rz(phi: float) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def parts_positions(q: np.ndarray) -> np.ndarray:
    """The five parts' positions (5, 3), world, m, at the pose q (section 11's table)."""
    phi, s, boom = q[0], q[1], q[2]
    alpha = math.acos((A_PIN ** 2 + D_PIN ** 2 - s * s) / (2 * A_PIN * D_PIN)) - BETA
    u = np.array([math.cos(alpha), 0.0, math.sin(alpha)])
    pin_a = HEEL + A_PIN * np.array([math.cos(BETA), 0.0, -math.sin(BETA)])
    in_p = [np.array([-0.40, 0.0, 1.10]), HEEL + 0.90 * u, HEEL + (boom - 0.80) * u,
            0.5 * (pin_a + HEEL + D_PIN * u)]
    rz = _rz(phi)
    return np.array([[-0.25, 0.0, 0.40]] + [rz @ r for r in in_p])


def tip_position(q: np.ndarray) -> np.ndarray:
    alpha = math.acos((A_PIN ** 2 + D_PIN ** 2 - q[1] ** 2) / (2 * A_PIN * D_PIN)) - BETA
    return _rz(q[0]) @ (HEEL + q[2] * np.array([math.cos(alpha), 0.0, math.sin(alpha)]))


def parts_accelerations(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                        h: float = 1e-3) -> np.ndarray:
    """The parts' accelerations (5, 3) by a central difference of order h^4 along the
    motion q(t) = q + qd t + qdd t^2 / 2 (a polynomial: exact q'' at t = 0)."""
    def at(t: float) -> np.ndarray:
        return parts_positions(q + qd * t + 0.5 * qdd * t * t)
    return (-at(2 * h) + 16 * at(h) - 30 * at(0.0) + 16 * at(-h) - at(-2 * h)) / (12 * h * h)


def support(q: np.ndarray, acc: np.ndarray, pull: np.ndarray) -> tuple[float, np.ndarray]:
    """W (N) and p (2,) m of the parts at q with accelerations acc (5, 3) and the rope's pull
    on the tip (3,), N."""
    r = parts_positions(q)
    f_i = PART_MASS[:, None] * (np.array([0.0, 0.0, -G]) - acc)
    tip = tip_position(q)
    force = f_i.sum(axis=0) + pull
    moment = np.cross(r, f_i).sum(axis=0) + np.cross(tip, pull)
    w = -force[2]
    return w, np.array([moment[1] / w, -moment[0] / w])


def pads_of(w: float, p: np.ndarray) -> np.ndarray:
    """R_1..R_4 (N) by the section's two forms: four pads in the kern, else three."""
    x_o, y_o = 1.2, 0.9
    if abs(p[0]) / x_o + abs(p[1]) / y_o <= 1.0:
        return w / 4 * (1 + p[0] * PADS[:, 0] / x_o ** 2 + p[1] * PADS[:, 1] / y_o ** 2)
    return three_pads(w, p)


def three_pads(w: float, p: np.ndarray) -> np.ndarray:
    """The three-pad form: barycentric coordinates of p in the triangle of the pads but the
    one opposite p's quadrant."""
    quadrant = np.array([np.sign(p[0]) or 1.0, np.sign(p[1]) or 1.0])
    lifted = int(np.argmin(PADS @ quadrant))
    keep = [j for j in range(4) if j != lifted]
    tri = np.vstack([PADS[keep].T, np.ones(3)])
    out = np.zeros(4)
    out[keep] = w * np.linalg.solve(tri, np.array([p[0], p[1], 1.0]))
    return out


def four_pads(w: float, p: np.ndarray) -> np.ndarray:
    return w / 4 * (1 + p[0] * PADS[:, 0] / 1.2 ** 2 + p[1] * PADS[:, 1] / 0.9 ** 2)


def at_rest_particle(**over: object) -> tuple[object, object]:
    """The paper's crane at rest, a particle on its static stretch straight below the tip."""
    flat = {'load.model': 'particle', 'initial_load.eta_m': 0.0,
            'initial_load.hook_depth': 'static', **over}
    return dynamics(**{k.replace('.', '__'): v for k, v in flat.items()}), at_rest()


def test_static_equilibrium_carries_every_weight() -> None:
    # Crane and load at rest, the load hanging still on its static stretch: the pads carry
    # g (sum m_i + m) (to 1e-9 relative: the static stretch puts T = m g to rounding), and p
    # is the projection of the common centre of gravity (to 1e-9 m).
    for mass in (50.0, 240.0):
        params, cycle = at_rest_particle(**{'load.mass_kg': mass})
        run = simulate(params, cycle, duration_s=0.2)
        total = PART_MASS.sum() + mass
        w = run['support_load']
        np.testing.assert_allclose(run.vector('pad_force').sum(axis=1), G * total, rtol=1e-9)
        np.testing.assert_allclose(w, G * total, rtol=1e-9)
        q = np.array(params.q0)
        r = parts_positions(q)
        centre = (PART_MASS @ r[:, :2] + mass * tip_position(q)[:2]) / total
        np.testing.assert_allclose(run.vector('cop'), np.tile(centre, (len(w), 1)), atol=1e-9)


def test_symmetry_with_the_boom_along_x() -> None:
    # Boom along +x, at rest, load below the tip: R_1 = R_4, R_2 = R_3 (to 1e-9 relative:
    # p_y is zero to rounding) and p_y = 0.
    params, cycle = at_rest_particle()
    run = simulate(params, cycle, duration_s=0.2)
    r = run.vector('pad_force')
    np.testing.assert_allclose(r[:, 0], r[:, 3], rtol=1e-9)
    np.testing.assert_allclose(r[:, 1], r[:, 2], rtol=1e-9)
    np.testing.assert_allclose(run['cop_y'], 0.0, atol=1e-12)
    assert np.all(r[:, 0] != r[:, 1])     # front and rear pads do differ


@pytest.mark.parametrize('quadrant', [(1, 1), (-1, 1), (-1, -1), (1, -1)])
def test_kern_edge_four_and_three_pad_forms_agree(quadrant: tuple[int, int]) -> None:
    # On the diamond |p_x|/x_o + |p_y|/y_o = 1 both forms give the same forces, the pad
    # opposite p's quadrant carries zero, all are >= 0; just outside the kern the three-pad
    # form is used (the compiled pad_forces against the numpy forms, to 1e-9 W).
    p_vec = parameter_vector(dynamics())
    w = 6000.0
    out = np.zeros(4)
    for frac in np.linspace(0.05, 0.95, 7):
        p = np.array([quadrant[0] * 1.2 * frac, quadrant[1] * 0.9 * (1 - frac)])
        four, three = four_pads(w, p), three_pads(w, p)
        np.testing.assert_allclose(four, three, atol=1e-9 * w)
        outriggers.pad_forces(p_vec, w, p[0], p[1], out)
        np.testing.assert_allclose(out, four, atol=1e-9 * w)
        assert np.min(out) >= -1e-9 * w
        lifted = int(np.argmin(PADS @ np.array(quadrant, dtype=float)))
        assert abs(out[lifted]) < 1e-9 * w
        beyond = p * 1.05
        outriggers.pad_forces(p_vec, w, beyond[0], beyond[1], out)
        np.testing.assert_allclose(out, three_pads(w, beyond), atol=1e-9 * w)
        assert out[lifted] == 0.0 and np.all(out >= 0.0)


def test_pad_moments_equal_the_load_moment_in_every_state() -> None:
    # sum R_j = W and sum R_j p_j = W p in every row of the paper's cycle (full coupling) and of
    # the heavy lift up to the tipping step (four and three pads); to 1e-9 W (m for moments).
    runs = [simulate(*_scenario([PAPER], {'load.coupling': 'full'}), duration_s=20.0)]
    try:
        simulate(*_scenario([HEAVY], {}))
    except TippingError as err:
        runs.append(err.trajectory)
    for run in runs:
        r, w, cop = run.vector('pad_force'), run['support_load'], run.vector('cop')
        standing = run['tipping_margin'] >= 0.0
        np.testing.assert_allclose(r.sum(axis=1), w, rtol=1e-9)
        moments = r @ PADS
        np.testing.assert_allclose(moments[standing], (w[:, None] * cop)[standing],
                                   atol=1e-9 * w.max())
    assert np.any(runs[1].vector('pad_force')[:-1].min(axis=1) == 0.0)   # three pads too


def _scenario(files: list[Path], over: dict[str, object]) -> tuple[object, object]:
    sc = load_scenario(files, overrides=over)
    return sc.dynamics, sc.cycle


@pytest.mark.parametrize('q', [(0.0, 1.369277, 2.0, 1.5), (1.2, 1.60, 2.9, 1.5),
                               (2.4, 1.25, 3.1, 2.0)])
def test_static_tipping_load_by_bisection(q: tuple[float, ...]) -> None:
    # The parts at rest under gravity and a vertical force P at the tip: bisect P for d = 0 and
    # compare with P_tip (to 1e-9 relative, 60 halvings of [0, 1e6] N); at P_tip, d = 0 to the
    # rounding (1e-12 m).
    p_vec = parameter_vector(dynamics())
    qa, zero = np.array(q), np.zeros(4)
    row = np.zeros(kn.N_OUT)
    tip = tip_position(qa)

    def margin(force: float) -> float:
        outriggers.fill(p_vec, qa, zero, zero, tip, force, tip - np.array([0.0, 0.0, 1.0]),
                        row, STABILITY)
        return float(row[kn.COLUMN['tipping_margin']])

    low, high = 0.0, 1e6
    assert margin(low) > 0.0 > margin(high)
    for _ in range(60):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if margin(mid) > 0.0 else (low, mid)
    p_tip = outriggers.tipping_load(p_vec, qa)
    assert p_tip == pytest.approx(0.5 * (low + high), rel=1e-9)
    assert abs(margin(p_tip)) < 1e-12


def test_tipping_load_is_infinite_with_the_tip_inside() -> None:
    # Boom steep and short: the tip above the rectangle, no vertical tip force tips the crane.
    p_vec = parameter_vector(dynamics())
    assert outriggers.tipping_load(p_vec, np.array([0.0, 1.95, 1.8, 1.5])) == math.inf


def test_parts_accelerations_against_finite_differences() -> None:
    # The compiled parts' accelerations (exact from q, q', q'') against a fourth-order central
    # difference of the numpy positions (h = 1 ms: truncation ~ h^4 q^(6), rounding ~ 1e-16 /
    # h^2 = 1e-10 m/s^2): agree to 1e-7 m/s^2; the positions to 1e-12 m.
    p_vec = parameter_vector(dynamics())
    rng = np.random.default_rng(25)
    pos, acc = np.zeros((5, 3)), np.zeros((5, 3))
    for _ in range(20):
        q = np.array([rng.uniform(-3, 3), rng.uniform(1.25, 1.95), rng.uniform(1.8, 3.2), 1.5])
        qd = rng.uniform(-0.3, 0.3, 4)
        qdd = rng.uniform(-0.5, 0.5, 4)
        outriggers.parts(p_vec, q, qd, qdd, pos, acc)
        np.testing.assert_allclose(pos, parts_positions(q), atol=1e-12)
        np.testing.assert_allclose(acc, parts_accelerations(q, qd, qdd), atol=1e-7)
        # The boom fly section's point c + r u(alpha) with r = L is the tip: same as the
        # tip's acceleration of crane_kinematics, to rounding.
        kin = np.zeros(12)
        kn.crane_kinematics(p_vec, q, qd, qdd, kin)
        out = np.zeros(6)
        alpha = np.zeros(3)
        outriggers.boom_angle(p_vec, q, qd, qdd, alpha)
        outriggers.platform_point(q, qd, qdd, *HEEL, q[2], qd[2], qdd[2], math.cos(alpha[0]),
                                  math.sin(alpha[0]), alpha[1], alpha[2], out)
        np.testing.assert_allclose(out[3:], kin[6:9], atol=1e-12)


LOAD_MODELS = {
    'particle': {'load.model': 'particle'},
    'one_way': {'load.coupling': 'one_way'},
    'full': {'load.coupling': 'full'},
    'four_slings': {'load.coupling': 'full', 'load.suspension': 'four_slings',
                    'substeps': 10},
    'rigid_rope': {'load.model': 'particle', 'rope.model': 'rigid'},
}


@pytest.mark.parametrize('model', sorted(LOAD_MODELS))
def test_every_other_output_bit_identical_per_load_model(model: str) -> None:
    # Every load model and suspension, adaptive: the stability outputs off change no other
    # column by a bit, and are zero; on, they are filled (W > 0 in every row).
    over = LOAD_MODELS[model]
    a = simulate(*_scenario([PAPER], over), duration_s=2.0)
    b = simulate(*_scenario([PAPER], {**over, 'stability.outputs': False}), duration_s=2.0)
    np.testing.assert_array_equal(a.table[:, :STABILITY], b.table[:, :STABILITY])
    assert not np.any(b.table[:, STABILITY:])
    assert np.all(a['support_load'] > 0.0)


def test_rope_pull_is_the_tension_along_the_rope() -> None:
    # F_tip = T u_r: the pads' friction is the horizontal load, which at rest is the rope's
    # horizontal pull alone (the parts do not move): T u_r's x, y to 1e-9 N, per load model.
    for model in ('particle', 'full', 'four_slings', 'rigid_rope'):
        params, cycle = _scenario([PAPER], {**LOAD_MODELS[model], 'initial_load.eta_m': 0.3})
        run = simulate(params, at_rest(), duration_s=0.5)
        rope = run.vector('block') - run.vector('tip')
        u_r = rope / np.linalg.norm(rope, axis=1)[:, None]
        pull = run['tension'][:, None] * u_r
        np.testing.assert_allclose(run.vector('pad_friction'), -pull[:, :2], atol=1e-9)
        assert np.max(np.abs(pull[:, 0])) > 10.0


def _limiter_p(**over: object) -> np.ndarray:
    flat = {'stability.limiter': True, **over}
    return parameter_vector(dynamics(**{k.replace('.', '__'): v for k, v in flat.items()}))


# A pose with the tip over the side's pads (slew 60 deg, boom 2.9 m out): P_tip finite.
POSE = np.array([math.radians(60.0), 1.45, 2.9, 1.5])
MOVES = [  # actuator, rate raising u (P_tip smaller after it), rate lowering it
    (0, 0.1, -0.1),       # slewing towards the side (+y, the short pad spacing)
    (1, -0.04, 0.04),     # luffing down (cylinder shorter: the tip goes out)
    (2, 0.1, -0.1),       # telescope out
    (3, -0.1, 0.1),       # winch: hoisting (l' < 0) raises it, paying out does not
]


@pytest.mark.parametrize('actuator,raising,lowering', MOVES)
def test_limiter_cuts_a_move_that_raises_u_and_passes_one_that_lowers_it(
        actuator: int, raising: float, lowering: float) -> None:
    p = _limiter_p()
    dt = 0.02
    if actuator != 3:
        moved = POSE.copy()
        moved[actuator] += raising * dt
        assert outriggers.tipping_load(p, moved) < outriggers.tipping_load(p, POSE)
    for rate, cut in ((raising, True), (lowering, False)):
        command = np.zeros(4)
        command[actuator] = rate
        mask = drives.limit_load_moment(p, POSE, 1.02, command, dt)
        assert bool(mask & (1 << actuator)) is cut
        assert command[actuator] == (0.0 if cut else rate)
        # Below the limit (and the limiter inactive) nothing is cut.
        p_quiet = _limiter_p()
        command[actuator] = rate
        assert drives.limit_load_moment(p_quiet, POSE, 0.9, command, dt) == 0
        assert command[actuator] == rate


def test_limiter_hysteresis() -> None:
    # Active from u >= 1.0, until u < 1.0 - 0.05; a hoisting command shows the state.
    p = _limiter_p()
    states = []
    for u in (0.99, 1.0, 0.97, 0.9501, 0.9499, 0.99, 1.0):
        command = np.array([0.0, 0.0, 0.0, -0.1])
        states.append(bool(drives.limit_load_moment(p, POSE, u, command, 0.02)))
    assert states == [False, True, True, True, False, False, True]
    # Off, it never acts.
    p_off = parameter_vector(dynamics())
    command = np.array([0.1, -0.04, 0.1, -0.1])
    assert drives.limit_load_moment(p_off, POSE, 5.0, command, 0.02) == 0
    np.testing.assert_array_equal(command, [0.1, -0.04, 0.1, -0.1])


def test_limiter_cut_brakes_within_max_accel() -> None:
    # The heavy lift with the limiter: where it first cuts the slew, the slew rate falls at
    # the slewing drive's max_accel (1 rad/s^2: 0.02 rad/s per 20 ms step) to rest, and the
    # crane stands; the limiter's log and the column agree.
    params, cycle = _scenario([HEAVY], {'stability.limiter': True})
    run = simulate(params, cycle, max_accel=np.array([1.0, 0.4, 1.0, 2.0]))
    log = run.limiter
    assert log is not None and log.cut_steps[0] > 0 and sum(log.cut_steps[1:]) == 0
    first = int(np.searchsorted(run.t, log.first_cut_s[0] - 1e-9))
    rate = run['slew_rate'][first:first + 8]
    assert rate[0] == pytest.approx(0.1, abs=1e-12)
    np.testing.assert_allclose(np.diff(rate)[:5], -0.02, atol=1e-12)
    assert np.all(run['tipping_margin'] > 0.0)
    # A row's limiter_active is the state decided there for the step it starts (the last
    # row's: the state it ends in).
    active = run['limiter_active'][:-1] == 1.0
    assert active.sum() * 0.02 == pytest.approx(log.active_s(), abs=1e-9)
    assert run.t[np.argmax(active)] == pytest.approx(log.active_intervals[0][0], abs=1e-9)


def test_heavy_lift_tips_about_edge_1_2_between_27_58_and_27_60_s() -> None:
    # Section 11's acceptance figures: without the limiter the run stops at the step where
    # d < 0, between 27.58 and 27.60 s, about edge 1-2 at a slew near 70.7 deg (to 0.1 deg);
    # the error keeps every row up to and including it.
    with pytest.raises(TippingError) as caught:
        simulate(*_scenario([HEAVY], {}))
    err = caught.value
    assert 27.58 < err.t_s <= 27.60 and err.edge == '1-2' and err.pads == (1, 2)
    assert err.outside_m > 0.0
    run = err.trajectory
    assert run.t[-1] == err.t_s and run['tipping_margin'][-1] < 0.0
    assert np.all(run['tipping_margin'][:-1] >= 0.0)
    assert math.degrees(run['slew'][-1]) == pytest.approx(70.7, abs=0.1)
    assert str(err).startswith('the crane tips at t = 27.600 s about edge 1-2 (pads 1 and 2)')
    # u is still near 1.1 when it tips: why the margin stands beside the utilisation.
    assert 1.0 < run['utilisation'][-1] < 1.2


def test_heavy_lift_stands_with_the_limiter() -> None:
    # With the limiter: the slew stopped near 60.9 deg (to 0.2 deg), the least margin about
    # 6 cm (to 1 cm).
    params, cycle = _scenario([HEAVY], {'stability.limiter': True})
    run = simulate(params, cycle)
    assert math.degrees(run['slew'][-1]) == pytest.approx(60.9, abs=0.2)
    assert run['tipping_margin'].min() == pytest.approx(0.06, abs=0.01)
    assert run.limiter is not None and 'slew cut' in run.limiter.describe()


def test_a_tipped_start_is_refused_before_running() -> None:
    # The paper's literal start (8.1 kN on the tip) with the stability outputs on.
    with pytest.raises(ParameterError, match='the initial state tips the crane.*edge 4-1'):
        simulate(*_scenario([PAPER, CONFIG / 'paper_literal_start.yaml'],
                            {'stability.outputs': True}))


@pytest.mark.parametrize('name,value,allowed', [
    ('stability.pad_x_m', 0.15, 'not inside the pads'),
    ('stability.pad_y_m', 0.0, r'allowed: a number in \(0'),
    ('stability.carrier_mass_kg', -1.0, 'out of range'),
    ('stability.boom_fly_mass_kg', math.nan, 'not finite'),
    ('stability.superstructure_mass_kg', math.inf, 'not finite'),
    ('stability.rated_fraction', 0.0, r'allowed: a number in \(0, 1\]'),
    ('stability.rated_fraction', 1.01, 'out of range'),
    ('stability.limit', 0.0, 'allowed: a number in'),
    ('stability.hysteresis', -0.01, 'out of range'),
    ('stability.hysteresis', 1.0, 'not below stability.limit'),
])
def test_bad_stability_input_is_refused(name: str, value: float, allowed: str) -> None:
    # Each refused on loading, before anything runs, naming the parameter and what is allowed.
    with pytest.raises(ParameterError, match=allowed) as caught:
        load_scenario([PAPER], overrides={name: value})
    assert name in str(caught.value) or 'pad_x_m' in str(caught.value)


def test_crane_sim_simulate_stops_at_the_tipping_step(tmp_path: Path) -> None:
    # As a user runs it: the heavy lift through `python -m crane_sim.cli simulate` in a
    # subprocess: one error line on stderr naming the time, the edge, its pads and how far
    # outside; exit status 1; the CSV and the bag keep every row up to the tipping step.
    out = tmp_path / 'out'
    done = subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'simulate', str(HEAVY),
                           '--output', str(out), '--csv', '--duration', '28.0'],
                          capture_output=True, text=True, timeout=600,
                          env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert done.returncode == 1, done.stderr
    errors = [line for line in done.stderr.splitlines() if 'error' in line]
    assert len(errors) == 1
    assert re.fullmatch(r'crane-sim: error: the crane tips at t = 27\.600 s about edge 1-2 '
                        r'\(pads 1 and 2\): the centre of pressure is 0\.00\d\d m outside the '
                        r'support rectangle', errors[0]), errors[0]
    table = np.genfromtxt(out / 'trajectory.csv', delimiter=',', names=True)
    assert len(table) == 1381 and table['t_s'][-1] == pytest.approx(27.6, abs=1e-9)
    assert table['tipping_margin'][-1] < 0.0 <= table['tipping_margin'][:-1].min()
    with BagReader(out / 'bag') as bag:
        failure = yaml.safe_load(bag.metadata.custom_data[FAILURE_KEY])
        assert 'tips at t = 27.600 s' in failure['reason']
        assert sum(1 for _ in bag.messages(topics=['/joint_states'])) == 1381
        # The tipping step's diagnostics (ERROR) carry the line.
        last = list(bag.messages(topics=['/diagnostics']))[-1]
        assert last.log_time_ns == 27_600_000_000 and b'the crane tips at t = 27.600' in last.cdr
    assert 'up to the tipping step' in done.stdout


def independent_pad_forces(run: Trajectory, cycle: DutyCycle, q0: tuple[float, ...],
                           rows: slice) -> np.ndarray:
    """R_1..R_4 (n, 4) of the rows, from the rows' q, q' and tension, the rope's end and the
    tip only, by this file's numpy reimplementation of section 11: q'' the left limit of the
    duty cycle's pulses (the step ending at a breakpoint; at t = 0 the first step's)."""
    index = np.arange(len(run.t))[rows]
    out = np.zeros((len(index), 4))
    for n, k in enumerate(index):
        t = run.t[k]
        q, qd = run.vector('q')[k], run.vector('q_rate')[k]
        qdd = actuator_state(cycle, q0, t - 1e-7 if t > 0.0 else 0.0)[2]
        rope = run.vector('block')[k] - run.vector('tip')[k]
        pull = run['tension'][k] * rope / np.linalg.norm(rope)
        w, p = support(q, parts_accelerations(q, qd, qdd), pull)
        out[n] = pads_of(w, p)
    return out


@pytest.mark.parametrize('coupling', ['full', 'one_way'])
def test_paper_cycle_pad_forces_agree_with_an_independent_computation(coupling: str) -> None:
    # Body 1 over the whole 50 s cycle: the compiled pad forces against the numpy ones (their
    # parts' accelerations by finite differences, 1e-7 m/s^2 on 615 kg: 1e-4 N), to 1e-3 N
    # (0.1 mN: far below the 0.01 N the section's figures are given to). The cycle's least
    # margin and greatest utilisation (section 11: about 0.67 m and 18 % for full coupling).
    params, cycle = _scenario([PAPER, CONFIG / 'loads' / 'paper_body_1.yaml'],
                              {'load.coupling': coupling})
    run = simulate(params, cycle)
    rows = slice(None)   # every row, the profile's breakpoints (left limits there) included
    mine = run.vector('pad_force')[rows]
    np.testing.assert_allclose(mine, independent_pad_forces(run, cycle, params.q0, rows),
                               atol=1e-3)
    least, most = run['tipping_margin'].min(), run['utilisation'].max()
    print(f'{coupling}: least margin {least:.4f} m at {run.t[np.argmin(run["tipping_margin"])]}'
          f' s, greatest utilisation {most:.4f} at {run.t[np.argmax(run["utilisation"])]} s')
    if coupling == 'full':
        assert least == pytest.approx(0.67, abs=0.01)
        assert most == pytest.approx(0.18, abs=0.01)


def _heavy_commands() -> tuple[object, np.ndarray, np.ndarray]:
    """The heavy lift's duty cycle as a commands table on the output grid (its rates at each
    step's start), with its scenario."""
    sc = load_scenario([HEAVY])
    t_s = np.arange(0, 2251) * 0.02
    rates = np.array([actuator_state(sc.cycle, sc.dynamics.q0, t)[1] for t in t_s])
    return sc, (t_s * 1e9).round().astype(np.int64), rates


def test_stepper_raises_after_the_tipping_step() -> None:
    # CraneSimulator (the node's core) driven by the cycle's rates at each step end: the step
    # ending at 27.60 s raises (as the adaptive offline run's); the state and outputs are that
    # step's, every earlier step stood.
    sc = load_scenario([HEAVY])
    sim = CraneSimulator(sc.dynamics)
    margins = []
    with pytest.raises(TippingError) as caught:
        for k in range(1, 2251):
            sim.step(actuator_state(sc.cycle, sc.dynamics.q0, k * 0.02)[1])
            margins.append(sim.outputs()[kn.COLUMN['tipping_margin']])
    assert caught.value.t_s == pytest.approx(27.60, abs=1e-9) and caught.value.edge == '1-2'
    assert sim.t_ns == 27_600_000_000 and sim.outputs()[kn.COLUMN['tipping_margin']] < 0.0
    assert caught.value.trajectory is None and min(margins) > 0.0


def test_commands_table_tips_and_the_limiter_stops_it() -> None:
    # simulate --commands' core: the cycle as a ramped table tips at the same step; with the
    # limiter on (stepped through it) the crane stands and the slew stops near 60.9 deg.
    sc, t_ns, rates = _heavy_commands()
    accel = np.array([1.0, 0.4, 1.0, 2.0])
    with pytest.raises(TippingError) as caught:
        simulate_commands(sc.dynamics, t_ns, rates, hold=False, max_accel=accel)
    assert caught.value.t_s == pytest.approx(27.60, abs=1e-9) and caught.value.edge == '1-2'
    assert caught.value.trajectory.t[-1] == pytest.approx(27.60, abs=1e-9)
    limited = load_scenario([HEAVY], overrides={'stability.limiter': True})
    run = simulate_commands(limited.dynamics, t_ns, rates, hold=False, max_accel=accel)
    assert np.all(run['tipping_margin'] > 0.0)
    assert math.degrees(run['slew'][-1]) == pytest.approx(60.9, abs=0.2)
    assert run.limiter is not None and run.limiter.cut_steps[0] > 0


def test_the_limiter_without_the_outputs_is_refused() -> None:
    with pytest.raises(ParameterError, match='stability.limiter = true with stability.outputs'):
        load_scenario([PAPER], overrides={'stability.limiter': True,
                                          'stability.outputs': False})
