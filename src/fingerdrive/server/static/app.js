// fingerdrive page: draw the world to scale, turn pointer gestures into protocol messages (docs/protocol.md).
"use strict";

const token = new URLSearchParams(location.search).get("token") || "";
const el = (id) => document.getElementById(id);
// The surface the fingers draw on (a transparent element over the layers, the box of them all).
const canvas = el("world");
const ink = el("layer-ink"), ctx = ink.getContext("2d");
// Two canvases under the finger's surface:
//   layer-world  the workspace and all on it (ground, traces, plans, on-line paths, handles, robots
//                and walkers): one opaque canvas, drawn by a worker (painter.js) that the page hands
//                it to, over what a second worker draws under the robots; the page's thread only
//                tells the workers what changed (a state, a plan, a selection), and the display
//                compositor draws one layer for the workspace;
//   layer-ink    strokes, previews and edits being made: the page's own 2d canvas, shown only while
//                a finger draws or an edit waits for its plan.
// The paused note is an element over layer-world.
const wheelsCanvas = el("wheels");
// The boxes of the world canvas and of the plot, CSS px, as the layout last gave them: read here, never
// in a frame (reading a box after the page changed makes the browser lay the page out again at once).
const boxes = new Map();
const resized = new ResizeObserver((entries) => {
  for (const e of entries) boxes.set(e.target, [e.contentRect.width, e.contentRect.height]);
});
resized.observe(canvas);
resized.observe(wheelsCanvas);

const STATUS = ["idle", "following", "avoiding", "blocked", "goal reached"];
// Robot bodies by status; walkers, paths and the speed ramp each have a hue of their own (see legend).
const STATUS_FILL = ["#6b7785", "#1f6fd1", "#0f8a80", "#1b1b1b", "#1a7f37"];
const C = {
  walker: "#d62728", obstacle: "#4a4f57", wall: "#3a3d42", grid: "#e4e7ea", planned: "#aab2bd",
  waypoint: "#5b6470", modified: "#c026d3", trace: "rgba(31, 111, 209, 0.45)", blocked: "#f5a000",
  select: "#111111", ink: "#1f2328", crossing: "#d1242f",
};
// C.trace: the traces' ink at the opacity painter.js draws them at (for the legend).
// Viridis: slow (dark violet) to fast (yellow); readable for colour-blind eyes, and no hue of a status.
const VIRIDIS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
const TAP_PX = 12, TAP_MS = 350, PREVIEW_MS = 120, PLOT_S = 10;
const LONG_PRESS_MS = 550, DOUBLE_TAP_MS = 400;
// A drag is a robot's own route when it starts on the robot's body plus a fingertip (~4 mm of touch
// screen; a mouse or pen point is exact).
const FINGERTIP_PX = { touch: 16, pen: 4, mouse: 4 };
const HANDLE_PX = { touch: 22, pen: 12, mouse: 10 };   // grab radius of a waypoint handle
const SEGMENT_PX = { touch: 18, pen: 10, mouse: 8 };   // tap distance that inserts a waypoint
const PATH_POINTS = 16;        // path_m points per Bezier segment (server)
const MAX_SAMPLES = 15000;     // per stroke, as the server accepts (protocol.MAX_SAMPLES)

let ws = null, role = null, world = null, state = null, retry = 500;
let prevState = null, stateAt = 0, prevAt = 0;
let byId = new Map();
let estopOn = false;
const selected = new Set();
const planned = new Map();     // robot id -> {path_m, waypoints_m, speed_m_s}
const forget = [];             // robots whose on-line paths the painter is to drop
const wheelHistory = new Map(); // robot id -> [[t, vr, vl], ...]
const strokes = new Map();     // pointerId -> gesture: a stroke {id, samples, ...} or an edit {edit: true, ...}
const sentEdits = new Map();   // robot id -> {waypoints, preview, id, at}: an edit sent, until its plan comes
const history = new Map();     // robot id -> {routes: [plan, ...], idx}: undo and redo, per robot
const replaying = new Map();   // robot id -> route id: a route re-sent by undo/redo, whose plan is not new
const lastStatus = new Map();
const lastSegment = new Map();
const acted = [];              // robots in the order they were given routes (for undo without selection)
let nextStrokeId = 1;
let tool = null;               // null | "add-static" | "add-moving" | "remove"
let lastHandleTap = null;
let messageKind = "";
let worldVersion = 0;
// What the benchmark reads (bench/bench_page.py): timestamps from performance.now().
const metrics = { lifts: [], edits: [], frames: [], recordFrames: false };
const operator = () => role === "operator";
const stopped = () => estopOn || !!(state && state.estop);

// ---- geometry: the workspace drawn to scale and centred; turned a quarter (x up) when the screen's
// orientation is the opposite of the workspace's, so a wide world fills a phone held upright ----
const SURFACE_PX_PER_M = 100;  // strokes go to the server on this virtual surface, the workspace unturned
function frame() {
  const [W, H] = boxOf(canvas), w = world.workspace;
  const rot = (H > W) !== (w.height_m > w.width_m);
  const [ew, eh] = rot ? [w.height_m, w.width_m] : [w.width_m, w.height_m];
  const pad = 6;  // the workspace edge stays clear of the canvas edge
  const s = Math.min((W - 2 * pad) / ew, (H - 2 * pad) / eh);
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
const info = (id) => world.robots.find((q) => q.id === id);
const clamp = (x, a, b) => Math.max(a, Math.min(b, x));

// The robot whose body plus a fingertip holds the canvas point (u, v), the nearest if several.
function robotAt(f, u, v, pointerType) {
  if (!state) return null;
  const slack = FINGERTIP_PX[pointerType] ?? FINGERTIP_PX.touch;
  let best = null, bestD = Infinity;
  for (const r of state.robots) {
    const [pu, pv] = toPx(f, ...shownPose(r.id)), rad = info(r.id).radius_m * f.s;
    const d = Math.hypot(pu - u, pv - v) - rad;
    if (d < bestD) { bestD = d; best = r.id; }
  }
  return bestD <= slack ? best : null;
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
  ws.onmessage = (e) => receive(JSON.parse(e.data), e.data);
}
function send(msg) { if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(msg)); }
function setConn(text, cls) { const c = el("conn"); c.textContent = text; c.className = "conn " + cls; }
function say(text, kind) {
  const m = el("message");
  m.textContent = text; messageKind = text ? kind || "" : "";
  m.className = "line message " + (kind === "stop" ? "err" : kind || "");
  m.title = text;
}

