// fingerdrive page: draw the world to scale, turn pointer gestures into protocol messages (docs/protocol.md).
"use strict";

const token = new URLSearchParams(location.search).get("token") || "";
const canvas = document.getElementById("world");
const ctx = canvas.getContext("2d");
const wheelsCanvas = document.getElementById("wheels");
const wctx = wheelsCanvas.getContext("2d");
const el = (id) => document.getElementById(id);

const STATUS = ["idle", "following", "avoiding", "blocked", "goal reached"];
const TAP_PX = 12, TAP_MS = 350, PREVIEW_MS = 120, TRACE_POINTS = 1500, PLOT_S = 10;
const MAX_SAMPLES = 15000;     // per stroke, as the server accepts (protocol.MAX_SAMPLES)

let ws = null, role = null, world = null, state = null, retry = 500;
const selected = new Set();
const traces = new Map();      // robot id -> [[x, y], ...]
const planned = new Map();     // robot id -> {path_m, waypoints_m, speed_m_s}
const modified = new Map();    // robot id -> path_m
const wheelHistory = new Map(); // robot id -> [[t, vr, vl], ...]
const strokes = new Map();     // pointerId -> {id, samples, sent, start, onRobot, preview, lastPreview, type}
let nextStrokeId = 1;
let tool = null;               // null | "add-static" | "add-moving" | "remove"

// ---- geometry: the workspace drawn to scale and centred; turned a quarter (x up) when the screen's
// orientation is the opposite of the workspace's, so a wide world fills a phone held upright ----
const SURFACE_PX_PER_M = 100;  // strokes go to the server on this virtual surface, the workspace unturned
function frame() {
  const W = canvas.clientWidth, H = canvas.clientHeight, w = world.workspace;
  const rot = (H > W) !== (w.height_m > w.width_m);
  const [ew, eh] = rot ? [w.height_m, w.width_m] : [w.width_m, w.height_m];
  const s = Math.min(W / ew, H / eh);
  return { W, H, s, rot, ox: (W - ew * s) / 2, oy: (H - eh * s) / 2, w };
}
function toPx(f, x, y) {
  const w = f.w;
  if (f.rot) return [f.ox + (w.y_m + w.height_m - y) * f.s, f.oy + (w.x_m + w.width_m - x) * f.s];
  return [f.ox + (x - w.x_m) * f.s, f.H - f.oy - (y - w.y_m) * f.s];
}
function toM(f, u, v) {
  const w = f.w;
  if (f.rot) return [w.x_m + w.width_m - (v - f.oy) / f.s, w.y_m + w.height_m - (u - f.ox) / f.s];
  return [w.x_m + (u - f.ox) / f.s, w.y_m + (f.H - f.oy - v) / f.s];
}
// Canvas samples to the virtual surface: the workspace at SURFACE_PX_PER_M, y down, to 0.1 px (1 mm)
// and 1 ms, which is all a finger or a pen resolves.
const round = (x, k) => Math.round(x * k) / k;
function toSurface(f, samples) {
  const w = f.w;
  return samples.map(([u, v, t]) => {
    const [x, y] = toM(f, u, v);
    return [round((x - w.x_m) * SURFACE_PX_PER_M, 10), round((w.y_m + w.height_m - y) * SURFACE_PX_PER_M, 10), round(t, 1000)];
  });
}
// A stroke goes to the server in pieces: each message carries only the samples not yet sent, from
// `offset` on (at most PIECE_SAMPLES, about 90 KiB), so a minute of drawing at 240 Hz previews and
// drives in messages of a few KiB; a piece the server refused makes it ask for the stroke again.
const PIECE_SAMPLES = 4000;
function sendStroke(s, robots, preview) {
  const [sw, sh] = surfaceSize(), f = frame();
  do {
    const end = Math.min(s.samples.length, s.sent + PIECE_SAMPLES), last = end === s.samples.length;
    send({ type: "stroke", id: s.id, offset: s.sent, samples: toSurface(f, s.samples.slice(s.sent, end)), width: sw, height: sh, robots, pointer: s.type, preview: last ? preview : true });
    s.sent = end;
  } while (s.sent < s.samples.length);
}
function surfaceSize() { return [world.workspace.width_m * SURFACE_PX_PER_M, world.workspace.height_m * SURFACE_PX_PER_M]; }
function box(f, xa, ya, xb, yb) {  // the screen rectangle of a workspace rectangle
  const [u0, v0] = toPx(f, xa, ya), [u1, v1] = toPx(f, xb, yb);
  return [Math.min(u0, u1), Math.min(v0, v1), Math.abs(u1 - u0), Math.abs(v1 - v0)];
}

