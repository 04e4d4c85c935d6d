"""``fingerdrive follow``: the paper's 200 Hz follower on the robot's own computer.

It takes routes as ``nav_msgs/Path`` on ``/<ns>/route`` (the supervisor's waypoints, or any planner's
path with ``extract``), reads ``/<ns>/odom`` and ``/<ns>/scan``, and publishes ``/<ns>/cmd_vel``, plus the
paths for RViz. The tracker is the simulator's (mode ``external``), so on-robot and simulated robots
follow a route the same way.

Routes are read with ROS 2's default QoS, so any ROS 2 publisher is heard (``ros2 topic pub``, a
planner node, ``fingerdrive serve``). A route stands once received, as a ROS message does: when its
publisher goes away (it exits, or DDS discovery loses it) the route is driven to its end, and the log
and the recording say so; an empty path from any publisher cancels it. The same route again from the
same publisher is ignored (``ros2 topic pub`` repeats its message every second, planners republish
their plan): re-planned from where the robot is, it would send the robot back to its first waypoint.

Safety: zero velocity while odometry is older than 0.5 s; the route is dropped and the robot stopped
when an empty path arrives and on shutdown. Every stop and hold is logged and recorded with its reason.
"""

import dataclasses
import math
import time
from dataclasses import dataclass, field

from fingerdrive import _check
from fingerdrive.errors import FingerdriveError
from fingerdrive.io.record import Recorder
from fingerdrive.online.tracker import REAL_ROBOT_TRACKING, Status, TrackerParams
from fingerdrive.planning.mapping import Workspace
from fingerdrive.planning.plan import PlanParams, plan_route
from fingerdrive.ros2.convert import poses_from_path
from fingerdrive.ros2.dds import Node
from fingerdrive.ros2.link import RobotLink, RouteSample
from fingerdrive.sim.fleet import Event, Simulator
from fingerdrive.world.obstacles import World
from fingerdrive.world.robot import RobotParams

__all__ = ["COLLINEAR_M", "Follower"]

