"""A study's results on disk: one part file per finished run, and the table built from them.

OUTPUT/runs/KEY.json holds one finished run's row (KEY: the hash of its full parameter set);
it is written to a temporary file and renamed into place, so it is there whole or not at all.
A resumed study reads these and skips the runs they hold. OUTPUT/results.parquet and
results.csv are rebuilt from the part files (also written aside, synced and renamed), so a
crash at any moment leaves the previous table or the new one, never half of one.

A part file is not synced: once renamed it survives the end of any process (the kernel holds
it), and after a power loss or a kernel crash it is there whole, or missing, or unreadable
(empty), which read_parts counts as not stored, so the run is run again; never a wrong row.
"""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.parquet as pq

TABLE = 'results.parquet'
CSV = 'results.csv'
PARTS = 'runs'
FIXED = ('run', 'key')
TAIL = ('status', 'reason', 'wall_s')


def _atomic_write(path: Path, write: Any, *, sync: bool = True) -> Path:
    """Call write(temporary path) in path's folder, sync it to disk (unless sync is False),
    then rename it over path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f'.{path.name}.', suffix='.tmp', dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        if sync:
            with open(tmp, 'rb+') as stream:
                os.fsync(stream.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def write_part(output: Path, row: dict[str, Any]) -> Path:
    """Store one finished run's row as OUTPUT/runs/KEY.json (atomically, not synced)."""
    def write(tmp: str) -> None:
        with open(tmp, 'w') as stream:
            json.dump(row, stream, sort_keys=True)
    return _atomic_write(output / PARTS / f'{row["key"]}.json', write, sync=False)


def read_parts(output: Path) -> dict[str, dict[str, Any]]:
    """Every stored run's row by key; a part file that cannot be read counts as not stored."""
    rows: dict[str, dict[str, Any]] = {}
    for path in sorted((output / PARTS).glob('*.json')):
        try:
            row = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(row, dict) and row.get('key') == path.stem:
            rows[path.stem] = row
    return rows


def build_table(rows: list[dict[str, Any]], parameters: list[str],
                metrics: list[str]) -> pa.Table:
    """The results table: run, key, the varied parameters, the metrics, status, reason, wall."""
    columns: dict[str, pa.Array] = {
        'run': pa.array([r['run'] for r in rows], pa.int64()),
        'key': pa.array([r['key'] for r in rows], pa.string())}
    for name in parameters:
        columns[name] = pa.array([r.get(name) for r in rows])
    for name in metrics:
        columns[name] = pa.array([r.get(name) for r in rows], pa.float64())
    columns['status'] = pa.array([r['status'] for r in rows], pa.string())
    columns['reason'] = pa.array([r['reason'] for r in rows], pa.string())
    columns['wall_s'] = pa.array([r['wall_s'] for r in rows], pa.float64())
    return pa.table(columns)


def write_table(output: Path, table: pa.Table) -> tuple[Path, Path]:
    """Write results.parquet and results.csv beside it, each atomically."""
    parquet = _atomic_write(output / TABLE, lambda tmp: pq.write_table(table, tmp))
    csv = _atomic_write(output / CSV, lambda tmp: pa_csv.write_csv(table, tmp))
    return parquet, csv
