"""The kernels' scratch arrays and borrowed views (crane_sim.model._jit): stack arrays that
are zeroed at every request, views that write through to their array, and numpy's error
model (a division by zero gives inf or nan instead of raising)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

from crane_sim.model._jit import borrow, local, local_matrix, njit
from crane_sim.model.rope import rope_state


@njit
def _fill_and_sum(n):  # type: ignore[no-untyped-def]
    """Each pass asks for fresh scratch, sums what it finds there, then dirties it."""
    found = 0.0
    for k in range(n):
        v = local(3)
        m = local_matrix(2, 3)
        found += v.sum() + m.sum()
        for i in range(3):
            v[i] = k + 1.0
            m[1, i] = 2.0 * v[i]
    return found, m.shape[0], m.shape[1], v[2], m[1, 2]


@njit
def _through(a):  # type: ignore[no-untyped-def]
    b = borrow(a)
    rows = b[1]
    for i in range(rows.shape[0]):
        rows[i] = 10.0 * i
    return b.sum()


def test_scratch_is_zeroed_at_every_request_and_has_the_asked_shape() -> None:
    found, rows, cols, last_v, last_m = _fill_and_sum(5)
    assert found == 0.0
    assert (rows, cols) == (2, 3)
    assert (last_v, last_m) == (5.0, 10.0)


def test_a_borrowed_view_reads_and_writes_its_array() -> None:
    a = np.ones((3, 4))
    total = _through(a)
    np.testing.assert_array_equal(a[1], [0.0, 10.0, 20.0, 30.0])
    assert total == a.sum() == 8.0 + 60.0


def test_a_division_by_zero_gives_nan_not_an_exception() -> None:
    u, rel_vel = np.zeros(3), np.zeros(3)
    dist, _, stretch, _ = rope_state(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), 1.0,
                                     0.0, u, rel_vel)
    assert dist == 0.0 and stretch == -1.0
    assert np.isnan(u).all()   # 0 / 0: the step that meets it fails as FAIL_NAN


ASAN = Path('/usr/lib/x86_64-linux-gnu/libasan.so.8')
STDCXX = Path('/lib/x86_64-linux-gnu/libstdc++.so.6')


@pytest.mark.parametrize('method', ['adaptive', 'fixed_step'])
def test_integrators_touch_no_freed_memory(method: str, tmp_path: Path) -> None:
    """`crane-sim simulate` of 0.5 s under AddressSanitizer (its malloc in place of Python's
    and numba's): no heap-use-after-free. Before, run_adaptive and run_fixed borrowed their
    own scratch arrays as those arrays' last use, so numba freed them before the integrator
    wrote into them (ASan: heap-use-after-free at the first step; the heap corruption behind
    the FMU master's abort at exit, issue 27)."""
    if not ASAN.exists():
        pytest.skip(f'{ASAN} not installed (apt-get install libasan8)')
    env = dict(os.environ, PYTHONMALLOC='malloc', ASAN_OPTIONS='detect_leaks=0',
               LD_PRELOAD=f'{ASAN} {STDCXX}')
    child = subprocess.run([sys.executable, '-m', 'crane_sim.cli', 'simulate',
                            str(REPO / 'config' / 'paper_cycle.yaml'), '--method', method,
                            '--duration', '0.5', '--output', str(tmp_path / 'run')],
                           cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert 'AddressSanitizer' not in child.stderr, child.stderr[-3000:]
    assert child.returncode == 0, child.stderr[-3000:]
