import contextlib
import dataclasses
import json
import math
import re
import threading
import time

import numpy as np
import pytest
from starlette.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from fingerdrive.cli import _with_robots
from fingerdrive.errors import ParameterError
from fingerdrive.io.scenario import load_scenario
from fingerdrive.online.tracker import Status
from fingerdrive.server.app import Server, Tokens, create_app
from fingerdrive.server.protocol import MAX_MESSAGE_BYTES
from fingerdrive.server.session import Session, _crosses


@pytest.fixture
def server():
    # The session stays in this process, stepped by the test (no 200 Hz loop).
    return Server(Session(load_scenario("serve_default")), Tokens(operator="op", viewer="view"))


def client(server):
    return TestClient(create_app(server))


HELLO = json.dumps({"type": "hello", "version": 1})


@contextlib.contextmanager
def joined(c, token):
    """A socket that has said hello, as every client must first."""
    with c.websocket_connect(f"/ws?token={token}") as ws:
        ws.send_text(HELLO)
        yield ws


def stroke(width=750, height=500, **extra):
    # r1 stands at (1.5, 2.0) m; on a 750 x 500 px canvas the 15 x 10 m workspace is 50 px per metre.
    return {
        "type": "stroke",
        "samples": [[75, 400, 0.0], [200, 390, 0.2], [400, 380, 0.4]],
        "width": width,
        "height": height,
        **extra,
    }


def test_the_page_needs_a_token(server):
    with client(server) as c:
        assert c.get("/").status_code == 401
        assert c.get("/?token=wrong").status_code == 401
        r = c.get("/?token=op")
        assert r.status_code == 200 and "touch-action" not in r.text and "app.js" in r.text
        assert c.get("/static/style.css").text.count("touch-action: none") == 1
    assert server.counters.refused_token == 2


def test_an_operator_stroke_plans_and_starts_the_robot(server):
    with client(server) as c, joined(c, "op") as ws:
        welcome = json.loads(ws.receive_text())
        assert welcome["type"] == "welcome" and welcome["role"] == "operator"
        assert [r["id"] for r in welcome["world"]["robots"]] == ["r1", "r2", "r3"]
        ws.send_text(json.dumps(stroke(preview=True)))
        preview = json.loads(ws.receive_text())
        assert preview["type"] == "preview" and preview["robot"] == "r1" and preview["waypoints_m"]
        assert server.loop.session.sim.tracker.status[0] == Status.IDLE  # a preview starts nothing
        ws.send_text(json.dumps(stroke()))
        plan = json.loads(ws.receive_text())
        assert plan["type"] == "plan" and plan["robot"] == "r1"
        assert len(plan["path_m"]) == len(plan["speed_m_s"])
        assert server.loop.session.sim.tracker.status[0] == Status.FOLLOWING
    # Shutting the server down stops every robot.
    assert server.loop.session.sim.tracker.status[0] == Status.IDLE


def test_several_selected_robots_get_the_route_as_a_formation(server):
    with client(server) as c, joined(c, "op") as ws:
        ws.receive_text()
        ws.send_text(json.dumps(stroke(robots=["r1", "r2", "r3"])))
        plans = [json.loads(ws.receive_text()) for _ in range(3)]
    ends = {p["robot"]: p["waypoints_m"][-1] for p in plans}
    assert set(ends) == {"r1", "r2", "r3"}
    # Driving east, r3 (the northernmost) keeps the left place, r1 the right: no one crosses.
    assert ends["r1"][1] < ends["r2"][1] < ends["r3"][1]
    assert ends["r3"][1] - ends["r1"][1] == pytest.approx(2.0, abs=0.2)


def test_bad_messages_get_an_error_and_the_connection_carries_on(server):
    with client(server) as c, joined(c, "op") as ws:
        ws.receive_text()
        for bad in (
            "{oops",
            '{"type": "dance"}',
            json.dumps({"type": "stroke", "samples": [[1, 1, 0]], "width": 9, "height": 9}),
        ):
            ws.send_text(bad)
            assert json.loads(ws.receive_text())["type"] == "error"
        ws.send_bytes(b"\x00\x01")
        assert "binary" in json.loads(ws.receive_text())["message"]
        ws.send_text(json.dumps({"type": "control", "action": "estop"}))
        assert json.loads(ws.receive_text()) == {"type": "control", "action": "estop", "robot": None}
        ws.send_text(json.dumps(stroke()))
        assert "emergency stop" in json.loads(ws.receive_text())["message"]
    assert server.counters.bad_messages >= 4


def test_viewers_cannot_command(server):
    with client(server) as c, joined(c, "view") as ws:
        assert json.loads(ws.receive_text())["role"] == "viewer"
        ws.send_text(json.dumps(stroke()))
        assert "read-only" in json.loads(ws.receive_text())["message"]
    assert server.counters.refused_command == 1
    assert server.loop.session.sim.tracker.status[0] == Status.IDLE


