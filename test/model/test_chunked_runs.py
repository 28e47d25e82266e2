"""Offline runs integrate in pieces of bounded wall time (so that Ctrl-C is seen between them):
the pieces must join exactly, so that the result is the run integrated in one call, bit for
bit, whatever the pieces' sizes."""
from __future__ import annotations

import numpy as np
import pytest
from model_helpers import PAPER

from crane_sim.model import kernels as kn
from crane_sim.model import system
from crane_sim.model.enums import Method, Orientation
from crane_sim.model.profiles import cycle_segments
from crane_sim.model.scenario import load_scenario
from crane_sim.timebase import to_ns

DURATION_S = 12.0   # the slew pulse and the start of the luffing pulse: breakpoints inside


def one_call(method: str, load_model: str) -> system.Trajectory:
    """The run as one call of the integrator over every output time."""
    sc = load_scenario([PAPER], overrides={'load.model': load_model})
    params = sc.dynamics
    end_ns = to_ns(DURATION_S)
    t_ns = np.arange(0, end_ns + 1, params.step_ns, dtype=np.int64)
    segs = cycle_segments(sc.cycle, params.q0, end_ns)
    p = system.parameter_vector(params)
    status, rows, states, auxes, _ = system.integrate(
        params, p, system.initial_state(params), t_ns, segs, Method.from_text(method))
    assert status == kn.OK and rows == len(t_ns)
    table = system.output_table(t_ns, states, auxes, segs, p,
                                unwrap=params.load.orientation is Orientation.QUATERNION)
    return system.Trajectory(t_ns, table)


@pytest.mark.parametrize('method, load_model', [('adaptive', 'rigid_body'),
                                                ('fixed_step', 'rigid_body'),
                                                ('adaptive', 'particle')])
def test_pieces_join_exactly(method: str, load_model: str,
                             monkeypatch: pytest.MonkeyPatch) -> None:
    whole = one_call(method, load_model)
    sc = load_scenario([PAPER], overrides={'load.model': load_model})
    default = system.simulate(sc.dynamics, sc.cycle, duration_s=DURATION_S, method=method)
    monkeypatch.setattr(system, 'CHUNK_WALL_S', 0.0)   # every piece one output step long
    tiny = system.simulate(sc.dynamics, sc.cycle, duration_s=DURATION_S, method=method)
    for run in (default, tiny):
        assert run.status == kn.OK
        np.testing.assert_array_equal(run.t_ns, whole.t_ns)
        np.testing.assert_array_equal(run.table, whole.table)
    if method == 'adaptive':   # the pieces took the steps the one call took
        assert tiny.stats['steps'] == default.stats['steps']
