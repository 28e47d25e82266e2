"""Controller benchmark: raw, zv, zvd, ei, feedback and zvd with feedback on every scenario of
config/benchmarks/ (the particle and rigid body 1, full coupling; body 3 on four slings), scored
with crane_sim.report.score (motions from the reference motion, gusts as disturbances).

raw, zv, zvd, ei: control_profiles' duty cycle (shaped), offline (adaptive integrator);
feedback: the feedback controller in the loop (crane_sim.control.loop, the fixed-step stepper
the node runs), its reference shaped with ZV; zvd+feedback: the feedback controller following
the ZVD-shaped duty cycle (feedback.reference_shaper none). The rope-length mistuning sweeps
tuning_rope_length_factor of both the shaper and the controller over 0.5 to 2 on the slew.
Prints the table (one row per scenario, load and controller: per window the residual sway, its
share of raw's, the peak, the settle time and the move-time penalty), the goals against what was
measured, and draws the rope angle against time, one panel per scenario (body 1).

    python benchmarks/bench_controllers.py [--figure docs/control_rope_angle.png] [--json F]
        [--quick]   (the demo and the gust at rest only)
        [--controller my_pd:PD ...] [--compare raw,zvd,feedback] [--scenario STEM ...]

--controller module:attribute (repeatable) runs your controller class (docs/control.md) in the
loop on every scenario, its reference the raw duty cycle, beside the built-in controllers of
--compare (default with --controller: raw, zvd, feedback; else all six); --scenario keeps only
the scenarios of those config/benchmarks/ files. With --controller the figure is drawn only
where --figure says.
"""
from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from crane_sim.control.interface import controller_factory  # noqa: E402
from crane_sim.control.loop import closed_loop, controller_settings  # noqa: E402
from crane_sim.errors import CraneSimError  # noqa: E402
from crane_sim.model.params import DutyCycle  # noqa: E402
from crane_sim.model.scenario import load_scenario  # noqa: E402
from crane_sim.model.schema import CONTROL_NODE  # noqa: E402
from crane_sim.model.system import Trajectory, simulate  # noqa: E402
from crane_sim.params_file import node_parameters, read_params_files  # noqa: E402
from crane_sim.report.score import WindowScore, score_run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / 'config' / 'benchmarks'
CONTROLLERS = ('raw', 'zv', 'zvd', 'ei', 'feedback', 'zvd+feedback')
LOADS = (('particle', {'load.model': 'particle'}), ('body 1', {}))
FACTORS = (0.5, 0.7, 1.0, 1.4, 2.0)


def scenarios(quick: bool, only: list[str] | None = None) -> list[
        tuple[str, str, dict[str, Any], float]]:
    """(scenario label, file stem, load overrides, tuning factor); only: those file stems."""
    out = [row for row in _scenarios(quick) if not only or row[1] in only]
    if only and not out:
        raise SystemExit(f'--scenario {" ".join(only)}: no such scenario; allowed: '
                         + ', '.join(dict.fromkeys(row[1] for row in _scenarios(False))))
    return out


def _scenarios(quick: bool) -> list[tuple[str, str, dict[str, Any], float]]:
    out = []
    for stem in ('antisway_demo', 'gust_at_rest', 'gust_during_slew'):
        if quick and stem == 'gust_during_slew':
            continue
        out += [(stem, stem, over, 1.0) for _, over in LOADS]
    if not quick:
        out.append(('four_slings_body_3', 'four_slings_body_3', {}, 1.0))
        out += [(f'rope_mistuned x{f:g}', 'rope_mistuned', over, f)
                for f in FACTORS for _, over in LOADS]
    return out


def load_label(stem: str, over: dict[str, Any]) -> str:
    """The load of a scenario row."""
    if stem == 'four_slings_body_3':
        return 'body 3, slings'
    return 'particle' if over else 'body 1'


