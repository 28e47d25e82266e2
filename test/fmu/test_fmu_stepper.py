"""The FMU's communication steps on the core, without an FMI master: the step rule, the held
inputs against the offline command-table run, the state for roll-back, and the refusals."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import CONFIG, REPO

from crane_sim.control.loop import closed_loop, controller_settings
from crane_sim.fmu.stepper import CoSimCrane, StepRefused, substeps_for
from crane_sim.fmu.variables import COMMAND_INPUTS
from crane_sim.model.commanded import simulate_commands
from crane_sim.model.kernels import OUTPUT_COLUMNS
from crane_sim.model.scenario import load_scenario
from crane_sim.model.schema import max_accels
from crane_sim.model.system import CraneSimulator, simulate

HOOK = OUTPUT_COLUMNS.index('hook_x')
RATE = OUTPUT_COLUMNS.index('slew_rate')
FIXED = {'integrator.method': 'fixed_step'}


def _scenario(**overrides: object):
    return load_scenario([CONFIG / 'paper_cycle.yaml'], overrides=FIXED | overrides)


def _hooks(crane: CoSimCrane, steps: int, h: float, rates=None) -> np.ndarray:
    out = [crane.outputs()[HOOK:HOOK + 3]]
    for k in range(steps):
        crane.step(crane.t_ns / 1e9, h, None if rates is None else rates[k])
        out.append(crane.outputs()[HOOK:HOOK + 3])
    return np.array(out)


def test_substep_rule() -> None:
    """The fewest substeps that keep each no longer than the node's (1/(50 Hz 20) = 1 ms)."""
    params = _scenario().dynamics
    assert [substeps_for(params, int(h * 1e6)) for h in (20, 10, 25, 1.5, 0.5, 1)] == [
        20, 10, 25, 2, 1, 1]


def test_duty_cycle_at_the_node_step_is_the_offline_run() -> None:
    """At 20 ms steps the FMU repeats crane-sim simulate --method fixed_step: the same RK4
    substeps split at the same breakpoints, so the hook agrees to rounding (1e-12 m)."""
    scenario = _scenario()
    ref = simulate(scenario.dynamics, scenario.cycle, duration_s=12.0, method='fixed_step')
    hooks = _hooks(CoSimCrane(scenario, 'duty_cycle', 12.0), 600, 0.02)
    assert np.abs(hooks - ref.vector('hook')).max() < 1e-12


def test_duty_cycle_at_other_steps_converges() -> None:
    """At 10 ms (1 ms substeps, as the node) and 40 ms (20 substeps of 2 ms) the hook stays
    within RK4's error of the 20 ms run: 1e-6 m at 1 ms substeps, and more at 2 ms (h^4:
    16 times the 1 ms error), measured below 1e-5 m."""
    scenario = _scenario()
    ref = _hooks(CoSimCrane(scenario, 'duty_cycle'), 500, 0.02)
    fine = _hooks(CoSimCrane(scenario, 'duty_cycle'), 1000, 0.01)[::2]
    coarse = _hooks(CoSimCrane(scenario, 'duty_cycle'), 250, 0.04)
    assert np.abs(fine - ref).max() < 1e-6
    assert np.abs(coarse - ref[::2]).max() < 1e-5


def _rates(n: int, h: float) -> np.ndarray:
    t = np.arange(n) * h
    return np.column_stack([0.2 * np.sin(2 * np.pi * t / 10), 0.03 * np.sin(2 * np.pi * t / 5),
                            0.05 * np.sin(2 * np.pi * t / 4), 0.05 * np.sin(2 * np.pi * t / 3)])


def _max_accel(scenario) -> np.ndarray:
    return np.array([value for _, value in max_accels(scenario.parameters)])


def test_held_inputs_are_the_offline_held_command_run() -> None:
    """Rates held over each step give, step for step, the hook of simulate_commands with the
    same rows held within the same max_accel.* (the offline run splits RK4 at every row as the
    FMU steps): 1e-9 m."""
    scenario = _scenario()
    rates = _rates(300, 0.02)
    rates[100:, 2] += 0.1           # a jump of 0.1 m/s: 5 steps of telescope ramp at 1 m/s^2
    hooks = _hooks(CoSimCrane(scenario, 'inputs'), 300, 0.02, rates)
    t_ns = np.arange(300, dtype=np.int64) * 20_000_000
    ref = simulate_commands(scenario.dynamics, t_ns, rates, hold=True, duration_s=6.0,
                            max_accel=_max_accel(scenario))
    assert np.abs(hooks - ref.vector('hook')).max() < 1e-9
    unlimited = simulate_commands(scenario.dynamics, t_ns, rates, hold=True, duration_s=6.0)
    assert np.abs(hooks - unlimited.vector('hook')).max() > 1e-4


