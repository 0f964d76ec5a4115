// robosquad viewer page: draws the frames the server streams, sends validated commands.
// Hand-written, no build step. Frame layout: see robosquad/viewer/protocol.py (encode_frame).
"use strict";

const $ = (id) => document.getElementById(id);
const FORCES = ["formation", "goal", "avoid", "escape", "total"];
const SENSOR_ALL = 50; // draw every robot's sensor ranges up to this many robots

const V = {
  // everything a test (or a curious user in the console) may want to look at
  connected: false, running: false, scene: null, state: null, frame: null, robot: null, selected: null,
  view: { cx: 0, cy: 0, scale: 40 }, themeName: "colour", theme: null, config: null,
  showPaths: false, debug: false, showIds: true,
  fps: 0, draws: 0, drawMs: 0, framesReceived: 0, frameBytes: 0, errors: [],
  rafCount: 0, drawCount: 0,
};
window.viewer = V;

let ws = null, dirty = true;
let trails = null, chart = null;
const canvas = $("view"), ctx = canvas.getContext("2d", { alpha: false });
const chartCanvas = $("chart"), cctx = chartCanvas.getContext("2d");

// ------------------------------------------------------------------ connection
function connect() {
  const proto = location.protocol === "https:" ? "wss:" : "ws:";
  ws = new WebSocket(proto + "//" + location.host + "/ws");
  ws.binaryType = "arraybuffer";
  ws.onopen = () => { V.connected = true; setStatus(); };
  ws.onclose = () => { V.connected = false; setStatus(); setTimeout(connect, 1000); };
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") onJson(JSON.parse(ev.data));
    else onFrame(ev.data);
  };
}

function send(msg) {
  if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(msg));
}

function onJson(m) {
  if (m.type === "scene") onScene(m);
  else if (m.type === "state") onState(m);
  else if (m.type === "robot") { V.robot = m; showRobot(); }
  else if (m.type === "metrics") onMetrics(m);
  else if (m.type === "error") showError(m.error);
  else if (window.editor) window.editor.onJson(m);
}

// ------------------------------------------------------------------ live metrics
// Every number here comes from the server (robosquad/viewer/metrics_stream.py); the
// page only keeps the decimated series it is sent and draws it.
const metricsCanvas = $("metrics-chart"), mctx = metricsCanvas.getContext("2d");
const GROUP_COLOURS = ["#c05621", "#2f855a", "#805ad5", "#d53f8c", "#dd6b20", "#319795", "#718096", "#b7791f"];
V.metrics = null; V.series = [];
function onMetrics(m) {
  if (m.series.replace) V.series = m.series.points.slice();
  else for (const p of m.series.points) V.series.push(p);
  V.metrics = m;
  V.metricsDirty = true;
}

function showMetrics() {
  const m = V.metrics;
  if (!m) return;
  const dash = (v) => (v === null || v === undefined ? "-" : String(v));
  const L = [];
  L.push(`E(t) ${m.error.toFixed(4)} m   E_ave ${m.average.toFixed(4)} m`);
  L.push(`step ${m.step}, chart: 1 point per ${m.series.stride} step(s)`);
  const c = m.collisions;
  L.push(`collisions ${c.total} (robot ${c.robot_robot}, obstacle ${c.robot_obstacle}), contacts now ${c.contacts}`);
  const v = m.visible;
  L.push(`followers seeing a leader ${dash(v.followers_seeing)} / ${v.followers}`);
  L.push(`edges: leader visible ${dash(v.edges_visible)}, in range ${dash(v.edges_in_range)} / ${v.edges}`);
  if (m.groups.length > 1) {
    L.push("groups (leader: E(t), E_ave, seeing):");
    m.groups.forEach((g) => L.push(`  ${String(g.leader).padEnd(5)} ${g.error.toFixed(4)} ${g.average.toFixed(4)}  ${dash(g.seeing)}/${g.followers}  (${g.robots} robots)`));
    if (m.groups_total > m.groups.length) L.push(`  and ${m.groups_total - m.groups.length} more groups`);
  }
  if (m.selected) L.push(`robot ${m.selected.id}: error ${m.selected.error.toFixed(4)} m (group frame ${m.selected.group_error.toFixed(4)}), mean ${m.selected.average_error.toFixed(4)}`);
  $("metrics").textContent = L.join("\n");
  $("metrics").dataset.step = m.step;
}

function drawMetrics() {
  const th = V.theme, w = metricsCanvas.width, h = metricsCanvas.height, S = V.series, m = V.metrics;
  mctx.fillStyle = th.background; mctx.fillRect(0, 0, w, h);
  if (!m || S.length < 2) return;
  const ng = S[0].length - 4;
  let top = 1e-9;
  for (const p of S) for (let j = 2; j < p.length; j++) if (j !== 3) top = Math.max(top, p[j]);
  top = Math.max(top, m.average) * 1.1;
  const t0 = S[0][1], t1 = S[S.length - 1][1], X = (t) => ((t - t0) / Math.max(t1 - t0, 1e-9)) * (w - 4) + 2;
  const Y = (e) => h - 2 - (e / top) * (h - 14);
  const line = (j, colour, width) => {
    mctx.strokeStyle = colour; mctx.lineWidth = width; mctx.beginPath();
    S.forEach((p, i) => (i ? mctx.lineTo(X(p[1]), Y(p[j])) : mctx.moveTo(X(p[1]), Y(p[j]))));
    mctx.stroke();
  };
  if (ng > 1) for (let g = 0; g < ng; g++) line(4 + g, GROUP_COLOURS[g % GROUP_COLOURS.length], 1);
  line(2, th.chart, 2);
  mctx.setLineDash([4, 3]); mctx.strokeStyle = th.text; mctx.lineWidth = 1; mctx.beginPath();
  mctx.moveTo(0, Y(m.average)); mctx.lineTo(w, Y(m.average)); mctx.stroke(); mctx.setLineDash([]);
  mctx.fillStyle = th.text; mctx.font = "10px sans-serif";
  mctx.fillText(`${top.toFixed(3)} m`, 3, 10);
}

