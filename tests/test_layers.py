"""The package's layering: no import cycles between esm_lit's packages (counting imports inside functions too),
systems/ holds LightningModules only, and the Lightning-free runtime imports no Lightning.

Oracle: the import statements themselves, read with ``ast`` (nothing is imported to find them)."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "esm_lit"


def _modules() -> dict[str, Path]:
    out = {}
    for base, top in ((ROOT / "src", "esm_lit"), (ROOT, "data_modules")):
        for p in (base / top).rglob("*.py"):
            name = ".".join(p.relative_to(base).with_suffix("").parts)
            out[name[: -len(".__init__")] if name.endswith(".__init__") else name] = p
    return out


def _imports(name: str, path: Path) -> list[str]:
    """Every module name an import statement in ``path`` names (absolute, with ``from x import y`` as x and x.y)."""
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = pkg.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1])
                target = f"{base}.{node.module}" if node.module else base
            else:
                target = node.module or ""
            found += [target] + [f"{target}.{a.name}" for a in node.names]
    return found


def _package(module: str) -> str:
    """esm_lit.<package> (a top-level module counts as its own package), or data_modules."""
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == "esm_lit" else parts[0]


def package_graph() -> dict[str, set[str]]:
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        a = _package(name)
        graph.setdefault(a, set())
        for t in _imports(name, path):
            if t in mods and _package(t) != a:
                graph[a].add(_package(t))
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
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
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles_between_packages():
    graph = package_graph()
    assert "esm_lit.runtime" in graph and "esm_lit.systems" in graph  # the walk found the packages
    assert cycles(graph) == []


def test_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_runtime_imports_no_lightning():
    mods = _modules()
    for name, path in mods.items():
        if name.startswith(("esm_lit.runtime", "esm_lit.models", "esm_lit.checkpoints")) or name == "esm_lit.streaming":
            bad = [t for t in _imports(name, path) if t.split(".")[0] in ("lightning", "pytorch_lightning")]
            assert not bad, f"{path} imports {bad}"


@pytest.mark.parametrize("path", sorted((SRC / "systems").glob("*.py")), ids=lambda p: p.name)
def test_every_systems_file_defines_a_lightning_module(path):
    if path.name == "__init__.py":
        return
    import importlib
    import inspect

    import lightning as L

    module = importlib.import_module(f"esm_lit.systems.{path.stem}")
    own = [c for _, c in inspect.getmembers(module, inspect.isclass)
           if c.__module__ == module.__name__ and issubclass(c, L.LightningModule)]
    assert own, f"{path} defines no LightningModule"
