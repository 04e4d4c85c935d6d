import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fingerdrive.errors import ParameterError, PathError
from fingerdrive.online.schema_params import SchemaParams
from fingerdrive.online.shield_params import ShieldParams
from fingerdrive.online.tracker import DYNAMIC_TRACKING, Status, Tracker, TrackerParams
from fingerdrive.planning.bezier import derivative, sample
from fingerdrive.planning.mapping import Workspace
from fingerdrive.planning.plan import PlanParams, plan_route
from fingerdrive.sim.fleet import Simulator
from fingerdrive.world.obstacles import Circle, World
from fingerdrive.world.robot import preset

coords = st.floats(-20, 20, allow_nan=False)


@given(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(0.5, 6.0))
def test_eq7_makes_the_curve_pass_through_the_robot(dx, dy, along):
    # Wherever the robot is measured, one control point moves so that p(t) is the robot: the residual
    # eq. (7) leaves is rounding.
    sim = Simulator(World(Workspace()), mode="external")
    sim.add_robot("r", preset("pioneer-2dxe"), (1.0, 5.0, 0.0))
    sim.drive("r", np.array([[1.0, 5.0], [5.0, 5.5], [9.0, 5.0]]), tolerance_m=0.01)
    for k in range(3):
        sim.measured("r", (1.0 + along * k / 2 + dx, 5.0 + dy, 0.0), 0.5, 0.0)
        result = sim.step()
        assert result.residual_m[0] <= 1e-9


def straight_world():
    return World(Workspace(x_m=0.0, y_m=0.0, width_m=20.0, height_m=10.0))


def drive(sim, robot, route, *, seconds=30.0, every=None):
    sim.drive(robot, route, tolerance_m=0.01)
    out = []
    for _ in range(round(seconds / sim.dt_s)):
        r = sim.step()
        out.append(r)
        if every is not None:
            every(sim, r)
        if r.status[sim.index(robot)] >= Status.BLOCKED:
            break
    return out


def test_joint_propagation_restores_g1_with_the_next_segment():
    sim = Simulator(straight_world(), mode="kinematic")
    sim.add_robot("r", preset("pioneer-2dxe"), (1.0, 5.0, 0.3))
    checked = []

    def check(s, _):
        tr = s.tracker
        k, t = int(tr.k[0]), float(tr.t[0])
        if k < tr.n_segments[0] - 1 and t > 0.5:
            seg = tr.segments[0]
            end = derivative(seg, k, 1.0)
            start = derivative(seg, k + 1, 0.0)
            cross = end[0] * start[1] - end[1] * start[0]
            assert abs(cross) <= 1e-9 * np.hypot(*end) * np.hypot(*start)
            assert np.allclose(seg[k, 3], seg[k + 1, 0])
            checked.append(k)

    results = drive(sim, "r", [[1, 5], [6, 6], [10, 4], [15, 6]], every=check)
    assert results[-1].status[0] == Status.GOAL_REACHED and len(set(checked)) == 2


def test_faithful_mode_moves_one_point_per_step_and_leaves_the_next_segment():
    params = TrackerParams(propagate_joints=False)
    sim = Simulator(straight_world(), mode="kinematic", tracker_params=params)
    sim.add_robot("r", preset("pioneer-2dxe"), (1.0, 5.0, 0.3))
    sim.drive("r", [[1, 5], [6, 6], [10, 4], [15, 6]], tolerance_m=0.01)
    before = sim.tracker.segments.copy()
    for _ in range(40):
        prev = sim.tracker.segments.copy()
        sim.step()
        changed = (sim.tracker.segments != prev).any(axis=3).sum()
        assert changed <= 1
    assert (sim.tracker.segments[0, 1:] == before[0, 1:]).all()


