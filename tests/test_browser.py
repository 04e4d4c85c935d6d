"""The page in real headless Chromium (Debian's), driven by Playwright with genuine touch input (CDP
Input.dispatchTouchEvent), a mouse and a pen; the server runs in a thread of the test on 127.0.0.1,
its 200 Hz loop in a process of its own, as ``fingerdrive serve`` runs them."""

import base64
import functools
import itertools
import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("playwright")
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
if not os.path.exists(CHROMIUM):
    # CI installs it (.ci/run) and sets FINGERDRIVE_REQUIRE_BROWSER, so there these tests cannot vanish.
    if os.environ.get("FINGERDRIVE_REQUIRE_BROWSER"):
        raise RuntimeError(f"Chromium is required for the browser tests and is not at {CHROMIUM}")
    pytest.skip("Debian's chromium is not installed (apt-get install chromium)", allow_module_level=True)

from playwright.sync_api import sync_playwright  # noqa: E402

from fingerdrive.io.scenario import load_scenario  # noqa: E402
from fingerdrive.online.tracker import Status  # noqa: E402
from fingerdrive.server.app import Server, Tokens  # noqa: E402
from fingerdrive.server.session import Session  # noqa: E402

ARTEFACTS = Path(
    os.environ.get("FINGERDRIVE_ARTEFACTS", Path(__file__).parents[1] / "test-artifacts" / "browser")
)
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]  # fmt: skip


@pytest.fixture
def live(request, serve_in_thread):
    build = functools.partial(Session, load_scenario(getattr(request, "param", "serve_default")))
    server = Server(build, Tokens(operator="op-token", viewer="view-token"))
    return server, f"http://127.0.0.1:{serve_in_thread(server)}"


@pytest.fixture
def browser():
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def open_page(browser, url, *, touch=False, size=(1280, 800)):
    context = browser.new_context(viewport={"width": size[0], "height": size[1]}, has_touch=touch,
                                  is_mobile=touch, device_scale_factor=2 if touch else 1)  # fmt: skip
    page = context.new_page()
    page.goto(url)
    page.wait_for_function(
        "document.getElementById('conn').textContent.startsWith('connected')", timeout=10_000
    )
    return page


def robot_px(page, x, y):
    """Workspace metres to viewport pixels, by the page's own transform."""
    return page.evaluate(
        f"(() => {{ const p = toPx(frame(), {x}, {y}), b = canvas.getBoundingClientRect(); return [p[0] + b.left, p[1] + b.top]; }})()"
    )


def canvas_px(page, x, y):
    """Workspace metres to pixels of the world canvas."""
    return page.evaluate(f"toPx(frame(), {x}, {y})")


def touch_stroke(page, fingers, steps=8):
    """Genuine touch: fingers is a list of point lists in CSS px, moved together."""
    cdp = page.context.new_cdp_session(page)

    def points(i):
        return [
            {"x": f[min(i, len(f) - 1)][0], "y": f[min(i, len(f) - 1)][1], "id": k}
            for k, f in enumerate(fingers)
        ]

    cdp.send("Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": points(0)})
    for i in range(1, steps + 1):
        cdp.send("Input.dispatchTouchEvent", {"type": "touchMove", "touchPoints": points(i)})
    cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})


def line(a, b, n=8):
    return [(a[0] + (b[0] - a[0]) * i / n, a[1] + (b[1] - a[1]) * i / n) for i in range(n + 1)]


def mouse_stroke(page, start, end, n, *, pause_ms=0, lift=True):
    """A mouse drag from ``start`` to ``end`` (page pixels) in ``n`` moves, ``pause_ms`` after each;
    the button left down with ``lift=False``."""
    page.mouse.move(*start)
    page.mouse.down()
    for x, y in line(start, end, n)[1:]:
        page.mouse.move(x, y)
        if pause_ms:
            page.wait_for_timeout(pause_ms)
    if lift:
        page.mouse.up()


def robot_state(server, robot):
    """``robot`` in the newest state the server has (the session lives in the loop's process)."""
    (r,) = [r for r in server.loop.latest()["robots"] if r["id"] == robot]
    return r


def statuses(server):
    return [Status(r["status"]) for r in server.loop.latest()["robots"]]


def wait_moving(server, robot, timeout=5.0):
    x0 = robot_state(server, robot)["pose"][0]
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        r = robot_state(server, robot)
        if r["pose"][0] > x0 + 0.3 and r["status"] in (Status.FOLLOWING, Status.AVOIDING):
            return True
        time.sleep(0.05)
    return False


