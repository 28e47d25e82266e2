"""The adaptive integrator's dense output: DOP853 takes the steps its tolerance allows and the
outputs inside a step come from its 7th-order continuous extension. Checked against single
steps landing on the outputs, against tight runs, at breakpoints, across a slack rope tightening,
and for runs integrated in pieces."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pytest
from model_helpers import BODIES, PAPER, at_rest, dynamics

from crane_sim.model import kernels as kn
from crane_sim.model import system
from crane_sim.model.enums import Body
from crane_sim.model.params import DutyCycle, DynamicsParams
from crane_sim.model.profiles import cycle_segments
from crane_sim.model.rotations import ORIENT_AT
from crane_sim.model.scenario import load_scenario
from crane_sim.timebase import to_ns

BODY_1 = PAPER.parent / 'loads' / 'paper_body_1.yaml'


def paper(model: str, coupling: str, rtol: float) -> tuple[DynamicsParams, DutyCycle]:
    sc = load_scenario([PAPER, BODY_1], overrides={'load.model': model,
                                                  'load.coupling': coupling})
    return dataclasses.replace(sc.dynamics, rtol=rtol, atol=rtol / 10), sc.cycle


@dataclass
class Step:
    """One accepted step: its start (s, state), its end (s) and the output rows it filled."""

    t0: float
    y0: np.ndarray
    t1: float
    rows: range


@dataclass
class StepLog:
    steps: list[Step]
    t_out: np.ndarray
    states: np.ndarray
    auxes: np.ndarray
    segs: object
    p: np.ndarray


def call(params: DynamicsParams, segs, p, y, t0, t_out, budget, carry):  # type: ignore[no-untyped-def]
    states = np.zeros((len(t_out), len(y)))
    auxes = np.zeros((len(t_out), kn.N_AUX))
    status, rows = kn.run_adaptive(y, t0, t_out, segs.t, segs.q, segs.v, segs.a, p,
                                   params.rtol, params.atol, system.MAX_STEPS, budget,
                                   system.adaptive_max_step(params),
                                   *system._TABLEAU, states, auxes, np.zeros(3, dtype=np.int64),
                                   carry)
    assert status == kn.OK
    return rows, states, auxes


def step_log(params: DynamicsParams, cycle: DutyCycle, duration_s: float) -> StepLog:
    """The run integrated one accepted step per kernel call (pieces of one step)."""
    end_ns = to_ns(duration_s)
    t_out = np.arange(0, end_ns + 1, params.step_ns, dtype=np.int64) / 1e9
    segs = cycle_segments(cycle, params.q0, end_ns)
    p = system.parameter_vector(params)
    y = system.initial_state(params)
    states = np.zeros((len(t_out), len(y)))
    auxes = np.zeros((len(t_out), kn.N_AUX))
    carry = np.array([1e-3, 0.0, 0.0])
    steps, rows = [], 0
    while rows < len(t_out):
        t0, y0 = float(carry[2]), y.copy()
        filled, part, part_aux = call(params, segs, p, y, t0, t_out[rows:], 1, carry)
        states[rows:rows + filled] = part[:filled]
        auxes[rows:rows + filled] = part_aux[:filled]
        if rows or t0 > 0.0:
            steps.append(Step(t0, y0, float(carry[2]), range(rows, rows + filled)))
        rows += filled
    return StepLog(steps, t_out, states, auxes, segs, p)


def tension_at(log: StepLog, t: float, y: np.ndarray) -> float:
    """The rope's tension (N) in state y at t, from the right-hand side."""
    j = kn.segment_index(log.segs.t, t, 0)
    dy, aux = np.zeros_like(y), np.zeros(kn.N_AUX)
    kn.rhs(t, y, log.segs.t[j], log.segs.q[j], log.segs.v[j], log.segs.a[j], log.p, dy, aux)
    return float(aux[kn.AUX_TENSION])


@pytest.mark.parametrize('model, coupling, duration_s', [('particle', 'one_way', 10.0),
                                                         ('rigid_body', 'full', 5.0)])
