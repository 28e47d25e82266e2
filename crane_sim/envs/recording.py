"""Episodes of an environment written as bags (CraneSwayEnv(record=FOLDER)): each episode a
bag FOLDER/episode_NNNN of the contract's topics, with the episode's crane_dynamics
parameters and its reference motion in custom_data, so that ``crane-sim score`` scores it as
it scores an offline run."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from crane_sim.bag.metadata import dump_yaml
from crane_sim.envs.errors import EnvArgumentError
from crane_sim.model.params import DutyCycle
from crane_sim.model.schema import ACTUATORS, CONTROL_NODE
from crane_sim.model.system import Trajectory

Vec = npt.NDArray[np.float64]


def reference_parameters(cycle: DutyCycle) -> dict[str, Any]:
    """control_profiles parameters (dotted names) of a duty cycle whose pulses share one ramp
    (the tasks' reference motions)."""
    ramps = {p.ramp_s for own in cycle.pulses for p in own}
    given: dict[str, Any] = {'rate_hz': cycle.rate_hz, 'cycle_duration_s': cycle.duration_s,
                             'repeat': cycle.repeat, 'shaper': 'none',
                             'ramp_time_s': ramps.pop() if ramps else 0.5}
    for name, own in zip(ACTUATORS, cycle.pulses):
        given[f'{name}.start_s'] = [p.start_s for p in own]
        given[f'{name}.stop_s'] = [p.stop_s for p in own]
        given[f'{name}.peak_velocity'] = [p.peak_velocity for p in own]
    return given


def episode_trajectory(t_ns: list[int], rows: list[Vec]) -> Trajectory:
    """The trajectory of an episode's output rows."""
    return Trajectory(np.array(t_ns, dtype=np.int64), np.array(rows))


class EpisodeRecorder:
    """Keeps an environment's output rows per episode and writes each episode as a bag.

    Raises:
        EnvArgumentError: the folder exists and is not empty.
    """

    def __init__(self, folder: str | Path, env: Any) -> None:
        self.folder = Path(folder)
        if self.folder.exists() and any(self.folder.iterdir()):
            raise EnvArgumentError(f'record = {str(folder)!r}: the folder exists and is not '
                                   'empty; allowed: a new or empty folder')
        self.env = env
        self.count = 0
        self.t_ns: list[int] = []
        self.rows: list[Vec] = []
        self.written: list[Path] = []

    def start_episode(self) -> None:
        """Begin an episode at the environment's current (reset) state."""
        self.t_ns = [int(self.env.batch.t_ns[0])]
        self.rows = [self.env.row.copy()]

    def add(self) -> None:
        """The state after one step."""
        self.t_ns.append(int(self.env.batch.t_ns[0]))
        self.rows.append(self.env.row.copy())

    def close_episode(self) -> Path | None:
        """Write the episode so far as a bag (none before the first step); its folder."""
        if len(self.rows) < 2:
            return None
        from crane_sim.report.score import REFERENCE_KEY
        from crane_sim.runs.offline import write_trajectory_bag
        from crane_sim.runs.trajectory import parameters_custom_data
        episode = self.env.episode
        given = self.env.setup.given | episode.overrides
        reference = dump_yaml({f'/**/{CONTROL_NODE}': {'ros__parameters': reference_parameters(
            episode.reference)}}, sort_keys=True)
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / f'episode_{self.count:04d}'
        write_trajectory_bag(path, episode.params, episode_trajectory(self.t_ns, self.rows),
                             custom_data={**parameters_custom_data(given),
                                          REFERENCE_KEY: reference})
        self.count += 1
        self.rows, self.t_ns = [], []
        self.written.append(path)
        return path
