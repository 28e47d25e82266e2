"""crane_sim.envs: the Gymnasium environment and the vector environment (docs/envs.md).

Physics is checked against the offline runs it must equal: the closed loop of
crane_sim.control (what `crane-sim simulate --commander` runs), bit for bit, and the adaptive
integrator within the stated accuracy."""
from __future__ import annotations

import dataclasses
import subprocess
import sys
import warnings

import numpy as np
import pytest

gym = pytest.importorskip('gymnasium')

from conftest import CONFIG  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

import crane_sim.envs  # noqa: E402,F401 (registers the environment)
from crane_sim import cli  # noqa: E402
from crane_sim.control.loop import closed_loop, controller_settings  # noqa: E402
from crane_sim.envs.batch import HOOK_ACCURACY_M  # noqa: E402
from crane_sim.envs.env import CraneSwayEnv, EnvArgumentError  # noqa: E402
from crane_sim.envs.policies import ControllerPolicy, run_episode  # noqa: E402
from crane_sim.model.params import NodeOptions  # noqa: E402
from crane_sim.model.scenario import Scenario  # noqa: E402
from crane_sim.model.system import simulate  # noqa: E402
from crane_sim.report.score import run_from_bag, score_run  # noqa: E402

ID = 'crane_sim/CraneSway-v0'
SHORT = {'time_limit_s': 1.0}


@pytest.mark.parametrize('task', ['slew', 'transfer', 'hold_in_gust'])
def test_check_env_passes_without_warnings(task: str) -> None:
    env = gym.make(ID, task=task)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught] == []