function onScene(s) {
  const first = V.scene === null;
  V.scene = s;
  V.selected = null; V.robot = null; showRobot();
  if (first) {
    V.config = s.config;
    V.themeName = s.config.theme;
    V.showPaths = s.config.show_paths; V.debug = s.config.debug; V.showIds = s.config.show_ids;
    $("show-paths").checked = V.showPaths; $("debug").checked = V.debug; $("show-ids").checked = V.showIds;
    applyTheme();
    buildNoise(s.noise_fields);
  }
  buildTimeline(s);
  $("title").textContent = s.title;
  document.title = "robosquad: " + s.title;
  const sel = $("example");
  sel.replaceChildren();
  const cli = new Option("command line: " + s.cli, "");
  sel.add(cli);
  for (const name of s.examples) sel.add(new Option(name, name));
  sel.value = s.name;
  V.index = new Map(s.ids.map((id, k) => [id, k]));
  resetTrails();
  V.needFit = true;
  fit();
  send({ type: "debug", on: V.debug });
  if (first) send({ type: "edit_get" });
  if (s.name && !s.examples.includes(s.name)) { sel.add(new Option("editor draft", s.name)); sel.value = s.name; }
}

// the scenario's events as marks on a bar from 0 to the run's length; a mark turns
// solid once the event was applied, a cursor shows the current time
function buildTimeline(s) {
  const box = $("timeline"), evs = s.events || [];
  $("events-section").hidden = evs.length === 0;
  box.replaceChildren();
  const span = Math.max(s.steps * s.dt, ...evs.map((e) => e.at), s.dt);
  evs.forEach((e, k) => {
    const m = document.createElement("span");
    m.className = "tl-mark"; m.id = "tl-" + k;
    m.style.left = (100 * e.at / span) + "%";
    m.title = `${e.at} s: ${e.action}`;
    box.appendChild(m);
  });
  const cur = document.createElement("span");
  cur.className = "tl-now"; cur.id = "tl-now";
  box.appendChild(cur);
  V.timelineSpan = span;
  $("events-list").textContent = evs.map((e) => `${e.at} s ${e.action}`).join(" · ");
}

function updateTimeline(st) {
  const cur = $("tl-now");
  if (!cur || !V.scene) return;
  cur.style.left = Math.min(100, 100 * st.time / V.timelineSpan) + "%";
  (V.scene.events || []).forEach((e, k) => {
    const m = $("tl-" + k);
    if (m) m.classList.toggle("done", st.time >= e.at - 1e-9);
  });
  if (st.edges) V.scene.edges = st.edges;  // repair or a formation event moved them
}

function onState(st) {
  V.state = st;
  updateTimeline(st);
  V.running = st.running;
  for (const [name, arr] of Object.entries(st.switches)) {  // the server's switch names
    const box = $("sw-" + name);
    if (!box) continue;
    const on = arr.filter((x) => x).length;
    box.checked = on === arr.length;
    box.indeterminate = on > 0 && on < arr.length;
  }
  if (st.speed === null) { $("speed-max").checked = true; }
  else { $("speed-max").checked = false; $("speed").value = Math.log10(st.speed); }
  $("speed-label").textContent = st.speed === null ? "max" : fmtSpeed(st.speed);
  for (const [k, v] of Object.entries(st.noise)) {
    const inp = $("noise-" + k);
    if (inp && document.activeElement !== inp) inp.value = v;
  }
  if (V.selected !== null) showRobot();
  setStatus();
}

function onFrame(buf) {
  const dv = new DataView(buf);
  const flags = dv.getUint8(1), epoch = dv.getUint16(2, true);
  const n = dv.getUint32(20, true), e = dv.getUint32(24, true);
  const f = {
    flags, epoch, step: dv.getUint32(4, true), time: dv.getFloat64(8, true),
    error: dv.getFloat32(16, true), n, e, rate: dv.getFloat32(28, true),
    running: (flags & 2) !== 0, debug: (flags & 1) !== 0,
  };
  let off = 32;
  f.pose = new Float32Array(buf, off, n * 3); off += n * 12;
  if (f.debug) {
    f.forces = new Float32Array(buf, off, 5 * n * 2); off += 5 * n * 8;
    f.points = new Float32Array(buf, off, 2 * e * 2); off += 2 * e * 8;
    f.visible = new Uint8Array(buf, off, e); off += e + ((4 - (e % 4)) % 4);
    f.inRange = new Uint8Array(buf, off, e); off += e + ((4 - (e % 4)) % 4);
    f.sees = new Uint8Array(buf, off, n);
  }
  if (!V.scene || n !== V.scene.ids.length) { send({ type: "ack" }); return; }
  const prev = V.frame;
  if (prev && prev.epoch !== epoch) { resetTrails(); }
  V.frame = f;
  V.running = f.running;
  if (V.needFit) { V.needFit = false; fit(); }
  V.framesReceived++; V.frameBytes = buf.byteLength;
  if (!prev || prev.step !== f.step || prev.epoch !== epoch) { recordTrail(f); recordChart(f); }
  send({ type: "ack" });
  dirty = true;
}

