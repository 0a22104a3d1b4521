// Oceano web console: the fleet on a plain SVG map, a table, alerts and commands, over one WebSocket.
// Every position is the fleet's local ENU frame (metres, x east, y north) as the GCS publishes it;
// headings are shown as compass degrees (0 = north, clockwise) from the payloads' ENU yaw (radians).
// Four layers share the map's box: canvas#chart (the operator's chart, --chart: chart.js), svg#base
// (land and water of the mission's water polygon), canvas#depth (the surveys' live depth grid:
// thousands of cells, so pixels, not DOM nodes) and svg#map (everything else, and the mouse).
"use strict";

const TRACK_POINTS = 400;
const STALE_S = 5;
const S = {
  fleet: "?", mode: "live", map: null, chart: null, verbs: [], canCommand: false, connected: false, user: null,
  vessels: new Map(), surveys: new Map(), owners: {}, nextId: 1, replies: new Map(), alerts: [], sound: false,
  view: { cx: 0, cy: 0, k: 1 }, fitted: false, drawing: null, frames: 0, dirty: true, ws: null,
  // The surveys' live depth grids: survey id -> { cellM, origin, order, tiles: Map("ti_tj" -> tile) }.
  grids: new Map(),
  depth: { on: true, version: 0, key: "", bad: 0, old: 0, range: null, rangeKey: "" },
};
const $ = (id) => document.getElementById(id);
const svg = $("map"), baseSvg = $("base");
const esc = (s) => String(s).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c]));
const num = (v) => (typeof v === "number" && isFinite(v) ? v : null);
const fmt = (v, d) => (num(v) === null ? "-" : v.toFixed(d));
const compass = (yaw) => { let d = (90 - (yaw * 180) / Math.PI) % 360; if (d < 0) d += 360; return d >= 359.95 ? 0 : d; };
const utcNow = () => new Date().toISOString().slice(11, 19) + "Z";

function vessel(id) {
  let v = S.vessels.get(id);
  if (!v) { v = { id, state: null, path: null, link: null, alive: null, track: [], recvMs: null }; S.vessels.set(id, v); }
  return v;
}

// ------------------------------------------------------------------ messages
function handle(m) {
  switch (m.t) {
    case "hello":
      S.fleet = m.fleet; S.mode = m.mode; S.map = m.map; S.chart = m.chart || null; S.verbs = m.verbs || [];
      chartNote();
      $("fleet").textContent = "fleet " + m.fleet + (m.map ? " · " + m.map.name : "");
      $("mode").textContent = m.mode;
      S.user = m.user;
      $("who").textContent = m.user ? "logged in: " + m.user : "not logged in (watching)";
      break;
    case "access":
      S.canCommand = !!m.command;
      break;
    case "state": {
      const v = vessel(m.v); const d = m.d; v.state = d; v.ell = Array.isArray(m.ell) ? m.ell : null; v.recvMs = Date.now();
      const x = num(d.x_m), y = num(d.y_m), last = v.track[v.track.length - 1];
      if (x !== null && y !== null && (!last || last[0] !== x || last[1] !== y)) {
        v.track.push([x, y]); if (v.track.length > TRACK_POINTS) v.track.shift();
      }
      break;
    }
    case "track": if (Array.isArray(m.xy)) vessel(m.v).track = m.xy.slice(-TRACK_POINTS); break;
    case "path": vessel(m.v).path = m.d; break;
    case "link": vessel(m.v).link = m.d; break;
    case "alive": vessel(m.v).alive = m.alive; break;
    case "survey": {
      if (!S.surveys.has(m.id)) S.surveys.set(m.id, { plan: null, lines: null, coverage: null, bathymetry: null });
      S.surveys.get(m.id)[m.k] = m.d; drawSurveys();
      if (m.k === "bathymetry") S.depth.version += 1;
      break;
    }
    case "grid": applyGrid(m); break;
    case "owners": S.owners = m.owners || {}; S.stride = m.stride || 1000; break;
    case "alert": addAlert(m); break;
    case "reply": showReply(m); break;
  }
  S.dirty = true;
}

function status(v) {
  if (v.alive === false || (v.link && v.link.lost === true)) return "lost";
  if (v.recvMs !== null && (Date.now() - v.recvMs) / 1000 > STALE_S) return "stale";
  return v.alive ? "alive" : "-";
}

// ------------------------------------------------------------------ socket
function connect() {
  const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
  S.ws = ws;
  let opened = false;
  ws.onopen = () => { opened = true; S.connected = true; S.dirty = true; };
  ws.onmessage = (e) => { S.frames += 1; for (const m of JSON.parse(e.data)) handle(m); };
  ws.onclose = () => {
    S.connected = false; S.dirty = true;
    if (!opened && S.user) loginGone(); else setTimeout(connect, 1000);
  };
}

// A socket refused to a page that was logged in: its login ended (logged out, expired) or the server
// is away. /stats answers 401 only in the first case: then the login form, else try again.
async function loginGone() {
  let status = 0;
  try { status = (await fetch("/stats", { cache: "no-store" })).status; } catch (e) { /* the server is away */ }
  if (status === 401) location.assign("/login"); else setTimeout(connect, 1000);
}