def test_an_input_jump_ramps_at_max_accel_as_crane_simulator() -> None:
    """Held inputs that jump by more than max_accel.* allows in a step (slew 0 -> 0.31 rad/s
    at 1 rad/s^2, winch 0 -> 0.62 m/s at 2 m/s^2, 20 ms steps): the rates ramp at the limit,
    step for step as CraneSimulator.step ramps the same commands (the same segments: the
    hook to rounding, 1e-12 m), while the limit binds (15 steps); the step that ends
    within reach holds the input from its start (the FMU's rule for held inputs)."""
    scenario = _scenario()
    accel = _max_accel(scenario)
    jump = np.array([0.31, 0.0, 0.0, 0.62])
    crane = CoSimCrane(scenario, 'inputs')
    sim = CraneSimulator(scenario.dynamics, accel)
    for k in range(1, 16):
        crane.step(crane.t_ns / 1e9, 0.02, jump)
        reached = sim.step(jump)
        assert np.array_equal(crane.rates, reached)
        assert np.abs(crane.outputs()[HOOK:HOOK + 3] - sim.outputs()[HOOK:HOOK + 3]).max() < 1e-12
        expected = np.minimum(jump, accel * 0.02 * k)
        assert np.allclose(crane.rates, expected, rtol=0, atol=1e-12)
        assert np.allclose(crane.outputs()[RATE:RATE + 4], expected, rtol=0, atol=1e-12)
    crane.step(crane.t_ns / 1e9, 0.02, jump)
    assert np.array_equal(crane.rates, jump)
    held = crane.snapshot()['segs']
    assert np.array_equal(held.v[0], jump) and np.array_equal(held.a[0], np.zeros(4))


def test_feedback_commander_is_the_offline_closed_loop() -> None:
    """commander feedback at the crane's step (20 ms) repeats crane-sim simulate --commander
    feedback (control.loop.closed_loop, fixed-step): the same measurements, commands and RK4
    substeps, so the hook agrees to rounding (1e-12 m); a step of another size is refused."""
    files = [CONFIG / 'benchmarks' / 'antisway_demo.yaml']
    scenario = load_scenario(files, overrides=FIXED)
    settings = controller_settings(files, {'controller': 'feedback'})
    ref = closed_loop(scenario, settings, name='feedback', duration_s=16.0)
    crane = CoSimCrane(scenario, 'feedback', settings=settings)
    hooks = _hooks(crane, 800, 0.02)
    assert np.abs(hooks - ref.vector('hook')).max() < 1e-12
    assert np.abs(np.diff(hooks[:, 0])).max() > 1e-4        # it moved
    with pytest.raises(StepRefused, match="communication step size = 0.01 s with commander "
                       "'feedback': allowed: the control period"):
        CoSimCrane(scenario, 'feedback', settings=settings).step(0.0, 0.01)


def test_snapshot_restore_repeats_the_steps() -> None:
    """get state, step, set state, step again: the same hook, bit for bit."""
    crane = CoSimCrane(_scenario(), 'inputs')
    rates = _rates(100, 0.02)
    _hooks(crane, 50, 0.02, rates)
    saved = crane.snapshot()
    first = _hooks(crane, 50, 0.02, rates[50:])
    crane.restore(saved)
    second = _hooks(crane, 50, 0.02, rates[50:])
    assert np.array_equal(first, second) and crane.t_ns == 2_000_000_000


