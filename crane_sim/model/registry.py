"""The one table of load models, and what the Python side builds from it: the parameter
vector p, the state layout and the initial state of a parameter set.

The compiled side dispatches on the same enums.LoadModel members in crane_sim.model.equations
(and outputs.load_points); docs/extending.md walks through adding a model.
"""
from __future__ import annotations

import math
from types import ModuleType

import numpy as np
import numpy.typing as npt

from crane_sim.model import outriggers, torsion, wind
from crane_sim.model import vectors as v
from crane_sim.model.enums import (
    Body,
    Coupling,
    HookDepth,
    LoadModel,
    RopeModel,
    Suspension,
)
from crane_sim.model.kinematics import crane_kinematics
from crane_sim.model.layout import Layout
from crane_sim.model.loads import four_slings, full, one_way, particle
from crane_sim.model.params import DynamicsParams
from crane_sim.model.rotations import ORIENT_AT, bryant_matrix, orientation_state

Vec = npt.NDArray[np.float64]

LOADS: dict[LoadModel, ModuleType] = {
    LoadModel.PARTICLE: particle,
    LoadModel.FULL: full,
    LoadModel.ONE_WAY: one_way,
    LoadModel.FOUR_SLINGS: four_slings,
}
"""Every load model's module, by its member."""


def load_model(params: DynamicsParams) -> LoadModel:
    """The LoadModel of load.model, load.coupling and load.suspension."""
    if params.load.model is Body.PARTICLE:
        return LoadModel.PARTICLE
    if params.suspension.kind is Suspension.FOUR_SLINGS:
        return LoadModel.FOUR_SLINGS
    return LoadModel.FULL if params.load.coupling is Coupling.FULL else LoadModel.ONE_WAY


def parameter_vector(params: DynamicsParams) -> Vec:
    """The flat parameter vector p (vectors.PARAMS) of a parameter set."""
    p = np.zeros(v.N_P)
    p[v.P_G] = params.gravity_m_per_s2
    p[v.PARAMS.slice('heel')] = params.crane.heel_pivot_m
    p[v.P_CYL_A] = params.crane.cylinder_base_distance_m
    p[v.P_CYL_BETA] = params.crane.cylinder_base_angle_rad
    p[v.P_CYL_D] = params.crane.cylinder_boom_distance_m
    p[v.P_K] = params.rope.stiffness_n_per_m
    p[v.P_C] = params.rope.damping_n_s_per_m
    p[v.P_MASS] = params.load.mass_kg
    p[v.PARAMS.slice('hook_offset')] = params.load.hook_offset()
    p[v.P_ROPE] = params.rope.model
    p[v.P_LOAD] = load_model(params)
    p[v.P_ORIENT] = params.load.orientation
    p[v.P_BAUM] = params.rope.constraint_stabilisation_rad_per_s
    p[v.P_MIN_COS] = params.load.min_cos_theta
    j_c, j_h = params.load.inertia_centre(), params.load.inertia_hook()
    p[v.PARAMS.slice('inertia_c')] = j_c.ravel()
    p[v.PARAMS.slice('inertia_c_inv')] = np.linalg.inv(j_c).ravel()
    p[v.PARAMS.slice('inertia_h')] = j_h.ravel()
    p[v.PARAMS.slice('inertia_h_inv')] = np.linalg.inv(j_h).ravel()
    four_slings.pack(params.suspension, params.load.size_m, p)
    wind.pack(params.wind, params.load.size_m, p)
    torsion.pack(params.torsion, p)
    outriggers.pack(params.stability, p)
    return p


def state_layout(params: DynamicsParams) -> Layout:
    """The state vector's layout for this load model and orientation."""
    return LOADS[load_model(params)].state_layout(params.load.orientation)


def state_size(params: DynamicsParams) -> int:
    """Length of the state vector."""
    return state_layout(params).size


def tip_state(p: Vec, q: Vec, qd: Vec, qdd: Vec) -> Vec:
    """Boom tip kinematics (12,): position, velocity, acceleration, alpha and its rates."""
    out = np.empty(12)
    crane_kinematics(p, np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float),
                     out)
    return out


def initial_hook(params: DynamicsParams, p: Vec) -> tuple[Vec, Vec]:
    """Where the rope's end starts (section 6) and its velocity, world, m and m/s."""
    tip = tip_state(p, np.array(params.q0), np.zeros(4), np.zeros(4))[:3]
    init = params.initial
    l0 = params.q0[3]
    offset2 = init.eta_m ** 2 + init.xi_m ** 2
    if init.hook_depth is HookDepth.GIVEN:
        depth = init.zeta_m
    else:
        length = l0
        if init.hook_depth is HookDepth.STATIC and params.rope.model is RopeModel.ELASTIC:
            mass = params.load.mass_kg
            if load_model(params) == LoadModel.FOUR_SLINGS:
                mass += params.suspension.hook_mass_kg
            length += mass * params.gravity_m_per_s2 / params.rope.stiffness_n_per_m
        depth = math.sqrt(length * length - offset2)
    hook = tip + np.array([init.eta_m, -init.xi_m, -depth])
    return hook, np.array(init.hook_velocity_m_per_s, dtype=float)


def initial_state(params: DynamicsParams) -> Vec:
    """State vector at t = 0 from the crane's q0 and the initial_load parameters."""
    p = parameter_vector(params)
    hook, hook_vel = initial_hook(params, p)
    kind = load_model(params)
    rot = bryant_matrix(*params.initial.bryant_angles_rad)
    w = np.array(params.initial.angular_velocity_rad_per_s, dtype=float)
    y = np.zeros(state_size(params))
    head = LOADS[kind].initial_state(params, hook, hook_vel, rot, w)
    y[:len(head)] = head
    if kind != LoadModel.PARTICLE:
        part = orientation_state(params.load.orientation, params.initial.bryant_angles_rad, w)
        y[ORIENT_AT:ORIENT_AT + len(part)] = part
    return y
