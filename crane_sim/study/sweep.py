"""Run a study on Dask: a local cluster sized to the machine, or a scheduler at an address.

Without an address the study starts a LocalCluster of worker processes (one thread each, as
many as the machine has cores, or --workers), everything listening on 127.0.0.1 only and on
free ports, the dashboard off.
Each worker warms the core up once (crane_sim.study.run.WarmUp) before it takes a run. Runs
go to the workers in batches (Batching: about half a second of runs per Dask task), a few
batches per worker thread at a time; each row of a returned batch is stored at once
(crane_sim.study.store), so Ctrl-C or a killed client loses at most the batches in flight, and
a worker that dies has its batches rescheduled on the others by the Dask scheduler.
"""
from __future__ import annotations

import logging
import os
import shutil
import signal
import statistics
import sys
import threading
import time
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crane_sim.errors import CraneSimError
from crane_sim.study import store
from crane_sim.study.run import STATUS_FAILED, STATUS_OK, Settings, WarmUp, execute_batch
from crane_sim.study.spec import RunSpec, Study

QUIET = {
    # The sampling profiler feeds only the dashboard, which is off: it would take the GIL
    # every 10 ms from each worker's runs.
    'distributed.worker.profile.enabled': False,
    # Dask's housekeeping at its defaults (the blocked-loop check every 20 ms, the system
    # monitor every 0.5 s, the memory monitor every 0.1 s) costs an idle local cluster 47 ms
    # of CPU a second in the client's process (scheduler, nannies) and 25 ms in each worker,
    # taken from the runs; at these intervals 9 and 5 ms.
    'distributed.admin.tick.interval': '1s',
    'distributed.admin.system-monitor.interval': '2s',
    'distributed.worker.memory.monitor-interval': '500ms',
}
"""Dask settings of a local cluster (its scheduler, nannies and workers)."""

IN_FLIGHT = 2
"""Batches out per worker thread: the one it runs and the next, queued on it."""


class StudyError(CraneSimError):
    """A study cannot go on: its scheduler is gone or the output folder is unusable."""


