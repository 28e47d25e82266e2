"""Run a study on Dask: a local cluster sized to the machine, or a scheduler at an address.

Without an address the study starts a LocalCluster of worker processes (one thread each, as
many as the machine has cores, or --workers), everything listening on 127.0.0.1 only and on
free ports, the dashboard off.
Each worker warms the core up once (crane_sim.study.run.WarmUp) before it takes a run. Runs
are submitted with their key as the task key; each finished row is stored at once
(crane_sim.study.store), so Ctrl-C or a killed client loses nothing, and a worker that dies has
its runs rescheduled on the others by the Dask scheduler.
"""
from __future__ import annotations

import logging
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crane_sim.errors import CraneSimError
from crane_sim.study import store
from crane_sim.study.run import STATUS_FAILED, STATUS_OK, Settings, WarmUp, execute
from crane_sim.study.spec import Study


class StudyError(CraneSimError):
    """A study cannot go on: its scheduler is gone or the output folder is unusable."""


@dataclass
class Clock:
    """The runs' phase: first submission and last row stored (s, perf_counter), rows stored,
    and the CPU time of this process (client, and a local cluster's scheduler) meanwhile."""

    first_s: float = 0.0
    last_s: float = 0.0
    stored: int = 0
    cpu_s: float = 0.0


@dataclass
class StudyResult:
    """What a study did: rows in run order, how many ran (stored) now and were stored before,
    files written, wall time (s)."""

    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    table: Path
    csv: Path
    figures: list[Path]
    wall_s: float
    workers: int
    interrupted: bool = False
    runs_s: float = 0.0
    """From the first submission to the last row stored (cluster start and warm-up left out)."""
    client_cpu_s: float = 0.0
    """CPU time of this process over runs_s (the client, and a local cluster's scheduler)."""


@contextmanager
def dask_client(scheduler: str | None, workers: int | None) -> Iterator[Any]:
    """A distributed Client: on the scheduler at this address, or on a loopback LocalCluster."""
    from distributed import Client, LocalCluster
    if scheduler:
        try:
            client = Client(scheduler, timeout='30s')
        except (OSError, TimeoutError) as err:
            raise StudyError(f'--scheduler {scheduler}: cannot connect: {err}') from err
        with client:
            yield client
        return
    n = workers or os.cpu_count() or 1
    # The sampling profiler feeds only the dashboard, which is off: it would take the GIL
    # every 10 ms from each worker's runs.
    quiet = {'distributed.worker.profile.enabled': False}
    # Worker processes inherit an ignored SIGINT: Ctrl-C reaches the client alone, which
    # stores what finished and closes the cluster (instead of a traceback per worker).
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               host='127.0.0.1', dashboard_address='127.0.0.1:0',
                               silence_logs=logging.ERROR, config=quiet,
                               scheduler_kwargs={'dashboard': False})
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
    with cluster, Client(cluster) as client:
        yield client


def settings_of(study: Study, output: Path) -> Settings:
    """The settings every run of the study shares."""
    bags = str((output / 'bags').resolve()) if study.keep_bags else None
    return Settings(study.metrics, study.threshold_deg, study.duration_s, bags)


def _complete(row: dict[str, Any] | None, study: Study) -> bool:
    return row is not None and all(m in row for m in study.metrics)


def run_study(study: Study, output: Path, *, scheduler: str | None = None,
              workers: int | None = None, progress: bool = True) -> StudyResult:
    """Run every combination not stored yet, then write the table, figures and summary data.

    Args:
        study: the checked study.
        output: the results folder (created; runs stored in it before are reused).
        scheduler: a Dask scheduler address (tcp://host:port); None: a LocalCluster.
        workers: LocalCluster size; default the machine's cores.
        progress: show a progress bar with rate and ETA on stderr.
    Raises:
        StudyError: the scheduler cannot be reached or is lost mid-study (what finished is
            stored: the same command resumes).
    """
    start = time.perf_counter()
    output.mkdir(parents=True, exist_ok=True)
    copy = output / 'study.yaml'
    if not (copy.exists() and copy.samefile(study.path)):
        shutil.copyfile(study.path, copy)
    stored = store.read_parts(output)
    todo = [r for r in study.runs if not _complete(stored.get(r.key), study)]
    settings = settings_of(study, output)
    interrupted, n_workers, clock = False, 0, Clock()
    if todo:
        try:
            n_workers = _submit_all(study, todo, settings, output, scheduler, workers,
                                    progress, clock)
        except KeyboardInterrupt:
            interrupted = True
    result = finish(study, output, ran=clock.stored, skipped=len(study.runs) - len(todo),
                    wall_s=time.perf_counter() - start, workers=n_workers,
                    interrupted=interrupted)
    result.runs_s = clock.last_s - clock.first_s
    result.client_cpu_s = clock.cpu_s
    return result