function send(cmd) {
  const id = S.nextId++;
  const msg = Object.assign({ t: "command", id }, cmd);
  S.replies.set(id, { id, cmd, sentUtc: utcNow(), reply: null });
  renderReplies();
  if (S.ws && S.ws.readyState === 1) S.ws.send(JSON.stringify(msg));
  else showReply({ id, envelope: { ok: false, error: { type: "NotConnected", message: "the page is not connected" } } });
  return id;
}

function showReply(m) {
  const r = S.replies.get(m.id) || { id: m.id, cmd: { verb: m.verb, vessel: m.vessel }, sentUtc: "" };
  r.reply = m; S.replies.set(m.id, r); renderReplies();
}

function renderReplies() {
  const items = [...S.replies.values()].sort((a, b) => b.id - a.id).slice(0, 40);
  $("replies").innerHTML = items.map((r) => {
    const c = r.cmd, head = `${esc(r.sentUtc)} ${esc(c.verb)}${c.vessel !== undefined ? " vessel " + esc(c.vessel) : ""}`;
    if (!r.reply) return `<li data-id="${r.id}">${head}: sent, waiting for the GCS</li>`;
    const e = r.reply.envelope || {};
    const text = e.ok ? "ok " + JSON.stringify(e.result || {}).slice(0, 160)
      : `refused: ${(e.error || {}).type}: ${(e.error || {}).message}`;
    return `<li data-id="${r.id}" data-ok="${!!e.ok}">${head} → ${esc(text)}</li>`;
  }).join("");
}

let audio = null;
function addAlert(m) {
  S.alerts.unshift(m); if (S.alerts.length > 100) S.alerts.pop();
  $("alerts").innerHTML = S.alerts.map((a) => `<li class="${esc(a.level)}">${esc(a.utc)} ${esc(a.text)}</li>`).join("");
  if (S.sound && m.level === "warn") {
    try {
      audio = audio || new AudioContext();
      const o = audio.createOscillator(); o.frequency.value = 880; o.connect(audio.destination);
      o.start(); o.stop(audio.currentTime + 0.2);
    } catch (err) { /* no audio device: the list still shows it */ }
  }
}

// ------------------------------------------------------------------ map
function size() { const r = svg.getBoundingClientRect(); return [Math.max(r.width, 100), Math.max(r.height, 100)]; }
function toScreen(x, y) { const [w, h] = size(), v = S.view; return [w / 2 + (x - v.cx) * v.k, h / 2 - (y - v.cy) * v.k]; }
function toWorld(px, py) { const [w, h] = size(), v = S.view; return [v.cx + (px - w / 2) / v.k, v.cy - (py - h / 2) / v.k]; }
const pts = (list) => list.map(([x, y]) => toScreen(x, y).map((c) => c.toFixed(1)).join(",")).join(" ");

function fit() {
  const p = [];
  for (const v of S.vessels.values()) if (v.state && num(v.state.x_m) !== null) p.push([v.state.x_m, v.state.y_m]);
  if (S.map) p.push(...S.map.waypoints);
  for (const g of S.grids.values()) {
    const side = TILE * g.cellM;
    for (const t of g.tiles.values()) p.push([t.ti * side, t.tj * side], [(t.ti + 1) * side, (t.tj + 1) * side]);
  }
  if (!p.length) return false;
  const xs = p.map((q) => q[0]), ys = p.map((q) => q[1]);
  // The nearest shore comes into the view when it is near: the operator sees where the land is.
  const span = Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys), 100);
  const shore = nearestShore((Math.max(...xs) + Math.min(...xs)) / 2, (Math.max(...ys) + Math.min(...ys)) / 2);
  if (shore && shore[2] <= 1.5 * span) { xs.push(shore[0]); ys.push(shore[1]); }
  const [w, h] = size(), dx = Math.max(...xs) - Math.min(...xs), dy = Math.max(...ys) - Math.min(...ys);
  S.view = { cx: (Math.max(...xs) + Math.min(...xs)) / 2, cy: (Math.max(...ys) + Math.min(...ys)) / 2,
             k: Math.min(w / Math.max(dx * 1.25, 40), h / Math.max(dy * 1.25, 40)) };
  return true;
}

// The point of the water polygon's rings nearest (x, y) (local ENU m): [x, y, distance m], or null.
function nearestShore(x, y) {
  let best = null;
  for (const poly of (S.map ? S.map.water : [])) for (const ring of poly) {
    for (let i = 0; i + 1 < ring.length; i++) {
      const [ax, ay] = ring[i], [bx, by] = ring[i + 1], ex = bx - ax, ey = by - ay, l2 = ex * ex + ey * ey;
      const t = l2 > 0 ? Math.max(0, Math.min(1, ((x - ax) * ex + (y - ay) * ey) / l2)) : 0;
      const px = ax + t * ex, py = ay + t * ey, d = Math.hypot(px - x, py - y);
      if (!best || d < best[2]) best = [px, py, d];
    }
  }
  return best;
}

