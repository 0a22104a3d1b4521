"""The shape of the house: dependencies run one way, no cycles, sans-IO cores, one name a class.

``dialect`` imports nothing of ours; ``estimator`` and ``planner`` only ``dialect`` (and not each
other); ``simulator`` those three; ``gcs`` may use everything and nothing imports ``gcs`` but
``gcs`` (tests and benchmarks aside). The sans-IO cores (the ``sans-io`` contract's sources) import
no sqlite3, asyncio, socket, zenoh, mavsdk or aiohttp, neither themselves nor through any module
of ours they import. The contracts live in ``pyproject.toml`` (``[tool.importlinter]``) and are
checked here by import-linter, in a child process so that its additions to ``sys.path`` stay out
of this one. Its layers contract says nothing of cycles between the modules of one package, and
its graph has no edge for the package faces Python runs before a module (``import a.b.c`` runs
``a/__init__.py`` and ``a/b/__init__.py`` first), so the same graph is also read here from the
source with :mod:`ast`: every import, at module level or inside a function, resolved to the
module it names, plus those faces. A class name is defined once in our packages, so that a name
in a traceback or a review says which class it is.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import tomllib
from collections import defaultdict, deque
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


def _imports(
    name: str, path: Path, modules: dict[str, Path], external: frozenset[str] = frozenset()
) -> list[tuple[str, int]]:
    """``(imported module, line)`` for every import of ours in the module ``name``.

    A top-level module named in ``external`` (``asyncio``) counts too, by that name."""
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
            elif resolved is None and target.split(".")[0] in external:
                found.append((target.split(".")[0], node.lineno))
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


def _sans_io_contract() -> tuple[list[str], frozenset[str]]:
    """The ``sans-io`` contract's source modules and forbidden modules, from ``pyproject.toml``."""
    config = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
    (contract,) = [c for c in config["tool"]["importlinter"]["contracts"] if c["id"] == "sans-io"]
    return contract["source_modules"], frozenset(contract["forbidden_modules"])


def _run_graph(modules: dict[str, Path], forbidden: frozenset[str]) -> dict[str, dict[str, int]]:
    """What running each module imports: its imports of ours and of ``forbidden``, and its faces.

    A face (an ancestor package's ``__init__``) is given line 0: no line of the module names it."""
    edges: dict[str, dict[str, int]] = defaultdict(dict)
    for name, path in modules.items():
        for target, line in _imports(name, path, modules, forbidden):
            edges[name].setdefault(target, line)
        parts = name.split(".")
        for i in range(1, len(parts)):
            if ".".join(parts[:i]) in modules:
                edges[name].setdefault(".".join(parts[:i]), 0)
    return edges


def _io_chains(
    sources: list[str],
    forbidden: frozenset[str],
    modules: dict[str, Path],
    edges: dict[str, dict[str, int]],
) -> dict[tuple[str, str], list[str]]:
    """The shortest chain from each source (a module or a package: all of it) to each forbidden
    module it reaches, by ``(source, forbidden)`` (a breadth-first walk of ``edges``)."""
    out: dict[tuple[str, str], list[str]] = {}
    for source in sources:
        came: dict[str, str | None] = {
            m: None for m in modules if m == source or m.startswith(source + ".")
        }
        queue = deque(sorted(came))
        while queue:
            v = queue.popleft()
            for w in sorted(edges.get(v, {})):
                if w in forbidden:
                    if (source, w) not in out:
                        chain, u = [w, v], came[v]
                        while u is not None:
                            chain.append(u)
                            u = came[u]
                        out[source, w] = chain[::-1]
                elif w not in came:
                    came[w] = v
                    queue.append(w)
    return out


def _class_names() -> dict[str, list[str]]:
    """``file:line`` of every class definition in our packages, by class name."""
    out: dict[str, list[str]] = defaultdict(list)
    for path in _modules().values():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.ClassDef):
                out[node.name].append(f"{path.relative_to(REPO)}:{node.lineno}")
    return out


def test_import_linter_contracts_are_kept() -> None:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    code = (
        "import sys; from importlinter.cli import lint_imports; "
        "sys.exit(lint_imports(config_filename='pyproject.toml', no_cache=True, no_logo=True))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, timeout=240
    )
    assert proc.returncode == 0, (
        f"import-linter: a contract is broken\n{proc.stdout}\n{proc.stderr}"
    )
    assert "4 kept, 0 broken" in proc.stdout, proc.stdout


