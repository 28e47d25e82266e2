"""A failed offline run (here: a rigid rope that would have to push) leaves a bag and a CSV
that end at the last good step, with the failure's time and reason in the bag's metadata; bag
export and plot of that bag say it is a failed run and exit with status 1."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import CONFIG

from crane_sim.bag.reader import BagReader
from crane_sim.cli import main
from crane_sim.runs.offline import FAILURE_KEY

# l'' = 1.0 m/s / 0.05 s = 20 m/s^2 > g from t = 0.5 s: the rigid rope would push at 0.5 s
# (drives beyond the default max_accel.*: the winch's 2 m/s^2 keeps l'' below g).
PUSHING = """/**/crane_dynamics:
  ros__parameters:
    max_accel: {slew_rad_per_s2: 10.0, luff_cylinder_m_per_s2: 10.0, telescope_m_per_s2: 10.0,
                winch_m_per_s2: 30.0}
    rope: {model: rigid}
    load: {model: particle}
    initial_load: {eta_m: 0.0}
/**/control_profiles:
  ros__parameters:
    ramp_time_s: 0.05
    winch: {start_s: [0.5], stop_s: [1.5], peak_velocity: [1.0]}
"""
FAILURE_S = 0.5


@pytest.fixture(scope='module')
def failed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    folder = tmp_path_factory.mktemp('failed')
    (folder / 'push.yaml').write_text(PUSHING)
    rc = main(['simulate', str(CONFIG / 'paper_cycle.yaml'), str(folder / 'push.yaml'),
               '--output', str(folder / 'out'), '--csv', '--duration', '2.0'])
    return folder / 'out', rc


def test_simulate_says_it_failed_and_keeps_the_good_steps(failed: tuple[Path, int]) -> None:
    out, rc = failed
    assert rc == 1
    with BagReader(out / 'bag') as reader:
        failure = yaml.safe_load(reader.metadata.custom_data[FAILURE_KEY])
        stamps = sorted(m.log_time_ns for m in reader.messages(topics=['/clock']))
    assert failure['time_s'] == FAILURE_S
    assert 'push' in failure['reason'] and 't = 0.500000 s' in failure['reason']
    # 50 Hz: the last good step is 0.48 s; the failing step at 0.5 s is not in the bag.
    assert stamps[-1] == 480_000_000 and len(stamps) == 25
    csv = np.genfromtxt(out / 'trajectory.csv', delimiter=',', names=True)
    assert csv['t_s'][-1] == pytest.approx(0.48) and len(csv) == 25
    assert np.all(csv['tension'] > 0.0)


@pytest.mark.parametrize('tool', ['export', 'plot'])
def test_export_and_plot_say_the_run_failed(failed: tuple[Path, int], tool: str,
                                           tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    out, _ = failed
    capsys.readouterr()
    argv = (['bag', 'export', str(out / 'bag'), '--csv', str(tmp_path / 'x.csv')]
            if tool == 'export' else ['plot', str(out / 'bag'), '--output', str(tmp_path)])
    assert main(argv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'failed run' in err[0] and 't = 0.500000 s' in err[0], err