def test_the_original_curve_is_kept_beside_the_modified_one():
    sim = Simulator(straight_world(), mode="dynamic")
    sim.add_robot("r", preset("pioneer-2dxe"), (1.0, 5.0, 0.0))
    plan = sim.drive("r", [[1, 5], [6, 6], [10, 4], [15, 6]], tolerance_m=0.01)
    for _ in range(400):
        sim.step()
    tr = sim.tracker
    assert np.array_equal(tr.original[0, : len(plan.segments_m)], plan.segments_m)
    assert not np.array_equal(tr.segments[0, : len(plan.segments_m)], plan.segments_m)


@pytest.mark.parametrize(("pin_goal", "worst_residual_m"), [(False, 1e-9), (True, 1e-5)])
def test_ds_can_come_from_the_commanded_distance(pin_goal, worst_residual_m):
    params = TrackerParams(ds_source="commanded", pin_goal=pin_goal)
    sim = Simulator(straight_world(), mode="kinematic", tracker_params=params)
    sim.add_robot("r", preset("pioneer-2dxe"), (1.0, 5.0, 0.0))
    results = drive(sim, "r", [[1, 5], [8, 5.5], [15, 5]])
    assert results[-1].status[0] == Status.GOAL_REACHED
    # The paper's rule passes through the robot exactly; pinning the goal floors B_2 near t = 1.
    assert max(r.residual_m[0] for r in results) <= worst_residual_m


def test_a_pinned_goal_stays_where_it_was_drawn_while_the_robot_avoids_near_it():
    world = World(Workspace(width_m=15.0, height_m=10.0), circles=[Circle((12.5, 5.15), 0.4)])
    ends = {}
    for pin in (False, True):
        params = dataclasses.replace(DYNAMIC_TRACKING, pin_goal=pin)
        sim = Simulator(world, tracker_params=params)
        sim.add_robot("r", preset("pioneer-2dxe"), (2.0, 5.0, 0.0))
        sim.drive("r", [[2, 5], [7.5, 5], [14, 5]], tolerance_m=0.01)
        for _ in range(4000):
            sim.step()
            if sim.tracker.status[0] in (Status.GOAL_REACHED, Status.BLOCKED):
                break
        k = int(sim.tracker.n_segments[0]) - 1
        ends[pin] = (Status(int(sim.tracker.status[0])), sim.tracker.segments[0, k, 3].copy())
    assert ends[True][0] == Status.GOAL_REACHED
    np.testing.assert_array_equal(ends[True][1], [14.0, 5.0])
    assert np.hypot(*(ends[False][1] - [14.0, 5.0])) > 1e-3  # the paper's rule moved the goal


def test_idle_robots_are_commanded_to_rest_and_stop_all_idles_everyone():
    sim = Simulator(straight_world(), mode="dynamic")
    sim.add_robot("a", preset("pioneer-2dxe"), (1.0, 2.0, 0.0))
    sim.add_robot("b", preset("pioneer-2dxe"), (1.0, 7.0, 0.0))
    sim.drive("a", [[1, 2], [10, 2]], tolerance_m=0.01)
    r = sim.step()
    assert r.status.tolist() == [Status.FOLLOWING, Status.IDLE]
    assert r.v_right_ref_m_s[1] == 0.0 and r.v_left_ref_m_s[1] == 0.0
    for _ in range(100):
        sim.step()
    sim.stop_all()
    r = sim.step()
    assert (r.status == Status.IDLE).all() and not r.v_right_ref_m_s.any()
    assert sim.events[-1].kind == "stop"


