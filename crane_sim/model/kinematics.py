"""Crane kinematics: actuator motion on a segment, the boom tip from the actuators
(docs/model.md section 2), and the search for the segment holding a time.
"""
from __future__ import annotations

import math

from crane_sim.model._jit import njit
from crane_sim.model.layout import Layout
from crane_sim.model.vectors import P_CYL_A, P_CYL_BETA, P_CYL_D, P_HEEL

TIP_STATE = Layout(('tip', 3, 'world, m'), ('tip_vel', 3, 'm/s'), ('tip_accel', 3, 'm/s^2'),
                   ('alpha', 3, "boom angle alpha, alpha', alpha'' (rad, rad/s, rad/s^2)"))
"""Layout of a tip-kinematics vector (crane_kinematics)."""
TIP = TIP_STATE.size
TIP_ALPHA = TIP_STATE.offset('alpha')


@njit
def actuators_at(t, seg_t0, q0, v0, acc, q, qd, qdd):
    """q, q', q'' (4,) at time t on a segment starting at seg_t0 with q0, v0 and acc."""
    tau = t - seg_t0
    for i in range(4):
        q[i] = q0[i] + v0[i] * tau + 0.5 * acc[i] * tau * tau
        qd[i] = v0[i] + acc[i] * tau
        qdd[i] = acc[i]


@njit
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


@njit
def segment_index(seg_t, t, j):
    """Index of the segment holding t (seg_t[j] <= t < seg_t[j+1]), searching from j."""
    n = seg_t.shape[0] - 1
    while j < n - 1 and seg_t[j + 1] <= t:
        j += 1
    return j


