"""The rosbags type store of ROS 2 Jazzy, with message definitions and RIHS01 type hashes.

Types that rosbags does not bundle are looked up as .msg files in the `share/<pkg>/msg/` folders
of the ament prefixes (AMENT_PREFIX_PATH), as rosbag2 does, and added to the store.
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
        msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
        rihs01 = store.hash_rihs01(msgtype)
    except (TypesysError, KeyError) as err:
        msg = f'cannot describe message type {msgtype!r}: {err}'
        raise BagError(msg) from err
    return msgdef, rihs01