def test_bad_tracker_input():
    tr = Tracker(1)
    with pytest.raises(PathError, match="segments"):
        tr.assign(0, np.zeros((0, 4, 2)), np.zeros(2), 0.0)
    with pytest.raises(PathError, match="out of range"):
        tr.assign(3, np.zeros((1, 4, 2)), np.zeros(2), 0.0)
    with pytest.raises(ParameterError, match="goal_radius_m"):
        TrackerParams(goal_radius_m=0.0)
    with pytest.raises(ParameterError, match="centrifugal"):
        TrackerParams(centrifugal="guess")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="pin_goal"):
        TrackerParams(pin_goal="no")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="wheel_response"):
        ShieldParams(wheel_response="instant")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="shield"):
        TrackerParams(shield=True)  # type: ignore[arg-type]
    # A scenario's "false" would otherwise switch the shield on.
    for bad in (
        {"enabled": "false"},
        {"grid": 8},
        {"static_floor_m": 0.06},
        {"escape_switch_steps": (4, 2)},
        {"escape_switch_steps": ()},
    ):
        with pytest.raises(ParameterError):
            ShieldParams(**bad)  # type: ignore[arg-type]


def test_routes_of_different_lengths_share_the_fleet_arrays():
    sim = Simulator(straight_world(), mode="kinematic")
    sim.add_robot("short", preset("pioneer-2dxe"), (1.0, 2.0, 0.0))
    sim.add_robot("long", preset("pioneer-2dxe"), (1.0, 8.0, 0.0))
    sim.drive("short", [[1, 2], [5, 2]], tolerance_m=0.01)
    sim.drive("long", [[1, 8], [4, 7], [8, 8.5], [12, 7], [16, 8]], tolerance_m=0.01)
    assert sim.tracker.capacity_segments == 4
    done = set()
    for _ in range(3000):
        r = sim.step()
        done |= {sim.ids[i] for i in np.flatnonzero(r.status == Status.GOAL_REACHED)}
        if len(done) == 2:
            break
    assert done == {"short", "long"}
    assert math.dist(sim.pose("long")[:2], (16, 8)) < 0.05


def test_schema_gains_steer_the_robot_away_from_an_obstacle_on_its_path():
    from fingerdrive.world.obstacles import Circle

    world = straight_world()
    world.add_circle(Circle((8.0, 5.0), 0.5))
    for swirl in (True, False):
        sim = Simulator(world, mode="kinematic", schemas=SchemaParams(swirl=swirl))
        sim.add_robot("r", preset("pioneer-2dxe"), (1.0, 5.02, 0.0))
        drive(sim, "r", [[1, 5.02], [15, 5.02]], seconds=20)
        assert not [e for e in sim.events if e.kind == "collision"]


def _corners_past_a_circle(engine: str, catch_up: bool) -> tuple[Status, float, float]:
    """A route drawn along y = 2 m with waypoints every 2 m (each kept, the last leg's heading at the
    end) and a circle on its middle leg: status, time and how far the heading swung (unwrapped)."""
    world = World(Workspace(width_m=15.0, height_m=10.0), circles=[Circle((5.0, 2.0), 0.4)])
    sim = Simulator(
        world, tracker_params=dataclasses.replace(DYNAMIC_TRACKING, catch_up=catch_up), engine=engine
    )
    robot = preset("pioneer-2dxe")
    sim.add_robot("r", robot, (2.0, 2.0, 0.0))
    route = np.array([[2.0, 2.0], [4.0, 2.0], [6.0, 2.0], [8.0, 2.0]])
    planning = dataclasses.replace(PlanParams(), end_heading_rad=0.0)
    sim.follow(
        "r", plan_route(route, robot, planning, tolerance_m=0.01, start_pose=(2.0, 2.0, 0.0), extract=False)
    )
    headings = []
    for _ in range(4000):
        sim.step()
        headings.append(sim.pose("r")[2])
        if sim.tracker.status[0] in (Status.GOAL_REACHED, Status.BLOCKED):
            break
    return Status(int(sim.tracker.status[0])), sim.time_s, float(np.ptp(np.unwrap(headings)))