def test_missing_token_and_foreign_origin_are_refused(server):
    with client(server) as c:
        for url, headers in (
            ("/ws", {}),
            ("/ws?token=nope", {}),
            ("/ws?token=op", {"origin": "http://evil.example"}),
        ):
            with pytest.raises(WebSocketDisconnect), c.websocket_connect(url, headers=headers) as ws:
                ws.receive_text()
    assert server.counters.refused_token == 2 and server.counters.refused_origin == 1


def test_a_flood_is_rate_limited_and_the_rest_carries_on(server):
    with client(server) as c, joined(c, "op") as ws:
        ws.receive_text()
        for _ in range(200):
            ws.send_text('{"type": "hello", "version": 1}')
        ws.send_text('{"type": "control", "action": "pause"}')
        seen = [json.loads(ws.receive_text()) for _ in range(5)]
        assert any("too many messages" in m.get("message", "") for m in seen)
    assert server.counters.rate_limited > 0


def test_controls_and_obstacles(server):
    s = server.loop.session
    with client(server) as c, joined(c, "op") as ws:
        ws.receive_text()
        ws.send_text(json.dumps({"type": "add_obstacle", "center_m": [7.0, 2.0], "radius_m": 0.3}))
        assert len(json.loads(ws.receive_text())["circles"]) == 3
        ws.send_text(
            json.dumps(
                {"type": "add_obstacle", "center_m": [7.0, 5.0], "radius_m": 0.3, "velocity_m_s": [0, 1]}
            )
        )
        assert len(json.loads(ws.receive_text())["moving_radii_m"]) == 3
        ws.send_text(json.dumps({"type": "remove_obstacle", "kind": "static", "index": 2}))
        assert len(json.loads(ws.receive_text())["circles"]) == 2
        ws.send_text(json.dumps({"type": "set", "tolerance_m": 0.2, "speed_limits_m_s": {"r1": 0.8}}))
        assert json.loads(ws.receive_text())["tolerance_m"] == 0.2
        ws.send_text(json.dumps(stroke()))
        ws.receive_text()
        ws.send_text(json.dumps({"type": "control", "action": "undo", "robot": "r1"}))
        ws.receive_text()
    assert s.sim.robot_params[0].max_wheel_speed_m_s == 0.8
    assert s.sim.tracker.status[0] == Status.IDLE


def test_the_state_stream_reaches_every_client(server):
    with (
        client(server) as c,
        joined(c, "op") as a,
        joined(c, "view") as b,
    ):
        a.receive_text()
        b.receive_text()
        for _ in range(7):
            server.loop.session.step()
        server.broadcast(with_paths=True)
        for ws in (a, b):
            m = json.loads(ws.receive_text())
            assert m["type"] == "state" and m["tick"] == 7 and len(m["robots"]) == 3 and m["clients"] == 2


def test_a_map_scenario_sends_its_occupied_cells_as_runs():
    session = Session(load_scenario("warehouse_map"))
    m = session.world_message()["map"]
    grid = session.sim.world.grid
    painted = sum(length for _, _, length in m["runs"])
    assert painted == int(grid.occupied.sum())
    assert (m["rows"], m["cols"]) == grid.occupied.shape
    row, col, length = m["runs"][0]
    assert grid.occupied[row, col : col + length].all()


def test_strokes_are_planned_on_a_snapshot_and_started_separately():
    from fingerdrive.server.protocol import Control, ProtocolError, decode

    session = Session(load_scenario("serve_default"))
    msg = decode(json.dumps(stroke()))
    view = session.snapshot()
    plans = session.plan_stroke(msg, view)
    assert [rid for rid, _ in plans] == ["r1"]
    assert session.sim.tracker.status[0] == Status.IDLE  # planning changed nothing
    session.control(Control("estop", None))  # the operator stops everything meanwhile
    with pytest.raises(ProtocolError, match="emergency stop"):
        session.start(plans)
    session.control(Control("release", None))
    session.start(plans)
    assert session.sim.tracker.status[0] == Status.FOLLOWING
    # The robot is on its way before the plan's profile (the page's colours) is computed.
    assert "profile" not in vars(plans[0][1])
    message = session.plan_message(*plans[0])
    assert message["robot"] == "r1" and len(message["speed_m_s"]) == len(message["path_m"])


def test_the_state_sends_the_on_line_path_ahead_of_the_robot():
    """Issue 24, item 8: ``path_m`` in the state is the path from the robot to its goal, not the whole
    curve with the stretch driven, where the page drew hooks and spikes behind the robot."""
    from fingerdrive.server.protocol import decode

    session = Session(load_scenario("serve_default"))
    plans = session.plan_stroke(decode(json.dumps(stroke())), session.snapshot())
    session.start(plans)
    goal = plans[0][1].waypoints_m[-1]
    for _ in range(300):
        session.sim.step()
    robot = session.state_message(with_paths=True)["robots"][0]
    assert robot["status"] in (Status.FOLLOWING, Status.AVOIDING)
    assert math.dist(robot["path_m"][0], robot["pose"][:2]) < 0.01
    assert math.dist(robot["path_m"][-1], goal) < 1e-3
    assert math.dist(robot["path_m"][0], plans[0][1].waypoints_m[0]) > 0.5  # not from the start


