"""The actuators' drives: how far a drive follows a commanded rate within one step, and the
load moment limiter that stops the commands that would raise the crane's utilisation.

A drive cannot change its rate faster than its largest acceleration (the crane_dynamics
parameters max_accel.*): asked for more, it ramps at that acceleration and gets there in later
steps. The stepper of the core (system.CraneSimulator.step) applies it to every command, and any
controller that wants to predict what the crane will do calls the same function.
"""
from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from crane_sim.model._jit import local, njit
from crane_sim.model.outriggers import tipping_load
from crane_sim.model.schema import ACTUATORS
from crane_sim.model.vectors import P_HYSTERESIS, P_LIMIT, P_LIMITER_ON, P_LIMITER_STATE

Vec = npt.NDArray[np.float64]

ACCEL_TOLERANCE = 1e-9
"""Relative slack on max_accel (a rate change within (1 + this) times the limit passes as it
is), so that a profile accelerating exactly at the limit is not altered by rounding."""


@njit
def limit_rate(previous: float, commanded: float, reach: float) -> float:
    """The rate one drive reaches at the end of a step: commanded where |commanded - previous|
    is within reach (to ACCEL_TOLERANCE), else previous moved by reach towards it.

    Args:
        previous, commanded: rates at the step's start and commanded for its end, rad/s or m/s.
        reach: the largest rate change within the step, max_accel times the step (inf: none).
    """
    change = commanded - previous
    if abs(change) > reach * (1.0 + ACCEL_TOLERANCE):
        return previous + math.copysign(reach, change)
    return commanded


def limit_rates(previous: Vec, commanded: Vec, step_s: float, max_accel: Vec) -> Vec:
    """The rates the drives reach at the end of a step, ramping from previous towards
    commanded at no more than their largest accelerations (limit_rate of each).

    Args:
        previous: the rates at the start of the step (4,), rad/s or m/s.
        commanded: the rates commanded for the end of the step (4,), same units.
        step_s: the step, s (> 0).
        max_accel: the largest |acceleration| of each drive (4,), rad/s^2 or m/s^2
            (infinity: no limit).
    Returns:
        The rates at the end of the step (4,), a new array; the inputs are not changed.
    """
    previous = np.asarray(previous, dtype=float)
    commanded = np.asarray(commanded, dtype=float)
    reach = np.asarray(max_accel, dtype=float) * step_s
    return np.array([limit_rate(float(p), float(c), float(r))
                     for p, c, r in zip(previous, commanded, reach)])


WINCH = 3
"""The winch's index in q = (phi, s, L, l): hoisting (l' < 0) raises the utilisation."""


@njit
def limiter_update(p, utilisation):
    """The load moment limiter's state after a step start at which the utilisation is
    utilisation: active from u >= stability.limit until u < limit - hysteresis; kept in
    p[P_LIMITER_STATE] (1.0 active, 0.0 not). Returns whether it is active (False with the
    limiter off)."""
    if p[P_LIMITER_ON] == 0.0:
        p[P_LIMITER_STATE] = 0.0
        return False
    active = p[P_LIMITER_STATE] != 0.0
    if not active and utilisation >= p[P_LIMIT]:
        active = True
    elif active and utilisation < p[P_LIMIT] - p[P_HYSTERESIS]:
        active = False
    p[P_LIMITER_STATE] = 1.0 if active else 0.0
    return active


@njit
def raises_utilisation(p, q, i, rate, dt):
    """Whether actuator i (0..3) at rate (rad/s or m/s) for dt (s), the others still, raises
    the utilisation: a smaller static tipping load after the move than at q (4,) now; for the
    winch, hoisting (rate < 0)."""
    if rate == 0.0:
        return False
    if i == WINCH:
        return rate < 0.0
    moved = local(4)
    for k in range(4):
        moved[k] = q[k]
    moved[i] += rate * dt
    return tipping_load(p, moved) < tipping_load(p, q)


@njit
def limit_load_moment(p, q, utilisation, commanded, dt):
    """Apply the load moment limiter (docs/model.md, "The crane on its outriggers") to the
    rates commanded (4,) for the step of dt (s) that starts at the pose q (4,) with the
    utilisation utilisation: update its state (limiter_update); while it is active, replace by
    zero each command that would raise the utilisation (raises_utilisation); the drives then
    brake within max_accel (limit_rate). commanded is changed in place.

    Returns:
        A bit mask of the actuators cut (bit i: actuator i), 0 where none was (and with the
        limiter off or inactive).
    """
    if not limiter_update(p, utilisation):
        return 0
    cut = 0
    for i in range(4):
        if raises_utilisation(p, q, i, commanded[i], dt):
            commanded[i] = 0.0
            cut |= 1 << i
    return cut


