import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fingerdrive.errors import FormatError, ParameterError
from fingerdrive.planning.mapping import Workspace
from fingerdrive.planning.plan import plan_route
from fingerdrive.ros2 import convert, msgs
from fingerdrive.ros2.bridge import load_config, parse_robot_list, route_message
from fingerdrive.ros2.dds import loopback_config, ros_topic
from fingerdrive.ros2.simbot import simulated_scan
from fingerdrive.world.obstacles import Circle, World
from fingerdrive.world.robot import preset

angles = st.floats(-math.pi + 1e-9, math.pi, allow_nan=False)
finite = st.floats(-1e4, 1e4, allow_nan=False)


@given(st.floats(0, 4e9, allow_nan=False))
def test_stamps_round_trip_to_the_nanosecond(time_s):
    s = convert.stamp(time_s)
    assert 0 <= s.nanosec < 1_000_000_000
    assert convert.seconds(s) == pytest.approx(time_s, abs=1e-9 + 1e-15 * time_s)


@given(angles)
def test_yaw_and_quaternion_are_inverse(yaw):
    q = convert.quaternion(yaw)
    assert math.isclose(q.x**2 + q.y**2 + q.z**2 + q.w**2, 1.0)
    assert math.isclose(math.remainder(convert.yaw(q) - yaw, math.tau), 0.0, abs_tol=1e-12)


@given(finite, st.floats(-10, 10), st.floats(0.1, 1.0))
def test_twist_and_wheel_speeds_are_inverse(v, w, track):
    vr, vl = convert.wheel_speeds(convert.twist(v, w), track)
    assert math.isclose(0.5 * (vr + vl), v, abs_tol=1e-9)
    assert math.isclose((vr - vl) / track, w, rel_tol=1e-9, abs_tol=1e-9)


@given(finite, finite, angles, finite, finite, angles)
def test_compose_places_a_pose_in_the_outer_frame(fx, fy, fh, x, y, h):
    px, py, ph = convert.compose((fx, fy, fh), (x, y, h))
    # Undo the frame: rotate back by -fh around the frame origin.
    c, s = math.cos(fh), math.sin(fh)
    bx, by = c * (px - fx) + s * (py - fy), -s * (px - fx) + c * (py - fy)
    assert bx == pytest.approx(x, abs=1e-6) and by == pytest.approx(y, abs=1e-6)
    assert math.remainder(ph - fh - h, math.tau) == pytest.approx(0.0, abs=1e-9)


@given(angles, st.floats(-2, 2), st.floats(-6, 6), st.floats(0, 0.5))
def test_extrapolate_follows_the_arc_a_constant_twist_drives(h, v, w, dt):
    x, y, heading = convert.extrapolate((1.0, -2.0, h), v, w, dt)
    # Against small Euler steps of the unicycle, whose error is O(step).
    steps = 2000
    ex, ey, eh = 1.0, -2.0, h
    for _ in range(steps):
        ex += v * math.cos(eh) * dt / steps
        ey += v * math.sin(eh) * dt / steps
        eh += w * dt / steps
    assert (x, y) == pytest.approx((ex, ey), abs=2e-3)
    assert math.remainder(heading - eh, math.tau) == pytest.approx(0.0, abs=1e-9)
    # Continuous through the straight-line limit, and nowhere for no time.
    straight = convert.extrapolate((1.0, -2.0, h), v, 0.0, dt)
    assert convert.extrapolate((1.0, -2.0, h), v, 1e-7, dt)[:2] == pytest.approx(straight[:2], abs=1e-6)
    assert convert.extrapolate((1.0, -2.0, h), v, w, 0.0)[:2] == (1.0, -2.0)


def test_odometry_round_trips_and_rejects_non_finite_readings():
    msg = convert.odometry((1.0, 2.0, 0.5), 0.3, -0.2, 12.5)
    back = convert.odom_sample(msgs.Odometry.deserialize(msg.serialize()))
    assert (back.x_m, back.y_m, back.speed_m_s, back.yaw_rate_rad_s) == (1.0, 2.0, 0.3, -0.2)
    assert back.heading_rad == pytest.approx(0.5) and back.stamp_s == 12.5 and back.frame_id == "odom"
    assert msg.child_frame_id == "base_link"
    msg.pose.pose.position.x = float("nan")
    with pytest.raises(FormatError, match="non-finite"):
        convert.odom_sample(msg)


def test_paths_round_trip_and_a_sampled_bezier_path_runs_along_the_curve():
    pts = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, 2.0]])
    heads = np.array([0.1, 0.7, 1.2])
    back, back_heads, frame = convert.poses_from_path(convert.path_from_poses(pts, heads, 3.0))
    np.testing.assert_allclose(back, pts)
    np.testing.assert_allclose(back_heads, heads, atol=1e-12)
    assert frame == "map"
    plan = plan_route(
        pts, preset("pioneer-2dxe"), tolerance_m=0.01, start_pose=(0.0, 0.0, 0.0), extract=False
    )
    path = convert.path_from_segments(plan.segments_m, 0.0)
    sampled, sampled_heads, _ = convert.poses_from_path(path)
    np.testing.assert_allclose(sampled[0], pts[0], atol=1e-12)
    np.testing.assert_allclose(sampled[-1], pts[-1], atol=1e-12)
    assert sampled_heads[0] == pytest.approx(0.0, abs=1e-9)  # leaves along the robot's heading