@dataclass(frozen=True)
class Batching:
    """How many runs go into one Dask task.

    A task costs the client, the scheduler and its worker a few ms of bookkeeping whatever it
    holds, so short runs go in batches: sized from the runs' wall time on their workers so far
    (median of the last 256) to take about target_s each, at most max_runs, and at most an
    equal share per worker thread of the runs not yet submitted, so the workers finish
    together. The first batches, before any run has ended, hold one run. runs: a fixed size
    instead (1: one task per run).
    """

    target_s: float = 0.5
    max_runs: int = 64
    runs: int | None = None

    def size(self, run_s: float | None, remaining: int, threads: int) -> int:
        """Runs in the next batch.

        Args:
            run_s: a run's wall time on its worker (median so far), s; None before any ended.
            remaining: runs not submitted yet (>= 1).
            threads: the cluster's worker threads.
        """
        if self.runs is not None:
            return max(1, min(self.runs, remaining))
        if run_s is None:
            return 1
        by_time = int(self.target_s / max(run_s, 1e-6))
        share = -(-remaining // max(threads, 1))
        return max(1, min(by_time, self.max_runs, share))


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
    import dask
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
    # Worker processes inherit an ignored SIGINT: Ctrl-C reaches the client alone, which
    # stores what finished and closes the cluster (instead of a traceback per worker).
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        with dask.config.set(QUIET):   # the scheduler and nannies, in this process
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   host='127.0.0.1', dashboard_address='127.0.0.1:0',
                                   silence_logs=logging.ERROR, config=QUIET,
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
              workers: int | None = None, progress: bool = True,
              batching: Batching | None = None) -> StudyResult:
    """Run every combination not stored yet, then write the table, figures and summary data.

    Args:
        study: the checked study.
        output: the results folder (created; runs stored in it before are reused).
        scheduler: a Dask scheduler address (tcp://host:port); None: a LocalCluster.
        workers: LocalCluster size; default the machine's cores.
        progress: show a progress bar with rate and ETA on stderr.
        batching: how many runs go in one Dask task; default Batching().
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
                                    progress, batching or Batching(), clock)
        except KeyboardInterrupt:
            interrupted = True
    result = finish(study, output, ran=clock.stored, skipped=len(study.runs) - len(todo),
                    wall_s=time.perf_counter() - start, workers=n_workers,
                    interrupted=interrupted)
    result.runs_s = clock.last_s - clock.first_s
    result.client_cpu_s = clock.cpu_s
    return result


def _failed(spec: RunSpec, settings: Settings, err: BaseException) -> dict[str, Any]:
    """The row of a run whose task raised (KilledWorker: the run killed its workers)."""
    return {'key': spec.key, 'run': spec.index, **spec.values, **dict.fromkeys(settings.metrics),
            'status': STATUS_FAILED, 'reason': f'{type(err).__name__}: {err}', 'wall_s': None}


def _task_key(batch: list[RunSpec]) -> str:
    if len(batch) == 1:
        return f'crane-sim-run-{batch[0].key}'
    return f'crane-sim-runs-{batch[0].key}-{len(batch)}'


def _threads(client: Any) -> int:
    return max(1, sum(client.nthreads().values()))


def _submit_all(study: Study, todo: list[RunSpec], settings: Settings, output: Path,
                scheduler: str | None, workers: int | None, progress: bool, batching: Batching,
                clock: Clock) -> int:
    """Submit the runs in batches and store each row as its batch comes back.

    IN_FLIGHT batches per worker thread are out at any time (one running, the next queued on
    its worker), so the workers never wait for the client; the rest are sized and submitted as
    batches return. A batch whose task raised (its worker died more than the scheduler's
    allowed-failures times) goes again one run per task, so only the run that kills workers is
    a failed row.
    """
    from distributed import as_completed
    from distributed.client import FutureCancelledError
    from tqdm import tqdm
    with dask_client(scheduler, workers) as client:
        client.register_plugin(WarmUp(todo[0], settings))
        n_workers = len(client.scheduler_info(n_workers=-1)['workers'])
        threads, counted_s = _threads(client), time.perf_counter()
        clock.first_s = clock.last_s = time.perf_counter()
        cpu = time.process_time()
        pending, singles = deque(todo), deque[RunSpec]()
        walls: deque[float] = deque(maxlen=256)
        in_flight: dict[Any, list[RunSpec]] = {}
        done = as_completed()

        def refill() -> None:
            while (pending or singles) and len(in_flight) < IN_FLIGHT * threads:
                if singles:
                    batch = [singles.popleft()]
                else:
                    size = batching.size(statistics.median(walls) if walls else None,
                                         len(pending), threads)
                    batch = [pending.popleft() for _ in range(size)]
                future = client.submit(execute_batch, batch, settings, key=_task_key(batch),
                                       pure=False)
                in_flight[future] = batch
                done.add(future)

        refill()
        bar = tqdm(total=len(study.runs), initial=len(study.runs) - len(todo), unit='run',
                   desc=study.name, file=sys.stderr, disable=not progress, smoothing=0.1)
        with bar:
            for future in done:
                batch = in_flight.pop(future)
                try:
                    rows = future.result()
                except FutureCancelledError as err:
                    raise StudyError(
                        f'the scheduler lost run {batch[0].index} ({err}); finished runs are '
                        'stored: run the same command to resume') from err
                except Exception as err:  # noqa: BLE001 (KilledWorker: a run kills workers)
                    if len(batch) > 1:
                        singles.extend(batch)
                        rows = []
                    else:
                        rows = [_failed(batch[0], settings, err)]
                for row in rows:
                    store.write_part(output, row)
                    if row['wall_s'] is not None:
                        walls.append(row['wall_s'])
                clock.last_s = time.perf_counter()
                clock.cpu_s = time.process_time() - cpu
                clock.stored += len(rows)
                bar.update(len(rows))
                if clock.last_s - counted_s > 1.0:   # workers may join or leave
                    threads, counted_s = _threads(client), clock.last_s
                refill()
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
