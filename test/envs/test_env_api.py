"""The environments' API as a user calls it from Python (docs/envs.md): rendering (rgb_array
frames as crane-sim animate draws them, Gymnasium's RecordVideo), reset options, Python's
numbers in overrides, one prefix per message, the vector environment's info, and the reference
policies on a user's controller and on an environment driving some actuators only."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

gym = pytest.importorskip('gymnasium')

import crane_sim.envs  # noqa: E402,F401 (registers the environment)
from crane_sim.envs.env import (  # noqa: E402
    ENV_ID,
    RESET_OPTIONS,
    CraneSwayEnv,
    CraneSwayVectorEnv,
    EnvArgumentError,
)
from crane_sim.envs.policies import ControllerPolicy, run_episode  # noqa: E402

SHORT = {'time_limit_s': 1.0}


def test_rgb_array_frames_show_the_crane_and_follow_the_load() -> None:
    env = CraneSwayEnv(render_mode='rgb_array', task_options=SHORT)
    assert env.render_mode == 'rgb_array' and 'rgb_array' in env.metadata['render_modes']
    with pytest.raises(gym.error.ResetNeeded):
        env.render()
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (480, 640, 3) and first.dtype == np.uint8
    # The crane's yellow and the load's blue are drawn (shaded: hue, not the exact value).
    r, g, b = (first[..., i].astype(int) for i in range(3))
    assert np.count_nonzero((r > 150) & (g > 100) & (b < 80)) > 200        # the crane
    assert np.count_nonzero((b > 120) & (r < 100) & (g < 140)) > 100       # the load box
    for _ in range(25):
        env.step(np.array([0.4, 0.0, 0.0, 0.0]))
    later = env.render()
    assert np.count_nonzero(np.any(later != first, axis=2)) > 1000          # it moved


def test_record_video_writes_an_episode(tmp_path: Path) -> None:
    from gymnasium.wrappers import RecordVideo
    env = RecordVideo(gym.make(ENV_ID, render_mode='rgb_array', task_options=SHORT),
                      str(tmp_path / 'videos'), episode_trigger=lambda episode: True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.array([0.3, 0, 0, 0], dtype=np.float32))
        done = terminated or truncated
    env.close()
    (video,) = (tmp_path / 'videos').glob('*.mp4')
    assert video.stat().st_size > 10_000
    import imageio.v3 as iio
    frames = iio.imread(video)
    assert frames.shape[0] == 51 and frames.shape[1:] == (480, 640, 3)  # reset + 50 steps


def test_human_and_other_modes_are_refused_with_the_reason() -> None:
    for make in (lambda: CraneSwayEnv(render_mode='human'),
                 lambda: CraneSwayVectorEnv(2, render_mode='human')):
        with pytest.raises(EnvArgumentError, match=r"render_mode = 'human': not offered; "
                           r"allowed: None or 'rgb_array' \(no window"):
            make()
    assert CraneSwayEnv().render() is None


def test_vector_render_gives_a_frame_per_sub_environment() -> None:
    vec = CraneSwayVectorEnv(2, render_mode='rgb_array', task_options=SHORT)
    vec.reset(seed=0)
    frames = vec.render()
    assert len(frames) == 2 and all(f.shape == (480, 640, 3) for f in frames)
    assert np.any(frames[0] != frames[1])          # two draws: two ropes, two loads


def test_reset_options_set_the_episode_and_unknown_ones_are_refused() -> None:
    env = CraneSwayEnv()
    env.reset(seed=0, options={'slew_rad': [1, 1], 'rope_length_m': (1.5, 1.5)})
    episode = env.episode
    assert abs(abs(episode.q_target[0] - episode.params.q0[0]) - 1.0) < 1e-12
    assert episode.params.q0[3] == 1.5
    env.reset(seed=0)       # options hold for the reset they are given to
    assert abs(env.episode.q_target[0] - env.episode.params.q0[0]) != 1.0
    with pytest.raises(EnvArgumentError) as caught:
        env.reset(options={'slew': 1.0})
    text = str(caught.value)
    assert text.startswith(f"{ENV_ID}: reset option 'slew': unknown; allowed: ")
    assert all(name in text for name in RESET_OPTIONS)
    with pytest.raises(EnvArgumentError, match=r'options slew_rad = \(2\.0, 1\.0\): allowed: '
                       r'\[low, high\] with 0 <= low <= high rad'):
        env.reset(options={'slew_rad': [2.0, 1.0]})
    with pytest.raises(EnvArgumentError, match="reset option 'time_limit_s': unknown"):
        env.reset(options={'time_limit_s': 3.0})
    vec = CraneSwayVectorEnv(2)
    vec.reset(seed=0, options={'slew_rad': [1.0, 1.0]})
    for i in range(2):
        e = vec.batch.episodes[i]
        assert abs(abs(e.q_target[0] - e.params.q0[0]) - 1.0) < 1e-12


def test_python_ints_are_floats_and_messages_say_their_prefix_once() -> None:
    assert CraneSwayEnv(overrides={'load.mass_kg': 80}).setup.params.load.mass_kg == 80.0
    arm = CraneSwayEnv(overrides={'crane.heel_pivot_m': [0, 0, 1]})
    assert arm.setup.params.crane.heel_pivot_m == (0.0, 0.0, 1.0)
    for kwargs in ({'task': 'lift'}, {'task_options': {'slew_rad': (2.0, 1.0)}},
                   {'overrides': {'load.mass_kg': -80}}):
        with pytest.raises(EnvArgumentError) as caught:
            CraneSwayEnv(**kwargs)
        assert str(caught.value).count(ENV_ID) == 1, caught.value
    with pytest.raises(EnvArgumentError, match=r'load.mass_kg = -80.0 kg: out of range'):
        CraneSwayEnv(overrides={'load.mass_kg': -80})


def test_vector_info_has_what_the_single_info_has() -> None:
    single = CraneSwayEnv()
    _, one = single.reset(seed=4)
    vec = CraneSwayVectorEnv(2)
    _, many = vec.reset(seed=4)
    assert set(one) <= set(many)
    for key in ('hook_distance_m', 'sway_amplitude_rad', 't_s'):
        assert many[key].shape == (2,)
        assert many[key][0] == one[key]
    _, _, _, _, one = single.step(np.zeros(4))
    _, _, _, _, many = vec.step(np.zeros((2, 4)))
    assert many['hook_distance_m'][0] == one['hook_distance_m']
    assert many['sway_amplitude_rad'][0] == one['sway_amplitude_rad']


MY_PD = """
import numpy as np


