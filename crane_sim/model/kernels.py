"""Right-hand sides and steppers of the crane-load model, on flat arrays.

Compiled by numba where it is installed; the same source runs as plain Python where it is not
(or with NUMBA_DISABLE_JIT=1). Parameters travel as one float vector ``p`` laid out by the P_*
indices below (built by crane_sim.model.system); actuator motion travels as a SegmentTable's
arrays. Times are float seconds here; the callers keep integer nanoseconds.
"""
from __future__ import annotations

import math

import numpy as np

try:
    from numba import njit
except ImportError:  # pragma: no cover - exercised on installs without numba
    def njit(*args, **kwargs):  # type: ignore[no-redef]
        """Stand-in for numba.njit: the plain Python function."""
        if args and callable(args[0]):
            return args[0]
        return lambda fun: fun

# Layout of the parameter vector p.
P_G = 0            # gravity, m/s^2
P_HEEL = 1         # heel pivot in the platform frame (3), m
P_CYL_A = 4        # a, m
P_CYL_BETA = 5     # beta, rad
P_CYL_D = 6        # d, m
P_K = 7            # rope stiffness, N/m
P_C = 8            # rope damping, N s/m
P_MASS = 9         # kg
P_RH = 10          # hook-up point in the body frame (3), m
P_ROPE = 13        # ROPE_* code
P_LOAD = 14        # LOAD_* code
P_ORIENT = 15      # ORIENT_* code
P_BAUM = 16        # Baumgarte frequency of the rigid rope, rad/s
P_MIN_COS = 17     # smallest |cos(Theta)| accepted with Bryant angles
P_JC = 18          # J_C row-major (9), kg m^2
P_JC_INV = 27      # inverse of J_C (9)
P_JH = 36          # J_H row-major (9)
P_JH_INV = 45      # inverse of J_H (9)
N_P = 54

ROPE_ELASTIC, ROPE_RIGID = 0, 1
LOAD_PARTICLE, LOAD_FULL, LOAD_ONE_WAY = 0, 1, 2
ORIENT_QUATERNION, ORIENT_BRYANT = 0, 1

# Auxiliary outputs of the right-hand side.
AUX_TENSION = 0    # rope tension T, N
AUX_STRETCH = 1    # elongation e, m (the constraint violation for the rigid rope)
AUX_STRETCH_RATE = 2
AUX_DRIFT = 3      # rigid rope: largest |dist - l| removed by projection since the last output
N_AUX = 4

# Integration status codes.
OK = 0
FAIL_NAN = 1
FAIL_ROPE_PUSH = 2
FAIL_BRYANT = 3
FAIL_STEP_SIZE = 4
FAIL_MAX_STEPS = 5
STATUS_TEXT = {
    OK: 'ok',
    FAIL_NAN: 'the state became NaN or infinite',
    FAIL_ROPE_PUSH: 'the rigid rope would have to push (tension below zero)',
    FAIL_BRYANT: 'the Bryant angles reached their singularity (cos(Theta) near zero)',
    FAIL_STEP_SIZE: 'the adaptive step size fell below its floor',
    FAIL_MAX_STEPS: 'the adaptive integrator took more steps than allowed',
}


@njit(cache=True)
def actuators_at(t, seg_t0, q0, v0, acc, q, qd, qdd):
    """q, q', q'' (4,) at time t on a segment starting at seg_t0 with q0, v0 and acc."""
    tau = t - seg_t0
    for i in range(4):
        q[i] = q0[i] + v0[i] * tau + 0.5 * acc[i] * tau * tau
        qd[i] = v0[i] + acc[i] * tau
        qdd[i] = acc[i]


