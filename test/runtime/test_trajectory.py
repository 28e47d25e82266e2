"""The trajectory follower without ROS: interpolation against exact polynomials, the paper's
cycle as a trajectory against the trapezoid pulses, every refusal with its result code, stops
within the acceleration limits, and generated goals and forward commands (hypothesis) that
never drive the crane past a limit."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crane_sim.errors import ParameterError
from crane_sim.model.commanded import command_segments
from crane_sim.model.enums import InputShaper
from crane_sim.model.profiles import cycle_segments, to_ns
from crane_sim.model.scenario import load_scenario
from crane_sim.runtime import trajectory as tr
from crane_sim.runtime.trajectory import JOINTS, Goal, Point, ResultCode, TrajectoryRefused

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / 'config' / 'paper_cycle.yaml'
NS = tr.NS
Q0 = np.array([0.0, 1.3692771582990166, 2.0, 1.5])
LIMITS = tr.Limits(np.array([-math.inf, 1.2, 1.8, 0.3]), np.array([math.inf, 2.0, 3.2, 3.0]),
                   np.array([0.5, 0.2, 0.5, 1.0]), np.array([1.0, 0.4, 1.0, 2.0]))
SETTINGS = tr.Settings()


def goal(*points: Point, names=tr.JOINTS, stamp_ns=0) -> Goal:
    return Goal(tuple(names), tuple(points), stamp_ns)


def to(q, t_s, v=None, a=None) -> Point:
    return Point(tuple(q), () if v is None else tuple(v), () if a is None else tuple(a), (),
                 int(round(t_s * NS)))


def follow(plan, ticks, q0=Q0):
    """Run the follower over ticks with the state it commands; the commands (n, 4)."""
    f = tr.Follower(LIMITS, SETTINGS, q0)
    f.follow(plan)
    out, outcomes = [], []
    for k in range(ticks):
        tick = f.tick(k * SETTINGS.period_ns, f.q_commanded, f.rates)
        out.append(tick.rates)
        if tick.outcome is not None:
            outcomes.append(tick.outcome)
    return f, np.array(out), outcomes


def test_the_paper_cycle_as_a_trajectory_is_the_cycle():
    """Cubic segments through the breakpoints are the trapezoid pulses (quadratic positions),
    so the commanded motion equals the duty cycle's to rounding (1e-12)."""
    scenario = load_scenario([PAPER])
    cycle, q0 = scenario.cycle, np.array(scenario.dynamics.q0)
    plan = tr.plan(tr.cycle_goal(cycle, q0), 0, q0, np.zeros(4), SETTINGS, LIMITS)
    end = to_ns(cycle.duration_s)
    segs = command_segments(q0, *tr.command_table(plan, q0, LIMITS, SETTINGS, end), end,
                            hold=False)
    ref = cycle_segments(cycle, q0, to_ns(cycle.duration_s))
    for t in np.arange(0.0, cycle.duration_s, 0.013):
        q, v, _ = segs.state_at(t)
        rq, rv, _ = ref.state_at(t)
        assert np.abs(q - rq).max() < 1e-12 and np.abs(v - rv).max() < 1e-12


def test_the_shipped_paper_trajectory_is_generated_from_the_cycle():
    scenario = load_scenario([PAPER])
    want = tr.goal_mapping(tr.cycle_goal(scenario.cycle, scenario.dynamics.q0))
    got = yaml.safe_load((REPO / 'config' / 'trajectories' / 'paper_cycle.yaml').read_text())
    assert got == want