function boxOf(e) {
  if (!boxes.has(e)) boxes.set(e, [e.clientWidth, e.clientHeight]);  // until the observer says
  return boxes.get(e);
}
function setText(id, text) { const e = el(id); if (e.textContent !== text) e.textContent = text; }

function receive(m, text) {
  if (m.type !== "state" && m.type !== "preview") layersDirty = true;
  switch (m.type) {
    case "welcome":
      role = m.role; world = m.world; worldVersion++;
      setConn(role === "operator" ? "connected" : "connected (view only)", "ok");
      setRole();
      setTolerance(m.tolerance_m);
      for (const p of m.plans || []) { planned.set(p.robot, p); pushHistory(p.robot, p); }
      break;
    case "world": world = m; worldVersion++; break;
    case "state": onState(m, text); break;
    case "plan": onPlan(m); break;
    case "preview":
      for (const s of strokes.values()) if (s.id === m.stroke) { s.preview = m; s.waiting = false; }
      break;
    case "control":
      if (m.action === "estop") { setStopped(true); planned.clear(); sentEdits.clear(); for (const s of strokes.values()) s.preview = null; }
      if (m.action === "release") setStopped(false);
      if (m.action === "pause" || m.action === "resume") setPaused(m.action === "pause");
      if (m.action === "undo" && m.robot) { planned.delete(m.robot); forget.push(m.robot); }
      break;
    case "settings": setTolerance(m.tolerance_m); break;
    case "event": onEvent(m); break;
    case "error": {
      const stopErr = /emergency stop/i.test(m.message);
      say(m.message, stopErr ? "stop" : "err");
      // A piece of a stroke was refused: the next message of that stroke carries it from its start.
      for (const s of strokes.values()) if (s.id === m.stroke) s.sent = 0;
      for (const [id, e] of sentEdits) if (e.id === m.stroke) sentEdits.delete(id);
      for (const [id, rid] of replaying) if (rid === m.stroke) replaying.delete(id);
      break;
    }
  }
}

function setRole() {
  document.body.classList.toggle("operator", operator());
  document.body.classList.toggle("viewer", !operator());
  // A viewer watches: its page holds no operator control at all.
  if (!operator()) for (const e of document.querySelectorAll(".op")) e.remove();
  for (const e of document.querySelectorAll(".viewonly")) e.hidden = operator();
  el("world").setAttribute("aria-label", operator() ? el("world").getAttribute("aria-label") : "Workspace, view only: tap a robot to see its status and wheel speeds.");
}

function setStopped(on) {
  const was = estopOn;
  estopOn = on;
  el("banner").hidden = !on;
  const b = el("estop");
  if (b) { b.classList.toggle("on", on); b.setAttribute("aria-pressed", String(on)); b.querySelector(".estop-key").textContent = on ? "stopped" : "Space"; }
  if (was && !on && messageKind === "stop") say("");
}
let shownPaused = null;  // as the pause button and the note last showed it
function setPaused(on) {
  shownPaused = on;
  const b = el("pause");
  if (!b || b.dataset.paused === String(on)) return;
  b.dataset.paused = String(on);
  b.querySelector("use").setAttribute("href", on ? "#i-play" : "#i-pause");
  b.querySelector(".lbl").textContent = on ? "Resume" : "Pause";
  b.setAttribute("aria-label", on ? "Resume the simulation (P)" : "Pause the simulation (P)");
  b.setAttribute("aria-pressed", String(on));
}

function onEvent(m) {
  if (m.kind === "goal_reached") { planned.delete(m.robot); forget.push(m.robot); say(`${m.robot}: goal reached`, "ok"); }
  else if (m.kind === "blocked") say(`${m.robot} is blocked ${m.detail || ""}`.trim(), "warn");
  else if (m.kind === "collision") say(`${m.robot}: collision ${m.detail || ""}`.trim(), "err");
}

function onPlan(m) {
  planned.set(m.robot, m);
  const e = sentEdits.get(m.robot);
  if (e) { metrics.edits.push({ robot: m.robot, up: e.at, plan: performance.now() }); sentEdits.delete(m.robot); }
  if (replaying.has(m.robot)) replaying.delete(m.robot);   // undo/redo: the route is in the history already
  else pushHistory(m.robot, m);
  updateHistoryButtons();
}
function pushHistory(robot, plan) {
  const h = history.get(robot) || { routes: [], idx: -1 };
  h.routes = h.routes.slice(0, h.idx + 1);
  h.routes.push(plan);
  if (h.routes.length > 50) h.routes.shift();
  h.idx = h.routes.length - 1;
  history.set(robot, h);
  acted.push(robot); if (acted.length > 200) acted.shift();
}

function onState(m, text) {
  prevState = state; prevAt = stateAt;
  state = m; stateAt = performance.now();
  byId = new Map(m.robots.map((r) => [r.id, r]));
  glideStates(m);
  // The server sends the next state once this one is taken in: a page that falls behind gets fewer,
  // fresh states rather than a queue of old ones (docs/protocol.md, ack).
  send({ type: "ack", tick: m.tick });
  for (const r of m.robots) {
    // The handles of a selected robot's route are those ahead of the segment it drives.
    if (r.segment !== lastSegment.get(r.id)) { lastSegment.set(r.id, r.segment); if (selected.has(r.id)) pathsStale = true; }
    // A route ends when its robot stops driving at its goal or is halted: its plan goes.
    const was = lastStatus.get(r.id);
    if ((r.status === 0 || r.status === 4) && (was === 1 || was === 2 || was === 3) && planned.delete(r.id)) layersDirty = true;
    lastStatus.set(r.id, r.status);
    if (!wheelHistory.has(r.id)) wheelHistory.set(r.id, Object.assign([], { count: 0 }));
    const h = wheelHistory.get(r.id);  // `count`: the samples ever pushed (the painter is sent the new)
    h.push([m.time_s, r.wheels_m_s[0], r.wheels_m_s[1]]); h.count++;
    while (h.length && h[0][0] < m.time_s - PLOT_S) h.shift();
  }
  // Lift to motion, for the benchmark: the first state in which a robot of a lifted stroke has moved.
  // (`turning`: the first in which it drives with a wheel turning, as bench/bench_server.py measures.)
  for (const l of metrics.lifts) {
    if (l.moved) continue;
    for (const id of l.robots) {
      const r = byId.get(id), p = l.poses[id];
      if (!r || !p) continue;
      if (!l.turning && (r.status === 1 || r.status === 2) && (r.wheels_m_s[0] || r.wheels_m_s[1])) l.turning = performance.now();
      if (r.pose[0] !== p[0] || r.pose[1] !== p[1] || r.pose[2] !== p[2]) { l.moved = performance.now(); break; }
    }
  }
  if (metrics.lifts.length > 200) metrics.lifts.shift();
  if (m.estop !== estopOn) setStopped(m.estop);
  if (m.paused !== shownPaused) { setPaused(m.paused); pathsStale = true; }
  if (el("diag").open) {
    setText("diag-rate", `${m.tick_rate_hz.toFixed(0)} Hz`);
    setText("diag-missed", String(m.deadline_misses));
    setText("diag-clients", String(m.clients));
    if (fpsFrames.length) setText("diag-fps", `${fpsFrames.length} frames/s`);
  }
  showSelected();
  // The painter takes the traces and the on-line paths from the state (in a worker, from its text,
  // which it parses itself, off the page's thread), and the robots' glides with it.
  const msg = { state: painter.worker ? text : m }, move = [];
  botsPart(msg, move);
  painter.post(msg, move);
}

