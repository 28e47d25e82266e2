"""The actuators' drives: how far a drive follows a commanded rate within one step.

A drive cannot change its rate faster than its largest acceleration (the crane_dynamics
parameters max_accel.*): asked for more, it ramps at that acceleration and gets there in later
steps. The stepper of the core (system.CraneSimulator.step) applies it to every command, and any
controller that wants to predict what the crane will do calls the same function.
"""
from __future__ import annotations

import numpy as np
import numpy.typing as npt

Vec = npt.NDArray[np.float64]

ACCEL_TOLERANCE = 1e-9
"""Relative slack on max_accel (a rate change within (1 + this) times the limit passes as it
is), so that a profile accelerating exactly at the limit is not altered by rounding."""


def limit_rates(previous: Vec, commanded: Vec, step_s: float, max_accel: Vec) -> Vec:
    """The rates a drive reaches at the end of a step, ramping from previous towards commanded
    at no more than its largest acceleration.

    Args:
        previous: the rates at the start of the step (4,), rad/s or m/s.
        commanded: the rates commanded for the end of the step (4,), same units.
        step_s: the step, s (> 0).
        max_accel: the largest |acceleration| of each drive (4,), rad/s^2 or m/s^2
            (infinity: no limit).
    Returns:
        The rates at the end of the step (4,): commanded where the change is within
        max_accel * step_s (to ACCEL_TOLERANCE), else previous moved by max_accel * step_s
        towards it. A new array; the inputs are not changed.
    """
    previous = np.asarray(previous, dtype=float)
    out = np.array(commanded, dtype=float)
    reach = np.asarray(max_accel, dtype=float) * step_s
    change = out - previous
    over = np.abs(change) > reach * (1.0 + ACCEL_TOLERANCE)
    out[over] = previous[over] + np.sign(change[over]) * reach[over]
    return out
