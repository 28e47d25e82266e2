"""crane_sim.runtime.commands: the lockstep queue and the actuators' rate limits."""
from __future__ import annotations

import math

import numpy as np
import pytest

from crane_sim.model import schema
from crane_sim.runtime.commands import MAX_RATE_PARAMETERS, LockstepQueue, check_rate_limits

STEP = 20_000_000


def rates(slew: float) -> np.ndarray:
    return np.array([slew, 0.0, 0.0, 0.0])


def test_a_step_waits_for_a_command_stamped_at_or_after_its_end():
    queue = LockstepQueue()
    assert not queue.ready(STEP)
    queue.push(STEP // 2, rates(0.1))          # between steps: not enough
    assert not queue.ready(STEP)
    queue.push(STEP, rates(0.2))
    assert queue.ready(STEP) and not queue.ready(2 * STEP)


def test_take_uses_the_newest_at_or_before_the_step_end_and_drops_the_older():
    queue = LockstepQueue()
    for k, slew in [(0, 0.0), (1, 0.1), (2, 0.2), (3, 0.3)]:
        queue.push(k * STEP, rates(slew))
    taken = queue.take(2 * STEP)
    assert taken is not None and taken[0] == 0.2
    assert len(queue) == 1                      # 0, 1 and 2 gone; 3 kept for the next step
    assert queue.take(2 * STEP) is None          # nothing stamped at or before: keep the hold
    taken = queue.take(3 * STEP)
    assert taken is not None and taken[0] == 0.3 and len(queue) == 0


def test_a_repeated_stamp_replaces_and_clear_forgets():
    queue = LockstepQueue()
    queue.push(STEP, rates(0.1))
    queue.push(STEP, rates(0.4))
    assert len(queue) == 1 and queue.take(STEP)[0] == 0.4
    queue.push(STEP, rates(0.1))
    queue.clear()
    assert len(queue) == 0 and not queue.ready(0)


def test_rate_limit_parameters_are_in_the_schema_with_units():
    specs = {spec.name: spec for spec in schema.DYNAMICS_NODE_ONLY}
    assert MAX_RATE_PARAMETERS == ('max_rate.slew_rad_per_s', 'max_rate.luff_cylinder_m_per_s',
                                   'max_rate.telescope_m_per_s', 'max_rate.winch_m_per_s')
    for name, actuator in zip(MAX_RATE_PARAMETERS, schema.ACTUATORS):
        assert specs[name].unit == schema.ACTUATOR_UNITS[actuator]
        assert specs[name].low == 0.0 and specs[name].low_open


def test_rates_within_the_limits_pass_and_beyond_are_refused_naming_the_actuator():
    limits = np.array([0.5, 0.2, 0.5, 1.0])
    check_rate_limits(np.array([0.5, -0.2, 0.0, -1.0]), limits)   # the limits themselves
    with pytest.raises(ValueError) as refused:
        check_rate_limits(np.array([0.0, 0.0, 0.0, -1.5]), limits)
    message = str(refused.value)
    assert "'winch' is -1.5 m/s" in message and '|v| <= 1 m/s' in message
    assert 'max_rate.winch_m_per_s' in message
    with pytest.raises(ValueError, match="'slew' is nan rad/s"):
        check_rate_limits(np.array([math.nan, 0.0, 0.0, 0.0]), limits)
