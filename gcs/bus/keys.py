"""The Oceano key space on Zenoh: one prefix per fleet, and every key and pattern under it.

``oceano/<fleet>/vessel/<vessel id>/<kind>`` carries a vessel's ``state``, ``path`` and
``link`` payloads and its ``alive`` liveliness token; ``oceano/<fleet>/command`` takes
operator commands; ``oceano/<fleet>/survey/**`` a fleet survey; ``oceano/<fleet>/network/<n>/radio``
the radios' own reports on network ``n``. The GCS, the consoles and the
access control all build their keys and key expressions here, and the rule for a fleet name
(one key chunk, no wildcard or special character) is written once, in :func:`is_fleet_name`.
Vessel ids are those of :mod:`gcs.vessel_id` (network * 1000 + system id).
"""

from __future__ import annotations

import re

from gcs import vessel_id

from .errors import BusKeyError

KEY_ROOT = "oceano"
#: Payload kinds put per vessel.
KINDS: tuple[str, ...] = ("state", "path", "link")
#: The kind of a vessel's liveliness token.
ALIVE = "alive"
#: Liveliness tokens of every vessel of every fleet (a sweep: which fleets are on the bus).
EVERY_FLEET_ALIVE = f"{KEY_ROOT}/*/vessel/*/{ALIVE}"
_FORBIDDEN_IN_CHUNK = frozenset("/*$?#")
#: What :func:`is_fleet_name` asks of a fleet name, for error messages.
FLEET_NAME_RULE = "a non-empty string without any of '/*$?#'"


def is_fleet_name(fleet: object) -> bool:
    """Whether ``fleet`` can name a fleet: one non-empty key chunk without wildcards (``/*$?#``)."""
    return isinstance(fleet, str) and bool(fleet) and not _FORBIDDEN_IN_CHUNK & set(fleet)


def check_fleet(fleet: str) -> str:
    """Return ``fleet`` if :func:`is_fleet_name`, else raise :class:`BusKeyError`."""
    if not is_fleet_name(fleet):
        raise BusKeyError(f"fleet={fleet!r}: must be {FLEET_NAME_RULE}")
    return fleet


def check_vessel(vid: int) -> int:
    """Return ``vid`` if it is a vessel id (:mod:`gcs.vessel_id`), else raise
    :class:`BusKeyError`."""
    try:
        return vessel_id.check(vid)
    except vessel_id.VesselIdError as exc:
        raise BusKeyError(str(exc)) from None


def _check_kind(kind: str) -> str:
    if kind not in KINDS and kind != ALIVE:
        raise BusKeyError(f"kind={kind!r}: must be one of {KINDS + (ALIVE,)}")
    return kind


def fleet_prefix(fleet: str) -> str:
    """``oceano/<fleet>``: the prefix of every key of one fleet."""
    return f"{KEY_ROOT}/{check_fleet(fleet)}"


def vessel_key(fleet: str, vid: int, kind: str) -> str:
    """``oceano/<fleet>/vessel/<vessel id>/<kind>`` for ``kind`` in :data:`KINDS` or ``"alive"``."""
    _check_kind(kind)
    return f"{fleet_prefix(fleet)}/vessel/{check_vessel(vid)}/{kind}"


def every_vessel(fleet: str, kind: str) -> str:
    """``oceano/<fleet>/vessel/*/<kind>``: one kind (or ``"alive"``) of every vessel of a fleet."""
    return f"{fleet_prefix(fleet)}/vessel/*/{_check_kind(kind)}"


def vessels_key(fleet: str) -> str:
    """``oceano/<fleet>/vessel/**``: everything the GCS puts about the fleet's vessels."""
    return f"{fleet_prefix(fleet)}/vessel/**"


def data_keys(fleet: str) -> tuple[str, str]:
    """``vessel/**`` and ``survey/**`` of a fleet: what the GCS puts and readers may get."""
    return vessels_key(fleet), f"{fleet_prefix(fleet)}/survey/**"


#: What the GCS puts per network: ``network/<n>/radio``, its radios' RADIO_STATUS.
NETWORK_KINDS: tuple[str, ...] = ("radio",)


def network_key(fleet: str, network: int | str, kind: str = "radio") -> str:
    """``oceano/<fleet>/network/<n>/<kind>`` (``network`` may be ``*``: every network)."""
    if kind not in NETWORK_KINDS:
        raise BusKeyError(f"network kind={kind!r}: must be one of {NETWORK_KINDS}")
    if network != "*" and not (isinstance(network, int) and 0 <= network <= vessel_id.MAX_NETWORK):
        raise BusKeyError(f"network={network!r}: must be 0..{vessel_id.MAX_NETWORK} or '*'")
    return f"{fleet_prefix(fleet)}/network/{network}/{kind}"


def parse_network_key(key: str) -> tuple[str, int, str] | None:
    """Split ``oceano/<fleet>/network/<n>/<kind>`` into ``(fleet, n, kind)``; None for any other
    key."""
    parts = str(key).split("/")
    if len(parts) != 5 or parts[0] != KEY_ROOT or parts[2] != "network":
        return None
    if not parts[3].isdigit() or parts[4] not in NETWORK_KINDS:
        return None
    return parts[1], int(parts[3]), parts[4]


