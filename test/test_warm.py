"""`python -m crane_sim.warm` (run by scripts/bootstrap.sh) builds the compiled core's cache
once, so that a user's first run compiles nothing (issue 26: the first `crane-sim simulate
--commander trajectory` took 16 s against 0.06 s after, crane_dynamics was silent for 30 s);
a node that must compile says so in its log, with the time it takes."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO

PAPER = REPO / 'config' / 'paper_cycle.yaml'
FOUR = REPO / 'config' / 'trajectories' / 'four_joints.yaml'


def cache_files(cache: Path) -> dict[str, float]:
    """Every file of the cache with its modification time (a compilation adds or rewrites)."""
    return {str(p.relative_to(cache)): p.stat().st_mtime for p in cache.rglob('*')
            if p.is_file()}


def with_cache(env: dict[str, str], cache: Path) -> dict[str, str]:
    env = dict(env, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(REPO))
    env.pop('NUMBA_DISABLE_JIT', None)
    return env


@pytest.fixture(scope='module')
def warm_cache(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """A cache built from empty by python -m crane_sim.warm, and what it printed."""
    cache = tmp_path_factory.mktemp('numba')
    out = subprocess.run([sys.executable, '-m', 'crane_sim.warm'],
                         env=with_cache(dict(os.environ), cache), cwd=REPO,
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stdout + out.stderr
    return cache, out.stdout


def test_warm_builds_the_cache_once(warm_cache: tuple[Path, str]) -> None:
    cache, printed = warm_cache
    assert printed.startswith('crane_sim.warm: compiling the numba core into ')
    for what in ('crane-sim simulate (adaptive)', 'crane-sim simulate --method fixed_step',
                 'crane-sim simulate --commander trajectory', 'crane_dynamics'):
        assert f'  {what}' in printed, printed
    (marker,) = cache.glob('core-*/warm.json')
    assert any(cache.rglob('*.nbi'))
    again = subprocess.run([sys.executable, '-m', 'crane_sim.warm'],
                           env=with_cache(dict(os.environ), cache), cwd=REPO,
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0
    assert again.stdout == f'crane_sim.warm: the compiled core is cached already ({marker})\n'


def test_a_first_run_after_warm_compiles_nothing(warm_cache: tuple[Path, str],
                                                 tmp_path: Path) -> None:
    cache, _ = warm_cache
    before = cache_files(cache)
    for i, extra in enumerate(([], ['--commander', 'trajectory', '--trajectory', str(FOUR)],
                               ['--method', 'fixed_step', '--duration', '5'])):
        out = subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'simulate', str(PAPER),
                              '--output', str(tmp_path / f'run{i}'), *extra],
                             env=with_cache(dict(os.environ), cache), cwd=REPO,
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 0, out.stdout + out.stderr
    # Nothing compiled: no kernel added to the cache or rewritten in it.
    assert cache_files(cache) == before


def _dynamics_log(env: dict[str, str], tmp_path: Path) -> str:
    """crane_dynamics run to stop_at_s = 0.2 s (free running); its log."""
    proc = subprocess.Popen(
        [sys.executable, '-m', 'crane_sim.nodes.dynamics', '--ros-args', '--params-file',
         str(PAPER), '-p', 'real_time_factor:=0.0', '-p', 'stop_at_s:=0.2'],
        env=env, cwd=REPO, text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    lines = []
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line)
            if 'reached stop_at_s' in line:
                break
    finally:
        proc.send_signal(2)
        proc.wait(60)
    return ''.join(lines)


def test_the_node_says_when_it_compiles(warm_cache: tuple[Path, str], tmp_path: Path,
                                        ros_env: dict[str, str]) -> None:
    cache, _ = warm_cache
    # Warm: nothing compiles, nothing said, nothing added to the cache.
    before = cache_files(cache)
    log = _dynamics_log(with_cache(ros_env, cache), tmp_path)
    assert 'reached stop_at_s' in log, log
    assert 'compiling' not in log, log
    assert cache_files(cache) == before
    # Not built by crane_sim.warm (its marker gone): the node says it compiles, and how long.
    cold = tmp_path / 'cold'
    shutil.copytree(cache, cold)
    for marker in cold.glob('core-*/warm.json'):
        marker.unlink()
    log = _dynamics_log(with_cache(ros_env, cold), tmp_path)
    assert 'reached stop_at_s' in log, log
    notice = [line for line in log.splitlines() if 'compiling the numba core' in line]
    assert len(notice) == 1, log
    assert ' s before the first step' in notice[0] and 'python -m crane_sim.warm' in notice[0]


def test_warm_takes_no_arguments() -> None:
    out = subprocess.run([sys.executable, '-m', 'crane_sim.warm', '--output', 'x'],
                         capture_output=True, text=True, timeout=120, cwd=REPO)
    assert out.returncode == 2
    assert 'unrecognized arguments: --output x' in out.stderr and 'Traceback' not in out.stderr
    shown = subprocess.run([sys.executable, '-m', 'crane_sim.warm', '--help'],
                           capture_output=True, text=True, timeout=120, cwd=REPO)
    assert shown.returncode == 0 and shown.stdout.startswith('usage: python -m crane_sim.warm')