class LimiterLog:
    """What the load moment limiter did over a run, step by step: when it was active and
    which commands it cut, for a run's summary and a host's diagnostics.

    Args:
        step_s: the command period, s.
    """

    def __init__(self, step_s: float) -> None:
        self.step_s = step_s
        self.active_intervals: list[list[float]] = []
        """[start, end] (s) of each stretch the limiter was active; end the step end."""
        self.cut_steps = [0, 0, 0, 0]
        """The steps at which each actuator's command was cut (ACTUATORS' order)."""
        self.first_cut_s: list[float | None] = [None, None, None, None]
        self.last_cut_s: list[float | None] = [None, None, None, None]
        self.largest_cut = [0.0, 0.0, 0.0, 0.0]
        """The largest |command| replaced by zero per actuator, rad/s or m/s."""

    def record(self, t_s: float, active: bool, cut: int, commanded: Vec) -> None:
        """One step starting at t_s (s): the limiter's state, the bit mask of the actuators
        cut and the rates commanded before the cut (4,)."""
        if active:
            if self.active_intervals and self.active_intervals[-1][1] >= t_s - 1e-9:
                self.active_intervals[-1][1] = t_s + self.step_s
            else:
                self.active_intervals.append([t_s, t_s + self.step_s])
        for i in range(4):
            if cut >> i & 1:
                self.cut_steps[i] += 1
                if self.first_cut_s[i] is None:
                    self.first_cut_s[i] = t_s
                self.last_cut_s[i] = t_s
                self.largest_cut[i] = max(self.largest_cut[i], abs(float(commanded[i])))

    @property
    def acted(self) -> bool:
        """Whether it was ever active."""
        return bool(self.active_intervals)

    def active_s(self) -> float:
        """How long it was active in all, s."""
        return sum(end - start for start, end in self.active_intervals)

    def summary(self) -> dict[str, object]:
        """A plain record (numbers, lists, names) of what it did: active time and stretches,
        and per actuator the steps and time cut, first and last cut, largest command cut."""
        return {
            'active_s': self.active_s(),
            'active_intervals_s': [list(map(float, pair)) for pair in self.active_intervals],
            'cuts': {name: {'steps': self.cut_steps[i],
                            'time_s': self.cut_steps[i] * self.step_s,
                            'first_s': self.first_cut_s[i], 'last_s': self.last_cut_s[i],
                            'largest_command': self.largest_cut[i]}
                     for i, name in enumerate(ACTUATORS) if self.cut_steps[i]},
        }

    def describe(self) -> str:
        """One line saying what it did (for a run's summary)."""
        if not self.acted:
            return 'load moment limiter: never active'
        spans = ', '.join(f'{a:.2f} to {b:.2f} s' for a, b in self.active_intervals[:4])
        if len(self.active_intervals) > 4:
            spans += f', ... ({len(self.active_intervals)} stretches)'
        cuts = '; '.join(
            f'{name} cut {self.cut_steps[i]} steps ({self.cut_steps[i] * self.step_s:.2f} s, '
            f'{self.first_cut_s[i]:.2f} to {self.last_cut_s[i]:.2f} s)'
            for i, name in enumerate(ACTUATORS) if self.cut_steps[i])
        return (f'load moment limiter: active {self.active_s():.2f} s ({spans}); '
                + (cuts or 'no command cut'))


class LoadMomentLimiter:
    """The load moment limiter of one crane as a host applies it to its commands: the rule of
    limit_load_moment on the crane's parameter vector (its state kept there), with a log.

    Args:
        p: the crane's parameter vector (vectors.PARAMS, shared: the limiter's state lives in
            it, and the output rows read it); step_s: the command period, s.
    """

    def __init__(self, p: Vec, step_s: float) -> None:
        self._p = p
        self.step_s = step_s
        self.log = LimiterLog(step_s)
        self.cut = 0
        """The bit mask of the actuators cut at the last command (bit i: actuator i)."""

    @property
    def active(self) -> bool:
        """Whether the limiter is active (as decided at the last command)."""
        return bool(self._p[P_LIMITER_STATE] != 0.0)

    def apply(self, t_s: float, q: Vec, utilisation: float, commanded: Vec) -> Vec:
        """The rates to command from t_s (s) on, at the pose q (4,) with the utilisation of
        the state now: commanded (4,) with each command that would raise the utilisation
        replaced by zero while the limiter is active (the drives then brake within max_accel:
        limit_rates after this). A new array; commanded is not changed."""
        asked = np.array(commanded, dtype=float)
        rates = asked.copy()
        self.cut = int(limit_load_moment(self._p, np.asarray(q, dtype=float),
                                         float(utilisation), rates, self.step_s))
        self.log.record(t_s, self.active, self.cut, asked)
        return rates