function robotAt(f, u, v) {
  if (!state) return null;
  const [x, y] = toM(f, u, v);
  let best = null, bestD = Infinity;
  for (const r of state.robots) {
    const info = world.robots.find((q) => q.id === r.id);
    const d = Math.hypot(r.pose[0] - x, r.pose[1] - y) - info.radius_m;
    if (d < bestD) { bestD = d; best = r.id; }
  }
  // A fingertip is about 8 mm: accept touches that far outside the body.
  return bestD <= Math.max(0.3, 24 / f.s) ? best : null;
}

// ---- connection ----
function connect() {
  const proto = location.protocol === "https:" ? "wss" : "ws";
  ws = new WebSocket(`${proto}://${location.host}/ws?token=${encodeURIComponent(token)}`);
  setConn("connecting…", "");
  ws.onopen = () => { retry = 500; send({ type: "hello", version: 1 }); };
  ws.onclose = (e) => {
    setConn(e.code === 4401 ? "refused: wrong or missing token" : e.code === 4403 ? "refused: origin" : "disconnected", "bad");
    if (e.code !== 4401 && e.code !== 4403) { setTimeout(connect, retry); retry = Math.min(retry * 2, 8000); }
  };
  ws.onmessage = (e) => receive(JSON.parse(e.data));
}
function send(msg) { if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(msg)); }
function setConn(text, cls) { const c = el("conn"); c.textContent = text; c.className = "conn " + cls; }
function say(text) { el("message").textContent = text; }

function receive(m) {
  switch (m.type) {
    case "welcome":
      role = m.role; world = m.world;
      setConn(role === "operator" ? "connected" : "connected (view only)", "ok");
      el("tolerance").value = m.tolerance_m; el("tolerance-value").textContent = `${m.tolerance_m} m`;
      document.body.classList.toggle("viewer", role !== "operator");
      break;
    case "world": world = m; break;
    case "state": onState(m); break;
    case "plan": planned.set(m.robot, m); break;
    case "preview": for (const s of strokes.values()) if (s.id === m.stroke) { s.preview = m; s.waiting = false; } break;
    case "control":
      if (m.action === "estop") { el("estop").classList.add("on"); el("release").hidden = false; planned.clear(); }
      if (m.action === "release") { el("estop").classList.remove("on"); el("release").hidden = true; }
      if (m.action === "pause") el("pause").textContent = "Resume";
      if (m.action === "resume") el("pause").textContent = "Pause";
      if (m.action === "undo" && m.robot) planned.delete(m.robot);
      break;
    case "event": if (["collision", "blocked", "goal_reached"].includes(m.kind)) say(`${m.robot}: ${m.kind.replace("_", " ")} ${m.detail || ""}`); break;
    case "error":
      say(m.message);
      // A piece of a stroke was refused: the next message of that stroke carries it from its start.
      for (const s of strokes.values()) if (s.id === m.stroke) s.sent = 0;
      break;
  }
}

