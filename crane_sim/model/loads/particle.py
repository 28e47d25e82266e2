"""`particle`: a point mass m at the hook (the authors' earlier model, section 5).

State: [hook H (3), its velocity (3)], world, m and m/s.
"""
from __future__ import annotations

import numpy as np

from crane_sim.model._jit import local, local_matrix, njit
from crane_sim.model.enums import LoadModel, Orientation, RopeModel
from crane_sim.model.forces import free_acceleration, load_force, point_mass_rates
from crane_sim.model.layout import Layout
from crane_sim.model.rope import elastic_tension, rigid_tension, rope_state
from crane_sim.model.vectors import (
    AUX_STRETCH,
    AUX_STRETCH_RATE,
    AUX_TENSION,
    P_BAUM,
    P_C,
    P_G,
    P_K,
    P_MASS,
    P_ROPE,
)

KIND = LoadModel.PARTICLE
STATE = Layout(('hook', 3, 'H, m'), ('hook_vel', 3, "H', m/s"))


def state_layout(orientation: Orientation) -> Layout:
    """The state's layout (the particle has no orientation)."""
    return STATE


def initial_state(params: object, hook: np.ndarray, hook_vel: np.ndarray, rot: np.ndarray,
                  w: np.ndarray) -> np.ndarray:
    """State at t = 0 from the hook's position and velocity (rot and w unused)."""
    return np.concatenate([hook, hook_vel])


@njit
def rope_end(p, y, rot, w, end, end_vel):
    """The rope's end: the hook, y[0:6]."""
    for i in range(3):
        end[i] = y[i]
        end_vel[i] = y[3 + i]


@njit
def rhs(t, y, kin, q, qd, qdd, p, dy, aux):
    """dy of a point mass on the rope; aux gets the rope's tension and elongation."""
    rot = local_matrix(3, 3)
    for i in range(3):
        rot[i, i] = 1.0
    v_c = local(3)
    for i in range(3):
        v_c[i] = y[3 + i]
    rhs_hanging(t, y, kin, q, qd, qdd, p, dy, aux, rot, v_c, local(3))


@njit
def rhs_hanging(t, y, kin, q, qd, qdd, p, dy, aux, rot, v_c, u):
    """dy[0:6] of the rope's end y[0:6] moving as a point mass m under the forces of
    forces.load_force (the rope, the drag on the box of orientation rot and centre velocity
    v_c) and gravity; u gets the rope's direction (tip -> end)."""
    m = p[P_MASS]
    g = p[P_G]
    rel_vel = local(3)
    end = local(3)
    end_vel = local(3)
    for i in range(3):
        end[i] = y[i]
        end_vel[i] = y[3 + i]
    dist, u_dot_vrel, stretch, stretch_rate = rope_state(kin[0:3], kin[3:6], end, end_vel,
                                                         q[3], qd[3], u, rel_vel)
    if int(p[P_ROPE]) == RopeModel.ELASTIC:
        tension = elastic_tension(p[P_K], p[P_C], stretch, stretch_rate)
    else:
        a0 = local(3)
        free_acceleration(p, t, rot, v_c, a0, aux)
        bvec = local(3)
        for i in range(3):
            bvec[i] = -u[i] / m
        tension = rigid_tension(u, rel_vel, dist, u_dot_vrel, stretch, stretch_rate, qdd[3],
                                p[P_BAUM], a0, bvec, kin[6:9])
    aux[AUX_TENSION] = tension
    aux[AUX_STRETCH] = stretch
    aux[AUX_STRETCH_RATE] = stretch_rate
    force = local(3)
    load_force(p, t, tension, u, rot, v_c, force, aux)
    point_mass_rates(y, 0, force, m, g, dy)


@njit
def outputs(p, y, rot, w, com, com_vel, hook, hook_vel):
    """Centre of mass and hook (world): the same point."""
    for i in range(3):
        hook[i] = y[i]
        hook_vel[i] = y[3 + i]
        com[i] = y[i]
        com_vel[i] = y[3 + i]
