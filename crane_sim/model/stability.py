"""The fixed-step RK4's stability bound for a parameter set: how many substeps the node needs.

The stiff modes of the model are the axial ones of the elastic rope and slings (the hook block,
light between rope and slings, is the stiffest: about 270 rad/s with the defaults). The bound
linearises the model's own right-hand side (central differences) at the load hanging at rest
below the tip with every rope and sling stretched by its static load, takes the eigenvalues
lambda of that Jacobian, and finds the largest step h with |R(h lambda)| <= 1 for all of them,
R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 (classic RK4). ``required_substeps`` then divides the
output period 1/rate_hz by SAFETY times that step. Axial stiffness does not change with the
crane's motion (the rope's geometric stiffness T/l adds little), so the bound at rest holds
over a duty cycle. ``check_substeps`` refuses a parameter set the node could not integrate.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt

from crane_sim.errors import ParameterError
from crane_sim.model.params import DynamicsParams, rk4_stable_step
from crane_sim.model.registry import initial_state, parameter_vector
from crane_sim.model.vectors import N_AUX

Vec = npt.NDArray[np.float64]

SAFETY = 0.8
"""Substeps are chosen for at most this fraction of the largest stable RK4 step."""


def hanging_at_rest(params: DynamicsParams) -> DynamicsParams:
    """The parameter set with its load hanging at rest below the tip, ropes statically
    stretched (the linearisation point)."""
    initial = dataclasses.replace(
        params.initial, eta_m=0.0, xi_m=0.0, hook_depth='static',
        hook_velocity_m_per_s=(0.0, 0.0, 0.0), bryant_angles_rad=(0.0, 0.0, 0.0),
        angular_velocity_rad_per_s=(0.0, 0.0, 0.0))
    return dataclasses.replace(params, initial=initial)


def jacobian(params: DynamicsParams) -> Vec:
    """df/dy (n, n) of the right-hand side at hanging_at_rest(params), crane at rest."""
    from crane_sim.model.equations import rhs
    rest = hanging_at_rest(params)
    p = parameter_vector(rest)
    y0 = initial_state(rest)
    q0, zero = np.array(rest.q0), np.zeros(4)
    n = len(y0)
    jac = np.zeros((n, n))
    aux = np.zeros(N_AUX)
    f_plus, f_minus = np.zeros(n), np.zeros(n)
    for j in range(n):
        h = 1e-7 * max(1.0, abs(y0[j]))
        y = y0.copy()
        y[j] += h
        rhs(0.0, y, 0.0, q0, zero, zero, p, f_plus, aux)
        y[j] -= 2 * h
        rhs(0.0, y, 0.0, q0, zero, zero, p, f_minus, aux)
        jac[:, j] = (f_plus - f_minus) / (2 * h)
    return jac


def rk4_max_step(params: DynamicsParams) -> float:
    """The largest step (s) for which classic RK4 is stable on the model's linearisation at
    rest (params.rk4_stable_step of its eigenvalues); inf when nothing is stiff."""
    return rk4_stable_step(complex(lam) for lam in np.linalg.eigvals(jacobian(params)))


def required_substeps(params: DynamicsParams) -> int:
    """Fewest RK4 substeps per output period 1/rate_hz within SAFETY of the stable step."""
    h_max = rk4_max_step(params)
    if math.isinf(h_max):
        return 1
    return max(1, math.ceil(params.step_ns / 1e9 / (SAFETY * h_max)))


def check_substeps(params: DynamicsParams) -> None:
    """Refuse a parameter set whose RK4 substeps the node could not integrate stably.

    Raises:
        ParameterError: substeps below required_substeps(params), naming both parameters,
            the stable step and the count needed.
    """
    need = required_substeps(params)
    if params.substeps < need:
        h_max = rk4_max_step(params)
        raise ParameterError(
            f'parameter substeps = {params.substeps} at rate_hz = {params.rate_hz:g} Hz: RK4 '
            f'steps of {params.step_ns / 1e6 / params.substeps:.3g} ms, beyond its stable step '
            f'of {h_max * 1e3:.3g} ms for this model (its stiffest mode); allowed: substeps >= '
            f'{need}')