@pytest.mark.parametrize('degree', [1, 3, 5])
def test_interpolation_matches_the_polynomial_through_the_points(degree):
    """A segment holding positions (linear), + velocities (cubic), + accelerations (quintic)
    is the unique polynomial of that degree matching its ends: checked against one."""
    rng = np.random.default_rng(degree)
    coef = rng.normal(size=(degree + 1, 4)) * 0.05
    T = 2.0

    def poly(t, d=0):
        return sum(math.perm(k, d) * coef[k] * t ** (k - d) for k in range(d, degree + 1))
    start = Q0 + poly(0.0)
    q_now = start
    pts = [to(Q0 + poly(t), t, poly(t, 1) if degree >= 3 else None,
              poly(t, 2) if degree == 5 else None) for t in (1.0, T)]
    g = goal(*pts)
    # The first point's segment starts from the state now: give it the polynomial's there.
    v_now = poly(0.0, 1) if degree >= 3 else np.zeros(4)
    plan = tr.plan(g, 0, q_now, v_now, tr.Settings(allow_nonzero_velocity_at_trajectory_end=True),
                   tr.Limits(LIMITS.q_low - 10, LIMITS.q_high + 10, LIMITS.max_rate * 100,
                             LIMITS.max_accel))
    if degree == 5:   # the state now carries no acceleration: compare from the first point
        times = np.linspace(1.0, T, 11)
    elif degree == 3:
        times = np.linspace(0.0, T, 21)
    else:
        times = np.linspace(1.0, T, 11)
    q, v, _ = plan.sample((times * NS).astype(np.int64))
    assert np.abs(q - (Q0 + np.array([poly(t) for t in times]))).max() < 1e-12
    if degree >= 3:
        assert np.abs(v - np.array([poly(t, 1) for t in times])).max() < 1e-12


BAD = [
    (goal(to(Q0, 1.0), names=('slew', 'luff_cylinder', 'telescope', 'jib')),
     ResultCode.INVALID_JOINTS, "unknown joint 'jib'"),
    (goal(to(Q0, 1.0), names=('slew', 'slew', 'telescope', 'winch')),
     ResultCode.INVALID_JOINTS, "'slew' named 2 times"),
    (goal(to(Q0[:2], 1.0), names=('slew', 'winch')), ResultCode.INVALID_JOINTS, 'leaves out'),
    (goal(to(Q0, 1.0), names=()), ResultCode.INVALID_JOINTS, 'no joint_names'),
    (goal(), ResultCode.INVALID_GOAL, 'no points'),
    (goal(*[to(Q0, 1.0 + i) for i in range(tr.MAX_POINTS + 1)]), ResultCode.INVALID_GOAL,
     'at most 10000'),
    (goal(to([math.nan, *Q0[1:]], 1.0)), ResultCode.INVALID_GOAL, "position of 'slew' is nan"),
    (goal(to(Q0, 1.0, [0, math.inf, 0, 0])), ResultCode.INVALID_GOAL, 'velocity'),
    (goal(to(Q0, 2.0), to(Q0, 1.0)), ResultCode.INVALID_GOAL, 'strictly increasing'),
    (goal(to(Q0, 1.0), to(Q0, 1.0)), ResultCode.INVALID_GOAL, 'strictly increasing'),
    (goal(to(Q0, -1.0)), ResultCode.INVALID_GOAL, '>= 0'),
    (goal(to(Q0[:3], 1.0)), ResultCode.INVALID_GOAL, '3 positions for 4 joints'),
    (goal(to(Q0, 1.0, [0.0] * 3)), ResultCode.INVALID_GOAL, '3 velocities'),
    (goal(to(Q0, 1.0, [0.0] * 4, [0.0] * 5)), ResultCode.INVALID_GOAL, '5 accelerations'),
    (goal(Point(tuple(Q0), (), (), (1.0,) * 4, NS)), ResultCode.INVALID_GOAL, 'effort'),
    (goal(to(Q0, 1.0, [0.1, 0, 0, 0])), ResultCode.INVALID_GOAL, 'last point has velocity'),
    (goal(to(Q0, 1.0), stamp_ns=1), ResultCode.OLD_HEADER_TIMESTAMP, 'before now'),
    (goal(to(Q0, 1.0), stamp_ns=10 ** 18), ResultCode.INVALID_GOAL, 'at most 86400 s ahead'),
    (goal(to(Q0 + [3.0, 0, 0, 0], 1.0)), ResultCode.INVALID_GOAL, "'slew' would move at"),
    (goal(to(Q0 + [0, 0, 0, 2.0], 60.0)), ResultCode.INVALID_GOAL,
     "'winch' would pass its limit"),
    (goal(to(Q0, 1e7)), ResultCode.INVALID_GOAL, 'command periods'),
]


@pytest.mark.parametrize('bad, code, words', BAD, ids=[b[2] for b in BAD])
def test_a_bad_goal_is_refused_with_its_code_and_reason(bad, code, words):
    with pytest.raises(TrajectoryRefused) as err:
        tr.plan(bad, 100 * NS, Q0, np.zeros(4), SETTINGS, LIMITS)
    assert err.value.code == code
    assert words in str(err.value)


