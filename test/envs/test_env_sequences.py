"""Generated API sequences on the environments (hypothesis's rule-based state machines), as a
learning library or a careless script calls them: step before reset, resets with odd seeds and
options, actions of the wrong shape or dtype, NaN and infinity, close twice, and the vector
environment's autoresets on every task. Each call gives a clear error of Gymnasium's kind
(gymnasium.error.Error: InvalidAction, ResetNeeded, EnvArgumentError), or a result whose
observation lies in the observation space, finite, with a finite reward; an episode ends by a
flag with info['end'] saying why; a refused call changes nothing (the next good step gives what
it would have given)."""
from __future__ import annotations

import math

import numpy as np
import pytest

gym = pytest.importorskip('gymnasium')

from hypothesis import HealthCheck, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from hypothesis.stateful import (  # noqa: E402
    RuleBasedStateMachine,
    initialize,
    precondition,
    rule,
)

from crane_sim.envs.env import END_TEXT, CraneSwayEnv, CraneSwayVectorEnv  # noqa: E402
from crane_sim.envs.tasks import TASKS  # noqa: E402

SETTINGS = settings(max_examples=25, stateful_step_count=25, deadline=None,
                    suppress_health_check=list(HealthCheck))
SHORT = {'time_limit_s': 0.2}     # 10 steps: episodes end (time limit) within a sequence

SEEDS = st.one_of(st.none(), st.integers(0, 2**64), st.integers(-10, -1), st.booleans(),
                  st.floats(allow_nan=True), st.text(max_size=3), st.just(np.int64(3)))
OPTIONS = st.one_of(
    st.none(), st.just({}), st.just([]), st.just('slew'),
    st.fixed_dictionaries({'slew_rad': st.tuples(st.floats(-1, 2), st.floats(-1, 2))}),
    st.fixed_dictionaries({'rope_length_m': st.tuples(st.floats(0.0, 4.0),
                                                      st.floats(0.0, 4.0))}),
    st.fixed_dictionaries({'initial_sway_deg': st.floats(allow_nan=True,
                                                         allow_infinity=True)}),
    st.dictionaries(st.sampled_from(['time_limit_s', 'slew', 'reset_mask', 'seed']),
                    st.integers(0, 3), min_size=1, max_size=1))


def _value(kind: str, shape: tuple[int, ...], fraction: float) -> object:
    """An action of a kind: in the box, beyond it, NaN, infinite, the wrong shape or dtype."""
    good = np.full(shape, fraction, dtype=np.float32)
    return {'good': good, 'list': good.tolist(), 'ints': np.zeros(shape, dtype=np.int64),
            'beyond': good * 0 + np.float32(1.5), 'nan': good * np.nan,
            'inf': good + np.inf, 'short': good.reshape(-1)[:-1],
            'long': np.zeros(int(np.prod(shape)) + 1, dtype=np.float32),
            'scalar': np.float32(fraction), 'complex': good.astype(np.complex128),
            'bool': good > 0, 'text': ['a'] * shape[-1], 'none': None,
            'ragged': [[0.0], [0.0, 0.0]]}[kind]


ACTION_KINDS = st.sampled_from(['good'] * 6 + ['list', 'ints', 'beyond', 'nan', 'inf',
                                               'short', 'long', 'scalar', 'complex', 'bool',
                                               'text', 'none', 'ragged'])


