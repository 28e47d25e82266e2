"""Anti-sway benchmark: what each input shaper leaves of the demo cycle's sway, and what it costs.

For config/antisway_demo.yaml (the paper's four motions, each followed by 10 s of rest, the load
starting at rest) and each load (the particle, rigid bodies 1-3 with full coupling) and shaper,
it runs the cycle offline (adaptive integrator) and prints, per motion, the residual sway (the
rope angle's envelope after the motion stops, crane_sim.report.metrics), its cut against the
raw cycle, and the move-time penalty (how much later the shaped motion stops) in sway periods.
It then prints the winch's design choice (the residual vibration V over the frequencies its move
spans, for ZVD tuned to the rope length at the start, middle and end of the move) and draws the
rope angle against time, raw and shaped.

    python benchmarks/bench_antisway.py [--figure docs/antisway_rope_angle.png] [--json F]
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

from crane_sim.model.enums import InputShaper  # noqa: E402
from crane_sim.model.profiles import actuator_state  # noqa: E402
from crane_sim.model.scenario import Scenario, load_scenario  # noqa: E402
from crane_sim.model.schema import ACTUATORS, SHAPERS  # noqa: E402
from crane_sim.model.shaping import TWO_MODE, move_modes, sway_modes, zvd  # noqa: E402
from crane_sim.model.system import Trajectory, simulate  # noqa: E402
from crane_sim.report.metrics import signals_from_trajectory, sway_metrics  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / 'config' / 'antisway_demo.yaml'
LOADS: tuple[tuple[str, list[Path], dict[str, Any]], ...] = (
    ('particle', [DEMO], {'load.model': 'particle'}),
    ('body 1', [DEMO], {}),
    ('body 2', [DEMO, ROOT / 'config' / 'loads' / 'paper_body_2.yaml'], {}),
    ('body 3', [DEMO, ROOT / 'config' / 'loads' / 'paper_body_3.yaml'], {}),
)
GOAL = {'particle': 0.90, 'body': 0.80}
"""Smallest cut of the residual sway after the slew ZVD must reach."""


def run(files: list[Path], overrides: dict[str, Any],
        shaper: str) -> tuple[Scenario, Trajectory, dict[str, dict[str, float | None]]]:
    """The demo with one load and shaper: scenario, trajectory, per-motion metrics."""
    scenario = load_scenario(files, overrides=overrides, control_overrides={'shaper': shaper})
    trajectory = simulate(scenario.dynamics, scenario.cycle, method='adaptive')
    if trajectory.status != 0:
        raise SystemExit(f'{shaper}: {trajectory.message}')
    report = sway_metrics(signals_from_trajectory(trajectory, scenario.dynamics))
    rows = {}
    for window in report.windows:
        if window.actuator is None:
            continue
        rows[window.actuator] = {'stop_s': window.stop_s,
                                 'residual_deg': window.residual_rope_angle_deg,
                                 'radial_deg': window.residual_radial_deg,
                                 'tangential_deg': window.residual_tangential_deg,
                                 'peak_deg': window.peak_rope_angle_deg}
    return scenario, trajectory, rows


def periods(scenario: Scenario) -> dict[str, float]:
    """The slowest sway period (s) each motion's shaper is tuned to."""
    raw = load_scenario([DEMO]).cycle
    return {ACTUATORS[i]: 2.0 * math.pi / move_modes(scenario.dynamics, raw, i, own[0])[0]
            for i, own in enumerate(raw.pulses)}


def winch_alone() -> str:
    """The residual sway of the raw winch move alone, the load starting at rest (body 1)."""
    quiet = {f'{a}.{k}': [] for a in ACTUATORS[:3] for k in ('start_s', 'stop_s',
                                                             'peak_velocity')}
    scenario = load_scenario([DEMO], control_overrides=quiet)
    trajectory = simulate(scenario.dynamics, scenario.cycle, method='adaptive')
    report = sway_metrics(signals_from_trajectory(trajectory, scenario.dynamics))
    winch = next(w for w in report.windows if w.actuator == 'winch')
    residual = fmt(winch.residual_rope_angle_deg, '.2e')
    peak = fmt(winch.peak_rope_angle_deg, '.2e')
    return (f'winch alone from rest (body 1, raw): residual {residual} deg, peak during the '
            f'move {peak} deg')