@njit(cache=True)
def crane_kinematics(p, q, qd, qdd, out):
    """Boom tip from the actuators (docs/model.md section 2), analytically.

    out[0:3] tip position, out[3:6] velocity, out[6:9] acceleration (world, m, m/s, m/s^2);
    out[9:12] boom angle alpha and its first two derivatives (rad, rad/s, rad/s^2).
    """
    phi, s, boom = q[0], q[1], q[2]
    phid, sd, boomd = qd[0], qd[1], qd[2]
    phidd, sdd, boomdd = qdd[0], qdd[1], qdd[2]
    a, d = p[P_CYL_A], p[P_CYL_D]
    cg = (a * a + d * d - s * s) / (2.0 * a * d)
    gamma = math.acos(min(1.0, max(-1.0, cg)))
    sg = math.sin(gamma)
    ad_sg = a * d * sg
    gd = s * sd / ad_sg
    gdd = (sd * sd + s * sdd - a * d * cg * gd * gd) / ad_sg
    alpha = gamma - p[P_CYL_BETA]
    ca, sa = math.cos(alpha), math.sin(alpha)
    # b = h + L u(alpha) in the platform frame, and its derivatives.
    bx = p[P_HEEL] + boom * ca
    by = p[P_HEEL + 1]
    bz = p[P_HEEL + 2] + boom * sa
    b1x = boomd * ca - boom * gd * sa
    b1z = boomd * sa + boom * gd * ca
    cross = 2.0 * boomd * gd + boom * gdd
    b2x = boomdd * ca - cross * sa - boom * gd * gd * ca
    b2z = boomdd * sa + cross * ca - boom * gd * gd * sa
    # Rotating platform: v = b' + phi' ez x b; a = b'' + 2 phi' ez x b' + phi'' ez x b
    # - phi'^2 (bx, by, 0); all in the platform frame, then rotated by phi.
    vx = b1x - phid * by
    vy = phid * bx
    ax = b2x - phidd * by - phid * phid * bx
    ay = 2.0 * phid * b1x + phidd * bx - phid * phid * by
    cp, sp = math.cos(phi), math.sin(phi)
    out[0] = cp * bx - sp * by
    out[1] = sp * bx + cp * by
    out[2] = bz
    out[3] = cp * vx - sp * vy
    out[4] = sp * vx + cp * vy
    out[5] = b1z
    out[6] = cp * ax - sp * ay
    out[7] = sp * ax + cp * ay
    out[8] = b2z
    out[9] = alpha
    out[10] = gd
    out[11] = gdd


@njit(cache=True)
def quat_to_matrix(w, x, y, z, rot):
    """Body-to-world rotation matrix of the quaternion (w, x, y, z), normalised first."""
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    rot[0, 0] = 1 - 2 * (y * y + z * z)
    rot[0, 1] = 2 * (x * y - w * z)
    rot[0, 2] = 2 * (x * z + w * y)
    rot[1, 0] = 2 * (x * y + w * z)
    rot[1, 1] = 1 - 2 * (x * x + z * z)
    rot[1, 2] = 2 * (y * z - w * x)
    rot[2, 0] = 2 * (x * z - w * y)
    rot[2, 1] = 2 * (y * z + w * x)
    rot[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True)
def bryant_to_matrix(psi, theta, phi, rot):
    """R = Rx(Psi) Ry(Theta) Rz(Phi), body to world."""
    cs, ss = math.cos(psi), math.sin(psi)
    ct, st = math.cos(theta), math.sin(theta)
    cf, sf = math.cos(phi), math.sin(phi)
    rot[0, 0] = ct * cf
    rot[0, 1] = -ct * sf
    rot[0, 2] = st
    rot[1, 0] = ss * st * cf + cs * sf
    rot[1, 1] = -ss * st * sf + cs * cf
    rot[1, 2] = -ss * ct
    rot[2, 0] = -cs * st * cf + ss * sf
    rot[2, 1] = cs * st * sf + ss * cf
    rot[2, 2] = cs * ct


@njit(cache=True)
def orientation(p, y, rot, w):
    """Rotation matrix and body angular velocity (rad/s) from the orientation part y[6:]."""
    if p[P_ORIENT] == ORIENT_QUATERNION:
        quat_to_matrix(y[6], y[7], y[8], y[9], rot)
        w[0], w[1], w[2] = y[10], y[11], y[12]
    else:
        psi, theta, phi = y[6], y[7], y[8]
        dpsi, dtheta, dphi = y[9], y[10], y[11]
        bryant_to_matrix(psi, theta, phi, rot)
        ct, st = math.cos(theta), math.sin(theta)
        cf, sf = math.cos(phi), math.sin(phi)
        w[0] = ct * cf * dpsi + sf * dtheta
        w[1] = -ct * sf * dpsi + cf * dtheta
        w[2] = st * dpsi + dphi


