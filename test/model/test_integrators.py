"""The two integrators: they agree, they land on the profile breakpoints, they report the
documented limits there, and the same source runs without numba and without rclpy."""
from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from model_helpers import MASS, PAPER, REPO, TIGHT, dynamics

from crane_sim.model import kernels as kn
from crane_sim.model.enums import Body, Coupling, RopeModel
from crane_sim.model.params import DutyCycle, DynamicsParams
from crane_sim.model.profiles import actuator_state
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import CraneSimulator, parameter_vector, simulate, tip_state


def paper(coupling: str = 'one_way', rope: str = 'elastic', model: str = 'rigid_body'):
    scenario = load_scenario([PAPER])
    params = scenario.dynamics
    params = dataclasses.replace(
        params, load=dataclasses.replace(params.load, coupling=Coupling.from_text(coupling),
                                         model=Body.from_text(model)),
        rope=dataclasses.replace(params.rope, model=RopeModel.from_text(rope)))
    return params, scenario.cycle


@pytest.mark.parametrize('coupling', ['one_way', 'full'])
def test_fixed_step_and_adaptive_agree(coupling: str) -> None:
    params, cycle = paper(coupling)
    adaptive = simulate(params, cycle, method='adaptive')
    fixed = simulate(params, cycle, method='fixed_step')
    assert adaptive.status == fixed.status == kn.OK
    np.testing.assert_array_equal(adaptive.t_ns, fixed.t_ns)
    # RK4 at 2 ms (50 Hz x 10 substeps) against DOP853 at rtol 1e-9: the stiffest motion is the
    # rope's bounce, sqrt(k/m) = 45 rad/s, w h = 0.09, RK4 phase error (w h)^4 / 120 per step
    # ~ 5e-7 of a bounce amplitude of ~1e-4 m: ~1e-10 m (measured 5e-10 m hook, 1e-8 in the
    # quaternion, 5e-5 N tension). Tolerances 1e-7 m, 1e-6, 1e-2 N.
    np.testing.assert_allclose(fixed.vector('hook'), adaptive.vector('hook'), rtol=0, atol=1e-7)
    np.testing.assert_allclose(fixed.vector('com'), adaptive.vector('com'), rtol=0, atol=1e-7)
    np.testing.assert_allclose(fixed.vector('quat'), adaptive.vector('quat'),
                               rtol=0, atol=1e-6)
    np.testing.assert_allclose(fixed['tension'], adaptive['tension'], rtol=0, atol=1e-2)


OFF_GRID = {  # breakpoints between the 20 ms output steps and between RK4 substeps
    'ramp_time_s': 0.3, 'cycle_duration_s': 4.0,
    'slew.start_s': [0.1234], 'slew.stop_s': [2.0101], 'slew.peak_velocity': [0.5],
    'luff_cylinder.start_s': [0.5557], 'luff_cylinder.stop_s': [3.3333],
    'luff_cylinder.peak_velocity': [0.05],
    'winch.start_s': [1.0007], 'winch.stop_s': [3.9001], 'winch.peak_velocity': [-0.2]}


def test_rk4_keeps_fourth_order_across_breakpoints() -> None:
    # The rigid rope's tension, hence the right-hand side, jumps with the tip acceleration at
    # every breakpoint. Stepping across a jump costs O(h) per step; landing on it keeps RK4's
    # O(h^4). So halving the substep must divide the error by ~16, not by ~2.
    cycle = DutyCycle.from_parameters(OFF_GRID)
    base = dynamics(**{'rope.model': 'rigid', 'load.model': 'particle', **TIGHT})
    reference = simulate(base, cycle, method='adaptive')
    assert reference.status == kn.OK
    errors = []
    for substeps in (4, 8, 16):
        run = simulate(dataclasses.replace(base, substeps=substeps), cycle, method='fixed_step')
        assert run.status == kn.OK
        errors.append(np.abs(run.vector('hook') - reference.vector('hook')).max())
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    # Measured 16.0 (pure fourth order; 1.3e-6, 8e-8, 5e-9 m); a breakpoint stepped across
    # gives ~2: require > 8.
    assert min(ratios) > 8.0, (errors, ratios)
    assert errors[1] < 1e-6
    # The actuators the integrators saw are the exact pulses (no rounding at breakpoints that
    # are not binary fractions), and the rigid rope never needed a real correction.
    for k in range(0, len(reference.t), 7):
        want = actuator_state(cycle, base.q0, float(reference.t[k]))
        got = [reference[name][k] for name in ('slew', 'luff_cylinder', 'telescope', 'winch')]
        np.testing.assert_allclose(got, want[0], rtol=0, atol=1e-12)
    assert reference['constraint_drift'].max() < 1e-6


