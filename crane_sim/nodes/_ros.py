"""Helpers shared by crane_sim's nodes: parameters declared from the schema tables, main().

The nodes declare their ROS parameters from crane_sim.model.schema (name, type, default,
description with unit and allowed values), read them back as the flat dotted mapping that
DynamicsParams.from_parameters and DutyCycle.from_parameters check, and refuse names that a
params file gives but no table knows (rclpy would otherwise ignore a misspelt name silently).
"""
from __future__ import annotations

import math
import os
import re
import sys
import warnings
from collections.abc import Callable, Iterable
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import ParameterException, ParameterUninitializedException
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from crane_sim.errors import CraneSimError, ParameterError, ParamsFileWarning, TippingError
from crane_sim.model.schema import EXECUTORS, ParamSpec
from crane_sim.params_file import read_params_file

_TYPES = {
    'bool': (ParameterType.PARAMETER_BOOL, Parameter.Type.BOOL),
    'int': (ParameterType.PARAMETER_INTEGER, Parameter.Type.INTEGER),
    'float': (ParameterType.PARAMETER_DOUBLE, Parameter.Type.DOUBLE),
    'str': (ParameterType.PARAMETER_STRING, Parameter.Type.STRING),
    'float_array': (ParameterType.PARAMETER_DOUBLE_ARRAY, Parameter.Type.DOUBLE_ARRAY),
    'int_array': (ParameterType.PARAMETER_INTEGER_ARRAY, Parameter.Type.INTEGER_ARRAY),
    'str_array': (ParameterType.PARAMETER_STRING_ARRAY, Parameter.Type.STRING_ARRAY),
}

TOPIC_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""QoS of every topic the nodes publish and of crane/command: reliable, 100 messages deep."""

# Declared by rclpy itself or by every node.
_ALWAYS_KNOWN = frozenset({'use_sim_time', 'start_type_description_service'})


def descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of a schema entry: its type, and its unit and range as text."""
    unit = f' [{spec.unit}]' if spec.unit else ''
    return ParameterDescriptor(
        name=spec.name, type=_TYPES[spec.kind][0],
        description=f'{spec.description}{unit}',
        additional_constraints=spec.allowed())


def declare(node: Node, specs: Iterable[ParamSpec]) -> None:
    """Declare every parameter of a schema table on node, with its default and descriptor.

    Raises:
        ParameterError: an override (params file or -p) of the wrong type, naming the
            parameter, the value given, the unit and what is allowed; or a name no table knows.
    """
    specs = tuple(specs)
    for spec in specs:
        default: Any = spec.default
        if isinstance(default, list) and not default:
            # rclpy cannot type an empty list: declare the type, read None back as [].
            default = _TYPES[spec.kind][1]
        try:
            node.declare_parameter(spec.name, default, descriptor(spec))
        except ParameterException as err:
            given = _override(node, spec.name)
            unit = f' {spec.unit}' if spec.unit else ''
            hint = ' (write a double with a decimal point, e.g. 1.0)' if 'float' in spec.kind \
                else ''
            raise ParameterError(
                f'{node.get_name()}: parameter {spec.name} = {given!r}{unit}: wrong type{hint}; '
                f'allowed: {spec.allowed()}') from err
    refuse_unknown(node, {spec.name for spec in specs})


def refuse_unknown(node: Node, known: set[str]) -> None:
    """Refuse parameter overrides no table knows, unreadable params files, and params files
    none of which has a section for node (a file for other nodes only is ignored, as in ROS,
    when another file configures node).

    Raises:
        ParameterError: naming the unknown parameter and its value, listing the known ones; or
            naming the params file and the sections it holds.
    """
    fqn = node.get_fully_qualified_name()
    files = params_files(argv())
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter('always', ParamsFileWarning)
        found = {path: read_params_file(path) for path in files}
    for warning in said:
        if issubclass(warning.category, ParamsFileWarning):
            node.get_logger().warning(str(warning.message))
    if files and not any(section_applies(k, fqn) for sections in found.values() for k in sections):
        listed = '; '.join(f'{path}: {", ".join(repr(k) for k in sections)}'
                           for path, sections in found.items())
        raise ParameterError(
            f'{node.get_name()}: no params file has a section for {fqn} (sections found: '
            f'{listed}); allowed: {node.get_name()}, /**/{node.get_name()}, {fqn} or /**')
    unknown = sorted(set(_overrides(node)) - known - _ALWAYS_KNOWN)
    if unknown:
        raise ParameterError(
            f'{node.get_name()}: unknown parameter {unknown[0]} = '
            f'{_override(node, unknown[0])!r}; known: ' + ', '.join(sorted(known)))


