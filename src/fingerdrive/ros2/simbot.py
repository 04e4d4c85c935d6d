"""``fingerdrive simbot``: the 200 Hz Pioneer 2-DXE simulation behind a ROS 2 robot's topics.

It obeys ``/<ns>/cmd_vel`` through the torque-bounded wheel PD and the Table I dynamics, publishes
``/<ns>/odom`` (its odometry frame coincides with ``map``) and, given a world, a simulated
``/<ns>/scan``. Like a robot base it stops by itself when ``cmd_vel`` has been silent for 0.5 s.
"""

import math
import time
from dataclasses import dataclass, field

import numpy as np

from fingerdrive._check import FloatArray
from fingerdrive.ros2.convert import odometry, stamp, wheel_speeds
from fingerdrive.ros2.dds import COMMAND_QOS, SENSOR_QOS, Node
from fingerdrive.ros2.link import Watchdog
from fingerdrive.ros2.msgs import Header, LaserScan, Odometry, Twist
from fingerdrive.world.dynamics import ControllerParams, PlantState, drive_wheels
from fingerdrive.world.obstacles import World
from fingerdrive.world.robot import RobotArrays, RobotParams

__all__ = ["CMD_TIMEOUT_S", "SimBot", "scan_message", "simulated_scan"]

CMD_TIMEOUT_S = 0.5
_SCAN_RANGE_M = 8.0


def simulated_scan(
    world: World,
    pose: tuple[float, float, float],
    time_s: float,
    *,
    rays: int = 181,
    max_range_m: float = _SCAN_RANGE_M,
) -> FloatArray:
    """Ranges of a 180° planar scanner at ``pose`` against the world's circles, moving obstacles and
    workspace walls (``inf`` where nothing is within ``max_range_m``)."""
    x, y, h = pose
    angles = h + np.linspace(-0.5 * math.pi, 0.5 * math.pi, rays)
    d = np.column_stack([np.cos(angles), np.sin(angles)])
    best = np.full(rays, np.inf)
    centres = [np.array([c.center_m for c in world.circles]).reshape(-1, 2)]
    radii = [np.array([c.radius_m for c in world.circles])]
    mo_p, _, mo_r = world.moving_state(time_s)
    centres.append(mo_p.reshape(-1, 2))
    radii.append(mo_r)
    c = np.concatenate(centres)
    r = np.concatenate(radii)
    if r.size:
        rel = c - np.array([x, y])  # (C, 2)
        along = d @ rel.T  # (rays, C)
        perp2 = (rel**2).sum(axis=1)[None, :] - along**2
        inside = r[None, :] ** 2 - perp2
        hit = np.where(inside >= 0, along - np.sqrt(np.maximum(inside, 0.0)), np.inf)
        hit = np.where(hit > 0, hit, np.inf)
        best = np.minimum(best, hit.min(axis=1))
    ws = world.workspace
    with np.errstate(divide="ignore", invalid="ignore"):
        for axis, lo, hi, origin in (
            (0, ws.x_m, ws.x_m + ws.width_m, x),
            (1, ws.y_m, ws.y_m + ws.height_m, y),
        ):
            comp = d[:, axis]
            wall = np.where(comp > 0, (hi - origin) / comp, np.where(comp < 0, (lo - origin) / comp, np.inf))
            best = np.minimum(best, np.where(wall > 0, wall, np.inf))
    return np.where(best <= max_range_m, best, np.inf)


def scan_message(ranges: FloatArray, time_s: float, frame_id: str, scan_time_s: float) -> LaserScan:
    """The ``sensor_msgs/LaserScan`` of :func:`simulated_scan`'s ranges."""
    return LaserScan(
        header=Header(stamp=stamp(time_s), frame_id=frame_id),
        angle_min=-0.5 * math.pi,
        angle_max=0.5 * math.pi,
        angle_increment=math.pi / (ranges.size - 1),
        scan_time=scan_time_s,
        range_min=0.05,
        range_max=_SCAN_RANGE_M,
        ranges=ranges.astype(np.float32).tolist(),
    )


@dataclass(eq=False)
class SimBot:
    """One simulated robot on DDS. Call :meth:`step` every ``dt_s``."""

    node: Node
    namespace: str
    robot: RobotParams
    pose: tuple[float, float, float]
    world: World | None = None
    controller: ControllerParams = field(default_factory=ControllerParams)
    dt_s: float = 0.005
    odom_rate_hz: float = 50.0
    scan_rate_hz: float = 10.0
    ticks: int = 0

    def __post_init__(self) -> None:
        self.plant = PlantState.at_rest([self.pose])
        self.robots = RobotArrays.stack([self.robot])
        self.ref_angle_rad = np.zeros((1, 2))
        self.prev_rate_error = np.zeros((1, 2))
        self.cmd = Twist()
        self.cmd_watchdog = Watchdog(CMD_TIMEOUT_S)
        self._cmd_reader = self.node.reader(self.namespace, "cmd_vel", Twist, SENSOR_QOS)
        self._odom = self.node.writer(self.namespace, "odom", Odometry, COMMAND_QOS)
        self._scan = self.node.writer(self.namespace, "scan", LaserScan, SENSOR_QOS) if self.world else None
        self._odom_every = max(1, round(1.0 / (self.odom_rate_hz * self.dt_s)))
        self._scan_every = max(1, round(1.0 / (self.scan_rate_hz * self.dt_s)))

    @property
    def time_s(self) -> float:
        return self.ticks * self.dt_s

    def current_pose(self) -> tuple[float, float, float]:
        p = self.plant
        return float(p.x_m[0]), float(p.y_m[0]), float(p.heading_rad[0])

    def step(self, now_s: float | None = None) -> None:
        now = time.monotonic() if now_s is None else now_s
        for sample in self._cmd_reader.take(16):
            if sample.sample_info.valid_data and all(
                math.isfinite(v) for v in (sample.linear.x, sample.angular.z)
            ):
                self.cmd = sample
                self.cmd_watchdog.feed(now)
        if self.cmd_watchdog.expired(now):
            vr = vl = 0.0
        else:
            vr, vl = wheel_speeds(self.cmd, self.robot.track_m)
        drive_wheels(
            self.plant,
            self.robots,
            self.controller,
            self.ref_angle_rad,
            self.prev_rate_error,
            np.array([vr]),
            np.array([vl]),
            self.dt_s,
        )
        self.ticks += 1
        wall = time.time()
        if self.ticks % self._odom_every == 0:
            p = self.plant
            self._odom.write(
                odometry(self.current_pose(), float(p.speed_m_s[0]), float(p.yaw_rate_rad_s[0]), wall)
            )
        if self._scan is not None and self.world is not None and self.ticks % self._scan_every == 0:
            ranges = simulated_scan(self.world, self.current_pose(), self.time_s)
            self._scan.write(
                scan_message(ranges, wall, f"{self.namespace}/base_link", 1.0 / self.scan_rate_hz)
            )