@njit(cache=True)
def orientation_rates(p, y, w, wd, dy):
    """Write d/dt of the orientation part of y, given w and w' in the body frame."""
    if p[P_ORIENT] == ORIENT_QUATERNION:
        qw, qx, qy, qz = y[6], y[7], y[8], y[9]
        dy[6] = 0.5 * (-qx * w[0] - qy * w[1] - qz * w[2])
        dy[7] = 0.5 * (qw * w[0] + qy * w[2] - qz * w[1])
        dy[8] = 0.5 * (qw * w[1] + qz * w[0] - qx * w[2])
        dy[9] = 0.5 * (qw * w[2] + qx * w[1] - qy * w[0])
        dy[10], dy[11], dy[12] = wd[0], wd[1], wd[2]
    else:
        theta, phi = y[7], y[8]
        dpsi, dtheta, dphi = y[9], y[10], y[11]
        ct, st = math.cos(theta), math.sin(theta)
        cf, sf = math.cos(phi), math.sin(phi)
        # w' = B Z'' + (dB/dt) Z'; solve B Z'' = w' - (dB/dt) Z'.
        r1 = wd[0] - (-st * cf * dtheta * dpsi - ct * sf * dphi * dpsi + cf * dphi * dtheta)
        r2 = wd[1] - (st * sf * dtheta * dpsi - ct * cf * dphi * dpsi - sf * dphi * dtheta)
        r3 = wd[2] - ct * dtheta * dpsi
        ddpsi = (cf * r1 - sf * r2) / ct
        dy[6], dy[7], dy[8] = dpsi, dtheta, dphi
        dy[9] = ddpsi
        dy[10] = sf * r1 + cf * r2
        dy[11] = r3 - st * ddpsi


@njit(cache=True)
def mat_vec(p, offset, v, out):
    """out = M v for the 3x3 row-major matrix stored in p[offset:offset + 9]."""
    for i in range(3):
        out[i] = (p[offset + 3 * i] * v[0] + p[offset + 3 * i + 1] * v[1]
                  + p[offset + 3 * i + 2] * v[2])


@njit(cache=True)
def cross(a, b, out):
    """out = a x b (3,)."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def euler_rates(p, inertia, inertia_inv, w, torque, wd):
    """w' = J^-1 (torque - w x J w), body frame; J and J^-1 at p[inertia], p[inertia_inv]."""
    jw = np.empty(3)
    gyro = np.empty(3)
    mat_vec(p, inertia, w, jw)
    cross(w, jw, gyro)
    rhs = np.empty(3)
    for i in range(3):
        rhs[i] = torque[i] - gyro[i]
    mat_vec(p, inertia_inv, rhs, wd)


