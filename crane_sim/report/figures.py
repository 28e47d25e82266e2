"""Figures of runs: the paper's Fig. 2 (3D trajectory with the load drawn at chosen times) and
time plots of the Bryant angles, sway angles and rope tension, and the crane on its outriggers
(the pads' forces, the tipping margin, the load moment utilisation).
"""
from __future__ import annotations

import itertools
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from crane_sim.model.outputs import COLUMN  # noqa: E402
from crane_sim.model.rotations import quaternion_matrix  # noqa: E402
from crane_sim.model.system import Trajectory  # noqa: E402

Vec = npt.NDArray[np.float64]
SNAPSHOT_TIMES_S = (0.0, 10.0, 50.0)
"""The instants at which the paper's Fig. 2 draws the load."""


def box_faces(centre: Vec, quat: Vec, size: tuple[float, float, float]) -> list[Vec]:
    """The six faces (4 corners each, world frame) of a cuboid at centre with orientation quat
    (w, x, y, z)."""
    rot = quaternion_matrix(quat)
    half = np.array(size) / 2
    corners = {s: centre + rot @ (np.array(s) * half)
               for s in itertools.product((-1, 1), repeat=3)}
    faces = []
    for axis in range(3):
        for sign in (-1, 1):
            ring = [c for c in ((1, 1), (1, -1), (-1, -1), (-1, 1))]
            face = []
            for a, b in ring:
                key = [0, 0, 0]
                key[axis] = sign
                others = [i for i in range(3) if i != axis]
                key[others[0]], key[others[1]] = a, b
                face.append(corners[tuple(key)])
            faces.append(np.array(face))
    return faces


def top_corners(centre: Vec, quat: Vec, size: tuple[float, float, float]) -> Vec:
    """The four top corners (4, 3), world, of the cuboid: where four slings attach."""
    return box_faces(centre, quat, size)[5]  # the +z face of the body


def slung(run: Trajectory) -> bool:
    """True for a run on four slings (any sling tension not zero)."""
    return bool(np.any(run['sling_tension_1']) or np.any(run['sling_tension_3']))


def _index_at(run: Trajectory, t_s: float) -> int:
    return int(np.argmin(np.abs(run.t - t_s)))


def trajectory_3d(runs: dict[str, tuple[Trajectory, tuple[float, float, float]]], path: Path,
                  title: str, times_s: tuple[float, ...] = SNAPSHOT_TIMES_S) -> Path:
    """The paper's Fig. 2: per run, the hook and centre-of-mass paths, the boom, rope and load
    box at the given times. runs maps a panel label to (trajectory, load size in m)."""
    fig = plt.figure(figsize=(5.2 * len(runs), 5.4))
    colours = plt.get_cmap('viridis')(np.linspace(0.1, 0.9, len(times_s)))
    for n, (label, (run, size)) in enumerate(runs.items()):
        ax = fig.add_subplot(1, len(runs), n + 1, projection='3d')
        hook, com, tip = run.vector('hook'), run.vector('com'), run.vector('tip')
        ax.plot(*hook.T, color='tab:red', lw=1.0, label='hook H')
        ax.plot(*com.T, color='tab:blue', lw=0.6, alpha=0.6, label='centre of mass')
        ax.plot(*tip.T, color='tab:orange', lw=1.0, ls='--', label='boom tip')
        for t_s, colour in zip(times_s, colours):
            k = _index_at(run, t_s)
            quat = run.vector('quat')[k]
            ax.add_collection3d(Poly3DCollection(
                box_faces(com[k], quat, size), facecolor=colour, edgecolor='k', lw=0.4,
                alpha=0.55))
            ax.plot(*np.array([tip[k], hook[k]]).T, color='k', lw=0.8)
            if slung(run):
                for corner in top_corners(com[k], quat, size):
                    ax.plot(*np.array([hook[k], corner]).T, color='k', lw=0.5)
            ax.text(*(com[k] + [0, 0, -0.45]), f'{run.t[k]:.0f} s', fontsize=8)
        pts = np.vstack([hook, com, tip])
        centre = (pts.max(0) + pts.min(0)) / 2
        span = (pts.max(0) - pts.min(0)).max() / 2 + 0.5
        ax.set_xlim(centre[0] - span, centre[0] + span)
        ax.set_ylim(centre[1] - span, centre[1] + span)
        ax.set_zlim(centre[2] - span, centre[2] + span)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel('x, m')
        ax.set_ylabel('y, m')
        ax.set_zlabel('z, m')
        ax.set_title(label, fontsize=10)
        if n == 0:
            ax.legend(loc='upper left', fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def time_plots(runs: dict[str, Trajectory], path: Path, title: str,
               panels: tuple[tuple[str, str, float], ...]) -> Path:
    """One panel per (column, axis label, scale) against time, every run overlaid."""
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.1 * len(panels) + 0.6), sharex=True)
    for ax, (column, ylabel, scale) in zip(np.atleast_1d(axes), panels):
        for label, run in runs.items():
            ax.plot(run.t, run[column] * scale, lw=0.8, label=label)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes = np.atleast_1d(axes)
    axes[0].legend(fontsize=8, ncol=len(runs))
    axes[-1].set_xlabel('time, s')
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def path_plot(paths: dict[str, Vec], path: Path, title: str) -> Path:
    """Paths (n, 3) seen from above (x, y) and from the side (horizontal distance, z)."""
    fig, (top, side) = plt.subplots(1, 2, figsize=(10, 4.2))
    for label, xyz in paths.items():
        top.plot(xyz[:, 0], xyz[:, 1], lw=0.8, label=label)
        side.plot(np.hypot(xyz[:, 0], xyz[:, 1]), xyz[:, 2], lw=0.8, label=label)
    top.set_xlabel('x, m')
    top.set_ylabel('y, m')
    top.set_aspect('equal', adjustable='datalim')
    side.set_xlabel('distance from the slew axis, m')
    side.set_ylabel('z, m')
    for ax in (top, side):
        ax.grid(alpha=0.3)
    top.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def series_plot(series: dict[str, tuple[Vec, Vec]], path: Path, title: str, ylabel: str, *,
                log: bool = False) -> Path:
    """Curves given as label to (time s, values), on one axis (log scale if asked)."""
    fig, ax = plt.subplots(figsize=(9, 3.6))
    for label, (t, values) in series.items():
        ax.plot(t, np.maximum(values, 1e-16) if log else values, lw=0.8, label=label)
    if log:
        ax.set_yscale('log')
    ax.set_xlabel('time, s')
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