def test_a_partial_goal_holds_the_other_joints_when_allowed():
    g = goal(to([0.3, 2.2], 3.0, [0.0, 0.0]), names=('slew', 'telescope'))
    plan = tr.plan(g, 0, Q0, np.zeros(4), tr.Settings(allow_partial_joints_goal=True), LIMITS)
    q, _, _ = plan.sample(np.arange(0, 4 * NS, NS // 10))
    assert np.all(q[:, [1, 3]] == Q0[[1, 3]])
    assert q[-1, 0] == pytest.approx(0.3) and q[-1, 2] == pytest.approx(2.2)


def test_a_goal_succeeds_with_its_end_errors_and_a_shaped_one_names_its_end():
    g = goal(to(Q0 + [0.4, 0.05, 0.1, 0.2], 4.0, [0.0] * 4))
    plan = tr.plan(g, 0, Q0, np.zeros(4), SETTINGS, LIMITS)
    f, rates, outcomes = follow(plan, 260)
    assert [o.code for o in outcomes] == [ResultCode.SUCCESSFUL]
    # The crane integrates the sampled rates by the trapezoid rule: at the goal within
    # 1e-4 of the cubic's end (a 4 s move sampled at 50 Hz; the error is O(dt^2)).
    assert np.abs(f.q_commanded - (Q0 + [0.4, 0.05, 0.1, 0.2])).max() < 1e-4
    scenario = load_scenario([REPO / 'config' / 'antisway_demo.yaml'])
    shapers = tr.design_shapers(scenario.dynamics, InputShaper.ZVD, 0.05, 1.5, 0.0, 50.0)
    shaped = tr.plan(g, 0, Q0, np.zeros(4), SETTINGS, LIMITS, lambda q: shapers)
    assert shaped.end_s == pytest.approx(4.0 + max(t[-1] for _, t in shapers))
    _, _, outcomes = follow(shaped, 400)
    assert outcomes[0].code == ResultCode.SUCCESSFUL and 'shaped' in outcomes[0].message


def test_a_cancel_stops_within_the_acceleration_limits_and_holds():
    g = goal(to(Q0 + [1.0, 0.1, 0.2, 0.5], 6.0, [0.0] * 4))
    plan = tr.plan(g, 0, Q0, np.zeros(4), SETTINGS, LIMITS)
    f = tr.Follower(LIMITS, SETTINGS, Q0)
    f.follow(plan)
    rates = []
    for k in range(150):
        if k == 100:
            f.stop(tr.Outcome(None, 'canceled'))
        tick = f.tick(k * SETTINGS.period_ns, f.q_commanded, f.rates)
        rates.append(tick.rates)
        if tick.outcome is not None:
            assert tick.outcome.message == 'canceled' and k > 100
            break
    else:
        pytest.fail('the stop never ended')
    rates = np.array(rates)
    change = np.abs(np.diff(rates, axis=0)) / (SETTINGS.period_ns / NS)
    assert np.all(change <= LIMITS.max_accel * (1 + 1e-9))
    assert not rates[-1].any()


def test_path_and_goal_tolerances_abort_with_their_codes():
    g = goal(to(Q0 + [0.4, 0, 0, 0], 4.0, [0.0] * 4))
    plan = tr.plan(g, 0, Q0, np.zeros(4), tr.Settings(path_position=np.full(4, 0.01)), LIMITS)
    f = tr.Follower(LIMITS, SETTINGS, Q0)
    f.follow(plan)
    tick = f.tick(0, Q0 + [0.05, 0, 0, 0], np.zeros(4))    # measured 0.05 rad off
    assert tick.outcome.code == ResultCode.PATH_TOLERANCE_VIOLATED
    assert "'slew' is -0.05 rad off" in tick.outcome.message
    plan = tr.plan(g, 0, Q0, np.zeros(4), tr.Settings(goal_position=np.full(4, 0.01),
                                                      goal_time_s=0.5), LIMITS)
    f = tr.Follower(LIMITS, SETTINGS, Q0)
    f.follow(plan)
    outcomes = []
    for k in range(300):   # the crane stuck at the start
        tick = f.tick(k * SETTINGS.period_ns, Q0, np.zeros(4))
        if tick.outcome is not None:
            outcomes.append((k, tick.outcome))
    assert [o.code for _, o in outcomes] == [ResultCode.GOAL_TOLERANCE_VIOLATED]
    assert outcomes[0][0] * 0.02 == pytest.approx(4.5 + 0.02, abs=0.021)


finite = st.floats(-1e3, 1e3, allow_nan=False)
anything = st.one_of(st.floats(allow_nan=True, allow_infinity=True), finite,
                     st.sampled_from([0.0, -0.0, 1e308, -1e308, 5e-324]))
names = st.lists(st.sampled_from(list(tr.JOINTS) + ['jib', '', 'boom_angle']), max_size=6)


@st.composite
def goals(draw):
    joints = draw(st.one_of(st.just(list(tr.JOINTS)), names))
    n = draw(st.integers(0, 6))
    width = st.one_of(st.just(len(joints)), st.integers(0, 6))
    points = []
    for _ in range(n):
        values = st.lists(st.one_of(anything, st.floats(-0.5, 0.5)), min_size=0, max_size=6)
        pos = draw(st.one_of(values, st.lists(st.floats(-0.3, 0.3), min_size=len(joints),
                                              max_size=len(joints))))
        if len(pos) == len(joints) and draw(st.booleans()):
            pos = [Q0[tr.JOINTS.index(j)] + p if j in tr.JOINTS and math.isfinite(p) else p
                   for j, p in zip(joints, pos)]
        size = draw(width)
        vel = draw(st.one_of(st.just([]), values, st.lists(st.floats(-0.3, 0.3),
                                                            min_size=size, max_size=size)))
        acc = draw(st.one_of(st.just([]), values))
        t = draw(st.one_of(st.integers(-2 * NS, 30 * NS), st.sampled_from([0, 2 ** 62])))
        points.append(Point(tuple(pos), tuple(vel), tuple(acc), (), t))
    stamp = draw(st.one_of(st.just(0), st.integers(0, 2 ** 62)))
    return Goal(tuple(joints), tuple(points), stamp)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(goals(), st.booleans(), st.booleans())
def test_generated_goals_are_refused_with_a_code_or_stay_within_every_limit(g, partial,
                                                                             nonzero_end):
    """Whatever a goal holds: a TrajectoryRefused with a result code and a reason, or a plan
    whose commands, as the follower sends them, keep within the rate and acceleration
    limits and drive every joint within its position limits."""
    s = tr.Settings(allow_partial_joints_goal=partial,
                    allow_nonzero_velocity_at_trajectory_end=nonzero_end)
    now = 5 * NS
    try:
        plan = tr.plan(g, now, Q0, np.zeros(4), s, LIMITS)
    except TrajectoryRefused as err:
        assert err.code in set(ResultCode) - {ResultCode.SUCCESSFUL} and str(err)
        return
    f = tr.Follower(LIMITS, s, Q0)
    f.follow(plan)
    previous = np.zeros(4)
    ticks = min(int((plan.end_ns - now) / s.period_ns) + 100, 1500)
    for k in range(ticks):
        tick = f.tick(now + k * s.period_ns, f.q_commanded, f.rates)
        assert np.all(np.abs(tick.rates) <= LIMITS.max_rate)
        assert np.all(np.abs(tick.rates - previous) <= LIMITS.max_accel * 0.02 * (1 + 1e-9))
        previous = tick.rates
        assert np.all(f.q_commanded >= LIMITS.q_low - 1e-9)
        assert np.all(f.q_commanded <= LIMITS.q_high + 1e-9)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(anything, max_size=8))
def test_forward_commands_of_every_length_and_value_are_checked(data):
    try:
        rates = tr.check_forward_command(data, tr.JOINTS, LIMITS)
    except ValueError as err:
        assert ('values; allowed: 4' in str(err) or 'rate of' in str(err))
        assert len(data) != 4 or not all(math.isfinite(x) for x in data) or any(
            abs(x) > lim for x, lim in zip(data, LIMITS.max_rate))
        return
    assert len(data) == 4 and np.all(np.abs(rates) <= LIMITS.max_rate)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(['joint_names', 'points', 'header', 'trajectory',
                                        'goal_tolerance', 'bogus']),
                       st.one_of(st.none(), st.integers(), st.text(max_size=3),
                                 st.lists(st.one_of(st.integers(), st.dictionaries(
                                     st.sampled_from(['positions', 'time_from_start', 'x']),
                                     st.one_of(st.integers(), st.floats(),
                                               st.lists(st.floats(), max_size=4)))),
                                          max_size=3))))