def screen_px(page, points):
    """The colours [r, g, b, a] the screen shows at viewport points: a screenshot, decoded by the page
    (the workspace is drawn by a worker, on a canvas the page cannot read back)."""
    png = base64.b64encode(page.screenshot()).decode()
    return page.evaluate(
        """async ([png, points]) => { const img = new Image(); img.src = 'data:image/png;base64,' + png;
        await img.decode(); const c = document.createElement('canvas'); c.width = img.width; c.height = img.height;
        const x = c.getContext('2d'); x.drawImage(img, 0, 0); const d = window.devicePixelRatio || 1;
        return points.map(([u, v]) => [...x.getImageData(Math.round(u * d), Math.round(v * d), 1, 1).data]); }""",
        [png, points],
    )


def shot(page, name):
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTEFACTS / f"{name}.png"))


def test_a_finger_drawn_route_from_a_robot_drives_it(live, browser):
    server, base = live
    page = open_page(browser, f"{base}/?token=op-token", touch=True, size=(412, 860))
    start = robot_px(page, 1.5, 2.0)
    end = robot_px(page, 8.0, 2.5)
    touch_stroke(page, [line(start, end)])
    assert wait_moving(server, "r1")
    page.wait_for_timeout(600)
    shot(page, "phone_route")
    # The page acknowledges every state it takes in, so the server never queues old ones for it.
    (client,) = server.clients
    assert client.acknowledges and len(client.unacked) <= 2
    assert server.counters.rate_limited == 0


def test_two_fingers_draw_routes_for_two_robots_at_once(live, browser):
    server, base = live
    page = open_page(browser, f"{base}/?token=op-token", touch=True, size=(1024, 768))
    a = line(robot_px(page, 1.5, 5.0), robot_px(page, 7.0, 5.0))
    b = line(robot_px(page, 1.5, 8.0), robot_px(page, 7.0, 9.0))
    touch_stroke(page, [a, b])
    assert wait_moving(server, "r2") and wait_moving(server, "r3")
    shot(page, "tablet_two_fingers")


def test_tap_selects_then_a_mouse_drag_elsewhere_routes_the_selection_and_stop_halts_all(live, browser):
    server, base = live
    page = open_page(browser, f"{base}/?token=op-token")
    x, y = robot_px(page, 1.5, 2.0)
    page.mouse.click(x, y)
    page.wait_for_function("document.getElementById('selected').textContent.startsWith('r1')")
    mouse_stroke(page, robot_px(page, 3.0, 3.5), robot_px(page, 9.0, 3.5), 12)
    assert wait_moving(server, "r1")
    shot(page, "desktop_mouse_route")
    page.keyboard.press("Space")
    deadline = time.monotonic() + 3
    while time.monotonic() < deadline and set(statuses(server)) != {Status.IDLE}:
        time.sleep(0.05)
    assert set(statuses(server)) == {Status.IDLE}
    assert page.locator("#release").is_visible()


def test_a_pen_stroke_drives_a_robot(live, browser):
    server, base = live
    page = open_page(browser, f"{base}/?token=op-token", size=(1024, 768))
    cdp = page.context.new_cdp_session(page)
    pts = line(robot_px(page, 1.5, 8.0), robot_px(page, 8.0, 7.0), 10)
    for i, (x, y) in enumerate(pts):
        kind = "mousePressed" if i == 0 else "mouseMoved"
        cdp.send(
            "Input.dispatchMouseEvent",
            {"type": kind, "x": x, "y": y, "button": "left", "buttons": 1, "pointerType": "pen"},
        )
    cdp.send(
        "Input.dispatchMouseEvent",
        {"type": "mouseReleased", "x": pts[-1][0], "y": pts[-1][1], "button": "left", "pointerType": "pen"},
    )
    assert wait_moving(server, "r3")
    shot(page, "tablet_pen_route")


def test_a_wrong_or_missing_token_is_refused(live, browser):
    server, base = live
    context = browser.new_context()
    page = context.new_page()
    assert page.goto(f"{base}/").status == 401
    assert page.goto(f"{base}/?token=guess").status == 401
    assert server.counters.refused_token >= 2


def test_the_viewer_link_watches_but_cannot_command(live, browser):
    server, base = live
    page = open_page(browser, f"{base}/?token=view-token", touch=True, size=(412, 860))
    assert "view only" in page.locator("#conn").text_content()
    touch_stroke(page, [line(robot_px(page, 1.5, 2.0), robot_px(page, 8.0, 2.5))])
    page.wait_for_timeout(800)
    assert statuses(server)[0] == Status.IDLE