// ------------------------------------------------------------------ planned routes
// goal leaders' plans (state message: robot, time planned, points): the one each leader
// follows now dashed, those it replaced dotted
function drawRoutes(X, Y) {
  const routes = (V.state && V.state.routes) || [];
  const latest = new Map(); routes.forEach((r) => latest.set(r.robot, r));
  for (const r of routes) {
    const cur = latest.get(r.robot) === r;
    ctx.strokeStyle = cur ? "#805ad5" : "#b794f4"; ctx.lineWidth = cur ? 1.4 : 0.9;
    ctx.setLineDash(cur ? [6, 4] : [2, 3]); ctx.beginPath();
    r.points.forEach(([x, y], j) => (j ? ctx.lineTo(X(x), Y(y)) : ctx.moveTo(X(x), Y(y))));
    ctx.stroke();
  }
  ctx.setLineDash([]);
}

// ------------------------------------------------------------------ paths and chart
function resetTrails() {
  const n = V.scene ? V.scene.ids.length : 0;
  const budget = V.config ? V.config.path_points : 60000;
  const cap = Math.max(20, Math.min(4000, Math.floor(budget / Math.max(n, 1))));
  const stride = V.scene ? Math.max(1, Math.round(0.5 / V.scene.dt)) : 1;
  trails = { n, cap, stride, xs: new Float32Array(n * cap), ys: new Float32Array(n * cap), len: 0, head: 0, count: 0, lastStep: -1e9, id: Math.random() };
  chart = { cap: V.config ? V.config.chart_points : 600, t: [], e: [] };
}

function recordTrail(f) {
  if (!trails || trails.n !== f.n) return;
  if (f.step - trails.lastStep < trails.stride && f.step >= trails.lastStep) return;
  trails.lastStep = f.step;
  const { n, cap, xs, ys } = trails, h = trails.head;
  for (let i = 0; i < n; i++) { xs[i * cap + h] = f.pose[3 * i]; ys[i * cap + h] = f.pose[3 * i + 1]; }
  trails.head = (h + 1) % cap;
  trails.len = Math.min(trails.len + 1, cap);
  trails.count++;
}

function recordChart(f) {
  if (!chart || f.step === 0) return;
  chart.t.push(f.time); chart.e.push(f.error);
  if (chart.t.length > chart.cap) { chart.t.shift(); chart.e.shift(); }
  chart.dirty = true;
}

function drawChart() {
  const th = V.theme, w = chartCanvas.width, h = chartCanvas.height;
  cctx.fillStyle = th.background; cctx.fillRect(0, 0, w, h);
  if (!chart || chart.t.length < 2) return;
  // scale to the 98th percentile so that one outlier (the first steps, before the
  // group's direction of motion settles) does not flatten the curve; peaks are clipped
  const sorted = Float64Array.from(chart.e).sort();
  const emax = Math.max(1e-6, sorted[Math.floor(0.98 * (sorted.length - 1))] * 1.1);
  const peak = sorted[sorted.length - 1];
  const t0 = chart.t[0], t1 = chart.t[chart.t.length - 1], span = Math.max(t1 - t0, 1e-9);
  cctx.strokeStyle = th.grid; cctx.lineWidth = 1; cctx.beginPath();
  for (let k = 1; k < 4; k++) { const y = h - 14 - (k / 4) * (h - 24); cctx.moveTo(0, y); cctx.lineTo(w, y); }
  cctx.stroke();
  cctx.strokeStyle = th.chart; cctx.lineWidth = 1.5; cctx.beginPath();
  for (let k = 0; k < chart.t.length; k++) {
    const x = ((chart.t[k] - t0) / span) * (w - 4) + 2;
    const y = h - 14 - (Math.min(chart.e[k], emax) / emax) * (h - 24);
    if (k === 0) cctx.moveTo(x, y); else cctx.lineTo(x, y);
  }
  cctx.stroke();
  cctx.fillStyle = th.text; cctx.font = "10px monospace";
  cctx.fillText("top " + emax.toFixed(3) + " m" + (peak > emax ? " (peak " + peak.toFixed(2) + ")" : ""), 4, 10);
  cctx.fillText("now " + chart.e[chart.e.length - 1].toFixed(3) + " m", w - 90, 10);
  cctx.fillText(t0.toFixed(1) + " s", 2, h - 2);
  cctx.fillText(t1.toFixed(1) + " s", w - 50, h - 2);
  chart.dirty = false;
}

// ------------------------------------------------------------------ view
function resize() {
  const r = canvas.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
  canvas.width = Math.max(1, Math.round(r.width * dpr));
  canvas.height = Math.max(1, Math.round(r.height * dpr));
  dirty = true;
}

function worldBox() {
  const s = V.scene;
  if (s.bounds) return s.bounds;
  let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
  const pose = V.frame && V.frame.n === s.ids.length ? V.frame.pose : null;
  if (pose) for (let i = 0; i < s.ids.length; i++) {
    const x = pose[3 * i], y = pose[3 * i + 1];
    x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y);
  }
  for (const p of s.polygons) for (const [x, y] of p) {
    x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y);
  }
  if (!isFinite(x0)) return [-5, -5, 5, 5];
  const m = 1 + 0.1 * Math.max(x1 - x0, y1 - y0);
  return [x0 - m, y0 - m, x1 + m, y1 + m];
}

function fit() {
  if (!V.scene) return;
  const [x0, y0, x1, y1] = worldBox();
  const dpr = window.devicePixelRatio || 1;
  V.view.cx = (x0 + x1) / 2; V.view.cy = (y0 + y1) / 2;
  V.view.scale = Math.min(canvas.width / (x1 - x0), canvas.height / (y1 - y0)) * 0.95 / dpr;
  dirty = true;
}