function lerpAngle(a, b, t) { let d = b - a; d = Math.atan2(Math.sin(d), Math.cos(d)); return a + d * t; }
// The pose shown: robots glide between the last two states at the display's frame rate rather than
// step at the state rate (glideStates).
function shownPose(id) {
  const g = glides.get(id);
  return g ? glideAt(g, performance.now()) : [0, 0, 0];
}

// ---- drawing ----
function speedColour(v, vmax) {
  const a = clamp(v / vmax, 0, 1) * (VIRIDIS.length - 1), i = Math.min(Math.floor(a), VIRIDIS.length - 2), t = a - i;
  const c = VIRIDIS[i].map((x, k) => Math.round(x + (VIRIDIS[i + 1][k] - x) * t));
  return `rgb(${c[0]}, ${c[1]}, ${c[2]})`;
}
function polyline(c, f, pts, colour, width, dash) {
  if (!pts || pts.length < 2) return;
  c.beginPath(); c.strokeStyle = colour; c.lineWidth = width; c.setLineDash(dash || []); c.lineJoin = "round"; c.lineCap = "round";
  pts.forEach((p, i) => { const [u, v] = toPx(f, p[0], p[1]); i ? c.lineTo(u, v) : c.moveTo(u, v); });
  c.stroke(); c.setLineDash([]);
}
function speedPath(f, path, speeds, vmax, width) {
  if (!path || path.length < 2) return;
  polyline(ctx, f, path, "rgba(20, 20, 30, 0.8)", width + 3);  // a dark casing keeps the yellow end visible on white
  ctx.lineCap = "round";
  for (let i = 1; i < path.length; i++) {
    const [u0, v0] = toPx(f, path[i - 1][0], path[i - 1][1]), [u1, v1] = toPx(f, path[i][0], path[i][1]);
    ctx.beginPath(); ctx.strokeStyle = speedColour(speeds[i] ?? 0, vmax); ctx.lineWidth = width;
    ctx.moveTo(u0, v0); ctx.lineTo(u1, v1); ctx.stroke();
  }
}
// Stretches of a path that cross a static obstacle no way round was found for: the robot stops there.
function crossings(f, list) {
  for (const c of list || []) { polyline(ctx, f, c, "#fff", 9); polyline(ctx, f, c, C.crossing, 6, [5, 4]); }
}
function dots(f, pts, colour, r, ring, c = ctx) {
  for (const p of pts || []) {
    const [u, v] = toPx(f, p[0], p[1]);
    c.beginPath(); c.arc(u, v, r, 0, 2 * Math.PI); c.fillStyle = colour; c.fill();
    if (ring) { c.lineWidth = 1.5; c.strokeStyle = ring; c.stroke(); }
  }
}
function pill(text, u, v, bg, fg, c = ctx) {
  c.font = "700 11px system-ui, 'DejaVu Sans', sans-serif";
  const w = c.measureText(text).width + 10;
  c.fillStyle = bg; c.beginPath(); c.roundRect(u, v - 9, w, 17, 8); c.fill();
  c.fillStyle = fg; c.fillText(text, u + 5, v + 4);
}

// What the painter draws under the robots is sent again at once for what the operator did (a plan, a
// selection, an edit: `layersDirty`) and for what the states bring to the handles (`pathsStale`: a
// selected robot's segment, the pause).
let layersDirty = true, pathsStale = false, fpsFrames = [], clearing = false;
function draw(now) {
  requestAnimationFrame(draw);
  if (metrics.recordFrames) metrics.frames.push(now);
  fpsFrames.push(now); while (fpsFrames.length && fpsFrames[0] < now - 1000) fpsFrames.shift();
  const dpr = window.devicePixelRatio || 1, [cw, ch] = boxOf(canvas);
  const pw = Math.round(cw * dpr), ph = Math.round(ch * dpr);
  if (ink.width !== pw || ink.height !== ph) { ink.width = pw; ink.height = ph; layersDirty = true; }
  const inking = strokes.size > 0 || sentEdits.size > 0;
  if (ink.hidden !== !inking) ink.hidden = !inking;
  if (world && pw && ph) {
    const f = frame();
    paint(f, dpr, pw, ph, now);
    if (inking) {
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      ctx.clearRect(0, 0, pw, ph);
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      drawInk(f);
    }
  }
}

