"""The crane on its outriggers (docs/model.md, "The crane on its outriggers"): support forces,
centre of pressure, tipping margin, static tipping load and load moment utilisation.

One-way: the base is rigid for the load (the pads do not move the tip), so these outputs read
the state and never enter the right-hand side; with them on or off every trajectory is the same
to the last bit. The crane's parts are lumped point masses m_i at r_i (their rotational inertia
neglected), their accelerations a_i exact from q, q', q'' (as the tip's in kinematics.py). The
loads on the crane are m_i (g - a_i) at r_i and the rope's pull F_tip = T u_r at the tip (u_r
the unit vector tip -> the rope's end: the hook-up point, or the hook block with four slings);
F and M (about the ground origin) their resultant. W = -F_z, p = (M_y, -M_x) / W. The four pads
at (+-x_o, +-y_o, 0), numbered 1 (+,+), 2 (-,+), 3 (-,-), 4 (+,-), push up only: all four carry
W inside the kern (|p_x|/x_o + |p_y|/y_o <= 1) by the rigid carrier's linear law, three outside
it (barycentric in their triangle), and the crane tips where p leaves the rectangle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from crane_sim.errors import ParameterError, TippingError
from crane_sim.model._jit import local, local_matrix, njit
from crane_sim.model.layout import Layout
from crane_sim.model.vectors import (
    N_P,
    P_CARRIER_POS,
    P_CYL_A,
    P_CYL_BETA,
    P_CYL_D,
    P_G,
    P_HEEL,
    P_HYSTERESIS,
    P_LIMIT,
    P_LIMITER_ON,
    P_LIMITER_STATE,
    P_PAD,
    P_PART_MASS,
    P_RATED,
    P_STABILITY_ON,
    P_SUPER_POS,
)

Vec = npt.NDArray[np.float64]

COLUMNS = Layout(
    ('pad_force', 4, 'R_1..R_4: the pads 1 (+,+), 2 (-,+), 3 (-,-), 4 (+,-) in world x, y',
     'N', tuple(f'pad_force_{j}' for j in range(1, 5))),
    ('support_load', 1, 'W: the vertical load the pads carry', 'N'),
    ('cop', 2, 'the centre of pressure p on the ground, world', 'm', ('cop_x', 'cop_y')),
    ('tipping_margin', 1, 'd: signed distance of p to the nearest edge of the support '
     'rectangle, positive inside', 'm'),
    ('critical_edge', 1, 'the edge of d: 1 pads 1-2, 2 pads 2-3, 3 pads 3-4, 4 pads 4-1', '-'),
    ('tipping_load', 1, 'P_tip: the static vertical tip force that tips the crane (inf where '
     'it cannot)', 'N'),
    ('utilisation', 1, "u: the rope's vertical pull on the tip over f_r P_tip", '-'),
    ('pad_friction', 2, 'the horizontal reaction the pads hold by friction, one total', 'N',
     ('pad_friction_x', 'pad_friction_y')),
    ('limiter_active', 1, '1 while the load moment limiter is active', '-'),
)
"""The stability outputs (outputs.OUTPUTS); all zero with stability.outputs off."""
C_PAD = COLUMNS.offset('pad_force')
C_W = COLUMNS.offset('support_load')
C_COP = COLUMNS.offset('cop')
C_MARGIN = COLUMNS.offset('tipping_margin')
C_EDGE = COLUMNS.offset('critical_edge')
C_PTIP = COLUMNS.offset('tipping_load')
C_UTIL = COLUMNS.offset('utilisation')
C_FRICTION = COLUMNS.offset('pad_friction')
C_LIMITER = COLUMNS.offset('limiter_active')

PAD_SIGNS = ((1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0))
"""Pad j's corner (+-x_o, +-y_o) in world x, y: the order of R_1..R_4."""
EDGES = ('1-2', '2-3', '3-4', '4-1')
"""The rectangle's edges in the order of critical_edge (1..4): y = +y_o, x = -x_o, y = -y_o,
x = +x_o."""
EDGE_PADS = ((1, 2), (2, 3), (3, 4), (4, 1))
"""The two pads of each edge."""

