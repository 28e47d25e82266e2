"""The ROS 2 params-file reader: YAML as rcl reads it (scalars typed by its rules, no aliases, no
duplicate keys, limits on size and nesting), node sections, and the warnings a params file
deserves (a section that sets nothing, a section for no crane_sim node, an unquoted null or ~).

The numerical core (crane_sim.model) never reads a file: the scenario loader, the nodes, the
command line and the launcher read params files here and hand the parameters (dotted names to
values) to the parameter dataclasses.
"""
from __future__ import annotations

import difflib
import math
import re
import sys
import warnings
from pathlib import Path
from typing import Any

import yaml

from crane_sim.errors import ParameterError, ParamsFileWarning
from crane_sim.model import schema

MAX_FILE_BYTES = 1 << 20
"""Largest params file read (bytes); ROS 2 params files are a few kB."""

MAX_YAML_NODES = 100_000
"""Most YAML nodes (scalars, lists, mappings) a params file may hold."""

MAX_YAML_DEPTH = 50
"""Deepest nesting of lists and mappings a params file may have."""

_PLAIN = 'tag:crane_sim,2025:ros_scalar'
_NO_VALUE = object()
"""What an empty plain scalar (``key:`` with nothing after it) reads as; refused later."""

_INT = re.compile(r'[ \t\n\v\f\r]*[-+]?(?:0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)')
_DOUBLE = re.compile(
    r'[ \t\n\v\f\r]*[-+]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?'
    r'|0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][-+]?[0-9]+)?'
    r'|inf(?:inity)?|nan(?:\([0-9A-Za-z_]*\))?)', re.IGNORECASE)
_TRUE = frozenset('Y y yes Yes YES true True TRUE on On ON'.split())
_FALSE = frozenset('N n no No NO false False FALSE off Off OFF'.split())
_SPECIAL = {'.nan': math.nan, '.NaN': math.nan, '.NAN': math.nan}
_SPECIAL.update({f'{s}{inf}': (-math.inf if s == '-' else math.inf)
                 for s in ('', '+', '-') for inf in ('.inf', '.Inf', '.INF')})


def ros_scalar(text: str) -> bool | int | float | str:
    """An unquoted YAML scalar as ROS 2 types it (rcl_yaml_param_parser's rules).

    The first that matches the whole text: a bool word (true, yes, on, y and their capitalised
    forms; false, no, off, n); an integer as C's strtol reads it (0x1f, 017 octal, in int64);
    a double as strtod reads it (1.0e12, 1e5, inf, nan, .inf, .nan), not overflowing; else the
    text itself, a string. Quoted scalars are always strings.
    """
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    if _INT.fullmatch(text):
        body = text.strip().lstrip('+')
        sign = -1 if body.startswith('-') else 1
        digits = body.lstrip('-')
        if digits[:2].lower() == '0x':
            value = sign * int(digits[2:], 16)
        else:
            value = sign * int(digits, 8 if digits.startswith('0') and len(digits) > 1 else 10)
        if -(1 << 63) <= value < (1 << 63):
            return value
    if text in _SPECIAL:
        return _SPECIAL[text]
    if _DOUBLE.fullmatch(text):
        body = text.strip()
        word = body.lstrip('+-').lower()
        if word.startswith(('inf', 'nan')):
            return float(body[:len(body) - len(word)] + word[:3])
        hexa = word.startswith('0x')
        number = float.fromhex(body) if hexa else float(body)
        mantissa = re.split('[pP]' if hexa else '[eE]', word[2:] if hexa else word)[0]
        if (math.isinf(number) or 0.0 < abs(number) < sys.float_info.min
                or (number == 0.0 and mantissa.strip('0.') != '')):
            return text   # strtod reports ERANGE: rcl keeps the text, a string
        return number
    return text


class _Refused(yaml.MarkedYAMLError):
    """Something in a params file that ROS 2 does not accept, or a file too big to read."""