@pytest.mark.parametrize(('t', 'h', 'rates', 'said'), [
    (0.0, 0.0, [0.0] * 4, 'communication step size = 0.0 s: allowed: > 0 s'),
    (0.0, -0.02, [0.0] * 4, 'communication step size = -0.02 s'),
    (0.0, math.nan, [0.0] * 4, 'communication step size = nan s'),
    (0.5, 0.02, [0.0] * 4, 'communication point = 0.5 s: allowed: the last one, 0.0 s'),
    (0.0, 0.02, [math.nan, 0, 0, 0], f'input {COMMAND_INPUTS[0]} = nan rad/s: allowed: a finite'),
    (0.0, 0.02, [0, 0.25, 0, 0], f'input {COMMAND_INPUTS[1]} = 0.25 m/s: beyond the actuator'
     "'s largest rate; allowed: |rate| <= max_rate.luff_cylinder_m_per_s = 0.2"),
    (0.0, 4.0, [0, 0, 0.4, 0], f'input {COMMAND_INPUTS[2]} = 0.4 drives telescope past its '
     'limit 3.2 m'),
])
def test_refused_steps(t: float, h: float, rates: list[float], said: str) -> None:
    """Each bad step is refused with the variable, the value and what is allowed; the state
    stays, and every later step is refused until restore()."""
    crane = CoSimCrane(_scenario(), 'inputs')
    saved = crane.snapshot()
    y = crane.y.copy()
    with pytest.raises(StepRefused) as err:
        crane.step(t, h, np.array(rates, dtype=float))
    assert said in str(err.value)
    assert crane.t_ns == 0 and np.array_equal(crane.y, y)
    with pytest.raises(StepRefused, match='an earlier step was refused'):
        crane.step(0.0, 0.02, np.zeros(4))
    crane.restore(saved)
    crane.step(0.0, 0.02, np.zeros(4))
    assert crane.t_ns == 20_000_000