// The planned paths with their waypoints (but of a route being edited: layer-ink shows it).
function planPart(m) {
  const shown = [...planned].filter(([id]) => !sentEdits.has(id) && !editOf(id)).map(([, p]) => p);
  m.plan = { lines: shown.map((p) => p.path_m), dots: shown.flatMap((p) => p.waypoints_m),
             crossings: shown.flatMap((p) => p.crossings_m || []) };
}
// The handles of the selected robots' routes, when they changed; the pause note.
let handlesKey = "";
function handlesPart(f, m) {
  const round = [], ends = [];
  for (const id of selected) {
    const p = planned.get(id);
    if (!operator() || stopped() || !p || editOf(id) || sentEdits.has(id)) continue;
    const n = p.waypoints_m.length;
    round.push(...p.waypoints_m.slice(segmentOf(id) + 1, n - 1));
    ends.push(p.waypoints_m[n - 1]);
  }
  const key = JSON.stringify([round, ends]);
  if (key !== handlesKey) { handlesKey = key; m.handles = { round, ends }; }
  const note = el("paused-note"), paused = !!(state && state.paused);
  if (note.hidden !== !paused) note.hidden = !paused;
  if (paused) {
    const [u, v] = toPx(f, f.w.x_m, f.w.y_m + f.w.height_m), at = `translate(${((f.rot ? f.ox : u) + 8).toFixed(0)}px, ${((f.rot ? f.oy : v) + 7).toFixed(0)}px)`;
    if (note.style.transform !== at) note.style.transform = at;
  }
}

// ---- the painter (painter.js): the workspace canvas and the wheel-speed plot, drawn by two workers,
// or by this page where a browser cannot hand a canvas to a worker. One worker (makeUnder) draws all
// that lies under the robots when it changes, and the plot; the other (makePainter) the robots over
// it, in every frame. A state gives each robot and walker a glide, from where it is shown to the
// state's pose over the time between the last two states; the painter draws the glides at the
// display's frame rate, and is sent them only when a state, the selection, a stroke's targets or the
// view change ----
const worldCanvas = el("layer-world");
// What each takes of a message: the robots' painter its keys here, makeUnder the others and the view.
const ROBOT_KEYS = ["view", "ids", "bots", "record"];
function split(m) {
  let a = null, b = null;
  for (const k in m) {
    if (ROBOT_KEYS.includes(k)) (a = a || {})[k] = m[k];
    if (k === "view" || !ROBOT_KEYS.includes(k)) (b = b || {})[k] = m[k];
  }
  return [a, b];
}
const painter = (() => {
  const can = typeof worldCanvas.transferControlToOffscreen === "function" && typeof Worker === "function";
  if (can) {
    try {
      const w = new Worker("static/painter.js"), u = new Worker("static/painter.js"), link = new MessageChannel();
      const off = worldCanvas.transferControlToOffscreen(), plot = wheelsCanvas.transferControlToOffscreen();
      w.postMessage({ canvas: off, port: link.port1 }, [off, link.port1]);
      u.postMessage({ plotCanvas: plot, port: link.port2 }, [plot, link.port2]);
      w.onmessage = (e) => { if (e.data.frames) shownFrames(e.data.frames); };
      return {
        worker: true,
        post(m, move) { const [a, b] = split(m); if (a) w.postMessage(a, move || []); if (b) u.postMessage(b); },
        frame() {},
      };
    } catch (err) { /* drawn by this page */ }
  }
  const p = makePainter(worldContext(worldCanvas), performance.timeOrigin, shownFrames);
  const below = makeUnder(wheelsCanvas.getContext("2d"), (image, key) => p.update({ under: { image, key } }));
  return { worker: false, post: (m) => { below.update(m); p.update(m); }, frame: (t) => { below.step(t); p.frame(t); } };
})();
// The frames the painter drew (for the benchmark): recordShown(true), later recordShown(false), and
// metrics.shown holds their times (performance.now()) once the painter handed them back.
function recordShown(on) { if (on) metrics.shown = null; painter.post({ record: on }); }
function shownFrames(frames) { metrics.shown = frames.map((t) => t - performance.timeOrigin); }
const BOT = 12, WALKER = 8;  // numbers per robot, per walker, in a `bots` message (painter.js)
const glides = new Map();  // robot id -> glide {from: [x, y, heading], to, t0 (performance.now()), ms}
let walkerGlides = [], botsKey = "", viewKey = "", idsKey = "", plotView = "", plotted = null, worldSent = 0;
// The next glide from where `g` shows a thing at t to pose (the heading unwrapped, so that it turns
// the short way); the running one if its goal is the same.
function nextGlide(g, pose, t, ms) {
  const cur = g ? glideAt(g, t) : pose;
  const to = pose.length > 2 ? [pose[0], pose[1], lerpAngle(cur[2], pose[2], 1)] : [pose[0], pose[1]];
  if (g && to.every((x, i) => x === g.to[i])) return g;
  return { from: cur, to, t0: t, ms: g ? ms : 0 };
}
function glideStates(m) {
  const span = stateAt - prevAt, ms = prevState && span > 0 && span <= 300 ? span : 0;
  for (const r of m.robots) glides.set(r.id, nextGlide(glides.get(r.id), r.pose, stateAt, ms));
  if (glides.size > m.robots.length) for (const id of glides.keys()) if (!byId.has(id)) glides.delete(id);
  walkerGlides = m.moving_m.map((q, i) => nextGlide(walkerGlides[i], q, stateAt, ms));
}
// The robots that strokes being drawn are for.
function aimedAt() {
  const aimed = new Set();
  for (const s of strokes.values()) if (!s.edit && !s.tool && s.drawing) for (const id of targets(s)) aimed.add(id);
  return aimed;
}
// The robots and walkers, their glides and looks, into message m (its buffer into `move`).
function botsPart(m, move) {
  if (!state || !world) return;
  const aimed = aimedAt();
  botsKey = `${[...selected].join(",")}|${[...aimed].join(",")}`;
  const robots = state.robots, mv = state.moving_m, prevMv = prevState && prevState.moving_m, T = performance.timeOrigin;
  const ids = robots.map((r) => r.id), k = ids.join(",");
  if (k !== idsKey) { idsKey = k; m.ids = ids; }
  const b = new Float64Array(robots.length * BOT + mv.length * WALKER);
  let o = 0;
  for (const r of robots) {
    const g = glides.get(r.id);
    b.set(g.from, o); b.set(g.to, o + 3);
    b[o + 6] = g.t0 + T; b[o + 7] = g.ms; b[o + 8] = r.status; b[o + 9] = +selected.has(r.id); b[o + 10] = +aimed.has(r.id); b[o + 11] = info(r.id).radius_m;
    o += BOT;
  }
  mv.forEach((q, i) => {
    const g = walkerGlides[i], p = prevMv && prevMv[i], going = !!p && Math.hypot(q[0] - p[0], q[1] - p[1]) > 1e-4;  // its heading, as a chevron
    b.set(g.from, o); b.set(g.to, o + 2);
    b[o + 4] = g.t0 + T; b[o + 5] = g.ms; b[o + 6] = world.moving_radii_m[i] || 0.3; b[o + 7] = going ? Math.atan2(q[1] - p[1], q[0] - p[0]) : NaN;
    o += WALKER;
  });
  m.bots = b; move.push(b.buffer);
}
// What the painter is sent in this frame, in one message: the world and the view when they changed;
// the plans and handles (`layersDirty`, `pathsStale`); the robots when the selection or a stroke's
// targets changed (a state sends them itself); the plot's box and samples.
function paint(f, dpr, pw, ph, now) {
  const m = {}, move = [];
  if (worldSent !== worldVersion) {
    worldSent = worldVersion;
    m.world = { workspace: world.workspace, map: world.map, circles: world.circles, polygons: world.polygons };
  }
  const view = `${pw}x${ph}@${dpr}:${f.s}:${f.ox}:${f.oy}:${f.rot}:${worldVersion}`;
  if (view !== viewKey) { viewKey = view; m.view = { f, dpr, pw, ph, key: view }; }
  if (layersDirty) planPart(m);
  if (layersDirty || pathsStale) handlesPart(f, m);
  layersDirty = pathsStale = false;
  if (clearing) { clearing = false; m.clearTraces = true; }
  if (forget.length) m.forget = forget.splice(0);
  if (state && `${[...selected].join(",")}|${[...aimedAt()].join(",")}` !== botsKey) botsPart(m, move);
  // The plot: its box when it changes; the selected robot's samples, all when it is another robot.
  const [cw, ch] = boxOf(wheelsCanvas), pv = `${cw}x${ch}@${dpr}`;
  if (pv !== plotView) { plotView = pv; m.plotView = { cw, ch, dpr }; }
  const id = [...selected][0] || null, h = id && wheelHistory.get(id);
  if (!plotted || id !== plotted.id || h !== plotted.h) {
    plotted = { id, h, n: h ? h.count : 0 };
    m.plot = { id, vmax: vmaxOf(id), samples: h ? h.slice() : [], reset: true };
    setText("plot-title", id ? `Wheels of ${id}, m/s` : "Wheel speeds, m/s");
  } else if (h && h.count > plotted.n) {
    m.plot = { id, samples: h.slice(h.length - (h.count - plotted.n)) };
    plotted.n = h.count;
  }
  for (const _ in m) { painter.post(m, move); break; }
  painter.frame(now);
}

