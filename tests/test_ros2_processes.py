"""fingerdrive's ROS 2 parts as separate processes over real Cyclone DDS, on loopback only.

Each test gets its own ROS_DOMAIN_ID; every participant (the test's own included) is configured for
interface lo, no multicast, peer 127.0.0.1 (``ros2.dds.loopback_config``).
"""

import contextlib
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from cyclonedds.core import Policy, Qos
from cyclonedds.util import duration
from mcap.reader import make_reader
from websockets.sync.client import connect

from fingerdrive.io.record import json_messages, read_messages, read_metadata
from fingerdrive.online.tracker import TrackerParams
from fingerdrive.ros2 import msgs
from fingerdrive.ros2.convert import odom_sample, odometry, poses_from_path
from fingerdrive.ros2.dds import COMMAND_QOS, SENSOR_QOS, Node, loopback_config
from fingerdrive.ros2.link import ODOM_TIMEOUT_S, RobotLink

pytestmark = pytest.mark.slow

_domains = iter(range(140 + os.getpid() % 40, 232))

ROUTE_SOURCE = """
import sys, time, numpy as np
from fingerdrive.ros2 import msgs
from fingerdrive.ros2.convert import path_from_poses
from fingerdrive.ros2.dds import ROUTE_QOS, Node
node = Node.create()
writer = node.writer("robot1", "route", msgs.Path, ROUTE_QOS)
pts = np.array(eval(sys.argv[1]), dtype=float)
d = np.diff(pts, axis=0)
heads = np.arctan2(d[:, 1], d[:, 0])
heads = np.append(heads, heads[-1])
time.sleep(1.0)  # discovery
writer.write(path_from_poses(pts, heads, time.time()))
print("sent", flush=True)
time.sleep(600)
"""

# A route publisher as a ROS 2 node makes one: ROS 2's default QoS profile (reliable, keep last 10,
# volatile, automatic liveliness with an infinite lease), spelled out with cyclonedds itself rather
# than taken from fingerdrive. Publishes the route argv[2] times a second apart, as
# `ros2 topic pub --times N --rate 1` does, then exits (deleting its writer); no points: an empty path.
DEFAULT_QOS_SOURCE = """
import json, sys, time, numpy as np
from cyclonedds.core import Policy, Qos
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from fingerdrive.ros2 import msgs
from fingerdrive.ros2.convert import path_from_poses
from fingerdrive.ros2.dds import Node
qos = Qos(
    Policy.Reliability.Reliable(duration(milliseconds=100)),
    Policy.History.KeepLast(10),
    Policy.Durability.Volatile,
    Policy.Liveliness.Automatic(duration(infinite=True)),
)
node = Node.create()  # only for the loopback participant
writer = DataWriter(node.participant, Topic(node.participant, "rt/robot1/route", msgs.Path), qos=qos)
pts = np.array(json.loads(sys.argv[1]), dtype=float).reshape(-1, 2)
heads = np.zeros(len(pts))
if len(pts):
    d = np.diff(pts, axis=0)
    heads = np.append(np.arctan2(d[:, 1], d[:, 0]), np.arctan2(d[-1, 1], d[-1, 0]))
deadline = time.monotonic() + 10
while writer.get_publication_matched_status().current_count == 0 and time.monotonic() < deadline:
    time.sleep(0.02)
matched = writer.get_publication_matched_status().current_count > 0
print("publisher " + ("matched" if matched else "not matched: incompatible QoS?"), flush=True)
for i in range(int(sys.argv[2])):
    writer.write(path_from_poses(pts, heads, time.time()))
    print("sent", i + 1, flush=True)
    time.sleep(1.0)
"""


