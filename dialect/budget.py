"""Link-budget arithmetic from frames actually packed.

How many boats share one 9.6 kbps half-duplex channel depends on the bytes each full sample
costs on the air. Rather than type those numbers in, this module packs a realistic run of
samples (a boat at survey speed with the simulated sensors' noise) through each encoding and
counts the bytes of the real frames, so MAVLink 2's trailing-zero truncation, the batch
codec's adaptive widths and signing are all accounted for exactly.

Encodings: ``standard`` (GLOBAL_POSITION_INT + ATTITUDE + SCALED_IMU), ``high_latency2``,
``oceano_sample`` (one OCEANO_SAMPLE per sample) and ``oceano_batch`` (OCEANO_SAMPLE_BATCH).
Besides, :func:`standard_boat` prices a whole stock autopilot (its stream set at ArduPilot's
typical rates, or at the rates the GCS sets with SET_MESSAGE_INTERVAL), which is what a
standard boat really costs on the shared channel (:mod:`gcs.standard`, :mod:`gcs.core.linkplan`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import depth_codec as dc
from ._generated import oceano as mav
from .errors import DialectRangeError
from .messages import DepthCells, SampleBatch, Valid, VesselSample
from .soundings import DEFAULT_CELL_M, CellSummary, DepthReport
from .stream import Encoder
from .units import BAUD, G_MPS2, bytes_per_s, compass_cdeg, compass_rad, deg_to_e7

BENCH_KEY = bytes(range(32))
HIGH_LATENCY2_MISSING = ("vx", "vy", "ax", "ay", "yaw_rate")
"""What HIGH_LATENCY2 cannot carry of a sample (it has ground speed, not velocity components;
its heading has 2 degree steps)."""

# A representative origin (Aalborg, the Limfjord) for the geodetic fields of standard messages.
_LAT0_DEG, _LON0_DEG = 57.05, 9.92
_M_PER_DEG_LAT = 111_320.0


@dataclass(frozen=True)
class LinkParams:
    """Parameters of a budget: channel, telemetry rate and what must stay free."""

    baud: int = BAUD
    rate_hz: float = 5.0
    batch_len: int = 5
    uplink_reserve: float = 0.15
    heartbeat_hz: float = 1.0
    signed: bool = False

    def __post_init__(self) -> None:
        for name, value, ok, allowed in (
            ("baud", self.baud, self.baud > 0, "> 0"),
            ("rate_hz", self.rate_hz, self.rate_hz > 0 and math.isfinite(self.rate_hz), "> 0"),
            ("batch_len", self.batch_len, 1 <= self.batch_len <= 255, "1 to 255"),
            ("uplink_reserve", self.uplink_reserve, 0 <= self.uplink_reserve < 1, "in [0, 1)"),
            ("heartbeat_hz", self.heartbeat_hz, self.heartbeat_hz >= 0, ">= 0"),
        ):
            if not ok:
                raise DialectRangeError(name, value, allowed)

    @property
    def bytes_per_s(self) -> float:
        """Channel capacity with 8N1 framing (10 bits on the air per byte)."""
        return bytes_per_s(self.baud)


@dataclass(frozen=True)
class EncodingBudget:
    """Cost of one encoding on the channel."""

    name: str
    description: str
    bytes_per_sample: float
    bytes_per_boat_s: float
    airtime_share: float
    max_boats: int
    missing: tuple[str, ...] = ()


def realistic_samples(n: int = 200, rate_hz: float = 5.0, seed: int = 7) -> list[VesselSample]:
    """A boat at 2 m/s on a gently curving course with the simulated sensors' noise.

    Sensor noise (1 sigma): GNSS position 0.5 m, GNSS velocity 0.05 m/s, accelerations
    0.05 m/s^2, compass 0.02 rad, gyro 0.005 rad/s; timestamps jitter by a few ms.
    """
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    t = np.arange(n) * dt
    yaw_rate = 0.05 * np.sin(2 * np.pi * t / 60.0)
    heading = 0.4 + np.cumsum(yaw_rate) * dt
    speed = 2.0
    x = 350.0 + np.cumsum(speed * np.cos(heading)) * dt
    y = -120.0 + np.cumsum(speed * np.sin(heading)) * dt
    ax_body = np.zeros(n)
    ay_body = speed * yaw_rate  # centripetal, to port when turning left
    noisy = (
        x + rng.normal(0, 0.5, n),
        y + rng.normal(0, 0.5, n),
        speed * np.cos(heading) + rng.normal(0, 0.05, n),
        speed * np.sin(heading) + rng.normal(0, 0.05, n),
        ax_body + rng.normal(0, 0.05, n),
        ay_body + rng.normal(0, 0.05, n),
        np.angle(np.exp(1j * (heading + rng.normal(0, 0.02, n)))),
        yaw_rate + rng.normal(0, 0.005, n),
    )
    times = np.round(1_000_000 + t * 1000 + rng.integers(-3, 4, n)).astype(int)
    return [
        VesselSample.from_values(int(times[k]), [float(v[k]) for v in noisy], Valid.ALL)
        for k in range(n)
    ]


def _standard_frames(enc: Encoder, s: VesselSample) -> list[bytes]:
    lat = _LAT0_DEG + s.y_m / _M_PER_DEG_LAT
    lon = _LON0_DEG + s.x_m / (_M_PER_DEG_LAT * math.cos(math.radians(_LAT0_DEG)))
    compass = compass_rad(s.heading_rad)  # NED yaw, clockwise from north
    gpi = mav.MAVLink_global_position_int_message(
        s.time_boot_ms,
        deg_to_e7(lat),
        deg_to_e7(lon),
        43_000,
        150,
        round(s.vy_mps * 100),
        round(s.vx_mps * 100),
        2,
        compass_cdeg(s.heading_rad),
    )
    att = mav.MAVLink_attitude_message(
        s.time_boot_ms, 0.021, -0.013, compass - math.pi, 0.004, -0.002, -s.yaw_rate_radps
    )
    imu = mav.MAVLink_scaled_imu_message(
        s.time_boot_ms,
        round(s.ax_body_mps2 / G_MPS2 * 1000),
        round(-s.ay_body_mps2 / G_MPS2 * 1000),
        -1003,
        3,
        -1,
        round(-s.yaw_rate_radps * 1000),
        212,
        -37,
        418,
        1850,
    )
    return [enc.encode(m) for m in (gpi, att, imu)]


def _high_latency2_frame(enc: Encoder, s: VesselSample) -> bytes:
    lat = _LAT0_DEG + s.y_m / _M_PER_DEG_LAT
    lon = _LON0_DEG + s.x_m / (_M_PER_DEG_LAT * math.cos(math.radians(_LAT0_DEG)))
    compass_deg = math.degrees(compass_rad(s.heading_rad))
    msg = mav.MAVLink_high_latency2_message(
        s.time_boot_ms,
        mav.MAV_TYPE_SURFACE_BOAT,
        mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
        10,
        deg_to_e7(lat),
        deg_to_e7(lon),
        43,
        0,
        int(compass_deg / 2) % 180,
        int(compass_deg / 2) % 180,
        12,
        40,
        0,
        0,
        round(math.hypot(s.vx_mps, s.vy_mps) * 5),
        3,
        12,
        8,
        12,
        9,
        0,
        78,
        4,
        0,
        0,
        0,
        0,
    )
    return enc.encode(msg)


def _heartbeat_bytes(enc: Encoder) -> int:
    hb = mav.MAVLink_heartbeat_message(
        mav.MAV_TYPE_SURFACE_BOAT,
        mav.MAV_AUTOPILOT_ARDUPILOTMEGA,
        mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_SAFETY_ARMED,
        10,
        mav.MAV_STATE_ACTIVE,
        3,
    )
    return len(enc.encode(hb))


#: ArduPilot's typical stream rates (SRx_ defaults as MAVProxy asks for them), Hz.
ARDUPILOT_STREAM_HZ = (
    ("GLOBAL_POSITION_INT", 4.0),
    ("ATTITUDE", 4.0),
    ("VFR_HUD", 4.0),
    ("GPS_RAW_INT", 2.0),
    ("SYS_STATUS", 1.0),
    ("MISSION_CURRENT", 1.0),
)
#: What the GCS sets with SET_MESSAGE_INTERVAL on a standard boat (:mod:`gcs.standard`), Hz;
#: 0 = off.
#: Fusion needs position, velocity and heading (GLOBAL_POSITION_INT, ATTITUDE); progress needs
#: MISSION_CURRENT; GPS_RAW_INT (the receiver's own fix, for fix quality and a raw-GNSS check) and
#: the rest are what a console shows and can come slowly.
REDUCED_STREAM_HZ = (
    ("GLOBAL_POSITION_INT", 2.0),
    ("ATTITUDE", 2.0),
    ("VFR_HUD", 0.0),
    ("GPS_RAW_INT", 0.5),
    ("SYS_STATUS", 0.2),
    ("MISSION_CURRENT", 1.0),
)


def _stream_frame(enc: Encoder, name: str, s: VesselSample) -> bytes:
    """One frame of a standard stream with realistic values from sample ``s``."""
    if name in ("GLOBAL_POSITION_INT", "ATTITUDE"):
        gpi, att, _ = _standard_frames(enc, s)
        return gpi if name == "GLOBAL_POSITION_INT" else att
    lat = _LAT0_DEG + s.y_m / _M_PER_DEG_LAT
    lon = _LON0_DEG + s.x_m / (_M_PER_DEG_LAT * math.cos(math.radians(_LAT0_DEG)))
    speed = math.hypot(s.vx_mps, s.vy_mps)
    cdeg = compass_cdeg(s.heading_rad)
    if name == "VFR_HUD":
        msg = mav.MAVLink_vfr_hud_message(speed, speed, cdeg // 100, 40, 0.0, 0.0)
    elif name == "GPS_RAW_INT":
        msg = mav.MAVLink_gps_raw_int_message(
            s.time_boot_ms * 1000,
            3,
            deg_to_e7(lat),
            deg_to_e7(lon),
            43_000,
            80,
            120,
            round(speed * 100),
            cdeg,
            12,
        )
    elif name == "SYS_STATUS":
        msg = mav.MAVLink_sys_status_message(
            0x3F, 0x3F, 0x3F, 100, 12600, 150, 95, 0, 0, 0, 0, 0, 0
        )
    elif name == "MISSION_CURRENT":
        msg = mav.MAVLink_mission_current_message(3, 8, mav.MISSION_STATE_ACTIVE, 1)
    else:
        raise DialectRangeError(
            "stream", name, "one of " + ", ".join(n for n, _ in ARDUPILOT_STREAM_HZ)
        )
    return enc.encode(msg)


def standard_boat(
    params: LinkParams = LinkParams(),
    rates_hz: Sequence[tuple[str, float]] = REDUCED_STREAM_HZ,
    name: str = "standard_boat",
    samples: list[VesselSample] | None = None,
) -> EncodingBudget:
    """What a stock autopilot costs on the channel with its streams at ``rates_hz``.

    Parameters
    ----------
    params : LinkParams
        Channel (``rate_hz`` and ``batch_len`` are not used: the streams set the rates).
    rates_hz : sequence of (message name, Hz)
        Stream rates; 0 = off. Default: what the GCS sets (:data:`REDUCED_STREAM_HZ`).
    name : str
    samples : list of VesselSample, optional
        Values the frames carry (default: a realistic run).

    Returns
    -------
    EncodingBudget
        ``bytes_per_sample`` is per GLOBAL_POSITION_INT (one fused sample each).
    """
    if samples is None:
        samples = realistic_samples(n=50)
    enc = Encoder(1, mav.MAV_COMP_ID_AUTOPILOT1, signing_key=BENCH_KEY if params.signed else None)
    rates = dict(rates_hz)
    per_s = _heartbeat_bytes(enc) * params.heartbeat_hz
    for stream, hz in rates.items():
        if hz < 0 or not math.isfinite(hz):
            raise DialectRangeError(f"rates_hz[{stream}]", hz, ">= 0")
        if hz:
            per_s += hz * sum(len(_stream_frame(enc, stream, s)) for s in samples) / len(samples)
    pos_hz = rates.get("GLOBAL_POSITION_INT", 0.0)
    usable = (1.0 - params.uplink_reserve) * params.bytes_per_s
    shown = ", ".join(f"{k} {v:g}" for k, v in rates.items() if v)
    return EncodingBudget(
        name,
        f"stock autopilot streams (Hz): {shown}",
        per_s / pos_hz if pos_hz else math.inf,
        per_s,
        per_s / params.bytes_per_s,
        int(usable // per_s),
    )


def standard_boats(params: LinkParams = LinkParams()) -> list[EncodingBudget]:
    """The two rows of a standard boat: ArduPilot's typical rates and the GCS's reduced ones."""
    return [
        standard_boat(params, ARDUPILOT_STREAM_HZ, "ardupilot_default"),
        standard_boat(params, REDUCED_STREAM_HZ, "standard_boat"),
    ]


def measure(
    params: LinkParams = LinkParams(), samples: list[VesselSample] | None = None
) -> list[EncodingBudget]:
    """Budget of every encoding, from frames packed from ``samples`` (default: a realistic run)."""
    if samples is None:
        samples = realistic_samples(rate_hz=params.rate_hz)
    key = BENCH_KEY if params.signed else None
    enc = Encoder(1, mav.MAV_COMP_ID_AUTOPILOT1, signing_key=key)
    hb_per_s = _heartbeat_bytes(enc) * params.heartbeat_hz
    n = len(samples) - len(samples) % params.batch_len
    per_sample = {
        "standard": sum(len(b) for s in samples for b in _standard_frames(enc, s)) / len(samples),
        "high_latency2": sum(len(_high_latency2_frame(enc, s)) for s in samples) / len(samples),
        "oceano_sample": sum(len(enc.encode(s)) for s in samples) / len(samples),
        "oceano_batch": sum(
            len(enc.encode(SampleBatch(tuple(samples[i : i + params.batch_len]))))
            for i in range(0, n, params.batch_len)
        )
        / n,
    }
    descriptions = {
        "standard": "GLOBAL_POSITION_INT + ATTITUDE + SCALED_IMU",
        "high_latency2": "HIGH_LATENCY2 (lacks " + ", ".join(HIGH_LATENCY2_MISSING) + ")",
        "oceano_sample": "OCEANO_SAMPLE",
        "oceano_batch": f"OCEANO_SAMPLE_BATCH of {params.batch_len}",
    }
    usable = (1.0 - params.uplink_reserve) * params.bytes_per_s
    out = []
    for name, bps in per_sample.items():
        per_boat = params.rate_hz * bps + hb_per_s
        out.append(
            EncodingBudget(
                name,
                descriptions[name],
                bps,
                per_boat,
                per_boat / params.bytes_per_s,
                int(usable // per_boat),
                HIGH_LATENCY2_MISSING if name == "high_latency2" else (),
            )
        )
    return out


def to_json(params: LinkParams, budgets: list[EncodingBudget]) -> dict[str, Any]:
    """One JSON-ready object: the link parameters and, per encoding, its figures."""
    return {
        "link": {
            "baud": params.baud,
            "bytes_per_s": params.bytes_per_s,
            "rate_hz": params.rate_hz,
            "batch_len": params.batch_len,
            "uplink_reserve": params.uplink_reserve,
            "heartbeat_hz": params.heartbeat_hz,
            "signed": params.signed,
        },
        "encodings": {
            b.name: {
                "description": b.description,
                "bytes_per_sample": round(b.bytes_per_sample, 2),
                "bytes_per_boat_s": round(b.bytes_per_boat_s, 2),
                "airtime_share": round(b.airtime_share, 4),
                "max_boats": b.max_boats,
                "missing": list(b.missing),
            }
            for b in budgets
        },
    }


def format_table(
    params: LinkParams, budgets: list[EncodingBudget], ratio_to: str | None = None
) -> str:
    """A plain-text table; with ``ratio_to``, a column of bytes per sample relative to it."""
    ref = next((b for b in budgets if b.name == ratio_to), None)
    head = (
        f"link {params.baud} baud 8N1 = {params.bytes_per_s:.0f} B/s, "
        f"{params.rate_hz:g} Hz per boat, "
        f"1 Hz HEARTBEAT, {params.uplink_reserve:.0%} uplink reserve, "
        f"{'signed' if params.signed else 'unsigned'}"
    )
    cols = f"{'encoding':<17} {'B/sample':>9} {'B/s/boat':>9} {'airtime':>8} {'max boats':>9}"
    if ref:
        cols += f" {'vs ' + ref.name:>14}"
    lines = [head, cols, "-" * len(cols)]
    for b in budgets:
        line = (
            f"{b.name:<17} {b.bytes_per_sample:>9.2f} {b.bytes_per_boat_s:>9.1f} "
            f"{b.airtime_share:>8.1%} {b.max_boats:>9d}"
        )
        if ref:
            line += f" {b.bytes_per_sample / ref.bytes_per_sample:>14.3f}"
        lines.append(line)
    for b in budgets:
        if b.name in ("ardupilot_default", "standard_boat"):
            lines.append(f"{b.name}: {b.description}")
    for b in budgets:
        if b.missing:
            lines.append(f"note: {b.name} cannot carry {', '.join(b.missing)}")
    return "\n".join(lines)


# -- the depth summaries (OCEANO_DEPTH_CELLS) ------------------------------------------------

#: The issue's survey: 5 m cells, 2 m/s, a 120° swath over 10 m of water (34.6 m: seven cells
#: across), one frame at most every :data:`DEPTH_FRAME_EVERY_S`.
SURVEY_SPEED_MPS = 2.0
SURVEY_DEPTH_M = 10.0
SURVEY_SWATH_DEG = 120.0
DEPTH_FRAME_EVERY_S = 10.0


def realistic_depth_cells(
    rows: int = 40,
    cell_m: float = DEFAULT_CELL_M,
    depth_m: float = SURVEY_DEPTH_M,
    swath_deg: float = SURVEY_SWATH_DEG,
    seed: int = 7,
) -> list[tuple[float, CellSummary]]:
    """Cells a multibeam boat closes on a survey line north at :data:`SURVEY_SPEED_MPS`, with the
    time (s) each is closed: a row across the swath each ``cell_m / speed`` s, west to east.

    The seabed slopes 2 % east and 1 % north with a 0.3 m swell of 60 m wavelength; a cell's
    hits fall from 60 under the boat to 20 at the swath's edges (a sounder of 0.02 m per sounding
    at nadir, twice that at the edge), its σ is the sounding's over √hits, its mean off the truth
    by that σ, its spread the soundings' (±2.5 σ) and the slope's across the cell.
    """
    rng = np.random.default_rng(seed)
    half_m = depth_m * math.tan(math.radians(swath_deg / 2))
    across = max(1, round(2 * half_m / cell_m))
    out = []
    for r in range(rows):
        t_s = (r + 1) * cell_m / SURVEY_SPEED_MPS
        for k in range(across):
            off = (k + 0.5) / across * 2 - 1  # -1 .. 1 across the swath
            i, j = 100 + k, -40 + r
            x, y = (i + 0.5) * cell_m, (j + 0.5) * cell_m
            truth = depth_m + 0.02 * (x - 500) + 0.01 * y + 0.3 * math.sin(2 * math.pi * x / 60)
            per_sounding = 0.02 * (1 + abs(off))
            hits = int(round(60 - 40 * abs(off)))
            sigma = per_sounding / math.sqrt(hits)
            depth = truth + rng.normal(0, sigma)
            spread = 2.5 * per_sounding + 0.5 * cell_m * 0.02
            out.append(
                (
                    t_s,
                    CellSummary(
                        i,
                        j,
                        depth,
                        sigma,
                        hits,
                        depth - spread * rng.uniform(0.6, 1),
                        depth + spread * rng.uniform(0.6, 1),
                    ),
                )
            )
    return out


@dataclass(frozen=True)
class DepthBudget:
    """What the depth summaries cost on the channel (one boat, frames every ``frame_every_s``)."""

    cells_per_s: float
    cells_per_frame: float
    bytes_per_frame: float
    bytes_per_cell: float  # of the packed cells, the frame's header and framing left out
    bytes_per_boat_s: float
    signed: bool


def depth_budget(
    frame_every_s: float = DEPTH_FRAME_EVERY_S,
    signed: bool = False,
    depth_step_m: float = dc.DEFAULT_DEPTH_STEP_M,
    cells: list[tuple[float, CellSummary]] | None = None,
) -> DepthBudget:
    """The depth traffic of the issue's survey from frames really packed and framed.

    The cells closed in each ``frame_every_s`` go in one frame (with a nadir depth); bytes are the
    MAVLink 2 frames' on the air (12 B framing, 25 signed).
    """
    if not frame_every_s > 0:
        raise DialectRangeError("frame_every_s", frame_every_s, "> 0")
    if cells is None:
        cells = realistic_depth_cells()
    enc = Encoder(1, mav.MAV_COMP_ID_AUTOPILOT1, signing_key=BENCH_KEY if signed else None)
    span_s = cells[-1][0]
    frames: list[list[CellSummary]] = []
    for t, c in cells:
        k = int((t - 1e-9) // frame_every_s)
        while len(frames) <= k:
            frames.append([])
        frames[k].append(c)
    total = packed = 0
    sent = [f for f in frames if f]
    for k, f in enumerate(sent):
        t_ms = 1_000_000 + int(1000 * frame_every_s * (k + 1))
        report = DepthReport(t_ms, DEFAULT_CELL_M, SURVEY_DEPTH_M, 120, tuple(f))
        total += len(enc.encode(DepthCells(report, depth_step_m)))
        empty = DepthReport(t_ms, DEFAULT_CELL_M, SURVEY_DEPTH_M, 120, tuple(f[:1]))
        packed += len(dc.pack(report, depth_step_m).data) - len(dc.pack(empty, depth_step_m).data)
    n = sum(len(f) for f in sent)
    return DepthBudget(
        n / span_s,
        n / len(sent),
        total / len(sent),
        packed / max(1, n - len(sent)),
        total / span_s,
        signed,
    )
