"""What a run reports (docs/model.md section 7): the output columns and the compiled function
that fills a row per state.
"""
from __future__ import annotations

import math

import numpy as np

from crane_sim.model import forces, outriggers, wind
from crane_sim.model._jit import borrow, local, local_matrix, njit
from crane_sim.model.enums import LoadModel, Orientation, RopeModel
from crane_sim.model.equations import rotating
from crane_sim.model.kinematics import (
    TIP,
    TIP_ALPHA,
    actuators_at,
    crane_kinematics,
    segment_index,
)
from crane_sim.model.layout import Layout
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
    AUX,
    AUX_STRETCH,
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

_XYZ = ('x', 'y', 'z')
_ACTUATORS = ('slew', 'luff_cylinder', 'telescope', 'winch')
_Q_UNITS = ('rad', 'm', 'm', 'm')

CRANE_AND_LOAD = Layout(
    ('q', 4, 'actuator positions phi, s, L, l', _Q_UNITS, _ACTUATORS),
    ('q_rate', 4, 'their rates', tuple(u + '/s' for u in _Q_UNITS),
     tuple(a + '_rate' for a in _ACTUATORS)),
    ('q_accel', 4, 'their accelerations', tuple(u + '/s^2' for u in _Q_UNITS),
     tuple(a + '_accel' for a in _ACTUATORS)),
    ('boom', 3, 'boom angle alpha, its rate and acceleration', ('rad', 'rad/s', 'rad/s^2'),
     ('boom_angle', 'boom_angle_rate', 'boom_angle_accel')),
    ('tip', 3, 'boom tip, world', 'm'),
    ('tip_vel', 3, 'its velocity', 'm/s', tuple(f'tip_v{c}' for c in _XYZ)),
    ('tip_accel', 3, 'its acceleration', 'm/s^2', tuple(f'tip_a{c}' for c in _XYZ)),
    ('hook', 3, 'hook-up point H (the rope-load joint), world', 'm'),
    ('hook_vel', 3, 'its velocity', 'm/s', tuple(f'hook_v{c}' for c in _XYZ)),
    ('com', 3, 'load centre of mass, world', 'm'),
    ('com_vel', 3, 'its velocity', 'm/s', tuple(f'com_v{c}' for c in _XYZ)),
    ('quat', 4, 'attitude, unit quaternion (w, x, y, z), body to world', '',
     tuple(f'quat_{c}' for c in 'wxyz')),
    ('bryant', 3, 'Bryant angles Psi, Theta, Phi', 'rad', ('psi', 'theta', 'phi')),
    ('omega', 3, 'angular velocity, body frame', 'rad/s'),
    ('omega_world', 3, 'angular velocity, world', 'rad/s'),
    ('tension', 1, 'rope tension T', 'N'),
    ('stretch', 1, 'rope elongation e', 'm'),
    ('stretch_rate', 1, "e'", 'm/s'),
    ('sway', 3, 'radial and tangential sway, rope angle from the vertical', 'rad',
     ('sway_radial', 'sway_tangential', 'rope_angle')),
    ('hook_offset', 3, "hook minus tip in the crane engineer's xi, eta, zeta", 'm',
     ('xi', 'eta', 'zeta')),
    ('energy', 1, 'energy, the hook block included', 'J'),
    ('angular_momentum_z', 1, 'angular momentum about the vertical through the tip',
     'kg m^2/s'),
    ('constraint_drift', 1, 'rigid rope: largest projection since the last output', 'm'),
)
"""The columns every load model fills."""

OUTPUTS = (CRANE_AND_LOAD + four_slings.COLUMNS + wind.COLUMNS + forces.COLUMNS
           + outriggers.COLUMNS)
