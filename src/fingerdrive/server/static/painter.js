// fingerdrive page: the workspace and everything on it, drawn off the page's thread, on one opaque
// canvas (layer-world): the ground (workspace, grid, map, obstacles, scale bar), the traces, the
// planned paths and their waypoints, the on-line paths, the waypoint handles, and on top the robots
// and walkers; and the wheel-speed plot.
// It runs in two workers, on the canvases the page hands over (transferControlToOffscreen), joined by
// a message port: one (makePainter) draws the robots on the world canvas in the worker's own animation
// frames and hands its frames to the compositor itself, so the page's thread does nothing for the
// drawing between states and the robots glide at the display's frame rate while that thread is busy;
// the other (makeUnder) draws all that lies under the robots when it changes, and the plot, and hands
// each `under` it composed to the first (an ImageBitmap, moved, not copied), so that no frame of the
// robots waits while the ground, traces or paths are drawn (which took longer than a frame on a busy
// machine, and dropped frames up to 10 times a second).
// (An element per robot moved in every frame made the page's thread recompute styles, layers and a
// commit in every frame; SVG layers for the traces and paths cost it styles and paint as they grew,
// and each layer over the workspace cost the display compositor a blend of its own in every frame.)
// Loaded in the page as well, for a browser that cannot draw a canvas in a worker: there app.js
// draws with the same two in its own frames.
//
// What is drawn is kept in bitmaps, so that a frame costs little: `ground` once per world and size;
// `traces` grown by the new points of each robot 4 times a second and drawn whole again at most once
// a second when old points went, and `base` (ground, traces at TRACE_ALPHA) with them; `plans` (base,
// the planned paths and their waypoints) when they change; `under` (plans, the on-line paths, handles)
// composed again when one of those changed (the on-line paths at most 10 times a second, and with the
// traces when those are drawn: each new `under` costs the robots' frame a copy of all of it); and in
// every frame in which a robot moves, `under` copied back where the robots were, and the robots drawn.
//
// Messages (app.js, `paint` and `onState`), any of these keys:
//   canvas, port              to the robots' worker, once: its canvas, and the port `under` comes by
//   plotCanvas, port          to makeUnder's worker, once: the plot's canvas, and the port to send by
//   under: {image, key}       (by the port) what lies under the robots, for the view of that key
//   world: {workspace, map, circles, polygons}   what the ground shows (when it changes)
//   view: {f, dpr, pw, ph, key}  the workspace's frame on the screen (app.js `frame()`, plain data)
//   state: text               a state message as the server sent it (docs/protocol.md; parsed, on
//                             the page): its poses grow the traces, its path_m are the on-line paths
//   forget: [id, ...]         robots whose on-line paths go (goal reached, route undone)
//   clearTraces: true         the traces start again
//   plan: {lines, dots}       the planned paths ([[x, y], ...] each) and their waypoints, m
//   handles: {round, ends}    the waypoint handles of the selected robots' routes, m
//   ids: [...]                the robots' ids, in the order of `bots` (when they change)
//   bots: Float64Array        per robot BOT numbers: a glide from x, y, heading to x, y, heading (the
//                             heading unwrapped), its start t0 (ms since the epoch) and ms, then the
//                             status, selected, aimed (1 or 0) and the radius, m; then per walker
//                             WALKER: a glide from x, y to x, y, t0, ms, the radius and its heading
//                             (NaN: standing)
//   plotView: {cw, ch, dpr}   the plot's box, CSS px
//   plot: {id, vmax, samples, reset}  the plotted robot's wheel speeds [[t_s, right, left], ...]:
//                             all of the last PLOT_S (reset) or the ones new since the last
//   record: true | false      start recording the frames drawn; on false, they are handed back
//                             (`onFrames`, a worker posts {frames}: ms since the epoch)
"use strict";
(function () {
  const STATUS_FILL = ["#6b7785", "#1f6fd1", "#0f8a80", "#1b1b1b", "#1a7f37"];
  const INK = "#1f2328", AMBER = "#f5a000", BG = "#e9ecef";  // BG: the page's (style.css --bg)
  const C = { obstacle: "#4a4f57", wall: "#3a3d42", grid: "#e4e7ea", planned: "#aab2bd", waypoint: "#5b6470",
              modified: "#c026d3", trace: "rgb(31, 111, 209)", handle: "#0b3d91", crossing: "#d1242f" };
  const FONT = "system-ui, 'DejaVu Sans', sans-serif";
  const BOT = 12, WALKER = 8, PLOT_S = 10, PLOT_MS = 100;
  // The traces: the last minute, at most 900 points, a point where a robot has gone 3 cm; drawn at
  // TRACE_ALPHA as one layer, so that where a trace crosses itself it does not darken.
  const TRACE_S = 60, TRACE_POINTS = 900, TRACE_STEP_M = 0.03, TRACE_ALPHA = 0.45;
  const TRACE_MS = 250, TRACE_WHOLE_MS = 1000, PATHS_MS = 100, STEP_MS = 16;
  const clamp = (x, a, b) => Math.max(a, Math.min(b, x));

  // As app.js: workspace metres to CSS px, and a heading to its angle on the screen.
  function toPx(f, x, y) {
    const w = f.w;
    if (f.rot) return [f.ox + (w.y_m + w.height_m - y) * f.s, f.oy + (w.x_m + w.width_m - x) * f.s];
    return [f.ox + (x - w.x_m) * f.s, f.H - f.oy - (y - w.y_m) * f.s];
  }
  const screenAngle = (f, h) => -h - (f.rot ? Math.PI / 2 : 0);
  function box(f, xa, ya, xb, yb) {  // the screen rectangle of a workspace rectangle
    const [u0, v0] = toPx(f, xa, ya), [u1, v1] = toPx(f, xb, yb);
    return [Math.min(u0, u1), Math.min(v0, v1), Math.abs(u1 - u0), Math.abs(v1 - v0)];
  }
  // A glide {from, to, t0, ms} at time t: linear from `from` at t0 to `to` at t0 + ms.
  function glideAt(g, t) {
    const k = g.ms > 0 ? clamp((t - g.t0) / g.ms, 0, 1) : 1;
    return g.from.map((x, i) => x + (g.to[i] - x) * k);
  }
  const surface = () => (typeof OffscreenCanvas === "function" ? new OffscreenCanvas(1, 1) : document.createElement("canvas"));
  // Polylines [[x, y], ...] as one path on c.
  function lines(c, f, pls) {
    c.beginPath();
    for (const pts of pls) {
      if (!pts || pts.length < 2) continue;
      pts.forEach((p, i) => { const [u, v] = toPx(f, p[0], p[1]); i ? c.lineTo(u, v) : c.moveTo(u, v); });
    }
  }

  // The robots and walkers, drawn in every frame in which one moves over `under`, the image of all that
  // lies under them, which makeUnder hands over (`under: {image, key}`) whenever it changed.
  function makePainter(ctx, timeOrigin, onFrames) {
    let view = null, ids = [], bots = new Float64Array(0), dirty = true, until = 0, drawn = [];
    let under = null, whole = false, pending = null, recorded = null;
    const labels = [], tags = [];  // a frame's names and BLOCKED tags: [sprite, u, v]
    const sprites = new Map();  // text -> a bitmap of it (text is dear to draw in every frame)
    // A robot's name: bold 12 px ink with a white halo; its top left at (0, 0).
    function nameSprite(text, dpr) {
      const key = `n:${text}@${dpr}`;
      if (sprites.has(key)) return sprites.get(key);
      const c = surface(), x = c.getContext("2d"), font = `700 12px ${FONT}`;
      x.font = font;
      const w = Math.ceil(x.measureText(text).width) + 6, h = 18;
      c.width = Math.ceil(w * dpr); c.height = Math.ceil(h * dpr);
      x.scale(dpr, dpr); x.font = font; x.textBaseline = "top"; x.lineJoin = "round";
      x.lineWidth = 3.5; x.strokeStyle = "rgba(255, 255, 255, 0.95)"; x.strokeText(text, 3, 3);
      x.fillStyle = INK; x.fillText(text, 3, 3);
      const s = { c, w, h, dx: -3, dy: -3 };
      sprites.set(key, s);
      return s;
    }
    // The BLOCKED tag: bold 11 px on amber, padding 3 px 5 px, rounded.
    function tagSprite(dpr) {
      const key = `t@${dpr}`;
      if (sprites.has(key)) return sprites.get(key);
      const c = surface(), x = c.getContext("2d"), font = `700 11px ${FONT}`;
      x.font = font;
      const w = Math.ceil(x.measureText("BLOCKED").width) + 10, h = 17;
      c.width = Math.ceil(w * dpr); c.height = Math.ceil(h * dpr);
      x.scale(dpr, dpr); x.fillStyle = AMBER; x.beginPath(); x.roundRect(0, 0, w, h, 8); x.fill();
      x.font = font; x.textBaseline = "middle"; x.fillStyle = "#111"; x.fillText("BLOCKED", 5, h / 2 + 0.5);
      const s = { c, w, h, dx: 0, dy: 0 };
      sprites.set(key, s);
      return s;
    }
    const sprite = (s, u, v) => ctx.drawImage(s.c, u + s.dx, v + s.dy, s.w, s.h);
    function ring(u, v, r, width, colour, dash) {
      ctx.beginPath(); ctx.arc(u, v, r, 0, 2 * Math.PI);
      ctx.lineWidth = width; ctx.strokeStyle = colour;
      if (dash) ctx.setLineDash(dash);
      ctx.stroke();
      if (dash) ctx.setLineDash([]);
    }
    // The glide at offset o of `bots`, of n coordinates, at time t.
    function at(o, n, t) {
      const t0 = bots[o + 2 * n] - timeOrigin, ms = bots[o + 2 * n + 1], k = ms > 0 ? clamp((t - t0) / ms, 0, 1) : 1, p = [];
      for (let i = 0; i < n; i++) p.push(bots[o + i] + (bots[o + n + i] - bots[o + i]) * k);
      return p;
    }
    // A robot as the legend shows it: its body by status with its heading, a ring when selected, a
    // dashed halo when a stroke being drawn is for it, a pulsing amber ring and a tag when blocked.
    function robot(id, o, t) {
      const f = view.f, p = at(o, 3, t), [u, v] = toPx(f, p[0], p[1]), a = screenAngle(f, p[2]);
      const status = bots[o + 8], rad = bots[o + 11] * f.s, m = rad + 12;
      if (bots[o + 10]) {  // aimed
        ctx.beginPath(); ctx.arc(u, v, rad + 9, 0, 2 * Math.PI); ctx.fillStyle = "rgba(11, 61, 145, 0.18)"; ctx.fill();
        ring(u, v, rad + 9, 2.5, "#0b3d91", [5, 3]);
      }
      const blocked = status === 3;
      if (blocked) {  // 1.1 s out, 1.1 s back, eased: scale 0.8 to 1, opacity 0.5 to 1
        const x = (t / 1100) % 2, e = 0.5 - 0.5 * Math.cos(Math.PI * (x < 1 ? x : 2 - x)), k = 0.8 + 0.2 * e;
        ring(u, v, (rad + 9) * k, 3 * k, `rgba(245, 160, 0, ${(0.5 + 0.5 * e).toFixed(3)})`);
      }
      const bw = blocked ? 3.5 : 1.5;
      ctx.beginPath(); ctx.arc(u, v, rad, 0, 2 * Math.PI); ctx.fillStyle = STATUS_FILL[status] || STATUS_FILL[1]; ctx.fill();
      ring(u, v, Math.max(rad - bw / 2, 0.5), bw, blocked ? AMBER : "#0d1117");
      const c = Math.cos(a), s = Math.sin(a), k = Math.max(rad - 1.25, 0);
      ctx.beginPath(); ctx.moveTo(u, v); ctx.lineTo(u + c * k, v + s * k);
      ctx.lineWidth = 2.5; ctx.lineCap = "round"; ctx.strokeStyle = blocked ? AMBER : "#fff"; ctx.stroke();
      if (bots[o + 9]) { ring(u, v, rad + 4, 3, "#111"); ring(u, v, rad + 6.25, 1.5, "#fff"); }  // selected
      // Its name, and its tag when blocked, over every robot's body (drawn after all bodies).
      const name = nameSprite(id, view.dpr), nu = u + rad + 4, nv = v - rad - 14;
      labels.push([name, nu, nv]);
      let x1 = Math.max(u + m, nu + name.dx + name.w), y1 = v + m;
      if (blocked) { const tag = tagSprite(view.dpr); tags.push([tag, u + rad + 3, v + rad - 2]); x1 = Math.max(x1, u + rad + 3 + tag.w); y1 = Math.max(y1, v + rad - 2 + tag.h); }
      // One box for all it drew, to be drawn over with `under` in the next frame (one copy a robot).
      const y0 = Math.min(v - m, nv + name.dy);
      drawn.push([u - m, y0, x1 - u + m, y1 - y0]);
    }
    function walker(o, t) {
      const f = view.f, p = at(o, 2, t), [u, v] = toPx(f, p[0], p[1]), rad = bots[o + 6] * f.s, dir = bots[o + 7];
      drawn.push([u - rad - 2, v - rad - 2, 2 * rad + 4, 2 * rad + 4]);
      ctx.beginPath(); ctx.arc(u, v, rad, 0, 2 * Math.PI); ctx.fillStyle = "#d62728"; ctx.fill();
      ring(u, v, Math.max(rad - 0.75, 0.5), 1.5, "#7a1010");
      if (Number.isNaN(dir)) return;
      const a = screenAngle(f, dir), c = Math.cos(a), s = Math.sin(a);  // its heading, as a white chevron
      const pt = (x, y) => [u + (c * x - s * y) * rad, v + (s * x + c * y) * rad];
      ctx.beginPath(); ctx.moveTo(...pt(0.55, 0)); ctx.lineTo(...pt(-0.4, 0.36)); ctx.lineTo(...pt(-0.4, -0.36));
      ctx.closePath(); ctx.fillStyle = "#fff"; ctx.fill();
    }

    function drawBots(t, whole) {
      const dpr = view.dpr, W = ctx.canvas.width, H = ctx.canvas.height;
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      if (whole) ctx.drawImage(under, 0, 0);
      else {
        for (const [x, y, w, h] of drawn) {  // `under` again where the robots were
          const x0 = clamp(Math.floor(x * dpr) - 1, 0, W), y0 = clamp(Math.floor(y * dpr) - 1, 0, H);
          const x1 = clamp(Math.ceil((x + w) * dpr) + 2, 0, W), y1 = clamp(Math.ceil((y + h) * dpr) + 2, 0, H);
          if (x1 > x0 && y1 > y0) ctx.drawImage(under, x0, y0, x1 - x0, y1 - y0, x0, y0, x1 - x0, y1 - y0);
        }
      }
      drawn = [];
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      let o = 0;
      labels.length = tags.length = 0;
      for (const id of ids) { if (o + BOT > bots.length) break; robot(id, o, t); o += BOT; }
      for (; o + WALKER <= bots.length; o += WALKER) walker(o, t);
      for (const [s, u, v] of labels) sprite(s, u, v);
      for (const [s, u, v] of tags) sprite(s, u, v);  // a BLOCKED tag stays readable over a name
      if (recorded) recorded.push(t + timeOrigin);
    }
    function blockedAny() { for (let o = 0; o < ids.length * BOT && o < bots.length; o += BOT) if (bots[o + 8] === 3) return true; return false; }

    // A view takes effect with the first `under` drawn for it (until then the old frame stays, scaled),
    // so that the robots are never drawn over an image of another size; an `under` for a view not come
    // yet waits for it (`early`).
    let early = null;
    const drop = (image) => { if (image && image !== under && image.close) image.close(); };
    function take(image, key) {
      if (pending && pending.key === key) {
        view = pending; pending = null;
        if (ctx.canvas.width !== view.pw || ctx.canvas.height !== view.ph) { ctx.canvas.width = view.pw; ctx.canvas.height = view.ph; }
      } else if (!view || view.key !== key) {
        if (early) drop(early.image);
        early = { image, key };
        return;
      }
      if (early && early.image !== image) drop(early.image);
      early = null;
      if (under !== image) { const old = under; under = image; drop(old); }
      whole = true;
    }
    return {
      update(m) {
        if (m.view) { pending = m.view; if (early && early.key === pending.key) take(early.image, early.key); }
        if (m.under) take(m.under.image, m.under.key);
        if (m.ids) ids = m.ids;
        if (m.bots) {
          bots = m.bots; dirty = true; until = 0;
          for (let o = 0; o < ids.length * BOT && o + BOT <= bots.length; o += BOT) until = Math.max(until, bots[o + 6] + bots[o + 7]);
          for (let o = ids.length * BOT; o + WALKER <= bots.length; o += WALKER) until = Math.max(until, bots[o + 4] + bots[o + 5]);
          until -= timeOrigin;
        }
        if (m.record === true) recorded = [];
        if (m.record === false && recorded) { const r = recorded; recorded = null; if (onFrames) onFrames(r); }
      },
      // Draw the frame at time t (this painter's clock): all of it over a new `under`, else the robots
      // if anything changed or moves.
      frame(t) {
        if (!view || !under) return;
        if (whole || dirty || t <= until + 50 || blockedAny()) { drawBots(t, whole); dirty = whole = false; }
      },
    };
  }

  // All that lies under the robots, in `under`: the ground (`ground`, once per world and size), the
  // traces (`traceLayer`: grown by the new points of each robot 4 times a second, drawn whole again at
  // most once a second when old points went) with the ground in `base`, the planned paths over it in
  // `plans`, and over those the on-line paths and handles; each composed again when what it shows
  // changed (the on-line paths at most 10 times a second, and with the traces when those are drawn),
  // and `under` handed to onUnder(under, view key). And the wheel plot.
  function makeUnder(pctx, onUnder) {
    let view = null, world = null;
    const ground = surface(), traceLayer = surface(), base = surface(), plans = surface(), under = surface();
    let groundDirty = true, baseDirty = true, plansDirty = true, underDirty = true, traceWhole = true, tracesStale = false, traceAt = -1e9, wholeAt = -1e9;
    let pathsStale = false, pathsAt = -1e9;
    const traces = new Map();    // robot id -> {p: [[x, y, t_s], ...], gone: points dropped, drawn: points drawn (both since the first)}
    const modified = new Map();  // robot id -> its on-line path_m
    let plan = { lines: [], dots: [] }, handles = { round: [], ends: [] };
    // ---- what lies under the robots ----
    function label(c, text, u, v) {
      c.font = `600 12px ${FONT}`; c.lineJoin = "round";
      c.lineWidth = 3.5; c.strokeStyle = "rgba(255, 255, 255, 0.92)"; c.strokeText(text, u, v);
      c.fillStyle = INK; c.fillText(text, u, v);
    }
    // The page's background, the workspace, grid, map, obstacles and the 1 m scale bar.
    function drawGround() {
      const c = ground.getContext("2d"), f = view.f, dpr = view.dpr;
      c.setTransform(1, 0, 0, 1, 0, 0);
      c.fillStyle = BG; c.fillRect(0, 0, ground.width, ground.height);
      c.setTransform(dpr, 0, 0, dpr, 0, 0);
      const w = world.workspace, x1 = w.x_m + w.width_m, y1 = w.y_m + w.height_m;
      const wsBox = box(f, w.x_m, w.y_m, x1, y1);
      c.fillStyle = "#fff"; c.fillRect(...wsBox);
      // The grid goes under the map, so walls stay solid.
      const grid = [];
      for (let x = Math.ceil(w.x_m); x <= x1; x++) grid.push([[x, w.y_m], [x, y1]]);
      for (let y = Math.ceil(w.y_m); y <= y1; y++) grid.push([[w.x_m, y], [x1, y]]);
      lines(c, f, grid); c.strokeStyle = C.grid; c.lineWidth = 1; c.stroke();
      if (world.map) {
        const m = world.map, r = m.resolution_m;
        c.fillStyle = C.wall;
        for (const [row, col, len] of m.runs) {
          const xa = m.origin_m[0] + col * r, ya = m.origin_m[1] + (m.rows - row - 1) * r;
          const [u, v, bw, bh] = box(f, xa, ya, xa + len * r, ya + r);
          const x0 = Math.round(u * dpr) / dpr, y0 = Math.round(v * dpr) / dpr;  // whole device pixels: no seams
          c.fillRect(x0, y0, Math.round((u + bw) * dpr) / dpr - x0, Math.round((v + bh) * dpr) / dpr - y0);
        }
      }
      c.fillStyle = C.obstacle;
      for (const o of world.circles) { const [u, v] = toPx(f, o.center_m[0], o.center_m[1]); c.beginPath(); c.arc(u, v, o.radius_m * f.s, 0, 2 * Math.PI); c.fill(); }
      for (const poly of world.polygons) { c.beginPath(); poly.forEach((p, i) => { const [u, v] = toPx(f, p[0], p[1]); i ? c.lineTo(u, v) : c.moveTo(u, v); }); c.closePath(); c.fill(); }
      c.strokeStyle = "#57606a"; c.lineWidth = 1.5; c.strokeRect(...wsBox);
      // Scale bar, 1 m, level on the screen at the workspace's lower left, its label clear above it.
      const bx = wsBox[0] + 12, by = wsBox[1] + wsBox[3] - 14;
      c.strokeStyle = INK; c.lineWidth = 4; c.lineCap = "butt"; c.beginPath(); c.moveTo(bx, by); c.lineTo(bx + f.s, by); c.stroke();
      c.lineWidth = 2; c.beginPath(); c.moveTo(bx, by - 6); c.lineTo(bx, by + 3); c.moveTo(bx + f.s, by - 6); c.lineTo(bx + f.s, by + 3); c.stroke();
      c.textAlign = "center"; label(c, "1 m", bx + f.s / 2, by - 9); c.textAlign = "start";
    }
    // A state's poses and on-line paths.
    function takeState(s) {
      for (const r of s.robots) {
        let t = traces.get(r.id);
        if (!t) traces.set(r.id, (t = { p: [], gone: 0, drawn: 0, dropped: false }));
        const last = t.p[t.p.length - 1];
        if (!last || Math.hypot(last[0] - r.pose[0], last[1] - r.pose[1]) > TRACE_STEP_M) { t.p.push([r.pose[0], r.pose[1], s.time_s]); tracesStale = true; }
        while (t.p.length > TRACE_POINTS || (t.p.length && t.p[0][2] < s.time_s - TRACE_S)) { t.p.shift(); t.gone++; t.dropped = true; }
        if (r.path_m) { modified.set(r.id, r.path_m); pathsStale = true; }
        if (r.status !== 1 && r.status !== 2 && modified.delete(r.id)) pathsStale = true;
      }
    }
    // The traces: the points not drawn yet, joined to the last drawn; or all (`whole`).
    function drawTraces(whole) {
      const c = traceLayer.getContext("2d"), f = view.f, dpr = view.dpr;
      c.setTransform(1, 0, 0, 1, 0, 0);
      if (whole) c.clearRect(0, 0, traceLayer.width, traceLayer.height);
      c.setTransform(dpr, 0, 0, dpr, 0, 0);
      c.beginPath();
      for (const t of traces.values()) {
        const i0 = whole ? 0 : Math.max(0, t.drawn - t.gone - 1);
        for (let i = i0; i < t.p.length && t.p.length - i0 > 1; i++) { const [u, v] = toPx(f, t.p[i][0], t.p[i][1]); i > i0 ? c.lineTo(u, v) : c.moveTo(u, v); }
        t.drawn = t.gone + t.p.length;
        if (whole) t.dropped = false;
      }
      c.strokeStyle = C.trace; c.lineWidth = 2.5; c.lineCap = "round"; c.lineJoin = "round"; c.stroke();
    }
    function composeBase() {  // the ground and the traces at TRACE_ALPHA
      const c = base.getContext("2d", { alpha: false });
      c.setTransform(1, 0, 0, 1, 0, 0);
      c.drawImage(ground, 0, 0);
      c.globalAlpha = TRACE_ALPHA; c.drawImage(traceLayer, 0, 0); c.globalAlpha = 1;
    }
    function composePlans() {  // base and the planned paths with their waypoints
      const c = plans.getContext("2d", { alpha: false }), f = view.f, dpr = view.dpr;
      c.setTransform(1, 0, 0, 1, 0, 0);
      c.drawImage(base, 0, 0);
      c.setTransform(dpr, 0, 0, dpr, 0, 0);
      c.lineCap = "round"; c.lineJoin = "round";
      lines(c, f, plan.lines); c.strokeStyle = C.planned; c.lineWidth = 5; c.stroke();
      c.beginPath();
      for (const q of plan.dots) { const [u, v] = toPx(f, q[0], q[1]); c.moveTo(u + 3, v); c.arc(u, v, 3, 0, 2 * Math.PI); }
      c.fillStyle = C.waypoint; c.fill();
    }
    function composeUnder() {  // plans and over them the on-line paths, what no way goes round, the handles
      const c = under.getContext("2d", { alpha: false }), f = view.f, dpr = view.dpr;
      c.setTransform(1, 0, 0, 1, 0, 0);
      c.drawImage(plans, 0, 0);
      c.setTransform(dpr, 0, 0, dpr, 0, 0);
      c.lineCap = "round"; c.lineJoin = "round";
      lines(c, f, modified.values()); c.strokeStyle = C.modified; c.lineWidth = 2.5; c.stroke();
      // What crosses a static obstacle with no way round (the robot stops there): red, dashed, on top.
      lines(c, f, plan.crossings || []); c.strokeStyle = "#fff"; c.lineWidth = 9; c.stroke();
      c.setLineDash([5, 4]); c.strokeStyle = C.crossing; c.lineWidth = 6; c.stroke(); c.setLineDash([]);
      c.beginPath();
      for (const q of handles.round) { const [u, v] = toPx(f, q[0], q[1]); c.moveTo(u + 7, v); c.arc(u, v, 7, 0, 2 * Math.PI); }
      for (const q of handles.ends) { const [u, v] = toPx(f, q[0], q[1]); c.rect(u - 7, v - 7, 14, 14); }
      c.fillStyle = "#fff"; c.fill(); c.strokeStyle = C.handle; c.lineWidth = 2.5; c.stroke();
    }
    // ---- the plot: right and left wheel speeds of the robot it is for, over the last PLOT_S ----
    let pview = null, plotId = null, vmax = 1.6, h = [], pdirty = true, pnow = false, pat = -1e9, axes = null, axesKey = "";
    // Its frame, axes and their labels, drawn once per size and speed limit (text is dear to draw).
    function plotAxes(pw, ph, dpr, y, L, R) {
      const key = `${pw}x${ph}@${dpr}:${vmax}`;
      if (key === axesKey) return axes;
      axesKey = key;
      axes = axes || surface();
      axes.width = pw; axes.height = ph;
      const c = axes.getContext("2d"), cw = pw / dpr, ch = ph / dpr;
      c.setTransform(dpr, 0, 0, dpr, 0, 0);
      c.font = `11px ${FONT}`;
      c.strokeStyle = "#d0d7de"; c.lineWidth = 1; c.strokeRect(L + 0.5, 0.5, cw - L - R - 1, ch - 1);
      c.beginPath(); c.moveTo(L, y(0)); c.lineTo(cw - R, y(0)); c.stroke();
      c.setLineDash([4, 3]); c.strokeStyle = "#8c959f";
      c.beginPath(); c.moveTo(L, y(vmax)); c.lineTo(cw - R, y(vmax)); c.moveTo(L, y(-vmax)); c.lineTo(cw - R, y(-vmax)); c.stroke();
      c.setLineDash([]);
      c.fillStyle = "#57606a"; c.textAlign = "right"; c.textBaseline = "middle";
      c.fillText(`+${vmax}`, L - 4, y(vmax)); c.fillText("0", L - 4, y(0)); c.fillText(`−${vmax}`, L - 4, y(-vmax));
      return axes;
    }
    function drawPlot() {
      const { cw, ch, dpr } = pview, pw = Math.round(cw * dpr), ph = Math.round(ch * dpr), w = pctx;
      if (!cw || !ch) return;
      if (w.canvas.width !== pw || w.canvas.height !== ph) { w.canvas.width = pw; w.canvas.height = ph; }
      w.setTransform(dpr, 0, 0, dpr, 0, 0);
      w.clearRect(0, 0, cw, ch);
      w.font = `11px ${FONT}`;
      if (!plotId || h.length < 2) {
        w.fillStyle = "#57606a"; w.textBaseline = "middle";
        w.fillText(plotId ? "waiting for data…" : "Select a robot to see its wheel speeds.", 6, ch / 2);
        w.textBaseline = "alphabetic";
        w.strokeStyle = "#d0d7de"; w.lineWidth = 1; w.strokeRect(0.5, 0.5, cw - 1, ch - 1);
        return;
      }
      const t1 = h[h.length - 1][0], L = 34, R = 4, T = 6, B = 6;
      const y = (v) => T + (1 - (v + vmax) / (2 * vmax)) * (ch - T - B), x = (t) => L + (1 - (t1 - t) / PLOT_S) * (cw - L - R);
      w.setTransform(1, 0, 0, 1, 0, 0);
      w.drawImage(plotAxes(pw, ph, dpr, y, L, R), 0, 0);
      w.setTransform(dpr, 0, 0, dpr, 0, 0);
      w.save(); w.beginPath(); w.rect(L, 0, cw - L - R, ch); w.clip();
      [["#1f6fd1", 1], ["#b35900", 2]].forEach(([c, k]) => {
        w.strokeStyle = c; w.lineWidth = 1.75; w.lineJoin = "round"; w.beginPath();
        h.forEach((p, i) => (i ? w.lineTo(x(p[0]), y(p[k])) : w.moveTo(x(p[0]), y(p[k])))); w.stroke();
      });
      w.restore();
    }

    return {
      update(m) {
        if (m.world) { world = m.world; groundDirty = true; }
        if (m.view) {
          view = m.view;
          for (const c of [ground, traceLayer, base, plans, under]) if (c.width !== view.pw || c.height !== view.ph) { c.width = view.pw; c.height = view.ph; }
          groundDirty = traceWhole = true;
        }
        if (m.state) takeState(typeof m.state === "string" ? JSON.parse(m.state) : m.state);
        if (m.forget) for (const id of m.forget) if (modified.delete(id)) pathsStale = true;
        if (m.clearTraces) { traces.clear(); traceWhole = true; }
        if (m.plan) { plan = m.plan; plansDirty = true; }
        if (m.handles) { handles = m.handles; underDirty = true; }
        if (m.plotView) { pview = m.plotView; pdirty = pnow = true; }
        if (m.plot) {
          const p = m.plot;
          if (p.reset) { plotId = p.id; vmax = p.vmax; h = p.samples.slice(); pnow = true; } else h.push(...p.samples);
          if (h.length) { const t1 = h[h.length - 1][0]; let i = 0; while (i < h.length && h[i][0] < t1 - PLOT_S) i++; if (i) h.splice(0, i); }
          pdirty = true;
        }
      },
      // At time t: what changed drawn again (see above), `under` handed over if it was; the plot at most
      // every PLOT_MS for new samples (at once for a new robot or size).
      step(t) {
        if (view && world && view.pw && view.ph) {
          if (groundDirty) { groundDirty = false; drawGround(); baseDirty = true; }
          const dropped = [...traces.values()].some((q) => q.dropped);
          if (traceWhole || (tracesStale && t - traceAt >= TRACE_MS) || (dropped && t - wholeAt >= TRACE_WHOLE_MS && t - traceAt >= TRACE_MS)) {
            const all = traceWhole || (dropped && t - wholeAt >= TRACE_WHOLE_MS);
            drawTraces(all);
            if (all) wholeAt = t;
            traceWhole = tracesStale = false; traceAt = t; baseDirty = true;
            if (pathsStale) { pathsStale = false; pathsAt = t; }  // `under` shows the paths as they are now
          } else if (pathsStale && t - pathsAt >= PATHS_MS) { pathsStale = false; pathsAt = t; underDirty = true; }
          if (baseDirty) { baseDirty = false; composeBase(); plansDirty = true; }
          if (plansDirty) { plansDirty = false; composePlans(); underDirty = true; }
          if (underDirty) { underDirty = false; composeUnder(); onUnder(under, view.key); }
        }
        if (pview && pctx && pdirty && (pnow || t - pat >= PLOT_MS)) { pdirty = pnow = false; pat = t; drawPlot(); }
      },
    };
  }

  // The canvas the world is drawn on: opaque, so that the compositor blends nothing under it.
  const worldContext = (canvas) => canvas.getContext("2d", { alpha: false });
  self.makePainter = makePainter;
  self.makeUnder = makeUnder;
  self.worldContext = worldContext;
  self.glideAt = glideAt;
  if (typeof WorkerGlobalScope === "undefined" || !(self instanceof WorkerGlobalScope)) return;
  // In a worker, one of two (app.js), joined by a message port: the robots' painter, on the world
  // canvas in the worker's own animation frames; or makeUnder, with the plot's canvas, every STEP_MS,
  // which hands each `under` it composed to the painter through the port (an ImageBitmap, moved, not
  // copied). So a frame of the robots never waits for the ground, traces or paths to be drawn.
  let painter = null, below = null;
  const tick = typeof requestAnimationFrame === "function" ? (fn) => requestAnimationFrame(fn) : (fn) => setTimeout(() => fn(performance.now()), 16);
  self.onmessage = (e) => {
    const m = e.data;
    if (m.canvas) {
      painter = makePainter(worldContext(m.canvas), performance.timeOrigin, (frames) => self.postMessage({ frames }));
      m.port.onmessage = (ev) => painter.update(ev.data);
      tick(function loop(t) { tick(loop); painter.frame(t); });
    } else if (m.port) {
      below = makeUnder(m.plotCanvas ? m.plotCanvas.getContext("2d") : null, (c, key) => {
        const image = c.transferToImageBitmap();
        m.port.postMessage({ under: { image, key } }, [image]);
      });
      setInterval(() => below.step(performance.now()), STEP_MS);
    }
    if (painter) painter.update(m);
    if (below) below.update(m);
  };
})();