function zoom(factor, px, py) {
  // zoom about screen point (px, py) in CSS pixels (default: centre)
  const r = canvas.getBoundingClientRect();
  if (px === undefined) { px = r.width / 2; py = r.height / 2; }
  const [wx, wy] = toWorld(px, py);
  V.view.scale = Math.min(1e5, Math.max(1e-3, V.view.scale * factor));
  const [nx, ny] = toWorld(px, py);
  V.view.cx += wx - nx; V.view.cy += wy - ny;
  dirty = true;
}

function pan(dx, dy) { V.view.cx -= dx / V.view.scale; V.view.cy += dy / V.view.scale; dirty = true; }

function toWorld(px, py) {
  const r = canvas.getBoundingClientRect();
  return [V.view.cx + (px - r.width / 2) / V.view.scale, V.view.cy - (py - r.height / 2) / V.view.scale];
}

// ------------------------------------------------------------------ drawing
function draw() {
  const t0 = performance.now();
  const th = V.theme, s = V.scene, f = V.frame;
  const dpr = window.devicePixelRatio || 1;
  const W = canvas.width / dpr, H = canvas.height / dpr;
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.fillStyle = th.background; ctx.fillRect(0, 0, W, H);
  if (!s) return;
  const k = V.view.scale, ox = W / 2 - V.view.cx * k, oy = H / 2 + V.view.cy * k;
  const X = (x) => ox + x * k, Y = (y) => oy - y * k;
  drawGrid(W, H, k, X, Y, th);
  if (s.bounds) {
    ctx.strokeStyle = th.obstacle; ctx.lineWidth = 1;
    ctx.strokeRect(X(s.bounds[0]), Y(s.bounds[3]), (s.bounds[2] - s.bounds[0]) * k, (s.bounds[3] - s.bounds[1]) * k);
  }
  ctx.fillStyle = th.obstacle; ctx.beginPath();
  for (const p of s.polygons) {
    p.forEach(([x, y], j) => (j ? ctx.lineTo(X(x), Y(y)) : ctx.moveTo(X(x), Y(y))));
    ctx.closePath();
  }
  ctx.fill();
  drawRoutes(X, Y);
  if (!f || f.n !== s.ids.length) return;
  const n = f.n, P = f.pose;
  if (V.showPaths && trails && trails.len > 0) drawPaths(W, H, dpr, k, ox, oy, th, P, n);
  const debug = V.debug && f.debug;
  if (debug) drawDebugUnder(f, X, Y, k, th);
  // robots: discs (group leaders in their own colour; followers by group when there
  // are several groups) and heading ticks
  const r = s.radii, lead = s.leaders, grp = s.groups || [];
  const nGroups = grp.length ? Math.max(...grp) + 1 : 1;
  const passes = [];
  for (let g = 0; g < nGroups; g++) passes.push([false, g]);
  passes.push([true, -1]);
  for (const [pass, g] of passes) {
    const palette = th.groups && th.groups.length ? th.groups : [th.robot];
    ctx.fillStyle = pass ? th.leader : nGroups > 1 ? palette[g % palette.length] : th.robot;
    ctx.beginPath();
    for (let i = 0; i < n; i++) {
      if (lead[i] !== pass) continue;
      if (!pass && nGroups > 1 && grp[i] !== g) continue;
      const x = X(P[3 * i]), y = Y(P[3 * i + 1]), rr = Math.max(r[i] * k, 1.5);
      if (x < -rr || y < -rr || x > W + rr || y > H + rr) continue;
      if (rr < 3) { ctx.rect(x - rr, y - rr, 2 * rr, 2 * rr); continue; }
      ctx.moveTo(x + rr, y); ctx.arc(x, y, rr, 0, 2 * Math.PI);
    }
    ctx.fill();
  }
  if (r[0] * k >= 3) {
    ctx.strokeStyle = th.background; ctx.lineWidth = Math.max(1, Math.min(3, r[0] * k * 0.18)); ctx.beginPath();
    for (let i = 0; i < n; i++) {
      const x = X(P[3 * i]), y = Y(P[3 * i + 1]), a = P[3 * i + 2], rr = r[i] * k;
      ctx.moveTo(x, y); ctx.lineTo(x + Math.cos(a) * rr, y - Math.sin(a) * rr);
    }
    ctx.stroke();
  }
  if (debug) drawDebugOver(f, X, Y, k, th);
  if (V.selected !== null && V.index.has(V.selected)) {
    const i = V.index.get(V.selected);
    ctx.strokeStyle = th.selected; ctx.lineWidth = 3; ctx.beginPath();
    ctx.arc(X(P[3 * i]), Y(P[3 * i + 1]), Math.max(r[i] * k, 3) + 4, 0, 2 * Math.PI); ctx.stroke();
  }
  if (V.showIds && r[0] * k >= 6) {
    ctx.fillStyle = th.text; ctx.font = "11px sans-serif"; ctx.textAlign = "left"; ctx.textBaseline = "bottom";
    for (let i = 0; i < n; i++) {
      const x = X(P[3 * i]), y = Y(P[3 * i + 1]);
      if (x < -20 || y < -20 || x > W + 20 || y > H + 20) continue;
      ctx.fillText(String(s.ids[i]), x + r[i] * k * 0.75, y - r[i] * k * 0.75);
    }
  }
  V.drawMs = 0.9 * V.drawMs + 0.1 * (performance.now() - t0);
}