def test_trajectory_files_of_any_shape_are_read_or_refused_by_name(doc):
    from crane_sim.errors import ParameterError
    try:
        g = tr.goal_from_mapping(doc)
    except ParameterError as err:
        assert 'allowed' in str(err)
        return
    assert isinstance(g, Goal)


def test_one_time_evaluation_equals_the_sampled_one():
    """Plan.at (the follower's scalar path) against Plan.sample, shaped and unshaped, before,
    inside and after the trajectory (rounding only: 1e-12)."""
    scenario = load_scenario([REPO / 'config' / 'antisway_demo.yaml'])
    shapers = tr.design_shapers(scenario.dynamics, InputShaper.ZVD, 0.05, 1.7, 0.3, 50.0)
    g = goal(to(Q0 + [0.2, 0.05, 0.1, 0.2], 2.0, [0.1, 0.0, 0.05, 0.1], [0.0] * 4),
             to(Q0 + [0.4, 0.05, 0.2, 0.4], 4.0, [0.0] * 4, [0.0] * 4))
    for table in (None, lambda q: shapers):
        plan = tr.plan(g, NS, Q0, np.array([0.01, 0, 0, 0]), SETTINGS, LIMITS, table)
        times = np.arange(0, 10 * NS, 7_000_001, dtype=np.int64)
        q, v, a = plan.sample(times)
        for k, t in enumerate(times):
            one = plan.at(int(t))
            assert np.abs(one[0] - q[k]).max() < 1e-12
            assert np.abs(one[1] - v[k]).max() < 1e-12
            assert np.abs(one[2] - a[k]).max() < 1e-9