def make_executor(node: Node, name: str) -> Executor:
    """The executor the parameter `executor` names (schema.EXECUTORS), serving node.

    Raises:
        ParameterError: an executor this rclpy lacks (rclpy.experimental.EventsExecutor came
            with Jazzy), with the reason; it is never replaced by another silently.
    """
    if name == 'single_threaded':
        executor: Executor = SingleThreadedExecutor(context=node.context)
    elif name == 'events':
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError as err:
            raise ParameterError(
                f'{node.get_name()}: parameter executor = {name!r}: this rclpy has no '
                f'rclpy.experimental.EventsExecutor ({err}); allowed: single_threaded') from err
        executor = EventsExecutor(context=node.context)
    else:   # the schema's check refuses it first
        raise ParameterError(f'{node.get_name()}: parameter executor = {name!r}; allowed: '
                             + ', '.join(EXECUTORS))
    executor.add_node(node)
    return executor


SPIN_SLICE_S = 0.1
"""spin() serves callbacks in slices of at most this long, s: between them Python handles a
signal (EventsExecutor.spin() holds the interpreter in C++, deaf to SIGINT and SIGTERM)."""


def spin(node: Node) -> None:
    """Spin node on the executor make_executor gave it, until shutdown."""
    executor = node.executor
    assert executor is not None, 'make_executor(node, ...) first'
    while rclpy.ok(context=node.context):
        executor.spin_once(timeout_sec=SPIN_SLICE_S)


AT_START_ONLY = frozenset({'executor'})
"""Parameters of the schema tables read at start only: a live change is refused."""


def refuse_fixed(params: list[Parameter]) -> str:
    """Why a live change of parameters read at start only is refused ('' if none is set)."""
    named = [p for p in params if p.name in AT_START_ONLY]
    return '; '.join(f'parameter {p.name} = {p.value!r}: read at start only; allowed: at start'
                     ' (restart the node to change it)' for p in named)


def check_single_commander(node: Node, topic: str) -> None:
    """Stop (CraneSimError) if another node publishes topic (crane/command, resolved in node's
    namespace): one commander at a time, the others named."""
    others = sorted({f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                     if i.node_name != '_NODE_NAME_UNKNOWN_'
                     else 'a node not yet discovered by name'
                     for i in node.get_publishers_info_by_topic(node.resolve_topic_name(topic))
                     if i.node_name != node.get_name()})
    if others:
        raise CraneSimError(f'another commander publishes {topic} ({", ".join(others)}): one '
                            'commander at a time; stopping')


_ARGV: list[str] = []
"""The command line run_main gave rclpy.init (empty: sys.argv)."""


def argv() -> list[str]:
    """The node's command line: what run_main gave rclpy.init, else sys.argv."""
    return _ARGV or sys.argv


def params_files(argv: list[str]) -> list[str]:
    """The --params-file arguments inside --ros-args ... [--] of a command line."""
    files, inside = [], False
    for i, arg in enumerate(argv):
        if arg == '--ros-args':
            inside = True
        elif arg == '--':
            inside = False
        elif inside and arg == '--params-file' and i + 1 < len(argv):
            files.append(argv[i + 1])
    return files