def run_one(stem: str, over: dict[str, Any], factor: float,
            controller: str) -> tuple[Trajectory, list[WindowScore], float]:
    """One run: trajectory, scores, wall time (s)."""
    files = [BENCH / f'{stem}.yaml']
    own = controller not in CONTROLLERS
    shaper = 'none' if own else {'raw': 'none', 'feedback': 'none',
                                 'zvd+feedback': 'zvd'}.get(controller, controller)
    control = {'shaper': shaper, 'tuning_rope_length_factor': factor}
    scenario = load_scenario(files, overrides=over, control_overrides=control)
    reference = DutyCycle.from_parameters(node_parameters(read_params_files(files),
                                                          CONTROL_NODE))
    start = time.perf_counter()
    if own:
        run = closed_loop(scenario, controller_settings(files, {'controller': controller}),
                          name=controller)
    elif controller.endswith('feedback'):
        settings = controller_settings(files, {
            'feedback.tuning_rope_length_factor': factor,
            'feedback.reference_shaper': 'zv' if controller == 'feedback' else 'none'})
        run = closed_loop(scenario, settings, name='feedback')
    else:
        run = simulate(scenario.dynamics, scenario.cycle, method='adaptive')
    wall = time.perf_counter() - start
    if run.status != 0:
        raise SystemExit(f'{stem} {controller}: {run.message}')
    return run, score_run(run, scenario.dynamics, reference, scenario.parameters), wall


def fmt(x: float | None, spec: str) -> str:
    """A number or n/a."""
    return 'n/a' if x is None or not math.isfinite(x) else format(x, spec)


def main() -> None:
    """Run the benchmark and print the table, the goals, and draw the figure."""
    ap = argparse.ArgumentParser(description=' '.join(__doc__.split('\n\n')[0].split()))
    ap.add_argument('--figure', type=Path,
                    help='the figure (default: docs/control_rope_angle.png, without '
                    '--controller)')
    ap.add_argument('--json', type=Path, help='also write every score as JSON')
    ap.add_argument('--quick', action='store_true',
                    help='the demo and the gust at rest only')
    ap.add_argument('--controller', action='append', default=[], metavar='MODULE:ATTRIBUTE',
                    help='your controller class on the Python path (repeatable)')
    ap.add_argument('--compare', metavar='LIST',
                    help=f'the built-in controllers beside it, comma separated, of '
                    f'{", ".join(CONTROLLERS)} (default: raw,zvd,feedback with --controller, '
                    'else all)')
    ap.add_argument('--scenario', action='append', metavar='STEM',
                    help='only this config/benchmarks/ scenario (repeatable)')
    args = ap.parse_args()
    builtin = (args.compare.split(',') if args.compare else
               ['raw', 'zvd', 'feedback'] if args.controller else list(CONTROLLERS))
    bad = [c for c in builtin if c not in CONTROLLERS]
    if bad or 'raw' not in builtin:
        raise SystemExit(f'--compare {args.compare}: allowed: a comma-separated list of '
                         f'{", ".join(CONTROLLERS)} that includes raw (the shares are of it)')
    for name in args.controller:
        try:
            controller_factory(name)
        except CraneSimError as err:
            raise SystemExit(f'--controller {name}: {err}') from err
    run_these = builtin + args.controller
    if args.figure is None and not args.controller:
        args.figure = ROOT / 'docs' / 'control_rope_angle.png'
    results: dict[tuple[str, str, str], list[WindowScore]] = {}
    traces: dict[tuple[str, str], Trajectory] = {}
    print('| scenario | load | controller | window: residual deg (% of raw), peak deg, settle s, '
          'penalty s | wall s |')
    print('| --- | --- | --- | --- | --- |')
    for label, stem, over, factor in scenarios(args.quick, args.scenario):
        load = load_label(stem, over)
        for controller in run_these:
            try:
                run, scores, wall = run_one(stem, over, factor, controller)
            except CraneSimError as err:
                raise SystemExit(f'{label} {load} {controller}: {err}') from err
            results[(label, load, controller)] = scores
            if load != 'particle':
                traces[(label, controller)] = run
            raw = results[(label, load, 'raw')]
            cells = []
            for w, r in zip(scores, raw):
                share = (None if w.residual_sway_deg is None or not r.residual_sway_deg
                         else 100.0 * w.residual_sway_deg / r.residual_sway_deg)
                cells.append(f'{w.label}: {fmt(w.residual_sway_deg, ".3f")} '
                             f'({fmt(share, ".1f")} %), {fmt(w.peak_sway_deg, ".2f")}, '
                             f'{fmt(w.settle_time_s, ".2f")}, {fmt(w.penalty_s, ".2f")}')
            print(f'| {label} | {load} | {controller} | {"; ".join(cells)} | {wall:.1f} |',
                  flush=True)
    if {'zvd', 'feedback'} <= set(run_these):
        goals(results)
    if args.figure is not None:
        figure(traces, args.figure, run_these)
    if args.json:
        from dataclasses import asdict
        args.json.write_text(json.dumps(
            [{'scenario': k[0], 'load': k[1], 'controller': k[2],
              'windows': [asdict(w) for w in v]} for k, v in results.items()], indent=1))
        print(f'json: {args.json}')


