"""The compiled step of N cranes at once: one call advances every crane by one control period
and fills its observation, reward and end flags (the environments of crane_sim.envs are thin
Python around it; this module imports no Gymnasium).

Each crane steps exactly as CraneSimulator.step does (the same command segment, the same RK4
kernel run_fixed with the same substeps, the same output row), so that an environment's run
equals the offline closed loop's bit for bit; the single environment is this kernel with N = 1.
"""
from __future__ import annotations

import math

import numpy as np

from crane_sim.model import kernels as kn
from crane_sim.model._jit import njit
from crane_sim.model.drives import limit_load_moment, limit_rate
from crane_sim.model.outriggers import stability_on
from crane_sim.model.profiles import NS

Q_AT = kn.OUTPUTS.offset('q')
"""Columns of the actuator positions (kernels.OUTPUTS, as the others here)."""
RATE_AT = kn.OUTPUTS.offset('q_rate')
SWAY_AT = kn.OUTPUTS.offset('sway')
"""Columns of the radial sway, tangential sway, rope angle (rad)."""
HOOK_AT = kn.OUTPUTS.offset('hook')
WINCH_AT = kn.COLUMN['winch']

N_OBS = 17
"""Observation: actuator positions (4), rates (4), sway radial/tangential/rope angle (3),
their rates (3), hook minus target (3)."""

RUNNING, DONE, LIMIT, FAILED, TIME_UP, TIPPED = 0, 1, 2, 3, 4, 5
"""What a step ended with: still running, the task done (terminated), an actuator commanded
past its position limit (terminated), the model failed (terminated), the time limit
(truncated), the crane tipped at the step's end (terminated; its row is the tipping step's)."""
MARGIN_AT = kn.COLUMN['tipping_margin']
EDGE_AT = kn.COLUMN['critical_edge']
UTILISATION_AT = kn.COLUMN['utilisation']

COST_CAP = 10.0
"""The cost rate (1/s) is capped here; a step that ends the episode by a limit or a failure
costs COST_CAP for every second left, so that no policy gains by ending an episode early."""


@njit
def _beyond(q0, v, a, dt, low, high):
    """Whether q0 + v tau + a tau^2 / 2 leaves [low, high] for tau in [0, dt] (as
    profiles.limit_violation)."""
    lo = min(q0, q0 + v * dt + 0.5 * a * dt * dt)
    hi = max(q0, q0 + v * dt + 0.5 * a * dt * dt)
    if a != 0.0 and 0.0 < -v / a < dt:
        tau = -v / a
        x = q0 + v * tau + 0.5 * a * tau * tau
        lo, hi = min(lo, x), max(hi, x)
    return lo < low - 1e-12 or hi > high + 1e-12


@njit
def observe(row, target, gravity, obs_low, obs_high, obs, sway_rate):
    """Fill obs (N_OBS,) float32 from an output row, clipped into [obs_low, obs_high]; returns
    the sway amplitude (rad) and the hook's distance from the target (m)."""
    kn.sway_rates_row(row, sway_rate)
    vals = np.empty(N_OBS)
    for i in range(4):
        vals[i] = row[Q_AT + i]
        vals[4 + i] = row[RATE_AT + i]
    for i in range(3):
        vals[8 + i] = row[SWAY_AT + i]
        vals[11 + i] = sway_rate[i]
        vals[14 + i] = row[HOOK_AT + i] - target[i]
    for i in range(N_OBS):
        obs[i] = min(max(vals[i], obs_low[i]), obs_high[i])
    omega2 = gravity / row[WINCH_AT]
    amplitude = math.sqrt(vals[8] ** 2 + vals[9] ** 2
                          + (vals[11] ** 2 + vals[12] ** 2) / omega2)
    distance = math.sqrt(vals[14] ** 2 + vals[15] ** 2 + vals[16] ** 2)
    return amplitude, distance


# Columns of the per-crane float array (N, N_F) and int array (N, N_I), and the constants.
F_Q, F_RATE, F_TARGET, F_REF, F_DISTANCE, F_AMPLITUDE, N_F = 0, 4, 8, 11, 13, 14, 15
I_T, I_END_T, I_DONE_FROM, I_END, N_I = 0, 1, 2, 3, 4
K_LOW, K_HIGH, K_MAX_RATE, K_TOL, K_SCALE, K_ACTION_HIGH, K_OBS_LOW, K_OBS_HIGH = (
    0, 4, 8, 12, 16, 20, 24, 24 + N_OBS)
K_GRAVITY = 24 + 2 * N_OBS
K_MAX_ACCEL = K_GRAVITY + 1
K_ACCEL_ACTION = K_MAX_ACCEL + 4
N_K = K_ACCEL_ACTION + 1
ACTION_OK, ACTION_NOT_FINITE, ACTION_BEYOND = 0, 1, 2


@njit
def check_actions(actions, k, commands):
    """commands (N, 4) = actions (N, 4) times the scale, clipped to the box; returns
    (ACTION_OK or the first fault, the crane, the actuator). An action within 1e-6 of its
    bound is taken as the bound."""
    n = actions.shape[0]
    for e in range(n):
        for i in range(4):
            a = actions[e, i]
            high = k[K_ACTION_HIGH + i]
            if not math.isfinite(a):
                return ACTION_NOT_FINITE, e, i
            if abs(a) > high * (1.0 + 1e-6):
                return ACTION_BEYOND, e, i
            commands[e, i] = min(max(a, -high), high) * k[K_SCALE + i]
    return ACTION_OK, -1, -1


