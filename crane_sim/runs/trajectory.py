"""A run read back from a bag of the contract's topics, as the same Trajectory an offline run
gives, so recorded and offline runs are exported and plotted alike.
"""
from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from crane_sim.bag.errors import BagError
from crane_sim.bag.metadata import dump_yaml, read_metadata, write_metadata
from crane_sim.bag.reader import BagReader
from crane_sim.contract import COMMAND_JOINTS, HOOK_BLOCK, STATE_TOPICS
from crane_sim.model import kernels as kn
from crane_sim.model.enums import Orientation, Suspension
from crane_sim.model.params import DynamicsParams
from crane_sim.model.profiles import SegmentTable
from crane_sim.model.registry import state_layout
from crane_sim.model.rotations import (
    bryant_state,
    from_ros_quaternion,
    matrix_to_bryant,
    quaternion_matrix,
)
from crane_sim.model.schema import DYNAMICS_NODE
from crane_sim.model.system import Trajectory, output_table, parameter_vector
from crane_sim.params_file import node_parameters
from crane_sim.timebase import NS, stamp_ns

PARAMETERS_KEY = 'crane_sim.parameters'
"""metadata.yaml custom_data key holding the crane_dynamics parameters as a params file."""
PARAMETERS_SHA256_KEY = 'crane_sim.parameters_sha256'
"""custom_data key beside PARAMETERS_KEY: the SHA-256 of its text (UTF-8), 64 lowercase hex
digits, so that stored parameters edited after the run are told from the run's own."""

_NEEDED = ('joint_states', 'load/odom', 'load/hook')


def parameters_yaml(given: dict[str, object]) -> str:
    """A params file holding crane_dynamics parameters (dotted names), for custom_data."""
    return dump_yaml({f'/**/{DYNAMICS_NODE}': {'ros__parameters': dict(given)}},
                     sort_keys=True)


def parameters_digest(text: str) -> str:
    """The PARAMETERS_SHA256_KEY value of a PARAMETERS_KEY text."""
    return hashlib.sha256(text.encode('utf-8')).hexdigest()


def parameters_custom_data(given: dict[str, object]) -> dict[str, str]:
    """The custom_data pairs of a run's crane_dynamics parameters: the params file and its
    digest. Every bag writer stores its parameters through this."""
    text = parameters_yaml(given)
    return {PARAMETERS_KEY: text, PARAMETERS_SHA256_KEY: parameters_digest(text)}


def stored_parameters(custom_data: Mapping[str, str], path: str | Path) -> str | None:
    """The PARAMETERS_KEY text of a bag's custom_data, checked against its digest (a bag
    written before the digest existed has none, and is read as it is).

    Returns:
        The params file text; None when the bag stores no parameters.
    Raises:
        BagError: the digest disagrees with the text (the stored parameters were edited after
            the run), or a digest without parameters.
    """
    text = custom_data.get(PARAMETERS_KEY)
    digest = custom_data.get(PARAMETERS_SHA256_KEY)
    if text is None:
        if digest is not None:
            raise BagError(f'{path}: custom_data holds {PARAMETERS_SHA256_KEY} but no '
                           f'{PARAMETERS_KEY}: the stored parameters were removed; give the '
                           'params files the run used (--params)')
        return None
    if digest is not None and digest.strip().lower() != parameters_digest(text):
        raise BagError(
            f'{path}: custom_data {PARAMETERS_KEY} disagrees with {PARAMETERS_SHA256_KEY} '
            f'(stored {digest.strip()[:12]}..., the parameters hash to '
            f'{parameters_digest(text)[:12]}...): the stored parameters were edited after the '
            "run and may not be the run's; give the params files the run used (--params)")
    return text


def store_parameters(bag: str | Path, given: dict[str, object],
                     extra: dict[str, str] | None = None) -> None:
    """Add the run's crane_dynamics parameters and their digest (and extra custom_data
    entries) to a closed bag's metadata.yaml custom_data (and to its last file's `rosbag2`
    record), so that export and plot need no params files."""
    from crane_sim.bag.repair import repair_bag
    folder = Path(bag)
    meta = read_metadata(folder)
    write_metadata(folder, dataclasses.replace(meta, custom_data={
        **meta.custom_data, **parameters_custom_data(given), **(extra or {})}))
    repair_bag(folder, only_last=True)


