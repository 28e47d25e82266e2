"""The hook block on four slings (load.suspension = four_slings): the checks of docs/model.md,
"Hook block and four slings"."""
from __future__ import annotations

import math

import numpy as np
import pytest
from model_helpers import BODIES, MASS, PAPER, TIGHT, G, at_rest, dynamics

from crane_sim.errors import ParameterError
from crane_sim.model import kernels as kn
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import CraneSimulator, initial_state, simulate

SLUNG = {'load.model': 'rigid_body', 'load.coupling': 'full', 'load.suspension': 'four_slings'}
HOOK_MASS = 5.0


def slung(**flat: object):  # type: ignore[no-untyped-def]
    """DynamicsParams with four slings over the schema defaults (dotted names)."""
    return dynamics(**{k.replace('.', '__'): v for k, v in {**SLUNG, **flat}.items()})


@pytest.mark.parametrize(('given', 'words'), [
    ({'slings.length_m': 0.35}, ('slings.length_m = 0.35 m', 'half the', '> 0.3536 m')),
    ({'hook_block.mass_kg': 0.0}, ('hook_block.mass_kg = 0.0 kg', 'out of range')),
    ({'hook_block.mass_kg': -1.0}, ('hook_block.mass_kg = -1.0 kg',)),
    ({'load.coupling': 'one_way'}, ('load.coupling = one_way', 'allowed: load.model =')),
    ({'load.model': 'particle'}, ('load.model = particle',)),
    ({'rope.model': 'rigid'}, ('rope.model = rigid', 'elastic rope only')),
])
def test_refused_with_the_reason(given: dict, words: tuple[str, ...]) -> None:
    with pytest.raises(ParameterError) as err:
        slung(**given)
    message = str(err.value)
    assert '\n' not in message
    for word in words:
        assert word in message, message


def test_body_3_needs_longer_slings() -> None:
    # Body 3's top face (1.6 x 0.5 m) has a half-diagonal of 0.838 m: the default 0.60 m
    # slings cannot reach its corners; 1.00 m slings can.
    with pytest.raises(ParameterError, match='0.8382 m'):
        slung(**{'load.size_m': [1.6, 0.5, 0.15625]})
    slung(**{'load.size_m': [1.6, 0.5, 0.15625], 'slings.length_m': 1.0})


def test_initial_state_hangs_the_box_level_below_the_block() -> None:
    params = slung()
    y = initial_state(params)
    assert y.shape == (19,)
    block, com = y[13:16], y[0:3]
    # Slings unstretched: the corners (+-a/2, +-b/2, c/2) lie l_s from K.
    for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
        corner = com + np.array([sx * 0.25, sy * 0.25, 0.25])
        assert np.linalg.norm(corner - block) == pytest.approx(0.60, abs=1e-14)
    run = simulate(params, at_rest(), duration_s=0.02)
    np.testing.assert_array_equal(run.vector('block')[0], block)
    np.testing.assert_array_equal(run.vector('hook')[0], block)


def test_energy_is_conserved_without_damping() -> None:
    # Crane at rest, c = c_s = 0, every rope and sling taut from the start (static stretch)
    # with a swing: a smooth conservative flow, so E is constant to the integration error.
    params = slung(**{'rope.damping_n_s_per_m': 0.0, 'slings.damping_n_s_per_m': 0.0,
                      'initial_load.hook_depth': 'static', 'initial_load.eta_m': 0.1,
                      'initial_load.hook_velocity_m_per_s': [0.0, 0.1, 0.0], **TIGHT})
    run = simulate(params, at_rest(), duration_s=20.0)
    assert run.status == kn.OK, run.message
    tensions = np.column_stack([run[f'sling_tension_{i}'] for i in range(1, 5)])
    assert run['tension'].min() > 0.0 and tensions.min() > 0.0, 'stays taut'
    energy = run['energy']
    kinetic = 0.5 * MASS * np.sum(run.vector('com_vel') ** 2, axis=1)
    assert kinetic.max() > 1.0, 'the swing is not trivial'  # measured 1.29 J
    # Same yardstick as the single rope (rtol 1e-11): below 1e-8 of |E| and of the swing's
    # kinetic energy (measured 9e-12 and 6e-11).
    assert np.ptp(energy) / abs(energy[0]) < 1e-8
    assert np.ptp(energy) / kinetic.max() < 1e-8, np.ptp(energy) / kinetic.max()
    # No moment about the vertical through the tip on box and block together.
    h_z = run['angular_momentum_z']
    # Initially box and block move together at 0.1 m/s across a 0.1 m arm.
    assert h_z[0] == pytest.approx((MASS + HOOK_MASS) * 0.1 * 0.1, rel=1e-12)
    assert np.ptp(h_z) / abs(h_z[0]) < 1e-8