function onState(m) {
  state = m;
  // The server sends the next state once this one is taken in: a page that falls behind gets fewer,
  // fresh states rather than a queue of old ones (docs/protocol.md, ack).
  send({ type: "ack", tick: m.tick });
  for (const r of m.robots) {
    if (!traces.has(r.id)) traces.set(r.id, []);
    const t = traces.get(r.id), last = t[t.length - 1];
    if (!last || Math.hypot(last[0] - r.pose[0], last[1] - r.pose[1]) > 0.02) { t.push([r.pose[0], r.pose[1]]); if (t.length > TRACE_POINTS) t.shift(); }
    if (r.path_m) modified.set(r.id, r.path_m);
    if (r.status !== 1 && r.status !== 2) modified.delete(r.id);
    if (!wheelHistory.has(r.id)) wheelHistory.set(r.id, []);
    const h = wheelHistory.get(r.id);
    h.push([m.time_s, r.wheels_m_s[0], r.wheels_m_s[1]]);
    while (h.length && h[0][0] < m.time_s - PLOT_S) h.shift();
  }
  el("rate").textContent = `${m.tick_rate_hz.toFixed(0)} Hz · ${m.deadline_misses} missed · ${m.clients} client${m.clients === 1 ? "" : "s"}`;
  el("pause").textContent = m.paused ? "Resume" : "Pause";
  el("estop").classList.toggle("on", m.estop); el("release").hidden = !m.estop;
  showSelected();
}

// ---- drawing ----
function speedColour(v, vmax) {
  const a = Math.max(0, Math.min(1, v / vmax));
  return `hsl(${Math.round(a * 120)}, 80%, 42%)`;  // red slow ... green fast
}
function polyline(f, pts, colour, width, dash) {
  if (!pts || pts.length < 2) return;
  ctx.beginPath(); ctx.strokeStyle = colour; ctx.lineWidth = width; ctx.setLineDash(dash || []);
  pts.forEach((p, i) => { const [u, v] = toPx(f, p[0], p[1]); i ? ctx.lineTo(u, v) : ctx.moveTo(u, v); });
  ctx.stroke(); ctx.setLineDash([]);
}
function speedPath(f, path, speeds, vmax, width) {
  for (let i = 1; i < path.length; i++) {
    const [u0, v0] = toPx(f, path[i - 1][0], path[i - 1][1]), [u1, v1] = toPx(f, path[i][0], path[i][1]);
    ctx.beginPath(); ctx.strokeStyle = speedColour(speeds[i] ?? 0, vmax); ctx.lineWidth = width;
    ctx.moveTo(u0, v0); ctx.lineTo(u1, v1); ctx.stroke();
  }
}
function dots(f, pts, colour, r) {
  ctx.fillStyle = colour;
  for (const p of pts || []) { const [u, v] = toPx(f, p[0], p[1]); ctx.beginPath(); ctx.arc(u, v, r, 0, 2 * Math.PI); ctx.fill(); }
}

// The world canvas fills the window below the toolbar, so nothing hides the workspace's top edge.
// On a phone the panel sits below the world instead of over it.
function layout() {
  const top = el("bar").offsetHeight;
  const bottom = window.innerWidth <= 600 ? el("panel").offsetHeight + 12 : 0;
  canvas.style.top = `${top}px`;
  canvas.style.height = `${window.innerHeight - top - bottom}px`;
}
window.addEventListener("resize", layout);