def test_make_with_the_module_in_the_id_needs_no_import() -> None:
    code = ('import sys, gymnasium as gym\n'
            'env = gym.make("crane_sim.envs:crane_sim/CraneSway-v0")\n'
            'obs, _ = env.reset(seed=0)\n'
            'print(obs.shape, type(env.unwrapped).__name__)\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=600, check=True)
    assert out.stdout.split() == ['(17,)', 'CraneSwayEnv']


def test_reset_seed_reproduces_the_draws_within_their_ranges() -> None:
    env = CraneSwayEnv(task='hold_in_gust')
    first, _ = env.reset(seed=7)
    drawn = env.episode
    again, _ = env.reset(seed=7)
    assert np.array_equal(first, again)
    assert env.episode.overrides == drawn.overrides
    lengths, gusts = set(), set()
    for seed in range(12):
        obs, _ = env.reset(seed=seed)
        ep = env.episode
        s = env.setup.task
        assert s.rope_length_m[0] <= ep.params.q0[3] <= s.rope_length_m[1]
        # The initial rope angle from the vertical, of the hook offset, within the drawn max.
        assert 0.0 <= obs[10] <= np.radians(s.initial_sway_deg) + 1e-6
        assert s.gust_speed_m_per_s[0] <= ep.params.wind.gust_speed_m_per_s \
            <= s.gust_speed_m_per_s[1]
        assert ep.params.wind.drag
        lengths.add(ep.params.q0[3])
        gusts.add(ep.params.wind.direction_rad)
        assert obs in env.observation_space
    assert len(lengths) == len(gusts) == 12


def test_vector_equals_single_environments_bit_for_bit() -> None:
    """Sub-environment i, reset with seed + i, against a CraneSwayEnv reset with that seed,
    under the same actions, through two autoresets (1 s episodes, 120 steps)."""
    n, seed = 3, 40
    vec = gym.make_vec(ID, num_envs=n, vectorization_mode='vector_entry_point',
                       task='transfer', task_options=SHORT, action='normalized')
    assert vec.metadata['autoreset_mode'] == gym.vector.AutoresetMode.NEXT_STEP
    singles = [CraneSwayEnv(task='transfer', task_options=SHORT, action='normalized')
               for _ in range(n)]
    obs, _ = vec.reset(seed=seed)
    for i, env in enumerate(singles):
        one, _ = env.reset(seed=seed + i)
        assert np.array_equal(obs[i], one)
    rng = np.random.default_rng(1)
    done = np.zeros(n, dtype=bool)
    ends = 0
    for _ in range(120):
        actions = rng.uniform(-0.3, 0.3, (n, 4)).astype(np.float32)
        obs, rewards, terminated, truncated, _ = vec.step(actions)
        for i, env in enumerate(singles):
            if done[i]:
                one, _ = env.reset()
                reward, term, trunc = 0.0, False, False
            else:
                one, reward, term, trunc, _ = env.step(actions[i])
            assert np.array_equal(obs[i], one)
            assert rewards[i] == reward and terminated[i] == term and truncated[i] == trunc
            assert np.array_equal(vec.unwrapped.batch.rows[i], env.row)
        done = terminated | truncated
        ends += int(done.sum())
    assert ends >= 2 * n


def _feedback_episode(task: str, seed: int) -> tuple[CraneSwayEnv, ControllerPolicy]:
    env = CraneSwayEnv(task=task, substeps=2)
    policy = ControllerPolicy('feedback')
    env.reset(seed=seed)
    policy.reset(env)
    return env, policy


@pytest.mark.parametrize('task', ['slew', 'hold_in_gust'])
def test_episode_equals_the_offline_closed_loop_bit_for_bit(task: str, tmp_path,
                                                          capsys) -> None:
    """The feedback policy in the environment against crane_sim.control.loop.closed_loop (the
    run of `crane-sim simulate --commander feedback`) on the episode's crane and reference;
    then the episode recorded as a bag scores as the offline run."""
    env = CraneSwayEnv(task=task, substeps=2, record=tmp_path / 'bags', action='rate')
    policy = ControllerPolicy('feedback')
    env.reset(seed=3)
    policy.reset(env)
    rows, t_ns = [env.row.copy()], [0]
    while True:
        _, _, terminated, truncated, info = env.step(policy())
        rows.append(env.row.copy())
        t_ns.append(int(env.batch.t_ns[0]))
        if terminated or truncated:
            break
    assert info['end'] == 'done'
    episode = env.episode
    given = env.setup.given | episode.overrides
    scenario = Scenario(dataclasses.replace(episode.params, substeps=2), episode.reference,
                        given, NodeOptions.from_parameters(given))
    offline = closed_loop(scenario, controller_settings([]), name='feedback',
                          duration_s=t_ns[-1] / 1e9)
    assert np.array_equal(offline.t_ns, np.array(t_ns))
    assert np.array_equal(offline.table, np.array(rows))
    env.close()
    (bag,) = env.recorded
    assert cli.main(['score', str(bag)]) == 0
    window = 'gust #1' if task == 'hold_in_gust' else 'slew #1'
    assert window in capsys.readouterr().out
    run, params, reference, given = run_from_bag(bag, None)
    assert params == scenario.dynamics.__class__.from_parameters(given)
    ours = score_run(run, params, reference, given)
    theirs = score_run(offline, scenario.dynamics, episode.reference, scenario.parameters)
    assert len(ours) == len(theirs) >= 1
    for a, b in zip(ours, theirs):
        assert a.label == b.label
        for key in ('peak_sway_deg', 'settle_time_s', 'residual_sway_deg', 'arrival_s'):
            x, y = getattr(a, key), getattr(b, key)
            # The bag stores float64 states; the rope angle is recomputed from them.
            assert (x is None and y is None) or x == pytest.approx(y, abs=1e-9), key


def test_open_loop_reference_within_the_stated_accuracy_of_the_adaptive_run() -> None:
    """The reference motion commanded open loop at the chosen substeps: the hook within
    HOOK_ACCURACY_M of DOP853 at rtol 1e-9 over the whole episode (four slings, whose stiff
    slings need at least 3 substeps at 50 Hz: the stability check's floor)."""
    env = CraneSwayEnv(params=[CONFIG / 'scenarios' / 'four_slings_body_1.yaml'],
                       overrides={'wind.drag': False}, task_options={'time_limit_s': 12.0})
    assert env.setup.substeps >= 3
    policy = ControllerPolicy('profiles')
    env.reset(seed=5)
    policy.reset(env)
    hooks = [env.row[24:27].copy()]
    while True:
        _, _, terminated, truncated, _ = env.step(policy())
        hooks.append(env.row[24:27].copy())
        if terminated or truncated:
            break
    exact = simulate(dataclasses.replace(env.episode.params, rtol=1e-9, atol=1e-10),
                     env.episode.reference, duration_s=len(hooks) / 50.0 - 0.02,
                     method='adaptive').vector('hook')
    error = np.linalg.norm(np.array(hooks) - exact, axis=1).max()
    assert error < HOOK_ACCURACY_M
    assert error > 0.0   # a different integrator: not the same numbers


def test_reference_policies_finish_the_tasks() -> None:
    """The feedback controller brings every task to done (hook at the target, load at rest)
    within its time limit; doing nothing does not."""
    for task in ('slew', 'transfer', 'hold_in_gust'):
        env = CraneSwayEnv(task=task)
        result = run_episode(env, ControllerPolicy('feedback'), seed=11)
        assert result['end'] == 'done', (task, result)
        idle = run_episode(env, lambda obs: np.zeros(4, np.float32), seed=11)
        assert idle['end'] == 'time limit' and idle['return'] < result['return'], task


def test_a_limit_ends_the_episode_at_the_capped_cost_of_the_time_left() -> None:
    env = CraneSwayEnv(action='normalized', task_options={'time_limit_s': 20.0})
    env.reset(seed=0)
    steps = 0
    while True:
        _, reward, terminated, truncated, info = env.step(np.array([0, 0, 0, -1.0]))
        steps += 1
        if terminated or truncated:
            break
    assert info['end'] == 'position limit' and terminated
    left = 20.0 - (steps - 1) * 0.02
    assert reward == pytest.approx(-10.0 * left)


def test_bad_arguments_raise_gymnasium_errors_that_say_what_is_wrong(tmp_path) -> None:
    with pytest.raises(gym.error.Error, match=r"task = 'lift': unknown task; allowed: one of "
                       r'slew, transfer, hold_in_gust'):
        gym.make(ID, task='lift')
    with pytest.raises(gym.error.Error, match=r'rope_length_m = \(0\.1, 2\.0\)'):
        CraneSwayEnv(task_options={'rope_length_m': (0.1, 2.0)})
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**/crane_dynamics:\n  ros__parameters:\n    rate_hz: fast\n')
    with pytest.raises(gym.error.Error, match='rate_hz'):
        CraneSwayEnv(params=[bad])
    with pytest.raises(gym.error.Error, match='no_such.yaml'):
        CraneSwayEnv(params=[tmp_path / 'no_such.yaml'])
    with pytest.raises(gym.error.Error, match=r'substeps = 0'):
        CraneSwayEnv(substeps=0)
    env = CraneSwayEnv(action='rate')
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(4))
    env.reset(seed=0)
    with pytest.raises(gym.error.InvalidAction, match=r'shape \(3,\); allowed: shape \(4,\)'):
        env.step(np.zeros(3))
    with pytest.raises(gym.error.InvalidAction, match=r'action\[2\] \(telescope\) = nan: not '
                       'finite'):
        env.step(np.array([0.0, 0.0, np.nan, 0.0]))
    with pytest.raises(gym.error.InvalidAction, match=r'action\[0\] \(slew\) = 0\.6: beyond '
                       r'the action space; allowed: \|a\| <= 0\.5 \(rad/s\)'):
        env.step(np.array([0.6, 0.0, 0.0, 0.0]))
    obs, *_ = env.step(np.zeros(4))   # nothing moved by the refused ones
    assert env.batch.t_ns[0] == 20_000_000 and obs in env.observation_space
    vec = gym.make_vec(ID, num_envs=2, vectorization_mode='vector_entry_point')
    vec.reset(seed=0)
    with pytest.raises(gym.error.InvalidAction, match='sub-environment 1'):
        vec.step(np.array([[0.0] * 4, [0.0, np.inf, 0.0, 0.0]]))
    with pytest.raises(EnvArgumentError, match='num_envs = 0'):
        gym.make_vec(ID, num_envs=0, vectorization_mode='vector_entry_point')