#: Waypoints of a route within this of the line through their neighbours are dropped, m. Kept, a
#: straight leg is several Bezier segments, and an obstacle between two of their joints, which eq. (7)
#: moves, sent the robot round in a loop before it: 38 of 40 runs in one process (``bench/lag_loop.py``),
#: and at 10 Hz odometry 2 of 6 real runs three at once ended ``BLOCKED``; dropped, 15 of 15 went round.
COLLINEAR_M = 0.01
_PATHS_EVERY_S = 0.2
_SHUTDOWN_DELIVERY_S = 0.5  # how long shutdown waits for the zero command to be acknowledged
_SOURCES_EVERY_S = 0.1  # how often the route's publishers are looked up (discovery is slower)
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
        self._last_sources = -math.inf
        self._publishers = 0
        self._refused = 0
        self._holding = False
        # The writer of the route being driven, and the last route each writer sent.
        self._route_source: int | None = None
        self._last_from: dict[int, bytes] = {}
        self._said_repeat: set[int] = set()

    @property
    def dt_s(self) -> float:
        return self.sim.dt_s

    @property
    def following(self) -> bool:
        return bool(self.sim.n) and int(self.sim.tracker.status[0]) in (Status.FOLLOWING, Status.AVOIDING)

    @property
    def topic(self) -> str:
        return f"/{self.namespace}/route"

    def _note(self, text: str) -> None:
        self.log.append(text)

    def _record(self, kind: str, detail: str) -> None:
        """An event of the follower's own (not the simulator's) in the recording."""
        if self.on_step is not None:
            self.on_step.event(Event(self.sim.tick_count, self.sim.time_s, self.namespace, kind, detail))

    def _stop(self, reason: str) -> None:
        """Drop the route and command rest; the reason goes to the log and the recording."""
        self.sim.stop(self.namespace, reason)
        self._note(f"stopped: {reason}")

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

    def _take_route(self, route: RouteSample) -> None:
        msg, source = route
        if not msg.poses:
            if self._last_from.get(source) == b"" and not self.following:
                return  # a cancel repeated
            self._last_from[source] = b""
            self._route_source = None
            self._stop(f"route cancelled (an empty path on {self.topic})")
            return
        try:
            points, headings, frame = poses_from_path(msg)
        except FingerdriveError as exc:
            self._note(f"route refused: {exc}")
            return
        key = frame.encode() + points.tobytes() + headings.tobytes()
        if self._last_from.get(source) == key:
            if source not in self._said_repeat:  # said once: ros2 topic pub repeats every second
                self._said_repeat.add(source)
                self._note("the same route again from its publisher: ignored (a repeat is not a new route)")
            return
        self._last_from[source] = key
        try:
            self._start(len(msg.poses), points, float(headings[-1]) if self.end_heading_from_path else None)
        except FingerdriveError as exc:
            self._note(f"route refused: {exc}")
            return
        self._route_source = source

    def _watch_sources(self) -> None:
        """Publishers of ``route`` that came, went, or were refused for their QoS."""
        link = self.link
        sources = link.route_sources()
        if len(sources) != self._publishers:
            self._publishers = len(sources)
            self._note(f"publishers on {self.topic}: {len(sources)}")
        for gone in set(self._last_from) - sources:
            del self._last_from[gone]
            self._said_repeat.discard(gone)
        if self._route_source is not None and self._route_source not in sources:
            self._route_source = None
            if self.following:
                detail = (
                    f"the publisher of the route being driven left {self.topic}: the route is driven to "
                    "its end (an empty path from any publisher cancels it)"
                )
                self._note(f"route source gone: {detail}")
                self._record("source_lost", detail)
            else:
                self._note(f"route source gone: the publisher of the last route left {self.topic}")
        refused = link.route_refusals()
        if refused.total > self._refused:
            self._refused = refused.total
            self._note(
                f"a publisher on {self.topic} was refused: its QoS is incompatible ({refused.policy}); "
                "publish reliable, as ROS 2 does by default"
            )

    def step(self, now_s: float | None = None) -> None:
        now = time.monotonic() if now_s is None else now_s
        link = self.link
        link.poll(now)
        pose = link.pose_in_map(now)
        if now - self._last_sources >= _SOURCES_EVERY_S:
            self._watch_sources()
            self._last_sources = now
        if pose is None:
            return  # nothing to command before the first odometry
        odom = link.odom
        assert odom is not None
        if not self.sim.n:
            self.sim.add_robot(self.namespace, self.robot, pose)
            self._note(f"odometry: robot at ({pose[0]:.2f}, {pose[1]:.2f}) m")
        for route in link.take_routes():
            self._take_route(route)
        holding = link.odom_watchdog.expired(now)
        if holding != self._holding:
            self._holding = holding
            if holding:
                detail = (
                    f"odometry older than {link.odom_watchdog.timeout_s:g} s: zero cmd_vel until it returns"
                    + (" (the route is kept)" if self.following else "")
                )
            else:
                detail = "odometry is back" + (": the route goes on" if self.following else "")
            self._note(f"{'held' if holding else 'resumed'}: {detail}")
            self._record("hold" if holding else "resume", detail)
        if holding:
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
            self._note(f"{e.kind} at {e.time_s:.2f} s" + (f": {e.detail}" if e.detail else ""))
        if self.following and now - self._last_paths >= _PATHS_EVERY_S:
            k = int(self.sim.tracker.n_segments[0])
            link.publish_paths(self.sim.tracker.segments[0, :k], None)
            self._last_paths = now

    def shutdown(self) -> None:
        """Stop the robot first (a few times, and waiting for reliable readers to have it: the last
        command must not be lost), then drop the route and say why."""
        for _ in range(3):
            self.link.stop()
        if not self.link.deliver(_SHUTDOWN_DELIVERY_S):
            self._note("the zero command was not acknowledged by every reliable cmd_vel reader")
        if self.following:
            self._stop("follow shut down (SIGINT or SIGTERM)")
