"""An operator's own chart under the vessels: raster tiles from an MBTiles or PMTiles file, offline.

``oceano web --chart FILE`` opens the file once at start (:func:`open_chart`): an MBTiles file
(SQLite, the ``metadata`` and ``tiles`` tables of the MBTiles 1.3 spec, rows in TMS order, read
only) or a PMTiles v3 archive (read here: the 127-byte header, the root and leaf directories,
gzip or uncompressed, Hilbert tile ids). Only raster tiles are drawn (PNG, JPEG or WebP: an
OpenSeaMap extract, an ENC rendered to tiles); a vector chart, an unknown compression, a file that
is neither, or one without tiles is a :class:`ChartFileError` at start, which ``oceano web`` reports
naming ``--chart``.

What a request may cost is bounded: a tile is served only if it is at most :data:`MAX_TILE_BYTES`
and its first bytes are a PNG, JPEG or WebP signature (its type is the bytes', never the file's
word); a PMTiles directory is read only if at most :data:`MAX_DIRECTORY_BYTES` (and as large
again inflated), at most :data:`DIRECTORY_DEPTH` deep, and :data:`DIRECTORY_CACHE` of them are
kept. :class:`ChartRoutes` puts the chart on the server: ``GET /chart/{z}/{x}/{y}`` (the XYZ scheme,
``y`` south; :func:`gcs.operator.web.geometry.check_tile`: a tile outside the scheme is a 400) and
``GET /chart/view?x0=&y0=&x1=&y1=&mpp=`` (the tiles that cover a view of the map, their corners in
the map's local frame: :func:`gcs.operator.web.geometry.view_tiles`), both for the browsers the
console lets watch, read off the event loop. Nothing is fetched from anywhere but the file.
"""

from __future__ import annotations

import asyncio
import gzip
import json
import os
import sqlite3
import threading
import zlib
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from aiohttp import web

from dialect.units import e7_to_deg
from gcs.errors import GcsError
from planner import GeoOrigin

from .geometry import MAX_ZOOM, TileRequestError, check_tile, view_tiles

#: The largest tile served (bytes): a 512 px photo-like JPEG is 100-200 kB.
MAX_TILE_BYTES = 1 << 20
#: The largest PMTiles directory read (bytes, compressed; and inflated, 4x that).
MAX_DIRECTORY_BYTES = 4 << 20
#: The deepest chain root → leaf a PMTiles lookup follows (the spec's writers make at most 2).
DIRECTORY_DEPTH = 3
#: Leaf directories kept in memory.
DIRECTORY_CACHE = 64
#: The largest metadata read (bytes, either format): name and attribution only.
MAX_METADATA_BYTES = 1 << 20
#: Image signatures: the only bytes served, with their Content-Type.
SIGNATURES = (
    (b"\x89PNG\r\n\x1a\n", "image/png"),
    (b"\xff\xd8\xff", "image/jpeg"),
)
FORMATS = ("png", "jpeg", "webp")


class ChartFileError(GcsError, ValueError):
    """A chart file that cannot be drawn (names the file and why)."""


def image_type(data: bytes) -> str | None:
    """The Content-Type of a PNG, JPEG or WebP image by its first bytes; None for anything else."""
    for magic, mime in SIGNATURES:
        if data.startswith(magic):
            return mime
    if len(data) >= 12 and data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "image/webp"
    return None


class Chart(Protocol):
    """A raster tile source: what :class:`ChartRoutes` serves."""

    path: Path
    kind: str  # "mbtiles" | "pmtiles"
    format: str  # one of FORMATS
    name: str
    attribution: str
    zooms: tuple[int, int]
    bounds_deg: tuple[float, float, float, float] | None  # west, south, east, north

    def tile(self, z: int, x: int, y: int) -> bytes | None: ...
    def has(self, z: int, x: int, y: int) -> bool: ...
    def close(self) -> None: ...


