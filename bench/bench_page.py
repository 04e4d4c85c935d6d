"""The page in headless Chromium (Debian's), driven with genuine touch (CDP ``Input.dispatchTouchEvent``):
finger lift to the robot moving, the frame rates with 20 robots under 4x CPU throttling, and an edited
route's lift to its ``plan``. Every time but the display's is the page's own ``performance.now()``,
recorded by the page (``metrics`` in ``app.js``): the ``pointerup`` of the lift, the first ``state`` in
which a robot of the stroke has moved, the ``plan`` of an edit, the page thread's
``requestAnimationFrame`` timestamps and the frames the painter (a worker) drew. The frames the display
showed are its compositor's, ``Display::DrawAndSwap`` in a CDP trace of the ``viz`` category.

    cd bench && ../.venv/bin/python -c "import bench_page; print(bench_page.run())"
"""

from __future__ import annotations

import functools
import json
import os
import shutil
import socket
import threading
import time

import numpy as np
import uvicorn
from playwright.sync_api import sync_playwright

from common import table
from fingerdrive.cli import _with_robots
from fingerdrive.io.scenario import load_scenario
from fingerdrive.server.app import Server, Tokens, uvicorn_config
from fingerdrive.server.session import Session

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]  # fmt: skip
PHONE = {
    "viewport": {"width": 390, "height": 844},
    "device_scale_factor": 3,
    "has_touch": True,
    "is_mobile": True,
}
DESKTOP = {"viewport": {"width": 1440, "height": 900}, "device_scale_factor": 1}
STROKES = 20
EDITS = 15
FRAME_WINDOW_S = 5.0
CPU_THROTTLE = 4
TARGET_LIFT_MS = 50.0
TARGET_FPS = 60.0
LANES = {"r1": 2.0, "r2": 5.0, "r3": 8.0}  # serve_default's robots, each on a lane clear of obstacles


def _start(scenario) -> tuple[Server, uvicorn.Server, str]:
    server = Server(functools.partial(Session, scenario), Tokens(operator="op", viewer="view"))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    uv = uvicorn.Server(uvicorn_config(server, "127.0.0.1", port))
    threading.Thread(target=uv.run, daemon=True).start()
    deadline = time.monotonic() + 10
    while not uv.started and time.monotonic() < deadline:
        time.sleep(0.02)
    return server, uv, f"http://127.0.0.1:{port}/?token=op"


def _open(browser, url, options):
    page = browser.new_context(**options).new_page()
    page.goto(url)
    page.wait_for_function("state !== null && role === 'operator'", timeout=15_000)
    return page


def _px(page, x, y):
    return page.evaluate(
        "([x, y]) => { const p = toPx(frame(), x, y), b = canvas.getBoundingClientRect();"
        " return [p[0] + b.left, p[1] + b.top]; }",
        [x, y],
    )


def _touch(page, points):
    cdp = page.context.new_cdp_session(page)
    cdp.send(
        "Input.dispatchTouchEvent",
        {"type": "touchStart", "touchPoints": [{"x": points[0][0], "y": points[0][1]}]},
    )
    for x, y in points[1:]:
        cdp.send("Input.dispatchTouchEvent", {"type": "touchMove", "touchPoints": [{"x": x, "y": y}]})
    cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})
    cdp.detach()


def _line(a, b, n):
    return [(a[0] + (b[0] - a[0]) * i / n, a[1] + (b[1] - a[1]) * i / n) for i in range(n + 1)]


def _at_rest(page, robot):
    return page.evaluate(
        "(id) => { const r = byId.get(id);"
        " return r && Math.abs(r.wheels_m_s[0]) + Math.abs(r.wheels_m_s[1]) < 0.01; }",
        robot,
    )


def _lift_to_motion(page) -> tuple[list[float], list[float]]:
    """Short touch strokes from a robot at rest, 2 m along its lane, to and fro; each robot is stopped
    (undo) and left to come to rest before its next stroke."""
    out, turning = [], []
    for i in range(STROKES):
        robot = f"r{i % 3 + 1}"
        deadline = time.monotonic() + 10
        while not _at_rest(page, robot) and time.monotonic() < deadline:
            page.wait_for_timeout(50)
        x, _, _ = page.evaluate(f"byId.get('{robot}').pose")
        to = x + 2.0 if x < 7.0 else x - 2.0
        n = page.evaluate("metrics.lifts.length")
        _touch(page, _line(_px(page, x, LANES[robot]), _px(page, to, LANES[robot]), 4))
        page.wait_for_function(
            f"metrics.lifts.length > {n} && metrics.lifts[metrics.lifts.length - 1].moved > 0", timeout=10_000
        )
        moved, turned = page.evaluate(
            "(() => { const l = metrics.lifts.at(-1); return [l.moved - l.up, l.turning - l.up]; })()"
        )
        out.append(moved)
        turning.append(turned)
        page.wait_for_timeout(400)
        page.evaluate(f"send({{type: 'control', action: 'undo', robot: '{robot}'}})")
    return out, turning