@pytest.mark.parametrize("live", ["warehouse_map"], indirect=True)
def test_the_occupancy_map_is_the_background(live, browser):
    server, base = live
    page = open_page(browser, f"{base}/?token=op-token")
    page.wait_for_timeout(300)
    # A shelf cell (x 3.0-3.5 m, y 2-5.5 m) is painted dark; the aisle beside it is not.
    shelf = robot_px(page, 3.25, 3.7)  # off the 1 m grid lines
    aisle = robot_px(page, 4.0, 3.7)
    dark = [rgba[0] for rgba in screen_px(page, [shelf, aisle])]
    shot(page, "desktop_warehouse_map")
    assert dark[0] < 100 < dark[1], dark


@pytest.mark.parametrize("painter", ["worker", "page"])
def test_the_workspace_shows_the_robots_a_plan_and_a_trace(live, browser, painter):
    """Drawn by the worker on the canvas the page handed it, or, where a browser cannot hand a canvas
    to a worker, by the page with the same painter: what the screen shows."""
    server, base = live
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    if painter == "page":
        context.add_init_script("delete HTMLCanvasElement.prototype.transferControlToOffscreen")
    page = context.new_page()
    page.goto(f"{base}/?token=op-token")
    page.wait_for_function("state !== null && role === 'operator'")
    assert page.evaluate("painter.worker") == (painter == "worker")
    page.wait_for_timeout(300)
    white, body = screen_px(page, [robot_px(page, 3.5, 2.5), robot_px(page, 1.4, 2.0)])
    assert white[:3] == [255, 255, 255] and body[:3] == [0x6B, 0x77, 0x85], (white, body)  # r1, idle
    mouse_stroke(page, robot_px(page, 1.5, 2.0), robot_px(page, 4.0, 2.0), 6)
    page.wait_for_function("planned.has('r1')")
    page.wait_for_timeout(200)
    (ahead,) = screen_px(page, [robot_px(page, 3.5, 2.0)])
    assert ahead[:3] != [255, 255, 255], ahead  # the planned path (or the on-line one)
    page.wait_for_function("byId.get('r1').status === 4", timeout=10_000)  # goal reached: the plan goes
    page.wait_for_timeout(600)
    (trace,) = screen_px(page, [robot_px(page, 2.75, 2.0)])
    assert trace[2] > trace[0] + 40 and trace[0] < 230, trace  # the trace's blue, where the plan was
    shot(page, f"desktop_trace_drawn_by_the_{painter}")


def test_a_minute_long_pen_stroke_previews_and_drives_in_small_messages(live, browser):
    """15,000 samples, a minute of a 240 Hz pen: a genuine pen press and release on r3, the moves in
    between dispatched in the page (CDP takes ~26 ms a move, 6.5 minutes for these) through the
    page's own handlers, 250 every 50 ms. Every message stays small, previews come back, and the
    robot drives the whole stroke."""
    server, base = live
    page = open_page(browser, f"{base}/?token=op-token", size=(1280, 800))
    frames = []
    page.on("websocket", lambda ws: ws.on("framesent", lambda f: frames.append(f)))
    page.reload()  # the socket opened after the listener, so its frames are seen
    page.wait_for_function("document.getElementById('conn').textContent.startsWith('connected')")
    page.wait_for_function("state !== null")
    x0, y0 = robot_px(page, 1.5, 8.0)
    x1, _ = robot_px(page, 13.0, 8.0)
    cdp = page.context.new_cdp_session(page)
    pen = {"button": "left", "pointerType": "pen"}
    cdp.send("Input.dispatchMouseEvent", {"type": "mousePressed", "x": x0, "y": y0, "buttons": 1, **pen})
    page.evaluate(
        """async ([x0, y0, x1, n]) => {
            const id = [...strokes.keys()][0], b = canvas.getBoundingClientRect();
            for (let i = 1; i < n; i++) {
                const x = x0 + (x1 - x0) * i / n, y = y0 + 30 * Math.sin(i / 800);
                canvas.dispatchEvent(new PointerEvent("pointermove", { pointerId: id, pointerType: "pen",
                    clientX: x, clientY: y, buttons: 1, bubbles: true }));
                if (i % 250 === 0) await new Promise((r) => setTimeout(r, 50));
            }
        }""",
        [x0, y0, x1, 15_000],
    )
    assert page.evaluate("[...strokes.values()][0].samples.length") == 15_000
    cdp.send("Input.dispatchMouseEvent", {"type": "mouseReleased", "x": x1, "y": y0, **pen})
    assert wait_moving(server, "r3", timeout=10.0)
    page.wait_for_timeout(300)  # Playwright hands over the frames' events while it waits
    strokes = [json.loads(f) for f in frames if '"type":"stroke"' in f]
    assert sum(len(m["samples"]) for m in strokes) == 15_000 and len({m["id"] for m in strokes}) == 1
    assert sum(m["preview"] for m in strokes) >= 10 and not strokes[-1]["preview"]
    assert max(len(f) for f in frames) < 64 * 1024
    planned = page.evaluate("planned.get('r3')")
    assert planned["waypoints_m"][-1][0] == pytest.approx(13.0, abs=0.3)
    assert page.evaluate("el('message').textContent") == ""
    assert page.evaluate("el('conn').textContent") == "connected"
    shot(page, "desktop_minute_long_pen_stroke")


