"""The rosbags type store of ROS 2 Jazzy, with message definitions and RIHS01 type hashes.

Types that rosbags does not bundle are looked up as .msg files in the `share/<pkg>/msg/` folders
of the ament prefixes (AMENT_PREFIX_PATH), as rosbag2 does, and added to the store. The types
of an action's topics and messages (`pkg/action/Name_Goal`, `_Result`, `_Feedback`, and
`_FeedbackMessage`, what the action's `_action/feedback` topic carries: the goal's
unique_identifier_msgs/UUID and the feedback) come from its `share/<pkg>/action/Name.action`,
as rosidl generates them.
"""
from __future__ import annotations

import os
import re
from functools import cache
from pathlib import Path
from threading import Lock
from typing import Any

from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.base import TypesysError
from rosbags.typesys.store import Typestore

from crane_sim.bag.errors import BagError

_MSGTYPE = re.compile(r'^([A-Za-z][\w]*)/msg/([A-Za-z][\w]*)$')
_ACTIONTYPE = re.compile(r'^([A-Za-z][\w]*)/action/([A-Za-z][\w]*?)_'
                         r'(Goal|Result|Feedback|FeedbackMessage)$')
_RELATIVE_FIELD = re.compile(r'^(\s*)([A-Za-z]\w*)(?=[\[\s<])', re.MULTILINE)
"""A field line's type when it names no package (group 2)."""
_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring'))
_ACTION_PARTS = ('Goal', 'Result', 'Feedback')
"""The sections of an .action file, in order (separated by '---' lines)."""
_LOCK = Lock()


@cache
def jazzy_typestore() -> Typestore:
    """The rosbags type store of ROS 2 Jazzy (built once, about 0.1 s, then shared)."""
    return get_typestore(Stores.ROS2_JAZZY)


def _find_msg_file(msgtype: str) -> Path | None:
    match = _MSGTYPE.match(msgtype)
    if match is None:
        return None
    pkg, name = match.groups()
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        candidate = Path(prefix, 'share', pkg, 'msg', f'{name}.msg')
        if prefix and candidate.is_file():
            return candidate
    return None


def _register_from_share(store: Typestore, msgtype: str) -> None:
    """Add `msgtype` and the types it uses from .msg files in the ament prefixes."""
    pending = [msgtype]
    while pending:
        name = pending.pop()
        if name in store.fielddefs:
            continue
        if _ACTIONTYPE.match(name):
            pending.extend(_register_action(store, name))
            continue
        path = _find_msg_file(name)
        if path is None:
            msg = f'unknown message type {name!r} (not in the Jazzy type store nor in any ' \
                'share/<pkg>/msg of AMENT_PREFIX_PATH)'
            raise BagError(msg)
        try:
            types = get_types_from_msg(path.read_text(encoding='utf-8'), name)
        except (OSError, TypesysError) as err:
            msg = f'cannot parse message definition {path}: {err}'
            raise BagError(msg) from err
        store.register(types)
        for _, fieldtype in store.fielddefs[name][1]:
            pending.extend(_referenced_types(fieldtype))


