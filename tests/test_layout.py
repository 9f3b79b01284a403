"""The package's architecture as a test: no import cycle between modules, no upward
import between layers, no module over 800 lines.

Layers, lowest first (an import may go down or sideways, never up)::

    0 errors, _numba (the top-level modules)
    1 model/   2 audio/   3 schemes/   4 engine/ = presets/   5 studies/
    6 validate/ = batch/   7 cli/

``reissner_audio/__init__.py`` and ``__main__.py`` are the public face and may import
anything; nothing inside the package may import them back (``from .. import X``).
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = "reissner_audio"
ROOT = Path(__file__).resolve().parent.parent / PACKAGE
MAX_LINES = 800
#: rank of each subpackage; a module directly in the package (errors, _numba) ranks 0
RANKS = {"model": 1, "audio": 2, "schemes": 3, "engine": 4, "presets": 4, "studies": 5,
         "validate": 6, "batch": 6, "cli": 7}  # fmt: skip
FACE = {PACKAGE, f"{PACKAGE}.__main__"}
#: Modules being split on another branch (remove each name when its split is merged).
SPLIT_PENDING: set[str] = set()


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _resolve(name: str, known: dict[str, Path]) -> str | None:
    """The longest known module that ``name`` (a module or a module.attribute) names."""
    while name:
        if name in known:
            return name
        name = name.rpartition(".")[0]
    return None


def imports_of(mod: str, path: Path, known: dict[str, Path]) -> set[str]:
    """Every package module that ``mod`` imports, at module level or inside a function."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_pkg = path.name == "__init__.py"
    package = mod if is_pkg else mod.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            # ``from pkg import sub`` imports the submodule ``pkg.sub`` when there is one
            names = [f"{prefix}.{a.name}" for a in node.names] + [prefix]
            names = [n for n in names if _resolve(n, known) is not None]
            sub = {_resolve(n, known) for n in names[:-1]}
            if sub - {prefix}:
                names = names[:-1]  # the package itself is named only as a path to its submodules
        else:
            continue
        for n in names:
            if n == PACKAGE or n.startswith(PACKAGE + "."):
                target = _resolve(n, known)
                if target is not None and target != mod:
                    out.add(target)
    return out


def rank(mod: str) -> int:
    parts = mod.split(".")
    return RANKS[parts[1]] if len(parts) > 2 or (len(parts) == 2 and parts[1] in RANKS) else 0


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    known = modules()
    return {m: imports_of(m, p, known) for m, p in known.items()}


def test_every_subpackage_has_a_rank():
    subpackages = {p.parent.name for p in ROOT.glob("*/__init__.py")} - {"__pycache__"}
    assert subpackages <= set(RANKS), f"give {sorted(subpackages - set(RANKS))} a rank in tests/test_layout.py"


def test_the_graph_sees_lazy_and_relative_imports(graph):
    # engine/synth.py imports presets.loader inside a function, and everything imports errors
    assert f"{PACKAGE}.presets.loader" in graph[f"{PACKAGE}.engine.synth"]
    assert f"{PACKAGE}.errors" in graph[f"{PACKAGE}.cli.main"]


def test_no_upward_import(graph):
    bad = []
    for mod, targets in graph.items():
        if mod in FACE:
            continue
        for t in sorted(targets):
            if t in FACE:
                bad.append(f"{mod} imports the public face {t}")
            elif rank(t) > rank(mod):
                bad.append(f"{mod} (layer {rank(mod)}) imports {t} (layer {rank(t)})")
    assert not bad, "upward imports:\n" + "\n".join(bad)


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles: list[list[str]] = []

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
                cycles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def test_no_import_cycle(graph):
    inner = {m: {t for t in ts if t not in FACE} for m, ts in graph.items() if m not in FACE}
    cycles = import_cycles(inner)
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_the_checks_catch_a_lazy_upward_import_and_a_cycle(tmp_path):
    known = {f"{PACKAGE}.model.beam": tmp_path / "beam.py", f"{PACKAGE}.engine.scene": tmp_path / "scene.py",
             f"{PACKAGE}.errors": tmp_path / "errors.py"}  # fmt: skip
    (tmp_path / "beam.py").write_text("def f():\n    from ..engine import scene\n    from ..errors import X\n")
    found = imports_of(f"{PACKAGE}.model.beam", tmp_path / "beam.py", known)
    assert found == {f"{PACKAGE}.engine.scene", f"{PACKAGE}.errors"}
    assert rank(f"{PACKAGE}.engine.scene") > rank(f"{PACKAGE}.model.beam") > rank(f"{PACKAGE}.errors")
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert import_cycles({"a": {"b"}, "b": set()}) == []


def test_no_module_over_800_lines():
    long = {m: n for m, p in modules().items()
            if (n := len(p.read_text().splitlines())) > MAX_LINES and m not in SPLIT_PENDING}
    assert not long, f"modules over {MAX_LINES} lines (split them): {long}"