def winch_choice(scenario: Scenario) -> list[str]:
    """V over the winch move's frequency range for ZVD tuned at its start, middle and end."""
    raw = scenario.cycle
    pulse = raw.pulses[3][0]
    lengths = [float(actuator_state(raw, scenario.dynamics.q0, t)[0][3])
               for t in (pulse.start_s, 0.5 * (pulse.start_s + pulse.stop_s), pulse.stop_s)]
    axis = (0.0, 1.0, 0.0)
    omegas = [sway_modes(scenario.dynamics, length, axis)[0] for length in lengths]
    lines = [f'winch (body 1): rope {lengths[0]:.3f} -> {lengths[2]:.3f} m, sway frequency '
             f'{omegas[0]:.3f} -> {omegas[2]:.3f} rad/s']
    span = [omegas[2] + (omegas[0] - omegas[2]) * k / 200 for k in range(201)]
    for label, omega in zip(('start', 'middle', 'end'), omegas):
        shaper = zvd(omega)
        worst = max(shaper.residual_vibration(w) for w in span)
        ends = [shaper.residual_vibration(w) for w in (omegas[0], omegas[2])]
        lines.append(f'  ZVD tuned at the {label:6s} length: V = {ends[0]:.3f} at the start, '
                     f'{ends[1]:.3f} at the end, worst {worst:.3f} over the move')
    return lines


def fmt(value: float | None, spec: str = '.3f') -> str:
    return '-' if value is None else format(value, spec)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=' '.join(__doc__.split('\n\n')[0].split()))
    parser.add_argument('--figure', type=Path, default=ROOT / 'docs' / 'antisway_rope_angle.png')
    parser.add_argument('--json', type=Path, help='also write the table as JSON')
    parser.add_argument('--markdown', type=Path, help='also write the table as Markdown')
    args = parser.parse_args(argv)
    table: list[dict[str, Any]] = []
    traces: dict[str, dict[str, Trajectory]] = {}
    print('load      shaper  motion         residual deg  cut %   stop s  penalty s  '
          'periods')
    for name, files, overrides in LOADS:
        traces[name] = {}
        raw_rows: dict[str, dict[str, float | None]] = {}
        period: dict[str, float] = {}
        for shaper in SHAPERS:
            if InputShaper.from_text(shaper) in TWO_MODE and name == 'particle':
                continue
            scenario, trajectory, rows = run(files, overrides, shaper)
            traces[name][shaper] = trajectory
            if shaper == 'none':
                raw_rows, period = rows, periods(scenario)
            for actuator in ACTUATORS:
                row, raw = rows[actuator], raw_rows[actuator]
                residual, base = row['residual_deg'], raw['residual_deg']
                cut = (1.0 - residual / base) if residual is not None and base else None
                penalty = float(row['stop_s'] or 0.0) - float(raw['stop_s'] or 0.0)
                table.append({'load': name, 'shaper': shaper, 'motion': actuator,
                              'residual_deg': residual, 'radial_deg': row['radial_deg'],
                              'tangential_deg': row['tangential_deg'], 'cut': cut,
                              'stop_s': row['stop_s'], 'penalty_s': penalty,
                              'period_s': period[actuator],
                              'penalty_periods': penalty / period[actuator]})
                print(f'{name:9s} {shaper:7s} {actuator:14s} {fmt(residual):>12s}  '
                      f'{fmt(None if cut is None else 100 * cut, ".1f"):>5s}  '
                      f'{float(row["stop_s"] or 0.0):7.2f}  {penalty:9.2f}  '
                      f'{penalty / period[actuator]:7.2f}')
            sys.stdout.flush()
    print()
    print('goal: ZVD cuts the residual sway after the slew by >= 90 % (particle), >= 80 % '
          '(rigid bodies), for a penalty of at most one sway period')
    for row in table:
        if row['shaper'] == 'zvd' and row['motion'] == 'slew':
            goal = GOAL['particle' if row['load'] == 'particle' else 'body']
            met = (row['cut'] is not None and row['cut'] >= goal
                   and row['penalty_s'] <= row['period_s'] + 1e-9)
            print(f'  {row["load"]:9s} cut {fmt(100 * row["cut"], ".1f")} % (goal '
                  f'{100 * goal:.0f} %), penalty {row["penalty_periods"]:.2f} periods: '
                  f'{"met" if met else "NOT met"}')
    print()
    for line in winch_choice(load_scenario([DEMO])) + [winch_alone()]:
        print(line)
    draw(traces, args.figure)
    print(f'figure: {args.figure}')
    if args.json:
        args.json.write_text(json.dumps(table, indent=1))
        print(f'json: {args.json}')
    if args.markdown:
        args.markdown.write_text(markdown(table))
        print(f'markdown: {args.markdown}')
    return 0


