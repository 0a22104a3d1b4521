"""Boats at 5 Hz through each radio profile at the paper's 9.6 kbps budget (sans-IO, simulated).

Each boat writes what an oceano boat sends (one OCEANO_SAMPLE_BATCH of 5 samples and a HEARTBEAT
a second, in its own slot of a 1 s cycle: our TDMA) or what a stock boat sends (GLOBAL_POSITION_INT
+ ATTITUDE + SCALED_IMU at 5 Hz, a HEARTBEAT a second), real frames packed by the dialect; the
GCS beats once a second. The radios: ``transparent`` at 9 600 baud (960 B/s), ``sik`` (a pair, all
boats on the boat-side radio) at 8 and 16 kbit/s, the air rates either side of 9.6,
``sik-multipoint`` at 16 kbit/s with a node per boat, and ``xbee`` at its 10 kbit/s RF rate.
For each profile and fleet size it prints the samples delivered, the sample age p99 (GCS arrival
minus the sample's time, s), the SiK buffer's high-water mark and overflow, and the largest fleet
held (≥ 99 % of samples, age p99 ≤ 2 s), next to the transparent channel in the same run.

``--gcs-view`` runs the GCS itself instead (its sans-IO core, three SITL boats with missions, a SiK
pair between them, :mod:`gcs.sitl.harness`): what the GCS hears of its radio (RADIO_STATUS
reports, rssi, the lowest txbuf), the radio's buffer high-water mark and overflow on the GCS's
side, and the sub-waypoints the boats reached, with the uplink gated on txbuf
(:mod:`gcs.core.radio`) and without, on the default radio and on one slower than the link plan
assumes.

    python benchmarks/radios.py [--seconds 60] [--max-boats 16]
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
from dialect.messages import SampleBatch
from dialect.stream import Encoder, Frame, FrameParser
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

RATE_HZ = 5.0
BATCH = 5


def _heartbeat(enc: Encoder) -> bytes:
    """A HEARTBEAT frame (an ArduPilot Rover's, as the SITL boat's)."""
    return enc.encode(mav.mavlink_map[0](10, 3, 0, 0, 0, 3))


Write = tuple[float, int, bytes, list[float]]  # (t_s, boat, bytes, sample times)


def _writes(n_boats: int, seconds: float, stock: bool) -> list[Write]:
    """``(t_s, boat, bytes, sample times)`` of every boat write, in time order."""
    samples = realistic_samples(n=int(seconds * RATE_HZ) + BATCH, rate_hz=RATE_HZ)
    out: list[Write] = []
    for k in range(n_boats):
        enc = Encoder(k + 1, 1)
        slot = 0.8 * k / n_boats  # the GCS's slot is in the period's last fifth
        for sec in range(int(seconds)):
            if stock:
                for i in range(BATCH):
                    t = sec + (i + slot) / RATE_HZ
                    frames = [
                        enc.encode(mav.mavlink_map[33](int(t * 1e3), 0, 0, 0, 0, 0, 0, 0, 0)),
                        enc.encode(mav.mavlink_map[30](int(t * 1e3), 0, 0, 0, 0, 0, 0)),
                        enc.encode(mav.mavlink_map[26](int(t * 1e3), *(0,) * 9)),
                    ]
                    data = b"".join(frames) + (_heartbeat(enc) if i == 0 else b"")
                    out.append((t, k, data, [t]))
            else:
                t = sec + 1.0 + slot
                batch = tuple(samples[sec * BATCH : (sec + 1) * BATCH])
                data = enc.encode(SampleBatch(batch)) + _heartbeat(enc)
                out.append((t, k, data, [t - 1.0 + (i + 1) / RATE_HZ for i in range(BATCH)]))
    out.sort(key=lambda w: (w[0], w[1]))
    return out


def run(
    profile: str, n_boats: int, seconds: float, stock: bool, air_kbps: int = 16
) -> dict[str, Any]:
    channel = RadioParams()  # 9 600 baud, 8N1
    radio = make_radio(
        profile,
        channel,
        seed=1,
        sik=SikParams(air_rate_kbps=air_kbps, node_count=max(2, n_boats + 1)),
        xbee=XBeeParams(),
    )
    writes = _writes(n_boats, seconds, stock)
    gcs_enc = Encoder(255, 190)
    sent_at: dict[tuple[int, int], list[float]] = {}  # (sysid, seq) -> sample times
    parser, api = FrameParser(), ApiDecoder()
    ages: list[float] = []
    delivered = 0
    gcs_offset = 0.17 if stock else 0.85  # the GCS's slot, after the boats'
    next_gcs = gcs_offset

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
            next_gcs += 1.0
        # the sample-bearing frame's (sysid, seq): its first frame in this write
        seq = data[4] if data[0] == 0xFD else data[2]
        sent_at[(k + 1, seq)] = times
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
    ap.add_argument("--max-boats", type=int, default=16)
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
        print(f"\n== {'stock MAVLink (3 messages at 5 Hz)' if stock else 'oceano batch'} ==")
        print(f"{'radio':<20}{'held':>5}  at the largest fleet held / one more boat")
        for name, profile, kbps in cases:
            held, rows = 0, {}
            for n in range(1, args.max_boats + 1):
                r = run(profile, n, args.seconds, stock, kbps)
                rows[n] = r
                if r["delivered"] >= 0.99 and r["age_p99_s"] <= 2.0:
                    held = n
                elif n > held + 1:
                    break
            show = []
            for n in (held, held + 1):
                if n in rows:
                    r = rows[n]
                    hw = "" if r["high_water"] is None else f", buffer {r['high_water']} B"
                    ov = "" if not r["overflow"] else f", overflow {r['overflow']} B"
                    show.append(
                        f"{n}: {100 * r['delivered']:.1f} %, p99 {r['age_p99_s']:.2f} s{hw}{ov}"
                    )
            print(f"{name:<20}{held:>5}  " + " / ".join(show))


if __name__ == "__main__":
    main()
