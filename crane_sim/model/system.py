"""The crane-load system assembled from its parameters: state layout, initial state, runs.

``simulate`` integrates a duty cycle offline; ``CraneSimulator`` steps the same model one
command at a time, as the dynamics node does.
"""
from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.integrate._ivp import dop853_coefficients as dop853

from crane_sim.errors import ModelError
from crane_sim.model import kernels as kn
from crane_sim.model.drives import limit_rates
from crane_sim.model.enums import Method, Orientation
from crane_sim.model.params import DutyCycle, DynamicsParams
from crane_sim.model.profiles import (
    SegmentTable,
    command_segment,
    cycle_segments,
    limit_violation,
)
from crane_sim.model.registry import (  # noqa: F401 (the system's public names)
    initial_state,
    parameter_vector,
    state_size,
    tip_state,
)
from crane_sim.model.rotations import bryant_matrix, bryant_quaternion  # noqa: F401
from crane_sim.model.schema import ACTUATORS
from crane_sim.model.stability import check_output_steps, check_run_cost, fast_modes
from crane_sim.model.wind import LiveWind, apply_live
from crane_sim.timebase import NS, to_ns

Vec = npt.NDArray[np.float64]

_TABLEAU = tuple(np.ascontiguousarray(a) for a in (dop853.A, dop853.B, dop853.C, dop853.E3,
                                                    dop853.E5, dop853.D))
"""DOP853's tableau as run_adaptive takes it: A, C with the continuous extension's stages."""

MAX_STEPS = 50_000_000
"""The most accepted adaptive steps of one run."""


@dataclass
class Trajectory:
    """Output of a run: times (n,) in ns and the section 7 quantities by column name.

    status is kernels.OK or a FAIL_* code; message says why a run stopped early; stats holds
    integrator counters (steps, rejected, rhs_evals) and the wall time (s).
    """

    t_ns: npt.NDArray[np.int64]
    table: Vec
    status: int = kn.OK
    message: str = ''
    stats: dict[str, float] = field(default_factory=dict)

    def __getitem__(self, name: str) -> Vec:
        return self.table[:, kn.COLUMN[name]]

    @property
    def t(self) -> Vec:
        """Times in seconds."""
        return self.t_ns / NS

    def vector(self, field: str) -> Vec:
        """The columns (n, width) of a field of the output layout (kernels.OUTPUTS: 'hook',
        'com_vel', 'quat' (w, x, y, z), 'sling_tension'...)."""
        return self.table[:, kn.OUTPUTS.slice(field)].copy()


def output_table(t_ns: npt.NDArray[np.int64], states: Vec, auxes: Vec, segs: SegmentTable,
                 p: Vec, unwrap: bool) -> Vec:
    """Section 7 quantities for every state row; Psi and Phi unwrapped along time if asked."""
    table = np.zeros((len(t_ns), kn.N_OUT))
    kn.fill_outputs(t_ns / NS, states, auxes, segs.t, segs.q, segs.v, segs.a, p, table)
    if unwrap and len(t_ns) > 1:
        for name in ('psi', 'phi'):
            col = kn.COLUMN[name]
            table[:, col] = np.unwrap(table[:, col])
    return table


ADAPTIVE_MAX_H_LAMBDA = 1.8
"""The adaptive integrator's steps keep |h lambda| <= this on the model's fastest mode: there
one DOP853 step carries a lightly damped oscillation to 2e-5 of its amplitude (1e-3 at 2.8),
which its error estimate, built for smooth solutions, no longer reports faithfully."""


@functools.lru_cache(maxsize=64)
def adaptive_max_step(params: DynamicsParams) -> float:
    """The adaptive integrator's longest step (s; 0: none): |h lambda| <= ADAPTIVE_MAX_H_LAMBDA
    on the fastest of params.fast_modes (rope, rigid-rope stabilisation, pendulum, body swing),
    a third of DOP853's stability bound (about 6), so those modes are resolved, not only
    stable."""
    rates = [abs(lam) for _, _, eigen, value in fast_modes(params) for lam in eigen(value)]
    fastest = max(rates, default=0.0)
    return ADAPTIVE_MAX_H_LAMBDA / fastest if 0.0 < fastest < float('inf') else 0.0


