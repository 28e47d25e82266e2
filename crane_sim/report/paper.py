"""The paper's experiment: three loads of equal mass, each with coupling one_way and full,
through the 50 s duty cycle; bags, figures and a report that tests the paper's conclusion.
"""
from __future__ import annotations

import itertools
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from crane_sim.errors import ModelError
from crane_sim.model.enums import Coupling
from crane_sim.model.scenario import Scenario, load_scenario
from crane_sim.model.system import Trajectory, simulate
from crane_sim.report.figures import (
    DEG,
    TENSION_PANELS,
    path_plot,
    run_figures,
    series_plot,
    time_plots,
)
from crane_sim.report.stability import stability_section
from crane_sim.runs.offline import write_trajectory_bag
from crane_sim.runs.trajectory import parameters_custom_data

Vec = npt.NDArray[np.float64]
BODIES = (1, 2, 3)
COUPLINGS = (Coupling.ONE_WAY, Coupling.FULL)
ATTITUDE_TIMES_S = (10.0, 50.0)


def relative_rotation_angle(q1: Vec, q2: Vec) -> Vec:
    """Angle (rad) of the rotation taking orientation q1 to q2, unit quaternions (n, 4)."""
    dot = np.abs(np.sum(q1 * q2, axis=-1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


@dataclass(frozen=True)
class Comparison:
    """Per coupling: largest hook distance (m) between each pair of loads over the cycle, and
    the attitude difference (rad) of each pair at ATTITUDE_TIMES_S."""

    coupling: Coupling
    hook_distance_m: dict[tuple[int, int], float]
    attitude_rad: dict[tuple[int, int], tuple[float, ...]]


def compare(runs: dict[int, Trajectory], coupling: Coupling) -> Comparison:
    """Compare the hook trajectories and attitudes of the loads of one coupling."""
    distance, attitude = {}, {}
    for a, b in itertools.combinations(sorted(runs), 2):
        ra, rb = runs[a], runs[b]
        distance[(a, b)] = float(np.linalg.norm(ra.vector('hook') - rb.vector('hook'),
                                                axis=1).max())
        angles = []
        for t_s in ATTITUDE_TIMES_S:
            k = int(np.argmin(np.abs(ra.t - t_s)))
            qa = ra.vector('quat')[k]
            qb = rb.vector('quat')[k]
            angles.append(float(relative_rotation_angle(qa, qb)))
        attitude[(a, b)] = tuple(angles)
    return Comparison(coupling, distance, attitude)


def scenario_for(params_files: list[Path], config: Path, body: int,
                 coupling: Coupling) -> Scenario:
    """The paper's scenario for one body and coupling."""
    return load_scenario([*params_files, config / 'loads' / f'paper_body_{body}.yaml'],
                         overrides={'load.model': 'rigid_body', 'load.coupling': coupling.text})


def run_paper(output: Path, *, params_files: list[Path], config: Path,
              write_bags: bool = True) -> Path:
    """Run the six cases, write bags, figures and report.md into output; return the report.

    Raises:
        ModelError: a run failed (the message says why).
    """
    output.mkdir(parents=True, exist_ok=True)
    figures = output / 'figures'
    results: dict[Coupling, dict[int, Trajectory]] = {c: {} for c in COUPLINGS}
    sizes: dict[int, tuple[float, float, float]] = {}
    timing: list[str] = []
    cases = list(itertools.product(COUPLINGS, BODIES))
    warm = scenario_for(params_files, config, 1, COUPLINGS[0])
    for method in ('adaptive', 'fixed_step'):  # compile the kernels outside the timings
        simulate(warm.dynamics, warm.cycle, duration_s=0.1, method=method)
    for n, (coupling, body) in enumerate(cases, start=1):
        sc = scenario_for(params_files, config, body, coupling)
        start = time.perf_counter()
        run = simulate(sc.dynamics, sc.cycle)
        wall = time.perf_counter() - start
        if run.status != 0:
            raise ModelError(f'paper run {coupling} body {body}: {run.message}')
        results[coupling][body] = run
        sizes[body] = sc.dynamics.load.size_m
        fixed = simulate(sc.dynamics, sc.cycle, method='fixed_step')
        stray = float(np.linalg.norm(fixed.vector('hook') - run.vector('hook'), axis=1).max())
        line = (f'[{n}/{len(cases)}] {coupling:7s} body {body}: {run.t[-1]:.1f} s simulated in '
                f'{wall:.3f} s wall ({run.stats["steps"]:.0f} steps); the fixed-step run at '
                f'{sc.dynamics.rate_hz:g} Hz x {sc.dynamics.substeps} RK4 substeps, as the node '
                f'runs, strays from it by {stray:.1e} m at the hook')
        timing.append(line)
        print(line, file=sys.stderr, flush=True)
        if write_bags:
            bag = output / 'bags' / f'{coupling}_body{body}'
            if bag.exists():
                shutil.rmtree(bag)
            write_trajectory_bag(bag, sc.dynamics, run, options=sc.options,
                                 custom_data=parameters_custom_data(sc.parameters))
    made = []
    for coupling in COUPLINGS:
        group = {f'body {b}: {"x".join(f"{e:g}" for e in sizes[b])} m':
                 (results[coupling][b], sizes[b]) for b in BODIES}
        made += run_figures(group, figures, coupling, f'coupling {coupling}')
    hook_gap = {}
    for coupling in COUPLINGS:
        base = results[coupling][1]
        for b in BODIES[1:]:
            gap = np.linalg.norm(results[coupling][b].vector('hook') - base.vector('hook'), axis=1)
            hook_gap[f'{coupling}: |H{b} - H1|'] = (base.t, gap)
    made.append(series_plot(hook_gap, figures / 'hook_difference.png',
                            'distance between the hook trajectories of the loads',
                            'distance, m', log=True))
    made.append(time_plots({f'{c} body {b}': results[c][b] for c in COUPLINGS for b in BODIES},
                           figures / 'tension_all.png', 'rope tension, all runs',
                           TENSION_PANELS))
    comparisons = [compare(results[c], c) for c in COUPLINGS]
    beyond = beyond_the_paper(results[Coupling.FULL], config, figures, output)
    standing = stability_section(
        {c.text: {b: (scenario_for(params_files, config, b, c).dynamics, results[c][b])
                  for b in BODIES} for c in COUPLINGS}, config, figures, output)
    report = output / 'report.md'
    report.write_text(_report_text(comparisons, results, timing, made, output) + standing
                      + beyond)
    return report


BEYOND_SCENARIOS = ('four_slings_body_1', 'four_slings_body_3', 'crosswind_gust',
                    'four_slings_crosswind')
"""The shipped scenarios (config/scenarios) the report's "Beyond the paper" runs."""
GUST_WINDOW_S = (42.0, 50.0)
"""The part of the cycle that holds the gust and its aftermath."""


def _yaw_deg(run: Trajectory) -> Vec:
    """Yaw about the world vertical (deg), unwrapped, from the start: the body x axis's
    heading."""
    q = run.vector('quat')
    w, x, y, z = q.T
    heading = np.unwrap(np.arctan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z)))
    return (heading - heading[0]) * DEG