def markdown(table: list[dict[str, Any]]) -> str:
    """The table as Markdown: per load and shaper, residual sway after each motion (deg, cut
    against raw) and the move-time penalty (s, sway periods)."""
    head = ('| load | shaper | ' + ' | '.join(f'{a} deg (cut)' for a in ACTUATORS)
            + ' | penalty s (periods) |')
    lines = [head, '|' + ' --- |' * (3 + len(ACTUATORS))]
    keys = sorted({(r['load'], r['shaper']) for r in table},
                  key=lambda k: ([n for n, _, _ in LOADS].index(k[0]), SHAPERS.index(k[1])))
    for load, shaper in keys:
        rows = {r['motion']: r for r in table if (r['load'], r['shaper']) == (load, shaper)}
        cells = []
        for actuator in ACTUATORS:
            row = rows[actuator]
            cut = '' if shaper == 'none' else f' ({fmt(100 * row["cut"], ".1f")} %)'
            cells.append(f'{fmt(row["residual_deg"], ".2f")}{cut}')
        slew = rows['slew']
        penalty = f'{slew["penalty_s"]:.2f} ({slew["penalty_periods"]:.2f})'
        lines.append(f'| {load} | {shaper} | ' + ' | '.join(cells) + f' | {penalty} |')
    return '\n'.join(lines) + '\n'


def draw(traces: dict[str, dict[str, Trajectory]], path: Path) -> None:
    """Rope angle from the vertical against time, raw and ZVD (zvd2 for the bodies)."""
    fig, axes = plt.subplots(len(traces), 1, figsize=(10, 2.3 * len(traces)), sharex=True)
    for ax, (name, runs) in zip(axes, traces.items()):
        for shaper, style in (('none', 'C3'), ('zvd', 'C0'), ('zvd2', 'C2')):
            if shaper in runs:
                run_ = runs[shaper]
                ax.plot(run_.t, [math.degrees(a) for a in run_['rope_angle']], style, lw=0.8,
                        label='raw' if shaper == 'none' else shaper)
        ax.set_ylabel(f'{name}\nrope angle, deg')
        ax.grid(alpha=0.3)
        ax.legend(loc='upper right', fontsize=8)
    for ax in axes:
        for start, label in ((0, 'slew'), (20, 'luff'), (40, 'telescope'), (60, 'winch')):
            ax.axvspan(start, start + 10, color='0.9', zorder=0)
            if ax is axes[0]:
                ax.text(start + 5, ax.get_ylim()[1] * 0.9, label, ha='center', fontsize=8)
    axes[-1].set_xlabel('time, s')
    fig.suptitle('Anti-sway demo: rope angle from the vertical, raw and shaped')
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)


if __name__ == '__main__':
    raise SystemExit(main())