// ---- what the finger does, on layer-ink ----
function drawInk(f) {
  // Editing: a route being edited with its preview.
  for (const g of strokes.values()) if (g.edit) drawEdit(f, g.robot, g.waypoints, g.preview);
  for (const [id, e] of sentEdits) drawEdit(f, id, e.waypoints, e.preview);
  for (const s of strokes.values()) {
    if (s.edit || !s.drawing || !operator()) continue;
    ctx.beginPath(); ctx.strokeStyle = "rgba(31, 35, 40, 0.55)"; ctx.lineWidth = 2.5; ctx.lineCap = "round"; ctx.lineJoin = "round";
    s.samples.forEach((p, i) => (i ? ctx.lineTo(p[0], p[1]) : ctx.moveTo(p[0], p[1]))); ctx.stroke();
    const p = s.preview;
    if (p && !stopped()) {
      const fleet = p.formation && p.formation.length ? p.formation : p.path_m && p.path_m.length ? [p] : [];
      for (const q of fleet) { speedPath(f, q.path_m, q.speed_m_s, vmaxOf(q.robot), 4); crossings(f, q.crossings_m); dots(f, q.waypoints_m, "#fff", 4, C.ink); }
    }
    if (!s.tool) {  // which robot(s) this stroke is for, at the finger
      const t = targets(s), end = s.samples[s.samples.length - 1];
      const text = !operator() ? "view only" : stopped() ? "stopped" : !t.length ? "no robot: tap one first" : t.length > 1 ? `formation: ${t.join(" ")}` : `route for ${t[0]}`;
      pill(text, end[0] + 16, end[1] - 22, t.length && operator() && !stopped() ? "#0b3d91" : "#6e2a00", "#fff");
    }
  }
}
const vmaxOf = (id) => { const i = id && world.robots.find((q) => q.id === id); return i ? i.max_wheel_speed_m_s : 1.6; };

function drawEdit(f, id, waypoints, preview) {
  const pose = shownPose(id);
  polyline(ctx, f, [[pose[0], pose[1]], ...waypoints], "rgba(11, 61, 145, 0.7)", 1.5, [6, 4]);
  if (preview && preview.path_m && preview.path_m.length) { speedPath(f, preview.path_m, preview.speed_m_s, vmaxOf(id), 4); crossings(f, preview.crossings_m); }
  dots(f, waypoints, "#fff", 6, "#0b3d91");
}

function selectionChanged() { showSelected(); updateHistoryButtons(); layersDirty = true; }
// The panel's lines as last written (compared here: reading the page's text back costs more).
const shownTexts = {}, selectedEl = el("selected"), blockedEl = el("blocked");
function showSelected() {
  const ids = [...selected];
  let text = "No robot selected: tap one.";
  if (ids.length && state) {
    text = ids.map((id) => { const r = byId.get(id); return r ? `${id}: ${STATUS[r.status]}` : id; }).join(" · ");
  }
  if (shownTexts.selected !== text) { shownTexts.selected = text; selectedEl.textContent = text; }
  const blocked = state ? state.robots.filter((r) => r.status === 3).map((r) => r.id) : [];
  const btext = blocked.length ? `⚠ ${blocked.join(", ")} BLOCKED: give ${blocked.length > 1 ? "them" : "it"} a new route` : "";
  if (shownTexts.blocked !== btext) { shownTexts.blocked = btext; blockedEl.textContent = btext; blockedEl.hidden = !btext; }
}

