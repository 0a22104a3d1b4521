"""A :class:`gcs.config.GcsConfig` written back as a ``gcs.toml`` (``oceano gcs --print-config``).

The tree is turned into builtins by msgspec (the file's own key names: ``[[link]]``,
``[[mission]]``, ``vessel``), then written as TOML: the top-level keys first, then one table per
struct under the first paragraph of its docstring, arrays of tables as ``[[name]]``. A key the
example ``gcs.toml`` of :mod:`gcs.config`'s docstring shows carries that example's comment; TOML
has no null, so a key whose value is unset (None) is written commented out, with the example's
value where it has one, and the file lists every key there is. What it writes reads back through
:func:`gcs.config.config_from_dict` to the same tree (a test holds it to that); the standard
library reads TOML but does not write it, hence this small writer for the shapes the tree has
(strings, numbers, booleans, arrays, tables).
"""

from __future__ import annotations

import json
import math
import re
import typing
from typing import Any

import msgspec

HEADER = """\
# gcs.toml: the configuration of `oceano gcs --config gcs.toml` (flags override it).
# Written by `oceano gcs --print-config`: every key with its value, each table under what it is
# for; a commented key is unset. Relative file names are this file's folder's. The keys and their
# ranges are gcs/config.py's (GcsConfig); a key that is not one of them is an error.
"""


def config_toml(cfg: Any) -> str:
    """``cfg`` (a :class:`gcs.config.GcsConfig`) as the text of a ``gcs.toml``."""
    tree = _lists(msgspec.to_builtins(cfg))
    tree.pop("source", None)  # where the tree came from, not a key of the file
    import gcs.config

    docs = _table_docs(type(cfg))
    said = example_keys(gcs.config.__doc__ or "")
    lines = [HEADER]
    for key, value in tree.items():  # the top-level keys first: after a [table] they are its
        if not _is_table(value):
            lines.append(_pair(key, value, said.get(("", key))))
    for key, value in tree.items():
        if _is_table(value):
            lines += _tables(key, value, docs.get(key), said)
    return "\n".join(lines).rstrip("\n") + "\n"


def _is_table(value: Any) -> bool:
    return isinstance(value, dict) or (
        isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)
    )


def _tables(
    name: str, value: Any, doc: str | None, said: dict[tuple[str, str], tuple[str, str]]
) -> list[str]:
    lines = [""] + [f"# {line}".rstrip() for line in (doc or "").splitlines()]
    for table in value if isinstance(value, list) else [value]:
        lines.append(f"[[{name}]]" if isinstance(value, list) else f"[{name}]")
        for k, v in table.items():
            if _is_table(v):
                raise TypeError(f"{name}.{k}: a table inside a table is not written here")
            lines.append(_pair(k, v, said.get((name, k))))
    return lines


def _pair(key: str, value: Any, example: tuple[str, str] | None = None) -> str:
    shown, comment = example or ("", "")
    if value is None:
        text = f"# {_key(key)} = {shown}" if shown else f"# {_key(key)} ="
        comment = f"unset; {comment}" if comment else "unset"
    else:
        text = f"{_key(key)} = {_value(value)}"
    return f"{text:<38} # {comment}" if comment else text


_EXAMPLE_LINE = re.compile(r"^(#\s*)?(\w+)\s*=\s*(.*?)(?:\s+#\s*(.*))?$")
_TABLE_LINE = re.compile(r"^(?:#\s*)?\[\[?(\w+)\]\]?(?:\s+#\s*(.*))?$")
_MARKUP = re.compile(r"``([^`]*)``|:\w+:`~?([^`]*)`")


def example_keys(doc: str) -> dict[tuple[str, str], tuple[str, str]]:
    """``{(table, key): (example value, comment)}`` of the example ``gcs.toml`` in ``doc`` (the
    indented block after ``Example ``gcs.toml``::``; top-level keys under table ``""``), a
    comment's continuation lines joined; the first example of a key wins."""
    _, found, rest = doc.partition("Example ``gcs.toml``::")
    out: dict[tuple[str, str], tuple[str, str]] = {}
    # A commented header (``# [tlog]``) heads an alternative: its commented keys only.
    table, alternative, last = "", None, None
    for raw in rest.splitlines()[1:] if found else ():
        if raw.strip() and not raw.startswith(" "):
            break  # the example's indented block ended
        line = raw.strip()
        if (t := _TABLE_LINE.match(line)) is not None:
            if line.startswith("#"):
                alternative = t.group(1)
            else:
                table, alternative = t.group(1), None
            last = None
        elif (m := _EXAMPLE_LINE.match(line)) is not None:
            if not m.group(1):
                alternative = None
            last = (alternative or table if m.group(1) else table, m.group(2))
            out.setdefault(last, (m.group(3), _plain(m.group(4) or "")))
        elif line.startswith("#") and last is not None and raw.index("#") > 8:
            value, comment = out[last]  # a comment carried on under the one before
            out[last] = (value, f"{comment} {_plain(line[1:].strip())}".strip())
        else:
            last = None
    return out


def _plain(text: str) -> str:
    """A docstring's words without their reST markup (````x````, ``:mod:`x````)."""
    return _MARKUP.sub(lambda m: m.group(1) or m.group(2), text)


def _key(key: str) -> str:
    bare = key.replace("_", "").replace("-", "").isalnum() and key.isascii()
    return key if bare else json.dumps(key)


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return "nan" if math.isnan(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(value, list):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):  # an inline table (an array of tables inside a table)
        return "{" + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"{value!r}: not a TOML value")


def _table_docs(struct: type) -> dict[str, str]:
    """The first paragraph of each struct field's docstring, by the field's name in the file."""
    out = {}
    hints = typing.get_type_hints(struct)
    for field in msgspec.structs.fields(struct):
        for t in _members(hints.get(field.name)):
            if isinstance(t, type) and issubclass(t, msgspec.Struct) and t.__doc__:
                out[field.encode_name] = _plain(" ".join(t.__doc__.split("\n\n")[0].split()))
                break
    return {k: _wrap(v) for k, v in out.items()}


def _members(t: Any) -> list[Any]:
    """The types a field's annotation names (unions and tuples opened)."""
    args = typing.get_args(t)
    if not args:
        return [t]
    return [m for a in args if a is not Ellipsis for m in _members(a)]


def _wrap(text: str, width: int = 96) -> str:
    lines, line = [], ""
    for word in text.split():
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}" if line else word
    return "\n".join(lines + [line] if line else lines)


def _lists(value: Any) -> Any:
    """``value`` with its tuples as lists (msgspec keeps a tuple a tuple), at any depth."""
    if isinstance(value, dict):
        return {k: _lists(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_lists(v) for v in value]
    return value