def test_core_nodes_and_cli_import_no_fmu_extra() -> None:
    """pythonfmu, fmpy and libcosimpy are the FMU extra: the core, the nodes, the stepper, the
    variables table and the command line import none of them until an FMU command runs."""
    code = ('import sys, crane_sim.model.system, crane_sim.model.commanded, '
            'crane_sim.nodes.dynamics, crane_sim.nodes.control_profiles, crane_sim.cli, '
            'crane_sim.fmu.stepper, crane_sim.fmu.variables, crane_sim.param_docs; '
            "print(sorted(m for m in ('pythonfmu', 'fmpy', 'libcosimpy') if m in sys.modules))")
    out = subprocess.run([sys.executable, '-c', code], cwd=REPO, capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == '[]'


def test_wind_inputs() -> None:
    """With wind.drag on, the mean wind's speed and direction are inputs, not parameters; fed
    their params-file values they leave the offline run as it is (1e-12 m), and a stronger
    wind pushes the hook further downwind (along +y, the direction 90 deg)."""
    from crane_sim.fmu.variables import variables
    names = {v.name: v.causality for v in variables(True)}
    assert names['wind.mean_speed_m_per_s'] == names['wind.direction_deg'] == 'input'
    assert 'wind.mean_speed_m_per_s' not in {v.name for v in variables(False)
                                             if v.causality == 'input'}
    scenario = load_scenario([CONFIG / 'scenarios' / 'crosswind_gust.yaml'], overrides=FIXED)
    wind = scenario.dynamics.wind
    speed, direction = wind.mean_speed_m_per_s, math.degrees(wind.direction_rad)
    ref = simulate(scenario.dynamics, scenario.cycle, duration_s=4.0, method='fixed_step')
    crane, strong = CoSimCrane(scenario, 'duty_cycle'), CoSimCrane(scenario, 'duty_cycle')
    hooks, pushed = [], []
    for k in range(200):
        crane.set_wind(speed, direction)
        strong.set_wind(speed + 5.0, 90.0)
        crane.step(k * 0.02, 0.02)
        strong.step(k * 0.02, 0.02)
        hooks.append(crane.outputs()[HOOK:HOOK + 3])
        pushed.append(strong.outputs()[HOOK:HOOK + 3])
    assert np.abs(np.array(hooks) - ref.vector('hook')[1:]).max() < 1e-12
    assert pushed[-1][1] - hooks[-1][1] > 1e-3


def test_adaptive_steps_stay_with_the_offline_adaptive_run() -> None:
    """integrator.method adaptive: DOP853 restarted at every 20 ms point stays within 1e-8 m
    of the offline adaptive run (one DOP853 run over the cycle, rtol 1e-9; measured 5e-10 m
    over the paper's 50 s)."""
    scenario = load_scenario([CONFIG / 'paper_cycle.yaml'])
    ref = simulate(scenario.dynamics, scenario.cycle, duration_s=12.0)
    hooks = _hooks(CoSimCrane(scenario, 'duty_cycle', 12.0), 600, 0.02)
    assert np.abs(hooks - ref.vector('hook')).max() < 1e-8


HEAVY = CONFIG / 'scenarios' / 'heavy_lift_over_side.yaml'
_HOOK = slice(OUTPUT_COLUMNS.index('hook_x'), OUTPUT_COLUMNS.index('hook_x') + 3)


def test_the_fmu_tips_at_the_offline_run_s_step() -> None:
    """config/scenarios/heavy_lift_over_side.yaml at the node's 20 ms step: the stepper
    refuses the step that tips the crane (27.58 -> 27.60 s, as simulate's TippingError) with
    the same line, its outputs are simulate's last row (fixed step: the same arithmetic, to
    the bit), and every later step is refused."""
    from crane_sim.errors import TippingError
    scenario = load_scenario([HEAVY], overrides=FIXED)
    with pytest.raises(TippingError) as tipped:
        simulate(scenario.dynamics, scenario.cycle)
    ref = tipped.value.trajectory
    crane = CoSimCrane(scenario, 'duty_cycle')
    k = 0
    with pytest.raises(StepRefused) as refused:
        while k < 2000:
            crane.step(k * 0.02, 0.02)
            k += 1
    assert k == 1379 and crane.t_ns == ref.t_ns[-1] == 27_600_000_000
    assert str(refused.value).startswith(str(tipped.value))
    assert 'about edge 1-2 (pads 1 and 2)' in str(refused.value)
    assert np.array_equal(crane.outputs(), ref.table[-1])
    with pytest.raises(StepRefused, match='an earlier step was refused'):
        crane.step(27.6, 0.02)


def test_a_tipped_start_is_refused_up_front() -> None:
    """500 kg over the side at rest: the initial state already stands outside the pads; the
    FMU's crane is refused when it is built (leaving initialization mode), naming why."""
    from crane_sim.errors import ParameterError
    scenario = load_scenario([HEAVY], overrides={'crane.initial_slew_rad': 1.5708,
                                                 'load.mass_kg': 500.0}, check_cycle=False)
    with pytest.raises(ParameterError, match='the initial state tips the crane: at t = 0'):
        CoSimCrane(scenario, 'inputs')


def test_the_fmu_s_duty_cycle_passes_the_load_moment_limiter() -> None:
    """The heavy lift with stability.limiter on, at the node's 20 ms step: the FMU's crane
    stands for the whole 45 s as the offline run with the limiter does, the same commands cut
    at the same steps (fixed step, the same arithmetic: the hook to 1e-9 m, the limiter's log
    equal), the slew stopped near 60.9 deg."""
    scenario = load_scenario([HEAVY], overrides=FIXED | {'stability.limiter': True})
    ref = simulate(scenario.dynamics, scenario.cycle)
    crane = CoSimCrane(scenario, 'duty_cycle')
    hooks = [crane.outputs()[_HOOK]]
    for k in range(len(ref.t_ns) - 1):
        crane.step(k * 0.02, 0.02)
        hooks.append(crane.outputs()[_HOOK])
    assert np.max(np.abs(np.array(hooks) - ref.vector('hook'))) < 1e-9
    assert crane.limiter.log.summary() == ref.limiter.summary()
    assert sum(crane.limiter.log.cut_steps) > 0
    assert math.degrees(crane.q[0]) == pytest.approx(60.85, abs=0.1)


def test_the_fmu_s_inputs_pass_the_load_moment_limiter() -> None:
    """230 kg with the telescope out, a held slew input of 0.1 rad/s towards +y: without the
    limiter the FMU refuses the step that tips the crane about edge 1-2; with it the slew
    input is cut (the drive brakes within max_accel) and the crane stands for 20 s."""
    over = {'crane.initial_telescope_m': 3.1, 'load.mass_kg': 230.0}
    held = np.array([0.1, 0.0, 0.0, 0.0])
    for limiter in (False, True):
        scenario = load_scenario([HEAVY], overrides=FIXED | over | {
            'stability.limiter': limiter}, check_cycle=False)
        crane = CoSimCrane(scenario, 'inputs')
        if not limiter:
            with pytest.raises(StepRefused, match='about edge 1-2'):
                for k in range(1000):
                    crane.step(k * 0.02, 0.02, held)
            continue
        for k in range(1000):
            crane.step(k * 0.02, 0.02, held)
        assert crane.limiter.log.cut_steps[0] > 0 and crane.rates[0] == 0.0
        assert math.degrees(crane.q[0]) < 70.0
