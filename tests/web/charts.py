"""Tiny raster charts for the web console's tests, written in the test: solid-colour PNG tiles in a
PMTiles v3 archive (by the ``pmtiles`` package's writer, the format's reference implementation, not
ours) or an MBTiles file (SQLite, rows in TMS order, as the MBTiles 1.3 spec says).

The tiles' places are computed here independently of :mod:`gcs.operator.web.geometry`: the XYZ
scheme's formulas (OpenStreetMap's wiki, "Slippy map tilenames") on the degrees pymap3d gives for a
local point.
"""

from __future__ import annotations

import io
import math
import sqlite3
from pathlib import Path

ORIGIN = (57.0525, 9.9270)  # tests.procs.leg_mission's origin (deg)


def solid_png(rgb: tuple[int, int, int], size: int = 256) -> bytes:
    from PIL import Image

    out = io.BytesIO()
    Image.new("RGB", (size, size), rgb).save(out, format="PNG")
    return out.getvalue()


def tile_of(lat_deg: float, lon_deg: float, z: int) -> tuple[int, int]:
    """The XYZ tile ``(x, y)`` holding a point (deg) at zoom ``z``."""
    n = 2**z
    lat = math.radians(lat_deg)
    x = (lon_deg + 180.0) / 360.0 * n
    y = (1.0 - math.log(math.tan(lat) + 1.0 / math.cos(lat)) / math.pi) / 2.0 * n
    return int(math.floor(x)), int(math.floor(y))


def tile_of_local(x_m: float, y_m: float, z: int) -> tuple[int, int]:
    """The tile holding a local ENU point (m) around :data:`ORIGIN`."""
    import pymap3d

    lat, lon, _ = pymap3d.enu2geodetic(x_m, y_m, 0.0, ORIGIN[0], ORIGIN[1], 0.0)
    return tile_of(float(lat), float(lon), z)


def block(z: int, half: int) -> dict[tuple[int, int, int], tuple[int, int, int]]:
    """The ``(2 half + 1)²`` tiles around the origin's at zoom ``z``, each its own colour."""
    cx, cy = tile_of(*ORIGIN, z)
    return {
        (z, cx + i, cy + j): (60 + 40 * (i + half), 50 + 45 * (j + half), 150 + 20 * ((i + j) % 3))
        for i in range(-half, half + 1)
        for j in range(-half, half + 1)
    }


def write_pmtiles(path: Path, tiles: dict[tuple[int, int, int], bytes], meta: dict) -> None:
    from pmtiles.tile import Compression, TileType, zxy_to_tileid
    from pmtiles.writer import Writer

    with open(path, "wb") as f:
        writer = Writer(f)
        for tid, data in sorted((zxy_to_tileid(*zxy), data) for zxy, data in tiles.items()):
            writer.write_tile(tid, data)
        writer.finalize(
            {
                "tile_type": TileType.PNG,
                "tile_compression": Compression.NONE,
                "min_lon_e7": int(meta.get("west", -180) * 1e7),
                "min_lat_e7": int(meta.get("south", -85) * 1e7),
                "max_lon_e7": int(meta.get("east", 180) * 1e7),
                "max_lat_e7": int(meta.get("north", 85) * 1e7),
            },
            {"name": meta.get("name", "test chart"), "attribution": meta.get("attribution", "")},
        )


def write_mbtiles(
    path: Path, tiles: dict[tuple[int, int, int], bytes], meta: dict, fmt: str = "png"
) -> None:
    db = sqlite3.connect(path)
    try:
        db.execute("CREATE TABLE metadata (name TEXT, value TEXT)")
        db.execute(
            "CREATE TABLE tiles (zoom_level INTEGER, tile_column INTEGER, tile_row INTEGER, "
            "tile_data BLOB)"
        )
        db.execute("CREATE UNIQUE INDEX tile_index ON tiles (zoom_level, tile_column, tile_row)")
        rows = [("name", meta.get("name", "test chart")), ("format", fmt)]
        if "west" in meta:
            rows.append(
                ("bounds", f"{meta['west']},{meta['south']},{meta['east']},{meta['north']}")
            )
        if "attribution" in meta:
            rows.append(("attribution", meta["attribution"]))
        db.executemany("INSERT INTO metadata VALUES (?, ?)", rows)
        db.executemany(
            "INSERT INTO tiles VALUES (?, ?, ?, ?)",
            [(z, x, (1 << z) - 1 - y, data) for (z, x, y), data in tiles.items()],  # TMS rows
        )
        db.commit()
    finally:
        db.close()


def write_chart(path: Path, kind: str, colours: dict, meta: dict | None = None) -> Path:
    """A chart of solid tiles (``colours``: ``(z, x, y) -> rgb``) as ``kind`` (pmtiles, mbtiles)."""
    tiles = {zxy: solid_png(rgb) for zxy, rgb in colours.items()}
    (write_pmtiles if kind == "pmtiles" else write_mbtiles)(path, tiles, meta or {})
    return path
