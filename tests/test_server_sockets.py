"""``fingerdrive serve`` over real sockets on 127.0.0.1: oversized messages, clients that never read or
vanish mid-stroke, and a restart with the same scenario (the server as a process)."""

import base64
import contextlib
import functools
import itertools
import json
import math
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import time

import pytest
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from fingerdrive.io.record import json_messages, replay
from fingerdrive.io.scenario import load_scenario
from fingerdrive.online.tracker import Status
from fingerdrive.server.app import TRANSPORT_MAX_BYTES, Server, Tokens
from fingerdrive.server.protocol import MAX_MESSAGE_BYTES
from fingerdrive.server.session import Session

pytestmark = pytest.mark.slow


@pytest.fixture
def live(serve_in_thread):
    """The app as `fingerdrive serve` runs it (the session built and stepped in a process of its own),
    with a 0.5 s keepalive so that dead clients go quickly."""
    build = functools.partial(Session, load_scenario("serve_default"))
    server = Server(build, Tokens(operator="op", viewer="view"))
    return server, serve_in_thread(server, ping_interval_s=0.5, ping_timeout_s=0.5)


@contextlib.contextmanager
def joined(url: str, **kwargs):
    """A socket that has said hello, as every client must first."""
    with connect(url, **kwargs) as ws:
        ws.send(json.dumps({"type": "hello", "version": 1}))
        yield ws


def ws_url(port: int, token: str) -> str:
    return f"ws://127.0.0.1:{port}/ws?token={token}"


def stroke_text(y_px: float = 400.0, *, n: int = 60, preview: bool = False, robots=("r1",)) -> str:
    # 750 x 500 px canvas, 50 px per metre; the robots stand at x = 1.5 m (75 px).
    samples = [[75.0 + 15.0 * i / (n / 60), y_px, 0.01 * i] for i in range(n)]
    doc = {"type": "stroke", "samples": samples, "width": 750, "height": 500, "robots": list(robots)}
    return json.dumps({**doc, "preview": True} if preview else doc)


def states(ws, seconds: float) -> list[dict]:
    """Every state message on ``ws`` for ``seconds``."""
    out = []
    end = time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        try:
            m = json.loads(ws.recv(timeout=left))
        except TimeoutError:
            break
        if m["type"] == "state":
            out.append(m)
    return out


def first(ws, kind: str, timeout_s: float = 5.0) -> dict:
    """The next message of type ``kind`` on ``ws``."""
    deadline = time.monotonic() + timeout_s
    while True:
        m = json.loads(ws.recv(timeout=max(deadline - time.monotonic(), 0.01)))
        if m["type"] == kind:
            return m


