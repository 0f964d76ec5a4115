// robosquad viewer: the scenario editor (edit mode). Hand-written, no build step.
// The server holds the draft and checks every change with the scenario loader
// (robosquad/viewer/editor.py); this page sends operations on field paths and draws
// what the server sends back. It shares app.js's globals (V, canvas, ctx, send, $).
"use strict";

const E = {
  info: null, draft: null, tool: "select", selected: null, // {kind: "robot"|"obstacle", index}
  drag: null, polygon: [], waypoints: {}, files: [], saved: null, lastError: null,
};
window.editor = E;

E.onJson = (m) => {
  if (m.type === "editor") {
    E.info = m;
    buildEditorPanel();
    if (m.start && !V.editing) setEditing(true);
  } else if (m.type === "draft") {
    E.draft = m;
    if (E.selected && !selectedExists()) E.selected = null;
    showDraft();
    dirty = true;
  } else if (m.type === "saved") {
    E.saved = m;
    $("ed-saved").textContent = `saved ${m.path} (${m.bytes} bytes)`;
    $("ed-saved").dataset.path = m.path;
  } else if (m.type === "files") {
    E.files = m.files;
    fillOpenMenu();
  }
};

function selectedExists() {
  const d = E.draft.doc;
  if (E.selected.kind === "robot") return (d.robots || []).length > E.selected.index;
  return ((d.world || {}).obstacles || []).length > E.selected.index;
}

function edit(ops) { send({ type: "edit", ops }); }

function setEditing(on) {
  V.editing = on;
  document.body.classList.toggle("editing", on);
  $("edit-btn").textContent = on ? "Live view" : "Edit";
  $("editor-panel").hidden = !on;
  for (const sec of document.querySelectorAll("#side > section")) sec.hidden = on;
  if (on) { send({ type: "pause" }); send({ type: "edit_files" }); }
  E.polygon = []; E.drag = null;
  dirty = true;
}

// ------------------------------------------------------------------ the panel
function buildEditorPanel() {
  const fill = (id, names) => { const s = $(id); s.replaceChildren(...names.map((n) => new Option(n, n))); };
  fill("ed-formation", E.info.formations); fill("ed-follow", E.info.follows);
  fill("ed-path-mode", E.info.path_modes);
  $("ed-path-mode").value = "position-speed";
  $("ed-workspace").textContent = E.info.workspace;
  fillOpenMenu();
  buildForm();
}

function fillOpenMenu() {
  const s = $("ed-open");
  const opts = [new Option("the running simulation", "current:"), new Option("empty", "empty:"),
    new Option("command-line scenario", "cli:")];
  for (const n of (V.scene ? V.scene.examples : [])) opts.push(new Option("example: " + n, "example:" + n));
  for (const f of E.files) opts.push(new Option("file: " + f, "file:" + f));
  s.replaceChildren(...opts);
}

// The parameter form is generated from the scenario model's JSON schema (sent by the
// server): every scalar, enum and fixed-length number list of the sections below, by
// field path. Robots and obstacles are edited on the canvas.
const FORM_SKIP = new Set(["schema_version", "robots", "formation", "obstacles", "laws"]);
function resolveRef(s) {
  while (s && s.$ref) s = E.info.schema.$defs[s.$ref.split("/").pop()];
  return s;
}
function fieldKind(s) {
  s = resolveRef(s);
  let nullable = false;
  if (s.anyOf) {
    const opts = s.anyOf.map(resolveRef).filter((o) => o.type !== "null");
    nullable = opts.length < s.anyOf.length;
    if (opts.length !== 1) return null;
    s = { ...opts[0], default: s.default, description: s.description || opts[0].description, title: s.title };
  }
  if (s.type === "object" && s.properties) return { kind: "object", s, nullable };
  if (s.enum || s.const !== undefined) return { kind: "enum", s, nullable, values: s.enum || [s.const] };
  if (s.type === "boolean") return { kind: "bool", s, nullable };
  if (s.type === "number" || s.type === "integer") return { kind: "number", s, nullable };
  if (s.type === "string") return { kind: "text", s, nullable };
  if (s.type === "array" && s.prefixItems) return { kind: "tuple", s, nullable, n: s.prefixItems.length };
  return null;
}

