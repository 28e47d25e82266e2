"""Trapezoid pulses (docs/model.md section 3): exact integrals and the segment table."""
from __future__ import annotations

import numpy as np
import pytest
from model_helpers import PAPER, dynamics
from scipy.integrate import quad
from scipy.optimize import brentq

from crane_sim.errors import ParameterError
from crane_sim.model.params import DutyCycle, Pulse
from crane_sim.model.profiles import (
    actuator_state,
    check_cycle_limits,
    cycle_segments,
    pulse_state,
    to_ns,
)
from crane_sim.model.schema import CONTROL_NODE, max_rates
from crane_sim.params_file import node_parameters, read_params_files

PULSES = [Pulse(0.0, 10.0, 0.2, 0.5), Pulse(10.0, 20.0, 0.04, 0.5),
          Pulse(3.25, 4.5, -0.7, 0.5), Pulse(1.0, 2.0, 0.1, 0.5),  # shortest: two ramps only
          Pulse(0.1, 7.3, 1.5, 0.25)]


def velocity_trapezoid(pulse: Pulse, t: float) -> float:
    """Section 3's velocity, written out."""
    t0, t1, v, tr = pulse.start_s, pulse.stop_s, pulse.peak_velocity, pulse.ramp_s
    if t0 <= t < t0 + tr:
        return v * (t - t0) / tr
    if t0 + tr <= t < t1 - tr:
        return v
    if t1 - tr <= t < t1:
        return v * (t1 - t) / tr
    return 0.0


@pytest.mark.parametrize('pulse', PULSES)
def test_travel_is_exact(pulse: Pulse) -> None:
    travel = pulse.peak_velocity * (pulse.stop_s - pulse.start_s - pulse.ramp_s)
    # After the pulse the travel is V (t1 - t0 - tr), to rounding (1e-14 of the travel).
    for t in (pulse.stop_s, pulse.stop_s + 3.0):
        x, v, a = pulse_state(pulse, t)
        assert x == pytest.approx(travel, rel=1e-14, abs=1e-15)
        assert v == 0.0 and a == 0.0
    assert pulse_state(pulse, pulse.start_s - 1e-9) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize('pulse', PULSES)
def test_position_is_the_quadrature_of_velocity(pulse: Pulse) -> None:
    t0, t1, tr = pulse.start_s, pulse.stop_s, pulse.ramp_s
    marks = [t0, t0 + tr, t1 - tr, t1]
    for t in np.linspace(t0 - 0.5, t1 + 0.5, 37):
        # Adaptive Gauss-Kronrod on the piecewise-linear velocity, split at its kinks:
        # exact to ~1e-13; tolerance 1e-11 in the pulse's unit times s.
        inner = [m for m in marks if t0 - 1.0 < m < t]
        integral = quad(lambda s: pulse_state(pulse, s)[1], t0 - 1.0, t, points=inner or None,
                        epsabs=1e-13, epsrel=1e-13, limit=200)[0] if t > t0 - 1.0 else 0.0
        x, v, _ = pulse_state(pulse, t)
        assert x == pytest.approx(integral, abs=1e-11)
        assert v == pytest.approx(velocity_trapezoid(pulse, t), abs=1e-14)


@pytest.mark.parametrize('pulse', PULSES)
def test_acceleration_on_the_ramps(pulse: Pulse) -> None:
    t0, t1, peak, tr = pulse.start_s, pulse.stop_s, pulse.peak_velocity, pulse.ramp_s
    ramp_acc = peak / tr
    # Exactly +-V/tr (same float operation); at a breakpoint the right limit (code convention).
    for t, want in ((t0, ramp_acc), (t0 + 0.3 * tr, ramp_acc), (t0 + tr, 0.0),
                    (0.5 * (t0 + t1), 0.0), (t1 - tr, -ramp_acc), (t1 - 0.1 * tr, -ramp_acc),
                    (t1, 0.0), (t0 - 0.01, 0.0)):
        if t1 - t0 == 2 * tr and t == t0 + tr:
            want = -ramp_acc  # no plateau: the braking ramp starts where the start-up ends
        assert pulse_state(pulse, t)[2] == want, t
    # The acceleration is the derivative of the velocity: central differences inside a
    # ramp are exact for a linear function (rounding 1e-9 with h = 1e-6 s).
    h = 1e-6
    for t in (t0 + 0.5 * tr, t1 - 0.5 * tr):
        fd = (pulse_state(pulse, t + h)[1] - pulse_state(pulse, t - h)[1]) / (2 * h)
        assert fd == pytest.approx(pulse_state(pulse, t)[2], rel=1e-7)


