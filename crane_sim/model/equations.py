"""The model's right-hand side f(t, y) and its step hooks, dispatching on the load model.

This is the one compiled switch over the registered load modules (crane_sim.model.registry
lists the same modules for the Python side): a new load model adds one branch to each
function here.
"""
from __future__ import annotations

import math

from crane_sim.model._jit import local, local_matrix, njit
from crane_sim.model.enums import LoadModel, RopeModel, Status
from crane_sim.model.kinematics import TIP, actuators_at, crane_kinematics
from crane_sim.model.loads import four_slings, full, one_way, particle
from crane_sim.model.rope import project_rigid
from crane_sim.model.rotations import bryant_singular, normalise_quaternion, orientation
from crane_sim.model.vectors import AUX_TENSION, P_LOAD, P_ROPE

OK = int(Status.OK)
FAIL_NAN = int(Status.FAIL_NAN)
FAIL_ROPE_PUSH = int(Status.FAIL_ROPE_PUSH)
FAIL_BRYANT = int(Status.FAIL_BRYANT)


@njit
def rotating(p):
    """True for load models with an orientation in their state."""
    return int(p[P_LOAD]) != LoadModel.PARTICLE


@njit
def projects(p):
    """True when finish_step moves a step's end state by more than rounding: the rigid rope's
    projection (the adaptive integrator normalises the quaternion of its outputs only)."""
    return int(p[P_ROPE]) == RopeModel.RIGID


@njit
def rhs(t, y, seg_t0, q0, v0, acc, p, dy, aux):
    """dy = f(t, y) of the selected load model on the actuator segment (seg_t0, q0, v0, acc);
    aux gets the rope's tension, elongation and its rate (vectors.AUX)."""
    q, qd, qdd = local(4), local(4), local(4)
    actuators_at(t, seg_t0, q0, v0, acc, q, qd, qdd)
    kin = local(TIP)
    crane_kinematics(p, q, qd, qdd, kin)
    load = int(p[P_LOAD])
    if load == LoadModel.PARTICLE:
        particle.rhs(t, y, kin, q, qd, qdd, p, dy, aux)
    elif load == LoadModel.FULL:
        full.rhs(t, y, kin, q, qd, qdd, p, dy, aux)
    elif load == LoadModel.FOUR_SLINGS:
        four_slings.rhs(t, y, kin, q, qd, qdd, p, dy, aux)
    elif load == LoadModel.ONE_WAY:
        one_way.rhs(t, y, kin, q, qd, qdd, p, dy, aux)
    else:
        raise ValueError('rhs: p[P_LOAD] is no LoadModel')


@njit
def rope_end(p, y, end, end_vel):
    """The rope's end (world position m, velocity m/s) in state y."""
    load = int(p[P_LOAD])
    rot = local_matrix(3, 3)
    w = local(3)
    if load == LoadModel.FULL:
        orientation(p, y, rot, w)
        full.rope_end(p, y, rot, w, end, end_vel)
    else:
        particle.rope_end(p, y, rot, w, end, end_vel)


@njit
def finish_step(t, y, seg_t0, q0, v0, acc, p, aux):
    """After an accepted step: normalise the quaternion and project the rigid rope constraint.

    Returns the distance (m) the projection moved the hook, 0 for the elastic rope.
    """
    if rotating(p):
        normalise_quaternion(p, y)
    if int(p[P_ROPE]) != RopeModel.RIGID:
        return 0.0
    q, qd, qdd = local(4), local(4), local(4)
    actuators_at(t, seg_t0, q0, v0, acc, q, qd, qdd)
    kin = local(TIP)
    crane_kinematics(p, q, qd, qdd, kin)
    end = local(3)
    end_vel = local(3)
    rope_end(p, y, end, end_vel)
    return project_rigid(y, end, end_vel, kin[0:3], kin[3:6], q[3], qd[3])


@njit
def step_status(y, p, aux):
    """OK, or the failure code of an accepted state."""
    for i in range(y.shape[0]):
        if not math.isfinite(y[i]):
            return FAIL_NAN
    if int(p[P_ROPE]) == RopeModel.RIGID and aux[AUX_TENSION] < 0.0:
        return FAIL_ROPE_PUSH
    if rotating(p) and bryant_singular(p, y):
        return FAIL_BRYANT
    return OK
