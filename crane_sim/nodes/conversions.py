"""rclpy messages filled from the contract's nested field mappings (crane_sim.contract).

The one place crane_sim builds rclpy messages. A mapping such as
``{'header': {'stamp': {'sec': 1, 'nanosec': 0}, 'frame_id': 'world'}, 'point': {...}}`` is
written into a message field by field: nested mappings into sub-messages, lists of mappings into
sequences of sub-messages, ints into byte/octet fields (DiagnosticStatus.level), lists of numbers
into numeric sequences.

``fill`` writes into an existing message in place and re-uses the sub-messages of its
sequences when the length is unchanged. The nodes build each topic's message once, as the
template its serialized bytes are patched from every step (crane_sim.nodes.serialized), and
build the messages they publish otherwise (diagnostics, robot_description) with ``build``.
"""
from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

_BYTE_TYPES = ('octet', 'byte')

# (message class, field) -> class of the elements of a sequence of sub-messages, or None.
_ELEMENT_CLASS: dict[tuple[type, str], type | None] = {}


def msg_class(msgtype: str) -> type:
    """The rclpy message class of a type name such as 'geometry_msgs/msg/PointStamped' (or an
    action's message: 'control_msgs/action/FollowJointTrajectory_FeedbackMessage').

    Raises:
        ImportError: the name is not of the form pkg/msg/Name, or the interface package is not
            installed or lacks the type.
    """
    try:
        package, kind, name = msgtype.split('/')
        module = importlib.import_module(f'{package}.{kind}')
        if kind == 'action' and '_' in name:
            # An action's own messages (FollowJointTrajectory_FeedbackMessage, what its
            # _action/feedback topic carries; _Goal, _Result, ...) live in the module of the
            # action's class (as FollowJointTrajectory.Impl.FeedbackMessage), not in the
            # package's namespace.
            action = getattr(module, name.split('_', 1)[0])
            return getattr(importlib.import_module(action.__module__), name)
        return getattr(module, name)
    except (ValueError, ModuleNotFoundError, AttributeError) as err:
        raise ImportError(f'no Python message class for {msgtype!r}: {err}') from err


def _element_class(cls: type, field: str) -> type | None:
    key = (cls, field)
    if key not in _ELEMENT_CLASS:
        slot = dict(zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES))[field]
        value_type = getattr(slot, 'value_type', None)
        namespaces = getattr(value_type, 'namespaces', None)
        if namespaces:
            module = importlib.import_module('.'.join(namespaces))
            _ELEMENT_CLASS[key] = getattr(module, value_type.name)
        else:
            _ELEMENT_CLASS[key] = None
    return _ELEMENT_CLASS[key]


def fill(msg: Any, fields: Mapping[str, Any]) -> Any:
    """Write a nested field mapping into msg in place and return msg.

    Args:
        msg: an rclpy message.
        fields: field name to value; a mapping for a sub-message, a list of mappings for a
            sequence of sub-messages, an int for a byte field.
    Returns:
        msg, for chaining.
    Raises:
        AttributeError: a field the message type does not have.
        TypeError, AssertionError: a value of the wrong type for its field (rclpy's checks).
    """
    # The hot path of the dynamics node: exact type tests (plain dicts, lists and ints, as
    # crane_sim.contract builds them) before the general ones, and per-class caches.
    byte_fields = _byte_fields(type(msg))
    for name, value in fields.items():
        kind = type(value)
        if kind is dict or (kind is not list and isinstance(value, Mapping)):
            fill(getattr(msg, name), value)
        elif kind is list and value and type(value[0]) is dict:
            current = getattr(msg, name)
            if len(current) == len(value):
                for item, sub in zip(current, value):
                    fill(item, sub)
            else:
                element = _element_class(type(msg), name)
                if element is None:
                    raise TypeError(f'{type(msg).__name__}.{name} is not a sequence of messages')
                setattr(msg, name, [fill(element(), sub) for sub in value])
        elif kind is int and name in byte_fields:
            setattr(msg, name, bytes((value,)))
        else:
            setattr(msg, name, value)
    return msg


_BYTE_FIELDS: dict[type, frozenset[str]] = {}


def _byte_fields(cls: type) -> frozenset[str]:
    found = _BYTE_FIELDS.get(cls)
    if found is None:
        found = frozenset(name for name, kind in cls.get_fields_and_field_types().items()
                          if kind in _BYTE_TYPES)
        _BYTE_FIELDS[cls] = found
    return found


def build(msgtype: str | type, fields: Mapping[str, Any]) -> Any:
    """A new message of msgtype (a type name or a class) filled from fields."""
    cls = msg_class(msgtype) if isinstance(msgtype, str) else msgtype
    return fill(cls(), fields)


def to_fields(msg: Any) -> Any:
    """The nested field mapping of a message (the inverse of fill), for tests and tools.

    Byte fields come back as ints, numeric sequences as lists.
    """
    if hasattr(msg, 'get_fields_and_field_types'):
        out = {}
        for name, kind in msg.get_fields_and_field_types().items():
            value = getattr(msg, name)
            if kind in _BYTE_TYPES and isinstance(value, bytes):
                out[name] = value[0]
            else:
                out[name] = to_fields(value)
        return out
    if isinstance(value := msg, (list, tuple)) or type(msg).__name__ in ('array', 'ndarray'):
        return [to_fields(v) for v in value]
    return msg
