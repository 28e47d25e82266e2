"""Reference policies for the environments: the controllers of crane_sim.control (the feedback
controller; the reference motion open loop, raw or shaped by an input shaper) driving a
CraneSwayEnv, so that a learned policy can be scored against them (docs/envs.md).

A policy is rebuilt on every episode's crane and reference motion (reset(env)), and maps the
environment's state to its action: the controller gets the Measurement the offline closed loop
gives it (crane_sim.control.measurement.measure of the model's output row, the sensors' noise
and delay of its settings), so its episode equals crane_sim.control.loop.closed_loop's run.
"""
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import numpy.typing as npt

from crane_sim.control.interface import (
    ControlSetup,
    build_controller,
    checked_command,
    controller_factory,
)
from crane_sim.control.loop import controller_settings
from crane_sim.control.measurement import Sensors, SensorSettings, measure
from crane_sim.envs.env import CraneSwayEnv
from crane_sim.envs.errors import EnvArgumentError
from crane_sim.errors import CraneSimError
from crane_sim.model.enums import InputShaper
from crane_sim.model.schema import SHAPERS
from crane_sim.model.shaping import shape_cycle

Vec = npt.NDArray[np.float64]

POLICIES = ('feedback', 'profiles') + tuple(f'shaper:{s}' for s in SHAPERS if s != 'none')
"""The reference policies by name: the feedback controller, the reference motion open loop
(profiles), and the reference motion shaped by each input shaper (shaper:NAME)."""

EI_TOLERANCE = 0.05
"""The EI shaper's residual vibration at its design frequency (as control_profiles')."""


class ControllerPolicy:
    """A controller of crane_sim.control as a policy of a CraneSwayEnv.

    Args:
        name: one of POLICIES, or module:attribute of a controller class on the Python path
            (as crane-sim simulate --commander takes it; docs/control.md).
        params: params files whose antisway_controller section sets the controller's
            parameters (none: their defaults).
        settings: antisway_controller parameters (dotted names) over those (a controller's
            own: NAME.PARAM).
    Raises:
        EnvArgumentError: an unknown name, a controller that cannot be imported, or settings
            the controller refuses.

    On an environment that drives only some actuators (actuators=[...]), the controller is
    built with max_rate 0 for the others (the crane holds them still), so that what it
    commands is what the environment carries out; the action holds the driven actuators'
    rates.
    """

    def __init__(self, name: str = 'feedback', params: Any = None,
                 settings: dict[str, Any] | None = None) -> None:
        own = isinstance(name, str) and ':' in name and not name.startswith('shaper:')
        if not own and name not in POLICIES:
            raise EnvArgumentError(f'policy {name!r}: unknown; allowed: one of '
                                   f'{", ".join(POLICIES)}, or module:attribute of a '
                                   'controller class on the Python path')
        self.name = name
        self._controller_name = name if own else ('feedback' if name == 'feedback'
                                                  else 'profiles')
        paths = [params] if isinstance(params, str) else list(params or [])
        over = {'controller': self._controller_name} | (settings or {})
        try:
            if own:
                controller_factory(name)
            self.settings = controller_settings(paths, over)
        except CraneSimError as err:
            raise EnvArgumentError(f'policy {name!r}: {err}') from err
        self._controller: Any = None

    def reset(self, env: Any) -> None:
        """Build the controller for env's current episode (call after env.reset)."""
        base: Any = env.unwrapped
        episode = base.episode
        cycle = episode.reference
        controller = self._controller_name
        if self.name.startswith('shaper:'):
            shaper = InputShaper.from_text(self.name.partition(':')[2])
            cycle = shape_cycle(cycle, episode.params, shaper, EI_TOLERANCE)
        params = dataclasses.replace(episode.params, substeps=base.setup.substeps)
        limits = np.zeros(4)
        limits[base.setup.indices] = base.setup.max_rates[base.setup.indices]
        try:
            self.setup = ControlSetup(params, cycle, params.step_ns,
                                      tuple(float(x) for x in limits), self.settings)
            self._controller = build_controller(controller, self.setup)
        except CraneSimError as err:
            raise EnvArgumentError(f'policy {self.name!r}: {err}') from err
        self._sensors = Sensors(SensorSettings.from_values(self.settings))
        self._env = base

    def rates(self) -> Vec:
        """The controller's checked rates (4,) for the environment's current state."""
        base = self._env
        t_ns = int(base.batch.t_ns[0])
        step = self.setup.period_ns
        exact = measure(base.row, t_ns, step, self.setup.reference(t_ns),
                        self.setup.reference(t_ns + step))
        return checked_command(self._controller_name, self._controller, self._sensors(exact),
                               self.setup.max_rates)

    def __call__(self, observation: Any = None) -> Vec:
        """The action (in the environment's action units) for its current state; the
        observation is not needed (the controller reads the full measurement)."""
        del observation
        setup = self._env.setup
        driven = setup.indices
        if setup.action == 'accel':
            # The acceleration that reaches the controller's rate at the step's end, within
            # the drives' limits (which the crane would apply anyway).
            step_s = setup.params.step_ns / 1e9
            wanted = (self.rates() - self._env.batch.rates[0]) / step_s
            return np.clip(wanted, -setup.max_accels, setup.max_accels)[driven]
        return (self.rates() / setup.scale)[driven]


def run_episode(env: CraneSwayEnv, policy: Any, seed: int | None = None) -> dict[str, Any]:
    """One episode of env under policy (a ControllerPolicy, or a function of the observation
    giving the action): its return, length (steps), how it ended and its time (s)."""
    obs, info = env.reset(seed=seed)
    if isinstance(policy, ControllerPolicy):
        policy.reset(env)
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(np.asarray(policy(obs)))
        total += reward
        steps += 1
        if terminated or truncated:
            return {'return': total, 'steps': steps, 'end': info['end'], 't_s': info['t_s'],
                    'hook_distance_m': info['hook_distance_m']}