def _lean_deg(run: Trajectory) -> Vec:
    """The rope's lean from the vertical towards +y, the crosswind's direction (deg)."""
    d = run.vector('hook') - run.vector('tip')
    return np.arctan2(d[:, 1], -d[:, 2]) * DEG


def beyond_the_paper(full: dict[int, Trajectory], config: Path, figures: Path,
                     output: Path) -> str:
    """The report's section "Beyond the paper": four slings and the crosswind.

    Args:
        full: the paper's `full` runs by body (one hook-up point, no wind).
        config: the config folder holding scenarios/.
    Raises:
        ModelError: a run failed.
    """
    runs: dict[str, Trajectory] = {}
    for name in BEYOND_SCENARIOS:
        sc = load_scenario([config / 'scenarios' / f'{name}.yaml'])
        run = simulate(sc.dynamics, sc.cycle)
        if run.status != 0:
            raise ModelError(f'scenario {name}: {run.message}')
        runs[name] = run
    yaw = {'body 3, one hook-up point': full[3], 'body 3, four 1.00 m slings':
           runs['four_slings_body_3']}
    made = [series_plot({k: (r.t, _yaw_deg(r)) for k, r in yaw.items()},
                        figures / 'beyond_yaw_body3.png',
                        "body 3's yaw about the vertical over the cycle (full coupling)",
                        'yaw, deg')]
    made.append(path_plot({'body 1, four slings': runs['four_slings_body_1'].vector('hook'),
                           'body 3, four slings': runs['four_slings_body_3'].vector('hook'),
                           'body 1, one hook-up point': full[1].vector('hook')},
                          figures / 'beyond_hook_paths.png',
                          'hook paths: the hook block on four slings, and the single rope'))
    calm = {'still air': full[1], 'crosswind and gust': runs['crosswind_gust'],
            'four slings, still air': runs['four_slings_body_1'],
            'four slings, crosswind and gust': runs['four_slings_crosswind']}
    made.append(time_plots(calm, figures / 'beyond_crosswind.png',
                           'body 1, full coupling: 10 m/s crosswind towards +y, gust 8 m/s at'
                           ' 42 s', (('hook_y', 'hook y, m', 1.0),
                                     ('drag_y', 'drag on the load, y, N', 1.0))))
    made.append(series_plot({k: (r.t, _lean_deg(r)) for k, r in calm.items()},
                            figures / 'beyond_crosswind_lean.png',
                            'the rope leaning downwind (towards +y), body 1',
                            'rope lean towards +y, deg'))
    single_turns = float(np.abs(_yaw_deg(full[3])).max()) / 360.0
    slung_yaw = float(np.abs(_yaw_deg(runs['four_slings_body_3'])).max())
    cube_yaw = float(np.abs(_yaw_deg(runs['four_slings_body_1'])).max())
    gap_slung = float(np.linalg.norm(runs['four_slings_body_1'].vector('hook')
                                     - runs['four_slings_body_3'].vector('hook'), axis=1).max())
    gap_single = float(np.linalg.norm(full[1].vector('hook') - full[3].vector('hook'),
                                      axis=1).max())

    def wind_effect(windy: Trajectory, still: Trajectory) -> dict[str, float]:
        hook = np.linalg.norm(windy.vector('hook') - still.vector('hook'), axis=1)
        com = np.linalg.norm(windy.vector('com') - still.vector('com'), axis=1)
        gust = (windy.t >= GUST_WINDOW_S[0]) & (windy.t <= GUST_WINDOW_S[1])
        before = (windy.t >= 35.0) & (windy.t < GUST_WINDOW_S[0])
        lean = _lean_deg(windy) - _lean_deg(still)
        return {'hook': float(hook.max()), 'com': float(com.max()),
                'lean_mean': float(lean[before].mean()), 'lean_gust': float(lean[gust].max()),
                'drag': float(np.abs(windy['drag_y']).max()),
                'drag_mean': float(windy['drag_y'][before].mean())}

    single = wind_effect(runs['crosswind_gust'], full[1])
    slings = wind_effect(runs['four_slings_crosswind'], runs['four_slings_body_1'])
    lines = ['', '## Beyond the paper', '',
             'Two additions to the model (docs/model.md, "Hook block and four slings" and "Wind '
             'and air drag"), run through the same 50 s cycle with `full` coupling from the '
             'shipped scenarios (config/scenarios).', '',
             '### Yaw on one hook-up point and on four slings', '',
             f'- On one hook-up point body 3 turns about the vertical by up to '
             f'{single_turns:.1f} turns over the cycle (the heading of its x axis; its Bryant '
             f'angle Phi, above, counts {_turns(full[3]):.1f}): nothing holds its yaw. Hung '
             'from a 5 kg '
             f'hook block on four 1.00 m slings to its top corners, its yaw stays within '
             f'{slung_yaw:.0f} deg (body 1 on 0.60 m slings: {cube_yaw:.0f} deg): yaw is '
             'restrained (the corners must rise to turn the box under the block), not held (the '
             'point-like block itself turns freely on the rope).',
             f'- The hook (the block) paths of bodies 1 and 3 on four slings differ by up to '
             f'{gap_slung * 1000:.0f} mm; on one hook-up point (`full`) the hooks differ by '
             f'{gap_single * 1000:.0f} mm. The slings move the pull on the hook away from the '
             "box's centre line, so the shape keeps reaching the hook.", '',
             '### Crosswind and gust', '',
             '10 m/s towards +y (across the boom at the start, along it after the 109 deg slew), '
             'then a 1-cosine gust of 8 m/s from 42 s for 4 s; air drag on the box (C_d 1.05) '
             'and the hook block (a 0.10 m sphere, C_d 0.47).', '',
             'Against the same run in still air: how far the wind moves the hook and the '
             'centre of mass, and how much further the rope leans towards +y (the wind) on '
             'average from 35 to 42 s (the steady value in still-standing conditions is '
             'atan(F_d / (m g)) = 1.9 deg) and at most in the gust (42 to 50 s).', '',
             '| suspension | largest hook shift, mm | largest centre-of-mass shift, mm | '
             'extra lean 35-42 s (mean), deg | in the gust (max), deg | drag, N (max) |',
             '|---|---|---|---|---|---|']
    for label, e in (('one hook-up point', single), ('four slings', slings)):
        lines.append(f"| {label} | {e['hook'] * 1000:.0f} | {e['com'] * 1000:.0f} | "
                     f"{e['lean_mean']:.2f} | {e['lean_gust']:.2f} | {e['drag']:.1f} |")
    lines += ['', f"- The mean wind leans the rope by about {single['lean_mean']:.1f} deg more "
              f"than in still air and shifts the hook by up to {single['hook'] * 1000:.0f} mm "
              f"over the cycle; the gust (drag up to {single['drag']:.0f} N, "
              f"{single['drag'] / (50 * 9.81) * 100:.0f} % of the load's weight) leans it by "
              f"up to {single['lean_gust']:.1f} deg, and the swing it starts outlasts it: only "
              'drag damps it. On four slings the figures are alike '
              f"({slings['lean_mean']:.1f} and {slings['lean_gust']:.1f} deg): the hook block "
              'adds little area.', '',
              '### Figures', '']
    lines += [f'![{f.stem}]({f.relative_to(output)})' for f in made]
    return '\n'.join(lines) + '\n'