function draw() {
  layout();
  const dpr = window.devicePixelRatio || 1;
  if (canvas.width !== canvas.clientWidth * dpr || canvas.height !== canvas.clientHeight * dpr) {
    canvas.width = canvas.clientWidth * dpr; canvas.height = canvas.clientHeight * dpr;
  }
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.clearRect(0, 0, canvas.clientWidth, canvas.clientHeight);
  if (world) {
    const f = frame(), w = world.workspace, x1 = w.x_m + w.width_m, y1 = w.y_m + w.height_m;
    const ws = box(f, w.x_m, w.y_m, x1, y1);
    ctx.fillStyle = "#fff"; ctx.fillRect(...ws);
    if (world.map) {
      const m = world.map, r = m.resolution_m;
      ctx.fillStyle = "#3d3d3d";
      for (const [row, col, len] of m.runs) {
        const xa = m.origin_m[0] + col * r, ya = m.origin_m[1] + (m.rows - row - 1) * r;
        const [u, v, bw, bh] = box(f, xa, ya, xa + len * r, ya + r);
        ctx.fillRect(u, v, bw + 0.5, bh + 0.5);
      }
    }
    for (let x = Math.ceil(w.x_m); x <= x1; x++) polyline(f, [[x, w.y_m], [x, y1]], "#e3e3e3", 1);
    for (let y = Math.ceil(w.y_m); y <= y1; y++) polyline(f, [[w.x_m, y], [x1, y]], "#e3e3e3", 1);
    ctx.strokeStyle = "#666"; ctx.lineWidth = 1; ctx.strokeRect(...ws);
    // Scale bar: 1 m along x.
    polyline(f, [[w.x_m + 0.3, w.y_m + 0.3], [w.x_m + 1.3, w.y_m + 0.3]], "#333", 4);
    const [sbx, sby] = toPx(f, w.x_m + 0.3, w.y_m + (f.rot ? 0.9 : 0.45));
    ctx.fillStyle = "#333"; ctx.font = "12px system-ui"; ctx.fillText("1 m", sbx, sby);
    ctx.fillStyle = "#555";
    for (const c of world.circles) { const [u, v] = toPx(f, c.center_m[0], c.center_m[1]); ctx.beginPath(); ctx.arc(u, v, c.radius_m * f.s, 0, 2 * Math.PI); ctx.fill(); }
    for (const poly of world.polygons) { ctx.beginPath(); poly.forEach((p, i) => { const [u, v] = toPx(f, p[0], p[1]); i ? ctx.lineTo(u, v) : ctx.moveTo(u, v); }); ctx.closePath(); ctx.fill(); }
    for (const [id, t] of traces) polyline(f, t, "rgba(40, 90, 200, 0.35)", 1.5);
    for (const [id, p] of planned) { polyline(f, p.path_m, "#b8b8b8", 5); dots(f, p.waypoints_m, "#888", 3); }
    for (const [id, path] of modified) polyline(f, path, "#e07800", 2);
    if (state) {
      ctx.fillStyle = "#c0392b";
      state.moving_m.forEach((p, i) => { const [u, v] = toPx(f, p[0], p[1]); ctx.beginPath(); ctx.arc(u, v, (world.moving_radii_m[i] || 0.3) * f.s, 0, 2 * Math.PI); ctx.fill(); });
      for (const r of state.robots) drawRobot(f, r);
    }
    for (const s of strokes.values()) {
      ctx.beginPath(); ctx.strokeStyle = "rgba(0, 0, 0, 0.45)"; ctx.lineWidth = 2;
      s.samples.forEach((p, i) => (i ? ctx.lineTo(p[0], p[1]) : ctx.moveTo(p[0], p[1]))); ctx.stroke();
      if (s.preview && s.preview.path_m.length) {
        speedPath(f, s.preview.path_m, s.preview.speed_m_s, 1.6, 4);
        dots(f, s.preview.waypoints_m, "#111", 4);
      }
    }
  }
  drawWheels();
  requestAnimationFrame(draw);
}

function drawRobot(f, r) {
  const info = world.robots.find((q) => q.id === r.id);
  const [u, v] = toPx(f, r.pose[0], r.pose[1]), rad = info.radius_m * f.s;
  ctx.beginPath(); ctx.arc(u, v, rad, 0, 2 * Math.PI);
  ctx.fillStyle = ["#7f8c8d", "#2e86de", "#e67e22", "#c0392b", "#27ae60"][r.status] || "#2e86de"; ctx.fill();
  ctx.lineWidth = selected.has(r.id) ? 4 : 1.5; ctx.strokeStyle = selected.has(r.id) ? "#f1c40f" : "#1b2631"; ctx.stroke();
  const [hu, hv] = toPx(f, r.pose[0] + Math.cos(r.pose[2]) * info.radius_m * 1.4, r.pose[1] + Math.sin(r.pose[2]) * info.radius_m * 1.4);
  ctx.beginPath(); ctx.moveTo(u, v); ctx.lineTo(hu, hv);
  ctx.strokeStyle = "#111"; ctx.lineWidth = 2.5; ctx.stroke();
  ctx.fillStyle = "#111"; ctx.font = "bold 12px system-ui"; ctx.fillText(r.id, u + rad + 3, v - rad - 2);
}

