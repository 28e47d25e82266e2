"""Throughput of crane-sim sweep: the paper's cycle 200 times as a plain loop in one process and
as a study on 1 and 2 Dask workers (batched as crane-sim sweep batches them), and on 1 worker
with one run per task (the cost batching saves).

Goals: 2 workers at least 1.8 x the rate of 1; the study's overhead per run (Dask, the part file
of each run, the client's bookkeeping) at most 10 ms against the plain loop. The runs differ
only in the initial slew angle, which turns the whole crane and leaves the work alike.
Rates are taken from the first submission to the last row stored: the cluster's start and the
workers' warm-up are left out (and printed).

On a shared machine the other users' load moves every figure, so the measurements are
interleaved: each round runs every configuration once, one after the other, in an order that
rotates from round to round, and the figures are the medians over the rounds; the overhead is
taken within each round (a study against the plain loop of the same round). The load
average is printed beside each figure. The overhead is split into the study's own cost (its
wall time per run beyond the runs' own wall_s on the worker) and the run being slower in a
worker than in a plain process; the client's CPU per run (the client, the local scheduler
and the part files, all in this process) is what the study adds to the machine. Beside each
figure: the cores the other users' processes kept busy meanwhile (the machine's CPU time from
/proc/stat less this process's and its local workers'), a direct measure of the noise.

Then each part alone: a part file written synced and renamed only; Dask tasks of 1, 10 and 50
runs that run nothing (the scheduling, transfer and bookkeeping per run); and the same runs
in a worker and in this process in alternating blocks, wall and CPU time (whether a run is
slower in a worker, seen apart from the load that moves the rounds). The last line adds the
two parts that are robust to the load: the study's own wall per run, and the run slower in a
worker.

    python benchmarks/bench_sweep.py [--runs 200] [--rounds 3]
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import yaml

from crane_sim.study import store
from crane_sim.study.run import Settings, WarmUp, execute, warm_up
from crane_sim.study.spec import RunSpec, Study, load_study
from crane_sim.study.sweep import Batching, dask_client, run_study, settings_of

CONFIG = Path(__file__).resolve().parents[1] / 'config'


def load() -> float:
    return os.getloadavg()[0]


def machine_cpu_s() -> float:
    """CPU time every process of the machine has used since boot (s; /proc/stat)."""
    with open('/proc/stat') as stream:
        ticks = [int(v) for v in stream.readline().split()[1:]]
    return (sum(ticks) - ticks[3] - ticks[4]) / os.sysconf('SC_CLK_TCK')   # minus idle, iowait


def own_cpu_s() -> float:
    """CPU time of this process and of its children that ended (the local workers), s."""
    return sum(u.ru_utime + u.ru_stime for u in (resource.getrusage(resource.RUSAGE_SELF),
                                                  resource.getrusage(resource.RUSAGE_CHILDREN)))


@dataclass
class Figure:
    """One configuration measured once: ms per run, the run itself on its worker (ms), the
    client's CPU per run (ms), the 1-minute load average at the end, and the cores the other
    users' processes kept busy meanwhile (mean over the measurement, cluster start included)."""

    ms_per_run: float
    run_ms: float
    client_cpu_ms: float
    load: float
    others: float = 0.0


def plain_loop(study: Study, folder: Path) -> Figure:
    settings = settings_of(study, folder)
    walls = []
    start = time.perf_counter()
    for spec in study.runs:
        walls.append(execute(spec, settings)['wall_s'])
    took = time.perf_counter() - start
    n = len(study.runs)
    return Figure(1e3 * took / n, 1e3 * statistics.fmean(walls), 0.0, load())


def dask(study: Study, folder: Path, workers: int, batching: Batching) -> Figure:
    result = run_study(study, folder, workers=workers, progress=False, batching=batching)
    n = len(study.runs)
    assert len(result.rows) == n and all(r['status'] == 'ok' for r in result.rows)
    inside = statistics.fmean(r['wall_s'] for r in result.rows)
    return Figure(1e3 * result.runs_s / n, 1e3 * inside, 1e3 * result.client_cpu_s / n, load())