BOOM_BASE_AT_M = 0.90
"""The boom base section's centre of gravity: h + 0.90 m u(alpha), platform frame."""
BOOM_FLY_BEHIND_TIP_M = 0.80
"""The fly section's centre of gravity: h + (L - 0.80 m) u(alpha), moving with L."""
N_PARTS = 5
"""carrier, superstructure, boom base, boom fly, luffing cylinder (P_PART_MASS's order)."""
PART_NAMES = ('carrier', 'superstructure', 'boom_base', 'boom_fly', 'luff_cylinder')


@dataclass(frozen=True)
class StabilityParams:
    """stability.*: the outputs' switch, the pads, the parts, the rating and the limiter.

    Masses kg; carrier_position_m in world, superstructure_position_m in the platform frame,
    m; pad_x_m, pad_y_m the pads' half spacings x_o, y_o (m); rated_fraction f_r (0, 1];
    limit u_lim and hysteresis (utilisation, dimensionless).
    """

    outputs: bool = True
    pad_x_m: float = 1.20
    pad_y_m: float = 0.90
    carrier_mass_kg: float = 400.0
    carrier_position_m: tuple[float, float, float] = (-0.25, 0.0, 0.40)
    superstructure_mass_kg: float = 160.0
    superstructure_position_m: tuple[float, float, float] = (-0.40, 0.0, 1.10)
    boom_base_mass_kg: float = 30.0
    boom_fly_mass_kg: float = 15.0
    luff_cylinder_mass_kg: float = 10.0
    rated_fraction: float = 0.85
    limiter: bool = False
    limit: float = 1.0
    hysteresis: float = 0.05

    def masses(self) -> tuple[float, float, float, float, float]:
        """The parts' masses (kg) in the order of PART_NAMES."""
        return (self.carrier_mass_kg, self.superstructure_mass_kg, self.boom_base_mass_kg,
                self.boom_fly_mass_kg, self.luff_cylinder_mass_kg)


def pack(stability: StabilityParams, p: Vec) -> None:
    """Write the stability block of the parameter vector p (vectors.PARAMS)."""
    p[P_STABILITY_ON] = 1.0 if stability.outputs else 0.0
    p[P_PAD] = stability.pad_x_m
    p[P_PAD + 1] = stability.pad_y_m
    p[P_PART_MASS:P_PART_MASS + N_PARTS] = stability.masses()
    p[P_CARRIER_POS:P_CARRIER_POS + 3] = stability.carrier_position_m
    p[P_SUPER_POS:P_SUPER_POS + 3] = stability.superstructure_position_m
    p[P_RATED] = stability.rated_fraction
    p[P_LIMITER_ON] = 1.0 if stability.limiter else 0.0
    p[P_LIMIT] = stability.limit
    p[P_HYSTERESIS] = stability.hysteresis
    p[P_LIMITER_STATE] = 0.0


def check(stability: StabilityParams, heel_m: tuple[float, float, float],
          cylinder_m_rad: tuple[float, float, float], q0: tuple[float, ...]) -> None:
    """Refuse parts and pads that tip the crane with no load, and a hysteresis not below the
    limit (each value's own range is the schema's).

    Args:
        stability: the parameters; heel_m: the boom heel h (platform frame, m);
            cylinder_m_rad: the luffing cylinder's a (m), beta (rad), d (m); q0: the initial
            actuator positions (4,).
    Raises:
        ParameterError: the unloaded crane's centre of gravity at the initial pose outside
            (or on the edge of) the pads' rectangle; stability.hysteresis >= stability.limit;
            the limiter on with the outputs off.
    """
    if stability.limiter and not stability.outputs:
        raise ParameterError(
            'parameter stability.limiter = true with stability.outputs = false: the limiter '
            'reads the utilisation those outputs compute; allowed: stability.outputs = true '
            'with the limiter')
    if not stability.hysteresis < stability.limit:
        raise ParameterError(
            f'parameter stability.hysteresis = {stability.hysteresis!r}: not below '
            f'stability.limit = {stability.limit!r}; allowed: 0 <= hysteresis < limit')
    if not any(m > 0.0 for m in stability.masses()):
        raise ParameterError(
            'parameters stability.*_mass_kg = 0 kg all: the crane has no weight to stand on '
            'its pads; allowed: at least one part mass > 0')
    p = np.zeros(N_P)
    p[P_HEEL:P_HEEL + 3] = heel_m
    p[P_CYL_A], p[P_CYL_BETA], p[P_CYL_D] = cylinder_m_rad
    pack(stability, p)
    q = np.asarray(q0, dtype=float)
    centre = np.zeros(2)
    parts_centre(p, q, centre)
    x_o, y_o = stability.pad_x_m, stability.pad_y_m
    if not (abs(centre[0]) < x_o and abs(centre[1]) < y_o):
        raise ParameterError(
            f'parameters stability.pad_x_m = {x_o!r} m, stability.pad_y_m = {y_o!r} m: the '
            f"unloaded crane's centre of gravity at the initial pose, ({centre[0]:.4f}, "
            f"{centre[1]:.4f}) m, is not inside the pads' rectangle (the crane tips with no "
            f'load); allowed: |x| < pad_x_m and |y| < pad_y_m for that centre (move the pads '
            f"out, or the parts' masses and positions)")