// Paths are drawn into an offscreen layer that only grows by the newest samples; it is
// redrawn in full when the view changes or a quarter of the ring buffer has been replaced.
const pathLayer = document.createElement("canvas"), pctx = pathLayer.getContext("2d");
let pathKey = "", pathDrawn = 0, pathFull = 0;
function drawPaths(W, H, dpr, k, ox, oy, th, P, n) {
  const { cap, xs, ys, len, head, count } = trails;
  const key = [canvas.width, canvas.height, k, ox, oy, V.themeName, trails.id].join(",");
  const sample = (i, j) => i * cap + ((head - len + j + cap) % cap); // j-th oldest sample of robot i
  let from;
  if (key !== pathKey || count - pathFull >= Math.max(1, cap / 4)) {
    pathLayer.width = canvas.width; pathLayer.height = canvas.height;
    pathKey = key; pathFull = count; from = 0;
  } else from = Math.max(0, len - (count - pathDrawn) - 1);
  if (from < len - 1) {
    pctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    pctx.strokeStyle = th.path; pctx.lineWidth = 1; pctx.beginPath();
    for (let i = 0; i < n; i++) {
      for (let j = from; j < len; j++) {
        const q = sample(i, j), x = ox + xs[q] * k, y = oy - ys[q] * k;
        if (j === from) pctx.moveTo(x, y); else pctx.lineTo(x, y);
      }
    }
    pctx.stroke();
  }
  pathDrawn = count;
  ctx.drawImage(pathLayer, 0, 0, W, H);
  // the live end: newest sample to the current pose
  ctx.strokeStyle = th.path; ctx.lineWidth = 1; ctx.beginPath();
  for (let i = 0; i < n; i++) {
    const q = sample(i, len - 1);
    ctx.moveTo(ox + xs[q] * k, oy - ys[q] * k); ctx.lineTo(ox + P[3 * i] * k, oy - P[3 * i + 1] * k);
  }
  ctx.stroke();
}

function drawGrid(W, H, k, X, Y, th) {
  // lines every 1, 2 or 5 x 10^n metres, about 60 px apart
  const raw = 60 / k, p = Math.pow(10, Math.floor(Math.log10(raw)));
  const step = raw / p < 2 ? 2 * p : raw / p < 5 ? 5 * p : 10 * p;
  const [x0, y1] = toWorldRaw(0, 0, W, H), [x1, y0] = toWorldRaw(W, H, W, H);
  ctx.strokeStyle = th.grid; ctx.lineWidth = 1; ctx.beginPath();
  for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) { ctx.moveTo(X(x), 0); ctx.lineTo(X(x), H); }
  for (let y = Math.ceil(y0 / step) * step; y <= y1; y += step) { ctx.moveTo(0, Y(y)); ctx.lineTo(W, Y(y)); }
  ctx.stroke();
}

function toWorldRaw(px, py, W, H) {
  return [V.view.cx + (px - W / 2) / V.view.scale, V.view.cy - (py - H / 2) / V.view.scale];
}

function drawDebugUnder(f, X, Y, k, th) {
  const s = V.scene, P = f.pose, n = f.n;
  // sensor ranges: leader sensor and obstacle sensor
  // (every robot's when there are at most SENSOR_ALL of them, else the selected robot's)
  ctx.strokeStyle = th.sensor_range; ctx.lineWidth = 1; ctx.globalAlpha = 0.6;
  const who = n <= SENSOR_ALL ? [...Array(n).keys()] : V.selected !== null ? [V.index.get(V.selected)] : [];
  // a sensor with a field of view below 360 degrees draws its cone about the heading
  const fovs = s.fovs || [360, 360];
  for (const [rng, dash, fov] of [[s.ranges[0], [], fovs[0]], [s.ranges[1], [4, 4], fovs[1]]]) {
    ctx.setLineDash(dash); ctx.beginPath();
    const rr = rng * k, half = fov * Math.PI / 360;
    for (const i of who) {
      const x = X(P[3 * i]), y = Y(P[3 * i + 1]);
      if (fov >= 360) { ctx.moveTo(x + rr, y); ctx.arc(x, y, rr, 0, 2 * Math.PI); continue; }
      const a = -P[3 * i + 2]; // the canvas' y points down: world angles turn the other way
      ctx.moveTo(x, y); ctx.arc(x, y, rr, a - half, a + half); ctx.lineTo(x, y);
    }
    ctx.stroke();
  }
  ctx.setLineDash([]); ctx.globalAlpha = 1;
  // follow graph: arrow from follower to leader; dashed where the leader is in range but occluded
  const groups = [[], [], []]; // visible, occluded, out of range
  s.edges.forEach(([a, b], j) => {
    if (dormant(s, f, j)) return;
    groups[f.visible[j] ? 0 : f.inRange[j] ? 1 : 2].push([a, b]);
  });
  const styles = [[th.edge, []], [th.occluded, [5, 4]], [th.edge, [2, 4]]];
  groups.forEach((g, gi) => {
    ctx.strokeStyle = styles[gi][0]; ctx.setLineDash(styles[gi][1]); ctx.lineWidth = gi === 1 && n <= SENSOR_ALL ? 2 : 1;
    ctx.beginPath();
    for (const [a, b] of g) {
      const ax = X(P[3 * a]), ay = Y(P[3 * a + 1]), bx = X(P[3 * b]), by = Y(P[3 * b + 1]);
      ctx.moveTo(ax, ay); ctx.lineTo(bx, by);
      const ang = Math.atan2(by - ay, bx - ax), rb = s.radii[b] * k, hx = bx - Math.cos(ang) * rb, hy = by - Math.sin(ang) * rb;
      const hl = Math.min(8, 0.4 * Math.hypot(bx - ax, by - ay));
      ctx.moveTo(hx, hy); ctx.lineTo(hx - hl * Math.cos(ang - 0.4), hy - hl * Math.sin(ang - 0.4));
      ctx.moveTo(hx, hy); ctx.lineTo(hx - hl * Math.cos(ang + 0.4), hy - hl * Math.sin(ang + 0.4));
    }
    ctx.stroke();
  });
  ctx.setLineDash([]);
}

