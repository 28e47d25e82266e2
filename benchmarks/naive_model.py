"""A naive implementation for the benchmark's baseline: a plain numpy right-hand side of the
full rigid-body model (quaternion, elastic rope), as a first version would be written, for
scipy's solve_ivp over the whole cycle with no breakpoint handling.

Written independently of crane_sim.model.kernels, from docs/model.md, so its agreement with
the kernels is a second check of the physics.
"""
from __future__ import annotations

import math

import numpy as np

from crane_sim.model.params import DutyCycle, DynamicsParams
from crane_sim.model.profiles import actuator_state


def make_rhs(params: DynamicsParams, cycle: DutyCycle):  # type: ignore[no-untyped-def]
    """f(t, y) for y = [x_C, v_C, quaternion (w, x, y, z), body angular velocity]."""
    crane, load = params.crane, params.load
    h = np.array(crane.heel_pivot_m)
    a, d, beta = (crane.cylinder_base_distance_m, crane.cylinder_boom_distance_m,
                  crane.cylinder_base_angle_rad)
    k, c, m, g = (params.rope.stiffness_n_per_m, params.rope.damping_n_s_per_m, load.mass_kg,
                  params.gravity_m_per_s2)
    j_c = load.inertia_centre()
    j_inv = np.linalg.inv(j_c)
    r_h = load.hook_offset()
    ez = np.array([0.0, 0.0, 1.0])

    def tip(q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        phi, s, boom = q[:3]
        gamma = math.acos((a * a + d * d - s * s) / (2 * a * d))
        gamma_d = s * qd[1] / (a * d * math.sin(gamma))
        alpha = gamma - beta
        u = np.array([math.cos(alpha), 0.0, math.sin(alpha)])
        du = np.array([-math.sin(alpha), 0.0, math.cos(alpha)])
        b = h + boom * u
        b_d = qd[2] * u + boom * gamma_d * du
        rz = np.array([[math.cos(phi), -math.sin(phi), 0], [math.sin(phi), math.cos(phi), 0],
                       [0, 0, 1]])
        pos = rz @ b
        return pos, rz @ b_d + qd[0] * np.cross(ez, pos)

    def rot(qt: np.ndarray) -> np.ndarray:
        w, x, y, z = qt / np.linalg.norm(qt)
        return np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        q, qd, _ = actuator_state(cycle, params.q0, t)
        p_tip, v_tip = tip(q, qd)
        r = rot(y[6:10])
        w = y[10:13]
        hook = y[:3] + r @ r_h
        v_hook = y[3:6] + r @ np.cross(w, r_h)
        rel = hook - p_tip
        dist = np.linalg.norm(rel)
        u = rel / dist
        e = dist - q[3]
        e_d = u @ (v_hook - v_tip) - qd[3]
        tension = max(0.0, k * e + c * e_d) if e > 0 else 0.0
        force = -tension * u
        torque = np.cross(r_h, r.T @ force)
        w_d = j_inv @ (torque - np.cross(w, j_c @ w))
        qw, qx, qy, qz = y[6:10]
        q_d = 0.5 * np.array([-qx * w[0] - qy * w[1] - qz * w[2],
                              qw * w[0] + qy * w[2] - qz * w[1],
                              qw * w[1] + qz * w[0] - qx * w[2],
                              qw * w[2] + qx * w[1] - qy * w[0]])
        return np.concatenate([y[3:6], force / m - g * ez, q_d, w_d])

    def hook_of(y: np.ndarray) -> np.ndarray:
        """Hook positions (n, 3) of states (n, 13)."""
        return np.array([yy[:3] + rot(yy[6:10]) @ r_h for yy in y])

    return rhs, hook_of
