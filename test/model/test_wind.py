"""Wind and air drag (wind.*): the checks of docs/model.md, "Wind and air drag"."""
from __future__ import annotations

import math

import numpy as np
import pytest
from model_helpers import MASS, PAPER, G, at_rest, dynamics
from scipy.optimize import fsolve

from crane_sim.model import kernels as kn
from crane_sim.model.params import DynamicsParams
from crane_sim.model.rotations import bryant_quaternion
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import CraneSimulator, initial_state, parameter_vector, simulate

RHO, CD, CD_K, D_K, HOOK_MASS = 1.225, 1.05, 0.47, 0.10, 5.0
W = 10.0
WIND = {'wind.drag': True, 'wind.mean_speed_m_per_s': W, 'wind.direction_deg': 90.0,
        'initial_load.eta_m': 0.0, 'initial_load.hook_depth': 'static'}


def params_of(**flat: object) -> DynamicsParams:
    return dynamics(**{k.replace('.', '__'): v for k, v in flat.items()})


def test_drag_off_is_bit_identical_whatever_the_wind() -> None:
    # The paper's cycle, full coupling: a configured wind with the drag switch off changes
    # nothing, to the last bit, in any output.
    plain = load_scenario([PAPER], overrides={'load.coupling': 'full'})
    windy = load_scenario([PAPER], overrides={
        'load.coupling': 'full', 'wind.mean_speed_m_per_s': 10.0, 'wind.direction_deg': 90.0,
        'wind.gust_speed_m_per_s': 8.0, 'wind.gust_start_s': 1.0})
    a = simulate(plain.dynamics, plain.cycle, duration_s=5.0)
    b = simulate(windy.dynamics, windy.cycle, duration_s=5.0)
    np.testing.assert_array_equal(a.table, b.table)
    assert not np.any(b.vector('drag'))
    # And drag on does change the run (the test above could not pass by accident).
    on = load_scenario([PAPER], overrides={'load.coupling': 'full', 'wind.drag': True})
    c = simulate(on.dynamics, on.cycle, duration_s=5.0)
    assert np.abs(c.vector('hook') - a.vector('hook')).max() > 1e-4


def test_gust_is_one_minus_cosine() -> None:
    wind = params_of(**{'wind.drag': True, 'wind.mean_speed_m_per_s': 10.0,
                        'wind.direction_deg': 90.0, 'wind.gust_speed_m_per_s': 8.0,
                        'wind.gust_start_s': 42.0, 'wind.gust_duration_s': 4.0}).wind
    for t, speed in ((0.0, 10.0), (41.99, 10.0), (43.0, 14.0), (44.0, 18.0), (46.5, 10.0)):
        np.testing.assert_allclose(wind.at(t), [0.0, speed, 0.0], atol=1e-12)


def _rhs(params: DynamicsParams, y: np.ndarray) -> np.ndarray:
    p = parameter_vector(params)
    dy, aux = np.zeros_like(y), np.zeros(kn.N_AUX)
    zero = np.zeros(4)
    kn.rhs(0.0, y, 0.0, np.array(params.q0), zero, zero, p, dy, aux)
    return dy


def equilibrium(params: DynamicsParams) -> np.ndarray:
    """The state at rest where every acceleration vanishes, solved from the model's own rhs.

    The wind blows along +y, so the unknowns are the y and z of the point masses and the box's
    rotation about x (yaw is neutral on one rope); the full residual is checked afterwards.
    """
    y0 = initial_state(params)
    n = len(y0)
    slung, body = n == 19, n > 6

    def state(x: np.ndarray) -> np.ndarray:
        y = y0.copy()
        for at in (3, 10, 16)[:1 + body + slung]:
            y[at:at + 3] = 0.0
        y[1:3] = x[0:2]
        if body:
            y[6:10] = [math.cos(x[2] / 2), math.sin(x[2] / 2), 0.0, 0.0]
        if slung:
            y[14:16] = x[3:5]
        return y

    def accelerations(y: np.ndarray) -> np.ndarray:
        dy = _rhs(params, y)
        return np.concatenate([dy[3:6]] + ([dy[10:13]] if body else [])
                              + ([dy[16:19]] if slung else []))

    def residual(x: np.ndarray) -> np.ndarray:
        acc = accelerations(state(x))
        keep = [1, 2] + ([3] if body else []) + ([7, 8] if slung else [])
        return acc[keep]

    x0 = np.concatenate([y0[1:3]] + ([np.zeros(1)] if body else [])
                        + ([y0[14:16]] if slung else []))
    x, _, ok, msg = fsolve(residual, x0, full_output=True, xtol=1e-14)
    assert ok in (1, 3), msg  # 3: converged to rounding (xtol too small)
    y = state(x)
    assert np.abs(accelerations(y)).max() < 1e-8
    return y


def _lean(top: np.ndarray, bottom: np.ndarray) -> float:
    """Angle (rad) of the line top -> bottom from the vertical, positive towards +y."""
    d = bottom - top
    assert abs(d[0]) < 1e-9, 'a crosswind along y leans nothing along x'
    return math.atan2(d[1], -d[2])


def _tip(params: DynamicsParams) -> np.ndarray:
    return simulate(params, at_rest(), duration_s=0.02).vector('tip')[0]