def test_every_import_runs_with_the_direction() -> None:
    modules, edges = _graph()
    against = []
    for importer, targets in sorted(edges.items()):
        top = importer.split(".")[0]
        for target, line in sorted(targets.items()):
            other = target.split(".")[0]
            if other != top and other not in ALLOWED[top]:
                against.append(
                    f"{modules[importer].relative_to(REPO)}:{line}: {importer} imports {target}"
                )
    assert against == [], "imports against the direction:\n" + "\n".join(against)


def test_no_cycles_between_modules() -> None:
    modules, edges = _graph()
    assert len(modules) > 50  # the walk found the packages
    cycles = _cycles(sorted(modules), edges)
    lines = []
    for component in cycles:
        members = set(component)
        arrows = [
            f"  {a} -> {b} ({modules[a].relative_to(REPO)}:{edges[a][b]})"
            for a in component
            for b in sorted(edges.get(a, {}))
            if b in members
        ]
        lines.append(" <-> ".join(component) + "\n" + "\n".join(arrows))
    assert cycles == [], "import cycles:\n" + "\n".join(lines)


def test_the_cycle_check_sees_a_cycle() -> None:
    # The check itself: two modules that import each other, one of them from inside a function.
    edges = {"p.a": {"p.b": 1}, "p.b": {"p.c": 3}, "p.c": {"p.a": 9}, "p.d": {"p.a": 2}}
    assert _cycles(["p.a", "p.b", "p.c", "p.d"], edges) == [["p.a", "p.b", "p.c"]]
    modules = {"p": Path("p/__init__.py"), "p.a": Path("p/a.py"), "p.b": Path("p/b.py")}
    assert _resolve("p.a.thing", modules) == "p.a" and _resolve("p.zzz", modules) == "p"
    assert _resolve("numpy.linalg", modules) is None


def test_the_sans_io_cores_load_no_io_through_a_package_face() -> None:
    # import-linter follows the imports a module writes; Python also runs the faces above each
    # module it loads, and a face that imports its shell (gcs.standard once loaded MAVSDK and
    # asyncio for the core's gcs.standard.mission) brings I/O in by the side door.
    sources, forbidden = _sans_io_contract()
    modules = _modules()
    assert {"gcs.core", "dialect", "estimator", "planner"} <= set(
        sources
    ) and "asyncio" in forbidden
    missing = [s for s in sources if not any(m == s or m.startswith(s + ".") for m in modules)]
    assert missing == [], f"sans-io sources that are no module of ours: {missing}"
    chains = _io_chains(sources, forbidden, modules, _run_graph(modules, forbidden))
    found = [
        f"{source} loads {io}: " + " -> ".join(chain)
        for (source, io), chain in sorted(chains.items())
    ]
    assert found == [], "sans-IO modules that load I/O:\n" + "\n".join(found)


def test_the_io_check_sees_a_face() -> None:
    # The check itself: p.core imports q.pure, whose face q imports q.shell, which imports socket.
    modules = {
        m: Path(m.replace(".", "/") + ".py") for m in ("p", "p.core", "q", "q.pure", "q.shell")
    }
    edges = {
        "p.core": {"q.pure": 3},
        "q.pure": {"q": 0},
        "q": {"q.shell": 1},
        "q.shell": {"socket": 2},
    }
    assert _io_chains(["p"], frozenset({"socket"}), modules, edges) == {
        ("p", "socket"): ["p.core", "q.pure", "q", "q.shell", "socket"]
    }
    assert _io_chains(["q.pure"], frozenset({"sqlite3"}), modules, edges) == {}


def test_each_class_name_is_defined_once() -> None:
    names = _class_names()
    assert len(names) > 200  # the walk found the classes
    twice = {name: where for name, where in sorted(names.items()) if len(where) > 1}
    assert twice == {}, "class names defined more than once:\n" + "\n".join(
        f"  {name}: {', '.join(where)}" for name, where in twice.items()
    )


# Faces. Outside ``dialect/`` the dialect is read through its face (``import dialect as mav``),
# never through the generated module; and no module uses a private member (``_name``) that
# another module of ours defines: what a module shares it names without the underscore.

#: The code held to the private-member rule (tests may look inside what they test).
CODE = (*PACKAGES, "benchmarks")
#: Files outside ``dialect/`` that may import ``dialect._generated``, and why.
GENERATED_IMPORTERS = {
    "tests/dialect/test_generated.py": "tests the generated module itself (mavgen's bytes)",
}
#: (module, private name) uses allowed across modules, and why.
PRIVATE_ALLOWED: dict[tuple[str, str], str] = {}


def _sources(*tops: str) -> dict[str, tuple[str, str]]:
    """Every module under ``tops`` by dotted name: (its path from the repository, its source)."""
    out: dict[str, tuple[str, str]] = {}
    for top in tops:
        for path in sorted((REPO / top).rglob("*.py")):
            rel = path.relative_to(REPO)
            if rel.parts[:2] == ("dialect", "_generated"):
                continue
            parts = rel.with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = (rel.as_posix(), path.read_text())
    return out


