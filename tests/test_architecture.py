"""The shape of the house: dependencies run one way, and no module imports itself in a circle.

``dialect`` imports nothing of ours; ``estimator`` and ``planner`` only ``dialect`` (and not each
other); ``simulator`` those three; ``gcs`` may use everything and nothing imports ``gcs`` but
``gcs`` (tests and benchmarks aside). The contracts live in ``pyproject.toml``
(``[tool.importlinter]``) and are checked here by import-linter, in a child process so that its
additions to ``sys.path`` stay out of this one. Its layers contract says nothing of cycles
between the modules of one package, so the same graph is also read here from the source with
:mod:`ast`: every import, at module level or inside a function, resolved to the module it names.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("dialect", "estimator", "planner", "simulator", "gcs")
#: What each package may import of ours (besides itself).
ALLOWED = {
    "dialect": set(),
    "estimator": {"dialect"},
    "planner": {"dialect"},
    "simulator": {"dialect", "estimator", "planner"},
    "gcs": {"dialect", "estimator", "planner", "simulator"},
}
#: mavgen's output: generated, never edited by hand, not ours to shape.
EXCLUDED = ("dialect._generated",)


def _modules() -> dict[str, Path]:
    """Every module of our packages by dotted name (a package by its own name)."""
    out: dict[str, Path] = {}
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            parts = path.relative_to(REPO).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            name = ".".join(parts)
            if not any(name == ex or name.startswith(ex + ".") for ex in EXCLUDED):
                out[name] = path
    return out


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The deepest module of ours that ``name`` (a dotted import target) lies in."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in modules:
            return candidate
        parts.pop()
    return None


def _imports(name: str, path: Path, modules: dict[str, Path]) -> list[tuple[str, int]]:
    """``(imported module, line)`` for every import of ours in the module ``name``."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    found: list[tuple[str, int]] = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                stem = ".".join(base + ([node.module] if node.module else []))
            else:
                stem = node.module or ""
            # ``from a import b`` names the module a.b when there is one, else something in a.
            targets = [f"{stem}.{alias.name}" for alias in node.names]
        for target in targets:
            resolved = _resolve(target, modules)
            if resolved is not None and resolved != name:
                found.append((resolved, node.lineno))
    return found


def _graph() -> tuple[dict[str, Path], dict[str, dict[str, int]]]:
    modules = _modules()
    edges: dict[str, dict[str, int]] = defaultdict(dict)
    for name, path in modules.items():
        for target, line in _imports(name, path, modules):
            edges[name].setdefault(target, line)
    return modules, edges


def _cycles(nodes: list[str], edges: dict[str, dict[str, int]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, {}):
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

    for v in nodes:
        if v not in index:
            visit(v)
    return out


def test_import_linter_contracts_are_kept() -> None:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    code = ("import sys; from importlinter.cli import lint_imports; "
            "sys.exit(lint_imports(config_filename='pyproject.toml', no_cache=True, no_logo=True))")
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=240)
    assert proc.returncode == 0, f"import-linter: a contract is broken\n{proc.stdout}\n{proc.stderr}"
    assert "3 kept, 0 broken" in proc.stdout, proc.stdout


def test_every_import_runs_with_the_direction() -> None:
    modules, edges = _graph()
    against = []
    for importer, targets in sorted(edges.items()):
        top = importer.split(".")[0]
        for target, line in sorted(targets.items()):
            other = target.split(".")[0]
            if other != top and other not in ALLOWED[top]:
                against.append(f"{modules[importer].relative_to(REPO)}:{line}: {importer} imports {target}")
    assert against == [], "imports against the direction:\n" + "\n".join(against)


def test_no_cycles_between_modules() -> None:
    modules, edges = _graph()
    assert len(modules) > 50  # the walk found the packages
    cycles = _cycles(sorted(modules), edges)
    lines = []
    for component in cycles:
        members = set(component)
        arrows = [f"  {a} -> {b} ({modules[a].relative_to(REPO)}:{edges[a][b]})"
                  for a in component for b in sorted(edges.get(a, {})) if b in members]
        lines.append(" <-> ".join(component) + "\n" + "\n".join(arrows))
    assert cycles == [], "import cycles:\n" + "\n".join(lines)


def test_the_cycle_check_sees_a_cycle() -> None:
    # The check itself: two modules that import each other, one of them from inside a function.
    edges = {"p.a": {"p.b": 1}, "p.b": {"p.c": 3}, "p.c": {"p.a": 9}, "p.d": {"p.a": 2}}
    assert _cycles(["p.a", "p.b", "p.c", "p.d"], edges) == [["p.a", "p.b", "p.c"]]
    modules = {"p": Path("p/__init__.py"), "p.a": Path("p/a.py"), "p.b": Path("p/b.py")}
    assert _resolve("p.a.thing", modules) == "p.a" and _resolve("p.zzz", modules) == "p"
    assert _resolve("numpy.linalg", modules) is None


def test_the_service_only_composes() -> None:
    # gcs/service.py is the shell over its collaborators (gcs/service_*.py, gcs/mesh/): it had
    # grown to eight jobs in 642 lines; a shell that only composes fits in 250.
    service = REPO / "gcs" / "service.py"
    lines = len(service.read_text(encoding="utf-8").splitlines())
    assert 50 < lines <= 250, f"{service.relative_to(REPO)}: {lines} lines (at most 250: give a job its own module)"
