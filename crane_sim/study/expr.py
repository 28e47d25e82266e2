"""Constraints of a study: small arithmetic and comparisons of parameter names, never eval'd.

A constraint is one expression such as ``crane.initial_rope_length_m + 0.5 <
crane.initial_telescope_m`` or ``slew.peak_velocity[0] * 10 <= 3 and rope.model == 'elastic'``.
It is parsed with the ``ast`` module and walked node by node: only numbers, strings, parameter
names (dotted, optionally with a constant ``[index]``), + - * / ** and unary minus,
comparisons, and/or/not, and abs/min/max are allowed; anything else (calls, attributes of
objects, lambdas, comprehensions) is refused when the study is read, naming the construct.
"""
from __future__ import annotations

import ast
import math
import operator
from collections.abc import Callable, Mapping
from typing import Any

from crane_sim.errors import ParameterError

_BINARY: dict[type, Callable[[Any, Any], Any]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
    ast.Div: operator.truediv, ast.Pow: operator.pow, ast.Mod: operator.mod}
_COMPARE: dict[type, Callable[[Any, Any], bool]] = {
    ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge,
    ast.Eq: operator.eq, ast.NotEq: operator.ne}
_FUNCTIONS: dict[str, Callable[..., Any]] = {'abs': abs, 'min': min, 'max': max}


def parameter_name(node: ast.expr) -> str | None:
    """The dotted name (with a trailing ``[i]``) an expression node spells, or None."""
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = parameter_name(node.value)
        return None if base is None or '[' in base else f'{base}.{node.attr}'
    if isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Constant) \
            and isinstance(node.slice.value, int) and not isinstance(node.slice.value, bool):
        base = parameter_name(node.value)
        return None if base is None or '[' in base else f'{base}[{node.slice.value}]'
    return None


class Constraint:
    """One parsed constraint; ``holds(values)`` says whether a combination is kept."""

    def __init__(self, text: str) -> None:
        self.text = text
        try:
            tree = ast.parse(text, mode='eval')
        except SyntaxError as err:
            raise ParameterError(f'constraint {text!r}: not an expression ({err.msg})') from err
        self._tree = tree.body
        self.names: set[str] = set()
        self._check(self._tree)

    def _check(self, node: ast.expr) -> None:
        name = parameter_name(node)
        if name is not None:
            self.names.add(name)
            return
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float, str)):
            return
        children: list[ast.expr]
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            children = [node.left, node.right]
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd, ast.Not)):
            children = [node.operand]
        elif isinstance(node, ast.BoolOp):
            children = list(node.values)
        elif isinstance(node, ast.Compare) and all(type(op) in _COMPARE for op in node.ops):
            children = [node.left, *node.comparators]
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                and node.func.id in _FUNCTIONS and not node.keywords:
            children = list(node.args)
        else:
            raise ParameterError(
                f'constraint {self.text!r}: {ast.unparse(node)!r} is not allowed; allowed: '
                'numbers, parameter names, + - * / ** %, comparisons, and/or/not, abs/min/max')
        for child in children:
            self._check(child)

    def holds(self, values: Mapping[str, Any]) -> bool:
        """Evaluate on a combination: parameter name -> value (scalars, or lists indexed)."""
        return bool(self._eval(self._tree, values))

    def _eval(self, node: ast.expr, values: Mapping[str, Any]) -> Any:
        name = parameter_name(node)
        if name is not None:
            return _lookup(name, values, self.text)
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, ast.BinOp):
            return _BINARY[type(node.op)](self._eval(node.left, values),
                                          self._eval(node.right, values))
        if isinstance(node, ast.UnaryOp):
            operand = self._eval(node.operand, values)
            if isinstance(node.op, ast.Not):
                return not operand
            return -operand if isinstance(node.op, ast.USub) else +operand
        if isinstance(node, ast.BoolOp):
            results = (self._eval(v, values) for v in node.values)
            return all(results) if isinstance(node.op, ast.And) else any(results)
        if isinstance(node, ast.Compare):
            left = self._eval(node.left, values)
            for op, right_node in zip(node.ops, node.comparators):
                right = self._eval(right_node, values)
                if not _COMPARE[type(op)](left, right):
                    return False
                left = right
            return True
        assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
        return _FUNCTIONS[node.func.id](*(self._eval(a, values) for a in node.args))


def _lookup(name: str, values: Mapping[str, Any], text: str) -> Any:
    if name in values:
        return values[name]
    base, sep, index = name.partition('[')
    if sep and base in values:
        seq = values[base]
        i = int(index.rstrip(']'))
        if isinstance(seq, list) and -len(seq) <= i < len(seq):
            return seq[i]
        raise ParameterError(f'constraint {text!r}: {name} is out of range: {base} = {seq!r}')
    if name in ('inf', 'pi'):
        return math.inf if name == 'inf' else math.pi
    raise ParameterError(f'constraint {text!r}: unknown parameter {name}')
