"""Standard telemetry of a stock boat → :class:`~dialect.messages.VesselSample` (sans-IO).

A boat that knows no oceano dialect still reports GLOBAL_POSITION_INT, ATTITUDE and perhaps
SCALED_IMU / HIGHRES_IMU; :class:`SampleBuilder` makes a sample at each position report, with
validity bits from what arrived and how fresh it is. Sample time is the vehicle's
``time_boot_ms`` of GLOBAL_POSITION_INT, as for oceano boats, so the estimator sees the boat's
own sampling instants rather than the radio's queueing and MAVSDK's thread hops. Heading and yaw
rate come from the ATTITUDE nearest in boot time if within ``fresh_s``, else heading from
GLOBAL_POSITION_INT ``hdg`` (yaw rate invalid); body accelerations from SCALED_IMU(2) or
HIGHRES_IMU if as fresh, else invalid. RAW_IMU is ignored (uncalibrated).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dialect.messages import Valid, VesselSample
from dialect.units import G_MPS2, e7_to_deg, enu_from_compass, enu_from_compass_deg
from dialect.wrap import UINT32_RANGE, serial_delta
from planner import GeoOrigin, to_local


@dataclass
class _Stamped:
    t_ms: int
    values: tuple[float, ...]


class SampleBuilder:
    """Standard telemetry of one vehicle → :class:`VesselSample`, one per position report.

    Parameters
    ----------
    origin : GeoOrigin
        The fleet's origin: positions come out in its local ENU frame (m).
    fresh_s : float
        ATTITUDE and IMU readings further than this (s of boot time) from the position report
        are not used.
    """

    def __init__(self, origin: GeoOrigin, fresh_s: float = 0.5) -> None:
        self.origin = origin
        self.fresh_ms = int(round(fresh_s * 1000))
        self._att: _Stamped | None = None
        self._imu: _Stamped | None = None
        self.counts = {"positions": 0, "attitude_used": 0, "imu_used": 0, "hdg_used": 0}

    def on_message(self, name: str, f: dict) -> VesselSample | None:
        """Take one message (its name and fields, as pymavlink or MAVSDK's JSON give them)."""
        if name == "ATTITUDE":
            self._att = _Stamped(int(f["time_boot_ms"]), (float(f["yaw"]), float(f["yawspeed"])))
        elif name in ("SCALED_IMU", "SCALED_IMU2"):
            # mG, body FRD: forward stays, right becomes left (our body frame is x fwd, y port).
            self._imu = _Stamped(
                int(f["time_boot_ms"]),
                (float(f["xacc"]) * G_MPS2 / 1000, -float(f["yacc"]) * G_MPS2 / 1000),
            )
        elif name == "HIGHRES_IMU":
            self._imu = _Stamped(int(f["time_usec"]) // 1000, (float(f["xacc"]), -float(f["yacc"])))
        elif name == "GLOBAL_POSITION_INT":
            return self._sample(f)
        return None

    def _fresh(self, s: _Stamped | None, t_ms: int) -> _Stamped | None:
        """``s`` when it is within ``fresh_ms`` of ``t_ms`` (over the wrap too), else None."""
        if s is not None and abs(serial_delta(s.t_ms, t_ms, UINT32_RANGE)) <= self.fresh_ms:
            return s
        return None

    def _sample(self, f: dict) -> VesselSample:
        t_ms = int(f["time_boot_ms"])
        lat, lon = e7_to_deg(int(f["lat"])), e7_to_deg(int(f["lon"]))
        vals = [math.nan] * 8
        if not (lat == 0 and lon == 0):  # 0, 0 is "no fix" to ArduPilot and PX4
            x, y = to_local(lat, lon, self.origin)
            vals[0], vals[1] = float(x), float(y)
        vals[2], vals[3] = (
            int(f["vy"]) / 100.0,
            int(f["vx"]) / 100.0,
        )  # NED north/east → ENU east/north
        if (att := self._fresh(self._att, t_ms)) is not None:
            yaw, yawspeed = att.values
            vals[6] = enu_from_compass(yaw)
            vals[7] = -yawspeed
            self.counts["attitude_used"] += 1
        elif int(f.get("hdg", 65535)) != 65535:
            vals[6] = enu_from_compass_deg(int(f["hdg"]) / 100.0)
            self.counts["hdg_used"] += 1
        if (imu := self._fresh(self._imu, t_ms)) is not None:
            vals[4], vals[5] = imu.values
            self.counts["imu_used"] += 1
        self.counts["positions"] += 1
        return VesselSample.from_readings(t_ms, vals, Valid.ALL)