def _bounds(value: object) -> tuple[float, float, float, float] | None:
    """``west,south,east,north`` (deg) of a metadata value, or None when it is not one."""
    items = value.split(",") if isinstance(value, str) else value
    if not isinstance(items, (list, tuple)) or len(items) != 4:
        return None
    try:
        w, s, e, n = (float(v) for v in items)
    except (TypeError, ValueError):
        return None
    if not (-180 <= w < e <= 180 and -90 <= s < n <= 90):
        return None
    return w, s, e, n


def _info(chart: Chart) -> dict:
    return {
        "kind": chart.kind,
        "format": chart.format,
        "name": chart.name,
        "attribution": chart.attribution,
        "min_zoom": chart.zooms[0],
        "max_zoom": chart.zooms[1],
        "bounds_deg": None if chart.bounds_deg is None else list(chart.bounds_deg),
    }


# ------------------------------------------------------------------ MBTiles
class MBTilesChart:
    """An MBTiles file, read only (one SQLite connection, used under a lock)."""

    kind = "mbtiles"

    def __init__(self, path: Path) -> None:
        self.path = path
        self._lock = threading.Lock()
        try:
            # mode=ro: never written, never a journal beside it; the URI quotes the path.
            uri = Path(os.path.abspath(path)).as_uri() + "?mode=ro"
            self._db = sqlite3.connect(uri, uri=True, check_same_thread=False)
            meta = dict(
                self._db.execute(
                    "SELECT name, substr(value, 1, ?) FROM metadata", (MAX_METADATA_BYTES,)
                ).fetchall()
            )
            # The tiles' own zooms, not the metadata's (optional, and not always true): a view
            # at a zoom the file lacks would be empty. One look-up each through the tiles' index.
            zooms = self._db.execute(
                "SELECT MIN(zoom_level), MAX(zoom_level) FROM tiles"
            ).fetchone()
            first = self._db.execute(
                "SELECT substr(tile_data, 1, 16) FROM tiles LIMIT 1"
            ).fetchone()
        except sqlite3.Error as exc:
            raise ChartFileError(
                f"{path}: not an MBTiles file (SQLite with metadata and tiles tables): {exc}"
            ) from None
        if zooms is None or zooms[0] is None or zooms[1] is None or first is None:
            raise ChartFileError(f"{path}: an MBTiles file without tiles")
        fmt = str(meta.get("format", "")).lower().replace("jpg", "jpeg")
        if fmt in ("pbf", "mvt"):
            raise ChartFileError(
                f"{path}: vector tiles (format {fmt}) are not drawn: give a raster chart "
                "(PNG, JPEG or WebP tiles)"
            )
        sniffed = image_type(bytes(first[0] or b""))
        if sniffed is None:
            raise ChartFileError(f"{path}: its tiles are not PNG, JPEG or WebP images")
        self.format = sniffed.split("/")[1]
        lo, hi = int(zooms[0]), int(zooms[1])
        if not 0 <= lo <= hi <= MAX_ZOOM:
            raise ChartFileError(f"{path}: zoom levels {lo}..{hi}: must be in [0, {MAX_ZOOM}]")
        self.zooms = (lo, hi)
        self.name = str(meta.get("name", path.name))[:200]
        self.attribution = str(meta.get("attribution", ""))[:500]
        self.bounds_deg = _bounds(meta.get("bounds"))

    def _row(self, z: int, y: int) -> int:
        return (1 << z) - 1 - y  # TMS rows count from the south

    def tile(self, z: int, x: int, y: int) -> bytes | None:
        with self._lock:
            row = self._db.execute(
                "SELECT CASE WHEN length(tile_data) <= ? THEN tile_data END FROM tiles "
                "WHERE zoom_level = ? AND tile_column = ? AND tile_row = ?",
                (MAX_TILE_BYTES, z, x, self._row(z, y)),
            ).fetchone()
        return None if row is None or row[0] is None else bytes(row[0])

    def has(self, z: int, x: int, y: int) -> bool:
        with self._lock:
            return (
                self._db.execute(
                    "SELECT 1 FROM tiles WHERE zoom_level = ? AND tile_column = ? AND tile_row = ?",
                    (z, x, self._row(z, y)),
                ).fetchone()
                is not None
            )

    def close(self) -> None:
        self._db.close()