class _ParamsLoader(yaml.SafeLoader):
    """YAML as ROS 2 reads a params file: unquoted scalars typed by ros_scalar, quoted ones
    strings; no aliases; no duplicate keys; at most MAX_YAML_NODES nodes."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._nodes = 0
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise _Refused(None, None, f'alias *{event.anchor}: ROS 2 params files do not '
                           'support anchors and aliases', event.start_mark)
        self._nodes += 1
        self._depth += 1
        if self._nodes > MAX_YAML_NODES or self._depth > MAX_YAML_DEPTH:
            raise _Refused(None, None, f'more than {MAX_YAML_NODES} YAML nodes or nested more '
                           f'than {MAX_YAML_DEPTH} deep', self.peek_event().start_mark)
        node = super().compose_node(parent, index)
        self._depth -= 1
        return node

    def compose_scalar_node(self, anchor: Any) -> Any:
        event = self.get_event()
        tag = 'tag:yaml.org,2002:str' if event.style in ("'", '"') else _PLAIN
        return yaml.ScalarNode(tag, event.value, event.start_mark, event.end_mark,
                               style=event.style)

    def construct_mapping(self, node: Any, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, Any] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if not isinstance(key, (str, int, float, bool)):
                raise _Refused(None, None, f'a key that is not a name: {key!r}',
                               key_node.start_mark)
            if key in seen:
                raise _Refused(None, None, f'duplicate key {key!r} (first at line '
                               f'{seen[key].line + 1})', key_node.start_mark)
            seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep=True)


class _NullText(str):
    """An unquoted null or ~ (YAML's no value): rcl reads it as that text, and so does
    crane_sim, with a warning; a str subclass only until the section is read."""


_NULLS = frozenset(('null', 'Null', 'NULL', '~'))


def _plain_scalar(loader: _ParamsLoader, node: yaml.ScalarNode) -> Any:
    if not node.value:
        return _NO_VALUE
    value = ros_scalar(node.value)
    return _NullText(value) if node.value in _NULLS and isinstance(value, str) else value


_ParamsLoader.add_constructor(_PLAIN, _plain_scalar)


def parse_value(text: str, name: str = 'value') -> Any:
    """A ``-p name:=value`` value as ROS 2 reads it: a YAML scalar or list, typed by ros_scalar.

    Raises:
        ParameterError: not YAML, a mapping, an empty value, or a list ROS 2 refuses.
    """
    try:
        value = yaml.load(text, Loader=_ParamsLoader)  # noqa: S506 (a SafeLoader)
    except yaml.YAMLError as err:
        raise ParameterError(f'parameter {name} = {text!r}: not a ROS 2 parameter value '
                             f'({_one_line(err)})') from err
    return _plain(_checked_value(name, _NO_VALUE if value is None else value, f'-p {name}'))


def _plain(value: Any) -> Any:
    """value with every _NullText made a plain str."""
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return str(value) if isinstance(value, _NullText) else value


def _one_line(err: Exception) -> str:
    return ' '.join(str(err).split())


def _checked_value(name: str, value: Any, where: str) -> Any:
    """value if ROS 2 accepts it as a parameter value, else a ParameterError."""
    if value is _NO_VALUE:
        raise ParameterError(f'{where}: parameter {name} has no value; allowed: a bool, '
                             'number, string or list of one of them')
    if isinstance(value, dict):
        raise ParameterError(f'{where}: parameter {name} = {value!r}: a mapping is not a '
                             'value; allowed: a bool, number, string or list of one of them')
    if isinstance(value, list):
        kinds = {type(v) for v in value}
        if any(v is _NO_VALUE or isinstance(v, (list, dict)) for v in value) or len(kinds) > 1:
            shown = [None if v is _NO_VALUE else v for v in value]
            raise ParameterError(
                f'{where}: parameter {name} = {shown!r}: ROS 2 accepts only lists of one kind'
                ' of scalar (write every number of a list of doubles with a decimal point, '
                'e.g. [1.0, 2.5]); allowed: a list of bools, integers, doubles or strings')
    return value


def read_params_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read one ROS 2 params file.

    Args:
        path: a YAML file in the params-file format (``node: ros__parameters: ...``, node
            keys optionally nested under namespaces).
    Returns:
        The node sections: the key as written (``crane_dynamics``, ``/**/crane_dynamics``,
        ``/**``, ``ns/node`` for nested keys) to its flattened parameters.
    Raises:
        ParameterError: the file is missing, a folder, too big, binary or not UTF-8, not YAML
            as ROS 2 reads it (aliases, duplicate keys...), empty, or not in the params-file
            format, or a value is empty or a mapping.
    """
    where = f'params file {path}'
    try:
        with open(path, 'rb') as stream:
            data = stream.read(MAX_FILE_BYTES + 1)
    except OSError as err:
        raise ParameterError(f'{where}: cannot read: {err.strerror}') from err
    if len(data) > MAX_FILE_BYTES:
        raise ParameterError(f'{where}: larger than {MAX_FILE_BYTES} bytes; allowed: a params '
                             'file of at most 1 MiB')
    if b'\0' in data:
        raise ParameterError(f'{where}: a binary file (it holds NUL bytes); allowed: a YAML '
                             'params file')
    try:
        text = data.decode('utf-8')
    except UnicodeDecodeError as err:
        raise ParameterError(f'{where}: not UTF-8 text (byte {err.start}); allowed: a YAML '
                             'params file in UTF-8') from err
    try:
        doc = yaml.load(text, Loader=_ParamsLoader)  # noqa: S506 (a SafeLoader)
    except yaml.YAMLError as err:
        raise ParameterError(f'{where}: not a ROS 2 params file: {_one_line(err)}') from err
    example = '(e.g. /**/crane_dynamics: ros__parameters: {rate_hz: 50.0})'
    if doc is None or doc is _NO_VALUE:
        raise ParameterError(f'{where}: empty; allowed: node sections {example}')
    if not isinstance(doc, dict):
        raise ParameterError(f'{where}: a {type(doc).__name__}, not a mapping of node names; '
                             f'allowed: node sections {example}')
    sections: dict[str, dict[str, Any]] = {}
    _sections(doc, '', sections, where)
    return sections


def _sections(doc: dict[Any, Any], prefix: str, out: dict[str, dict[str, Any]],
              where: str) -> None:
    for key, body in doc.items():
        name = f'{prefix}{key}'
        if isinstance(body, dict) and 'ros__parameters' in body:
            params = body['ros__parameters']
            if params is _NO_VALUE or isinstance(params, _NullText):
                params = {}
            if not isinstance(params, dict) or set(body) != {'ros__parameters'}:
                raise ParameterError(
                    f'{where}: section {name!r}: expected only a ros__parameters mapping; '
                    f'found {sorted(map(str, body))!r}')
            flat = schema.flatten(params)
            for param, value in flat.items():
                _checked_value(param, value, f'{where}: section {name!r}')
            for param, value in _empty_mappings(params):
                raise ParameterError(
                    f'{where}: section {name!r}: parameter {param} = {value!r}: a mapping is '
                    'not a value; allowed: a bool, number, string or list of one of them')
            _warn_section(name, flat, where)
            out.setdefault(name, {}).update({k: _plain(v) for k, v in flat.items()})
        elif isinstance(body, dict) and body and all(isinstance(b, dict) for b in body.values()):
            _sections(body, f'{name}/', out, where)   # a namespace holding node sections
        else:
            found = (f'keys {sorted(map(str, body))!r}' if isinstance(body, dict)
                     else repr(None if body is _NO_VALUE else body))
            raise ParameterError(f'{where}: section {name!r} has no ros__parameters mapping; '
                                 f'found {found}; allowed: {name}: ros__parameters: ...')


def _warn_section(name: str, flat: dict[str, Any], where: str) -> None:
    """Warn (ParamsFileWarning) of a section for no crane_sim node, one that sets nothing, and
    each unquoted null in it."""
    node = name.rstrip('/').rsplit('/', 1)[-1]
    if '*' not in node and node not in schema.NODES:
        near = difflib.get_close_matches(node, schema.NODES, n=1)
        hint = (f'did you mean {near[0]}?' if near
                else 'crane_sim nodes: ' + ', '.join(schema.NODES))
        warnings.warn(f'{where}: section {name!r} is for no crane_sim node and is ignored '
                      f'({hint})', ParamsFileWarning, stacklevel=4)
    elif not flat:
        warnings.warn(f'{where}: section {name!r} sets nothing (ros__parameters is empty or '
                      'null): the node runs on its defaults', ParamsFileWarning, stacklevel=4)
    for param, value in flat.items():
        values = value if isinstance(value, list) else [value]
        for word in {str(v) for v in values if isinstance(v, _NullText)}:
            warnings.warn(f'{where}: section {name!r}: parameter {param} = {_plain(value)!r}: '
                          f'an unquoted {word}, which ROS 2 reads as the text {word!r}, not as '
                          f"no value; quote it ('{word}') if that text is meant, or give a value",
                          ParamsFileWarning, stacklevel=4)


def _empty_mappings(params: dict[Any, Any], prefix: str = '') -> list[tuple[str, Any]]:
    found: list[tuple[str, Any]] = []
    for key, value in params.items():
        if isinstance(value, dict):
            found += [(f'{prefix}{key}', value)] if not value else _empty_mappings(
                value, f'{prefix}{key}.')
    return found


def read_params_files(paths: list[str | Path] | tuple[str | Path, ...]) -> dict[str, dict]:
    """Read ROS 2 params files (read_params_file), later files overriding earlier ones.

    Returns:
        The sections of every file merged in order.
    Raises:
        ParameterError: as read_params_file.
    """
    sections: dict[str, dict[str, Any]] = {}
    for path in paths:
        for key, values in read_params_file(path).items():
            sections.setdefault(key, {}).update(values)
    return sections


def section_matches(key: str, node: str) -> bool:
    """Whether the params-file section key applies to a node named node, in any namespace."""
    return key in ('/**', node) or key.endswith('/' + node)


def node_parameters(sections: dict[str, dict], node: str) -> dict[str, Any]:
    """The parameters a node named ``node`` (in any namespace) receives from these sections."""
    merged: dict[str, Any] = {}
    for key, values in sections.items():
        if section_matches(key, node):
            merged.update(values)
    return merged


def require_section(sections: dict[str, dict], nodes: tuple[str, ...], where: str) -> None:
    """Refuse sections none of which is for one of nodes, listing the sections found.

    Raises:
        ParameterError: naming where the sections came from, the nodes and the sections.
    """
    if not any(section_matches(key, node) for key in sections for node in nodes):
        found = ', '.join(repr(k) for k in sections) or 'none'
        raise ParameterError(
            f'{where}: no section for {" or ".join(nodes)}; sections found: {found}; allowed: '
            + ' or '.join(f'{n}, /**/{n} or /**' for n in nodes))
