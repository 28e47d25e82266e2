"""Every force and torque on the load and on the hook block, summed here by name.

The contributions, each a model of its own module: the rope's pull (its tension from rope.py,
computed by the load module, whose response the rigid rope needs), the four slings
(slings.py), air drag on the box and on the hook block (wind.py), the rope's torsion
(torsion.py, a couple of free_torque). Forces are world-frame newtons; torques are about the
body's reference point (its centre of mass, or the hook-up point for the one_way pendulum) in
the body frame, newton metres. Gravity stays the acceleration g along -z in
``point_mass_rates`` (m g / m is not always g to the last bit). A model switched off returns
before any arithmetic, so every result without it is the same, to the last bit. The load
modules (loads/) ask here for the sums and only integrate them.
"""
from __future__ import annotations

from crane_sim.model._jit import local, njit
from crane_sim.model.layout import Layout
from crane_sim.model.rotations import cross, to_body
from crane_sim.model.slings import sling_forces
from crane_sim.model.torsion import add_torsion
from crane_sim.model.vectors import AUX_BLOCK_DRAG, AUX_DRAG, AUX_WIND, P_G, P_MASS, P_RH
from crane_sim.model.wind import box_drag, drag_on, sphere_drag, wind_velocity

COLUMNS = Layout(
    ('rope_torque', 3, "the rope's torque on the load about the hook-up point, world (0 "
     'without a torque model)', 'N m'),
)
"""The forces' own output columns (outputs.OUTPUTS), from aux; rope/wrench publishes them."""


@njit
def rope_pull(tension, u, out):
    """out = -T u: the rope's force (N) on its end, u the unit vector tip -> end."""
    for i in range(3):
        out[i] = -tension * u[i]


@njit
def add_box_drag(p, t, rot, v_c, force, aux):
    """force += the box's drag (world, N) at time t (s), with drag on; aux gets it."""
    if drag_on(p):
        wind = local(3)
        wind_velocity(p, t, wind)
        drag = local(3)
        box_drag(p, wind, rot, v_c, drag)
        for i in range(3):
            force[i] += drag[i]
            aux[AUX_DRAG + i] = drag[i]
            aux[AUX_WIND + i] = wind[i]


@njit
def add_block_drag(p, t, v_k, force, aux):
    """force += the hook block's drag (world, N) at time t (s), with drag on; aux gets it."""
    if drag_on(p):
        wind = local(3)
        wind_velocity(p, t, wind)
        drag = local(3)
        sphere_drag(p, wind, v_k, drag)
        for i in range(3):
            force[i] += drag[i]
            aux[AUX_BLOCK_DRAG + i] = drag[i]


@njit
def free_acceleration(p, t, rot, v_c, out, aux):
    """out: the acceleration (world, m/s^2) of a load of mass m with the rope slack: its drag
    over m, and gravity (what the rigid rope's tension is solved against)."""
    m = p[P_MASS]
    out[0], out[1], out[2] = 0.0, 0.0, 0.0
    add_box_drag(p, t, rot, v_c, out, aux)
    for i in range(3):
        out[i] /= m
    out[2] = out[2] - p[P_G]


@njit
def load_force(p, t, tension, u, rot, v_c, out, aux):
    """Resultant force (N, world) on a load hanging from the rope's end at its hook-up point:
    the rope's pull, plus the drag on the box (orientation rot, centre velocity v_c m/s)."""
    rope_pull(tension, u, out)
    add_box_drag(p, t, rot, v_c, out, aux)


@njit
def free_torque(p, rot, w, u, slew, torque, aux):
    """torque (body frame, N m) += the couples on a body hanging from one rope, whatever its
    tension (w: body angular velocity, rad/s; slew: phi, rad; u: the rope's direction): the
    rope's torsion."""
    add_torsion(p, rot, w, u, slew, torque, aux)


@njit
def body_wrench(p, t, tension, u, rot, w, v_c, slew, force, torque, aux):
    """The wrench on a rigid body hanging from one rope at its hook-up point r_h: force (N,
    world) the rope's pull and the box's drag at the centre of mass; torque (N m, body frame)
    about the centre of mass, r_h x R^T (pull), plus free_torque."""
    rope_pull(tension, u, force)
    f_body = local(3)
    to_body(rot, force, f_body)
    cross(p[P_RH:P_RH + 3], f_body, torque)
    add_box_drag(p, t, rot, v_c, force, aux)
    free_torque(p, rot, w, u, slew, torque, aux)


@njit
def slung_wrench(p, t, y, at, tension, u, rot, w, on_block, on_box, torque, aux):
    """The forces (N, world) on the hook block (state y[at:at + 6]) and on the box, and the
    torque on the box about its centre (N m, body frame): the four slings, the box's and the
    block's drag, the rope's pull on the block."""
    sling_forces(p, y, at, rot, w, on_block, on_box, torque, aux)
    add_box_drag(p, t, rot, y[3:6], on_box, aux)
    add_block_drag(p, t, y[at + 3:at + 6], on_block, aux)
    pull = local(3)
    rope_pull(tension, u, pull)
    for i in range(3):
        on_block[i] += pull[i]


@njit
def point_mass_rates(y, at, force, mass, g, dy):
    """d/dt of a point mass's (position, velocity) at y[at:at + 6] under force (N) and
    gravity: x' = v, v' = F/m - g e_z."""
    for i in range(3):
        dy[at + i] = y[at + 3 + i]
        dy[at + 3 + i] = force[i] / mass
    dy[at + 5] -= g
