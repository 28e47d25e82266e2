"""crane_dynamics whose model fails on purpose, for the test that the node survives failures.

The real model stays a valid model under every valid command, so the failures that numerics
can raise deep inside a step (a division by zero, an overflow, a singular matrix, a
floating-point trap, a numba error, a NaN state) are injected: a command whose telescope rate
is one of FAULTS' keys makes CraneSimulator.step fail that way, exactly as the arithmetic would
(each raises from a real operation, not from a `raise` of the class). Every other command
steps the real model. Run it as the node: python faulty_dynamics.py --ros-args ...
"""
from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np

from crane_sim.model.system import CraneSimulator
from crane_sim.nodes import dynamics

FAULTS = {
    0.011: 'ZeroDivisionError',
    0.012: 'OverflowError',
    0.013: 'LinAlgError',
    0.014: 'FloatingPointError',
    0.015: 'not finite',          # a NaN state: the step "succeeds" with NaN in it
    0.016: 'TypingError',         # numba refusing what it is given
}
"""Telescope rate (m/s) of a command -> the text the node's ERROR diagnostics will hold."""

_real_step = CraneSimulator.step


def _fail(code: float) -> None:
    if code == 0.011:
        _ = 1.0 / (code - code)
    elif code == 0.012:
        _ = math.exp(1e5 * code)
    elif code == 0.013:
        np.linalg.solve(np.zeros((3, 3)), np.ones(3))
    elif code == 0.014:
        with np.errstate(all='raise'):
            _ = np.float64(1.0) / np.float64(code - code)
    elif code == 0.016:
        import numba
        numba.njit(lambda x: x + 1)('not a number')


def _faulty_step(self: CraneSimulator, rates_end: Any) -> Any:
    code = round(float(rates_end[2]), 6)
    if code in FAULTS and code != 0.015:
        _fail(code)
    reached = _real_step(self, rates_end)
    if code == 0.015:
        self.y[:] = np.nan
    return reached


if __name__ == '__main__':
    # Only in the node's own process: the tests that import FAULTS keep the real stepper.
    CraneSimulator.step = _faulty_step  # type: ignore[method-assign]
    sys.exit(dynamics.main())