@pytest.mark.parametrize('size', [[0.5, 0.5, 0.5], [0.8, 0.5, 0.3125]])
def test_static_sling_tensions(size: list[float]) -> None:
    # Hanging below the tip at rest, damping on: the bounce dies out (decay rates ~5/s), and
    # each sling carries m g / (4 cos theta_s), the rope (m + m_K) g.
    params = slung(**{'load.size_m': size, 'initial_load.eta_m': 0.0})
    run = simulate(params, at_rest(), duration_s=20.0)
    assert run.status == kn.OK, run.message
    last = {name: run[name][-1] for name in kn.OUTPUT_COLUMNS}
    a, b, _ = size
    com, block = run.vector('com')[-1], run.vector('block')[-1]
    rot = np.eye(3)
    tensions = []
    for i, (sx, sy) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1)), start=1):
        d = com + rot @ np.array([sx * a / 2, sy * b / 2, size[2] / 2]) - block
        cos_s = math.sqrt(d @ d - (a * a + b * b) / 4) / math.sqrt(d @ d)
        expected = MASS * G / (4 * cos_s)
        tensions.append(last[f'sling_tension_{i}'])
        assert last[f'sling_tension_{i}'] == pytest.approx(expected, rel=1e-6)
        # Hooke: T = k_s e at rest.
        assert last[f'sling_stretch_{i}'] * 1e5 == pytest.approx(expected, rel=1e-6)
    assert max(tensions) - min(tensions) < 1e-6 * max(tensions)
    assert last['tension'] == pytest.approx((MASS + HOOK_MASS) * G, rel=1e-6)
    assert np.abs(run.vector('com_vel')[-1]).max() < 1e-6


def test_yaw_is_restrained_not_held() -> None:
    # Body 3 through the paper's cycle, full coupling: on one hook-up point the flat box spins
    # several turns; on four slings (1.00 m) its yaw stays within tens of degrees.
    single = load_scenario([PAPER, BODIES[2]], overrides={'load.coupling': 'full'})
    four = load_scenario([PAPER, BODIES[2]], overrides={
        'load.coupling': 'full', 'load.suspension': 'four_slings', 'slings.length_m': 1.0})
    runs = {name: simulate(sc.dynamics, sc.cycle) for name, sc in
            (('single', single), ('four', four))}
    assert all(r.status == kn.OK for r in runs.values())
    turns = {name: float(np.ptp(np.unwrap(r['phi']))) / (2 * np.pi) for name, r in runs.items()}
    assert turns['single'] > 2.0, turns
    yaw_deg = float(np.degrees(np.abs(runs['four']['phi'] - runs['four']['phi'][0]).max()))
    assert 5.0 < yaw_deg < 90.0, yaw_deg


def test_the_node_stepper_runs_four_slings() -> None:
    params = slung(**{'substeps': 20})
    sim = CraneSimulator(params)
    for _ in range(50):
        sim.step(np.array([0.1, 0.0, 0.0, 0.0]))
    offline = simulate(params, at_rest(), duration_s=0.02)
    assert np.all(np.isfinite(sim.outputs()))
    assert sim.outputs()[kn.OUTPUT_COLUMNS.index('sling_tension_1')] > 0.0
    assert offline.table.shape[1] == sim.outputs().shape[0]