function buildForm() {
  const root = $("ed-form");
  root.replaceChildren();
  const walk = (schema, path, box) => {
    for (const [name, sub] of Object.entries(schema.properties)) {
      if (FORM_SKIP.has(name)) continue;
      const p = path ? path + "." + name : name, k = fieldKind(sub);
      if (!k) continue;
      if (k.kind === "object") {
        const fs = document.createElement("fieldset"), lg = document.createElement("legend");
        lg.textContent = name; fs.append(lg); box.append(fs); walk(k.s, p, fs); continue;
      }
      const row = document.createElement("label"); row.className = "field";
      row.title = (sub.description || k.s.description || "") + (k.s.default !== undefined ? ` (default ${JSON.stringify(k.s.default)})` : "");
      row.append(name);
      let inp;
      if (k.kind === "bool") { inp = document.createElement("input"); inp.type = "checkbox"; }
      else if (k.kind === "enum") {
        inp = document.createElement("select");
        if (k.nullable) inp.add(new Option("(default)", ""));
        for (const v of k.values) inp.add(new Option(String(v), String(v)));
      } else {
        inp = document.createElement("input"); inp.type = "text";
        if (k.kind !== "text") inp.inputMode = "decimal";
        if (k.s.default !== undefined && k.s.default !== null) inp.placeholder = String(k.s.default);
      }
      inp.id = "f-" + p; inp.dataset.path = p; inp.dataset.kind = k.kind;
      inp.addEventListener("change", () => sendField(inp));
      const msg = document.createElement("span"); msg.className = "field-msg"; msg.id = "m-" + p;
      row.append(inp); box.append(row, msg);
    }
  };
  walk(E.info.schema, "", root);
  if (E.draft) showDraft();
}

function sendField(inp) {
  const p = inp.dataset.path, kind = inp.dataset.kind;
  if (kind === "bool") return edit([{ op: "set", path: p, value: inp.checked }]);
  const raw = inp.value.trim();
  if (raw === "") return edit([{ op: "delete", path: p }]); // back to the default
  let value = raw;
  // what the user typed goes to the server as typed when it is not a number, so that
  // the loader's own message says what was expected
  if (kind === "number" && raw !== "" && !isNaN(Number(raw))) value = Number(raw);
  if (kind === "tuple") value = raw.split(/[\s,]+/).filter((x) => x).map((x) => (isNaN(Number(x)) ? x : Number(x)));
  if (kind === "enum" && /^-?\d+(\.\d+)?$/.test(raw)) value = Number(raw);
  edit([{ op: "set", path: p, value }]);
}

function valueAt(doc, path) {
  let v = doc;
  for (const part of path.split(".")) { if (v === null || typeof v !== "object") return undefined; v = v[part]; }
  return v;
}

function showDraft() {
  const d = E.draft;
  if (!d) return;
  for (const inp of document.querySelectorAll("#ed-form [data-path]")) {
    if (document.activeElement === inp) continue;
    const v = valueAt(d.doc, inp.dataset.path);
    if (inp.dataset.kind === "bool") {
      const def = fieldDefault(inp.dataset.path);
      inp.checked = v === undefined ? def === true : v === true;
    } else inp.value = v === undefined || v === null ? "" : Array.isArray(v) ? v.join(", ") : String(v);
  }
  for (const m of document.querySelectorAll(".field-msg")) m.textContent = "";
  const general = [];
  for (const p of d.problems) {
    // next to the field whose path is the longest prefix of the problem's path
    let path = p.path, box = null;
    while (path) {
      box = document.getElementById("m-" + path);
      if (box) break;
      const up = path.replace(/(\.[^.[\]]+|\[\d+\])$/, "");
      if (up === path) break;
      path = up;
    }
    if (box) box.textContent = (box.textContent ? box.textContent + "; " : "") + p.message;
    else general.push(p.path ? `${p.path}: ${p.message}` : p.message);
  }
  const list = $("ed-problems");
  list.replaceChildren(...general.map((t) => { const li = document.createElement("li"); li.textContent = t; return li; }));
  $("ed-valid").textContent = d.valid ? "valid scenario" : `${d.problems.length} problem(s)`;
  $("ed-valid").className = d.valid ? "ok" : "bad";
  $("ed-run").disabled = !d.valid; $("ed-save").disabled = !d.valid;
  const robots = d.doc.robots || [];
  $("ed-summary").textContent = `${robots.length} robots, ${((d.doc.world || {}).obstacles || []).length} obstacles, revision ${d.revision}`;
  showSelection();
}