# ------------------------------------------------------------------ PMTiles v3
def zxy_to_tile_id(z: int, x: int, y: int) -> int:
    """PMTiles' tile id: the count of the tiles of the zooms before ``z``, plus ``(x, y)``'s
    distance along zoom ``z``'s Hilbert curve (the classic ``xy2d``)."""
    n = 1 << z
    d, s = 0, n >> 1
    while s > 0:
        rx, ry = int(x & s > 0), int(y & s > 0)
        d += s * s * ((3 * rx) ^ ry)
        if ry == 0:  # the quadrant's turn: flip, then swap the axes
            if rx == 1:
                x, y = n - 1 - x, n - 1 - y
            x, y = y, x
        s >>= 1
    return ((1 << (2 * z)) - 1) // 3 + d


@dataclass(frozen=True)
class _Entry:
    tile_id: int
    offset: int
    length: int
    run_length: int


def _varints(buf: bytes) -> list[int]:
    out, value, shift = [], 0, 0
    for byte in buf:
        value |= (byte & 0x7F) << shift
        if byte & 0x80:
            shift += 7
            if shift > 63:
                raise ValueError("a varint over 64 bits")
        else:
            out.append(value)
            value, shift = 0, 0
    if shift:
        raise ValueError("a directory that ends inside a varint")
    return out


def _directory(buf: bytes) -> list[_Entry]:
    """A PMTiles directory (inflated): ``n``, then ``n`` id deltas, run lengths, lengths and
    offsets (0: right after the entry before)."""
    v = _varints(buf)
    if not v:
        raise ValueError("an empty directory")
    n = v[0]
    if len(v) != 1 + 4 * n:
        raise ValueError(f"a directory of {n} entries with {len(v) - 1} numbers")
    entries: list[_Entry] = []
    tid = 0
    for i in range(n):
        tid += v[1 + i]
        length = v[1 + 2 * n + i]
        raw = v[1 + 3 * n + i]
        offset = entries[-1].offset + entries[-1].length if raw == 0 and i > 0 else raw - 1
        if offset < 0:
            raise ValueError("an entry's offset is 0 at the start")
        entries.append(_Entry(tid, offset, length, v[1 + n + i]))
    return entries


def _find(entries: list[_Entry], tile_id: int) -> _Entry | None:
    lo, hi = 0, len(entries) - 1
    while lo <= hi:
        mid = (lo + hi) >> 1
        if entries[mid].tile_id < tile_id:
            lo = mid + 1
        elif entries[mid].tile_id > tile_id:
            hi = mid - 1
        else:
            return entries[mid]
    # hi: the last entry below tile_id (a run that may cover it, or a leaf that may hold it).
    if hi >= 0:
        e = entries[hi]
        if e.run_length == 0 or tile_id - e.tile_id < e.run_length:
            return e
    return None


