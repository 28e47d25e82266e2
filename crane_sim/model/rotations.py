"""Rotations: quaternions, Bryant angles (x-y-z Cardan, body to world), their rates, and
Euler's equations in the body frame (docs/model.md sections 1 and 5).

A body model's state holds its orientation from entry ORIENT_AT on: a unit quaternion
(w, x, y, z) and the body angular velocity, or the Bryant angles (Psi, Theta, Phi) and their
rates (enums.Orientation.width() entries).

Quaternions are (w, x, y, z) everywhere in crane_sim: the state, the outputs, the robot
description's transforms, the figures. ROS messages (geometry_msgs/Quaternion) name their
fields instead; to_ros_quaternion and from_ros_quaternion are the one conversion.
"""
from __future__ import annotations

import math

import numpy as np

from crane_sim.model._jit import local, njit
from crane_sim.model.enums import Orientation
from crane_sim.model.vectors import P_MIN_COS, P_ORIENT

ORIENT_AT = 6
_AT = ORIENT_AT
"""First state entry of the orientation in every body model (after position and velocity)."""
Quat = tuple[float, float, float, float]
"""A quaternion (w, x, y, z)."""


def quat_multiply(q: Quat, r: Quat) -> Quat:
    """Hamilton product q r of (w, x, y, z) quaternions."""
    w1, x1, y1, z1 = q
    w2, x2, y2, z2 = r
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)


def to_ros_quaternion(q: Quat | np.ndarray) -> dict[str, float]:
    """The fields of a geometry_msgs/Quaternion of q (w, x, y, z)."""
    return {'x': float(q[1]), 'y': float(q[2]), 'z': float(q[3]), 'w': float(q[0])}


def from_ros_quaternion(msg: object) -> Quat:
    """(w, x, y, z) of a geometry_msgs/Quaternion (anything with fields x, y, z, w)."""
    return (msg.w, msg.x, msg.y, msg.z)  # type: ignore[attr-defined]


def quaternion_matrix(q: Quat | np.ndarray) -> np.ndarray:
    """Body-to-world rotation matrix (3, 3) of q (w, x, y, z) (quat_to_matrix)."""
    rot = np.zeros((3, 3))
    quat_to_matrix(float(q[0]), float(q[1]), float(q[2]), float(q[3]), rot)
    return rot


@njit
def quat_to_matrix(w, x, y, z, rot):
    """Body-to-world rotation matrix of the quaternion (w, x, y, z), normalised first."""
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    rot[0, 0] = 1 - 2 * (y * y + z * z)
    rot[0, 1] = 2 * (x * y - w * z)
    rot[0, 2] = 2 * (x * z + w * y)
    rot[1, 0] = 2 * (x * y + w * z)
    rot[1, 1] = 1 - 2 * (x * x + z * z)
    rot[1, 2] = 2 * (y * z - w * x)
    rot[2, 0] = 2 * (x * z - w * y)
    rot[2, 1] = 2 * (y * z + w * x)
    rot[2, 2] = 1 - 2 * (x * x + y * y)


@njit
def bryant_to_matrix(psi, theta, phi, rot):
    """R = Rx(Psi) Ry(Theta) Rz(Phi), body to world."""
    cs, ss = math.cos(psi), math.sin(psi)
    ct, st = math.cos(theta), math.sin(theta)
    cf, sf = math.cos(phi), math.sin(phi)
    rot[0, 0] = ct * cf
    rot[0, 1] = -ct * sf
    rot[0, 2] = st
    rot[1, 0] = ss * st * cf + cs * sf
    rot[1, 1] = -ss * st * sf + cs * cf
    rot[1, 2] = -ss * ct
    rot[2, 0] = -cs * st * cf + ss * sf
    rot[2, 1] = cs * st * sf + ss * cf
    rot[2, 2] = cs * ct


@njit
def orientation(p, y, rot, w):
    """Rotation matrix and body angular velocity (rad/s) from the orientation part of y."""
    if int(p[P_ORIENT]) == Orientation.QUATERNION:
        quat_to_matrix(y[_AT + 0], y[_AT + 1], y[_AT + 2], y[_AT + 3], rot)
        w[0], w[1], w[2] = y[_AT + 4], y[_AT + 5], y[_AT + 6]
    else:
        psi, theta, phi = y[_AT + 0], y[_AT + 1], y[_AT + 2]
        dpsi, dtheta, dphi = y[_AT + 3], y[_AT + 4], y[_AT + 5]
        bryant_to_matrix(psi, theta, phi, rot)
        ct, st = math.cos(theta), math.sin(theta)
        cf, sf = math.cos(phi), math.sin(phi)
        w[0] = ct * cf * dpsi + sf * dtheta
        w[1] = -ct * sf * dpsi + cf * dtheta
        w[2] = st * dpsi + dphi