@pytest.mark.parametrize("engine", ["online"])
def test_a_robot_round_a_circle_between_corners_rejoins_its_route_without_a_loop(engine):
    status, time_s, swing_rad = _corners_past_a_circle(engine, catch_up=True)
    assert status == Status.GOAL_REACHED and time_s < 7.5
    assert swing_rad < 2.6  # out round the circle and back: no turn on the spot
    # t from eq. (5) alone falls behind while the robot is pushed sideways: it loops at the next joint.
    status, time_s, swing_rad = _corners_past_a_circle(engine, catch_up=False)
    assert swing_rad > 2 * math.pi and time_s > 9.0


@pytest.mark.parametrize("engine", ["online"])
@pytest.mark.parametrize(("offset_m", "reached"), [(0.2, True), (0.5, False)])
def test_a_robot_past_its_goal_within_the_tolerance_has_reached_it(engine, offset_m, reached):
    # Measured moving along a line beside the route at 1 m/s: 0.2 m off, the goal is reached on the first
    # tick past the line through it square to the route (before, the robot circled it); 0.5 m off (more
    # than goal_tolerance_m), the robot goes on.
    sim = Simulator(World(Workspace(width_m=15.0, height_m=10.0)), mode="external", engine=engine)
    sim.add_robot("r", preset("pioneer-2dxe"), (2.0, 5.0, 0.0))
    sim.drive("r", [[2.0, 5.0], [6.0, 5.0]], tolerance_m=0.01)
    for k in range(1, 1000):
        x = 2.0 + k * 0.005
        sim.measured("r", (x, 5.0 + offset_m * min(1.0, k / 100), 0.0), 1.0, 0.0)
        status = Status(int(sim.step().status[0]))
        if status != Status.FOLLOWING or x > 6.1:
            break
    if reached:
        assert status == Status.GOAL_REACHED and 6.0 < x < 6.0 + 0.006
    else:
        assert status == Status.FOLLOWING and x > 6.1


@pytest.mark.parametrize("engine", ["online"])
@pytest.mark.parametrize(("offset_m", "reached"), [(0.03, True), (0.08, False)])
def test_a_robot_passing_beside_its_goal_stops_at_its_nearest_approach(engine, offset_m, reached):
    # Measured coming along the route, then turning off it short of the goal and crossing the route's
    # line offset_m before the goal, square to it: it never passes the line through the goal square to
    # the route. 3 cm off, the goal is reached on the first tick after the nearest approach (before, the
    # robot turned round and circled it: corpus robots-0080); 8 cm off (beyond the capture radius), it
    # goes on.
    sim = Simulator(World(Workspace(width_m=15.0, height_m=10.0)), mode="external", engine=engine)
    sim.add_robot("r", preset("pioneer-2dxe"), (2.0, 5.0, 0.0))
    sim.drive("r", [[2.0, 5.0], [6.0, 5.0]], tolerance_m=0.01)
    turn_x = 6.0 - offset_m
    for k in range(1, 1200):
        s = 2.0 + k * 0.005
        x, y, heading = (s, 5.0, 0.0) if s <= turn_x else (turn_x, 5.0 + (s - turn_x), 0.5 * math.pi)
        sim.measured("r", (x, y, heading), 1.0, 0.0)
        status = Status(int(sim.step().status[0]))
        if status not in (Status.FOLLOWING, Status.AVOIDING) or y > 5.2:
            break
    if reached:
        assert status == Status.GOAL_REACHED and 5.0 < y < 5.0 + 0.006
    else:
        assert status in (Status.FOLLOWING, Status.AVOIDING) and y > 5.2


