"""The topics of one ROS 2 robot, and the watchdog that guards them.

A robot is a namespace: it publishes ``/<ns>/odom`` (and maybe ``/<ns>/scan``) and obeys
``/<ns>/cmd_vel``. fingerdrive adds ``/<ns>/route`` (a ``nav_msgs/Path`` for a follower running on the
robot), ``/<ns>/plan`` (the path as modified on-line) and ``/<ns>/plan_original`` (as planned), both
for RViz.
"""

import math
import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from fingerdrive._check import FloatArray
from fingerdrive.errors import FormatError
from fingerdrive.ros2.convert import (
    OdomSample,
    compose,
    extrapolate,
    odom_sample,
    path_from_segments,
    scan_obstacles,
    twist,
)
from fingerdrive.ros2.dds import COMMAND_QOS, ROUTE_QOS, SENSOR_QOS, Node
from fingerdrive.ros2.msgs import LaserScan, Odometry, Path, Twist

__all__ = ["ODOM_TIMEOUT_S", "QosRefusal", "RobotLink", "RouteSample", "Watchdog"]

ODOM_TIMEOUT_S = 0.5
# Reads of the matched writers before one is let fail (RobotLink.route_sources).
_MATCHED_TRIES = 4

# DDS QoS policy ids (``dds_qos_policy_id_t``) of the policies on which a reader and a writer can
# fail to match: what ``requested_incompatible_qos`` reports.
_POLICY_NAMES = {
    2: "DURABILITY",
    3: "PRESENTATION",
    4: "DEADLINE",
    5: "LATENCY_BUDGET",
    6: "OWNERSHIP",
    8: "LIVELINESS",
    11: "RELIABILITY",
    12: "DESTINATION_ORDER",
    24: "TYPE_CONSISTENCY_ENFORCEMENT",
    25: "DATA_REPRESENTATION",
}


def _handle(value: int) -> int:
    """An instance handle as ``get_matched_publications`` gives it (signed 64 bit); sample infos
    give the same handle unsigned."""
    return value - (1 << 64) if value >= 1 << 63 else value


class RouteSample(NamedTuple):
    """A route as it arrived, and the handle of the DDS writer that sent it."""

    path: Path
    source: int


class QosRefusal(NamedTuple):
    """Writers refused so far for incompatible QoS (``total``), and the policy of the last one."""

    total: int
    policy: str


@dataclass
class Watchdog:
    """Expired when nothing was fed for ``timeout_s`` (on the monotonic clock), or never fed."""

    timeout_s: float
    fed_at_s: float = -math.inf

    def feed(self, now_s: float) -> None:
        self.fed_at_s = now_s

    def expired(self, now_s: float) -> bool:
        return now_s - self.fed_at_s > self.timeout_s