def test_dense_output_equals_a_step_landing_on_the_output(model: str, coupling: str,
                                                          duration_s: float) -> None:
    params, cycle = paper(model, coupling, 1e-6)
    log = step_log(params, cycle, duration_s)
    ratios = []
    for step in log.steps:
        for k in step.rows:
            t = log.t_out[k]
            if not step.t0 < t < step.t1 - 1e-12:
                continue
            # The same start, one DOP853 step ending on the output (finish_step applied too).
            carry = np.array([1.0, 0.0, 0.0])
            y = step.y0.copy()
            _, landed, _ = call(params, log.segs, log.p, y, step.t0, np.array([t]), 0, carry)
            scale = params.atol + params.rtol * np.abs(landed[0])
            ratios.append(float(np.max(np.abs(log.states[k] - landed[0]) / scale)))
    assert len(ratios) > 0.5 * len(log.t_out)   # most outputs are interpolated
    # The continuous extension is of order 7, the step of order 8, and only the step's error is
    # controlled: the interpolant strays from the landed step by up to several times the
    # scaled tolerance (measured 8.8 particle, 2.0 full; median 0.023, 0.029; with the steps
    # capped at |h lambda| 2.8 instead of 1.8 on the rope's bounce: 2.1e2 and 98). Bounds 50
    # and 0.1.
    assert max(ratios) < 50.0
    assert float(np.median(ratios)) < 0.1


def paper_body(body: int, rtol: float) -> tuple[DynamicsParams, DutyCycle]:
    """The paper's cycle with body 1, 2 or 3 as the full rigid body (load.coupling full)."""
    sc = load_scenario([PAPER, BODIES[body - 1]], overrides={'load.model': 'rigid_body',
                                                             'load.coupling': 'full'})
    return dataclasses.replace(sc.dynamics, rtol=rtol, atol=rtol / 10), sc.cycle


@pytest.mark.parametrize('body', [1, 2, 3])
def test_full_body_at_rtol_1e6_follows_the_tight_run(body: int) -> None:
    # The goal: every output's hook within 1e-6 m of the run at rtol 1e-12, with fewer steps
    # than outputs. Measured 3.8e-8, 1.5e-8, 3.2e-8 m in 1972, 1751, 1604 steps for the 2501
    # outputs; with the step cap at |h lambda| 2.8 instead of 1.8, body 1 strayed by 4.1e-6 m.
    params, cycle = paper_body(body, 1e-6)
    tight = system.simulate(dataclasses.replace(params, rtol=1e-12, atol=1e-13), cycle)
    run = system.simulate(params, cycle)
    assert run.status == tight.status == kn.OK
    assert run.stats['steps'] < 0.8 * len(run.t)
    err = np.linalg.norm(run.vector('hook') - tight.vector('hook'), axis=1).max()
    assert err < 1e-6


@pytest.mark.parametrize('model, coupling, rtol, bound', [
    ('particle', 'one_way', 1e-6, 1e-6), ('rigid_body', 'one_way', 1e-6, 1e-6),
    ('rigid_body', 'full', 1e-9, 1e-7)])
def test_hook_follows_the_tight_run(model: str, coupling: str, rtol: float,
                                    bound: float) -> None:
    # Measured over the 50 s cycle (body 1) against rtol 1e-12: particle 4.5e-8 m, one_way
    # 4.7e-8 m (rtol 1e-6); full 2.2e-8 m at the configured rtol 1e-9.
    params, cycle = paper(model, coupling, rtol)
    tight = system.simulate(dataclasses.replace(params, rtol=1e-12, atol=1e-13), cycle)
    run = system.simulate(params, cycle)
    assert run.status == tight.status == kn.OK
    if rtol >= 1e-6:   # fewer steps than outputs (the old integrator took one per output)
        assert run.stats['steps'] < 0.8 * len(run.t)
    err = np.linalg.norm(run.vector('hook') - tight.vector('hook'), axis=1).max()
    assert err < bound


def test_steps_keep_the_cap_and_outputs_a_unit_quaternion() -> None:
    params, cycle = paper('rigid_body', 'full', 1e-6)
    log = step_log(params, cycle, 10.0)
    h_max = system.adaptive_max_step(params)
    # |h lambda| <= 1.8 on the rope's axial mode of the full body 1 (71 rad/s): 25 ms.
    assert 0.02 < h_max < 0.03
    longest = max(s.t1 - s.t0 for s in log.steps)
    assert longest <= h_max * (1.0 + 1e-12)
    assert longest > 0.9 * h_max            # the cap is what bounds the quiet steps
    # Between outputs the quaternion is left as the steps carry it; every output, inside a
    # step or at its end, has it normalised (to rounding).
    at = ORIENT_AT
    norms = np.linalg.norm(log.states[:, at:at + 4], axis=1)
    assert np.abs(norms - 1.0).max() < 1e-15
    ends = [s for s in log.steps if not any(abs(log.t_out[k] - s.t1) < 1e-12 for k in s.rows)]
    drift = max(abs(float(np.linalg.norm(s.y0[at:at + 4])) - 1.0) for s in log.steps)
    assert ends and drift > 1e-15          # the steps' own states are not normalised