"""The output table's columns (docs/model.md section 7): names, units, widths; SI units and
radians. Each load or force model declares its own columns (four_slings.COLUMNS,
wind.COLUMNS, forces.COLUMNS); every reader takes positions from here by name. Actuator
accelerations are right limits at a breakpoint (the value in force for the step that starts
there), except at the last output time, where they are left limits. The block_* columns are the
rope's end: the hook block with four slings, else the hook-up point (hook_*); the sling columns
are zero with a single rope; drag_* (on the load), block_drag_* and wind_* (the wind in effect)
are zero with air drag off; rope_torque_* (the rope's torque on the load about the hook-up
point) is zero without a torque model. Energy and angular momentum include the
hook block. The stability columns (outriggers.COLUMNS: pad forces, centre of pressure, margin,
tipping load, utilisation) are zero with stability.outputs off; their parts' accelerations
take q'' as its left limit at a breakpoint (the step ending there; at t = 0 the first
step's)."""
OUTPUT_COLUMNS = OUTPUTS.names()
"""The column names, in order (the CSV header after t_s)."""
COLUMN: dict[str, int] = OUTPUTS.index()
"""The index of each output column by name: the one column map (contract, node, readers)."""
C_Q = OUTPUTS.offset('q')
C_Q_RATE = OUTPUTS.offset('q_rate')
C_Q_ACCEL = OUTPUTS.offset('q_accel')
C_BOOM = OUTPUTS.offset('boom')
C_TIP = OUTPUTS.offset('tip')
C_TIP_VEL = OUTPUTS.offset('tip_vel')
C_HOOK = OUTPUTS.offset('hook')
C_HOOK_VEL = OUTPUTS.offset('hook_vel')
C_COM = OUTPUTS.offset('com')
C_COM_VEL = OUTPUTS.offset('com_vel')
C_QUAT = OUTPUTS.offset('quat')
C_BRYANT = OUTPUTS.offset('bryant')
C_OMEGA = OUTPUTS.offset('omega')
C_OMEGA_WORLD = OUTPUTS.offset('omega_world')
C_SWAY = OUTPUTS.offset('sway')
C_OFFSET = OUTPUTS.offset('hook_offset')
C_ENERGY = OUTPUTS.offset('energy')
C_MOMENTUM = OUTPUTS.offset('angular_momentum_z')
C_BLOCK = OUTPUTS.offset('block')
C_BLOCK_VEL = OUTPUTS.offset('block_vel')
C_STABILITY = OUTPUTS.offset('pad_force')
N_OUT = OUTPUTS.size
MIRRORED = np.array([(OUTPUTS.offset(f.name), AUX.offset(f.name), f.width)
                     for f in OUTPUTS.fields if f.name in AUX], dtype=np.int64)
