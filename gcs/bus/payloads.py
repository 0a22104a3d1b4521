"""The bus's JSON payloads: the encoder and the operator-command codec.

Every payload is a JSON object with a ``schema`` field, so any language's Zenoh client can
read it; the schema names and the payload contract are :mod:`gcs.schemas` (beside the
builders' contract, shared with the consoles and tools that read them). Operator commands are
JSON objects with a ``verb``, bounded in size and depth before they are parsed, and answered
with an ``{"ok": true, "result": {...}}`` or ``{"ok": false, "error": {...}}`` envelope.
Nothing here does I/O.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from typing import Any

import numpy as np
import orjson

from ..schemas import SCHEMAS, SURVEY_SCHEMAS
from .errors import BusPayloadError, CommandPayloadError, CommandRefused, CommandReplyError

#: The largest command payload the GCS reads (bytes); a bigger one is refused unread.
MAX_COMMAND_BYTES = 64 * 1024
#: The deepest nesting of arrays and objects a command payload may have. Python's json
#: recurses per level (100 000 levels raise RecursionError deep in a zenoh thread), and
#: no command needs more than a few.
MAX_COMMAND_DEPTH = 32


def _json_default(obj: Any) -> Any:
    # numpy scalars and arrays (the estimator's output) know how to become Python values.
    tolist = getattr(obj, "tolist", None)
    if callable(tolist):
        return tolist()
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


_ENCODER = json.JSONEncoder(separators=(",", ":"), allow_nan=False, default=_json_default)


def encode_json(obj: Any) -> bytes:
    """Compact JSON of a command or reply envelope; raises TypeError/ValueError (NaN) as json
    does."""
    return _ENCODER.encode(obj).encode()


def _nonfinite(obj: Any) -> bool:
    """Whether ``obj`` holds a NaN or ±inf anywhere (orjson would write them as null).

    A plain loop with exact type tests: this runs on every payload the GCS publishes.
    """
    kind = type(obj)
    if kind is float:
        return not math.isfinite(obj)
    if kind is dict or isinstance(obj, Mapping):
        obj = obj.values()
    elif not (kind is list or kind is tuple):
        tolist = getattr(obj, "tolist", None)  # numpy arrays and scalars
        return callable(tolist) and _nonfinite(tolist())
    for v in obj:
        kind = type(v)
        if kind is float:
            if not math.isfinite(v):
                return True
        elif (
            kind is not int
            and kind is not str
            and kind is not bool
            and v is not None
            and _nonfinite(v)
        ):
            return True
    return False


_ORJSON_OPTIONS = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS


def encode_payload(kind: str, payload: Mapping[str, Any]) -> tuple[bytes, bool]:
    """Encode one payload as compact JSON with its ``schema``.

    orjson writes the same bytes as ``json.dumps(separators=(",", ":"))`` at about a
    seventh of the cost: with a thousand vessels the GCS encodes some 6 000 payloads a
    second, and the standard encoder alone took a tenth of its core.

    Returns
    -------
    data : bytes
        UTF-8 JSON object; ``schema`` first when it was added.
    replaced : bool
        True when non-finite numbers had to be replaced by ``null``.
    """
    if not isinstance(payload, Mapping):
        raise BusPayloadError(f"{kind} payload: expected a dict, got {type(payload).__name__}")
    schema = payload.get("schema")
    if schema is None:
        payload = {"schema": SCHEMAS[kind], **payload}
    elif not (isinstance(schema, str) and schema.startswith(f"oceano.{kind}/")):
        raise BusPayloadError(
            f"{kind} payload: schema={schema!r} is not an 'oceano.{kind}/<version>' schema"
        )
    try:
        # orjson writes NaN and ±inf as null itself (numpy's too): the scan only counts them
        return orjson.dumps(payload, option=_ORJSON_OPTIONS), _nonfinite(payload)
    except TypeError as exc:  # orjson.JSONEncodeError: a value JSON cannot hold
        raise BusPayloadError(f"{kind} payload: {exc}") from exc


def encode_survey_payload(kind: str, payload: Mapping[str, Any]) -> bytes:
    """Compact JSON of a survey payload of ``kind`` (plan, lines, coverage, bathymetry, a grid
    tile), its schema checked."""
    want = SURVEY_SCHEMAS.get("grid" if kind.startswith("grid/") else kind)
    if want is None or not isinstance(payload, Mapping) or payload.get("schema") != want:
        raise BusPayloadError(f"survey {kind} payload: expected a dict with schema {want!r}")
    try:
        return orjson.dumps(payload, option=_ORJSON_OPTIONS)
    except TypeError as exc:
        raise BusPayloadError(f"survey {kind} payload: {exc}") from exc


_JSON_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"?')  # an unterminated one runs to the end
_NOT_BRACKET = re.compile(rb"[^\[\]{}]+")
_BRACKET_STEP = bytes.maketrans(b"[{]}", b"\x01\x01\xff\xff")


def json_depth(data: bytes) -> int:
    """How deep arrays and objects nest in JSON text ``data`` (0 for a scalar), without parsing it.

    Brackets inside strings do not count. Linear in ``len(data)`` (two regular expression
    passes and a cumulative sum), so it can bound what :func:`json.loads` would recurse on;
    on text that is not JSON the number means nothing, but the parser refuses that text anyway.
    """
    brackets = _NOT_BRACKET.sub(b"", _JSON_STRING.sub(b"", data))
    if not brackets:
        return 0
    steps = np.frombuffer(brackets.translate(_BRACKET_STEP), dtype=np.int8)
    return int(np.cumsum(steps, dtype=np.int64).max())


def check_command_size(size: int) -> None:
    """Refuse a command payload of ``size`` bytes over :data:`MAX_COMMAND_BYTES`, before it is
    read."""
    if size > MAX_COMMAND_BYTES:
        raise CommandRefused(
            f"command payload of {size} bytes: over the bound of {MAX_COMMAND_BYTES} bytes"
        )


def decode_command(data: bytes, key: str, key_verb: str = "") -> dict:
    """The command object of a query's payload ``data`` (``b""``: none) asked on ``key``.

    ``key_verb`` is the verb the key names (what follows ``command/``, as
    :class:`gcs.bus.session.FleetBus` reads it): a payload without ``verb`` gets it, one with
    another verb is refused. Raises :class:`CommandRefused` over a bound and
    :class:`CommandPayloadError` for anything but a JSON object with a non-empty string verb.
    """
    check_command_size(len(data))
    if not data:
        payload: Any = {}
    else:
        depth = json_depth(data)
        if depth > MAX_COMMAND_DEPTH:
            raise CommandRefused(
                f"command payload nests {depth} levels deep: over the bound of "
                f"{MAX_COMMAND_DEPTH} levels"
            )
        try:
            payload = json.loads(data)
        except (UnicodeDecodeError, ValueError) as exc:
            raise CommandPayloadError(f"command payload is not valid JSON: {exc}") from None
    if not isinstance(payload, dict):
        raise CommandPayloadError(
            f"command payload: expected a JSON object, got {type(payload).__name__}"
        )
    if key_verb and "/" not in key_verb and payload.setdefault("verb", key_verb) != key_verb:
        raise CommandPayloadError(f"command verb={payload['verb']!r} disagrees with key {key!r}")
    if not isinstance(payload.get("verb"), str) or not payload["verb"]:
        raise CommandPayloadError(
            f"command payload: 'verb' must be a non-empty string, got {payload.get('verb')!r}"
        )
    return payload


def error_envelope(exc: BaseException) -> dict:
    """``{"ok": false, "error": {"type", "message"}}`` of an exception."""
    return {"ok": False, "error": {"type": type(exc).__name__, "message": str(exc)}}


def decode_reply(data: bytes, key: str) -> dict:
    """The ok/error envelope of a reply's payload on ``key``; raises :class:`CommandReplyError`."""
    try:
        envelope = json.loads(data)
    except ValueError as exc:
        raise CommandReplyError(f"reply on {key} is not JSON: {data[:80]!r}") from exc
    if not isinstance(envelope, dict) or not isinstance(envelope.get("ok"), bool):
        raise CommandReplyError(f"reply on {key} is not an ok/error envelope: {data[:80]!r}")
    return envelope
