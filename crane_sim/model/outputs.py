"""What a run reports (docs/model.md section 7): the output columns and the compiled function
that fills a row per state.
"""
from __future__ import annotations

import math

from crane_sim.model._jit import borrow, local, local_matrix, njit
from crane_sim.model.enums import LoadModel, Orientation, RopeModel
from crane_sim.model.equations import rotating
from crane_sim.model.kinematics import TIP, actuators_at, crane_kinematics, segment_index
from crane_sim.model.loads import four_slings, full, one_way, particle
from crane_sim.model.rotations import (
    ORIENT_AT,
    mat_vec,
    matrix_to_bryant,
    matrix_to_quaternion,
    orientation,
    to_world,
)
from crane_sim.model.vectors import (
    AUX_DRAG,
    AUX_DRIFT,
    AUX_SLING_T,
    AUX_STRETCH,
    AUX_STRETCH_RATE,
    AUX_TENSION,
    P_G,
    P_HOOK_MASS,
    P_JC,
    P_K,
    P_LOAD,
    P_MASS,
    P_ORIENT,
    P_ROPE,
)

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
    'block_x', 'block_y', 'block_z', 'block_vx', 'block_vy', 'block_vz',
    'sling_tension_1', 'sling_tension_2', 'sling_tension_3', 'sling_tension_4',
    'sling_stretch_1', 'sling_stretch_2', 'sling_stretch_3', 'sling_stretch_4',
    'drag_x', 'drag_y', 'drag_z', 'block_drag_x', 'block_drag_y', 'block_drag_z',
    'wind_x', 'wind_y', 'wind_z',
)
"""Columns of the output table (docs/model.md section 7), SI units and radians. Actuator
accelerations are right limits at a breakpoint (the value in force for the step that starts
there), except at the last output time, where they are left limits. The block_* columns are
the rope's end: the hook block with four slings, else the hook-up point (hook_*); the sling
columns are zero with a single rope; drag_* (on the load), block_drag_* and wind_* (the wind in
effect) are zero with air drag off. Energy and angular momentum include the hook block."""
COLUMN: dict[str, int] = {name: i for i, name in enumerate(OUTPUT_COLUMNS)}
"""The index of each output column by name: the one column map (contract, node, readers)."""
_COL = COLUMN
C_Q = _COL['slew']
C_TIP = _COL['tip_x']
C_HOOK = _COL['hook_x']
C_COM = _COL['com_x']
C_QUAT = _COL['quat_w']
C_OMEGA = _COL['omega_x']
C_TENSION = _COL['tension']
C_BLOCK = _COL['block_x']
C_SLING = _COL['sling_tension_1']
C_DRAG = _COL['drag_x']
N_OUT = len(OUTPUT_COLUMNS)


@njit
def load_points(p, y, rot, w, com, com_vel, hook, hook_vel):
    """Centre of mass and hook (world, m and m/s) of state y, by the load module."""
    load = int(p[P_LOAD])
    if load == LoadModel.PARTICLE:
        particle.outputs(p, y, rot, w, com, com_vel, hook, hook_vel)
    elif load == LoadModel.FULL:
        full.outputs(p, y, rot, w, com, com_vel, hook, hook_vel)
    elif load == LoadModel.FOUR_SLINGS:
        four_slings.outputs(p, y, rot, w, com, com_vel, hook, hook_vel)
    elif load == LoadModel.ONE_WAY:
        one_way.outputs(p, y, rot, w, com, com_vel, hook, hook_vel)
    else:
        raise ValueError('load_points: p[P_LOAD] is no LoadModel')


@njit
def fill_outputs(t_out, states, auxes, seg_t, seg_q, seg_v, seg_a, p, table):
    """Fill table (n, N_OUT) with the section 7 quantities of each state row."""
    _fill(borrow(t_out), borrow(states), borrow(auxes), borrow(seg_t), borrow(seg_q),
          borrow(seg_v), borrow(seg_a), borrow(p), borrow(table))


@njit
def _fill(t_out, states, auxes, seg_t, seg_q, seg_v, seg_a, p, table):
    """fill_outputs on borrowed arrays (_jit.borrow)."""
    q, qd, qdd = local(4), local(4), local(4)
    kin = local(TIP)
    rot = local_matrix(3, 3)
    w = local(3)
    com, com_vel = local(3), local(3)
    hook, hook_vel = local(3), local(3)
    w_world, jw, spin = local(3), local(3), local(3)
    j = 0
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
        if not rotating(p):
            for i in range(3):
                for r in range(3):
                    rot[i, r] = 1.0 if i == r else 0.0
                w[i] = 0.0
            qw, qx, qy, qz = 1.0, 0.0, 0.0, 0.0
        else:
            orientation(p, y, rot, w)
            qw, qx, qy, qz = matrix_to_quaternion(rot)
        load_points(p, y, rot, w, com, com_vel, hook, hook_vel)
        for i in range(3):
            row[C_COM + i] = com[i]
            row[C_COM + 3 + i] = com_vel[i]
            row[C_HOOK + i] = hook[i]
            row[C_HOOK + 3 + i] = hook_vel[i]
        row[C_QUAT], row[C_QUAT + 1], row[C_QUAT + 2], row[C_QUAT + 3] = qw, qx, qy, qz
        if rotating(p) and int(p[P_ORIENT]) == Orientation.BRYANT:
            row[C_QUAT + 4], row[C_QUAT + 5], row[C_QUAT + 6] = (
                y[ORIENT_AT], y[ORIENT_AT + 1], y[ORIENT_AT + 2])
        else:
            row[C_QUAT + 4], row[C_QUAT + 5], row[C_QUAT + 6] = matrix_to_bryant(rot)
        to_world(rot, w, w_world)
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
        for i in range(3):
            jw[i] = 0.0
        if rotating(p):
            mat_vec(p, P_JC, w, jw)
        energy = 0.5 * m * vc2 + 0.5 * (w[0] * jw[0] + w[1] * jw[1] + w[2] * jw[2])
        energy += m * p[P_G] * row[C_COM + 2]
        stretch = aux[AUX_STRETCH]
        if int(p[P_ROPE]) == RopeModel.ELASTIC and stretch > 0.0:
            energy += 0.5 * p[P_K] * stretch * stretch
        slung = int(p[P_LOAD]) == LoadModel.FOUR_SLINGS
        if slung:
            energy += four_slings.energy(p, y, aux)
        row[C_TENSION + 9] = energy
        # Angular momentum about the vertical line through the tip: z of (x_C - tip) x m v_C
        # plus the spin part R J_C w.
        cx = row[C_COM] - kin[0]
        cy = row[C_COM + 1] - kin[1]
        to_world(rot, jw, spin)
        row[C_TENSION + 10] = m * (cx * row[C_COM + 4] - cy * row[C_COM + 3]) + spin[2]
        if slung:
            kx = row[C_HOOK] - kin[0]
            ky = row[C_HOOK + 1] - kin[1]
            row[C_TENSION + 10] += p[P_HOOK_MASS] * (kx * row[C_HOOK + 4] - ky * row[C_HOOK + 3])
        row[C_TENSION + 11] = aux[AUX_DRIFT]
        for i in range(6):
            row[C_BLOCK + i] = row[C_HOOK + i]
        for i in range(8):
            row[C_SLING + i] = aux[AUX_SLING_T + i]
        for i in range(9):
            row[C_DRAG + i] = aux[AUX_DRAG + i]