HOSTILE = [
    '{"type": "stroke", "samples": "x", "width": 750, "height": 500}',
    '{"type": "stroke", "samples": [[1, NaN, 0], [2, 2, 0.1]], "width": 750, "height": 500}',
    '{"type": "stroke", "samples": [[1e308, 1e308, 0], [-1e308, 2, 0.1]], "width": 750, "height": 500}',
    '{"type": "stroke", "samples": [[1, 1, 0], [2, 2, 0.1]], "width": 0, "height": 500}',
    '{"type": "control", "action": 5}',
    '{"type": "control", "action": "selfdestruct"}',
    '{"type": "set", "tolerance_m": "big"}',
    '{"type": "set", "tolerance_m": -1}',
    '{"type": "add_obstacle", "center_m": [1], "radius_m": 1}',
    '{"type": "add_obstacle", "center_m": [1e308, 1e308], "radius_m": 1e308}',
    '{"type": "add_obstacle", "center_m": [5, 5], "radius_m": Infinity}',
    '{"type": "remove_obstacle", "kind": "static", "index": 99}',
    '{"type": "remove_obstacle", "kind": "static", "index": -1}',
    "[1, 2, 3]",
    '"stroke"',
    "null",
    '{"type": null}',
    '{"type": "stroke"',
    "",
]


def test_hostile_messages_each_get_an_error_and_change_nothing(server):
    with client(server) as c, joined(c, "op") as ws:
        ws.receive_text()
        obstacles = len(server.loop.session.sim.world.circles)
        for bad in HOSTILE:
            ws.send_text(bad)
            reply = json.loads(ws.receive_text())
            assert reply["type"] == "error", (bad, reply)
        assert len(server.loop.session.sim.world.circles) == obstacles
        assert (server.loop.session.sim.tracker.status == Status.IDLE).all()
        ws.send_text(json.dumps(stroke()))  # and the connection still works
        assert json.loads(ws.receive_text())["type"] == "plan"
    assert server.counters.bad_messages == len(HOSTILE)


def test_a_viewer_can_use_no_command_at_all(server):
    commands = [
        stroke(),
        {"type": "control", "action": "estop"},
        {"type": "set", "tolerance_m": 0.2},
        {"type": "add_obstacle", "center_m": [7, 7], "radius_m": 0.3},
        {"type": "remove_obstacle", "kind": "static", "index": 0},
    ]
    with client(server) as c, joined(c, "view") as ws:
        ws.receive_text()
        for cmd in commands:
            ws.send_text(json.dumps(cmd))
            assert "read-only" in json.loads(ws.receive_text())["message"]
    assert server.counters.refused_command == len(commands)
    assert not server.loop.session.estopped and len(server.loop.session.sim.world.circles) == 2


def test_tokens_in_the_wrong_place_or_guessed_are_refused(server):
    import secrets

    with client(server) as c:
        for url, headers in (
            ("/ws", {"authorization": "Bearer op"}),
            ("/ws", {"cookie": "token=op"}),
            ("/ws?tok=op", {}),
            ("/ws?token=OP", {}),
            ("/ws?token=op%20", {}),
        ):
            with pytest.raises(WebSocketDisconnect), c.websocket_connect(url, headers=headers) as ws:
                ws.receive_text()
        guesses = [secrets.token_urlsafe(24) for _ in range(200)]
        assert all(server.tokens.role(g) is None for g in guesses)
    assert server.counters.refused_token == 5


def test_token_checks_compare_both_tokens_in_constant_time(monkeypatch):
    import hmac

    from fingerdrive.server import app

    calls = []
    original = hmac.compare_digest

    def counting(a, b):
        calls.append((len(a), len(b)))
        return original(a, b)

    monkeypatch.setattr(app.hmac, "compare_digest", counting)
    tokens = Tokens(operator="op-secret", viewer="view-secret")
    for presented in ("op-secret", "view-secret", "nope", None, "op-secre"):
        calls.clear()
        tokens.role(presented)
        assert len(calls) == 2, presented  # both comparisons, whatever matched


def test_the_undo_history_is_bounded():
    from fingerdrive.server.protocol import decode
    from fingerdrive.server.session import UNDO_DEPTH

    session = Session(load_scenario("serve_default"))
    msg = decode(json.dumps(stroke()))
    for _ in range(UNDO_DEPTH + 15):
        session.start(session.plan_stroke(msg, session.snapshot()), msg)
    assert len(session.plans["r1"]) == UNDO_DEPTH


