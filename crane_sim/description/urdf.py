"""The crane as a URDF robot description, generated from a run's parameters.

The tree (link names carry frame_prefix; joint names do not, they are the joint_states names):

    world --base_joint (fixed)--> base_link            the carrier, at the world origin
      base_link --outrigger_pad_N_joint (fixed)--> outrigger_pad_N   N = 1..4, on the ground
      base_link --slew (continuous, +z)--> platform    the slewing superstructure, frame P
        platform --boom_angle (revolute, -y, at the heel pivot h)--> boom   x along the boom
          boom --telescope (prismatic, +x)--> boom_telescope   origin at the rope exit point
            boom_telescope --boom_tip_joint (fixed)--> boom_tip
        platform --luff_cylinder_tilt (revolute, -y, at the lower pin A)--> luff_cylinder_barrel
          luff_cylinder_barrel --luff_cylinder (prismatic, +x)--> luff_cylinder_rod  (upper pin)

The rotation axes are -y so that a positive boom angle (and cylinder tilt) raises the boom:
x along the boom, z up at zero angles (REP 103). The positions are the contract's joint_states:
slew phi (rad), boom_angle alpha (rad), telescope L (m), luff_cylinder s (m, pin to pin), and
luff_cylinder_tilt, the cylinder's angle above the horizontal (rad), which follows from alpha
(crane_sim.model.params.CraneGeometry.cylinder_tilt). The rope and the load are no rigid links;
the markers and the /tf frame `load` show them.

The carrier (base_link: the truck frame, which does not slew) stands on four outrigger pads,
links outrigger_pad_N at (+-x_o, +-y_o, 0) in world (stability.pad_x_m, pad_y_m; the ground is
z = 0), numbered 1 (+, +), 2 (-, +), 3 (-, -), 4 (+, -) as docs/model.md numbers them: the
frames of the pads' wrenches (crane/outrigger_N/wrench), axes parallel to world's.

The geometry (boxes and cylinders) is sized from the heel pivot, the cylinder pins and the
telescope and cylinder limits; sizes never fall below MIN_SIZE_M. The parameters refuse zero
or negative lengths before a description is built (crane_sim.model.schema, DynamicsParams).
Pure Python: no rclpy.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

from crane_sim.errors import CraneSimError
from crane_sim.model.outriggers import PAD_SIGNS
from crane_sim.model.params import DynamicsParams

Vec3 = tuple[float, float, float]

ROBOT_NAME = 'crane_sim'
MIN_SIZE_M = 0.02
"""Smallest edge, radius or length of a visual, m (a geometry of size 0 is not valid URDF)."""

WORLD, BASE, PLATFORM, BOOM, TELESCOPE_LINK, TIP, BARREL, ROD = (
    'world', 'base_link', 'platform', 'boom', 'boom_telescope', 'boom_tip',
    'luff_cylinder_barrel', 'luff_cylinder_rod')
"""Link names, before frame_prefix."""
PADS = tuple(f'outrigger_pad_{n}' for n in range(1, 5))
"""The pads' link names, before frame_prefix, in the order of the model's pads
(outriggers.PAD_SIGNS: 1 (+, +), 2 (-, +), 3 (-, -), 4 (+, -))."""
PAD_RADIUS_M = 0.15
"""Radius of a drawn outrigger pad (a float on the ground), m."""
PAD_THICKNESS_M = 0.04
"""Its thickness, m."""
SLEW, BOOM_ANGLE, TELESCOPE, CYLINDER, CYLINDER_TILT = (
    'slew', 'boom_angle', 'telescope', 'luff_cylinder', 'luff_cylinder_tilt')
"""Names of the moving joints, as in joint_states."""
MOVING_JOINTS = (SLEW, BOOM_ANGLE, TELESCOPE, CYLINDER_TILT, CYLINDER)

_STEEL = (0.55, 0.55, 0.58, 1.0)
_YELLOW = (0.95, 0.70, 0.10, 1.0)
_DARK = (0.25, 0.25, 0.28, 1.0)
_CHROME = (0.85, 0.85, 0.88, 1.0)
_ALONG_X = (0.0, math.pi / 2, 0.0)   # rpy turning a URDF cylinder (along z) along x
_ALONG_Y = (math.pi / 2, 0.0, 0.0)


class DescriptionError(CraneSimError):
    """A robot description cannot be read: not URDF, or not the crane's."""


