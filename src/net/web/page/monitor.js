// eagermot live monitor: draws each site's tracks from above, in the ego frame of the frame shown
// (heading up), from the server-sent events of /events (docs/wire.md §10). No library.
"use strict";

const TRAIL = 30;            // frames of trail per track
const RESTART_GAP = 100;     // a frame this many steps before the last: a restarted tracker
const BACKGROUND = "#15181c";
const CLASS_COLOURS = {
  car: [78, 161, 255], pedestrian: [255, 107, 107], cyclist: [255, 209, 102],
  truck: [179, 136, 255], bus: [255, 159, 67], trailer: [160, 160, 160],
  motorcycle: [6, 214, 160], bicycle: [255, 209, 102],
};
const FILL_ALPHA = 0.35;

const $ = (id) => document.getElementById(id);
const canvas = $("bev");
const ctx = canvas.getContext("2d");

// Per site: latest frames for the trails, counts, status and cameras.
const sites = new Map();
const ui = { site: null, paused: false, history: null, index: 0, range: 60, drawn: 0,
  dirty: true, shown: null, drawMs: [] };
const DRAW_TIMES = 200;      // drawings whose time the page keeps

function site(name) {
  let s = sites.get(name);
  if (!s) {
    s = { name, frames: [], trails: new Map(), received: 0, status: null, cameras: [],
      lastStep: -1 };
    sites.set(name, s);
    const opt = document.createElement("option");
    opt.value = opt.textContent = name;
    $("site").appendChild(opt);
    if (ui.site === null) { ui.site = name; $("site").value = name; }
  }
  return s;
}

function colour(cls) {
  if (CLASS_COLOURS[cls]) return CLASS_COLOURS[cls];
  let h = 0;
  for (const ch of cls) h = (h * 31 + ch.charCodeAt(0)) >>> 0;
  return [100 + (h % 156), 100 + ((h >> 8) % 156), 100 + ((h >> 16) % 156)];
}
const rgb = (c, a) => a === undefined ? `rgb(${c[0]},${c[1]},${c[2]})`
  : `rgba(${c[0]},${c[1]},${c[2]},${a})`;

function shortId(id) { return id.length > 6 ? "…" + id.slice(-5) : id; }

// Adds a frame's track centres to the site's trails; drops the trails of tracks not seen for
// TRAIL frames.
function addToTrails(s, f) {
  for (const t of f.tracks) {
    let tr = s.trails.get(t.id);
    if (!tr) { tr = { points: [], last: f.step }; s.trails.set(t.id, tr); }
    tr.points.push([t.x, t.y]);
    if (tr.points.length > TRAIL) tr.points.shift();
    tr.last = f.step;
  }
  for (const [id, tr] of s.trails) {
    if (f.step - tr.last > TRAIL || f.step < tr.last) s.trails.delete(id);
  }
}

function onFrame(f) {
  const s = site(f.site);
  if (f.received !== undefined) s.received = f.received;
  // The opening events may repeat frames the stream also sends; a step far below the last
  // one, or 0, is a restarted tracker.
  if (f.step <= s.lastStep) {
    if (f.step !== 0 && s.lastStep - f.step < RESTART_GAP) return;
    s.frames = []; s.trails.clear();
  }
  s.lastStep = f.step;
  s.frames.push(f);
  if (s.frames.length > TRAIL) s.frames.shift();
  addToTrails(s, f);
  if (f.site === ui.site && !ui.paused) ui.dirty = true;
}

function onStatus(st) {
  site(st.site).status = st;
  if (st.site === ui.site) showStatus(st);
}

// The monitor's own counts: track frames that did not decode, events this page lost.
function onCounts(c) {
  $("monitor-counts").textContent = `${c.bad_frames} bad frames, ${c.lagged_events} events lost`;
}

function onCameras(c) {
  site(c.site).cameras = c.cameras;
  if (c.site === ui.site) ui.dirty = true;
}

// ---- the view: ego frame (x forward = up, y left = left) to canvas pixels ----

function viewOf(frame) {
  const w = canvas.width, h = canvas.height;
  const scale = Math.min(w, h) / (2 * ui.range);
  const [ex, ey, eyaw] = frame ? frame.ego : [0, 0, 0];
  const c = Math.cos(eyaw), sn = Math.sin(eyaw);
  const cx = w / 2, cy = h * 0.55;
  return {
    scale, eyaw,
    // world → canvas
    world(x, y) {
      const dx = x - ex, dy = y - ey;
      const xe = c * dx + sn * dy, ye = -sn * dx + c * dy;
      return [cx - ye * scale, cy - xe * scale];
    },
    // ego → canvas
    ego(x, y) { return [cx - y * scale, cy - x * scale]; },
  };
}