def empty_batch(specs: list[RunSpec], settings: Settings) -> list[dict[str, object]]:
    """A task shaped like a batch of runs (the same specs in, rows alike out) that runs nothing."""
    return [{'key': s.key, 'run': s.index, **s.values, **dict.fromkeys(settings.metrics, 1.0),
             'status': 'ok', 'reason': '', 'wall_s': 0.0} for s in specs]


def timed_runs(specs: list[RunSpec], settings: Settings) -> list[tuple[float, float, int]]:
    """Run each spec; its wall time and its thread's CPU time, s, and the process's page
    faults meanwhile."""
    out = []
    for spec in specs:
        faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        wall, cpu = time.perf_counter(), time.thread_time()
        execute(spec, settings)
        out.append((time.perf_counter() - wall, time.thread_time() - cpu,
                    resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults))
    return out


def components(study: Study, folder: Path, rounds: int) -> float:
    """Where a study's time goes beyond its runs, each part measured alone.

    Returns:
        How much longer the run takes in a worker than here (median wall, interleaved), ms.
    """
    from distributed import as_completed
    settings = settings_of(study, folder)
    specs = list(study.runs)
    n = len(specs)
    print('\nwhere the time goes (each part alone):')
    row = empty_batch(specs[:1], settings)[0]
    for sync in (True, False):
        took = []
        for spec in specs:
            start = time.perf_counter()
            store._atomic_write(folder / f'parts_{sync}' / f'{spec.key}.json',
                                lambda tmp: Path(tmp).write_text(json.dumps(row)), sync=sync)
            took.append(time.perf_counter() - start)
        print(f'  part file, {"synced (fsync)" if sync else "renamed only  "}: median '
              f'{1e3 * statistics.median(took):.2f} ms, mean {1e3 * statistics.fmean(took):.2f}'
              f' ms (load {load():.1f})')
    with dask_client(None, 1) as client:
        client.submit(empty_batch, specs[:1], settings, pure=False).result()
        for size in (1, 10, 50):
            batches = [specs[i:i + size] for i in range(0, n, size)]
            start, cpu = time.perf_counter(), time.process_time()
            futures = [client.submit(empty_batch, b, settings, pure=False) for b in batches]
            for future in as_completed(futures):
                future.result()
            took, cpu = time.perf_counter() - start, time.process_time() - cpu
            print(f'  Dask, 1 worker, tasks of {size:2d} empty runs: {1e3 * took / n:.2f} ms/run '
                  f'wall, client + scheduler CPU {1e3 * cpu / n:.2f} ms/run (load {load():.1f})')
        # The same runs in the worker and here, in alternating blocks, so both see the same
        # load; the thread's CPU time is the run's own work, whatever else shares the core.
        block = max(1, n // (2 * rounds))
        here: list[tuple[float, float, int]] = []
        there: list[tuple[float, float, int]] = []
        client.register_plugin(WarmUp(specs[0], settings))   # the worker as a study has it
        timed_runs(specs[:1], settings)
        for r in range(2 * rounds):
            part = specs[r * block:(r + 1) * block]
            for where in (('here', 'there') if r % 2 else ('there', 'here')):
                if where == 'here':
                    here.extend(timed_runs(part, settings))
                else:
                    there.extend(client.submit(timed_runs, part, settings, pure=False).result())
        for label, got in (('in a worker    ', there), ('in this process', here)):
            wall = statistics.median(w for w, _, _ in got)
            print(f'  the run {label}: median wall {1e3 * wall:.2f} ms, CPU '
                  f'{1e3 * statistics.median(c for _, c, _ in got):.2f} ms, '
                  f'{statistics.median(f for _, _, f in got):.0f} page faults ({len(got)} runs '
                  f'in blocks of {block}, alternating; load {load():.1f})')
    return 1e3 * (statistics.median(w for w, _, _ in there)
                  - statistics.median(w for w, _, _ in here))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=200)
    parser.add_argument('--rounds', type=int, default=3)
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
    print(f"{n} runs of the paper's 50 s cycle (rigid body, one_way, adaptive rtol 1e-9), "
          f'{args.rounds} rounds; {os.cpu_count()} cores; load average (1/5/15 min) '
          + '/'.join(f'{v:.1f}' for v in os.getloadavg()) + ' at the start')
    warm = warm_up(study.runs[0], settings_of(study, folder))
    print(f'warm-up in this process {warm:.2f} s')

    configs: dict[str, Callable[[Path], Figure]] = {
        'plain loop': lambda out: plain_loop(study, out),
        'Dask, 1 worker': lambda out: dask(study, out, 1, Batching()),
        'Dask, 1 worker, 1 run/task': lambda out: dask(study, out, 1, Batching(runs=1)),
        'Dask, 2 workers': lambda out: dask(study, out, 2, Batching()),
    }
    names = list(configs)
    figures: dict[str, list[Figure]] = {name: [] for name in names}
    for r in range(args.rounds):
        order = names[r % len(names):] + names[:r % len(names)]
        for name in order:
            started, machine, own = time.perf_counter(), machine_cpu_s(), own_cpu_s()
            fig = configs[name](folder / f'{r}_{names.index(name)}')
            took = time.perf_counter() - started
            fig.others = (machine_cpu_s() - machine - own_cpu_s() + own) / took
            figures[name].append(fig)
            outside = took - n * fig.ms_per_run / 1e3
            print(f'round {r + 1} {name:27s} {fig.ms_per_run:7.2f} ms/run '
                  f'{1e3 / fig.ms_per_run:6.2f} runs/s  run itself {fig.run_ms:6.2f} ms  '
                  f'client CPU {fig.client_cpu_ms:5.2f} ms/run  (start, warm-up, table '
                  f'{outside:4.1f} s; load {fig.load:.1f}, others on {fig.others:.2f} cores)',
                  flush=True)

    def med(name: str, value: Callable[[Figure], float]) -> float:
        return statistics.median(value(f) for f in figures[name])

    def per_round(a: str, b: str, value: Callable[[Figure, Figure], float]) -> str:
        each = [value(x, y) for x, y in zip(figures[a], figures[b])]
        others = [max(x.others, y.others) for x, y in zip(figures[a], figures[b])]
        return (f'{statistics.median(each):+.2f} (rounds: '
                + ', '.join(f'{v:+.2f} with others on {o:.2f} cores'
                            for v, o in zip(each, others)) + ')')

    print('\nmedians over the rounds:')
    for name in names:
        print(f'  {name:27s} {med(name, lambda f: f.ms_per_run):7.2f} ms/run  '
              f'{1e3 / med(name, lambda f: f.ms_per_run):6.2f} runs/s  run itself '
              f'{med(name, lambda f: f.run_ms):6.2f} ms  client CPU '
              f'{med(name, lambda f: f.client_cpu_ms):5.2f} ms/run')
    for name in ('Dask, 1 worker', 'Dask, 1 worker, 1 run/task'):
        print(f'{name}: overhead per run against the plain loop, ms (goal <= 10): '
              + per_round(name, 'plain loop', lambda d, p: d.ms_per_run - p.ms_per_run))
        print("  of it the study's own (wall per run beyond the run on its worker): "
              + per_round(name, name, lambda d, _: d.ms_per_run - d.run_ms))
        print('  of it the run slower on its worker than in the plain loop: '
              + per_round(name, 'plain loop', lambda d, p: d.run_ms - p.run_ms))
        print(f'  client + scheduler CPU per run: {med(name, lambda f: f.client_cpu_ms):.2f} ms')
    print('2 workers / 1 worker, rate (goal >= 1.8): '
          + per_round('Dask, 1 worker', 'Dask, 2 workers',
                      lambda one, two: one.ms_per_run / two.ms_per_run).replace('+', ''))
    slower = components(study, folder / 'components', args.rounds)
    own = med('Dask, 1 worker', lambda f: f.ms_per_run - f.run_ms)
    print(f'overhead per run, 1 worker, from its two parts measured against noise: the '
          f"study's own {own:+.2f} ms + the run slower in a worker {slower:+.2f} ms = "
          f'{own + slower:+.2f} ms (goal <= 10 ms)')
    print(f'load average at the end {load():.1f}')


if __name__ == '__main__':
    main()