def _blocked_between_two_circles(engine, standoff_m, start_x_m=2.0, behind=None):
    """A route to a goal in a 0.1 m gap between two circles at x = 6: the robot stops at the safety
    margin, BLOCKED, turning hard. Its least gap to anything static when it was blocked, at the end and over
    the run, and where it ends."""
    circles = [Circle((6.0, 4.45), 0.5), Circle((6.0, 5.55), 0.5), *([behind] if behind else [])]
    sim = Simulator(
        World(Workspace(x_m=0.0, y_m=0.0, width_m=20.0, height_m=10.0), circles=circles),
        tracker_params=dataclasses.replace(DYNAMIC_TRACKING, blocked_standoff_m=standoff_m),
        engine=engine,
    )
    robot = preset("pioneer-2dxe")
    sim.add_robot("r", robot, (start_x_m, 5.0, 0.0))
    route = np.array([[start_x_m, 5.0], [0.5 * (start_x_m + 6.0), 5.0], [6.0, 5.0]])
    sim.follow(
        "r", plan_route(route, robot, tolerance_m=0.01, start_pose=(start_x_m, 5.0, 0.0), extract=False)
    )
    blocked, least = None, math.inf
    for _ in range(round(10.0 / sim.dt_s)):
        gap = float(sim.step().contacts[0, 0])
        least = min(least, gap)
        if blocked is None and sim.tracker.status[0] == Status.BLOCKED:
            blocked = gap
    assert sim.tracker.status[0] == Status.BLOCKED
    heading = float(sim.plant.heading_rad[0])
    x, y = float(sim.plant.x_m[0]), float(sim.plant.y_m[0])
    ahead = [
        math.hypot(c.center_m[0] - x, c.center_m[1] - y) - c.radius_m - robot.radius_m
        for c in circles
        if math.cos(math.atan2(c.center_m[1] - y, c.center_m[0] - x) - heading) > 0.5
    ]
    _AHEAD.append(min(ahead, default=math.inf))
    return blocked, gap, least, (x, y)


_AHEAD: list[float] = []  # the nearest rim gap within 60 degrees of the heading at the end of each run


@pytest.mark.parametrize("engine", ["online"])
def test_a_blocked_robot_backs_off_from_what_blocked_it(engine):
    blocked, final, least, _ = _blocked_between_two_circles(engine, 0.4)
    assert blocked < 0.16  # it stopped at the safety margin, 0.1 m off
    # Then it backed away until nothing within 60 degrees of its heading is nearer than the standoff
    # (it had turned hard: the circle it faced when blocked may have left that cone on the way).
    assert _AHEAD[-1] >= 0.39 and final <= 0.45
    assert least > 0.0
    # Left where it stopped, it coasted on into a circle (its yaw, braked at full torque, left no torque
    # to stop its 0.3 m/s). Its command no longer speeds it up faster than it may brake, and it stays
    # clear without backing off too.
    _, _, least, _ = _blocked_between_two_circles(engine, 0.0)
    assert least > 0.0
    # With a circle close behind, it backs only as far as it can still stop before that one's margin.
    behind = Circle((4.75, 5.0), 0.2)
    _, final, least, (x, y) = _blocked_between_two_circles(engine, 0.4, start_x_m=5.2, behind=behind)
    assert final < 0.39 and least > 0.0
    assert math.hypot(x - 4.75, y - 5.0) - 0.2 - 0.22 >= 0.1 - 0.02


