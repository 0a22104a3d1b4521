"""Survey lines for a fleet: an area (with holes), a swath, an overlap, a direction.

The area to map is a polygon (islands and exclusion zones as holes) inside a water polygon
(by default the area itself). Lines are ``spacing_m = swath_m · (1 - overlap)`` apart; the
swath is given, or is ``2 · depth · tan(angle / 2)`` of a multibeam at constant depth. Their
direction is given, or the one across which the area is narrowest (the minimum-width
direction of its convex hull, found by rotating calipers): the fewest lines, so the fewest
turns and the shortest transits between them.

Each strip ``[y_k - spacing/2, y_k + spacing/2]`` (in the frame where lines run along +x) is
cut from the area; every connected piece of it gets one line at the strip's centre spanning
the piece's whole x-extent, so the swaths of the lines cover the area exactly. Lines are then
clipped to the *sailable* water: the water shrunk by the run-out the boat needs to turn onto a
line plus a clearance (and :data:`END_SLACK_M`), so every run-in and turn stays inside the water;
where the area reaches the shore (the area is the water itself), the rows are laid over what
lines can map (:func:`mappable_area`) and a band of that width along the shore stays unmapped.
What the rows leave (corners at a slanted shore, slivers along an arm of an L) gets infill lines
in passes until a pass adds none; pieces under :data:`INFILL_MIN_FRACTION` of the area are left
(a line's two turns for less than the coverage tolerance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeAlias

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import LineString, MultiPolygon, Polygon, box

from planner.errors import PlannerGeometryError, PlannerInputError
from planner.limits import VehicleLimits
from planner.turns import turn_shape

#: A survey area or the water: a shapely polygon or multipolygon.
Region: TypeAlias = Polygon | MultiPolygon
#: Shortest survey line kept, m: a shorter piece costs two turns for nothing measurable.
MIN_LINE_M = 0.5
#: Slack between a line's run-out point and the transit water's edge, m: the run-out then lies
#: strictly inside the water the transits use, whatever the rounding of the buffers.
END_SLACK_M = 0.5
#: Smallest uncovered piece that gets an infill line, as a fraction of what the lines can map:
#: 1/10 of the 99.9 % coverage the lines are held to (slivers along a round island add up to
#: less than that; each would cost a line's two turns).
INFILL_MIN_FRACTION = 1e-4
#: Passes of infill lines over what the rows leave uncovered.
INFILL_PASSES = 3
#: Smallest corner of a strip left uncovered by the lines that gets an infill line, m².
INFILL_MIN_M2 = 1.0


def swath_from_depth_m(depth_m: float, swath_angle_rad: float) -> float:
    """Swath width of a multibeam at constant depth: ``2 · depth · tan(angle / 2)``, m."""
    if not (math.isfinite(depth_m) and depth_m > 0):
        raise PlannerInputError(f"depth_m = {depth_m!r} must be finite and > 0")
    if not (math.isfinite(swath_angle_rad) and 0 < swath_angle_rad < math.pi):
        raise PlannerInputError(f"swath_angle_rad = {swath_angle_rad!r} must be in (0, π)")
    return 2.0 * depth_m * math.tan(0.5 * swath_angle_rad)


def line_spacing_m(swath_m: float, overlap: float) -> float:
    """Distance between neighbouring lines for a swath and an overlap fraction in [0, 0.9], m."""
    if not (math.isfinite(swath_m) and swath_m > 0):
        raise PlannerInputError(f"swath_m = {swath_m!r} must be finite and > 0")
    if not (math.isfinite(overlap) and 0.0 <= overlap <= 0.9):
        raise PlannerInputError(f"overlap = {overlap!r} must be in [0, 0.9]")
    return swath_m * (1.0 - overlap)


def run_out_m(limits: VehicleLimits) -> float:
    """Straight run before and after every line, m: the tangent of a 90° turn at cruise + 1 m,
    so the turn onto a line from its neighbour ends before the line starts."""
    shape = turn_shape(
        np.array([0.5 * math.pi]),
        limits.speed_mps,
        limits.lateral_accel_mps2,
        limits.yaw_accel_radps2,
    )
    return float(shape.tangent_m[0]) + 1.0


def mappable_area(
    area: Region,
    water: Region | None = None,
    limits: VehicleLimits | None = None,
    clearance_m: float = 2.0,
) -> Region | Polygon:
    """The part of ``area`` survey lines can map: what lies farther than the run-out plus the
    clearance from the shore of ``water`` (default the area), local frame, m.

    A line ends a run-out short of the sailable water's edge so that the turn off it stays
    inside; the band of that width along a shore the lines run into stays unmapped (it needs a
    line along the shore, which this planner does not draw). Where the water reaches the run-out
    beyond the area, this is the whole area. Coverage figures are judged against it.
    """
    sea = area if water is None else water
    margin = run_out_m(limits or VehicleLimits()) + clearance_m + END_SLACK_M
    out: Region | Polygon = area.intersection(sea.buffer(-margin))
    return out


def _check_region(region: object, what: str) -> Region:
    if not isinstance(region, (Polygon, MultiPolygon)):
        raise PlannerInputError(
            f"{what} must be a shapely Polygon or MultiPolygon, got {type(region).__name__}"
        )
    if region.is_empty or region.area <= 0 or not region.is_valid:
        reason = "" if region.is_empty else f" ({shapely.is_valid_reason(region)})"
        raise PlannerInputError(f"{what} must be a valid polygon with positive area{reason}")
    return region


def min_width_heading_rad(area: Region) -> float:
    """Direction (rad CCW from east, in [0, π)) of lines across which ``area`` is narrowest.

    Rotating calipers: the minimum width of a convex polygon is attained with one side of the
    calipers flush with a hull edge, so trying every hull edge direction is exact.
    """
    hull = np.asarray(_check_region(area, "area").convex_hull.exterior.coords)[:-1]
    d = np.roll(hull, -1, axis=0) - hull
    keep = np.hypot(d[:, 0], d[:, 1]) > 1e-9
    theta = np.arctan2(d[keep, 1], d[keep, 0])
    normal = np.column_stack([-np.sin(theta), np.cos(theta)])  # (E, 2)
    proj = normal @ hull.T  # (E, V)
    width = proj.max(axis=1) - proj.min(axis=1)
    return float(np.mod(theta[int(np.argmin(width))], math.pi))


@dataclass(frozen=True)
class SurveyLines:
    """Survey lines in the local frame (K lines).

    Attributes
    ----------
    ids : tuple of str, shape (K,)
        Line ids (``"007"``, ``"007b"`` for the second piece of row 7; an import's own ids).
    xy_m : ndarray, shape (K, 2, 2)
        ``[[x_start, y_start], [x_end, y_end]]``, local ENU, m.
    row : ndarray of float, shape (K,)
        Index of each line's strip across the sweep (``k + 0.5`` for an infill line after
        strip ``k``; imported lines: their order).
    swath_m : float
        Sensor swath width, m.
    spacing_m : float
        Distance between neighbouring rows, m (the swath less the overlap).
    heading_rad : float
        Direction of the rows, rad CCW from east (imported lines: their mean direction).
    """

    ids: tuple[str, ...]
    xy_m: np.ndarray
    row: np.ndarray
    swath_m: float
    spacing_m: float
    heading_rad: float

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def length_m(self) -> np.ndarray:
        """Length of each line, m, shape (K,)."""
        d = self.xy_m[:, 1] - self.xy_m[:, 0]
        length: np.ndarray = np.hypot(d[:, 0], d[:, 1])
        return length

    def subset(self, index: np.ndarray | slice | list[int]) -> SurveyLines:
        """The lines at positions ``index`` (in that order)."""
        idx = np.asarray(index, dtype=int)
        return SurveyLines(
            tuple(self.ids[i] for i in idx.tolist()),
            self.xy_m[idx],
            self.row[idx],
            self.swath_m,
            self.spacing_m,
            self.heading_rad,
        )

    def index(self) -> dict[str, int]:
        """Line id → position in :attr:`ids`."""
        return {lid: i for i, lid in enumerate(self.ids)}


def _row_id(row: float, piece: int) -> str:
    """``"007"`` for row 6, ``"007b"`` for its second piece, ``"007+"`` for an infill after it."""
    base = f"{int(row) + 1:03d}" + ("+" if row != int(row) else "")
    return base + ("" if piece == 0 else chr(ord("a") + piece % 26) * (1 + piece // 26))


def plan_lines(
    area: Region,
    swath_m: float,
    overlap: float = 0.1,
    heading_rad: float | None = None,
    water: Region | None = None,
    limits: VehicleLimits | None = None,
    clearance_m: float = 2.0,
) -> SurveyLines:
    """Survey lines covering ``area`` (local frame, m), clipped to the sailable water.

    Parameters
    ----------
    area : shapely Polygon or MultiPolygon
        What to map; holes are islands or exclusion zones.
    swath_m : float
        Sensor swath width, m.
    overlap : float
        Fraction of the swath shared by neighbouring lines, in [0, 0.9].
    heading_rad : float, optional
        Direction of the lines, rad CCW from east; default :func:`min_width_heading_rad`.
    water : shapely Polygon or MultiPolygon, optional
        Where the boats may sail (default: the area).
    limits : VehicleLimits, optional
        Sets the run-out (:func:`run_out_m`) kept between line ends and the shore.
    clearance_m : float
        Extra distance kept from the shore, m (>= 0).
    """
    region = _check_region(area, "area")
    sea = region if water is None else _check_region(water, "water")
    spacing = line_spacing_m(swath_m, overlap)
    if not (math.isfinite(clearance_m) and clearance_m >= 0):
        raise PlannerInputError(f"clearance_m = {clearance_m!r} must be finite and >= 0")
    theta = min_width_heading_rad(region) if heading_rad is None else float(heading_rad)
    if not math.isfinite(theta):
        raise PlannerInputError(f"heading_rad = {heading_rad!r} must be finite")
    margin = run_out_m(limits or VehicleLimits()) + clearance_m + END_SLACK_M
    sailable = sea.buffer(-margin)
    rot_sail = affinity.rotate(sailable, -theta, origin=(0.0, 0.0), use_radians=True)
    # What the lines can map (mappable_area): where the area reaches the shore, the rows are laid
    # over the part a run-out and the clearance off it, so no row is lost to the shore band.
    rot = affinity.rotate(region, -theta, origin=(0.0, 0.0), use_radians=True).intersection(
        rot_sail
    )
    if rot.is_empty or rot.area <= 0:
        raise PlannerGeometryError(
            f"the area cannot be sailed: no part of it is {margin:.1f} m from the shore (the "
            "run-out a turn needs and the clearance), so no line can be laid in it"
        )
    _, ymin, _, ymax = rot.bounds
    count = max(1, math.ceil((ymax - ymin) / spacing - 1e-9))
    mid = 0.5 * (ymin + ymax)
    offsets = mid + (np.arange(count) - 0.5 * (count - 1)) * spacing
    # (the transits keep the clearance only: survey_alloc's Transits)
    rot_transit = affinity.rotate(
        sea.buffer(-clearance_m) if clearance_m > 0 else sea,
        -theta,
        origin=(0.0, 0.0),
        use_radians=True,
    )
    shapely.prepare(rot_transit)
    segs = _merge_pieces(
        _strip_lines(rot, rot_sail, offsets, spacing, np.arange(count, dtype=float)), rot_transit
    )
    # A concave shore leaves corners of a strip that its centre line cannot reach (the line is
    # cut where the strip's middle meets land): infill lines along the same direction map them.
    # A residue shaped like an L (a sliver along one row joined to one along a shore) is missed by
    # lines centred on its extent: what is left after one pass gets another (at most three).
    # a sliver along a curved shore is not worth the two turns of a line over it
    least_m2 = max(INFILL_MIN_M2, INFILL_MIN_FRACTION * rot.area)
    for npass in range(INFILL_PASSES):
        bands = [box(x0, y - 0.5 * swath_m, x1, y + 0.5 * swath_m) for x0, x1, y, _ in segs]
        residue = rot.difference(shapely.union_all(bands)) if bands else rot
        added: list[tuple[float, float, float, float]] = []
        for g in getattr(residue, "geoms", [residue]):
            if not isinstance(g, Polygon) or g.area <= least_m2:
                continue
            gy0, gy1 = g.bounds[1], g.bounds[3]
            n = max(1, math.ceil((gy1 - gy0) / spacing - 1e-9))
            offs = 0.5 * (gy0 + gy1) + (np.arange(n) - 0.5 * (n - 1)) * spacing
            if npass:  # what the first pass missed: one line where it is longest across
                ys = gy0 + (np.arange(8) + 0.5) / 8.0 * (gy1 - gy0)
                gx0, _, gx1, _ = g.bounds
                cuts = shapely.intersection(
                    g, shapely.linestrings([[(gx0 - 1.0, y), (gx1 + 1.0, y)] for y in ys])
                )
                offs = ys[[int(np.argmax(shapely.length(cuts)))]]
            near = np.clip(np.round((offs - offsets[0]) / spacing), 0, count - 1) + 0.5
            added += [q for q in _strip_lines(g, rot_sail, offs, spacing, near) if q not in segs]
        added = _merge_pieces(added, rot_transit)
        if not added and npass:
            break
        segs += added
    segs.sort(key=lambda q: (q[3], q[0]))
    ids: list[str] = []
    piece = 0
    for k, q in enumerate(segs):
        piece = piece + 1 if k and segs[k - 1][3] == q[3] else 0
        ids.append(_row_id(q[3], piece))
    if not segs:
        raise PlannerInputError(
            f"the area yields no survey line at spacing {spacing:g} m inside the sailable "
            f"water (the water shrunk by {margin:.1f} m)"
        )
    a = np.asarray(segs)
    rows = a[:, 3]
    xs = np.stack([a[:, 0], a[:, 1]], axis=1)
    ys = np.repeat(a[:, 2:3], 2, axis=1)
    c, s = math.cos(theta), math.sin(theta)
    xy = np.stack([c * xs - s * ys, s * xs + c * ys], axis=-1)  # back to ENU
    return SurveyLines(tuple(ids), xy, rows, float(swath_m), spacing, theta)


def _merge_pieces(
    segs: list[tuple[float, float, float, float]], rot_transit: Region
) -> list[tuple[float, float, float, float]]:
    """Pieces of one row with transit water between them as one line (rotated frame): the row
    runs straight through the gap (no turn there, so no run-out is needed), mapping it, whoever
    sails it (two boats could each take a piece and leave the gap unmapped)."""
    out: list[tuple[float, float, float, float]] = []
    for q in sorted(segs, key=lambda q: (q[3], q[2], q[0])):
        p = out[-1] if out else None
        if (
            p is not None
            and p[2] == q[2]
            and p[3] == q[3]
            and q[0] >= p[1]
            and rot_transit.covers(LineString([(p[1], p[2]), (q[0], q[2])]))
        ):
            out[-1] = (p[0], max(p[1], q[1]), p[2], p[3])
        else:
            out.append(q)
    return out


def _strip_lines(
    rot: Region, rot_sail: Region, offsets: np.ndarray, spacing: float, rows: np.ndarray
) -> list[tuple[float, float, float, float]]:
    """``(x0, x1, y, row)`` of the lines of strips centred on ``offsets`` (rotated frame: lines
    along +x): one per connected piece of each strip of ``rot``, over its x-extent, cut to
    ``rot_sail``."""
    xmin, _, xmax, _ = rot.bounds
    out = []
    for y, row in zip(offsets.tolist(), rows.tolist()):
        strip = rot.intersection(box(xmin - 1.0, y - 0.5 * spacing, xmax + 1.0, y + 0.5 * spacing))
        spans = sorted(
            (g.bounds[0], g.bounds[2])
            for g in getattr(strip, "geoms", [strip])
            if isinstance(g, Polygon) and g.area > 0
        )
        pieces: set[tuple[float, float]] = set()
        for x0, x1 in spans:
            cut = rot_sail.intersection(LineString([(x0, y), (x1, y)]))
            pieces |= {
                (g.bounds[0], g.bounds[2])
                for g in getattr(cut, "geoms", [cut])
                if isinstance(g, LineString) and g.length >= MIN_LINE_M
            }
        out += [(x0, x1, y, row) for x0, x1 in sorted(pieces)]
    return out


def holiday_lines(
    cells_xy_m: np.ndarray,
    cell_m: float,
    heading_rad: float,
    spacing_m: float,
    extend_m: float = 10.0,
    min_length_m: float = 15.0,
) -> np.ndarray:
    """Infill lines over one holiday: nadir over its cells, along the survey's ``heading_rad``.

    The holiday's cell centres ``cells_xy_m`` (N, 2; local ENU, m) are taken into the lines'
    frame (along ``u = (cos h, sin h)``, across ``v = (-sin h, cos h)``). Its across extent,
    cells included, gets ``ceil(width / spacing_m)`` rows centred on it, ``spacing_m`` apart (one
    row for a holiday narrower than a line's spacing: a gap between two swaths is infilled by
    one line down its middle, not by re-running either neighbour). Each row spans the cells
    within half a spacing of it, from the first cell's edge less ``extend_m`` to the last one's
    plus ``extend_m`` (the straight run-in and run-out the sounder needs to map its ends), at
    least ``min_length_m`` long (centred). Returns the lines' ends, shape (K, 2, 2), local ENU m,
    each running along +u; the caller clips them to the water.
    """
    xy = np.asarray(cells_xy_m, float).reshape(-1, 2)
    if not len(xy):
        return np.empty((0, 2, 2))
    for name, value in (("cell_m", cell_m), ("spacing_m", spacing_m)):
        if not (math.isfinite(value) and value > 0):
            raise PlannerInputError(f"{name} = {value!r} must be finite and > 0")
    if not (math.isfinite(extend_m) and extend_m >= 0 and math.isfinite(min_length_m)):
        raise PlannerInputError(f"extend_m = {extend_m!r}, min_length_m = {min_length_m!r}")
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    along = xy[:, 0] * c + xy[:, 1] * s
    across = -xy[:, 0] * s + xy[:, 1] * c
    n0, n1 = float(across.min()) - 0.5 * cell_m, float(across.max()) + 0.5 * cell_m
    count = max(1, math.ceil((n1 - n0) / spacing_m - 1e-9))
    rows = 0.5 * (n0 + n1) + (np.arange(count) - 0.5 * (count - 1)) * spacing_m
    out = []
    for y in rows.tolist():
        mine = np.abs(across - y) <= 0.5 * spacing_m + 1e-9
        if not mine.any():
            continue
        a0 = float(along[mine].min()) - 0.5 * cell_m - extend_m
        a1 = float(along[mine].max()) + 0.5 * cell_m + extend_m
        if a1 - a0 < min_length_m:
            mid = 0.5 * (a0 + a1)
            a0, a1 = mid - 0.5 * min_length_m, mid + 0.5 * min_length_m
        out.append([[c * a0 - s * y, s * a0 + c * y], [c * a1 - s * y, s * a1 + c * y]])
    return np.asarray(out, float).reshape(-1, 2, 2)


__all__ = [
    "END_SLACK_M",
    "MIN_LINE_M",
    "Region",
    "SurveyLines",
    "holiday_lines",
    "line_spacing_m",
    "mappable_area",
    "min_width_heading_rad",
    "plan_lines",
    "run_out_m",
    "swath_from_depth_m",
]