@njit
def orientation_rates(p, y, w, wd, dy):
    """Write d/dt of the orientation part of y, given w and w' in the body frame."""
    if int(p[P_ORIENT]) == Orientation.QUATERNION:
        qw, qx, qy, qz = y[_AT + 0], y[_AT + 1], y[_AT + 2], y[_AT + 3]
        dy[_AT + 0] = 0.5 * (-qx * w[0] - qy * w[1] - qz * w[2])
        dy[_AT + 1] = 0.5 * (qw * w[0] + qy * w[2] - qz * w[1])
        dy[_AT + 2] = 0.5 * (qw * w[1] + qz * w[0] - qx * w[2])
        dy[_AT + 3] = 0.5 * (qw * w[2] + qx * w[1] - qy * w[0])
        dy[_AT + 4], dy[_AT + 5], dy[_AT + 6] = wd[0], wd[1], wd[2]
    else:
        theta, phi = y[_AT + 1], y[_AT + 2]
        dpsi, dtheta, dphi = y[_AT + 3], y[_AT + 4], y[_AT + 5]
        ct, st = math.cos(theta), math.sin(theta)
        cf, sf = math.cos(phi), math.sin(phi)
        # w' = B Z'' + (dB/dt) Z'; solve B Z'' = w' - (dB/dt) Z'.
        r1 = wd[0] - (-st * cf * dtheta * dpsi - ct * sf * dphi * dpsi + cf * dphi * dtheta)
        r2 = wd[1] - (st * sf * dtheta * dpsi - ct * cf * dphi * dpsi - sf * dphi * dtheta)
        r3 = wd[2] - ct * dtheta * dpsi
        ddpsi = (cf * r1 - sf * r2) / ct
        dy[_AT + 0], dy[_AT + 1], dy[_AT + 2] = dpsi, dtheta, dphi
        dy[_AT + 3] = ddpsi
        dy[_AT + 4] = sf * r1 + cf * r2
        dy[_AT + 5] = r3 - st * ddpsi


@njit
def mat_vec(p, offset, v, out):
    """out = M v for the 3x3 row-major matrix stored in p[offset:offset + 9]."""
    for i in range(3):
        out[i] = (p[offset + 3 * i] * v[0] + p[offset + 3 * i + 1] * v[1]
                  + p[offset + 3 * i + 2] * v[2])


@njit
def cross(a, b, out):
    """out = a x b (3,)."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit
def euler_rates(p, inertia, inertia_inv, w, torque, wd):
    """w' = J^-1 (torque - w x J w), body frame; J and J^-1 at p[inertia], p[inertia_inv]."""
    jw = local(3)
    gyro = local(3)
    mat_vec(p, inertia, w, jw)
    cross(w, jw, gyro)
    rhs = local(3)
    for i in range(3):
        rhs[i] = torque[i] - gyro[i]
    mat_vec(p, inertia_inv, rhs, wd)




@njit
def to_world(rot, v, out):
    """out = R v (3,), body to world, summed in the order x, y, z."""
    for i in range(3):
        out[i] = rot[i, 0] * v[0] + rot[i, 1] * v[1] + rot[i, 2] * v[2]


@njit
def to_body(rot, v, out):
    """out = R^T v (3,), world to body."""
    for i in range(3):
        out[i] = rot[0, i] * v[0] + rot[1, i] * v[1] + rot[2, i] * v[2]


@njit
def offset_motion(rot, w, r, r_world, v_world):
    """r_world = R r, v_world = R (w x r): a body-fixed offset r (m) and its velocity (m/s) in
    the world frame."""
    w_x_r = local(3)
    cross(w, r, w_x_r)
    to_world(rot, r, r_world)
    to_world(rot, w_x_r, v_world)


@njit
def normalise_quaternion(p, y):
    """Scale the quaternion part of y back to unit length (quaternion orientation only)."""
    if int(p[P_ORIENT]) == Orientation.QUATERNION:
        n = math.sqrt(y[_AT + 0] ** 2 + y[_AT + 1] ** 2 + y[_AT + 2] ** 2 + y[_AT + 3] ** 2)
        for i in range(_AT, _AT + 4):
            y[i] /= n


