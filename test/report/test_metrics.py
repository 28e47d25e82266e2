"""Sway metrics (crane_sim.report.metrics) on runs whose answers are known.

A particle on a rigid rope with the crane at rest is an exact pendulum: its swing keeps the
amplitude theta0 it starts from, its rope tension peaks at the bottom at m g (3 - 2 cos theta0),
and the hook's largest distance from its rest point is the chord 2 l sin(theta0 / 2). A load
hanging at rest on the rope's static stretch has no sway, tension m g, and no offset.
"""
from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import CONFIG, REPO

from crane_sim.bag.reader import BagReader
from crane_sim.bag.writer import BagWriter
from crane_sim.cli import main
from crane_sim.errors import ParameterError
from crane_sim.model.params import DutyCycle
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import simulate
from crane_sim.report import metrics
from crane_sim.runs.offline import write_trajectory_bag
from crane_sim.runs.trajectory import PARAMETERS_KEY, parameters_yaml

L0 = 1.5
ETA = 0.3
THETA0 = math.asin(ETA / L0)
G = 9.81
DURATION_S = 20.0
NS = 1_000_000_000


def _run(overrides: dict[str, object], cycle: DutyCycle | None = None,
         duration: float = DURATION_S, method: str = 'adaptive'):  # type: ignore[no-untyped-def]
    scenario = load_scenario([CONFIG / 'paper_cycle.yaml'], overrides=overrides)
    cycle = cycle or DutyCycle.from_parameters({})          # no pulses: the crane at rest
    run = simulate(scenario.dynamics, cycle, duration_s=duration, method=method)
    assert run.status == 0, run.message
    return scenario, run


@pytest.fixture(scope='module')
def pendulum():  # type: ignore[no-untyped-def]
    """The exact pendulum: particle, rigid rope, crane at rest, 0.3 m out on a 1.5 m rope."""
    return _run({'load.model': 'particle', 'rope.model': 'rigid', 'initial_load.eta_m': ETA})


def test_free_pendulum_residual_sway_is_its_amplitude(pendulum) -> None:  # type: ignore
    scenario, run = pendulum
    report = metrics.sway_metrics(metrics.signals_from_trajectory(run, scenario.dynamics))
    (after,) = report.windows
    assert after.label == 'after cycle' and after.start_s == 0.0 and after.end_s == DURATION_S
    # The period: 2 pi sqrt(l / g) (1 + theta0^2 / 16) to the amplitude term's next order.
    period = 2 * math.pi * math.sqrt(L0 / G) * (1 + THETA0 ** 2 / 16)
    assert report.sway_period_s == pytest.approx(period, rel=2e-3)
    assert after.residual_periods == int(DURATION_S / report.sway_period_s)
    # Envelope: the rigid rope keeps |H - tip| = l to 1e-6 m (1e-6 rad); the parabola through
    # the largest of the 50 Hz samples errs by (omega dt)^4 / 24 ~ 3e-7 of the amplitude
    # (6e-5 deg at most). Measured: 2.8e-7 deg.
    theta0_deg = math.degrees(THETA0)
    assert after.residual_rope_angle_deg == pytest.approx(theta0_deg, abs=1e-5)
    assert after.residual_radial_deg == pytest.approx(theta0_deg, abs=1e-5)   # swings along x
    assert after.residual_tangential_deg == pytest.approx(0.0, abs=1e-9)
    assert after.settle_time_s is None and 'not settled' in after.notes[0]
    # Peak tension at the bottom, sampled within dt / 2 of it: 3 theta^2 / 2 ~ 4e-5 relative.
    assert after.dynamic_factor == pytest.approx(3 - 2 * math.cos(THETA0), rel=1e-4)
    assert after.peak_tension_n == pytest.approx(after.dynamic_factor * 50.0 * G, rel=1e-12)
    assert after.residual_hook_offset_m == pytest.approx(2 * L0 * math.sin(THETA0 / 2),
                                                         rel=1e-5)


def test_free_pendulum_on_the_elastic_rope() -> None:
    """Undamped elastic rope, started on its static stretch: the amplitude is
    asin(eta / (l + m g / k)). The start's tension m g (the swing wants m g cos theta0) sets
    the rope bouncing by 1e-4 m, which modulates the angle by about 1e-5 deg (measured
    7e-6 deg over 20 s)."""
    scenario, run = _run({'load.model': 'particle', 'initial_load.eta_m': ETA,
                          'initial_load.hook_depth': 'static', 'rope.damping_n_s_per_m': 0.0})
    (after,) = metrics.sway_metrics(
        metrics.signals_from_trajectory(run, scenario.dynamics)).windows
    stretch = 50.0 * G / 1.0e5
    theta0_deg = math.degrees(math.asin(ETA / (L0 + stretch)))
    assert after.residual_rope_angle_deg == pytest.approx(theta0_deg, abs=5e-5)


