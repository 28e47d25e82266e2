"""Offline bags: a trajectory written as the contract's topics, serialized by rosbags.

The messages are the same mappings the dynamics node publishes (crane_sim.contract), in the
same types, under the default namespace, with the QoS the node offers (reliable, volatile,
keep last 10); no rclpy is involved.
"""
from __future__ import annotations

from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rosbags.interfaces import Nodetype

from crane_sim.bag.metadata import default_qos_profile
from crane_sim.bag.typestore import ensure_type, jazzy_typestore
from crane_sim.bag.writer import BagWriter
from crane_sim.contract import (
    CLOCK,
    DIAGNOSTIC_ERROR,
    DIAGNOSTIC_OK,
    DIAGNOSTICS,
    ROBOT_DESCRIPTION,
    TF,
    TF_STATIC,
    ContractMessages,
    Fields,
)
from crane_sim.model.outputs import COLUMN
from crane_sim.model.outriggers import tipping_error
from crane_sim.model.params import DynamicsParams, NodeOptions
from crane_sim.model.system import Trajectory

_DTYPES = {
    'bool': np.bool_, 'byte': np.uint8, 'char': np.uint8, 'int8': np.int8, 'uint8': np.uint8,
    'int16': np.int16, 'uint16': np.uint16, 'int32': np.int32, 'uint32': np.uint32,
    'int64': np.int64, 'uint64': np.uint64, 'float32': np.float32, 'float64': np.float64,
}


def _base_value(name: str, value: Any) -> Any:
    if name == 'string':
        return '' if value is None else str(value)
    if name == 'bool':
        return bool(value)
    if name in ('float32', 'float64'):
        return 0.0 if value is None else float(value)
    return 0 if value is None else int(value)


@cache
def _builder(msgtype: str) -> Callable[[Fields], Any]:
    """A function from a contract mapping to the rosbags message of msgtype; absent fields are
    zero, empty or default-built."""
    store = ensure_type(msgtype)
    cls = store.types[msgtype]
    _, fields = store.fielddefs[msgtype]
    converters: list[tuple[str, Callable[[Any], Any]]] = []
    for name, (node, detail) in fields:
        converters.append((name, _converter(node, detail)))

    def build(values: Fields) -> Any:
        return cls(**{name: conv(values.get(name)) for name, conv in converters})
    return build


def _converter(node: Nodetype, detail: Any) -> Callable[[Any], Any]:
    if node == Nodetype.BASE:
        base = detail[0]
        return lambda v: _base_value(base, v)
    if node == Nodetype.NAME:
        sub = detail
        return lambda v: _builder(sub)(v or {})
    (sub_node, sub_detail), length = detail
    if sub_node == Nodetype.BASE and sub_detail[0] != 'string':
        dtype = _DTYPES[sub_detail[0]]
        if node == Nodetype.ARRAY:
            return lambda v: (np.zeros(length, dtype) if v is None else np.asarray(v, dtype))
        return lambda v: np.asarray([] if v is None else v, dtype)
    element = _converter(sub_node, sub_detail)
    if node == Nodetype.ARRAY:
        return lambda v: [element(e) for e in (v if v is not None else [None] * length)]
    return lambda v: [element(e) for e in (v or [])]


def serialize(msgtype: str, values: Fields) -> bytes:
    """CDR bytes of a contract mapping, by rosbags' Jazzy type store."""
    store = ensure_type(msgtype) if msgtype not in jazzy_typestore().fielddefs \
        else jazzy_typestore()
    return bytes(store.serialize_cdr(_builder(msgtype)(values), msgtype))


FAILURE_KEY = 'crane_sim.failure'
"""metadata.yaml custom_data key of a run that failed: YAML ``{time_s: T, reason: R}``."""