@njit
def stability_on(p):
    """True with stability.outputs on."""
    return p[P_STABILITY_ON] != 0.0


@njit
def platform_point(q, qd, qdd, cx, cy, cz, r, rd, rdd, ca, sa, ad, add, out):
    """Position and acceleration (world, m and m/s^2) of the point c + r u(alpha) of the
    platform frame (c fixed in it, r along the boom with rates rd, rdd; alpha's cos ca, sin sa,
    rates ad, add), slewing with q[0]: out[0:3] position, out[3:6] acceleration."""
    phid, phidd = qd[0], qdd[0]
    bx = cx + r * ca
    by = cy
    bz = cz + r * sa
    b1x = rd * ca - r * ad * sa
    cross = 2.0 * rd * ad + r * add
    b2x = rdd * ca - cross * sa - r * ad * ad * ca
    b2z = rdd * sa + cross * ca - r * ad * ad * sa
    ax = b2x - phidd * by - phid * phid * bx
    ay = 2.0 * phid * b1x + phidd * bx - phid * phid * by
    cp, sp = math.cos(q[0]), math.sin(q[0])
    out[0] = cp * bx - sp * by
    out[1] = sp * bx + cp * by
    out[2] = bz
    out[3] = cp * ax - sp * ay
    out[4] = sp * ax + cp * ay
    out[5] = b2z


@njit
def boom_angle(p, q, qd, qdd, out):
    """out (3,): alpha, alpha', alpha'' (rad, rad/s, rad/s^2) from the luffing cylinder, as
    kinematics.crane_kinematics computes them."""
    s, sd, sdd = q[1], qd[1], qdd[1]
    a, d = p[P_CYL_A], p[P_CYL_D]
    cg = (a * a + d * d - s * s) / (2.0 * a * d)
    gamma = math.acos(min(1.0, max(-1.0, cg)))
    ad_sg = a * d * math.sin(gamma)
    gd = s * sd / ad_sg
    out[0] = gamma - p[P_CYL_BETA]
    out[1] = gd
    out[2] = (sd * sd + s * sdd - a * d * cg * gd * gd) / ad_sg


@njit
def parts(p, q, qd, qdd, pos, acc):
    """The parts' positions pos (N_PARTS, 3) and accelerations acc (N_PARTS, 3), world (m,
    m/s^2), in the order of PART_NAMES, exact from q, q', q'' (4,)."""
    alpha = local(3)
    boom_angle(p, q, qd, qdd, alpha)
    ca, sa, ad, add = math.cos(alpha[0]), math.sin(alpha[0]), alpha[1], alpha[2]
    out = local(6)
    hx, hy, hz = p[P_HEEL], p[P_HEEL + 1], p[P_HEEL + 2]
    for i in range(3):
        pos[0, i] = p[P_CARRIER_POS + i]
        acc[0, i] = 0.0
    platform_point(q, qd, qdd, p[P_SUPER_POS], p[P_SUPER_POS + 1], p[P_SUPER_POS + 2],
                   0.0, 0.0, 0.0, ca, sa, ad, add, out)
    for i in range(3):
        pos[1, i] = out[i]
        acc[1, i] = out[3 + i]
    platform_point(q, qd, qdd, hx, hy, hz, BOOM_BASE_AT_M, 0.0, 0.0, ca, sa, ad, add, out)
    for i in range(3):
        pos[2, i] = out[i]
        acc[2, i] = out[3 + i]
    platform_point(q, qd, qdd, hx, hy, hz, q[2] - BOOM_FLY_BEHIND_TIP_M, qd[2], qdd[2],
                   ca, sa, ad, add, out)
    for i in range(3):
        pos[3, i] = out[i]
        acc[3, i] = out[3 + i]
    # The cylinder's midpoint: (A + h + d u) / 2 with A = h + a (cos beta, 0, -sin beta).
    half_a = 0.5 * p[P_CYL_A]
    beta = p[P_CYL_BETA]
    platform_point(q, qd, qdd, hx + half_a * math.cos(beta), hy, hz - half_a * math.sin(beta),
                   0.5 * p[P_CYL_D], 0.0, 0.0, ca, sa, ad, add, out)
    for i in range(3):
        pos[4, i] = out[i]
        acc[4, i] = out[3 + i]