@dataclass(frozen=True)
class Visual:
    """One visual of a link: shape 'box' (size = x, y, z edges, m) or 'cylinder' (size =
    radius, length, m, along the visual's z), placed at xyz (m) and rpy (rad) in the link."""

    shape: str
    size: tuple[float, ...]
    xyz: Vec3
    rpy: Vec3
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class Link:
    """A URDF link (frame) and its visuals."""

    name: str
    visuals: tuple[Visual, ...] = ()


@dataclass(frozen=True)
class Joint:
    """A URDF joint: kind 'fixed', 'continuous', 'revolute' or 'prismatic'; origin xyz (m) and
    rpy (rad) in the parent link; unit axis in the joint frame; limits (rad or m) or None."""

    name: str
    kind: str
    parent: str
    child: str
    xyz: Vec3
    rpy: Vec3 = (0.0, 0.0, 0.0)
    axis: Vec3 = (1.0, 0.0, 0.0)
    limits: tuple[float, float] | None = None


@dataclass(frozen=True)
class CraneDescription:
    """A robot description: links and joints, the joints in tree order (parents first)."""

    name: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]

    @property
    def root(self) -> str:
        """The link that is no joint's child."""
        children = {j.child for j in self.joints}
        return next(link.name for link in self.links if link.name not in children)

    def link(self, name: str) -> Link:
        """The link of that (prefixed) name."""
        return next(link for link in self.links if link.name == name)

    def to_urdf(self) -> str:
        """The URDF XML text."""
        robot = ET.Element('robot', name=self.name)
        robot.append(ET.Comment(" generated by crane_sim from the run's parameters; "
                                'joint effort and velocity limits are not modelled (0) '))
        for link in self.links:
            element = ET.SubElement(robot, 'link', name=link.name)
            for i, vis in enumerate(link.visuals):
                visual = ET.SubElement(element, 'visual')
                ET.SubElement(visual, 'origin', xyz=_text(vis.xyz), rpy=_text(vis.rpy))
                geometry = ET.SubElement(visual, 'geometry')
                if vis.shape == 'box':
                    ET.SubElement(geometry, 'box', size=_text(vis.size))
                else:
                    ET.SubElement(geometry, 'cylinder', radius=repr(vis.size[0]),
                                  length=repr(vis.size[1]))
                material = ET.SubElement(visual, 'material', name=f'{link.name}_{i}')
                ET.SubElement(material, 'color', rgba=_text(vis.rgba))
        for joint in self.joints:
            element = ET.SubElement(robot, 'joint', name=joint.name, type=joint.kind)
            ET.SubElement(element, 'parent', link=joint.parent)
            ET.SubElement(element, 'child', link=joint.child)
            ET.SubElement(element, 'origin', xyz=_text(joint.xyz), rpy=_text(joint.rpy))
            if joint.kind != 'fixed':
                ET.SubElement(element, 'axis', xyz=_text(joint.axis))
            if joint.limits is not None:
                ET.SubElement(element, 'limit', lower=repr(joint.limits[0]),
                              upper=repr(joint.limits[1]), effort='0', velocity='0')
        ET.indent(robot)
        return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding='unicode') + '\n'

    @classmethod
    def from_urdf(cls, text: str) -> CraneDescription:
        """Read a URDF of boxes and cylinders (as to_urdf writes it).

        Raises:
            DescriptionError: not XML, no <robot>, a joint without parent or child, or a
                number that does not parse.
        """
        try:
            robot = ET.fromstring(text)
        except ET.ParseError as err:
            raise DescriptionError(f'robot description is not XML: {err}') from err
        if robot.tag != 'robot':
            raise DescriptionError(f'robot description has root <{robot.tag}>, not <robot>')
        try:
            links = tuple(Link(el.attrib['name'], tuple(_read_visuals(el)))
                          for el in robot.findall('link'))
            joints = tuple(_read_joint(el) for el in robot.findall('joint'))
        except (KeyError, ValueError, AttributeError, IndexError) as err:
            raise DescriptionError(f'robot description: unreadable link or joint ({err!r})'
                                   ) from err
        if not joints:
            raise DescriptionError('robot description has no joints')
        return cls(robot.attrib.get('name', ''), links, _tree_order(joints))


def _text(values: tuple[float, ...]) -> str:
    return ' '.join(repr(float(v)) for v in values)


def _numbers(text: str | None, n: int, default: tuple[float, ...]) -> tuple[float, ...]:
    if text is None:
        return default
    values = tuple(float(v) for v in text.split())
    if len(values) != n:
        raise ValueError(f'{text!r}: expected {n} numbers')
    return values


def _vec3(values: tuple[float, ...]) -> Vec3:
    return values[0], values[1], values[2]


