"""The ROS contract's messages, described once as plain nested mappings.

Each function here turns the model's output row (kernels.OUTPUT_COLUMNS) into the fields of one
contract message: ``{'header': {'stamp': {...}, 'frame_id': 'world'}, 'pose': {...}}``. The
mappings are serialized twice: by rosbags for offline bags (crane_sim.runs.offline) and by
rclpy in the nodes (crane_sim.nodes.conversions). Nothing here imports rclpy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from crane_sim.control.measurement import sway_rates
from crane_sim.description.kinematics import (
    ForwardKinematics,
    crane_joint_positions,
)
from crane_sim.description.urdf import PADS, crane_description
from crane_sim.model import kernels as kn
from crane_sim.model.enums import Suspension
from crane_sim.model.outriggers import EDGES, PAD_SIGNS
from crane_sim.model.params import DynamicsParams
from crane_sim.model.rotations import quaternion_matrix, to_ros_quaternion
from crane_sim.timebase import ns_stamp

Vec = npt.NDArray[np.float64]
Fields = dict[str, Any]

JOINT_NAMES = ('slew', 'luff_cylinder', 'boom_angle', 'telescope', 'winch',
               'luff_cylinder_tilt')
"""joint_states names: phi, s, alpha, L, the rope length l, and the luffing cylinder's angle
above the horizontal (which follows from alpha). Every joint of the robot description is here;
winch is the rope, which no rigid link follows (robot_state_publisher skips names it lacks)."""

COMMAND_JOINTS = ('slew', 'luff_cylinder', 'telescope', 'winch')
"""Names crane/command may hold, in the order of q."""


@dataclass(frozen=True)
class Topic:
    """A topic of the contract: name relative to the node's namespace, and ROS type."""

    name: str
    msgtype: str


STATE_TOPICS = (
    Topic('joint_states', 'sensor_msgs/msg/JointState'),
    Topic('load/pose', 'geometry_msgs/msg/PoseStamped'),
    Topic('load/odom', 'nav_msgs/msg/Odometry'),
    Topic('load/hook', 'geometry_msgs/msg/PointStamped'),
    Topic('load/bryant_angles', 'geometry_msgs/msg/Vector3Stamped'),
    Topic('load/sway', 'geometry_msgs/msg/Vector3Stamped'),
    Topic('load/sway_rate', 'geometry_msgs/msg/Vector3Stamped'),
    Topic('rope/wrench', 'geometry_msgs/msg/WrenchStamped'),
    Topic('boom/tip', 'geometry_msgs/msg/PointStamped'),
    Topic('markers', 'visualization_msgs/msg/MarkerArray'),
)
"""Published every step, stamped with simulation time. load/sway_rate: the rates of the three
components of load/sway (crane_sim.control.measurement.sway_rates), rad/s."""
SLING_TOPICS = tuple(Topic(f'load/sling_{i}/wrench', 'geometry_msgs/msg/WrenchStamped')
                     for i in range(1, 5))
"""load.suspension = four_slings: sling i's force on the load at its corner (world, N), as
rope/wrench gives the rope's; corners in the order (+,+), (-,+), (-,-), (+,-) of body x, y."""
HOOK_BLOCK = Topic('load/hook_block', 'nav_msgs/msg/Odometry')
"""load.suspension = four_slings: the hook block's position and velocity (world; its pose is
also on load/hook)."""
DRAG = Topic('load/drag', 'geometry_msgs/msg/WrenchStamped')
"""wind.drag: the air drag on the load at its centre of mass (world, N)."""
OUTRIGGER_TOPICS = tuple(Topic(f'crane/outrigger_{i}/wrench', 'geometry_msgs/msg/WrenchStamped')
                         for i in range(1, 5))
