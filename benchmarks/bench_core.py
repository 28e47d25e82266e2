"""Benchmark of the numerical core: the paper's 50 s cycle per load model and integrator.

Prints wall time (best of --repeat runs, one core), real-time factor, and the accuracy each
buys (largest hook error against an adaptive run at rtol 1e-12), beside a naive baseline
measured in the same run: scipy's solve_ivp (DOP853) over the whole cycle with a plain numpy
right-hand side and no breakpoint handling (benchmarks/naive_model.py). ``--part beyond``
times the four-sling and crosswind scenarios (config/scenarios) the same way, with CPU time
beside wall time (on a shared machine wall time counts the waits for a core), the cost of one
right-hand side, and RK4's stability bound (crane_sim.model.stability). ``--part goal``
(also part of paper and all) gives the goal's rows: the full rigid body (load.coupling full)
with each of the paper's three bodies on the paper's cycle, adaptive at rtol 1e-6 and at the
configured rtol: steps against outputs, right-hand-side evaluations, wall and CPU time (best
of --repeat) and the hook's largest distance from the run at rtol 1e-12 (goal: <= 10 ms on
one core and <= 1e-6 m), with the cost of one right-hand side per load model.
``--part stability`` times the paper cycle and the stepper with the stability outputs
(stability.outputs) on and off side by side.

    python benchmarks/bench_core.py [--repeat 5] [--body 3]
        [--part paper|beyond|goal|stability|all]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parent))
from naive_model import make_rhs  # noqa: E402

from crane_sim.model import kernels, stability  # noqa: E402
from crane_sim.model.enums import Body, Coupling
from crane_sim.model.scenario import load_scenario  # noqa: E402
from crane_sim.model.system import initial_state, parameter_vector, simulate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MODELS = ((Body.PARTICLE, Coupling.ONE_WAY), (Body.RIGID_BODY, Coupling.ONE_WAY),
          (Body.RIGID_BODY, Coupling.FULL))
SCENARIOS = ('four_slings_body_1', 'four_slings_body_3', 'four_slings_crosswind',
             'crosswind_gust')


def best_of(repeat: int, fun):  # type: ignore[no-untyped-def]
    """(best wall time s, last result) of repeat calls."""
    best, result = float('inf'), None
    for _ in range(repeat):
        start = time.perf_counter()
        result = fun()
        best = min(best, time.perf_counter() - start)
    return best, result


def best_cpu(repeat: int, fun):  # type: ignore[no-untyped-def]
    """(best wall s, best CPU s of this process, last result) of repeat calls."""
    wall, cpu, result = float('inf'), float('inf'), None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        result = fun()
        wall = min(wall, time.perf_counter() - w0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu, result


def rhs_cost_us(params) -> float:  # type: ignore[no-untyped-def]
    """CPU microseconds of one right-hand side (best of 5 x 20000 calls from a compiled loop,
    on borrowed arrays as the integrators pass them)."""
    from numba import njit

    from crane_sim.model._jit import borrow

    @njit
    def loop(n, y, p, dy, aux, q0):  # type: ignore[no-untyped-def]
        zero = np.zeros(4)
        y, p, dy, aux, q0, z = borrow(y), borrow(p), borrow(dy), borrow(aux), borrow(q0), \
            borrow(zero)
        for i in range(n):
            kernels.rhs(1e-3 * i, y, 0.0, q0, z, z, p, dy, aux)
        return dy[0]

    p, y = parameter_vector(params), initial_state(params)
    dy, aux, q0 = np.zeros_like(y), np.zeros(kernels.N_AUX), np.array(params.q0)
    loop(10, y, p, dy, aux, q0)
    best = float('inf')
    for _ in range(5):
        c0 = time.process_time()
        loop(20000, y, p, dy, aux, q0)
        best = min(best, time.process_time() - c0)
    return best / 20000 * 1e6


def beyond(repeat: int) -> None:
    """The four-sling and crosswind scenarios: adaptive and fixed-step figures."""
    print(f'\n{"scenario":22s} {"integrator":22s} {"wall s":>8s} {"CPU s":>7s} {"RTF(CPU)":>9s} '
          f'{"hook err m":>10s} {"steps":>7s}')
    goal = []
    for name in SCENARIOS:
        sc = load_scenario([ROOT / 'config' / 'scenarios' / f'{name}.yaml'])
        base = sc.dynamics
        duration = sc.cycle.duration_s
        reference = simulate(dataclasses.replace(base, rtol=1e-12, atol=1e-13), sc.cycle)
        cases = [(f'adaptive rtol {r:.0e}', dataclasses.replace(base, rtol=r, atol=r / 10),
                  'adaptive') for r in (1e-4, 1e-5, 1e-6, 1e-7)]
        cases += [(f'fixed RK4 {base.rate_hz:g} Hz x {n}', dataclasses.replace(base, substeps=n),
                   'fixed_step') for n in (3, 10, 20)]
        for label, params, method in cases:
            simulate(params, sc.cycle, method=method)
            wall, cpu, run = best_cpu(repeat, lambda p=params, m=method, c=sc.cycle: simulate(
                p, c, method=m))
            err = float(np.linalg.norm(run.vector('hook') - reference.vector('hook'),
                                       axis=1).max())
            if name.startswith('four_slings') and err <= 1e-6:
                goal.append((name, label, wall, cpu))
            print(f'{name:22s} {label:22s} {wall:8.4f} {cpu:7.4f} {duration / cpu:9.0f} '
                  f'{err:10.2e} {run.stats["steps"]:7.0f}', flush=True)
        h_max = stability.rk4_max_step(base)
        print(f'{name:22s} rhs {rhs_cost_us(base):.2f} us CPU; RK4 stable up to h = '
              f'{h_max * 1e3:.2f} ms: {stability.required_substeps(base)} substeps at '
              f'{base.rate_hz:g} Hz', flush=True)
    for name in SCENARIOS[:3]:
        mine = [g for g in goal if g[0] == name]
        if mine:
            fastest = min(mine, key=lambda g: g[3])
            print(f'{name}: fastest at <= 1e-6 m hook error: {fastest[1]}, {fastest[3]:.3f} s '
                  f'CPU ({fastest[2]:.3f} s wall) (goal: <= 0.25 s on one core)')


def goal_rows(repeat: int) -> None:
    """The goal's rows: the full rigid body on the paper's cycle, bodies 1 to 3."""
    print(f'\ngoal: rigid_body/full on the paper cycle, best of {repeat} (load average '
          f'{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores)')
    print(f'{"body":>4s} {"rtol":>6s} {"steps":>6s} {"outputs":>7s} {"rhs evals":>9s} '
          f'{"wall ms":>8s} {"CPU ms":>7s} {"hook err m":>10s}  goal (<= 10 ms, <= 1e-6 m)')
    for body in (1, 2, 3):
        sc = load_scenario([ROOT / 'config/paper_cycle.yaml',
                            ROOT / f'config/loads/paper_body_{body}.yaml'],
                           overrides={'load.model': 'rigid_body', 'load.coupling': 'full'})
        base = sc.dynamics
        reference = simulate(dataclasses.replace(base, rtol=1e-12, atol=1e-13), sc.cycle)
        for params in (dataclasses.replace(base, rtol=1e-6, atol=1e-7), base):
            simulate(params, sc.cycle)  # compile outside the timing
            wall, cpu, run = best_cpu(repeat, lambda p=params, c=sc.cycle: simulate(p, c))
            err = float(np.linalg.norm(run.vector('hook') - reference.vector('hook'),
                                       axis=1).max())
            verdict = 'met' if min(wall, cpu) <= 0.01 and err <= 1e-6 else 'NOT met'
            print(f'{body:4d} {params.rtol:6.0e} {run.stats["steps"]:6.0f} {len(run.t):7d} '
                  f'{run.stats["rhs_evals"]:9.0f} {wall * 1e3:8.2f} {cpu * 1e3:7.2f} '
                  f'{err:10.2e}  {verdict}', flush=True)
    sc = load_scenario([ROOT / 'config/paper_cycle.yaml'])
    costs = []
    for model, coupling in MODELS:
        params = dataclasses.replace(sc.dynamics, load=dataclasses.replace(
            sc.dynamics.load, model=model, coupling=coupling))
        costs.append(f'{model}/{coupling} {rhs_cost_us(params) * 1e3:.0f} ns')
    print('one right-hand side (CPU): ' + ', '.join(costs))


def stability_rows(repeat: int) -> None:
    """The stability outputs' cost: the paper cycle offline (body 1 and 3, each coupling,
    adaptive at the configured rtol and fixed-step) and the stepper's step (CraneSimulator,
    the node's core), with stability.outputs on and off side by side, best of repeat each,
    the two interleaved so that a load change on the machine hits both."""
    from crane_sim.model.system import CraneSimulator
    print(f'stability outputs on/off, best of {repeat} (CPU s of this process)')
    print(f'{"run":44s} {"off s":>9s} {"on s":>9s} {"added":>8s}')
    for body in (1, 3):
        for coupling in ('one_way', 'full'):
            files = [ROOT / 'config/paper_cycle.yaml',
                     ROOT / f'config/loads/paper_body_{body}.yaml']
            on = load_scenario(files, overrides={'load.coupling': coupling})
            off = load_scenario(files, overrides={'load.coupling': coupling,
                                                  'stability.outputs': False})
            for method in ('adaptive', 'fixed_step'):
                for sc in (on, off):
                    simulate(sc.dynamics, sc.cycle, method=method)   # compile outside
                best = {True: float('inf'), False: float('inf')}
                for _ in range(repeat):
                    for flag, sc in ((False, off), (True, on)):
                        c0 = time.process_time()
                        simulate(sc.dynamics, sc.cycle, method=method)
                        best[flag] = min(best[flag], time.process_time() - c0)
                name = f'paper cycle body {body} {coupling} {method}'
                print(f'{name:44s} {best[False]:9.4f} {best[True]:9.4f} '
                      f'{100 * (best[True] / best[False] - 1):7.1f}%', flush=True)
    files = [ROOT / 'config/paper_cycle.yaml']
    on, off = load_scenario(files), load_scenario(files, overrides={'stability.outputs': False})
    steps = 500
    best = {True: float('inf'), False: float('inf')}
    for _ in range(repeat):
        for flag, sc in ((False, off), (True, on)):
            sim = CraneSimulator(sc.dynamics)
            c0 = time.process_time()
            for k in range(steps):
                sim.step(np.array([0.2 * min(1.0, k / 25.0), 0.0, 0.0, 0.0]))
                sim.outputs()
            best[flag] = min(best[flag], (time.process_time() - c0) / steps)
    print(f'{"stepper step + outputs (the node), per step":44s} {best[False] * 1e6:8.1f}u '
          f'{best[True] * 1e6:8.1f}u {100 * (best[True] / best[False] - 1):7.1f}%')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=5)
    parser.add_argument('--body', type=int, default=3, choices=(1, 2, 3))
    parser.add_argument('--part', choices=('paper', 'beyond', 'goal', 'stability', 'all'),
                        default='all')
    args = parser.parse_args()
    if args.part == 'stability':
        stability_rows(args.repeat)
        return 0
    if args.part == 'beyond':
        beyond(args.repeat)
        return 0
    if args.part == 'goal':
        goal_rows(args.repeat)
        return 0
    sc = load_scenario([ROOT / 'config/paper_cycle.yaml',
                        ROOT / f'config/loads/paper_body_{args.body}.yaml'])
    duration = sc.cycle.duration_s
    compiled = hasattr(kernels.rhs, 'py_func')
    print(f'numba: {"on" if compiled else "off (plain Python)"}; '
          f'paper cycle {duration:g} s, body {args.body}, outputs at '
          f'{sc.dynamics.rate_hz:g} Hz, best of {args.repeat}')
    print(f'{"model":22s} {"integrator":24s} {"wall s":>9s} {"RTF":>9s} {"hook err m":>10s} '
          f'{"steps":>7s}')
    rows = []
    for model, coupling in MODELS:
        base = dataclasses.replace(sc.dynamics, load=dataclasses.replace(
            sc.dynamics.load, model=model, coupling=coupling))
        reference = simulate(dataclasses.replace(base, rtol=1e-12, atol=1e-13), sc.cycle)
        cases = [(f'adaptive rtol {r:.0e}', dataclasses.replace(base, rtol=r, atol=r / 10),
                  'adaptive') for r in (1e-6, 1e-7, 1e-8, 1e-9)]
        cases += [(f'fixed RK4 {base.rate_hz:g} Hz x {n}',
                   dataclasses.replace(base, substeps=n), 'fixed_step') for n in (5, 10, 20)]
        label = f'{model}/{coupling}' if model is not Body.PARTICLE else 'particle'
        for name, params, method in cases:
            simulate(params, sc.cycle, method=method)  # compile outside the timing
            wall, run = best_of(args.repeat, lambda p=params, m=method: simulate(
                p, sc.cycle, method=m))
            err = float(np.linalg.norm(run.vector('hook') - reference.vector('hook'),
                                       axis=1).max())
            rows.append((label, name, wall, err))
            print(f'{label:22s} {name:24s} {wall:9.4f} {duration / wall:9.0f} {err:10.2e} '
                  f'{run.stats["steps"]:7.0f}', flush=True)
        if model is Body.RIGID_BODY and coupling is Coupling.FULL:
            full_ref = reference
            full_params = base
    rhs, hook_of = make_rhs(full_params, sc.cycle)
    y0 = initial_state(full_params)
    t_eval = full_ref.t
    for rtol in (1e-6, 1e-9):
        start = time.perf_counter()
        sol = solve_ivp(rhs, (0.0, duration), y0, method='DOP853', rtol=rtol, atol=rtol / 10,
                        t_eval=t_eval)
        wall = time.perf_counter() - start
        err = float(np.linalg.norm(hook_of(sol.y.T) - full_ref.vector('hook'), axis=1).max())
        rows.append(('naive rigid_body/full', f'solve_ivp DOP853 {rtol:.0e}', wall, err))
        print(f'{"naive rigid_body/full":22s} {f"solve_ivp DOP853 {rtol:.0e}":24s} {wall:9.4f} '
              f'{duration / wall:9.0f} {err:10.2e} {sol.t.size:7d}', flush=True)
    goal = [r for r in rows if r[0] == 'rigid_body/full' and r[3] <= 1e-6]
    naive = [r for r in rows if r[0].startswith('naive') and r[3] <= 1e-6]
    if goal:
        fastest = min(goal, key=lambda r: r[2])
        print(f'\nfull rigid body at <= 1e-6 m hook error: {fastest[1]}, {fastest[2]:.4f} s wall, '
              f'{duration / fastest[2]:.0f} x real time (goal: < 0.1 s, 500 x)')
        if naive:
            slow = min(naive, key=lambda r: r[2])
            print(f'naive baseline at <= 1e-6 m: {slow[1]}, {slow[2]:.2f} s: '
                  f'{slow[2] / fastest[2]:.0f} x slower')
    goal_rows(args.repeat)
    if args.part == 'all':
        beyond(args.repeat)
    return 0


if __name__ == '__main__':
    sys.exit(main())
