"""Put the oceano dialect where pymavlink's own tools find it (``oceano dialect install``).

pymavlink's tools (``mavlogdump.py --dialect oceano``, mavgraph, MAVExplorer) import
``pymavlink.dialects.v20.oceano`` (``v10`` without ``MAVLINK20`` in the environment) and, when
that import fails, try to generate it from ``oceano.xml`` in the same folder. :func:`install`
copies our generated module (``dialect/_generated/oceano.py``, made by pymavlink's own mavgen,
a MAVLink 2 module that reads MAVLink 1 frames too) and ``oceano.xml`` into both folders of the
installed pymavlink's ``dialects`` (or another such folder, ``target``), with the XML files
``oceano.xml`` includes (``common.xml`` ...) where pymavlink has none. So the tools work
unchanged, with the messages of our dialect decoded.

What was written is recorded, with each file's SHA-256, in ``oceano-dialect.json`` in the
``dialects`` folder. An install never overwrites a file it did not write (a foreign
``oceano.py``: a :class:`DialectInstallError` before anything is written) and keeps
pymavlink's own XML even where it differs from ours; it may replace its own earlier copies
(an upgrade). :func:`uninstall` removes exactly the recorded files that are unchanged (and the
bytecode Python compiled from the module), then the record; a recorded file changed since is
left in place and named.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import GcsError

#: The record of what :func:`install` wrote, in the ``dialects`` folder.
MANIFEST = "oceano-dialect.json"
#: The folders of a pymavlink ``dialects`` folder the tools import from.
VERSIONS = ("v20", "v10")
_INCLUDE = re.compile(rb"<include>\s*([^<\s]+)\s*</include>")
_KIND = "oceano dialect install"
#: A recorded path: a file directly in one of :data:`VERSIONS` (never anything outside them).
_RECORDED = re.compile(rf"(?:{'|'.join(VERSIONS)})/[A-Za-z0-9_][A-Za-z0-9_.-]*")


class DialectInstallError(GcsError, OSError):
    """No pymavlink dialects folder, a foreign file in the way, or an unreadable record."""


@dataclass(frozen=True)
class Change:
    """One file of an install or uninstall: its path and what was done (wrote, kept, removed,
    left)."""

    path: Path
    action: str
    why: str = ""


def pymavlink_dialects() -> Path:
    """The ``dialects`` folder of the pymavlink this interpreter imports (not imported here)."""
    spec = importlib.util.find_spec("pymavlink")
    if spec is None or not spec.submodule_search_locations:
        raise DialectInstallError(
            "pymavlink is not installed for this Python: nothing to install into"
        )
    return Path(next(iter(spec.submodule_search_locations))) / "dialects"


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _sources() -> tuple[dict[str, bytes], dict[str, bytes]]:
    """``(ours, includes)``: file name -> bytes of the module and XML, and of the XML they
    include."""
    from dialect.generate import DIALECT_DIR, PYTHON_OUT, XML_PATH

    ours = {"oceano.py": PYTHON_OUT.read_bytes(), "oceano.xml": XML_PATH.read_bytes()}
    includes: dict[str, bytes] = {}
    todo = [ours["oceano.xml"]]
    while todo:
        for name in _INCLUDE.findall(todo.pop()):
            name = os.path.basename(name.decode())
            if name not in includes and name not in ours:
                includes[name] = (DIALECT_DIR / name).read_bytes()
                todo.append(includes[name])
    return ours, includes


def _folder(target: str | Path | None) -> Path:
    folder = Path(target) if target is not None else pymavlink_dialects()
    missing = [v for v in VERSIONS if not (folder / v).is_dir()]
    if missing:
        raise DialectInstallError(
            f"{folder}: not a pymavlink dialects folder (no {', '.join(missing)} in it)"
        )
    return folder


def _manifest(folder: Path) -> dict[str, str]:
    """The recorded files (path relative to ``folder`` -> SHA-256); empty when nothing was
    installed."""
    path = folder / MANIFEST
    try:
        record = json.loads(path.read_bytes())
    except FileNotFoundError:
        return {}
    except (OSError, ValueError) as exc:
        raise DialectInstallError(f"{path}: unreadable install record ({exc})") from None
    files = record.get("files") if isinstance(record, dict) else None
    if (
        not isinstance(files, dict)
        or record.get("kind") != _KIND
        or not all(
            isinstance(k, str) and _RECORDED.fullmatch(k) and isinstance(v, str)
            for k, v in files.items()
        )
    ):
        raise DialectInstallError(f"{path}: not an install record of {_KIND!r}")
    return files


def _write(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".oceano-tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _save_manifest(folder: Path, files: dict[str, str]) -> None:
    if files:
        _write(
            folder / MANIFEST,
            json.dumps({"kind": _KIND, "files": dict(sorted(files.items()))}, indent=1).encode()
            + b"\n",
        )
    else:
        (folder / MANIFEST).unlink(missing_ok=True)


def install(target: str | Path | None = None) -> list[Change]:
    """Install the dialect into ``target`` (a pymavlink ``dialects`` folder; None: the installed
    one)."""
    folder = _folder(target)
    recorded = _manifest(folder)
    ours, includes = _sources()
    plan: list[tuple[str, bytes]] = []
    changes: list[Change] = []
    for version in VERSIONS:
        for name, data in [*ours.items(), *includes.items()]:
            rel, path = f"{version}/{name}", folder / version / name
            try:
                have = path.read_bytes()
            except FileNotFoundError:
                plan.append((rel, data))
                continue
            if have == data:
                changes.append(Change(path, "kept", "already these bytes"))
            elif recorded.get(rel) == _sha(have):
                plan.append((rel, data))  # our own earlier copy: an upgrade
            elif name in includes:
                changes.append(
                    Change(path, "kept", "pymavlink's own, not ours (our module does not need it)")
                )
            else:
                raise DialectInstallError(
                    f"{path}: a file this command did not write is in the way; "
                    "nothing was installed (move it aside, then install again)"
                )
    try:
        for rel, data in plan:
            _write(folder / rel, data)
            recorded[rel] = _sha(data)
            changes.append(Change(folder / rel, "wrote"))
    finally:
        # A failed write (no permission, a full disk) still leaves what was written uninstallable.
        _save_manifest(folder, recorded)
    return sorted(changes, key=lambda c: str(c.path))


def uninstall(target: str | Path | None = None) -> list[Change]:
    """Remove what :func:`install` wrote into ``target`` and is unchanged since; what was done."""
    folder = _folder(target)
    recorded = _manifest(folder)
    changes: list[Change] = []
    for rel, sha in sorted(recorded.items()):
        path = folder / rel
        try:
            have = path.read_bytes()
        except FileNotFoundError:
            del recorded[rel]
            continue
        if _sha(have) != sha:
            changes.append(Change(path, "left", "changed since it was installed"))
            continue
        path.unlink()
        del recorded[rel]
        changes.append(Change(path, "removed"))
        if path.suffix == ".py":  # what Python compiled from it: stale without its source
            for pyc in (path.parent / "__pycache__").glob(f"{path.stem}.*.pyc"):
                pyc.unlink(missing_ok=True)
    _save_manifest(folder, recorded)
    return changes


__all__ = [
    "MANIFEST",
    "VERSIONS",
    "Change",
    "DialectInstallError",
    "install",
    "pymavlink_dialects",
    "uninstall",
]