"""stability.outputs: the ground's force on outrigger pad i (N), in the pad's frame
outrigger_pad_i (a URDF link, axes parallel to world's): force z = R_i, the pad's support
force; x, y and the torque zero (the friction the pads hold is one total, the output columns
pad_friction_x, _y, not shared among the pads). Pads 1 (+, +), 2 (-, +),
3 (-, -), 4 (+, -) in world x, y."""
CENTER_OF_PRESSURE = Topic('crane/center_of_pressure', 'geometry_msgs/msg/PointStamped')
"""stability.outputs: where the pads' resultant acts on the ground (world, m; z = 0)."""
LOAD_MOMENT = Topic('crane/load_moment', 'sensor_msgs/msg/JointState')
"""stability.outputs: the load moment indicator, as a JointState whose names are
LOAD_MOMENT_NAMES and whose positions their values (velocity and effort empty): one stamped
message that Foxglove and PlotJuggler plot field by field (docs/interface.md)."""
LOAD_MOMENT_NAMES = ('utilisation', 'tipping_margin_m', 'tipping_load_n', 'critical_edge',
                     'limiter_active')
"""crane/load_moment's names: u (1), the tipping margin d (m, positive inside), the static
tipping load P_tip (N; infinity where a vertical tip load cannot tip the crane), the critical
edge (1: pads 1-2, 2: 2-3, 3: 3-4, 4: 4-1) and the limiter (1 while active, else 0)."""
LOAD_MOMENT_COLUMNS = ('utilisation', 'tipping_margin', 'tipping_load', 'critical_edge',
                       'limiter_active')