# ---- viewports: a phone (3x, touch), a tablet (touch) and a desktop (mouse) ----
VIEWPORTS = {
    "phone": {"viewport": {"width": 390, "height": 844}, "device_scale_factor": 3, "has_touch": True, "is_mobile": True},
    "tablet": {"viewport": {"width": 820, "height": 1180}, "device_scale_factor": 2, "has_touch": True, "is_mobile": True},
    "desktop": {"viewport": {"width": 1440, "height": 900}, "device_scale_factor": 1},
}  # fmt: skip
OPERATOR_CONTROLS = ["#estop", "#release", "#pause", "#undo", "#redo", "#tolerance", "#speed",
                     "#add-static", "#add-moving", "#remove"]  # fmt: skip


def open_view(browser, url, view):
    page = browser.new_context(**VIEWPORTS[view]).new_page()
    page.goto(url)
    page.wait_for_function(
        "document.getElementById('conn').textContent.startsWith('connected') && state !== null"
    )
    return page


def tap(page, x, y, view):
    """A genuine touch tap where the viewport has touch, else a mouse click."""
    if VIEWPORTS[view].get("has_touch"):
        cdp = page.context.new_cdp_session(page)
        cdp.send(
            "Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": [{"x": x, "y": y, "id": 0}]}
        )
        cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})
    else:
        page.mouse.click(x, y)


def box(page, selector="#world"):
    return page.evaluate(
        f"(() => {{ const b = document.querySelector('{selector}').getBoundingClientRect(); return [b.left, b.top, b.width, b.height]; }})()"
    )


def received(page):
    """Every message the page receives from now on, parsed, in a list that grows."""
    out = []
    page.on("websocket", lambda ws: ws.on("framereceived", lambda f: out.append(json.loads(f))))
    page.reload()
    page.wait_for_function(
        "document.getElementById('conn').textContent.startsWith('connected') && state !== null"
    )
    return out


