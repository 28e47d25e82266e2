"""crane-sim cosim: the crane FMU and the commander FMU on the Open Simulation Platform
(libcosimpy), run in a child process (libcosim loads the FMUs into it)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import CONFIG, REPO

from crane_sim.fmu.cosim import read_cosim_csv
from crane_sim.model.commanded import simulate_commands
from crane_sim.model.scenario import load_scenario

RATES = ('slew_rate', 'luff_cylinder_rate', 'telescope_rate', 'winch_rate')


@pytest.fixture(scope='module')
def cosim(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('cosim')
    child = subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'cosim',
                            str(CONFIG / 'cosim' / 'OspSystemStructure.xml'), '--output',
                            str(out)], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert child.returncode == 0, child.stdout[-2000:] + child.stderr[-4000:]
    return out


def test_writes_csv_and_figures(cosim: Path) -> None:
    for name in ('cosim.csv', 'crane.fmu', 'commander.fmu', 'OspSystemStructure.xml',
                 'figures/commands_sway.png', 'figures/hook_path.png'):
        assert (cosim / name).stat().st_size > 0, name


def test_coupled_run_is_the_offline_run_of_the_rates_received(cosim: Path) -> None:
    """libcosim passes the commander's rates at t_k to the crane, which holds them over
    [t_k, t_k+1]: its rate outputs after each step are the commander's output one step
    earlier, and the offline run of those rates held gives the same hook, to 1e-9 m."""
    run = read_cosim_csv(cosim / 'cosim.csv')
    v = run.values
    assert run.t_s[0] == 0.0 and len(run.t_s) == 1501
    assert np.allclose(np.diff(run.t_s), 0.02, rtol=0, atol=1e-12) and run.t_s[-1] == 30.0
    received = np.column_stack([v[f'crane.{name}'] for name in RATES])[1:]
    sent = v['commander.command.slew_rad_per_s'][1:]
    assert np.array_equal(received[1:, 0], sent[:-1])
    assert received[:, 0].max() == pytest.approx(0.2) and np.all(received[:, 1:] == 0.0)
    scenario = load_scenario([CONFIG / 'antisway_demo.yaml'],
                             overrides={'integrator.method': 'fixed_step'})
    t_ns = np.round((run.t_s[1:] - 0.02) * 1e9).astype(np.int64)
    ref = simulate_commands(scenario.dynamics, t_ns, received, hold=True, duration_s=30.0)
    hook = np.column_stack([v[f'crane.hook_{c}'] for c in 'xyz'])
    # Row 0 is t = 0, the initial state: the offline run's first row.
    assert np.abs(hook - ref.vector('hook')).max() < 1e-9


def test_the_commander_sends_the_shaped_slew(cosim: Path) -> None:
    """The commander's slew is config/cosim/commander.yaml's pulse shaped by ZVD: the same
    travel (0.2 rad/s over 10 s less a ramp: 1.9 rad) spread over longer than the pulse."""
    v = read_cosim_csv(cosim / 'cosim.csv').values
    sent = v['commander.command.slew_rad_per_s']
    assert np.sum(sent) * 0.02 == pytest.approx(1.9, abs=0.01)
    moving = np.flatnonzero(sent > 1e-9)
    assert (moving[-1] - moving[0]) * 0.02 > 10.5


def test_one_default_crane(cosim: Path) -> None:
    """--params' default is one file everywhere: crane-sim cosim --help, docs/fmu.md, the
    structure's comment and the FMU it built (its resources hold that params file)."""
    import zipfile

    from crane_sim.fmu.cosim import DEFAULT_CRANE
    shown = subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'cosim', '--help'],
                           cwd=REPO, capture_output=True, text=True, timeout=120).stdout
    assert f'config/{DEFAULT_CRANE}' in ' '.join(shown.split())
    assert 'paper_cycle' not in shown
    docs = (REPO / 'docs' / 'fmu.md').read_text()
    assert f'`--params`, default config/{DEFAULT_CRANE}' in ' '.join(docs.split())
    xml = (CONFIG / 'cosim' / 'OspSystemStructure.xml').read_text()
    assert f'config/{DEFAULT_CRANE}' in xml and 'paper_cycle' not in xml
    with zipfile.ZipFile(cosim / 'crane.fmu') as z:
        params = [n for n in z.namelist() if n.startswith('resources/params_')]
    assert params == [f'resources/params_1_{DEFAULT_CRANE}']