DEG = 180.0 / np.pi
BRYANT_PANELS = (('psi', 'Psi, deg', DEG), ('theta', 'Theta, deg', DEG), ('phi', 'Phi, deg', DEG))
SWAY_PANELS = (('rope_angle', 'rope angle from the vertical, deg', DEG),
               ('sway_radial', 'radial sway, deg', DEG),
               ('sway_tangential', 'tangential sway, deg', DEG))
"""The sway figure: the rope angle that crane-sim metrics reports, and its two parts."""
TENSION_PANELS = (('tension', 'rope tension T, N', 1.0),)
SLING_PANELS = tuple((f'sling_tension_{i}', f'sling {i} T, N', 1.0) for i in range(1, 5))
DRAG_PANELS = (('drag_x', 'drag x, N', 1.0), ('drag_y', 'drag y, N', 1.0),
               ('wind_y', 'wind y, m/s', 1.0))


PAD_STYLES = ('-', '--', ':', '-.')
"""Line style per run in the stability figure (the colours are the pads')."""


def has_stability(run: Trajectory) -> bool:
    """Does the run carry the stability outputs (the pads' forces are zero with them off)?"""
    return bool(np.any(run.table[:, COLUMN['support_load']]))


def stability_plot(runs: dict[str, Trajectory], path: Path, title: str) -> Path:
    """The four pads' support forces R_1..R_4 (N), the tipping margin d (m) and the load moment
    utilisation u against time, every run overlaid (one line style per run)."""
    fig, (pads, margin, use) = plt.subplots(3, 1, figsize=(9, 7.4), sharex=True,
                                            gridspec_kw={'height_ratios': (2.2, 1.2, 1.0)})
    colours = ('tab:blue', 'tab:orange', 'tab:green', 'tab:red')
    for (label, run), style in zip(runs.items(), PAD_STYLES * len(runs)):
        prefix = f'{label}: ' if len(runs) > 1 else ''
        for i, colour in enumerate(colours):
            pads.plot(run.t, run[f'pad_force_{i + 1}'], style, color=colour, lw=0.9,
                      label=f'{prefix}pad {i + 1}')
        margin.plot(run.t, run['tipping_margin'], style, color='k', lw=0.9, label=label)
        use.plot(run.t, run['utilisation'], style, color='tab:purple', lw=0.9, label=label)
    pads.set_ylabel('pad force R, N')
    pads.legend(fontsize=8, ncol=4)
    margin.axhline(0.0, color='tab:red', lw=0.8)
    margin.set_ylabel('tipping margin d, m')
    use.set_ylabel('utilisation u')
    use.set_xlabel('time, s')
    for ax in (pads, margin, use):
        ax.grid(alpha=0.3)
    if len(runs) > 1:
        margin.legend(fontsize=8, ncol=len(runs))
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_figures(runs: dict[str, tuple[Trajectory, tuple[float, float, float]]], folder: Path,
                stem: str, title: str) -> list[Path]:
    """The figure set of a group of runs: 3D trajectory, Bryant angles, sway, tension (and
    the slings', the drag, the pad forces and tipping margin where the runs have them)."""
    folder.mkdir(parents=True, exist_ok=True)
    plain = {label: run for label, (run, _) in runs.items()}
    return [
        trajectory_3d(runs, folder / f'{stem}_trajectory.png', f'{title}: trajectory'),
        time_plots(plain, folder / f'{stem}_bryant_angles.png', f'{title}: Bryant angles',
                   BRYANT_PANELS),
        time_plots(plain, folder / f'{stem}_sway.png', f'{title}: rope sway', SWAY_PANELS),
        time_plots(plain, folder / f'{stem}_tension.png', f'{title}: rope tension',
                   TENSION_PANELS),
    ] + ([time_plots(plain, folder / f'{stem}_slings.png', f'{title}: sling tensions',
                     SLING_PANELS)] if any(slung(r) for r in plain.values()) else []) + (
        [time_plots(plain, folder / f'{stem}_drag.png', f'{title}: air drag on the load',
                    DRAG_PANELS)] if any(np.any(r.vector('drag')) for r in plain.values())
        else []) + (
        [stability_plot({k: r for k, r in plain.items() if has_stability(r)},
                        folder / f'{stem}_stability.png',
                        f'{title}: the crane on its outriggers')]
        if any(has_stability(r) for r in plain.values()) else [])
