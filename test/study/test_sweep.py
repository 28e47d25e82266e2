"""crane-sim sweep against real Dask: the local default, a hand-started scheduler with two
workers, a worker killed mid-study, a study interrupted (Ctrl-C, then SIGKILL) and resumed,
failing runs.

Everything listens on 127.0.0.1 only, ports are picked by the scheduler (--port 0, its address
read from --scheduler-file), no dashboard. Every process a test starts is stopped by it; waits
are on conditions with deadlines. Studies are small and short (a 2 s slew, a few seconds to
simulate), so the file stays well under two minutes on a loaded 2-core machine.
"""
from __future__ import annotations

import json
import logging
import math
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pyarrow.csv as pa_csv
import pyarrow.parquet as pq
import pytest
import yaml
from conftest import CONFIG

from crane_sim.cli import main
from crane_sim.launcher import stop_process
from crane_sim.study.run import ClosingHeartbeat, execute
from crane_sim.study.spec import load_study
from crane_sim.study.store import PARTS
from crane_sim.study.sweep import Batching, settings_of

SHORT_CYCLE = {'/**/control_profiles': {'ros__parameters': {
    'cycle_duration_s': 4.0,
    'slew': {'start_s': [0.0], 'stop_s': [2.0], 'peak_velocity': [0.2]},
    **{a: {'start_s': [], 'stop_s': [], 'peak_velocity': []}
       for a in ('luff_cylinder', 'telescope', 'winch')}}}}
# Bryant angles with a tight singularity guard: a rigid body fails within a second of swinging
# (a model failure, status failed); a particle has no orientation and runs.
FRAGILE = {'/**/crane_dynamics': {'ros__parameters': {
    'initial_load': {'eta_m': 0.1},
    'load': {'orientation': 'bryant', 'min_cos_theta': 0.999}}}}
DEADLINE_S = 90.0


def wait_for(condition: Callable[[], Any], what: str, deadline_s: float = DEADLINE_S) -> Any:
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        value = condition()
        if value:
            return value
        time.sleep(0.01)
    raise AssertionError(f'no {what} within {deadline_s} s')


def write_study(folder: Path, name: str, vary: dict[str, Any], **extra: Any) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / 'short.yaml').write_text(yaml.safe_dump(SHORT_CYCLE))
    (folder / 'fragile.yaml').write_text(yaml.safe_dump(FRAGILE))
    doc = {'name': name, 'params': [str(CONFIG / 'paper_cycle.yaml'), 'short.yaml',
                                    'fragile.yaml'],
           'vary': vary, 'metrics': ['sway_period_s', 'slew_1.peak_rope_angle_deg',
                                     'max.tension', 'final.rope_angle'], **extra}
    path = folder / f'{name}.yaml'
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def rows(output: Path) -> list[dict[str, Any]]:
    """The table's rows without the wall time (the one column two runs need not share)."""
    table = pq.read_table(output / 'results.parquet').to_pylist()
    return [{k: v for k, v in r.items() if k != 'wall_s'} for r in table]


def reference(study_path: Path, output: Path) -> list[dict[str, Any]]:
    """The same runs as a plain loop in this process (crane_sim.study.run.execute)."""
    study = load_study(study_path)
    settings = settings_of(study, output)
    out = []
    for spec in study.runs:
        row = execute(spec, settings)
        del row['wall_s']
        out.append(row)
    return out