function drawWheels() {
  const W = wheelsCanvas.width, H = wheelsCanvas.height;
  wctx.clearRect(0, 0, W, H);
  const id = [...selected][0];
  const h = id && wheelHistory.get(id);
  if (!h || h.length < 2) return;
  const vmax = world.robots.find((q) => q.id === id).max_wheel_speed_m_s, t1 = h[h.length - 1][0];
  const y = (v) => H / 2 - (v / vmax) * (H / 2 - 6), x = (t) => W - ((t1 - t) / PLOT_S) * W;
  wctx.strokeStyle = "#ccc"; wctx.beginPath(); wctx.moveTo(0, y(0)); wctx.lineTo(W, y(0)); wctx.moveTo(0, y(vmax)); wctx.lineTo(W, y(vmax)); wctx.stroke();
  [["#2e86de", 1], ["#e67e22", 2]].forEach(([c, k]) => {
    wctx.strokeStyle = c; wctx.lineWidth = 1.5; wctx.beginPath();
    h.forEach((p, i) => (i ? wctx.lineTo(x(p[0]), y(p[k])) : wctx.moveTo(x(p[0]), y(p[k])))); wctx.stroke();
  });
  wctx.fillStyle = "#333"; wctx.font = "11px system-ui";
  wctx.fillText(`right (blue), left (orange) wheel, m/s; V_max ${vmax}`, 4, 12);
}

function showSelected() {
  const ids = [...selected];
  wheelsCanvas.hidden = !ids.length;
  if (!ids.length || !state) { el("selected").textContent = "No robot selected: tap one."; return; }
  el("selected").textContent = ids.map((id) => {
    const r = state.robots.find((q) => q.id === id);
    return r ? `${id}: ${STATUS[r.status]}` : id;
  }).join(" · ");
}

// ---- gestures (Pointer Events: finger, pen and mouse alike) ----
function sample(e) { const b = canvas.getBoundingClientRect(); return [e.clientX - b.left, e.clientY - b.top, e.timeStamp / 1000]; }

canvas.addEventListener("pointerdown", (e) => {
  if (!world) return;
  e.preventDefault();
  // Capture fails for a pointer already lifted (a late event): the stroke is still drawn.
  try { canvas.setPointerCapture(e.pointerId); } catch (err) { /* not capturable */ }
  const p = sample(e), f = frame(), onRobot = robotAt(f, p[0], p[1]);
  strokes.set(e.pointerId, { id: nextStrokeId++, samples: [p], sent: 0, start: p, onRobot, preview: null, lastPreview: 0, waiting: false, type: e.pointerType });
});
canvas.addEventListener("pointermove", (e) => {
  const s = strokes.get(e.pointerId);
  if (!s) return;
  // Every sample the pointer gave since the last event (none listed for some browsers' events: then this one).
  const coalesced = e.getCoalescedEvents ? e.getCoalescedEvents() : [];
  for (const ev of (coalesced.length ? coalesced : [e])) {
    if (s.samples.length < MAX_SAMPLES) s.samples.push(sample(ev));
    else if (!s.full) { s.full = true; say(`this stroke has reached ${MAX_SAMPLES} samples: lift to send it`); }
  }
  const now = performance.now();
  if (!tool && role === "operator" && now - s.lastPreview > PREVIEW_MS && s.samples.length > 3 && travel(s) > TAP_PX) {
    s.lastPreview = now; s.waiting = true;
    sendStroke(s, targets(s), true);
  }
});
function travel(s) { const a = s.start, b = s.samples[s.samples.length - 1]; return Math.hypot(b[0] - a[0], b[1] - a[1]); }
function targets(s) { return s.onRobot ? [s.onRobot] : [...selected]; }
function finish(e, cancelled) {
  const s = strokes.get(e.pointerId);
  if (!s) return;
  strokes.delete(e.pointerId);
  if (cancelled) return;
  const f = frame(), end = s.samples[s.samples.length - 1];
  const tap = travel(s) < TAP_PX && (end[2] - s.start[2]) * 1000 < TAP_MS;
  if (tool) return useTool(f, s, tap);
  if (tap) {
    if (s.onRobot) selected.has(s.onRobot) ? selected.delete(s.onRobot) : selected.add(s.onRobot);
    else selected.clear();
    showSelected();
    return;
  }
  if (role !== "operator") { say("view-only link: routes need the operator link"); return; }
  const robots = targets(s);
  if (!robots.length) { say("tap a robot first, or start the stroke on one"); return; }
  sendStroke(s, robots, false);
  say("");
}
canvas.addEventListener("pointerup", (e) => finish(e, false));
canvas.addEventListener("pointercancel", (e) => finish(e, true));