@dataclass(eq=False)
class RobotLink:
    """Readers and writers for one namespace.

    Args:
        scanner_offset_m: Where the laser is, ahead of ``base_link``, m.
        odom_in_map: Pose of the robot's odometry frame in the ``map`` frame (``x_m, y_m, yaw_rad``):
            where the robot was when its odometry started. fingerdrive works in ``map``.
        route_writer: Create the ``route`` writer (a supervisor sending routes to an on-robot follower).
        route_reader: Create the ``route`` reader (the follower).
    """

    node: Node
    namespace: str
    odom_in_map: tuple[float, float, float] = (0.0, 0.0, 0.0)
    route_writer: bool = False
    route_reader: bool = False
    odom: OdomSample | None = None
    odom_received_s: float = -math.inf
    scan: LaserScan | None = None
    odom_watchdog: Watchdog = field(default_factory=lambda: Watchdog(ODOM_TIMEOUT_S))
    scan_watchdog: Watchdog = field(default_factory=lambda: Watchdog(ODOM_TIMEOUT_S))
    scanner_offset_m: float = 0.0
    new_scan: bool = False
    scan_discs: tuple[FloatArray, FloatArray] = field(default_factory=lambda: (np.zeros((0, 2)), np.zeros(0)))

    def __post_init__(self) -> None:
        ns = self.namespace
        self.cmd_vel = self.node.writer(ns, "cmd_vel", Twist, COMMAND_QOS)
        self.plan = self.node.writer(ns, "plan", Path, COMMAND_QOS)
        self.plan_original = self.node.writer(ns, "plan_original", Path, COMMAND_QOS)
        self._odom = self.node.reader(ns, "odom", Odometry, SENSOR_QOS)
        self._scan = self.node.reader(ns, "scan", LaserScan, SENSOR_QOS)
        self.route = self.node.writer(ns, "route", Path, ROUTE_QOS) if self.route_writer else None
        self._route = self.node.reader(ns, "route", Path, ROUTE_QOS) if self.route_reader else None

    def poll(self, now_s: float) -> bool:
        """Take what arrived; True if a new odometry reading came. A malformed reading is dropped (the
        watchdog then sees no fresh odometry)."""
        fresh = False
        for sample in self._odom.take(16):
            if not sample.sample_info.valid_data:
                continue
            try:
                self.odom = odom_sample(sample)
            except FormatError:
                continue
            fresh = True
        if fresh:
            self.odom_watchdog.feed(now_s)
            self.odom_received_s = now_s
        scans = [s for s in self._scan.take(4) if s.sample_info.valid_data]
        pose = self.pose_in_map(now_s)
        if scans and pose is not None:
            # Placed once, with the pose it was taken from, not again every tick.
            self.scan = scans[-1]
            self.scan_discs = scan_obstacles(self.scan, self._scanner_pose(pose))
            self.scan_watchdog.feed(now_s)
            self.new_scan = True
        return fresh

    def pose_in_map(self, now_s: float | None = None) -> tuple[float, float, float] | None:
        """The last odometry pose in ``map``; given ``now_s`` (the monotonic clock of :meth:`poll`),
        carried forward on the reading's twist to that instant.

        Robots report odometry at 10-50 Hz; a 200 Hz tracker that holds each pose between readings
        sees the robot stand still, then jump, and eq. (8)'s heading loop, which turns the error in 50
        ms, rings against the lag (a route round an obstacle ended circling its goal at 50 Hz).
        The age is counted from arrival, so unsynchronised clocks do not matter; beyond the watchdog's
        timeout the robot is stopped anyway, so no further.
        """
        if self.odom is None:
            return None
        o = self.odom
        pose = (o.x_m, o.y_m, o.heading_rad)
        if now_s is not None:
            age = min(max(now_s - self.odom_received_s, 0.0), self.odom_watchdog.timeout_s)
            pose = extrapolate(pose, o.speed_m_s, o.yaw_rate_rad_s, age)
        return compose(self.odom_in_map, pose)

    def _scanner_pose(self, pose: tuple[float, float, float]) -> tuple[float, float, float]:
        x, y, h = pose
        d = self.scanner_offset_m
        return x + d * math.cos(h), y + d * math.sin(h), h

    def take_scan(self, now_s: float) -> tuple[FloatArray, FloatArray] | None:
        """The obstacles of a scan that arrived since the last call (centres, radii in ``map``);
        none at all once scans have stopped for 0.5 s; None if nothing changed."""
        if self.new_scan:
            self.new_scan = False
            return self.scan_discs
        if self.scan is not None and self.scan_watchdog.expired(now_s):
            self.scan = None
            return np.zeros((0, 2)), np.zeros(0)
        return None

    def command(self, speed_m_s: float, yaw_rate_rad_s: float) -> None:
        self.cmd_vel.write(twist(speed_m_s, yaw_rate_rad_s))

    def command_wheels(self, v_right_m_s: float, v_left_m_s: float, track_m: float) -> None:
        """``cmd_vel`` for the tracker's reference wheel speeds (the inverse of
        ``convert.wheel_speeds``)."""
        self.command(0.5 * (v_right_m_s + v_left_m_s), (v_right_m_s - v_left_m_s) / track_m)

    def stop(self) -> None:
        self.command(0.0, 0.0)

    def deliver(self, timeout_s: float) -> bool:
        """Wait until every reliable reader of ``cmd_vel`` has what was written (before the process
        ends, so that its last command is not lost with it); whether they all had it in time."""
        return bool(self.cmd_vel.wait_for_acks(int(timeout_s * 1e9)))

    def take_routes(self) -> list[RouteSample]:
        assert self._route is not None
        return [
            RouteSample(s, _handle(int(s.sample_info.publication_handle)))
            for s in self._route.take(4)
            if s.sample_info.valid_data
        ]

    def route_sources(self) -> frozenset[int]:
        """The writers of ``route`` this reader is matched with (their handles, as in
        :class:`RouteSample`). A writer leaves this set when it is deleted (its process ends in order),
        or when DDS discovery loses its participant (the process died: after the participant's lease,
        10 s by Cyclone's default)."""
        assert self._route is not None
        for _ in range(_MATCHED_TRIES - 1):
            try:
                return frozenset(_handle(int(h)) for h in self._route.get_matched_publications())
            except IndexError:
                # cyclonedds-python sizes its buffer by one count of the matched writers, then reads as
                # many as a second count says: a writer that matched in between raised IndexError and
                # ended `follow` (tests/test_ros2_processes.py, a publisher joining mid-route).
                continue
        return frozenset(_handle(int(h)) for h in self._route.get_matched_publications())

    def route_refusals(self) -> QosRefusal:
        """Writers of ``route`` that were not matched because their QoS is incompatible with the
        reader's (a best-effort publisher, for one: the reader is reliable)."""
        assert self._route is not None
        status = self._route.get_requested_incompatible_qos_status()  # type: ignore[no-untyped-call]
        policy = int(status.last_policy_id)
        return QosRefusal(int(status.total_count), _POLICY_NAMES.get(policy, f"policy {policy}"))

    def publish_paths(self, segments_m: FloatArray, original_m: FloatArray | None) -> None:
        now = time.time()
        self.plan.write(path_from_segments(segments_m, now))
        if original_m is not None:
            self.plan_original.write(path_from_segments(original_m, now))
