"""Benchmark of the Gymnasium environments (crane_sim.envs): prints figures, asserts nothing.

    python benchmarks/bench_envs.py [--steps 20000] [--num-envs 256] [--skip-ros] [--ros-sim-s 10]
    python benchmarks/bench_envs.py --accuracy    (the accuracy table of docs/envs.md only)

For the particle, the rigid body (full coupling) and four slings, at 50 Hz control with the
substeps the environment chooses (stable, hook within 1 mm of the adaptive run):
1. the single environment: steps per second through gymnasium.make (its wrappers) and bare
   (env.unwrapped), episodes and their resets included; beside it CraneSimulator.step, the
   dynamics node's step;
2. the vector environment of --num-envs cranes: environment steps per second;
3. for scale, the same 50 Hz step through the ROS graph: crane_dynamics and control_profiles
   in lockstep, free running (benchmarks/bench_nodes.py), as steps per second.
Actions: uniform in +-20 % of the rate limits, drawn beforehand. The process is pinned to one
core; wall and CPU seconds both, and the load average at the start and the end (the machine
may be shared).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
CONFIGS = {
    'particle': ([], {'load.model': 'particle', 'load.coupling': 'full',
                      'initial_load.eta_m': 0.0, 'initial_load.hook_depth': 'static'}),
    'rigid body': ([], None),
    'four slings': ([REPO / 'config' / 'scenarios' / 'four_slings_body_1.yaml'],
                    {'wind.drag': False}),
}
GOALS = {'single': 20_000.0, 'vector': 150_000.0}
"""Steps per second the issue asks for (rigid body, one core)."""


def _loadavg() -> str:
    return Path('/proc/loadavg').read_text().split(' ', 3)[:3].__str__()


def _timed(fun, steps: int) -> tuple[float, float]:
    """(wall, CPU) seconds of fun()."""
    wall, cpu = time.perf_counter(), time.process_time()
    fun()
    return time.perf_counter() - wall, time.process_time() - cpu


def single(name: str, steps: int, bare: bool) -> tuple[float, float, int, float]:
    import gymnasium as gym

    import crane_sim.envs  # noqa: F401
    paths, overrides = CONFIGS[name]
    env = gym.make('crane_sim/CraneSway-v0', params=paths, overrides=overrides,
                   action='normalized')
    actions = np.random.default_rng(0).uniform(-0.2, 0.2, (steps, 4)).astype(np.float32)
    target = env.unwrapped if bare else env
    target.reset(seed=0)
    target.step(actions[0])

    def run() -> None:
        target.reset(seed=1)
        for a in actions:
            _, _, terminated, truncated, _ = target.step(a)
            if terminated or truncated:
                target.reset()
    wall, cpu = _timed(run, steps)
    return steps / wall, steps / cpu, env.unwrapped.setup.substeps, \
        env.unwrapped.setup.hook_error_m


def simulator(name: str, steps: int) -> float:
    from crane_sim.envs.batch import choose_substeps, load_params
    from crane_sim.envs.tasks import task_settings
    from crane_sim.model.system import CraneSimulator
    paths, overrides = CONFIGS[name]
    params, _ = load_params(paths, overrides)
    n, _ = choose_substeps(params, task_settings('slew', None, params, 'bench'))
    import dataclasses
    sim = CraneSimulator(dataclasses.replace(params, substeps=n))
    rates = np.zeros(4)
    sim.step(rates)
    sim.outputs()

    def run() -> None:
        for _ in range(steps):
            sim.step(rates)
            sim.outputs()
    wall, _ = _timed(run, steps)
    return steps / wall


def vector(name: str, num_envs: int, calls: int) -> tuple[float, float]:
    import gymnasium as gym

    import crane_sim.envs  # noqa: F401
    paths, overrides = CONFIGS[name]
    env = gym.make_vec('crane_sim/CraneSway-v0', num_envs=num_envs,
                       vectorization_mode='vector_entry_point', params=paths,
                       overrides=overrides, action='normalized')
    actions = np.random.default_rng(0).uniform(-0.2, 0.2, (calls, num_envs, 4)).astype(
        np.float32)
    env.reset(seed=0)
    env.step(actions[0])

    def run() -> None:
        for a in actions:
            env.step(a)
    wall, cpu = _timed(run, calls)
    return calls * num_envs / wall, calls * num_envs / cpu


def accuracy() -> None:
    """The table of docs/envs.md: per model the substeps the environment chooses and the
    hook's largest distance from the adaptive run over the slew task's reference episode."""
    import crane_sim.envs  # noqa: F401
    from crane_sim.envs.env import CraneSwayEnv
    print('| model | substeps | hook error |')
    print('|---|---|---|')
    for name, (paths, overrides) in CONFIGS.items():
        setup = CraneSwayEnv(params=paths, overrides=overrides).setup
        print(f'| {name} | {setup.substeps} | {setup.hook_error_m * 1e3:.4f} mm |')


def ros_graph(sim_s: float) -> float:
    sys.path.insert(0, str(REPO / 'benchmarks'))
    from bench_nodes import lockstep_free
    return lockstep_free(sim_s) * 50.0


def main() -> None:
    parser = argparse.ArgumentParser(description=' '.join(__doc__.split('\n\n')[0].split()))
    parser.add_argument('--steps', type=int, default=20_000)
    parser.add_argument('--num-envs', type=int, default=256)
    parser.add_argument('--skip-ros', action='store_true')
    parser.add_argument('--ros-sim-s', type=float, default=10.0)
    parser.add_argument('--accuracy', action='store_true',
                        help='print the accuracy table only (a few seconds)')
    args = parser.parse_args()
    if args.accuracy:
        accuracy()
        return
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    print(f'load average at the start: {_loadavg()}; pinned to one core')
    calls = max(4, args.steps // args.num_envs * 4)
    print(f'{"model":<12} {"substeps":>8} {"hook err":>9} {"make":>9} {"bare":>9} '
          f'{"bare/CPU":>9} {"simulator":>9} {"vec wall":>10} {"vec/CPU":>10}  (steps/s)')
    for name in CONFIGS:
        made, _, _, _ = single(name, args.steps, bare=False)
        bare, bare_cpu, n, err = single(name, args.steps, bare=True)
        sim = simulator(name, args.steps // 4)
        vec, vec_cpu = vector(name, args.num_envs, calls)
        print(f'{name:<12} {n:>8} {err * 1e3:>7.4f}mm {made:>9.0f} {bare:>9.0f} '
              f'{bare_cpu:>9.0f} {sim:>9.0f} {vec:>10.0f} {vec_cpu:>10.0f}')
        if name == 'rigid body':
            rigid = (made, bare_cpu, vec, vec_cpu)
    print(f'goals (rigid body): single {GOALS["single"]:.0f} steps/s: {rigid[0]:.0f} wall '
          f'({rigid[0] / GOALS["single"]:.2f}x), {rigid[1]:.0f} per CPU s; vector '
          f'{GOALS["vector"]:.0f}: {rigid[2]:.0f} wall ({rigid[2] / GOALS["vector"]:.2f}x), '
          f'{rigid[3]:.0f} per CPU s ({rigid[3] / GOALS["vector"]:.2f}x)')
    if not args.skip_ros:
        os.sched_setaffinity(0, set(range(os.cpu_count() or 1)))
        rate = ros_graph(args.ros_sim_s)
        print(f'ROS graph (rigid body, one_way coupling of config/paper_cycle.yaml, lockstep, '
              f'two processes): {rate:.0f} steps/s')
    print(f'load average at the end: {_loadavg()}')


if __name__ == '__main__':
    main()