class PMTilesChart:
    """A PMTiles v3 archive (an open file read with ``os.pread``: safe from any thread)."""

    kind = "pmtiles"

    def __init__(self, path: Path) -> None:
        self.path = path
        self._lock = threading.Lock()
        self._leaves: OrderedDict[tuple[int, int], list[_Entry]] = OrderedDict()
        try:
            self._fd = os.open(path, os.O_RDONLY)
        except OSError as exc:
            raise ChartFileError(f"{path}: {exc.strerror or exc}") from None
        try:
            self._open()
        except ChartFileError:
            os.close(self._fd)
            raise

    def _open(self) -> None:
        p, h = self.path, os.pread(self._fd, 127, 0)
        if len(h) < 127 or h[:7] != b"PMTiles":
            raise ChartFileError(f"{p}: neither a PMTiles archive nor an MBTiles file")
        if h[7] != 3:
            raise ChartFileError(f"{p}: PMTiles version {h[7]}: only version 3 is read")

        def u64(at: int) -> int:
            return int.from_bytes(h[at : at + 8], "little")

        def i32(at: int) -> int:
            return int.from_bytes(h[at : at + 4], "little", signed=True)

        self._root = (u64(8), u64(16))
        meta = (u64(24), u64(32))
        self._leaf_base, self._data_base = u64(40), u64(56)
        internal, tile_comp, tile_type = h[97], h[98], h[99]
        if internal not in (1, 2):
            raise ChartFileError(
                f"{p}: directories compressed with method {internal}: only none (1) and gzip (2) "
                "are read"
            )
        self._gzip = internal == 2
        if tile_type == 1:
            raise ChartFileError(
                f"{p}: vector tiles (MVT) are not drawn: give a raster chart (PNG, JPEG or WebP)"
            )
        if tile_type not in (2, 3, 4):
            raise ChartFileError(f"{p}: tile type {tile_type}: only PNG, JPEG and WebP are drawn")
        if tile_comp not in (0, 1):
            raise ChartFileError(
                f"{p}: raster tiles compressed with method {tile_comp}: only uncompressed ones "
                "are drawn"
            )
        self.format = FORMATS[tile_type - 2]
        lo, hi = h[100], h[101]
        if not 0 <= lo <= hi <= MAX_ZOOM:
            raise ChartFileError(f"{p}: zoom levels {lo}..{hi}: must be in [0, {MAX_ZOOM}]")
        self.zooms = (lo, hi)
        self.bounds_deg = _bounds([e7_to_deg(i32(at)) for at in (102, 106, 110, 114)])
        try:
            self._root_dir = self._read_directory(*self._root)
        except ValueError as exc:
            raise ChartFileError(f"{p}: its root directory is not one: {exc}") from None
        if not self._root_dir:
            raise ChartFileError(f"{p}: a PMTiles archive without tiles")
        info: dict = {}
        if 0 < meta[1] <= MAX_METADATA_BYTES:
            try:
                info = json.loads(self._inflate(os.pread(self._fd, meta[1], meta[0])))
            except (ValueError, OSError):
                info = {}
        info = info if isinstance(info, dict) else {}
        self.name = str(info.get("name", p.name))[:200]
        self.attribution = str(info.get("attribution", ""))[:500]

    def _inflate(self, data: bytes) -> bytes:
        if not self._gzip:
            return data
        d = zlib.decompressobj(16 + zlib.MAX_WBITS)
        out = d.decompress(data, 4 * MAX_DIRECTORY_BYTES)
        if d.unconsumed_tail:
            raise ValueError(f"inflates to more than {4 * MAX_DIRECTORY_BYTES} bytes")
        return out

    def _read_directory(self, offset: int, length: int) -> list[_Entry]:
        if not 0 < length <= MAX_DIRECTORY_BYTES:
            raise ValueError(f"a directory of {length} bytes (at most {MAX_DIRECTORY_BYTES})")
        data = os.pread(self._fd, length, offset)
        if len(data) != length:
            raise ValueError(f"a directory past the file's end (offset {offset})")
        try:
            return _directory(self._inflate(data))
        except (zlib.error, gzip.BadGzipFile, EOFError) as exc:
            raise ValueError(f"not gzip: {exc}") from None

    def _entry(self, z: int, x: int, y: int) -> _Entry | None:
        tile_id = zxy_to_tile_id(z, x, y)
        entries = self._root_dir
        for _ in range(DIRECTORY_DEPTH + 1):
            e = _find(entries, tile_id)
            if e is None or e.run_length > 0:
                return e
            key = (self._leaf_base + e.offset, e.length)
            with self._lock:
                leaf = self._leaves.get(key)
                if leaf is not None:
                    self._leaves.move_to_end(key)
            if leaf is None:
                try:
                    leaf = self._read_directory(*key)
                except ValueError:
                    return None  # a broken leaf: its tiles are missing, the rest are served
                with self._lock:
                    self._leaves[key] = leaf
                    while len(self._leaves) > DIRECTORY_CACHE:
                        self._leaves.popitem(last=False)
            entries = leaf
        return None

    def has(self, z: int, x: int, y: int) -> bool:
        return self._entry(z, x, y) is not None

    def tile(self, z: int, x: int, y: int) -> bytes | None:
        e = self._entry(z, x, y)
        if e is None or not 0 < e.length <= MAX_TILE_BYTES:
            return None
        data = os.pread(self._fd, e.length, self._data_base + e.offset)
        return data if len(data) == e.length else None

    def close(self) -> None:
        os.close(self._fd)