def test_a_goal_to_a_limit_is_refused_for_the_stop_the_acceleration_limits_add():
    """Linear interpolation steps the velocity; the acceleration limit ramps it. A crane
    already moving (a goal preempting another) at the speed of a positions-only goal ending
    at a position limit runs on past it while it stops (v^2 / 2a): refused; the same goal
    from rest (the ramp up lags as much as the stop runs on) is accepted and ends within."""
    rate = 0.1   # m/s of the luffing cylinder over 2 s
    start = np.array(Q0)
    start[1] = 2.0 - 2 * rate
    at_limit = goal(to([start[0], 2.0, start[2], start[3]], 2.0))
    with pytest.raises(TrajectoryRefused,
                       match=r"'luff_cylinder' would pass its limit at t = 2.020 s .* 2\.01"):
        tr.plan(at_limit, 0, start, np.array([0.0, rate, 0.0, 0.0]), SETTINGS, LIMITS)
    plan = tr.plan(at_limit, 0, start, np.zeros(4), SETTINGS, LIMITS)
    f, _, _ = follow(plan, 200, q0=start)
    assert f.q_commanded[1] <= 2.0 + 1e-9


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4),
       st.lists(st.floats(-0.2, 0.2), min_size=4, max_size=4))
def test_a_forward_command_held_never_drives_a_joint_past_its_limit(fraction, offset):
    """A forward command at any rate within the limits, held for 60 s from anywhere within
    the limits: the crane brakes at max_accel and stops at the limit, never past it."""
    rates = np.array(fraction) * LIMITS.max_rate
    q0 = np.clip(np.array(Q0) + offset, LIMITS.q_low, LIMITS.q_high)
    f = tr.Follower(LIMITS, SETTINGS, q0)
    f.command(rates)
    previous = np.zeros(4)
    for k in range(1500):
        tick = f.tick(k * SETTINGS.period_ns, f.q_commanded, f.rates)
        assert np.all(np.abs(tick.rates - previous) <= LIMITS.max_accel * 0.02 * (1 + 1e-9))
        previous = tick.rates
        assert np.all(f.q_commanded >= LIMITS.q_low - 1e-9)
        assert np.all(f.q_commanded <= LIMITS.q_high + 1e-9)