def test_particle_leans_downwind_by_atan_drag_over_weight() -> None:
    params = params_of(**{'load.model': 'particle', **WIND})
    y = equilibrium(params)
    a, b, c = params.load.size_m
    drag = 0.5 * RHO * CD * a * c * W * W  # the level box, wind along body y: face a c
    assert _lean(_tip(params), y[0:3]) == pytest.approx(math.atan(drag / (MASS * G)), abs=1e-10)


def _box_drag_tilted(size: tuple[float, float, float], tilt: float) -> float:
    """Drag (N) of the box tilted by tilt about x in a wind along +y at W m/s."""
    a, b, c = size
    return 0.5 * RHO * CD * (a * c * abs(math.cos(tilt)) + a * b * abs(math.sin(tilt))) * W * W


def _tilt(y: np.ndarray) -> float:
    """Rotation of the box about world x from its quaternion (the only rotation here), rad."""
    w, x, yq, z = y[6:10]
    assert abs(yq) < 1e-9 and abs(z) < 1e-9
    return 2.0 * math.atan2(x, w)


@pytest.mark.parametrize('size', [[0.5, 0.5, 0.5], [1.6, 0.5, 0.15625]])
def test_rigid_body_rope_and_box_lean_alike(size: list[float]) -> None:
    params = params_of(**{'load.coupling': 'full', 'load.size_m': size, **WIND})
    y = equilibrium(params)
    tilt = _tilt(y)
    hook = y[0:3] + np.array([0.0, -math.sin(tilt), math.cos(tilt)]) * size[2] / 2
    rope = _lean(_tip(params), hook)
    drag = _box_drag_tilted(params.load.size_m, tilt)
    # Rope and box tilt by the same angle, atan(F_d / (m g)) with the tilted box's F_d.
    assert rope == pytest.approx(tilt, abs=1e-9)
    assert tilt == pytest.approx(math.atan(drag / (MASS * G)), abs=1e-9)
    assert tilt > 0.02


def test_four_slings_rope_and_box_lean() -> None:
    params = params_of(**{'load.coupling': 'full', 'load.suspension': 'four_slings', **WIND})
    y = equilibrium(params)
    block, com = y[13:16], y[0:3]
    tilt = _tilt(y)
    drag = _box_drag_tilted(params.load.size_m, tilt)
    drag_block = 0.5 * RHO * CD_K * math.pi * D_K ** 2 / 4 * W * W
    rope = _lean(_tip(params), block)
    assert rope == pytest.approx(math.atan((drag + drag_block) / ((MASS + HOOK_MASS) * G)),
                                 abs=1e-9)
    # The slings' resultant passes through the block and the centre of mass.
    assert _lean(block, com) == pytest.approx(math.atan(drag / (MASS * G)), abs=1e-9)
    # The box turns with the sling pyramid, nearly: the windward and leeward slings stretch
    # differently by ~ F_d / k_s, a few 1e-5 m over 0.5 m.
    assert tilt == pytest.approx(_lean(block, com), abs=1e-3)


def test_swing_centre_is_the_equilibrium() -> None:
    # From the hanging rest the wind swings the particle about its equilibrium; only drag damps
    # it (tens of seconds), so compare the centre of the swing, not a settled state.
    params = params_of(**{'load.model': 'particle', **WIND})
    run = simulate(params, at_rest(), duration_s=30.0)
    assert run.status == kn.OK
    lean = np.arctan2(run['hook_y'] - run['tip_y'], run['tip_z'] - run['hook_z'])
    expected = _lean(_tip(params), equilibrium(params)[0:3])
    centre = 0.5 * (lean[-500:].max() + lean[-500:].min())
    assert centre == pytest.approx(expected, abs=0.1 * expected)
    # Amplitude decays (drag damps) but the swing persists.
    first, last = np.ptp(lean[:500]), np.ptp(lean[-500:])
    assert 0.05 * first < last < 0.95 * first


def test_live_wind_overrides_while_fresh() -> None:
    params = params_of(**{'wind.drag': True, 'wind.live_timeout_s': 0.1,
                          'load.coupling': 'full'})
    sim = CraneSimulator(params)
    assert sim.receive_wind(np.array([0.0, 5.0, 0.0]))
    for _ in range(3):
        sim.step(np.zeros(4))
    wind = sim.outputs()[[kn.OUTPUT_COLUMNS.index(f'wind_{c}') for c in 'xyz']]
    np.testing.assert_array_equal(wind, [0.0, 5.0, 0.0])
    for _ in range(10):  # 0.2 s later: stale, the configured (still) air is back
        sim.step(np.zeros(4))
    wind = sim.outputs()[[kn.OUTPUT_COLUMNS.index(f'wind_{c}') for c in 'xyz']]
    np.testing.assert_array_equal(wind, [0.0, 0.0, 0.0])
    off = CraneSimulator(params_of(**{'load.coupling': 'full'}))
    assert not off.receive_wind(np.array([0.0, 5.0, 0.0]))


def test_bryant_quaternion_helper_matches_tilt() -> None:
    q = bryant_quaternion(0.3, 0.0, 0.0)
    assert 2.0 * math.atan2(q[1], q[0]) == pytest.approx(0.3, abs=1e-15)
