"""The operators' key of each MAVLink-out endpoint: its own, never the fleet's or a boat's.

The proxy verifies what ground stations send, and signs what it sends them, with the key of
``[mavlink_out] signing_key`` (``oceano gcs --mavlink-out-key FILE``). That key must be the
operators' alone. With the fleet key, anyone who holds it (every boat) could operate the whole
fleet through the proxy, and an operator's key would also speak to the boats directly; with a
boat's key, that one boat's key (``keys/1.key``) could change every boat's rates. So the GCS
refuses to start when the key equals the fleet key or any boat's, and a GCS that signs its
links refuses a MAVLink out without a key of its own: the old fallback (the proxy signing with
the fleet key) is gone, since an endpoint that quietly took unsigned commands instead would be
worse. Errors name the files by their names only, never the keys or the host's directories.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

from dialect.signing import SigningKeyError, load_key

from ..config import GcsConfig
from ..errors import ConfigError
from .signing import ProxySigning


def proxy_signings(
    config: GcsConfig,
    fleet_key: bytes | None,
    vessel_keys: Mapping[int, bytes],
    wall: Callable[[], float],
) -> list[ProxySigning | None]:
    """The signing of each of ``config.mavlink_outs`` (None: an endpoint of a GCS without keys).

    ``fleet_key`` and ``vessel_keys`` are the keys the GCS loaded (``signing_key``,
    ``signing_key_dir``); ``wall`` is the Unix clock (s) that signing timestamps are judged by.

    Raises
    ------
    ConfigError
        When an endpoint's key file cannot be read, equals the fleet key or a boat's key, or is
        missing while the GCS holds a fleet or boat key.
    """
    outs = config.mavlink_outs
    out_signings: list[ProxySigning | None] = []
    for i, out in enumerate(outs):
        where = "mavlink_out" if len(outs) == 1 else f"mavlink_out[{i}]"
        if out.signing_key is None:
            if fleet_key is not None or vessel_keys:
                raise ConfigError(
                    f"{where} ({out.url}): the GCS signs its links (signing_key / signing_key_dir) "
                    "but this MAVLink out has no signing_key: give the operators their own key "
                    "(oceano keys create operators.key; [mavlink_out] signing_key or "
                    "--mavlink-out-key)"
                )
            out_signings.append(None)
            continue
        name = Path(out.signing_key).name
        try:
            key = load_key(out.signing_key)
        except SigningKeyError as exc:
            raise ConfigError(
                f"{where}.signing_key = {name}: {_no_dirs(exc, out.signing_key)}"
            ) from None
        if key == fleet_key:
            raise ConfigError(
                f"{where}.signing_key = {name} is the fleet key (signing_key = "
                f"{Path(config.signing_key or '').name}): the operators' key must be their own"
            )
        for vid, boat_key in sorted(vessel_keys.items()):
            if key == boat_key:
                raise ConfigError(
                    f"{where}.signing_key = {name} is boat {vid}'s key (signing_key_dir: "
                    f"{vid}.key): the operators' key must be their own"
                )
        out_signings.append(ProxySigning(key, out.read_only_unsigned, wall))
    return out_signings


def _no_dirs(exc: Exception, path: str) -> str:
    """``exc``'s message with the file's directories left out (its name says which file)."""
    return str(exc).replace(str(Path(path)), Path(path).name)


__all__ = ["proxy_signings"]
