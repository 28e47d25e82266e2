"""Throughput of crane-sim sweep: the paper's cycle 200 times on 1 and 2 Dask workers and as a
plain loop in one process.

Goals: 2 workers at least 1.8 x the rate of 1; the study's overhead per run (Dask, the part file
of each run, the client's bookkeeping) at most 10 ms against the plain loop. The 200 runs
differ only in the initial slew angle, which turns the whole crane and leaves the work alike.
Rates are taken from the first submission to the last row stored: the cluster's start and the
workers' warm-up are left out (and printed). The plain loop runs before and after the Dask
studies and their mean is the reference. The machine's load average is printed beside each
figure: on a shared machine the ratios move with it.

    python benchmarks/bench_sweep.py [--runs 200]
"""
from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import yaml

from crane_sim.study.run import execute, warm_up
from crane_sim.study.spec import load_study
from crane_sim.study.sweep import run_study, settings_of

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def load() -> str:
    return '/'.join(f'{v:.1f}' for v in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--runs', type=int, default=200)
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix='bench_sweep_'))
    path = folder / 'bench.yaml'
    path.write_text(yaml.safe_dump({
        'name': 'bench', 'params': [str(CONFIG / 'paper_cycle.yaml')],
        'vary': {'crane.initial_slew_rad': {'range': [0.0, 0.2], 'count': args.runs}},
        'metrics': ['after_cycle.residual_rope_angle_deg', 'winch_1.peak_rope_angle_deg',
                    'max.tension', 'final.rope_angle']}))
    study = load_study(path)
    n = len(study.runs)
    print(f"{n} runs of the paper's 50 s cycle (rigid body, one_way, adaptive rtol 1e-9); "
          f'{os.cpu_count()} cores; load average (1/5/15 min) {load()} at the start')

    settings = settings_of(study, folder / 'loop')
    warm = warm_up(study.runs[0], settings)

    def plain_loop(label: str) -> float:
        start = time.perf_counter()
        for spec in study.runs:
            execute(spec, settings)
        took = time.perf_counter() - start
        print(f'plain loop {label}, 1 process: {took:7.2f} s  {n / took:6.2f} runs/s  '
              f'{1e3 * took / n:7.2f} ms/run  (load {load()})')
        return took

    loops = [plain_loop('before')]
    rates: dict[int, float] = {}
    per_run: dict[int, float] = {}
    for workers in (1, 2):
        started = time.perf_counter()
        result = run_study(study, folder / f'dask_{workers}', workers=workers, progress=False)
        assert len(result.rows) == n and all(r['status'] == 'ok' for r in result.rows)
        rates[workers] = n / result.runs_s
        per_run[workers] = result.runs_s / n
        inside = statistics.fmean(r['wall_s'] for r in result.rows)
        print(f'Dask, {workers} worker{"s" if workers > 1 else " "}:          '
              f'{result.runs_s:7.2f} s  {rates[workers]:6.2f} runs/s  '
              f'{1e3 * per_run[workers]:7.2f} ms/run  (the run itself {1e3 * inside:.2f} ms on '
              f'its worker; client + scheduler CPU {1e3 * result.client_cpu_s / n:.2f} ms/run; '
              f'cluster start, '
              f'warm-up and table {time.perf_counter() - started - result.runs_s:.1f} s; '
              f'load {load()})')
    loops.append(plain_loop('after '))
    loop = statistics.fmean(loops) / n
    print(f'overhead per run, 1 worker against the plain loop (mean of before and after): '
          f'{1e3 * (per_run[1] - loop):+.2f} ms (goal <= 10 ms); warm-up in this process '
          f'{warm:.2f} s')
    print(f'2 workers / 1 worker: {rates[2] / rates[1]:.2f} x (goal >= 1.8 x); '
          f'load {load()} at the end')

if __name__ == '__main__':
    main()
