"""Commands of the crane: the lockstep queue and the actuators' rate limits.

A crane/command stamped t holds the actuator rates at time t. In lockstep the step from t_k to
t_{k+1} is integrated only once a command stamped t_{k+1} or later is held, under the newest
one stamped at or before t_{k+1}.
"""
from __future__ import annotations

import numpy as np
import numpy.typing as npt

from crane_sim.model.schema import ACTUATOR_UNITS, ACTUATORS

Rates = npt.NDArray[np.float64]
"""Actuator rates (4,) in the order of schema.ACTUATORS: rad/s, m/s, m/s, m/s."""

MAX_RATE_PARAMETERS: tuple[str, ...] = tuple(
    f'max_rate.{name}_{ACTUATOR_UNITS[name].replace("/", "_per_")}' for name in ACTUATORS)
"""crane_dynamics' parameters of the largest rate of each actuator (max_rate.slew_rad_per_s,
...), in the order of schema.ACTUATORS."""


class LockstepQueue:
    """Commands held by a lockstep crane, by stamp (ns)."""

    def __init__(self) -> None:
        self._by_stamp: dict[int, Rates] = {}

    def __len__(self) -> int:
        return len(self._by_stamp)

    def push(self, stamp_ns: int, rates: Rates) -> None:
        """Hold a command; a second one with the same stamp replaces the first."""
        self._by_stamp[int(stamp_ns)] = rates

    def ready(self, target_ns: int) -> bool:
        """Whether the step ending at target_ns (ns) may be taken: a command stamped at or
        after it is held."""
        return bool(self._by_stamp) and max(self._by_stamp) >= target_ns

    def take(self, target_ns: int) -> Rates | None:
        """The command for the step ending at target_ns: the newest stamped at or before it
        (None: none is), dropping every command stamped at or before target_ns."""
        stamps = [s for s in self._by_stamp if s <= target_ns]
        rates = self._by_stamp[max(stamps)] if stamps else None
        for s in stamps:
            del self._by_stamp[s]
        return rates

    def clear(self) -> None:
        """Forget every command (a reset, lockstep switched)."""
        self._by_stamp.clear()


def check_rate_limits(rates: Rates, limits: Rates) -> None:
    """Refuse a command whose rate exceeds an actuator's largest rate.

    Args:
        rates: the command (4,), rad/s or m/s.
        limits: the largest |rate| of each actuator (4,), same units.
    Raises:
        ValueError: naming the actuator, the rate, the unit and the limit.
    """
    for name, param, rate, limit in zip(ACTUATORS, MAX_RATE_PARAMETERS, rates, limits):
        if not abs(rate) <= limit:
            unit = ACTUATOR_UNITS[name]
            raise ValueError(
                f'command velocity of {name!r} is {float(rate)!r} {unit}, beyond the '
                f'largest rate of the actuator; allowed: |v| <= {limit:g} {unit} ({param})')



