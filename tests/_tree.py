"""The tree in one page: a line per module of the packages, its path, its length in lines and its
docstring's first line (its first sentence's line: the first paragraph joined, cut to
:data:`WIDTH` characters), for the issue notes (``python -m tests._tree > tree.txt``).

The packages are :data:`PACKAGES`, walked in path order; ``dialect/_generated`` (mavgen's output,
no docstrings of ours) is left out. A module without a docstring says so, so that a missing one
shows in the list rather than as a blank."""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterator
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("dialect", "estimator", "planner", "simulator", "gcs")
SKIPPED = ("dialect/_generated",)  # generated code: not the house's modules
WIDTH = 110  # characters of the docstring's first paragraph kept


def modules(root: Path = REPO) -> Iterator[tuple[str, int, str]]:
    """``(path, lines, first docstring line)`` of every module of :data:`PACKAGES` under
    ``root``, paths relative to it with ``/``."""
    for package in PACKAGES:
        for file in sorted((root / package).rglob("*.py")):
            rel = file.relative_to(root).as_posix()
            if rel.startswith(SKIPPED):
                continue
            text = file.read_text(encoding="utf-8")
            doc = ast.get_docstring(ast.parse(text, filename=rel)) or ""
            para = " ".join(doc.strip().split("\n\n")[0].split())
            first = para[:WIDTH] if para else "(no module docstring)"
            yield rel, len(text.splitlines()), first


def main(argv: list[str]) -> int:
    root = Path(argv[0]) if argv else REPO
    for rel, lines, first in modules(root):
        print(f"{rel:<44}{lines:>6}  {first}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
