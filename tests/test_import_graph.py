"""The house drawn from the imports (issue 19): no import cycle between the modules of pde_search, app and
worker, and no arrow from the core up into the service. Read from the sources (every ``import`` and ``from
... import``, lazy ones inside functions included; those under ``if TYPE_CHECKING:`` left out), not from
what a process happens to load."""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("pde_search", "app", "worker")
#: the one arrow from the core into the service: ``pde-search serve`` starts it (pde_search/cli.py)
CORE_TO_SERVICE = {("pde_search.cli", "app.serve")}


def _modules() -> dict[str, tuple[Path, bool]]:
    out = {}
    for pkg in PACKAGES:
        for p in (ROOT / pkg).rglob("*.py"):
            if "__pycache__" in p.parts or "migrations" in p.parts:
                continue
            parts = list(p.relative_to(ROOT).with_suffix("").parts)
            is_pkg = parts[-1] == "__init__"
            out[".".join(parts[:-1] if is_pkg else parts)] = (p, is_pkg)
    return out


def import_graph() -> dict[str, set[str]]:
    """module -> the modules of PACKAGES it imports."""
    mods = _modules()
    edges: dict[str, set[str]] = {m: set() for m in mods}

    class Visitor(ast.NodeVisitor):
        def __init__(self, module: str, is_pkg: bool):
            self.module, self.is_pkg = module, is_pkg

        def visit_If(self, node: ast.If) -> None:
            t = node.test
            if getattr(t, "id", None) == "TYPE_CHECKING" or getattr(t, "attr", None) == "TYPE_CHECKING":
                for child in node.orelse:
                    self.visit(child)
                return
            self.generic_visit(node)

        def visit_Import(self, node: ast.Import) -> None:
            for a in node.names:
                if a.name in mods:
                    edges[self.module].add(a.name)

        def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
            if node.level:
                base = self.module.split(".") if self.is_pkg else self.module.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:
                name = f"{target}.{a.name}"
                dep = name if name in mods else target
                if dep in mods and dep != self.module:
                    edges[self.module].add(dep)

    for module, (path, is_pkg) in mods.items():
        Visitor(module, is_pkg).visit(ast.parse(path.read_text(), str(path)))
    return edges


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def test_the_reader_sees_a_cycle_and_a_lazy_import():
    """Control: the graph reader finds a cycle made of a top-level and a lazy import, and not one hidden
    under TYPE_CHECKING."""
    edges = {"a": {"b"}, "b": {"a"}, "c": set()}
    assert cycles(edges) == [["a", "b"]]
    graph = import_graph()
    assert "pde_search.model.prior" in graph["pde_search.model.fitness"]  # a lazy import inside a function
    assert "pde_search.model.problem" not in graph["pde_search.model.belief"]  # under TYPE_CHECKING only


def test_no_import_cycle():
    assert cycles(import_graph()) == []


def test_the_core_does_not_import_the_service():
    up = sorted((m, d) for m, deps in import_graph().items() if m.split(".")[0] == "pde_search"
                for d in deps if d.split(".")[0] in ("app", "worker"))
    assert set(up) <= CORE_TO_SERVICE, up
