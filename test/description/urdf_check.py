"""Helpers (not fixtures): a bag's /tf and boom/tip against yourdfpy's forward kinematics of
the robot_description the bag holds, at the bag's joint_states."""
from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yourdfpy

from crane_sim.bag.reader import BagReader

NS = 1_000_000_000


def load_urdf(text: str) -> yourdfpy.URDF:
    """yourdfpy's model of a URDF text (no meshes: the crane has boxes and cylinders)."""
    return yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=True, load_meshes=False,
                              build_collision_scene_graph=False)


def _rotation(q: object) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w  # type: ignore[attr-defined]
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _stamp(header: object) -> int:
    stamp = header.stamp  # type: ignore[attr-defined]
    return int(stamp.sec) * NS + int(stamp.nanosec)


@dataclass
class Agreement:
    """Largest differences between the bag and yourdfpy, over every step of the bag."""

    steps: int = 0
    translation_m: float = 0.0      # /tf translations, joint by joint
    rotation: float = 0.0           # /tf rotation matrix elements
    tip_m: float = 0.0              # boom/tip against world -> boom_tip
    cylinder_pins_m: float = 0.0    # the rod's end on the boom's pin, the barrel on the base pin
    description: str = ''
    children: set[str] = field(default_factory=set)   # on /tf and /tf_static together
    urdf_links: set[str] = field(default_factory=set)
    tf_children: set[str] = field(default_factory=set)       # child frames on /tf
    static_children: set[str] = field(default_factory=set)   # child frames on /tf_static
    fixed_links: set[str] = field(default_factory=set)       # children of fixed URDF joints
    static_messages: int = 0


def compare_bag(bag: Path, pin_distance_m: float, prefix: str = '/') -> Agreement:
    """Every step of the bag: yourdfpy at joint_states against /tf and boom/tip; its fixed
    joints against /tf_static.

    Args:
        bag: a bag of the contract's topics with robot_description.
        pin_distance_m: d, heel to the cylinder's upper pin along the boom (m).
        prefix: the crane's topic namespace with slashes.
    """
    out = Agreement()
    joints: dict[int, object] = {}
    tfs: dict[int, object] = {}
    tips: dict[int, object] = {}
    statics: list[object] = []
    with BagReader(bag) as reader:
        for msg in reader.messages(topics=[prefix + 'robot_description', prefix + 'joint_states',
                                           '/tf', '/tf_static', prefix + 'boom/tip']):
            decoded = reader.deserialize(msg.cdr, msg.msgtype)
            if msg.topic == '/tf_static':
                statics.append(decoded)
            elif msg.topic.endswith('robot_description'):
                out.description = decoded.data
            elif msg.topic.endswith('joint_states'):
                joints[_stamp(decoded.header)] = decoded
            elif msg.topic == '/tf':
                tfs[_stamp(decoded.transforms[0].header)] = decoded
            else:
                tips[_stamp(decoded.header)] = decoded
    assert out.description, 'the bag holds no robot_description'
    urdf = load_urdf(out.description)
    root = urdf.base_link
    out.urdf_links = set(urdf.link_map) - {root}
    # /tf_static: yourdfpy's transform of every fixed joint (at any configuration).
    out.fixed_links = {j.child for j in urdf.robot.joints if j.type == 'fixed'}
    out.static_messages = len(statics)
    for static in statics:
        for tr in static.transforms:  # type: ignore[attr-defined]
            out.static_children.add(tr.child_frame_id)
            out.children.add(tr.child_frame_id)
            expected = urdf.get_transform(tr.child_frame_id, tr.header.frame_id)
            p = tr.transform.translation
            out.translation_m = max(out.translation_m, float(np.abs(
                np.array([p.x, p.y, p.z]) - expected[:3, 3]).max()))
            out.rotation = max(out.rotation, float(np.abs(
                _rotation(tr.transform.rotation) - expected[:3, :3]).max()))
    stamps = sorted(set(joints) & set(tfs) & set(tips))
    assert len(stamps) == len(joints) == len(tips), (len(stamps), len(joints), len(tips))
    for t in stamps:
        js = joints[t]
        cfg = dict(zip(js.name, js.position))  # type: ignore[attr-defined]
        missing = set(urdf.actuated_joint_names) - set(cfg)
        assert not missing, f'joint_states lacks URDF joints {missing}'
        urdf.update_cfg({name: cfg[name] for name in urdf.actuated_joint_names})
        for tr in tfs[t].transforms:  # type: ignore[attr-defined]
            if tr.child_frame_id not in urdf.link_map:
                continue   # the load: no link of the crane
            out.children.add(tr.child_frame_id)
            out.tf_children.add(tr.child_frame_id)
            expected = urdf.get_transform(tr.child_frame_id, tr.header.frame_id)
            p = tr.transform.translation
            out.translation_m = max(out.translation_m, float(np.abs(
                np.array([p.x, p.y, p.z]) - expected[:3, 3]).max()))
            out.rotation = max(out.rotation, float(np.abs(
                _rotation(tr.transform.rotation) - expected[:3, :3]).max()))
        tip_link = next(n for n in urdf.link_map if n.endswith('boom_tip'))
        tip = tips[t].point  # type: ignore[attr-defined]
        world_tip = urdf.get_transform(tip_link, root)[:3, 3]
        out.tip_m = max(out.tip_m, float(np.abs(np.array([tip.x, tip.y, tip.z])
                                                - world_tip).max()))
        rod = next(n for n in urdf.link_map if n.endswith('luff_cylinder_rod'))
        boom = next(n for n in urdf.link_map if n.endswith('boom'))
        pin = urdf.get_transform(boom, root) @ np.array([pin_distance_m, 0.0, 0.0, 1.0])
        out.cylinder_pins_m = max(out.cylinder_pins_m, float(np.abs(
            urdf.get_transform(rod, root)[:3, 3] - pin[:3]).max()))
        out.steps += 1
    return out