function fieldDefault(path) {
  let s = E.info.schema;
  for (const part of path.split(".")) {
    const k = fieldKind(s.properties ? s.properties[part] : {});
    if (!k) return undefined;
    if (k.kind === "object") s = k.s; else return k.s.default;
  }
  return undefined;
}

function showSelection() {
  const box = $("ed-selection"), sel = E.selected;
  if (!sel || !E.draft) { box.textContent = "nothing selected"; $("ed-delete").disabled = true; return; }
  $("ed-delete").disabled = false;
  if (sel.kind === "robot") {
    const r = E.draft.doc.robots[sel.index];
    const lead = (r.follow || []).map((f) => `${f.robot} (${f.distance.toFixed ? f.distance.toFixed(2) : f.distance} m, ${Number(f.angle).toFixed(0)} deg)`);
    box.textContent = `robot ${r.id}  pose ${r.pose.map((v) => Number(v).toFixed(2)).join(", ")}\n` +
      (lead.length ? "follows " + lead.join(", ") : "group leader" + (r.path ? `, path ${r.path.mode}` : ", no path"));
  } else box.textContent = `obstacle ${sel.index}`;
}

// ------------------------------------------------------------------ geometry helpers
function robotsOf() { return E.draft ? E.draft.doc.robots || [] : []; }
function radiusOf() {
  const d = E.draft ? E.draft.doc : {};
  return ((d.robot && d.robot.diameter) || fieldDefault("robot.diameter") || 0.3) / 2;
}
function robotAt(wx, wy) {
  const rs = robotsOf(), rr = Math.max(radiusOf() * 1.3, 6 / V.view.scale);
  let best = -1, bd = Infinity;
  rs.forEach((r, i) => { const d = Math.hypot(r.pose[0] - wx, r.pose[1] - wy); if (d < bd) { bd = d; best = i; } });
  return bd <= rr ? best : -1;
}
function handleOf(r) {
  const h = (r.pose[2] * Math.PI) / 180, L = radiusOf() * 2.2;
  return [r.pose[0] + L * Math.cos(h), r.pose[1] + L * Math.sin(h)];
}
function inside(poly, x, y) {
  let c = false;
  for (let i = 0, j = poly.length - 1; i < poly.length; j = i++) {
    const [xi, yi] = poly[i], [xj, yj] = poly[j];
    if ((yi > y) !== (yj > y) && x < ((xj - xi) * (y - yi)) / (yj - yi) + xi) c = !c;
  }
  return c;
}
function obstacleAt(wx, wy) {
  const polys = E.draft ? E.draft.geometry.obstacles : [];
  for (let k = polys.length - 1; k >= 0; k--) if (polys[k] && inside(polys[k], wx, wy)) return k;
  return -1;
}
function eventWorld(ev) { const r = canvas.getBoundingClientRect(); return toWorld(ev.clientX - r.left, ev.clientY - r.top); }
const r6 = (v) => Math.round(v * 1e6) / 1e6;