@pytest.mark.parametrize(("behind_is_robot", "brakes"), [(True, True), (False, False)])
def test_a_blocked_robot_backs_off_only_as_far_as_it_can_stop_before_a_robot_behind(behind_is_robot, brakes):
    """A circle 0.1 m ahead of the rim and, 0.11 m behind it, another robot (at fresh seed 422 two
    robots side by side backed off into each other) or a disc (the shield's to watch, not the
    back-off's). The compiled engine's rule is checked by that seed (tests/test_sim.py)."""
    from fingerdrive.online import layout as lay
    from fingerdrive.online import scene, schemas

    t = DYNAMIC_TRACKING
    par = np.zeros(lay.P_COUNT)
    par[lay.P_INFLUENCE] = 1.2
    par[lay.P_CREEP] = t.creep_speed_m_s
    par[lay.P_BLOCKED_STANDOFF] = t.blocked_standoff_m
    # The robot at (3, 2) heading +x; the circle's surface 0.32 m ahead of its centre.
    k = World(Workspace(x_m=0.0, y_m=0.0, width_m=6.0, height_m=4.0), circles=[Circle((3.52, 2.0), 0.2)])
    k = k.kernel_arrays()
    other = [2.45, 2.0, 0.0, 0.0, 0.22]
    rows = np.array([[3.0, 2.0, 0.0, 0.0, 0.22]] + ([other] if behind_is_robot else []))
    moving = np.zeros((0, 5)) if behind_is_robot else np.array([other])
    w = scene.World(
        k.circles, k.edges, k.n_polygons, k.grid_nearest, k.grid_distance, k.grid_meta, moving, (0, 0, 6, 4)
    )
    st = scene.Statics(w.n_static, np.zeros(0))
    x, y, vx, vy, r = (np.ascontiguousarray(rows[:, c]) for c in range(5))
    grid = scene.Grid()
    grid.build(x, y, len(x), 3.0)
    nb = scene.Neighbours(
        grid, x, y, vx, vy, r, np.zeros(len(x), dtype=np.uint8), False, np.ones(len(x), dtype=np.uint8)
    )
    nb.i = 0
    speed = schemas.back_off(w, st, nb, par, 3.0, 2.0, 1.0, 0.0, 0.22, 1.6, 0.32, 1.0, schemas.Avoid())
    # Room before the other's margin (r + 0.1): 0.33 - 0.32 m, at the obstacle braking of 1 m/s^2.
    expected = math.sqrt(2.0 * 1.0 * 0.01) if brakes else DYNAMIC_TRACKING.creep_speed_m_s
    assert speed == pytest.approx(expected)


def _run_route(route, mode: str = "dynamic", every=None):
    """``route`` driven at full speed from its first point facing +x: the poses and each tick's speed
    and turn rate (and ``every(sim, result)`` each tick)."""
    sim = Simulator(straight_world(), tracker_params=DYNAMIC_TRACKING, mode=mode)
    robot = preset("pioneer-2dxe")
    sim.add_robot("r", robot, (*route[0], 0.0))
    poses, rates = [], []
    drive(sim, "r", np.array(route, dtype=float), every=lambda s, r: (
        poses.append((s.plant.x_m[0], s.plant.y_m[0])),
        rates.append((s.plant.speed_m_s[0], s.plant.yaw_rate_rad_s[0])),
        every is not None and every(s, r),
    ))  # fmt: skip
    return sim, robot, np.array(poses), np.array(rates)


def test_a_dynamic_robot_slows_before_a_check_marks_corner_and_passes_its_waypoint():
    """Issue 24, item 5: the speed was bounded only by the bend the robot was in, so it came into a
    hairpin at full speed and ran wide of the waypoint (0.14 m here at 51f9f9a, 0.16-0.28 m on drawn
    routes). The bends ahead bound it now: 0.07 m."""
    sim, _, poses, _ = _run_route([[2.0, 6.0], [3.0, 5.0], [8.0, 9.0]])
    assert sim.tracker.status[0] == Status.GOAL_REACHED
    assert np.hypot(*(poses - [3.0, 5.0]).T).min() <= 0.10


def _cross_track(sim, poses):
    """The largest distance of ``poses`` from robot 0's planned path."""
    path = sample(next(iter(sim.plans.values())).segments_m, 400)
    return float(np.hypot(*(poses[:, None, :] - path[None, :, :]).transpose(2, 0, 1)).min(axis=1).max())