@njit
def parts_centre(p, q, out):
    """out (2,): the horizontal projection (world x, y, m) of the parts' centre of gravity
    at the pose q (4,); (0, 0) when they weigh nothing."""
    pos = local_matrix(N_PARTS, 3)
    acc = local_matrix(N_PARTS, 3)
    zero = local(4)
    parts(p, q, zero, zero, pos, acc)
    total, sx, sy = 0.0, 0.0, 0.0
    for i in range(N_PARTS):
        m = p[P_PART_MASS + i]
        total += m
        sx += m * pos[i, 0]
        sy += m * pos[i, 1]
    out[0] = sx / total if total > 0.0 else 0.0
    out[1] = sy / total if total > 0.0 else 0.0


@njit
def margin(p, px, py):
    """(d, edge): the tipping margin (m, positive inside) of the centre of pressure (px, py)
    and its critical edge 1..4 (1-2, 2-3, 3-4, 4-1; a tie to the first)."""
    x_o, y_o = p[P_PAD], p[P_PAD + 1]
    d, edge = y_o - py, 1
    for k, value in ((2, x_o + px), (3, y_o + py), (4, x_o - px)):
        if value < d:
            d, edge = value, k
    return d, edge


@njit
def pad_forces(p, w, px, py, out):
    """R_1..R_4 (N) into out (4,) for the vertical load w (N) at (px, py) (m): the four-pad
    linear law inside the kern, three pads outside it (the pad opposite p's quadrant lifted).
    Beyond the rectangle (the crane tips) the two pads of the critical edge carry w, shared as
    p's projection on that edge (clamped to its ends)."""
    x_o, y_o = p[P_PAD], p[P_PAD + 1]
    d, edge = margin(p, px, py)
    if d < 0.0:
        for j in range(4):
            out[j] = 0.0
        if edge == 1 or edge == 3:
            share = min(1.0, max(0.0, 0.5 * (1.0 + px / x_o)))    # of the pad at +x_o
            plus, minus = (0, 1) if edge == 1 else (3, 2)
        else:
            share = min(1.0, max(0.0, 0.5 * (1.0 + py / y_o)))    # of the pad at +y_o
            plus, minus = (1, 2) if edge == 2 else (0, 3)
        out[plus] = w * share
        out[minus] = w * (1.0 - share)
        return
    if abs(px) / x_o + abs(py) / y_o <= 1.0:
        for j in range(4):
            out[j] = 0.25 * w * (1.0 + px * PAD_SIGNS[j][0] / x_o + py * PAD_SIGNS[j][1] / y_o)
        return
    # The lifted pad is opposite p's quadrant; the other three: the lifted pad's diagonal
    # neighbours a, b and its opposite c. With p = R_a p_a + R_b p_b + R_c p_c over w.
    sx = 1.0 if px >= 0.0 else -1.0
    sy = 1.0 if py >= 0.0 else -1.0
    # Pads carry (sx, sy) (the corner of p's quadrant), (-sx, sy) and (sx, -sy).
    corner = _pad_index(sx, sy)
    beside_x = _pad_index(-sx, sy)     # across x from the corner
    beside_y = _pad_index(sx, -sy)     # across y from the corner
    lifted = _pad_index(-sx, -sy)
    # p = w^-1 (R_c (sx x_o, sy y_o) + R_bx (-sx x_o, sy y_o) + R_by (sx x_o, -sy y_o)):
    # x: sx x_o (R_c - R_bx + R_by) = w px; y: sy y_o (R_c + R_bx - R_by) = w py.
    fx = w * px * sx / x_o
    fy = w * py * sy / y_o
    out[lifted] = 0.0
    out[beside_x] = 0.5 * (w - fx)
    out[beside_y] = 0.5 * (w - fy)
    out[corner] = 0.5 * (fx + fy)