def _is_private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _private_uses(sources: dict[str, str]) -> list[tuple[str, int, str]]:
    """(module, line, name) for each use of a private member that only other modules define:
    ``from m import _name`` of ours, or ``x._name`` where ``x`` is not ``self``/``cls``."""
    trees = {m: ast.parse(src) for m, src in sources.items()}
    defined: dict[str, set[str]] = defaultdict(set)
    for module, tree in trees.items():
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names = [node.name]
            elif isinstance(node, (ast.Attribute, ast.Name)) and isinstance(node.ctx, ast.Store):
                names = [node.attr if isinstance(node, ast.Attribute) else node.id]
            elif isinstance(node, (ast.arg, ast.keyword)):
                names = [node.arg] if node.arg else []  # set_defaults(_run=...) defines _run
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.asname or a.name.split(".")[0] for a in node.names]
            else:
                continue
            for name in filter(_is_private, names):
                defined[name].add(module)
    uses = []
    for module, tree in trees.items():
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (
                node.level or (node.module or "").split(".")[0] in (*PACKAGES, "benchmarks")
            ):
                uses += [(module, node.lineno, a.name) for a in node.names if _is_private(a.name)]
            elif (
                isinstance(node, ast.Attribute)
                and _is_private(node.attr)
                and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))
                and defined.get(node.attr)
                and module not in defined[node.attr]
            ):
                uses.append((module, node.lineno, node.attr))
    return uses


def test_only_the_dialect_imports_its_generated_module() -> None:
    offenders = []
    for rel, src in _sources(*PACKAGES, "benchmarks", "tests").values():
        if rel.startswith("dialect/") or rel in GENERATED_IMPORTERS:
            continue
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                targets = [node.module, *(f"{node.module}.{a.name}" for a in node.names)]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            if any(t.startswith("dialect._generated") for t in targets):
                offenders.append(f"{rel}:{node.lineno}")
    assert not offenders, f"import dialect as mav (the face), not dialect._generated: {offenders}"


def test_the_face_has_every_name_the_tree_asks_of_it() -> None:
    import dialect

    exported = set(dialect.__all__) | {p.stem for p in (REPO / "dialect").glob("*.py")}
    missing = []
    for rel, src in _sources(*PACKAGES, "benchmarks", "tests").values():
        tree = ast.parse(src)
        aliases = {
            a.asname or a.name
            for n in ast.walk(tree)
            if isinstance(n, ast.Import)
            for a in n.names
            if a.name == "dialect"
        }
        missing += [
            f"{rel}:{n.lineno} {n.attr}"
            for n in ast.walk(tree)
            if isinstance(n, ast.Attribute)
            and isinstance(n.value, ast.Name)
            and n.value.id in aliases
            and n.attr not in exported
            and not n.attr.startswith("__")
        ]
    assert not missing, f"add these to dialect/__init__.py's tuples: {missing}"


