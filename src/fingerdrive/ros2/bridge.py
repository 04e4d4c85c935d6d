"""The supervisor's side of ROS 2: ``fingerdrive serve --ros2 robot1,robot2``.

The session's simulator runs in mode ``external``: each tick the robots' poses come from their
odometry, the tracker (with the scenario's obstacles, the other robots and each robot's scan) computes
the wheel speeds, and they go out as ``cmd_vel``. A robot configured with ``tracker = "robot"`` runs
``fingerdrive follow`` itself: it is sent routes on ``/<ns>/route`` instead, and the supervisor's tracker
only mirrors it for the display.

Configuration for more than names (TOML, ``--ros2-config FILE``)::

    [[robot]]
    namespace = "robot1"
    preset = "pioneer-2dxe"       # optional
    odom_in_map = [2.0, 3.0, 0.0] # optional: pose of the robot's odometry frame in map, m, m, deg
    tracker = "supervisor"        # or "robot"
"""

import math
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from fingerdrive.errors import FormatError
from fingerdrive.io.scenario import Scenario
from fingerdrive.online.tracker import REAL_ROBOT_TRACKING, Status
from fingerdrive.planning.bezier import derivative
from fingerdrive.planning.plan import Plan
from fingerdrive.ros2.convert import path_from_poses
from fingerdrive.ros2.dds import Node
from fingerdrive.ros2.link import RobotLink
from fingerdrive.sim.fleet import Simulator, StepResult
from fingerdrive.world.robot import RobotParams, preset

__all__ = ["RobotConfig", "Ros2Fleet", "load_config", "parse_robot_list"]

_PATHS_EVERY_TICKS = 40  # 5 Hz at 200 Hz


@dataclass(frozen=True)
class RobotConfig:
    namespace: str
    robot: RobotParams
    odom_in_map: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tracker: str = "supervisor"


def parse_robot_list(text: str) -> list[RobotConfig]:
    """``robot1,robot2`` → one Pioneer 2-DXE per namespace, odometry frame = map, tracker here."""
    names = [n.strip().strip("/") for n in text.split(",") if n.strip()]
    if not names:
        raise FormatError("--ros2 needs at least one namespace, e.g. --ros2 robot1,robot2")
    if len(set(names)) != len(names):
        raise FormatError(f"--ros2 lists a namespace twice: {text}")
    return [RobotConfig(n, preset("pioneer-2dxe")) for n in names]