// a fallback link whose follower sees one of its leaders: the law does not read it
function dormant(s, f, j) {
  return !!(s.fallback && s.fallback[j] && f.sees[s.edges[j][0]]);
}

function drawDebugOver(f, X, Y, k, th) {
  const s = V.scene, P = f.pose, n = f.n, e = f.e, sc = V.config.force_scale;
  // desired (circle) and predicted (cross) points, in each follower's frame
  const pt = (j, which) => {
    const a = s.edges[j][0], c = Math.cos(P[3 * a + 2]), sn = Math.sin(P[3 * a + 2]);
    const px = f.points[(which * e + j) * 2], py = f.points[(which * e + j) * 2 + 1];
    return [X(P[3 * a] + c * px - sn * py), Y(P[3 * a + 1] + sn * px + c * py)];
  };
  // many robots: 1 px (hairline) strokes, which software rasterizers draw far faster
  const lw = (w) => (n <= SENSOR_ALL ? w : 1);
  ctx.lineWidth = lw(1.5);
  ctx.strokeStyle = th.desired_point; ctx.beginPath();
  for (let j = 0; j < e; j++) {
    if (!f.visible[j] || dormant(s, f, j)) continue;
    const [x, y] = pt(j, 0);
    if (n <= SENSOR_ALL) { ctx.moveTo(x + 4, y); ctx.arc(x, y, 4, 0, 2 * Math.PI); } else ctx.rect(x - 3, y - 3, 6, 6);
  }
  ctx.stroke();
  ctx.strokeStyle = th.predicted_point; ctx.beginPath();
  for (let j = 0; j < e; j++) {
    if (!f.visible[j] || dormant(s, f, j)) continue;
    const [x, y] = pt(j, 1);
    ctx.moveTo(x - 4, y - 4); ctx.lineTo(x + 4, y + 4); ctx.moveTo(x - 4, y + 4); ctx.lineTo(x + 4, y - 4);
  }
  ctx.stroke();
  // each behavior's force, robot frame -> world
  FORCES.forEach((name, q) => {
    ctx.strokeStyle = th[name + "_force"]; ctx.lineWidth = lw(name === "total" ? 2 : 1.5); ctx.beginPath();
    for (let i = 0; i < n; i++) {
      const fx = f.forces[(q * n + i) * 2], fy = f.forces[(q * n + i) * 2 + 1];
      if (fx === 0 && fy === 0) continue;
      const a = P[3 * i + 2], c = Math.cos(a), sn = Math.sin(a), x = P[3 * i], y = P[3 * i + 1];
      ctx.moveTo(X(x), Y(y)); ctx.lineTo(X(x + (c * fx - sn * fy) * sc), Y(y + (sn * fx + c * fy) * sc));
    }
    ctx.stroke();
  });
  // a cross on each follower that sees none of its leaders
  ctx.strokeStyle = th.occluded; ctx.lineWidth = lw(2); ctx.beginPath();
  for (let i = 0; i < n; i++) {
    if (f.sees[i] || s.leaders[i]) continue;
    const x = X(P[3 * i]), y = Y(P[3 * i + 1]), rr = Math.max(s.radii[i] * k, 4);
    ctx.moveTo(x - rr, y - rr); ctx.lineTo(x + rr, y + rr); ctx.moveTo(x - rr, y + rr); ctx.lineTo(x + rr, y - rr);
  }
  ctx.stroke();
}

let fpsT0 = performance.now(), fpsN = 0, drawsN = 0, statusT = 0;
function loop(now) {
  V.rafCount++; fpsN++;
  if (now - fpsT0 >= 1000) {
    V.fps = (fpsN * 1000) / (now - fpsT0); V.draws = (drawsN * 1000) / (now - fpsT0);
    fpsT0 = now; fpsN = 0; drawsN = 0; setStatus();
  }
  if (dirty && V.theme) { if (V.editing) editorDraw(); else draw(); dirty = false; drawsN++; V.drawCount++; }
  if (chart && chart.dirty && V.theme && V.rafCount % 6 === 0) drawChart();
  if (V.metricsDirty && V.theme && V.rafCount % 6 === 3) { V.metricsDirty = false; drawMetrics(); showMetrics(); }
  if (now - statusT >= 250) { statusT = now; setStatus(); }
  requestAnimationFrame(loop);
}

// ------------------------------------------------------------------ panels
function fmtSpeed(v) { return v >= 100 ? Math.round(v) + "/s" : v.toPrecision(2) + "/s"; }

