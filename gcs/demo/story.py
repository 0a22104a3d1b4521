"""The demo's story told at its end: what was done on purpose, and figures that add up.

A demo run shows things a user would otherwise read as faults: the survey demo drops its last boat
halfway on purpose, and its radio loses frames three ways that the GCS alone cannot tell apart.
:func:`story_lines` says them, from the summary (:func:`gcs.demo.analysis.summarise`, with the
survey's ``survey_drop`` and ``survey`` figures), as lines the run logs at its end and keeps in the
summary's ``story``:

- ``boat 4: dropped at t=712 s on purpose (route 63 % done, its lines reallocated)``;
- the survey's completeness in the book's own words (:meth:`gcs.survey.book.SurveyBook.completion`:
  every line done, or the holidays below the stated bound);
- the radio's loss taken apart (:func:`loss_figures`): frames lost at random on the air (the
  ``--loss`` asked for), frames that collided, frames the GCS refused (a bad CRC, a field out of
  range, a signature it does not hold), and the loss the GCS sees per boat (the gaps in a boat's
  sequence numbers from the first frame heard: random and collided together, less the frames
  lost while the boat joined, before the GCS heard it). The
  collisions come from the sped-up processes, said with their figure: a process X times faster
  than the wall clock sees its scheduling jitter X times longer in simulated time, and its frame
  slips past its slot's guard into the next boat's.

Pure arithmetic on the summary's dictionaries: nothing is read or started here.
"""

from __future__ import annotations

import math

from .config import DEMO_GUARD_WALL_S

#: The relay's counters of frames lost on the air (not delivered), by cause.
_AIR_LOSSES = ("dropped_random", "dropped_burst", "dropped_queue", "corrupted")


def _pct(n: float, d: float) -> float:
    return 100.0 * n / d if d else math.nan


def loss_figures(summary: dict) -> dict | None:
    """The radio's frames from the boats to the GCS, taken apart (None without the relay's
    figures).

    Keys: ``sent`` (frames the boats put on the air), ``collided``, ``lost_random`` (at random on
    the air: the relay's random, burst, queue and CRC losses of the boats' side), ``delivered``,
    ``refused`` (frames the GCS received and refused: unparsable, undecodable or not admitted),
    each with a ``_pct`` of ``sent``; ``loss_set`` (the ``--loss`` asked for, 0..1);
    ``gcs_loss_pct`` (per boat, the share of its sequence numbers the GCS missed: what the console
    shows), ``guard_s`` (the slots' guard, simulated s) and ``speed``.
    """
    link = summary.get("link")
    if not link or "per_side" not in link:
        return None
    boats = link["per_side"].get("boats", {})
    sent = int(boats.get("sent", 0))
    collided = int(boats.get("collided", 0))
    delivered = int(boats.get("delivered", 0))
    # the relay counts random losses for both sides together: the boats' share is what they sent
    # that neither collided nor arrived
    lost = max(0, sent - collided - delivered)
    core = (summary.get("gcs_summary") or {}).get("core") or {}
    refused_by = (summary.get("gcs_summary") or {}).get("refused") or {}
    refused = int(core.get("bad_frames", 0)) + int(core.get("decode_errors", 0))
    refused += sum(int(v) for v in refused_by.values() if isinstance(v, (int, float)))
    speed = float(summary.get("config", {}).get("speed", 1.0))
    gcs_loss = {
        sysid: b["gcs_loss"] for sysid, b in summary.get("boats", {}).items() if "gcs_loss" in b
    }
    return {
        "sent": sent,
        "delivered": delivered,
        "collided": collided,
        "collided_pct": round(_pct(collided, sent), 2),
        "lost_random": lost,
        "lost_random_pct": round(_pct(lost, sent), 2),
        "refused": refused,
        "refused_pct": round(_pct(refused, sent), 3),
        "loss_set": float(summary.get("config", {}).get("loss", 0.0)),
        "gcs_loss_pct": {k: round(100.0 * v, 2) for k, v in gcs_loss.items()},
        "guard_s": DEMO_GUARD_WALL_S * max(1.0, speed),
        "speed": speed,
    }


def _span(values: list[float]) -> str:
    lo, hi = min(values), max(values)
    return f"{lo:.1f} %" if round(lo, 1) == round(hi, 1) else f"{lo:.1f}-{hi:.1f} %"


def loss_line(f: dict) -> str:
    """The radio's loss taken apart, in one line (see :func:`loss_figures`)."""
    words = (
        f"radio, boats to GCS: {f['sent']} frames sent; {f['lost_random_pct']:.1f} % lost at "
        f"random on the air (--loss {100 * f['loss_set']:g} %), {f['collided_pct']:.1f} % "
        f"collided ({f['collided']}), {f['refused']} refused by the GCS"
    )
    if f["gcs_loss_pct"]:
        words += (
            f"; the GCS missed {_span(list(f['gcs_loss_pct'].values()))} of each boat's frames "
            "from the first it heard (the console's loss_%: random and collided together)"
        )
    return words


def jitter_line(f: dict) -> str:
    """Why a time-slotted channel collides in the demo: the sped-up processes' jitter."""
    return (
        f"collisions on a time-slotted channel: the processes run x{f['speed']:g} the wall "
        f"clock, so a {1000 * DEMO_GUARD_WALL_S:g} ms hiccup of a loaded machine is "
        f"{1000 * f['guard_s']:g} ms of simulated airtime (the slots' guard); a frame that slips "
        "further collides with the next slot's (at x1 on a real radio the jitter is the radio's "
        "own)"
    )


def drop_words(drop: dict) -> str:
    """``dropped at t=712 s on purpose (route 63 % done, its lines reallocated)``: the dropped
    boat's end, from the summary's ``survey_drop``."""
    p = drop.get("progress")
    done = "route progress unknown" if p is None else f"route {100 * p:.0f} % done"
    moved = (
        "its lines reallocated"
        if drop.get("reallocated")
        else "its lines not yet reallocated when the run ended"
    )
    return f"dropped at t={drop['t_s']:.0f} s on purpose ({done}, {moved})"


def drop_line(drop: dict) -> str:
    """``boat 4: dropped at t=712 s on purpose (route 63 % done, its lines reallocated)``."""
    return f"boat {drop['sysid']}: {drop_words(drop)}"


def dropped(summary: dict, sysid: object) -> dict | None:
    """The summary's ``survey_drop`` when boat ``sysid`` (an int, or a JSON key) is the one
    dropped, else None."""
    drop = summary.get("survey_drop")
    return drop if drop and str(drop.get("sysid")) == str(sysid) else None


def survey_words(summary: dict) -> str | None:
    """The survey's completeness in the book's words (``survey complete: every line done``,
    ``survey not complete: 13 of 15 lines done, ...``); None without them."""
    completion = (summary.get("survey") or {}).get("completion")
    return f"survey {completion}" if completion else None


def story_lines(summary: dict) -> list[str]:
    """What the end of a run says beyond the per-boat lines (module docstring)."""
    out = []
    if summary.get("survey_drop"):
        out.append(drop_line(summary["survey_drop"]))
    if (said := survey_words(summary)) is not None:
        out.append(said)
    f = loss_figures(summary)
    if f is not None and f["sent"]:
        out.append(loss_line(f))
        if f["collided"]:
            out.append(jitter_line(f))
    return out


__all__ = [
    "drop_line",
    "drop_words",
    "dropped",
    "jitter_line",
    "loss_figures",
    "loss_line",
    "story_lines",
    "survey_words",
]