#: What a fleet survey puts under ``oceano/<fleet>/survey/<id>/``.
SURVEY_KINDS: tuple[str, ...] = ("plan", "lines", "coverage", "bathymetry")
#: A tile of the live bathymetry grid: kind ``grid/<ti>_<tj>`` (tile indices, each within int16).
_GRID_TILE = re.compile(r"grid/(-?\d{1,5})_(-?\d{1,5})")


def grid_tile_of(kind: str) -> tuple[int, int] | None:
    """The tile ``(ti, tj)`` a survey kind ``grid/<ti>_<tj>`` names; None for any other kind."""
    m = _GRID_TILE.fullmatch(kind)
    if m is None:
        return None
    ti, tj = int(m[1]), int(m[2])
    return (ti, tj) if max(abs(ti), abs(tj)) <= 32_767 else None


def survey_family(kind: str) -> str | None:
    """The payload family of a survey kind (:data:`SURVEY_KINDS`, or ``grid`` for a tile); None
    for no survey kind."""
    if kind in SURVEY_KINDS:
        return kind
    return "grid" if grid_tile_of(kind) is not None else None


def survey_key(fleet: str, survey_id: str, kind: str) -> str:
    """``oceano/<fleet>/survey/<id>/<kind>`` for ``kind`` in :data:`SURVEY_KINDS` or a grid tile
    ``grid/<ti>_<tj>`` (the id: one chunk)."""
    if survey_family(kind) is None:
        raise BusKeyError(f"survey kind={kind!r}: must be one of {SURVEY_KINDS} or grid/<ti>_<tj>")
    if not is_fleet_name(survey_id):  # the same rule: one key chunk, no wildcard
        raise BusKeyError(f"survey id={survey_id!r}: must be {FLEET_NAME_RULE}")
    return f"{fleet_prefix(fleet)}/survey/{survey_id}/{kind}"


def parse_survey_key(key: str) -> tuple[str, str, str] | None:
    """Split ``oceano/<fleet>/survey/<id>/<kind>`` into ``(fleet, id, kind)`` (a grid tile's kind
    is ``grid/<ti>_<tj>``); None for any other key."""
    parts = str(key).split("/", 4)
    if len(parts) != 5 or parts[0] != KEY_ROOT or parts[2] != "survey":
        return None
    if survey_family(parts[4]) is None:
        return None
    return parts[1], parts[3], parts[4]


def command_key(fleet: str) -> str:
    """``oceano/<fleet>/command``: where operator commands are sent."""
    return f"{fleet_prefix(fleet)}/command"


def command_keys(fleet: str) -> tuple[str, str]:
    """``command`` and ``command/**`` of a fleet: the operator's side of the key space."""
    base = command_key(fleet)
    return base, f"{base}/**"


def parse_vessel_key(key: str) -> tuple[str, int, str] | None:
    """Split ``oceano/<fleet>/vessel/<vessel id>/<kind>`` into ``(fleet, vessel id, kind)``.

    Returns None for any other key (including an id that is not a decimal integer).
    """
    parts = str(key).split("/")
    if len(parts) != 5 or parts[0] != KEY_ROOT or parts[2] != "vessel":
        return None
    if not parts[3].isdigit():
        return None
    return parts[1], int(parts[3]), parts[4]


# --------------------------------------------------------------------------- several GCS
# ``oceano/<fleet>/gcs/<name>/...``: what each GCS process says of itself on a shared mesh
# (gcs.mesh, gcs.bus.claims): ``alive`` (a liveliness token while it runs),
# ``owns/<network>/<term>`` (a liveliness token per network it serves, with the term of its claim)
# and ``command`` (its own command queryable). A GCS name obeys the rule of a fleet name (one key
# chunk).


def check_gcs_name(name: str) -> str:
    """Return ``name`` if it can name a GCS (the rule of :func:`is_fleet_name`), else raise
    :class:`BusKeyError`."""
    if not is_fleet_name(name):
        raise BusKeyError(f"GCS name={name!r}: must be {FLEET_NAME_RULE}")
    return name


def gcs_key(fleet: str, name: str, what: str) -> str:
    """``oceano/<fleet>/gcs/<name>/<what>``; ``name`` may be ``*`` (every GCS)."""
    if name != "*":
        check_gcs_name(name)
    return f"{fleet_prefix(fleet)}/gcs/{name}/{what}"


def claim_key(fleet: str, name: str, network: int, term: int) -> str:
    """``oceano/<fleet>/gcs/<name>/owns/<network>/<term>``: a GCS's claim of one network."""
    return gcs_key(fleet, name, f"owns/{int(network)}/{int(term)}")


def every_claim(fleet: str) -> str:
    """``oceano/<fleet>/gcs/*/owns/*/*``: every GCS's claims."""
    return gcs_key(fleet, "*", "owns/*/*")


def parse_claim_key(key: str) -> tuple[str, int, int] | None:
    """``(gcs name, network, term)`` of a claim key; None for any other key."""
    parts = str(key).split("/")
    if len(parts) != 7 or parts[0] != KEY_ROOT or parts[2] != "gcs" or parts[4] != "owns":
        return None
    if not (parts[5].isdigit() and parts[6].isdigit()):
        return None
    return parts[3], int(parts[5]), int(parts[6])


def parse_gcs_alive_key(key: str) -> str | None:
    """The GCS name of an ``oceano/<fleet>/gcs/<name>/alive`` key; None for any other key."""
    parts = str(key).split("/")
    if len(parts) != 5 or parts[0] != KEY_ROOT or parts[2] != "gcs" or parts[4] != ALIVE:
        return None
    return parts[3]