function drawGrid(v) {
  ctx.strokeStyle = "#262c33";
  ctx.fillStyle = "#56606b";
  ctx.lineWidth = 1;
  ctx.font = `${11 * devicePixelRatio}px system-ui, sans-serif`;
  const step = ui.range <= 40 ? 10 : ui.range <= 100 ? 20 : 50;
  const [ox, oy] = v.ego(0, 0);
  for (let r = step; r <= ui.range * 1.5; r += step) {
    ctx.beginPath();
    ctx.arc(ox, oy, r * v.scale, 0, 2 * Math.PI);
    ctx.stroke();
    ctx.fillText(`${r} m`, ox + 3, oy - r * v.scale - 3);
  }
}

function drawCameras(v, cams) {
  const far = ui.range * 1.5;
  for (const c of cams) {
    const o = v.ego(c.origin[0], c.origin[1]);
    const l = v.ego(c.origin[0] + far * c.left[0], c.origin[1] + far * c.left[1]);
    const r = v.ego(c.origin[0] + far * c.right[0], c.origin[1] + far * c.right[1]);
    ctx.beginPath();
    ctx.moveTo(o[0], o[1]); ctx.lineTo(l[0], l[1]); ctx.lineTo(r[0], r[1]); ctx.closePath();
    ctx.fillStyle = "rgba(255,255,255,0.035)";
    ctx.fill();
    ctx.strokeStyle = "rgba(255,255,255,0.12)";
    ctx.stroke();
  }
}

function drawEgo(v) {
  const [x, y] = v.ego(0, 0);
  const s = 7 * devicePixelRatio;
  ctx.beginPath();
  ctx.moveTo(x, y - 1.6 * s); ctx.lineTo(x - s, y + s); ctx.lineTo(x + s, y + s); ctx.closePath();
  ctx.fillStyle = "#e8e8e8";
  ctx.fill();
}

function boxCorners(t) {
  const c = Math.cos(t.yaw), s = Math.sin(t.yaw);
  return [[1, 1], [1, -1], [-1, -1], [-1, 1]].map(([a, b]) => {
    const dx = a * t.l / 2, dy = b * t.w / 2;
    return [t.x + c * dx - s * dy, t.y + s * dx + c * dy];
  });
}

function drawTrails(v, trails) {
  ctx.lineWidth = 1.5 * devicePixelRatio;
  ctx.strokeStyle = "rgba(200,200,200,0.35)";
  for (const tr of trails) {
    if (tr.length < 2) continue;
    ctx.beginPath();
    tr.forEach(([x, y], i) => {
      const p = v.world(x, y);
      if (i === 0) ctx.moveTo(p[0], p[1]); else ctx.lineTo(p[0], p[1]);
    });
    ctx.stroke();
  }
}

// Ids are drawn only while few enough tracks are on screen to read them.
const MAX_LABELS = 200;

function drawTracks(v, tracks) {
  const dpr = devicePixelRatio;
  ctx.font = `${11 * dpr}px system-ui, sans-serif`;
  const onScreen = tracks.filter((t) => {
    const [x, y] = v.world(t.x, t.y);
    return x >= 0 && y >= 0 && x < canvas.width && y < canvas.height;
  }).length;
  const labels = onScreen <= MAX_LABELS;
  for (const t of tracks) {
    const col = colour(t.class);
    const pts = boxCorners(t).map(([x, y]) => v.world(x, y));
    ctx.beginPath();
    pts.forEach((p, i) => (i === 0 ? ctx.moveTo(p[0], p[1]) : ctx.lineTo(p[0], p[1])));
    ctx.closePath();
    ctx.fillStyle = rgb(col, FILL_ALPHA);
    ctx.fill();
    ctx.setLineDash(t.image ? [4 * dpr, 3 * dpr] : []);
    ctx.lineWidth = 1.5 * dpr;
    ctx.strokeStyle = rgb(col);
    ctx.stroke();
    ctx.setLineDash([]);
    // The front edge, thicker.
    ctx.beginPath();
    ctx.moveTo(pts[0][0], pts[0][1]); ctx.lineTo(pts[1][0], pts[1][1]);
    ctx.lineWidth = 3 * dpr;
    ctx.stroke();
    // Velocity over one second.
    const c = v.world(t.x, t.y), e = v.world(t.x + t.vx, t.y + t.vy);
    if (Math.hypot(e[0] - c[0], e[1] - c[1]) > 3 * dpr) arrow(c, e, col);
    if (!labels) continue;
    ctx.fillStyle = "#e8e8e8";
    const [lx, ly] = pts.reduce((a, p) => (p[1] < a[1] ? p : a));
    ctx.fillText(shortId(t.id), lx + 3 * dpr, ly - 3 * dpr);
  }
}