@njit(cache=True)
def rhs(t, y, seg_t0, q0, v0, acc, p, dy, aux):
    """dy = f(t, y) of the selected load model; aux gets tension, stretch and stretch rate.

    State layouts: particle [H, v_H]; rigid_body full [x_C, v_C, orientation, rates];
    rigid_body one_way [H, v_H, orientation, rates]; orientation is a quaternion (w, x, y, z)
    with the body angular velocity, or the Bryant angles with their rates.
    """
    q, qd, qdd = np.empty(4), np.empty(4), np.empty(4)
    actuators_at(t, seg_t0, q0, v0, acc, q, qd, qdd)
    kin = np.empty(12)
    crane_kinematics(p, q, qd, qdd, kin)
    load = p[P_LOAD]
    m = p[P_MASS]
    g = p[P_G]
    rope_len, rope_rate, rope_acc = q[3], qd[3], qdd[3]
    rot = np.zeros((3, 3))
    w = np.zeros(3)
    rh_world = np.zeros(3)
    w_x_rh = np.zeros(3)
    hook = np.empty(3)
    hook_vel = np.empty(3)
    if load != LOAD_PARTICLE:
        orientation(p, y, rot, w)
    if load == LOAD_FULL:
        rh = p[P_RH:P_RH + 3]
        cross(w, rh, w_x_rh)
        for i in range(3):
            rh_world[i] = rot[i, 0] * rh[0] + rot[i, 1] * rh[1] + rot[i, 2] * rh[2]
        for i in range(3):
            hook[i] = y[i] + rh_world[i]
            hook_vel[i] = y[3 + i] + (rot[i, 0] * w_x_rh[0] + rot[i, 1] * w_x_rh[1]
                                      + rot[i, 2] * w_x_rh[2])
    else:
        for i in range(3):
            hook[i] = y[i]
            hook_vel[i] = y[3 + i]
    rel = np.empty(3)
    rel_vel = np.empty(3)
    for i in range(3):
        rel[i] = hook[i] - kin[i]
        rel_vel[i] = hook_vel[i] - kin[3 + i]
    dist = math.sqrt(rel[0] ** 2 + rel[1] ** 2 + rel[2] ** 2)
    u = rel / dist
    u_dot_vrel = u[0] * rel_vel[0] + u[1] * rel_vel[1] + u[2] * rel_vel[2]
    stretch = dist - rope_len
    stretch_rate = u_dot_vrel - rope_rate
    tension = 0.0
    if p[P_ROPE] == ROPE_ELASTIC:
        if stretch > 0.0:
            tension = max(0.0, p[P_K] * stretch + p[P_C] * stretch_rate)
    else:
        # Acceleration-level constraint, Baumgarte-stabilised: hook acceleration is
        # a0 + T b along the rope; solve u.(a_H - a_tip) + centripetal - l'' = -2 w C' - w^2 C.
        a0 = np.zeros(3)
        a0[2] = -g
        bvec = -u / m
        if load == LOAD_FULL:
            rh = p[P_RH:P_RH + 3]
            jw = np.empty(3)
            gyro = np.empty(3)
            mat_vec(p, P_JC, w, jw)
            cross(w, jw, gyro)
            wd0 = np.empty(3)
            mat_vec(p, P_JC_INV, -gyro, wd0)
            u_body = np.empty(3)
            for i in range(3):
                u_body[i] = rot[0, i] * u[0] + rot[1, i] * u[1] + rot[2, i] * u[2]
            rh_x_u = np.empty(3)
            cross(rh, u_body, rh_x_u)
            wd1 = np.empty(3)
            mat_vec(p, P_JC_INV, -rh_x_u, wd1)
            c0 = np.empty(3)
            c1 = np.empty(3)
            cross(wd0, rh, c0)
            cross(wd1, rh, c1)
            cent_body = np.empty(3)
            cross(w, w_x_rh, cent_body)
            for i in range(3):
                c0[i] += cent_body[i]
            for i in range(3):
                a0[i] += rot[i, 0] * c0[0] + rot[i, 1] * c0[1] + rot[i, 2] * c0[2]
                bvec[i] += rot[i, 0] * c1[0] + rot[i, 1] * c1[1] + rot[i, 2] * c1[2]
        vrel2 = rel_vel[0] ** 2 + rel_vel[1] ** 2 + rel_vel[2] ** 2
        centripetal = (vrel2 - u_dot_vrel * u_dot_vrel) / dist
        omega = p[P_BAUM]
        target = (rope_acc - centripetal - 2.0 * omega * stretch_rate - omega * omega * stretch)
        u_a0 = 0.0
        u_b = 0.0
        for i in range(3):
            u_a0 += u[i] * (a0[i] - kin[6 + i])
            u_b += u[i] * bvec[i]
        tension = (target - u_a0) / u_b
    aux[AUX_TENSION] = tension
    aux[AUX_STRETCH] = stretch
    aux[AUX_STRETCH_RATE] = stretch_rate
    force = -tension * u
    for i in range(3):
        dy[i] = y[3 + i]
        dy[3 + i] = force[i] / m
    dy[5] -= g
    if load == LOAD_PARTICLE:
        return
    torque = np.empty(3)
    wd = np.empty(3)
    if load == LOAD_FULL:
        f_body = np.empty(3)
        for i in range(3):
            f_body[i] = rot[0, i] * force[0] + rot[1, i] * force[1] + rot[2, i] * force[2]
        cross(p[P_RH:P_RH + 3], f_body, torque)
        euler_rates(p, P_JC, P_JC_INV, w, torque, wd)
    else:
        # Pendulum about the hook, whose acceleration is dy[3:6]: force m (g - a_H) at -r_h.
        inertial = np.empty(3)
        inertial[0] = -m * dy[3]
        inertial[1] = -m * dy[4]
        inertial[2] = m * (-g - dy[5])
        f_body = np.empty(3)
        for i in range(3):
            f_body[i] = (rot[0, i] * inertial[0] + rot[1, i] * inertial[1]
                         + rot[2, i] * inertial[2])
        cross(-p[P_RH:P_RH + 3], f_body, torque)
        euler_rates(p, P_JH, P_JH_INV, w, torque, wd)
    orientation_rates(p, y, w, wd, dy)


