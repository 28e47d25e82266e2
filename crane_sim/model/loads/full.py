"""`rigid_body` with coupling `full` (section 5): Newton-Euler for the body on its rope,
m x_C'' = F + m g;  J_C w' + w x (J_C w) = M_C, F and M_C the wrench of forces.body_wrench (the
rope's pull at r_h, the drag at the centre, forces.free_torque's couples).

State: [centre of mass x_C (3), its velocity (3), orientation (rotations.ORIENT_AT on)].
"""
from __future__ import annotations

import numpy as np

from crane_sim.model._jit import local, local_matrix, njit
from crane_sim.model.enums import LoadModel, Orientation, RopeModel
from crane_sim.model.forces import (
    body_wrench,
    free_acceleration,
    free_torque,
    point_mass_rates,
)
from crane_sim.model.layout import Layout
from crane_sim.model.loads.one_way import orientation_layout
from crane_sim.model.rope import elastic_tension, rigid_tension, rope_state
from crane_sim.model.rotations import (
    cross,
    euler_rates,
    mat_vec,
    offset_motion,
    orientation,
    orientation_rates,
    to_body,
    to_world,
)
from crane_sim.model.vectors import (
    AUX_STRETCH,
    AUX_STRETCH_RATE,
    AUX_TENSION,
    P_BAUM,
    P_C,
    P_G,
    P_JC,
    P_JC_INV,
    P_K,
    P_MASS,
    P_RH,
    P_ROPE,
)

KIND = LoadModel.FULL
CENTRE = Layout(('com', 3, 'x_C, m'), ('com_vel', 3, "x_C', m/s"))


def state_layout(orientation: Orientation) -> Layout:
    """The state's layout: the centre of mass, then the orientation."""
    return CENTRE + orientation_layout(orientation)


def initial_state(params: object, hook: np.ndarray, hook_vel: np.ndarray, rot: np.ndarray,
                  w: np.ndarray) -> np.ndarray:
    """State at t = 0: the centre of mass placed so that the hook-up point is at hook."""
    r_h = params.load.hook_offset()  # type: ignore[attr-defined]
    return np.concatenate([hook - rot @ r_h, hook_vel - rot @ np.cross(w, r_h)])


@njit
def rope_end(p, y, rot, w, end, end_vel):
    """The hook-up point H = x_C + R r_h and its velocity (world)."""
    rh = p[P_RH:P_RH + 3]
    w_x_rh = local(3)
    cross(w, rh, w_x_rh)
    rh_world = local(3)
    v_rot = local(3)
    to_world(rot, rh, rh_world)
    to_world(rot, w_x_rh, v_rot)
    for i in range(3):
        end[i] = y[i] + rh_world[i]
        end_vel[i] = y[3 + i] + v_rot[i]


@njit
def rigid_response(t, p, y, rot, w, u, slew, a0, bvec, aux):
    """Hook-up point acceleration with the rope slack (a0) and per newton of tension (bvec)."""
    m = p[P_MASS]
    free_acceleration(p, t, rot, y[3:6], a0, aux)
    for i in range(3):
        bvec[i] = -u[i] / m
    rh = p[P_RH:P_RH + 3]
    jw = local(3)
    gyro = local(3)
    mat_vec(p, P_JC, w, jw)
    cross(w, jw, gyro)
    for i in range(3):
        gyro[i] = -gyro[i]
    free_torque(p, rot, w, u, slew, gyro, aux)
    wd0 = local(3)
    mat_vec(p, P_JC_INV, gyro, wd0)
    u_body = local(3)
    to_body(rot, u, u_body)
    rh_x_u = local(3)
    cross(rh, u_body, rh_x_u)
    for i in range(3):
        rh_x_u[i] = -rh_x_u[i]
    wd1 = local(3)
    mat_vec(p, P_JC_INV, rh_x_u, wd1)
    c0 = local(3)
    c1 = local(3)
    cross(wd0, rh, c0)
    cross(wd1, rh, c1)
    w_x_rh = local(3)
    cross(w, rh, w_x_rh)
    cent_body = local(3)
    cross(w, w_x_rh, cent_body)
    for i in range(3):
        c0[i] += cent_body[i]
    for i in range(3):
        a0[i] += rot[i, 0] * c0[0] + rot[i, 1] * c0[1] + rot[i, 2] * c0[2]
        bvec[i] += rot[i, 0] * c1[0] + rot[i, 1] * c1[1] + rot[i, 2] * c1[2]


@njit
def rhs(t, y, kin, q, qd, qdd, p, dy, aux):
    """dy of the body on its rope (Newton-Euler); aux gets the rope's tension and elongation."""
    m = p[P_MASS]
    g = p[P_G]
    rot = local_matrix(3, 3)
    w = local(3)
    orientation(p, y, rot, w)
    hook = local(3)
    hook_vel = local(3)
    rope_end(p, y, rot, w, hook, hook_vel)
    u = local(3)
    rel_vel = local(3)
    dist, u_dot_vrel, stretch, stretch_rate = rope_state(kin[0:3], kin[3:6], hook, hook_vel,
                                                         q[3], qd[3], u, rel_vel)
    if int(p[P_ROPE]) == RopeModel.ELASTIC:
        tension = elastic_tension(p[P_K], p[P_C], stretch, stretch_rate)
    else:
        a0 = local(3)
        bvec = local(3)
        rigid_response(t, p, y, rot, w, u, q[0], a0, bvec, aux)
        tension = rigid_tension(u, rel_vel, dist, u_dot_vrel, stretch, stretch_rate, qdd[3],
                                p[P_BAUM], a0, bvec, kin[6:9])
    aux[AUX_TENSION] = tension
    aux[AUX_STRETCH] = stretch
    aux[AUX_STRETCH_RATE] = stretch_rate
    force = local(3)
    torque = local(3)
    body_wrench(p, t, tension, u, rot, w, y[3:6], q[0], force, torque, aux)
    point_mass_rates(y, 0, force, m, g, dy)
    wd = local(3)
    euler_rates(p, P_JC, P_JC_INV, w, torque, wd)
    orientation_rates(p, y, w, wd, dy)


@njit
def outputs(p, y, rot, w, com, com_vel, hook, hook_vel):
    """Centre of mass from the state, hook-up point at R r_h from it (world)."""
    rh_world, v_rot = local(3), local(3)
    offset_motion(rot, w, p[P_RH:P_RH + 3], rh_world, v_rot)
    for i in range(3):
        com[i] = y[i]
        com_vel[i] = y[3 + i]
        hook[i] = y[i] + rh_world[i]
        hook_vel[i] = y[3 + i] + v_rot[i]
