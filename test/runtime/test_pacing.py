"""crane_sim.runtime.pacing: deadlines on a fake clock (the pacer only reads the clock)."""
from __future__ import annotations

import pytest

from crane_sim.runtime.pacing import BUSY_WAIT_S, CATCH_UP_STEPS, MAX_SERVE_S, SPIN_MARGIN_S, Pacer

STEP_NS = 20_000_000   # 50 Hz


class FakeClock:
    """A wall clock that moves when told to (sleeping, serving), and by TICK_S per reading
    (the busy wait reads it until the deadline)."""

    TICK_S = 1e-6

    def __init__(self, now: float = 100.0) -> None:
        self.now = now
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        self.now += self.TICK_S
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += seconds


def pacer(clock: FakeClock) -> Pacer:
    return Pacer(clock=clock, sleep=clock.sleep)


def test_deadlines_follow_the_simulated_time_scaled_by_the_factor():
    clock = FakeClock()
    pace = pacer(clock)
    assert not pace.anchored
    first = pace.deadline(0, STEP_NS, 2.0)
    assert pace.anchored
    assert first == pytest.approx(100.0 + 0.020 / 2.0, abs=1e-5)
    # Step k is due k steps of 10 ms later, however late the caller asks (within the margin).
    clock.now = first + 0.004
    assert pace.deadline(5 * STEP_NS, STEP_NS, 2.0) == pytest.approx(100.0 + 6 * 0.010, abs=1e-5)


def test_late_steps_do_not_drift_and_far_behind_re_anchors():
    clock = FakeClock()
    pace = pacer(clock)
    pace.deadline(0, STEP_NS, 1.0)
    # A few steps late: the deadline stays on the grid (the step goes at once).
    clock.now = 100.0 + 0.020 * (CATCH_UP_STEPS - 1)
    assert pace.deadline(0, STEP_NS, 1.0) == pytest.approx(100.020, abs=1e-5)
    # More than CATCH_UP_STEPS behind: pace from the present, no race to catch up.
    clock.now = 100.0 + 0.020 * (CATCH_UP_STEPS + 2)
    assert pace.deadline(0, STEP_NS, 1.0) == pytest.approx(clock.now + 0.020, abs=1e-5)


def test_restart_anchors_at_the_present():
    clock = FakeClock()
    pace = pacer(clock)
    pace.deadline(0, STEP_NS, 1.0)
    clock.now += 0.5
    pace.restart()
    assert not pace.anchored
    assert pace.deadline(40 * STEP_NS, STEP_NS, 1.0) == pytest.approx(clock.now + 0.020, abs=1e-5)


def test_wait_serves_callbacks_then_sleeps_then_returns_at_the_deadline():
    clock = FakeClock()
    pace = pacer(clock)
    deadline = pace.deadline(0, STEP_NS, 1.0)
    served: list[float] = []

    def serve(timeout: float) -> None:
        served.append(timeout)
        clock.now += timeout   # an executor that found nothing to do

    assert pace.wait(deadline, serve, lambda: True)
    assert served == [pytest.approx(0.020 - SPIN_MARGIN_S, abs=1e-5)]
    assert clock.sleeps == [pytest.approx(SPIN_MARGIN_S - BUSY_WAIT_S, abs=1e-5)]
    assert deadline <= clock.now < deadline + 1e-5


def test_wait_gives_up_when_the_step_is_off_or_a_callback_restarts_the_pace():
    clock = FakeClock()
    pace = pacer(clock)
    deadline = pace.deadline(0, STEP_NS, 1.0)
    assert not pace.wait(deadline, lambda s: None, lambda: False)   # e.g. paused meanwhile
    assert not pace.wait(deadline, lambda s: pace.restart(), lambda: True)   # factor changed
    assert clock.now < deadline


def test_a_paced_run_needs_a_positive_factor():
    with pytest.raises(ValueError, match='factor 0.0'):
        Pacer().deadline(0, STEP_NS, 0.0)


def test_a_long_wait_is_served_in_bounded_slices_and_a_new_factor_ends_it():
    """The slowest factor with the slowest rate: 1e6 s per step, waited in slices of at most
    MAX_SERVE_S, each followed by a look at whether the pace changed (a live parameter)."""
    clock = FakeClock()
    pace = pacer(clock)
    deadline = pace.deadline(0, 1000 * 1_000_000_000, 1e-3)
    assert deadline == pytest.approx(clock.now + 1e6, rel=1e-9)
    served: list[float] = []

    def serve(timeout: float) -> None:
        served.append(timeout)
        clock.now += timeout
        if len(served) == 50:
            pace.restart()   # real_time_factor set meanwhile

    assert not pace.wait(deadline, serve, lambda: True)
    assert len(served) == 50 and max(served) <= MAX_SERVE_S


def test_a_late_step_still_serves_callbacks_once():
    """A crane that cannot keep up with its factor (1e6) stays deaf to nothing: each late
    step serves once, without waiting, and a callback that restarts the pace is heard."""
    clock = FakeClock()
    pace = pacer(clock)
    deadline = pace.deadline(0, STEP_NS, 1e6)
    clock.now += 1.0   # far behind
    served: list[float] = []
    assert pace.wait(deadline, served.append, lambda: True)
    assert served == [0.0] and not clock.sleeps
    assert not pace.wait(deadline, lambda s: pace.restart(), lambda: True)