def test_settle_time_is_zero_below_the_threshold(pendulum) -> None:  # type: ignore
    scenario, run = pendulum
    signals = metrics.signals_from_trajectory(run, scenario.dynamics)
    above = metrics.sway_metrics(signals, threshold_deg=math.degrees(THETA0) + 0.01)
    assert above.windows[0].settle_time_s == 0.0
    with pytest.raises(ParameterError, match='threshold_deg'):
        metrics.sway_metrics(signals, threshold_deg=0.0)


def test_envelope_of_a_sampled_sinusoid_is_its_amplitude() -> None:
    t = np.arange(0.0, 10.0, 0.02)
    for phase in (0.0, 0.3, 1.1):
        x = 0.2 * np.cos(2 * math.pi * t / 2.5 + phase)
        env = metrics.envelope(t, x, 2.5)
        assert len(env) == 3
        # The parabola's error: (omega dt)^4 / 24 of the amplitude at most.
        assert np.max(np.abs(env - 0.2)) < 0.2 * (2 * math.pi / 2.5 * 0.02) ** 4 / 24 * 1.01
    # A decaying swing: one value per period, each the period's largest |x|.
    x = np.exp(-t / 5) * np.sin(2 * math.pi * t / 2.5)
    env = metrics.envelope(t, x, 2.5)
    assert np.all(np.diff(env) < 0)


@pytest.mark.parametrize('load', ['particle', 'full'])
def test_load_at_rest_has_no_sway(load: str) -> None:
    overrides: dict[str, object] = {'initial_load.eta_m': 0.0,
                                    'initial_load.hook_depth': 'static'}
    if load == 'particle':
        overrides['load.model'] = 'particle'
    else:
        overrides['load.coupling'] = 'full'
    scenario, run = _run(overrides, duration=10.0)
    (after,) = metrics.sway_metrics(
        metrics.signals_from_trajectory(run, scenario.dynamics)).windows
    for value in (after.residual_rope_angle_deg, after.residual_radial_deg,
                  after.residual_tangential_deg):
        assert value == pytest.approx(0.0, abs=1e-9)
    assert after.settle_time_s == 0.0
    assert after.dynamic_factor == pytest.approx(1.0, abs=1e-9)
    assert after.residual_hook_offset_m == pytest.approx(0.0, abs=1e-9)


def test_motions_are_the_pulses_of_the_paper_cycle() -> None:
    scenario = load_scenario([CONFIG / 'paper_cycle.yaml'])
    run = simulate(scenario.dynamics, scenario.cycle, method='fixed_step')
    signals = metrics.signals_from_trajectory(run, scenario.dynamics)
    found = metrics.find_motions(signals.t_s, signals.rates)
    assert [(m.actuator, m.start_s, m.stop_s) for m in found] == [
        ('slew', 0.0, 10.0), ('luff_cylinder', 10.0, 20.0), ('telescope', 20.0, 30.0),
        ('winch', 30.0, 40.0)]
    report = metrics.sway_metrics(signals)
    assert [w.label for w in report.windows] == [
        'slew #1', 'luff_cylinder #1', 'telescope #1', 'winch #1', 'after cycle']
    for window in report.windows[:3]:     # back to back: no rest after the first three
        assert window.residual_rope_angle_deg is None
        assert 'no residual window' in window.notes[0]
        assert window.peak_rope_angle_deg is not None and window.peak_rope_angle_deg > 10.0
    winch, after = report.windows[3:]
    assert winch.residual_rope_angle_deg == after.residual_rope_angle_deg
    assert winch.residual_periods == 3        # 10 s of rest, period about 3.1 s
    assert winch.peak_tension_n >= after.peak_tension_n