def _edit_to_plan(page) -> list[float]:
    """A route with a corner for r1 (paused, so it waits); its first waypoint ahead dragged 1 m and back,
    by touch, again and again."""
    page.evaluate("send({type: 'control', action: 'pause'})")
    page.wait_for_function("state.paused")
    deadline = time.monotonic() + 10
    while not _at_rest(page, "r1") and time.monotonic() < deadline:
        page.wait_for_timeout(50)
    x, y, _ = page.evaluate("byId.get('r1').pose")
    cx = x + 3.0 if x < 8.0 else x - 3.0
    corner = _px(page, cx, y)
    _touch(page, _line(_px(page, x, y), corner, 4) + _line(corner, _px(page, cx, y + 3.0), 4)[1:])
    page.wait_for_function("planned.has('r1') && planned.get('r1').waypoints_m.length >= 3", timeout=10_000)
    _touch(page, [_px(page, x, y)])
    page.wait_for_function("selected.has('r1')")
    out = []
    for i in range(EDITS):
        wx, wy = page.evaluate("planned.get('r1').waypoints_m[segmentOf('r1') + 1]")
        dy = 1.0 if i % 2 == 0 else -1.0
        n = page.evaluate("metrics.edits.length")
        _touch(page, _line(_px(page, wx, wy), _px(page, wx, wy + dy), 4))
        page.wait_for_function(f"metrics.edits.length > {n}", timeout=10_000)
        out.append(
            page.evaluate(
                "(() => { const e = metrics.edits[metrics.edits.length - 1]; return e.plan - e.up; })()"
            )
        )
        page.wait_for_timeout(300)
    page.evaluate("send({type: 'control', action: 'resume'})")
    return out


def _rates(t) -> dict[str, float]:
    """Frame times (ms): frames per second, the median, 95th percentile and longest interval, ms, and
    the intervals longer than 1.5 frames at 60 Hz."""
    t = np.sort(np.asarray(t, float))
    if len(t) < 2:
        return {}
    dt = np.diff(t)
    return {
        "fps": (len(t) - 1) / ((t[-1] - t[0]) / 1000.0),
        "median": float(np.median(dt)),
        "p95": float(np.percentile(dt, 95)),
        "max": float(dt.max()),
        "long": int((dt > 1.5 * 1000 / 60).sum()),
    }


def _trace_events(cdp, page) -> list[dict]:
    done = []
    cdp.on("Tracing.tracingComplete", lambda e: done.append(e))
    cdp.send("Tracing.end")
    while not done:
        page.wait_for_timeout(50)
    chunks = []
    while True:
        r = cdp.send("IO.read", {"handle": done[0]["stream"], "size": 1 << 20})
        chunks.append(r["data"])
        if r.get("eof"):
            break
    cdp.send("IO.close", {"handle": done[0]["stream"]})
    events = json.loads("".join(chunks))
    return events["traceEvents"] if isinstance(events, dict) else events


def _frame_rate(browser) -> dict[str, dict[str, float]]:
    """20 robots, every one driving a route across the workspace, a desktop page at 4x CPU throttling,
    over FRAME_WINDOW_S: the rates (``_rates``) of the page thread's requestAnimationFrame (``raf``,
    with its script time per frame, ms, and share of the window, %), of the frames the painter drew
    (``painted``; none for a page that draws no frames in a worker) and of the frames the display
    showed (``shown``: the display compositor's DrawAndSwap)."""
    _server, uv, url = _start(_with_robots(load_scenario("serve_default"), 20))
    try:
        page = _open(browser, url, DESKTOP)
        page.evaluate(  # every robot's route at once
            """() => world.robots.forEach((r, i) => { const y = byId.get(r.id).pose[1];
               send({type: 'route', robot: r.id, waypoints_m: [[5, y + (i % 2 ? 0.3 : -0.3)], [13.5, y]],
                     preview: false}); })"""
        )
        page.wait_for_function("planned.size >= 20", timeout=20_000)
        page.evaluate("world.robots.slice(0, 3).forEach((r) => selected.add(r.id))")
        cdp = page.context.new_cdp_session(page)
        cdp.send("Emulation.setCPUThrottlingRate", {"rate": CPU_THROTTLE})
        page.wait_for_timeout(1000)
        page.evaluate(WRAP_DRAW)
        cdp.send(
            "Tracing.start",
            {"traceConfig": {"includedCategories": ["viz"], "excludedCategories": ["*"]},
             "transferMode": "ReturnAsStream"},
        )  # fmt: skip
        page.evaluate(
            "metrics.frames = []; metrics.recordFrames = true; window.JS_MS = 0;"
            " if (typeof recordShown === 'function') recordShown(true)"
        )
        page.wait_for_timeout(int(FRAME_WINDOW_S * 1000))
        frames, js_ms, painting = page.evaluate(
            "metrics.recordFrames = false, [metrics.frames, JS_MS, typeof recordShown === 'function']"
        )
        if painting:
            page.evaluate("recordShown(false)")
        events = _trace_events(cdp, page)
        cdp.send("Emulation.setCPUThrottlingRate", {"rate": 1})
        painted = page.wait_for_function("metrics.shown", timeout=10_000).json_value() if painting else []
    finally:
        uv.should_exit = True
    shown = [e["ts"] / 1000.0 for e in events if e.get("name") == "Display::DrawAndSwap" and e["ph"] == "X"]
    raf = _rates(frames)
    raf.update(script=js_ms / len(frames), share=js_ms / FRAME_WINDOW_S / 10.0)
    return {"raf": raf, "painted": _rates(painted), "shown": _rates(shown)}


