"""External forces: the one place where every force on the load and the hook enters.

A load module asks here for the resultant force on each of its bodies (the rope's pull, later
drag and the slings), then turns it into accelerations with ``point_mass_rates``; gravity
enters there, as the acceleration g along -z.
"""
from __future__ import annotations

from crane_sim.model._jit import njit


@njit
def rope_pull(tension, u, out):
    """out = -T u: the rope's force (N) on its end, u the unit vector tip -> end."""
    for i in range(3):
        out[i] = -tension * u[i]


@njit
def load_force(p, tension, u, out):
    """Resultant force (N, world) on the load's rope end: the rope's pull."""
    rope_pull(tension, u, out)


@njit
def point_mass_rates(y, at, force, mass, g, dy):
    """d/dt of a point mass's (position, velocity) at y[at:at + 6] under force (N) and
    gravity: x' = v, v' = F/m - g e_z."""
    for i in range(3):
        dy[at + i] = y[at + 3 + i]
        dy[at + 3 + i] = force[i] / mass
    dy[at + 5] -= g