def test_the_event_history_is_bounded_and_a_recording_still_gets_every_event(tmp_path):
    from fingerdrive.io.record import json_messages
    from fingerdrive.server.protocol import decode
    from fingerdrive.server.session import EVENT_HISTORY

    recorders = []

    def factory(sim):
        from fingerdrive.io.record import Recorder

        recorders.append(Recorder(tmp_path / "run.mcap", metadata={}).attach(sim))
        return recorders[-1]

    session = Session(load_scenario("serve_default"), recorder_factory=factory)
    msg = decode(json.dumps(stroke(robots=["r1"])))
    for _ in range(EVENT_HISTORY + 50):  # each start is a "route" event
        session.start(session.plan_stroke(msg, session.snapshot()), msg)
        session.step()
    session.close()
    assert len(session.sim.events) == EVENT_HISTORY
    recorded = [m for m in json_messages(tmp_path / "run.mcap", "/fingerdrive/event") if m["kind"] == "route"]
    assert len(recorded) == EVENT_HISTORY + 50


def test_an_unknown_loop_priority_is_refused():
    with pytest.raises(ParameterError, match="loop_priority"):
        Server(Session(load_scenario("serve_default")), loop_priority="urgent")


def test_a_client_mailbox_keeps_replies_in_order_and_only_the_newest_state():
    from fingerdrive.server.app import URGENT_DEPTH, Client

    c = Client(None, "viewer")  # type: ignore[arg-type]
    for tick in range(3):
        c.offer_state(f"state {tick}", tick)
    for i in range(URGENT_DEPTH + 2):
        c.send_soon(f"reply {i}")
    sent = list(iter(c.next_message, None))
    assert sent == [f"reply {i}" for i in range(2, URGENT_DEPTH + 2)] + ["state 2"]
    assert c.states_dropped == 2 and c.next_message() is None


def test_a_client_that_acknowledges_has_at_most_two_states_unacknowledged():
    from fingerdrive.server.app import MAX_UNACKED, Client

    c = Client(None, "viewer")  # type: ignore[arg-type]
    c.offer_state("state 6", 6)
    assert c.next_message() == "state 6" and not c.unacked  # not acknowledging (yet): no limit
    assert not c.acknowledge(6)  # nothing was waiting for it; from now on states are counted
    sent = []
    for tick in range(12, 60, 6):
        c.offer_state(f"state {tick}", tick)
        sent += list(iter(c.next_message, None))
    assert sent == ["state 12", "state 18"] and len(c.unacked) == MAX_UNACKED
    c.send_soon("event")  # replies and events are never held back
    assert c.next_message() == "event" and c.next_message() is None
    assert c.acknowledge(12) and c.next_message() == "state 54"  # the newest, not the next in line
    assert list(c.unacked) == [18, 54] and c.acknowledge(60) and not c.unacked


# ---- hostile and heavy input (each case was a traceback, a stall or a silent acceptance before) ----


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        ("[" * 1000 + "]" * 1000, "nested 1000 deep"),
        ('{"a":' * 2000 + "1" + "}" * 2000, "nested 2000 deep"),
        ('{"type": "ack", "tick": ' + "9" * 5000 + "}", "5000 digits"),
        ('{"type": "set", "tolerance_m": ' + "9" * 400 + "}", "400 digits"),
    ],
)
@pytest.mark.parametrize("token", ["op", "view"])
def test_malformed_messages_get_an_error_and_the_connection_carries_on(server, raw, match, token):
    with client(server) as c, joined(c, token) as ws:
        ws.receive_text()
        ws.send_text(raw)
        reply = json.loads(ws.receive_text())
        assert reply["type"] == "error"
        # A viewer's long message is refused as a command, unread; anything short is read and refused.
        assert re.search(match, reply["message"]) or (token == "view" and "read-only" in reply["message"])
        ws.send_text(json.dumps({"type": "ack", "tick": 0}))
        ws.send_text(json.dumps({"type": "control", "action": "pause"}))
        reply = json.loads(ws.receive_text())
        assert reply["type"] == ("control" if token == "op" else "error")


def test_every_message_before_hello_and_a_hello_of_another_version_is_refused(server):
    with client(server) as c, c.websocket_connect("/ws?token=op") as ws:
        ws.receive_text()
        ws.send_text(json.dumps({"type": "control", "action": "estop"}))
        assert "send hello first" in json.loads(ws.receive_text())["message"]
        ws.send_text(json.dumps(stroke(samples=[[75, 400, 0.0], [200, 390, 0.2]] * 100)))
        assert "send hello first" in json.loads(ws.receive_text())["message"]
        for version in ("1.0", "true", '"1"', "2"):
            ws.send_text(f'{{"type": "hello", "version": {version}}}')
            assert "not supported" in json.loads(ws.receive_text())["message"]
        ws.send_text(json.dumps({"type": "control", "action": "pause"}))
        assert "send hello first" in json.loads(ws.receive_text())["message"]
        ws.send_text(HELLO)
        ws.send_text(json.dumps({"type": "control", "action": "pause"}))
        assert json.loads(ws.receive_text())["type"] == "control"
    assert not server.loop.session.estopped


