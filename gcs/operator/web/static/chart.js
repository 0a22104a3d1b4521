// Oceano web console: the operator's own chart (oceano web --chart FILE) on canvas#chart, under
// everything else. The server does the geodesy (gcs.operator.web.geometry): /chart/view answers, for
// the box the page shows (local ENU m) and its scale (m a device pixel), the zoom to draw and each
// tile with three corners in the local frame (north-west, north-east, south-west); the page draws
// each tile's image by the affine map through them. Tiles come from /chart/{z}/{x}/{y}, this server
// only; an image is fetched once and kept (at most CHART_IMAGES). The view is asked again when the
// page's box leaves the one asked (which has a margin) or its scale changes by a zoom level.
// Loaded before app.js, whose state (S) and view (toScreen, toWorld, size) it uses when called: app.js
// calls drawChart() each frame and chartNote() on hello.
"use strict";

const CHART_IMAGES = 400, CHART_MARGIN = 0.5;
const CH = { tiles: [], prev: [], z: null, z0: null, box: null, mpp: null, pending: false, key: "", version: 0,
             tooWide: false, images: new Map(), failed: 0 };

function chartNote() {
  const el = document.getElementById("chartnote"), c = S.chart;
  el.hidden = !c;
  if (c) el.textContent = `chart: ${c.name}${c.attribution ? " · " + c.attribution : ""}`;
}

function chartImage(z, x, y) {
  const key = `${z}/${x}/${y}`;
  let t = CH.images.get(key);
  if (t) { CH.images.delete(key); CH.images.set(key, t); return t; }  // the newest at the end
  t = { img: new Image(), ok: false, bad: false };
  t.img.onload = () => { t.ok = true; CH.version += 1; S.dirty = true; };
  t.img.onerror = () => { t.bad = true; CH.failed += 1; };
  t.img.src = "/chart/" + key;
  CH.images.set(key, t);
  while (CH.images.size > CHART_IMAGES) CH.images.delete(CH.images.keys().next().value);
  return t;
}

// Ask for the view's tiles when the box shown leaves the one asked or the scale moved a zoom level.
function askChart(w, h, mpp) {
  const [x0, y1] = toWorld(0, 0), [x1, y0] = toWorld(w, h), b = CH.box;
  const inside = b && x0 >= b[0] && y0 >= b[1] && x1 <= b[2] && y1 <= b[3];
  if (CH.pending || (inside && Math.abs(Math.log2(mpp / CH.mpp)) < 0.75)) return;
  const mx = (x1 - x0) * CHART_MARGIN, my = (y1 - y0) * CHART_MARGIN;
  const box = [x0 - mx, y0 - my, x1 + mx, y1 + my];
  const q = new URLSearchParams({ x0: box[0].toFixed(1), y0: box[1].toFixed(1), x1: box[2].toFixed(1),
                                  y1: box[3].toFixed(1), mpp: mpp.toPrecision(6) });
  CH.pending = true; CH.box = box; CH.mpp = mpp;
  fetch("/chart/view?" + q, { cache: "no-store" })
    .then((r) => (r.ok ? r.json() : null))
    .then((j) => {
      if (!j || !Array.isArray(j.tiles)) return;
      if (j.z !== CH.z) { CH.prev = CH.tiles; CH.z0 = CH.z; }  // drawn under the new ones while they load
      CH.tiles = j.tiles; CH.z = j.z; CH.tooWide = !!j.too_wide; CH.version += 1;
    })
    .catch(() => { CH.box = null; })  // the server is away: ask again on the next frame after it
    .finally(() => { CH.pending = false; S.dirty = true; });
}

function drawTiles(ctx, list, z) {
  let n = 0;
  for (const t of list) {
    const im = chartImage(z, t[0], t[1]); if (!im.ok) continue;
    const [ax, ay] = toScreen(t[2], t[3]), [bx, by] = toScreen(t[4], t[5]), [cx, cy] = toScreen(t[6], t[7]);
    const w = im.img.naturalWidth || 256, h = im.img.naturalHeight || 256;
    // Half a screen pixel more on every side: neighbours overlap, no seam of the background between.
    const dx = (0.5 * w) / Math.max(1, Math.hypot(bx - ax, by - ay)), dy = (0.5 * h) / Math.max(1, Math.hypot(cx - ax, cy - ay));
    ctx.save();
    ctx.transform((bx - ax) / w, (by - ay) / w, (cx - ax) / h, (cy - ay) / h, ax, ay);
    ctx.drawImage(im.img, -dx, -dy, w + 2 * dx, h + 2 * dy);
    ctx.restore();
    n += 1;
  }
  return n;
}

function drawChart() {
  const cv = document.getElementById("chart");
  if (!S.chart) return;
  const [w, h] = size(), dpr = window.devicePixelRatio || 1;
  askChart(w, h, 1 / (S.view.k * dpr));
  const key = `${w}x${h}@${dpr}|${S.view.cx}|${S.view.cy}|${S.view.k}|${CH.version}`;
  if (key === CH.key) return;
  CH.key = key;
  if (cv.width !== Math.round(w * dpr) || cv.height !== Math.round(h * dpr)) { cv.width = Math.round(w * dpr); cv.height = Math.round(h * dpr); }
  const ctx = cv.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0); ctx.clearRect(0, 0, w, h); ctx.imageSmoothingEnabled = true;
  const loaded = CH.tiles.filter((t) => chartImage(CH.z, t[0], t[1]).ok).length;
  if (CH.prev.length && loaded < CH.tiles.length) drawTiles(ctx, CH.prev, CH.z0); else CH.prev = [];
  const drawn = drawTiles(ctx, CH.tiles, CH.z);
  const note = document.getElementById("chartnote"), wide = " · zoom in: the chart at this scale is too many tiles";
  if (CH.tooWide !== note.textContent.endsWith(wide)) note.textContent = CH.tooWide ? note.textContent + wide : note.textContent.slice(0, -wide.length);
  Object.assign(cv.dataset, { z: CH.z ?? "", tiles: drawn, listed: CH.tiles.length, failed: CH.failed, wide: CH.tooWide,
                              pending: CH.pending });
}
