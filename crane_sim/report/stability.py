"""The paper report's section "Stability during the duty cycle" (docs/model.md, "The crane on
its outriggers"): per body and coupling the least tipping margin, the greatest utilisation and
the greatest pad force, each with its time, against the same poses with the load hanging still;
the pad forces over the cycle; and the heavy lift over the side without and with the load
moment limiter.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import numpy.typing as npt  # noqa: E402

from crane_sim.errors import TippingError  # noqa: E402
from crane_sim.model import outriggers  # noqa: E402
from crane_sim.model.params import DynamicsParams  # noqa: E402
from crane_sim.model.scenario import load_scenario  # noqa: E402
from crane_sim.model.system import Trajectory, parameter_vector, simulate  # noqa: E402

Vec = npt.NDArray[np.float64]
HEAVY_LIFT = 'heavy_lift_over_side'
"""The shipped scenario (config/scenarios) of the heavy lift."""


def still_reference(params: DynamicsParams, run: Trajectory) -> Vec:
    """The stability columns (n, outriggers.COLUMNS.size) of the run's poses with the crane
    at rest and the load hanging still below the tip (the rope pulling its weight, the hook
    block's included)."""
    mass = params.load.mass_kg
    if params.suspension.kind.text == 'four_slings':
        mass += params.suspension.hook_mass_kg
    return outriggers.hanging_still(parameter_vector(params), run.vector('q'),
                                    mass * params.gravity_m_per_s2)


def extremes(params: DynamicsParams, run: Trajectory) -> dict[str, float]:
    """The least margin (m), greatest utilisation and greatest pad force (N) over the run,
    each with its time (s), and the same poses' values with the load hanging still."""
    still = still_reference(params, run)
    margin, util = run['tipping_margin'], run['utilisation']
    pads = run.vector('pad_force')
    k_d, k_u = int(np.argmin(margin)), int(np.argmax(util))
    k_r, j_r = np.unravel_index(int(np.argmax(pads)), pads.shape)
    s_margin = still[:, outriggers.C_MARGIN]
    s_util = still[:, outriggers.C_UTIL]
    s_pads = still[:, outriggers.C_PAD:outriggers.C_PAD + 4]
    return {
        'margin': float(margin[k_d]), 'margin_t': float(run.t[k_d]),
        'margin_still': float(s_margin.min()), 'margin_still_t': float(run.t[np.argmin(s_margin)]),
        'margin_loss': float((s_margin - margin).max()),
        'margin_loss_t': float(run.t[np.argmax(s_margin - margin)]),
        'util': float(util[k_u]), 'util_t': float(run.t[k_u]),
        'util_still': float(s_util.max()), 'util_still_t': float(run.t[np.argmax(s_util)]),
        'util_gain': float((util - s_util).max()),
        'util_gain_t': float(run.t[np.argmax(util - s_util)]),
        'pad': float(pads[k_r, j_r]), 'pad_t': float(run.t[k_r]), 'pad_j': float(j_r + 1),
        'pad_still': float(s_pads.max()), 'pad_gain': float((pads - s_pads).max()),
    }


def pad_force_figure(runs: dict[str, Trajectory], path: Path) -> Path:
    """The four pad forces and the tipping margin over the cycle, every run overlaid."""
    fig, axes = plt.subplots(5, 1, figsize=(9, 11.5), sharex=True)
    for label, run in runs.items():
        for j in range(4):
            axes[j].plot(run.t, run[f'pad_force_{j + 1}'] / 1000.0, lw=0.8, label=label)
        axes[4].plot(run.t, run['tipping_margin'], lw=0.8, label=label)
    corners = ('(+x, +y)', '(-x, +y)', '(-x, -y)', '(+x, -y)')
    for j in range(4):
        axes[j].set_ylabel(f'R_{j + 1} {corners[j]}, kN')
    axes[4].set_ylabel('tipping margin d, m')
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=3)
    axes[-1].set_xlabel('time, s')
    fig.suptitle("outrigger pad forces over the paper's cycle (one_way: the three bodies'"
                 ' curves coincide)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def heavy_lift_runs(config: Path) -> tuple[Trajectory, TippingError, Trajectory]:
    """The heavy lift without the limiter (its trajectory up to the tipping step, and the
    error) and with it."""
    files = [config / 'scenarios' / f'{HEAVY_LIFT}.yaml']
    plain = load_scenario(files)
    try:
        simulate(plain.dynamics, plain.cycle)
    except TippingError as err:
        tipped = err
    else:
        raise AssertionError(f'{HEAVY_LIFT}: the crane did not tip without the limiter')
    limited = load_scenario(files, overrides={'stability.limiter': True})
    return tipped.trajectory, tipped, simulate(limited.dynamics, limited.cycle)


def heavy_lift_figure(tipped: Trajectory, limited: Trajectory, path: Path) -> Path:
    """The heavy lift's tipping margin, utilisation and slew over time, without the limiter
    (it tips: the run ends) and with it."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True)
    for label, run in (('without the limiter (tips)', tipped),
                       ('with the load moment limiter', limited)):
        axes[0].plot(run.t, run['tipping_margin'], lw=1.0, label=label)
        axes[1].plot(run.t, run['utilisation'], lw=1.0, label=label)
        axes[2].plot(run.t, np.degrees(run['slew']), lw=1.0, label=label)
    axes[0].axhline(0.0, color='k', lw=0.6)
    axes[0].plot(tipped.t[-1], tipped['tipping_margin'][-1], 'rx', ms=9)
    axes[0].annotate(f'tips at {tipped.t[-1]:.2f} s', (tipped.t[-1], 0.0),
                     textcoords='offset points', xytext=(8, 14), fontsize=8)
    axes[1].axhline(1.0, color='k', lw=0.6, ls='--')
    axes[1].axhline(0.95, color='k', lw=0.6, ls=':')
    active = limited['limiter_active'] > 0.0
    for ax in axes:
        ax.fill_between(limited.t, 0, 1, where=active, color='tab:orange', alpha=0.12,
                        transform=ax.get_xaxis_transform(), lw=0)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel('tipping margin d, m')
    axes[1].set_ylabel('utilisation u')
    axes[2].set_ylabel('slew, deg')
    axes[2].set_xlabel('time, s (shaded: the limiter active)')
    axes[0].legend(fontsize=8)
    fig.suptitle('heavy lift over the side: 240 kg, telescope 3.1 m, slewing towards +y')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def stability_section(results: dict[str, dict[int, tuple[DynamicsParams, Trajectory]]],
                      config: Path, figures: Path, output: Path) -> str:
    """The report's section "Stability during the duty cycle" (markdown), its figures written
    into figures.

    Args:
        results: coupling name to body to (its parameters, its run).
        config: the config folder holding scenarios/.
    """
    lines = ['', '## Stability during the duty cycle', '',
             'The crane on its four outrigger pads (docs/model.md, "The crane on its '
             "outriggers\"): the least tipping margin d, the greatest load moment utilisation u "
             'and the greatest pad force over the cycle, each with its time, and beside each '
             'the same poses with the crane at rest and the load hanging still below the tip '
             "(the rope pulling the load's weight): what the load's dynamics adds.", '',
             '| coupling | body | least margin, m (t, s) | still, m | most margin lost, m '
             '(t, s) | greatest u (t, s) | still | most u added (t, s) | greatest pad force, '
             'N (pad, t, s) | still, N |', '|---|---|---|---|---|---|---|---|---|---|']
    runs: dict[str, Trajectory] = {}
    for coupling, bodies in results.items():
        for body, (params, run) in bodies.items():
            e = extremes(params, run)
            runs[f'{coupling} body {body}'] = run
            lines.append(
                f"| {coupling} | {body} | {e['margin']:.4f} ({e['margin_t']:.2f}) | "
                f"{e['margin_still']:.4f} | {e['margin_loss']:.4f} ({e['margin_loss_t']:.2f}) | "
                f"{e['util']:.3f} ({e['util_t']:.2f}) | {e['util_still']:.3f} | "
                f"{e['util_gain']:.3f} ({e['util_gain_t']:.2f}) | {e['pad']:.1f} "
                f"({e['pad_j']:.0f}, {e['pad_t']:.2f}) | {e['pad_still']:.1f} |")
    made = [pad_force_figure(runs, figures / 'stability_pad_forces.png')]
    tipped, err, limited = heavy_lift_runs(config)
    made.append(heavy_lift_figure(tipped, limited, figures / 'stability_heavy_lift.png'))
    log = limited.limiter
    lines += ['', f'The heavy lift over the side (config/scenarios/{HEAVY_LIFT}.yaml): without '
              f'the limiter {err}, at a slew of {np.degrees(tipped["slew"][-1]):.1f} deg, with '
              f'u = {tipped["utilisation"][-1]:.2f}; with it the slew stops at '
              f'{np.degrees(limited["slew"][-1]):.1f} deg and the crane stands (least margin '
              f'{limited["tipping_margin"].min():.3f} m). '
              + (log.describe() if log is not None else '') + '.', '']
    lines += [f'![{f.stem}]({f.relative_to(output)})' for f in made]
    return '\n'.join(lines) + '\n'
