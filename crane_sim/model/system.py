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

from crane_sim.errors import ModelError, TippingError
from crane_sim.model import kernels as kn
from crane_sim.model import outriggers
from crane_sim.model.drives import LimiterLog, LoadMomentLimiter, limit_rates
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
from crane_sim.model.schema import ACTUATORS, max_accels
from crane_sim.model.stability import check_output_steps, check_run_cost, fast_modes
from crane_sim.model.vectors import P_LIMITER_STATE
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
    integrator counters (steps, rejected, rhs_evals) and the wall time (s); limiter is what
    the load moment limiter did (a run with stability.limiter on), else None.
    """

    t_ns: npt.NDArray[np.int64]
    table: Vec
    status: int = kn.OK
    message: str = ''
    stats: dict[str, float] = field(default_factory=dict)
    limiter: LimiterLog | None = None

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
             segments: SegmentTable | None = None,
             max_accel: Vec | None = None) -> Trajectory:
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
        max_accel: the drives' largest accelerations (4,), rad/s^2 or m/s^2, which the load
            moment limiter's cuts brake within (default: the max_accel.* defaults); used only
            with stability.limiter on.
    Returns:
        The trajectory; on a model failure its status and message say why and it ends at the
        last good output step. With stability.limiter on the motion is commanded step by step
        as the dynamics node is (limited_run: the rates of the cycle or segments at every
        step end, through the limiter and the drives, fixed-step RK4), and the trajectory's
        limiter says what the limiter cut.
    Raises:
        ParameterError: the run would need more than MAX_OUTPUT_STEPS output steps or, fixed
            step, more than MAX_RK4_STEPS RK4 steps (stability); the initial state already
            outside the pads (outriggers.refuse_tipped_start).
        TippingError: the crane tips (its tipping margin below zero): the run stops at that
            step, and the error's trajectory holds every row up to and including it.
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
    if params.stability.outputs:
        refuse_tipped_start(params, p, y, t_ns, segs)
    if params.stability.limiter:
        return limited_run(params, segs, end_ns, max_accel=max_accel, progress=progress)
    states = np.zeros((len(t_ns), len(y)))
    auxes = np.zeros((len(t_ns), kn.N_AUX))
    table = np.zeros((len(t_ns), kn.N_OUT))
    watch = _RowWatch(t_ns, states, auxes, segs, p, table, params.stability.outputs)
    pieces = _adaptive_pieces if method is Method.ADAPTIVE else _fixed_pieces
    status, rows, stats = pieces(params, p, y, t_ns, segs, states, auxes, progress, watch)
    watch(rows)
    table = table[:rows]
    if params.load.orientation is Orientation.QUATERNION and rows > 1:
        for name in ('psi', 'phi'):
            col = kn.COLUMN[name]
            table[:, col] = np.unwrap(table[:, col])
    message = ''
    if status != kn.OK:
        message = (f'{kn.STATUS_TEXT[status]} at t = {t_ns[rows - 1] / NS:.6f} s '
                   f'(load.model = {params.load.model}, rope.model = {params.rope.model})')
    return stop_at_tipping(Trajectory(t_ns[:rows], table, status, message, stats))


INITIAL_STATE_NAMES = ('crane.initial_*, initial_load.*, load.mass_kg, the first step of the '
                       'motion')
"""What sets a run's initial state, for the message refusing one that stands tipped."""


def refuse_tipped_start(params: DynamicsParams, p: Vec, y: Vec,
                         t_ns: npt.NDArray[np.int64], segs: SegmentTable) -> None:
    """Refuse a run whose output row at t = 0 (the first step's q'') stands outside the
    pads (outriggers.refuse_tipped_start)."""
    _, _, _, auxes, _ = integrate(params, p, y, t_ns[:1], segs, Method.FIXED_STEP)
    row = output_table(t_ns[:1], y[None, :], auxes[:1], segs, p, unwrap=False)[0]
    outriggers.refuse_tipped_start(
        float(row[kn.COLUMN['tipping_margin']]),
        (float(row[kn.COLUMN['cop_x']]), float(row[kn.COLUMN['cop_y']])),
        float(row[kn.COLUMN['critical_edge']]), INITIAL_STATE_NAMES)


def stop_at_tipping(run: Trajectory) -> Trajectory:
    """The run itself where the crane stands throughout (or the stability outputs are off:
    the margin column is zero); else raise at its first row with a negative tipping margin.

    Raises:
        TippingError: its trajectory the rows up to and including the tipping step.
    """
    if not len(run.t_ns):
        return run
    k = outriggers.first_tipping(run['tipping_margin'])
    if k is None:
        return run
    kept = Trajectory(run.t_ns[:k + 1], run.table[:k + 1], run.status, run.message, run.stats,
                      run.limiter)
    raise outriggers.tipping_error(float(run.t_ns[k]) / NS, float(run['tipping_margin'][k]),
                                   float(run['critical_edge'][k]), kept)