def wait_for(page, predicate, timeout=5.0):
    """Poll ``predicate()`` while Playwright hands over the page's events."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        page.wait_for_timeout(50)
    return predicate()


def plans_for(messages, robot):
    return [m for m in messages if m.get("type") == "plan" and m["robot"] == robot]


@pytest.mark.parametrize("view", ["phone", "tablet", "desktop"])
def test_the_viewer_page_has_no_operator_control(live, browser, view):
    server, base = live
    page = open_view(browser, f"{base}/?token=view-token", view)
    for selector in OPERATOR_CONTROLS:
        assert page.locator(selector).count() == 0, selector
    buttons = page.evaluate(
        "[...document.querySelectorAll('button, input, select')].filter((b) => b.offsetParent !== null).map((b) => b.id)"
    )
    assert set(buttons) <= {"clear-trace", "help-btn"}, buttons
    label = page.locator(".viewonly:visible")
    assert label.count() == 1 and "View only" in label.text_content()
    assert "view only" in page.locator("#conn").text_content()
    shot(page, f"{view}_viewer")
    # Watching only: a drag from a robot sends nothing that moves it.
    start, end = robot_px(page, 1.5, 2.0), robot_px(page, 8.0, 2.5)
    if VIEWPORTS[view].get("has_touch"):
        touch_stroke(page, [line(start, end, 4)], steps=4)
    page.wait_for_timeout(500)
    assert statuses(server)[0] == Status.IDLE


@pytest.mark.parametrize("view", ["phone", "tablet", "desktop"])
def test_the_canvas_keeps_its_box_while_robots_are_selected_and_deselected(live, browser, view):
    server, base = live
    page = open_view(browser, f"{base}/?token=op-token", view)
    before = box(page)
    assert before[2] > 300 and before[3] > 300
    tap(page, *robot_px(page, 1.5, 2.0), view)
    page.wait_for_function("selected.has('r1')")
    assert box(page) == before
    tap(page, *robot_px(page, 1.5, 5.0), view)  # the second tap lands where the robot still is
    page.wait_for_function("selected.has('r1') && selected.has('r2')")
    page.wait_for_timeout(300)
    assert box(page) == before
    assert page.locator("#selected").text_content().startswith("r1: idle · r2: idle")
    # The wheel-speed plot is drawn at the device's pixel density, its title outside the plot.
    dpr = VIEWPORTS[view]["device_scale_factor"]
    w, h, cw, ch = page.evaluate(
        "(() => { const b = wheelsCanvas.getBoundingClientRect(); return [wheelsCanvas.width, wheelsCanvas.height, b.width, b.height]; })()"
    )
    assert (w, h) == (round(cw * dpr), round(ch * dpr)) and ch >= 40
    assert "r1" in page.locator("#plot-title").text_content()
    # Nothing covers the workspace: toolbar and panel lie outside the canvas' box.
    left, top, width, height = before
    for selector in ["#bar", "#panel"]:
        bl, bt, bw, bh = box(page, selector)
        assert bl >= left + width - 0.5 or bt >= top + height - 0.5 or bt + bh <= top + 0.5, selector
    shot(page, f"{view}_two_selected")
    tap(page, *robot_px(page, 7.0, 1.0), view)  # empty ground: the selection is cleared
    page.wait_for_function("selected.size === 0")
    assert box(page) == before


def test_two_fingers_give_two_previews(live, browser):
    server, base = live
    page = open_view(browser, f"{base}/?token=op-token", "tablet")
    a = line(robot_px(page, 1.5, 5.0), robot_px(page, 5.0, 5.5), 4)
    b = line(robot_px(page, 1.5, 8.0), robot_px(page, 5.0, 9.0), 4)
    cdp = page.context.new_cdp_session(page)

    def points(i):
        return [{"x": a[i][0], "y": a[i][1], "id": 0}, {"x": b[i][0], "y": b[i][1], "id": 1}]

    cdp.send("Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": points(0)})
    for i in range(1, 5):
        cdp.send("Input.dispatchTouchEvent", {"type": "touchMove", "touchPoints": points(i)})
        page.wait_for_timeout(130)  # a preview goes out at most every 120 ms
    page.wait_for_function(
        "[...strokes.values()].filter((s) => s.preview && s.preview.path_m.length).map((s) => s.preview.robot).sort().join() === 'r2,r3'"
    )
    shot(page, "tablet_two_previews")
    cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})
    assert wait_moving(server, "r2") and wait_moving(server, "r3")


def test_a_formation_preview_shows_every_robot(live, browser):
    server, base = live
    page = open_view(browser, f"{base}/?token=op-token", "phone")
    tap(page, *robot_px(page, 1.5, 2.0), "phone")
    tap(page, *robot_px(page, 1.5, 5.0), "phone")
    page.wait_for_function("selected.size === 2")
    stroke = line(robot_px(page, 3.0, 3.5), robot_px(page, 9.0, 3.5), 5)
    cdp = page.context.new_cdp_session(page)
    cdp.send(
        "Input.dispatchTouchEvent",
        {"type": "touchStart", "touchPoints": [{"x": stroke[0][0], "y": stroke[0][1], "id": 0}]},
    )
    for x, y in stroke[1:]:
        cdp.send(
            "Input.dispatchTouchEvent", {"type": "touchMove", "touchPoints": [{"x": x, "y": y, "id": 0}]}
        )
        page.wait_for_timeout(130)
    page.wait_for_function(
        "(() => { const s = [...strokes.values()][0]; return s && s.preview && (s.preview.formation || []).map((q) => q.robot).sort().join() === 'r1,r2'; })()"
    )
    assert page.evaluate("targets([...strokes.values()][0]).sort().join()") == "r1,r2"
    shot(page, "phone_formation_preview")
    cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})
    assert wait_moving(server, "r1") and wait_moving(server, "r2")


def test_formation_drawn_from_behind_does_not_cross(live, browser):
    """Two robots selected, a stroke starting behind them going forward: the first segments of the two
    planned routes do not cross."""
    server, base = live
    page = open_view(browser, f"{base}/?token=op-token", "desktop")
    messages = received(page)
    for y in (2.0, 5.0):
        page.mouse.click(*robot_px(page, 1.5, y))
    page.wait_for_function("selected.size === 2")
    mouse_stroke(page, robot_px(page, 0.5, 3.5), robot_px(page, 8.0, 3.5), 10)
    assert wait_for(page, lambda: plans_for(messages, "r1") and plans_for(messages, "r2"))
    first = [plans_for(messages, r)[-1]["path_m"][:16] for r in ("r1", "r2")]
    shot(page, "desktop_formation_from_behind")
    assert not polylines_cross(*first)


def polylines_cross(a, b):
    def ccw(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    for p, q in itertools.pairwise(a):
        for r, s in itertools.pairwise(b):
            if ccw(p, q, r) * ccw(p, q, s) < 0 and ccw(r, s, p) * ccw(r, s, q) < 0:
                return True
    return False


def test_a_waypoint_drag_changes_the_route_and_undo_and_redo_restore_it(live, browser):
    server, base = live
    page = open_view(browser, f"{base}/?token=op-token", "phone")
    messages = received(page)
    page.evaluate("send({type: 'control', action: 'pause'})")  # the robot waits where it is while we edit
    page.wait_for_function("state.paused")
    # An L: east from r1, then north, so the route has a corner waypoint to drag.
    corner = robot_px(page, 6.0, 2.0)
    touch_stroke(
        page, [line(robot_px(page, 1.5, 2.0), corner, 4) + line(corner, robot_px(page, 6.0, 6.0), 4)[1:]]
    )
    assert wait_for(page, lambda: plans_for(messages, "r1"))
    drawn = plans_for(messages, "r1")[-1]["waypoints_m"]
    assert len(drawn) >= 3
    tap(page, *robot_px(page, 1.5, 2.0), "phone")
    page.wait_for_function("selected.has('r1')")
    # The first waypoint ahead of the robot, dragged 1.5 m to the robot's left (+y).
    i = page.evaluate("segmentOf('r1') + 1")
    wx, wy = drawn[i]
    touch_stroke(page, [line(robot_px(page, wx, wy), robot_px(page, wx, wy + 1.5), 5)], steps=5)
    assert wait_for(page, lambda: len(plans_for(messages, "r1")) >= 2)
    edited = plans_for(messages, "r1")[-1]["waypoints_m"]
    # The server plans from the robot's pose through exactly the waypoints ahead, the moved one moved.
    assert len(edited) == len(drawn) - i + 1
    assert edited[1] == pytest.approx([wx, wy + 1.5], abs=0.1)
    assert flat(edited[2:]) == pytest.approx(flat(drawn[i + 1 :]), abs=1e-3)
    assert wait_for(page, lambda: near_path(robot_state(server, "r1"), [wx, wy + 1.5]))
    shot(page, "phone_route_edited")
    page.keyboard.press("Control+z")
    assert wait_for(page, lambda: len(plans_for(messages, "r1")) >= 3)
    assert flat(plans_for(messages, "r1")[-1]["waypoints_m"][1:]) == pytest.approx(flat(drawn[i:]), abs=1e-3)
    assert wait_for(page, lambda: near_path(robot_state(server, "r1"), drawn[i]))
    page.keyboard.press("Control+Shift+z")
    assert wait_for(page, lambda: len(plans_for(messages, "r1")) >= 4)
    assert flat(plans_for(messages, "r1")[-1]["waypoints_m"][1:]) == pytest.approx(flat(edited[1:]), abs=1e-3)
    # Undo past the first route cancels it.
    page.locator("#undo").click()
    page.locator("#undo").click()
    assert wait_for(page, lambda: any(m.get("type") == "control" and m["action"] == "undo" for m in messages))


def flat(points):
    return [c for p in points for c in p]


def near_path(robot, point, tol=0.1):
    """Whether the server's on-line path of ``robot`` passes within ``tol`` m of ``point``."""
    path = robot.get("path_m") or []
    return any(abs(p[0] - point[0]) < tol and abs(p[1] - point[1]) < tol for p in path)