def test_an_ambiguous_token_is_refused(server):
    with client(server) as c:
        assert c.get("/?token=bad&token=op").status_code == 401
        assert c.get("/?token=op&token=op").status_code == 401
        with pytest.raises(WebSocketDisconnect), c.websocket_connect("/ws?token=bad&token=op") as ws:
            ws.receive_text()
    assert server.counters.refused_token == 3


def test_duplicate_robots_and_fast_walkers_are_refused(server):
    s = server.loop.session
    with client(server) as c, joined(c, "op") as ws:
        ws.receive_text()
        ws.send_text(json.dumps(stroke(robots=["r1"] * 64)))
        assert "more than once" in json.loads(ws.receive_text())["message"]
        for v in ([1e308, 1e308], [1e6, 0.0]):
            ws.send_text(
                json.dumps(
                    {"type": "add_obstacle", "center_m": [7.0, 5.0], "radius_m": 0.3, "velocity_m_s": v}
                )
            )
            assert "velocity_m_s" in json.loads(ws.receive_text())["message"]
    assert len(s.sim.world.moving) == 2 and s.sim.tracker.status[0] == Status.IDLE


def test_a_preview_for_an_unknown_robot_or_for_no_robot_has_no_path(server):
    with client(server) as c, joined(c, "op") as ws:
        ws.receive_text()
        ws.send_text(json.dumps(stroke(robots=["r9"], preview=True)))
        reply = json.loads(ws.receive_text())
        assert reply["robot"] is None and reply["path_m"] == [] and "unknown robot" in reply["note"]
        far = {"samples": [[400, 100, 0.0], [500, 120, 0.2], [600, 150, 0.4]]}
        ws.send_text(json.dumps(stroke(preview=True, **far)))
        reply = json.loads(ws.receive_text())
        assert reply["robot"] is None and "no robot is selected" in reply["note"]


