"""Which GCS owns which network, as every client of the bus reads it from the GCS processes' claims.

Each GCS on a mesh holds one liveliness token per network it serves,
``oceano/<fleet>/gcs/<name>/owns/<network>/<term>`` (declared by :class:`gcs.mesh.Presence`); a
vessel's owner is the owner of its network. The term orders claims: a standby that takes over
claims with a term above the one it replaces, and of two claims of one network the higher term
(then the smaller name) is the owner. This module is the read side that a command client, a
console and the GCS itself share: :class:`Claim`, the one-shot look-ups (:func:`owners`,
:func:`alive_names`) and :func:`merge_replies`, which joins the replies of every GCS to a
fleet-wide verb into one. It lives in the bus, below :mod:`gcs.mesh`, because the bus's command
client routes by it. It needs no zenoh import: the session is whatever it is handed.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .keys import every_claim, gcs_key, is_fleet_name, parse_claim_key, parse_gcs_alive_key

if TYPE_CHECKING:
    import zenoh


@dataclass(frozen=True, order=True)
class Claim:
    """GCS ``name`` owns ``network`` in ``term`` (the higher term wins, then the smaller name)."""

    network: int
    term: int
    name: str

    def beats(self, other: Claim) -> bool:
        """Whether this claim wins over ``other`` (of the same network)."""
        return (self.term, other.name) > (other.term, self.name)


def winners(claims: Iterable[Claim]) -> dict[int, Claim]:
    """The owning claim of each network among ``claims``."""
    out: dict[int, Claim] = {}
    for c in claims:
        best = out.get(c.network)
        if best is None or c.beats(best):
            out[c.network] = c
    return out


def claims_of(replies: Iterable[Any]) -> list[Claim]:
    """The claims named by liveliness replies (each with ``ok.key_expr``, or ``ok`` None)."""
    out = []
    for reply in replies:
        if reply.ok is None:
            continue
        parsed = parse_claim_key(str(reply.ok.key_expr))
        if parsed is not None and is_fleet_name(parsed[0]):
            out.append(Claim(parsed[1], parsed[2], parsed[0]))
    return out


def claims(session: zenoh.Session, fleet: str, timeout_s: float = 2.0) -> list[Claim]:
    """Every claim on the bus now (a liveliness query)."""
    return claims_of(session.liveliness().get(every_claim(fleet), timeout=timeout_s))


def owners(session: zenoh.Session, fleet: str, timeout_s: float = 2.0) -> dict[int, Claim]:
    """The owner of each network with one, by a liveliness query of the claims."""
    return winners(claims(session, fleet, timeout_s))


def alive_names(session: zenoh.Session, fleet: str, timeout_s: float = 2.0) -> set[str]:
    """Names of the GCS processes whose ``alive`` token is on the bus now."""
    names = set()
    for reply in session.liveliness().get(gcs_key(fleet, "*", "alive"), timeout=timeout_s):
        if reply.ok is not None:
            name = parse_gcs_alive_key(str(reply.ok.key_expr))
            if name is not None:
                names.add(name)
    return names


def merge_replies(verb: str, replies: Mapping[str, dict], owned: Mapping[int, Claim]) -> dict:
    """One envelope of the replies of several GCS processes (``{gcs name: envelope}``) to a
    fleet-wide verb.

    ``status``: the vessels of every reply once each (a vessel of a network with an owner from
    its owner's reply only, so a standby's picture does not double the fleet), each with its
    ``gcs``; the plans by network from their owners; the counters summed; every GCS's own part
    under ``gcs``. Any other verb: ``{"by_gcs": {name: envelope}}``, ok when every reply is.
    """
    ok = {
        n: e["result"]
        for n, e in replies.items()
        if e.get("ok") and isinstance(e.get("result"), dict)
    }
    errors = {n: e.get("error") for n, e in replies.items() if not e.get("ok")}
    if verb != "status":
        return {"ok": bool(replies) and not errors, "result": {"by_gcs": dict(replies)}}
    if not ok:
        return {
            "ok": False,
            "error": {"type": "CommandReplyError", "message": f"no GCS answered status: {errors}"},
        }
    vessels: dict[int, dict] = {}
    plans: dict[str, dict] = {}
    radios: dict[str, dict] = {}  # the radios' reports (gcs.core.radio)
    stats: dict[str, float] = {}
    refused: dict[str, float] = {}
    per_gcs: dict[str, dict] = {}
    for name in sorted(ok):
        r = ok[name]
        per_gcs[name] = {k: r.get(k) for k in ("mesh", "stats", "refused", "service") if k in r}
        for v in r.get("vessels") or []:
            if not isinstance(v, dict) or not isinstance(v.get("vessel"), int):
                continue
            owner = owned.get(v.get("network", v["vessel"] // 1000))
            if owner is not None and owner.name != name:
                continue  # a standby's (or a stale) view of a vessel another GCS owns
            vessels.setdefault(v["vessel"], {**v, "gcs": name})
        for part, merged in (("plans", plans), ("radios", radios)):  # by network, its owner's
            for net, p in (r.get(part) or {}).items():
                owner = owned.get(int(net)) if str(net).isdigit() else None
                if owner is None or owner.name == name:
                    merged.setdefault(str(net), p)
        _add(stats, r.get("stats"))
        _add(refused, r.get("refused"))
    result = {
        "vessels": [vessels[k] for k in sorted(vessels)],
        "plans": dict(sorted(plans.items())),
        "plan": plans.get("0"),
        "radios": dict(sorted(radios.items())),
        "stats": stats,
        "refused": refused,
        "gcs": per_gcs,
    }
    if errors:
        result["errors"] = errors
    return {"ok": True, "result": result}


def _add(total: dict, part: object) -> None:
    if isinstance(part, dict):
        for k, v in part.items():
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                total[k] = total.get(k, 0) + v


__all__ = ["Claim", "alive_names", "claims", "claims_of", "merge_replies", "owners", "winners"]
