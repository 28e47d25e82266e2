"""The kernels' scratch arrays and borrowed views (crane_sim.model._jit): stack arrays that
are zeroed at every request, views that write through to their array, and numpy's error
model (a division by zero gives inf or nan instead of raising)."""
from __future__ import annotations

import numpy as np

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