// The 2σ ellipse of a state as the server computed it (v.ell: major, minor m; angle rad from east,
// counter-clockwise), in screen pixels and degrees clockwise (the screen's y runs down).
function ellipseSvg(v, sx, sy) {
  const e = v.ell; if (!e || num(e[0]) === null || num(e[1]) === null || num(e[2]) === null) return "";
  const rx = Math.max(1, e[0] * S.view.k), ry = Math.max(1, e[1] * S.view.k), deg = (-e[2] * 180) / Math.PI;
  return `<ellipse class="ellipse" data-angle="${(e[2] * 180 / Math.PI).toFixed(2)}" cx="${sx.toFixed(1)}" cy="${sy.toFixed(1)}"` +
    ` rx="${rx.toFixed(1)}" ry="${ry.toFixed(1)}" transform="rotate(${deg.toFixed(2)} ${sx.toFixed(1)} ${sy.toFixed(1)})"/>`;
}

function scaleBar(w, h) {
  const target = 120 / S.view.k, p = Math.pow(10, Math.floor(Math.log10(target)));
  const m = [1, 2, 5, 10].map((f) => f * p).filter((l) => l <= target).pop() || p;
  const len = m * S.view.k, x0 = 12, y0 = 62;
  return `<line class="scale" x1="${x0}" y1="${y0}" x2="${x0 + len}" y2="${y0}"/>` +
    `<text class="scaletext" x="${x0}" y="${y0 - 4}">${m >= 1000 ? m / 1000 + " km" : m + " m"}</text>` +
    `<text class="scaletext" x="${w - 24}" y="22">N ↑</text>`;
}

function drawMap() {
  const [w, h] = size();
  svg.setAttribute("viewBox", `0 0 ${w} ${h}`);
  if (!S.fitted) S.fitted = fit();
  const viewKey = `${w}x${h}|${S.view.cx}|${S.view.cy}|${S.view.k}`;
  const out = [], base = [];
  if (S.map) {
    // Land is all but the water: the view's box with the water's rings cut out (even-odd), so the
    // islands (the rings inside) are land again. Over a chart both are washes, the chart shows.
    const ds = S.map.water.map((poly) => poly.map((ring) => "M" + pts(ring).replace(/ /g, " L") + " Z").join(" "));
    const over = S.chart ? " over-chart" : "";
    base.push(`<path class="land${over}" fill-rule="evenodd" d="M-10,-10 L${w + 10},-10 L${w + 10},${h + 10} L-10,${h + 10} Z ${ds.join(" ")}"/>`);
    for (const d of ds) {
      base.push(`<path class="water${over}" fill-rule="evenodd" d="${d}"/>`, `<path class="shore" d="${d}"/>`);
      out.push(`<path class="fence" d="${d}"/>`);
    }
    for (const [x, y] of S.map.waypoints) { const [sx, sy] = toScreen(x, y); out.push(`<circle class="wp" cx="${sx}" cy="${sy}" r="3"/>`); }
  }
  for (const [sid, sv] of S.surveys) out.push(...surveySvg(sid, sv));
  for (const v of S.vessels.values()) {
    const p = v.path;
    if (p && Array.isArray(p.x_m) && Array.isArray(p.y_m)) {
      const list = p.x_m.map((x, i) => [x, p.y_m[i]]);
      // A path changes once per plan, the view when the operator pans: its points are kept until either does.
      const key = `${viewKey}|${p.path_id}|${list.length}`;
      if (!v.pathSvg || v.pathSvg[0] !== key || v.pathSvg[2] !== p) v.pathSvg = [key, `<polyline class="path" points="${pts(list)}"/>`, p];
      out.push(v.pathSvg[1]);
      const mi = v.state && v.state.mission;
      if (mi && mi.path_id === p.path_id && num(mi.current_index) !== null && num(mi.held_end) !== null) {
        const held = list.slice(Math.max(0, mi.current_index), Math.max(0, mi.held_end));  // held_end: one past the last held
        if (held.length > 1) out.push(`<polyline class="held" points="${pts(held)}"/>`);
      }
    }
    const t = v.track, chunks = 5, n = Math.ceil(t.length / chunks);
    for (let c = 0; c < chunks && n > 1; c++) {
      const seg = t.slice(c * n, (c + 1) * n + 1);
      if (seg.length > 1) out.push(`<polyline class="track" opacity="${(0.12 + 0.8 * (c + 1) / chunks).toFixed(2)}" points="${pts(seg)}"/>`);
    }
  }
  for (const v of S.vessels.values()) {
    const s = v.state; if (!s || num(s.x_m) === null || num(s.y_m) === null) continue;
    const [sx, sy] = toScreen(s.x_m, s.y_m), st = status(v);
    const hdg = num(s.heading_rad) === null ? 0 : compass(s.heading_rad);
    out.push(`<g class="vessel ${st}" data-vessel="${v.id}" data-x="${s.x_m}" data-y="${s.y_m}" data-t="${esc(s.t_s)}">` +
      ellipseSvg(v, sx, sy) +
      `<polygon class="icon" points="0,-11 7,8 0,4 -7,8" transform="translate(${sx.toFixed(1)},${sy.toFixed(1)}) rotate(${hdg.toFixed(1)})"/>` +
      `<text class="label" x="${(sx + 10).toFixed(1)}" y="${(sy - 8).toFixed(1)}">${v.id}</text></g>`);
  }
  if (S.drawing && S.drawing.pts.length) {
    out.push(`<polyline class="route" points="${pts(S.drawing.pts)}"/>`);
    for (const [x, y] of S.drawing.pts) { const [a, b] = toScreen(x, y); out.push(`<circle class="wp" cx="${a}" cy="${b}" r="3"/>`); }
  }
  out.push(scaleBar(w, h));
  svg.innerHTML = out.join("");
  const baseKey = `${viewKey}|${S.map ? S.map.name : ""}|${!!S.chart}`;  // the water changes only with the view
  if (baseSvg.dataset.key !== baseKey) {
    baseSvg.setAttribute("viewBox", `0 0 ${w} ${h}`); baseSvg.innerHTML = base.join(""); baseSvg.dataset.key = baseKey;
  }
}