function arrow(from, to, col) {
  const dpr = devicePixelRatio;
  const a = Math.atan2(to[1] - from[1], to[0] - from[0]), h = 6 * dpr;
  ctx.strokeStyle = rgb(col);
  ctx.lineWidth = 1.5 * dpr;
  ctx.beginPath();
  ctx.moveTo(from[0], from[1]); ctx.lineTo(to[0], to[1]);
  ctx.lineTo(to[0] - h * Math.cos(a - 0.4), to[1] - h * Math.sin(a - 0.4));
  ctx.moveTo(to[0], to[1]);
  ctx.lineTo(to[0] - h * Math.cos(a + 0.4), to[1] - h * Math.sin(a + 0.4));
  ctx.stroke();
}

// The frame to show and its trails: live, the site's newest; paused, the history's chosen one.
function shown() {
  const s = sites.get(ui.site);
  if (!s) return null;
  if (ui.paused && ui.history && ui.history.frames.length) {
    const frames = ui.history.frames;
    const i = Math.min(ui.index, frames.length - 1);
    const f = frames[i];
    const byId = new Map();
    for (const g of frames.slice(Math.max(0, i - TRAIL + 1), i + 1)) {
      for (const t of g.tracks) {
        if (!byId.has(t.id)) byId.set(t.id, []);
        byId.get(t.id).push([t.x, t.y]);
      }
    }
    const trails = f.tracks.map((t) => byId.get(t.id) || []);
    return { site: s, frame: f, trails };
  }
  const f = s.frames[s.frames.length - 1] || null;
  const trails = f ? f.tracks.map((t) => (s.trails.get(t.id) || { points: [] }).points) : [];
  return { site: s, frame: f, trails };
}

function draw() {
  const t0 = performance.now();
  const sh = shown();
  ctx.fillStyle = BACKGROUND;
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  const frame = sh ? sh.frame : null;
  const v = viewOf(frame);
  drawGrid(v);
  if (sh) drawCameras(v, sh.site.cameras);
  drawEgo(v);
  if (frame) {
    drawTrails(v, sh.trails);
    drawTracks(v, frame.tracks);
    ui.drawn += 1;
  }
  ui.shown = frame;
  showFrame(sh);
  ui.drawMs.push(performance.now() - t0);
  if (ui.drawMs.length > DRAW_TIMES) ui.drawMs.shift();
}

// The median and the largest of the last drawings' times, ms.
function drawTimes() {
  if (!ui.drawMs.length) return [0, 0];
  const s = [...ui.drawMs].sort((a, b) => a - b);
  return [s[Math.floor(s.length / 2)], s[s.length - 1]];
}

function showFrame(sh) {
  const f = sh ? sh.frame : null;
  $("site-step").textContent = f ? String(f.step) : "–";
  $("tracks-shown").textContent = f ? String(f.tracks.length) : "0";
  $("frames-received").textContent = sh ? String(sh.site.received) : "0";
  $("frames-drawn").textContent = String(ui.drawn);
  const [p50, max] = drawTimes();
  $("draw-ms").textContent = `${p50.toFixed(1)} / ${max.toFixed(1)} ms`;
  $("capture-time").textContent = f ? (f.capture_ns / 1e9).toFixed(3) + " s" : "–";
  if (ui.paused && ui.history) {
    const n = ui.history.frames.length;
    $("history-info").textContent = n
      ? `frame ${Math.min(ui.index, n - 1) + 1} of ${n} (${ui.history.source} history)`
      : `no history (${ui.history.source})`;
  }
}

// ---- status panel ----

function cell(text, cls) {
  const td = document.createElement("td");
  td.textContent = text;
  if (cls) td.className = cls;
  return td;
}

function row(table, name, value) {
  const tr = document.createElement("tr");
  const th = document.createElement("th");
  th.textContent = name;
  tr.appendChild(th);
  tr.appendChild(cell(value));
  table.appendChild(tr);
}

