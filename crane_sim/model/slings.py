"""The four slings' force law (docs/model.md section 9): elastic, tension-only slings from the
hook block K to the box's top corners P_i = x_C + R r_i,
T_i = max(0, k_s e_i + c_s e_i') while e_i = |P_i - K| - l_s > 0, else 0, along u_i = (P_i - K)
/ |P_i - K|. A force model: forces.slung_wrench sums it with the others.
"""
from __future__ import annotations

import math

from crane_sim.model._jit import njit
from crane_sim.model.rope import elastic_tension
from crane_sim.model.vectors import (
    AUX_SLING_E,
    AUX_SLING_T,
    P_CORNERS,
    P_SLING_C,
    P_SLING_K,
    P_SLING_L,
)


@njit
def sling_forces(p, y, at, rot, w, on_block, on_box, torque, aux):
    """The four slings' forces (N, world) summed on the hook block (state entries y[at:at + 6])
    and on the box, their moment about the box's centre of mass (N m, body frame); aux gets T_i
    and e_i.

    Written out in scalars (no temporary arrays): this is the hot loop of the stiffest model.
    """
    kx, ky, kz = y[at], y[at + 1], y[at + 2]
    kvx, kvy, kvz = y[at + 3], y[at + 4], y[at + 5]
    for i in range(3):
        on_block[i] = 0.0
        on_box[i] = 0.0
        torque[i] = 0.0
    for s in range(4):
        rx, ry, rz = p[P_CORNERS + 3 * s], p[P_CORNERS + 3 * s + 1], p[P_CORNERS + 3 * s + 2]
        # w x r (body), then R r and R (w x r) (world).
        cx = w[1] * rz - w[2] * ry
        cy = w[2] * rx - w[0] * rz
        cz = w[0] * ry - w[1] * rx
        dx = y[0] + rot[0, 0] * rx + rot[0, 1] * ry + rot[0, 2] * rz - kx
        dy = y[1] + rot[1, 0] * rx + rot[1, 1] * ry + rot[1, 2] * rz - ky
        dz = y[2] + rot[2, 0] * rx + rot[2, 1] * ry + rot[2, 2] * rz - kz
        vx = y[3] + rot[0, 0] * cx + rot[0, 1] * cy + rot[0, 2] * cz - kvx
        vy = y[4] + rot[1, 0] * cx + rot[1, 1] * cy + rot[1, 2] * cz - kvy
        vz = y[5] + rot[2, 0] * cx + rot[2, 1] * cy + rot[2, 2] * cz - kvz
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        ux, uy, uz = dx / dist, dy / dist, dz / dist
        stretch = dist - p[P_SLING_L]
        tension = elastic_tension(p[P_SLING_K], p[P_SLING_C], stretch,
                                  ux * vx + uy * vy + uz * vz)
        aux[AUX_SLING_T + s] = tension
        aux[AUX_SLING_E + s] = stretch
        fx, fy, fz = -tension * ux, -tension * uy, -tension * uz
        on_box[0] += fx
        on_box[1] += fy
        on_box[2] += fz
        on_block[0] -= fx
        on_block[1] -= fy
        on_block[2] -= fz
        bx = rot[0, 0] * fx + rot[1, 0] * fy + rot[2, 0] * fz
        by = rot[0, 1] * fx + rot[1, 1] * fy + rot[2, 1] * fz
        bz = rot[0, 2] * fx + rot[1, 2] * fy + rot[2, 2] * fz
        torque[0] += ry * bz - rz * by
        torque[1] += rz * bx - rx * bz
        torque[2] += rx * by - ry * bx