@njit
def _pad_index(sx, sy):
    """Index 0..3 of the pad at (sx x_o, sy y_o)."""
    if sx > 0.0:
        return 0 if sy > 0.0 else 3
    return 1 if sy > 0.0 else 2


@njit
def tipping_load(p, q):
    """P_tip (N) at the pose q (4,): the vertical tip force that, the parts at rest under
    gravity alone, puts the centre of pressure on the edge of the rectangle; inf where the
    tip is inside the rectangle (no vertical tip force tips the crane), 0 where the parts'
    own centre of gravity is not inside it."""
    c0 = local(2)
    parts_centre(p, q, c0)
    tx, ty = tip_horizontal(p, q)
    return tipping_load_at(p, c0[0], c0[1], tx, ty)


@njit
def tipping_load_at(p, c0x, c0y, tx, ty):
    """P_tip (N) for the parts' centre of gravity (c0x, c0y) and the tip at (tx, ty) (world
    x, y, m): tipping_load's ray from c_0 through the tip to the rectangle's edge."""
    x_o, y_o = p[P_PAD], p[P_PAD + 1]
    w0 = 0.0
    for i in range(N_PARTS):
        w0 += p[P_PART_MASS + i]
    w0 *= p[P_G]
    if not (abs(c0x) < x_o and abs(c0y) < y_o):
        return 0.0
    dx, dy = tx - c0x, ty - c0y
    lam = math.inf
    if dx > 0.0:
        lam = min(lam, (x_o - c0x) / dx)
    elif dx < 0.0:
        lam = min(lam, (-x_o - c0x) / dx)
    if dy > 0.0:
        lam = min(lam, (y_o - c0y) / dy)
    elif dy < 0.0:
        lam = min(lam, (-y_o - c0y) / dy)
    if not lam < 1.0:
        return math.inf
    return w0 * lam / (1.0 - lam)


@njit
def tip_horizontal(p, q):
    """(x, y) (m, world) of the boom tip at the pose q (4,)."""
    alpha = local(3)
    zero = local(4)
    boom_angle(p, q, zero, zero, alpha)
    bx = p[P_HEEL] + q[2] * math.cos(alpha[0])
    by = p[P_HEEL + 1]
    cp, sp = math.cos(q[0]), math.sin(q[0])
    return cp * bx - sp * by, sp * bx + cp * by


