"""Figures of a study: each metric against each varied parameter; a heat map for a 2-D grid."""
from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from crane_sim.study.run import STATUS_OK  # noqa: E402
from crane_sim.study.spec import Study, is_two_parameter_grid  # noqa: E402


def _file_name(metric: str) -> str:
    return re.sub(r'[^A-Za-z0-9_.-]+', '_', metric)


def _axis(values: list[Any]) -> tuple[np.ndarray, list[Any] | None]:
    """Positions along an axis: the numbers, or indices of the distinct values (strings)."""
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return np.asarray(values, dtype=float), None
    labels = sorted({str(v) for v in values})
    return np.asarray([labels.index(str(v)) for v in values], dtype=float), labels


def study_figures(study: Study, rows: list[dict[str, Any]], folder: Path) -> list[Path]:
    """Write one PNG per metric (a panel per varied parameter) and, for a two-parameter grid,
    one heat map per metric; failed runs are left out (they have no metrics).

    Returns:
        The files written.
    """
    folder.mkdir(parents=True, exist_ok=True)
    ok = [r for r in rows if r['status'] == STATUS_OK]
    written: list[Path] = []
    params = [p.name for p in study.parameters]
    for metric in study.metrics:
        found = [r for r in ok if r.get(metric) is not None]
        if not found:
            continue
        y = np.asarray([r[metric] for r in found], dtype=float)
        fig, axes = plt.subplots(1, len(params), figsize=(4.2 * len(params), 3.6),
                                 squeeze=False)
        for ax, name in zip(axes[0], params):
            x, labels = _axis([r[name] for r in found])
            others = [p for p in params if p != name]
            if others:
                colour = _axis([r[others[0]] for r in found])[0]
                points = ax.scatter(x, y, c=colour, s=14, cmap='viridis')
                fig.colorbar(points, ax=ax, label=others[0])
            else:
                ax.scatter(x, y, s=14)
            if labels is not None:
                ax.set_xticks(range(len(labels)), labels)
            ax.set_xlabel(name)
            ax.set_ylabel(metric)
            ax.grid(True, alpha=0.3)
        fig.suptitle(f'{study.name}: {metric} ({len(found)} runs)')
        fig.tight_layout()
        written.append(folder / f'{_file_name(metric)}.png')
        fig.savefig(written[-1], dpi=110)
        plt.close(fig)
        if is_two_parameter_grid(study):
            written.append(_heat_map(study, found, metric, folder))
    return written


def _heat_map(study: Study, rows: list[dict[str, Any]], metric: str, folder: Path) -> Path:
    (x_name, x_values), (y_name, y_values) = study.grid
    grid = np.full((len(y_values), len(x_values)), np.nan)
    x_index = {repr(v): i for i, v in enumerate(x_values)}
    y_index = {repr(v): i for i, v in enumerate(y_values)}
    for row in rows:
        grid[y_index[repr(row[y_name])], x_index[repr(row[x_name])]] = row[metric]
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    image = ax.imshow(grid, origin='lower', aspect='auto', cmap='viridis')
    fig.colorbar(image, ax=ax, label=metric)
    ax.set_xticks(range(len(x_values)), [f'{v:.3g}' if isinstance(v, float) else str(v)
                                         for v in x_values], rotation=45)
    ax.set_yticks(range(len(y_values)), [f'{v:.3g}' if isinstance(v, float) else str(v)
                                         for v in y_values])
    ax.set_xlabel(x_name)
    ax.set_ylabel(y_name)
    ax.set_title(f'{study.name}: {metric}')
    fig.tight_layout()
    path = folder / f'{_file_name(metric)}_heatmap.png'
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