def check_standing(row: Vec, t_s: float) -> None:
    """Raise where an output row (N_OUT,) at t_s (s) has the crane tipped (its tipping margin
    below zero; a row with the stability outputs off has a zero margin and stands): for a host
    that steps the model itself.

    Raises:
        TippingError: naming the time, the edge, its pads and how far outside (its trajectory
            None: the host keeps its own rows).
    """
    if row[_C_MARGIN] < 0.0:
        raise outriggers.tipping_error(t_s, float(row[_C_MARGIN]), float(row[_C_EDGE]))


def limited_run(params: DynamicsParams, segs: SegmentTable, end_ns: int, *,
                max_accel: Vec | None = None,
                progress: Callable[[float, float], None] | None = None) -> Trajectory:
    """The motion of segs commanded step by step through the drives and the load moment
    limiter, as the dynamics node follows its commands (CraneSimulator): the command of each
    step is the rate of segs at the step's end (trapezoid pulses on the step grid are then
    followed exactly while the limiter does not cut).

    Args:
        params: the crane and load (stability.limiter on or off); segs: the motion commanded;
        end_ns: the run's end (rounded up to a whole step); max_accel: the drives' limits
            (4,), default the max_accel.* defaults; progress: as simulate's.
    Returns:
        The trajectory at every step (fixed-step RK4 with params.substeps), its limiter what
        the limiter did; on a model failure its status is FAIL_NAN and it ends at the step
        that failed (a row of NaN), as the offline closed loop's.
    Raises:
        TippingError: the crane tips; its trajectory holds the rows up to and including the
            tipping step.
    """
    if max_accel is None:
        max_accel = np.array([value for _, value in max_accels({})])
    sim = CraneSimulator(params, max_accel)
    step = params.step_ns
    steps = -(-end_ns // step)
    table = np.zeros((steps + 1, kn.N_OUT))
    t_ns = np.arange(steps + 1, dtype=np.int64) * step
    table[0] = sim.outputs()
    status, message = kn.OK, ''
    start, reported = time.perf_counter(), 0.0
    for k in range(steps):
        rates = segs.state_at(float(t_ns[k + 1]) / NS)[1]
        try:
            sim.step(rates)
        except TippingError as err:
            table[k] = sim.previous_outputs
            table[k + 1] = sim.outputs()
            err.trajectory = Trajectory(t_ns[:k + 2], table[:k + 2],
                                        stats=_stepped_stats(k + 1, start),
                                        limiter=_log(sim))
            raise
        except ModelError as err:
            status, message = kn.FAIL_NAN, str(err)
            table[k] = sim.previous_outputs
            table[k + 1] = np.nan
            steps = k + 1
            break
        table[k] = sim.previous_outputs
        table[k + 1] = sim.outputs()
        done = (k + 1) * step / NS
        if progress is not None and (done >= reported + CHUNK_S or k + 1 == steps):
            reported = done
            progress(done, end_ns / NS)
    return Trajectory(t_ns[:steps + 1], table[:steps + 1], status, message,
                      _stepped_stats(steps, start), _log(sim))


def _log(sim: CraneSimulator) -> LimiterLog | None:
    return None if sim.load_moment_limiter is None else sim.load_moment_limiter.log


def _stepped_stats(steps: int, start: float) -> dict[str, float]:
    return {'steps': float(steps), 'rejected': 0.0, 'wall_s': time.perf_counter() - start}


Progress = Callable[[float, float], None] | None


class _RowWatch:
    """Fills the output rows of a run as its pieces come (output_table's values, row by row
    the same), and says when the crane has tipped in them (the stability outputs on), so
    that the run stops at the tipping step's piece."""

    def __init__(self, t_ns: npt.NDArray[np.int64], states: Vec, auxes: Vec,
                 segs: SegmentTable, p: Vec, table: Vec, stability: bool) -> None:
        self.t = t_ns / NS
        self.states, self.auxes, self.segs, self.p, self.table = states, auxes, segs, p, table
        self.stability = stability
        self.filled = 0

    def __call__(self, rows: int) -> bool:
        """Fill the rows up to rows; True where one of them tips the crane."""
        a = self.filled
        if rows <= a:
            return False
        segs = self.segs
        kn.fill_outputs(self.t[a:rows], self.states[a:rows], self.auxes[a:rows], segs.t,
                        segs.q, segs.v, segs.a, self.p, self.table[a:rows])
        self.filled = rows
        return self.stability and outriggers.first_tipping(
            self.table[a:rows, _C_MARGIN]) is not None


def _fixed_pieces(params: DynamicsParams, p: Vec, y: Vec, t_ns: npt.NDArray[np.int64],
                  segs: SegmentTable, states: Vec, auxes: Vec, progress: Progress,
                  watch: Callable[[int], bool]) -> tuple[int, int, dict[str, float]]:
    """RK4 over t_ns in pieces of a few output steps (each restarts at an output: RK4's
    substeps are per output step), filling states and auxes; (status, rows, stats). watch is
    called with the rows filled after every piece; the run stops where it returns True."""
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
        if status != kn.OK or watch(rows):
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
                     segs: SegmentTable, states: Vec, auxes: Vec, progress: Progress,
                     watch: Callable[[int], bool]) -> tuple[int, int, dict[str, float]]:
    """DOP853 over t_ns in pieces of a number of accepted steps, filling states and auxes;
    (status, rows, stats); watch as _fixed_pieces'. A piece ends at a step end, and the next
    starts there with the state, the step size and the drift carried over: the steps, hence
    the outputs, are those of one call, bit for bit."""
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
        if status != kn.OK or watch(rows):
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
    (drives.limit_rates). With stability.limiter on, each command first passes the load moment
    limiter (drives.limit_load_moment, at the utilisation of the step's start); limiter logs
    what it did. With stability.outputs on, a step at whose end the crane tips raises
    TippingError after the step (its state, and outputs(), are the tipping step's).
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
        """Back to the initial state at t = 0, crane at rest.

        Raises:
            ParameterError: the initial state stands outside the pads (stability.outputs on:
                outriggers.refuse_tipped_start).
        """
        self.t_ns = 0
        self.q = np.array(self.params.q0, dtype=float)
        self.rates = np.zeros(4)
        self.accel = np.zeros(4)
        self.y = initial_state(self.params)
        self._p[P_LIMITER_STATE] = 0.0
        self.load_moment_limiter = (
            LoadMomentLimiter(self._p, self.params.step_ns / NS)
            if self.params.stability.limiter else None)
        """The load moment limiter (None with stability.limiter off): its log says what it
        did since the reset, its cut what it cut in the last step."""
        segs = command_segment(self.q, self.rates, self.rates, 0, self.params.step_ns)
        status, _, states, auxes, _ = integrate(self.params, self._p, self.y,
                                                np.array([0], dtype=np.int64), segs,
                                                Method.FIXED_STEP)
        self.aux = auxes[0]
        self._segs = segs
        self._row_state = self.y
        self._row = self._output_row()
        self.previous_outputs = self._row.copy()
        """The output row at the start of the last step, its limiter_active as the limiter
        decided there."""
        if self.params.stability.outputs:
            outriggers.refuse_tipped_start(
                float(self._row[_C_MARGIN]),
                (float(self._row[_C_COP]), float(self._row[_C_COP + 1])),
                float(self._row[_C_EDGE]), INITIAL_STATE_NAMES)

    def step(self, rates_end: Vec, *, hold: bool = False) -> Vec:
        """Advance one period with the rates ramping to rates_end (4,), rad/s or m/s, as far
        as the load moment limiter (stability.limiter) and max_accel let them; with hold, a
        rate the drive reaches within the step is held from the step's start (as an FMU holds
        an input, commanded.py), one further away ramps at max_accel across the step.

        Returns:
            The rates reached at the end of the step (4,): rates_end, or short of it where
            the limiter cut a command or a drive's acceleration was limited.
        Raises:
            ModelError: an actuator would pass its limit, or the model failed (NaN, a rigid
                rope that would push, the Bryant-angle singularity); the state is left at the
                start of the step.
            TippingError: the crane tips at the end of the step (the state has advanced to
                it; outputs() is the tipping step's row).
        """
        step_ns = self.params.step_ns
        dt = step_ns / NS
        self.previous_outputs = self._row.copy()
        limiter = self.load_moment_limiter
        if limiter is not None:
            rates_end = limiter.apply(self.t_ns / NS, self.q, float(self._row[_C_UTIL]),
                                      rates_end)
            self.previous_outputs[_C_LIMITER] = 1.0 if limiter.active else 0.0
        asked = np.asarray(rates_end, dtype=float)
        rates_end = limit_rates(self.rates, asked, dt, self.max_accel)
        start = np.where(rates_end == asked, asked, self.rates) if hold else self.rates
        segs = command_segment(self.q, start, rates_end, self.t_ns, step_ns)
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
        self._row = self._output_row()
        check_standing(self._row, self.t_ns / NS)
        return rates_end

    def _output_row(self) -> Vec:
        table = output_table(np.array([self.t_ns], dtype=np.int64), self.y[None, :],
                             self.aux[None, :], self._segs, self._p, unwrap=False)
        self._row_state = self.y.copy()
        return table[0]

    def outputs(self) -> Vec:
        """Section 7 quantities (N_OUT,) of the current state; q'' as the last step's."""
        if not np.array_equal(self._row_state, self.y):
            self._row = self._output_row()
        return self._row.copy()


_C_MARGIN = kn.COLUMN['tipping_margin']
_C_EDGE = kn.COLUMN['critical_edge']
_C_COP = kn.COLUMN['cop_x']
_C_UTIL = kn.COLUMN['utilisation']
_C_LIMITER = kn.COLUMN['limiter_active']