// ------------------------------------------------------------------ surveys
// The bus's compact forms (gcs.survey.record): rings as flat [x0, y0, x1, y1, ...] lists (local ENU m),
// plan lines [id, x0, y0, x1, y1, vessel, order], line states [id, code, covered %, vessel].
const LINE_STATE = { p: "pending", r: "running", t: "partial", d: "done" };
const ringPts = (flat) => { const q = []; for (let i = 0; i + 1 < flat.length; i += 2) q.push([flat[i], flat[i + 1]]); return q; };
const polyD = (rings) => rings.map((r) => "M" + pts(ringPts(r)).replace(/ /g, " L") + " Z").join(" ");

function surveySvg(sid, sv) {
  const out = [], plan = sv.plan, states = new Map();
  if (sv.lines && Array.isArray(sv.lines.lines)) for (const l of sv.lines.lines) states.set(l[0], l);
  if (plan && Array.isArray(plan.area)) for (const poly of plan.area) out.push(`<path class="sarea" fill-rule="evenodd" d="${polyD(poly)}"/>`);
  if (plan && Array.isArray(plan.lines)) {
    for (const l of plan.lines) {
      const st = states.get(l[0]), state = LINE_STATE[st ? st[1] : "p"] || "pending";
      const [a, b] = toScreen(l[1], l[2]), [c, d] = toScreen(l[3], l[4]);
      out.push(`<line class="sline ${state}" data-survey="${esc(sid)}" data-line="${esc(l[0])}" data-state="${state}"` +
        ` x1="${a.toFixed(1)}" y1="${b.toFixed(1)}" x2="${c.toFixed(1)}" y2="${d.toFixed(1)}"/>`);
    }
  }
  if (sv.coverage && Array.isArray(sv.coverage.holidays)) for (const poly of sv.coverage.holidays) out.push(`<path class="holiday" d="${polyD(poly)}"/>`);
  const b = sv.bathymetry;
  if (b && S.depth.on) {
    // Holidays of the data (cells without compliant data), as the GCS's grid finds them.
    if (Array.isArray(b.holidays)) {
      for (const h of b.holidays) {
        if (h && Array.isArray(h.xy_m) && h.xy_m.length > 2) out.push(`<path class="dholiday" data-survey="${esc(sid)}" d="M${pts(h.xy_m).replace(/ /g, " L")} Z"/>`);
      }
    }
    const xy = b.least_depth_xy_m;
    if (Array.isArray(xy) && num(xy[0]) !== null && num(xy[1]) !== null && num(b.least_depth_m) !== null) {
      const [a, c] = toScreen(xy[0], xy[1]);
      out.push(`<g class="least" data-survey="${esc(sid)}"><circle cx="${a.toFixed(1)}" cy="${c.toFixed(1)}" r="4"/>` +
        `<text x="${(a + 7).toFixed(1)}" y="${(c + 4).toFixed(1)}">${b.least_depth_m.toFixed(2)} m</text></g>`);
    }
  }
  return out;
}

function drawSurveys() {
  $("surveys").innerHTML = [...S.surveys.entries()].map(([sid, sv]) => {
    const c = sv.coverage || {}, counts = c.counts || (sv.lines || {}).counts || {};
    const parts = ["done", "running", "partial", "pending"].filter((k) => counts[k]).map((k) => `${counts[k]} ${k}`);
    return `<li data-survey="${esc(sid)}" data-coverage="${esc(c.coverage_pct ?? "")}">survey ${esc(sid)}: ` +
      `${num(c.coverage_pct) === null ? "-" : c.coverage_pct.toFixed(1)} % covered${c.complete ? " (complete)" : ""}; ` +
      `lines ${parts.join(", ") || "-"}${Array.isArray(c.boats) ? "; boats " + c.boats.map(esc).join(", ") : ""}` +
      dataLine(sv.bathymetry) + "</li>";
  }).join("");
}

// The survey's data, as its bathymetry summary says: the share of the area's cells with S-44 compliant
// data (the data coverage), the cells with data, the least depth found.
function dataLine(b) {
  if (!b || num(b.compliant_share) === null) return "";
  const pct = 100 * b.compliant_share;
  const holidays = Number.isInteger(b.holidays_count) ? b.holidays_count : Array.isArray(b.holidays) ? b.holidays.length : null;
  return `<div class="sdata" data-share="${esc(b.compliant_share)}">data coverage <b>${pct.toFixed(1)} %</b>` +
    ` (S-44 ${esc(b.order)}: ${esc(b.compliant)} of ${esc(b.cells)} cells compliant); ${esc(b.with_data)} cells with data;` +
    ` least depth ${num(b.least_depth_m) === null ? "-" : b.least_depth_m.toFixed(2) + " m"}` +
    `${holidays === null ? "" : "; " + holidays + " holiday" + (holidays === 1 ? "" : "s")}</div>`;
}