@njit(cache=True)
def finish_step(t, y, seg_t0, q0, v0, acc, p, aux):
    """After an accepted step: normalise the quaternion and project the rigid rope constraint.

    Returns the distance (m) the projection moved the hook, 0 for the elastic rope.
    """
    if p[P_LOAD] != LOAD_PARTICLE and p[P_ORIENT] == ORIENT_QUATERNION:
        n = math.sqrt(y[6] ** 2 + y[7] ** 2 + y[8] ** 2 + y[9] ** 2)
        for i in range(6, 10):
            y[i] /= n
    if p[P_ROPE] != ROPE_RIGID:
        return 0.0
    q, qd, qdd = np.empty(4), np.empty(4), np.empty(4)
    actuators_at(t, seg_t0, q0, v0, acc, q, qd, qdd)
    kin = np.empty(12)
    crane_kinematics(p, q, qd, qdd, kin)
    hook = np.empty(3)
    hook_vel = np.empty(3)
    for i in range(3):
        hook[i] = y[i]
        hook_vel[i] = y[3 + i]
    if p[P_LOAD] == LOAD_FULL:
        rot = np.zeros((3, 3))
        w = np.zeros(3)
        orientation(p, y, rot, w)
        rh = p[P_RH:P_RH + 3]
        w_x_rh = np.empty(3)
        cross(w, rh, w_x_rh)
        for i in range(3):
            hook[i] += rot[i, 0] * rh[0] + rot[i, 1] * rh[1] + rot[i, 2] * rh[2]
            hook_vel[i] += rot[i, 0] * w_x_rh[0] + rot[i, 1] * w_x_rh[1] + rot[i, 2] * w_x_rh[2]
    rel = np.empty(3)
    for i in range(3):
        rel[i] = hook[i] - kin[i]
    dist = math.sqrt(rel[0] ** 2 + rel[1] ** 2 + rel[2] ** 2)
    u = rel / dist
    radial = 0.0
    for i in range(3):
        radial += u[i] * (hook_vel[i] - kin[3 + i])
    radial -= qd[3]
    for i in range(3):
        y[i] += (q[3] - dist) * u[i]
        y[3 + i] -= radial * u[i]
    return abs(dist - q[3])


@njit(cache=True)
def step_status(y, p, aux):
    """OK, or the failure code of an accepted state."""
    for i in range(y.shape[0]):
        if not math.isfinite(y[i]):
            return FAIL_NAN
    if p[P_ROPE] == ROPE_RIGID and aux[AUX_TENSION] < 0.0:
        return FAIL_ROPE_PUSH
    if (p[P_LOAD] != LOAD_PARTICLE and p[P_ORIENT] == ORIENT_BRYANT
            and abs(math.cos(y[7])) < p[P_MIN_COS]):
        return FAIL_BRYANT
    return OK


@njit(cache=True)
def segment_index(seg_t, t, j):
    """Index of the segment holding t (seg_t[j] <= t < seg_t[j+1]), searching from j."""
    n = seg_t.shape[0] - 1
    while j < n - 1 and seg_t[j + 1] <= t:
        j += 1
    return j


@njit(cache=True)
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


@njit(cache=True)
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
            if at_boundary or p[P_ROPE] == ROPE_RIGID or (
                    p[P_LOAD] != LOAD_PARTICLE and p[P_ORIENT] == ORIENT_QUATERNION):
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


