"""crane-sim plot's figures (crane_sim.report.figures.run_figures): the files it writes are the
ones docs/metrics.md lists, and the sway figure shows the rope angle that metrics reports."""
from __future__ import annotations

from pathlib import Path

from conftest import CONFIG, REPO

from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import simulate
from crane_sim.report import figures


def test_the_figures_written_are_the_documented_ones(tmp_path: Path) -> None:
    scenario = load_scenario([CONFIG / 'paper_cycle.yaml'], overrides={'load.model': 'particle'})
    run = simulate(scenario.dynamics, scenario.cycle, duration_s=2.0, method='fixed_step')
    written = figures.run_figures({'run': (run, scenario.dynamics.load.size_m)}, tmp_path,
                                  'run', 'run')
    names = [path.name for path in written]
    assert names == ['run_trajectory.png', 'run_bryant_angles.png', 'run_sway.png',
                     'run_tension.png', 'run_stability.png']   # the stability outputs: on
    assert all(path.stat().st_size > 10_000 for path in written)
    doc = (REPO / 'docs' / 'metrics.md').read_text()
    for name in names + ['run_slings.png', 'run_drag.png']:
        assert f'`{name}`' in doc, name
    columns = [column for column, _, _ in figures.SWAY_PANELS]
    assert columns == ['rope_angle', 'sway_radial', 'sway_tangential']
    assert 'rope angle' in figures.SWAY_PANELS[0][1]
