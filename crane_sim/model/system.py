"""The crane-load system assembled from its parameters: state layout, initial state, runs.

``simulate`` integrates a duty cycle offline; ``CraneSimulator`` steps the same model one
command at a time, as the dynamics node does.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.integrate._ivp import dop853_coefficients as dop853

from crane_sim.errors import ModelError
from crane_sim.model import kernels as kn
from crane_sim.model.params import DutyCycle, DynamicsParams, check_output_steps
from crane_sim.model.profiles import (
    NS,
    SegmentTable,
    command_segment,
    cycle_segments,
    limit_violation,
    to_ns,
)
from crane_sim.model.schema import ACTUATORS

Vec = npt.NDArray[np.float64]

_TABLEAU = (np.ascontiguousarray(dop853.A[:12, :12]), np.ascontiguousarray(dop853.B),
            np.ascontiguousarray(dop853.C[:12]), np.ascontiguousarray(dop853.E3),
            np.ascontiguousarray(dop853.E5))


def parameter_vector(params: DynamicsParams) -> Vec:
    """The flat parameter vector p of crane_sim.model.kernels."""
    p = np.zeros(kn.N_P)
    p[kn.P_G] = params.gravity_m_per_s2
    p[kn.P_HEEL:kn.P_HEEL + 3] = params.crane.heel_pivot_m
    p[kn.P_CYL_A] = params.crane.cylinder_base_distance_m
    p[kn.P_CYL_BETA] = params.crane.cylinder_base_angle_rad
    p[kn.P_CYL_D] = params.crane.cylinder_boom_distance_m
    p[kn.P_K] = params.rope.stiffness_n_per_m
    p[kn.P_C] = params.rope.damping_n_s_per_m
    p[kn.P_MASS] = params.load.mass_kg
    p[kn.P_RH:kn.P_RH + 3] = params.load.hook_offset()
    p[kn.P_ROPE] = kn.ROPE_RIGID if params.rope.model == 'rigid' else kn.ROPE_ELASTIC
    p[kn.P_LOAD] = load_code(params)
    p[kn.P_ORIENT] = (kn.ORIENT_BRYANT if params.load.orientation == 'bryant'
                      else kn.ORIENT_QUATERNION)
    p[kn.P_BAUM] = params.rope.constraint_stabilisation_rad_per_s
    p[kn.P_MIN_COS] = params.load.min_cos_theta
    j_c, j_h = params.load.inertia_centre(), params.load.inertia_hook()
    p[kn.P_JC:kn.P_JC + 9] = j_c.ravel()
    p[kn.P_JC_INV:kn.P_JC_INV + 9] = np.linalg.inv(j_c).ravel()
    p[kn.P_JH:kn.P_JH + 9] = j_h.ravel()
    p[kn.P_JH_INV:kn.P_JH_INV + 9] = np.linalg.inv(j_h).ravel()
    return p


def load_code(params: DynamicsParams) -> int:
    """LOAD_* code of the load model and coupling."""
    if params.load.model == 'particle':
        return kn.LOAD_PARTICLE
    return kn.LOAD_FULL if params.load.coupling == 'full' else kn.LOAD_ONE_WAY


def state_size(params: DynamicsParams) -> int:
    """Length of the state vector: 6 for the particle, 12 with Bryant angles, 13 with a
    quaternion."""
    if params.load.model == 'particle':
        return 6
    return 12 if params.load.orientation == 'bryant' else 13


def bryant_matrix(psi: float, theta: float, phi: float) -> Vec:
    """R = Rx(Psi) Ry(Theta) Rz(Phi) (3, 3), body to world."""
    rot = np.zeros((3, 3))
    kn.bryant_to_matrix(psi, theta, phi, rot)
    return rot


def bryant_quaternion(psi: float, theta: float, phi: float) -> Vec:
    """Unit quaternion (w, x, y, z) of Rx(Psi) Ry(Theta) Rz(Phi)."""
    def mul(a: Vec, b: Vec) -> Vec:
        w1, x1, y1, z1 = a
        w2, x2, y2, z2 = b
        return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                         w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                         w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                         w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])
    qx = np.array([math.cos(psi / 2), math.sin(psi / 2), 0.0, 0.0])
    qy = np.array([math.cos(theta / 2), 0.0, math.sin(theta / 2), 0.0])
    qz = np.array([math.cos(phi / 2), 0.0, 0.0, math.sin(phi / 2)])
    return mul(mul(qx, qy), qz)


def tip_state(p: Vec, q: Vec, qd: Vec, qdd: Vec) -> Vec:
    """Boom tip kinematics (12,): position, velocity, acceleration, alpha and its rates."""
    out = np.empty(12)
    kn.crane_kinematics(p, np.asarray(q, float), np.asarray(qd, float),
                        np.asarray(qdd, float), out)
    return out


def initial_state(params: DynamicsParams) -> Vec:
    """State vector at t = 0 from the crane's q0 and the initial_load parameters."""
    p = parameter_vector(params)
    tip = tip_state(p, np.array(params.q0), np.zeros(4), np.zeros(4))[:3]
    init = params.initial
    l0 = params.q0[3]
    offset2 = init.eta_m ** 2 + init.xi_m ** 2
    if init.hook_depth == 'given':
        depth = init.zeta_m
    else:
        length = l0
        if init.hook_depth == 'static' and params.rope.model == 'elastic':
            length += params.load.mass_kg * params.gravity_m_per_s2 / params.rope.stiffness_n_per_m
        depth = math.sqrt(length * length - offset2)
    hook = tip + np.array([init.eta_m, -init.xi_m, -depth])
    hook_vel = np.array(init.hook_velocity_m_per_s, dtype=float)
    y = np.zeros(state_size(params))
    if params.load.model == 'particle':
        y[:3], y[3:6] = hook, hook_vel
        return y
    psi, theta, phi = init.bryant_angles_rad
    rot = bryant_matrix(psi, theta, phi)
    w = np.array(init.angular_velocity_rad_per_s, dtype=float)
    r_h = params.load.hook_offset()
    if params.load.coupling == 'full':
        y[:3] = hook - rot @ r_h
        y[3:6] = hook_vel - rot @ np.cross(w, r_h)
    else:
        y[:3], y[3:6] = hook, hook_vel
    if params.load.orientation == 'quaternion':
        y[6:10] = bryant_quaternion(psi, theta, phi)
        y[10:13] = w
    else:
        ct, st = math.cos(theta), math.sin(theta)
        cf, sf = math.cos(phi), math.sin(phi)
        dpsi = (cf * w[0] - sf * w[1]) / ct
        y[6:9] = (psi, theta, phi)
        y[9:12] = (dpsi, sf * w[0] + cf * w[1], w[2] - st * dpsi)
    return y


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
        return self.table[:, kn.OUTPUT_COLUMNS.index(name)]

    @property
    def t(self) -> Vec:
        """Times in seconds."""
        return self.t_ns / NS

    def vector(self, prefix: str, suffixes: tuple[str, ...] = ('x', 'y', 'z')) -> Vec:
        """Columns prefix_x, prefix_y, prefix_z (or other suffixes) as an (n, k) array."""
        return np.column_stack([self[f'{prefix}_{s}'] for s in suffixes])