OUTPUT_COLUMNS = (
    'slew', 'luff_cylinder', 'telescope', 'winch',
    'slew_rate', 'luff_cylinder_rate', 'telescope_rate', 'winch_rate',
    'slew_accel', 'luff_cylinder_accel', 'telescope_accel', 'winch_accel',
    'boom_angle', 'boom_angle_rate', 'boom_angle_accel',
    'tip_x', 'tip_y', 'tip_z', 'tip_vx', 'tip_vy', 'tip_vz', 'tip_ax', 'tip_ay', 'tip_az',
    'hook_x', 'hook_y', 'hook_z', 'hook_vx', 'hook_vy', 'hook_vz',
    'com_x', 'com_y', 'com_z', 'com_vx', 'com_vy', 'com_vz',
    'quat_w', 'quat_x', 'quat_y', 'quat_z', 'psi', 'theta', 'phi',
    'omega_x', 'omega_y', 'omega_z', 'omega_world_x', 'omega_world_y', 'omega_world_z',
    'tension', 'stretch', 'stretch_rate', 'sway_radial', 'sway_tangential', 'rope_angle',
    'xi', 'eta', 'zeta', 'energy', 'angular_momentum_z', 'constraint_drift',
)
"""Columns of the output table (docs/model.md section 7), SI units and radians. Actuator
accelerations are right limits at a breakpoint (the value in force for the step that starts
there), except at the last output time, where they are left limits."""
_COL = {name: i for i, name in enumerate(OUTPUT_COLUMNS)}
C_Q = _COL['slew']
C_TIP = _COL['tip_x']
C_HOOK = _COL['hook_x']
C_COM = _COL['com_x']
C_QUAT = _COL['quat_w']
C_OMEGA = _COL['omega_x']
C_TENSION = _COL['tension']
N_OUT = len(OUTPUT_COLUMNS)


