"""The page in real headless Chromium (Debian's), driven by Playwright with genuine touch input (CDP
Input.dispatchTouchEvent), a mouse and a pen; the server runs in a thread of the test on 127.0.0.1,
its 200 Hz loop in a process of its own, as ``fingerdrive serve`` runs them."""

import functools
import json
import os
import shutil
import time
from pathlib import Path

import pytest

pytest.importorskip("playwright")
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
if not os.path.exists(CHROMIUM):
    # CI installs it (.ci/run) and sets FINGERDRIVE_REQUIRE_BROWSER, so there these tests cannot vanish.
    if os.environ.get("FINGERDRIVE_REQUIRE_BROWSER"):
        raise RuntimeError(f"Chromium is required for the browser tests and is not at {CHROMIUM}")
    pytest.skip("Debian's chromium is not installed (apt-get install chromium)", allow_module_level=True)

from playwright.sync_api import sync_playwright  # noqa: E402

from fingerdrive.scenario import load_scenario  # noqa: E402
from fingerdrive.server.app import Server, Tokens  # noqa: E402
from fingerdrive.server.session import Session  # noqa: E402
from fingerdrive.tracker import Status  # noqa: E402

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
    sx, sy = robot_px(page, 3.0, 3.5)
    ex, ey = robot_px(page, 9.0, 3.5)
    page.mouse.move(sx, sy)
    page.mouse.down()
    for px, py in line((sx, sy), (ex, ey), 12):
        page.mouse.move(px, py)
    page.mouse.up()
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
    shelf = canvas_px(page, 3.25, 3.7)  # off the 1 m grid lines
    aisle = canvas_px(page, 4.0, 3.7)
    dark = page.evaluate(
        """([a, b]) => { const c = document.getElementById('world').getContext('2d'); const d = window.devicePixelRatio || 1;
        const px = (p) => c.getImageData(Math.round(p[0] * d), Math.round(p[1] * d), 1, 1).data[0]; return [px(a), px(b)]; }""",
        [shelf, aisle],
    )
    shot(page, "desktop_warehouse_map")
    assert dark[0] < 100 < dark[1], dark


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
