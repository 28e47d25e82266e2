"""A user's own controller as the user runs it (crane-sim simulate --commander module:attribute
in a subprocess): built once per run, its declared parameters set by -c and params files and
checked as every other parameter, and a controller that raises stops the run with one line,
its traceback in the run's log (and on stderr with --debug)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from crane_sim.control.interface import controller_parameters, parameter
from crane_sim.control.loop import controller_settings
from crane_sim.errors import ParameterError

REPO = Path(__file__).resolve().parents[2]
SLEW = REPO / 'config' / 'benchmarks' / 'rope_mistuned.yaml'
MY_PD = '''
import numpy as np

from crane_sim.control.interface import parameter

BUILT = []


class PD:
    """The reference's rates, the slew's plus kp_sway times the tangential sway; raises at
    t >= fail_at_s."""

    PARAMETERS = (
        parameter('kp_sway', 1.0, 'rad/s per rad', 'slew rate per rad of sway', 0.0, 10.0),
        parameter('fail_at_s', 1e9, 's', 'raise from this time on', 0.0),
    )

    def __init__(self, setup):
        BUILT.append(1)
        print(f'built {len(BUILT)} kp_sway {setup.settings.num("my_pd.kp_sway"):g}',
              flush=True)
        self.kp = setup.settings.num('my_pd.kp_sway')
        self.fail_at = setup.settings.num('my_pd.fail_at_s')

    def command(self, m):
        if m.t_s >= self.fail_at:
            return self.divide(m)
        rates = np.array(m.reference_next.rate)
        rates[0] += self.kp * m.sway[1]
        return rates

    def divide(self, m):
        return 1 / 0
'''


@pytest.fixture
def my_pd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    folder = tmp_path / 'user'
    folder.mkdir()
    (folder / 'my_pd.py').write_text(MY_PD)
    monkeypatch.syspath_prepend(str(folder))
    return folder


def simulate(folder: Path, out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(folder), str(REPO)]
                                        + [p for p in env.get('PYTHONPATH', '').split(
                                            os.pathsep) if p])
    return subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'simulate', str(SLEW),
                           '--output', str(out), '--commander', 'my_pd:PD', '--duration',
                           '0.5', *extra], cwd=folder, env=env, capture_output=True, text=True,
                          timeout=600)


def test_the_controller_is_built_once_with_its_parameter_from_c(my_pd, tmp_path):
    out = simulate(my_pd, tmp_path / 'run', '-c', 'my_pd.kp_sway:=2.5')
    assert out.returncode == 0, out.stderr
    built = [line for line in out.stdout.splitlines() if line.startswith('built')]
    assert built == ['built 1 kp_sway 2.5']


def test_its_parameter_from_a_params_file(my_pd, tmp_path):
    extra = tmp_path / 'mine.yaml'
    extra.write_text('/**/crane_dynamics:\n  ros__parameters:\n    gravity_m_per_s2: 9.81\n'
                     '/**/antisway_controller:\n  ros__parameters:\n    my_pd:\n'
                     '      kp_sway: 4.0\n')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(my_pd), str(REPO)]))
    out = subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'simulate', str(SLEW),
                          str(extra), '--output', str(tmp_path / 'run2'), '--commander',
                          'my_pd:PD', '--duration', '0.5'], cwd=my_pd, env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert 'built 1 kp_sway 4' in out.stdout


@pytest.mark.parametrize('given, said', [
    ('my_pd.kp_sway:=20.0', 'parameter my_pd.kp_sway = 20.0 rad/s per rad: out of range; '
                            'allowed: a number in [0, 10]'),
    ('my_pd.kp_sway:=2', 'parameter my_pd.kp_sway = 2 rad/s per rad: an integer where ROS 2 '
                         'expects a double'),
    ('my_pd.kp:=2.0', 'unknown parameter my_pd.kp = 2.0; known: '),
])
def test_a_bad_parameter_is_one_line_naming_it(my_pd, tmp_path, given, said):
    out = simulate(my_pd, tmp_path / 'run', '-c', given)
    assert out.returncode == 2
    assert out.stderr.count('\n') == 1 and said in out.stderr, out.stderr
    assert 'Traceback' not in out.stderr


def test_a_controller_that_raises_is_one_line_and_its_traceback_in_the_log(my_pd, tmp_path):
    run = tmp_path / 'run'
    out = simulate(my_pd, run, '-c', 'my_pd.fail_at_s:=0.2')
    assert out.returncode == 1
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert ("controller 'my_pd:PD' raised ZeroDivisionError at t = 0.200 s: division by zero"
            in lines[0]) and f'traceback: {run / "run.log"}' in lines[0]
    log = (run / 'run.log').read_text()
    assert 'in divide' in log and 'return 1 / 0' in log     # the controller's own frame
    debug = simulate(my_pd, tmp_path / 'run2', '-c', 'my_pd.fail_at_s:=0.2', '--debug')
    assert debug.returncode == 1 and 'return 1 / 0' in debug.stderr


def test_parameter_records_are_checked_where_they_are_declared(my_pd):
    assert [s.name for s in controller_parameters('my_pd:PD')] == ['my_pd.kp_sway',
                                                                    'my_pd.fail_at_s']
    assert controller_settings([SLEW], {'controller': 'my_pd:PD'}).num('my_pd.kp_sway') == 1.0
    with pytest.raises(ParameterError, match=r'kp = 20.0: out of range; allowed: a number '
                                             r'in \[0, 10\]'):
        parameter('kp', 20.0, '', '', 0.0, 10.0)
    with pytest.raises(ParameterError, match='a default of kind dict'):
        parameter('kp', {}, '')  # type: ignore[arg-type]


def test_the_benchmark_scores_it_beside_raw_zvd_and_feedback(my_pd, tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(my_pd), str(REPO)]))
    out = subprocess.run([sys.executable, str(REPO / 'benchmarks' / 'bench_controllers.py'),
                          '--controller', 'my_pd:PD', '--scenario', 'antisway_demo'],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    rows = [line.split(' | ') for line in out.stdout.splitlines()
            if line.startswith('| antisway_demo')]
    assert [r[2] for r in rows] == ['raw', 'zvd', 'feedback', 'my_pd:PD'] * 2
    # The built-in controllers' figures as docs/control.md tables them (particle, slew #1).
    assert rows[2][3].startswith('slew #1: 0.068 (0.7 %), 3.26, ')
    assert 'slew #1: ' in rows[3][3] and '%' in rows[3][3]
    assert not (tmp_path / 'docs').exists() and 'figure:' not in out.stdout
    bad = subprocess.run([sys.executable, str(REPO / 'benchmarks' / 'bench_controllers.py'),
                          '--controller', 'nowhere:PD'], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600)
    assert bad.returncode == 1 and bad.stderr.count('\n') == 1
    assert "--controller nowhere:PD: antisway_controller: parameter controller = 'nowhere:PD':" \
        ' cannot import it' in bad.stderr


@pytest.mark.parametrize('script', ['benchmarks/bench_controllers.py', 'examples/train_ppo.py',
                                    'benchmarks/bench_envs.py'])
def test_help_says_whole_sentences(script):
    out = subprocess.run([sys.executable, str(REPO / script), '--help'], cwd=REPO,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    description = out.stdout.split('\n\n')[1]
    assert description.rstrip().endswith('.'), description