"""The output columns of LOAD_MOMENT_NAMES, in the same order."""
STABILITY_TOPICS = OUTRIGGER_TOPICS + (CENTER_OF_PRESSURE, LOAD_MOMENT)
"""stability.outputs: the crane on its outriggers (docs/model.md section 11)."""
MODEL_TOPICS = SLING_TOPICS + (HOOK_BLOCK, DRAG) + STABILITY_TOPICS
"""Published every step by the models that have them (model_topics)."""
DRAG_ARROW_M_PER_N = 0.05
"""Length of the drag marker's arrow per newton of drag, m/N."""
PAD_ARROW_M_PER_N = 3e-4
"""Length of a pad force's marker line per newton, m/N (0.3 m per kN: the paper's crane
stands on about 1.5 to 3 kN a pad)."""
COP_MARKER_M = 0.12
"""Diameter of the centre of pressure's marker, m."""
CLOCK = Topic('clock', 'rosgraph_msgs/msg/Clock')
DIAGNOSTICS = Topic('diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
TF = Topic('/tf', 'tf2_msgs/msg/TFMessage')
"""The moving joints' transforms (and world to load), every step."""
TF_STATIC = Topic('/tf_static', 'tf2_msgs/msg/TFMessage')
"""Every fixed joint of the URDF, once, transient local, reliable, depth 1 (as
robot_state_publisher and tf2's static broadcaster offer it)."""
COMMAND = Topic('crane/command', 'sensor_msgs/msg/JointState')
ROBOT_DESCRIPTION = Topic('robot_description', 'std_msgs/msg/String')
"""The URDF (crane_sim.description), published once, transient local, reliable, depth 1."""
WIND = Topic('wind', 'geometry_msgs/msg/Vector3Stamped')
"""Live wind velocity (world, m/s), subscribed: overrides the configured wind while fresh."""

DIAGNOSTIC_OK, DIAGNOSTIC_WARN, DIAGNOSTIC_ERROR = 0, 1, 2

LOAD_MOMENT_STATUS = 'load_moment_indicator'
"""Name of the load moment indicator's status in diagnostics (stability.outputs), beside the
crane's own status 'crane_dynamics' (which stays the first)."""
LOAD_MOMENT_WARN = 0.9
"""The indicator warns (WARN) from this utilisation on: 90 % of the rated load."""
EDGE_NAMES = dict(enumerate(EDGES, start=1))
"""The critical_edge column's numbers (1..4) as their two pads ('1-2', ...)."""

_C = kn.COLUMN
_OUT = kn.OUTPUTS


def model_topics(params: DynamicsParams) -> tuple[Topic, ...]:
    """The MODEL_TOPICS this parameter set publishes."""
    extra: tuple[Topic, ...] = ()
    if params.suspension.kind is Suspension.FOUR_SLINGS:
        extra += SLING_TOPICS + (HOOK_BLOCK,)
    if params.wind.drag:
        extra += (DRAG,)
    if params.stability.outputs:
        extra += STABILITY_TOPICS
    return extra


def stamp(t_ns: int) -> Fields:
    """builtin_interfaces/Time of integer nanoseconds."""
    return dict(ns_stamp(t_ns))


def _xyz(row: Vec, field: str) -> Fields:
    """geometry_msgs/Vector3 (or Point) of a 3-wide field of kernels.OUTPUTS."""
    return dict(zip('xyz', map(float, row[_OUT.slice(field)])))


def _quat(row: Vec) -> Fields:
    return to_ros_quaternion(row[_OUT.slice('quat')])


_NO_TORQUE = np.zeros(3)


def _wrench(header: Fields, force: Vec, torque: Vec = _NO_TORQUE) -> Fields:
    """geometry_msgs/WrenchStamped of a force (N) and a torque (N m, none by default)."""
    return {'header': header, 'wrench': {
        'force': {'x': float(force[0]), 'y': float(force[1]), 'z': float(force[2])},
        'torque': {'x': float(torque[0]), 'y': float(torque[1]), 'z': float(torque[2])}}}


def _rotation(row: Vec) -> Vec:
    return quaternion_matrix(row[_OUT.slice('quat')])


_PAD_TOPIC_NAMES = tuple(t.name for t in OUTRIGGER_TOPICS)
_PAD_FORCES = _OUT.slice('pad_force')
_COP = _OUT.slice('cop')
_LOAD_MOMENT_AT = np.array([_C[c] for c in LOAD_MOMENT_COLUMNS])
_ZERO_VECTOR: Fields = {'x': 0.0, 'y': 0.0, 'z': 0.0}
"""A zero Vector3's fields, shared by the pads' wrenches (read, never written)."""

_NO_CORNERS = np.empty((0, 3))
"""The sling corners of a load without slings."""


class ContractMessages:
    """Builds the contract's messages of one crane from output rows.

    Args:
        params: the crane and load (for the markers' geometry).
        frame_prefix: the prefix of every frame name (the node option frame_prefix).
    """

    def __init__(self, params: DynamicsParams, frame_prefix: str = '') -> None:
        prefix = frame_prefix
        self.world = prefix + 'world'
        self.load_frame = prefix + 'load'
        self.tip_frame = prefix + 'boom_tip'
        self._params = params
        self._size = params.load.size_m
        self.description = crane_description(params, prefix)
        self._kinematics = ForwardKinematics(self.description)
        self.topics = STATE_TOPICS + model_topics(params)
        """The state topics of this parameter set, STATE_TOPICS first."""
        self._slung = params.suspension.kind is Suspension.FOUR_SLINGS
        self._corners = params.suspension.corners(params.load.size_m)
        self._stability = params.stability.outputs
        self.pad_frames = tuple(prefix + pad for pad in PADS)
        """The frames of the pads' wrenches (outrigger_pad_1 .. 4, prefixed)."""

    def header(self, t_ns: int) -> Fields:
        """std_msgs/Header in the world frame."""
        return {'stamp': stamp(t_ns), 'frame_id': self.world}

    def state(self, t_ns: int, row: Vec) -> dict[str, Fields]:
        """The messages of self.topics of one output row, by topic name."""
        header = self.header(t_ns)
        pose = {'position': _xyz(row, 'com'), 'orientation': _quat(row)}
        rot = _rotation(row)
        corners = self._corner_points(row, rot) if self._slung else _NO_CORNERS
        v_body = rot.T @ row[_OUT.slice('com_vel')]
        tension = float(row[_C['tension']])
        rope = row[_OUT.slice('hook')] - row[_OUT.slice('tip')]
        force = -tension * rope / max(float(np.linalg.norm(rope)), 1e-12)
        phi, s, length, winch = map(float, row[_OUT.slice('q')])
        phi_rate, s_rate, length_rate, winch_rate = map(float, row[_OUT.slice('q_rate')])
        alpha, alpha_rate = float(row[_C['boom_angle']]), float(row[_C['boom_angle_rate']])
        tilt = self._joint_positions(row)[JOINT_NAMES[5]]
        tilt_rate = self._params.crane.cylinder_tilt_rate(alpha, alpha_rate)
        messages: dict[str, Fields] = {
            'joint_states': {
                'header': header, 'name': list(JOINT_NAMES),
                'position': [phi, s, alpha, length, winch, tilt],
                'velocity': [phi_rate, s_rate, alpha_rate, length_rate, winch_rate, tilt_rate],
                'effort': [],
            },
            'load/pose': {'header': header, 'pose': pose},
            'load/odom': {
                'header': header, 'child_frame_id': self.load_frame,
                'pose': {'pose': pose},
                # nav_msgs/Odometry: the twist is in the child frame (the load's body frame).
                'twist': {'twist': {
                    'linear': {'x': float(v_body[0]), 'y': float(v_body[1]),
                               'z': float(v_body[2])},
                    'angular': _xyz(row, 'omega')}},
            },
            'load/hook': {'header': header, 'point': _xyz(row, 'hook')},
            'load/bryant_angles': {'header': header, 'vector': _xyz(row, 'bryant')},
            'load/sway': {'header': header, 'vector': _xyz(row, 'sway')},
            'rope/wrench': _wrench(header, force, row[_OUT.slice('rope_torque')]),
            'boom/tip': {'header': header, 'point': _xyz(row, 'tip')},
            'markers': {'markers': self._markers(header, row, pose, corners)},
            'load/sway_rate': {'header': header, 'vector': dict(zip('xyz', map(
                float, sway_rates(row))))},
        }
        if self._slung:
            for topic, sling in zip(SLING_TOPICS, self._sling_forces(row, corners)):
                messages[topic.name] = _wrench(header, sling)
            messages[HOOK_BLOCK.name] = {
                'header': header, 'child_frame_id': self.load_frame + '/hook_block',
                'pose': {'pose': {'position': _xyz(row, 'block'), 'orientation': {
                    'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0}}},
                'twist': {'twist': {'linear': _xyz(row, 'block_vel'),
                                    'angular': {'x': 0.0, 'y': 0.0, 'z': 0.0}}}}
        if self._params.wind.drag:
            messages[DRAG.name] = _wrench(header, row[_OUT.slice('drag')])
        if self._stability:
            self._stability_messages(header, row, messages)
        return messages

    def _stability_messages(self, header: Fields, row: Vec,
                            messages: dict[str, Fields]) -> None:
        """STABILITY_TOPICS' messages of one output row into messages."""
        stamp_fields = header['stamp']
        for name, frame, force in zip(_PAD_TOPIC_NAMES, self.pad_frames,
                                      row[_PAD_FORCES].tolist()):
            messages[name] = {'header': {'stamp': stamp_fields, 'frame_id': frame},
                              'wrench': {'force': {'x': 0.0, 'y': 0.0, 'z': force},
                                         'torque': _ZERO_VECTOR}}
        cop_x, cop_y = row[_COP].tolist()
        messages[CENTER_OF_PRESSURE.name] = {'header': header, 'point': {
            'x': cop_x, 'y': cop_y, 'z': 0.0}}
        messages[LOAD_MOMENT.name] = {
            'header': header, 'name': list(LOAD_MOMENT_NAMES),
            'position': row[_LOAD_MOMENT_AT].tolist(), 'velocity': [], 'effort': []}

    def _corner_points(self, row: Vec, rot: Vec) -> Vec:
        """The four top corners (4, 3) in the world frame, m (rot: the load's attitude)."""
        return row[_OUT.slice('com')] + self._corners @ rot.T

    def _sling_forces(self, row: Vec, corners: Vec) -> list[Vec]:
        """Each sling's force on the load (world, N): -T_i along the block -> corner line."""
        block = row[_OUT.slice('block')]
        out = []
        for corner, tension in zip(corners, row[_OUT.slice('sling_tension')]):
            d = corner - block
            out.append(-float(tension) * d / max(float(np.linalg.norm(d)), 1e-12))
        return out

    def _markers(self, header: Fields, row: Vec, pose: Fields, corners: Vec) -> list[Fields]:
        crane = self._params.crane
        phi, alpha = float(row[_C['slew']]), float(row[_C['boom_angle']])
        c, s = math.cos(phi), math.sin(phi)

        def world(v: tuple[float, float, float]) -> Fields:
            return {'x': c * v[0] - s * v[1], 'y': s * v[0] + c * v[1], 'z': v[2]}

        hx, hy, hz = crane.heel_pivot_m
        a, d, beta = (crane.cylinder_base_distance_m, crane.cylinder_boom_distance_m,
                      crane.cylinder_base_angle_rad)
        pin_low = (hx + a * math.cos(beta), hy, hz - a * math.sin(beta))
        pin_high = (hx + d * math.cos(alpha), hy, hz + d * math.sin(alpha))
        identity = {'position': {'x': 0.0, 'y': 0.0, 'z': 0.0},
                    'orientation': {'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0}}

        def marker(ident: int, kind: int, points: list[Fields], width: float,
                   rgba: tuple[float, float, float, float]) -> Fields:
            return {'header': header, 'ns': 'crane', 'id': ident, 'type': kind, 'action': 0,
                    'pose': identity, 'scale': {'x': width, 'y': width, 'z': width},
                    'color': dict(zip('rgba', rgba)), 'points': points}

        line_strip, line_list, cube = 4, 5, 1
        tip, hook = _xyz(row, 'tip'), _xyz(row, 'hook')
        box = marker(3, cube, [], 0.0, (0.2, 0.4, 0.8, 0.9))
        box['ns'] = 'load'
        box['pose'] = pose
        box['scale'] = dict(zip('xyz', (float(e) for e in self._size)))
        markers = [
            marker(0, line_strip, [world((hx, hy, hz)), tip], 0.06, (0.9, 0.6, 0.1, 1.0)),
            marker(1, line_list, [world(pin_low), world(pin_high)], 0.04, (0.5, 0.5, 0.5, 1.0)),
            marker(2, line_strip, [tip, hook], 0.01, (0.1, 0.1, 0.1, 1.0)),
            box,
        ]
        sphere, arrow = 2, 0
        if self._slung:
            block = marker(4, sphere, [], self._params.wind.block_diameter_m,
                           (0.8, 0.7, 0.1, 1.0))
            block['ns'] = 'load'
            block['pose'] = {'position': hook, 'orientation': identity['orientation']}
            ends = []
            for corner in corners:
                ends += [hook, {'x': float(corner[0]), 'y': float(corner[1]),
                                'z': float(corner[2])}]
            slings = marker(5, line_list, ends, 0.006, (0.1, 0.1, 0.1, 1.0))
            slings['ns'] = 'load'
            markers += [block, slings]
        if self._params.wind.drag:
            end = row[_OUT.slice('com')] + DRAG_ARROW_M_PER_N * row[_OUT.slice('drag')]
            drag = marker(6, arrow, [_xyz(row, 'com'), dict(zip('xyz', map(float, end)))],
                          0.02, (0.9, 0.1, 0.1, 1.0))
            drag['ns'] = 'load'
            drag['scale'] = {'x': 0.02, 'y': 0.04, 'z': 0.05}
            markers.append(drag)
        if self._stability:
            markers += self._stability_markers(header, row, marker)
        return markers

    def _stability_markers(self, header: Fields, row: Vec, marker: Any) -> list[Fields]:
        """ns 'outriggers': id 7 a line up from each pad, PAD_ARROW_M_PER_N long per newton
        of its support force (one line list: what RViz's Wrench displays draw, for viewers
        without them), id 8 the centre of pressure, a sphere on the ground (red once the
        crane tips)."""
        stab = self._params.stability
        ends = []
        for (sx, sy), force in zip(PAD_SIGNS, row[_OUT.slice('pad_force')]):
            x, y = sx * stab.pad_x_m, sy * stab.pad_y_m
            ends += [{'x': x, 'y': y, 'z': 0.0},
                     {'x': x, 'y': y, 'z': PAD_ARROW_M_PER_N * float(force)}]
        lines = marker(7, 5, ends, 0.05, (0.1, 0.7, 0.2, 1.0))
        lines['ns'] = 'outriggers'
        cop = row[_OUT.slice('cop')]
        inside = float(row[_C['tipping_margin']]) >= 0.0
        sphere = marker(8, 2, [], COP_MARKER_M,
                        (0.1, 0.7, 0.2, 1.0) if inside else (0.9, 0.1, 0.1, 1.0))
        sphere['ns'] = 'outriggers'
        sphere['pose'] = {'position': {'x': float(cop[0]), 'y': float(cop[1]), 'z': 0.0},
                          'orientation': {'x': 0.0, 'y': 0.0, 'z': 0.0, 'w': 1.0}}
        return [lines, sphere]

    def clock(self, t_ns: int) -> Fields:
        """rosgraph_msgs/Clock."""
        return {'clock': stamp(t_ns)}

    def _joint_positions(self, row: Vec) -> dict[str, float]:
        phi, s, length, _ = map(float, row[_OUT.slice('q')])
        return crane_joint_positions(self._params.crane, phi, s, float(row[_C['boom_angle']]),
                                     length)

    def robot_description(self) -> Fields:
        """std_msgs/String: the crane's URDF."""
        return {'data': self.description.to_urdf()}

    def _joint_transforms(self, t_ns: int, row: Vec | None, fixed: bool) -> list[Fields]:
        """geometry_msgs/TransformStamped of the URDF's fixed joints (fixed) or its moving
        ones, parent to child, stamped t_ns."""
        stamp_fields = stamp(t_ns)
        kinds = {j.child: j.kind for j in self.description.joints}
        positions = {} if row is None else self._joint_positions(row)
        return [{'header': {'stamp': stamp_fields, 'frame_id': tf.parent},
                 'child_frame_id': tf.child,
                 'transform': {'translation': dict(zip('xyz', tf.translation)),
                               'rotation': to_ros_quaternion(tf.rotation)}}
                for tf in self._kinematics.joint_transforms(positions)
                if (kinds[tf.child] == 'fixed') == fixed]

    def static_transforms(self, t_ns: int) -> Fields:
        """tf2_msgs/TFMessage for /tf_static: every fixed joint of the robot description (read
        from the URDF's joints, whatever links it has), parent to child, stamped t_ns."""
        return {'transforms': self._joint_transforms(t_ns, None, fixed=True)}

    def transforms(self, t_ns: int, row: Vec) -> Fields:
        """tf2_msgs/TFMessage for /tf: every moving joint of the robot description, parent to
        child, as robot_state_publisher gives them from joint_states (the fixed ones go to
        /tf_static: static_transforms), and world to load (centre of mass)."""
        out = self._joint_transforms(t_ns, row, fixed=False)
        out.append({'header': self.header(t_ns), 'child_frame_id': self.load_frame,
                    'transform': {'translation': _xyz(row, 'com'), 'rotation': _quat(row)}})
        return {'transforms': out}

    def diagnostics(self, t_ns: int, level: int, message: str,
                    values: dict[str, float | str], more: tuple[Fields, ...] = ()) -> Fields:
        """diagnostic_msgs/DiagnosticArray with one status, 'crane_dynamics' (then those of
        more: load_moment_status's)."""
        return {'header': self.header(t_ns), 'status': [{
            'level': level, 'name': 'crane_dynamics', 'message': message,
            'hardware_id': 'crane_sim',
            'values': [{'key': k, 'value': v if isinstance(v, str) else f'{v:.9g}'}
                       for k, v in values.items()],
        }, *more]}

    def load_moment_status(self, row: Vec, limited: str = 'none',
                           tipped: str = '') -> Fields:
        """The load moment indicator's DiagnosticStatus (LOAD_MOMENT_STATUS) at one output
        row: OK below LOAD_MOMENT_WARN of the rated load, WARN from it (or while the limiter
        is active), ERROR while the limiter cuts a motion and once the crane has tipped.

        Args:
            row: the output row (its stability columns).
            limited: what the limiter cut, one line ('none': nothing).
            tipped: the tipping line (TippingError's message), '' while the crane stands.
        """
        u, d, p_tip = (float(row[_C[c]]) for c in ('utilisation', 'tipping_margin',
                                                     'tipping_load'))
        edge = EDGE_NAMES.get(int(round(float(row[_C['critical_edge']]))), 'none')
        active = float(row[_C['limiter_active']]) > 0.5
        said = f'u = {u:.3f} of the rated load, tipping margin {d:.3f} m (edge {edge})'
        if tipped:
            level, message = DIAGNOSTIC_ERROR, tipped
        elif active and limited != 'none':
            level, message = DIAGNOSTIC_ERROR, f'limiter cut {limited}: {said}'
        elif active:
            level, message = DIAGNOSTIC_WARN, f'limiter active: {said}'
        elif u >= LOAD_MOMENT_WARN:
            level, message = DIAGNOSTIC_WARN, f'{said}: {LOAD_MOMENT_WARN:.0%} of the rated ' \
                'load or more'
        else:
            level, message = DIAGNOSTIC_OK, said
        return _status(level, LOAD_MOMENT_STATUS, message, {
            'utilisation': u, 'tipping_margin_m': d, 'critical_edge': edge,
            'tipping_load_n': p_tip, 'limiter_active': str(active).lower(),
            'limiter_cut': limited, 'tipped': tipped or 'no'})


def _status(level: int, name: str, message: str, values: dict[str, float | str]) -> Fields:
    """diagnostic_msgs/DiagnosticStatus of crane_sim (numbers to 9 significant digits)."""
    return {'level': level, 'name': name, 'message': message, 'hardware_id': 'crane_sim',
            'values': [{'key': k, 'value': v if isinstance(v, str) else f'{v:.9g}'}
                       for k, v in values.items()]}


def command(t_ns: int, rates: Vec | list[float]) -> Fields:
    """crane/command: the actuator rates (4,) that hold at t_ns, rad/s or m/s."""
    return {'header': {'stamp': stamp(t_ns), 'frame_id': ''}, 'name': list(COMMAND_JOINTS),
            'position': [], 'velocity': [float(v) for v in rates], 'effort': []}


def parse_command(names: list[str], velocities: list[float]) -> Vec:
    """Actuator rates (4,) of a crane/command JointState, rad/s or m/s; unnamed stay zero.

    Raises:
        ValueError: an unknown or repeated joint name, a length mismatch, NaN or infinity;
            the message says which.
    """
    if len(names) != len(velocities):
        raise ValueError(f'command has {len(names)} names but {len(velocities)} velocities')
    rates = np.zeros(4)
    seen: set[str] = set()
    for name, value in zip(names, velocities):
        if name not in COMMAND_JOINTS:
            raise ValueError(f'command names unknown joint {name!r}; known: '
                             + ', '.join(COMMAND_JOINTS))
        if name in seen:
            raise ValueError(f'command names joint {name!r} twice')
        if not math.isfinite(value):
            raise ValueError(f'command velocity of {name!r} is {value!r}; allowed: finite')
        seen.add(name)
        rates[COMMAND_JOINTS.index(name)] = value
    return rates


def parse_wind(frame_id: str, vector: tuple[float, float, float], world: str) -> Vec:
    """The wind velocity (3,) m/s of a `wind` Vector3Stamped in the world frame.

    Raises:
        ValueError: a frame other than world (or empty), NaN or infinity.
    """
    if frame_id not in ('', world):
        raise ValueError(f'wind in frame {frame_id!r}; allowed: {world!r} (or empty)')
    if not all(math.isfinite(v) for v in vector):
        raise ValueError(f'wind velocity {list(vector)!r} m/s; allowed: finite')
    return np.array(vector, dtype=float)
