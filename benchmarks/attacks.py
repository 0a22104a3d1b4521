"""Hostile input at the trust boundary: parse cost per datagram, and the genuine boats under floods.

    python benchmarks/attacks.py [parse] [flood] [--boats 5] [--before 3] [--during 5] [--after 3]
                                 [--only NAME]

``parse``: microseconds per 65 507-byte datagram (the largest UDP payload) for the shapes that
cost a MAVLink parser most — random bytes, every byte a start marker (0xFD), a start marker
with a header that passes the cheap checks (known id, longest length) every ten bytes, and
valid frames back to back — and per datagram of 256 signed OCEANO_SAMPLEs with valid checksums
but a key the parsers do not hold (each one a CRC and a SHA-256 to refuse), for
:class:`dialect.stream.FrameParser` in datagram mode (with a verifier of the fleet key for the
signed shape) and, as the named peer on the same bytes, pymavlink's own
``MAVLink.parse_buffer`` (robust parsing; holding the fleet key for the signed shape).

``flood``: ``oceano gcs`` as its own process (no Zenoh; every published state to
``--states-out``), ``--boats`` genuine boats sending OCEANO_SAMPLE at 5 Hz from this process,
one datagram per sample, and an attacker process that floods the same UDP port from its own
socket for ``--during`` seconds between ``--before`` and ``--after`` seconds of calm. Signed
scenarios run the GCS with ``--signing-key`` on a fresh key (in a temporary directory, deleted
after) and sign the genuine boats' frames with it. Per attack: the genuine boats' published
state rate before, during and after the flood, the ratio of the during-rate to the same phase
of a run without attack (the peer: the unsigned or the signed "none", whichever matches), the
samples lost, the p99 of send-to-publication latency, and *forged*: published states the
attacker made (of an id that is not a genuine boat, or nearer the spoofed position than the
boat's own track). Target: >= 95 % of the peer's rate during each flood, nothing lost after it,
nothing forged.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

# This file's directory would hide nothing here, but run as a script the repo root is needed.
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import socket
import subprocess
import tempfile

import numpy as np

import dialect as mav
from dialect.messages import Valid, VesselSample
from dialect.signing import KEY_LEN, SignatureVerifier, create_key_file
from dialect.stream import MAX_PAYLOAD_LEN, Encoder, FrameParser
from gcs.demo import free_udp_port

DATAGRAM = 65_507
RATE_HZ = 5.0
EPOCH_S = 10.0  # sample clocks start 10 s before the run (a first sample time > 0)
SPOOF_LEAD_S = 2.5  # a spoofed sample claims a time this far ahead of the genuine boat's
SPOOF_OFFSET_M = 4200.0  # ... and a position this far (east) of the genuine boat's track
FAKE_IDS = range(100, 108)
SHAPE_KEY = bytes(range(32))  # the key the parse section's parsers hold
WRONG_KEY = bytes(range(64, 96))  # ... and the one the signed shape is signed with
WRONG_KEY_FRAMES = 256  # a datagram of the finding of issue 32


def track(t_s: float, boat: int) -> tuple[float, float]:
    """The genuine boat ``boat``'s (0-based) position (x_m, y_m) at sample time ``t_s``."""
    return 0.4 * t_s, 5.0 * boat