function waypointsOf(i) {
  if (E.waypoints[i]) return E.waypoints[i];
  const r = robotsOf()[i];
  if (!r || !r.path) return [];
  if (r.path.mode !== "speed-time") return r.path.segments.map((s) => s.to);
  const pts = E.draft.geometry.paths[String(i)] || [];
  const out = [];
  for (const p of pts.slice(1)) { const q = out[out.length - 1]; if (!q || Math.hypot(q[0] - p[0], q[1] - p[1]) > 1e-6) out.push(p); }
  return out;
}
function pathTarget() {
  // the selected group leader, else the first one
  const rs = robotsOf();
  if (E.selected && E.selected.kind === "robot" && !(rs[E.selected.index].follow || []).length) return E.selected.index;
  return rs.findIndex((r) => !(r.follow || []).length);
}
function sendPath(i, points) {
  E.waypoints[i] = points;
  send({ type: "edit_path", robot: i, mode: $("ed-path-mode").value, speed: Number($("ed-path-speed").value) || 0.3, points });
}

// ------------------------------------------------------------------ mouse
E.mouseDown = (ev) => {
  if (!E.draft) return false;
  const [wx, wy] = eventWorld(ev), rs = robotsOf(), tool = E.tool;
  if (tool === "select") {
    for (let i = rs.length - 1; i >= 0; i--) {
      const [hx, hy] = handleOf(rs[i]);
      if (Math.hypot(hx - wx, hy - wy) < Math.max(radiusOf() * 0.6, 6 / V.view.scale)) {
        E.selected = { kind: "robot", index: i }; E.drag = { kind: "turn", index: i, x: wx, y: wy }; showSelection(); return true;
      }
    }
    const i = robotAt(wx, wy);
    if (i >= 0) { E.selected = { kind: "robot", index: i }; E.drag = { kind: "move", index: i, x0: wx, y0: wy, x: wx, y: wy }; showSelection(); dirty = true; return true; }
    const k = obstacleAt(wx, wy);
    if (k >= 0) { E.selected = { kind: "obstacle", index: k }; E.drag = { kind: "obstacle", index: k, x0: wx, y0: wy, x: wx, y: wy }; showSelection(); dirty = true; return true; }
    E.selected = null; showSelection(); dirty = true;
    return false; // empty space: pan
  }
  if (tool === "link") { const i = robotAt(wx, wy); if (i >= 0) { E.drag = { kind: "link", index: i, x: wx, y: wy }; return true; } return false; }
  if (tool === "ngon") { E.drag = { kind: "ngon", x0: wx, y0: wy, x: wx, y: wy }; return true; }
  if (tool === "robot" || tool === "path" || tool === "polygon") { E.drag = { kind: "click" }; return true; }
  return false;
};

E.mouseMove = (ev) => {
  if (!E.drag) return false;
  const [wx, wy] = eventWorld(ev);
  E.drag.x = wx; E.drag.y = wy; dirty = true;
  return true;
};