def test_a_dynamic_robot_slows_for_a_hairpin_tip_between_its_look_ahead_points():
    """Issue 24 (corpus run free-dyn-10034, a letter a): the route up to a waypoint and straight back
    down is planned as a spike, sharp for a few millimetres at its tip. The look-ahead points, 8 cm apart,
    fell either side of it, and the robot came into the tip at 1.06 m/s and swung 0.27 m off its path.
    The tangent turns by 180 degrees between two points; that turn, over their distance, bounds too."""
    letter_a = [[9.329, 7.328], [7.919, 8.107], [6.759, 6.478], [7.323, 5.42], [9.014, 6.336],
                [9.307, 7.055], [8.786, 4.661], [9.065, 4.658]]  # fmt: skip
    sim, _, poses, _ = _run_route(letter_a)
    assert sim.tracker.status[0] == Status.GOAL_REACHED
    assert _cross_track(sim, poses) < 0.15  # 0.26 m at b771b3b, 0.11 m now


def test_a_dynamic_robot_holds_one_speed_in_a_steady_bend():
    """Issue 24, item 7 (the reference spiked): in a bend the outer wheel's V_max bounds, the look-ahead
    bound rose by up to 0.1 m/s each time its points moved on (every 0.1 m) and fell back in between,
    a sawtooth of 15 Hz on the wheels. The bend the robot is in bounds as well now, so the bound is
    the same wherever the points fall."""
    angles = np.linspace(-0.5 * math.pi, 0.7 * math.pi, 9)
    route = np.column_stack([10.0 + 3.0 * np.cos(angles), 5.0 + 3.0 * np.sin(angles)])
    speeds = []
    sim, _, poses, _ = _run_route(route, every=lambda s, r: speeds.append(r.v_right_ref_m_s[0]))
    assert sim.tracker.status[0] == Status.GOAL_REACHED
    outer = np.array(speeds[round(2.0 / sim.dt_s) : round(6.0 / sim.dt_s)])  # 4 s of the bend
    assert outer.min() > 1.4  # at speed, the outer wheel's bound
    # The wheel's ups and downs added up: 3.4 m/s at b771b3b, 0.5 now.
    assert np.abs(np.diff(outer)).sum() < 1.0


def test_the_kinematic_reference_speeds_up_at_the_tangential_bound_and_slows_before_bends():
    """Issue 24, Figure 9c: the kinematic robot's wheels follow any step, and eqs. (8)-(10) alone sent
    the outer wheel from the centrifugal bound to V_max and back at every bend (up 1.7 m/s in a tick
    in Figure 9's run at b771b3b). Its reference now rises at the tangential bound and slows before
    the bends, as a dynamic robot's does."""
    speeds = []
    sim, robot, _, _ = _run_route(
        [[2.0, 6.0], [3.0, 5.0], [8.0, 9.0], [9.0, 4.0], [14.0, 5.0]],
        "kinematic",
        every=lambda s, r: speeds.append(0.5 * (r.v_right_ref_m_s[0] + r.v_left_ref_m_s[0])),
    )
    assert sim.tracker.status[0] == Status.GOAL_REACHED
    rise = np.diff(np.array(speeds))
    assert rise.max() <= robot.max_accel_m_s2 * sim.dt_s + 1e-9
    assert min(speeds[200:-200]) < 1.0  # and slows for the corners


def test_a_wheel_turns_the_other_way_at_most_once_in_a_quarter_second():
    """Issue 24 (corpus run robots-0004): round a rectangle's corner of about half the track's radius,
    the inner wheel is near rest, and each tick's small change of the turn rate flipped its reference
    between -0.08 and +0.07 m/s, 8 times in 0.8 s. A reversal now waits 0.25 s from the last one."""
    flips = []
    for mode in ("dynamic", "kinematic"):
        speeds = []
        sim, _, _, _ = _run_route(
            [[7.922, 4.736], [7.367, 7.189], [7.543, 7.486], [11.147, 7.712], [11.653, 5.287]],
            mode,
            every=lambda s, r, speeds=speeds: speeds.append((r.v_right_ref_m_s[0], r.v_left_ref_m_s[0])),
        )
        assert sim.tracker.status[0] == Status.GOAL_REACHED
        for wheel in np.array(speeds).T:
            way = np.sign(np.where(np.abs(wheel) > 0.01, wheel, 0.0))
            moving = np.flatnonzero(way)
            flips.append(moving[1:][np.diff(way[moving]) != 0] * sim.dt_s)
    assert sum(f.size for f in flips) > 0  # the corners do reverse a wheel
    assert all((np.diff(f) >= 0.25 - 1e-9).all() for f in flips)