@njit
def fill(p, q, qd, qdd, tip, tension, end, row, at):
    """The stability outputs (COLUMNS) into row[at:at + COLUMNS.size] with stability.outputs
    on (else nothing is written: the row's zeros stay).

    Args:
        p: parameter vector; q, qd, qdd: the actuators (4,), q'' the left limit at a
            breakpoint (that of the step ending there; at t = 0 the first step's).
        tip: the boom tip (3,), m; tension: the rope tension T (N, the rigid rope's
            constraint tension); end: the rope's end (3,), m (the hook-up point, or the hook
            block with four slings).
    """
    if not stability_on(p):
        return
    pos = local_matrix(N_PARTS, 3)
    acc = local_matrix(N_PARTS, 3)
    parts(p, q, qd, qdd, pos, acc)
    g = p[P_G]
    f = local(3)
    m = local(3)
    total, cx, cy = 0.0, 0.0, 0.0
    for i in range(N_PARTS):
        mass = p[P_PART_MASS + i]
        total += mass
        cx += mass * pos[i, 0]
        cy += mass * pos[i, 1]
        fx = -mass * acc[i, 0]
        fy = -mass * acc[i, 1]
        fz = mass * (-g - acc[i, 2])
        f[0] += fx
        f[1] += fy
        f[2] += fz
        m[0] += pos[i, 1] * fz - pos[i, 2] * fy
        m[1] += pos[i, 2] * fx - pos[i, 0] * fz
        m[2] += pos[i, 0] * fy - pos[i, 1] * fx
    # The rope's pull on the tip, T u_r, u_r from the tip towards the rope's end.
    ux, uy, uz = end[0] - tip[0], end[1] - tip[1], end[2] - tip[2]
    length = math.sqrt(ux * ux + uy * uy + uz * uz)
    pull_z = 0.0
    if tension != 0.0 and length > 0.0:
        fx = tension * ux / length
        fy = tension * uy / length
        fz = tension * uz / length
        pull_z = fz
        f[0] += fx
        f[1] += fy
        f[2] += fz
        m[0] += tip[1] * fz - tip[2] * fy
        m[1] += tip[2] * fx - tip[0] * fz
        m[2] += tip[0] * fy - tip[1] * fx
    w = -f[2]
    px = m[1] / w
    py = -m[0] / w
    pads = local(4)
    pad_forces(p, w, px, py, pads)
    for j in range(4):
        row[at + C_PAD + j] = pads[j]
    row[at + C_W] = w
    row[at + C_COP] = px
    row[at + C_COP + 1] = py
    d, edge = margin(p, px, py)
    row[at + C_MARGIN] = d
    row[at + C_EDGE] = float(edge)
    if total > 0.0:
        cx /= total
        cy /= total
    p_tip = tipping_load_at(p, cx, cy, tip[0], tip[1])
    row[at + C_PTIP] = p_tip
    if p_tip == math.inf:
        row[at + C_UTIL] = 0.0
    elif p_tip > 0.0:
        row[at + C_UTIL] = -pull_z / (p[P_RATED] * p_tip)
    else:
        row[at + C_UTIL] = math.inf
    row[at + C_FRICTION] = 0.0 - f[0]
    row[at + C_FRICTION + 1] = 0.0 - f[1]
    row[at + C_LIMITER] = p[P_LIMITER_STATE]



def first_tipping(margins: Vec) -> int | None:
    """The index of the first row whose tipping margin is negative (the tipping step), None
    where the crane stands throughout."""
    below = np.flatnonzero(np.asarray(margins) < 0.0)
    return int(below[0]) if below.size else None


def tipping_error(t_s: float, margin_m: float, edge: float,
                  trajectory: object = None) -> TippingError:
    """The TippingError of a row at t_s (s) with its margin d < 0 (m) and critical edge 1..4."""
    k = int(edge) - 1
    return TippingError(t_s, EDGES[k], EDGE_PADS[k], -float(margin_m), trajectory)


def refuse_tipped_start(margin_m: float, cop_m: tuple[float, float], edge: float,
                        names: str) -> None:
    """Refuse a run whose initial state already stands outside the pads (its tipping margin at
    t = 0 below zero), before it runs a step.

    Args:
        margin_m, cop_m, edge: the tipping margin (m), centre of pressure (m) and critical edge
            (1..4) of the output row at t = 0; names: the parameters that set the initial
            state, for the message.
    Raises:
        ParameterError: naming the margin, the edge, and the parameters.
    """
    if margin_m < 0.0:
        k = int(edge) - 1
        raise ParameterError(
            f'the initial state tips the crane: at t = 0 the centre of pressure '
            f"({cop_m[0]:.4f}, {cop_m[1]:.4f}) m is {-margin_m:.4f} m outside the pads' "
            f'rectangle about edge {EDGES[k]} (pads {EDGE_PADS[k][0]} and {EDGE_PADS[k][1]}); '
            f'refused before the run ({names}); allowed: an initial state whose centre of '
            'pressure is inside |x| <= stability.pad_x_m, |y| <= stability.pad_y_m')


def hanging_still(p: Vec, q: Vec, weight_n: float) -> Vec:
    """The stability outputs (n, COLUMNS.size) of the poses q (n, 4) with the crane at rest
    and the load hanging still straight below the tip, the rope pulling its weight weight_n
    (N): the static reference the load's dynamics is measured against."""
    from crane_sim.model.kinematics import crane_kinematics
    q = np.atleast_2d(np.asarray(q, dtype=float))
    out = np.zeros((len(q), COLUMNS.size))
    zero = np.zeros(4)
    kin = np.zeros(12)
    down = np.array([0.0, 0.0, 1.0])
    for k in range(len(q)):
        crane_kinematics(p, q[k], zero, zero, kin)
        fill(p, q[k], zero, zero, kin[:3], weight_n, kin[:3] - down, out[k], 0)
    return out
