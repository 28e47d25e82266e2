"""External forces on the load and the hook block: the rope's (or the slings') pull and air drag.

A load module asks here for the resultant force on each of its bodies: the rope's (or the
slings') pull plus air drag (wind.py) when it is switched on; it then turns the force into
accelerations with ``point_mass_rates``, where gravity enters as the acceleration g along -z.
The drag and the wind in effect are written into aux (vectors.AUX), for the outputs. Torques
are not summed here: each rotating load module builds the moment of its forces about its
centre itself (loads/full.py, loads/four_slings.py).
"""
from __future__ import annotations

from crane_sim.model._jit import local, njit
from crane_sim.model.vectors import AUX_BLOCK_DRAG, AUX_DRAG, AUX_WIND
from crane_sim.model.wind import box_drag, drag_on, sphere_drag, wind_velocity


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
def load_force(p, t, tension, u, rot, v_c, out, aux):
    """Resultant force (N, world) on a load hanging from the rope's end at its hook-up point:
    the rope's pull, plus the drag on the box (orientation rot, centre velocity v_c m/s)."""
    rope_pull(tension, u, out)
    add_box_drag(p, t, rot, v_c, out, aux)


@njit
def point_mass_rates(y, at, force, mass, g, dy):
    """d/dt of a point mass's (position, velocity) at y[at:at + 6] under force (N) and
    gravity: x' = v, v' = F/m - g e_z."""
    for i in range(3):
        dy[at + i] = y[at + 3 + i]
        dy[at + 3 + i] = force[i] / mass
    dy[at + 5] -= g