def _submit_all(study: Study, todo: list[Any], settings: Settings, output: Path,
                scheduler: str | None, workers: int | None, progress: bool,
                clock: Clock) -> int:
    """Submit the runs and store each row as it comes; clock keeps the time it took."""
    from distributed import as_completed
    from distributed.client import FutureCancelledError
    from tqdm import tqdm
    with dask_client(scheduler, workers) as client:
        client.register_plugin(WarmUp(todo[0], settings))
        n_workers = len(client.scheduler_info(n_workers=-1)['workers'])
        clock.first_s = clock.last_s = time.perf_counter()
        cpu = time.process_time()
        futures = {client.submit(execute, spec, settings, key=f'crane-sim-run-{spec.key}',
                                 pure=False): spec for spec in todo}
        bar = tqdm(total=len(study.runs), initial=len(study.runs) - len(todo), unit='run',
                   desc=study.name, file=sys.stderr, disable=not progress, smoothing=0.1)
        with bar:
            for future in as_completed(futures):
                spec = futures[future]
                try:
                    row = future.result()
                except FutureCancelledError as err:
                    raise StudyError(
                        f'the scheduler lost run {spec.index} ({err}); finished runs are '
                        'stored: run the same command to resume') from err
                except Exception as err:  # noqa: BLE001 (KilledWorker: the run kills workers)
                    row = {'key': spec.key, 'run': spec.index, **spec.values,
                           **dict.fromkeys(settings.metrics), 'status': STATUS_FAILED,
                           'reason': f'{type(err).__name__}: {err}', 'wall_s': None}
                store.write_part(output, row)
                clock.last_s = time.perf_counter()
                clock.cpu_s = time.process_time() - cpu
                clock.stored += 1
                bar.update(1)
    return n_workers


def finish(study: Study, output: Path, *, ran: int, skipped: int, wall_s: float, workers: int,
           interrupted: bool = False) -> StudyResult:
    """Build the table of every stored run of the study (in run order) and its figures."""
    stored = store.read_parts(output)
    rows = [stored[r.key] | {'run': r.index, **r.values} for r in study.runs if r.key in stored]
    names = [p.name for p in study.parameters]
    table, csv = store.write_table(output, store.build_table(rows, names, list(study.metrics)))
    figures: list[Path] = []
    if rows and not interrupted:
        from crane_sim.study.figures import study_figures
        figures = study_figures(study, rows, output / 'figures')
    return StudyResult(rows, ran, skipped, table, csv, figures, wall_s, workers, interrupted)


def _fmt(value: Any) -> str:
    return f'{value:.6g}' if isinstance(value, float) else repr(value)


def summary(study: Study, result: StudyResult) -> str:
    """The lines printed at the end of a study."""
    ok = [r for r in result.rows if r['status'] == STATUS_OK]
    failed = [r for r in result.rows if r['status'] != STATUS_OK]
    total = len(study.runs)
    rate = result.ran / result.runs_s if result.runs_s > 0 else 0.0
    state = 'interrupted' if result.interrupted else 'done'
    lines = [f'study {study.name}: {state}: {len(result.rows)} of {total} runs stored '
             f'({len(ok)} ok, {len(failed)} failed); {result.skipped} stored before, '
             f'{result.ran} run now; {result.wall_s:.1f} s wall, of which '
             f'{result.runs_s:.1f} s running ({rate:.1f} runs/s'
             + (f' on {result.workers} workers' if result.workers else '') + ')'
             + (f'; {study.dropped} combinations dropped by the constraints'
                if study.dropped else '')]
    for metric in study.metrics:
        found = [r for r in ok if r.get(metric) is not None]
        if not found:
            lines.append(f'  {metric}: no value')
            continue
        low = min(found, key=lambda r: r[metric])
        high = max(found, key=lambda r: r[metric])
        where = [', '.join(f'{p.name} = {_fmt(r[p.name])}' for p in study.parameters)
                 for r in (low, high)]
        lines.append(f'  {metric}: min {low[metric]:.6g} at {where[0]}; '
                     f'max {high[metric]:.6g} at {where[1]}')
    for row in failed[:10]:
        values = ', '.join(f'{p.name} = {_fmt(row[p.name])}' for p in study.parameters)
        lines.append(f'  failed run {row["run"]} ({values}): {row["reason"]}')
    if len(failed) > 10:
        lines.append(f'  ... {len(failed) - 10} more failed runs: see the table')
    lines.append(f'table: {result.table}')
    lines.append(f'csv: {result.csv}')
    lines.extend(f'figure: {path}' for path in result.figures)
    if result.interrupted:
        lines.append('interrupted: run the same command to resume (stored runs are skipped)')
    return '\n'.join(lines)
