"""Offline runs driven by a table of actuator rate commands (``crane-sim simulate --commands``).

Row k of the table holds the four rates commanded from t_k on. Held (``hold``), each rate stays
constant until t_{k+1}, as a co-simulation FMU holds an input over a communication step that it
cannot interpolate; otherwise it ramps linearly to row k+1's, as the dynamics node follows its
commands. After the last row its rates are held. The fixed-step RK4 splits its substeps at every
row, so a table on the output grid is integrated exactly as the FMU steps it. Given the drives'
max_accel.*, a command is followed within them as the FMU's held inputs and the dynamics node's
commands are (drives.limit_rates): a held rate that the drive reaches within its row is held
from the row's start, one further away ramps at max_accel across the row; a ramp steeper than
max_accel ramps at max_accel.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import numpy.typing as npt

from crane_sim.errors import ModelError, ParameterError, TippingError
from crane_sim.model import kernels as kn
from crane_sim.model.drives import limit_rates
from crane_sim.model.enums import Method, Orientation
from crane_sim.model.params import DynamicsParams
from crane_sim.model.profiles import NS, SegmentTable, limit_violation, to_ns
from crane_sim.model.schema import ACTUATOR_UNITS, ACTUATORS
from crane_sim.model.stability import check_output_steps
from crane_sim.model.system import (
    CraneSimulator,
    Trajectory,
    initial_state,
    integrate,
    output_table,
    parameter_vector,
    refuse_tipped_start,
    stop_at_tipping,
)

Vec = npt.NDArray[np.float64]

COMMAND_COLUMNS = ('t_s',) + tuple(f'{a}_{ACTUATOR_UNITS[a].replace("/", "_per_")}'
                                   for a in ACTUATORS)
"""Header of a commands CSV: t_s, slew_rad_per_s, luff_cylinder_m_per_s, telescope_m_per_s,
winch_m_per_s."""


def read_commands(path: str | Path) -> tuple[npt.NDArray[np.int64], Vec]:
    """A commands CSV: times (n,) ns from 0, strictly increasing, and rates (n, 4).

    Raises:
        ParameterError: a missing file or column, a value that is not a finite number, times
            that do not start at 0 or do not increase; naming the row and the column.
    """
    path = Path(path)
    try:
        with path.open(newline='') as f:
            rows = list(csv.reader(f))
    except OSError as err:
        raise ParameterError(f'--commands = {str(path)!r}: {err.strerror}; allowed: a CSV '
                             f'file with the columns {", ".join(COMMAND_COLUMNS)}') from err
    if not rows or tuple(c.strip() for c in rows[0]) != COMMAND_COLUMNS:
        raise ParameterError(f'--commands = {str(path)!r}: header {rows[0] if rows else []!r};'
                             f' allowed: {",".join(COMMAND_COLUMNS)}')
    table = np.zeros((len(rows) - 1, 5))
    for k, row in enumerate(rows[1:]):
        for j, name in enumerate(COMMAND_COLUMNS):
            try:
                value = float(row[j])
            except (IndexError, ValueError):
                value = math.nan
            if not math.isfinite(value):
                raise ParameterError(f'{path}: row {k + 2}, {name} = '
                                     f'{row[j] if j < len(row) else None!r}: allowed: a '
                                     'finite number')
            table[k, j] = value
    t_ns = np.array([to_ns(t) for t in table[:, 0]], dtype=np.int64)
    if len(t_ns) == 0 or t_ns[0] != 0 or np.any(np.diff(t_ns) <= 0):
        raise ParameterError(f'--commands = {str(path)!r}: times {table[:3, 0].tolist()!r}...;'
                             ' allowed: from 0 s, strictly increasing (ns apart at least)')
    return t_ns, table[:, 1:]


def write_commands(path: str | Path, t_s: Vec, rates: Vec) -> Path:
    """Write a commands CSV (times s (n,), rates (n, 4)) that read_commands reads back
    exactly (17 significant digits)."""
    path = Path(path)
    with path.open('w', newline='') as f:
        out = csv.writer(f)
        out.writerow(COMMAND_COLUMNS)
        for t, row in zip(t_s, rates):
            out.writerow([repr(float(t))] + [repr(float(v)) for v in row])
    return path


def command_segments(q0: tuple[float, ...] | Vec, t_ns: npt.NDArray[np.int64], rates: Vec,
                     end_ns: int, *, hold: bool, max_accel: Vec | None = None) -> SegmentTable:
    """The actuators' motion under the commands from q0 (4,) at t = 0 to end_ns.

    Positions are carried from row to row as the FMU carries them over its steps:
    q_{k+1} = q_k + v_k dt + a_k dt^2 / 2. max_accel (4,), rad/s^2 or m/s^2: the drives'
    limits (the module docstring; held rates start from rest at t = 0); None: none.
    """
    marks = [int(t) for t in t_ns if t < end_ns] + [end_ns]
    seg_ns = np.array(marks, dtype=np.int64)
    n = len(seg_ns) - 1
    q, v, a = np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 4))
    pos = np.array(q0, dtype=float)
    reached = np.zeros(4) if hold else np.array(rates[0], dtype=float)
    for j in range(n):
        dt = (seg_ns[j + 1] - seg_ns[j]) / NS
        v[j] = rates[j]
        aim = rates[j]
        if not hold and j + 1 < len(rates):
            a[j] = (rates[j + 1] - rates[j]) / ((t_ns[j + 1] - t_ns[j]) / NS)
            aim = rates[j + 1]
        if max_accel is not None:
            end = limit_rates(reached, aim, dt, max_accel)
            v[j] = np.where(end == aim, v[j], reached) if hold else reached
            a[j] = (end - v[j]) / dt
            reached = end
        q[j] = pos
        pos = pos + v[j] * dt + 0.5 * a[j] * dt ** 2
    return SegmentTable(seg_ns, seg_ns / NS, q, v, a)


def check_rates(rates: Vec, limits: tuple[tuple[str, float], ...], where: str) -> None:
    """Refuse a rate beyond its actuator's largest (schema.max_rates: (name, rate)).

    Raises:
        ParameterError: naming the actuator, the row, the rate and the limit's parameter.
    """
    for i, (name, largest) in enumerate(limits):
        worst = int(np.argmax(np.abs(rates[:, i])))
        if abs(rates[worst, i]) > largest:
            raise ParameterError(
                f'{where}: {ACTUATORS[i]} rate {float(rates[worst, i])!r} '
                f'{ACTUATOR_UNITS[ACTUATORS[i]]}'
                f' at row {worst}: allowed: |rate| <= {name} = {largest:g}')


def simulate_commands(params: DynamicsParams, t_ns: npt.NDArray[np.int64], rates: Vec, *,
                      hold: bool, duration_s: float | None = None,
                      max_accel: Vec | None = None) -> Trajectory:
    """Integrate the crane under a commands table with the fixed-step RK4, outputs at rate_hz.

    Args:
        params: the crane and load.
        t_ns, rates: the commands (read_commands).
        hold: hold each row's rates until the next row (else ramp to them).
        duration_s: how long to run; default the last row's time plus one output step.
        max_accel: the drives' largest accelerations (4,), rad/s^2 or m/s^2 (command_segments);
            None: none.
    Returns:
        The trajectory (integrator.method is not used: RK4 with the params' substeps per
        output step, split at every row); on a model failure it ends at the failing step.
        With stability.limiter on the commands are applied step by step on the output grid
        through the load moment limiter (limited_commands).
    Raises:
        ModelError: an actuator commanded past its position limit.
        ParameterError: more output steps than an offline run holds; the initial state
            already outside the pads.
        TippingError: the crane tips; its trajectory the rows up to the tipping step.
    """
    step_ns = params.step_ns
    end_ns = to_ns(duration_s) if duration_s is not None else int(t_ns[-1]) + step_ns
    check_output_steps(end_ns, step_ns, duration_s)
    out_ns = np.arange(0, end_ns + 1, step_ns, dtype=np.int64)
    if out_ns[-1] != end_ns:
        out_ns = np.append(out_ns, end_ns)
    if params.stability.limiter:
        return limited_commands(params, t_ns, rates, end_ns, hold=hold, max_accel=max_accel)
    segs = command_segments(params.q0, t_ns, rates, end_ns, hold=hold, max_accel=max_accel)
    if params.stability.outputs:
        refuse_tipped_start(params, parameter_vector(params), initial_state(params), out_ns,
                            segs)
    hit = limit_violation(segs, params.q_low, params.q_high)
    if hit is not None:
        i, t, x, limit = hit
        raise ModelError(f'{ACTUATORS[i]} commanded past its limit {limit:g} m at t = {t:.3f} s'
                         f' (to {x:.6g} m; crane.{ACTUATORS[i]}_limits_m)')
    p = parameter_vector(params)
    status, rows, states, auxes, stats = integrate(params, p, initial_state(params), out_ns,
                                                   segs, Method.FIXED_STEP)
    table = output_table(out_ns[:rows], states[:rows], auxes[:rows], segs, p,
                         unwrap=params.load.orientation is Orientation.QUATERNION)
    message = '' if status == kn.OK else (
        f'{kn.STATUS_TEXT[status]} at t = {out_ns[rows - 1] / NS:.6f} s')
    return stop_at_tipping(Trajectory(out_ns[:rows], table, status, message, stats))


def limited_commands(params: DynamicsParams, t_ns: npt.NDArray[np.int64], rates: Vec,
                     end_ns: int, *, hold: bool, max_accel: Vec | None = None) -> Trajectory:
    """The commands table applied step by step on the output grid through the load moment
    limiter and the drives (CraneSimulator.step): at each step the rates of the row in force
    at its start (hold, held from the step's start where the drive reaches them) or the
    table's rates at its end (ramped). Outputs at every step up to end_ns (rounded up to a
    whole step).

    Raises:
        TippingError: the crane tips; its trajectory the rows up to the tipping step.
        ModelError: an actuator commanded past its position limit.
    """
    sim = CraneSimulator(params, max_accel)
    step = params.step_ns
    steps = -(-end_ns // step)
    out_ns = np.arange(steps + 1, dtype=np.int64) * step
    table = np.zeros((steps + 1, kn.N_OUT))
    table[0] = sim.outputs()
    times = t_ns / NS
    status, message = kn.OK, ''
    for k in range(steps):
        if hold:
            row = int(np.searchsorted(t_ns, out_ns[k], side='right')) - 1
            command = rates[row]
        else:
            at = out_ns[k + 1] / NS
            command = np.array([np.interp(at, times, rates[:, i]) for i in range(4)])
        try:
            sim.step(command, hold=hold)
        except TippingError as err:
            table[k] = sim.previous_outputs
            table[k + 1] = sim.outputs()
            err.trajectory = Trajectory(out_ns[:k + 2], table[:k + 2],
                                        limiter=sim.load_moment_limiter.log
                                        if sim.load_moment_limiter else None)
            raise
        except ModelError as err:
            if 'commanded past its limit' in str(err):
                raise
            status, message = kn.FAIL_NAN, str(err)
            table[k] = sim.previous_outputs
            table[k + 1] = np.nan
            steps = k + 1
            break
        table[k] = sim.previous_outputs
        table[k + 1] = sim.outputs()
    log = sim.load_moment_limiter.log if sim.load_moment_limiter else None
    return Trajectory(out_ns[:steps + 1], table[:steps + 1], status, message,
                      {'steps': float(steps), 'rejected': 0.0, 'wall_s': 0.0}, log)
