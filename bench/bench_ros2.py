"""ROS 2 over Cyclone DDS on loopback: message round trip, watchdog latencies, supervisor tick cost;
and, in one process, the follower's loop under odometry rate, command lag and route planning.

Every participant is on loopback (``ros2.dds.loopback_config``), in a domain of its own.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import statistics
import subprocess
import sys
import time

import numpy as np

from common import time_calls
from fingerdrive.io.scenario import load_scenario
from fingerdrive.online.tracker import REAL_ROBOT_TRACKING, Status
from fingerdrive.planning.mapping import Workspace
from fingerdrive.ros2 import msgs
from fingerdrive.ros2.bridge import RobotConfig, Ros2Fleet
from fingerdrive.ros2.convert import OdomSample, odom_sample, twist
from fingerdrive.ros2.dds import COMMAND_QOS, SENSOR_QOS, Node
from fingerdrive.world.obstacles import Circle, World
from fingerdrive.world.robot import preset
from lag_loop import lagged_run

os.environ["ROS_DOMAIN_ID"] = str(200 + os.getpid() % 30)
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}

ECHO = """
import time
from fingerdrive.ros2 import msgs
from fingerdrive.ros2.dds import COMMAND_QOS, SENSOR_QOS, Node
node = Node.create()
r = node.reader("ping", "cmd_vel", msgs.Twist, SENSOR_QOS)
w = node.writer("pong", "cmd_vel", msgs.Twist, COMMAND_QOS)
print("ready", flush=True)
while True:
    for s in r.take(16):
        if s.sample_info.valid_data:
            w.write(s)
    time.sleep(0.0002)