def test_bytes_are_charged_on_arrival(server):
    samples = [[75 + i // 40, 400 - i // 100, round(i / 240, 2)] for i in range(14_000)]
    big = json.dumps(stroke(samples=samples, preview=True, robots=["r1"]), separators=(",", ":"))
    assert 200_000 < len(big) <= MAX_MESSAGE_BYTES
    with client(server) as c, joined(c, "op") as ws:
        ws.receive_text()
        for _ in range(8):
            ws.send_text(big)
        replies = [json.loads(ws.receive_text()) for _ in range(8)]
    refused = [m for m in replies if "too many bytes" in m.get("message", "")]
    assert 2 <= len(refused) <= 6 and server.counters.rate_limited == len(refused)


def test_a_viewer_flooding_long_messages_has_them_refused_unread(server):
    big = json.dumps(stroke(samples=[[75 + i // 40, 400, i / 240] for i in range(5_000)]))
    with client(server) as c, joined(c, "view") as ws:
        ws.receive_text()
        for _ in range(3):
            ws.send_text(big)
            assert "read-only" in json.loads(ws.receive_text())["message"]
    assert server.counters.refused_command == 3 and server.counters.bad_messages == 0


def test_the_emergency_stop_is_applied_while_strokes_wait_for_the_planning_thread(server):
    """STOP is not queued behind planning: with the planning thread held, a stroke waits and STOP is
    applied at once; the stroke, planned afterwards, is refused."""
    s = server.loop.session
    hold = threading.Event()
    with client(server) as c, joined(c, "op") as a, joined(c, "op") as b:
        a.receive_text()
        b.receive_text()
        busy = server.planner.submit(hold.wait, 10.0)
        a.send_text(json.dumps(stroke()))
        b.send_text(json.dumps({"type": "control", "action": "estop"}))
        assert json.loads(b.receive_text()) == {"type": "control", "action": "estop", "robot": None}
        assert s.estopped and not busy.done()
        assert json.loads(a.receive_text())["action"] == "estop"  # the echo reaches every client
        hold.set()
        assert "emergency stop" in json.loads(a.receive_text())["message"]
    assert s.sim.tracker.status[0] == Status.IDLE


def test_a_stroke_sent_in_pieces_as_the_page_does_previews_and_drives(server):
    """15,000 samples (a minute at 240 Hz) in pieces of 250, each a preview, then the last piece."""
    samples = [[75 + i * 0.04, 400 - i * 0.01, round(i / 240, 3)] for i in range(15_000)]
    s = server.loop.session
    with client(server) as c, joined(c, "op") as ws:
        ws.receive_text()
        previews = 0
        for k in range(0, 15_000, 250):
            last = k + 250 >= 15_000
            ws.send_text(json.dumps(stroke(id=5, offset=k, samples=samples[k : k + 250], preview=not last)))
            if not last:
                m = json.loads(ws.receive_text())
                assert m["type"] == "preview" and m["stroke"] == 5 and m["robot"] == "r1"
                previews += 1
        plan = json.loads(ws.receive_text())
        assert plan["type"] == "plan" and plan["robot"] == "r1"
        assert s.sim.tracker.status[0] == Status.FOLLOWING
    assert previews == 59
    # The route runs the whole stroke: from about x = 1.5 m to 1.5 + 15,000 * 0.04 / 50 = 13.5 m.
    assert plan["waypoints_m"][-1][0] == pytest.approx(13.5, abs=0.1)


def test_a_piece_out_of_order_names_its_stroke(server):
    with client(server) as c, joined(c, "op") as ws:
        ws.receive_text()
        ws.send_text(json.dumps(stroke(id=3, offset=0, preview=True)))
        assert json.loads(ws.receive_text())["type"] == "preview"
        ws.send_text(json.dumps(stroke(id=3, offset=10, preview=False)))
        reply = json.loads(ws.receive_text())
        assert reply["type"] == "error" and reply["stroke"] == 3 and "from offset 0" in reply["message"]


# ---- the console's second pass: edited routes, late joiners, formations ----


def test_an_edited_route_is_previewed_then_driven_through_exactly_its_waypoints(server):
    s = server.loop.session
    waypoints = [[4.0, 2.5], [6.0, 1.5], [8.0, 2.0]]
    with client(server) as c, joined(c, "op") as a, joined(c, "view") as b:
        a.receive_text()
        b.receive_text()
        a.send_text(
            json.dumps({"type": "route", "robot": "r1", "waypoints_m": waypoints, "preview": True, "id": 9})
        )
        preview = json.loads(a.receive_text())
        assert preview["type"] == "preview" and preview["stroke"] == 9 and preview["robot"] == "r1"
        assert preview["waypoints_m"] == [[1.5, 2.0], *waypoints]  # from the robot, no point dropped
        assert s.sim.tracker.status[0] == Status.IDLE
        a.send_text(json.dumps({"type": "route", "robot": "r1", "waypoints_m": waypoints}))
        plan = json.loads(a.receive_text())
        assert plan["type"] == "plan" and plan["waypoints_m"] == preview["waypoints_m"]
        assert json.loads(b.receive_text())["type"] == "plan"  # every client sees the new route
        assert s.sim.tracker.status[0] == Status.FOLLOWING
        a.send_text(json.dumps({"type": "route", "robot": "r7", "waypoints_m": waypoints, "id": 2}))
        reply = json.loads(a.receive_text())
        assert "unknown robot" in reply["message"] and reply["stroke"] == 2


def test_a_page_that_joins_late_is_sent_the_plans_of_the_robots_driving_and_their_segment(server):
    s = server.loop.session
    with client(server) as c:
        with joined(c, "op") as a:
            a.receive_text()
            a.send_text(json.dumps(stroke()))
            a.receive_text()
        for _ in range(40):
            s.step()
        with joined(c, "view") as late:
            welcome = json.loads(late.receive_text())
            assert [p["robot"] for p in welcome["plans"]] == ["r1"] and welcome["plans"][0]["path_m"]
            server.broadcast(with_paths=False)
            robots = json.loads(late.receive_text())["robots"]
    assert robots[0]["segment"] == s.sim.tracker.k[0] and "segment" not in robots[1]


def test_a_scenario_s_scripted_routes_start_when_the_first_client_watches():
    session = Session(load_scenario("warehouse_map"))
    for _ in range(20):
        session.step()
    assert (session.sim.tracker.status == Status.IDLE).all()
    session.watched_by(1)
    session.step()
    assert (session.sim.tracker.status == Status.FOLLOWING).any()


def test_a_formation_drawn_from_behind_with_a_jittery_start_does_not_cross(server):
    # r1 at (1.5, 2), r2 at (1.5, 5); the stroke starts behind them (x = 0.5 m) and drives east at
    # y = 3.5 m, its first samples wobbling as a finger's do.
    wobble = [[25, 325, 0.0], [24, 323, 0.004], [23, 328, 0.008], [25, 322, 0.012], [24, 326, 0.016]]
    samples = wobble + [[25 + 10 * i, 325, 0.02 + 0.01 * i] for i in range(1, 60)]
    with client(server) as c, joined(c, "op") as ws:
        ws.receive_text()
        ws.send_text(json.dumps(stroke(samples=samples, robots=["r1", "r2"])))
        plans = {p["robot"]: p for p in (json.loads(ws.receive_text()) for _ in range(2))}
    (a0, a1), (b0, b1) = (plans[r]["waypoints_m"][:2] for r in ("r1", "r2"))
    assert not _crosses(*np.array([a0, a1, b0, b1]))
    assert (
        plans["r2"]["waypoints_m"][1][1] > plans["r1"]["waypoints_m"][1][1]
    )  # r2, to the north, keeps north


def test_formation_places_are_a_spacing_apart_about_the_route():
    from fingerdrive.server.session import FORMATION_SPACING_M, formation_offsets_m

    assert formation_offsets_m(1).tolist() == [0.0]
    assert formation_offsets_m(3).tolist() == [-FORMATION_SPACING_M, 0.0, FORMATION_SPACING_M]


def test_formation_places_never_make_robots_cross_on_the_way_there():
    from fingerdrive.server.session import _formation_order, _left_normals, formation_offsets_m

    rng = np.random.default_rng(25)
    view = Session(load_scenario("serve_default")).snapshot()
    for _ in range(200):
        n = int(rng.integers(2, 6))
        ids = [f"q{i}" for i in range(n)]
        poses = {r: (*rng.uniform(0, 10, 2), 0.0) for r in ids}
        points = np.cumsum(rng.normal(0.0, 0.3, (40, 2)), axis=0) + rng.uniform(2, 8, 2)
        v = dataclasses.replace(view, ids=tuple(ids), poses=poses)
        order = _formation_order(ids, v, points)
        left = _left_normals(points)[0]
        slots = points[0] + np.outer(formation_offsets_m(n), left)
        ways = [(poses[r][:2], slots[k]) for k, r in enumerate(order)]
        assert sorted(order) == sorted(ids)
        for i in range(n):
            for j in range(i + 1, n):
                assert not _crosses(*ways[i], *ways[j])


def test_a_formation_preview_shows_every_robot(server):
    with client(server) as c, joined(c, "op") as ws:
        ws.receive_text()
        ws.send_text(json.dumps(stroke(robots=["r1", "r2", "r3"], preview=True)))
        preview = json.loads(ws.receive_text())
    assert preview["robot"] == "r1" and sorted(p["robot"] for p in preview["formation"]) == ["r1", "r2", "r3"]
    assert all(p["path_m"] and len(p["path_m"]) == len(p["speed_m_s"]) for p in preview["formation"])


def test_the_links_to_print_for_this_machine_and_for_a_phone_on_the_network(server, monkeypatch):
    from fingerdrive.cli import _qr
    from fingerdrive.server import app

    local = app.describe(server, "127.0.0.1", 8765)
    assert local["operator_url"] == "http://127.0.0.1:8765/?token=op" and local["lan"] == []
    one = app.describe(server, "192.0.2.7", 8765)  # an address of the documentation range
    assert one["lan"] == [
        {"operator_url": "http://192.0.2.7:8765/?token=op", "viewer_url": "http://192.0.2.7:8765/?token=view"}
    ]
    # Bound to every address: this machine's own non-loopback addresses, as its name resolves.
    monkeypatch.setattr(app, "_interface_addresses", lambda: ["127.0.0.1", "203.0.113.9"])
    monkeypatch.setattr(
        app.socket,
        "getaddrinfo",
        lambda *a, **k: [(2, 1, 6, "", ("127.0.1.1", 0)), (2, 1, 6, "", ("198.51.100.4", 0))],
    )
    every = app.describe(server, "0.0.0.0", 9000)
    assert every["operator_url"].startswith("http://127.0.0.1:9000/")
    assert [x["operator_url"] for x in every["lan"]] == [
        "http://198.51.100.4:9000/?token=op",
        "http://203.0.113.9:9000/?token=op",
    ]
    assert "127.0.0.1" in app._interface_addresses()  # this machine's own, asked of the kernel
    code = _qr(every["lan"][0]["operator_url"])
    rows = code.splitlines()
    assert len(rows) >= 12 and {"█", "▀", "▄"} & set(code) and len({len(r) for r in rows}) == 1


def test_what_arrives_is_charged_even_when_refused_and_the_debt_says_how_long_to_leave_it_unread():
    from fingerdrive.server.app import _Bucket

    b = _Bucket(rate=100.0, burst=10.0)
    assert b.spend(10.0) and not b.spend(5.0)  # refused, and charged: 5 owed
    assert 0.045 < b.debt_s() <= 0.05
    assert not b.spend(1e9) and b.allowance == -10.0  # debt is bounded by the burst
    assert 0.095 < b.debt_s() <= 0.1


def test_stop_gets_through_from_a_connection_over_its_budget(server):
    samples = [[75 + i // 40, 400 - i // 100, round(i / 240, 2)] for i in range(14_000)]
    big = json.dumps(stroke(samples=samples, preview=True, robots=["r1"]), separators=(",", ":"))
    with client(server) as c, joined(c, "op") as ws:
        ws.receive_text()
        for _ in range(6):
            ws.send_text(big)
        ws.send_text(json.dumps({"type": "control", "action": "estop"}))
        replies = [json.loads(ws.receive_text()) for _ in range(7)]
    # The 5th and 6th were over the budget (on a loaded machine the budget refills meanwhile, and only
    # the 6th may be); STOP, arriving with the budget in debt, was applied.
    assert 1 <= sum("too many bytes" in m.get("message", "") for m in replies) <= 2
    assert {"type": "control", "action": "estop", "robot": None} in replies and server.loop.session.estopped


@contextlib.contextmanager
def planning_held(server):
    """The planning thread, once it takes a message, holds it until the block ends: ``started`` is set
    when it has one."""
    started, hold = threading.Event(), threading.Event()
    work = server._work

    def held(*args):
        started.set()
        hold.wait(10.0)
        return work(*args)

    server._work = held
    try:
        yield started
    finally:
        hold.set()


def _arrived(server, n):
    """Whether ``n`` messages for the planning thread have arrived (on the server's event loop) and are
    waiting in the one client's queue or were refused, within 10 s."""
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        if server.clients and len(next(iter(server.clients)).work) + server.counters.rate_limited >= n:
            return True
        time.sleep(0.01)
    return False


def test_twenty_routes_for_twenty_robots_at_once_are_all_planned():
    """Every robot can be sent a route at once: with the planning thread busy with the first, the 19
    other routes of 20 robots all wait (none is refused as busy), and each is planned and driven."""
    server = Server(Session(_with_robots(load_scenario("serve_default"), 20)), Tokens(operator="op"))
    s = server.loop.session

    def route(i):
        y = float(s.sim.plant.y_m[i])
        return {
            "type": "route",
            "robot": s.robot_ids[i],
            "waypoints_m": [[5.0, y + (0.3 if i % 2 else -0.3)], [13.5, y]],
        }

    with client(server) as c, joined(c, "op") as ws:
        ws.receive_text()
        with planning_held(server) as started:
            ws.send_text(json.dumps(route(0)))
            assert started.wait(10)
            for i in range(1, 20):
                ws.send_text(json.dumps(route(i)))
            assert _arrived(server, 19)
        replies = [json.loads(ws.receive_text()) for _ in range(20)]
        assert [m["type"] for m in replies] == ["plan"] * 20, [m.get("message") for m in replies]
        assert sorted(m["robot"] for m in replies) == sorted(s.robot_ids)
        assert all(st == Status.FOLLOWING for st in s.sim.tracker.status)
    assert server.counters.rate_limited == 0


def test_a_link_can_queue_sixteen_messages_and_one_per_robot_and_stop_still_comes_first(server):
    """The queue stays bounded: with the planning thread busy with one preview, of 22 more from a link
    of a world of 3 robots, 16 + 3 wait and 3 are refused as busy; STOP, sent after them, is applied
    at once."""
    s = server.loop.session
    preview = {"type": "route", "robot": "r1", "waypoints_m": [[4.0, 2.5], [8.0, 2.0]], "preview": True}
    with client(server) as c, joined(c, "op") as ws:
        ws.receive_text()
        with planning_held(server) as started:
            ws.send_text(json.dumps({**preview, "id": 1}))
            assert started.wait(10)
            for i in range(2, 24):
                ws.send_text(json.dumps({**preview, "id": i}))
            ws.send_text(json.dumps({"type": "control", "action": "estop"}))
            replies = [json.loads(ws.receive_text()) for _ in range(4)]
            assert s.estopped and len(next(iter(server.clients)).work) == 19
    assert sum("busy" in m.get("message", "") for m in replies) == 3
    assert replies[-1] == {"type": "control", "action": "estop", "robot": None}
    assert server.counters.rate_limited == 3


def test_a_stroke_through_a_static_obstacle_is_planned_round_it_and_a_blocked_stretch_is_marked(server):
    """Issue 24, items 3 and 10: the page's routes are planned round the static obstacles (fetched once
    per change of them), and a stretch that cannot be gone round comes with the plan, for the preview
    to mark."""
    with client(server) as c, joined(c, "op") as ws:
        ws.receive_text()
        ws.send_text(json.dumps({"type": "add_obstacle", "center_m": [5.0, 2.2], "radius_m": 0.3}))
        ws.receive_text()
        ws.send_text(json.dumps(stroke(preview=True)))
        preview = json.loads(ws.receive_text())
        assert preview["crossings_m"] == []
        path = np.array(preview["path_m"])
        assert (np.hypot(*(path - [5.0, 2.2]).T) > 0.3 + 0.22 + 0.05).all()
        version = server._statics[0]
        ws.send_text(json.dumps(stroke()))
        plan = json.loads(ws.receive_text())
        assert plan["waypoints_m"] == preview["waypoints_m"] and server._statics[0] == version
        # A circle over the goal: nothing goes round it, and the plan says where.
        ws.send_text(json.dumps({"type": "add_obstacle", "center_m": [8.0, 2.4], "radius_m": 0.5}))
        ws.receive_text()
        ws.send_text(json.dumps(stroke(preview=True)))
        preview = json.loads(ws.receive_text())
        assert server._statics[0] == version + 1
        assert len(preview["crossings_m"]) == 1
        assert math.dist(preview["crossings_m"][0][-1], (8.0, 2.4)) < 0.5