def section_applies(key: str, fqn: str) -> bool:
    """Whether a params-file section key (``/**``, ``/**/name``, ``/ns/*/name``, ``name``)
    applies to the node of fully qualified name fqn, as rcl matches it: ``**`` stands for any
    number of namespace levels, ``*`` for one; a key without a leading slash is absolute."""
    pattern = [t for t in key.strip('/').split('/') if t]
    tokens = [t for t in fqn.strip('/').split('/') if t]

    def match(i: int, j: int) -> bool:
        if i == len(pattern):
            return j == len(tokens)
        if pattern[i] == '**':
            return any(match(i + 1, k) for k in range(j, len(tokens) + 1))
        return j < len(tokens) and pattern[i] in ('*', tokens[j]) and match(i + 1, j + 1)
    return match(0, 0)


def _overrides(node: Node) -> dict[str, Parameter]:
    # rclpy keeps the params-file and -p values here; there is no public accessor in Jazzy.
    return dict(getattr(node, '_parameter_overrides', {}) or {})


def _override(node: Node, name: str) -> Any:
    param = _overrides(node).get(name)
    return None if param is None else param.value


def plain(value: Any) -> Any:
    """A parameter value as the schema expects it: lists for arrays, [] for an unset array."""
    if value is None:
        return []
    if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
        return list(value)
    return value


