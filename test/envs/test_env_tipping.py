"""crane_sim.envs on a crane that tips (docs/model.md, "The crane on its outriggers"): the
episode ends where the crane tips, with the reason in info; the load moment limiter of the core
keeps the same actions from tipping it."""
from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip('gymnasium')

from conftest import CONFIG  # noqa: E402

from crane_sim.envs.env import CraneSwayEnv  # noqa: E402

HEAVY = CONFIG / 'scenarios' / 'heavy_lift_over_side.yaml'
OUT = {'crane.initial_telescope_m': 3.1, 'load.mass_kg': 215.0}
"""The heavy lift with the telescope already out and 215 kg: slewing towards +y at 0.1 rad/s
tips it about edge 1-2 near 90 deg (the episodes start the load on the unstretched rope, whose
drop tips it at once with the scenario's 240 kg)."""


def _slew_until_end(env: CraneSwayEnv, steps: int) -> tuple[bool, bool, dict, list[float]]:
    env.reset(seed=3)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    action[0] = 0.1   # rad/s
    slews = []
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(action)
        slews.append(float(env.batch.rows[0][0]))
        if terminated or truncated:
            return terminated, truncated, info, slews
    return False, False, info, slews


def test_episode_terminates_where_the_crane_tips() -> None:
    env = CraneSwayEnv(params=[HEAVY], task='slew', overrides=OUT, substeps=20,
                       task_options={'time_limit_s': 60.0})
    terminated, truncated, info, slews = _slew_until_end(env, 3000)
    assert terminated and not truncated
    assert info['end'] == 'tipped'
    assert info['reason'].startswith(f"the crane tips at t = {info['t_s']:.3f} s about edge 1-2")
    assert 80.0 < np.degrees(slews[-1]) < 95.0
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))


def test_the_limiter_keeps_the_same_actions_from_tipping_it() -> None:
    # The same actions with stability.limiter on: the kernel cuts the slew, the crane stands
    # for the whole 20 s; the slew stops short of where it tipped (near 71 deg).
    env = CraneSwayEnv(params=[HEAVY], task='slew', substeps=20,
                       overrides={**OUT, 'stability.limiter': True},
                       task_options={'time_limit_s': 20.0})
    terminated, truncated, info, slews = _slew_until_end(env, 3000)
    assert truncated and not terminated and info['end'] == 'time limit'
    assert np.degrees(slews[-1]) < 80.0
    assert slews[-1] == pytest.approx(slews[-50], abs=1e-9)     # stopped, not creeping on