function setStatus() {
  const f = V.frame, st = V.state;
  const lines = [];
  lines.push(V.connected ? (f && f.running ? "running" : "paused") : "disconnected");
  if (f) lines.push(`step ${f.step}   t = ${f.time.toFixed(2)} s`);
  if (f) lines.push(`error ${f.error.toFixed(4)} m   ${f.rate.toFixed(0)} steps/s`);
  if (V.scene) lines.push(`${V.scene.ids.length} robots, ${V.scene.edges.length - (V.scene.fallback || []).filter(Boolean).length} follow edges`);
  lines.push(`page ${V.fps.toFixed(0)} fps, ${V.draws.toFixed(0)} draws/s, draw ${V.drawMs.toFixed(1)} ms`);
  if (st && st.stats) lines.push(`server step ${st.stats.step_ms.toFixed(2)} ms, frame ${(V.frameBytes / 1024).toFixed(1)} KiB`);
  $("status").textContent = lines.join("\n");
  $("status").dataset.step = f ? f.step : "";
  $("status").dataset.running = f && f.running ? "1" : "0";
}

function buildNoise(fields) {
  // the scenario's noise fields, names, units and bounds as the server sends them
  const box = $("noise");
  box.replaceChildren();
  for (const f of fields) {
    const k = f.name;
    const top = f.max === null ? 10 : Math.min(10, f.max);
    const lab = document.createElement("label");
    lab.title = k;
    lab.append(`${f.label} (${f.unit})`);
    const inp = document.createElement("input");
    Object.assign(inp, { type: "number", min: "0", max: String(top), step: "any", id: "noise-" + k, value: "0" });
    inp.addEventListener("change", () => {
      const v = Number(inp.value);
      if (!(v >= 0 && v <= top)) { showError(`${k}: expected a number from 0 to ${top}`); return; }
      send({ type: "noise", levels: { [k]: v } });
    });
    lab.append(inp);
    box.append(lab);
  }
}

function showRobot() {
  const panel = $("robot-panel"), m = V.robot;
  $("robot-switches").hidden = V.selected === null;
  if (V.selected === null || !m || m.id !== V.selected) {
    $("robot-title").textContent = V.selected === null ? "(click one)" : String(V.selected);
    panel.textContent = "";
    return;
  }
  $("robot-title").textContent = String(m.id) + (m.group_leader ? " (group leader)" : "");
  for (const [b, on] of Object.entries(m.switches)) { const box = $("rsw-" + b); if (box) box.checked = on; }
  const L = [];
  L.push(`pose   x ${m.pose[0].toFixed(3)} m  y ${m.pose[1].toFixed(3)} m`);
  L.push(`       heading ${m.pose[2].toFixed(1)} deg`);
  L.push(`speed  v ${m.v.toFixed(3)} m/s  omega ${m.omega.toFixed(1)} deg/s`);
  L.push(`wheels left ${m.wheels[0].toFixed(3)}  right ${m.wheels[1].toFixed(3)} m/s`);
  L.push("forces (robot frame, N):");
  for (const name of FORCES) {
    const v = m.forces[name];
    if (v) L.push(`  ${name.padEnd(9)} ${v[0].toFixed(2).padStart(7)} ${v[1].toFixed(2).padStart(7)}  |${Math.hypot(v[0], v[1]).toFixed(2)}|`);
  }
  if (m.leaders.length) {
    L.push("leaders:");
    for (const l of m.leaders) L.push(`  ${l.id}: ${l.visible ? "visible" : l.in_range ? "OCCLUDED" : "out of range"}`);
  }
  if (m.followers.length) L.push("followed by: " + m.followers.join(", "));
  L.push("switches: " + Object.entries(m.switches).map(([k, v]) => `${k} ${v ? "on" : "off"}`).join(", "));
  panel.textContent = L.join("\n");
}

function showError(text) {
  V.errors.push(text);
  const div = document.createElement("div");
  div.textContent = text;
  $("errors").append(div);
  setTimeout(() => div.remove(), 6000);
}

function applyTheme() {
  if (!V.config) return;
  V.theme = V.config[V.themeName];
  document.body.dataset.theme = V.themeName;
  document.documentElement.style.setProperty("--bg", V.theme.background);
  const legend = [["formation", "formation_force"], ["goal", "goal_force"], ["avoid", "avoid_force"],
    ["escape", "escape_force"], ["total", "total_force"], ["desired point", "desired_point"],
    ["predicted point", "predicted_point"], ["occluded", "occluded"]];
  for (const id of ["legend", "help-legend"]) {
    const box = $(id);
    box.replaceChildren();
    for (const [label, key] of legend) {
      const sw = document.createElement("span");
      sw.className = "swatch"; sw.style.background = V.theme[key];
      box.append(sw, label);
    }
  }
  dirty = true;
  if (chart) chart.dirty = true;
}

// ------------------------------------------------------------------ controls
function setSpeedFromSlider() {
  const v = Math.pow(10, Number($("speed").value));
  $("speed-max").checked = false;
  send({ type: "speed", steps_per_second: Math.round(v * 100) / 100 });
}
function toggleAll(name) { const box = $("sw-" + name); send({ type: "switch", name, on: !(box.checked && !box.indeterminate) }); }
function toggleSelected(name) {
  if (V.selected === null || !V.robot) return;
  send({ type: "switch", name, on: !V.robot.switches[name], robots: [V.selected] });
}
function select(id) {
  V.selected = id; V.robot = null; showRobot(); dirty = true;
  send({ type: "select", robot: id });
}