def _turns(run: Trajectory) -> float:
    """Net turns of the load about its body z axis (Phi) over a run."""
    return float(abs(run['phi'][-1] - run['phi'][0]) / (2 * np.pi))


def _report_text(comparisons: list[Comparison], results: dict[str, dict[int, Trajectory]],
                 timing: list[str], figures: list[Path], output: Path) -> str:
    spins = {c: _turns(results[c][3]) for c in COUPLINGS}
    spins_cube = {c: _turns(results[c][1]) for c in COUPLINGS}
    lines = ["# The paper's experiment, reproduced", '',
             'Cekus & Kwiaton (2018): three rigid boxes of 50 kg (body 1: 0.5 x 0.5 x 0.5 m; '
             'body 2: 0.8 x 0.5 x 0.3125 m; body 3: 1.6 x 0.5 x 0.15625 m) on the elastic rope '
             '(k = 1e5 N/m, c = 500 N s/m), hook started 0.5 m out from below the tip on the '
             'unstretched 1.5 m rope, through the 50 s duty cycle (slew, luff, telescope, '
             'winch; 10 s each, then 10 s free). Adaptive DOP853, rtol 1e-9, outputs at the '
             "rate_hz grid. `one_way` is the paper's formulation (the hook moves as a particle, "
             'the body hangs from it); `full` is Newton-Euler for body and rope together.', '',
             '## Hook trajectories and attitudes of the three loads', '',
             '| coupling | pair | largest hook distance over the cycle, m | attitude difference '
             'at 10 s, deg | at 50 s, deg |', '|---|---|---|---|---|']
    for comp in comparisons:
        for pair, dist in comp.hook_distance_m.items():
            att = comp.attitude_rad[pair]
            lines.append(f'| {comp.coupling} | {pair[0]}-{pair[1]} | {dist:.3e} | '
                         f'{att[0] * DEG:.1f} | {att[1] * DEG:.1f} |')
    largest = {c.coupling: max(c.hook_distance_m.values()) for c in comparisons}
    one_way, full = largest[Coupling.ONE_WAY], largest[Coupling.FULL]
    att_min = min(a for c in comparisons for v in c.attitude_rad.values() for a in v)
    lines += ['', '## What it shows', '',
              f"- With the paper's `one_way` coupling the hook trajectories of the three loads "
              f"agree to {one_way:.1e} m: the load's shape does not reach the hook, by "
              'construction, so the paper\'s conclusion ("the dimensions of the load do not '
              'affect the trajectory of the suspension point") holds in its own model.',
              f'- With the exact `full` coupling the hook trajectories differ by up to '
              f'{full * 1000:.0f} mm: the body swinging about its hook pulls the hook about, '
              'and the separation starts within the first second, when the rope, inclined by '
              'the initial swing, pulls the level box off its centre of mass. In the exact '
              'model the conclusion does not hold: the shape moves the hook by up to '
              f'{full * 1000:.0f} mm on this cycle.',
              f'- The attitudes of the loads differ in both models (the smallest difference in '
              f"the table is {att_min * DEG:.1f} deg): the paper's second conclusion, that the "
              "shape matters for the load's attitude and so for positioning, stands.",
              '- Yaw is free: a single rope fixed at the centre of the top face puts no torque '
              "about the body's z axis, and nothing here models rope torsion or a hook block, so "
              'the flat body 3 is spun up by the gyroscopic coupling of its two swings '
              '((J_y - J_x) w_x w_y): over the cycle it turns '
              + ', '.join(f'{turns:.1f} times ({c})' for c, turns in spins.items())
              + ', body 1 '
              + ', '.join(f'{turns:.2f} ({c})' for c, turns in spins_cube.items())
              + ' times.', '',
              '## Runs', ''] + [f'    {t}' for t in timing] + ['', '## Figures', '']
    lines += [f'![{f.stem}]({f.relative_to(output)})' for f in figures]
    return '\n'.join(lines) + '\n'