OFF_GRID = {  # breakpoints between the 20 ms outputs
    'ramp_time_s': 0.3, 'cycle_duration_s': 4.0,
    'slew.start_s': [0.1234], 'slew.stop_s': [2.0101], 'slew.peak_velocity': [0.5],
    'luff_cylinder.start_s': [0.5557], 'luff_cylinder.stop_s': [3.3333],
    'luff_cylinder.peak_velocity': [0.05],
    'winch.start_s': [1.0007], 'winch.stop_s': [3.9001], 'winch.peak_velocity': [-0.2]}


def test_a_step_never_crosses_a_breakpoint() -> None:
    cycle = DutyCycle.from_parameters(OFF_GRID)
    params = dynamics(**{'load.model': 'rigid_body', 'integrator.rtol': 1e-6,
                         'integrator.atol': 1e-7})
    log = step_log(params, cycle, 4.0)
    ends = {s.t1 for s in log.steps}
    inner = [float(b) for b in log.segs.t[1:-1]]
    assert len(inner) == 12
    for b in inner:
        assert b in ends, b                         # a step ends exactly on it
        assert not any(s.t0 < b < s.t1 for s in log.steps), b
    # ... while the steps between are free: longer than the 20 ms output step.
    assert max(s.t1 - s.t0 for s in log.steps) > 0.03


def slack_start(**flat: object) -> DynamicsParams:
    """The particle dropped from 8 cm above the rope's length: slack, taut, slack again. The
    outputs at 1 kHz put outputs inside even the short steps near a switch: with the redo off,
    the test below fails (outputs at 0.204 and 0.205 s interpolated across the tightening)."""
    return dynamics(**{'load.model': 'particle', 'initial_load.hook_depth': 'given',
                       'initial_load.zeta_m': 1.42, 'initial_load.eta_m': 0.0,
                       'rate_hz': 1000.0, 'integrator.rtol': 1e-6, 'integrator.atol': 1e-7,
                       **flat})


def test_no_output_is_interpolated_across_a_slack_rope_tightening() -> None:
    params = slack_start()
    log = step_log(params, at_rest(), 3.0)
    switching = 0
    for step in log.steps:
        taut0 = tension_at(log, step.t0, step.y0) > 0.0
        inner = [k for k in step.rows if step.t0 < log.t_out[k] < step.t1 - 1e-12]
        end_row = [k for k in step.rows if k not in inner]
        y1 = log.states[end_row[0]] if end_row else None
        if y1 is None:   # the step ends between outputs: its end is the next step's start
            nxt = next(s for s in log.steps if s.t0 == step.t1)
            y1 = nxt.y0
        taut1 = tension_at(log, step.t1, y1) > 0.0
        if taut0 != taut1:
            switching += 1
            assert not inner, (step.t0, step.t1)   # the switch step holds no output
        for k in inner:
            assert (log.auxes[k, kn.AUX_TENSION] > 0.0) == taut0, log.t_out[k]
    # The drop tightens the rope, the bounce slackens it again: several switches.
    assert switching >= 3
    # And each switch was redone onto an output, at a cost in rejected steps.
    run = system.simulate(params, at_rest(), duration_s=3.0)
    assert run.stats['rejected'] >= switching


@pytest.mark.parametrize('params', [slack_start(),
                                    paper('rigid_body', 'full', 1e-6)[0]], ids=['slack', 'full'])
def test_pieces_join_bit_for_bit(params: DynamicsParams,
                                 monkeypatch: pytest.MonkeyPatch) -> None:
    cycle = at_rest() if params.load.model is Body.PARTICLE else paper('rigid_body', 'full',
                                                                    1e-6)[1]
    whole = system.simulate(params, cycle, duration_s=6.0)
    monkeypatch.setattr(system, 'CHUNK_WALL_S', 0.0)   # every piece one step long
    tiny = system.simulate(params, cycle, duration_s=6.0)
    assert whole.status == tiny.status == kn.OK
    np.testing.assert_array_equal(tiny.table, whole.table)
    assert tiny.stats['steps'] == whole.stats['steps']
    assert tiny.stats['rejected'] == whole.stats['rejected']
