"""Gymnasium environments on the compiled core (docs/envs.md): importing this package
registers ``crane_sim/CraneSway-v0`` (single and vector entry points); Gymnasium itself imports
it for ``gymnasium.make("crane_sim.envs:crane_sim/CraneSway-v0")``. Needs the envs extra
(requirements-envs.txt); the core and the nodes import nothing of it."""
from __future__ import annotations

import gymnasium as gym

from crane_sim.envs.env import ENV_ID, CraneSwayEnv, CraneSwayVectorEnv
from crane_sim.envs.errors import EnvArgumentError

__all__ = ['ENV_ID', 'CraneSwayEnv', 'CraneSwayVectorEnv', 'EnvArgumentError', 'register']


def register() -> None:
    """Register ENV_ID with Gymnasium (again is harmless)."""
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point='crane_sim.envs.env:CraneSwayEnv',
                     vector_entry_point='crane_sim.envs.env:CraneSwayVectorEnv',
                     disable_env_checker=False)


register()