def test_the_robot_itself_keeps_the_centrifugal_bound_not_only_its_command():
    """Issue 24, item 6: the reference kept v|w| <= a_max, but the wheels lag it, and the robot's own
    v|w| reached 3.2 m/s^2 against 3.0 at a 137 degree turn after 5 m at full speed (51f9f9a). Bounded
    with the robot's speed and turn rate too, it stays within 2 % (spec §10)."""
    a = math.radians(180 - 137)
    sim, robot, _, rates = _run_route(
        [[2.0, 5.0], [7.0, 5.0], [7.0 - 3.0 * math.cos(a), 5.0 + 3.0 * math.sin(a)]]
    )
    assert sim.tracker.status[0] == Status.GOAL_REACHED
    assert np.abs(rates[:, 0] * rates[:, 1]).max() <= 1.02 * robot.max_lateral_accel_m_s2


@pytest.mark.parametrize("mode", ["dynamic", "kinematic"])
def test_a_robot_stops_within_5_mm_of_its_goal(mode):
    """Issue 24, item 4: the goal counted as reached 2 cm off (1.7 and 2.0 cm here at 51f9f9a), and a
    dynamic robot rolled on. Now it counts within 2 mm, the last centimetres are slow and aimed at the
    goal, and the wheels are held where they stop."""
    sim, _, _, _ = _run_route([[2.0, 5.0], [5.0, 6.0], [8.0, 4.5]], mode)
    for _ in range(200):  # and it stays there
        sim.step()
    assert sim.tracker.status[0] == Status.GOAL_REACHED
    assert math.dist((sim.plant.x_m[0], sim.plant.y_m[0]), (8.0, 4.5)) <= 0.005


def test_the_on_line_path_sent_on_is_the_one_the_robot_follows_next():
    """Issue 24, item 8: the page drew each robot's whole modified curve, the segments already driven
    too, bent with hooks and spikes as the robot passed them, and its start far behind the robot. The
    path ahead starts at the robot (where it was a tick ago, 8 mm at 1.6 m/s), and the robot's next
    second keeps within 0.15 m of it (0.09 m measured) round a circle the plan goes round."""
    world = World(Workspace(width_m=15.0, height_m=10.0), circles=[Circle((6.0, 5.0), 0.4)])
    sim = Simulator(world, tracker_params=DYNAMIC_TRACKING)
    sim.add_robot("r", preset("pioneer-2dxe"), (2.0, 5.0, 0.0))
    sim.drive("r", np.array([[2.0, 5.0], [6.0, 5.0], [10.0, 5.0]]), tolerance_m=0.05)
    sent, poses = [], []
    for tick in range(round(15.0 / sim.dt_s)):
        result = sim.step()
        poses.append((float(sim.plant.x_m[0]), float(sim.plant.y_m[0])))
        if tick % 33 == 0 and result.status[0] in (Status.FOLLOWING, Status.AVOIDING):
            sent.append((tick, sim.tracker.path_ahead(0, 16)))
        if result.status[0] >= Status.BLOCKED:
            break
    assert result.status[0] == Status.GOAL_REACHED and len(sent) > 20
    trace = np.array(poses)
    for tick, path in sent:
        assert math.dist(path[0], trace[tick]) < 0.01
        assert np.allclose(path[-1], [10.0, 5.0], atol=1e-9)
        nxt = trace[tick + 1 : tick + 201]
        off = np.hypot(*(nxt[:, None, :] - path[None, :, :]).transpose(2, 0, 1)).min(axis=1)
        assert off.max() < 0.15