function useTool(f, s, tap) {
  const [x, y] = toM(f, s.start[0], s.start[1]);
  if (tool === "add-static" && tap) send({ type: "add_obstacle", center_m: [x, y], radius_m: 0.35 });
  if (tool === "add-moving" && !tap) {
    const end = s.samples[s.samples.length - 1], [x1, y1] = toM(f, end[0], end[1]);
    const d = Math.hypot(x1 - x, y1 - y), speed = 0.6;
    send({ type: "add_obstacle", center_m: [x, y], radius_m: 0.3, velocity_m_s: [(x1 - x) / d * speed, (y1 - y) / d * speed] });
  }
  if (tool === "remove" && tap) {
    const i = world.circles.findIndex((c) => Math.hypot(c.center_m[0] - x, c.center_m[1] - y) <= c.radius_m + 0.2);
    if (i >= 0) send({ type: "remove_obstacle", kind: "static", index: i });
    else if (state) {
      const j = state.moving_m.findIndex((p) => Math.hypot(p[0] - x, p[1] - y) <= 0.5);
      if (j >= 0) send({ type: "remove_obstacle", kind: "moving", index: j });
    }
  }
  setTool(null);
}
function setTool(t) {
  tool = tool === t ? null : t;
  for (const id of ["add-static", "add-moving", "remove"]) el(id).classList.toggle("active", tool === id);
}

// ---- controls ----
el("estop").onclick = () => send({ type: "control", action: "estop" });
el("release").onclick = () => send({ type: "control", action: "release" });
el("pause").onclick = () => send({ type: "control", action: state && state.paused ? "resume" : "pause" });
el("undo").onclick = () => { const id = [...selected][0]; if (id) send({ type: "control", action: "undo", robot: id }); else say("select a robot to undo its route"); };
el("tolerance").oninput = (e) => { el("tolerance-value").textContent = `${e.target.value} m`; };
el("tolerance").onchange = (e) => send({ type: "set", tolerance_m: Number(e.target.value) });
el("speed").oninput = (e) => { el("speed-value").textContent = `${e.target.value} m/s`; };
el("speed").onchange = (e) => {
  const limits = {}; for (const id of selected) limits[id] = Number(e.target.value);
  if (!selected.size) say("select robots to set their speed limit"); else send({ type: "set", speed_limits_m_s: limits });
};
for (const id of ["add-static", "add-moving", "remove"]) el(id).onclick = () => setTool(id);
window.addEventListener("keydown", (e) => { if (e.code === "Space") { e.preventDefault(); send({ type: "control", action: "estop" }); } });

connect();
requestAnimationFrame(draw);