def test_a_throttled_line_says_how_many_events_it_stands_for() -> None:
    from crane_sim.runtime.throttle import Throttle
    throttle = Throttle(1.0)
    assert throttle.note('refused', 0.0) == 'refused (1 so far)'
    assert throttle.note('refused', 0.5) is None
    assert throttle.note('refused', 0.9) is None
    line = throttle.note('refused', 1.2)
    assert line == 'refused (this line stands for 3: 2 more since the last line; 4 so far)'
    assert throttle.note('x', 1.3) is None and throttle.total == 5


def test_a_forward_command_meets_the_stroke_limit_and_times_out() -> None:
    """A forward command that pays the winch out is held back at its limit (one limit stop,
    counted once while it pushes), never past it; with cmd_timeout the follower stops and holds
    once no command came for that long (crane time), saying so in the tick's note."""
    settings = tr.Settings(cmd_timeout_s=0.5)
    follower = tr.Follower(LIMITS, settings, Q0)
    follower.command(np.array([0.0, 0.0, 0.0, 1.0]), 0)
    dt_ns = settings.period_ns
    q, stops, t = np.array(Q0, dtype=float), [], 0
    for k in range(400):
        t = k * dt_ns
        follower.forward_at_ns = t   # a command every tick: no timeout
        tick = follower.tick(t, q, follower.rates)
        stops.extend(tick.limit_stops)
        q = follower.q_commanded.copy()
    assert stops == [3] and follower.limit_stops == 1
    assert q[3] <= LIMITS.q_high[3] + 1e-12 and q[3] > LIMITS.q_high[3] - 0.05
    follower.command(np.array([0.1, 0.0, 0.0, 0.0]), t)
    notes = []
    for k in range(1, 100):
        tick = follower.tick(t + k * dt_ns, follower.q_commanded, follower.rates)
        notes += [(k, tick.note)] if tick.note else []
    assert len(notes) == 1 and 'cmd_timeout 0.5 s' in notes[0][1]
    assert notes[0][0] * dt_ns / NS == pytest.approx(0.52, abs=1e-9)   # the first tick past
    assert not follower.rates.any() and follower.mode == tr.Mode.HOLD


def test_an_unchecked_goal_that_ends_far_says_so() -> None:
    """Goal tolerances 0 (unchecked, as joint_trajectory_controller): a crane that never moved
    still ends SUCCESSFUL, but the error_string says FAR FROM ITS TARGET with the joint and the
    error, and the outcome is marked for a WARN line; with a goal tolerance it is violated."""
    for tolerance, code in ((0.0, tr.ResultCode.SUCCESSFUL),
                            (0.005, tr.ResultCode.GOAL_TOLERANCE_VIOLATED)):
        settings = tr.Settings(goal_position=np.full(4, tolerance), goal_time_s=0.1)
        g = tr.Goal(JOINTS, (tr.Point(tuple(np.add(Q0, [0.3, 0, 0, 0])), (0.0,) * 4, (), (),
                                      2 * NS),))
        plan = tr.plan(g, 0, Q0, np.zeros(4), settings, LIMITS)
        follower = tr.Follower(LIMITS, settings, Q0)
        follower.follow(plan)
        outcome = None
        for k in range(200):
            outcome = follower.tick(k * settings.period_ns, np.array(Q0), np.zeros(4)).outcome
            if outcome is not None:
                break
        assert outcome is not None and outcome.code == code, outcome
        if code == tr.ResultCode.SUCCESSFUL:
            assert 'FAR FROM ITS TARGET: slew +0.3 rad off' in outcome.message
            assert outcome.warn


def test_a_misspelt_key_of_a_trajectory_file_is_named(tmp_path) -> None:
    path = tmp_path / 'bad.yaml'
    path.write_text('joint_names: [slew]\npoints:\n- positions: [0.1]\n  time_form_start: 1\n')
    with pytest.raises(ParameterError, match=r"unknown key 'time_form_start'; allowed: "
                       r'accelerations, effort, positions, time_from_start, velocities'):
        tr.load_trajectory_file(path)
    path.write_text('joint_names: [slew]\nheader: {stmp: 0}\npoints: []\n')
    with pytest.raises(ParameterError, match=r"header: unknown key 'stmp'; allowed: frame_id"):
        tr.load_trajectory_file(path)
