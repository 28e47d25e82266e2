"""The runs of a study, as a Dask worker (or a plain loop) executes them, and the warm-up.

A run gets its parameters as mappings (not files), so a worker on another machine needs only
crane_sim installed; it returns one row (a dict of plain values), never the trajectory.
"""
from __future__ import annotations

import ctypes
import logging
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

from crane_sim.errors import CraneSimError
from crane_sim.model.params import DutyCycle, DynamicsParams, NodeOptions
from crane_sim.model.system import Trajectory, simulate
from crane_sim.report import metrics as sway
from crane_sim.study.spec import OUTPUT_STATS, RunSpec

STATUS_OK = 'ok'
STATUS_FAILED = 'failed'


@dataclass(frozen=True)
class Settings:
    """What every run of a study shares: metric names, threshold (deg), duration (s), bags."""

    metrics: tuple[str, ...]
    threshold_deg: float
    duration_s: float | None
    bag_dir: str | None


def _number(value: Any) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def window_name(label: str) -> str:
    """'slew #1' -> 'slew_1', 'after cycle' -> 'after_cycle' (the metric names' window part)."""
    return label.replace(' #', '_').replace(' ', '_')


def compute_metrics(run: Trajectory, params: DynamicsParams,
                    settings: Settings) -> dict[str, float | None]:
    """The study's metrics of one trajectory; None where a metric does not exist for it."""
    out: dict[str, float | None] = dict.fromkeys(settings.metrics)
    wanted_windows = [m for m in settings.metrics
                      if m.partition('.')[0] not in OUTPUT_STATS]
    if wanted_windows:
        report = sway.sway_metrics(sway.signals_from_trajectory(run, params),
                                   threshold_deg=settings.threshold_deg)
        windows = {window_name(w.label): w for w in report.windows}
        for name in wanted_windows:
            if name == 'sway_period_s':
                out[name] = _number(report.sway_period_s)
                continue
            window, _, field = name.partition('.')
            if window in windows:
                out[name] = _number(getattr(windows[window], field))
    for name in settings.metrics:
        stat, _, column = name.partition('.')
        if stat in OUTPUT_STATS and len(run.t_ns):
            series = run[column]
            out[name] = _number(series.max() if stat == 'max' else
                                series.min() if stat == 'min' else series[-1])
    return out


def execute(spec: RunSpec, settings: Settings) -> dict[str, Any]:
    """Run one combination: the row of the results table (parameters, metrics, status, time).

    A model failure, or any error inside the run, is a row with status 'failed' and the
    reason; it never raises, so one bad combination cannot end a study.
    """
    start = time.perf_counter()
    row: dict[str, Any] = {'key': spec.key, 'run': spec.index, **spec.values}
    row.update(dict.fromkeys(settings.metrics))
    try:
        params = DynamicsParams.from_parameters(spec.dynamics)
        cycle = DutyCycle.from_parameters(spec.control)
        run = simulate(params, cycle, duration_s=settings.duration_s)
        if run.status != 0:
            row.update(status=STATUS_FAILED, reason=run.message)
        else:
            row.update(compute_metrics(run, params, settings))
            row.update(status=STATUS_OK, reason='')
        if settings.bag_dir is not None:
            _write_bag(Path(settings.bag_dir) / spec.key, params, run, spec)
    except CraneSimError as err:
        row.update(status=STATUS_FAILED, reason=str(err))
    except Exception as err:  # noqa: BLE001 (a run's bug is its row, not the study's end)
        row.update(status=STATUS_FAILED, reason=f'{type(err).__name__}: {err}')
    row['wall_s'] = time.perf_counter() - start
    return row


def execute_batch(specs: list[RunSpec], settings: Settings) -> list[dict[str, Any]]:
    """Run several combinations one after the other in one Dask task: their rows, in order.

    One task per run costs the client, the scheduler and the worker a few ms of bookkeeping;
    a batch pays it once. Each run is execute()d alone, so a failing run is its own row.
    """
    return [execute(spec, settings) for spec in specs]


def _write_bag(path: Path, params: DynamicsParams, run: Trajectory, spec: RunSpec) -> None:
    import shutil

    from crane_sim.runs.offline import write_trajectory_bag
    from crane_sim.runs.trajectory import parameters_custom_data
    if path.exists():
        shutil.rmtree(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_trajectory_bag(path, params, run, options=NodeOptions.from_parameters(spec.dynamics),
                         custom_data=parameters_custom_data(spec.dynamics))


def warm_up(spec: RunSpec, settings: Settings) -> float:
    """Compile (or load from numba's on-disk cache) the core by running two output steps.

    Returns:
        The wall time it took, s.
    """
    start = time.perf_counter()
    params = DynamicsParams.from_parameters(spec.dynamics)
    short = Settings(settings.metrics, settings.threshold_deg, 2.0 / params.rate_hz, None)
    execute(spec, short)
    return time.perf_counter() - start


M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
"""glibc's mallopt parameters (malloc.h)."""


def keep_freed_memory() -> bool:
    """Let malloc keep a run's freed arrays for the next run, where the process was started
    with MALLOC_TRIM_THRESHOLD_ set (Dask's nanny sets 65536 in every worker).

    Any such setting also fixes glibc's mmap threshold at 128 kB, so each of a run's large
    arrays is mapped afresh and page-faulted in: about 620 more page faults per run of the
    paper's cycle. This sets the thresholds a plain process reaches by itself (32 MiB, and
    twice that to trim). Returns True where it applied (glibc, the variable set).
    """
    if 'MALLOC_TRIM_THRESHOLD_' not in os.environ:
        return False
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return False
    return bool(mallopt(M_MMAP_THRESHOLD, 32 << 20)) and bool(mallopt(M_TRIM_THRESHOLD, 64 << 20))


class ClosingHeartbeat(logging.Filter):
    """Drops the error a Dask worker logs when it closes with a heartbeat in flight.

    Worker.close closes the worker's connections while a heartbeat may still wait on one, and
    the heartbeat then logs 'Failed to communicate with scheduler' with a traceback: noise of a
    stop that was asked for (Ctrl-C, the end of a study). The same error while the worker
    runs is kept.
    """

    def __init__(self, worker: Any) -> None:
        super().__init__()
        self.worker = worker

    def filter(self, record: logging.LogRecord) -> bool:
        """False (drop) for that error while the worker is closing."""
        from distributed.core import Status
        closing = self.worker.status in (Status.closing, Status.closing_gracefully,
                                         Status.closed)
        return not (closing and record.getMessage().startswith(
            'Failed to communicate with scheduler during heartbeat'))


class WarmUp(WorkerPlugin):
    """Runs warm_up once in every worker process, also in workers that join later.

    Registered by the study before its runs are submitted, so no run pays for compilation.
    """

    name = 'crane-sim-warm-up'

    def __init__(self, spec: RunSpec, settings: Settings) -> None:
        self.spec = spec
        self.settings = settings

    def setup(self, worker: Any) -> None:
        """Warm the worker's process up before it takes a run; keep freed memory; hush its
        closing heartbeat (for the worker's life: Worker.close tears plugins down before it
        closes connections)."""
        keep_freed_memory()
        log = logging.getLogger('distributed.worker')
        if not any(isinstance(f, ClosingHeartbeat) and f.worker is worker for f in log.filters):
            log.addFilter(ClosingHeartbeat(worker))
        warm_up(self.spec, self.settings)
