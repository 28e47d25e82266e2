"""Train a policy for crane_sim/CraneSway-v0 with Stable-Baselines3's PPO and score it against
the reference policies (crane_sim.envs.policies): return, share of episodes done (hook at the
target, load at rest), time to done, hook distance and sway at the end.

    pip install torch==2.13.0 stable-baselines3     # optional: not a dependency of crane_sim
    python examples/train_ppo.py [--task slew] [--timesteps 400000] [--envs 8]
        [--actuators slew] [--eval-episodes 20] [--record DIR] [--save FILE]

Stable-Baselines3 takes single environments in its own vector wrappers (DummyVecEnv here),
not a Gymnasium VectorEnv; observations and rewards are normalised by VecNormalize. --record
writes the learned policy's first evaluation episode as a bag that `crane-sim score` reads.
examples/README.md says what a run reached and in how long.
"""
from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from pathlib import Path

import gymnasium as gym
import numpy as np

import crane_sim.envs  # noqa: F401 (registers crane_sim/CraneSway-v0)
from crane_sim.envs.policies import ControllerPolicy, run_episode

ID = 'crane_sim/CraneSway-v0'
EVAL_SEED = 10_000
"""Evaluation episodes use seeds from here (training draws its own)."""


def summary(name: str, results: list[dict]) -> str:
    done = [r for r in results if r['end'] == 'done']
    mean_t = np.mean([r['t_s'] for r in done]) if done else float('nan')
    return (f'{name:<12} {np.mean([r["return"] for r in results]):>9.2f} '
            f'{len(done) / len(results):>6.0%} {mean_t:>8.2f} '
            f'{np.mean([r["hook_distance_m"] for r in results]):>9.3f} '
            f'{np.degrees(np.mean([r["sway_amplitude_rad"] for r in results])):>9.3f}  '
            + ', '.join(f'{end} {n}' for end, n in sorted(Counter(r['end'] for r in results)
                                                            .items())))


def evaluate(env: gym.Env, policy, episodes: int) -> list[dict]:
    out = []
    for k in range(episodes):
        result = run_episode(env, policy, seed=EVAL_SEED + k)
        result['sway_amplitude_rad'] = env.unwrapped.batch.f[0, 14]
        out.append(result)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=' '.join(__doc__.split('\n\n')[0].split()))
    parser.add_argument('--task', default='slew')
    parser.add_argument('--timesteps', type=int, default=400_000)
    parser.add_argument('--envs', type=int, default=8)
    parser.add_argument('--eval-episodes', type=int, default=20)
    parser.add_argument('--record', type=Path)
    parser.add_argument('--save', type=Path)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--actuators', help='the actuators the policy drives, comma separated '
                        '(default: slew for the slew task, else all four)')
    args = parser.parse_args()
    try:
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.env_util import make_vec_env
        from stable_baselines3.common.vec_env import VecNormalize
    except ImportError as err:
        print(f'train_ppo: Stable-Baselines3 is not installed ({err}); pip install '
              'torch==2.13.0 stable-baselines3', file=sys.stderr)
        return 2
    torch.set_num_threads(1)
    kwargs = {'task': args.task, 'action': 'normalized'}
    actuators = (args.actuators or ('slew' if args.task == 'slew' else
                                    'slew,luff_cylinder,telescope,winch')).split(',')
    # render_mode None: make_vec_env asks for 'rgb_array' otherwise (the environment draws
    # nothing).
    venv = VecNormalize(make_vec_env(ID, n_envs=args.envs, seed=args.seed,
                                     env_kwargs={**kwargs, 'actuators': actuators,
                                                 'render_mode': None}),
                        gamma=0.998)
    # Exploration starts at a standard deviation of exp(-1.5) = 0.22 of the rate limits
    # (PPO's default of 1 drives the actuators into their end stops); gamma 0.998 looks about
    # 10 s ahead, a slew and its settling.
    model = PPO('MlpPolicy', venv, n_steps=1024, batch_size=256, gamma=0.998,
                gae_lambda=0.95, learning_rate=3e-4, ent_coef=0.0, seed=args.seed, verbose=0,
                policy_kwargs={'net_arch': [64, 64], 'log_std_init': -1.5})
    start = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    wall = time.perf_counter() - start
    print(f'trained {args.timesteps} steps of task {args.task} (actuators '
          f'{", ".join(actuators)}) in {wall:.0f} s ({args.timesteps / wall:.0f} steps/s, '
          f'{args.envs} environments)')
    if args.save:
        model.save(args.save)
    venv.training = False

    def learned(obs: np.ndarray) -> np.ndarray:
        action, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
        return np.clip(action, -1.0, 1.0)

    # The same episodes (the draws do not depend on the actuators driven); the controllers
    # command all four actuators.
    env = gym.make(ID, **kwargs)
    rows = [('PPO', evaluate(gym.make(ID, actuators=actuators, **kwargs), learned,
                             args.eval_episodes))]
    for name in ('feedback', 'shaper:zv', 'profiles'):
        rows.append((name, evaluate(env, ControllerPolicy(name), args.eval_episodes)))
    rows.append(('idle', evaluate(env, lambda obs: np.zeros(4, np.float32),
                                  args.eval_episodes)))
    print(f'{args.eval_episodes} evaluation episodes (seeds {EVAL_SEED}...): mean return, '
          'share done, mean time to done (s), mean hook distance (m) and sway amplitude (deg) '
          'at the end')
    print(f'{"policy":<12} {"return":>9} {"done":>6} {"t done":>8} {"distance":>9} '
          f'{"sway":>9}  ends')
    for name, results in rows:
        print(summary(name, results))
    if args.record:
        rec = gym.make(ID, record=args.record, actuators=actuators, **kwargs)
        run_episode(rec, learned, seed=EVAL_SEED)
        rec.close()
        print(f'bag: {rec.unwrapped.recorded[0]} (crane-sim score reads it)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