def multi_pulse_cycle() -> DutyCycle:
    return DutyCycle.from_parameters({
        'slew.start_s': [0.0, 12.0, 14.0], 'slew.stop_s': [10.0, 16.0, 15.0],
        'slew.peak_velocity': [0.2, -0.3, 0.1],
        'luff_cylinder.start_s': [10.0, 21.3], 'luff_cylinder.stop_s': [20.0, 23.0],
        'luff_cylinder.peak_velocity': [0.04, -0.05],
        'winch.start_s': [30.0, 30.5], 'winch.stop_s': [40.0, 33.0],
        'winch.peak_velocity': [0.1, 0.05]})


def test_several_pulses_per_actuator_sum() -> None:
    cycle = multi_pulse_cycle()
    q0 = (0.1, 1.369277, 2.0, 1.5)
    rng = np.random.default_rng(7)
    for t in np.concatenate([rng.uniform(0, 50, 200), [12.0, 14.5, 30.5, 33.0]]):
        q, qd, qdd = actuator_state(cycle, q0, float(t))
        for i, pulses in enumerate(cycle.pulses):
            states = np.array([pulse_state(p, float(t)) for p in pulses]).reshape(-1, 3)
            # Superposition, exact up to summation order (1e-14).
            assert q[i] == pytest.approx(q0[i] + states[:, 0].sum(), abs=1e-14)
            assert qd[i] == pytest.approx(states[:, 1].sum(), abs=1e-14)
            assert qdd[i] == pytest.approx(states[:, 2].sum(), abs=1e-14)
    q_end = actuator_state(cycle, q0, 50.0)[0]
    travel = [0.2 * 9.5 - 0.3 * 3.5 + 0.1 * 0.5, 0.04 * 9.5 - 0.05 * 1.2, 0.0,
              0.1 * 9.5 + 0.05 * 2.0]
    np.testing.assert_allclose(q_end - q0, travel, rtol=0, atol=1e-13)


def off_grid_cycle() -> DutyCycle:
    # Breakpoints that are not exact binary fractions: 3.9001 - 0.3 is 3.6001000000000003 in
    # floating point while the table's boundary 3600100000 ns reads back as 3.6001.
    return DutyCycle.from_parameters({
        'ramp_time_s': 0.3, 'cycle_duration_s': 4.0,
        'slew.start_s': [0.1234], 'slew.stop_s': [2.0101], 'slew.peak_velocity': [0.5],
        'luff_cylinder.start_s': [0.5557], 'luff_cylinder.stop_s': [3.3333],
        'luff_cylinder.peak_velocity': [0.05],
        'winch.start_s': [1.0007], 'winch.stop_s': [3.9001], 'winch.peak_velocity': [-0.2]})


