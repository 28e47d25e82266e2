"""The Gymnasium environments: CraneSwayEnv (one crane) and CraneSwayVectorEnv (N cranes in
one compiled call), on the same batch of cranes (crane_sim.envs.batch), so that sub-environment
i of a vector reset with seed + i gives exactly what a single environment reset with that seed
gives (docs/envs.md)."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from crane_sim.envs import kernel
from crane_sim.envs.batch import CraneBatch, choose_substeps, load_params, observation_bounds
from crane_sim.envs.errors import EnvArgumentError
from crane_sim.envs.tasks import TaskSettings, task_settings
from crane_sim.errors import CraneSimError
from crane_sim.model import schema
from crane_sim.model.outriggers import tipping_error
from crane_sim.model.schema import ACTUATOR_UNITS, ACTUATORS
from crane_sim.model.stability import required_substeps

Vec = npt.NDArray[np.float64]

ENV_ID = 'crane_sim/CraneSway-v0'
ACTIONS = ('rate', 'normalized', 'accel')
"""action='rate': the four actuator rates at the step's end (rad/s, m/s, m/s, m/s), a Box of
+-max_rate.*; 'normalized': the same as fractions of max_rate.* in [-1, 1]; 'accel': the four
actuator accelerations over the step (rad/s^2, m/s^2, m/s^2, m/s^2), a Box of +-max_accel.*,
the rate at the step's end kept within +-max_rate.*."""

END_TEXT = {kernel.RUNNING: 'running', kernel.DONE: 'done', kernel.LIMIT: 'position limit',
            kernel.FAILED: 'model failure', kernel.TIME_UP: 'time limit',
            kernel.TIPPED: 'tipped'}