E.mouseUp = (ev) => {
  const g = E.drag;
  if (!g) return false;
  E.drag = null; dirty = true;
  const [wx, wy] = eventWorld(ev), rs = robotsOf();
  if (g.kind === "move") {
    const r = rs[g.index], dx = wx - g.x0, dy = wy - g.y0;
    if (Math.hypot(dx, dy) > 1e-9) edit([{ op: "set", path: `robots[${g.index}].pose`, value: [r6(r.pose[0] + dx), r6(r.pose[1] + dy), r.pose[2]] }]);
  } else if (g.kind === "turn") {
    const r = rs[g.index], h = (Math.atan2(wy - r.pose[1], wx - r.pose[0]) * 180) / Math.PI;
    edit([{ op: "set", path: `robots[${g.index}].pose`, value: [r.pose[0], r.pose[1], r6(h)] }]);
  } else if (g.kind === "obstacle") {
    const dx = r6(wx - g.x0), dy = r6(wy - g.y0), ob = E.draft.doc.world.obstacles[g.index];
    if (Math.hypot(dx, dy) < 1e-9) return true;
    const moved = ob.ngon ? { ngon: { ...ob.ngon, center: [r6(ob.ngon.center[0] + dx), r6(ob.ngon.center[1] + dy)] } }
      : { polygon: ob.polygon.map(([x, y]) => [r6(x + dx), r6(y + dy)]) };
    edit([{ op: "set", path: `world.obstacles[${g.index}]`, value: moved }]);
  } else if (g.kind === "link") {
    const j = robotAt(wx, wy);
    if (j < 0 || j === g.index) return true;
    const a = rs[g.index], b = rs[j], hb = (b.pose[2] * Math.PI) / 180;
    const dx = a.pose[0] - b.pose[0], dy = a.pose[1] - b.pose[1];
    // the follower's place as it stands now, in the leader's frame (thesis eqs. 3.7-3.8)
    const dist = r6(Math.hypot(dx, dy)), ang = r6((Math.atan2(dy, dx) - hb) * 180 / Math.PI);
    const ops = [{ op: "insert", path: `robots[${g.index}].follow`, value: { robot: b.id, distance: dist, angle: ((ang + 540) % 360) - 180 } }];
    if (a.path) ops.push({ op: "delete", path: `robots[${g.index}].path` }); // a follower takes no path
    edit(ops);
  } else if (g.kind === "ngon") {
    const rad = Math.hypot(wx - g.x0, wy - g.y0);
    if (rad < 0.05) return true;
    const sides = Math.max(3, Math.min(64, Math.round(Number($("ed-sides").value) || 6)));
    edit([{ op: "insert", path: "world.obstacles", value: { ngon: { center: [r6(g.x0), r6(g.y0)], radius: r6(rad), sides, rotation: r6((Math.atan2(wy - g.y0, wx - g.x0) * 180) / Math.PI) } } }]);
  } else if (g.kind === "click") {
    if (E.tool === "robot") {
      const id = rs.reduce((m, r) => Math.max(m, Number.isInteger(r.id) ? r.id : -1), -1) + 1;
      edit([{ op: "insert", path: "robots", value: { id, pose: [r6(wx), r6(wy), 0] } }]);
    } else if (E.tool === "path") {
      const i = pathTarget();
      if (i < 0) { showError("path: no group leader (a robot without follow links) to give a path"); return true; }
      sendPath(i, [...waypointsOf(i), [r6(wx), r6(wy)]]);
    } else if (E.tool === "polygon") {
      const p = E.polygon;
      if (p.length >= 3 && Math.hypot(p[0][0] - wx, p[0][1] - wy) < 8 / V.view.scale) closePolygon();
      else p.push([r6(wx), r6(wy)]);
    }
  }
  return true;
};

function closePolygon() {
  if (E.polygon.length >= 3) edit([{ op: "insert", path: "world.obstacles", value: { polygon: E.polygon } }]);
  E.polygon = []; dirty = true;
}

function deleteSelected() {
  const sel = E.selected;
  if (!sel) return;
  if (sel.kind === "obstacle") edit([{ op: "delete", path: `world.obstacles[${sel.index}]` }]);
  else {
    const rs = robotsOf(), id = rs[sel.index].id, ops = [];
    // links to the robot go first (their indices do not move), then the robot
    rs.forEach((r, i) => (r.follow || []).map((f, j) => [f, j]).reverse()
      .forEach(([f, j]) => { if (f.robot === id) ops.push({ op: "delete", path: `robots[${i}].follow[${j}]` }); }));
    ops.push({ op: "delete", path: `robots[${sel.index}]` });
    edit(ops);
    E.waypoints = {};
  }
  E.selected = null;
}

E.key = (ev) => {
  if (ev.key === "Delete" || ev.key === "Backspace") { deleteSelected(); return true; }
  if (ev.key === "Enter" && E.tool === "polygon") { closePolygon(); return true; }
  if (ev.key === "Escape" && (E.polygon.length || E.drag)) { E.polygon = []; E.drag = null; dirty = true; return true; }
  return false;
};