def test_the_face_is_lazy_and_every_name_resolves() -> None:
    # A fresh interpreter: estimator and planner must not load the 26k-line generated module.
    code = (
        "import sys, estimator, planner, dialect\n"
        "assert 'dialect._generated.oceano' not in sys.modules, 'the face loaded it eagerly'\n"
        "values = [getattr(dialect, n) for n in dialect.__all__]\n"
        "assert dialect.MAVLink is dialect.pymavlink_module().MAVLink\n"
        "print(len(values))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stderr
    import dialect

    assert int(out.stdout) == len(dialect.__all__)


def test_no_module_uses_another_modules_private_members() -> None:
    sources = {m: src for m, (_, src) in _sources(*CODE).items()}
    uses = [
        f"{m}:{line} {name}"
        for m, line, name in _private_uses(sources)
        if (m, name) not in PRIVATE_ALLOWED
    ]
    assert not uses, f"give these a public name (or a public method): {uses}"


def test_the_private_member_check_sees_a_use() -> None:
    sources = {
        "gcs.a": "class A:\n    def _hidden(self):\n        return self._hidden\n",
        "gcs.b": "from gcs.a import A\nA()._hidden()\n",
        "gcs.c": "from gcs.a import _hidden\n",
        "gcs.d": "class D:\n    def _hidden(self): ...\nD()._hidden()\n",
    }
    assert sorted(_private_uses(sources)) == [("gcs.b", 2, "_hidden"), ("gcs.c", 1, "_hidden")]


# -- each fact once ------------------------------------------------------------------------------
# The units and conventions of dialect/units.py (degrees x 1e7, compass <-> ENU, gravity, the
# radio's framing) and the vessel-id arithmetic of gcs/vessel_id.py are written there only. The
# check reads tokens, not text, so words in docstrings and comments ("1e-7 degrees") are free.

#: Where each fact is written, and may be.
FACT_HOMES = ("dialect/units.py", "gcs/vessel_id.py")


def _fact_sites(path: Path) -> list[str]:
    """``line: what`` for every by-hand unit, convention or vessel-id arithmetic in ``path``."""
    import io
    import tokenize

    skip = (
        tokenize.COMMENT,
        tokenize.NL,
        tokenize.NEWLINE,
        tokenize.INDENT,
        tokenize.DEDENT,
        tokenize.STRING,
    )
    toks = [
        t
        for t in tokenize.generate_tokens(io.StringIO(path.read_text()).readline)
        if t.type not in skip
    ]
    out = []
    for i, t in enumerate(toks):
        before = toks[i - 1].string if i else ""
        after = toks[i + 1].string if i + 1 < len(toks) else ""
        near = (before, after)
        if t.type == tokenize.NUMBER:
            value = ast.literal_eval(t.string)  # 0x3F, 1_000 and 2j too
            if value in (1e7, 1e-7) and ("*" in near or "/" in near):
                out.append(
                    f"{t.start[0]}: degrees x 1e7 by hand (dialect.units.deg_to_e7 / e7_to_deg)"
                )
            elif value in (9.80665, 9.81):
                out.append(f"{t.start[0]}: gravity by hand (dialect.units.G_MPS2)")
            elif value == 9600:
                out.append(f"{t.start[0]}: the radio's baud by hand (dialect.units.BAUD)")
            elif (
                value == 2
                and before == "/"
                and after == "-"
                and i >= 2
                and toks[i - 2].string == "pi"
            ):
                out.append(
                    f"{t.start[0]}: compass <-> ENU by hand "
                    "(dialect.units.compass_rad / enu_from_compass)"
                )
        elif t.type == tokenize.NAME and t.string == "STRIDE":
            in_divmod = before == "," and any(
                toks[j].string == "divmod" for j in range(max(0, i - 6), i)
            )
            if in_divmod or {"*", "/", "//", "%", "+", "-"} & set(near):
                out.append(f"{t.start[0]}: vessel-id arithmetic by hand (gcs.vessel_id)")
    return out


def test_each_fact_is_written_once() -> None:
    sites = []
    for package in (*PACKAGES, "benchmarks"):
        for path in sorted((REPO / package).rglob("*.py")):
            rel = path.relative_to(REPO).as_posix()
            if rel in FACT_HOMES or rel.startswith("dialect/_generated/"):
                continue
            sites += [f"{rel}:{s}" for s in _fact_sites(path)]
    assert sites == [], "facts written by hand (use their one module):\n" + "\n".join(sites)


def test_the_fact_check_sees_each_fact(tmp_path: Path) -> None:
    # The check itself: one of each by-hand fact is seen, the same words in a docstring are not.
    src = tmp_path / "m.py"
    src.write_text(
        '"""1e-7 degrees, 9.81, STRIDE * 2"""\n'
        "a = lat * 1e7\nb = x * 1e-7\ng = 9.80665\nh = (math.pi / 2 - yaw) % tau\n"
        "n = vid // STRIDE\nm, s = divmod(vid, STRIDE)\nr = 9600\n"
        "ok = STRIDE\ntol = dict(atol=1e-7)\n"
    )
    assert [s.split(":")[0] for s in _fact_sites(src)] == ["2", "3", "4", "5", "6", "7", "8"]


def test_the_service_only_composes() -> None:
    # gcs/service/shell.py is the shell over its collaborators (gcs/service/, gcs/mesh/): it had
    # grown to eight jobs in 642 lines; a shell that only composes fits in 250.
    service = REPO / "gcs" / "service" / "shell.py"
    lines = len(service.read_text(encoding="utf-8").splitlines())
    assert 50 < lines <= 250, (
        f"{service.relative_to(REPO)}: {lines} lines (at most 250: one job, one module)"
    )


#: The longest a module of ours may be (lines): past it a module holds more than one job.
MAX_MODULE_LINES = 700


def test_no_module_is_over_the_house_limit() -> None:
    long = []
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            rel = path.relative_to(REPO).as_posix()
            if rel.startswith("dialect/_generated/"):
                continue
            n = len(path.read_text(encoding="utf-8").splitlines())
            if n > MAX_MODULE_LINES:
                long.append(f"{rel}: {n} lines")
    assert long == [], f"modules over {MAX_MODULE_LINES} lines (split them by job):\n" + "\n".join(
        long
    )