def read(node: Node, specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """The current values of a table's parameters as a flat dotted mapping."""
    values = {}
    for spec in specs:
        try:
            values[spec.name] = plain(node.get_parameter(spec.name).value)
        except ParameterUninitializedException:   # an empty array, declared by its type
            values[spec.name] = []
    return values


def candidate(current: dict[str, Any], params: list[Parameter]) -> dict[str, Any]:
    """current overlaid with the parameters being set (an on-set callback's list)."""
    merged = dict(current)
    for param in params:
        merged[param.name] = plain(param.value)
    return merged


def plain_arguments(argv: list[str]) -> list[str]:
    """The arguments of a command line (argv[0] left out) outside --ros-args ... [--]."""
    plain, inside = [], False
    for arg in argv[1:]:
        if arg == '--ros-args':
            inside = True
        elif arg == '--' and inside:
            inside = False
        elif not inside:
            plain.append(arg)
    return plain


def usage(executable: str, doc: str, parameters: str) -> str:
    """The --help text of a node: how to run it, what it does, its parameters.

    Args:
        executable: the console script's name (dynamics, recorder, ...).
        doc: the node module's docstring (its first paragraph is shown).
        parameters: the parameters, one per line, or where they are described.
    """
    module = f'crane_sim.nodes.{executable}'
    summary = doc.strip().split('\n\n')[0]
    return (f'usage: python -m {module} [-h] [--ros-args [--params-file FILE] '
            f'[-p NAME:=VALUE] [-r FROM:=TO] ...]\n'
            f'   or: ros2 run crane_sim {executable} ... (after colcon build, where ros2 '
            'exists)\n\n'
            f'{summary}\n\n'
            '-h, --help: print this and exit. Every other argument goes inside --ros-args.\n\n'
            f'{parameters}\n')


def spec_lines(specs: Iterable[ParamSpec]) -> str:
    """A schema table as text, one parameter a line: name, type, default, unit, allowed,
    description."""
    return '\n'.join(
        f'  {spec.name} ({spec.kind}, default {spec.default!r}'
        f'{", " + spec.unit if spec.unit else ""}; {spec.allowed()}): {spec.description}'
        for spec in specs)


def option_lines(options: type[Any]) -> str:
    """An options dataclass's parameters as text, one a line: name, type, default and the
    meaning its docstring's Attributes section gives."""
    meaning: dict[str, str] = {}
    name = ''
    for line in (options.__doc__ or '').split('Attributes:')[-1].splitlines():
        found = re.match(r'\s{8}(\w+): (.*)', line)
        if found:
            name, meaning[found[1]] = found[1], found[2]
        elif name and line.startswith(' ' * 12):
            meaning[name] += ' ' + line.strip()
    fields = options.__dataclass_fields__
    return '\n'.join(
        f'  {n} ({"str[]" if n == "topics" else type(f.default).__name__}, default '
        f'{f.default!r}): {meaning.get(n, "")}' for n, f in fields.items())


def run_main(make_node: Callable[[], Node], args: list[str] | None,
             spin: Callable[[Node], None] | None = None, *, label: str = 'error',
             help_text: str = '') -> int:
    """Jazzy's main(): init, build the node, spin, shut down; a CraneSimError ends it cleanly.

    `-h` or `--help` prints help_text and returns 0 before anything starts; any other
    argument outside --ros-args is refused (exit code 2). A bad parameter (or any
    CraneSimError raised while the node is built) is printed to stderr as one line, without a
    traceback, and the exit code is 2.

    Args:
        make_node: builds the node (after rclpy.init).
        args: command-line arguments (None: sys.argv).
        spin: how to run the node (default rclpy.spin).
        label: what the one-line error starts with.
        help_text: the node's usage (see usage()).
    Returns:
        The exit code: 0; 1 after a TippingError (the crane tipped: the run failed); 2 after
        another CraneSimError or an unknown argument.
    """
    # DDS stays on loopback unless the user says otherwise (SUBNET reaches other machines).
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    _ARGV[:] = list(sys.argv if args is None else args)
    plain = plain_arguments(_ARGV)
    if plain and plain[0] in ('-h', '--help'):
        print(help_text, end='', flush=True)
        return 0
    if plain:
        print(f'{label}: unknown argument {plain[0]!r}: a node takes its parameters as '
              '--ros-args -p NAME:=VALUE or --params-file FILE; see --help',
              file=sys.stderr, flush=True)
        return 2
    try:
        rclpy.init(args=args)
    except RCLError as err:   # e.g. a -p rule rcl cannot parse
        reason = ' '.join(str(err).split())
        print(f'{label}: invalid ROS arguments: {reason}', file=sys.stderr, flush=True)
        return 2
    node = None
    code = 0
    try:
        node = make_node()
        (spin or rclpy.spin)(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RCLError:
        if rclpy.ok():
            raise
        # A signal shut the context down while the node was publishing: a normal stop.
    except TippingError as err:   # the run failed (the crane tipped), not its input
        print(f'{label}: {err}', file=sys.stderr, flush=True)
        code = 1
    except CraneSimError as err:
        print(f'{label}: {err}', file=sys.stderr, flush=True)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def declare_options(node: Node, options: type[Any], arrays: tuple[str, ...] = ('topics',)) -> Any:
    """Declare one parameter per field of a frozen options dataclass and build it from them.

    Fields named in arrays are string arrays that may be left unset (an empty tuple); every
    other field takes its type and default from the dataclass; floats must be finite. The
    parameters are read-only: the options are read once, so a live change is refused.

    Raises:
        ParameterError: a value of the wrong type or not finite, an unknown parameter, or a
            params file none of which has a section for the node.
    """
    values: dict[str, Any] = {}
    for name, spec in options.__dataclass_fields__.items():
        # Read once, at start: a live change could not take effect, so rclpy refuses it.
        fixed = ParameterDescriptor(name=name, read_only=True, additional_constraints=(
            'read at start only: restart the node to change it'))
        if name in arrays:
            node.declare_parameter(name, Parameter.Type.STRING_ARRAY, fixed)
            try:
                values[name] = tuple(t for t in node.get_parameter(name).value if t)
            except ParameterUninitializedException:
                values[name] = ()
        else:
            try:
                values[name] = node.declare_parameter(name, spec.default, fixed).value
            except ParameterException as err:
                given = _override(node, name)
                raise ParameterError(
                    f'{node.get_name()}: parameter {name} = {given!r}: wrong type; allowed: a '
                    f'{type(spec.default).__name__} like {spec.default!r}') from err
            if isinstance(values[name], float) and not math.isfinite(values[name]):
                raise ParameterError(
                    f'{node.get_name()}: parameter {name} = {values[name]!r}: not finite; '
                    f'allowed: a finite number like {spec.default!r}')
    refuse_unknown(node, set(options.__dataclass_fields__))
    return options(**values)


def check_regex(name: str, pattern: str) -> None:
    """Refuse a parameter that is not a regular expression.

    Raises:
        ParameterError: naming the parameter, its value and the regex error.
    """
    try:
        re.compile(pattern)
    except re.error as err:
        raise ParameterError(f'{name} = {pattern!r} is not a regular expression: {err}') from err
