"""Sway metrics of a recorded and of a replayed bag equal those of the offline run.

A short cycle with rests (slew, luffing, telescope, winch, each followed by 4 s at rest) runs
through the ROS graph (`crane-sim run`: lockstep, recorded); the recorded bag is then played by
the replay node and recorded again. The metrics of the three must agree: the lockstep run
integrates what the offline fixed-step run integrates (the hook within 1e-12 m), and the
replayed bag holds the same messages.
"""
from __future__ import annotations

import signal
import subprocess
from pathlib import Path

import pytest
from conftest import CONFIG, REPO

from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import simulate
from crane_sim.report import metrics

CYCLE = """/**/control_profiles:
  ros__parameters:
    cycle_duration_s: 22.0
    slew: {start_s: [0.0], stop_s: [2.0], peak_velocity: [0.2]}
    luff_cylinder: {start_s: [6.0], stop_s: [7.0], peak_velocity: [0.04]}
    telescope: {start_s: [11.0], stop_s: [12.0], peak_velocity: [0.1]}
    winch: {start_s: [16.0], stop_s: [17.0], peak_velocity: [0.1]}
"""
TOPICS = '[/joint_states, /load/sway, /rope/wrench, /load/hook, /boom/tip, /crane/load_moment]'
"""What metrics reads (crane/load_moment: the least margin and greatest utilisation)."""


def _floats(report: metrics.SwayReport) -> list[dict]:
    return report.to_dict()['windows']


def _agree(a: metrics.SwayReport, b: metrics.SwayReport, rel: float) -> None:
    assert [w.label for w in a.windows] == [w.label for w in b.windows]
    for x, y in zip(_floats(a), _floats(b)):
        for key, value in x.items():
            if isinstance(value, float):
                assert y[key] == pytest.approx(value, rel=rel, abs=1e-9), (x['label'], key)
            elif key != 'notes':
                assert y[key] == value, (x['label'], key)


def test_recorded_and_replayed_bags_give_the_offline_metrics(
        tmp_path: Path, ros_env: dict[str, str], python: str, processes: list) -> None:
    cycle = tmp_path / 'rests.yaml'
    cycle.write_text(CYCLE)
    files = [CONFIG / 'paper_cycle.yaml', cycle]
    run = subprocess.run([python, '-m', 'crane_sim.cli', 'run', *map(str, files), '--output',
                          str(tmp_path / 'run')], env=ros_env, cwd=REPO, capture_output=True,
                         text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]

    scenario = load_scenario(files)
    offline = simulate(scenario.dynamics, scenario.cycle, method='fixed_step')
    expected = metrics.sway_metrics(metrics.signals_from_trajectory(offline, scenario.dynamics))
    assert [w.label for w in expected.windows] == [
        'slew #1', 'luff_cylinder #1', 'telescope #1', 'winch #1', 'after cycle']
    assert all(w.residual_periods >= 1 for w in expected.windows)
    recorded = metrics.sway_metrics(metrics.signals_from_bag(tmp_path / 'run' / 'bag'))
    # The node's tension at a breakpoint is the left limit, the offline run's the right one:
    # equal for the elastic rope. Everything else is the same double arithmetic.
    _agree(expected, recorded, rel=1e-9)

    replayed = tmp_path / 'replayed'
    recorder = subprocess.Popen(
        [python, '-m', 'crane_sim.nodes.recorder', '--ros-args',
         '--params-file', str(CONFIG / 'recorder.yaml'), '-p', f'output:={replayed}',
         '-p', f'topics:={TOPICS}'], env=ros_env, cwd=REPO, text=True)
    processes.append(recorder)
    replay = subprocess.Popen(
        [python, '-m', 'crane_sim.nodes.replay', '--ros-args',
         '--params-file', str(CONFIG / 'replay.yaml'), '-p', f'bag:={tmp_path / "run" / "bag"}',
         '-p', f'topics:={TOPICS}', '-p', 'rate:=4.0', '-p', 'publish_clock:=true',
         '-p', 'wait_for_subscribers_s:=60.0'], env=ros_env, cwd=REPO, text=True)
    processes.append(replay)
    assert replay.wait(300) == 0
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(60) == 0
    # A replayed bag stores no parameters: they are given, as --params does.
    signals = metrics.signals_from_bag(replayed, params=scenario.dynamics)
    assert signals.missing == ()
    _agree(recorded, metrics.sway_metrics(signals), rel=0.0)
    bare = metrics.signals_from_bag(replayed)
    assert any(line.startswith('dynamic factor') for line in bare.missing)
