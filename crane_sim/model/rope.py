"""Rope laws (docs/model.md section 4): the geometry of a straight rope between two points,
the elastic tension-only law (also the slings'), the rigid rope's tension from its
acceleration-level constraint, and the rigid rope's projection back onto its length.
"""
from __future__ import annotations

import math

from crane_sim.model._jit import local, njit


@njit
def rope_state(start, start_vel, end, end_vel, length, rate, u, rel_vel):
    """Geometry of a rope from start to end (world, m, m/s) of unstretched length (m) paid
    out at rate (m/s). Fills u (unit vector start -> end) and rel_vel (end_vel - start_vel).

    Returns:
        (dist m, u . rel_vel m/s, elongation e m, e' m/s).
    """
    rel = local(3)
    for i in range(3):
        rel[i] = end[i] - start[i]
        rel_vel[i] = end_vel[i] - start_vel[i]
    dist = math.sqrt(rel[0] ** 2 + rel[1] ** 2 + rel[2] ** 2)
    for i in range(3):
        u[i] = rel[i] / dist
    u_dot_vrel = u[0] * rel_vel[0] + u[1] * rel_vel[1] + u[2] * rel_vel[2]
    return dist, u_dot_vrel, dist - length, u_dot_vrel - rate


@njit
def elastic_tension(stiffness, damping, stretch, stretch_rate):
    """T = max(0, k e + c e') while e > 0, else 0 (slack), N."""
    tension = 0.0
    if stretch > 0.0:
        tension = max(0.0, stiffness * stretch + damping * stretch_rate)
    return tension


@njit
def rigid_tension(u, rel_vel, dist, u_dot_vrel, stretch, stretch_rate, rope_acc, omega, a0,
                  bvec, tip_acc):
    """Tension (N) of the inextensible rope from its Baumgarte-stabilised constraint.

    The rope end's acceleration is a0 + T bvec (a0: with the rope slack, bvec: per newton of
    tension); solves u.(a_end - a_tip) + centripetal - l'' = -2 omega e' - omega^2 e.
    """
    vrel2 = rel_vel[0] ** 2 + rel_vel[1] ** 2 + rel_vel[2] ** 2
    centripetal = (vrel2 - u_dot_vrel * u_dot_vrel) / dist
    target = (rope_acc - centripetal - 2.0 * omega * stretch_rate - omega * omega * stretch)
    u_a0 = 0.0
    u_b = 0.0
    for i in range(3):
        u_a0 += u[i] * (a0[i] - tip_acc[i])
        u_b += u[i] * bvec[i]
    return (target - u_a0) / u_b


@njit
def project_rigid(y, end, end_vel, tip, tip_vel, length, rate):
    """Move the state's first point (y[0:3], y[3:6]) so that the rope end lies at the rope's
    length from the tip and moves with its rate; returns the distance moved (m)."""
    rel = local(3)
    for i in range(3):
        rel[i] = end[i] - tip[i]
    dist = math.sqrt(rel[0] ** 2 + rel[1] ** 2 + rel[2] ** 2)
    u = local(3)
    for i in range(3):
        u[i] = rel[i] / dist
    radial = 0.0
    for i in range(3):
        radial += u[i] * (end_vel[i] - tip_vel[i])
    radial -= rate
    for i in range(3):
        y[i] += (length - dist) * u[i]
        y[3 + i] -= radial * u[i]
    return abs(dist - length)
