"""The follower: the controller's state machine, one command period at a time (following a plan,
stopping, holding, forward commands), and the command table offline runs integrate.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from crane_sim.runtime.trajectory.goals import Limits, Outcome, ResultCode, Settings, Vec
from crane_sim.runtime.trajectory.interpolation import Plan, brake_for_limits, limit_rates
from crane_sim.runtime.trajectory.tolerances import goal_outcome, path_violation
from crane_sim.timebase import NS


class Mode(IntEnum):
    """What the follower does."""

    HOLD = 0
    FOLLOW = 1
    STOP = 2
    FORWARD = 3



@dataclass
class Tick:
    """One command period's output: the command for the next tick and the state now."""

    rates: Vec
    desired_q: Vec
    desired_v: Vec
    desired_a: Vec
    actual_q: Vec
    actual_v: Vec
    outcome: Outcome | None = None
    limit_stops: tuple[int, ...] = ()
    """Indices in JOINTS of the joints this tick began to hold back at a position limit (the
    command would have driven them past it)."""
    note: str = ''
    """Something the follower did of its own this tick (a forward command timed out)."""


class Follower:
    """The controller's state machine, one command period at a time.

    Each tick at t_k it takes the joints' measured state there, checks the tolerances, and
    returns the command (rates at t_{k+1}) limited to the rate and acceleration limits: while
    following a plan, the plan's velocity at t_{k+1}; while stopping (a cancel, a violated
    tolerance, an empty trajectory), zero reached at max_accel; a forward command's rates;
    holding, zero.
    """

    def __init__(self, limits: Limits, settings: Settings, q0: Vec) -> None:
        self.limits = limits
        self.settings = settings
        self.mode = Mode.HOLD
        self.plan: Plan | None = None
        self.rates = np.zeros(4)
        self.q_hold = np.array(q0, dtype=float)
        self.forward = np.zeros(4)
        self._stop_outcome: Outcome | None = None
        self._first = False
        self.q_commanded = np.array(q0, dtype=float)
        """Where the commands drive the joints (4,): the measured state's stand-in until
        joint_states arrive."""
        self.forward_at_ns: int | None = None
        self.held_at_limit = np.zeros(4, dtype=bool)
        self._held_sign = np.zeros(4)
        """Joints whose command the position limits hold back now (4,)."""
        self.limit_stops = 0
        """How many times a joint began to be held back at a position limit."""

    def follow(self, new_plan: Plan) -> None:
        """Follow a plan from the next tick (replacing whatever was followed)."""
        self.plan, self.mode, self._first = new_plan, Mode.FOLLOW, True
        self._stop_outcome = None

    def stop(self, outcome: Outcome | None = None) -> None:
        """Stop within the acceleration limits and hold; outcome is reported once stopped
        (a cancel's), or None."""
        self.mode, self.plan, self._stop_outcome = Mode.STOP, None, outcome

    def command(self, rates: Vec, at_ns: int | None = None) -> None:
        """Follow a forward command's rates (4,) from the next tick; at_ns: the crane's time
        when it arrived (ns), from which Settings.cmd_timeout_s counts (None: no timeout)."""
        self.mode, self.plan, self.forward = Mode.FORWARD, None, np.array(rates, dtype=float)
        self.forward_at_ns = at_ns

    def tick(self, t_ns: int, q: Vec, v: Vec) -> Tick:
        """The command for t_k + period of the measured positions q and rates v (4,) at t_ns."""
        dt_ns = self.settings.period_ns
        dt = dt_ns / NS
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        outcome: Outcome | None = None
        note = ''
        wanted = np.zeros(4)
        desired_q, desired_v, desired_a = self.q_hold.copy(), np.zeros(4), np.zeros(4)
        if self.mode == Mode.FOLLOW and self.plan is not None:
            p = self.plan
            desired_q, desired_v, desired_a = p.at(t_ns)
            error = desired_q - q
            wanted = p.at(t_ns + dt_ns)[1] + self.settings.position_gain * error
            if t_ns < p.end_ns or self._first:
                outcome = path_violation(p, error, t_ns)
                if outcome is not None:
                    self.stop()
            self._first = False
            if outcome is None and t_ns >= p.end_ns:
                outcome = goal_outcome(p, error, v, t_ns, self.settings.unchecked_goal_warning)
                if outcome is not None and outcome.code == ResultCode.SUCCESSFUL:
                    self.mode, self.plan = Mode.HOLD, None
                    self.q_hold = desired_q.copy()
                elif outcome is not None:
                    self.stop()
        elif self.mode == Mode.FORWARD:
            timeout_ns = int(round(self.settings.cmd_timeout_s * NS))
            if (timeout_ns > 0 and self.forward_at_ns is not None
                    and t_ns - self.forward_at_ns > timeout_ns):
                note = (f'no forward command for {(t_ns - self.forward_at_ns) / NS:.3f} s '
                        f'(cmd_timeout {self.settings.cmd_timeout_s:g} s): stopping and holding')
                self.stop()
                wanted = np.zeros(4)
                desired_q = q.copy()
            else:
                wanted = self.forward
                desired_q, desired_v = q.copy(), self.forward.copy()
        elif self.mode in (Mode.STOP, Mode.HOLD):
            desired_q = q.copy() if self.mode == Mode.STOP else self.q_hold.copy()
        previous = self.rates
        limited = limit_rates(previous, wanted, self.limits, dt)
        self.rates = brake_for_limits(q, previous, limited, self.limits, dt)
        # Held back: braked this tick, or braked before and still pushed the same way (the
        # brake lets go a tick now and then as it settles: one stop, counted once).
        pushed = np.sign(wanted) == self._held_sign
        held = (np.abs(self.rates) < np.abs(limited)) | (self.held_at_limit & pushed
                                                          & (wanted != 0.0))
        stops = tuple(int(i) for i in np.nonzero(held & ~self.held_at_limit)[0])
        self._held_sign = np.where(held & ~self.held_at_limit, np.sign(wanted),
                                   np.where(held, self._held_sign, 0.0))
        self.held_at_limit = held
        self.limit_stops += len(stops)
        self.q_commanded = self.q_commanded + 0.5 * dt * (previous + self.rates)
        if self.mode == Mode.STOP and not self.rates.any():
            if self._stop_outcome is not None:
                outcome, self._stop_outcome = self._stop_outcome, None
            self.mode = Mode.HOLD
            self.q_hold = q + 0.5 * dt * v
        return Tick(self.rates.copy(), desired_q, desired_v, desired_a, q, v, outcome, stops,
                    note)



def command_table(plan_: Plan, q0: Vec, limits: Limits, settings: Settings,
                  end_ns: int) -> tuple[npt.NDArray[np.int64], Vec]:
    """The commands the follower sends for plan_ (started at 0 from rest at q0), one per tick
    from 0 to end_ns: (times (n,) ns, rates (n, 4)), the table offline runs integrate with
    --commander trajectory (model.commanded.command_segments: ramped between rows, as
    crane_dynamics follows its commands)."""
    follower = Follower(limits, settings, q0)
    follower.follow(plan_)
    t_ns = np.arange(0, end_ns + 1, settings.period_ns, dtype=np.int64)
    rates = np.zeros((len(t_ns), 4))
    for k in range(len(t_ns) - 1):
        rates[k + 1] = follower.tick(int(t_ns[k]), follower.q_commanded, rates[k]).rates
    return t_ns, rates
