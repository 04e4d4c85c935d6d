"""``fingerdrive follow``: the paper's 200 Hz follower on the robot's own computer.

It takes routes as ``nav_msgs/Path`` on ``/<ns>/route`` (the supervisor's waypoints, or any planner's
path with ``extract``), reads ``/<ns>/odom`` and ``/<ns>/scan``, and publishes ``/<ns>/cmd_vel``, plus the
paths for RViz. The tracker is the simulator's (mode ``external``), so on-robot and simulated robots
follow a route the same way.

Safety: zero velocity while odometry is older than 0.5 s; the route is dropped (and the robot stopped)
when the route's source loses its DDS liveliness, when an empty path arrives (a cancel) and on
shutdown.
"""

import dataclasses
import math
import time
from dataclasses import dataclass, field

from .. import _check
from ..errors import FingerdriveError
from ..mapping import Workspace
from ..plan import PlanParams, plan_route
from ..record import Recorder
from ..robot import RobotParams
from ..sim import Simulator
from ..tracker import REAL_ROBOT_TRACKING, Status, TrackerParams
from ..world import World
from .convert import poses_from_path
from .dds import Node
from .link import RobotLink

__all__ = ["COLLINEAR_M", "Follower"]

#: Waypoints of a route within this of the line through their neighbours are dropped, m. Kept, a
#: straight leg is several Bezier segments, and an obstacle between two of their joints, which eq. (7)
#: moves, sent the robot round in a loop before it: 38 of 40 runs in one process (``bench/lag_loop.py``),
#: and at 10 Hz odometry 2 of 6 real runs three at once ended ``BLOCKED``; dropped, 15 of 15 went round.
COLLINEAR_M = 0.01
_PATHS_EVERY_S = 0.2
# A robot on its own has no workspace of the supervisor's; this one only keeps the walls' schema away.
_OPEN_WORKSPACE = Workspace(x_m=-1000.0, y_m=-1000.0, width_m=2000.0, height_m=2000.0)


@dataclass(eq=False)
class Follower:
    """One robot's tracker behind its topics. Call :meth:`step` every ``dt_s``."""

    node: Node
    namespace: str
    robot: RobotParams
    world: World = field(default_factory=lambda: World(_OPEN_WORKSPACE))
    tracker: TrackerParams = REAL_ROBOT_TRACKING
    planning: PlanParams = field(default_factory=PlanParams)
    odom_in_map: tuple[float, float, float] = (0.0, 0.0, 0.0)
    extract_tolerance_m: float | None = COLLINEAR_M
    end_heading_from_path: bool = True
    use_scan: bool = True
    log: list[str] = field(default_factory=list)
    on_step: Recorder | None = None

    def __post_init__(self) -> None:
        # Checked now: a bad tolerance would otherwise refuse every route as it arrives.
        if self.extract_tolerance_m is not None:
            _check.positive("extract_tolerance_m", self.extract_tolerance_m, "m")
        self.link = RobotLink(self.node, self.namespace, self.odom_in_map, route_reader=True)
        self.sim = Simulator(self.world, mode="external", tracker_params=self.tracker, planning=self.planning)
        self._last_paths = -math.inf

    @property
    def dt_s(self) -> float:
        return self.sim.dt_s

    @property
    def following(self) -> bool:
        return bool(self.sim.n) and int(self.sim.tracker.status[0]) in (Status.FOLLOWING, Status.AVOIDING)

    def _note(self, text: str) -> None:
        self.log.append(text)

    def _start(self, msg_poses: int, route: object, end_heading: float | None) -> None:
        pose = self.sim.pose(self.namespace)
        params = dataclasses.replace(self.planning, end_heading_rad=end_heading)
        extract = self.extract_tolerance_m is not None
        plan = plan_route(
            route,
            self.robot,
            params,
            tolerance_m=self.extract_tolerance_m if extract else 0.01,
            start_pose=pose,
            extract=extract,
        )
        self.sim.follow(self.namespace, plan)
        self.link.publish_paths(plan.segments_m, plan.segments_m)
        self._note(f"route: {msg_poses} poses, {len(plan.waypoints_m)} waypoints, {plan.length_m:.2f} m")

    def step(self, now_s: float | None = None) -> None:
        now = time.monotonic() if now_s is None else now_s
        link = self.link
        link.poll(now)
        pose = link.pose_in_map(now)
        if pose is None:
            return  # nothing to command before the first odometry
        odom = link.odom
        assert odom is not None
        if not self.sim.n:
            self.sim.add_robot(self.namespace, self.robot, pose)
            self._note(f"odometry: robot at ({pose[0]:.2f}, {pose[1]:.2f}) m")
        for msg in link.take_routes():
            if not msg.poses:
                self.sim.stop(self.namespace)
                self._note("route cancelled (empty path)")
                continue
            try:
                points, headings, _ = poses_from_path(msg)
                self._start(
                    len(msg.poses), points, float(headings[-1]) if self.end_heading_from_path else None
                )
            except FingerdriveError as exc:
                self._note(f"route refused: {exc}")
        if self.following and not link.route_source_alive():
            self.sim.stop(self.namespace)
            self._note("route source lost: stopped")
        if link.odom_watchdog.expired(now):
            link.stop()  # the tracker waits: its robot's whereabouts are unknown
            return
        self.sim.measured(self.namespace, pose, odom.speed_m_s, odom.yaw_rate_rad_s)
        if self.use_scan:
            scan = link.take_scan(now)
            if scan is not None:
                self.sim.sensed(self.namespace, *scan)
        result = self.sim.step()
        if self.on_step is not None:
            self.on_step(self.sim, result)
        link.command_wheels(
            float(result.v_right_ref_m_s[0]), float(result.v_left_ref_m_s[0]), self.robot.track_m
        )
        for e in result.events:
            self._note(f"{e.kind} at {e.time_s:.2f} s")
        if self.following and now - self._last_paths >= _PATHS_EVERY_S:
            k = int(self.sim.tracker.n_segments[0])
            link.publish_paths(self.sim.tracker.segments[0, :k], None)
            self._last_paths = now

    def shutdown(self) -> None:
        """Stop the robot (a few times: the last command must not be lost)."""
        for _ in range(3):
            self.link.stop()