def output_table(t_ns: npt.NDArray[np.int64], states: Vec, auxes: Vec, segs: SegmentTable,
                 p: Vec, unwrap: bool) -> Vec:
    """Section 7 quantities for every state row; Psi and Phi unwrapped along time if asked."""
    table = np.zeros((len(t_ns), kn.N_OUT))
    kn.fill_outputs(t_ns / NS, states, auxes, segs.t, segs.q, segs.v, segs.a, p, table)
    if unwrap and len(t_ns) > 1:
        for name in ('psi', 'phi'):
            col = kn.OUTPUT_COLUMNS.index(name)
            table[:, col] = np.unwrap(table[:, col])
    return table


def integrate(params: DynamicsParams, p: Vec, y0: Vec, t_ns: npt.NDArray[np.int64],
              segs: SegmentTable, method: str, *,
              step: Vec | None = None) -> tuple[int, int, Vec, Vec, dict[str, float]]:
    """Run one of the two integrators over the output times t_ns (starting at y0).

    Args:
        step: (1,) the adaptive integrator's next step size (s; 0: its default), updated in
            place, so that a run integrated piece by piece is the run integrated at once.
    Returns:
        (status, rows filled, states (n, ny), aux (n, N_AUX), counters).
    """
    t_out = t_ns / NS
    states = np.zeros((len(t_out), len(y0)))
    auxes = np.zeros((len(t_out), kn.N_AUX))
    start = time.perf_counter()
    if method == 'adaptive':
        counters = np.zeros(3, dtype=np.int64)
        status, rows = kn.run_adaptive(y0, t_out, segs.t, segs.q, segs.v, segs.a, p,
                                       params.rtol, params.atol, 50_000_000, *_TABLEAU,
                                       states, auxes, counters,
                                       np.zeros(1) if step is None else step)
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
             method: str | None = None,
             progress: Callable[[float, float], None] | None = None) -> Trajectory:
    """Integrate a duty cycle offline and return the section 7 quantities at rate_hz.

    The run is integrated in pieces of about CHUNK_WALL_S wall time; the pieces join exactly
    (the state, and the adaptive step size, carry over), so the result does not depend on them.

    Args:
        params: the crane and load.
        cycle: the duty cycle (its own limits already checked on params).
        duration_s: how long to run; default the cycle's duration.
        method: 'adaptive' or 'fixed_step'; default params.method.
        progress: called with (simulated s, total s) after every CHUNK_S of simulated time
            and at the end.
    Returns:
        The trajectory; on a model failure its status and message say why and it ends at the
        last good output step.
    Raises:
        ParameterError: the run would need more than MAX_OUTPUT_STEPS output steps.
    """
    end_ns = to_ns(cycle.duration_s if duration_s is None else duration_s)
    step_ns = params.step_ns
    check_output_steps(end_ns, step_ns, duration_s)
    t_ns = np.arange(0, end_ns + 1, step_ns, dtype=np.int64)
    if t_ns[-1] != end_ns:
        t_ns = np.append(t_ns, end_ns)
    segs = cycle_segments(cycle, params.q0, end_ns)
    p = parameter_vector(params)
    y = initial_state(params)
    states = np.zeros((len(t_ns), len(y)))
    auxes = np.zeros((len(t_ns), kn.N_AUX))
    stats: dict[str, float] = {}
    step = np.array([min(1e-3, end_ns / NS)])
    chunk, first, rows, status = 1, 0, 0, kn.OK
    reported = 0.0
    while first < len(t_ns) - 1 or rows == 0:
        last = min(first + chunk, len(t_ns) - 1)
        start = time.perf_counter()
        status, filled, part, part_aux, part_stats = integrate(
            params, p, y, t_ns[first:last + 1], segs, method or params.method, step=step)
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
            progress(done, end_ns / NS)
    states, auxes = states[:rows], auxes[:rows]
    table = output_table(t_ns[:rows], states, auxes, segs, p,
                         unwrap=params.load.orientation == 'quaternion')
    message = ''
    if status != kn.OK:
        message = (f'{kn.STATUS_TEXT[status]} at t = {t_ns[rows - 1] / NS:.6f} s '
                   f'(load.model = {params.load.model}, rope.model = {params.rope.model})')
    return Trajectory(t_ns[:rows], table, status, message, stats)


