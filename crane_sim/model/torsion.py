"""Torsion of the rope (docs/model.md section 11): a spring and damper about the rope's
direction acting on a rigid body that hangs from one rope,

    M = -(k_t psi + c_t (omega . u)) u,

u the unit vector from the boom tip to the hook-up point, omega the body's angular velocity
(world), psi the body's rotation about u relative to the platform's slew: the angle about u from
the platform's x axis (cos phi, sin phi, 0) to the body's x axis, both projected on the plane
normal to u, in (-pi, pi] (zero where the body's x axis lies in the boom's vertical plane: with
Psi = Theta = 0, where Phi = phi). M is a couple: it adds no force, it turns the body. Switched
on explicitly (``rope.torsion``); without it nothing here runs and every result
is the same as without these parameters, to the last bit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from crane_sim.errors import ParameterError
from crane_sim.model._jit import njit
from crane_sim.model.enums import Body, Suspension
from crane_sim.model.vectors import AUX_ROPE_TORQUE, P_TORSION_C, P_TORSION_K, P_TORSION_ON

Vec = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TorsionParams:
    """rope.torsion and its constants: k_t (N m/rad), c_t (N m s/rad)."""

    on: bool = False
    stiffness_n_m_per_rad: float = 0.0
    damping_n_m_s_per_rad: float = 0.0


def check(torsion: TorsionParams, model: Body, suspension: Suspension) -> None:
    """Refuse the torsion where no body hangs from the rope, saying why.

    Raises:
        ParameterError: rope.torsion with load.model = particle or load.suspension =
            four_slings.
    """
    if not torsion.on:
        return
    if model is not Body.RIGID_BODY:
        raise ParameterError(
            f'parameter rope.torsion = true with load.model = {model}: a particle has no '
            'orientation for the rope to twist; allowed: load.model = rigid_body')
    if suspension is not Suspension.SINGLE:
        raise ParameterError(
            f'parameter rope.torsion = true with load.suspension = {suspension}: the rope ends '
            'at the hook block, which has no orientation; allowed: load.suspension = single')


def pack(torsion: TorsionParams, p: Vec) -> None:
    """Write the torsion's block of the parameter vector p (vectors.PARAMS)."""
    p[P_TORSION_ON] = 1.0 if torsion.on else 0.0
    p[P_TORSION_K] = torsion.stiffness_n_m_per_rad
    p[P_TORSION_C] = torsion.damping_n_m_s_per_rad


@njit
def torsion_on(p):
    """True with rope.torsion on."""
    return p[P_TORSION_ON] != 0.0


@njit
def twist(rot, u, slew):
    """psi (rad, (-pi, pi]): the body's rotation about u from the platform's x axis."""
    ex, ey = math.cos(slew), math.sin(slew)
    a_u = ex * u[0] + ey * u[1]
    ax, ay, az = ex - a_u * u[0], ey - a_u * u[1], -a_u * u[2]
    b_u = rot[0, 0] * u[0] + rot[1, 0] * u[1] + rot[2, 0] * u[2]
    bx, by, bz = rot[0, 0] - b_u * u[0], rot[1, 0] - b_u * u[1], rot[2, 0] - b_u * u[2]
    sine = u[0] * (ay * bz - az * by) + u[1] * (az * bx - ax * bz) + u[2] * (ax * by - ay * bx)
    return math.atan2(sine, ax * bx + ay * by + az * bz)


@njit
def add_torsion(p, rot, w, u, slew, torque, aux):
    """torque (body frame, N m) += R^T M with rope.torsion on (w: body angular velocity,
    rad/s; slew: phi, rad); aux gets M (world, the output rope_torque)."""
    if torsion_on(p):
        w_u = 0.0
        for i in range(3):
            w_u += (rot[i, 0] * w[0] + rot[i, 1] * w[1] + rot[i, 2] * w[2]) * u[i]
        size = -(p[P_TORSION_K] * twist(rot, u, slew) + p[P_TORSION_C] * w_u)
        for i in range(3):
            aux[AUX_ROPE_TORQUE + i] = size * u[i]
        for j in range(3):
            torque[j] += size * (rot[0, j] * u[0] + rot[1, j] * u[1] + rot[2, j] * u[2])