@pytest.fixture(scope='module')
def rest_cycle(tmp_path_factory):  # type: ignore[no-untyped-def]
    """Slew 0-3 s, then 7 s of rest; the winch 10-12 s, then 8 s of rest; as an offline bag."""
    cycle = DutyCycle.from_parameters({
        'cycle_duration_s': 20.0, 'slew.start_s': [0.0], 'slew.stop_s': [3.0],
        'slew.peak_velocity': [0.2], 'winch.start_s': [10.0], 'winch.stop_s': [12.0],
        'winch.peak_velocity': [0.1]})
    scenario, run = _run({'load.coupling': 'full', 'initial_load.eta_m': 0.0,
                          'initial_load.hook_depth': 'static'}, cycle, duration=20.0)
    folder = tmp_path_factory.mktemp('metrics')
    bag = write_trajectory_bag(folder / 'bag', scenario.dynamics, run, custom_data={
        PARAMETERS_KEY: parameters_yaml(scenario.parameters)})
    return scenario, run, folder, bag


def test_bag_and_trajectory_give_the_same_metrics(rest_cycle) -> None:  # type: ignore
    scenario, run, _, bag = rest_cycle
    direct = metrics.sway_metrics(metrics.signals_from_trajectory(run, scenario.dynamics))
    signals = metrics.signals_from_bag(bag)
    assert signals.missing == ()
    from_bag = metrics.sway_metrics(signals)
    assert [w.label for w in direct.windows] == ['slew #1', 'winch #1', 'after cycle']
    slew = direct.windows[0]
    assert (slew.start_s, slew.stop_s, slew.end_s) == (0.0, 3.0, 10.0)
    assert slew.residual_rope_angle_deg > 1.0 and slew.residual_periods == 2
    for a, b in zip(direct.to_dict()['windows'], from_bag.to_dict()['windows']):
        for key, value in a.items():
            if isinstance(value, float):
                # The bag's tension is |rope/wrench|, rebuilt from doubles: rounding only.
                assert b[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
            else:
                assert b[key] == value, key


def _copy_without(source: Path, target: Path, drop: set[str], keep_params: bool) -> Path:
    """A copy of a bag without some topics (and, if asked, without the stored parameters)."""
    with BagReader(source) as reader:
        custom = dict(reader.metadata.custom_data) if keep_params else {}
        with BagWriter(target, custom_data=custom) as out:
            ids = {t.name: out.add_topic(t.name, t.msgtype) for t in reader.topics
                   if t.name not in drop}
            for msg in reader.messages(topics=list(ids)):
                out.write(ids[msg.topic], msg.log_time_ns, msg.cdr)
    return target


def test_cli_says_what_it_cannot_compute(rest_cycle, tmp_path: Path) -> None:  # type: ignore
    _, _, folder, bag = rest_cycle
    bare = _copy_without(bag, tmp_path / 'bare', {'/load/sway', '/rope/wrench'}, False)
    out = subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'metrics', str(bare),
                          '--json', str(tmp_path / 'm.json')], cwd=REPO,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert 'nan' not in out.stdout.lower()
    cannot = [line for line in lines if line.startswith('cannot compute')]
    assert any('sway angles' in line and '/load/sway' in line for line in cannot)
    assert any('tension' in line and '/rope/wrench' in line for line in cannot)
    assert any(PARAMETERS_KEY in line for line in cannot)
    data = json.loads((tmp_path / 'm.json').read_text(), parse_constant=pytest.fail)
    (report,) = data
    assert all(w['residual_rope_angle_deg'] is None and w['dynamic_factor'] is None
               for w in report['windows'])
    assert report['windows'][0]['label'] == 'slew #1'


def test_cli_on_a_run_folder(rest_cycle, capsys) -> None:  # type: ignore
    _, _, folder, _ = rest_cycle
    assert main(['metrics', str(folder), '--threshold-deg', '0.5']) == 0
    text = capsys.readouterr().out
    assert 'slew #1' in text and 'winch #1' in text and 'after cycle' in text
    assert 'cannot compute' not in text and 'nan' not in text.lower()


