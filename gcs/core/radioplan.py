"""The link plan of the radio under it: our own TDMA, or the radio's own time division.

:func:`plan_radio` plans a network for the radio its ``[radio] profile`` names
(:class:`RadioProfile`):

- ``transparent`` (a pipe at the configured baud) and ``xbee`` (a Digi XBee 900HP: CSMA with
  acknowledgements, payloads of at most 256 B) run our own TDMA,
  :func:`gcs.core.linkplan.plan_channel`, to the byte as before; the XBee's packet bounds every
  frame (``max_frame_bytes``).
- ``sik`` (point to point) and ``sik-multipoint`` (RFD's firmware) already divide the air in
  time: each radio sends in its own transmit window, the others listen. Slots of ours on top
  would fight the radio's: a boat's slot would open while its radio waits for its window, and
  its bytes would wait in the radio's buffer anyway. So on SiK every boat that holds a radio gets
  a **slot spanning the whole cycle** (start 0, length one cycle: the boat's transmitter then
  sends each frame as soon as it is built, :class:`simulator.vehicle.transmitter.LinkSchedule`),
  and the plan only budgets **the rate**: a boat's cycle of telemetry (its frames at the plan's
  steps, the HEARTBEAT every :data:`dialect.units.RADIO_HEARTBEAT_S` that makes its
  radio report, its depth summaries) must fit what its radio's windows carry
  (:func:`sik_budget`); when it does not, the cycle is lengthened, then the rate halved, as
  :func:`~gcs.core.linkplan.plan_channel` does. No depth slot: the depth frames go in the boat's
  own (whole-cycle) slot after its telemetry, and are budgeted with it.

What a SiK radio's windows carry, from its firmware's numbers (:class:`simulator.radio.sik_air.
SikTiming`, ``tdm_init``): a window of ``window`` ticks (three full packets, at most 131 ms), a
silence of two packet latencies after it, packets of at most ``max_xmit`` data bytes (250, 118 with
ECC, fewer when the window is short: 240 at 16 kbit/s, 113 at 8), each ``latency + n ·
ticks_per_byte`` on the air (a byte's ticks double with ECC); the frames either side build are
held to that packet (:attr:`RadioProfile.packet_bytes`). With MAVLink framing a packet holds
whole frames, so a window of packets of ``limit`` bytes carries ``⌊limit / F⌋ · F`` bytes of frames
of ``F`` bytes each packet. When every radio's window is full (the worst case: a radio with nothing
to send yields at once, giving the others more) one round is ``radios · (window + silence)``, and
each radio carries ``window bytes / round`` each way; a duty cycle below 100 % bounds that by
``duty · bytes / airtime`` of a window. Point to point there are two radios: the GCS's and the
boat's. Multipoint the master (the GCS's) and one node a boat (``node_count`` radios when the
profile says so, else as many as boats and one): every boat's share falls as boats join.

**One boat per SiK pair.** A point-to-point SiK pair is two radios; a third on the same net id
breaks their TDM (both answer the master's windows). A second vessel heard on a ``sik`` network
is refused (:class:`Refusal`, counted, never given a slot; the first keeps the pair): "one boat per
SiK pair; give it its own --link" (many pairs are many networks: ``--link URL?network=N``). On
``sik-multipoint`` the vessels beyond ``node_count - 1`` are refused the same way.

The GCS's own side: its radio's window is its own, so its uplink (beacon, link plans, windows) may
take its radio's whole share of the cycle, but never more than its serial buffer holds at once
less the fifth the flow control keeps free (:data:`gcs.core.radio.HOLD_BELOW_PCT`): the GCS writes
a cycle's uplink in one burst. The beacon still goes every cycle (the boats keep their phase, and
the radio reports after it).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from dialect import telemetry_codec as tc
from dialect.soundings import DEFAULT_CELL_M
from dialect.units import BAUD, RADIO_HEARTBEAT_S
from simulator.radio.profiles import PROFILES
from simulator.radio.profiles import max_frame_bytes as radio_packet_bytes
from simulator.radio.sik_air import (
    AIR_RATES_KBPS,
    SERIAL_BUFFER_BYTES,
    TICK_S,
    SikParams,
    SikTiming,
)

from ..errors import LinkPlanError
from .linkplan import (
    DEFAULT_GUARD_S,
    DEFAULT_JOIN_MINISLOT_S,
    DEFAULT_STEPS,
    HEARTBEAT_BYTES,
    MAX_JOIN_MINISLOTS,
    SIGNATURE_BYTES,
    ChannelPlan,
    Slot,
    VesselTraffic,
    plan_channel,
    telemetry_frame_bytes,
)
from .radio import HOLD_BELOW_PCT

ProfileName = Literal["transparent", "sik", "sik-multipoint", "xbee"]  # simulator's PROFILES
SIK_PROFILES = ("sik", "sik-multipoint")
#: The SiK's default air rate (kbit/s), the firmware's (and the emulator's).
DEFAULT_AIR_RATE_KBPS = SikParams().air_rate_kbps
MAX_SIK_NODES = 32  # RFD multipoint: node ids 0 (the master) .. 31
#: The smallest frame bound (B): the ``[radio] max_frame_bytes`` range's, what a link plan needs.
MIN_FRAME_CAP = 64


@dataclass(frozen=True)
class RadioProfile:
    """The radio under a network, as the link plan needs it (``[radio]`` of the configuration).

    Attributes
    ----------
    name : str
        One of :data:`simulator.radio.profiles.PROFILES`.
    air_rate_kbps : int
        SiK ``AIR_SPEED`` (kbit/s, one of :data:`simulator.radio.sik_air.AIR_RATES_KBPS`).
    ecc : bool
        SiK Golay ECC: packets of 118 B at twice the airtime a byte.
    duty_cycle_pct : int
        SiK ``DUTY_CYCLE``: the share of time (%) a radio may transmit.
    node_count : int or None
        ``sik-multipoint``: radios in the network, the master included (2..32); None: as many as
        the boats heard and one.
    """

    name: ProfileName = "transparent"
    air_rate_kbps: int = DEFAULT_AIR_RATE_KBPS
    ecc: bool = False
    duty_cycle_pct: int = 100
    node_count: int | None = None

    def __post_init__(self) -> None:
        if self.name not in PROFILES:
            raise LinkPlanError(f"radio profile {self.name!r}: one of {', '.join(PROFILES)}")
        if self.air_rate_kbps not in AIR_RATES_KBPS:
            raise LinkPlanError(
                f"radio air_rate_kbps = {self.air_rate_kbps!r}: a SiK air rate, one of "
                f"{AIR_RATES_KBPS}"
            )
        if not 1 <= self.duty_cycle_pct <= 100:
            raise LinkPlanError(f"radio duty_cycle_pct = {self.duty_cycle_pct!r}: need 1..100")
        if self.node_count is not None and not 2 <= self.node_count <= MAX_SIK_NODES:
            raise LinkPlanError(
                f"radio node_count = {self.node_count!r}: need 2..{MAX_SIK_NODES} (or none)"
            )

    @property
    def own_tdma(self) -> bool:
        """Whether the GCS runs its own time division on this radio (not on a SiK)."""
        return self.name not in SIK_PROFILES

    @property
    def packet_bytes(self) -> int | None:
        """The longest frame the radio carries whole (B; None: a transparent pipe has none).

        On SiK a packet's data at this air rate: 250 B (118 with ECC) where the window holds
        three full packets, fewer where it is short (``max_xmit``: 240 at 16 kbit/s, 113 at 8), so
        that no frame waits for its tail in the radio's next window; never below
        :data:`MIN_FRAME_CAP` (a longer frame then goes in pieces, as SiK sends it).
        """
        packet = radio_packet_bytes(self.name, self.ecc)
        if packet is None or self.own_tdma:
            return packet
        return max(MIN_FRAME_CAP, min(packet, self.timing().max_xmit))

    def timing(self) -> SikTiming:
        """The SiK TDM's numbers at these settings (ticks of 16 µs)."""
        return SikTiming.of(
            SikParams(
                air_rate_kbps=self.air_rate_kbps, ecc=self.ecc, duty_cycle_pct=self.duty_cycle_pct
            )
        )