// ------------------------------------------------------------------ depth layer
// The GCS's live grid (gcs.operator.depth): tiles of 32 x 32 cells of the survey lattice; cell
// (i, j) covers east [i·c, (i+1)·c), north [j·c, (j+1)·c) m, local ENU; in a tile k = j_local·32 + i_local.
// Each tile is painted once into its own 32 x 32 px canvas (a pixel a cell) when it changes, and drawn
// scaled onto the layer: an 8 000-cell grid is 8 images, whatever the zoom. Non-compliant cells are
// hatched, fliers crossed, inconsistent cells boxed (in screen space, over the pixels).
const TILE = 32, TILE_CELLS = TILE * TILE, MAX_TILES = 1024, MAX_GRIDS = 16;
const COLS = ["depth_m", "u95_m", "hits", "min_m", "max_m", "ok", "flag"];
// Viridis (perceptually uniform, readable in grey and by the colour-blind), run shallow (yellow) to
// deep (violet): 17 stops of matplotlib's table, linear between them.
const RAMP = ["#fde725", "#d8e219", "#addc30", "#84d44b", "#5ec962", "#3fbc73", "#28ae80", "#1fa088",
  "#21918c", "#26828e", "#2c728e", "#33638d", "#3b528b", "#424086", "#472d7b", "#48186a", "#440154"];
const LUT = (() => {
  const rgb = RAMP.map((h) => [1, 3, 5].map((i) => parseInt(h.slice(i, i + 2), 16))), out = new Uint8Array(256 * 3);
  for (let n = 0; n < 256; n++) {
    const f = (n / 255) * (rgb.length - 1), a = Math.min(Math.floor(f), rgb.length - 2), t = f - a;
    for (let c = 0; c < 3; c++) out[n * 3 + c] = Math.round(rgb[a][c] + t * (rgb[a + 1][c] - rgb[a][c]));
  }
  return out;
})();
// The ramp's index of a depth (m) over the range [lo, hi] (clamped).
const rampIndex = (d, lo, hi) => Math.max(0, Math.min(255, Math.round((255 * (d - lo)) / Math.max(hi - lo, 1e-6))));
function depthColour(d) {
  const r = S.depth.range; if (!r || num(d) === null) return null;
  const n = rampIndex(d, r[0], r[1]); return [LUT[n * 3], LUT[n * 3 + 1], LUT[n * 3 + 2]];
}
const gridTiles = () => { let n = 0; for (const g of S.grids.values()) n += g.tiles.size; return n; };

function newTile(ti, tj) {
  const canvas = document.createElement("canvas"); canvas.width = TILE; canvas.height = TILE;
  const depth = new Float32Array(TILE_CELLS).fill(NaN);
  return { ti, tj, seq: -1, depth, u95: new Float32Array(TILE_CELLS), hits: new Int32Array(TILE_CELLS),
           min: new Float32Array(TILE_CELLS), max: new Float32Array(TILE_CELLS), ok: new Uint8Array(TILE_CELLS),
           flag: new Uint8Array(TILE_CELLS), canvas, paintKey: "", n: 0, bad: [], fliers: [], odd: [] };
}

// A grid message (the server checked it; the page still drops what it cannot draw, and counts it).
function applyGrid(m) {
  const c = m.cells, t = m.tile;
  const good = typeof m.id === "string" && Array.isArray(t) && t.length === 2 && Number.isInteger(t[0]) && Number.isInteger(t[1]) &&
    num(m.cell_m) !== null && m.cell_m > 0 && Number.isInteger(m.seq) && typeof m.full === "boolean" && c && Array.isArray(c.k) &&
    c.k.length <= TILE_CELLS && COLS.every((n) => Array.isArray(c[n]) && c[n].length === c.k.length);
  if (!good) { S.depth.bad += 1; return; }
  let g = S.grids.get(m.id);
  if (!g) {
    if (S.grids.size >= MAX_GRIDS) { S.depth.bad += 1; return; }
    g = { cellM: m.cell_m, origin: m.origin, order: m.order, tiles: new Map() }; S.grids.set(m.id, g);
  }
  g.cellM = m.cell_m; g.origin = m.origin; g.order = m.order;
  const key = t[0] + "_" + t[1];
  let tile = g.tiles.get(key);
  if (!tile) {
    if (gridTiles() >= MAX_TILES) { S.depth.bad += 1; return; }
    tile = newTile(t[0], t[1]); g.tiles.set(key, tile);
  } else if (!m.full && m.seq <= tile.seq) { S.depth.old += 1; return; }  // a delta older than the tile
  if (m.full) { tile.depth.fill(NaN); tile.ok.fill(0); tile.flag.fill(0); tile.hits.fill(0); }
  for (let n = 0; n < c.k.length; n++) {
    const k = c.k[n], d = c.depth_m[n];
    if (!Number.isInteger(k) || k < 0 || k >= TILE_CELLS || num(d) === null) { S.depth.bad += 1; continue; }
    tile.depth[k] = d; tile.u95[k] = num(c.u95_m[n]) ?? NaN; tile.hits[k] = c.hits[n];  // null: not known
    tile.min[k] = num(c.min_m[n]) ?? NaN; tile.max[k] = num(c.max_m[n]) ?? NaN;
    tile.ok[k] = c.ok[n] ? 1 : 0; tile.flag[k] = c.flag[n] === 1 || c.flag[n] === 2 ? c.flag[n] : 0;
  }
  tile.seq = m.seq; tile.paintKey = ""; S.depth.version += 1;
}

