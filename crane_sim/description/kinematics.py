"""Forward kinematics of a robot description, and the crane's joint positions.

The joint transforms follow URDF (and robot_state_publisher): a joint's child frame is its
origin (xyz, then rpy as fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll)) in the
parent frame, then the motion: a rotation by the position about the axis (revolute,
continuous) or a translation by the position along it (prismatic). Quaternions are (w, x, y,
z), as everywhere in crane_sim (model.rotations: the conversion to geometry_msgs' fields).
Pure Python and numpy: no rclpy.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from crane_sim.description.urdf import (
    BOOM_ANGLE,
    CYLINDER,
    CYLINDER_TILT,
    SLEW,
    TELESCOPE,
    CraneDescription,
    Joint,
)
from crane_sim.model.params import CraneGeometry
from crane_sim.model.rotations import Quat, quat_multiply, quaternion_matrix

Vec3 = tuple[float, float, float]


def crane_joint_positions(crane: CraneGeometry, slew_rad: float, cylinder_m: float,
                          boom_angle_rad: float, telescope_m: float) -> dict[str, float]:
    """The description's joint positions (rad or m) of the crane at phi, s, alpha, L."""
    return {SLEW: slew_rad, BOOM_ANGLE: boom_angle_rad, TELESCOPE: telescope_m,
            CYLINDER_TILT: crane.cylinder_tilt(boom_angle_rad), CYLINDER: cylinder_m}


def quat_rotate(q: Quat, v: Vec3) -> Vec3:
    """v (3,) rotated by the unit quaternion q (w, x, y, z)."""
    w, x, y, z = q
    # v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    cx, cy, cz = y * v[2] - z * v[1], z * v[0] - x * v[2], x * v[1] - y * v[0]
    return (v[0] + 2.0 * (w * cx + y * cz - z * cy),
            v[1] + 2.0 * (w * cy + z * cx - x * cz),
            v[2] + 2.0 * (w * cz + x * cy - y * cx))


def quat_from_axis_angle(axis: Vec3, angle: float) -> Quat:
    """Rotation by angle (rad) about the unit axis, as (w, x, y, z)."""
    s = math.sin(0.5 * angle)
    return math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s


def quat_from_rpy(rpy: Vec3) -> Quat:
    """URDF rpy (fixed-axis roll x, pitch y, yaw z, rad) as (w, x, y, z)."""
    qx = quat_from_axis_angle((1.0, 0.0, 0.0), rpy[0])
    qy = quat_from_axis_angle((0.0, 1.0, 0.0), rpy[1])
    qz = quat_from_axis_angle((0.0, 0.0, 1.0), rpy[2])
    return quat_multiply(qz, quat_multiply(qy, qx))


def matrix(translation: Vec3, rotation: Quat) -> npt.NDArray[np.float64]:
    """4x4 homogeneous transform of a translation (m) and a (w, x, y, z) quaternion."""
    out = np.eye(4)
    out[:3, :3] = quaternion_matrix(rotation)
    out[:3, 3] = translation
    return out


@dataclass(frozen=True)
class JointTransform:
    """The transform of one joint: child frame in the parent frame (m, (w, x, y, z))."""

    parent: str
    child: str
    translation: Vec3
    rotation: Quat


class ForwardKinematics:
    """Joint transforms and link poses of a description at given joint positions.

    Args:
        description: the robot; its joints in tree order.
    """

    def __init__(self, description: CraneDescription) -> None:
        self.description = description
        self._joints: list[tuple[Joint, Quat, Vec3]] = []
        for joint in description.joints:
            norm = math.sqrt(sum(c * c for c in joint.axis))
            axis = (joint.axis[0] / norm, joint.axis[1] / norm, joint.axis[2] / norm)
            self._joints.append((joint, quat_from_rpy(joint.rpy), axis))

    def joint_transforms(self, positions: Mapping[str, float]) -> list[JointTransform]:
        """Every joint's transform, in tree order; a moving joint missing from positions is at
        0 (as robot_state_publisher leaves it unpublished, tf lookups would fail instead)."""
        out = []
        for joint, origin, axis in self._joints:
            q = float(positions.get(joint.name, 0.0))
            translation, rotation = joint.xyz, origin
            if joint.kind in ('revolute', 'continuous'):
                rotation = quat_multiply(origin, quat_from_axis_angle(axis, q))
            elif joint.kind == 'prismatic':
                dx, dy, dz = quat_rotate(origin, (axis[0] * q, axis[1] * q, axis[2] * q))
                translation = (joint.xyz[0] + dx, joint.xyz[1] + dy, joint.xyz[2] + dz)
            out.append(JointTransform(joint.parent, joint.child, translation, rotation))
        return out

    def link_poses(self, positions: Mapping[str, float]) -> dict[str, npt.NDArray[np.float64]]:
        """4x4 pose of every link in the root link's frame."""
        poses = {self.description.root: np.eye(4)}
        for tf in self.joint_transforms(positions):
            poses[tf.child] = poses[tf.parent] @ matrix(tf.translation, tf.rotation)
        return poses
