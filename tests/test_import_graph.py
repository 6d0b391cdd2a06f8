"""rfl's module-level imports form no circle, between modules or between its packages."""

from __future__ import annotations

import ast
from pathlib import Path

RFL = Path(__file__).resolve().parents[1] / "rfl"


def _modules() -> dict[str, Path]:
    out = {}
    for path in RFL.rglob("*.py"):
        parts = path.relative_to(RFL.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def import_graph() -> dict[str, set[str]]:
    """Module -> the rfl modules it imports at module level (not under TYPE_CHECKING, not
    inside functions: those run later and cannot make an import circle)."""
    modules = _modules()
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for module, path in modules.items():
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        for node in ast.parse(path.read_text()).body:
            nodes = [node]
            if isinstance(node, ast.If):
                if "TYPE_CHECKING" in ast.unparse(node.test):
                    continue
                nodes = node.body
            for n in nodes:
                targets = []
                if isinstance(n, ast.Import):
                    targets = [a.name for a in n.names]
                elif isinstance(n, ast.ImportFrom):
                    base = n.module or ""
                    if n.level:
                        parts = package.split(".")[: len(package.split(".")) - (n.level - 1)]
                        base = ".".join([*parts, base] if base else parts)
                    targets = [f"{base}.{a.name}" for a in n.names] + [base]
                for target in targets:
                    resolved = _resolve(target, modules) if target.startswith("rfl") else None
                    if resolved and resolved != module:
                        graph[module].add(resolved)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in list(graph):
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_circle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_module_imports_itself_through_others():
    graph = import_graph()
    assert "rfl.learn.batch" in graph["rfl.learn.trainer"]  # the imports are read at all
    assert sum(len(targets) for targets in graph.values()) > 100
    assert cycles(graph) == []


def test_no_package_imports_itself_through_others():
    packages: dict[str, set[str]] = {}
    for module, targets in import_graph().items():
        a = ".".join(module.split(".")[:2])
        packages.setdefault(a, set()).update(
            b for b in (".".join(t.split(".")[:2]) for t in targets) if b != a
        )
    assert cycles(packages) == []


def test_the_controller_does_not_import_the_simulation():
    graph = import_graph()
    assert not [(m, t) for m, ts in graph.items() if m.startswith("rfl.control") for t in ts
                if t.startswith("rfl.sim")]  # fmt: skip