def write_trajectory_bag(path: str | Path, params: DynamicsParams, trajectory: Trajectory, *,
                         compression: str = 'zstd', namespace: str = '',
                         custom_data: dict[str, str] | None = None,
                         options: NodeOptions | None = None,
                         tipped: str | None = None) -> Path:
    """Write a trajectory as the contract's topics into a new MCAP bag (rosbag2 layout).

    Every output row becomes one message on each state topic and the clock; diagnostics
    follow diagnostics_rate_hz; /tf (the moving joints) is written when publish_tf is set, and
    /tf_static (the fixed joints) then once, at the start; robot_description once, at the
    start. Log times are the simulation times. A failed run (status not 0) ends at its
    last good step, whose diagnostics say ERROR, and custom_data[FAILURE_KEY] holds the
    failure's time and reason. A run that ends at its tipping step (stability.outputs: the
    last row outside the pads' rectangle) keeps that step; its last diagnostics say ERROR,
    state tipped, with the tipping line, and custom_data[FAILURE_KEY] holds it.

    Args:
        path: the bag folder to create (refused if it exists).
        params: the parameters the trajectory was computed with.
        trajectory: the run.
        compression: 'zstd', 'lz4' or 'none'.
        namespace: topic namespace, '' for the root.
        custom_data: string pairs for metadata.yaml (the run's parameters, for one).
        options: the node's options the bag follows (diagnostics rate, /tf, frame prefix);
            None: their defaults.
        tipped: the TippingError's line of a run that stopped where the crane tipped: every
            row is written (the last is the tipping step's), its diagnostics say ERROR with
            this line (state tipped, as crane_dynamics says it), and custom_data[FAILURE_KEY]
            holds it. None: found from the run itself (its last row outside the pads).
    Returns:
        The bag folder.
    """
    options = options or NodeOptions.from_parameters({})
    contract = ContractMessages(params, options.frame_prefix)
    prefix = namespace.rstrip('/') + '/'
    topics = [(t.name, t.msgtype) for t in contract.topics] + [(CLOCK.name, CLOCK.msgtype)]
    diag_period_ns = int(round(1e9 / options.diagnostics_rate_hz))
    rows = len(trajectory.t_ns) - (1 if trajectory.status != 0 else 0)
    if tipped is None:   # a run that ends at its tipping step says so itself
        tipped = _tipped(params, trajectory, rows) or None
    if trajectory.status != 0 or tipped is not None:
        failure = {'time_s': float(trajectory.t_ns[-1]) / 1e9,
                   'reason': trajectory.message if tipped is None else tipped}
        custom_data = {**(custom_data or {}), FAILURE_KEY: yaml.safe_dump(failure)}
    with BagWriter(path, compression=compression, custom_data=custom_data) as bag:
        qos = [default_qos_profile()]
        ids = {name: bag.add_topic(prefix + name, msgtype, offered_qos_profiles=qos)
               for name, msgtype in topics}
        diag_id = bag.add_topic(prefix + DIAGNOSTICS.name, DIAGNOSTICS.msgtype,
                                offered_qos_profiles=qos)
        tf_id = (bag.add_topic(TF.name, TF.msgtype, offered_qos_profiles=qos)
                 if options.publish_tf else None)
        if options.publish_tf:   # the fixed joints once, latched, as the node offers them
            static_id = bag.add_topic(TF_STATIC.name, TF_STATIC.msgtype, offered_qos_profiles=[
                default_qos_profile(durability='transient_local', depth=1)])
            bag.write(static_id, int(trajectory.t_ns[0]), serialize(
                TF_STATIC.msgtype, contract.static_transforms(int(trajectory.t_ns[0]))))
        types = dict(topics)
        # robot_description once, at the start, offered transient local as the node does.
        desc_id = bag.add_topic(prefix + ROBOT_DESCRIPTION.name, ROBOT_DESCRIPTION.msgtype,
                                offered_qos_profiles=[default_qos_profile(
                                    durability='transient_local', depth=1)])
        bag.write(desc_id, int(trajectory.t_ns[0]), serialize(
            ROBOT_DESCRIPTION.msgtype, contract.robot_description()))
        next_diag = 0
        last = rows - 1
        for k, (t_ns, row) in enumerate(zip(trajectory.t_ns[:rows], trajectory.table[:rows])):
            t_ns = int(t_ns)
            bag.write(ids[CLOCK.name], t_ns, serialize(CLOCK.msgtype, contract.clock(t_ns)))
            for name, fields in contract.state(t_ns, row).items():
                bag.write(ids[name], t_ns, serialize(types[name], fields))
            if tf_id is not None:
                bag.write(tf_id, t_ns, serialize(TF.msgtype, contract.transforms(t_ns, row)))
            failed = k == last and (trajectory.status != 0 or tipped is not None)
            if t_ns >= next_diag or failed:
                level = DIAGNOSTIC_ERROR if failed else DIAGNOSTIC_OK
                message = (tipped or trajectory.message) if failed else 'offline run'
                values: dict[str, float | str] = {
                    'sim_time_s': t_ns / 1e9, 'energy_j': float(trajectory['energy'][k]),
                    'rope_tension_n': float(trajectory['tension'][k])}
                if failed and tipped is not None:   # as crane_dynamics says it
                    values |= {'state': TIPPED, 'error': tipped}
                said = (tipped or '') if failed else ''
                more = ((contract.load_moment_status(row, tipped=said),)
                        if params.stability.outputs else ())
                bag.write(diag_id, t_ns, serialize(DIAGNOSTICS.msgtype, contract.diagnostics(
                    t_ns, level, message, values, more)))
                next_diag += diag_period_ns
    return Path(path)


TIPPED = 'tipped'
"""The diagnostics' state of a tipping step (crane_dynamics' and crane_sim.launcher's)."""


def _tipped(params: DynamicsParams, trajectory: Trajectory, rows: int) -> str:
    """The tipping line (TippingError's message) of a run that ends at its tipping step (its
    last kept row outside the pads' rectangle), else ''."""
    if not params.stability.outputs or rows < 1:
        return ''
    row = trajectory.table[rows - 1]
    margin = float(row[COLUMN['tipping_margin']])
    if not margin < 0.0:
        return ''
    return str(tipping_error(float(trajectory.t_ns[rows - 1]) / 1e9, margin,
                             float(row[COLUMN['critical_edge']])))