@pytest.mark.parametrize("view", ["phone", "desktop"])
def test_stop_shows_the_banner_and_release_removes_it(live, browser, view):
    server, base = live
    page = open_view(browser, f"{base}/?token=op-token", view)
    before = box(page)
    # STOP sits at the bottom right, in thumb's reach, on every viewport.
    left, top, width, height = box(page, "#estop")
    vw, vh = VIEWPORTS[view]["viewport"]["width"], VIEWPORTS[view]["viewport"]["height"]
    assert left + width > vw - 30 and top + height > vh - 30 and width >= 90 and height >= 64
    if view == "phone":
        tap(page, left + width / 2, top + height / 2, view)
    else:
        page.keyboard.press("Space")
    banner = page.locator("#banner")
    banner.wait_for(state="visible")
    assert banner.get_attribute("role") == "alert" and "STOPPED" in banner.text_content()
    assert box(page, "#banner")[2] == vw and box(page) == before
    # While stopped, a stroke is neither previewed nor sent.
    sent = []
    page.on("websocket", lambda ws: ws.on("framesent", lambda f: sent.append(f)))
    start, end = robot_px(page, 1.5, 2.0), robot_px(page, 6.0, 2.0)
    if view == "phone":
        touch_stroke(page, [line(start, end, 4)], steps=4)
    else:
        mouse_stroke(page, start, end, 6)
    page.wait_for_timeout(300)
    assert not [f for f in sent if '"type":"stroke"' in f]
    assert "release" in page.locator("#message").text_content()
    shot(page, f"{view}_stopped")
    page.locator("#release").click()
    banner.wait_for(state="hidden")
    assert page.locator("#message").text_content() == ""  # the stop's message goes with the stop
    assert box(page) == before