"""(column, aux entry, width) of every output field that is an aux field of the same name
(vectors.AUX: tension, stretch, the constraint drift, the slings', the drag's, the rope's
torque): copied as they
are, so a model's aux field and its column of the same name need no line here."""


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
            row[C_Q_RATE + i] = qd[i]
            row[C_Q_ACCEL + i] = qdd[i]
        for i in range(3):
            row[C_BOOM + i] = kin[TIP_ALPHA + i]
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
            row[C_COM_VEL + i] = com_vel[i]
            row[C_HOOK + i] = hook[i]
            row[C_HOOK_VEL + i] = hook_vel[i]
        row[C_QUAT], row[C_QUAT + 1], row[C_QUAT + 2], row[C_QUAT + 3] = qw, qx, qy, qz
        if rotating(p) and int(p[P_ORIENT]) == Orientation.BRYANT:
            row[C_BRYANT], row[C_BRYANT + 1], row[C_BRYANT + 2] = (
                y[ORIENT_AT], y[ORIENT_AT + 1], y[ORIENT_AT + 2])
        else:
            row[C_BRYANT], row[C_BRYANT + 1], row[C_BRYANT + 2] = matrix_to_bryant(rot)
        to_world(rot, w, w_world)
        for i in range(3):
            row[C_OMEGA + i] = w[i]
            row[C_OMEGA_WORLD + i] = w_world[i]
        aux = auxes[k]
        for f in range(MIRRORED.shape[0]):
            for i in range(MIRRORED[f, 2]):
                row[MIRRORED[f, 0] + i] = aux[MIRRORED[f, 1] + i]
        dx = row[C_HOOK] - kin[0]
        dy_ = row[C_HOOK + 1] - kin[1]
        dz = row[C_HOOK + 2] - kin[2]
        cp, sp = math.cos(q[0]), math.sin(q[0])
        row[C_SWAY] = math.atan2(dx * cp + dy_ * sp, -dz)
        row[C_SWAY + 1] = math.atan2(-dx * sp + dy_ * cp, -dz)
        row[C_SWAY + 2] = math.atan2(math.sqrt(dx * dx + dy_ * dy_), -dz)
        row[C_OFFSET] = -dy_
        row[C_OFFSET + 1] = dx
        row[C_OFFSET + 2] = -dz
        vc2 = 0.0
        for i in range(3):
            vc2 += row[C_COM_VEL + i] ** 2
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
        row[C_ENERGY] = energy
        # Angular momentum about the vertical line through the tip: z of (x_C - tip) x m v_C
        # plus the spin part R J_C w.
        cx = row[C_COM] - kin[0]
        cy = row[C_COM + 1] - kin[1]
        to_world(rot, jw, spin)
        row[C_MOMENTUM] = m * (cx * row[C_COM_VEL + 1] - cy * row[C_COM_VEL]) + spin[2]
        if slung:
            kx = row[C_HOOK] - kin[0]
            ky = row[C_HOOK + 1] - kin[1]
            row[C_MOMENTUM] += p[P_HOOK_MASS] * (kx * row[C_HOOK_VEL + 1]
                                                 - ky * row[C_HOOK_VEL])
        for i in range(3):
            row[C_BLOCK + i] = row[C_HOOK + i]
            row[C_BLOCK_VEL + i] = row[C_HOOK_VEL + i]
        if outriggers.stability_on(p):
            if j > 0 and t == seg_t[j]:
                # The left limit at a breakpoint: the acceleration of the step ending there.
                for i in range(4):
                    qdd[i] = seg_a[j - 1, i]
            outriggers.fill(p, q, qd, qdd, kin, aux[AUX_TENSION], hook, row, C_STABILITY)


@njit
def sway_rates_row(row, out):
    """The rates (rad/s) of the radial sway, tangential sway and rope angle of one output row
    into out (3,): the time derivatives of the angles of the sway columns, from the hook's and
    tip's positions and velocities and the slew angle and rate (the sway parts are in the
    slewing frame). The rope angle's rate is 0 where the rope hangs exactly vertical (its
    derivative is not defined there; its one-sided limits are +-|horizontal velocity| /
    depth)."""
    dx = row[C_HOOK] - row[C_TIP]
    dy = row[C_HOOK + 1] - row[C_TIP + 1]
    dz = row[C_HOOK + 2] - row[C_TIP + 2]
    vx = row[C_HOOK_VEL] - row[C_TIP_VEL]
    vy = row[C_HOOK_VEL + 1] - row[C_TIP_VEL + 1]
    vz = row[C_HOOK_VEL + 2] - row[C_TIP_VEL + 2]
    phi, phi_rate = row[C_Q], row[C_Q_RATE]
    c, s = math.cos(phi), math.sin(phi)
    radial = dx * c + dy * s
    tangential = -dx * s + dy * c
    radial_rate = vx * c + vy * s + phi_rate * tangential
    tangential_rate = -vx * s + vy * c - phi_rate * radial
    depth, depth_rate = -dz, -vz
    horizontal = math.hypot(dx, dy)
    horizontal_rate = (dx * vx + dy * vy) / horizontal if horizontal > 0.0 else 0.0
    out[0] = (radial_rate * depth - radial * depth_rate) / (radial * radial + depth * depth)
    out[1] = ((tangential_rate * depth - tangential * depth_rate)
              / (tangential * tangential + depth * depth))
    out[2] = ((horizontal_rate * depth - horizontal * depth_rate)
              / (horizontal * horizontal + depth * depth))


@njit
def sway_rates_table(rows, out):
    """sway_rates_row of every row of rows (n, N_OUT) into out (n, 3)."""
    for k in range(rows.shape[0]):
        sway_rates_row(rows[k], out[k])