def sweep_cli(study: Path, output: Path, *extra: str,
              new_session: bool = False) -> subprocess.Popen[str]:
    # SIGINT as a terminal's Ctrl-C delivers it, even where this test's own is ignored.
    return subprocess.Popen(
        [sys.executable, '-m', 'crane_sim.cli', 'sweep', str(study), '--output', str(output),
         '--no-progress', *extra], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env=os.environ | {'PYTHONUNBUFFERED': '1'}, start_new_session=new_session,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def parts(output: Path) -> int:
    folder = output / PARTS
    return len(list(folder.glob('*.json'))) if folder.is_dir() else 0


@contextmanager
def dask_cluster(folder: Path, n_workers: int, worker_args: tuple[str, ...] = ('--no-nanny',),
                 scheduler_env: dict[str, str] | None = None,
                 ) -> Iterator[tuple[str, list[subprocess.Popen]]]:
    """`dask scheduler` and n `dask worker` processes on loopback; all stopped at the end."""
    from distributed import Client
    folder.mkdir(parents=True, exist_ok=True)
    info = folder / 'scheduler.json'
    log = open(folder / 'dask.log', 'w')
    started: list[subprocess.Popen] = []
    try:
        started.append(subprocess.Popen(
            [sys.executable, '-m', 'dask', 'scheduler', '--host', '127.0.0.1', '--port', '0',
             '--no-dashboard', '--scheduler-file', str(info)], stdout=log, stderr=log,
            env=os.environ | (scheduler_env or {})))
        address = wait_for(lambda: info.exists() and json.loads(info.read_text() or '{}')
                           .get('address'), 'scheduler file')
        workers = [subprocess.Popen(
            [sys.executable, '-m', 'dask', 'worker', address, '--host', '127.0.0.1',
             '--no-dashboard', *worker_args, '--nthreads', '1', '--name', f'worker-{i}'],
            stdout=log, stderr=log) for i in range(n_workers)]
        started.extend(workers)
        with Client(address, timeout='30s') as client:
            client.wait_for_workers(n_workers, timeout=DEADLINE_S)
        yield address, workers
    finally:
        for proc in reversed(started):
            stop_process(proc)
        log.close()


@pytest.fixture(scope='module')
def grid_study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two loads by two rope lengths: the particles run, the rigid bodies fail."""
    return write_study(tmp_path_factory.mktemp('grid'), 'grid', {
        'crane.initial_rope_length_m': [1.0, 1.6], 'load.model': ['particle', 'rigid_body']})


@pytest.fixture(scope='module')
def local_run(grid_study: Path) -> tuple[Path, str]:
    output = grid_study.parent / 'local'
    proc = sweep_cli(grid_study, output, '--workers', '2')
    out, _ = proc.communicate(timeout=DEADLINE_S)
    assert proc.returncode == 0, out
    return output, out


@pytest.fixture(scope='module')
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    with dask_cluster(tmp_path_factory.mktemp('cluster'), 2) as (address, _):
        yield address


def test_local_default_runs_the_grid_and_records_the_failures(
        local_run: tuple[Path, str], grid_study: Path) -> None:
    output, out = local_run
    table = rows(output)
    assert [(r['crane.initial_rope_length_m'], r['load.model']) for r in table] == [
        (1.0, 'particle'), (1.0, 'rigid_body'), (1.6, 'particle'), (1.6, 'rigid_body')]
    for row in table:
        if row['load.model'] == 'rigid_body':
            # The model failure is the run's row, with the reason, and no metrics.
            assert row['status'] == 'failed'
            assert 'Bryant angles reached their singularity' in row['reason']
            assert row['sway_period_s'] is None
            continue
        assert row['status'] == 'ok' and row['reason'] == ''
        # A particle on the rope stretched by m g / k swings with 2 pi sqrt((l + mg/k) / g);
        # its amplitude here (< 12 deg) lengthens that by < 0.3 %, the period estimate from
        # 50 Hz samples is good to far better: 1 % holds with room.
        length = row['crane.initial_rope_length_m'] + 50.0 * 9.81 / 1e5
        assert row['sway_period_s'] == pytest.approx(2 * math.pi * math.sqrt(length / 9.81),
                                                     rel=0.01)
        assert row['max.tension'] > 50.0 * 9.81
    # The CSV beside the Parquet table holds the same rows.
    csv = pa_csv.read_csv(output / 'results.csv').to_pylist()
    assert [r['key'] for r in csv] == [r['key'] for r in table]
    assert 'done: 4 of 4 runs stored (2 ok, 2 failed)' in out
    assert (output / 'figures' / 'sway_period_s_heatmap.png').stat().st_size > 0
    # The same command again: every run is stored, nothing runs twice, no cluster starts.
    before = (output / 'results.parquet').stat().st_mtime_ns
    proc = sweep_cli(grid_study, output)
    again, _ = proc.communicate(timeout=DEADLINE_S)
    assert proc.returncode == 0, again
    assert '4 stored before, 0 run now' in again
    assert rows(output) == table
    assert (output / 'results.parquet').stat().st_mtime_ns >= before


def test_batches_are_sized_from_the_runs_wall_time() -> None:
    batching = Batching(target_s=0.5, max_runs=64)
    assert batching.size(None, 100, 2) == 1      # no run has ended: nothing to size from
    assert batching.size(0.1, 100, 2) == 5       # 0.5 s of 0.1 s runs
    assert batching.size(0.001, 1000, 2) == 64   # at most max_runs
    assert batching.size(0.01, 9, 2) == 5        # at most an equal share per thread of the rest
    assert batching.size(2.0, 100, 2) == 1       # a run longer than the target goes alone
    assert Batching(runs=8).size(None, 100, 2) == 8
    assert Batching(runs=8).size(0.1, 3, 2) == 3


def test_a_closing_workers_failed_heartbeat_is_dropped_and_a_running_ones_kept() -> None:
    from types import SimpleNamespace

    from distributed.core import Status
    worker = SimpleNamespace(status=Status.running)
    hush = ClosingHeartbeat(worker)

    def record(msg: str) -> logging.LogRecord:
        return logging.LogRecord('distributed.worker', logging.ERROR, __file__, 1, msg, None,
                                 None)
    heartbeat = 'Failed to communicate with scheduler during heartbeat.'
    assert hush.filter(record(heartbeat))
    worker.status = Status.closing
    assert not hush.filter(record(heartbeat))
    assert hush.filter(record('Compute Failed'))


def test_hand_started_cluster_gives_the_local_table(
        local_run: tuple[Path, str], grid_study: Path, cluster: str) -> None:
    output = grid_study.parent / 'on_cluster'
    assert main(['sweep', str(grid_study), '--output', str(output), '--scheduler', cluster,
                 '--no-progress']) == 0
    assert rows(output) == rows(local_run[0])


def test_one_batch_holding_failing_runs_gives_the_table_of_one_run_per_task(
        local_run: tuple[Path, str], grid_study: Path, cluster: str) -> None:
    # The local study sent its 4 runs one per task (none had ended when they went out); here
    # the 4 go in one task, the two rigid bodies that fail beside the two particles.
    output = grid_study.parent / 'one_batch'
    assert main(['sweep', str(grid_study), '--output', str(output), '--scheduler', cluster,
                 '--batch', '4', '--no-progress']) == 0
    table = rows(output)
    assert [r['status'] for r in table] == ['ok', 'failed', 'ok', 'failed']
    assert table == rows(local_run[0])


KILLER = """# Preloaded into a dask worker: the grid's last run ends the worker's process.
import os

import crane_sim.study.run as run

_execute = getattr(run, 'unpatched_execute', run.execute)   # the preload may run twice
run.unpatched_execute = _execute
LAST = {'crane.initial_rope_length_m': 1.6, 'load.model': 'rigid_body'}


def execute(spec, settings):
    if spec.values == LAST:
        os._exit(3)
    return _execute(spec, settings)


run.execute = execute
"""


def test_a_run_that_kills_its_worker_fails_alone_and_its_batch_runs(
        local_run: tuple[Path, str], grid_study: Path, tmp_path: Path) -> None:
    # One worker under a nanny (which restarts it), and a scheduler that gives a task up the
    # first time its worker dies: the batch of 4 dies with its worker, goes again one run per
    # task, and only the run that kills is a failed row (KilledWorker); the killer is the last
    # run, so no other run is queued on the worker it kills.
    killer = tmp_path / 'killer.py'
    killer.write_text(KILLER)
    output = tmp_path / 'out'
    with dask_cluster(tmp_path / 'cluster', 1, worker_args=('--preload', str(killer)),
                      scheduler_env={'DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES': '0'},
                      ) as (address, _):
        assert main(['sweep', str(grid_study), '--output', str(output), '--scheduler', address,
                     '--batch', '4', '--no-progress']) == 0
    table, expected = rows(output), rows(local_run[0])
    assert table[:3] == expected[:3]
    last = table[3]
    assert (last['status'], last['sway_period_s']) == ('failed', None)
    assert last['reason'].startswith('KilledWorker') and last['key'] in last['reason']
    assert parts(output) == 4


@pytest.fixture(scope='module')
def long_study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """48 particle runs of 60 s each (about 1 s of work in all since the right-hand side got
    cheap): long enough to stop something in the middle."""
    return write_study(tmp_path_factory.mktemp('long'), 'long', {
        'crane.initial_rope_length_m': {'range': [0.8, 2.0], 'count': 8},
        'slew.peak_velocity[0]': {'range': [0.05, 0.3], 'count': 6}, 'load.model': ['particle']},
        duration_s=60.0)


@pytest.fixture(scope='module')
def long_reference(long_study: Path) -> list[dict[str, Any]]:
    return reference(long_study, long_study.parent / 'reference')


def test_a_killed_worker_has_its_runs_retried_on_the_other(
        long_study: Path, long_reference: list[dict[str, Any]],
        tmp_path: Path) -> None:
    # Batches of 6: the first stored rows are a whole batch, and the killed worker holds the
    # batch it runs and the next; both go again on the other worker.
    output = tmp_path / 'out'
    with dask_cluster(tmp_path / 'cluster', 2) as (address, workers):
        proc = sweep_cli(long_study, output, '--scheduler', address, '--batch', '6')
        try:
            wait_for(lambda: parts(output) >= 1, 'first stored run')
            workers[0].send_signal(signal.SIGKILL)
            workers[0].wait(DEADLINE_S)
            assert parts(output) < len(long_reference), 'the study ended before the kill'
            out, _ = proc.communicate(timeout=DEADLINE_S)
        finally:
            stop_process(proc)
    assert proc.returncode == 0, out
    assert rows(output) == long_reference
    assert parts(output) == len(long_reference)


def test_an_interrupted_study_resumes_with_the_same_command(
        long_study: Path, long_reference: list[dict[str, Any]], cluster: str,
        tmp_path: Path) -> None:
    output = tmp_path / 'out'
    total = len(long_reference)
    # Ctrl-C: the client stores the table of what finished and exits with 130.
    proc = sweep_cli(long_study, output, '--scheduler', cluster)
    try:
        wait_for(lambda: parts(output) >= 2, 'two stored runs')
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=DEADLINE_S)
    finally:
        stop_process(proc)
    assert proc.returncode == 130, out
    assert 'interrupted: run the same command to resume' in out and 'Traceback' not in out
    first = parts(output)
    assert 2 <= first < total, 'the study ended before the interruption'
    assert rows(output) == [r for r in long_reference if (output / PARTS / f"{r['key']}.json")
                            .exists()]
    # A killed client (SIGKILL) loses at most the runs in flight.
    proc = sweep_cli(long_study, output, '--scheduler', cluster)
    try:
        wait_for(lambda: parts(output) >= first + 2, 'two more stored runs')
        proc.send_signal(signal.SIGKILL)
        proc.wait(DEADLINE_S)
    finally:
        stop_process(proc)
    stored = parts(output)
    assert first + 2 <= stored < total, 'the study ended before the kill'
    again = sweep_cli(long_study, output, '--scheduler', cluster)
    out, _ = again.communicate(timeout=DEADLINE_S)
    assert again.returncode == 0, out
    found = re.search(r'(\d+) stored before, (\d+) run now', out)
    assert found, out
    assert (int(found[1]), int(found[2])) == (stored, total - stored)
    assert rows(output) == long_reference
    assert parts(output) == total


def test_a_resumed_study_runs_only_what_is_not_stored_whatever_its_batches(
        long_study: Path, long_reference: list[dict[str, Any]], cluster: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    output = tmp_path / 'out'
    command = ['sweep', str(long_study), '--output', str(output), '--scheduler', cluster,
               '--batch', '5', '--no-progress']
    assert main(command) == 0
    keys = [r['key'] for r in long_reference]
    # Every third run lost, so each batch of 5 straddles stored runs; and two part files as
    # a power loss can leave them (they are not synced): empty, and cut short.
    for key in keys[::3]:
        (output / PARTS / f'{key}.json').unlink()
    (output / PARTS / f'{keys[1]}.json').write_text('')
    cut = output / PARTS / f'{keys[2]}.json'
    cut.write_text(cut.read_text()[:40])
    lost = len(keys[::3]) + 2
    capsys.readouterr()
    assert main(command) == 0
    assert f'{len(keys) - lost} stored before, {lost} run now' in capsys.readouterr().out
    assert rows(output) == long_reference
    assert parts(output) == len(keys)


def _group_gone(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    return False


def test_ctrl_c_on_the_local_default_stops_the_client_and_its_workers_cleanly(
        long_study: Path, long_reference: list[dict[str, Any]], tmp_path: Path) -> None:
    # A terminal's Ctrl-C goes to the whole process group: the client and its local workers.
    output = tmp_path / 'out'
    proc = sweep_cli(long_study, output, '--workers', '2', new_session=True)
    try:
        wait_for(lambda: parts(output) >= 2, 'two stored runs')
        os.killpg(proc.pid, signal.SIGINT)
        out, _ = proc.communicate(timeout=DEADLINE_S)
        wait_for(lambda: _group_gone(proc.pid), 'the local workers to exit')
    finally:
        if not _group_gone(proc.pid):
            os.killpg(proc.pid, signal.SIGKILL)
        stop_process(proc)
    assert proc.returncode == 130, out
    assert 'Traceback' not in out and 'interrupted: run the same command to resume' in out
    stored = rows(output)
    assert 2 <= len(stored) < len(long_reference)
    assert stored == [r for r in long_reference if r['key'] in {s['key'] for s in stored}]