def wait_for(predicate, timeout_s: float = 10.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def raw_websocket(port: int, token: str) -> socket.socket:
    """A WebSocket opened by hand with a 4 KiB receive buffer, which its owner never reads again."""
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall(
        f"GET /ws?token={token} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
        f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n".encode()
    )
    head = b""
    while b"\r\n\r\n" not in head:
        head += s.recv(1)
    assert head.startswith(b"HTTP/1.1 101"), head
    return s


def test_an_oversized_message_closes_only_that_connection(live):
    server, port = live
    with joined(ws_url(port, "view")) as viewer, joined(ws_url(port, "op"), max_size=None) as op:
        viewer.recv()
        op.recv()
        # Over the protocol's limit but within the transport's: an error, and the connection stays.
        op.send(json.dumps({"type": "stroke", "samples": [[1.0, 1.0, 0.0]], "pad": "x" * MAX_MESSAGE_BYTES}))
        assert "larger than" in first(op, "error")["message"]
        # Over the transport's limit: uvicorn closes the connection with 1009 before parsing it.
        ticks_before = server.ticks
        op.send("x" * (TRANSPORT_MAX_BYTES + 1))
        with pytest.raises(ConnectionClosed) as closed:
            while True:
                op.recv(timeout=5)
        assert closed.value.rcvd is not None and closed.value.rcvd.code == 1009
        # The viewer and the 200 Hz loop carry on.
        seen = states(viewer, 1.0)
        assert len(seen) >= 10 and seen[-1]["tick"] > seen[0]["tick"]
        assert server.ticks > ticks_before
    with joined(ws_url(port, "op")) as op:
        op.recv()
        op.send(stroke_text())
        assert first(op, "plan")["robot"] == "r1"


def test_a_client_that_never_reads_is_dropped_and_costs_the_others_nothing(live):
    server, port = live
    stuck = raw_websocket(port, "view")
    try:
        with joined(ws_url(port, "view")) as viewer:
            viewer.recv()
            wait_for(lambda: len(server.clients) == 2, what="both clients")
            # It answers no ping: the keepalive (0.5 s + 0.5 s here, 5 s + 10 s in serve) drops it.
            ticks = []
            end = time.monotonic() + 10
            while len(server.clients) == 2 and time.monotonic() < end:
                ticks += [m["tick"] for m in states(viewer, 0.25)]
            assert len(server.clients) == 1
            ticks += [m["tick"] for m in states(viewer, 0.5)]
            # Meanwhile the other viewer got its states in order, typically every one (each 6th tick).
            gaps = sorted(b - a for a, b in itertools.pairwise(ticks))
            assert len(ticks) >= 10 and gaps[0] > 0 and gaps[len(gaps) // 2] == 6
    finally:
        stuck.close()


def test_a_slow_page_that_acknowledges_sees_fresh_states_and_one_that_does_not_falls_behind(live):
    server, port = live

    def age_after(seconds: float, *, acknowledge: bool) -> float:
        """Read one state every 0.1 s (a third of the stream's rate): how old is the last one, s?
        ``inf`` if the keepalive dropped the connection: its pong waited behind the backlog too."""
        age = math.inf
        with joined(ws_url(port, "view")) as viewer:
            dt_s = json.loads(viewer.recv())["world"]["dt_s"]
            end = time.monotonic() + seconds
            try:
                while time.monotonic() < end:
                    m = json.loads(viewer.recv())
                    if m["type"] != "state":
                        continue
                    age = (server.loop.latest()["tick"] - m["tick"]) * dt_s
                    if acknowledge:
                        viewer.send(json.dumps({"type": "ack", "tick": m["tick"]}))
                    time.sleep(0.1)
            except ConnectionClosed:
                return math.inf
        return age

    # At most two unacknowledged, 0.1 s apart, and the stream's 1/30 s: about 0.25 s; the 0.5 s keepalive
    # is answered in time.
    assert age_after(3.0, acknowledge=True) < 0.5
    # Without: the socket buffers and the client's queue hold what was written (0.7 s more each second),
    # past this test's keepalive.
    assert age_after(3.0, acknowledge=False) > 1.0
    assert server.counters.rate_limited == 0  # the acknowledgements are not charged to the budget


def vanish(ws) -> None:
    """The phone's network goes away: the socket is reset, with no close frame and no finger lift."""
    ws.socket.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    ws.socket.close()


def r1_status(server) -> Status:
    """r1's status in the newest state the server has."""
    (r1,) = [r for r in server.loop.latest()["robots"] if r["id"] == "r1"]
    return Status(r1["status"])


def test_an_operator_vanishing_mid_stroke_starts_nothing_and_the_rest_carries_on(live):
    server, port = live
    with joined(ws_url(port, "view")) as viewer:
        viewer.recv()
        with joined(ws_url(port, "op")) as op:
            op.recv()
            for n in (20, 40, 60):
                op.send(stroke_text(n=n, preview=True))
                time.sleep(0.05)
            vanish(op)
            wait_for(lambda: len(server.clients) == 1, what="the server to notice")
        seen = states(viewer, 0.5)
        assert r1_status(server) == Status.IDLE
        assert len(seen) >= 5 and seen[0]["robots"][0]["status"] == Status.IDLE
        # A stroke that was finished before the operator vanished is driven.
        with joined(ws_url(port, "op")) as op:
            op.recv()
            op.send(stroke_text())
            wait_for(lambda: r1_status(server) != Status.IDLE, what="the route to start")
            vanish(op)
            wait_for(lambda: len(server.clients) == 1, what="the server to notice")
        moving = states(viewer, 0.5)[-1]["robots"][0]
        assert moving["status"] in (Status.FOLLOWING, Status.AVOIDING)
        assert max(abs(v) for v in moving["wheels_m_s"]) > 0


def _serve(port: int, log_path, *extra: str) -> tuple[subprocess.Popen, str]:
    out = open(log_path, "wb")  # noqa: SIM115 (closed with the process)
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "fingerdrive",
            "serve",
            "--port",
            str(port),
            "--scenario",
            "serve_default",
            *extra,
        ],
        stdout=out,
        stderr=subprocess.STDOUT,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        m = re.search(r"operator \(can drive\):\s+\S+\?token=(\S+)", log_path.read_text())
        if m:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                    return p, m.group(1)
            except OSError:
                pass
        assert p.poll() is None, log_path.read_text()
        time.sleep(0.05)
    raise AssertionError(log_path.read_text())


def test_a_restart_with_the_same_scenario_starts_the_same_world_and_refuses_the_old_links(
    tmp_path, free_port
):
    port = free_port
    first_run, token = _serve(port, tmp_path / "first.log")
    try:
        with joined(ws_url(port, token)) as op:
            welcome = first(op, "welcome")
            start = first(op, "state")
            op.send(stroke_text())
            first(op, "plan")
        first_run.send_signal(signal.SIGTERM)
        first_run.wait(15)
        assert "every robot commanded to rest" in (tmp_path / "first.log").read_text()
        second_run, new_token = _serve(port, tmp_path / "second.log")  # the same port, at once
    finally:
        if first_run.poll() is None:
            first_run.kill()
    try:
        assert new_token != token
        # The old operator link, replayed: refused in the handshake (a close before accept is HTTP 403).
        with pytest.raises(InvalidStatus) as refused, joined(ws_url(port, token)):
            pass
        assert refused.value.response.status_code == 403
        wait_for(lambda: "wrong token" in (tmp_path / "second.log").read_text(), 5, "the refusal logged")
        with joined(ws_url(port, new_token)) as op:
            again = first(op, "welcome")
            state = first(op, "state")
        assert again["world"] == welcome["world"]
        for before, after in zip(start["robots"], state["robots"], strict=True):
            assert after["id"] == before["id"] and after["status"] == Status.IDLE
            assert after["pose"] == pytest.approx(before["pose"], abs=1e-6)
    finally:
        second_run.kill()
        second_run.wait(10)


def test_a_killed_server_leaves_its_loop_to_stop_the_robots_and_close_the_recording(
    tmp_path, free_port, loop_pid, wait_gone
):
    rec = tmp_path / "serve.mcap"
    server, token = _serve(free_port, tmp_path / "serve.log", "--record", str(rec))
    try:
        loop = loop_pid(server.pid)
        with joined(ws_url(free_port, token)) as op:
            first(op, "welcome")
            op.send(stroke_text())
            first(op, "plan")
            moving = [s for s in states(op, 1.0) if s["robots"][0]["status"] != Status.IDLE]
            assert moving, "the route never started"
            server.kill()
            wait_gone(loop, 5.0)
    finally:
        server.kill()
        server.wait(10)
    # It stopped every robot and closed the recording in order: the file is whole and replays.
    inputs = [m["kind"] for m in json_messages(rec, "/fingerdrive/input")]
    assert inputs == ["follow", "stop_all"], inputs
    report = replay(rec)
    assert report.reproduces and report.ticks > 200, report
    assert "the server is gone: every robot is stopped" in (tmp_path / "serve.log").read_text()


def test_a_server_whose_loop_has_died_says_so_and_stops(tmp_path, free_port, loop_pid):
    log = tmp_path / "serve.log"
    server, token = _serve(free_port, log)
    try:
        with joined(ws_url(free_port, token)) as op:
            first(op, "welcome")
            os.kill(loop_pid(server.pid), signal.SIGKILL)
            # It can command nothing: it says why and exits with an error, for whatever restarts it.
            assert server.wait(10) == 1
            with pytest.raises(ConnectionClosed):
                while True:
                    op.recv(timeout=5)
        text = log.read_text()
        assert "the 200 Hz loop's process has ended (exit code -9)" in text
        assert "fingerdrive serve: error: the 200 Hz loop's process has ended" in text, text
    finally:
        server.kill()
        server.wait(10)


def test_ctrl_c_stops_serve_in_order_without_a_traceback(tmp_path, free_port):
    log = tmp_path / "serve.log"
    server, _ = _serve(free_port, log)
    try:
        server.send_signal(signal.SIGINT)
        # 130, as a shell reports a command ended by Ctrl-C, when uvicorn raises it again once it has
        # shut down; 0 when the signal came before it could (it then stops all the same).
        assert server.wait(15) in (0, 130)
    finally:
        server.kill()
        server.wait(10)
    text = log.read_text()
    assert "stopped: every robot commanded to rest" in text and "Traceback" not in text, text
