"""The steppers: classic RK4 with substeps (the node's) and adaptive DOP853 (offline runs).

Both know the model as equations.rhs / finish_step / step_status and the tensions of its aux
vector (contact_pattern: DOP853 ends a step where a rope or sling goes slack or taut), end their
steps exactly at every actuator segment boundary, and fill states and auxes row by row: RK4
lands on every output time, DOP853 takes the steps its tolerance allows and interpolates the
outputs inside a step with its continuous extension (dense output, docs/model.md). The RK4
stability bound the node's substeps are chosen against is crane_sim.model.stability's.
"""
from __future__ import annotations

import math

import numpy as np

from crane_sim.model._jit import borrow, njit
from crane_sim.model.enums import Status
from crane_sim.model.equations import OK, finish_step, projects, rhs, step_status
from crane_sim.model.kinematics import segment_index
from crane_sim.model.vectors import AUX_DRIFT, AUX_SLING_T, AUX_TENSION, N_AUX

FAIL_STEP_SIZE = int(Status.FAIL_STEP_SIZE)
FAIL_MAX_STEPS = int(Status.FAIL_MAX_STEPS)
N_STAGES = 12
"""DOP853's stages per step; stage N_STAGES is f at the step's end."""
N_STAGES_EXTENDED = 16
"""With the three extra stages of its continuous extension."""
N_INTERP = 7
"""Coefficient vectors of the continuous extension (a polynomial of degree 7)."""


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
    work = np.empty((6, y0.shape[0]))
    work[0] = y0
    aux = np.zeros(N_AUX)
    # work and aux are this function's own: passed with their reference counts, since numba
    # releases an array after its last use, and a borrow as the last use freed them before
    # _fixed ran (a heap corruption: the master's crash at exit of issue 27).
    return _fixed(borrow(t_out), borrow(seg_t), borrow(seg_q), borrow(seg_v), borrow(seg_a),
                  borrow(p), substeps, borrow(states), borrow(auxes), work, aux)


@njit
def _fixed(t_out, seg_t, seg_q, seg_v, seg_a, p, substeps, states, auxes, work, aux):
    """run_fixed on borrowed arrays (_jit.borrow); work (6, ny) holds y0, then scratch."""
    ny = work.shape[1]
    y, k1, k2, k3, k4, tmp = work[0], work[1], work[2], work[3], work[4], work[5]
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
def contact_pattern(aux):
    """Bit mask of the lines that pull (tension > 0): bit 0 the rope, bits 1-4 the slings."""
    pattern = 1 if aux[AUX_TENSION] > 0.0 else 0
    for s in range(4):
        if aux[AUX_SLING_T + s] > 0.0:
            pattern |= 2 << s
    return pattern


@njit
def stage_state(h, y, ks, coef, n, acc, out):
    """out = y + h sum_r coef[r] ks[r] over r < n, each entry summed in the order r = 0, 1, ...
    (the loop over r outside, so that the inner loop runs along the state); acc is scratch."""
    ny = y.shape[0]
    for i in range(ny):
        acc[i] = 0.0
    for r in range(n):
        c = coef[r]
        for i in range(ny):
            acc[i] += c * ks[r, i]
    for i in range(ny):
        out[i] = y[i] + h * acc[i]


@njit
def dense_stages(t, h, y, ks, tab_a, tab_c, s0, sq, sv, sa, p, tmp, acc, aux):
    """The three extra stages of DOP853's continuous extension (ks[13:16]) of the step of
    size h (s) from (t, y) whose stages ks[0:13] are known; tmp, acc and aux are scratch."""
    for s in range(N_STAGES + 1, N_STAGES_EXTENDED):
        stage_state(h, y, ks, tab_a[s], s, acc, tmp)
        rhs(t + tab_c[s] * h, tmp, s0, sq, sv, sa, p, ks[s], aux)