$("start").onclick = () => send({ type: "start" });
$("pause").onclick = () => send({ type: "pause" });
$("step").onclick = () => send({ type: "step", n: 1 });
$("reset").onclick = () => send({ type: "reset" });
$("speed").oninput = setSpeedFromSlider;
$("speed-max").onchange = () => ($("speed-max").checked ? send({ type: "speed", steps_per_second: null }) : setSpeedFromSlider());
$("zoom-in").onclick = () => zoom(V.config ? V.config.zoom_step : 1.25);
$("zoom-out").onclick = () => zoom(1 / (V.config ? V.config.zoom_step : 1.25));
$("fit").onclick = fit;
$("example").onchange = () => { if ($("example").value !== "@editor") send({ type: "load", name: $("example").value }); };
$("theme").onclick = () => { V.themeName = V.themeName === "colour" ? "mono" : "colour"; applyTheme(); };
$("help-btn").onclick = () => { $("help").hidden = !$("help").hidden; };
$("help-close").onclick = () => { $("help").hidden = true; };
// switch boxes: id "sw-NAME" (all robots) and "rsw-NAME" (the selected robot); the names
// are the scenario's switch names, which the server checks
for (const box of document.querySelectorAll('input[id^="sw-"]')) {
  const name = box.id.slice(3);
  box.onchange = (ev) => send({ type: "switch", name, on: ev.target.checked });
}
for (const box of document.querySelectorAll('input[id^="rsw-"]')) {
  const name = box.id.slice(4);
  box.onchange = (ev) => {
    if (V.selected !== null) send({ type: "switch", name, on: ev.target.checked, robots: [V.selected] });
  };
}
$("show-paths").onchange = (ev) => { V.showPaths = ev.target.checked; dirty = true; };
$("debug").onchange = (ev) => { V.debug = ev.target.checked; send({ type: "debug", on: V.debug }); dirty = true; };
$("show-ids").onchange = (ev) => { V.showIds = ev.target.checked; dirty = true; };

let drag = null;
canvas.addEventListener("mousedown", (ev) => {
  if (V.editing && window.editor && window.editor.mouseDown(ev)) return;
  drag = { x: ev.clientX, y: ev.clientY, moved: 0 }; canvas.classList.add("dragging"); });
window.addEventListener("mousemove", (ev) => {
  if (V.editing && window.editor && window.editor.mouseMove(ev)) return;
  if (!drag) return;
  const dx = ev.clientX - drag.x, dy = ev.clientY - drag.y;
  drag.moved += Math.abs(dx) + Math.abs(dy); drag.x = ev.clientX; drag.y = ev.clientY;
  pan(dx, dy);
});
window.addEventListener("mouseup", (ev) => {
  if (V.editing && window.editor && window.editor.mouseUp(ev)) return;
  if (!drag) return;
  const click = drag.moved < 4; drag = null; canvas.classList.remove("dragging");
  if (click && ev.target === canvas && !V.editing) pick(ev);
});
canvas.addEventListener("wheel", (ev) => {
  ev.preventDefault();
  const r = canvas.getBoundingClientRect(), step = V.config ? V.config.zoom_step : 1.25;
  zoom(ev.deltaY < 0 ? step : 1 / step, ev.clientX - r.left, ev.clientY - r.top);
}, { passive: false });

function pick(ev) {
  const f = V.frame, s = V.scene;
  if (!f || !s) return;
  const r = canvas.getBoundingClientRect();
  const [wx, wy] = toWorld(ev.clientX - r.left, ev.clientY - r.top);
  let best = -1, bd = Infinity;
  for (let i = 0; i < f.n; i++) {
    const d = Math.hypot(f.pose[3 * i] - wx, f.pose[3 * i + 1] - wy);
    if (d < bd) { bd = d; best = i; }
  }
  const tol = Math.max(s.radii[best] * 1.5, 6 / V.view.scale);
  select(best >= 0 && bd <= tol ? s.ids[best] : null);
}

window.addEventListener("keydown", (ev) => {
  if (ev.target instanceof HTMLInputElement || ev.target instanceof HTMLSelectElement) return;
  if (ev.ctrlKey || ev.metaKey || ev.altKey) return;
  if (V.editing && window.editor && window.editor.key(ev)) { ev.preventDefault(); return; }
  const key = ev.key, pstep = V.config ? V.config.pan_step : 80;
  const actions = {
    " ": () => { send({ type: V.running ? "pause" : "start" }); V.running = !V.running; },
    s: () => send({ type: "step", n: 1 }), S: () => send({ type: "step", n: 10 }),
    r: () => send({ type: "reset" }),
    "+": () => $("zoom-in").click(), "=": () => $("zoom-in").click(), "-": () => $("zoom-out").click(),
    f: fit, 0: fit,
    ArrowLeft: () => pan(pstep, 0), ArrowRight: () => pan(-pstep, 0),
    ArrowUp: () => pan(0, pstep), ArrowDown: () => pan(0, -pstep),
    "[": () => { $("speed").value = Number($("speed").value) - 0.1; setSpeedFromSlider(); },
    "]": () => { $("speed").value = Number($("speed").value) + 0.1; setSpeedFromSlider(); },
    m: () => { $("speed-max").checked = !$("speed-max").checked; $("speed-max").onchange(); },
    g: () => toggleAll("goal"), o: () => toggleAll("follow"), a: () => toggleAll("avoid"),
    G: () => toggleSelected("goal"), O: () => toggleSelected("follow"), A: () => toggleSelected("avoid"),
    n: () => toggleAll("prediction"), c: () => toggleAll("communication"),
    p: () => $("show-paths").click(), d: () => $("debug").click(), i: () => $("show-ids").click(),
    e: () => $("edit-btn").click(),
    t: () => $("theme").click(), h: () => $("help-btn").click(), "?": () => $("help-btn").click(),
    Escape: () => { $("help").hidden = true; if (V.selected !== null) select(null); },
  };
  const act = actions[key];
  if (act) { ev.preventDefault(); act(); }
});

window.addEventListener("resize", resize);
resize();
connect();
requestAnimationFrame(loop);
