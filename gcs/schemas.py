"""The payloads' schema names and contract: what the GCS publishes and its consoles and tools read.

One module of facts, shared by the builders (:mod:`gcs.core.payloads`, :mod:`gcs.survey.record`,
the service's ``states_out`` records), the bus's encoder (:mod:`gcs.bus.payloads`) and every
reader (:mod:`gcs.operator.console`, :mod:`gcs.operator.web`, :mod:`gcs.demo`). It imports
nothing, so a reader pays neither for the core nor for Zenoh, and the core needs nothing of the
bus to name what it builds.

Payload contract (the GCS core builds them; all fields optional except ``schema``; the
console reads the ones named here and shows ``-`` for what is missing). Every payload names
its vessel by ``vessel`` (the vessel id in the key, :mod:`gcs.vessel_id`), ``network`` and
``sysid`` (its MAVLink system id on that network; equal to ``vessel`` on network 0).

- ``oceano.state/1``: ``kind`` ("oceano" | "standard"), ``t_s``, ``x_m``, ``y_m``
  (local ENU), ``lat_deg``, ``lon_deg``, ``speed_mps``, ``heading_rad`` (ENU yaw, CCW from
  east), ``sigma_pos_m`` (or ``sigma_x_m`` and ``sigma_y_m``), ``mission``
  (``current_index``, ``total``, ``progress`` 0..1).
- ``oceano.path/1``: ``path_id``, ``points`` (a count, or a list of points),
  ``x_m``, ``y_m``, ``lat_deg``, ``lon_deg``.
- ``oceano.link/1``: ``loss`` (fraction 0..1), ``lost``, frame counts, airtime.
- ``oceano.radio/1`` (``network/<n>/radio``, by :mod:`gcs.core.radio`): one radio's RADIO_STATUS,
  ``network``, ``radio`` (its name), ``rssi``, ``remrssi``, ``noise``, ``remnoise`` (SiK units)
  and each as ``*_dbm``, ``rxerrors``, ``fixed``, ``txbuf_pct`` (its buffer free), ``age_s``.
"""

from __future__ import annotations

from collections.abc import Mapping

SCHEMA_STATE = "oceano.state/1"
SCHEMA_PATH = "oceano.path/1"
SCHEMA_LINK = "oceano.link/1"
SCHEMA_RADIO = "oceano.radio/1"
#: Records of the GCS's ``states_out`` file only (not put on the bus): a standard boat's raw
#: receiver fix (GPS_RAW_INT) and the position it reported.
SCHEMA_GNSS = "oceano.gnss/1"
SCHEMA_SAMPLE = "oceano.sample/1"
#: A fleet survey's payloads (``survey/<id>/{plan,lines,coverage}``, by :mod:`gcs.survey.record`).
SCHEMA_SURVEY_PLAN = "oceano.survey.plan/1"
SCHEMA_SURVEY_LINES = "oceano.survey.lines/1"
SCHEMA_SURVEY_COVERAGE = "oceano.survey.coverage/1"
#: The live bathymetry (``survey/<id>/grid/<ti>_<tj>`` tiles and ``survey/<id>/bathymetry``, by
#: :mod:`gcs.survey.tiles`).
SCHEMA_SURVEY_GRID_TILE = "oceano.survey.grid_tile/1"
SCHEMA_SURVEY_BATHYMETRY = "oceano.survey.bathymetry/1"
#: The schema of each kind of survey payload (``grid``: every ``grid/<ti>_<tj>`` tile).
SURVEY_SCHEMAS: Mapping[str, str] = {
    "plan": SCHEMA_SURVEY_PLAN,
    "lines": SCHEMA_SURVEY_LINES,
    "coverage": SCHEMA_SURVEY_COVERAGE,
    "bathymetry": SCHEMA_SURVEY_BATHYMETRY,
    "grid": SCHEMA_SURVEY_GRID_TILE,
}
#: The schema each kind of vessel payload carries.
SCHEMAS: Mapping[str, str] = {"state": SCHEMA_STATE, "path": SCHEMA_PATH, "link": SCHEMA_LINK}

__all__ = [
    "SCHEMAS",
    "SCHEMA_GNSS",
    "SCHEMA_LINK",
    "SCHEMA_PATH",
    "SCHEMA_RADIO",
    "SCHEMA_SAMPLE",
    "SCHEMA_STATE",
    "SCHEMA_SURVEY_BATHYMETRY",
    "SCHEMA_SURVEY_COVERAGE",
    "SCHEMA_SURVEY_GRID_TILE",
    "SCHEMA_SURVEY_LINES",
    "SCHEMA_SURVEY_PLAN",
    "SURVEY_SCHEMAS",
]