def _read_visuals(link: ET.Element) -> list[Visual]:
    out = []
    for visual in link.findall('visual'):
        origin = visual.find('origin')
        attrs = origin.attrib if origin is not None else {}
        xyz = _vec3(_numbers(attrs.get('xyz'), 3, (0.0, 0.0, 0.0)))
        rpy = _vec3(_numbers(attrs.get('rpy'), 3, (0.0, 0.0, 0.0)))
        color = visual.find('material/color')
        rgba = _numbers(color.attrib.get('rgba') if color is not None else None, 4,
                        (0.6, 0.6, 0.6, 1.0))
        rgba4 = (rgba[0], rgba[1], rgba[2], rgba[3])
        box = visual.find('geometry/box')
        cylinder = visual.find('geometry/cylinder')
        if box is not None:
            out.append(Visual('box', _numbers(box.attrib['size'], 3, ()), xyz, rpy, rgba4))
        elif cylinder is not None:
            size = (float(cylinder.attrib['radius']), float(cylinder.attrib['length']))
            out.append(Visual('cylinder', size, xyz, rpy, rgba4))
    return out


def _read_joint(el: ET.Element) -> Joint:
    origin = el.find('origin')
    attrs = origin.attrib if origin is not None else {}
    axis = el.find('axis')
    limit = el.find('limit')
    limits = None
    if limit is not None and el.attrib['type'] in ('revolute', 'prismatic'):
        limits = (float(limit.attrib.get('lower', 0.0)), float(limit.attrib.get('upper', 0.0)))
    return Joint(
        name=el.attrib['name'], kind=el.attrib['type'],
        parent=el.find('parent').attrib['link'],  # type: ignore[union-attr]
        child=el.find('child').attrib['link'],  # type: ignore[union-attr]
        xyz=_vec3(_numbers(attrs.get('xyz'), 3, (0.0, 0.0, 0.0))),
        rpy=_vec3(_numbers(attrs.get('rpy'), 3, (0.0, 0.0, 0.0))),
        axis=_vec3(_numbers(axis.attrib.get('xyz') if axis is not None else None, 3,
                            (1.0, 0.0, 0.0))),
        limits=limits)


def _tree_order(joints: tuple[Joint, ...]) -> tuple[Joint, ...]:
    """Joints in an order that reaches each parent link before its children (the written
    order, where it does)."""
    children = {j.child for j in joints}
    reached = {j.parent for j in joints} - children
    ordered: list[Joint] = []
    pending = list(joints)
    while pending:
        ready = next((j for j in pending if j.parent in reached), None)
        if ready is None:
            raise DescriptionError('robot description: joints do not form a tree')
        ordered.append(ready)
        reached.add(ready.child)
        pending.remove(ready)
    return tuple(ordered)


