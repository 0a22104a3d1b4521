"""Boats at 5 Hz through each radio profile at the paper's 9.6 kbps budget (sans-IO, simulated).

Each oceano boat writes what the GCS's link plan for its radio tells it
(:func:`gcs.core.radioplan.plan_radio`, as :class:`gcs.core.replan.Replanner` plans a network):
one OCEANO_TELEMETRY frame of the plan's batch a cycle, real frames packed by the dialect, at the
plan's rate and cycle; on our TDMA (``transparent``, ``xbee``) in its slot after the GCS's beacon,
on SiK as soon as the batch is built (the plan's slot spans the whole cycle) with the HEARTBEAT
every 5 s that makes the radio report. One boat a SiK pair: the plan refuses the others (many
pairs are many networks). A stock boat sends GLOBAL_POSITION_INT + ATTITUDE + SCALED_IMU at 5 Hz
and a HEARTBEAT a second; the GCS beacons once a cycle. The radios: ``transparent`` at 9 600 baud
(960 B/s), ``sik`` (a pair) at 8 and 16 kbit/s, the air rates either side of 9.6,
``sik-multipoint`` at 16 kbit/s with a node per boat, and ``xbee`` at its 10 kbit/s RF rate (our
TDMA planned at 9 600 baud). For each profile and fleet size it prints the plan, the samples
delivered, the sample age p99 (GCS arrival minus the sample's time, s), the SiK buffer's
high-water mark and overflow, and the largest fleet held (a plan at 5 Hz refusing nobody, ≥ 99 %
of samples, age p99 ≤ 2 s), next to standard MAVLink through the same radio.

``--gcs-view`` runs the GCS itself instead (its sans-IO core, three SITL boats with missions, a SiK
pair between them, :mod:`gcs.sitl.harness`): what the GCS hears of its radio (RADIO_STATUS
reports, rssi, the lowest txbuf), the radio's buffer high-water mark and overflow on the GCS's
side, and the sub-waypoints the boats reached, with the uplink gated on txbuf
(:mod:`gcs.core.radio`) and without, on the default radio and on one slower than the link plan
assumes.

    python benchmarks/radios.py [--seconds 60] [--max-boats 31]
    python benchmarks/radios.py --gcs-view [--seconds 60]
    python benchmarks/radios.py --boats-view [--seconds 60]

``--boats-view``: the same run seen from the boats' radio on slow SiK settings, the boats beating
under the plan for their radio's report (:mod:`simulator.vehicle.radioflow`: a HEARTBEAT every
5 s, telemetry thinned on txbuf) or silent as before: the reports they heard, the slowdown they
reached, the boats' radio's buffer high-water mark and overflow, samples fused, sub-waypoints
reached and the GCS's rejoins (a beat taken for a request for a new slot: none).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

import dialect as mav
from dialect.budget import realistic_samples
from dialect.messages import Telemetry
from dialect.stream import Encoder, Frame, FrameParser
from gcs.core import CoreConfig
from gcs.core.linkplan import HEARTBEAT_BYTES, ChannelPlan, VesselTraffic
from gcs.core.radioplan import RadioProfile, plan_radio
from gcs.errors import LinkPlanError
from simulator.radio import BOATS, GCS, Delivery, RadioParams, make_radio
from simulator.radio.sik import SikParams
from simulator.radio.xbee import (
    BROADCAST,
    ApiDecoder,
    ReceivePacket,
    TransmitRequest,
    XBeeParams,
    encode,
)
from simulator.vehicle.radioflow import RADIO_HEARTBEAT_S

RATE_HZ = 5.0
BATCH = 5


def _heartbeat(enc: Encoder) -> bytes:
    """A HEARTBEAT frame (an ArduPilot Rover's, as the SITL boat's)."""
    return enc.encode(mav.mavlink_map[0](10, 3, 0, 0, 0, 3))


Write = tuple[float, int, bytes, list[float]]  # (t_s, boat, bytes, sample times)


def _oceano_writes(
    plan: ChannelPlan, profile: RadioProfile, n_boats: int, seconds: float
) -> list[Write]:
    """Every oceano boat's writes under the GCS's ``plan``: one OCEANO_TELEMETRY frame of the
    plan's batch a cycle, in its slot (our TDMA: at the slot's start after the beacon) or as soon
    as the batch is built (SiK: a slot of the whole cycle; the boats' sample clocks a share of the
    cycle apart), and on SiK the HEARTBEAT every 5 s that makes the radio report."""
    cycle, batch = plan.cycle_s, plan.batch_len
    samples = realistic_samples(n=int(seconds * plan.rate_hz) + batch, rate_hz=plan.rate_hz)
    beacon_s = HEARTBEAT_BYTES / plan.bytes_per_s
    out: list[Write] = []
    for k, slot in enumerate(plan.slots[:n_boats]):
        enc = Encoder(slot.sysid, 1)
        phase = k * cycle / max(1, len(plan.slots))
        for c in range(int(seconds / cycle)):
            rows = tuple(samples[c * batch : (c + 1) * batch])
            if profile.own_tdma:
                # the batch of the cycle before, in this cycle's slot
                t = (c + 1) * cycle + beacon_s + slot.start_s
                times = [c * cycle + (i + 1) / plan.rate_hz for i in range(batch)]
            else:
                times = [phase + c * cycle + (i + 1) / plan.rate_hz for i in range(batch)]
                t = times[-1] + 0.005  # sent as soon as built
            frame = enc.encode(Telemetry(rows, steps=plan.step_mult, coarse=True))
            if not profile.own_tdma and c % round(RADIO_HEARTBEAT_S / cycle) == 0:
                frame += _heartbeat(enc)
            out.append((t, k, frame, times))
    out.sort(key=lambda w: (w[0], w[1]))
    return out


def _stock_writes(n_boats: int, seconds: float) -> list[Write]:
    """``(t_s, boat, bytes, sample times)`` of every stock boat's write, in time order: its three
    streams at 5 Hz and a HEARTBEAT a second, boats a share of the second apart."""
    out: list[Write] = []
    for k in range(n_boats):
        enc = Encoder(k + 1, 1)
        slot = 0.8 * k / n_boats  # the GCS's beacon is in the period's last fifth
        for sec in range(int(seconds)):
            for i in range(BATCH):
                t = sec + (i + slot) / RATE_HZ
                frames = [
                    enc.encode(mav.mavlink_map[33](int(t * 1e3), 0, 0, 0, 0, 0, 0, 0, 0)),
                    enc.encode(mav.mavlink_map[30](int(t * 1e3), 0, 0, 0, 0, 0, 0)),
                    enc.encode(mav.mavlink_map[26](int(t * 1e3), *(0,) * 9)),
                ]
                data = b"".join(frames) + (_heartbeat(enc) if i == 0 else b"")
                out.append((t, k, data, [t]))
    out.sort(key=lambda w: (w[0], w[1]))
    return out


def gcs_plan(profile: RadioProfile, n_boats: int) -> tuple[ChannelPlan, int]:
    """The GCS's plan of one network of ``n_boats`` oceano boats on ``profile``'s radio (what
    :class:`gcs.core.replan.Replanner` makes), and how many it refuses."""
    plan, refused = plan_radio(
        profile,
        [VesselTraffic(s) for s in range(1, n_boats + 1)],
        steps=CoreConfig().steps,
        max_frame_bytes=profile.packet_bytes,
    )
    return plan, len(refused)


def run(
    profile: str, n_boats: int, seconds: float, stock: bool, air_kbps: int = 16
) -> dict[str, Any]:
    channel = RadioParams()  # 9 600 baud, 8N1
    nodes = max(2, n_boats + 1)
    radio = make_radio(
        profile,
        channel,
        seed=1,
        sik=SikParams(air_rate_kbps=air_kbps, node_count=nodes),
        xbee=XBeeParams(),
    )
    prof = RadioProfile(
        profile,  # type: ignore[arg-type]
        air_rate_kbps=air_kbps,
        node_count=nodes if profile == "sik-multipoint" else None,
    )
    try:
        plan, refused = gcs_plan(prof, n_boats)
    except LinkPlanError as exc:
        if not stock:
            return {"delivered": 0.0, "age_p99_s": float("inf"), "error": str(exc)}
        plan, refused = gcs_plan(prof, 1)  # (the stock boats keep to no plan)
    if stock:
        writes, cycle, gcs_offset = _stock_writes(n_boats, seconds), 1.0, 0.85
    else:
        writes, cycle, gcs_offset = _oceano_writes(plan, prof, n_boats, seconds), plan.cycle_s, 0.0
    gcs_enc = Encoder(255, 190)
    sent_at: dict[tuple[int, int], list[float]] = {}  # (sysid, seq) -> sample times
    parser, api = FrameParser(), ApiDecoder()
    ages: list[float] = []
    delivered = 0
    next_gcs = gcs_offset  # the GCS's beacon: a cycle's start under its plan

    def collect(deliveries: list[Delivery]) -> None:
        nonlocal delivered
        for d in deliveries:
            if d.side != GCS:
                continue
            data = d.data
            if profile == "xbee":
                data = b"".join(f.data for f in api.feed(data) if isinstance(f, ReceivePacket))
            for e in parser.feed(data):
                if isinstance(e, Frame) and (e.sysid, e.seq) in sent_at:
                    times = sent_at.pop((e.sysid, e.seq))
                    delivered += len(times)
                    ages.extend(d.t_s - t for t in times)

    total = 0
    for t, k, data, times in writes:
        while next_gcs < t:
            hb = _heartbeat(gcs_enc)
            up = encode(TransmitRequest(0, BROADCAST, hb)) if profile == "xbee" else hb
            collect(radio.deliveries(next_gcs))
            radio.transmit(next_gcs, GCS, up, (GCS, "gcs"))
            next_gcs += cycle
        # the sample-bearing frame's (sysid, seq): its first frame in this write
        seq = data[4] if data[0] == 0xFD else data[2]
        sent_at[(k + 1 if stock else plan.slots[k].sysid, seq)] = times
        total += len(times)
        collect(radio.deliveries(t))
        radio.transmit(t, BOATS, data, (BOATS, f"boat{k}"))
    collect(radio.deliveries(seconds + 30.0))
    st = radio.stats.as_dict()
    return {
        "delivered": delivered / total if total else 0.0,
        "age_p99_s": float(np.percentile(ages, 99)) if ages else float("inf"),
        "high_water": st.get("high_water_bytes"),
        "overflow": st.get("serial_overflow_bytes"),
        "rate_hz": plan.rate_hz,
        "cycle_s": plan.cycle_s,
        "refused": refused,
        "planned": len(plan.slots),
    }


def gcs_view(
    air_kbps: int, duty_pct: int, gated: bool, seconds: float, boats_beat: bool = True
) -> dict[str, Any]:
    """The GCS core and three SITL boats (missions assigned after 20 s) over a SiK pair;
    ``boats_beat``: the boats beat for their radio's report under the plan (False: they never
    do, ``radio_heartbeat_s=0``)."""
    from gcs.core import CoreConfig, GcsCore
    from gcs.sitl.harness import Harness
    from planner import bundled_mission_path, load_mission
    from simulator.fleet import SimFleet
    from simulator.radio.sik import SikLink
    from simulator.vehicle import VehicleConfig

    mission = load_mission(bundled_mission_path())
    core = GcsCore(CoreConfig(origin=mission.origin))
    if not gated:
        core.transmitter.flow = None
    radio = SikLink(SikParams(air_rate_kbps=air_kbps, duty_cycle_pct=duty_pct), seed=1)
    boats = VehicleConfig(radio_heartbeat_s=None if boats_beat else 0.0)
    sim = SimFleet(3, mission.origin, seed=1, config=boats)
    h = Harness(core, sim, radio, keep_states=False)
    h.run(20.0)
    for s in (1, 2, 3):
        request = {"verb": "assign", "sysid": s, "mission": str(bundled_mission_path())}
        core.command(request | {"offset_m": [0, 8 * (s - 1)], "start": True}, h.t_s)
    h.run(seconds)
    gcs_radio = radio.stats.as_dict()["per_radio"]["gcs"]
    boats_radio = radio.stats.as_dict()["per_radio"]["boats"]
    heard = core.status(h.t_s)["radios"].get("0", {"radios": []})["radios"]
    return {
        "vessels": sorted(core.vessels),
        "reports": sum(r["reports"] for r in heard),
        "rssi_dbm": heard[0]["rssi_dbm"] if heard else None,
        "min_txbuf": heard[0]["min_txbuf_pct"] if heard else None,
        "high_water": gcs_radio["high_water_bytes"],
        "overflow": gcs_radio["overflow_bytes"],
        "uplink_bytes": core.stats["uplink_bytes"],
        "reached": sum(v.path.current_index for v in core.vessels.values() if v.path),
        "boats_high_water": boats_radio["high_water_bytes"],
        "boats_overflow": boats_radio["overflow_bytes"],
        "boats_reports": min(c.telemetry.radio_reports for c in sim.cores),
        "boats_slowdown_ms": max(c.telemetry.slowdown_ms for c in sim.cores),
        "samples": sum(v.samples for v in core.vessels.values()),
        "rejoins": core.stats.get("rejoins", 0),
    }


def main_gcs_view(seconds: float) -> None:
    print(f"== the GCS's view: 3 SITL boats, missions, {seconds:.0f} s after 20 s of joining ==")
    print(
        f"{'radio':<22}{'uplink':<9}{'reports':>8}{'rssi dBm':>10}{'min txbuf':>10}"
        f"{'high water':>12}{'overflow':>10}{'uplink B':>10}{'reached':>9}  vessels"
    )
    for name, kbps, duty in (("sik 64 kbps", 64, 100), ("sik 16 kbps, 5 % duty", 16, 5)):
        for gated in (True, False):
            r = gcs_view(kbps, duty, gated, seconds)
            print(
                f"{name:<22}{'gated' if gated else 'blind':<9}{r['reports']:>8}"
                f"{r['rssi_dbm']:>10}{r['min_txbuf']:>9} %{r['high_water']:>10} B"
                f"{r['overflow']:>8} B{r['uplink_bytes']:>10}{r['reached']:>9}  {r['vessels']}"
            )


def main_boats_view(seconds: float) -> None:
    print(f"== the boats' view: 3 SITL boats, missions, {seconds:.0f} s after 20 s of joining ==")
    print(
        f"{'radio':<22}{'boats':<8}{'reports':>8}{'slowdown':>10}{'high water':>12}"
        f"{'overflow':>10}{'samples':>9}{'reached':>9}{'rejoins':>9}"
    )
    for duty in (8, 6, 5):
        for beat in (True, False):
            r = gcs_view(16, duty, True, seconds, boats_beat=beat)
            print(
                f"{f'sik 16 kbps, {duty} % duty':<22}{'beat' if beat else 'silent':<8}"
                f"{r['boats_reports']:>8}{r['boats_slowdown_ms']:>8}ms{r['boats_high_water']:>10} B"
                f"{r['boats_overflow']:>8} B{r['samples']:>9}{r['reached']:>9}{r['rejoins']:>9}"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument(
        "--max-boats",
        type=int,
        default=31,
        help="at most (a multipoint network: 31 and the master)",
    )
    ap.add_argument("--gcs-view", action="store_true", help="the GCS core and SITL boats over SiK")
    ap.add_argument(
        "--boats-view", action="store_true", help="the boats' radio: beating for its report or not"
    )
    args = ap.parse_args()
    if args.gcs_view:
        main_gcs_view(args.seconds)
        return
    if args.boats_view:
        main_boats_view(args.seconds)
        return
    cases = [
        ("transparent", "transparent", 16),
        ("sik 8 kbps", "sik", 8),
        ("sik 16 kbps", "sik", 16),
        ("sik-multipoint 16", "sik-multipoint", 16),
        ("xbee 10 kbps", "xbee", 16),
    ]
    for stock in (False, True):
        kind = "stock MAVLink (3 messages at 5 Hz)" if stock else "oceano, under the GCS's plan"
        print(f"\n== {kind} ==")
        print(f"{'radio':<20}{'held':>5}  at the largest fleet held / one more boat")
        for name, profile, kbps in cases:
            held, rows = 0, {}
            for n in range(1, args.max_boats + 1):
                r = run(profile, n, args.seconds, stock, kbps)
                rows[n] = r
                planned = stock or (r.get("rate_hz") == RATE_HZ and not r.get("refused"))
                if planned and r["delivered"] >= 0.99 and r["age_p99_s"] <= 2.0:
                    held = n
                elif n > held + 1:
                    break
            show = []
            for n in (held, held + 1):
                if n in rows:
                    show.append(f"{n}: {_row(rows[n], stock)}")
            print(f"{name:<20}{held:>5}  " + " / ".join(show))


def _row(r: dict[str, Any], stock: bool) -> str:
    if "error" in r:
        return "no plan (the channel holds fewer)"
    plan = "" if stock else f"plan {r['rate_hz']:g} Hz / {r['cycle_s']:g} s, "
    if not stock and r["refused"]:
        plan += f"{r['refused']} refused (one boat per SiK pair), "
    hw = "" if r["high_water"] is None else f", buffer {r['high_water']} B"
    ov = "" if not r["overflow"] else f", overflow {r['overflow']} B"
    return f"{plan}{100 * r['delivered']:.1f} %, p99 {r['age_p99_s']:.2f} s{hw}{ov}"


if __name__ == "__main__":
    main()
