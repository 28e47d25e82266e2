"""The environments' errors."""
from __future__ import annotations

import gymnasium as gym


class EnvArgumentError(gym.error.Error, ValueError):
    """A constructor argument the environment cannot take (names it, its value, the allowed
    range)."""