def _register_action(store: Typestore, msgtype: str) -> list[str]:
    """Add the types of the action msgtype belongs to from its .action file; returns the
    types their fields use."""
    match = _ACTIONTYPE.match(msgtype)
    assert match is not None
    pkg, action, _part = match.groups()
    path = None
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        candidate = Path(prefix, 'share', pkg, 'action', f'{action}.action')
        if prefix and candidate.is_file():
            path = candidate
            break
    if path is None:
        msg = f'unknown action type {msgtype!r} (no share/{pkg}/action/{action}.action in ' \
            'AMENT_PREFIX_PATH)'
        raise BagError(msg)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as err:
        msg = f'cannot read action definition {path}: {err}'
        raise BagError(msg) from err
    sections = re.split(r'^---[ \t]*$', text, flags=re.MULTILINE)
    if len(sections) != len(_ACTION_PARTS):
        msg = f'{path}: {len(sections)} sections, an action has 3 (goal, result, feedback)'
        raise BagError(msg)
    base = f'{pkg}/action/{action}'
    # A field type without a package is the action package's message (pkg/msg/Name).
    sections = [_RELATIVE_FIELD.sub(
        lambda m: m[0] if m[2] in _PRIMITIVES else f'{m[1]}{pkg}/msg/{m[2]}', section)
        for section in sections]
    texts = dict(zip(_ACTION_PARTS, sections, strict=True))
    texts['FeedbackMessage'] = (f'unique_identifier_msgs/UUID goal_id\n'
                                f'{base}_Feedback feedback\n')
    used = []
    names = {part: f'{base}_{part}' for part in texts}
    for part, body in texts.items():
        name = names[part]
        try:
            types = get_types_from_msg(body, name)
        except TypesysError as err:
            msg = f'cannot parse action definition {path} ({part}): {err}'
            raise BagError(msg) from err
        store.register(types)
        for _, fieldtype in store.fielddefs[name][1]:
            used.extend(_referenced_types(fieldtype))
    return used


def _referenced_types(fieldtype: tuple[Nodetype, Any]) -> list[str]:
    """Message type names a rosbags field description refers to (nested, arrays, sequences)."""
    kind, detail = fieldtype
    if kind == Nodetype.NAME:
        return [detail]
    if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        return _referenced_types(detail[0])
    return []


def ensure_type(msgtype: str) -> Typestore:
    """The Jazzy type store, extended with `msgtype` from the ament prefixes if need be.

    Raises:
        BagError: the type is in neither the store nor a share/<pkg>/msg folder.
    """
    store = jazzy_typestore()
    if msgtype not in store.fielddefs:
        with _LOCK:
            _register_from_share(store, msgtype)
    return store


def _feedback_message_msgdef(store: Typestore, msgtype: str) -> str:
    """The ros2msg schema of an action's FeedbackMessage, its feedback type named as rosidl
    names it (pkg/action/Name_Feedback), so that the RIHS01 hash of the schema is the
    publisher's (rosidl's).

    rosbags writes only pkg/msg/ types nested in another's schema; the feedback's own schema
    (with its nested types) follows the UUID's instead.
    """
    feedback = msgtype.removesuffix('Message')
    uuid, _ = store.generate_msgdef('unique_identifier_msgs/msg/UUID', ros_version=2)
    body, _ = store.generate_msgdef(feedback, ros_version=2)
    rule = '=' * 80
    return (f'unique_identifier_msgs/UUID goal_id\n{feedback} feedback\n'
            f'{rule}\nMSG: unique_identifier_msgs/UUID\n{uuid}'
            f'{rule}\nMSG: {feedback}\n{body}')


def is_feedback_message(msgtype: str) -> bool:
    """Whether msgtype is an action's FeedbackMessage (what `_action/feedback` carries)."""
    match = _ACTIONTYPE.match(msgtype)
    return match is not None and match[3] == 'FeedbackMessage'


def msgdef_and_hash(msgtype: str) -> tuple[str, str]:
    """The ros2msg definition (with its dependencies) and the RIHS01 hash of a message type.

    Args:
        msgtype: a type name such as 'sensor_msgs/msg/JointState'.

    Returns:
        (definition text in rosbag2's concatenated ros2msg form, 'RIHS01_<64 hex digits>').

    Raises:
        BagError: the type is unknown.
    """
    store = ensure_type(msgtype)
    try:
        if is_feedback_message(msgtype):
            msgdef = _feedback_message_msgdef(store, msgtype)
        else:
            msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
        rihs01 = store.hash_rihs01(msgtype)
    except (TypesysError, KeyError) as err:
        msg = f'cannot describe message type {msgtype!r}: {err}'
        raise BagError(msg) from err
    return msgdef, rihs01