// The colour range (m): the bathymetry summaries' depth range, else the cells'.
function depthRange() {
  let lo = Infinity, hi = -Infinity;
  for (const sv of S.surveys.values()) {
    const r = sv.bathymetry && sv.bathymetry.depth_range_m;
    if (Array.isArray(r) && num(r[0]) !== null && num(r[1]) !== null) { lo = Math.min(lo, r[0]); hi = Math.max(hi, r[1]); }
  }
  if (lo > hi) {
    for (const g of S.grids.values()) for (const t of g.tiles.values()) for (const d of t.depth) if (d === d) { lo = Math.min(lo, d); hi = Math.max(hi, d); }
  }
  return lo > hi ? null : [lo, hi];
}

function paintTile(tile, rangeKey) {
  const [lo, hi] = S.depth.range, ctx = tile.canvas.getContext("2d"), img = ctx.createImageData(TILE, TILE), px = img.data;
  tile.n = 0; tile.bad = []; tile.fliers = []; tile.odd = [];
  for (let k = 0; k < TILE_CELLS; k++) {
    const d = tile.depth[k]; if (d !== d) continue;  // NaN: no data
    const n = rampIndex(d, lo, hi), at = ((TILE - 1 - (k >> 5)) * TILE + (k & 31)) * 4;  // row 0 is the tile's north edge
    px[at] = LUT[n * 3]; px[at + 1] = LUT[n * 3 + 1]; px[at + 2] = LUT[n * 3 + 2]; px[at + 3] = 255;
    tile.n += 1;
    if (!tile.ok[k]) tile.bad.push(k);
    if (tile.flag[k] === 1) tile.fliers.push(k); else if (tile.flag[k] === 2) tile.odd.push(k);
  }
  ctx.putImageData(img, 0, 0); tile.paintKey = rangeKey;
}

let hatch = null;
function hatchPattern(ctx) {
  if (hatch) return hatch;
  const c = document.createElement("canvas"); c.width = 6; c.height = 6;
  const h = c.getContext("2d"); h.strokeStyle = "rgba(20,20,20,0.75)"; h.lineWidth = 1.2;
  h.beginPath(); h.moveTo(0, 6); h.lineTo(6, 0); h.moveTo(-1, 1); h.lineTo(1, -1); h.moveTo(5, 7); h.lineTo(7, 5); h.stroke();
  hatch = ctx.createPattern(c, "repeat"); return hatch;
}

function drawDepth() {
  const cv = $("depth"), [w, h] = size(), dpr = window.devicePixelRatio || 1;
  const key = `${w}x${h}@${dpr}|${S.view.cx}|${S.view.cy}|${S.view.k}|${S.depth.on}|${S.depth.version}`;
  if (key === S.depth.key) return;
  S.depth.key = key;
  const t0 = performance.now();
  if (cv.width !== Math.round(w * dpr) || cv.height !== Math.round(h * dpr)) { cv.width = Math.round(w * dpr); cv.height = Math.round(h * dpr); }
  const ctx = cv.getContext("2d");
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0); ctx.clearRect(0, 0, w, h); ctx.imageSmoothingEnabled = false;
  S.depth.range = depthRange();
  const r = S.depth.range, rangeKey = r ? r.join(",") : "";
  let drawn = 0, tiles = 0, bad = 0, flagged = 0;
  const hatched = new Path2D(), fliers = new Path2D(), odd = new Path2D();
  if (S.depth.on && r) {
    for (const g of S.grids.values()) {
      const side = TILE * g.cellM, cp = g.cellM * S.view.k;
      for (const t of g.tiles.values()) {
        const [x0, y0] = toScreen(t.ti * side, (t.tj + 1) * side), px = side * S.view.k;  // the tile's north-west corner
        if (x0 > w || y0 > h || x0 + px < 0 || y0 + px < 0) continue;
        if (t.paintKey !== rangeKey) paintTile(t, rangeKey);
        if (!t.n) continue;
        const ax = Math.floor(x0), ay = Math.floor(y0);
        ctx.drawImage(t.canvas, ax, ay, Math.max(1, Math.floor(x0 + px) - ax), Math.max(1, Math.floor(y0 + px) - ay));
        drawn += t.n; tiles += 1; bad += t.bad.length; flagged += t.fliers.length + t.odd.length;
        const at = (k) => [x0 + (k & 31) * cp, y0 + (TILE - 1 - (k >> 5)) * cp];
        for (const k of t.bad) { const [a, b] = at(k); hatched.rect(a, b, cp, cp); }
        for (const k of t.fliers) { const [a, b] = at(k); const m = Math.max(cp / 2, 3), cx = a + cp / 2, cy = b + cp / 2;
          fliers.moveTo(cx - m, cy - m); fliers.lineTo(cx + m, cy + m); fliers.moveTo(cx + m, cy - m); fliers.lineTo(cx - m, cy + m); }
        for (const k of t.odd) { const [a, b] = at(k); const m = Math.max(cp, 5); odd.rect(a + cp / 2 - m / 2, b + cp / 2 - m / 2, m, m); }
      }
    }
    ctx.fillStyle = hatchPattern(ctx); ctx.fill(hatched);
    ctx.lineWidth = 1; ctx.strokeStyle = "rgba(20,20,20,0.6)"; if (S.view.k * 5 >= 6) ctx.stroke(hatched);
    ctx.lineWidth = 1.5; ctx.strokeStyle = "#e91e63"; ctx.stroke(fliers);
    ctx.strokeStyle = "#ff6f00"; ctx.stroke(odd);
  }
  Object.assign(cv.dataset, { cells: drawn, tiles, noncompliant: bad, flagged, bad: S.depth.bad, old: S.depth.old,
                              k: S.view.k, ms: (performance.now() - t0).toFixed(2) });
  drawDepthLegend(r);
}

