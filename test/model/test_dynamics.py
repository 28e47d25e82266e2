"""The load models against physics (docs/model.md section 8): invariants, exact small-swing
frequencies, two formulations that must agree, and failures that are reported."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from model_helpers import (
    BODIES,
    L_STATIC,
    MASS,
    PAPER,
    TIGHT,
    G,
    at_rest,
    dynamics,
    zero_crossings,
)
from scipy.optimize import least_squares
from scipy.signal import find_peaks

from crane_sim.model import kernels as kn
from crane_sim.model.enums import Body, Coupling, Orientation, RopeModel
from crane_sim.model.params import DutyCycle, DynamicsParams
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import Trajectory, simulate

# Crane at rest, no rope damping, the rope stretched by m g / k (so it stays taut), and a
# small three-dimensional swing: hook 8 cm out and 5 cm across, moving sideways at 0.1 m/s, the
# body spinning slowly about all three axes.
CONSERVATIVE = {
    'rope.damping_n_s_per_m': 0.0, 'initial_load.hook_depth': 'static',
    'initial_load.eta_m': 0.08, 'initial_load.xi_m': -0.05,
    'initial_load.hook_velocity_m_per_s': [0.0, 0.1, 0.0],
    'initial_load.angular_velocity_rad_per_s': [0.05, -0.1, 0.3],
    'load.size_m': [0.8, 0.5, 0.3125], **TIGHT}

CONSERVING = [{'load.model': 'particle'},
              {'load.coupling': 'full', 'load.orientation': 'quaternion'},
              {'load.coupling': 'full', 'load.orientation': 'bryant'}]


def translational_kinetic(tr: Trajectory) -> np.ndarray:
    return 0.5 * MASS * np.sum(tr.vector('com_vel') ** 2, axis=1)


@pytest.fixture(scope='module')
def conservative_runs() -> dict[str, Trajectory]:
    runs = {}
    for model in CONSERVING + [{'load.coupling': 'one_way'}]:
        name = '/'.join(str(v) for v in model.values())
        runs[name] = simulate(DynamicsParams.from_parameters({**CONSERVATIVE, **model}),
                              at_rest(), duration_s=50.0)
        assert runs[name].status == kn.OK, runs[name].message
    return runs


@pytest.mark.parametrize('name', ['particle', 'full/quaternion', 'full/bryant'])
def test_energy_is_conserved(conservative_runs: dict[str, Trajectory], name: str) -> None:
    tr = conservative_runs[name]
    energy = tr['energy']
    # The rope never goes slack, so no tension kink: the flow is smooth and conservative.
    assert tr['tension'].min() > 0.9 * MASS * G
    drift = np.ptp(energy)
    # Section 8: relative drift below 1e-8 over 50 s at rtol 1e-11 (measured ~1e-13). The
    # relative figure is against |E| (dominated by m g z_C); against the swing's kinetic energy
    # (~0.5 J, a far harder yardstick) the drift is still below 1e-8 (measured ~1.5e-11).
    assert drift / abs(energy[0]) < 1e-8, drift / abs(energy[0])
    assert drift / translational_kinetic(tr).max() < 1e-8
    # The motion is not trivial: the energy really sloshes between its terms.
    assert translational_kinetic(tr).max() > 0.1


@pytest.mark.parametrize('name', ['particle', 'full/quaternion', 'full/bryant'])
def test_angular_momentum_about_the_tip_vertical(conservative_runs: dict[str, Trajectory],
                                                 name: str) -> None:
    tr = conservative_runs[name]
    h_z = tr['angular_momentum_z']
    # Rope force through the tip, gravity vertical: no moment about the vertical through the
    # tip. Initially m (x_C - tip) x v_C + (R J_C w)_z, here 0.4 kg m^2/s for the particle.
    if name == 'particle':
        assert h_z[0] == pytest.approx(MASS * 0.08 * 0.1, rel=1e-12)
    assert abs(h_z[0]) > 0.1
    # Constant to the integration tolerance (rtol 1e-11; measured ~1e-13 relative).
    assert np.ptp(h_z) / abs(h_z[0]) < 1e-8, np.ptp(h_z) / abs(h_z[0])


def test_one_way_does_not_conserve_energy(conservative_runs: dict[str, Trajectory]) -> None:
    # The one_way model (the paper's) moves the hook as a particle carrying the whole mass and
    # lets the body swing from it without reacting on the hook: the body's swing energy is
    # counted on top of the particle's, and the work the body would do on the rope is never
    # done. So E is NOT an invariant of one_way (section 8 says so): over the same 50 s the
    # drift is about 1 % of |E| (measured 9e-3), 10^10 times the full model's.
    one_way = conservative_runs['one_way']['energy']
    full = conservative_runs['full/quaternion']['energy']
    assert np.ptp(one_way) / abs(one_way[0]) > 1e-3
    assert np.ptp(one_way) > 1e6 * np.ptp(full)
    # Nor is the angular momentum about the tip vertical (measured 60 % change).
    h_z = conservative_runs['one_way']['angular_momentum_z']
    assert np.ptp(h_z) / abs(h_z[0]) > 0.1


@pytest.mark.parametrize('theta0, stiffness', [(0.02, 1e5), (0.1, 1e5), (0.1, 1e7)])
def test_particle_pendulum_period(theta0: float, stiffness: float) -> None:
    length = 1.5 + MASS * G / stiffness
    params = dynamics(**{'load.model': 'particle', 'rope.damping_n_s_per_m': 0.0,
                         'rope.stiffness_n_per_m': stiffness,
                         'initial_load.hook_depth': 'static', 'rate_hz': 200.0,
                         'initial_load.eta_m': length * math.sin(theta0), **TIGHT})
    tr = simulate(params, at_rest(), duration_s=30.0)
    assert tr.status == kn.OK
    crossings = zero_crossings(tr.t, tr['sway_radial'])
    # Least-squares slope of crossing time against crossing number: half the period.
    # (Linear interpolation of a sine near its zero: error ~ (w h)^2 h / 6 = 1e-7 s.)
    period = 2.0 * np.polyfit(np.arange(len(crossings)), crossings, 1)[0]
    small = 2.0 * math.pi * math.sqrt(length / G)
    # Section 8: T = 2 pi sqrt((l + m g / k) / g) (1 + theta0^2 / 16 + 11 theta0^4 / 3072).
    # The elastic rope adds a term of its own at this order. The stretch follows the tension
    # quasi-statically (sqrt(k/m) = 45 rad/s >> 2 w0), T = m g cos(theta) + m l theta'^2, so
    # with eps = m g / (k l1) and theta = theta0 cos(w t) the length is
    # l1 (1 + eps theta0^2 (1/4 - 3/4 cos 2wt)). Averaging l theta'' + 2 l' theta' + g theta = 0
    # over the resonant harmonic (Lindstedt) gives w^2 = w0^2 (1 - eps theta0^2 (1/4 + 9/8)):
    # the period grows by a further 11 eps theta0^2 / 16 (2.2e-5 at 0.1 rad, k = 1e5 N/m).
    eps = MASS * G / (stiffness * length)
    series = 1.0 + theta0 ** 2 / 16.0 + 11.0 * theta0 ** 4 / 3072.0
    expected = small * (series + 11.0 * eps * theta0 ** 2 / 16.0)
    # Left over: the theta0^2 eps^2 and theta0^6 terms (<1e-7) and the bounce mode excited by
    # starting at m g / k instead of m g cos(theta0) / k (radial, 2.5e-5 m): tolerance 1e-6
    # (measured 2e-7). The amplitude correction is 6e-4 at 0.1 rad and the elastic term 2e-5
    # at k = 1e5 N/m, so either missing would fail the test.
    assert period == pytest.approx(expected, rel=1e-6), (period / expected - 1.0)
    if theta0 == 0.1:
        assert abs(period / small - 1.0) > 5e-4
    # The swing keeps its amplitude (no damping): 1e-4 rad covers sampling at 200 Hz.
    assert np.abs(tr['sway_radial']).max() == pytest.approx(theta0, abs=1e-4)


def double_pendulum_frequencies(size: tuple[float, float, float], plane: str) -> np.ndarray:
    """Normal-mode frequencies (rad/s) of rope + body about the centre of its top face.

    Linearised 2-DOF Lagrangian, theta1 the rope angle, theta2 the body's, both in one
    vertical plane; rope of length l1 = l + m g / k (massless), body CoM at r = c / 2 below the
    hook, moment of inertia I about the CoM for rotation perpendicular to the plane:
        T = m/2 (l1 theta1' + r theta2')^2 + I/2 theta2'^2,
        V = m g (l1 theta1^2 + r theta2^2) / 2,
    so M = [[m l1^2, m l1 r], [m l1 r, m r^2 + I]], K = diag(m g l1, m g r).
    """
    a, b, c = size
    r = c / 2.0
    # Swing in x-z rotates the body about y; in y-z about x.
    inertia = MASS / 12.0 * ((a * a + c * c) if plane == 'xz' else (b * b + c * c))
    l1 = L_STATIC
    mass_matrix = np.array([[MASS * l1 * l1, MASS * l1 * r], [MASS * l1 * r, MASS * r * r
                                                               + inertia]])
    stiffness = np.diag([MASS * G * l1, MASS * G * r])
    w2 = np.linalg.eigvals(np.linalg.solve(mass_matrix, stiffness)).real
    return np.sqrt(np.sort(w2))


def fit_two_sinusoids(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, float]:
    """Frequencies (rad/s) of the two strongest spectral lines, refined by least squares.

    The two largest peaks of a Hann-windowed, zero-padded FFT start a variable-projection fit
    x ~ sum_i (A_i cos w_i t + B_i sin w_i t) + C; returns the frequencies and the largest
    residual.
    """
    n = 2 ** 18
    spectrum = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(len(x)), n=n))
    freq = 2 * math.pi * np.fft.rfftfreq(n, d=t[1] - t[0])
    peaks, _ = find_peaks(spectrum)
    start = np.sort(freq[peaks[np.argsort(spectrum[peaks])[-2:]]])

    def residual(w: np.ndarray) -> np.ndarray:
        basis = np.column_stack([np.cos(np.outer(t, w)), np.sin(np.outer(t, w)), np.ones_like(t)])
        coef = np.linalg.lstsq(basis, x, rcond=None)[0]
        return x - basis @ coef

    fit = least_squares(residual, start, x_scale=0.01, xtol=1e-14, ftol=1e-14, gtol=1e-14)
    return np.sort(fit.x), float(np.max(np.abs(fit.fun)))


SWING = 0.003  # rad: small enough that the modes' amplitude shifts (~theta^2) are ~5e-6


@pytest.mark.parametrize('body', [0, 1, 2], ids=['body1', 'body2', 'body3'])
@pytest.mark.parametrize('plane', ['xz', 'yz'])
def test_rigid_body_normal_modes(body: int, plane: str) -> None:
    size = ((0.5, 0.5, 0.5), (0.8, 0.5, 0.3125), (1.6, 0.5, 0.15625))[body]
    offset = L_STATIC * math.sin(SWING)
    # Rope tilted by SWING in the plane, body upright and at rest: both modes are excited.
    params = dynamics(**{
        'load.coupling': 'full', 'load.size_m': list(size), 'rope.damping_n_s_per_m': 0.0,
        'initial_load.hook_depth': 'static', 'rate_hz': 100.0,
        'initial_load.eta_m': offset if plane == 'xz' else 0.0,
        'initial_load.xi_m': -offset if plane == 'yz' else 0.0, **TIGHT})
    tr = simulate(params, at_rest(), duration_s=40.0)
    assert tr.status == kn.OK
    sway, other = ('sway_radial', 'sway_tangential') if plane == 'xz' else (
        'sway_tangential', 'sway_radial')
    # The swing stays in its plane (the other sway angle is zero to rounding).
    assert np.abs(tr[other]).max() < 1e-12
    measured, worst = fit_two_sinusoids(tr.t, tr[sway])
    expected = double_pendulum_frequencies(size, plane)
    # Two sinusoids explain the sway to 1e-8 rad of its 3e-3 rad (the linear model holds).
    assert worst < 1e-7, worst
    # Mode frequencies: the measured deviation (~4e-6 relative at 3 mrad) scales as the
    # amplitude squared (4.6e-6, 5e-5, 4.6e-4 at 3, 10, 30 mrad for body 1): it is the
    # nonlinearity, not an error. Tolerance 3e-5 relative.
    np.testing.assert_allclose(measured, expected, rtol=3e-5)


def test_swing_planes_differ_unless_a_equals_b() -> None:
    # The analytic figures the previous test checks against: same for the cube, different
    # planes for body 2 (a != b), by far more than the 3e-5 the simulation is held to.
    cube = [double_pendulum_frequencies((0.5, 0.5, 0.5), p) for p in ('xz', 'yz')]
    np.testing.assert_allclose(cube[0], cube[1], rtol=1e-15)
    body2 = [double_pendulum_frequencies((0.8, 0.5, 0.3125), p) for p in ('xz', 'yz')]
    assert np.all(np.abs(body2[0] / body2[1] - 1.0) > 5e-3)
    # And the double pendulum is not the simple one: the lower mode sits below sqrt(g / l1).
    assert cube[0][0] < math.sqrt(G / L_STATIC) * (1 - 1e-2)


def paper_run(body: int, coupling: str, orientation: str = 'quaternion',
              **changes: object) -> Trajectory:
    scenario = load_scenario([PAPER, BODIES[body]])
    params = scenario.dynamics
    load = dataclasses.replace(params.load, coupling=Coupling.from_text(coupling),
                               orientation=Orientation.from_text(orientation))
    params = dataclasses.replace(params, load=load, **changes)  # type: ignore[arg-type]
    tr = simulate(params, scenario.cycle)
    assert tr.status == kn.OK, tr.message
    return tr


@pytest.mark.parametrize('coupling', ['full', 'one_way'])
@pytest.mark.parametrize('body', [0, 1, 2], ids=['body1', 'body2', 'body3'])
def test_bryant_angles_and_quaternion_agree(body: int, coupling: str) -> None:
    quat = paper_run(body, coupling, 'quaternion')
    bryant = paper_run(body, coupling, 'bryant')
    # The whole paper cycle (50 s, Theta up to 1.1 rad: far from cos Theta = 0). Both runs
    # hold rtol 1e-9, atol 1e-10 per step; 50 s of error growth gives ~1e-9 m (measured
    # 3e-10 m); tolerance 1e-7 m on positions and 1e-7 on rotations.
    assert np.abs(bryant['theta']).max() < 1.2
    for prefix in ('hook', 'com'):
        np.testing.assert_allclose(bryant.vector(prefix), quat.vector(prefix), rtol=0,
                                   atol=1e-7)
    np.testing.assert_allclose(bryant.vector('quat'), quat.vector('quat'),
                               rtol=0, atol=1e-7)
    np.testing.assert_allclose(bryant.vector('omega'), quat.vector('omega'), rtol=0,
                               atol=1e-6)
    np.testing.assert_allclose(bryant['tension'], quat['tension'], rtol=0, atol=1e-3)


def test_one_way_hook_is_the_same_for_every_body_and_full_is_not() -> None:
    one_way = [paper_run(i, 'one_way').vector('hook') for i in range(3)]
    full = [paper_run(i, 'full').vector('hook') for i in range(3)]
    for i in (1, 2):
        # one_way: the hook's equations do not contain the body, only the step-size control
        # sees it: equal to the integration tolerance (measured 2e-12 m; allowed 1e-8 m).
        np.testing.assert_allclose(one_way[i], one_way[0], rtol=0, atol=1e-8)
        # full: the body's inertia reacts on the rope; over 50 s the hooks part by decimetres
        # (measured 0.67 m and 0.78 m): require more than 5 cm.
        assert np.abs(full[i] - full[0]).max() > 0.05
    # The full and one_way hooks of the same body differ too (the paper's simplification).
    assert np.abs(full[0] - one_way[0]).max() > 0.05


def rigid(params: DynamicsParams) -> DynamicsParams:
    rope = dataclasses.replace(params.rope, model=RopeModel.RIGID)
    return dataclasses.replace(params, rope=rope)


@pytest.mark.parametrize('load', ['particle', 'full', 'one_way'])
@pytest.mark.parametrize('method', ['adaptive', 'fixed_step'])
def test_rigid_rope_constraint_drift(load: str, method: str) -> None:
    scenario = load_scenario([PAPER])
    params = rigid(scenario.dynamics)
    params = dataclasses.replace(params, load=dataclasses.replace(
        params.load, model=Body.PARTICLE if load == 'particle' else Body.RIGID_BODY,
        coupling=Coupling.FULL if load == 'particle' else Coupling.from_text(load)))
    tr = simulate(params, scenario.cycle, method=method)
    assert tr.status == kn.OK, tr.message
    # Section 4: drift below 1e-6 m. Both the projection's own record (largest correction
    # between outputs; measured <1e-11 m) and |hook - tip| - l recomputed from the outputs.
    assert tr['constraint_drift'].max() < 1e-6
    dist = np.linalg.norm(tr.vector('hook') - tr.vector('tip'), axis=1)
    assert np.abs(dist - tr['winch']).max() < 1e-6
    assert tr['tension'].min() > 0.0


def winch_pay_out(peak: float) -> DutyCycle:
    # Pays out with ramps of 0.05 s: l'' = peak / 0.05 s on [0.5, 0.55) s.
    return DutyCycle.from_parameters({
        'ramp_time_s': 0.05, 'winch.start_s': [0.5], 'winch.stop_s': [1.5],
        'winch.peak_velocity': [peak]})


def test_rigid_rope_that_would_push_is_reported() -> None:
    params = dynamics(**{'rope.model': 'rigid', 'load.model': 'particle',
                         'initial_load.eta_m': 0.0})
    # l'' = 8 m/s^2 < g: the hook falls at 8 m/s^2, the rope holds m (g - 8) = 90.5 N.
    slow = simulate(params, winch_pay_out(0.4), duration_s=3.0)
    assert slow.status == kn.OK
    during = (slow.t >= 0.5) & (slow.t < 0.55)
    np.testing.assert_allclose(slow['tension'][during], MASS * (G - 8.0), rtol=1e-9)
    # l'' = 20 m/s^2 > g: free fall cannot keep up; the rope would have to push.
    fast = simulate(params, winch_pay_out(1.0), duration_s=3.0)
    assert fast.status == kn.FAIL_ROPE_PUSH
    assert 'push' in fast.message and 't = 0.500000 s' in fast.message
    # The run stops at the breakpoint, and its last row shows the offending tension
    # m (g - 20) = -509.5 N rather than hiding it (rounding: 1e-9 relative).
    assert fast.t[-1] == 0.5
    assert fast['tension'][-1] == pytest.approx(MASS * (G - 20.0), rel=1e-9)
    assert np.all(fast['tension'][:-1] > 0.0)
    # The elastic rope under the same command simply goes slack (no failure).
    elastic = simulate(dynamics(**{'load.model': 'particle', 'initial_load.eta_m': 0.0,
                                   'initial_load.hook_depth': 'static'}),
                       winch_pay_out(1.0), duration_s=3.0)
    assert elastic.status == kn.OK and elastic['tension'].min() == 0.0
