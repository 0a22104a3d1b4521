"""The radios' own reports (RADIO_STATUS) and the flow control they drive, sans-IO.

A telemetry radio that frames MAVLink (SiK: 3DR, RFD900) injects a RADIO_STATUS (message 109,
system 51, component 68 on SiK; accepted here from any source) into its host's serial stream
once after each HEARTBEAT it forwards: ``rssi`` and ``noise`` as the radio itself hears the air,
``remrssi`` and ``remnoise`` as its peer does (SiK units, dBm ≈ value / 1.9 − 127), ``rxerrors``
(packets that failed their CRC), ``fixed`` (packets ECC corrected) and ``txbuf``, the percentage
of its serial buffer free when it took the HEARTBEAT. The radio is not a vessel: the core hands
each report here before admission (:meth:`RadioHealth.report`) and it never reaches the
registry, the plans or the fusion.

:class:`RadioHealth` keeps one :class:`RadioState` per radio heard (its network, the link it came
in on, its system and component ids) and one :class:`UplinkFlow` per network, the gate on the
GCS's uplink there (:mod:`gcs.core.transmit` asks it each cycle how many bytes may go). The rule
is ArduPilot's software flow control (``GCS_MAVLINK::handle_radio_status``) turned to a byte
budget: below :data:`HOLD_BELOW_PCT` % free the uplink holds back (the beacon alone goes: the
boats time their slots from it, and it is what makes the radio report again); below
:data:`SLOW_BELOW_PCT` % its share of the plan's budget halves (down to :data:`MIN_SHARE`);
above :data:`FAST_ABOVE_PCT` % it doubles back up to the whole budget. And nothing is written
that the radio could not take: the budget is also bounded by the free bytes the last report
implies (``txbuf`` × :data:`SIK_BUFFER_BYTES`) less what the GCS wrote since and less the
:data:`HOLD_BELOW_PCT` % kept free, counting nothing the radio may have sent meanwhile (so the
estimate can only be low). A network whose radio never reported, or stopped reporting for
``stale_after_s``, is not gated (a transparent radio, framing off).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

# The firmware's facts, written once (the emulator's): RADIO_STATUS's id, the 1 850-byte buffer
# that ``txbuf`` is a percentage of, and the dBm of a level.
from simulator.radio.sik import MSG_ID_RADIO_STATUS as RADIO_STATUS_ID
from simulator.radio.sik import SERIAL_BUFFER_BYTES as SIK_BUFFER_BYTES
from simulator.radio.sik import sik_to_dbm

from ..schemas import SCHEMA_RADIO

HOLD_BELOW_PCT, SLOW_BELOW_PCT, FAST_ABOVE_PCT = 20, 50, 90
#: The smallest share of the plan's uplink budget a slowed uplink keeps.
MIN_SHARE = 0.125
#: A radio silent this long (s) no longer gates its network's uplink.
STALE_AFTER_S = 10.0


def sik_dbm(value: int) -> float:
    """dBm of a SiK rssi or noise reading (0 … 255): value / 1.9 − 127, to 0.1 dB."""
    return round(sik_to_dbm(value), 1)


@dataclass(frozen=True)
class RadioReport:
    """One RADIO_STATUS: levels in SiK units (0 … 255), counters, ``txbuf_pct`` free (0 … 100)."""

    rssi: int
    remrssi: int
    noise: int
    remnoise: int
    rxerrors: int
    fixed: int
    txbuf_pct: int

    @classmethod
    def from_mavlink(cls, msg: Any) -> RadioReport:
        return cls(
            int(msg.rssi),
            int(msg.remrssi),
            int(msg.noise),
            int(msg.remnoise),
            int(msg.rxerrors),
            int(msg.fixed),
            min(int(msg.txbuf), 100),
        )


@dataclass
class RadioState:
    """One radio as its reports describe it; times in the core's seconds."""

    network: int
    link: str
    sysid: int
    compid: int
    first_s: float
    report: RadioReport
    heard_s: float
    reports: int = 1
    min_txbuf_pct: int = 100

    @property
    def name(self) -> str:
        """``<link>/<sysid>.<compid>``: one radio among those of its network."""
        return f"{self.link}/{self.sysid}.{self.compid}"

    def payload(self, now_s: float) -> dict[str, Any]:
        """What the bus, the consoles and ``status`` say of it (levels raw and in dBm)."""
        r = self.report
        return {
            "schema": SCHEMA_RADIO,
            "network": self.network,
            "radio": self.name,
            "link": self.link,
            "sysid": self.sysid,
            "compid": self.compid,
            "rssi": r.rssi,
            "remrssi": r.remrssi,
            "noise": r.noise,
            "remnoise": r.remnoise,
            "rssi_dbm": sik_dbm(r.rssi),
            "remrssi_dbm": sik_dbm(r.remrssi),
            "noise_dbm": sik_dbm(r.noise),
            "remnoise_dbm": sik_dbm(r.remnoise),
            "rxerrors": r.rxerrors,
            "fixed": r.fixed,
            "txbuf_pct": r.txbuf_pct,
            "min_txbuf_pct": self.min_txbuf_pct,
            "reports": self.reports,
            "age_s": round(max(0.0, now_s - self.heard_s), 3),
        }


