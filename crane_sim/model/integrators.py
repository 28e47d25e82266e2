"""The steppers: classic RK4 with substeps (the node's) and adaptive DOP853 (offline runs).

Both know the model only as equations.rhs / finish_step / step_status, land exactly on every
output time and every actuator segment boundary, and fill states and auxes row by row.
``rk4_stable_step`` is the stability bound the node's substeps are chosen against.
"""
from __future__ import annotations

import math

import numpy as np

from crane_sim.model._jit import njit
from crane_sim.model.enums import Status
from crane_sim.model.equations import OK, finish_step, projects, rhs, step_status
from crane_sim.model.kinematics import segment_index
from crane_sim.model.vectors import AUX_DRIFT, N_AUX

FAIL_STEP_SIZE = int(Status.FAIL_STEP_SIZE)
FAIL_MAX_STEPS = int(Status.FAIL_MAX_STEPS)


@njit
def run_fixed(y0, t_out, seg_t, seg_q, seg_v, seg_a, p, substeps, states, auxes):
    """Classic RK4 with ``substeps`` equal substeps per output interval, split at breakpoints.

    Args:
        y0: initial state at t_out[0].
        t_out: output times (n,), s; states (n, len(y0)) and auxes (n, N_AUX) are filled.
        seg_t, seg_q, seg_v, seg_a: the SegmentTable covering [t_out[0], t_out[-1]].
        p: parameter vector; substeps: RK4 substeps per output interval.
    Returns:
        (status, number of output rows filled).
    """
    ny = y0.shape[0]
    y = y0.copy()
    k1, k2, k3, k4 = np.empty(ny), np.empty(ny), np.empty(ny), np.empty(ny)
    tmp = np.empty(ny)
    aux = np.zeros(N_AUX)
    j = segment_index(seg_t, t_out[0], 0)
    rhs(t_out[0], y, seg_t[j], seg_q[j], seg_v[j], seg_a[j], p, k1, aux)
    states[0] = y
    auxes[0] = aux
    status = step_status(y, p, aux)
    if status != OK:
        return status, 1
    for k in range(t_out.shape[0] - 1):
        drift = 0.0
        t_a, t_b = t_out[k], t_out[k + 1]
        h_sub = (t_b - t_a) / substeps
        for n in range(substeps):
            t = t_a + n * h_sub
            t_end = t_b if n == substeps - 1 else t_a + (n + 1) * h_sub
            while t < t_end:
                j = segment_index(seg_t, t, j)
                t_next = min(t_end, seg_t[j + 1])
                if t_end - t_next < 1e-12:
                    t_next = t_end
                h = t_next - t
                s0, sq, sv, sa = seg_t[j], seg_q[j], seg_v[j], seg_a[j]
                rhs(t, y, s0, sq, sv, sa, p, k1, aux)
                for i in range(ny):
                    tmp[i] = y[i] + 0.5 * h * k1[i]
                rhs(t + 0.5 * h, tmp, s0, sq, sv, sa, p, k2, aux)
                for i in range(ny):
                    tmp[i] = y[i] + 0.5 * h * k2[i]
                rhs(t + 0.5 * h, tmp, s0, sq, sv, sa, p, k3, aux)
                for i in range(ny):
                    tmp[i] = y[i] + h * k3[i]
                rhs(t_next, tmp, s0, sq, sv, sa, p, k4, aux)
                for i in range(ny):
                    y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                drift = max(drift, finish_step(t_next, y, s0, sq, sv, sa, p, aux))
                t = t_next
        j = segment_index(seg_t, t_b, j)
        rhs(t_b, y, seg_t[j], seg_q[j], seg_v[j], seg_a[j], p, k1, aux)
        aux[AUX_DRIFT] = drift
        states[k + 1] = y
        auxes[k + 1] = aux
        status = step_status(y, p, aux)
        if status != OK:
            return status, k + 2
    return OK, t_out.shape[0]


