// fingerdrive page: what changes on the screen with every state, drawn off the page's thread: the
// robots and walkers (layer-bots), in every frame in which one moves, and the wheel-speed plot.
// It runs in a worker, on the canvases the page hands over (transferControlToOffscreen): the worker
// draws and hands its frames to the compositor itself, so the page's thread does nothing for the
// robots between states and the robots glide at the display's frame rate while that thread is busy.
// (Moving an element per robot in every frame made the page's thread recompute styles, layers and
// a commit in every frame, and a plot drawn on the page cost it a canvas copy at 10 Hz.) Loaded in
// the page as well, for a browser that cannot draw a canvas in a worker: there app.js draws with the
// same painter in its own frames.
//
// Messages (app.js, `paint`), any of these keys:
//   canvas, plotCanvas        the canvases to draw on (to a worker, once)
//   view: {f, dpr, pw, ph}    the workspace's frame on the screen (app.js `frame()`, plain data)
//   ids: [...]                the robots' ids, in the order of `bots` (when they change)
//   bots: Float64Array        per robot BOT numbers: a glide from x, y, heading to x, y, heading (the
//                             heading unwrapped), its start t0 (ms since the epoch) and ms, then the
//                             status, selected, aimed (1 or 0) and the radius, m; then per walker
//                             WALKER: a glide from x, y to x, y, t0, ms, the radius and its heading
//                             (NaN: standing)
//   plotView: {cw, ch, dpr}   the plot's box, CSS px
//   plot: {id, vmax, samples, reset}  the plotted robot's wheel speeds [[t_s, right, left], ...]:
//                             all of the last PLOT_S (reset) or the ones new since the last
"use strict";
(function () {
  const STATUS_FILL = ["#6b7785", "#1f6fd1", "#0f8a80", "#1b1b1b", "#1a7f37"];
  const INK = "#1f2328", AMBER = "#f5a000";
  const FONT = "system-ui, 'DejaVu Sans', sans-serif";
  const BOT = 12, WALKER = 8, PLOT_S = 10, PLOT_MS = 100;
  const clamp = (x, a, b) => Math.max(a, Math.min(b, x));

  // As app.js: workspace metres to CSS px, and a heading to its angle on the screen.
  function toPx(f, x, y) {
    const w = f.w;
    if (f.rot) return [f.ox + (w.y_m + w.height_m - y) * f.s, f.oy + (w.x_m + w.width_m - x) * f.s];
    return [f.ox + (x - w.x_m) * f.s, f.H - f.oy - (y - w.y_m) * f.s];
  }
  const screenAngle = (f, h) => -h - (f.rot ? Math.PI / 2 : 0);
  // A glide {from, to, t0, ms} at time t: linear from `from` at t0 to `to` at t0 + ms.
  function glideAt(g, t) {
    const k = g.ms > 0 ? clamp((t - g.t0) / g.ms, 0, 1) : 1;
    return g.from.map((x, i) => x + (g.to[i] - x) * k);
  }
  const surface = () => (typeof OffscreenCanvas === "function" ? new OffscreenCanvas(1, 1) : document.createElement("canvas"));

  function makePainter(ctx, pctx, timeOrigin) {
    let view = null, ids = [], bots = new Float64Array(0), dirty = true, until = 0, drawn = [];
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
    function sprite(s, u, v) {
      ctx.drawImage(s.c, u + s.dx, v + s.dy, s.w, s.h);
      drawn.push([u + s.dx, v + s.dy, s.w, s.h]);
    }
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
      drawn.push([u - m, v - m, 2 * m, 2 * m]);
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
      sprite(nameSprite(id, view.dpr), u + rad + 4, v - rad - 14);
      if (blocked) sprite(tagSprite(view.dpr), u + rad + 3, v + rad - 2);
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
    function drawBots(t) {
      const dpr = view.dpr;
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      for (const [x, y, w, h] of drawn) ctx.clearRect(Math.floor(x * dpr) - 1, Math.floor(y * dpr) - 1, Math.ceil(w * dpr) + 3, Math.ceil(h * dpr) + 3);
      drawn = [];
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      let o = 0;
      for (const id of ids) { if (o + BOT > bots.length) break; robot(id, o, t); o += BOT; }
      for (; o + WALKER <= bots.length; o += WALKER) walker(o, t);
    }
    function blockedAny() { for (let o = 0; o < ids.length * BOT && o < bots.length; o += BOT) if (bots[o + 8] === 3) return true; return false; }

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
        if (m.view) {
          view = m.view;
          if (ctx.canvas.width !== view.pw || ctx.canvas.height !== view.ph) { ctx.canvas.width = view.pw; ctx.canvas.height = view.ph; }
          drawn = [[0, 0, view.pw / view.dpr, view.ph / view.dpr]];
          dirty = true;
        }
        if (m.ids) ids = m.ids;
        if (m.bots) {
          bots = m.bots; dirty = true; until = 0;
          for (let o = 0; o < ids.length * BOT && o + BOT <= bots.length; o += BOT) until = Math.max(until, bots[o + 6] + bots[o + 7]);
          for (let o = ids.length * BOT; o + WALKER <= bots.length; o += WALKER) until = Math.max(until, bots[o + 4] + bots[o + 5]);
          until -= timeOrigin;
        }
        if (m.plotView) { pview = m.plotView; pdirty = pnow = true; }
        if (m.plot) {
          const p = m.plot;
          if (p.reset) { plotId = p.id; vmax = p.vmax; h = p.samples.slice(); pnow = true; } else h.push(...p.samples);
          if (h.length) { const t1 = h[h.length - 1][0]; let i = 0; while (i < h.length && h[i][0] < t1 - PLOT_S) i++; if (i) h.splice(0, i); }
          pdirty = true;
        }
      },
      // Draw the frame at time t (this painter's clock): the robots if anything changed or moves, the
      // plot at most every PLOT_MS for new samples (at once for a new robot or size).
      frame(t) {
        if (view && (dirty || t <= until + 50 || blockedAny())) { dirty = false; drawBots(t); }
        if (pview && pctx && pdirty && (pnow || t - pat >= PLOT_MS)) { pdirty = pnow = false; pat = t; drawPlot(); }
      },
    };
  }

  self.makePainter = makePainter;
  self.glideAt = glideAt;
  if (typeof WorkerGlobalScope === "undefined" || !(self instanceof WorkerGlobalScope)) return;
  // In a worker: draw in the worker's own animation frames.
  let painter = null;
  const tick = typeof requestAnimationFrame === "function" ? (fn) => requestAnimationFrame(fn) : (fn) => setTimeout(() => fn(performance.now()), 16);
  self.onmessage = (e) => {
    const m = e.data;
    if (m.canvas) {
      painter = makePainter(m.canvas.getContext("2d"), m.plotCanvas ? m.plotCanvas.getContext("2d") : null, performance.timeOrigin);
      tick(function loop(t) { tick(loop); painter.frame(t); });
    }
    if (painter) painter.update(m);
  };
})();