@njit
def dense_coefficients(h, y, y_new, ks, tab_d, coef):
    """coef (N_INTERP, ny): the polynomial of Hairer's 7th-order continuous extension of the
    step of size h (y -> y_new, stages ks[0:16]), as scipy's Dop853DenseOutput builds it."""
    ny = y.shape[0]
    for i in range(ny):
        delta = y_new[i] - y[i]
        coef[0, i] = delta
        coef[1, i] = h * ks[0, i] - delta
        coef[2, i] = 2.0 * delta - h * (ks[N_STAGES, i] + ks[0, i])
    for r in range(N_INTERP - 3):
        row = coef[3 + r]
        for i in range(ny):
            row[i] = 0.0
        for s in range(N_STAGES_EXTENDED):
            d = tab_d[r, s]
            for i in range(ny):
                row[i] += d * ks[s, i]
        for i in range(ny):
            row[i] = h * row[i]


@njit
def dense_state(x, y, coef, out):
    """The continuous extension (dense_coefficients) at x = (t - t_old) / h in [0, 1] of the
    step from y, evaluated as scipy's Dop853DenseOutput does."""
    for i in range(y.shape[0]):
        v = 0.0
        for n in range(N_INTERP):
            v += coef[N_INTERP - 1 - n, i]
            v *= x if n % 2 == 0 else 1.0 - x
        out[i] = v + y[i]


@njit
def run_adaptive(y, t0, t_out, seg_t, seg_q, seg_v, seg_a, p, rtol, atol, max_steps, budget,
                 h_max, tab_a, tab_b, tab_c, tab_e3, tab_e5, tab_d, states, auxes, counters,
                 carry):
    """DOP853 (Hairer's 8(5,3) pair, scipy's coefficients) taking the steps its tolerance
    allows, ending them exactly at every segment boundary and at the last output; outputs
    inside a step come from its 7th-order continuous extension (dense output).

    An output inside a step is the interpolated state, passed through finish_step (the
    quaternion normalised, the rigid rope projected) with the aux of the right-hand side there;
    an output a step ends on is the step's end state, its quaternion normalised. Between
    outputs the quaternion is left as the steps carry it (its norm off 1 by about the
    tolerance; the right-hand side reads the rotation normalised), so that the derivative at
    a step's end serves as the next step's first stage; the rigid rope is projected after
    every step, and its derivative evaluated afresh. A step across which any stage sees
    another set of pulling lines (contact_pattern: the rope or a sling going slack or taut) is
    done again to end at its first inner output, so that no output is interpolated across the
    switch (the step in between still spans it, as stepping to every output did).

    Args:
        y: state at t0 (s), replaced by the state where the call stopped (a step end).
        t_out: output times, t_out[0] >= t0 (an output at t0 is y itself); states
            (len(t_out), len(y)) and auxes (len(t_out), N_AUX) are filled row by row.
        seg_t, seg_q, seg_v, seg_a: the SegmentTable covering [t0, t_out[-1]].
        p: parameter vector; rtol, atol: scaled error atol + rtol |y|.
        max_steps: the most accepted steps of the whole run (counters[0] counts them).
        budget: accepted steps this call takes before it returns at a step end (<= 0: all).
        h_max: the longest step (s; <= 0: none), the stability bound of the model's fastest
            mode: past it a quiet solution lets the steps grow until its error estimate is
            noise and the fast mode is integrated at the edge of stability.
        tab_*: DOP853's tableau (A, B, C up to the extended stages, E3, E5, D).
        counters: (3,) accepted steps, rejected steps, right-hand-side evaluations, added to.
        carry: (3,) the next step size (s; <= 0: the default), the largest rigid-rope drift
            since the last output (m) and, on return, the time the call stopped at (s): the
            next call starts from (carry[2], y) with the same carry, and the run so pieced
            takes exactly the steps, and gives exactly the outputs, of one call.
    Returns:
        (status, number of output rows filled).
    """
    work = np.empty((N_STAGES_EXTENDED + 4 + N_INTERP, y.shape[0]))
    auxes_work = np.zeros((3, N_AUX))
    # work and auxes_work not borrowed: see run_fixed.
    return _adaptive(borrow(y), t0, borrow(t_out), borrow(seg_t), borrow(seg_q), borrow(seg_v),
                     borrow(seg_a), borrow(p), rtol, atol, max_steps, budget, h_max,
                     borrow(tab_a), borrow(tab_b), borrow(tab_c), borrow(tab_e3), borrow(tab_e5),
                     borrow(tab_d), borrow(states), borrow(auxes), borrow(counters),
                     borrow(carry), work, auxes_work)