@njit
def run_adaptive(y0, t_out, seg_t, seg_q, seg_v, seg_a, p, rtol, atol, max_steps,
                 tab_a, tab_b, tab_c, tab_e3, tab_e5, states, auxes, counters, step):
    """DOP853 (Hairer's 8(5,3) pair, scipy's coefficients) landing on every output time and
    every segment boundary; no dense output is used.

    Args:
        as run_fixed, plus rtol, atol (scaled error atol + rtol |y|), max_steps, the DOP853
        tableau (tab_*), counters (3,) that receive accepted steps, rejected steps and
        right-hand-side evaluations, and step (1,): the first step size to try (s; <= 0: the
        default), replaced by the next one, so that runs split into pieces step as one.
    Returns:
        (status, number of output rows filled).
    """
    n_stages = 12
    safety, min_factor, max_factor = 0.9, 0.2, 10.0
    exponent = -1.0 / 8.0
    ny = y0.shape[0]
    y = y0.copy()
    y_new = np.empty(ny)
    ks = np.empty((n_stages + 1, ny))
    tmp = np.empty(ny)
    aux = np.zeros(N_AUX)
    aux_new = np.zeros(N_AUX)
    j = segment_index(seg_t, t_out[0], 0)
    t = t_out[0]
    rhs(t, y, seg_t[j], seg_q[j], seg_v[j], seg_a[j], p, ks[0], aux)
    nfev = 1
    states[0] = y
    auxes[0] = aux
    status = step_status(y, p, aux)
    if status != OK:
        return status, 1
    h_prop = step[0] if step[0] > 0.0 else min(1e-3, t_out[-1] - t_out[0])
    n_acc = 0
    n_rej = 0
    for k in range(t_out.shape[0] - 1):
        t_b = t_out[k + 1]
        drift = 0.0
        while t < t_b:
            target = min(t_b, seg_t[j + 1])
            if t_b - target < 1e-12:
                target = t_b
            s0, sq, sv, sa = seg_t[j], seg_q[j], seg_v[j], seg_a[j]
            while True:
                landing = t + h_prop >= target - 1e-12
                h = target - t if landing else h_prop
                for s in range(1, n_stages):
                    for i in range(ny):
                        acc_i = 0.0
                        for r in range(s):
                            acc_i += tab_a[s, r] * ks[r, i]
                        tmp[i] = y[i] + h * acc_i
                    rhs(t + tab_c[s] * h, tmp, s0, sq, sv, sa, p, ks[s], aux_new)
                for i in range(ny):
                    acc_i = 0.0
                    for r in range(n_stages):
                        acc_i += tab_b[r] * ks[r, i]
                    y_new[i] = y[i] + h * acc_i
                t_new = target if landing else t + h
                rhs(t_new, y_new, s0, sq, sv, sa, p, ks[n_stages], aux_new)
                nfev += n_stages
                err5 = 0.0
                err3 = 0.0
                for i in range(ny):
                    scale = atol + max(abs(y[i]), abs(y_new[i])) * rtol
                    e5 = 0.0
                    e3 = 0.0
                    for r in range(n_stages + 1):
                        e5 += tab_e5[r] * ks[r, i]
                        e3 += tab_e3[r] * ks[r, i]
                    err5 += (e5 / scale) ** 2
                    err3 += (e3 / scale) ** 2
                if err5 == 0.0 and err3 == 0.0:
                    err = 0.0
                else:
                    err = h * err5 / math.sqrt((err5 + 0.01 * err3) * ny)
                if err <= 1.0:
                    factor = max_factor if err == 0.0 else min(max_factor,
                                                               safety * err ** exponent)
                    h_prop = max(h_prop, h * factor) if landing else h * factor
                    break
                n_rej += 1
                if not math.isfinite(err):
                    factor = min_factor
                else:
                    factor = max(min_factor, safety * err ** exponent)
                h_prop = h * factor
                if h_prop < 1e-12:
                    counters[0], counters[1], counters[2] = n_acc, n_rej, nfev
                    step[0] = h_prop
                    return FAIL_STEP_SIZE, k + 1
            n_acc += 1
            t = t_new
            for i in range(ny):
                y[i] = y_new[i]
            for i in range(N_AUX):
                aux[i] = aux_new[i]
            j_next = segment_index(seg_t, t, j)
            at_boundary = j_next != j
            j = j_next
            moved = finish_step(t, y, seg_t[j], seg_q[j], seg_v[j], seg_a[j], p, aux)
            drift = max(drift, moved)
            if at_boundary or projects(p):
                # The state or the actuator acceleration changed under the last stage.
                rhs(t, y, seg_t[j], seg_q[j], seg_v[j], seg_a[j], p, ks[0], aux)
                nfev += 1
            else:
                for i in range(ny):
                    ks[0, i] = ks[n_stages, i]
            status = step_status(y, p, aux)
            if status == OK and n_acc > max_steps:
                status = FAIL_MAX_STEPS
            if status != OK:
                states[k + 1] = y
                auxes[k + 1] = aux
                counters[0], counters[1], counters[2] = n_acc, n_rej, nfev
                step[0] = h_prop
                return status, k + 2
        aux[AUX_DRIFT] = drift
        states[k + 1] = y
        auxes[k + 1] = aux
    counters[0], counters[1], counters[2] = n_acc, n_rej, nfev
    step[0] = h_prop
    return OK, t_out.shape[0]