def crane_prefix(names: set[str], needed: tuple[str, ...],
                 namespace: str | None = None) -> str | None:
    """The topic prefix ('/' or '/NS/') of the first crane of a bag whose topics (names) hold
    every needed one; with namespace, only that crane's ('/NS'). None when there is none."""
    prefixes = sorted({n[:-len('joint_states')] for n in names if n.endswith('joint_states')})
    if namespace is not None:
        prefixes = [namespace.rstrip('/') + '/']
    return next((p for p in prefixes if all(p + t in names for t in needed)), None)


def _params_from(text: str, path: str | Path) -> DynamicsParams:
    return DynamicsParams.from_parameters(given_parameters(text, path))


def given_parameters(text: str, path: str | Path) -> dict[str, Any]:
    """The crane_dynamics parameters (dotted names) of a bag's custom_data PARAMETERS_KEY.

    Raises:
        BagError: the text is not a params file.
    """
    try:
        doc = yaml.safe_load(text)
        sections = {k: v['ros__parameters'] for k, v in doc.items()}
    except (yaml.YAMLError, AttributeError, TypeError, KeyError) as err:
        msg = (f'{path}: custom_data {PARAMETERS_KEY} is not a params file '
               f'({type(err).__name__}); give the params files the run used (--params)')
        raise BagError(msg) from err
    return node_parameters(sections, DYNAMICS_NODE)


def _check_joints(path: str | Path, topic: str, msg: object) -> None:
    """Refuse joint_states that lack the crane's joints (a bag of another robot)."""
    names = list(getattr(msg, 'name', []))
    missing = [n for n in COMMAND_JOINTS if n not in names]
    sizes = (len(getattr(msg, 'position', [])), len(getattr(msg, 'velocity', [])))
    if missing:
        shown = ', '.join(names[:6]) + (', ...' if len(names) > 6 else '')
        msg_ = (f"{path}: {topic} holds joints [{shown}], not the crane's "
                f'{", ".join(COMMAND_JOINTS)} (missing {", ".join(missing)}): not a crane_sim '
                "bag, or another robot's")
        raise BagError(msg_)
    if min(sizes) < len(names):
        msg_ = (f'{path}: {topic} has {len(names)} joint names but {sizes[0]} positions and '
                f'{sizes[1]} velocities')
        raise BagError(msg_)


def trajectory_from_bag(path: str | Path, params: DynamicsParams | None = None,
                        namespace: str | None = None) -> tuple[Trajectory, DynamicsParams]:
    """Rebuild the section 7 quantities from a bag's joint_states, load/odom and load/hook.

    The model state is taken from the messages at each header stamp present on all three
    topics; actuator accelerations are the differences of consecutive rates (exact for the
    piecewise-linear rates the node integrates); tension and stretch are evaluated from the
    state by the model itself.

    Args:
        path: bag folder or .mcap file.
        params: the crane and load; default the parameters stored in the bag's metadata.
        namespace: the crane's namespace; default the first with all needed topics.
    Raises:
        BagError: missing topics, no parameters, or an unreadable bag.
    """
    with BagReader(path) as reader:
        if params is None:
            text = stored_parameters(reader.metadata.custom_data, path)
            if text is None:
                raise BagError(f'{path}: the bag holds no {PARAMETERS_KEY}; give the params '
                               'files the run used (--params)')
            params = _params_from(text, path)
        names = {t.name for t in reader.topics}
        needed = _NEEDED + ((HOOK_BLOCK.name,) if params.suspension.kind is Suspension.FOUR_SLINGS
                            else ())
        prefix = crane_prefix(names, needed, namespace)
        if prefix is None:
            raise BagError(f'{path}: no namespace holds all of ' + ', '.join(needed))
        types = {t.name: t.msgtype for t in reader.topics}
        expected = {t.name: t.msgtype for t in STATE_TOPICS + (HOOK_BLOCK,)}
        for topic in needed:
            if types[prefix + topic] != expected[topic]:
                raise BagError(f'{path}: {prefix + topic} is {types[prefix + topic]}, not '
                               f'{expected[topic]}: not a crane_sim bag')
        data: dict[str, dict[int, object]] = {t: {} for t in needed}
        for msg in reader.messages(topics=[prefix + t for t in needed]):
            decoded = reader.deserialize(msg.cdr, msg.msgtype)
            if msg.topic.endswith('joint_states'):
                _check_joints(path, msg.topic, decoded)
            data[msg.topic[len(prefix):]][stamp_ns(decoded.header.stamp)] = decoded
    stamps = sorted(set.intersection(*(set(d) for d in data.values())))
    if len(stamps) < 2:
        raise BagError(f'{path}: fewer than two complete steps on {prefix}')
    return _rebuild(params, stamps, data), params