def integrate(params: DynamicsParams, p: Vec, y0: Vec, t_ns: npt.NDArray[np.int64],
              segs: SegmentTable, method: Method) -> tuple[int, int, Vec, Vec, dict[str, float]]:
    """Run one of the two integrators over the output times t_ns (starting at y0) in one call.

    Returns:
        (status, rows filled, states (n, ny), aux (n, N_AUX), counters).
    """
    t_out = t_ns / NS
    states = np.zeros((len(t_out), len(y0)))
    auxes = np.zeros((len(t_out), kn.N_AUX))
    start = time.perf_counter()
    if method is Method.ADAPTIVE:
        counters = np.zeros(3, dtype=np.int64)
        status, rows = kn.run_adaptive(y0.copy(), t_out[0], t_out, segs.t, segs.q, segs.v,
                                       segs.a, p, params.rtol, params.atol, MAX_STEPS, 0,
                                       adaptive_max_step(params),
                                       *_TABLEAU, states, auxes, counters, np.zeros(3))
        stats = {'steps': float(counters[0]), 'rejected': float(counters[1]),
                 'rhs_evals': float(counters[2])}
    else:
        status, rows = kn.run_fixed(y0, t_out, segs.t, segs.q, segs.v, segs.a, p,
                                    params.substeps, states, auxes)
        n = float(params.substeps * (len(t_out) - 1))
        stats = {'steps': n, 'rejected': 0.0, 'rhs_evals': 4 * n}
    stats['wall_s'] = time.perf_counter() - start
    return int(status), int(rows), states, auxes, stats


CHUNK_S = 5.0
"""Offline runs report their progress after every this much simulated time (s)."""

CHUNK_WALL_S = 0.2
"""Offline runs integrate in pieces of about this much wall time (s), so that Ctrl-C (seen
between pieces) stops them within a second even inside the compiled integrator."""


def simulate(params: DynamicsParams, cycle: DutyCycle, *, duration_s: float | None = None,
             method: Method | str | None = None,
             progress: Callable[[float, float], None] | None = None,
             segments: SegmentTable | None = None) -> Trajectory:
    """Integrate a duty cycle offline and return the section 7 quantities at rate_hz.

    The run is integrated in pieces of about CHUNK_WALL_S wall time; the pieces join exactly
    (RK4's at outputs, DOP853's at step ends, with the state, step size and drift carried
    over), so the result does not depend on them.

    Args:
        params: the crane and load.
        cycle: the duty cycle (its own limits already checked on params).
        duration_s: how long to run; default the cycle's duration.
        method: a Method (or its name, 'adaptive' or 'fixed_step'); default params.method.
        progress: called with (simulated s, total s) after every CHUNK_S of simulated time
            and at the end.
        segments: the actuator motion to integrate instead of the cycle's (another
            commander's, from 0 to at least the end; the cycle then gives only the default
            duration).
    Returns:
        The trajectory; on a model failure its status and message say why and it ends at the
        last good output step.
    Raises:
        ParameterError: the run would need more than MAX_OUTPUT_STEPS output steps or, fixed
            step, more than MAX_RK4_STEPS RK4 steps (stability).
    """
    end_ns = to_ns(cycle.duration_s if duration_s is None else duration_s)
    step_ns = params.step_ns
    check_output_steps(end_ns, step_ns, duration_s)
    if method is None:
        method = params.method
    elif isinstance(method, str):
        method = Method.from_text(method)
    if method is Method.FIXED_STEP:
        check_run_cost(params, end_ns, duration_s)
    t_ns = np.arange(0, end_ns + 1, step_ns, dtype=np.int64)
    if t_ns[-1] != end_ns:
        t_ns = np.append(t_ns, end_ns)
    segs = cycle_segments(cycle, params.q0, end_ns) if segments is None else segments
    p = parameter_vector(params)
    y = initial_state(params)
    states = np.zeros((len(t_ns), len(y)))
    auxes = np.zeros((len(t_ns), kn.N_AUX))
    pieces = _adaptive_pieces if method is Method.ADAPTIVE else _fixed_pieces
    status, rows, stats = pieces(params, p, y, t_ns, segs, states, auxes, progress)
    states, auxes = states[:rows], auxes[:rows]
    table = output_table(t_ns[:rows], states, auxes, segs, p,
                         unwrap=params.load.orientation is Orientation.QUATERNION)
    message = ''
    if status != kn.OK:
        message = (f'{kn.STATUS_TEXT[status]} at t = {t_ns[rows - 1] / NS:.6f} s '
                   f'(load.model = {params.load.model}, rope.model = {params.rope.model})')
    return Trajectory(t_ns[:rows], table, status, message, stats)