function drawDepthLegend(r) {
  const box = $("depthlegend"), show = S.depth.on && !!r && gridTiles() > 0;
  if (box.hidden === show) box.hidden = !show;
  if (!show) return;
  const bar = $("depthbar"), ctx = bar.getContext("2d");
  for (let x = 0; x < bar.width; x++) {
    const n = Math.round((255 * x) / (bar.width - 1)); ctx.fillStyle = `rgb(${LUT[n * 3]},${LUT[n * 3 + 1]},${LUT[n * 3 + 2]})`;
    ctx.fillRect(x, 0, 1, bar.height);
  }
  const text = `${r[0].toFixed(1)} – ${r[1].toFixed(1)} m`, el = $("depthrange");
  if (el.textContent !== text) { el.textContent = text; el.dataset.lo = r[0]; el.dataset.hi = r[1]; }
  const orders = [...new Set([...S.grids.values()].map((g) => g.order))].filter(Boolean).map(esc).join(", ");
  const note = `S-44 order ${orders || "-"}` + (S.map && [...S.grids.values()].some((g) => g.origin && S.map.origin &&
    (Math.abs(g.origin.lat_deg - S.map.origin.lat_deg) > 1e-6 || Math.abs(g.origin.lon_deg - S.map.origin.lon_deg) > 1e-6))
    ? " · the grid's origin is not the map's: cells are drawn in the grid's own frame" : "");
  if ($("depthnote").textContent !== note) $("depthnote").textContent = note;
}

// The cell under a local ENU point (m), for the cursor's read-out.
function cellAt(x, y) {
  for (const [sid, g] of S.grids) {
    const i = Math.floor(x / g.cellM), j = Math.floor(y / g.cellM), ti = Math.floor(i / TILE), tj = Math.floor(j / TILE);
    const t = g.tiles.get(ti + "_" + tj); if (!t) continue;
    const k = (j - tj * TILE) * TILE + (i - ti * TILE);
    if (t.depth[k] === t.depth[k]) return { sid, i, j, depth: t.depth[k], u95: t.u95[k], hits: t.hits[k], ok: t.ok[k], flag: t.flag[k] };
  }
  return null;
}

// ------------------------------------------------------------------ table
// Rows are kept and their cells updated in place: a row rebuilt every frame would replace its
// buttons between a click's mousedown and mouseup, and the click would be lost.
function cells(v) {
  const s = v.state || {}, l = v.link || {}, mi = s.mission || {}, st = status(v);
  const loss = num(l.loss) === null ? null : 100 * l.loss;
  const age = v.recvMs === null ? null : (Date.now() - v.recvMs) / 1000;
  const prog = num(mi.progress) === null ? "-" : `${mi.current_index}/${mi.total} ${(100 * mi.progress).toFixed(0)}%${mi.finished ? " done" : ""}`;
  const owner = S.owners[String(Math.floor(v.id / (S.stride || 1000)))];  // a vessel id: network * stride + sysid
  return [["c-status l " + st, st], ["c-gcs l", String(owner ?? "-")],
    ["c-mode l", String(s.mode ?? "-") + (s.armed === false ? " (disarmed)" : "")], ["c-speed", fmt(s.speed_mps, 2)],
    ["c-hdg", num(s.heading_rad) === null ? "-" : compass(s.heading_rad).toFixed(1)], ["c-sigma", fmt(s.sigma_pos_m, 2)],
    ["c-loss", fmt(loss, 1)], ["c-age", fmt(age, 1)], ["c-progress", prog]];
}

function newRow(id) {
  const tr = document.createElement("tr");
  const btn = (verb, label) => `<button type="button" data-verb="${verb}" data-vessel="${id}" disabled>${label}</button>`;
  tr.dataset.vessel = id;
  tr.innerHTML = `<td>${id}</td>` + "<td></td>".repeat(9) +
    `<td class="l cmds">${btn("hold", "Hold")} ${btn("resume", "Resume")} ${btn("start", "Start")} ${btn("assign", "Route…")}</td>`;
  return tr;
}

