"""The import graph of the ``ross`` package has no cycle.

Every ``import`` / ``from ... import`` statement counts, at module level and inside functions
alike (a deferred import only hides a cycle, it does not remove it); only imports under
``if TYPE_CHECKING:`` are left out, since they never run. ``from pkg import name`` is an edge
to ``pkg.name`` when that is a module, else to ``pkg`` (whose ``__init__`` runs). The implicit
import of a module's parent packages is not an edge.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROSS = Path(__file__).resolve().parents[1] / "ross"


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(ROSS.rglob("*.py")):
        parts = list(path.relative_to(ROSS.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(tree: ast.AST) -> list[ast.Import | ast.ImportFrom]:
    """Import statements anywhere in ``tree`` except under ``if TYPE_CHECKING:``."""
    found, todo = [], [tree]
    while todo:
        node = todo.pop()
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            todo.extend(node.orelse)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            found.append(node)
        todo.extend(ast.iter_child_nodes(node))
    return found


def import_graph() -> dict[str, set[str]]:
    """``module -> modules of ross it imports`` over every ``ross/**/*.py``."""
    modules = _modules()

    def known(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {m: set() for m in modules}
    for mod, path in modules.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for node in _imports(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [known(a.name) for a in node.names]
            else:
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                targets = [known(f"{base}.{a.name}") if f"{base}.{a.name}" in modules else known(base)
                           for a in node.names]
            graph[mod].update(t for t in targets if t is not None and t != mod)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as ``[a, b, ..., a]``, or None when it is acyclic (iterative DFS)."""
    state: dict[str, int] = {}  # 1 = on the current path, 2 = done
    for root in sorted(graph):
        if root in state:
            continue
        path, iters = [root], [iter(sorted(graph[root]))]
        state[root] = 1
        while path:
            nxt = next(iters[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                iters.pop()
            elif state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            elif nxt not in state:
                state[nxt] = 1
                path.append(nxt)
                iters.append(iter(sorted(graph[nxt])))
    return None


def test_find_cycle_sees_a_cycle_and_a_dag() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_graph_sees_deferred_and_relative_imports() -> None:
    graph = import_graph()
    assert "ross.sim.config" in graph["ross.sim.preview"]
    assert "ross.sim" in graph["ross.datasets.labelgen.prepare"]  # `from ross.sim import generate`, in a function
    assert len(graph) > 50


def test_ross_import_graph_is_acyclic() -> None:
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle in ross: " + " -> ".join(cycle)