@njit
def step_batch(active, ys, f, g, commands, ps, k, rows, obs, rewards, step_ns, substeps):
    """Advance every active crane by one control period under its commanded rates.

    Args:
        active: (N,) bool, the cranes to step (the others are left as they are).
        ys: (N, ny) states, updated.
        f: (N, N_F) per crane: actuator positions (4), rates (4), the hook's target (3, m,
            world), the distance (m) and sway amplitude (rad) the cost is scaled by, then the
            hook's distance from the target (m) and the sway amplitude (rad), updated.
        g: (N, N_I) int64 per crane: time (ns), time limit (ns), the time before which the
            task cannot be done (a gust still blowing, ns), and how the step ended (RUNNING,
            DONE, LIMIT, FAILED or TIME_UP), updated.
        commands: (N, 4) the rates commanded for the step's end (rad/s, m/s); replaced by
            the rates the drives reach (drives.limit_load_moment, then drives.limit_rate).
        ps: (N, N_P) parameter vectors.
        k: (N_K,) constants: position limits low and high (4 each), max rates (4), done
            tolerances (hook distance m, sway amplitude rad, rate fraction of max rate,
            unused), action scale and bound (4 each), observation box low and high (N_OBS
            each), gravity (m/s^2), max accelerations (4, rad/s^2 or m/s^2), and 1.0 where
            the commands are accelerations (action='accel': the rate at the step's end is the
            rate now plus the command times the step, within +-max rate), else 0.0.
        rows: (N, N_OUT) the output rows, updated; obs: (N, N_OBS) float32, filled;
            rewards: (N,) filled.
        step_ns: the control period (ns); substeps: RK4 substeps per period.
    """
    n, ny = ys.shape
    dt = step_ns / NS
    seg_t = np.empty(2)
    seg_q = np.empty((1, 4))
    seg_v = np.empty((1, 4))
    seg_a = np.empty((1, 4))
    t_out = np.empty(2)
    states = np.empty((2, ny))
    auxes = np.empty((2, kn.N_AUX))
    sway_rate = np.empty(3)
    obs_low = k[K_OBS_LOW:K_OBS_LOW + N_OBS]
    obs_high = k[K_OBS_HIGH:K_OBS_HIGH + N_OBS]
    for e in range(n):
        if not active[e]:
            continue
        p = ps[e]
        t0 = g[e, I_T]
        seg_t[0] = t0 / NS
        seg_t[1] = (t0 + step_ns) / NS
        t_out[0] = seg_t[0]
        t_out[1] = seg_t[1]
        limit = False
        for i in range(4):
            if k[K_ACCEL_ACTION] > 0.0:
                rate = f[e, F_RATE + i] + commands[e, i] * dt
                commands[e, i] = min(max(rate, -k[K_MAX_RATE + i]), k[K_MAX_RATE + i])
        # The load moment limiter (stability.limiter; its state in p), at the step's start.
        limit_load_moment(p, f[e, F_Q:F_Q + 4], rows[e, UTILISATION_AT], commands[e], dt)
        for i in range(4):
            # The drive ramps at its max_accel towards the commanded rate, as the stepper's.
            commands[e, i] = limit_rate(f[e, F_RATE + i], commands[e, i],
                                        k[K_MAX_ACCEL + i] * dt)
            seg_q[0, i] = f[e, F_Q + i]
            seg_v[0, i] = f[e, F_RATE + i]
            seg_a[0, i] = (commands[e, i] - f[e, F_RATE + i]) / dt
            if _beyond(seg_q[0, i], seg_v[0, i], seg_a[0, i], dt, k[K_LOW + i],
                       k[K_HIGH + i]):
                limit = True
        remaining = (g[e, I_END_T] - t0) / NS
        if limit:
            rewards[e] = -COST_CAP * remaining
            g[e, I_END] = LIMIT
            continue
        status, _ = kn.run_fixed(ys[e], t_out, seg_t, seg_q, seg_v, seg_a, p, substeps,
                                 states, auxes)
        if status != kn.OK:
            rewards[e] = -COST_CAP * remaining
            g[e, I_END] = FAILED
            continue
        for i in range(ny):
            ys[e, i] = states[1, i]
        for i in range(4):
            f[e, F_Q + i] = (seg_q[0, i] + seg_v[0, i] * step_ns / NS
                             + 0.5 * seg_a[0, i] * dt ** 2)
            f[e, F_RATE + i] = commands[e, i]
        g[e, I_T] = t0 + step_ns
        kn.fill_outputs(t_out[1:], states[1:], auxes[1:], seg_t, seg_q, seg_v, seg_a, p,
                        rows[e:e + 1])
        amplitude, distance = observe(rows[e], f[e, F_TARGET:F_TARGET + 3], k[K_GRAVITY],
                                      obs_low, obs_high, obs[e], sway_rate)
        f[e, F_DISTANCE] = distance
        f[e, F_AMPLITUDE] = amplitude
        if stability_on(p) and rows[e, MARGIN_AT] < 0.0:
            rewards[e] = -COST_CAP * remaining
            g[e, I_END] = TIPPED
            continue
        cost = 1.0 + (distance / f[e, F_REF]) ** 2 + (amplitude / f[e, F_REF + 1]) ** 2
        rewards[e] = -min(cost, COST_CAP) * dt
        still = True
        for i in range(4):
            if abs(commands[e, i]) > k[K_TOL + 2] * k[K_MAX_RATE + i]:
                still = False
        if (still and distance < k[K_TOL] and amplitude < k[K_TOL + 1]
                and g[e, I_T] >= g[e, I_DONE_FROM]):
            g[e, I_END] = DONE
        elif g[e, I_T] >= g[e, I_END_T]:
            g[e, I_END] = TIME_UP
        else:
            g[e, I_END] = RUNNING