def _point(v: object) -> tuple[float, float, float]:
    return v.x, v.y, v.z  # type: ignore[attr-defined]


def _rebuild(params: DynamicsParams, stamps: list[int],
             data: dict[str, dict[int, object]]) -> Trajectory:
    n = len(stamps)
    t_ns = np.array(stamps, dtype=np.int64)
    q, v = np.zeros((n, 4)), np.zeros((n, 4))
    layout = state_layout(params)   # where each part of the state goes, by name
    ny = layout.size
    states = np.zeros((n, ny))
    r_h = params.load.hook_offset()
    for k, stamp in enumerate(stamps):
        joints = data['joint_states'][stamp]
        index = {name: i for i, name in enumerate(joints.name)}  # type: ignore[attr-defined]
        for i, name in enumerate(COMMAND_JOINTS):
            q[k, i] = joints.position[index[name]]  # type: ignore[attr-defined]
            v[k, i] = joints.velocity[index[name]]  # type: ignore[attr-defined]
        odom = data['load/odom'][stamp]
        pose, twist = odom.pose.pose, odom.twist.twist  # type: ignore[attr-defined]
        quat = np.array(from_ros_quaternion(pose.orientation))
        rot = quaternion_matrix(quat)
        com = np.array([pose.position.x, pose.position.y, pose.position.z])
        v_com = rot @ np.array([twist.linear.x, twist.linear.y, twist.linear.z])
        w = np.array([twist.angular.x, twist.angular.y, twist.angular.z])
        hook_msg = data['load/hook'][stamp].point  # type: ignore[attr-defined]
        hook = np.array([hook_msg.x, hook_msg.y, hook_msg.z])
        y = states[k]
        if 'com' in layout:   # the full rigid body integrates its centre of mass
            y[layout.slice('com')], y[layout.slice('com_vel')] = com, v_com
        else:
            y[layout.slice('hook')] = hook
            y[layout.slice('hook_vel')] = v_com + rot @ np.cross(w, r_h)
        if 'block' in layout:
            block = data[HOOK_BLOCK.name][stamp]
            y[layout.slice('block')] = _point(
                block.pose.pose.position)  # type: ignore[attr-defined]
            y[layout.slice('block_vel')] = _point(
                block.twist.twist.linear)  # type: ignore[attr-defined]
        if 'quat' in layout:
            y[layout.slice('quat')], y[layout.slice('omega')] = quat, w
        elif 'bryant' in layout:
            at = layout.offset('bryant')
            y[at:at + 6] = bryant_state(matrix_to_bryant(rot), w)
    dt = np.diff(t_ns) / NS
    accel = np.zeros((n, 4))
    accel[:-1] = np.diff(v, axis=0) / dt[:, None]
    accel[-1] = accel[-2]
    bounds = np.append(t_ns, t_ns[-1] + (t_ns[-1] - t_ns[-2]))
    segs = SegmentTable(bounds, bounds / NS, q, v, accel)
    p = parameter_vector(params)
    auxes = np.zeros((n, kn.N_AUX))
    dy = np.zeros(ny)
    for k in range(n):
        kn.rhs(t_ns[k] / NS, states[k], segs.t[k], q[k], v[k], accel[k], p, dy, auxes[k])
    table = output_table(t_ns, states, auxes, segs, p,
                         unwrap=params.load.orientation is Orientation.QUATERNION)
    return Trajectory(t_ns, table)


def write_csv(trajectory: Trajectory, path: str | Path) -> Path:
    """The section 7 quantities as CSV: t_s then kernels.OUTPUT_COLUMNS, SI units, radians."""
    header = ','.join(('t_s',) + kn.OUTPUT_COLUMNS)
    data = np.column_stack([trajectory.t, trajectory.table])
    np.savetxt(path, data, delimiter=',', header=header, comments='', fmt='%.12g')
    return Path(path)