def _window(results: dict[tuple[str, str, str], list[WindowScore]], key: tuple[str, str, str],
            label: str) -> WindowScore:
    return next(w for w in results[key] if w.label == label)


def goals(results: dict[tuple[str, str, str], list[WindowScore]]) -> None:
    """The issue's goals against the measured figures."""
    print('\nGoals:')
    for load in ('particle', 'body 1'):
        if ('antisway_demo', load, 'raw') not in results:
            continue
        raw = _window(results, ('antisway_demo', load, 'raw'), 'slew #1')
        fb = _window(results, ('antisway_demo', load, 'feedback'), 'slew #1')
        zvd = _window(results, ('antisway_demo', load, 'zvd'), 'slew #1')
        half = 0.5 * (fb.sway_period_s or math.nan)
        share = fb.residual_sway_deg / raw.residual_sway_deg  # type: ignore[operator]
        print(f'- demo slew, {load}: feedback leaves {100 * share:.1f} % of raw '
              f'({fb.residual_sway_deg:.3f} of {raw.residual_sway_deg:.3f} deg; goal <= 5 %) '
              f'for a penalty of {fmt(fb.penalty_s, ".2f")} s against half a period '
              f'{half:.2f} s (ZVD: {fmt(zvd.penalty_s, ".2f")} s, leaving '
              f'{100 * zvd.residual_sway_deg / raw.residual_sway_deg:.1f} %)')  # type: ignore
        key = ('gust_at_rest', load)
        if key + ('raw',) in results:
            raw_g = _window(results, key + ('raw',), 'gust #1')
            fb_g = _window(results, key + ('feedback',), 'gust #1')
            print(f'- gust at rest, {load}: 10 s after the gust feedback leaves '
                  f'{100 * fb_g.residual_sway_deg / raw_g.residual_sway_deg:.1f} % of the '
                  f'uncontrolled sway ({fb_g.residual_sway_deg:.3f} of '
                  f'{raw_g.residual_sway_deg:.3f} deg; goal <= 20 %)')  # type: ignore
        shares = []
        for f in FACTORS:
            k = (f'rope_mistuned x{f:g}', load)
            if k + ('raw',) in results:
                r = _window(results, k + ('raw',), 'slew #1').residual_sway_deg
                b = _window(results, k + ('feedback',), 'slew #1').residual_sway_deg
                z = _window(results, k + ('zvd',), 'slew #1').residual_sway_deg
                shares.append(f'x{f:g}: {100 * b / r:.1f} % (zvd {100 * z / r:.1f} %)')  # type: ignore
        if shares:
            print(f'- rope mistuned, {load}: feedback slew residual of raw ' + ', '.join(shares)
                  + ' (goal < 10 % at every factor)')


def figure(traces: dict[tuple[str, str], Trajectory], path: Path,
           controllers: list[str]) -> None:
    """Rope angle against time, one panel per scenario (body 1; body 3 on slings)."""
    labels = [k for k in dict.fromkeys(k[0] for k in traces)
              if not k.startswith('rope_mistuned') or k.endswith(('x0.5', 'x2'))]
    fig, axes = plt.subplots(len(labels), 1, figsize=(9, 2.1 * len(labels)), squeeze=False)
    colours = {'raw': 'tab:red', 'zv': 'tab:orange', 'zvd': 'tab:blue', 'ei': 'tab:cyan',
               'feedback': 'tab:green', 'zvd+feedback': 'black'}
    for ax, label in zip(axes[:, 0], labels):
        for controller in controllers:
            run = traces.get((label, controller))
            if run is not None:
                ax.plot(run.t, np.degrees(run['rope_angle']), lw=0.8,
                        color=colours.get(controller), label=controller)
        ax.set_title(label, fontsize=9)
        ax.set_ylabel('rope angle, deg')
    axes[0, 0].legend(fontsize=7, ncol=6, loc='upper right')
    axes[-1, 0].set_xlabel('t, s')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    print(f'figure: {path}')


if __name__ == '__main__':
    main()