function showStatus(st) {
  const box = $("status");
  box.textContent = "";
  const t = document.createElement("table");
  row(t, "up", `${st.uptime_s.toFixed(1)} s`);
  row(t, "steps", `${st.steps} (${st.camera_only_steps} camera-only)`);
  row(t, "active tracks", String(st.tracks_active));
  row(t, "LiDAR batches", String(st.lidar_batches));
  row(t, "LiDAR gone / missed", `${st.lidar_gone || 0} / ${st.lidar_missed || 0}`);
  row(t, "latency p50 / p99", `${st.latency.p50_ms.toFixed(2)} / ${st.latency.p99_ms.toFixed(2)} ms`);
  box.appendChild(t);
  const cams = document.createElement("table");
  cams.className = "cams";
  const head = document.createElement("tr");
  for (const h of ["camera", "", "batches", "fused", "late", "dropped"]) {
    const th = document.createElement("th");
    th.textContent = h;
    head.appendChild(th);
  }
  cams.appendChild(head);
  for (const c of st.cameras) {
    const tr = document.createElement("tr");
    const dropped = Object.values(c.dropped).reduce((a, b) => a + b, 0);
    tr.appendChild(cell(c.sensor));
    tr.appendChild(cell(c.alive ? "● alive" : "● gone", c.alive ? "alive" : "gone"));
    tr.appendChild(cell(String(c.batches)));
    tr.appendChild(cell(String(c.fused)));
    tr.appendChild(cell(String(c.dropped.late || 0)));
    tr.appendChild(cell(String(dropped)));
    cams.appendChild(tr);
  }
  box.appendChild(cams);
  const rejected = Object.entries(st.rejected);
  if (rejected.length) {
    const p = document.createElement("p");
    p.className = "note";
    p.textContent = "rejected: " + rejected.map(([k, n]) => `${k} ${n}`).join(", ");
    box.appendChild(p);
  }
}

function showLegend() {
  const box = $("legend");
  for (const [cls, col] of Object.entries(CLASS_COLOURS)) {
    const item = document.createElement("span");
    item.className = "item";
    const sw = document.createElement("span");
    sw.className = "swatch";
    sw.style.background = rgb(col);
    item.appendChild(sw);
    item.appendChild(document.createTextNode(cls));
    box.appendChild(item);
  }
}

// ---- controls ----

async function pause() {
  ui.paused = true;
  $("pause").textContent = "Live";
  $("history-info").textContent = "asking the history…";
  try {
    const r = await fetch(`api/history?site=${encodeURIComponent(ui.site)}`);
    ui.history = r.ok ? await r.json() : { source: "none", frames: [] };
  } catch (e) {
    ui.history = { source: "none", frames: [] };
  }
  if (!ui.paused) return;
  const n = ui.history.frames.length;
  const scrub = $("scrub");
  scrub.max = String(Math.max(0, n - 1));
  scrub.value = scrub.max;
  scrub.disabled = n === 0;
  ui.index = Math.max(0, n - 1);
  ui.dirty = true;
}

function resume() {
  ui.paused = false;
  ui.history = null;
  $("pause").textContent = "Pause";
  $("history-info").textContent = "";
  $("scrub").disabled = true;
  ui.dirty = true;
}

$("pause").addEventListener("click", () => (ui.paused ? resume() : pause()));
$("scrub").addEventListener("input", (e) => { ui.index = Number(e.target.value); ui.dirty = true; });
$("range").addEventListener("change", (e) => { ui.range = Number(e.target.value); ui.dirty = true; });
$("site").addEventListener("change", (e) => {
  ui.site = e.target.value;
  if (ui.paused) resume();
  const s = sites.get(ui.site);
  if (s && s.status) showStatus(s.status); else $("status").textContent = "no status yet";
  ui.dirty = true;
});
canvas.addEventListener("wheel", (e) => {
  e.preventDefault();
  ui.range = Math.min(500, Math.max(5, ui.range * (e.deltaY > 0 ? 1.15 : 1 / 1.15)));
  ui.dirty = true;
}, { passive: false });

function resize() {
  const r = canvas.getBoundingClientRect();
  canvas.width = Math.max(1, Math.round(r.width * devicePixelRatio));
  canvas.height = Math.max(1, Math.round(r.height * devicePixelRatio));
  ui.dirty = true;
}
window.addEventListener("resize", resize);

function loop() {
  if (ui.dirty) { ui.dirty = false; draw(); }
  requestAnimationFrame(loop);
}

function connect() {
  const es = new EventSource("events");
  const parse = (fn) => (e) => { try { fn(JSON.parse(e.data)); } catch (err) { console.warn(err); } };
  es.addEventListener("frame", parse(onFrame));
  es.addEventListener("status", parse(onStatus));
  es.addEventListener("cameras", parse(onCameras));
  es.addEventListener("monitor", parse(onCounts));
  es.onopen = () => { $("connection").textContent = "live"; $("connection").className = "ok"; };
  es.onerror = () => { $("connection").textContent = "reconnecting"; $("connection").className = "bad"; };
}

// For tests and scripts: the page's state and where a world point of the frame shown is on
// the page (CSS pixels).
window.eagermot = {
  sites, ui,
  toPage(x, y) {
    const r = canvas.getBoundingClientRect();
    const [px, py] = viewOf(ui.shown).world(x, y);
    return [r.left + px / devicePixelRatio, r.top + py / devicePixelRatio];
  },
  colour, FILL_ALPHA, BACKGROUND, drawTimes,
};

showLegend();
resize();
connect();
requestAnimationFrame(loop);