class Fleet:
    """The processes of one test and the test's own DDS participant."""

    def __init__(self, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
        self.domain = next(_domains)
        monkeypatch.setenv("ROS_DOMAIN_ID", str(self.domain))
        monkeypatch.delenv("CYCLONEDDS_URI", raising=False)
        self.env = {**os.environ, "ROS_DOMAIN_ID": str(self.domain), "PYTHONUNBUFFERED": "1"}
        self.tmp = tmp_path
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.node = Node.create()
        self.readers: dict[tuple[str, str], object] = {}
        self.connections = contextlib.ExitStack()

    def spawn(self, name: str, *args: str, env: dict[str, str] | None = None) -> subprocess.Popen[bytes]:
        out = open(self.tmp / f"{name}.log", "wb")  # noqa: SIM115 (closed with the process)
        cmd = [sys.executable, "-m", "fingerdrive", *args] if args[0] != "-c" else [sys.executable, *args]
        p = subprocess.Popen(cmd, env={**self.env, **(env or {})}, stdout=out, stderr=subprocess.STDOUT)
        self.procs[name] = p
        return p

    def log(self, name: str) -> str:
        return (self.tmp / f"{name}.log").read_text()

    def wait_log(self, name: str, pattern: str, timeout_s: float = 30.0) -> re.Match[str]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            m = re.search(pattern, self.log(name))
            if m:
                return m
            assert self.procs[name].poll() is None, f"{name} exited:\n{self.log(name)}"
            time.sleep(0.05)
        raise AssertionError(f"{name} never printed {pattern!r}:\n{self.log(name)}")

    def reader(self, ns: str, topic: str):
        key = (ns, topic)
        if key not in self.readers:
            kind = {"odom": msgs.Odometry, "cmd_vel": msgs.Twist}.get(topic, msgs.Path)
            # cmd_vel is read reliably, as a robot base that must not miss its last command would.
            qos = COMMAND_QOS if topic == "cmd_vel" else SENSOR_QOS
            self.readers[key] = self.node.reader(ns, topic, kind, qos)
        return self.readers[key]

    def take(self, ns: str, topic: str) -> list:
        return [s for s in self.reader(ns, topic).take(256) if s.sample_info.valid_data]

    def odom(self, ns: str, timeout_s: float = 20.0):
        deadline = time.monotonic() + timeout_s
        last = None
        while time.monotonic() < deadline:
            got = self.take(ns, "odom")
            if got:
                return odom_sample(got[-1])
            time.sleep(0.02)
        raise AssertionError(f"no odometry from {ns}; last {last}")

    def wait_until(self, ns: str, test, timeout_s: float, what: str):
        deadline = time.monotonic() + timeout_s
        last = None
        while time.monotonic() < deadline:
            for s in self.take(ns, "odom"):
                last = odom_sample(s)
                if test(last):
                    return last
            time.sleep(0.02)
        raise AssertionError(f"{ns} never {what}; last odometry {last}")

    def wait_at_rest(self, ns: str, x_m, y_m, what: str, *, within_m=0.15, below_m_s=0.01, timeout_s=40.0):
        """Odometry of ``ns`` once it is within ``within_m`` of ``(x_m, y_m)`` and slower than
        ``below_m_s``."""
        return self.wait_until(
            ns,
            lambda o: math.hypot(o.x_m - x_m, o.y_m - y_m) < within_m and abs(o.speed_m_s) < below_m_s,
            timeout_s,
            what,
        )

    def hearing_commands(self, ns: str, timeout_s: float = 10.0) -> None:
        """Wait until this reader of ``/ns/cmd_vel`` is matched and hears the moving robot's commands
        (a reader made a moment before a stop may not be discovered yet: a volatile writer's last
        command would never reach it), then drop what it heard so far."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if any(s.linear.x != 0.0 or s.angular.z != 0.0 for s in self.take(ns, "cmd_vel")):
                return
            time.sleep(0.01)
        raise AssertionError(f"heard no moving command on /{ns}/cmd_vel within {timeout_s} s")

    def first_zero_command(self, ns: str, timeout_s: float) -> float:
        """Monotonic time of the first zero cmd_vel to arrive."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for s in self.take(ns, "cmd_vel"):
                if s.linear.x == 0.0 and s.angular.z == 0.0:
                    return time.monotonic()
            time.sleep(0.002)
        raise AssertionError(f"no zero command on /{ns}/cmd_vel within {timeout_s} s")

    def close(self) -> None:
        self.connections.close()
        for p in self.procs.values():
            if p.poll() is None:
                p.kill()
            p.wait(10)


@pytest.fixture
def fleet(tmp_path, monkeypatch):
    f = Fleet(tmp_path, monkeypatch)
    yield f
    f.close()


def moving(o) -> bool:
    return abs(o.speed_m_s) > 0.3


def test_follow_drives_a_simbot_finishes_a_route_whose_source_dies_and_stops_on_sigterm(fleet, tmp_path):
    fleet.spawn("simbot", "simbot", "--ns", "robot1", "--pose", "2,2,0")
    rec = tmp_path / "follow.mcap"
    fleet.spawn("follow", "follow", "--ns", "robot1", "--record", str(rec))
    fleet.wait_log("follow", "odometry: robot at")

    # 1. A route from a source that stays: the robot reaches its end, facing the final heading.
    source = [[2.0, 2.0], [4.0, 2.5], [5.0, 4.0]]
    fleet.spawn("source1", "-c", ROUTE_SOURCE, json.dumps(source))
    fleet.wait_log("follow", "route: 3 poses")
    end = fleet.wait_at_rest("robot1", 5.0, 4.0, "reached (5, 4) and stopped", within_m=0.1, below_m_s=1e-3)
    assert abs(math.remainder(end.heading_rad - math.atan2(1.5, 1.0), math.tau)) < 0.1
    fleet.wait_log("follow", "goal_reached")

    # 2. The route's source is killed mid-route: the route stands, as a ROS message does, and is driven
    # to its end. DDS discovery tells the follower the source is gone when the source's participant
    # lease runs out: 10 s by default, 1 s here, so that it happens while the robot drives.
    fleet.procs["source1"].kill()
    short_lease = loopback_config().replace("<Discovery>", "<Discovery><LeaseDuration>1 s</LeaseDuration>")
    fleet.spawn(
        "source2",
        "-c",
        ROUTE_SOURCE,
        json.dumps([[5.0, 4.0], [5.0, 9.0], [12.0, 9.0]]),
        env={"CYCLONEDDS_URI": short_lease},
    )
    fleet.wait_log("source2", "sent")
    fleet.wait_until("robot1", moving, 20.0, "started the second route")
    fleet.procs["source2"].kill()
    fleet.wait_log("follow", "route source gone: the publisher of the route being driven left", 10.0)
    fleet.wait_at_rest("robot1", 12.0, 9.0, "drove the second route to its end after its source died")
    assert "stopped:" not in fleet.log("follow")

    # 3. SIGTERM while driving: the follower sends zero and exits cleanly, the recording is whole and
    # says why the robot stopped.
    fleet.spawn("source3", "-c", ROUTE_SOURCE, json.dumps([[12.0, 6.0], [8.0, 6.0]]))
    fleet.wait_log("source3", "sent")
    fleet.wait_until("robot1", moving, 20.0, "started the third route")
    fleet.hearing_commands("robot1")
    fleet.procs["follow"].send_signal(signal.SIGTERM)
    fleet.first_zero_command("robot1", 2.0)
    assert fleet.procs["follow"].wait(10) == 0
    assert "stopped after" in fleet.log("follow")
    topics = {t for t, *_ in read_messages(rec)}
    assert {"/fingerdrive/tick", "/fingerdrive/input", "/fingerdrive/event", "/tf", "/scene"} <= topics
    assert "/robots/robot1/pose" in topics
    assert read_metadata(rec)["mode"] == "external"
    events = list(json_messages(rec, "/fingerdrive/event"))
    assert [e["kind"] for e in events].count("stop") == 1
    assert events[-1]["kind"] == "stop" and "shut down" in events[-1]["detail"]
    with open(rec, "rb") as f:
        assert make_reader(f).get_summary() is not None  # finished: footer and summary written


def test_follow_takes_routes_from_a_ros2_default_qos_publisher_and_says_why_it_stops(fleet, tmp_path):
    # A reader that asks for more than ROS 2's default offers (a finite liveliness lease, say) never
    # matches `ros2 topic pub` or a planner node: the robot would never move.
    fleet.spawn("simbot", "simbot", "--ns", "robot1", "--pose", "2,2,0")
    rec = tmp_path / "follow.mcap"
    fleet.spawn("follow", "follow", "--ns", "robot1", "--record", str(rec))
    fleet.wait_log("follow", "odometry: robot at")

    # 1. `ros2 topic pub --times 3`: the route three times a second apart, then the publisher exits,
    # long before the robot is at the end. The repeats are not new routes; the route is driven out.
    fleet.spawn("pub1", "-c", DEFAULT_QOS_SOURCE, json.dumps([[2.0, 2.0], [6.0, 2.5], [10.0, 4.0]]), "3")
    assert fleet.wait_log("pub1", r"publisher (not )?matched").group(0) == "publisher matched"
    fleet.wait_until("robot1", moving, 20.0, "started the route of a default-QoS publisher")
    fleet.wait_log("follow", "route source gone", 15.0)
    fleet.wait_at_rest("robot1", 10.0, 4.0, "reached (10, 4) after its publisher left")
    fleet.wait_log("follow", "goal_reached")
    log = fleet.log("follow")
    assert log.count("route: 3 poses") == 1 and "the same route again from its publisher: ignored" in log
    assert log.index("route source gone") < log.index("goal_reached"), log

    # 2. A publisher that repeats its route every second (`ros2 topic pub`), cancelled from another
    # (`ros2 topic pub --once` of an empty path): the robot stops, and the repeats do not restart it.
    fleet.spawn("pub2", "-c", DEFAULT_QOS_SOURCE, json.dumps([[10.0, 4.0], [10.0, 8.0], [3.0, 8.0]]), "600")
    fleet.wait_until("robot1", moving, 20.0, "started the second route")
    fleet.spawn("cancel", "-c", DEFAULT_QOS_SOURCE, "[]", "1")
    fleet.wait_log("follow", r"stopped: route cancelled \(an empty path on /robot1/route\)")
    fleet.wait_until("robot1", lambda o: abs(o.speed_m_s) < 0.01, 10.0, "stopped after the cancel")
    sent = len(re.findall("sent", fleet.log("pub2")))
    fleet.wait_log("pub2", f"sent {sent + 2}")  # two repeats after the cancel
    time.sleep(0.5)
    assert abs(fleet.odom("robot1").speed_m_s) < 0.01
    assert len(re.findall(r"route: \d+ poses", fleet.log("follow"))) == 2

    fleet.procs["follow"].send_signal(signal.SIGTERM)
    assert fleet.procs["follow"].wait(10) == 0
    events = list(json_messages(rec, "/fingerdrive/event"))
    stops = [e for e in events if e["kind"] == "stop"]
    assert [e["detail"] for e in stops] == ["route cancelled (an empty path on /robot1/route)"]
    lost = [e for e in events if e["kind"] == "source_lost"]
    assert len(lost) == 1 and "driven to its end" in lost[0]["detail"]


def _operator_ws(fleet: Fleet, name: str):
    url = fleet.wait_log(name, r"operator \(can drive\):\s+(\S+)").group(1)
    deadline = time.monotonic() + 20
    while True:  # the link is printed just before uvicorn listens
        try:
            ws_url = url.replace("http://", "ws://").replace("/?", "/ws?")
            ws = fleet.connections.enter_context(connect(ws_url, open_timeout=10))
            ws.send(json.dumps({"type": "hello", "version": 1}))  # every client's first message
            break
        except ConnectionRefusedError:
            assert time.monotonic() < deadline, fleet.log(name)
            time.sleep(0.1)
    welcome = json.loads(ws.recv())
    assert welcome["type"] == "welcome"
    return ws, welcome


def _stroke(ws, samples_px) -> dict:
    ws.send(json.dumps({"type": "stroke", "samples": samples_px, "width": 750, "height": 500}))
    while True:
        msg = json.loads(ws.recv())
        if msg["type"] in ("plan", "error"):
            assert msg["type"] == "plan", msg
            return msg


def test_serve_drives_two_simbots_by_touch_with_watchdogs_and_estop(fleet, tmp_path):
    fleet.spawn("bot1", "simbot", "--ns", "robot1", "--pose", "2,2,0")
    fleet.spawn("bot2", "simbot", "--ns", "robot2", "--pose", "2,5,0")
    rec = tmp_path / "serve.mcap"
    fleet.spawn("serve", "serve", "--ros2", "robot1,robot2", "--port", "8911", "--record", str(rec))
    ws, welcome = _operator_ws(fleet, "serve")
    assert [r["id"] for r in welcome["world"]["robots"]] == ["robot1", "robot2"]
    fleet.reader("robot1", "plan_original")  # the paths for RViz: readers before the route
    fleet.reader("robot1", "plan")

    # A stroke on the canvas (50 px/m, y down) from robot1 at (2, 2) m eastwards.
    plan = _stroke(ws, [[100, 400, 0.0], [200, 395, 0.2], [300, 390, 0.4]])
    assert plan["robot"] == "robot1"
    gx, gy = plan["waypoints_m"][-1]
    fleet.wait_at_rest("robot1", gx, gy, f"reached ({gx:.2f}, {gy:.2f})")
    original = fleet.take("robot1", "plan_original")
    assert original, "no /robot1/plan_original"
    pts, _, frame = poses_from_path(original[-1])
    assert frame == "map" and math.hypot(pts[-1, 0] - gx, pts[-1, 1] - gy) < 1e-6
    assert fleet.take("robot1", "plan"), "no /robot1/plan (the path as modified on-line)"

    # The emergency stop reaches a moving robot at once.
    _stroke(ws, [[100, 250, 0.0], [300, 250, 0.3], [600, 250, 0.6]])
    fleet.wait_until("robot2", moving, 20.0, "started")
    fleet.hearing_commands("robot2")
    sent = time.monotonic()
    ws.send(json.dumps({"type": "control", "action": "estop"}))
    assert fleet.first_zero_command("robot2", 2.0) - sent < 0.5
    fleet.wait_until("robot2", lambda o: abs(o.speed_m_s) < 0.01, 10.0, "stopped after the estop")
    ws.send(json.dumps({"type": "control", "action": "release"}))

    # Odometry stops (the robot's process dies) while driving: zero velocity from the watchdog.
    _stroke(ws, [[plan["waypoints_m"][-1][0] * 50, 500 - gy * 50, 0.0], [600, 420, 0.3], [700, 450, 0.6]])
    fleet.wait_until("robot1", moving, 20.0, "started again")
    fleet.hearing_commands("robot1")
    killed = time.monotonic()
    fleet.procs["bot1"].kill()
    zero_after_s = fleet.first_zero_command("robot1", 5.0) - killed
    assert 0.3 < zero_after_s < 0.5 + 0.5, f"zero command {zero_after_s:.3f} s after the odometry stopped"

    # SIGTERM stops the server: robots stopped, recording closed and complete.
    fleet.procs["serve"].send_signal(signal.SIGTERM)
    # uvicorn shuts down gracefully, then re-raises the signal: the exit status is -SIGTERM.
    assert fleet.procs["serve"].wait(15) in (0, -signal.SIGTERM)
    assert "stopped: every robot commanded to rest" in fleet.log("serve")
    ws.close()
    with open(rec, "rb") as f:
        assert make_reader(f).get_summary() is not None
    counts: dict[str, int] = {}
    for topic, *_ in read_messages(rec):
        counts[topic] = counts.get(topic, 0) + 1
    for topic in (
        "/fingerdrive/tick",
        "/fingerdrive/input",
        "/fingerdrive/stroke",
        "/fingerdrive/event",
        "/tf",
    ):
        assert counts.get(topic), f"{topic} missing: {counts}"
    assert counts["/robots/robot1/pose"] and counts["/robots/robot2/pose"] and counts["/scene"]


def test_killing_the_supervisor_stops_the_robot_and_leaves_a_readable_recording(fleet, tmp_path, loop_pid):
    fleet.spawn("bot1", "simbot", "--ns", "robot1", "--pose", "2,2,0")
    rec = tmp_path / "killed.mcap"
    fleet.spawn("serve", "serve", "--ros2", "robot1", "--port", "8912", "--record", str(rec))
    ws, _ = _operator_ws(fleet, "serve")
    _stroke(ws, [[100, 400, 0.0], [300, 380, 0.3], [650, 300, 0.6]])
    fleet.wait_until("robot1", moving, 20.0, "started")
    time.sleep(1.5)  # at least one flush of the recording
    # The whole supervisor at once: the server and its 200 Hz loop's process (which, were the server
    # killed alone, would stop the robot and close the recording itself).
    server = fleet.procs["serve"].pid
    os.kill(loop_pid(server), signal.SIGKILL)
    os.kill(server, signal.SIGKILL)
    killed = time.monotonic()
    killed_wall_ns = time.time_ns()
    # The robot base (simbot) sees cmd_vel fall silent and stops itself.
    stopped = fleet.wait_until("robot1", lambda o: abs(o.speed_m_s) < 0.01, 10.0, "stopped by itself")
    assert time.monotonic() - killed < 0.5 + 2.0, stopped
    ticks = [(log_ns, json.loads(d)) for t, _, log_ns, d in read_messages(rec) if t == "/fingerdrive/tick"]
    lost_s = (killed_wall_ns - ticks[-1][0]) / 1e9
    assert lost_s < 1.0 + 0.25, f"the recording ends {lost_s:.2f} s before the kill"
    assert ticks[-1][1]["robots"] == ["robot1"] and ticks[-1][1]["v_right_m_s"][0] > 0.3
    assert np.isfinite(np.array(ticks[-1][1]["pose"])).all()


def test_a_killed_server_leaves_its_loop_to_command_the_robot_to_rest(fleet, tmp_path, loop_pid, wait_gone):
    fleet.spawn("bot1", "simbot", "--ns", "robot1", "--pose", "2,2,0")
    rec = tmp_path / "server_killed.mcap"
    fleet.spawn("serve", "serve", "--ros2", "robot1", "--port", "8915", "--record", str(rec))
    ws, _ = _operator_ws(fleet, "serve")
    _stroke(ws, [[100, 400, 0.0], [300, 380, 0.3], [650, 300, 0.6]])
    fleet.wait_until("robot1", moving, 20.0, "started")
    loop = loop_pid(fleet.procs["serve"].pid)
    fleet.hearing_commands("robot1")  # what was commanded so far
    fleet.procs["serve"].kill()  # the server alone: its loop's process lives on
    # A zero cmd_vel is the loop's own (the base's watchdog stops the wheels without one).
    fleet.first_zero_command("robot1", 5.0)
    fleet.wait_until("robot1", lambda o: abs(o.speed_m_s) < 0.01, 10.0, "stopped")
    wait_gone(loop, 10.0)
    assert "the server is gone: every robot is stopped" in fleet.log("serve")
    with open(rec, "rb") as f:
        assert make_reader(f).get_summary() is not None  # closed in order: footer and summary written


def test_serve_sends_routes_to_an_on_robot_follower(fleet, tmp_path):
    cfg = tmp_path / "fleet.toml"
    cfg.write_text('[[robot]]\nnamespace = "robot1"\ntracker = "robot"\n')
    fleet.spawn("bot1", "simbot", "--ns", "robot1", "--pose", "2,2,0")
    fleet.spawn("follow", "follow", "--ns", "robot1")
    fleet.spawn("serve", "serve", "--ros2-config", str(cfg), "--port", "8913")
    ws, _ = _operator_ws(fleet, "serve")
    plan = _stroke(ws, [[100, 400, 0.0], [250, 380, 0.3], [400, 300, 0.6]])
    fleet.wait_log("follow", "route: ")
    gx, gy = plan["waypoints_m"][-1]
    fleet.wait_at_rest("robot1", gx, gy, f"reached ({gx:.2f}, {gy:.2f}) under the on-robot follower")
    # The estop cancels the on-robot route (an empty path) as well.
    _stroke(ws, [[gx * 50, 500 - gy * 50, 0.0], [500, 200, 0.3], [700, 100, 0.6]])
    fleet.wait_until("robot1", moving, 20.0, "started the second route")
    ws.send(json.dumps({"type": "control", "action": "estop"}))
    fleet.wait_log("follow", "route cancelled")
    fleet.wait_until("robot1", lambda o: abs(o.speed_m_s) < 0.01, 10.0, "stopped after the estop")
    ws.close()


def test_serve_for_a_robot_that_never_reports_exits_with_the_reason(fleet):
    # The session is built in the loop's process; what went wrong there reaches the command line.
    p = fleet.spawn("serve", "serve", "--ros2", "ghost", "--odom-wait-s", "1", "--port", "8914")
    assert p.wait(30) == 1
    assert "error: the session could not be built: no odometry from /ghost/odom in 1 s" in fleet.log("serve")


def test_the_test_participant_is_on_loopback(fleet):
    # The test's own participant must not be an unconfigured one (which would multicast on eth0).
    assert fleet.node._domain is not None
    w = fleet.node.writer("probe", "cmd_vel", msgs.Twist, COMMAND_QOS)
    r = fleet.node.reader("probe", "cmd_vel", msgs.Twist, SENSOR_QOS)
    w.write(msgs.Twist())
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and not [s for s in r.take(4) if s.sample_info.valid_data]:
        time.sleep(0.01)
    assert time.monotonic() < deadline


def test_the_link_carries_the_last_odometry_forward_from_its_arrival(fleet):
    bot = fleet.node.writer("robot1", "odom", msgs.Odometry, SENSOR_QOS)
    link = RobotLink(fleet.node, "robot1", odom_in_map=(1.0, 0.0, math.pi / 2))
    deadline = time.monotonic() + 10
    while not link.poll(100.0):  # the caller's clock: the reading arrives at 100 s
        assert time.monotonic() < deadline, "no odometry"
        bot.write(odometry((0.0, 0.0, 0.0), 1.0, 0.0, time.time()))
        time.sleep(0.02)
    assert link.pose_in_map() == pytest.approx((1.0, 0.0, math.pi / 2))
    # 20 ms later at 1 m/s along odom's x, which is map's y.
    assert link.pose_in_map(100.02) == pytest.approx((1.0, 0.02, math.pi / 2))
    # Never further than the watchdog's timeout, after which the robot is stopped anyway.
    assert link.pose_in_map(200.0) == pytest.approx((1.0, ODOM_TIMEOUT_S, math.pi / 2))
    assert link.pose_in_map(99.0) == pytest.approx((1.0, 0.0, math.pi / 2))


def test_the_route_reader_hears_ros2_publishers_and_names_the_policy_of_one_it_refuses(fleet):
    link = RobotLink(fleet.node, "robot1", route_reader=True)
    lease = Policy.Liveliness.ManualByTopic(duration(seconds=1))
    offered = {
        "ROS 2 default": Qos(
            Policy.Reliability.Reliable(duration(milliseconds=100)),
            Policy.History.KeepLast(10),
            Policy.Durability.Volatile,
            Policy.Liveliness.Automatic(duration(infinite=True)),
        ),
        "latched, as a map or plan topic": Qos(Policy.Durability.TransientLocal, Policy.History.KeepLast(1)),
        "liveliness by topic, 1 s lease": Qos(lease),
        "best effort": Qos(Policy.Reliability.BestEffort),
    }
    writers = {k: fleet.node.writer("robot1", "route", msgs.Path, q) for k, q in offered.items()}
    deadline = time.monotonic() + 10
    while len(link.route_sources()) < 3 or link.route_refusals().total < 1:
        assert time.monotonic() < deadline, (link.route_sources(), link.route_refusals())
        time.sleep(0.02)
    assert link.route_refusals() == (1, "RELIABILITY")
    writers["ROS 2 default"].write(msgs.Path())
    while not (got := link.take_routes()):
        assert time.monotonic() < deadline, "no route"
        time.sleep(0.02)
    # A route's source is one of the matched publishers, by the same handle.
    assert got[0].source in link.route_sources()


def test_follow_refuses_a_tolerance_that_would_refuse_every_route(fleet):
    p = fleet.spawn("follow", "follow", "--ns", "robot1", "--extract-tolerance-m", "-1")
    assert p.wait(30) == 1
    assert "extract_tolerance_m must be > 0 m, got -1.0" in fleet.log("follow")


def test_an_obstacle_only_the_laser_sees_is_avoided(fleet, tmp_path):
    # The follower knows no map: the circle on the route reaches it only through /robot1/scan.
    world = tmp_path / "world.json"
    world.write_text(
        json.dumps(
            {
                "workspace": {"x_m": 0, "y_m": 0, "width_m": 15, "height_m": 10},
                "duration_s": 10,
                "obstacles": {"circles": [{"center_m": [5.0, 2.1], "radius_m": 0.4}]},
                "robots": [{"id": "placeholder", "start_pose": [1, 8, 0]}],
            }
        )
    )
    fleet.spawn("bot1", "simbot", "--ns", "robot1", "--pose", "2,2,0", "--scenario", str(world))
    fleet.spawn("follow", "follow", "--ns", "robot1")
    fleet.wait_log("follow", "odometry: robot at")
    # Waypoints past the obstacle: eq. (7) rewrites the segment being driven, its end point included in
    # its last quarter, so an obstacle on the last segment would move the goal.
    fleet.spawn("source", "-c", ROUTE_SOURCE, json.dumps([[2.0, 2.0], [4.0, 2.0], [6.0, 2.0], [8.0, 2.0]]))
    # One segment: with every waypoint kept the circle lay between two joints that eq. (7) moves, and
    # the robot looped before it (at 10 Hz odometry it ended BLOCKED in 2 of 6 runs three at once).
    fleet.wait_log("follow", "route: 4 poses, 2 waypoints")
    closest = math.inf

    def arrived(o) -> bool:
        nonlocal closest
        closest = min(closest, math.hypot(o.x_m - 5.0, o.y_m - 2.1) - 0.4 - 0.22)
        # Within the tracker's goal tolerance: avoiding bends the path, its end included.
        return (
            math.hypot(o.x_m - 8.0, o.y_m - 2.0) < TrackerParams().goal_tolerance_m
            and abs(o.speed_m_s) < 0.01
        )

    try:
        fleet.wait_until("robot1", arrived, 40.0, "went round the obstacle to (8, 2)")
    except AssertionError as exc:
        raise AssertionError(f"{exc}\nfollower:\n{fleet.log('follow')}") from None
    assert closest > 0.05, f"robot came within {closest:.3f} m of the obstacle"
    fleet.wait_log("follow", "goal_reached")