# The page's own script time: the frame's drawing and every message handled, ms in total.
WRAP_DRAW = """(() => { window.JS_MS = 0; for (const name of ['draw', 'receive']) { const f = window[name];
  window[name] = function (...a) { const t0 = performance.now(); try { return f.apply(this, a); }
  finally { JS_MS += performance.now() - t0; } }; } })()"""


def _row(name, ms, target):
    a = np.array(ms)
    ok = "yes" if np.median(a) <= target else "**no**"
    return [
        name,
        f"{len(a)}",
        f"{np.median(a):.1f}",
        f"{np.percentile(a, 90):.1f}",
        f"{a.max():.1f}",
        f"≤ {target:.0f}",
        ok,
    ]


def _rate_row(name: str, r: dict[str, float], target: str) -> list[str]:
    if not r:
        return [name] + ["–"] * 9
    met = "–" if target == "–" else "yes" if r["fps"] >= TARGET_FPS * 0.95 else "**no**"
    script = [f"{r['script']:.1f}", f"{r['share']:.0f} %"] if "script" in r else ["–", "–"]
    return [name, f"{r['fps']:.1f}", f"{r['median']:.1f}", f"{r['p95']:.1f}", f"{r['max']:.1f}",
            str(r["long"]), *script, target, met]  # fmt: skip


def run() -> str:
    load = " / ".join(f"{x:.1f}" for x in os.getloadavg())
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            _server, uv, url = _start(load_scenario("serve_default"))
            try:
                page = _open(browser, url, PHONE)
                lift, turning = _lift_to_motion(page)
                edit = _edit_to_plan(page)
            finally:
                uv.should_exit = True
            rates = _frame_rate(browser)
        finally:
            browser.close()
    latency = table(
        [
            "page, phone viewport (390 × 844, 3×), genuine touch",
            "n",
            "median ms",
            "p90 ms",
            "max ms",
            "target",
            "met",
        ],
        [
            _row("finger lift (pointerup) → first state showing the robot moved", lift, TARGET_LIFT_MS),
            _row("finger lift (pointerup) → first state with a wheel turning", turning, TARGET_LIFT_MS),
            _row("waypoint drag lifted (pointerup) → its plan message", edit, TARGET_LIFT_MS),
        ],
    )
    frames = table(
        ["page, desktop (1440 × 900), 20 robots driving, CPU 4× throttled", "frames/s", "median interval ms",
         "p95 interval ms", "longest ms", "intervals > 25 ms", "script ms/frame", "script share", "target",
         "met"],
        [_rate_row(f"shown: frames the display drew (compositor DrawAndSwap), {FRAME_WINDOW_S:g} s",
                   rates["shown"], f"≥ {TARGET_FPS:.0f} frames/s"),
         _rate_row("painted: frames the worker drew the workspace in", rates["painted"], "–"),
         _rate_row("page thread: requestAnimationFrame (input, state, messages)", rates["raf"], "–")],
    )  # fmt: skip
    return (
        "## The page in Chromium\n\n"
        "Headless Chromium (Debian's), genuine touch through CDP; the server in this process, its 200 Hz "
        "loop in a process of its own; times from the page's `performance.now()`. A lift's time "
        f"includes waiting for the next state (30 Hz). The frame rate's target is for the frames the "
        "display shows; the page's thread (requestAnimationFrame) takes the input, the states and the "
        "messages to the worker that draws the workspace, and needs not run at the display's rate. "
        f"Load average at the start {load}.\n\n" + latency + "\n\n" + frames + "\n"
    )


if __name__ == "__main__":
    print(run())