def crane_description(params: DynamicsParams, frame_prefix: str = '') -> CraneDescription:
    """The crane of params as a robot description (links named with frame_prefix).

    Args:
        params: the crane's geometry (heel pivot, cylinder pins), actuator limits and
            outrigger pads (stability.pad_x_m, pad_y_m).
        frame_prefix: the node option frame_prefix (NodeOptions).
    Returns:
        The description; its to_urdf() is what crane_dynamics publishes on robot_description.
    """
    crane = params.crane
    p = frame_prefix
    hx, hy, hz = crane.heel_pivot_m
    a, beta, d = (crane.cylinder_base_distance_m, crane.cylinder_base_angle_rad,
                  crane.cylinder_boom_distance_m)
    pin = (hx + a * math.cos(beta), hy, hz - a * math.sin(beta))
    s_low, s_high = params.q_low[1], params.q_high[1]
    l_low, l_high = params.q_low[2], params.q_high[2]
    alpha_low, alpha_high = crane.boom_angle(s_low), crane.boom_angle(s_high)
    tilts = [crane.cylinder_tilt(alpha_low + (alpha_high - alpha_low) * k / 100)
             for k in range(101)]

    def size(value: float) -> float:
        return max(float(value), MIN_SIZE_M)

    width = size(0.06 * l_high)                     # boom section
    reach = max(abs(hx), abs(pin[0]), 0.5)
    deck = size(0.5 * min(hz, pin[2]))              # top of the turntable
    pad_x, pad_y = params.stability.pad_x_m, params.stability.pad_y_m
    carrier = (size(max(3.0 * reach, 2.0 * pad_x + 2.0 * PAD_RADIUS_M)),
               size(min(1.5 * reach, pad_y)), size(2.0 * deck / 3.0))
    beam = (size(0.8 * PAD_RADIUS_M), size(2.0 * pad_y), size(carrier[2] / 2.0))
    jack = size(carrier[2] / 2.0 - PAD_THICKNESS_M)
    slab = size(deck - carrier[2])
    base_length = size(max(l_low, d))
    inner = size(min(l_low, l_high - l_low + 0.2 * l_low))
    barrel = size(0.75 * s_low)
    rod = size(min(s_low, s_high - barrel + 0.15 * s_low))
    column = size(hz - deck)

    links = (
        Link(p + WORLD),
        Link(p + BASE, (Visual('box', carrier, (0.0, 0.0, carrier[2] / 2), (0.0, 0.0, 0.0),
                               _DARK),) + tuple(
            Visual('box', beam, (sign * pad_x, 0.0, carrier[2] / 2), (0.0, 0.0, 0.0), _YELLOW)
            for sign in (1.0, -1.0))),
        *(Link(p + pad, (
            Visual('cylinder', (PAD_RADIUS_M, PAD_THICKNESS_M), (0.0, 0.0, PAD_THICKNESS_M / 2),
                   (0.0, 0.0, 0.0), _STEEL),
            Visual('cylinder', (0.3 * PAD_RADIUS_M, jack),
                   (0.0, 0.0, PAD_THICKNESS_M + jack / 2), (0.0, 0.0, 0.0), _CHROME)))
          for pad in PADS),
        Link(p + PLATFORM, (
            Visual('cylinder', (size(0.45 * carrier[1]), slab),
                   (0.0, 0.0, carrier[2] + slab / 2), (0.0, 0.0, 0.0), _YELLOW),
            Visual('box', (width, 1.5 * width, column), (hx, hy, deck + column / 2),
                   (0.0, 0.0, 0.0), _YELLOW),
            Visual('box', (size(abs(pin[0] - hx) + width), width, width),
                   ((hx + pin[0]) / 2, hy, pin[2]), (0.0, 0.0, 0.0), _YELLOW),
        )),
        Link(p + BOOM, (Visual('box', (base_length, width, width), (base_length / 2, 0.0, 0.0),
                               (0.0, 0.0, 0.0), _YELLOW),)),
        Link(p + TELESCOPE_LINK, (Visual('box', (inner, 0.7 * width, 0.7 * width),
                                         (-inner / 2, 0.0, 0.0), (0.0, 0.0, 0.0), _STEEL),)),
        Link(p + TIP, (Visual('cylinder', (0.6 * width, 0.5 * width), (0.0, 0.0, 0.0),
                              _ALONG_Y, _DARK),)),
        Link(p + BARREL, (Visual('cylinder', (0.35 * width, barrel), (barrel / 2, 0.0, 0.0),
                                 _ALONG_X, _DARK),)),
        Link(p + ROD, (Visual('cylinder', (0.18 * width, rod), (-rod / 2, 0.0, 0.0),
                              _ALONG_X, _CHROME),)),
    )
    up = (0.0, -1.0, 0.0)   # a positive angle about -y turns +x towards +z
    joints = (
        Joint('base_joint', 'fixed', p + WORLD, p + BASE, (0.0, 0.0, 0.0)),
        *(Joint(f'{pad}_joint', 'fixed', p + BASE, p + pad, (sx * pad_x, sy * pad_y, 0.0))
          for pad, (sx, sy) in zip(PADS, PAD_SIGNS)),
        Joint(SLEW, 'continuous', p + BASE, p + PLATFORM, (0.0, 0.0, 0.0),
              axis=(0.0, 0.0, 1.0)),
        Joint(BOOM_ANGLE, 'revolute', p + PLATFORM, p + BOOM, (hx, hy, hz), axis=up,
              limits=(alpha_low, alpha_high)),
        Joint(TELESCOPE, 'prismatic', p + BOOM, p + TELESCOPE_LINK, (0.0, 0.0, 0.0),
              limits=(l_low, l_high)),
        Joint('boom_tip_joint', 'fixed', p + TELESCOPE_LINK, p + TIP, (0.0, 0.0, 0.0)),
        Joint(CYLINDER_TILT, 'revolute', p + PLATFORM, p + BARREL, pin, axis=up,
              limits=(min(tilts), max(tilts))),
        Joint(CYLINDER, 'prismatic', p + BARREL, p + ROD, (0.0, 0.0, 0.0),
              limits=(s_low, s_high)),
    )
    return CraneDescription(ROBOT_NAME, links, joints)


def crane_urdf(params: DynamicsParams, frame_prefix: str = '') -> str:
    """The URDF text of the crane of params (what robot_description carries)."""
    return crane_description(params, frame_prefix).to_urdf()