def test_a_page_that_joins_late_sees_the_plans_of_robots_driving(live, browser):
    server, base = live
    page = open_view(browser, f"{base}/?token=op-token", "desktop")
    mouse_stroke(page, robot_px(page, 1.5, 8.0), robot_px(page, 13.0, 8.5), 8)
    assert wait_moving(server, "r3")
    late = open_view(browser, f"{base}/?token=view-token", "phone")
    assert late.evaluate("planned.has('r3') && planned.get('r3').path_m.length > 0")
    late.wait_for_timeout(300)
    shot(late, "phone_viewer_late_join")


def test_keyboard_labels_and_contrast(live, browser):
    """Every control has a name for screen readers and a shortcut in the help; text passes WCAG AA."""
    server, base = live
    page = open_view(browser, f"{base}/?token=op-token", "desktop")
    unnamed = page.evaluate(
        "[...document.querySelectorAll('button, input')].filter((b) => !(b.getAttribute('aria-label') || b.textContent.trim())).map((b) => b.outerHTML)"
    )
    assert unnamed == []
    assert page.locator("#message").get_attribute("role") == "status"
    assert page.request.get(f"{base}/static/favicon.svg").status == 200
    assert page.locator("link[rel=icon]").count() == 1
    page.keyboard.press("Shift+?")
    page.locator("#help").wait_for(state="visible")
    help_text = page.locator("#help").text_content()
    for key in ["Space", "Ctrl", "Esc", "STOP", "BLOCKED", "goal reached", "walker"]:
        assert key in help_text, key
    worst = page.evaluate(CONTRAST_JS)
    shot(page, "desktop_help")
    page.keyboard.press("Escape")
    page.locator("#help").wait_for(state="hidden")
    worst_panel = page.evaluate(CONTRAST_JS)
    assert min(worst + worst_panel, default=(99,))[0] >= 4.5, sorted(worst + worst_panel)[:5]
    page.keyboard.press("1")  # digits select robots
    page.wait_for_function("selected.has('r1')")
    page.keyboard.press("p")
    page.wait_for_function("state.paused")
    page.keyboard.press("p")
    page.wait_for_function("!state.paused")


def test_the_help_dialog_keeps_focus_inside_and_gives_it_back_to_its_opener(live, browser):
    """Tab and Shift+Tab cycle inside the help, the page behind it is inert, Escape closes it and focus
    returns to the control that had it: the Pause button (the help opened by ?) or the help button."""
    server, base = live
    page = open_view(browser, f"{base}/?token=op-token", "desktop")
    focused = "document.activeElement && document.activeElement.id"
    inside = "document.getElementById('help').contains(document.activeElement)"
    for opener, key in (("pause", "Shift+?"), ("help-btn", "Enter")):
        page.focus(f"#{opener}")
        page.keyboard.press(key)
        page.locator("#help").wait_for(state="visible")
        assert page.evaluate("document.getElementById('help').matches(':modal')")
        # The page behind is inert: not even a script can move focus there.
        page.evaluate("document.getElementById('estop').focus()")
        assert page.evaluate(inside), page.evaluate(focused)
        for press in ["Tab"] * 4 + ["Shift+Tab"] * 4:
            page.keyboard.press(press)
            assert page.evaluate(inside), (press, page.evaluate(focused))
        page.keyboard.press("Escape")
        page.locator("#help").wait_for(state="hidden")
        # The dialog's close event, which resets aria-expanded, is queued as a task of its own
        # (HTML: "close the dialog"): on a loaded machine the state is read before it runs.
        page.wait_for_function(
            "document.getElementById('help-btn').getAttribute('aria-expanded') === 'false'"
        )
        assert page.evaluate(focused) == opener
    # Space is STOP, also while the help is open; other shortcuts wait until it is closed.
    page.keyboard.press("Shift+?")
    page.locator("#help").wait_for(state="visible")
    page.keyboard.press("p")
    page.wait_for_timeout(300)
    assert not page.evaluate("state.paused")
    page.keyboard.press("Space")
    page.wait_for_function("state.estop")
    page.mouse.click(5, 5)  # beside the card: closes the help
    page.locator("#help").wait_for(state="hidden")
    assert server.loop.latest()["estop"]


