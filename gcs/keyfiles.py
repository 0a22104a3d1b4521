"""The GCS's signing key files, read at start and again on a reload (SIGHUP).

``signing_key`` names the fleet key file; ``signing_key_dir`` holds the boats' own keys as
``<vessel id>.key`` (other files there are not keys of boats). While a rotation's overlap lasts
(``oceano keys rotate FILE``), ``FILE.prev`` holds the key it replaced: it still verifies
telemetry until ``oceano keys retire FILE`` deletes it and the GCS reloads. The sans-IO core
(:class:`gcs.core.keys.FleetKeys`) only ever sees the bytes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path


@dataclass(frozen=True)
class KeySet:
    """The keys of one GCS: fleet and per-vessel, each with the previous key of a rotation (or
    None)."""

    fleet: bytes | None = None
    previous_fleet: bytes | None = None
    vessels: dict[int, bytes] = field(default_factory=dict)
    previous_vessels: dict[int, bytes] = field(default_factory=dict)


def load_key_set(signing_key: str | None, signing_key_dir: str | None) -> KeySet:
    """Read the fleet key file and the per-vessel key folder (either may be None).

    Raises
    ------
    ConfigError
        A key file that cannot be used (names the file and why), or a ``<n>.key`` whose ``n`` is
        not a vessel id.
    """
    from dialect.signing import SigningKeyError, load_key_pair

    from .config import ConfigError
    from .vessel_id import VesselIdError, check

    fleet = previous_fleet = None
    vessels: dict[int, bytes] = {}
    previous: dict[int, bytes] = {}
    try:
        if signing_key:
            fleet, previous_fleet = load_key_pair(signing_key)
        for f in sorted(Path(signing_key_dir).glob("*.key")) if signing_key_dir else ():
            if not f.stem.isdigit():
                continue  # e.g. the fleet key beside the boats'
            try:
                vid = check(int(f.stem))
            except VesselIdError as exc:
                raise ConfigError(f"signing_key_dir {signing_key_dir}: {f.name}: {exc}") from None
            vessels[vid], prev = load_key_pair(f)
            if prev is not None:
                previous[vid] = prev
    except SigningKeyError as exc:
        raise ConfigError(f"signing key: {exc}") from None
    return KeySet(fleet, previous_fleet, vessels, previous)


def reload_keys(core, signing_key: str | None, signing_key_dir: str | None) -> str:
    """Read the key files again and hand them to ``core`` (a :class:`gcs.core.GcsCore`).

    Returns a line for the log: the fingerprints now held. Raises ConfigError (keys unchanged)
    when a file cannot be used or signing would turn on or off.
    """
    ks = load_key_set(signing_key, signing_key_dir)
    core.rekey(ks.fleet, ks.vessels, ks.previous_fleet, ks.previous_vessels)
    held = core.keys.summary()
    prev = len(ks.previous_vessels) + (ks.previous_fleet is not None)
    return (
        f"signing keys reloaded: fleet {held['fleet']}, {len(ks.vessels)} boat key(s), "
        f"{prev} previous key(s) still verify"
    )


__all__ = ["KeySet", "load_key_set", "reload_keys"]