@pytest.mark.parametrize('make', [multi_pulse_cycle, off_grid_cycle])
def test_segment_table_breaks_at_every_breakpoint(make) -> None:  # noqa: ANN001
    cycle = make()
    q0 = (0.0, 1.369277, 2.0, 1.5)
    end_ns = to_ns(cycle.duration_s)
    table = cycle_segments(cycle, q0, end_ns)
    marks = {0, end_ns}
    for pulses in cycle.pulses:
        for p in pulses:
            marks |= {to_ns(t) for t in (p.start_s, p.start_s + p.ramp_s, p.stop_s - p.ramp_s,
                                         p.stop_s)}
    # Every pulse breakpoint is a boundary, in exact integer nanoseconds, and nothing else.
    assert table.t_ns.tolist() == sorted(marks)
    assert np.all(np.diff(table.t_ns) > 0)
    # Inside every segment the acceleration is constant and the quadratic matches the pulses.
    for j in range(len(table.q)):
        a, b = table.t[j], table.t[j + 1]
        for t in np.linspace(a, b, 7)[1:-1]:
            want = actuator_state(cycle, q0, float(t))
            got = table.state_at(float(t))
            for w, g in zip(want, got):
                # Same polynomial evaluated from a different origin: 1e-12 (m, m/s, m/s^2).
                np.testing.assert_allclose(g, w, rtol=0, atol=1e-12)
        # Continuity of q and q' across the boundary (the left limit of the quadratic).
        tau = b - a
        left_q = table.q[j] + table.v[j] * tau + 0.5 * table.a[j] * tau * tau
        right = actuator_state(cycle, q0, float(b))
        np.testing.assert_allclose(left_q, right[0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(table.v[j] + table.a[j] * tau, right[1], rtol=0, atol=1e-12)
    # The acceleration changes at each interior boundary (no spurious splits here).
    assert all(np.any(table.a[j] != table.a[j + 1]) for j in range(len(table.q) - 1))


def test_segment_table_truncates_at_the_end() -> None:
    cycle = multi_pulse_cycle()
    table = cycle_segments(cycle, (0.0, 1.369277, 2.0, 1.5), to_ns(12.3))
    # Boundaries past 12.3 s are dropped; the run's end is the last boundary.
    assert table.t_ns[-1] == to_ns(12.3)
    assert table.t_ns.tolist() == [0, to_ns(0.5), to_ns(9.5), to_ns(10.0), to_ns(10.5),
                                   to_ns(12.0), to_ns(12.3)]


def test_cycle_limits_are_checked_through_the_whole_motion() -> None:
    params = dynamics()
    # Telescope 2.0 m + 0.1 m/s * (t1 - t0 - 0.5): 12.5 s of pulse reach 3.2 m exactly (allowed);
    # a pulse 0.1 s longer passes the 3.20 m limit.
    ok = DutyCycle.from_parameters({'telescope.start_s': [0.0], 'telescope.stop_s': [12.5],
                                    'telescope.peak_velocity': [0.1]})
    check_cycle_limits(params, ok)
    bad = DutyCycle.from_parameters({'telescope.start_s': [0.0], 'telescope.stop_s': [12.6],
                                     'telescope.peak_velocity': [0.1]})
    with pytest.raises(ParameterError, match=r'telescope.*3\.2'):
        check_cycle_limits(params, bad)
    # Out and back with overlapping ramps: in the segment [15.22, 15.62) s the rope length
    # is 2.996 m at both ends but 3.004 m at the turning point (15.42 s), past the 3.00 m
    # limit; the check must look at the vertex of the quadratic, not just at the boundaries.
    overshoot = DutyCycle.from_parameters({
        'winch.start_s': [0.0, 15.12], 'winch.stop_s': [15.72, 31.0],
        'winch.peak_velocity': [0.1, -0.1]})
    table = cycle_segments(overshoot, params.q0, to_ns(50.0))
    assert np.all(table.q[:, 3] < 3.0)
    assert actuator_state(overshoot, params.q0, 15.42)[0][3] == pytest.approx(3.004, abs=1e-9)
    # Reported: the crossing time (the root of the quadratic, found here independently) and
    # the furthest the rope would go on that segment.
    crossing = brentq(lambda t: actuator_state(overshoot, params.q0, t)[0][3] - 3.0,
                      15.22, 15.42, xtol=1e-9)
    with pytest.raises(ParameterError,
                       match=rf'past its limit 3 m at t = {crossing:.3f} s \(to 3\.004 m'):
        check_cycle_limits(params, overshoot)


def paper_cycle(**extra: object) -> DutyCycle:
    return DutyCycle.from_parameters({**node_parameters(read_params_files([PAPER]),
                                                        CONTROL_NODE), **extra})


def test_repeat_checks_every_repetition() -> None:
    """The paper's cycle moves the luffing cylinder by +0.38 m (0.04 m/s for 9.5 s) from
    s0 = 1.5145 m: the second cycle would pass the 2.0 m stroke limit, so repeat is refused;
    a cycle whose net travel passes the limit only after 12 more cycles is refused naming
    repetition 13 (telescope: 2.0 m + n * 0.095 m + 0.095 m > 3.2 m first for n = 12)."""
    params = dynamics()
    check_cycle_limits(params, paper_cycle())
    with pytest.raises(ParameterError, match=r'repeat = True.*luff_cylinder by \+0\.38 m per '
                                             r'cycle, so repetition 2 .* 2 m.*return_to_start'):
        check_cycle_limits(params, paper_cycle(repeat=True))
    slow = paper_cycle(**{'repeat': True, 'telescope.peak_velocity': [0.01],
                          'luff_cylinder.peak_velocity': [0.0], 'winch.peak_velocity': [0.0]})
    assert slow.travel()[2] == pytest.approx(0.095)
    with pytest.raises(ParameterError, match='telescope by \\+0.095 m per cycle, so '
                                             'repetition 13 '):
        check_cycle_limits(params, slow)


def test_return_to_start_makes_the_paper_cycle_repeatable() -> None:
    """The return leg starts at 50 s; each actuator drives back at its own peak velocity, the
    slowest (slew: 1.9 rad at 0.2 rad/s, plus one ramp) taking 10 s. After the leg every
    actuator is back at q0 (to rounding) and at rest; the rates stay within the pulses' peaks."""
    params = dynamics()
    cycle = paper_cycle(repeat=True, return_to_start=True)
    assert cycle.duration_s == pytest.approx(60.0) and cycle.return_leg_s == pytest.approx(10.0)
    assert np.allclose(cycle.travel(), 0.0, atol=1e-15)
    q, qd, _ = actuator_state(cycle, params.q0, cycle.duration_s)
    np.testing.assert_allclose(q, params.q0, atol=1e-12)
    np.testing.assert_array_equal(qd, np.zeros(4))
    check_cycle_limits(params, cycle, max_rates({}))
    rates = np.array([actuator_state(cycle, params.q0, t)[1]
                      for t in np.linspace(50.0, 60.0, 1001)])
    assert np.all(np.abs(rates) <= np.array([0.2, 0.04, 0.1, 0.1]) * (1 + 1e-12))
    assert np.all(rates[1:-1, 0] < 0.0)   # slew comes back all the way through the leg


def test_rate_limits_are_checked_where_pulses_overlap() -> None:
    """Two overlapping winch pulses of 0.6 m/s (ramps 0.1 s) sum to 1.2 m/s on [0.6, 0.9] s,
    above the default max_rate.winch_m_per_s of 1.0 m/s; either alone is allowed (the rope
    stays within its limits: 1.5 m + 2 * 0.54 m)."""
    params = dynamics()
    alone = DutyCycle.from_parameters({'ramp_time_s': 0.1, 'winch.start_s': [0.0],
                                       'winch.stop_s': [1.0], 'winch.peak_velocity': [0.6]})
    check_cycle_limits(params, alone, max_rates({}))
    both = DutyCycle.from_parameters({'ramp_time_s': 0.1, 'winch.start_s': [0.0, 0.5],
                                      'winch.stop_s': [1.0, 1.5],
                                      'winch.peak_velocity': [0.6, 0.6]})
    with pytest.raises(ParameterError, match=r'winch at 1\.2 m/s .*max_rate\.winch_m_per_s = '
                                             r'1 m/s'):
        check_cycle_limits(params, both, max_rates({}))
    check_cycle_limits(params, both, max_rates({'max_rate.winch_m_per_s': 1.5}))
