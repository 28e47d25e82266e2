"""The crane on its outriggers (stability.*): the checks of docs/model.md, "The crane on its
outriggers"."""
from __future__ import annotations

import numpy as np
import pytest
from model_helpers import PAPER

from crane_sim.model import outriggers
from crane_sim.model.outputs import OUTPUTS
from crane_sim.model.scenario import load_scenario
from crane_sim.model.system import simulate

STABILITY = OUTPUTS.slice('pad_force').start


def test_worked_value_at_t0_of_the_paper_cycle() -> None:
    # The section's worked value, printed to 5 or 6 significant digits: compared to half a
    # unit of the last printed digit (0.005 N, 5e-6 m).
    sc = load_scenario([PAPER])
    run = simulate(sc.dynamics, sc.cycle, duration_s=0.04)
    row = run.table[0]
    # The rope starts unstretched: T = 0 up to the rounding of the initial hook (2e-11 N).
    assert abs(run['tension'][0]) < 1e-9
    assert row[OUTPUTS.slice('support_load')][0] == pytest.approx(6033.15, abs=0.005)
    np.testing.assert_allclose(row[OUTPUTS.slice('cop')], [-0.15825, -0.00311], atol=5e-6)
    np.testing.assert_allclose(row[OUTPUTS.slice('pad_force')],
                               [1304.16, 1701.98, 1712.42, 1314.60], atol=0.005)
    assert run['tipping_margin'][0] == pytest.approx(0.89689, abs=5e-6)
    assert outriggers.EDGES[int(run['critical_edge'][0]) - 1] == '3-4'
    assert run['tipping_load'][0] == pytest.approx(8367.03, abs=0.005)
    assert abs(run['utilisation'][0]) < 1e-12


@pytest.mark.parametrize('method', ['adaptive', 'fixed_step'])
def test_other_outputs_bit_identical_with_stability_off(method: str) -> None:
    # One-way: switching the outputs off changes no other column by a bit, and leaves the
    # stability columns zero.
    on = load_scenario([PAPER], overrides={'load.coupling': 'full'})
    off = load_scenario([PAPER], overrides={'load.coupling': 'full',
                                            'stability.outputs': False})
    a = simulate(on.dynamics, on.cycle, duration_s=3.0, method=method)
    b = simulate(off.dynamics, off.cycle, duration_s=3.0, method=method)
    np.testing.assert_array_equal(a.table[:, :STABILITY], b.table[:, :STABILITY])
    assert not np.any(b.table[:, STABILITY:])
    assert np.all(a.table[:, OUTPUTS.slice('support_load')] > 0.0)
