"""CDR templates (crane_sim.nodes.serialized) against rclpy's serializer and rosbags' reader.

What crane_dynamics publishes must be, to every subscriber, the message rclpy would have
serialized from the same field mapping: checked for every topic at every step of whole runs,
with rclpy's deserializer, and with an independent one (rosbags).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from crane_sim import contract
from crane_sim.model.params import DynamicsParams
from crane_sim.model.schema import DYNAMICS_NODE
from crane_sim.model.system import CraneSimulator
from crane_sim.nodes import conversions
from crane_sim.nodes.serialized import Template
from crane_sim.params_file import node_parameters, read_params_files

CONFIG = Path(__file__).resolve().parents[2] / 'config'
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def _params(file: str, **changes: object) -> DynamicsParams:
    flat = node_parameters(read_params_files([CONFIG / file]), DYNAMICS_NODE)
    return DynamicsParams.from_parameters({**flat, **changes})


def _messages(params: DynamicsParams, steps: int):
    """(topic, msgtype, fields) of every message crane_dynamics publishes, step by step, under
    commands that move all four actuators."""
    sim = CraneSimulator(params)
    messages = contract.ContractMessages(params)
    topics = list(messages.topics) + [contract.CLOCK, contract.TF]
    for k in range(steps):
        row = sim.outputs()
        fields = messages.state(sim.t_ns, row)
        fields[contract.CLOCK.name] = messages.clock(sim.t_ns)
        fields[contract.TF.name] = messages.transforms(sim.t_ns, row)
        yield [(t.name, t.msgtype, fields[t.name]) for t in topics]
        phase = 2 * np.pi * k / steps
        sim.step(np.array([0.05 * np.sin(phase), 0.004 * np.cos(phase), 0.01, -0.01]))


@pytest.mark.parametrize('file, changes', [
    ('paper_cycle.yaml', {}),
    ('scenarios/four_slings_crosswind.yaml', {}),
    ('paper_cycle.yaml', {'load.model': 'particle', 'frame_prefix': 'crane2/'}),
], ids=['paper', 'four_slings_crosswind', 'particle'])
def test_templates_give_rclpys_messages_at_every_step(file: str, changes: dict) -> None:
    """rclpy reads from a template's bytes exactly the message it reads from its own
    serialization of the same mapping (float32 fields rounded alike), for 150 steps; the
    padding between fields is zero, so equal messages give equal bytes."""
    params = _params(file, **changes)
    templates: dict[str, Template] = {}
    checked = 0
    for step in _messages(params, 150):
        for name, msgtype, fields in step:
            cls = conversions.msg_class(msgtype)
            if name not in templates:
                templates[name] = Template(cls, fields)
            data = templates[name].serialize(fields)
            expected = deserialize_message(serialize_message(conversions.build(cls, fields)), cls)
            assert deserialize_message(data, cls) == expected, (name, checked)
            assert templates[name].serialize(fields) == data
            checked += 1
    assert checked == 150 * len(templates) and len(templates) >= 11


def test_rosbags_reads_the_numbers_of_the_mapping() -> None:
    """An independent CDR reader (rosbags) gets every number of the mappings back."""
    params = _params('scenarios/four_slings_crosswind.yaml')
    templates: dict[str, Template] = {}
    for step in _messages(params, 20):
        for name, msgtype, fields in step:
            cls = conversions.msg_class(msgtype)
            template = templates.setdefault(name, Template(cls, fields))
            read = TYPESTORE.deserialize_cdr(template.serialize(fields), msgtype)
            _assert_same(read, fields, name)


def _assert_same(read, fields, path: str) -> None:
    if isinstance(fields, dict):
        for key, value in fields.items():
            _assert_same(getattr(read, key), value, f'{path}.{key}')
    elif isinstance(fields, list):
        assert len(read) == len(fields), path
        for i, (a, b) in enumerate(zip(read, fields)):
            _assert_same(a, b, f'{path}[{i}]')
    elif isinstance(fields, str):
        assert read == fields, path
    else:
        # float32 fields (colours) hold the mapping's value rounded to single precision.
        assert read == fields or read == np.float32(fields), (path, read, fields)


def test_a_mapping_of_another_shape_is_learnt_afresh() -> None:
    """A longer sequence or another string is not written into the old layout."""
    first = contract.command(20_000_000, [0.1, 0.0, 0.0, 0.0])
    template = Template(JointState, first)
    longer = dict(first, name=first['name'] + ['extra'],
                  velocity=list(first['velocity']) + [7.5])
    renamed = dict(first, header={'stamp': first['header']['stamp'], 'frame_id': 'crane2/world'})
    fewer = {'header': first['header'], 'name': ['slew'], 'velocity': [0.3]}
    for fields in (longer, renamed, fewer, first):
        msg = deserialize_message(template.serialize(fields), JointState)
        assert msg == conversions.build(JointState, fields)