def test_core_and_nodes_import_no_gymnasium() -> None:
    code = ('import sys\n'
            'import crane_sim.cli, crane_sim.model.system, crane_sim.nodes.dynamics\n'
            'import crane_sim.control.loop, crane_sim.report.score\n'
            'print("gymnasium" in sys.modules)\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=600, check=True)
    assert out.stdout.strip() == 'False'


def test_an_action_on_some_actuators_holds_the_others_still() -> None:
    env = CraneSwayEnv(actuators=['slew'], action='normalized')
    assert env.action_space.shape == (1,)
    obs, _ = env.reset(seed=2)
    start = obs[:4].copy()
    for _ in range(25):
        obs, *_ = env.step(np.array([0.5], dtype=np.float32))
    assert obs[4] == pytest.approx(0.5 * 0.5)      # the slew at half its 0.5 rad/s limit
    assert np.array_equal(obs[1:4], start[1:4]) and not np.any(obs[5:8])
    with pytest.raises(gym.error.InvalidAction, match=r'shape \(4,\); allowed: shape \(1,\) '
                       r'\(slew\)'):
        env.step(np.zeros(4))
    with pytest.raises(EnvArgumentError, match="actuators = \\['hoist'\\]"):
        CraneSwayEnv(actuators=['hoist'])
    # A controller on it is built with the held actuators' max_rate at 0 (test_env_api.py).
    policy = ControllerPolicy('feedback')
    env.reset(seed=0)
    policy.reset(env)
    assert np.asarray(policy(None)).shape == (1,)


def test_a_rate_jump_ramps_at_max_accel_as_in_the_stepper() -> None:
    # The vector kernel limits each drive as drives.limit_rate does in CraneSimulator.step:
    # from rest, the slew's largest action (0.5 rad/s) is reached at 1 rad/s^2, 0.02 rad/s
    # a 20 ms step; the model's slew rate then equals the observation's, to the bit.
    env = CraneSwayEnv(overrides={'max_accel.slew_rad_per_s2': 1.0}, action='rate')
    env.reset(seed=3)
    seen = []
    for _ in range(30):
        obs, *_ = env.step(np.array([0.5, 0.0, 0.0, 0.0], dtype=np.float32))
        seen.append(float(obs[4]))
    expected = np.minimum(0.02 * np.arange(1, 31), 0.5).astype(np.float32)
    assert np.array_equal(np.array(seen, dtype=np.float32), expected)


def test_acceleration_actions_ramp_the_rates_within_their_limits() -> None:
    # action='accel': the Box is +-max_accel.*, the rate at a step's end the rate now plus the
    # action times the 20 ms step, held within +-max_rate.* (0.5 rad/s for the slew).
    env = gym.make(ID, action='accel').unwrapped
    assert np.array_equal(env.action_space.high, np.array([1.0, 0.4, 1.0, 2.0], np.float32))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        check_env(env)
    # Only the advice to normalise the Box (max_accel.winch_m_per_s2 is 2 m/s^2): 'normalized'
    # is the action kind for libraries that need [-1, 1].
    assert {'symmetric and normalized' in str(w.message) for w in caught} <= {True}
    env.reset(seed=1)
    seen = []
    for _ in range(30):
        obs, *_ = env.step(np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32))
        seen.append(float(obs[4]))
    expected = np.minimum(0.02 * np.arange(1, 31), 0.5).astype(np.float32)
    assert np.allclose(np.array(seen, dtype=np.float32), expected, rtol=0, atol=1e-7)
    with pytest.raises(gym.error.InvalidAction, match=r'allowed: \|a\| <= 1 \(rad/s\^2\)'):
        env.step(np.array([1.5, 0.0, 0.0, 0.0], dtype=np.float32))


def test_the_feedback_policy_finishes_the_slew_with_acceleration_actions() -> None:
    env = CraneSwayEnv(action='accel')
    result = run_episode(env, ControllerPolicy('feedback'), seed=0)
    assert result['end'] == 'done'