def test_cli_refuses_bad_input_in_one_line(tmp_path: Path, capsys) -> None:  # type: ignore
    assert main(['metrics', str(tmp_path / 'nothing')]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count('\n') == 0 and 'does not exist' in err
    (tmp_path / 'empty').mkdir()
    assert main(['metrics', str(tmp_path / 'empty')]) == 2
    assert 'holds no bag' in capsys.readouterr().err


def test_metrics_import_no_rclpy() -> None:
    code = 'import sys, crane_sim.report.metrics; print("rclpy" in sys.modules)'
    out = subprocess.run([sys.executable, '-c', code], cwd=REPO, capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == 'False'


def test_explicit_windows_measure_a_run_whose_command_is_never_zero(pendulum) -> None:  # type: ignore
    """A feedback controller commanding the slew all along (here a small constant rate over
    the exact pendulum's swing) makes one motion with no residual window; explicit windows
    measure the swing: amplitude theta0 in each."""
    scenario, run = pendulum
    signals = metrics.signals_from_trajectory(run, scenario.dynamics)
    rates = np.zeros_like(signals.rates)
    rates[:, 0] = 1e-3
    closed = dataclasses.replace(signals, rates=rates)
    (slew, after) = metrics.sway_metrics(closed).windows
    assert (slew.label, slew.start_s, slew.stop_s) == ('slew #1', 0.0, DURATION_S)
    assert slew.residual_rope_angle_deg is None and after.residual_rope_angle_deg is None
    report = metrics.sway_metrics(closed, windows=[(0.0, 10.0), (10.0, 20.0)])
    assert [w.label for w in report.windows] == ['0:10 s', '10:20 s']
    theta0_deg = math.degrees(THETA0)
    for w in report.windows:
        # As test_free_pendulum_residual_sway_is_its_amplitude: within 1e-5 deg.
        assert w.residual_rope_angle_deg == pytest.approx(theta0_deg, abs=1e-5)
        # The peak is the largest 50 Hz sample: within theta0 (omega dt)^2 / 8 = 4e-3 deg
        # below the amplitude (omega = 2.56 rad/s).
        assert theta0_deg - 4e-3 < w.peak_rope_angle_deg <= theta0_deg + 1e-5
        assert w.residual_periods == int(10.0 / report.sway_period_s)
        assert w.dynamic_factor == pytest.approx(3 - 2 * math.cos(THETA0), rel=1e-4)
    one = metrics.window_metrics(closed, 0.0, 10.0)
    assert one.residual_rope_angle_deg == report.windows[0].residual_rope_angle_deg
    for bad in [(5.0, 2.0), (0.0, 99.0), (3.0, 3.0)]:
        with pytest.raises(ParameterError, match=rf'--window {bad[0]:g}:{bad[1]:g} s: allowed'):
            metrics.sway_metrics(closed, windows=[bad])


def test_at_rest_below_a_fraction_of_the_largest_rate(pendulum) -> None:  # type: ignore
    """A slew at 0.2 rad/s for 3 s, then corrections of 2 mrad/s: with rest_fraction 0.05
    (10 mrad/s) the corrections are rest, and the swing after the slew is its residual."""
    scenario, run = pendulum
    signals = metrics.signals_from_trajectory(run, scenario.dynamics)
    t = signals.t_s
    rates = np.zeros_like(signals.rates)
    rates[:, 0] = np.where(t < 3.0 - 1e-9, 0.2, 2e-3 * np.sin(t))
    closed = dataclasses.replace(signals, rates=rates)
    assert [(m.start_s, m.stop_s) for m in metrics.find_motions(t, rates)] == [(0.0, 20.0)]
    found = metrics.find_motions(t, rates, rest_fraction=0.05)
    assert [(m.actuator, m.start_s, m.stop_s) for m in found] == [('slew', 0.0, 3.0)]
    slew = metrics.sway_metrics(closed, rest_fraction=0.05).windows[0]
    assert slew.residual_rope_angle_deg == pytest.approx(math.degrees(THETA0), abs=1e-5)
    with pytest.raises(ParameterError, match=r'rest_fraction = 1\.0: allowed'):
        metrics.find_motions(t, rates, rest_fraction=1.0)


def test_motions_read_the_stamps_not_the_log_times(rest_cycle, tmp_path: Path) -> None:  # type: ignore
    """The same messages logged in reverse order of their stamps, and with the first 0.1 s
    logged at 0.1 s: the same metrics, to the bit."""
    _, _, _, bag = rest_cycle
    expected = metrics.sway_metrics(metrics.signals_from_bag(bag)).to_dict()
    for name, log_time in (('reversed', lambda ns: 20 * NS - ns),
                           ('late', lambda ns: max(ns, NS // 10))):
        with BagReader(bag) as reader, BagWriter(
                tmp_path / name, custom_data=dict(reader.metadata.custom_data)) as out:
            ids = {t.name: out.add_topic(t.name, t.msgtype) for t in reader.topics}
            for msg in reader.messages():
                out.write(ids[msg.topic], log_time(msg.log_time_ns), msg.cdr)
        report = metrics.sway_metrics(metrics.signals_from_bag(tmp_path / name)).to_dict()
        assert report['windows'] == expected['windows'], name
        assert report['windows'][0]['start_s'] == 0.0


def test_cli_windows_rest_and_parameter_overrides(rest_cycle, tmp_path: Path,
                                                   capsys) -> None:  # type: ignore
    _, _, _, bag = rest_cycle
    out = tmp_path / 'm.json'
    assert main(['metrics', str(bag), '--window', '3:10', '--window', '12:20', '--json',
                 str(out)]) == 0
    windows = json.loads(out.read_text())[0]['windows']
    assert [w['label'] for w in windows] == ['3:10 s', '12:20 s']
    assert main(['metrics', str(bag), '--window', '12:20', '-p', 'load.mass_kg:=100.0',
                 '--json', str(out)]) == 0
    heavier = json.loads(out.read_text())[0]['windows'][0]
    # The same tension over twice the weight m g: half the dynamic factor.
    assert heavier['dynamic_factor'] == pytest.approx(windows[1]['dynamic_factor'] / 2,
                                                      rel=1e-12)
    capsys.readouterr()
    assert main(['metrics', str(bag), '--window', '12-20']) == 2
    assert "--window '12-20': allowed: START:END" in capsys.readouterr().err


def test_stability_metrics_are_the_extremes_of_margin_and_utilisation(rest_cycle,
                                                                       tmp_path) -> None:  # type: ignore
    """With the stability outputs (the default), the whole run's and each window's least
    margin and greatest utilisation are the extremes of the run's columns over the same
    samples, with their times and edges, from the bag (crane/load_moment) as from the
    Trajectory; the CLI prints them and the JSON holds them; a bag without crane/load_moment
    gets none."""
    scenario, run, _, bag = rest_cycle
    signals = metrics.signals_from_bag(bag)
    report = metrics.sway_metrics(signals)
    whole = report.stability
    assert whole is not None
    k = int(np.argmin(run['tipping_margin']))
    assert (whole.least_margin_m, whole.least_margin_s) == (run['tipping_margin'][k], run.t[k])
    assert whole.least_margin_edge == {1: '1-2', 2: '2-3', 3: '3-4', 4: '4-1'}[
        int(run['critical_edge'][k])]
    j = int(np.argmax(run['utilisation']))
    assert (whole.greatest_utilisation, whole.greatest_utilisation_s) == (
        run['utilisation'][j], run.t[j])
    for window in report.windows:
        inside = (run.t >= window.start_s - 1e-9) & (run.t <= window.end_s + 1e-9)
        assert window.least_margin_m == run['tipping_margin'][inside].min(), window.label
        assert window.greatest_utilisation == run['utilisation'][inside].max(), window.label
    # The paper's crane with box 1: far from tipping, a small share of the rated load.
    assert 0.3 < whole.least_margin_m < 0.9 and 0.0 < whole.greatest_utilisation < 0.5
    direct = metrics.sway_metrics(metrics.signals_from_trajectory(run, scenario.dynamics))
    assert direct.to_dict()['stability'] == report.to_dict()['stability']
    out = subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'metrics', str(bag), '--json',
                          str(tmp_path / 'm.json')], cwd=REPO, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    row = next(line for line in out.stdout.splitlines() if line.startswith('whole run'))
    assert f'{whole.least_margin_m:.4f}' in row and f'{whole.greatest_utilisation:.4f}' in row
    (data,) = json.loads((tmp_path / 'm.json').read_text(), parse_constant=pytest.fail)
    assert data['stability']['least_margin_m'] == whole.least_margin_m
    bare = _copy_without(bag, tmp_path / 'bare', {'/crane/load_moment'}, True)
    assert metrics.sway_metrics(metrics.signals_from_bag(bare)).stability is None


def test_plot_draws_the_pad_forces_and_the_margin(rest_cycle, tmp_path, capsys) -> None:  # type: ignore
    """crane-sim plot of a bag with the stability outputs writes run_stability.png (the four
    pad forces, the margin, the utilisation over time) and names it; of one without, not."""
    _, _, _, bag = rest_cycle
    assert main(['plot', str(bag), '--output', str(tmp_path / 'with')]) == 0
    figure = tmp_path / 'with' / 'run_stability.png'
    assert f'figure: {figure}' in capsys.readouterr().out
    import matplotlib.image
    height, width, _ = matplotlib.image.imread(figure).shape
    assert (width, height) == (990, 814)   # 9 x 7.4 in at 110 dpi
    off = tmp_path / 'off'
    assert main(['plot', str(bag), '--output', str(off), '-p', 'stability.outputs:=false']) == 0
    assert (off / 'run_sway.png').is_file() and not (off / 'run_stability.png').exists()