@dataclass(frozen=True)
class SikBudget:
    """What one SiK radio's windows carry each way (bytes, seconds)."""

    radios: int  # in the round: the GCS's and the boats'
    frame_bytes: int  # the frames packed whole into packets
    window_bytes: int  # of frames, in one full window
    packets: int  # in one full window
    window_s: float
    silence_s: float
    airtime_s: float  # of one full window's packets
    bytes_per_s: float  # each radio's share, each way (the duty cycle's bound included)

    @property
    def round_s(self) -> float:
        """Every radio's window and silence once (s)."""
        return self.radios * (self.window_s + self.silence_s)


def sik_budget(profile: RadioProfile, radios: int, frame_bytes: int = 1) -> SikBudget:
    """Each radio's share of a SiK network of ``radios`` when every window is full, for frames of
    ``frame_bytes`` packed whole (1: bytes as they come; a frame longer than a packet is split).

    >>> b = sik_budget(RadioProfile("sik", air_rate_kbps=16), 2)
    >>> b.window_bytes, round(b.round_s, 4), round(b.bytes_per_s)
    (240, 0.2874, 835)
    """
    t = profile.timing()
    if radios < 2:
        raise LinkPlanError(f"a SiK network of {radios} radios: need 2 at least")
    rem, total, packets, air = t.window_ticks, 0, 0, 0
    while True:
        limit = min(t.max_xmit, (rem - t.packet_latency_ticks) // t.ticks_per_byte)
        n = limit if frame_bytes > t.max_xmit else (limit // frame_bytes) * frame_bytes
        if n <= 0:
            break
        total, packets = total + n, packets + 1
        air += t.packet_latency_ticks + n * t.ticks_per_byte
        rem -= t.packet_latency_ticks + n * t.ticks_per_byte
    window_s, silence_s = t.window_ticks * TICK_S, t.silence_ticks * TICK_S
    bps = total / (radios * (window_s + silence_s))
    duty = profile.duty_cycle_pct / 100.0
    if duty < 1 and air:
        bps = min(bps, duty * total / (air * TICK_S))
    return SikBudget(radios, frame_bytes, total, packets, window_s, silence_s, air * TICK_S, bps)


@dataclass(frozen=True)
class Refusal:
    """A vessel the radio has no room for: its system id and why (no slot; counted)."""

    sysid: int
    reason: str  # "one boat per SiK pair" | "sik-multipoint network full"

    def message(self, network: int) -> str:
        if self.reason == "one boat per SiK pair":
            return (
                f"system {self.sysid} on network {network}: refused, one boat per SiK pair; "
                "give it its own --link (URL?network=N)"
            )
        return (
            f"system {self.sysid} on network {network}: refused, the sik-multipoint network is "
            "full (node_count radios, the master included)"
        )


def plan_radio(
    profile: RadioProfile,
    vessels: Sequence[VesselTraffic],
    *,
    baud: int = BAUD,
    rate_hz: float = 5.0,
    cycle_s: float = 1.0,
    uplink_reserve: float = 0.15,
    guard_s: float = DEFAULT_GUARD_S,
    margin: float = 0.05,
    signed: bool = False,
    plan_id: int = 1,
    max_cycle_s: float = 4.0,
    min_rate_hz: float = 1.0,
    steps: tuple[int, ...] = DEFAULT_STEPS,
    encoding: str = "telemetry",
    order: Sequence[int] = (),
    join_minislot_s: float = DEFAULT_JOIN_MINISLOT_S,
    depth_bytes_per_s: float = 0.0,
    cell_m: float = DEFAULT_CELL_M,
    max_frame_bytes: int | None = None,
) -> tuple[ChannelPlan, tuple[Refusal, ...]]:
    """The plan of a network on ``profile``'s radio and the vessels it refuses (see the module
    docstring). Our own TDMA (``transparent``, ``xbee``): :func:`plan_channel` with these
    arguments, nothing refused. On SiK, ``baud``, ``uplink_reserve`` and ``guard_s`` are the
    radio's business and not used; ``max_frame_bytes`` (default the radio's packet) bounds the
    telemetry frame the cycle's batch makes."""
    if profile.own_tdma:
        plan = plan_channel(
            vessels,
            baud=baud,
            rate_hz=rate_hz,
            cycle_s=cycle_s,
            uplink_reserve=uplink_reserve,
            guard_s=guard_s,
            margin=margin,
            signed=signed,
            plan_id=plan_id,
            max_cycle_s=max_cycle_s,
            min_rate_hz=min_rate_hz,
            steps=steps,
            encoding=encoding,
            order=order,
            join_minislot_s=join_minislot_s,
            depth_bytes_per_s=depth_bytes_per_s,
            cell_m=cell_m,
        )
        return plan, ()
    return _plan_sik(
        profile,
        vessels,
        rate_hz=rate_hz,
        cycle_s=cycle_s,
        margin=margin,
        signed=signed,
        plan_id=plan_id,
        max_cycle_s=max_cycle_s,
        min_rate_hz=min_rate_hz,
        steps=steps,
        encoding=encoding,
        order=order,
        join_minislot_s=join_minislot_s,
        depth_bytes_per_s=depth_bytes_per_s,
        cell_m=cell_m,
        max_frame_bytes=max_frame_bytes,
    )


def boat_bytes_per_s(
    rate_hz: float,
    cycle_s: float,
    *,
    steps: tuple[int, ...] = DEFAULT_STEPS,
    signed: bool = False,
    margin: float = 0.05,
    depth_bytes_per_s: float = 0.0,
) -> tuple[float, int]:
    """(B/s, largest frame B) an oceano boat sends under a SiK plan: one OCEANO_TELEMETRY frame of
    ``rate_hz · cycle_s`` samples a cycle (with ``margin``), its radio HEARTBEAT, its depth
    summaries."""
    batch = max(1, round(rate_hz * cycle_s))
    frame = telemetry_frame_bytes(batch, steps, signed)
    sig = SIGNATURE_BYTES if signed else 0
    per_s = (
        frame * (1.0 + margin) / cycle_s
        + (HEARTBEAT_BYTES + sig) / RADIO_HEARTBEAT_S
        + depth_bytes_per_s
    )
    return per_s, frame


def _plan_sik(
    profile: RadioProfile,
    vessels: Sequence[VesselTraffic],
    *,
    rate_hz: float,
    cycle_s: float,
    margin: float,
    signed: bool,
    plan_id: int,
    max_cycle_s: float,
    min_rate_hz: float,
    steps: tuple[int, ...],
    encoding: str,
    order: Sequence[int],
    join_minislot_s: float,
    depth_bytes_per_s: float,
    cell_m: float,
    max_frame_bytes: int | None,
) -> tuple[ChannelPlan, tuple[Refusal, ...]]:
    if cycle_s <= 0 or rate_hz <= 0 or not 0 <= depth_bytes_per_s <= 65535:
        raise LinkPlanError(
            f"rate_hz={rate_hz}, cycle_s={cycle_s}, depth_bytes_per_s={depth_bytes_per_s}: need "
            "rate > 0, cycle > 0, 0..65535 B/s of depth"
        )
    if encoding != "telemetry":
        raise LinkPlanError(
            f"encoding={encoding!r} on a {profile.name} radio: its plan is for OCEANO_TELEMETRY"
        )
    steps = tc.check_steps(steps)
    multipoint = profile.name == "sik-multipoint"
    # Who holds a radio: the previous plan's, then oceano vessels by system id, then standard.
    kinds = {v.sysid: v.kind for v in vessels}
    kept = [s for s in dict.fromkeys(order) if kinds.get(s) == "oceano"]
    rest = sorted(s for s, k in kinds.items() if k == "oceano" and s not in kept)
    ranked = kept + rest + sorted(s for s, k in kinds.items() if k != "oceano")
    nodes = (profile.node_count or MAX_SIK_NODES) - 1 if multipoint else 1
    holders, refused = ranked[:nodes], ranked[nodes:]
    reason = "sik-multipoint network full" if multipoint else "one boat per SiK pair"
    refusals = tuple(Refusal(s, reason) for s in refused)
    oceano = [s for s in holders if kinds[s] == "oceano"]
    radios = (profile.node_count or len(holders) + 1) if multipoint else 2
    radios = max(2, radios)
    packet = min(max_frame_bytes or 10**9, profile.packet_bytes or 10**9)
    tried: list[str] = []
    rate, chosen = rate_hz, None
    while chosen is None:
        cycle = cycle_s
        while cycle <= max_cycle_s + 1e-9:
            need, frame = boat_bytes_per_s(
                rate,
                cycle,
                steps=steps,
                signed=signed,
                margin=margin,
                depth_bytes_per_s=depth_bytes_per_s,
            )
            have = sik_budget(profile, radios, frame).bytes_per_s
            tried.append(f"{rate:g} Hz, {cycle:g} s cycle: {need:.0f} of {have:.0f} B/s")
            batch = max(1, round(rate * cycle))
            if need <= have and frame <= packet and batch <= 255:
                chosen = (rate, cycle, batch, need / have)
                break
            cycle += cycle_s
        if chosen is None:
            if rate <= min_rate_hz:
                raise LinkPlanError(
                    f"a boat on a {profile.name} radio at {profile.air_rate_kbps} kbit/s"
                    + (" with ECC" if profile.ecc else "")
                    + (f", {profile.duty_cycle_pct} % duty" if profile.duty_cycle_pct < 100 else "")
                    + f" ({radios} radios) does not fit (tried {'; '.join(tried)})"
                )
            rate = max(min_rate_hz, rate / 2)
    rate, cycle, batch, load = chosen
    uplink = sik_budget(profile, radios)  # the GCS's radio: bytes as they come
    buffer_room = SERIAL_BUFFER_BYTES * (100 - HOLD_BELOW_PCT) // 100
    gcs_slot = round(min(cycle, buffer_room / uplink.bytes_per_s), 3)
    notes = [
        f"{profile.name} at {profile.air_rate_kbps} kbit/s"
        + (" with ECC" if profile.ecc else "")
        + f": the radio's TDM is the channel ({radios} radios, {uplink.bytes_per_s:.0f} B/s "
        "each way each); every boat sends freely in a slot of the whole cycle"
    ]
    if (rate, cycle) != (rate_hz, cycle_s):
        notes.append(
            f"asked {rate_hz:g} Hz in a {cycle_s:g} s cycle; the radio holds {rate:g} Hz in a "
            f"{cycle:g} s cycle (batches of {batch})"
        )
    free_nodes = max(0, (profile.node_count or MAX_SIK_NODES) - 1 - len(holders))
    minislots = min(MAX_JOIN_MINISLOTS, max(2, free_nodes if multipoint else 0))
    plan = ChannelPlan(
        plan_id,
        cycle,
        rate,
        batch,
        gcs_slot,
        tuple(Slot(s, 0.0, round(cycle, 3)) for s in oceano),
        0.0,  # no contention: each stock boat holds a radio of its own
        min(1.0, load),
        uplink.bytes_per_s,
        tuple(notes),
        steps,
        0.0,  # the radio's silence is its own guard
        0.0,
        join_minislot_s * minislots if join_minislot_s > 0 else 0.0,
        float(depth_bytes_per_s),
        float(cell_m),
    )
    return plan, refusals


__all__ = [
    "DEFAULT_AIR_RATE_KBPS",
    "MAX_SIK_NODES",
    "SIK_PROFILES",
    "ProfileName",
    "RadioProfile",
    "Refusal",
    "SikBudget",
    "boat_bytes_per_s",
    "plan_radio",
    "sik_budget",
]