def breakpoint_runs(rope: str):
    """A run ending at the 10 s breakpoint (last row: left limits) and one running past it."""
    params, cycle = paper(rope=rope, model='particle')
    left = simulate(params, cycle, duration_s=10.0)
    right = simulate(params, cycle, duration_s=12.0)
    assert left.status == right.status == kn.OK
    k = int(np.searchsorted(right.t_ns, 10_000_000_000))
    assert right.t_ns[k] == left.t_ns[-1] == 10_000_000_000
    return params, left, right, k


def test_rigid_rope_tension_jumps_exactly_at_the_breakpoint() -> None:
    # At t = 10 s the slew stops braking (phi'' -0.4 -> 0 rad/s^2) and the luffing cylinder
    # starts (s'' 0 -> 0.08 m/s^2): the tip acceleration jumps, and with the rigid rope the
    # tension T = m (u.g - u.a_tip - (l'' - centripetal - Baumgarte)) jumps by -m u.da_tip.
    params, left, right, k = breakpoint_runs('rigid')
    # Both runs integrate the same segments up to 10 s: the same state, bit for bit.
    np.testing.assert_array_equal(left.vector('hook')[-1], right.vector('hook')[k])
    q, qd, qdd_right = actuator_state(paper()[1], params.q0, 10.0)
    qdd_left = np.array([-0.4, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(qdd_right, [0.0, 0.08, 0.0, 0.0], atol=1e-15)
    p = parameter_vector(params)
    jump_tip = tip_state(p, q, qd, qdd_right)[6:9] - tip_state(p, q, qd, qdd_left)[6:9]
    rope = right.vector('hook')[k] - right.vector('tip')[k]
    u = rope / np.linalg.norm(rope)
    expected = -MASS * u @ jump_tip
    jump = right['tension'][k] - left['tension'][-1]
    # The jump (about 20 N here) to rounding of the tensions (~1e-12 N on 500 N): 1e-9.
    assert abs(expected) > 5.0
    assert jump == pytest.approx(expected, rel=1e-9, abs=1e-9)
    # It is a jump, not a steep slope: the step before changes T by far less.
    before = right['tension'][k - 1] - right['tension'][k - 2]
    assert abs(before) < 0.25 * abs(jump)
    # The outputs' q'' are the left limit at the end of a run and the right limit elsewhere
    # (kernels.OUTPUT_COLUMNS' documented convention).
    assert left['slew_accel'][-1] == -0.4 and left['luff_cylinder_accel'][-1] == 0.0
    assert right['slew_accel'][k] == 0.0 and right['luff_cylinder_accel'][k] == 0.08
    np.testing.assert_allclose(right.vector('tip_accel')[k],
                               tip_state(p, q, qd, qdd_right)[6:9], rtol=0, atol=1e-12)


def test_elastic_rope_does_not_see_the_acceleration_jump() -> None:
    # Section 8: for the elastic rope the tip acceleration never enters the dynamics; the
    # tension (k e + c e', e' from the continuous tip velocity) is continuous across the
    # breakpoint: left and right values equal to rounding (1e-9 N of ~500 N).
    _, left, right, k = breakpoint_runs('elastic')
    assert right['tension'][k] == pytest.approx(left['tension'][-1], abs=1e-9)
    # ... while the tip velocity has its kink there: the slew rate is at the end of its
    # braking ramp (0) and the cylinder rate at the start of its start-up (0).
    assert right['slew_rate'][k] == pytest.approx(0.0, abs=1e-15)
    assert right['slew_rate'][k - 1] == pytest.approx(0.4 * 0.02, abs=1e-12)


@pytest.mark.parametrize('method', ['adaptive', 'fixed_step'])
def test_outputs_report_right_limits_at_breakpoints(method: str) -> None:
    params, cycle = paper()
    tr = simulate(params, cycle, method=method)
    # Every breakpoint of the paper cycle is an output time (0.5 s multiples at 50 Hz); q'' at
    # each is the value on the step that starts there. Exact: the same floats.
    for t, actuator, value in ((0.0, 'slew', 0.4), (0.5, 'slew', 0.0), (9.5, 'slew', -0.4),
                               (10.0, 'luff_cylinder', 0.08), (19.5, 'luff_cylinder', -0.08),
                               (20.0, 'luff_cylinder', 0.0), (20.0, 'telescope', 0.2),
                               (30.0, 'telescope', 0.0), (30.0, 'winch', 0.2),
                               (40.0, 'winch', 0.0)):
        k = int(np.searchsorted(tr.t_ns, round(t * 1e9)))
        assert tr.t_ns[k] == round(t * 1e9)
        assert tr[f'{actuator}_accel'][k] == pytest.approx(value, abs=1e-15), (t, actuator)


def test_simulator_steps_follow_the_duty_cycle() -> None:
    # CraneSimulator ramps the rates linearly across each step; the paper's breakpoints are on
    # the 20 ms grid, so commanding the trapezoid's rates reproduces the offline fixed-step
    # run (same RK4, same substeps) to rounding: 1e-9 m after 1.2 s.
    params, cycle = paper()
    sim = CraneSimulator(params)
    n = 60
    for k in range(1, n + 1):
        sim.step(actuator_state(cycle, params.q0, k * params.step_ns / 1e9)[1])
    offline = simulate(params, cycle, duration_s=n * params.step_ns / 1e9, method='fixed_step')
    row = sim.outputs()
    hook = [kn.OUTPUT_COLUMNS.index(f'hook_{c}') for c in 'xyz']
    np.testing.assert_allclose(row[hook], offline.vector('hook')[-1], rtol=0, atol=1e-9)
    assert sim.t_ns == offline.t_ns[-1]


CHILD = """
import json, sys
import numpy as np
from crane_sim.model import kernels
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import simulate
scenario = load_scenario([sys.argv[1]])
tr = simulate(scenario.dynamics, scenario.cycle, duration_s=0.5)
print(json.dumps({'jit': hasattr(kernels.rhs, 'py_func'), 'status': tr.status,
                  'table': tr.table.tolist()}))
"""


def run_child(tmp_path: Path, disable_jit: bool) -> dict:
    env = dict(os.environ)
    env['PYTHONPATH'] = str(REPO) + os.pathsep + env.get('PYTHONPATH', '')
    env.pop('NUMBA_DISABLE_JIT', None)
    if disable_jit:
        env['NUMBA_DISABLE_JIT'] = '1'
    out = subprocess.run([sys.executable, '-c', CHILD, str(PAPER)], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=120, check=True)
    return json.loads(out.stdout)


def test_same_source_runs_without_numba(tmp_path: Path) -> None:
    pure = run_child(tmp_path, disable_jit=True)
    assert pure['jit'] is False and pure['status'] == kn.OK
    scenario = load_scenario([PAPER])
    compiled = simulate(scenario.dynamics, scenario.cycle, duration_s=0.5)
    assert hasattr(kn.rhs, 'py_func'), 'numba is installed: this process runs compiled code'
    table = np.array(pure['table'])
    assert table.shape == compiled.table.shape
    # The same arithmetic compiled by LLVM or run by CPython: identical up to libm rounding
    # and operation fusion, ~1e-15 relative per operation, a few thousand steps in 0.5 s;
    # 1e-9 m on positions and 1e-6 N on the tension.
    hook = [kn.OUTPUT_COLUMNS.index(f'hook_{c}') for c in 'xyz']
    np.testing.assert_allclose(table[:, hook], compiled.vector('hook'), rtol=0, atol=1e-9)
    tension = kn.OUTPUT_COLUMNS.index('tension')
    np.testing.assert_allclose(table[:, tension], compiled['tension'], rtol=0, atol=1e-6)
    np.testing.assert_allclose(table, compiled.table, rtol=1e-9, atol=1e-9)


def test_core_imports_no_rclpy(tmp_path: Path) -> None:
    code = ('import sys\nimport crane_sim.model.system, crane_sim.model.scenario\n'
            'import crane_sim.model\n'
            "print(sorted(m for m in sys.modules if m == 'rclpy' or m.startswith('rclpy.')"
            " or m.endswith('_msgs') or '_msgs.' in m))\n")
    env = dict(os.environ)
    env['PYTHONPATH'] = str(REPO) + os.pathsep + env.get('PYTHONPATH', '')
    out = subprocess.run([sys.executable, '-c', code], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == '[]', out.stdout
    # The check itself works: importing rclpy would show (where it is installed).
    probe = subprocess.run([sys.executable, '-c', 'import rclpy'], env=env, cwd=tmp_path,
                           capture_output=True, timeout=60)
    if probe.returncode == 0:
        seen = subprocess.run(
            [sys.executable, '-c', "import sys, rclpy; print('rclpy' in sys.modules)"],
            env=env, cwd=tmp_path, capture_output=True, text=True, timeout=60, check=True)
        assert seen.stdout.strip() == 'True'


def test_params_vector_is_what_the_kernels_read() -> None:
    params = dynamics(**{'load.size_m': [0.8, 0.5, 0.3125]})
    p = parameter_vector(params)
    assert p.shape == (kn.N_P,)
    # J_H = J_C + m (|r_h|^2 I - r_h r_h^T), r_h = (0, 0, c/2): the parallel-axis theorem.
    j_c = p[kn.P_JC:kn.P_JC + 9].reshape(3, 3)
    j_h = p[kn.P_JH:kn.P_JH + 9].reshape(3, 3)
    np.testing.assert_allclose(np.diag(j_c), [50 / 12 * (0.25 + 0.3125 ** 2),
                                              50 / 12 * (0.64 + 0.3125 ** 2),
                                              50 / 12 * (0.64 + 0.25)], rtol=1e-15)
    np.testing.assert_allclose(j_h - j_c, np.diag([1, 1, 0]) * 50 * 0.15625 ** 2, atol=1e-14)
    np.testing.assert_allclose(p[kn.P_JC_INV:kn.P_JC_INV + 9].reshape(3, 3) @ j_c, np.eye(3),
                               atol=1e-14)
    assert isinstance(params, DynamicsParams)
