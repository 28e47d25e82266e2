"""`rigid_body` with coupling `one_way` (the paper's formulation, section 5): the hook moves as
the particle does; the body hangs from it as a pendulum whose pivot accelerates with it:
J_H w' + w x (J_H w) = (-r_h) x (R^T m (g - a_H)) (+ the drag's moment, forces.free_torque's
couples).

State: [hook H (3), its velocity (3), orientation (rotations.ORIENT_AT on)].
"""
from __future__ import annotations

import numpy as np

from crane_sim.model._jit import local, local_matrix, njit
from crane_sim.model.enums import LoadModel, Orientation
from crane_sim.model.forces import free_torque
from crane_sim.model.layout import Layout
from crane_sim.model.loads import particle
from crane_sim.model.rotations import (
    cross,
    euler_rates,
    offset_motion,
    orientation,
    orientation_rates,
    to_body,
)
from crane_sim.model.vectors import AUX_DRAG, P_G, P_JH, P_JH_INV, P_MASS, P_RH
from crane_sim.model.wind import drag_on

KIND = LoadModel.ONE_WAY


def orientation_layout(orientation: Orientation) -> Layout:
    """The orientation part of a body's state."""
    if orientation is Orientation.QUATERNION:
        return Layout(('quat', 4, 'unit quaternion (w, x, y, z)'),
                      ('omega', 3, 'body angular velocity, rad/s'))
    return Layout(('bryant', 3, 'Psi, Theta, Phi, rad'), ('bryant_rate', 3, 'their rates, rad/s'))


def state_layout(orientation: Orientation) -> Layout:
    """The state's layout: the hook as the particle's, then the orientation."""
    return particle.STATE + orientation_layout(orientation)


def initial_state(params: object, hook: np.ndarray, hook_vel: np.ndarray, rot: np.ndarray,
                  w: np.ndarray) -> np.ndarray:
    """State at t = 0 from the hook's motion (the orientation part is added by the registry)."""
    return np.concatenate([hook, hook_vel])


rope_end = particle.rope_end


@njit
def rhs(t, y, kin, q, qd, qdd, p, dy, aux):
    """dy: the hook as a particle, then the body's pendulum about the hook."""
    m = p[P_MASS]
    g = p[P_G]
    rot = local_matrix(3, 3)
    w = local(3)
    orientation(p, y, rot, w)
    v_c = local(3)
    if drag_on(p):
        com = local(3)
        outputs(p, y, rot, w, com, v_c, local(3), local(3))
    u = local(3)
    particle.rhs_hanging(t, y, kin, q, qd, qdd, p, dy, aux, rot, v_c, u)
    # Pendulum about the hook, whose acceleration is dy[3:6]: force m (g - a_H) at -r_h, and
    # the drag at the centre of mass.
    inertial = local(3)
    inertial[0] = -m * dy[3]
    inertial[1] = -m * dy[4]
    inertial[2] = m * (-g - dy[5])
    if drag_on(p):
        for i in range(3):
            inertial[i] += aux[AUX_DRAG + i]
    f_body = local(3)
    to_body(rot, inertial, f_body)
    torque = local(3)
    wd = local(3)
    r_k = local(3)
    for i in range(3):
        r_k[i] = -p[P_RH + i]
    cross(r_k, f_body, torque)
    free_torque(p, rot, w, u, q[0], torque, aux)
    euler_rates(p, P_JH, P_JH_INV, w, torque, wd)
    orientation_rates(p, y, w, wd, dy)


@njit
def outputs(p, y, rot, w, com, com_vel, hook, hook_vel):
    """Hook from the state, centre of mass at -r_h from it (world)."""
    rh_world, v_rot = local(3), local(3)
    offset_motion(rot, w, p[P_RH:P_RH + 3], rh_world, v_rot)
    for i in range(3):
        hook[i] = y[i]
        hook_vel[i] = y[3 + i]
        com[i] = y[i] - rh_world[i]
        com_vel[i] = y[3 + i] - v_rot[i]
