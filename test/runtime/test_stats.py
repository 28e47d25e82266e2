"""crane_sim.runtime.stats: periods, jitter, costs and rates on a fake clock."""
from __future__ import annotations

import pytest

from crane_sim.runtime.stats import StepStats

STEP_NS = 20_000_000


class FakeClock:
    def __init__(self) -> None:
        self.now = 10.0

    def __call__(self) -> float:
        return self.now


def run_steps(stats: StepStats, clock: FakeClock, periods_s: list[float],
              integrate_s: float = 0.001, publish_s: float = 0.002) -> None:
    """Steps started periods_s apart, each integrating then publishing."""
    for period in periods_s:
        started = stats.step_started()
        clock.now += integrate_s
        integrated = clock.now
        clock.now += publish_s
        stats.step_done(started, integrated)
        clock.now += period - integrate_s - publish_s


def test_periods_jitter_and_costs():
    clock = FakeClock()
    stats = StepStats(clock=clock)
    # Paced at factor 1 (20 ms): the periods 20, 20, 22, 18 ms (the last step has no successor).
    run_steps(stats, clock, [0.020, 0.020, 0.022, 0.018, 0.020])
    figures = stats.figures(5 * STEP_NS, STEP_NS, 1.0)
    assert stats.steps == 5
    assert figures['step_period_samples'] == 4
    assert figures['step_period_ms_max'] == pytest.approx(22.0)
    assert figures['step_period_ms_p50'] == pytest.approx(20.0)
    assert figures['step_jitter_ms_max'] == pytest.approx(2.0)
    assert figures['step_jitter_ms_p50'] == pytest.approx(1.0)   # of 0, 0, 2, 2
    assert figures['step_cost_ms_mean'] == pytest.approx(3.0)
    assert figures['integrate_cost_ms_mean'] == pytest.approx(1.0)
    # 5 steps (100 ms simulated) over the 100 ms the window lasted.
    assert figures['achieved_rate_hz'] == pytest.approx(50.0)
    assert figures['real_time_factor'] == pytest.approx(1.0)


def test_costs_are_per_window_and_hold_with_the_rates_while_no_step_is_taken():
    clock = FakeClock()
    stats = StepStats(clock=clock)
    run_steps(stats, clock, [0.010] * 4)
    first = stats.figures(4 * STEP_NS, STEP_NS, 2.0)
    assert first['real_time_factor'] == pytest.approx(2.0)
    assert first['step_cost_ms_mean'] == pytest.approx(3.0)
    clock.now += 5.0   # paused (stop_at_s): no step in this window, the last real figures hold
    second = stats.figures(4 * STEP_NS, STEP_NS, 2.0)
    assert second['step_cost_ms_mean'] == pytest.approx(3.0)
    assert second['integrate_cost_ms_mean'] == pytest.approx(1.0)
    assert second['real_time_factor'] == pytest.approx(2.0)   # the last window's figure
    run_steps(stats, clock, [0.010] * 2, publish_s=0.004)   # a new window of its own
    assert stats.figures(6 * STEP_NS, STEP_NS, 2.0)['step_cost_ms_mean'] == pytest.approx(5.0)
    assert second['step_period_samples'] == 3   # periods are kept across windows


def test_a_break_leaves_the_pause_out_and_free_runs_have_no_jitter():
    clock = FakeClock()
    stats = StepStats(clock=clock)
    run_steps(stats, clock, [0.001, 0.001])
    stats.break_period()
    clock.now += 3.0   # a pause
    run_steps(stats, clock, [0.001])
    figures = stats.figures(3 * STEP_NS, STEP_NS, 0.0)
    assert figures['step_period_samples'] == 1
    assert figures['step_period_ms_max'] == pytest.approx(1.0)
    assert figures['step_jitter_ms_max'] == 0.0


def test_reset_forgets_everything():
    clock = FakeClock()
    stats = StepStats(clock=clock)
    run_steps(stats, clock, [0.02] * 3)
    stats.reset()
    figures = stats.figures(0, STEP_NS, 1.0)
    assert stats.steps == 0 and figures['step_period_samples'] == 0
    assert figures['achieved_rate_hz'] == 0.0 and figures['step_period_ms_max'] == 0.0


def test_the_command_wait_and_the_pacing_wait_are_apart():
    clock = FakeClock()
    stats = StepStats(clock=clock)
    for _ in range(4):   # 1 ms for the command, then 17 ms for the deadline, 2 ms of step
        started = clock.now
        stats.step_done(stats.step_started(), started + 0.001, waited=0.001, paced=0.017)
        clock.now += 0.020
    figures = stats.figures(4 * STEP_NS, STEP_NS, 1.0)
    assert figures['command_wait_ms_mean'] == pytest.approx(1.0)
    assert figures['pacing_wait_ms_mean'] == pytest.approx(17.0)
    assert figures['pacing_wait_ms_max'] == pytest.approx(17.0)