def load_config(path: str | FilePath) -> list[RobotConfig]:
    """The ``[[robot]]`` tables of a TOML file (module docstring)."""
    try:
        doc = tomllib.loads(FilePath(path).read_text("utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise FormatError(f"{path}: {exc}") from None
    tables = doc.get("robot")
    if not isinstance(tables, list) or not tables:
        raise FormatError(f"{path}: needs at least one [[robot]] table with a namespace")
    out = []
    for i, t in enumerate(tables):
        where = f"{path}: robot {i + 1}"
        unknown = set(t) - {"namespace", "preset", "odom_in_map", "tracker"}
        if unknown:
            raise FormatError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}")
        if not isinstance(t.get("namespace"), str):
            raise FormatError(f"{where}: namespace must be a string")
        offset = t.get("odom_in_map", [0.0, 0.0, 0.0])
        if not (
            isinstance(offset, list) and len(offset) == 3 and all(isinstance(v, int | float) for v in offset)
        ):
            raise FormatError(f"{where}: odom_in_map must be [x_m, y_m, yaw_deg]")
        tracker = t.get("tracker", "supervisor")
        if tracker not in ("supervisor", "robot"):
            raise FormatError(f"{where}: tracker must be 'supervisor' or 'robot', got {tracker!r}")
        out.append(
            RobotConfig(
                t["namespace"].strip("/"),
                preset(t.get("preset", "pioneer-2dxe")),
                (float(offset[0]), float(offset[1]), math.radians(float(offset[2]))),
                tracker,
            )
        )
    names = [c.namespace for c in out]
    if len(set(names)) != len(names):
        raise FormatError(f"{path}: a namespace appears twice")
    return out


def route_message(plan: Plan, time_s: float) -> Any:
    """A plan's waypoints as the ``nav_msgs/Path`` a follower re-plans from: each pose faces the next
    waypoint, the last one the path's final tangent (the end heading the follower honours)."""
    w = plan.waypoints_m
    d = np.diff(w, axis=0)
    heading = np.arctan2(d[:, 1], d[:, 0])
    end = derivative(plan.segments_m, plan.segments_m.shape[0] - 1, 1.0).reshape(2)
    headings = np.append(heading, math.atan2(end[1], end[0]))
    return path_from_poses(w, headings, time_s)


@dataclass(eq=False)
class Ros2Fleet:
    """The robots of a session as ROS 2 robots (see the module docstring)."""

    robots: list[RobotConfig]
    node: Node = field(default_factory=Node.create)

    def __post_init__(self) -> None:
        self.links = {
            c.namespace: RobotLink(self.node, c.namespace, c.odom_in_map, route_writer=c.tracker == "robot")
            for c in self.robots
        }
        self.remote = {c.namespace for c in self.robots if c.tracker == "robot"}
        self.ticks = 0

    def wait_for_odometry(self, timeout_s: float) -> None:
        """Block until every robot has reported its odometry once.

        Raises:
            FormatError: some robots did not report within ``timeout_s``.
        """
        deadline = time.monotonic() + timeout_s
        while True:
            now = time.monotonic()
            for link in self.links.values():
                link.poll(now)
            missing = [ns for ns, link in self.links.items() if link.odom is None]
            if not missing:
                return
            if now > deadline:
                raise FormatError(
                    f"no odometry from {', '.join(f'/{ns}/odom' for ns in missing)} in {timeout_s:.0f} s: "
                    "is the robot (or fingerdrive simbot) running on the same ROS_DOMAIN_ID and network?"
                )
            time.sleep(0.02)

    def build(self, scenario: Scenario) -> Simulator:
        """The session's simulator: the scenario's world and parameters, these robots at their poses."""
        sim = Simulator(
            scenario.world,
            mode="external",
            tracker_params=REAL_ROBOT_TRACKING,
            schemas=scenario.schemas,
            controller=scenario.controller,
            planning=scenario.planning,
        )
        for c in self.robots:
            pose = self.links[c.namespace].pose_in_map()
            assert pose is not None, "wait_for_odometry first"
            sim.add_robot(c.namespace, c.robot, pose)
        return sim

    def before_step(self, sim: Simulator) -> None:
        now = time.monotonic()
        for rid in sim.ids:
            link = self.links[rid]
            link.poll(now)
            pose = link.pose_in_map(now)
            if pose is not None and link.odom is not None:
                sim.measured(rid, pose, link.odom.speed_m_s, link.odom.yaw_rate_rad_s)
            scan = link.take_scan(now)
            if scan is not None:
                sim.sensed(rid, *scan)

    def after_step(self, sim: Simulator, result: StepResult) -> None:
        now = time.monotonic()
        self.ticks += 1
        for i, rid in enumerate(sim.ids):
            link = self.links[rid]
            if rid in self.remote:
                continue
            if link.odom_watchdog.expired(now):
                link.stop()
                continue
            link.command_wheels(
                float(result.v_right_ref_m_s[i]), float(result.v_left_ref_m_s[i]), sim.robot_params[i].track_m
            )
        if self.ticks % _PATHS_EVERY_TICKS == 0:
            for i, rid in enumerate(sim.ids):
                if int(sim.tracker.status[i]) in (Status.FOLLOWING, Status.AVOIDING):
                    k = int(sim.tracker.n_segments[i])
                    self.links[rid].publish_paths(sim.tracker.segments[i, :k], None)

    def hold(self, sim: Simulator) -> None:
        """Paused: every robot the supervisor commands is held at zero."""
        for rid in sim.ids:
            if rid not in self.remote:
                self.links[rid].stop()

    def routes_started(self, plans: list[tuple[str, Plan]]) -> None:
        now = time.time()
        for rid, plan in plans:
            link = self.links[rid]
            link.publish_paths(plan.segments_m, plan.segments_m)
            if link.route is not None:
                link.route.write(route_message(plan, now))

    def stopped(self, robot: str | None) -> None:
        """An emergency stop (``robot`` None) or one robot's stop reaches the robots at once, not at the
        next tick: zero velocity, and an empty route (a cancel) to on-robot followers."""
        for rid, link in self.links.items():
            if robot is not None and rid != robot:
                continue
            link.stop()
            if link.route is not None:
                link.route.write(path_from_poses(np.zeros((0, 2)), np.zeros(0), time.time()))

    def close(self, sim: Simulator) -> None:
        self.stopped(None)