// ---- route editing ----
// The Bezier segment a robot drives (the server's `segment`; estimated from its pose if missing).
function segmentOf(id) {
  const r = byId.get(id), p = planned.get(id);
  if (!r || !p) return 0;
  const last = Math.max(0, p.waypoints_m.length - 2);
  if (Number.isInteger(r.segment)) return Math.min(r.segment, last);
  return Math.min(Math.floor(nearestIndex(p.path_m, r.pose) / PATH_POINTS), last);
}
function nearestIndex(path, pt) {
  let best = 0, bd = Infinity;
  path.forEach((q, j) => { const d = (q[0] - pt[0]) ** 2 + (q[1] - pt[1]) ** 2; if (d < bd) { bd = d; best = j; } });
  return best;
}
const editOf = (id) => { for (const g of strokes.values()) if (g.edit && g.robot === id) return g; return null; };
// The waypoint handle under (u, v): {robot, index} of a selected robot's route not yet passed.
function handleAt(f, u, v, type) {
  if (!operator() || stopped()) return null;
  let best = null, bd = HANDLE_PX[type] ?? HANDLE_PX.touch;
  for (const id of selected) {
    const p = planned.get(id);
    if (!p || sentEdits.has(id)) continue;
    const first = segmentOf(id) + 1;
    for (let i = first; i < p.waypoints_m.length; i++) {
      const [hu, hv] = toPx(f, ...p.waypoints_m[i]), d = Math.hypot(hu - u, hv - v);
      if (d <= bd) { bd = d; best = { robot: id, index: i, d }; }
    }
  }
  return best;
}
// The place on a selected robot's route (ahead of it) that a tap at (u, v) inserts a waypoint into.
function segmentAt(f, u, v, type) {
  if (!operator() || stopped()) return null;
  let best = null, bd = SEGMENT_PX[type] ?? SEGMENT_PX.touch;
  for (const id of selected) {
    const p = planned.get(id);
    if (!p) continue;
    const seg = segmentOf(id);
    p.path_m.forEach((q, j) => {
      const k = Math.min(Math.floor(j / PATH_POINTS), p.waypoints_m.length - 2);
      if (k < seg) return;
      const [qu, qv] = toPx(f, q[0], q[1]), d = Math.hypot(qu - u, qv - v);
      if (d < bd) { bd = d; best = { robot: id, after: k }; }
    });
  }
  return best;
}
// The waypoints a robot has not passed yet, which an edited route is sent with.
function remaining(id) {
  const p = planned.get(id);
  return p ? p.waypoints_m.slice(segmentOf(id) + 1).map((q) => [q[0], q[1]]) : [];
}
function sendRoute(robot, waypoints, preview, id) {
  send({ type: "route", robot, waypoints_m: waypoints.map((q) => [round(q[0], 1000), round(q[1], 1000)]), preview, id });
}
function commitEdit(robot, waypoints, preview) {
  const id = nextStrokeId++;
  sentEdits.set(robot, { waypoints, preview, id, at: performance.now() });
  setTimeout(() => { const e = sentEdits.get(robot); if (e && e.id === id) { sentEdits.delete(robot); layersDirty = true; } }, 3000);
  sendRoute(robot, waypoints, false, id);
}
function deleteWaypoint(robot, index) {
  const p = planned.get(robot), first = segmentOf(robot) + 1;
  const pts = remaining(robot);
  if (pts.length <= 1) { say("a route needs a waypoint: use Undo to cancel it", "warn"); return; }
  pts.splice(index - first, 1);
  commitEdit(robot, pts, null);
  say(`${robot}: waypoint deleted`);
  if (!p) return;
}

// ---- undo and redo: a history per robot of the routes it was given (strokes and edits) ----
function historyTargets() {
  const ids = [...selected].filter((id) => history.has(id));
  if (ids.length) return ids;
  for (let i = acted.length - 1; i >= 0; i--) if (history.has(acted[i])) return [acted[i]];
  return [];
}
// The part of a route of the history that lies ahead of the robot now.
function aheadOf(id, plan) {
  const r = byId.get(id);
  const k = r ? Math.min(Math.floor(nearestIndex(plan.path_m, r.pose) / PATH_POINTS), plan.waypoints_m.length - 2) : 0;
  return plan.waypoints_m.slice(k + 1).map((q) => [q[0], q[1]]);
}
function replay(id, plan) {
  const rid = nextStrokeId++;
  replaying.set(id, rid);
  sendRoute(id, aheadOf(id, plan), false, rid);
}
function undo() {
  if (!operator()) return;
  if (stopped()) { say("stopped: release the stop first", "stop"); return; }
  const ids = historyTargets();
  if (!ids.length) { say("nothing to undo"); return; }
  for (const id of ids) {
    const h = history.get(id);
    if (h.idx < 0) { say(`${id}: nothing to undo`); continue; }
    h.idx -= 1;
    if (h.idx >= 0) replay(id, h.routes[h.idx]);
    else send({ type: "control", action: "undo", robot: id });
    say(`${id}: undone`);
  }
  updateHistoryButtons();
}
function redo() {
  if (!operator()) return;
  if (stopped()) { say("stopped: release the stop first", "stop"); return; }
  const ids = historyTargets();
  let any = false;
  for (const id of ids) {
    const h = history.get(id);
    if (h.idx >= h.routes.length - 1) continue;
    h.idx += 1; any = true;
    replay(id, h.routes[h.idx]);
    say(`${id}: redone`);
  }
  if (!any) say("nothing to redo");
  updateHistoryButtons();
}
function updateHistoryButtons() {
  const u = el("undo"), r = el("redo");
  if (!u || !r) return;
  const ids = historyTargets();
  u.disabled = !ids.some((id) => history.get(id).idx >= 0);
  r.disabled = !ids.some((id) => { const h = history.get(id); return h.idx < h.routes.length - 1; });
}

// ---- gestures (Pointer Events: finger, pen and mouse alike) ----
function sample(e) { const b = canvas.getBoundingClientRect(); return [e.clientX - b.left, e.clientY - b.top, e.timeStamp / 1000]; }