@dataclass
class UplinkFlow:
    """The gate on the GCS's uplink on one network (see the module docstring)."""

    buffer_bytes: int = SIK_BUFFER_BYTES
    share: float = 1.0  # of the plan's uplink budget
    txbuf_pct: int = 100
    report_s: float = -math.inf
    written: int = 0  # bytes the GCS wrote since the last report
    counts: dict[str, int] = field(
        default_factory=lambda: {"held": 0, "slowed": 0, "capped": 0, "reports": 0}
    )

    def on_report(self, txbuf_pct: int, now_s: float) -> None:
        self.counts["reports"] += 1
        self.txbuf_pct, self.report_s, self.written = txbuf_pct, now_s, 0
        if txbuf_pct < SLOW_BELOW_PCT:
            self.share = max(MIN_SHARE, self.share / 2)
        elif txbuf_pct > FAST_ABOVE_PCT:
            self.share = min(1.0, self.share * 2)

    def free_bytes(self) -> int:
        """The radio's free buffer as the last report implies it, less what was written since."""
        return self.txbuf_pct * self.buffer_bytes // 100 - self.written

    def allowance(self, budget: int, now_s: float, stale_after_s: float) -> int:
        """Of ``budget`` bytes (the plan's, this cycle), how many may go."""
        if now_s - self.report_s > stale_after_s:
            return budget  # no report for long: the radio no longer says
        if self.txbuf_pct < HOLD_BELOW_PCT:
            self.counts["held"] += 1
            return 0
        allowed = int(budget * self.share)
        room = self.free_bytes() - HOLD_BELOW_PCT * self.buffer_bytes // 100
        if allowed < budget:
            self.counts["slowed"] += 1
        if room < allowed:
            self.counts["capped"] += 1
            allowed = max(room, 0)
        return allowed

    def summary(self) -> dict[str, Any]:
        return {
            "share": self.share,
            "txbuf_pct": self.txbuf_pct,
            "free_bytes": self.free_bytes(),
            **self.counts,
        }


class RadioHealth:
    """Every radio the GCS hears and each network's uplink gate (see the module docstring).

    Parameters
    ----------
    buffer_bytes : int
        The radios' serial buffer (bytes) that ``txbuf`` is a percentage of.
    stale_after_s : float
        A network whose radio has not reported for this long (s) is not gated.
    """

    def __init__(
        self, buffer_bytes: int = SIK_BUFFER_BYTES, stale_after_s: float = STALE_AFTER_S
    ) -> None:
        self.buffer_bytes = int(buffer_bytes)
        self.stale_after_s = float(stale_after_s)
        self.radios: dict[tuple[int, str, int, int], RadioState] = {}
        self.flows: dict[int, UplinkFlow] = {}

    def report(
        self, network: int, link: str, sysid: int, compid: int, msg: Any, now_s: float
    ) -> dict[str, Any]:
        """A RADIO_STATUS ``msg`` from ``sysid``/``compid`` on ``link`` of ``network``; returns
        the radio's ``oceano.radio/1`` payload (the core publishes it as
        ``Publish("radio", network, payload)``: for a radio, ``vid`` is the network's number)."""
        rep = RadioReport.from_mavlink(msg)
        key = (network, link, sysid, compid)
        state = self.radios.get(key)
        if state is None:
            state = self.radios[key] = RadioState(network, link, sysid, compid, now_s, rep, now_s)
        else:
            state.report, state.heard_s = rep, now_s
            state.reports += 1
        state.min_txbuf_pct = min(state.min_txbuf_pct, rep.txbuf_pct)
        flow = self.flows.get(network)
        if flow is None:
            flow = self.flows[network] = UplinkFlow(self.buffer_bytes)
        flow.on_report(rep.txbuf_pct, now_s)
        return state.payload(now_s)

    def allowance(self, network: int, budget: int, now_s: float) -> int:
        """How many of the plan's ``budget`` bytes the GCS may write on ``network`` now."""
        flow = self.flows.get(network)
        return budget if flow is None else flow.allowance(budget, now_s, self.stale_after_s)

    def wrote(self, network: int, nbytes: int) -> None:
        """The GCS wrote ``nbytes`` on ``network`` (into its radio's buffer)."""
        flow = self.flows.get(network)
        if flow is not None:
            flow.written += nbytes

    def status(self, now_s: float) -> dict[str, Any]:
        """``{"<network>": {"radios": [payload, ...], "uplink": gate}}`` of every network with a
        radio heard."""
        out: dict[str, Any] = {}
        for (network, *_), state in sorted(self.radios.items()):
            entry = out.setdefault(str(network), {"radios": []})
            entry["radios"].append(state.payload(now_s))
        for network, flow in sorted(self.flows.items()):
            out.setdefault(str(network), {"radios": []})["uplink"] = flow.summary()
        return out


__all__ = [
    "FAST_ABOVE_PCT",
    "HOLD_BELOW_PCT",
    "MIN_SHARE",
    "RADIO_STATUS_ID",
    "SIK_BUFFER_BYTES",
    "SLOW_BELOW_PCT",
    "STALE_AFTER_S",
    "RadioHealth",
    "RadioReport",
    "RadioState",
    "UplinkFlow",
    "sik_dbm",
]