class PD:
    def __init__(self, setup):
        self.kp = 1.0

    def command(self, m):
        rates = np.array(m.reference_next.rate)
        rates[0] += self.kp * m.sway[1]
        return rates
"""


def test_a_users_controller_is_a_policy_by_module_attribute(tmp_path, monkeypatch) -> None:
    (tmp_path / 'my_pd_policy.py').write_text(MY_PD)
    monkeypatch.syspath_prepend(str(tmp_path))
    result = run_episode(CraneSwayEnv(), ControllerPolicy('my_pd_policy:PD'), seed=3)
    assert result['end'] == 'done'
    with pytest.raises(EnvArgumentError, match="policy 'nowhere:PD': .*cannot import it"):
        ControllerPolicy('nowhere:PD')
    with pytest.raises(EnvArgumentError, match="policy 'pid': unknown; allowed: one of "
                       'feedback, profiles'):
        ControllerPolicy('pid')


def test_feedback_on_an_environment_driving_the_slew_only_finishes_it() -> None:
    # The controller is built with the held actuators' max_rate at 0: it damps the tangential
    # sway with the slew and leaves the radial (only the slew moves, as the action allows).
    env = CraneSwayEnv(actuators=['slew'])
    policy = ControllerPolicy('feedback')
    result = run_episode(env, policy, seed=3)
    assert result['end'] == 'done' and result['t_s'] < 10.0
    assert policy.setup.max_rates[1:] == (0.0, 0.0, 0.0)


def test_the_env_imports_no_matplotlib_until_it_renders() -> None:
    code = ('import sys, numpy as np, crane_sim.envs as e\n'
            'env = e.CraneSwayEnv(); env.reset(seed=0); env.step(np.zeros(4))\n'
            'print("matplotlib" in sys.modules)\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=600, check=True)
    assert out.stdout.strip() == 'False'


def test_the_accuracy_table_of_the_docs_is_what_the_benchmark_prints() -> None:
    repo = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, str(repo / 'benchmarks' / 'bench_envs.py'),
                          '--accuracy'], capture_output=True, text=True, timeout=600,
                         check=True).stdout
    printed = {row.split(' | ')[0].strip('| '): row.split(' | ')[1:] for row in
               out.splitlines() if row.startswith('| ') and 'mm' in row}
    docs = (repo / 'docs' / 'envs.md').read_text()
    table = docs[docs.index('| model | substeps | hook'):].split('\n\n')[0].splitlines()[2:]
    quoted = {}
    for row in table:
        cells = [c.strip() for c in row.strip('|').split('|')]
        name = 'four slings' if cells[0].startswith('four slings') else \
            'rigid body' if cells[0].startswith('rigid body') else cells[0]
        quoted[name] = (cells[1].split()[0], cells[2])
    assert set(quoted) == set(printed) == {'particle', 'rigid body', 'four slings'}
    for name, (substeps, error) in quoted.items():
        assert printed[name][0].strip() == substeps
        assert printed[name][1].strip(' |') == error, (name, printed[name], error)


def test_an_episode_starts_on_the_ropes_static_stretch() -> None:
    # hook_depth static: the rope stretched by the load's weight (m g / k for the particle at
    # rest below the tip; here with up to 2 deg of sway: cos 2 deg = 0.9994 of it), so no
    # axial rope oscillation starts. Within 1e-3 of m g / k.
    env = CraneSwayEnv(overrides={'load.model': 'particle'})
    env.reset(seed=0)
    params = env.setup.params
    from crane_sim.model import kernels as kn
    stretch = env.row[kn.OUTPUT_COLUMNS.index('stretch')]
    weight = params.load.mass_kg * params.gravity_m_per_s2 / params.rope.stiffness_n_per_m
    assert stretch == pytest.approx(weight, rel=1e-3)


def test_the_default_action_box_is_the_one_stable_baselines3_asks_for() -> None:
    # Stable-Baselines3's check_env (stable_baselines3/common/env_checker.py) warns for a Box
    # action space unless low == -1 and high == 1 everywhere (symmetric and normalised); its
    # condition, as it writes it:
    for task in ('slew', 'transfer', 'hold_in_gust'):
        space = CraneSwayEnv(task=task).action_space
        assert not (np.any(np.abs(space.low) != np.abs(space.high))
                    or np.any(space.low != -1) or np.any(space.high != 1))
    rate = CraneSwayEnv(action='rate')
    assert np.allclose(rate.action_space.high, rate.setup.max_rates)
    # The same step either way: the normalised action times max_rate.* is the rate.
    a, b = CraneSwayEnv(), CraneSwayEnv(action='rate')
    a.reset(seed=2)
    b.reset(seed=2)
    for _ in range(10):
        fraction = np.array([0.5, -0.25, 0.1, 0.2], dtype=np.float32)
        obs_a, *_ = a.step(fraction)
        obs_b, *_ = b.step((fraction * b.setup.max_rates).astype(np.float32))
    assert np.allclose(obs_a, obs_b, rtol=0, atol=1e-6)


def test_odd_values_the_generated_sequences_found() -> None:
    # initial_sway_deg = -0.0 passed the check (-0.0 >= 0) and numpy's uniform(0, -0.0) then
    # raised "high - low < 0" deep inside reset; a complex action lost its imaginary part.
    env = CraneSwayEnv()
    env.reset(seed=0, options={'initial_sway_deg': -0.0})
    assert env.episode.params.initial.eta_m == 0.0
    for bad in (np.zeros(4, dtype=np.complex128), np.zeros(4, dtype=bool), [[0.0], [0.0, 0.0]]):
        with pytest.raises(gym.error.InvalidAction, match='allowed: '):
            env.step(bad)
    with pytest.raises(EnvArgumentError, match="seed = 'x'; allowed: None, an integer"):
        CraneSwayVectorEnv(2).reset(seed='x')