// ------------------------------------------------------------------ drawing
function editorDraw() {
  const th = V.theme, dpr = window.devicePixelRatio || 1;
  const W = canvas.width / dpr, H = canvas.height / dpr;
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.fillStyle = th.background; ctx.fillRect(0, 0, W, H);
  const k = V.view.scale, ox = W / 2 - V.view.cx * k, oy = H / 2 + V.view.cy * k;
  const X = (x) => ox + x * k, Y = (y) => oy - y * k;
  drawGrid(W, H, k, X, Y, th);
  if (!E.draft) return;
  const d = E.draft.doc, geo = E.draft.geometry, rs = robotsOf(), R = radiusOf();
  const b = (d.world || {}).bounds;
  if (Array.isArray(b) && b.length === 4) { ctx.strokeStyle = th.obstacle; ctx.lineWidth = 1; ctx.strokeRect(X(b[0]), Y(b[3]), (b[2] - b[0]) * k, (b[3] - b[1]) * k); }
  let drag = E.drag && E.drag.kind === "obstacle" ? E.drag : null;
  geo.obstacles.forEach((p, i) => {
    if (!p) return;
    const dx = drag && drag.index === i ? drag.x - drag.x0 : 0, dy = drag && drag.index === i ? drag.y - drag.y0 : 0;
    ctx.fillStyle = th.obstacle; ctx.beginPath();
    p.forEach(([x, y], j) => (j ? ctx.lineTo(X(x + dx), Y(y + dy)) : ctx.moveTo(X(x + dx), Y(y + dy))));
    ctx.closePath(); ctx.fill();
    if (E.selected && E.selected.kind === "obstacle" && E.selected.index === i) { ctx.strokeStyle = th.selected; ctx.lineWidth = 2; ctx.stroke(); }
  });
  // leader paths and their waypoints
  ctx.strokeStyle = th.goal_force; ctx.lineWidth = 1.5; ctx.setLineDash([6, 4]);
  for (const pts of Object.values(geo.paths)) {
    ctx.beginPath(); pts.forEach(([x, y], j) => (j ? ctx.lineTo(X(x), Y(y)) : ctx.moveTo(X(x), Y(y)))); ctx.stroke();
  }
  ctx.setLineDash([]); ctx.fillStyle = th.goal_force;
  rs.forEach((r, i) => { if (r.path) for (const [x, y] of waypointsOf(i)) { ctx.fillRect(X(x) - 3, Y(y) - 3, 6, 6); } });
  const pose = (i) => {
    const r = rs[i], g = E.drag;
    if (g && g.kind === "move" && g.index === i) return [r.pose[0] + g.x - g.x0, r.pose[1] + g.y - g.y0, r.pose[2]];
    if (g && g.kind === "turn" && g.index === i) return [r.pose[0], r.pose[1], Math.atan2(g.y - r.pose[1], g.x - r.pose[0]) * 180 / Math.PI];
    return r.pose;
  };
  const byId = new Map(rs.map((r, i) => [r.id, i]));
  // follow links: arrows from follower to leader
  ctx.strokeStyle = th.edge; ctx.lineWidth = 1.5; ctx.beginPath();
  rs.forEach((r, i) => (r.follow || []).forEach((f) => {
    const j = byId.get(f.robot);
    if (j === undefined) return;
    const [ax, ay] = pose(i), [bx, by] = pose(j);
    arrow(X(ax), Y(ay), X(bx), Y(by), R * k);
  }));
  ctx.stroke();
  if (E.drag && E.drag.kind === "link") {
    const [ax, ay] = pose(E.drag.index);
    ctx.strokeStyle = th.selected; ctx.beginPath(); arrow(X(ax), Y(ay), X(E.drag.x), Y(E.drag.y), 0); ctx.stroke();
  }
  rs.forEach((r, i) => {
    if (!Array.isArray(r.pose) || r.pose.length !== 3) return;
    const [x, y, h] = pose(i), rr = Math.max(R * k, 3), lead = !(r.follow || []).length;
    ctx.fillStyle = lead ? th.leader : th.robot; ctx.beginPath(); ctx.arc(X(x), Y(y), rr, 0, 2 * Math.PI); ctx.fill();
    const a = (h * Math.PI) / 180, hx = x + 2.2 * R * Math.cos(a), hy = y + 2.2 * R * Math.sin(a);
    ctx.strokeStyle = th.text; ctx.lineWidth = 1.5; ctx.beginPath(); ctx.moveTo(X(x), Y(y)); ctx.lineTo(X(hx), Y(hy)); ctx.stroke();
    ctx.beginPath(); ctx.arc(X(hx), Y(hy), 3, 0, 2 * Math.PI); ctx.stroke();
    if (E.selected && E.selected.kind === "robot" && E.selected.index === i) {
      ctx.strokeStyle = th.selected; ctx.lineWidth = 2; ctx.beginPath(); ctx.arc(X(x), Y(y), rr + 3, 0, 2 * Math.PI); ctx.stroke();
    }
    ctx.fillStyle = th.text; ctx.font = "11px sans-serif"; ctx.fillText(String(r.id), X(x) + rr, Y(y) - rr);
  });
  // shapes being drawn
  ctx.strokeStyle = th.selected; ctx.lineWidth = 1.5;
  if (E.polygon.length) {
    ctx.beginPath(); E.polygon.forEach(([x, y], j) => (j ? ctx.lineTo(X(x), Y(y)) : ctx.moveTo(X(x), Y(y)))); ctx.stroke();
    for (const [x, y] of E.polygon) ctx.strokeRect(X(x) - 3, Y(y) - 3, 6, 6);
  }
  if (E.drag && E.drag.kind === "ngon") {
    ctx.beginPath(); ctx.arc(X(E.drag.x0), Y(E.drag.y0), Math.hypot(E.drag.x - E.drag.x0, E.drag.y - E.drag.y0) * k, 0, 2 * Math.PI); ctx.stroke();
  }
}