# --------------------------------------------------------------------------------- shapes
def shapes(n: int = DATAGRAM, seed: int = 0) -> dict[str, bytes]:
    """The worst-case datagrams of ``n`` bytes, by name."""
    rng = np.random.default_rng(seed)
    msgid = max(
        MAX_PAYLOAD_LEN, key=MAX_PAYLOAD_LEN.get
    )  # the longest message: the most bytes per CRC
    header = bytes(
        [0xFD, MAX_PAYLOAD_LEN[msgid], 0, 0, 0, 1, 1, msgid & 0xFF, msgid >> 8 & 0xFF, msgid >> 16]
    )
    enc = Encoder(1, 1)
    frame = enc.encode(VesselSample(1000, 1.0, 2.0, 0.5, 0.1, 0.0, 0.0, 0.3, 0.01, Valid.ALL))
    return {
        "random bytes": rng.integers(0, 256, n, dtype=np.uint8).tobytes(),
        "all 0xFD": b"\xfd" * n,
        "0xFD + max-length header": (header * (n // len(header) + 1))[:n],
        "valid frames back to back": frame * (n // len(frame)),
        SIGNED_SHAPE: wrong_key_datagram(range(1, 6)),
    }


SIGNED_SHAPE = f"valid CRC, wrong key, {WRONG_KEY_FRAMES} frames"


def wrong_key_datagram(sysids, t_s: float = 0.0, key: bytes = WRONG_KEY) -> bytes:
    """``WRONG_KEY_FRAMES`` OCEANO_SAMPLEs in the names of ``sysids`` (in turn), signed with ``key``
    and timestamped now: each passes every check but the signature."""
    sysids = list(sysids)
    encs = [Encoder(s, 1, signing_key=key) for s in sysids]
    return b"".join(
        encs[i % len(encs)].encode(
            VesselSample(
                int((t_s + EPOCH_S) * 1000) + i, 1.0, 2.0, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0, Valid.ALL
            )
        )
        for i in range(WRONG_KEY_FRAMES)
    )


def _best_us(fn, data: bytes, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn(data)
        best = min(best, time.perf_counter() - t0)
    return best * 1e6


def parse_section(repeat: int = 5) -> list[dict]:
    def verifier(name: str) -> SignatureVerifier | None:
        return SignatureVerifier(SHAPE_KEY) if name == SIGNED_SHAPE else None

    def ours(name: str, data: bytes) -> tuple[FrameParser, int]:
        p = FrameParser(datagram=True, verifier=verifier(name))
        return p, len(p.feed(data))

    def unbounded(
        name: str, data: bytes
    ) -> FrameParser:  # the parser without its per-datagram bounds
        p = FrameParser(
            datagram=True,
            verifier=verifier(name),
            max_rejects=sys.maxsize,
            max_frames=sys.maxsize,
            max_refused=sys.maxsize,
        )
        p.feed(data)
        return p

    def pymavlink(name: str, data: bytes) -> list:
        m = mav.MAVLink(None)
        m.robust_parsing = True  # bad data comes back as MAVLink_bad_data instead of an exception
        if name == SIGNED_SHAPE:
            m.signing.secret_key = SHAPE_KEY
        return m.parse_buffer(data) or []

    rows = []
    for name, data in shapes().items():
        p, events = ours(name, data)
        v = p.verifier
        peer_frames = sum(m.get_type() != "BAD_DATA" for m in pymavlink(name, data))
        rows.append(
            {
                "shape": name,
                "bytes": len(data),
                "events": events,
                "frames": p.stats.frames,
                "checks": sum(v.counts.values()) if v is not None else 0,
                "unbounded_checks": sum(unbounded(name, data).verifier.counts.values())
                if v is not None
                else 0,
                "ours_us": _best_us(lambda d, name=name: ours(name, d), data, repeat),
                "unbounded_us": _best_us(lambda d, name=name: unbounded(name, d), data, 1),
                "pymavlink_us": _best_us(lambda d, name=name: pymavlink(name, d), data, 1),
                "pymavlink_frames": peer_frames,
            }
        )
    print(
        f"parse: one datagram per shape; ours = FrameParser(datagram=True) best of {repeat}, "
        f"peer = pymavlink {mav.MAVLink.__module__.rsplit('.', 1)[-1]} "
        "MAVLink.parse_buffer (robust), one run"
    )
    print(
        "unbounded = the same parser without its per-datagram bounds "
        "(max_rejects, max_frames, max_refused); "
        "checks = signature checks made (the signed shape: one key, one SHA-256 each)"
    )
    head = (
        f"{'shape':<32} {'bytes':>6} {'ours us':>8} {'events':>6} {'frames':>6} {'checks':>6} "
        f"{'unbounded us':>12} {'its checks':>10} {'pymavlink us':>12} {'its frames':>10} "
        f"{'peer/ours':>9}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['shape']:<32} {r['bytes']:6d} {r['ours_us']:8.0f} {r['events']:6d} "
            f"{r['frames']:6d} {r['checks']:6d} {r['unbounded_us']:12.0f} "
            f"{r['unbounded_checks']:10d} {r['pymavlink_us']:12.0f} "
            f"{r['pymavlink_frames']:10d} {r['pymavlink_us'] / r['ours_us']:9.1f}"
        )
    return rows


# ---------------------------------------------------------------------------------- floods
ATTACKER = r"""
import os, socket, sys, time
kind, rate, seconds, port = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
sys.path.insert(0, sys.argv[5])
from benchmarks.attacks import attack_datagrams
datagrams = attack_datagrams(
    kind, boats=int(sys.argv[6]), start_s=float(sys.argv[7]), rate=rate, seconds=seconds
)
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 22)
dest = ("127.0.0.1", port)
sent = errors = 0
start = time.monotonic()
end = start + seconds
while (now := time.monotonic()) < end:
    due = int((now - start) * rate) + 1
    while sent < due:
        try:
            s.sendto(datagrams[sent % len(datagrams)], dest)
        except OSError:
            errors += 1
        sent += 1
    time.sleep(0.001)
print(sent, errors, time.monotonic() - start)
"""


@dataclasses.dataclass(frozen=True)
class Flood:
    """One scenario: what the attacker sends, how fast, and how the GCS runs."""

    kind: str | None  # attack_datagrams kind; None: no attacker (a peer run)
    rate: float = 0.0  # datagrams per second
    signed: bool = False  # GCS with --signing-key, genuine boats sign with it
    roster: bool = True  # GCS with --roster 1..boats


FLOODS = {
    "none": Flood(None),
    "none, signed": Flood(None, signed=True),
    "random 1 KB x 10 k/s": Flood("random", 10_000),
    "65 KB false markers x 200/s": Flood("markers", 200),
    "valid HEARTBEATs x 10 k/s": Flood("valid", 10_000),
    # ---- SPOOF / FAKE IDS (admission control in gcs/core.py) --------------------------------
    # "8 fake ids": OCEANO_SAMPLE of system ids 100-107, refused when the GCS runs with a roster
    # (--roster 1..boats); the genuine boats must not notice.
    "8 fake ids x 10 k/s": Flood("fake8", 10_000),
    # Without a roster only the key keeps them out: unsigned, they are refused as such.
    "8 fake ids, signed GCS, no roster x 10 k/s": Flood("fake8", 10_000, signed=True, roster=False),
    # "spoof": frames in the genuine boats' names from another address, 2.5 s ahead and 4.2 km
    # off. Unsigned, nothing at the boundary tells them apart; a fleet that signs refuses them
    # (BadKind.UNSIGNED / BAD_SIGNATURE), so no state may ever sit at the spoofed position.
    "spoof x 1 k/s": Flood("spoof", 1_000, signed=True),
    # "wrong key": datagrams of 256 OCEANO_SAMPLEs in the genuine boats' names, valid checksums,
    # fresh timestamps, signed with a key the GCS does not hold (issue 32: 300-800 of them a second
    # cost 2.3-5.5 ms each and cut the boats to 2.5-4.4 of their 5 states/s).
    f"wrong key, {WRONG_KEY_FRAMES} frames x 800/s": Flood("wrongkey", 800, signed=True),
}


def spoof_datagrams(boats: int, start_s: float, rate: float, seconds: float) -> list[bytes]:
    """OCEANO_SAMPLEs in the names of boats 1..``boats``, one per ``1 / rate`` s from ``start_s``
    (s after the genuine boats' first sample), alternately unsigned and signed with a key the GCS
    does not hold. Each claims the time the genuine boat will reach ``SPOOF_LEAD_S`` later, and a
    position ``SPOOF_OFFSET_M`` off its track; a signed one's timestamp leads the clock by as
    much (well inside the GCS's ``max_lead_s``, so only the key can refuse it)."""
    wall0 = time.time()
    n = int(rate * (seconds + 1))  # one more second: the pool must not wrap back in time
    now = [wall0]
    wrong_key = os.urandom(KEY_LEN)
    unsigned = [Encoder(s, 1) for s in range(1, boats + 1)]
    signed = [
        Encoder(s, 1, signing_key=wrong_key, clock=lambda: now[0]) for s in range(1, boats + 1)
    ]
    out = []
    for i in range(n):
        b = i % boats
        t_s = start_s + i / rate + SPOOF_LEAD_S
        x, y = track(t_s, b)
        now[0] = wall0 + i / rate + SPOOF_LEAD_S
        enc = (unsigned if i % 2 == 0 else signed)[b]
        out.append(
            enc.encode(
                VesselSample(
                    int(round((t_s + EPOCH_S) * 1000)),
                    x + SPOOF_OFFSET_M,
                    y,
                    0.4,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    Valid.ALL,
                )
            )
        )
    return out


def attack_datagrams(
    kind: str, *, boats: int = 5, start_s: float = 0.0, rate: float = 1000.0, seconds: float = 1.0
) -> list[bytes]:
    """A pool of attack datagrams of one kind (cycled through by the attacker)."""
    rng = np.random.default_rng(1)
    if kind == "random":
        return [rng.integers(0, 256, 1024, dtype=np.uint8).tobytes() for _ in range(256)]
    if kind == "markers":
        return [shapes()["0xFD + max-length header"]]
    if kind == "valid":
        enc = Encoder(255, 190)
        return [
            enc.encode(
                mav.MAVLink_heartbeat_message(
                    mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3
                )
            )
            for _ in range(256)
        ]
    if kind == "fake8":
        encs = [Encoder(s, 1) for s in FAKE_IDS]
        return [
            encs[i % 8].encode(
                VesselSample(1000 + i, 1.0, 2.0, 0.5, 0.1, 0.0, 0.0, 0.3, 0.01, Valid.ALL)
            )
            for i in range(256)
        ]
    if kind == "spoof":
        return spoof_datagrams(boats, start_s, rate, seconds)
    if kind == "wrongkey":
        return [
            wrong_key_datagram(range(1, boats + 1), start_s + i, os.urandom(KEY_LEN))
            for i in range(16)
        ]
    raise ValueError(f"attack kind {kind!r}")


def _wait_started(pid: int, timeout_s: float = 60.0) -> None:
    """Until the GCS has finished starting (imports, compiled kernels): its CPU goes idle."""

    def cpu() -> float:
        with open(f"/proc/{pid}/stat") as f:
            parts = f.read().rsplit(")", 1)[1].split()
        return (int(parts[11]) + int(parts[12])) / os.sysconf("SC_CLK_TCK")

    end = time.monotonic() + timeout_s
    time.sleep(0.5)
    while time.monotonic() < end:
        before = cpu()
        time.sleep(0.3)
        if cpu() - before < 0.03:
            return
    raise SystemExit(f"the GCS (pid {pid}) was still busy starting after {timeout_s:g} s")


def flood_run(
    name: str, flood: Flood, *, boats: int, before_s: float, during_s: float, after_s: float
) -> dict:
    with tempfile.TemporaryDirectory(prefix="oceano-attacks-") as tmp:
        return _flood_run(
            name,
            flood,
            Path(tmp),
            boats=boats,
            before_s=before_s,
            during_s=during_s,
            after_s=after_s,
        )


def _flood_run(
    name: str,
    flood: Flood,
    tmp: Path,
    *,
    boats: int,
    before_s: float,
    during_s: float,
    after_s: float,
) -> dict:
    kind, rate = flood.kind, flood.rate
    port = free_udp_port()
    out = tmp / "states.jsonl"
    cmd = [
        sys.executable,
        "-m",
        "gcs.cli",
        "gcs",
        "--link",
        f"udpin:127.0.0.1:{port}",
        "--no-zenoh",
        "--states-out",
        str(out),
        "--lost-after",
        "30",
    ]
    if flood.roster:
        cmd += ["--roster", ",".join(str(s) for s in range(1, boats + 1))]
    key = None
    if flood.signed:
        key = create_key_file(tmp / "fleet.key")
        cmd += ["--signing-key", str(tmp / "fleet.key")]
    gcs = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    root = str(Path(__file__).resolve().parents[1])
    attacker = None
    try:
        _wait_started(gcs.pid)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        encs = [Encoder(s, 1, signing_key=key) for s in range(1, boats + 1)]
        total_s = before_s + during_s + after_s
        period = 1.0 / RATE_HZ
        plan = []  # (offset_s, boat, time_boot_ms)
        for k in range(int(total_s * RATE_HZ)):
            for b in range(boats):
                plan.append(
                    (k * period + b * period / boats, b, int(round((k * period + EPOCH_S) * 1000)))
                )
        sent_wall: dict[tuple[int, int], float] = {}
        start = time.monotonic()
        wall0 = time.time()
        for offset_s, b, t_ms in plan:
            if attacker is None and kind is not None and offset_s >= before_s:
                attacker = subprocess.Popen(
                    [
                        sys.executable,
                        "-c",
                        ATTACKER,
                        kind,
                        str(rate),
                        str(during_s),
                        str(port),
                        root,
                        str(boats),
                        repr(offset_s),
                    ],
                    stdout=subprocess.PIPE,
                    text=True,
                )
            delay = start + offset_s - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            x, y = track(t_ms / 1000 - EPOCH_S, b)
            frame = encs[b].encode(
                VesselSample(t_ms, x, y, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0, Valid.ALL)
            )
            sent_wall[(b + 1, t_ms)] = time.time()
            sock.sendto(frame, ("127.0.0.1", port))
        attack = {"sent": 0}
        if attacker is not None:
            sent, errors, took = attacker.communicate(timeout=during_s + 30)[0].split()
            attack = {"sent": int(sent), "errors": int(errors), "rate": int(sent) / float(took)}
        time.sleep(2.0)
    finally:
        if attacker is not None and attacker.poll() is None:
            attacker.kill()
        gcs.terminate()
        gcs.wait(15)
    states = [json.loads(line) for line in out.read_text().splitlines()] if out.exists() else []
    states = [p for p in states if p.get("schema") == "oceano.state/1"]
    # What the attacker made: a vessel that is not a genuine boat, or a genuine boat's state
    # nearer the spoofed position than its own track.
    foreign = [p for p in states if not 1 <= p["sysid"] <= boats]
    states = [p for p in states if 1 <= p["sysid"] <= boats]
    off_m = []
    for p in states:
        x, y = track(p["t_s"] - EPOCH_S, p["sysid"] - 1)
        off_m.append(float(np.hypot(p["x_m"] - x, p["y_m"] - y)))
    spoofed = sum(d > SPOOF_OFFSET_M / 2 for d in off_m)
    states = [
        p for p, d in zip(states, off_m) if d <= SPOOF_OFFSET_M / 2
    ]  # the rates are the genuine ones
    # Phases by publication time (wall_s, from the run's start): the rate the operators saw.
    pub = np.array([p["wall_s"] - wall0 for p in states])
    phases = {
        "before": (0.5, before_s),
        "during": (before_s, before_s + during_s),
        "after": (before_s + during_s, before_s + during_s + after_s),
    }
    rates = {k: float(((pub >= a) & (pub < b)).sum() / (b - a)) for k, (a, b) in phases.items()}
    got = {(p["sysid"], round(p["t_s"] * 1000)) for p in states}
    lat = [
        p["wall_s"] - sent_wall[key]
        for p in states
        if (key := (p["sysid"], round(p["t_s"] * 1000))) in sent_wall
    ]
    lost = {}
    for k, (a, b) in phases.items():
        keys = [key for key in sent_wall if a <= (key[1] / 1000 - EPOCH_S) < b]
        lost[k] = sum(key not in got for key in keys)
    return {
        "attack": name,
        "signed": flood.signed,
        "rates": rates,
        "lost": lost,
        "sent": len(sent_wall),
        "received": len(got & set(sent_wall)),
        "forged": len(foreign) + spoofed,
        "foreign_ids": sorted({p["sysid"] for p in foreign}),
        "max_off_track_m": max(off_m, default=0.0),
        "p99_ms": float(np.percentile(lat, 99) * 1000) if lat else float("nan"),
        "attacker": attack,
    }


def flood_section(
    boats: int, before_s: float, during_s: float, after_s: float, only: list[str] | None
) -> list[dict]:
    chosen = {
        name: f
        for name, f in FLOODS.items()
        if not only or f.kind is None or any(o in name for o in only)
    }
    # Only the peers the chosen attacks are compared with (the unsigned one at least, as before).
    chosen = {
        name: f
        for name, f in chosen.items()
        if f.kind is not None
        or not f.signed
        or any(g.signed for g in chosen.values() if g.kind is not None)
    }
    rows = [
        flood_run(name, f, boats=boats, before_s=before_s, during_s=during_s, after_s=after_s)
        for name, f in chosen.items()
    ]
    peer = {r["signed"]: r["rates"] for r in rows if FLOODS[r["attack"]].kind is None}
    print(
        f"flood: {boats} boats x {RATE_HZ:g} Hz OCEANO_SAMPLE, one datagram each, "
        f"{before_s:g} s calm, {during_s:g} s flood, {after_s:g} s calm; "
        "peer = the same run without attack, signed or not as the attack's; "
        "forged = published states the attacker made"
    )
    width = max(len(r["attack"]) for r in rows)
    head = (
        f"{'attack':<{width}} {'signed':>6} {'sent/s':>7} {'before/s':>8} {'during/s':>8} "
        f"{'after/s':>7} {'during/peer':>11} {'lost b/d/a':>11} {'p99 ms':>7} {'forged':>6}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        a = r["attacker"]
        lost = r["lost"]
        r["during_peer"] = r["rates"]["during"] / peer[r["signed"]]["during"]
        print(
            f"{r['attack']:<{width}} {'yes' if r['signed'] else 'no':>6} {a.get('rate', 0):7.0f} "
            f"{r['rates']['before']:8.1f} {r['rates']['during']:8.1f} {r['rates']['after']:7.1f} "
            f"{r['during_peer']:11.0%} {lost['before']:>3}/{lost['during']:>3}/{lost['after']:>3} "
            f"{r['p99_ms']:7.1f} {r['forged']:6d}"
        )
    for r in rows:
        if r["forged"] or r["foreign_ids"]:
            print(
                f"  {r['attack']}: states of ids {r['foreign_ids']}, "
                f"furthest {r['max_off_track_m']:.0f} m off track"
            )
    print(
        "furthest genuine state from its boat's track: "
        f"{max(r['max_off_track_m'] for r in rows):.2f} m "
        f"(a spoofed one would be ~{SPOOF_OFFSET_M:.0f} m off)"
    )
    ok = all(
        r["during_peer"] >= 0.95 and r["lost"]["after"] == 0 and r["forged"] == 0 for r in rows
    )
    print(
        "target (>= 95 % of the peer's rate during every flood, nothing lost after, "
        "nothing forged): "
        f"{'yes' if ok else 'NO'}"
    )
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "sections", nargs="*", default=["parse", "flood"], help="parse, flood (default both)"
    )
    ap.add_argument("--boats", type=int, default=5)
    ap.add_argument("--before", type=float, default=3.0)
    ap.add_argument("--during", type=float, default=5.0)
    ap.add_argument("--after", type=float, default=3.0)
    ap.add_argument("--only", action="append", help="run only the floods whose name contains this")
    args = ap.parse_args(argv)
    if "parse" in args.sections:
        parse_section()
    if "flood" in args.sections:
        flood_section(args.boats, args.before, args.during, args.after, args.only)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