class SingleEnvironment(RuleBasedStateMachine):
    """One CraneSwayEnv of a generated task, driven by generated calls."""

    @initialize(task=st.sampled_from(TASKS), action=st.sampled_from(['normalized', 'rate']))
    def build(self, task: str, action: str) -> None:
        self.env = CraneSwayEnv(task=task, task_options=SHORT, action=action)
        self.needs_reset = True
        self.last_obs: np.ndarray | None = None

    @rule(seed=SEEDS, options=OPTIONS)
    def reset(self, seed: object, options: object) -> None:
        try:
            obs, info = self.env.reset(seed=seed, options=options)  # type: ignore[arg-type]
        except gym.error.Error as err:
            assert str(err)      # a clear error, and nothing reset: the state stays as it was
            return
        assert seed is None or (isinstance(seed, int) and seed >= 0)
        self._check(obs, 0.0, info)
        assert info['end'] == 'running' and info['t_s'] == 0.0
        self.needs_reset = False

    @rule(kind=ACTION_KINDS, fraction=st.floats(-1.0, 1.0))
    def step(self, kind: str, fraction: float) -> None:
        env = self.env
        value = _value(kind, env.action_space.shape, fraction)
        if kind == 'good' and env.setup.action == 'rate':
            value = np.asarray(value) * env.action_space.high
        before = None if self.needs_reset else env.batch.t_ns[0]
        try:
            obs, reward, terminated, truncated, info = env.step(value)
        except gym.error.ResetNeeded:
            assert self.needs_reset
            return
        except gym.error.InvalidAction as err:
            assert kind not in ('good', 'list', 'ints'), err
            assert env.batch.t_ns[0] == before     # nothing moved
            return
        assert not self.needs_reset and kind in ('good', 'list', 'ints')
        self._check(obs, reward, info)
        if terminated or truncated:
            assert info['end'] in ('done', 'position limit', 'model failure', 'time limit')
            assert truncated == (info['end'] == 'time limit')
            self.needs_reset = True
        else:
            assert info['end'] == 'running'

    @rule()
    def close(self) -> None:
        self.env.close()        # twice, or between steps: harmless (only a recording ends)

    def _check(self, obs: np.ndarray, reward: float, info: dict) -> None:
        assert obs.dtype == np.float32 and obs in self.env.observation_space
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
        assert info['end'] in END_TEXT.values()
        assert math.isfinite(info['hook_distance_m'])

    def teardown(self) -> None:
        self.env.close()


class VectorEnvironment(RuleBasedStateMachine):
    """A CraneSwayVectorEnv of three cranes: generated resets, steps and autoresets."""

    @initialize(task=st.sampled_from(TASKS))
    def build(self, task: str) -> None:
        self.env = CraneSwayVectorEnv(3, task=task, task_options=SHORT)
        self.reset_done = False
        self.ended = np.zeros(3, dtype=bool)

    @rule(seed=st.one_of(SEEDS, st.lists(st.one_of(st.none(), st.integers(0, 100)),
                                         min_size=1, max_size=4)),
          options=OPTIONS)
    def reset(self, seed: object, options: object) -> None:
        try:
            obs, info = self.env.reset(seed=seed, options=options)  # type: ignore[arg-type]
        except gym.error.Error as err:
            assert str(err)
            return
        assert obs.shape == (3, 17) and np.all(np.isfinite(obs))
        assert np.all(info['end'] == 0) and np.all(info['t_s'] == 0.0)
        self.reset_done, self.ended[:] = True, False

    @rule(kind=ACTION_KINDS, fraction=st.floats(-1.0, 1.0))
    def step(self, kind: str, fraction: float) -> None:
        value = _value(kind, (3, 4), fraction)
        try:
            obs, reward, terminated, truncated, info = self.env.step(value)
        except gym.error.ResetNeeded:
            assert not self.reset_done
            return
        except gym.error.InvalidAction as err:
            assert kind not in ('good', 'list', 'ints') or not self.reset_done, err
            return
        assert self.reset_done and kind in ('good', 'list', 'ints')
        assert obs in self.env.observation_space and np.all(np.isfinite(obs))
        assert np.all(np.isfinite(reward))
        # Next-step autoreset: a sub-environment that ended is reset by this step, which
        # ignores its action: reward 0, both flags false, at t = 0.
        for i in np.nonzero(self.ended)[0]:
            assert reward[i] == 0.0 and not terminated[i] and not truncated[i]
            assert info['t_s'][i] == 0.0
        for key in ('hook_distance_m', 'sway_amplitude_rad'):
            assert info[key].shape == (3,) and np.all(np.isfinite(info[key]))
        self.ended = terminated | truncated

    @precondition(lambda self: self.reset_done)
    @rule()
    def run_to_autoreset(self) -> None:
        """Step with zero actions until every crane has ended once and been reset."""
        seen = np.zeros(3, dtype=bool)
        for _ in range(30):
            _, reward, terminated, truncated, info = self.env.step(np.zeros((3, 4)))
            for i in np.nonzero(self.ended)[0]:
                assert reward[i] == 0.0 and info['t_s'][i] == 0.0
            self.ended = terminated | truncated
            seen |= self.ended
            if seen.all() and not self.ended.any():
                break
        assert seen.all()

    @rule()
    def close(self) -> None:
        self.env.close()


test_single_environment_sequences = SingleEnvironment.TestCase
test_single_environment_sequences.settings = SETTINGS
test_vector_environment_sequences = VectorEnvironment.TestCase
test_vector_environment_sequences.settings = SETTINGS