@njit
def bryant_singular(p, y):
    """True when the Bryant-angle orientation has reached |cos(Theta)| < min_cos_theta."""
    return (int(p[P_ORIENT]) == Orientation.BRYANT
            and abs(math.cos(y[_AT + 1])) < p[P_MIN_COS])


@njit
def matrix_to_quaternion(rot):
    """Unit quaternion (w, x, y, z), w >= 0, of a rotation matrix (Shepperd's method)."""
    tr = rot[0, 0] + rot[1, 1] + rot[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        qw = 0.25 * s
        qx = (rot[2, 1] - rot[1, 2]) / s
        qy = (rot[0, 2] - rot[2, 0]) / s
        qz = (rot[1, 0] - rot[0, 1]) / s
    elif rot[0, 0] > rot[1, 1] and rot[0, 0] > rot[2, 2]:
        s = 2.0 * math.sqrt(1.0 + rot[0, 0] - rot[1, 1] - rot[2, 2])
        qw = (rot[2, 1] - rot[1, 2]) / s
        qx = 0.25 * s
        qy = (rot[0, 1] + rot[1, 0]) / s
        qz = (rot[0, 2] + rot[2, 0]) / s
    elif rot[1, 1] > rot[2, 2]:
        s = 2.0 * math.sqrt(1.0 + rot[1, 1] - rot[0, 0] - rot[2, 2])
        qw = (rot[0, 2] - rot[2, 0]) / s
        qx = (rot[0, 1] + rot[1, 0]) / s
        qy = 0.25 * s
        qz = (rot[1, 2] + rot[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + rot[2, 2] - rot[0, 0] - rot[1, 1])
        qw = (rot[1, 0] - rot[0, 1]) / s
        qx = (rot[0, 2] + rot[2, 0]) / s
        qy = (rot[1, 2] + rot[2, 1]) / s
        qz = 0.25 * s
    if qw < 0.0:
        qw, qx, qy, qz = -qw, -qx, -qy, -qz
    return qw, qx, qy, qz


@njit
def matrix_to_bryant(rot):
    """Bryant angles (Psi, Theta, Phi) (rad) of R = Rx(Psi) Ry(Theta) Rz(Phi), Theta in
    [-pi/2, pi/2]."""
    theta = math.asin(min(1.0, max(-1.0, rot[0, 2])))
    return math.atan2(-rot[1, 2], rot[2, 2]), theta, math.atan2(-rot[0, 1], rot[0, 0])


def bryant_matrix(psi: float, theta: float, phi: float) -> np.ndarray:
    """R = Rx(Psi) Ry(Theta) Rz(Phi) (3, 3), body to world."""
    rot = np.zeros((3, 3))
    bryant_to_matrix(psi, theta, phi, rot)
    return rot


def bryant_quaternion(psi: float, theta: float, phi: float) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of Rx(Psi) Ry(Theta) Rz(Phi)."""
    qx = (math.cos(psi / 2), math.sin(psi / 2), 0.0, 0.0)
    qy = (math.cos(theta / 2), 0.0, math.sin(theta / 2), 0.0)
    qz = (math.cos(phi / 2), 0.0, 0.0, math.sin(phi / 2))
    return np.array(quat_multiply(quat_multiply(qx, qy), qz))


def orientation_state(orientation: Orientation, angles: tuple[float, float, float],
                      w: np.ndarray) -> np.ndarray:
    """The orientation part of a state from Bryant angles (rad) and the body angular velocity
    w (rad/s): a quaternion and w, or the angles and their rates."""
    psi, theta, phi = angles
    if orientation is Orientation.QUATERNION:
        return np.concatenate([bryant_quaternion(psi, theta, phi), w])
    return bryant_state(angles, w)


def bryant_state(angles: tuple[float, float, float], w: np.ndarray) -> np.ndarray:
    """The Bryant angles (rad) and their rates (rad/s) of a body turning at w (body frame)."""
    psi, theta, phi = angles
    ct, st = math.cos(theta), math.sin(theta)
    cf, sf = math.cos(phi), math.sin(phi)
    dpsi = (cf * w[0] - sf * w[1]) / ct
    return np.array([psi, theta, phi, dpsi, sf * w[0] + cf * w[1], w[2] - st * dpsi])