Progress = Callable[[float, float], None] | None


def _fixed_pieces(params: DynamicsParams, p: Vec, y: Vec, t_ns: npt.NDArray[np.int64],
                  segs: SegmentTable, states: Vec, auxes: Vec,
                  progress: Progress) -> tuple[int, int, dict[str, float]]:
    """RK4 over t_ns in pieces of a few output steps (each restarts at an output: RK4's
    substeps are per output step), filling states and auxes; (status, rows, stats)."""
    stats: dict[str, float] = {}
    chunk, first, rows, status = 1, 0, 0, kn.OK
    reported = 0.0
    while first < len(t_ns) - 1 or rows == 0:
        last = min(first + chunk, len(t_ns) - 1)
        start = time.perf_counter()
        status, filled, part, part_aux, part_stats = integrate(
            params, p, y, t_ns[first:last + 1], segs, Method.FIXED_STEP)
        wall = time.perf_counter() - start
        # Row 0 of a piece repeats the last row of the one before, which holds the drift.
        skip = 1 if rows else 0
        states[first + skip:first + filled] = part[skip:filled]
        auxes[first + skip:first + filled] = part_aux[skip:filled]
        for key, value in part_stats.items():
            stats[key] = stats.get(key, 0.0) + value
        rows = first + filled
        if status != kn.OK:
            break
        y = part[filled - 1]
        first = last
        chunk = max(1, min(2 * chunk, int(chunk * CHUNK_WALL_S / max(wall, 1e-6))))
        done = t_ns[last] / NS
        if progress is not None and (done >= reported + CHUNK_S or last == len(t_ns) - 1):
            reported = done
            progress(done, t_ns[-1] / NS)
    return status, rows, stats


def _adaptive_pieces(params: DynamicsParams, p: Vec, y: Vec, t_ns: npt.NDArray[np.int64],
                     segs: SegmentTable, states: Vec, auxes: Vec,
                     progress: Progress) -> tuple[int, int, dict[str, float]]:
    """DOP853 over t_ns in pieces of a number of accepted steps, filling states and auxes;
    (status, rows, stats). A piece ends at a step end, and the next starts there with the
    state, the step size and the drift carried over: the steps, hence the outputs, are those
    of one call, bit for bit."""
    t_out = t_ns / NS
    y = y.copy()
    counters = np.zeros(3, dtype=np.int64)
    carry = np.array([min(1e-3, t_out[-1] - t_out[0]), 0.0, t_out[0]])
    budget, rows, status, reported, wall_s = 16, 0, kn.OK, 0.0, 0.0
    h_max = adaptive_max_step(params)
    while rows < len(t_out):
        start = time.perf_counter()
        status, filled = kn.run_adaptive(
            y, carry[2], t_out[rows:], segs.t, segs.q, segs.v, segs.a, p, params.rtol,
            params.atol, MAX_STEPS, budget, h_max, *_TABLEAU, states[rows:], auxes[rows:],
            counters, carry)
        wall = time.perf_counter() - start
        wall_s += wall
        rows += int(filled)
        if status != kn.OK:
            break
        budget = max(1, min(2 * budget, int(budget * CHUNK_WALL_S / max(wall, 1e-6))))
        done = float(carry[2])
        if progress is not None and (done >= reported + CHUNK_S or rows == len(t_out)):
            reported = done
            progress(done, t_out[-1])
    stats = {'steps': float(counters[0]), 'rejected': float(counters[1]),
             'rhs_evals': float(counters[2]), 'wall_s': wall_s}
    return int(status), rows, stats


