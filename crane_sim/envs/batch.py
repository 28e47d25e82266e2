"""N cranes stepped together (kernel.step_batch): their arrays, resets and steps. The single
environment is a batch of one, the vector environment a batch of N, so both give the same
numbers. No Gymnasium here."""
from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from crane_sim.envs import kernel
from crane_sim.envs.tasks import Episode, TaskSettings, draw
from crane_sim.model import kernels as kn
from crane_sim.model import schema
from crane_sim.model.params import DynamicsParams
from crane_sim.model.profiles import NS
from crane_sim.model.schema import DYNAMICS_NODE
from crane_sim.model.stability import required_substeps
from crane_sim.model.system import CraneSimulator, initial_state, simulate, state_size
from crane_sim.params_file import node_parameters, read_params_files

Vec = npt.NDArray[np.float64]

HOOK_ACCURACY_M = 1e-3
"""The fixed-step run keeps the hook within this of the adaptive run (m) over a reference
episode: choose_substeps takes the fewest RK4 substeps that do so and are stable."""

MAX_SUBSTEPS = 64
"""choose_substeps looks no further."""

SWAY_RATE_BOUND = 20.0
"""The observation's bound on the sway rates, rad/s (a pendulum released at 90 deg on the
shortest rope of the paper's crane swings at under 8 rad/s)."""

DEFAULT_OVERRIDES = {'load.model': 'rigid_body', 'load.coupling': 'full',
                     'initial_load.eta_m': 0.0, 'initial_load.hook_depth': 'static'}
"""Over the schema's defaults (the paper's laboratory crane): body 1 with full coupling,
starting at rest (config/antisway_demo.yaml's crane)."""


def load_params(paths: list[str | Path] | tuple[str | Path, ...],
                overrides: dict[str, Any] | None) -> tuple[DynamicsParams, dict[str, Any]]:
    """The crane_dynamics parameters of params files (none: DEFAULT_OVERRIDES over the
    schema's defaults), overrides last: (the checked parameter set, the parameters as given).

    Raises:
        ParameterError: as read_params_files and DynamicsParams.from_parameters.
    """
    given = (node_parameters(read_params_files(paths), DYNAMICS_NODE) if paths
             else dict(DEFAULT_OVERRIDES)) | (overrides or {})
    schema.check_ros_types(schema.DYNAMICS + schema.DYNAMICS_NODE_ONLY, given, DYNAMICS_NODE)
    return DynamicsParams.from_parameters(given), given


@functools.lru_cache(maxsize=32)
def choose_substeps(params: DynamicsParams, task: TaskSettings) -> tuple[int, float]:
    """The fewest RK4 substeps per control period that are stable (stability.
    required_substeps) and keep the hook within HOOK_ACCURACY_M of the adaptive run
    (DOP853 at rtol 1e-9) over the reference motion of the episode seed 0 draws: (substeps,
    the largest hook error, m)."""
    episode = draw(task, params, np.random.default_rng(0))
    run_params = dataclasses.replace(episode.params, rtol=1e-9, atol=1e-10)
    exact = simulate(run_params, episode.reference, method='adaptive').vector('hook')
    n = required_substeps(episode.params)
    while True:
        fixed = simulate(dataclasses.replace(episode.params, substeps=n), episode.reference,
                         method='fixed_step').vector('hook')
        rows = min(len(fixed), len(exact))
        error = float(np.max(np.linalg.norm(fixed[:rows] - exact[:rows], axis=1)))
        if error <= HOOK_ACCURACY_M or n >= MAX_SUBSTEPS:
            return n, error
        n += 1


def observation_bounds(params: DynamicsParams, task: TaskSettings,
                       max_rates: Vec) -> tuple[Vec, Vec]:
    """The observation box (low, high) (N_OBS,) (docs/envs.md)."""
    reach = (float(np.linalg.norm(params.crane.heel_pivot_m)) + params.q_high[2]
             + params.q_high[3] + params.suspension.length_m + max(params.load.size_m))
    slew_span = max_rates[0] * task.time_limit_s
    low = np.concatenate([[params.q0[0] - slew_span], params.q_low[1:], -max_rates,
                          [-math.pi, -math.pi, 0.0], [-SWAY_RATE_BOUND] * 3, [-2 * reach] * 3])
    high = np.concatenate([[params.q0[0] + slew_span], params.q_high[1:], max_rates,
                           [math.pi] * 3, [SWAY_RATE_BOUND] * 3, [2 * reach] * 3])
    return low, high