function updateRow(tr, v) {
  const t = String((v.state || {}).t_s ?? "");
  if (tr.dataset.t !== t) tr.dataset.t = t;
  cells(v).forEach(([cls, text], i) => {
    const td = tr.cells[i + 1];
    if (td.className !== cls) td.className = cls;
    if (td.textContent !== text) { td.textContent = text; if (cls === "c-gcs l") td.title = text; }
  });
  const off = !S.canCommand || !S.connected || !S.verbs.length;
  const why = !off ? "" : S.verbs.length ? "this server's Zenoh account does not reach the GCS's command queryable (not an operator)"
    : "this browser's login may watch, not command";
  for (const b of tr.querySelectorAll("button[data-verb]")) {
    const disabled = off || !S.verbs.includes(b.dataset.verb);
    if (b.disabled !== disabled) b.disabled = disabled;
    if (b.title !== why) b.title = why;
  }
}

const ROWS = new Map();
function drawTable() {
  const ids = [...S.vessels.keys()].sort((a, b) => a - b), body = $("rows");
  if (!ids.length) {
    ROWS.clear();
    body.innerHTML = `<tr><td colspan="11" class="l">no vessel of fleet ${esc(S.fleet)} on the bus yet (is --fleet right?)</td></tr>`;
  } else {
    if (!ROWS.size) body.innerHTML = "";
    ids.forEach((id, i) => {
      let tr = ROWS.get(id);
      if (!tr) { tr = newRow(id); ROWS.set(id, tr); }
      if (body.children[i] !== tr) body.insertBefore(tr, body.children[i] || null);
      updateRow(tr, S.vessels.get(id));
    });
  }
  $("conn").textContent = S.connected ? "connected" : "disconnected";
  $("conn").className = "tag " + (S.connected ? "on" : "off");
  $("access").textContent = S.mode === "replay" ? "replay: no commands" : S.canCommand && S.verbs.length ? "commands: operator" : "commands: read-only";
}

// ------------------------------------------------------------------ input
$("rows").addEventListener("click", (e) => {
  const b = e.target.closest("button[data-verb]"); if (!b || b.disabled) return;
  const vid = Number(b.dataset.vessel), verb = b.dataset.verb;
  if (verb === "assign") { S.drawing = { vessel: vid, pts: [] }; $("drawvessel").textContent = vid; $("drawn").textContent = "0"; $("drawbar").hidden = false; }
  else send({ verb, vessel: vid });
});
$("drawsend").addEventListener("click", () => {
  const d = S.drawing; if (!d || !d.pts.length) return;
  send({ verb: "assign", vessel: d.vessel, waypoints: d.pts.map(([x, y]) => [Math.round(x * 100) / 100, Math.round(y * 100) / 100]), start: true });
  S.drawing = null; $("drawbar").hidden = true; S.dirty = true;
});
$("drawcancel").addEventListener("click", () => { S.drawing = null; $("drawbar").hidden = true; S.dirty = true; });
$("fit").addEventListener("click", () => { S.fitted = fit(); S.dirty = true; });
$("sound").addEventListener("change", (e) => { S.sound = e.target.checked; });
$("depthon").addEventListener("change", (e) => { S.depth.on = e.target.checked; S.dirty = true; });
let drag = null;
svg.addEventListener("mousedown", (e) => { drag = { x: e.clientX, y: e.clientY, moved: false }; });
svg.addEventListener("mousemove", (e) => {
  const r = svg.getBoundingClientRect(), [x, y] = toWorld(e.clientX - r.left, e.clientY - r.top);
  const cell = S.depth.on ? cellAt(x, y) : null;
  $("cursor").textContent = `x ${x.toFixed(1)} m, y ${y.toFixed(1)} m` + (cell ? ` · depth ${cell.depth.toFixed(2)} m ±${fmt(cell.u95, 2)}` +
    ` (95 %), ${cell.hits} hits${cell.ok ? "" : ", not S-44"}${["", ", flier", ", inconsistent"][cell.flag]}` : "");
  if (drag && (Math.abs(e.clientX - drag.x) + Math.abs(e.clientY - drag.y) > 3 || drag.moved)) {
    S.view.cx -= (e.clientX - drag.x) / S.view.k; S.view.cy += (e.clientY - drag.y) / S.view.k;
    drag = { x: e.clientX, y: e.clientY, moved: true }; S.dirty = true;
  }
});
svg.addEventListener("mouseup", (e) => {
  if (drag && !drag.moved && S.drawing) {
    const r = svg.getBoundingClientRect(); S.drawing.pts.push(toWorld(e.clientX - r.left, e.clientY - r.top));
    $("drawn").textContent = S.drawing.pts.length; S.dirty = true;
  }
  drag = null;
});
svg.addEventListener("wheel", (e) => {
  e.preventDefault();
  const r = svg.getBoundingClientRect(), [x, y] = toWorld(e.clientX - r.left, e.clientY - r.top), f = e.deltaY < 0 ? 1.25 : 0.8;
  S.view.k *= f; S.view.cx = x - (x - S.view.cx) / f; S.view.cy = y - (y - S.view.cy) / f; S.dirty = true;
}, { passive: false });
window.addEventListener("resize", () => { S.dirty = true; });

let lastTick = 0;
function frame(ts) {
  if (S.dirty || ts - lastTick > 1000) {
    S.dirty = false; lastTick = ts;
    drawChart(); drawMap(); drawDepth(); drawTable(); $("clock").textContent = utcNow();
  }
  requestAnimationFrame(frame);
}
// For people at a console and for tests: the model and the way commands go out.
window.oceano = { state: S, send, toScreen, depthColour, cellAt };
connect();
requestAnimationFrame(frame);