canvas.addEventListener("pointerdown", (e) => {
  if (!world) return;
  layersDirty = true;
  e.preventDefault();
  // Capture fails for a pointer already lifted (a late event): the stroke is still drawn.
  try { canvas.setPointerCapture(e.pointerId); } catch (err) { /* not capturable */ }
  const p = sample(e), f = frame(), type = e.pointerType || "mouse";
  const onRobot = robotAt(f, p[0], p[1], type);
  const handle = tool ? null : handleAt(f, p[0], p[1], type);
  // A waypoint handle wins unless the point is on a robot's body itself.
  if (handle && !(onRobot && robotAt(f, p[0], p[1], "pen") && handle.d > 6)) {
    const g = { edit: true, robot: handle.robot, index: handle.index, first: segmentOf(handle.robot) + 1, start: p, samples: [p],
                waypoints: remaining(handle.robot), moved: false, preview: null, lastPreview: 0, id: nextStrokeId++, type };
    g.timer = setTimeout(() => { if (!g.moved && strokes.get(e.pointerId) === g) { g.done = true; strokes.delete(e.pointerId); deleteWaypoint(g.robot, g.index); } }, LONG_PRESS_MS);
    strokes.set(e.pointerId, g);
    return;
  }
  strokes.set(e.pointerId, { id: nextStrokeId++, samples: [p], sent: 0, start: p, onRobot, preview: null, lastPreview: 0, waiting: false,
                             type, tool, drawing: false });
});
canvas.addEventListener("pointermove", (e) => {
  const s = strokes.get(e.pointerId);
  if (!s) return;
  if (s.edit) return moveHandle(s, e);
  // Every sample the pointer gave since the last event (none listed for some browsers' events: then this one).
  const coalesced = e.getCoalescedEvents ? e.getCoalescedEvents() : [];
  for (const ev of (coalesced.length ? coalesced : [e])) {
    if (s.samples.length < MAX_SAMPLES) s.samples.push(sample(ev));
    else if (!s.full) { s.full = true; say(`this stroke has reached ${MAX_SAMPLES} samples: lift to send it`, "warn"); }
  }
  if (!s.drawing && travel(s) > TAP_PX) s.drawing = true;
  const now = performance.now();
  if (!s.tool && operator() && !stopped() && now - s.lastPreview > PREVIEW_MS && s.samples.length > 3 && s.drawing && targets(s).length) {
    s.lastPreview = now; s.waiting = true;
    sendStroke(s, targets(s), true);
  }
});
function moveHandle(g, e) {
  const p = sample(e);
  g.samples.push(p);
  if (!g.moved && Math.hypot(p[0] - g.start[0], p[1] - g.start[1]) > 4) { g.moved = true; clearTimeout(g.timer); }
  if (!g.moved) return;
  g.waypoints[g.index - g.first] = toM(frame(), p[0], p[1]);
  const now = performance.now();
  if (now - g.lastPreview > PREVIEW_MS) { g.lastPreview = now; sendRoute(g.robot, g.waypoints, true, g.id); }
}
function travel(s) { const a = s.start, b = s.samples[s.samples.length - 1]; return Math.hypot(b[0] - a[0], b[1] - a[1]); }
function targets(s) { return s.onRobot ? [s.onRobot] : [...selected]; }
function finish(e, cancelled) {
  const s = strokes.get(e.pointerId);
  if (!s) return;
  strokes.delete(e.pointerId);
  layersDirty = true;
  if (s.edit) {
    clearTimeout(s.timer);
    if (cancelled || s.done) return;
    if (s.moved) { commitEdit(s.robot, s.waypoints, s.preview); return; }
    // A tap on a handle: a second one soon after on the same waypoint deletes it (double tap or click).
    const now = performance.now();
    if (lastHandleTap && lastHandleTap.robot === s.robot && lastHandleTap.index === s.index && now - lastHandleTap.at < DOUBLE_TAP_MS) {
      lastHandleTap = null; deleteWaypoint(s.robot, s.index);
    } else lastHandleTap = { robot: s.robot, index: s.index, at: now };
    return;
  }
  if (cancelled) return;
  const f = frame(), end = s.samples[s.samples.length - 1];
  const tap = travel(s) < TAP_PX && (end[2] - s.start[2]) * 1000 < TAP_MS;
  if (s.tool) return useTool(f, s, tap);
  if (tap) {
    if (s.onRobot) selected.has(s.onRobot) ? selected.delete(s.onRobot) : selected.add(s.onRobot);
    else {
      const at = segmentAt(f, s.start[0], s.start[1], s.type);
      if (at) {  // a tap on a selected robot's route inserts a waypoint there
        const first = segmentOf(at.robot) + 1, pts = remaining(at.robot);
        pts.splice(at.after + 1 - first, 0, toM(f, s.start[0], s.start[1]));
        commitEdit(at.robot, pts, null);
        say(`${at.robot}: waypoint inserted`);
        return;
      }
      selected.clear();
    }
    selectionChanged();
    return;
  }
  if (!operator()) { say("view only: routes need the operator link"); return; }
  if (stopped()) { say("Stopped: release to send routes", "stop"); return; }
  const robots = targets(s);
  if (!robots.length) { say("tap a robot first, or start the stroke on one", "warn"); return; }
  const poses = {}; for (const id of robots) { const r = byId.get(id); if (r) poses[id] = r.pose.slice(); }
  metrics.lifts.push({ robots, up: performance.now(), poses, moved: 0, turning: 0 });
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
  tool = t && tool !== t ? t : null;
  for (const id of ["add-static", "add-moving", "remove"]) {
    const b = el(id); if (!b) continue;
    b.classList.toggle("active", tool === id); b.setAttribute("aria-pressed", String(tool === id));
  }
  if (tool) say({ "add-static": "tap the map to place an obstacle", "add-moving": "drag from a walker's start in its direction", remove: "tap an obstacle or walker to remove it" }[tool]);
}

// ---- legend (the side panel or dock, and the help) ----
function legendHTML() {
  const disc = (fill, ring, extra) => `<svg width="18" height="18" viewBox="0 0 18 18" aria-hidden="true"><circle cx="9" cy="9" r="6.5" fill="${fill}" stroke="${ring || "#0d1117"}" stroke-width="${ring ? 2.5 : 1.2}"/>${extra || ""}</svg>`;
  const stroke = (colour, w, dash) => `<svg width="24" height="12" viewBox="0 0 24 12" aria-hidden="true"><path d="M1 6h22" stroke="${colour}" stroke-width="${w}" stroke-linecap="round" ${dash ? `stroke-dasharray="${dash}"` : ""}/></svg>`;
  const ramp = `<svg width="24" height="12" viewBox="0 0 24 12" aria-hidden="true"><defs><linearGradient id="lg-ramp"><stop offset="0" stop-color="rgb(68,1,84)"/><stop offset="0.5" stop-color="rgb(33,145,140)"/><stop offset="1" stop-color="rgb(253,231,37)"/></linearGradient></defs><rect x="0" y="2" width="24" height="8" rx="3" fill="url(#lg-ramp)" stroke="#1f2328" stroke-width="1"/></svg>`;
  const items = [
    [disc(STATUS_FILL[0]), "idle"], [disc(STATUS_FILL[1]), "following"],
    [disc(STATUS_FILL[2]), "avoiding"], [disc(STATUS_FILL[3], C.blocked), "BLOCKED"],
    [disc(STATUS_FILL[4]), "goal reached"], [disc(C.walker, "#7a1010"), "walker"],
    [disc(C.obstacle, "#4a4f57"), "obstacle"], [stroke(C.planned, 5), "planned"],
    [stroke(C.modified, 2.5), "on-line path"], [stroke(C.trace, 2.5), "trace (1 min)"],
    [ramp, "slow → fast"], [disc("#fff", "#0b3d91"), "waypoint"],
    [stroke(C.crossing, 4, "5 4"), "blocked: no way round"],
  ];
  return `<ul>${items.map(([i, t]) => `<li>${i}<span>${t}</span></li>`).join("")}</ul>`;
}
el("legend").innerHTML = legendHTML();
el("help-legend").innerHTML = legendHTML().replace(/lg-ramp/g, "lg-ramp-2");