@njit(cache=True)
def fill_outputs(t_out, states, auxes, seg_t, seg_q, seg_v, seg_a, p, table):
    """Fill table (n, N_OUT) with the section 7 quantities of each state row."""
    q, qd, qdd = np.empty(4), np.empty(4), np.empty(4)
    kin = np.empty(12)
    rot = np.zeros((3, 3))
    w = np.zeros(3)
    j = 0
    load = p[P_LOAD]
    m = p[P_MASS]
    for k in range(t_out.shape[0]):
        t = t_out[k]
        y = states[k]
        row = table[k]
        j = segment_index(seg_t, t, j)
        actuators_at(t, seg_t[j], seg_q[j], seg_v[j], seg_a[j], q, qd, qdd)
        crane_kinematics(p, q, qd, qdd, kin)
        for i in range(4):
            row[C_Q + i] = q[i]
            row[C_Q + 4 + i] = qd[i]
            row[C_Q + 8 + i] = qdd[i]
        row[C_Q + 12] = kin[9]
        row[C_Q + 13] = kin[10]
        row[C_Q + 14] = kin[11]
        for i in range(9):
            row[C_TIP + i] = kin[i]
        if load == LOAD_PARTICLE:
            for i in range(3):
                for r in range(3):
                    rot[i, r] = 1.0 if i == r else 0.0
                w[i] = 0.0
            qw, qx, qy, qz = 1.0, 0.0, 0.0, 0.0
        else:
            orientation(p, y, rot, w)
            # Quaternion from the rotation matrix (Shepperd), w >= 0.
            tr = rot[0, 0] + rot[1, 1] + rot[2, 2]
            if tr > 0.0:
                s = 2.0 * math.sqrt(1.0 + tr)
                qw = 0.25 * s
                qx = (rot[2, 1] - rot[1, 2]) / s
                qy = (rot[0, 2] - rot[2, 0]) / s
                qz = (rot[1, 0] - rot[0, 1]) / s
            elif rot[0, 0] > rot[1, 1] and rot[0, 0] > rot[2, 2]:
                s = 2.0 * math.sqrt(1.0 + rot[0, 0] - rot[1, 1] - rot[2, 2])
                qw = (rot[2, 1] - rot[1, 2]) / s
                qx = 0.25 * s
                qy = (rot[0, 1] + rot[1, 0]) / s
                qz = (rot[0, 2] + rot[2, 0]) / s
            elif rot[1, 1] > rot[2, 2]:
                s = 2.0 * math.sqrt(1.0 + rot[1, 1] - rot[0, 0] - rot[2, 2])
                qw = (rot[0, 2] - rot[2, 0]) / s
                qx = (rot[0, 1] + rot[1, 0]) / s
                qy = 0.25 * s
                qz = (rot[1, 2] + rot[2, 1]) / s
            else:
                s = 2.0 * math.sqrt(1.0 + rot[2, 2] - rot[0, 0] - rot[1, 1])
                qw = (rot[1, 0] - rot[0, 1]) / s
                qx = (rot[0, 2] + rot[2, 0]) / s
                qy = (rot[1, 2] + rot[2, 1]) / s
                qz = 0.25 * s
            if qw < 0.0:
                qw, qx, qy, qz = -qw, -qx, -qy, -qz
        rh = p[P_RH:P_RH + 3] if load != LOAD_PARTICLE else np.zeros(3)
        w_x_rh = np.empty(3)
        cross(w, rh, w_x_rh)
        rh_world = rot @ rh
        v_rot = rot @ w_x_rh
        for i in range(3):
            if load == LOAD_FULL:
                row[C_COM + i] = y[i]
                row[C_COM + 3 + i] = y[3 + i]
                row[C_HOOK + i] = y[i] + rh_world[i]
                row[C_HOOK + 3 + i] = y[3 + i] + v_rot[i]
            else:
                row[C_HOOK + i] = y[i]
                row[C_HOOK + 3 + i] = y[3 + i]
                row[C_COM + i] = y[i] - rh_world[i]
                row[C_COM + 3 + i] = y[3 + i] - v_rot[i]
        row[C_QUAT], row[C_QUAT + 1], row[C_QUAT + 2], row[C_QUAT + 3] = qw, qx, qy, qz
        if load != LOAD_PARTICLE and p[P_ORIENT] == ORIENT_BRYANT:
            row[C_QUAT + 4], row[C_QUAT + 5], row[C_QUAT + 6] = y[6], y[7], y[8]
        else:
            row[C_QUAT + 5] = math.asin(min(1.0, max(-1.0, rot[0, 2])))
            row[C_QUAT + 4] = math.atan2(-rot[1, 2], rot[2, 2])
            row[C_QUAT + 6] = math.atan2(-rot[0, 1], rot[0, 0])
        w_world = rot @ w
        for i in range(3):
            row[C_OMEGA + i] = w[i]
            row[C_OMEGA + 3 + i] = w_world[i]
        aux = auxes[k]
        row[C_TENSION] = aux[AUX_TENSION]
        row[C_TENSION + 1] = aux[AUX_STRETCH]
        row[C_TENSION + 2] = aux[AUX_STRETCH_RATE]
        dx = row[C_HOOK] - kin[0]
        dy_ = row[C_HOOK + 1] - kin[1]
        dz = row[C_HOOK + 2] - kin[2]
        cp, sp = math.cos(q[0]), math.sin(q[0])
        row[C_TENSION + 3] = math.atan2(dx * cp + dy_ * sp, -dz)
        row[C_TENSION + 4] = math.atan2(-dx * sp + dy_ * cp, -dz)
        row[C_TENSION + 5] = math.atan2(math.sqrt(dx * dx + dy_ * dy_), -dz)
        row[C_TENSION + 6] = -dy_
        row[C_TENSION + 7] = dx
        row[C_TENSION + 8] = -dz
        vc2 = 0.0
        for i in range(3):
            vc2 += row[C_COM + 3 + i] ** 2
        jw = np.zeros(3)
        if load != LOAD_PARTICLE:
            mat_vec(p, P_JC, w, jw)
        energy = 0.5 * m * vc2 + 0.5 * (w[0] * jw[0] + w[1] * jw[1] + w[2] * jw[2])
        energy += m * p[P_G] * row[C_COM + 2]
        stretch = aux[AUX_STRETCH]
        if p[P_ROPE] == ROPE_ELASTIC and stretch > 0.0:
            energy += 0.5 * p[P_K] * stretch * stretch
        row[C_TENSION + 9] = energy
        # Angular momentum about the vertical line through the tip: z of (x_C - tip) x m v_C
        # plus the spin part R J_C w.
        cx = row[C_COM] - kin[0]
        cy = row[C_COM + 1] - kin[1]
        spin = rot @ jw
        row[C_TENSION + 10] = m * (cx * row[C_COM + 4] - cy * row[C_COM + 3]) + spin[2]
        row[C_TENSION + 11] = aux[AUX_DRIFT]
