"""Serialized-message templates: how crane_dynamics publishes its state every step.

rclpy converts a Python message to C and serializes it on each publish, 5 to 130 us a message
(a MarkerArray the most): most of a step's cost. From one step to the next a topic's message
changes only in its numbers (stamps, positions, forces); its strings and sequence lengths, and
so the byte layout of its CDR serialization, stay. A Template serializes a topic's first
message once (its own CDR writer, which notes where each number of the contract's field
mapping lies in the bytes), and from then on writes each new mapping's numbers into a copy of
them (one precompiled struct per run of numbers of one type lying back to back), which rclpy
publishes as serialized data as it is. rclpy reads back from them the message it would have
serialized itself (checked when a template is made, and tested message
by message over whole runs); the padding between fields is zero, where rclpy's own bytes
leave it uninitialised. A mapping of another shape (a string, a key or a sequence length
changed) makes the template learn that shape afresh.
"""
from __future__ import annotations

import struct
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from crane_sim.nodes import conversions

ENCAPSULATION = b'\x00\x01\x00\x00'
"""CDR little-endian (XCDR1), as rmw serializes: alignment counts from the end of it."""

_CODES = {'double': 'd', 'float': 'f', 'int64': 'q', 'uint64': 'Q', 'int32': 'i',
          'uint32': 'I', 'int16': 'h', 'uint16': 'H', 'int8': 'b', 'uint8': 'B',
          'octet': 'B', 'char': 'B', 'boolean': '?'}
"""struct codes of the IDL basic types."""

Path = tuple[str | int, ...]


class _Writer:
    """Serializes an rclpy message in CDR, noting the offset and type of every basic field."""

    def __init__(self) -> None:
        self.data = bytearray(ENCAPSULATION)
        self.slots: dict[Path, tuple[int, str]] = {}

    def _align(self, size: int) -> None:
        self.data += bytes(-(len(self.data) - len(ENCAPSULATION)) % size)

    def message(self, msg: Any, path: Path = ()) -> None:
        for name, slot in zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES):
            self._value(slot, getattr(msg, name), path + (name,))

    def _value(self, slot: Any, value: Any, path: Path) -> None:
        kind = type(slot).__name__
        if kind == 'BasicType':
            code = _CODES[slot.typename]
            self._align(struct.calcsize(code))
            self.slots[path] = (len(self.data), slot.typename)
            self.data += struct.pack('<' + code, value[0] if type(value) is bytes else value)
        elif kind in ('UnboundedString', 'BoundedString'):
            text = value.encode() + b'\x00'
            self._align(4)
            self.data += struct.pack('<I', len(text)) + text
        elif kind == 'NamespacedType':
            self.message(value, path)
        elif kind in ('UnboundedSequence', 'BoundedSequence', 'Array'):
            if kind != 'Array':
                self._align(4)
                self.data += struct.pack('<I', len(value))
            for i, item in enumerate(value):
                self._value(slot.value_type, item, path + (i,))
        else:
            raise TypeError(f'{path}: no CDR layout for {kind}')


def _expression(path: Path) -> str:
    return 'm' + ''.join(f'[{key!r}]' for key in path)


def _leaves(fields: Any, path: Path, numbers: list[Path], shape: list[str]) -> None:
    """The paths of the numbers in a field mapping, and the expressions of its shape."""
    if isinstance(fields, Mapping):
        shape.append(f'len({_expression(path)})')
        for key, value in fields.items():
            _leaves(value, path + (key,), numbers, shape)
    elif isinstance(fields, (list, tuple, np.ndarray)):
        shape.append(f'len({_expression(path)})')
        for i, value in enumerate(fields):
            _leaves(value, path + (i,), numbers, shape)
    elif isinstance(fields, str):
        shape.append(_expression(path))
    else:
        numbers.append(path)


class Template:
    """The serialized messages of one topic, from field mappings of one shape.

    Args:
        msg_type: the rclpy message class.
        fields: a first field mapping (crane_sim.contract's form, see conversions.fill).
    Raises:
        TypeError: the message holds a type CDR templates do not know.
        AssertionError: rclpy reads another message from the template (a layout rule is
            wrong).
    """

    def __init__(self, msg_type: type, fields: Mapping[str, Any]) -> None:
        self.msg_type = msg_type
        self._learn(fields)

    def _learn(self, fields: Mapping[str, Any]) -> None:
        from rclpy.serialization import deserialize_message, serialize_message
        msg = conversions.build(self.msg_type, fields)
        writer = _Writer()
        writer.message(msg)
        read = deserialize_message(bytes(writer.data), self.msg_type)
        assert read == deserialize_message(serialize_message(msg), self.msg_type), (
            f'{self.msg_type.__name__}: rclpy reads another message from its CDR template')
        numbers: list[Path] = []
        shape: list[str] = []
        _leaves(fields, (), numbers, shape)
        # Runs of numbers of one type lying back to back in the bytes: each is written by
        # one precompiled struct (a WrenchStamped's six doubles by one pack_into).
        ordered = sorted(numbers, key=lambda path: writer.slots[path][0])
        runs: list[tuple[str, list[Path]]] = []
        for path in ordered:
            offset, typename = writer.slots[path]
            size = struct.calcsize(_CODES[typename])
            if runs and runs[-1][0] == typename and writer.slots[runs[-1][1][-1]][0] + size \
                    == offset:
                runs[-1][1].append(path)
            else:
                runs.append((typename, [path]))
        source = ('def numbers(m):\n    return ('
                  + ''.join('(' + ''.join(_expression(p) + ', ' for p in paths) + '), '
                            for _, paths in runs)
                  + '), (' + ''.join(s + ', ' for s in shape) + ')\n')
        scope: dict[str, Any] = {}
        exec(compile(source, f'<cdr template {self.msg_type.__name__}>', 'exec'), scope)
        self._numbers: Callable[[Mapping[str, Any]], tuple[tuple, tuple]] = scope['numbers']
        self._buffer = writer.data
        self._runs = [(struct.Struct(f'<{len(paths)}{_CODES[typename]}'),
                       writer.slots[paths[0]][0]) for typename, paths in runs]
        self._shape = self._numbers(fields)[1]

    def serialize(self, fields: Mapping[str, Any]) -> bytes:
        """The CDR serialization of the message of fields, encapsulation header first."""
        try:
            groups, shape = self._numbers(fields)
        except (KeyError, IndexError, TypeError):
            groups, shape = (), None
        if shape != self._shape:
            self._learn(fields)
            groups = self._numbers(fields)[0]
        buffer = self._buffer
        for (packer, offset), values in zip(self._runs, groups):
            packer.pack_into(buffer, offset, *values)
        return bytes(buffer)