@njit
def _adaptive(y, t0, t_out, seg_t, seg_q, seg_v, seg_a, p, rtol, atol, max_steps, budget,
              h_max, tab_a, tab_b, tab_c, tab_e3, tab_e5, tab_d, states, auxes, counters, carry,
              work, auxes_work):
    """run_adaptive on borrowed arrays (_jit.borrow); work (N_STAGES_EXTENDED + 4 + N_INTERP,
    ny) and auxes_work (3, N_AUX) are its scratch."""
    safety, min_factor, max_factor = 0.9, 0.2, 10.0
    exponent = -1.0 / 8.0
    ny = y.shape[0]
    n_out = t_out.shape[0]
    ks = work[:N_STAGES_EXTENDED]
    at = N_STAGES_EXTENDED
    y_new, y_out, tmp, acc = work[at], work[at + 1], work[at + 2], work[at + 3]
    coef = work[at + 4:]
    aux, aux_new, aux_out = auxes_work[0], auxes_work[1], auxes_work[2]
    t_end = t_out[n_out - 1]
    t = t0
    j = segment_index(seg_t, t, 0)
    rhs(t, y, seg_t[j], seg_q[j], seg_v[j], seg_a[j], p, ks[0], aux)
    nfev = 1
    k = 0   # the next output row
    drift = carry[1]
    if t_out[0] == t:
        states[0] = y
        auxes[0] = aux
        k = 1
        status = step_status(y, p, aux)
        if status != OK:
            counters[2] += nfev
            return status, 1
    h_prop = carry[0] if carry[0] > 0.0 else min(1e-3, t_end - t)
    if h_max > 0.0:
        h_prop = min(h_prop, h_max)
    n_acc = 0
    n_rej = 0
    status = OK
    while t < t_end and (budget <= 0 or n_acc < budget):
        target = min(t_end, seg_t[j + 1])
        # A boundary just short of an output moves onto it (as the outputs' own rounding).
        if target < t_end:
            m = k + np.searchsorted(t_out[k:], target - 1e-12)
            if m < n_out and 0.0 < t_out[m] - target < 1e-12:
                target = t_out[m]
        s0, sq, sv, sa = seg_t[j], seg_q[j], seg_v[j], seg_a[j]
        pattern = contact_pattern(aux)
        while True:
            landing = t + h_prop >= target - 1e-12
            h = target - t if landing else h_prop
            switched = False
            for s in range(1, N_STAGES):
                stage_state(h, y, ks, tab_a[s], s, acc, tmp)
                rhs(t + tab_c[s] * h, tmp, s0, sq, sv, sa, p, ks[s], aux_new)
                switched = switched or contact_pattern(aux_new) != pattern
            stage_state(h, y, ks, tab_b, N_STAGES, acc, y_new)
            t_new = target if landing else t + h
            rhs(t_new, y_new, s0, sq, sv, sa, p, ks[N_STAGES], aux_new)
            switched = switched or contact_pattern(aux_new) != pattern
            nfev += N_STAGES
            err5 = 0.0
            err3 = 0.0
            for i in range(ny):
                scale = atol + max(abs(y[i]), abs(y_new[i])) * rtol
                e5 = 0.0
                e3 = 0.0
                for r in range(N_STAGES + 1):
                    e5 += tab_e5[r] * ks[r, i]
                    e3 += tab_e3[r] * ks[r, i]
                err5 += (e5 / scale) ** 2
                err3 += (e3 / scale) ** 2
            if err5 == 0.0 and err3 == 0.0:
                err = 0.0
            else:
                err = h * err5 / math.sqrt((err5 + 0.01 * err3) * ny)
            if err <= 1.0 and switched and k < n_out and t_out[k] < t_new - 1e-12:
                # The lines' state changed within the step: redo it to end at the output.
                n_rej += 1
                target = t_out[k]
                continue
            if err <= 1.0:
                factor = max_factor if err == 0.0 else min(max_factor,
                                                           safety * err ** exponent)
                h_prop = max(h_prop, h * factor) if landing else h * factor
                if h_max > 0.0:
                    h_prop = min(h_prop, h_max)
                break
            n_rej += 1
            if not math.isfinite(err):
                factor = min_factor
            else:
                factor = max(min_factor, safety * err ** exponent)
            h_prop = h * factor
            if h_prop < 1e-12:
                status = FAIL_STEP_SIZE
                break
        if status != OK:
            break
        n_acc += 1
        # Outputs inside the step, from its continuous extension.
        extended = False
        while k < n_out and t_out[k] < t_new and not (landing and t_new - t_out[k] < 1e-12):
            if not extended:
                dense_stages(t, h, y, ks, tab_a, tab_c, s0, sq, sv, sa, p, tmp, acc, aux_out)
                dense_coefficients(h, y, y_new, ks, tab_d, coef)
                nfev += N_STAGES_EXTENDED - N_STAGES - 1
                extended = True
            t_k = t_out[k]
            dense_state((t_k - t) / h, y, coef, y_out)
            moved = finish_step(t_k, y_out, s0, sq, sv, sa, p, aux_out)
            rhs(t_k, y_out, s0, sq, sv, sa, p, tmp, aux_out)
            nfev += 1
            aux_out[AUX_DRIFT] = max(drift, moved)
            drift = 0.0
            states[k] = y_out
            auxes[k] = aux_out
            k += 1
            status = step_status(y_out, p, aux_out)
            if status != OK:
                break
        if status != OK:
            break
        t = t_new
        for i in range(ny):
            y[i] = y_new[i]
        for i in range(N_AUX):
            aux[i] = aux_new[i]
        j_next = segment_index(seg_t, t, j)
        at_boundary = j_next != j
        j = j_next
        if projects(p):
            # The rigid rope's projection moves the state: its derivative afresh.
            moved = finish_step(t, y, seg_t[j], seg_q[j], seg_v[j], seg_a[j], p, aux)
            drift = max(drift, moved)
            rhs(t, y, seg_t[j], seg_q[j], seg_v[j], seg_a[j], p, ks[0], aux)
            nfev += 1
        elif at_boundary:
            # The actuator acceleration changed under the last stage.
            rhs(t, y, seg_t[j], seg_q[j], seg_v[j], seg_a[j], p, ks[0], aux)
            nfev += 1
        else:
            for i in range(ny):
                ks[0, i] = ks[N_STAGES, i]
        status = step_status(y, p, aux)
        if status == OK and counters[0] + n_acc > max_steps:
            status = FAIL_MAX_STEPS
        if k < n_out and (status != OK or t_out[k] - t < 1e-12):
            # The step ends on an output (or failed: its state is the next row, as before).
            aux[AUX_DRIFT] = drift
            drift = 0.0
            for i in range(ny):
                y_out[i] = y[i]
            if not projects(p):
                finish_step(t, y_out, seg_t[j], seg_q[j], seg_v[j], seg_a[j], p, aux)
            states[k] = y_out
            auxes[k] = aux
            k += 1
        if status != OK:
            break
    counters[0] += n_acc
    counters[1] += n_rej
    counters[2] += nfev
    carry[0] = h_prop
    carry[1] = drift
    carry[2] = t
    return status, k