class Setup:
    """What both environments are built from: the checked parameter set, task, action
    scaling and substeps.

    Raises:
        EnvArgumentError: a params file that does not load, an unknown task or option, an
            unknown action kind, too few substeps for stability.
    """

    def __init__(self, params: list[str | Path] | tuple[str | Path, ...] | str | Path | None,
                 task: str, task_options: dict[str, Any] | None,
                 overrides: dict[str, Any] | None, action: str, substeps: int | None,
                 actuators: Any = None) -> None:
        where = ENV_ID
        paths = [params] if isinstance(params, (str, Path)) else list(params or [])
        try:
            self.params, given = load_params(paths, overrides)
            self.task: TaskSettings = task_settings(task, task_options, self.params, where)
            self.max_rates = np.array([v for _, v in schema.max_rates(given)])
            self.max_accels = np.array([v for _, v in schema.max_accels(given)])
        except CraneSimError as err:
            raise EnvArgumentError(f'{where}: {err}') from err
        if action not in ACTIONS:
            raise EnvArgumentError(f'{where}: action = {action!r}: unknown; allowed: one of '
                                   f'{", ".join(ACTIONS)}')
        self.action = action
        names = list(ACTUATORS if actuators is None else actuators)
        if not names or any(n not in ACTUATORS for n in names) or len(set(names)) < len(names):
            raise EnvArgumentError(f'{where}: actuators = {actuators!r}; allowed: distinct '
                                   f'names of {", ".join(ACTUATORS)}')
        self.indices = [ACTUATORS.index(n) for n in names]
        """The actuators the action drives, in its order; the others hold still."""
        self.full = self.indices == list(range(4))
        if substeps is None:
            self.substeps, self.hook_error_m = choose_substeps(self.params, self.task)
        else:
            need = required_substeps(self.params)
            if not isinstance(substeps, int) or substeps < need:
                raise EnvArgumentError(
                    f'{where}: substeps = {substeps!r}: RK4 unstable on this model at the '
                    f'control period; allowed: an integer >= {need} (or None: chosen)')
            self.substeps, self.hook_error_m = substeps, math.nan
        self.given = given
        self.scale = self.max_rates if action == 'normalized' else np.ones(4)
        high = self._action_high()[self.indices]
        self.action_space = spaces.Box(-high.astype(np.float32), high.astype(np.float32),
                                       dtype=np.float32)
        low, high = observation_bounds(self.params, self.task, self.max_rates)
        self.observation_space = spaces.Box(low.astype(np.float32), high.astype(np.float32),
                                            dtype=np.float32)

    def _action_high(self) -> Vec:
        """The action box's bound of each actuator (4,), in the action's units."""
        return {'rate': self.max_rates, 'normalized': np.ones(4),
                'accel': self.max_accels}[self.action]

    def batch(self, n: int) -> CraneBatch:
        """A batch of n cranes of this setup."""
        return CraneBatch(n, self.params, self.task, self.substeps, self.max_rates,
                          self.max_accels, self.scale, self._action_high(),
                          accel_action=self.action == 'accel')

    def actions(self, actions: Any, n: int) -> Vec:
        """actions, of shape (k,) for a single environment (n = 0) or (n, k) (k the number of
        actuators driven), as float64 of shape (n, 4), zero for the actuators not driven.

        Raises:
            gymnasium.error.InvalidAction: not numbers, or of another shape.
        """
        k = len(self.indices)
        shape = (k,) if n == 0 else (n, k)
        try:
            a = np.asarray(actions, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise gym.error.InvalidAction(f'{ENV_ID}: action {actions!r}: not numbers') from err
        if a.shape != shape:
            raise gym.error.InvalidAction(
                f'{ENV_ID}: action of shape {a.shape}; allowed: shape {shape} '
                f'({", ".join(ACTUATORS[i] for i in self.indices)})')
        if self.full:
            return a.reshape(-1, 4)
        out = np.zeros((max(n, 1), 4))
        out[:, self.indices] = a.reshape(-1, k)
        return out

    def refuse(self, fault: tuple[int, int, int], actions: Vec) -> None:
        """Raise the gymnasium.error.InvalidAction of a kernel.check_actions fault."""
        code, env, i = fault
        value = float(actions[env, i])
        j = self.indices.index(i)
        high = float(self.action_space.high[j])
        where = f'{ENV_ID}: action[{j}] ({ACTUATORS[i]}) = {value!r}'
        if len(actions) > 1:
            where += f' of sub-environment {env}'
        if code == kernel.ACTION_NOT_FINITE:
            raise gym.error.InvalidAction(f'{where}: not finite; allowed: a number')
        units = {'normalized': 'fraction of max_rate.*', 'rate': ACTUATOR_UNITS[ACTUATORS[i]],
                 'accel': ACTUATOR_UNITS[ACTUATORS[i]] + '^2'}[self.action]
        raise gym.error.InvalidAction(f'{where}: beyond the action space; allowed: |a| <= '
                                      f'{high:g} ({units})')


def _info(batch: CraneBatch, i: int) -> dict[str, Any]:
    info = {'t_s': batch.time_s(i), 'end': END_TEXT[int(batch.ends[i])],
            'hook_distance_m': float(batch.f[i, kernel.F_DISTANCE]),
            'sway_amplitude_rad': float(batch.f[i, kernel.F_AMPLITUDE])}
    if int(batch.ends[i]) == kernel.TIPPED:
        row = batch.rows[i]
        info['reason'] = str(tipping_error(batch.time_s(i), float(row[kernel.MARGIN_AT]),
                                           float(row[kernel.EDGE_AT])))
    return info


class CraneSwayEnv(gym.Env[npt.NDArray[np.float32], npt.NDArray[np.float32]]):
    """One crane: the load carried by the paper's crane under rate commands (docs/envs.md).

    Args:
        params: ROS 2 params files (crane_dynamics' section; later files override earlier);
            none: the paper's crane with body 1, full coupling, at rest.
        task: one of tasks.TASKS.
        task_options: TaskSettings' fields over the task's defaults.
        overrides: crane_dynamics parameters (dotted names) applied last.
        action: one of ACTIONS.
        substeps: RK4 substeps per control period; None: the fewest that are stable and keep
            the hook within batch.HOOK_ACCURACY_M of the adaptive run.
        record: a folder to write every episode into as a bag (crane_sim.envs.recording).
        actuators: the actuators the action drives, by name (default all four, in the order
            of schema.ACTUATORS); the others hold still.
    """

    metadata = {'render_modes': [], 'render_fps': 50}

    def __init__(self, params: Any = None, task: str = 'slew',
                 task_options: dict[str, Any] | None = None,
                 overrides: dict[str, Any] | None = None, action: str = 'rate',
                 substeps: int | None = None, record: str | Path | None = None,
                 actuators: Any = None, render_mode: str | None = None) -> None:
        if render_mode is not None:
            raise EnvArgumentError(f'{ENV_ID}: render_mode = {render_mode!r}: no rendering; '
                                   'allowed: None')
        self.setup = Setup(params, task, task_options, overrides, action, substeps,
                           actuators)
        self.action_space = self.setup.action_space
        self.observation_space = self.setup.observation_space
        self.metadata = {**self.metadata, 'render_fps': self.setup.params.rate_hz}
        self.batch = self.setup.batch(1)
        self._active = np.ones(1, dtype=bool)
        self._needs_reset = True
        self._recorder = None
        if record is not None:
            from crane_sim.envs.recording import EpisodeRecorder
            self._recorder = EpisodeRecorder(record, self)

    @property
    def episode(self) -> Any:
        """The current episode (tasks.Episode)."""
        return self.batch.episodes[0]

    @property
    def recorded(self) -> list[Path]:
        """The bags written so far (record=FOLDER; an episode is written when the next reset
        or close ends it)."""
        return list(self._recorder.written) if self._recorder is not None else []

    @property
    def row(self) -> Vec:
        """The model's output row (N_OUT,) of the current state (kernels.OUTPUT_COLUMNS)."""
        return self.batch.rows[0]

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[npt.NDArray[np.float32],
                                                             dict[str, Any]]:
        super().reset(seed=seed)
        if self._recorder is not None:
            self._recorder.close_episode()
        self.batch.reset_one(0, self.np_random)
        self._needs_reset = False
        if self._recorder is not None:
            self._recorder.start_episode()
        return self.batch.obs[0].copy(), _info(self.batch, 0)

    def step(self, action: Any) -> tuple[npt.NDArray[np.float32], float, bool, bool,
                                         dict[str, Any]]:
        if self._needs_reset:
            raise gym.error.ResetNeeded(f'{ENV_ID}: step() before reset() or after the '
                                        'episode ended; call reset()')
        actions = self.setup.actions(action, 0)
        fault = self.batch.step(actions, self._active)
        if fault[0] != kernel.ACTION_OK:
            self.setup.refuse(fault, actions)
        end = int(self.batch.ends[0])
        terminated = end in (kernel.DONE, kernel.LIMIT, kernel.FAILED, kernel.TIPPED)
        truncated = end == kernel.TIME_UP
        self._needs_reset = terminated or truncated
        if self._recorder is not None and end not in (kernel.LIMIT, kernel.FAILED):
            self._recorder.add()
        return (self.batch.obs[0].copy(), float(self.batch.rewards[0]), terminated, truncated,
                _info(self.batch, 0))

    def close(self) -> None:
        if self._recorder is not None:
            self._recorder.close_episode()


class CraneSwayVectorEnv(VectorEnv):
    """num_envs cranes stepped in one compiled call, autoreset on the next step (Gymnasium
    1.x's NEXT_STEP), the time limit inside. Sub-environment i reset with seed + i draws as a
    CraneSwayEnv reset with that seed; autoresets draw from the sub-environment's own
    generator, as SyncVectorEnv's do. Arguments as CraneSwayEnv's (no recording)."""

    metadata = {'autoreset_mode': AutoresetMode.NEXT_STEP, 'render_modes': []}

    def __init__(self, num_envs: int = 1, params: Any = None, task: str = 'slew',
                 task_options: dict[str, Any] | None = None,
                 overrides: dict[str, Any] | None = None, action: str = 'rate',
                 substeps: int | None = None, actuators: Any = None,
                 render_mode: str | None = None) -> None:
        if not isinstance(num_envs, int) or num_envs < 1:
            raise EnvArgumentError(f'{ENV_ID}: num_envs = {num_envs!r}; allowed: an integer '
                                   '>= 1')
        if render_mode is not None:
            raise EnvArgumentError(f'{ENV_ID}: render_mode = {render_mode!r}: no rendering; '
                                   'allowed: None')
        self.setup = Setup(params, task, task_options, overrides, action, substeps,
                           actuators)
        self.num_envs = num_envs
        self.single_action_space = self.setup.action_space
        self.single_observation_space = self.setup.observation_space
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.batch = self.setup.batch(num_envs)
        self._rngs: list[np.random.Generator] = []
        self._autoreset = np.zeros(num_envs, dtype=bool)

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[npt.NDArray[np.float32],
                                                             dict[str, Any]]:
        seeds = ([None] * self.num_envs if seed is None else
                 [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else
                 list(seed))
        if len(seeds) != self.num_envs:
            raise EnvArgumentError(f'{ENV_ID}: {len(seeds)} seeds for num_envs = '
                                   f'{self.num_envs}; allowed: one per sub-environment')
        self._rngs = [gym.utils.seeding.np_random(s)[0] for s in seeds]
        for i, rng in enumerate(self._rngs):
            self.batch.reset_one(i, rng)
        self._autoreset[:] = False
        return self.batch.obs.copy(), self._infos()

    def step(self, actions: Any) -> tuple[npt.NDArray[np.float32], Vec, npt.NDArray[np.bool_],
                                          npt.NDArray[np.bool_], dict[str, Any]]:
        if not self._rngs:
            raise gym.error.ResetNeeded(f'{ENV_ID}: step() before reset(); call reset()')
        a = self.setup.actions(actions, self.num_envs)
        batch = self.batch
        resetting = self._autoreset.copy()
        fault = kernel.check_actions(a, batch.k, batch.commands)
        if fault[0] != kernel.ACTION_OK:
            self.setup.refuse(fault, a)
        for i in np.nonzero(resetting)[0]:
            batch.reset_one(int(i), self._rngs[i])
        batch.step(a, ~resetting)
        batch.rewards[resetting] = 0.0
        ends = batch.ends
        terminated = ((ends == kernel.DONE) | (ends == kernel.LIMIT) | (ends == kernel.FAILED)
                      | (ends == kernel.TIPPED))
        truncated = ends == kernel.TIME_UP
        self._autoreset = terminated | truncated
        return (batch.obs.copy(), batch.rewards.copy(), terminated, truncated,
                self._infos())

    def _infos(self) -> dict[str, Any]:
        batch = self.batch
        return {'t_s': batch.t_ns / 1e9, 'end': batch.ends.copy()}