function arrow(ax, ay, bx, by, rb) {
  const ang = Math.atan2(by - ay, bx - ax), hx = bx - Math.cos(ang) * rb, hy = by - Math.sin(ang) * rb;
  ctx.moveTo(ax, ay); ctx.lineTo(hx, hy);
  ctx.moveTo(hx, hy); ctx.lineTo(hx - 9 * Math.cos(ang - 0.4), hy - 9 * Math.sin(ang - 0.4));
  ctx.moveTo(hx, hy); ctx.lineTo(hx - 9 * Math.cos(ang + 0.4), hy - 9 * Math.sin(ang + 0.4));
}

// ------------------------------------------------------------------ controls
$("edit-btn").onclick = () => setEditing(!V.editing);
for (const box of document.querySelectorAll('input[name="ed-tool"]')) {
  box.onchange = () => { E.tool = box.value; E.polygon = []; dirty = true; };
}
$("ed-open-btn").onclick = () => {
  const v = $("ed-open").value, i = v.indexOf(":");
  E.waypoints = {}; E.selected = null;
  send({ type: "edit_open", source: v.slice(0, i), name: v.slice(i + 1) });
};
$("ed-template").onclick = () => {
  const count = Number($("ed-count").value);
  send({ type: "edit_template", formation: $("ed-formation").value, follow: $("ed-follow").value,
    spacing: Number($("ed-spacing").value) || 1, count: count >= 1 ? Math.round(count) : null });
  E.waypoints = {};
};
const resendPath = () => { const i = pathTarget(); if (i >= 0 && waypointsOf(i).length) sendPath(i, waypointsOf(i)); };
$("ed-path-mode").onchange = resendPath;
$("ed-path-speed").onchange = resendPath;
$("ed-path-clear").onclick = () => { const i = pathTarget(); if (i >= 0) sendPath(i, []); };
$("ed-delete").onclick = deleteSelected;
$("ed-save").onclick = () => send({ type: "edit_save", path: $("ed-save-name").value, overwrite: $("ed-overwrite").checked });
$("ed-run").onclick = () => { send({ type: "edit_run" }); setEditing(false); };