def open_chart(path: str | Path) -> Chart:
    """The chart in ``path``, MBTiles or PMTiles by its first bytes; raises :class:`ChartFileError`
    naming the file."""
    path = Path(path)
    if path.exists() and not path.is_file():  # a folder, or a FIFO an open() would wait on
        raise ChartFileError(f"{path}: not a regular file")
    try:
        with open(path, "rb") as f:
            head = f.read(16)
    except OSError as exc:
        raise ChartFileError(f"{path}: {exc.strerror or exc}") from None
    if head.startswith(b"SQLite format 3\x00"):
        return MBTilesChart(path)
    return PMTilesChart(path)


# ------------------------------------------------------------------ HTTP
class ChartRoutes:
    """``/chart/...`` of a :class:`gcs.operator.web.server.WebServer`: tiles and views of one chart.

    ``allowed(request)`` says whether the request's browser may watch (the server's login rule);
    ``counts`` is the server's stats (tiles served, missing, refused).
    """

    def __init__(
        self,
        chart: Chart,
        origin: GeoOrigin,
        allowed: Callable[[web.Request], bool],
        counts,
    ) -> None:
        self.chart = chart
        self.origin = origin
        self.allowed = allowed
        self.counts = counts

    def info(self) -> dict:
        """What the page's ``hello`` says of the chart."""
        return _info(self.chart)

    def install(self, app: web.Application) -> None:
        app.add_routes(
            [
                web.get("/chart/view", self._view),
                web.get(r"/chart/{z:\d{1,3}}/{x:\d{1,9}}/{y:\d{1,9}}", self._tile),
            ]
        )

    def _refuse(self, text: str) -> web.HTTPBadRequest:
        self.counts["chart_refused"] += 1
        return web.HTTPBadRequest(text=text)

    async def _tile(self, request: web.Request) -> web.Response:
        if not self.allowed(request):
            raise web.HTTPUnauthorized(text="log in first (the console's token, or an account)")
        z, x, y = (int(request.match_info[k]) for k in ("z", "x", "y"))
        try:
            check_tile(z, x, y)
        except TileRequestError as exc:
            raise self._refuse(str(exc)) from None
        data = await asyncio.get_running_loop().run_in_executor(None, self.chart.tile, z, x, y)
        mime = None if data is None else image_type(data)
        if data is None or mime is None:
            self.counts["chart_missing"] += 1
            raise web.HTTPNotFound(text=f"no tile {z}/{x}/{y} in the chart")
        self.counts["chart_tiles"] += 1
        return web.Response(body=data, content_type=mime)

    async def _view(self, request: web.Request) -> web.Response:
        if not self.allowed(request):
            raise web.HTTPUnauthorized(text="log in first (the console's token, or an account)")
        q = request.query
        try:
            x0, y0, x1, y1, mpp = (float(q[k][:32]) for k in ("x0", "y0", "x1", "y1", "mpp"))
        except (KeyError, ValueError):
            raise self._refuse("give x0, y0, x1, y1 (m, local ENU) and mpp (m a pixel)") from None
        chart = self.chart
        try:
            answer = await asyncio.get_running_loop().run_in_executor(
                None,
                lambda: view_tiles(
                    (x0, y0, x1, y1),
                    mpp,
                    self.origin,
                    chart.zooms,
                    chart.bounds_deg,
                    chart.has,
                ),
            )
        except TileRequestError as exc:
            raise self._refuse(str(exc)) from None
        self.counts["chart_views"] += 1
        return web.json_response(answer.to_json())