class CraneBatch:
    """The arrays of n cranes of one parameter set and task, reset one by one, stepped
    together (kernel.step_batch's layout; qs, rates, targets, t_ns, ends ... are views).

    Args:
        max_rates, max_accels: (4,) the drives' largest rates and accelerations (max_rate.*,
            max_accel.*): a commanded rate ramps at max_accel, as in the stepper.
        scale, action_high: (4,) an action times scale is the rate commanded (with
            accel_action: the acceleration commanded over the step); |action| <= action_high.
    """

    def __init__(self, n: int, params: DynamicsParams, task: TaskSettings, substeps: int,
                 max_rates: Vec, max_accels: Vec, scale: Vec, action_high: Vec,
                 accel_action: bool = False) -> None:
        self.n, self.params, self.task, self.substeps = n, params, task, substeps
        self.max_rates = np.asarray(max_rates, dtype=float)
        self.max_accels = np.asarray(max_accels, dtype=float)
        self.ys = np.zeros((n, state_size(params)))
        self.f = np.zeros((n, kernel.N_F))
        self.f[:, kernel.F_REF:kernel.F_REF + 2] = 1.0
        self.g = np.zeros((n, kernel.N_I), dtype=np.int64)
        self.qs = self.f[:, kernel.F_Q:kernel.F_Q + 4]
        self.rates = self.f[:, kernel.F_RATE:kernel.F_RATE + 4]
        self.targets = self.f[:, kernel.F_TARGET:kernel.F_TARGET + 3]
        self.t_ns = self.g[:, kernel.I_T]
        self.ends = self.g[:, kernel.I_END]
        self.ps = np.zeros((n, kn.N_P))
        self.rows = np.zeros((n, kn.N_OUT))
        self.obs = np.zeros((n, kernel.N_OBS), dtype=np.float32)
        self.rewards = np.zeros(n)
        self.commands = np.zeros((n, 4))
        low, high = observation_bounds(params, task, self.max_rates)
        self.obs_low, self.obs_high = low, high
        tolerances = [task.position_tolerance_m, math.radians(task.sway_tolerance_deg),
                      task.rate_tolerance, 0.0]
        self.k = np.concatenate([params.q_low, params.q_high, self.max_rates, tolerances,
                                 scale, action_high, low, high, [params.gravity_m_per_s2],
                                 self.max_accels, [1.0 if accel_action else 0.0]])
        assert len(self.k) == kernel.N_K
        self.episodes: list[Episode | None] = [None] * n
        self._scratch = np.zeros(3)

    def reset_one(self, i: int, rng: np.random.Generator,
                  task: TaskSettings | None = None) -> None:
        """Draw crane i's next episode with rng (of task: the batch's task with a reset's
        options; None: the batch's) and put it at its start."""
        task = task or self.task
        episode = draw(task, self.params, rng)
        self.episodes[i] = episode
        sim = CraneSimulator(dataclasses.replace(episode.params, substeps=self.substeps))
        self.ys[i] = initial_state(episode.params)
        self.qs[i] = episode.params.q0
        self.rates[i] = 0.0
        self.targets[i] = episode.target_m
        self.f[i, kernel.F_REF:kernel.F_REF + 2] = (episode.distance_ref_m,
                                                    math.radians(task.sway_scale_deg))
        self.g[i] = (0, episode.end_ns, episode.done_from_ns, kernel.RUNNING)
        self.ps[i] = episode.p
        self.rows[i] = sim.outputs()
        amplitude, distance = kernel.observe(self.rows[i], self.targets[i],
                                             self.params.gravity_m_per_s2, self.obs_low,
                                             self.obs_high, self.obs[i], self._scratch)
        self.f[i, kernel.F_DISTANCE] = distance
        self.f[i, kernel.F_AMPLITUDE] = amplitude

    def step(self, actions: Vec, active: npt.NDArray[np.bool_]) -> tuple[int, int, int]:
        """Step the active cranes under actions (n, 4); obs, rewards and ends are filled for
        them. Returns kernel.check_actions' (fault, crane, actuator): on a fault nothing
        moved."""
        fault = kernel.check_actions(actions, self.k, self.commands)
        if fault[0] == kernel.ACTION_OK:
            kernel.step_batch(active, self.ys, self.f, self.g, self.commands, self.ps, self.k,
                              self.rows, self.obs, self.rewards, self.params.step_ns,
                              self.substeps)
        return fault

    def time_s(self, i: int) -> float:
        """Crane i's time, s."""
        return int(self.t_ns[i]) / NS