"""

SOURCE = """
import time, numpy as np
from fingerdrive.ros2 import msgs
from fingerdrive.ros2.convert import path_from_poses
from fingerdrive.ros2.dds import ROUTE_QOS, Node
node = Node.create()
w = node.writer("robot1", "route", msgs.Path, ROUTE_QOS)
time.sleep(1.0)
w.write(path_from_poses(np.array([[2.0, 2.0], [12.0, 2.0]]), np.zeros(2), time.time()))
print("sent", flush=True)
time.sleep(600)
"""


def _spawn(*args: str) -> subprocess.Popen[bytes]:
    cmd = [sys.executable, *args] if args[0] == "-c" else [sys.executable, "-m", "fingerdrive", *args]
    return subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def _wait_line(p: subprocess.Popen[bytes], text: str) -> None:
    assert p.stdout is not None
    while text.encode() not in p.stdout.readline():
        pass


def round_trip(node: Node, n: int = 500) -> list[float]:
    echo = _spawn("-c", ECHO)
    _wait_line(echo, "ready")
    w = node.writer("ping", "cmd_vel", msgs.Twist, COMMAND_QOS)
    r = node.reader("pong", "cmd_vel", msgs.Twist, SENSOR_QOS)
    out = []
    try:
        time.sleep(1.0)
        for i in range(n + 20):
            t0 = time.perf_counter()
            w.write(twist(float(i), 0.0))
            while True:
                got = [s for s in r.take(4) if s.sample_info.valid_data and s.linear.x == float(i)]
                if got:
                    break
            if i >= 20:
                out.append(time.perf_counter() - t0)
    finally:
        echo.kill()
    return out


def _first_zero(reader: object, timeout_s: float) -> float:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for s in reader.take(64):  # type: ignore[attr-defined]
            if s.sample_info.valid_data and s.linear.x == 0.0 and s.angular.z == 0.0:
                return time.monotonic()
        time.sleep(0.001)
    return math.nan


def _moving(odom: object) -> None:
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        for s in odom.take(64):  # type: ignore[attr-defined]
            if s.sample_info.valid_data and abs(odom_sample(s).speed_m_s) > 0.3:
                return
        time.sleep(0.01)
    raise RuntimeError("the robot never started")


def watchdogs(node: Node, trials: int) -> list[float]:
    """Seconds from killing the odometry source (``simbot``) to the first zero command. (A route
    whose source dies is driven to its end: ``docs/ros2.md``.)"""
    cmd = node.reader("robot1", "cmd_vel", msgs.Twist, SENSOR_QOS)
    odom = node.reader("robot1", "odom", msgs.Odometry, SENSOR_QOS)
    odom_loss = []
    for _ in range(trials):
        procs = {
            "simbot": _spawn("simbot", "--ns", "robot1", "--pose", "2,2,0"),
            "follow": _spawn("follow", "--ns", "robot1"),
        }
        try:
            _wait_line(procs["follow"], "odometry: robot at")
            procs["source"] = _spawn("-c", SOURCE)
            _wait_line(procs["source"], "sent")
            _moving(odom)
            cmd.take(256)
            killed = time.monotonic()
            procs["simbot"].kill()
            odom_loss.append(_first_zero(cmd, 5.0) - killed)
        finally:
            for p in procs.values():
                p.kill()
                p.wait()
    return odom_loss


def supervisor_tick(node: Node, n_robots: int) -> float:
    """Median seconds of one supervisor tick (odometry in, tracker, cmd_vel out) for ``n_robots``
    following routes, with a 20-disc scan each; DDS writes included, nobody listening."""
    configs = [RobotConfig(f"b{n_robots}r{i}", preset("pioneer-2dxe")) for i in range(n_robots)]
    fleet = Ros2Fleet(configs, node=node)
    scenario = load_scenario("ros2_default")
    for i, c in enumerate(configs):
        link = fleet.links[c.namespace]
        link.odom = OdomSample(1.0, 0.6 + 0.85 * i, 0.0, 0.0, 0.0, 0.0, "odom")
        link.odom_watchdog.feed(time.monotonic() + 3600)
    sim = fleet.build(scenario)
    rng = np.random.default_rng(1)
    for i, rid in enumerate(sim.ids):
        y = 0.6 + 0.85 * i
        sim.drive(rid, np.array([[1.0, y], [14.0, y]]))
        sim.sensed(rid, rng.uniform(0, 10, (20, 2)), np.full(20, 0.2))

    def tick() -> None:
        fleet.before_step(sim)
        fleet.after_step(sim, sim.step())

    return time_calls(tick, min_time_s=1.0).median_s


def linked_loop() -> list[str]:
    """The follower's loop round a circle only its laser sees, in one process (``lag_loop``): every
    waypoint kept (as ``follow`` planned a route until this was measured) and one segment; eq. (8)'s
    heading turned in 50 ms (as shipped) and in 0.1 s; two odometry rates and command lags; 5 circle
    offsets each."""
    route = np.array([[2.0, 2.0], [4.0, 2.0], [6.0, 2.0], [8.0, 2.0]])
    ws = Workspace(x_m=0.0, y_m=0.0, width_m=15.0, height_m=10.0)
    rows = []
    for keep_waypoints in (True, False):
        for heading_s in (0.05, 0.1):
            tracker = dataclasses.replace(REAL_ROBOT_TRACKING, heading_time_s=heading_s)
            for rate_hz in (50.0, 10.0):
                for lag in (1, 4):
                    runs = [
                        lagged_run(
                            World(ws, circles=[Circle((5.0, y), 0.4)]),
                            preset("pioneer-2dxe"),
                            (2.0, 2.0, 0.0),
                            route,
                            tracker,
                            odom_rate_hz=rate_hz,
                            command_lag_ticks=lag,
                            keep_waypoints=keep_waypoints,
                        )
                        for y in (1.9, 2.0, 2.1, 2.2, 2.3)
                    ]
                    times = [r.time_s for r in runs if r.status == Status.GOAL_REACHED]
                    median = statistics.median(times) if times else math.nan
                    cells = [
                        "4 waypoints kept, final heading"
                        if keep_waypoints
                        else "1 segment (collinear waypoints dropped)",
                        f"{heading_s * 1e3:.0f} ms",
                        f"{rate_hz:.0f} Hz",
                        f"{lag * tracker.dt_s * 1e3:.0f} ms",
                        f"{len(times)} of {len(runs)}",
                        str(sum(r.status == Status.BLOCKED for r in runs)),
                        str(sum(r.heading_span_rad > math.pi for r in runs)),
                        f"{median:.2f} / {max(times, default=math.nan):.2f}",
                    ]
                    rows.append("| " + " | ".join(cells) + " |")
    return [
        "Round a circle only the laser sees (at y = 1.9-2.3 m on a route along y = 2 m), in one process and "
        "one clock (`bench/lag_loop.py`: `simbot`'s dynamics and 180° scan, odometry carried forward on its "
        "twist as `follow` does, each command reaching the wheels after the lag). A loop: the heading swung "
        "through more than half a turn.",
        "",
        "| route planned | eq. (8) heading time | odometry | command lag | at the goal | BLOCKED | looped "
        "| s to the goal, median / max |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
        *rows,
    ]


def run() -> str:
    node = Node.create()
    rtt = round_trip(node)
    odom_loss = watchdogs(node, trials=8)
    ticks = {n: supervisor_tick(node, n) for n in (1, 2, 5, 10)}

    def stats(xs: list[float]) -> str:
        xs = [x for x in xs if math.isfinite(x)]
        q = statistics.quantiles(xs, n=4) if len(xs) > 1 else xs * 3
        med, top = statistics.median(xs) * 1e3, max(xs) * 1e3
        return f"median {med:.0f} ms (IQR {q[0] * 1e3:.0f}–{q[2] * 1e3:.0f}, max {top:.0f})"

    rtt_sorted = sorted(rtt)
    lines = [
        "## ROS 2 over Cyclone DDS (loopback)",
        "",
        f"- `geometry_msgs/Twist` round trip between two processes ({len(rtt)} messages): median "
        f"{statistics.median(rtt) * 1e3:.2f} ms, p99 {rtt_sorted[int(0.99 * len(rtt))] * 1e3:.2f} ms.",
        f"- Odometry source (`simbot`) killed while `follow` drives: zero `cmd_vel` after {stats(odom_loss)} "
        f"({len(odom_loss)} kills; the watchdog threshold is 0.5 s after the last odometry, which comes "
        "at 50 Hz).",
        "",
        "Supervisor tick (`serve --ros2`, compiled engine in mode `external`: odometry in, tracker with a "
        "20-disc scan per robot, `cmd_vel` written), median:",
        "",
        "| robots | µs per tick | share of the 5 ms period |",
        "|---:|---:|---:|",
        *(f"| {n} | {t * 1e6:.0f} | {100 * t / 0.005:.0f} % |" for n, t in ticks.items()),
        "",
        *linked_loop(),
    ]
    print(json.dumps({"rtt_ms": statistics.median(rtt) * 1e3}), file=sys.stderr)
    return "\n".join(lines)


if __name__ == "__main__":
    print(run())
