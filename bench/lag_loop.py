"""A robot behind a link, in one process and one clock: what the odometry rate, the delay of a
command and the route's planning do to the follower's loop, without DDS and deterministically
(``bench_ros2.linked_loop``; the failure of ``test_an_obstacle_only_the_laser_sees_is_avoided`` at
10 Hz odometry while ``follow`` kept every waypoint of a route).

The robot is ``simbot``'s (the wheel PD and the Table I dynamics), its laser the same simulated 180°
scan; the follower's side is what ``fingerdrive follow`` does each tick: the last odometry reading
carried forward on its twist (``RobotLink.pose_in_map``), the scan placed with that pose, the tracker
in mode ``external``. A command reaches the wheels ``command_lag_ticks`` ticks after it was computed.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np

from fingerdrive._check import FloatArray
from fingerdrive.online.tracker import Status, TrackerParams
from fingerdrive.planning.mapping import Workspace
from fingerdrive.planning.plan import PlanParams, plan_route
from fingerdrive.ros2.convert import extrapolate, scan_obstacles
from fingerdrive.ros2.simbot import scan_message, simulated_scan
from fingerdrive.sim.fleet import Simulator
from fingerdrive.world.dynamics import ControllerParams, PlantState, drive_wheels
from fingerdrive.world.obstacles import World
from fingerdrive.world.robot import RobotArrays, RobotParams

__all__ = ["LaggedRun", "lagged_run"]

_OPEN = Workspace(x_m=-1000.0, y_m=-1000.0, width_m=2000.0, height_m=2000.0)
_SCAN_EVERY_S = 0.1


@dataclass(frozen=True)
class LaggedRun:
    """How one run went: the robot's true poses ``(T, 3)`` and its final status at ``time_s``."""

    poses: FloatArray
    status: Status
    time_s: float

    @property
    def heading_span_rad(self) -> float:
        """How far the heading swung, from its least to its greatest (unwrapped): a robot that loops
        on itself turns more than a full turn."""
        h = np.unwrap(self.poses[:, 2])
        return float(h.max() - h.min())


def lagged_run(
    world: World,
    robot: RobotParams,
    start: tuple[float, float, float],
    route_m: FloatArray,
    tracker: TrackerParams,
    *,
    odom_rate_hz: float,
    command_lag_ticks: int,
    keep_waypoints: bool = True,
    duration_s: float = 30.0,
) -> LaggedRun:
    """Drive ``route_m`` from ``start`` among ``world``'s obstacles, which the follower knows only
    through the scan; until the goal, ``BLOCKED`` or ``duration_s``. Odometry comes at tick 0 and every
    odometry period after. ``keep_waypoints``: every
    waypoint kept and the last leg's direction as the final heading, as ``follow`` planned a
    ``nav_msgs/Path`` until collinear waypoints were dropped (``follower.COLLINEAR_M``); otherwise as a
    drawn stroke (significant points at 1 cm, a free final heading)."""
    dt = tracker.dt_s
    every = max(1, round(1.0 / (odom_rate_hz * dt)))
    scan_every = max(1, round(_SCAN_EVERY_S / dt))
    plant = PlantState.at_rest([start])
    robots = RobotArrays.stack([robot])
    controller = ControllerParams()
    ref_angle, prev_error = np.zeros((1, 2)), np.zeros((1, 2))
    follower = Simulator(World(_OPEN), mode="external", tracker_params=tracker)
    follower.add_robot("r", robot, start)
    if keep_waypoints:
        leg = route_m[-1] - route_m[-2]
        planning = dataclasses.replace(PlanParams(), end_heading_rad=float(np.arctan2(leg[1], leg[0])))
        follower.follow(
            "r", plan_route(route_m, robot, planning, tolerance_m=0.01, start_pose=start, extract=False)
        )
    else:
        follower.drive("r", route_m, tolerance_m=0.01)
    pending = [(0.0, 0.0)] * command_lag_ticks
    reading = (*start, 0.0, 0.0)
    read_at = 0
    poses = []
    status = Status.FOLLOWING
    k = 0
    for k in range(round(duration_s / dt)):
        true_pose = (float(plant.x_m[0]), float(plant.y_m[0]), float(plant.heading_rad[0]))
        if k % every == 0:
            reading = (*true_pose, float(plant.speed_m_s[0]), float(plant.yaw_rate_rad_s[0]))
            read_at = k
        pose = extrapolate(reading[:3], reading[3], reading[4], (k - read_at) * dt)
        if k % scan_every == 0:
            scan = scan_message(simulated_scan(world, true_pose, k * dt), k * dt, "base_link", _SCAN_EVERY_S)
            follower.sensed("r", *scan_obstacles(scan, pose))
        follower.measured("r", pose, reading[3], reading[4])
        result = follower.step()
        pending.append((float(result.v_right_ref_m_s[0]), float(result.v_left_ref_m_s[0])))
        vr, vl = pending.pop(0)
        drive_wheels(plant, robots, controller, ref_angle, prev_error, np.array([vr]), np.array([vl]), dt)
        poses.append(true_pose)
        status = Status(int(result.status[0]))
        if status in (Status.GOAL_REACHED, Status.BLOCKED):
            break
    return LaggedRun(np.array(poses), status, (k + 1) * dt)