// ---- controls ----
function bind(id, fn) { const b = el(id); if (b) b.onclick = fn; }
const estop = () => { if (operator()) send({ type: "control", action: "estop" }); };
const release = () => { if (operator() && stopped()) send({ type: "control", action: "release" }); };
const togglePause = () => { if (operator()) send({ type: "control", action: state && state.paused ? "resume" : "pause" }); };
bind("estop", estop);
bind("release", release);
bind("pause", togglePause);
bind("undo", undo);
bind("redo", redo);
const clearTraces = () => { clearing = true; say("traces cleared"); };
bind("clear-trace", clearTraces);
for (const id of ["add-static", "add-moving", "remove"]) bind(id, () => setTool(id));
function setTolerance(v) { const t = el("tolerance"); if (t) { t.value = v; showSlider("tolerance"); } }
function showSlider(id) {
  const v = Number(el(id).value);
  el(`${id}-value`).textContent = id === "tolerance" ? `${v.toFixed(3).replace(/0$/, "")} m` : `${v.toFixed(1)} m/s`;
}
el("tolerance").oninput = () => showSlider("tolerance");
el("tolerance").onchange = (e) => send({ type: "set", tolerance_m: Number(e.target.value) });
el("speed").oninput = () => showSlider("speed");
el("speed").onchange = (e) => {
  const limits = {}; for (const id of selected) limits[id] = Number(e.target.value);
  if (!selected.size) say("select robots to set their speed limit", "warn"); else send({ type: "set", speed_limits_m_s: limits });
};
function nudge(id, dir) {
  const s = el(id); if (!s) return;
  dir > 0 ? s.stepUp() : s.stepDown();
  s.dispatchEvent(new Event("input")); s.dispatchEvent(new Event("change"));
}
// The help is a modal <dialog>: the page behind it is inert, Tab and Shift+Tab cycle through its
// controls, Escape closes it and focus goes back to the control that opened it.
const help = el("help");
let helpOpener = null;
function openHelp(open) {
  if (open === help.open) return;
  if (!open) { help.close(); return; }
  const at = document.activeElement;
  helpOpener = at && at !== document.body && !help.contains(at) ? at : el("help-btn");
  help.showModal();
  el("help-btn").setAttribute("aria-expanded", "true");
  el("help-close").focus();
}
help.addEventListener("close", () => {  // by Escape, the Close button, a click beside the card or `?`
  el("help-btn").setAttribute("aria-expanded", "false");
  const back = helpOpener && helpOpener.isConnected ? helpOpener : el("help-btn");
  helpOpener = null;
  back.focus();
});
help.addEventListener("keydown", (e) => {
  if (e.key !== "Tab") return;
  e.preventDefault();
  const stops = [...help.querySelectorAll("button, [href], input, summary, [tabindex]:not([tabindex='-1'])")]
    .filter((b) => !b.disabled && b.getClientRects().length);
  if (!stops.length) return;
  const i = stops.indexOf(document.activeElement), n = stops.length;
  stops[i < 0 ? (e.shiftKey ? n - 1 : 0) : (i + (e.shiftKey ? n - 1 : 1)) % n].focus();
});
bind("help-btn", () => openHelp(true));
bind("help-close", () => openHelp(false));
help.addEventListener("click", (e) => { if (e.target === help) openHelp(false); });
window.addEventListener("keydown", (e) => {
  const k = e.key, mod = e.ctrlKey || e.metaKey;
  if (e.code === "Space") { e.preventDefault(); estop(); return; }
  if (k === "Escape") { if (help.open) openHelp(false); else if (tool) setTool(null); else { selected.clear(); selectionChanged(); } return; }
  // The page behind the help is inert: only STOP and the help's own keys work while it is open.
  if (help.open && k !== "?" && k.toLowerCase() !== "h") return;
  if (mod && (k === "z" || k === "Z")) { e.preventDefault(); e.shiftKey ? redo() : undo(); return; }
  if (mod && (k === "y" || k === "Y")) { e.preventDefault(); redo(); return; }
  if (mod || e.altKey) return;
  if (e.target instanceof HTMLInputElement && k.startsWith("Arrow")) return;
  const lower = k.toLowerCase();
  if (k === "?" || lower === "h") { openHelp(!help.open); return; }
  if (lower === "c") { clearTraces(); return; }
  if (lower === "d") { const d = el("diag"); d.open = !d.open; return; }
  if (/^[1-9]$/.test(k) && world) {
    const r = world.robots[Number(k) - 1];
    if (r) { selected.has(r.id) ? selected.delete(r.id) : selected.add(r.id); selectionChanged(); }
    return;
  }
  if (!operator()) return;
  // Releasing the stop takes Shift+R, never a stray key.
  if (k === "R" && e.shiftKey) release();
  else if (lower === "p") togglePause();
  else if (lower === "o") setTool("add-static");
  else if (lower === "w") setTool("add-moving");
  else if (lower === "x" || k === "Delete") setTool("remove");
  else if (k === "[" || k === "]") nudge("tolerance", k === "]" ? 1 : -1);
  else if (k === "-" || k === "+" || k === "=") nudge("speed", k === "-" ? -1 : 1);
});

connect();
requestAnimationFrame(draw);