# The contrast ratio (WCAG 2.x) of every visible text against the first opaque background behind it:
# [[ratio, text], ...] for the five lowest.
CONTRAST_JS = """(() => {
  const rgb = (s) => (s.match(/[\\d.]+/g) || []).map(Number);
  const lum = ([r, g, b]) => { const f = (c) => { c /= 255; return c <= 0.03928 ? c / 12.92 : ((c + 0.055) / 1.055) ** 2.4; };
    return 0.2126 * f(r) + 0.7152 * f(g) + 0.0722 * f(b); };
  const bgOf = (e) => { for (; e; e = e.parentElement) { const c = rgb(getComputedStyle(e).backgroundColor); if (c.length === 3 || c[3] > 0.9) return c.slice(0, 3); } return [255, 255, 255]; };
  const out = [];
  for (const e of document.querySelectorAll('body *')) {
    if (!e.offsetParent && getComputedStyle(e).position !== 'fixed') continue;
    const own = [...e.childNodes].filter((n) => n.nodeType === 3 && n.textContent.trim()).map((n) => n.textContent.trim()).join(' ');
    if (!own || (e.closest('button:disabled'))) continue;
    const st = getComputedStyle(e), a = lum(rgb(st.color)), b = lum(bgOf(e));
    out.push([Math.round(100 * (Math.max(a, b) + 0.05) / (Math.min(a, b) + 0.05)) / 100, own.slice(0, 40)]);
  }
  return out.sort((x, y) => x[0] - y[0]).slice(0, 5);
})()"""


def test_a_route_into_an_obstacle_shows_the_stretch_it_cannot_go_round(live, browser):
    """Issue 24, item 10: a route ending inside an obstacle was previewed green, at full speed, all the
    way in. The stretch that cannot be gone round is marked red, in the preview and in the plan."""
    server, base = live
    page = open_page(browser, f"{base}/?token=op-token")
    page.evaluate("send({type: 'add_obstacle', center_m: [4.5, 2.0], radius_m: 0.6})")
    page.wait_for_function("world.circles.length === 3")
    mouse_stroke(page, robot_px(page, 1.5, 2.0), robot_px(page, 4.5, 2.0), 6, pause_ms=130, lift=False)
    page.wait_for_function(
        "[...strokes.values()].some((s) => s.preview && (s.preview.crossings_m || []).length === 1)"
    )
    page.wait_for_timeout(150)
    along = [robot_px(page, 3.7 + 0.02 * i, 2.0) for i in range(20)]
    red = [p for p in screen_px(page, along) if p[0] > 180 and p[1] < 80 and p[2] < 90]
    assert red, "the preview marks the crossing"
    shot(page, "desktop_route_into_an_obstacle_preview")
    page.mouse.up()
    page.wait_for_function("planned.has('r1') && planned.get('r1').crossings_m.length === 1")
    page.wait_for_timeout(300)
    shot(page, "desktop_route_into_an_obstacle_plan")
    red = [p for p in screen_px(page, along) if p[0] > 180 and p[1] < 80 and p[2] < 90]
    assert red, "the plan marks it too"


def test_a_route_drawn_through_an_obstacle_is_previewed_going_round_it(live, browser):
    """Issue 24, items 3 and 10: the preview shows the way round a known obstacle, not a path into it."""
    server, base = live
    page = open_page(browser, f"{base}/?token=op-token")
    page.evaluate("send({type: 'add_obstacle', center_m: [4.5, 5.0], radius_m: 0.5})")
    page.wait_for_function("world.circles.length === 3")
    mouse_stroke(page, robot_px(page, 1.5, 5.0), robot_px(page, 7.5, 5.0), 8, pause_ms=130, lift=False)
    # The preview of the whole stroke: one of a stroke still ending in the circle (the page slow to send
    # its points) cannot go round it.
    whole = "(s) => s.preview && s.preview.path_m.length && s.preview.path_m.at(-1)[0] > 7.0"
    page.wait_for_function(f"[...strokes.values()].some({whole})")
    preview = page.evaluate(f"[...strokes.values()].find({whole}).preview")
    path = np.array(preview["path_m"])
    assert preview["crossings_m"] == [] and (np.hypot(*(path - [4.5, 5.0]).T) > 0.5 + 0.22 + 0.05).all()
    page.wait_for_timeout(150)
    shot(page, "desktop_route_round_an_obstacle_preview")
    page.mouse.up()
    assert wait_moving(server, "r2")