def test_a_route_message_faces_each_next_waypoint_and_ends_on_the_final_tangent():
    plan = plan_route(
        np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]]),
        preset("pioneer-2dxe"),
        tolerance_m=0.01,
        start_pose=(0.0, 0.0, 0.0),
        extract=False,
    )
    pts, heads, _ = convert.poses_from_path(route_message(plan, 0.0))
    np.testing.assert_allclose(pts, plan.waypoints_m)
    d = np.diff(plan.waypoints_m, axis=0)
    np.testing.assert_allclose(heads[:-1], np.arctan2(d[:, 1], d[:, 0]), atol=1e-12)


def test_scan_points_drop_invalid_returns():
    scan = msgs.LaserScan(
        angle_min=-math.pi / 2,
        angle_max=math.pi / 2,
        angle_increment=math.pi / 2,
        range_min=0.1,
        range_max=5.0,
        ranges=[1.0, float("inf"), 0.05],
    )
    pts = convert.scan_points(scan, (1.0, 2.0, math.pi / 2))
    np.testing.assert_allclose(pts, [[2.0, 2.0]], atol=1e-12)  # right of a robot facing +y


def test_a_scan_becomes_one_disc_per_obstacle_touching_its_nearest_return():
    world = World(
        Workspace(width_m=10.0, height_m=10.0), circles=[Circle((5.0, 5.0), 0.4), Circle((3.0, 7.5), 0.3)]
    )
    pose = (2.0, 5.0, 0.0)
    ranges = simulated_scan(world, pose, 0.0, rays=721, max_range_m=4.0)
    scan = msgs.LaserScan(
        angle_min=-math.pi / 2,
        angle_increment=math.pi / 720,
        range_min=0.05,
        range_max=4.0,
        ranges=list(ranges),
    )
    centres, radii = convert.scan_obstacles(scan, pose)
    assert len(centres) == 2  # two circles; the walls are farther than 4 m
    i = int(np.argmin(np.hypot(*(centres - [5.0, 5.0]).T)))
    # The disc touches the circle's nearest point, (4.6, 5), and has about its radius.
    assert np.hypot(*(centres[i] - [4.6, 5.0])) == pytest.approx(radii[i])
    assert centres[i][1] == pytest.approx(5.0) and 0.3 < radii[i] < 0.45
    # A wall close by: one obstacle, its surface at the wall's nearest point.
    wall = simulated_scan(World(Workspace(width_m=10.0, height_m=10.0)), (1.0, 5.0, math.pi), 0.0, rays=361)
    wall_scan = msgs.LaserScan(
        angle_min=-math.pi / 2,
        angle_increment=math.pi / 360,
        range_min=0.05,
        range_max=8.0,
        ranges=list(wall),
    )
    c, r = convert.scan_obstacles(wall_scan, (1.0, 5.0, math.pi))
    assert len(c) == 1 and r[0] == 1.0
    np.testing.assert_allclose(c[0], [-1.0, 5.0], atol=1e-9)
    assert convert.scan_obstacles(msgs.LaserScan(range_max=1.0, ranges=[math.inf]), pose)[0].shape == (0, 2)


def test_the_simulated_laser_sees_circles_and_walls_at_their_distance():
    world = World(Workspace(width_m=10.0, height_m=10.0), circles=[Circle((5.0, 5.0), 1.0)])
    ranges = simulated_scan(world, (2.0, 5.0, 0.0), 0.0)
    assert ranges[90] == pytest.approx(2.0)  # straight ahead: the circle's near side
    assert ranges[0] == pytest.approx(5.0)  # to the right (-y): the wall at y = 0
    assert ranges[180] == pytest.approx(5.0)
    far = simulated_scan(world, (2.0, 5.0, 0.0), 0.0, max_range_m=1.5)
    assert np.isinf(far[90])


def test_topic_names_and_loopback_configuration():
    assert ros_topic("/robot1/", "cmd_vel") == "rt/robot1/cmd_vel"
    assert ros_topic("fleet/r2", "odom") == "rt/fleet/r2/odom"
    for bad in ("", "1robot", "robot-1"):
        with pytest.raises(ParameterError):
            ros_topic(bad, "odom")
    xml = loopback_config()
    assert "<NetworkInterface name='lo'/>" in xml and "<AllowMulticast>false</AllowMulticast>" in xml
    assert "127.0.0.1" in xml


def test_robot_lists_and_config_files(tmp_path):
    assert [r.namespace for r in parse_robot_list("robot1, /robot2")] == ["robot1", "robot2"]
    with pytest.raises(FormatError):
        parse_robot_list("a,a")
    cfg = tmp_path / "fleet.toml"
    cfg.write_text(
        '[[robot]]\nnamespace = "r1"\nodom_in_map = [2.0, 3.0, 90.0]\n\n'
        '[[robot]]\nnamespace = "r2"\ntracker = "robot"\n'
    )
    robots = load_config(cfg)
    assert robots[0].odom_in_map == pytest.approx((2.0, 3.0, math.pi / 2))
    assert [r.tracker for r in robots] == ["supervisor", "robot"]
    cfg.write_text('[[robot]]\nnamespace = "r1"\ntracker = "elsewhere"\n')
    with pytest.raises(FormatError, match="tracker"):
        load_config(cfg)
    cfg.write_text('[[robot]]\nnamespace = "r1"\ncolour = "red"\n')
    with pytest.raises(FormatError, match="colour"):
        load_config(cfg)
