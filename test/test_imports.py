"""The import graph of crane_sim has no circle: every import statement counts, at the top of a
module or inside a function, a class or a try block."""
from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / 'crane_sim'


def modules() -> dict[str, Path]:
    """Every module of crane_sim by dotted name (a package by its own name)."""
    found = {}
    for path in PACKAGE.rglob('*.py'):
        parts = path.relative_to(PACKAGE.parent).with_suffix('').parts
        if parts[-1] == '__init__':
            parts = parts[:-1]
        found['.'.join(parts)] = path
    return found


def imports(name: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The crane_sim modules that the module name (at path) imports, anywhere in it."""
    package = name if path.name == '__init__.py' else name.rsplit('.', 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                anchor = package.split('.')[:len(package.split('.')) - node.level + 1]
                base = '.'.join(anchor + ([base] if base else []))
            # `from a import b` imports the module a.b when there is one, else a.
            targets = [f'{base}.{a.name}' if f'{base}.{a.name}' in known else base
                       for a in node.names]
        else:
            continue
        out.update(t for t in targets if t in known and t != name)
    return out


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return found





def test_the_import_graph_has_no_circle() -> None:
    known = modules()
    graph = {name: imports(name, path, known) for name, path in known.items()}
    assert len(graph) > 50 and 'crane_sim.model.registry' in graph['crane_sim.model.stability']
    assert circles(graph) == []


def test_a_circle_is_found_and_imports_inside_functions_count(tmp_path: Path) -> None:
    """The check itself: a circle through three modules; an import inside a function (and a
    relative one) is an edge."""
    assert circles({'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': set()}) == [['a', 'b', 'c']]
    path = tmp_path / 'b.py'
    path.write_text('def f():\n    from crane_sim.model import params\n'
                    'class C:\n    from .model import schema\n')
    known = {'crane_sim.b': path, 'crane_sim.model': path, 'crane_sim.model.params': path,
             'crane_sim.model.schema': path}
    assert imports('crane_sim.b', path, known) == {'crane_sim.model.params',
                                                   'crane_sim.model.schema'}


def test_bag_is_the_generic_layer() -> None:
    """crane_sim.bag (rosbag2 with MCAP) knows nothing of the crane: it imports only itself,
    the error hierarchy, the time units and the output-path check (which imports only the
    errors); a run as the contract's bag is crane_sim.runs."""
    known = modules()
    for name, path in known.items():
        if name.startswith('crane_sim.bag'):
            assert imports(name, path, known) <= {m for m in known if m.startswith(
                'crane_sim.bag')} | {'crane_sim.errors', 'crane_sim.timebase', 'crane_sim',
                                     'crane_sim.output_path'}, name