class CraneSimulator:
    """Steps the model one output period at a time under velocity commands (the node's core).

    A command holds the actuator rates at the end of the step it drives; across the step the
    rates ramp linearly from the previous command, so trapezoid pulses sampled on the step grid
    are followed exactly.
    """

    def __init__(self, params: DynamicsParams) -> None:
        self.params = params
        self._p = parameter_vector(params)
        self.reset()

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
                                                'fixed_step')
        self.aux = auxes[0]
        self._segs = segs

    def step(self, rates_end: Vec) -> None:
        """Advance one period with the rates ramping to rates_end (4,), rad/s or m/s.

        Raises:
            ModelError: an actuator would pass its limit, or the model failed (NaN, a rigid
                rope that would push, the Bryant-angle singularity); the state is left at the
                start of the step.
        """
        step_ns = self.params.step_ns
        rates_end = np.asarray(rates_end, dtype=float)
        segs = command_segment(self.q, self.rates, rates_end, self.t_ns, step_ns)
        hit = limit_violation(segs, self.params.q_low, self.params.q_high)
        if hit is not None:
            i, t, x, limit = hit
            raise ModelError(
                f'{ACTUATORS[i]} commanded past its limit {limit:g} m at t = {t:.3f} s (to '
                f'{x:.6g} m by the end of the step; crane.{ACTUATORS[i]}_limits_m)')
        t_ns = np.array([self.t_ns, self.t_ns + step_ns], dtype=np.int64)
        status, rows, states, auxes, _ = integrate(self.params, self._p, self.y, t_ns, segs,
                                                   'fixed_step')
        if status != kn.OK:
            raise ModelError(f'{kn.STATUS_TEXT[status]} at t = {t_ns[1] / NS:.6f} s')
        self.y = states[1]
        self.aux = auxes[1]
        self.q = segs.q[0] + segs.v[0] * step_ns / NS + 0.5 * segs.a[0] * (step_ns / NS) ** 2
        self.accel = segs.a[0]
        self.rates = rates_end
        self.t_ns += step_ns
        self._segs = segs

    def outputs(self) -> Vec:
        """Section 7 quantities (N_OUT,) of the current state; q'' as the last step's."""
        table = output_table(np.array([self.t_ns], dtype=np.int64), self.y[None, :],
                             self.aux[None, :], self._segs, self._p, unwrap=False)
        return table[0]