class CraneSimulator:
    """Steps the model one output period at a time under velocity commands (the node's core).

    A command holds the actuator rates at the end of the step it drives; across the step the
    rates ramp linearly from the previous command, so trapezoid pulses sampled on the step grid
    are followed exactly. A command that asks a drive for more than its largest acceleration
    (max_accel (4,), rad/s^2 or m/s^2; infinity: none) is followed at that acceleration
    (drives.limit_rates).
    """

    def __init__(self, params: DynamicsParams, max_accel: Vec | None = None) -> None:
        self.params = params
        self.max_accel = np.full(4, np.inf) if max_accel is None else np.asarray(
            max_accel, dtype=float)
        self._p = parameter_vector(params)
        self.live_wind = LiveWind(params.wind.live_timeout_s)
        self.reset()

    def receive_wind(self, velocity: Vec) -> bool:
        """A live wind velocity (3,) m/s, world, arrived now: it overrides the configured wind
        for wind.live_timeout_s of simulation time. Returns False (ignored) with drag off."""
        if not self.params.wind.drag:
            return False
        self.live_wind.receive(self.t_ns, velocity)
        return True

    def reset(self) -> None:
        """Back to the initial state at t = 0, crane at rest."""
        self.t_ns = 0
        self.q = np.array(self.params.q0, dtype=float)
        self.rates = np.zeros(4)
        self.accel = np.zeros(4)
        self.y = initial_state(self.params)
        segs = command_segment(self.q, self.rates, self.rates, 0, self.params.step_ns)
        status, _, states, auxes, _ = integrate(self.params, self._p, self.y,
                                                np.array([0], dtype=np.int64), segs,
                                                Method.FIXED_STEP)
        self.aux = auxes[0]
        self._segs = segs

    def step(self, rates_end: Vec) -> Vec:
        """Advance one period with the rates ramping to rates_end (4,), rad/s or m/s, as far
        as max_accel lets them.

        Returns:
            The rates reached at the end of the step (4,): rates_end, or short of it where a
            drive's acceleration was limited.
        Raises:
            ModelError: an actuator would pass its limit, or the model failed (NaN, a rigid
                rope that would push, the Bryant-angle singularity); the state is left at the
                start of the step.
        """
        step_ns = self.params.step_ns
        rates_end = limit_rates(self.rates, rates_end, step_ns / NS, self.max_accel)
        segs = command_segment(self.q, self.rates, rates_end, self.t_ns, step_ns)
        hit = limit_violation(segs, self.params.q_low, self.params.q_high)
        if hit is not None:
            i, t, x, limit = hit
            raise ModelError(
                f'{ACTUATORS[i]} commanded past its limit {limit:g} m at t = {t:.3f} s (to '
                f'{x:.6g} m by the end of the step; crane.{ACTUATORS[i]}_limits_m)')
        t_ns = np.array([self.t_ns, self.t_ns + step_ns], dtype=np.int64)
        apply_live(self._p, self.live_wind.current(self.t_ns))
        status, rows, states, auxes, _ = integrate(self.params, self._p, self.y, t_ns, segs,
                                                   Method.FIXED_STEP)
        if status != kn.OK:
            raise ModelError(f'{kn.STATUS_TEXT[status]} at t = {t_ns[1] / NS:.6f} s')
        self.y = states[1]
        self.aux = auxes[1]
        self.q = segs.q[0] + segs.v[0] * step_ns / NS + 0.5 * segs.a[0] * (step_ns / NS) ** 2
        self.accel = segs.a[0]
        self.rates = rates_end
        self.t_ns += step_ns
        self._segs = segs
        return rates_end

    def outputs(self) -> Vec:
        """Section 7 quantities (N_OUT,) of the current state; q'' as the last step's."""
        table = output_table(np.array([self.t_ns], dtype=np.int64), self.y[None, :],
                             self.aux[None, :], self._segs, self._p, unwrap=False)
        return table[0]
