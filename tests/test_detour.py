"""Ways round known static obstacles (planning.detour, through plan_route's ``world``): a path planned
through an obstacle goes round it, on the side with room, keeping the clearance; what cannot be gone
round is reported; the simulator's robot then drives round without a loop (issue 24, items 3 and 10)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fingerdrive.online.schema_params import SchemaParams
from fingerdrive.online.schemas import clearance_at
from fingerdrive.online.tracker import DYNAMIC_TRACKING, Status
from fingerdrive.planning import detour
from fingerdrive.planning.bezier import sample
from fingerdrive.planning.mapping import Workspace
from fingerdrive.planning.plan import DETOUR, PlanParams, plan_route
from fingerdrive.sim.fleet import Simulator
from fingerdrive.world.obstacles import Circle, OccupancyGrid, Polygon, World
from fingerdrive.world.robot import preset

ROBOT = preset("pioneer-2dxe")
RADIUS = 0.5 * ROBOT.body_length_m
NEED = RADIUS + PlanParams().obstacle_clearance_m


def _plan(world, route, heading=0.0):
    route = np.array(route, dtype=float)
    return plan_route(
        route, ROBOT, tolerance_m=0.05, start_pose=(*route[0], heading), world=world, extract=False
    )


def _least_clearance(world, plan):
    return float(clearance_at(world, sample(plan.segments_m, 200)).min())


def _farthest_off_the_plan(sim, route, seconds):
    """Drive robot 0 of ``sim`` along ``route`` for at most ``seconds``: its last status and the
    farthest it came off the path planned, m."""
    plan = sim.drive(sim.ids[0], np.array(route, dtype=float), tolerance_m=0.05)
    path = sample(plan.segments_m, 200)
    worst = 0.0
    for _ in range(round(seconds / sim.dt_s)):
        result = sim.step()
        worst = max(worst, float(np.hypot(*(path - [sim.plant.x_m[0], sim.plant.y_m[0]]).T).min()))
        if result.status[0] >= Status.BLOCKED:
            break
    return int(result.status[0]), worst


def test_a_path_through_a_circle_goes_round_it_close_and_smoothly():
    world = World(Workspace(), circles=[Circle((6.0, 5.0), 0.4)])
    plan = _plan(world, [[2.0, 5.0], [10.0, 5.0]])
    assert plan.detours == 1 and plan.crossings_m == ()
    assert _least_clearance(world, plan) >= NEED - 0.01
    # It starts and ends where drawn, and the new waypoints are marked as the way round's.
    assert plan.waypoints_m[0].tolist() == [2.0, 5.0] and plan.waypoints_m[-1].tolist() == [10.0, 5.0]
    assert (plan.waypoint_sample_indices[1:-1] == DETOUR).all()
    # No farther off the drawn line than the circle and the robot need, and a comfortable margin more.
    xy = sample(plan.segments_m, 100)
    assert np.abs(xy[:, 1] - 5.0).max() <= 0.4 + RADIUS + PlanParams().detour_comfort_m + 0.05
    # Smooth: the heading along the path turns by no more than the swerve needs (two bends out and in).
    tangent = np.diff(xy, axis=0)
    turning = np.abs(np.diff(np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0])))).sum()
    assert turning < 3.5


def test_the_way_round_takes_the_side_with_room():
    # Between the circle and the top wall there is 0.6 m: too little for the robot and its clearance.
    world = World(Workspace(), circles=[Circle((6.0, 9.0), 0.4)])
    plan = _plan(world, [[2.0, 9.2], [10.0, 9.2]])
    assert plan.detours == 1 and _least_clearance(world, plan) >= NEED - 0.01
    assert sample(plan.segments_m, 100)[:, 1].min() < 9.0 - 0.4 - RADIUS


def test_a_polygon_and_a_map_block_are_gone_round_too():
    square = Polygon(((5.0, 4.0), (7.0, 4.0), (7.0, 6.0), (5.0, 6.0)))
    world = World(Workspace(), polygons=[square])
    plan = _plan(world, [[2.0, 5.0], [10.0, 5.0]])
    assert plan.detours >= 1 and _least_clearance(world, plan) >= NEED - 0.01
    occupied = np.zeros((100, 150), dtype=bool)  # 0.1 m cells over 15 x 10 m, row 0 at the top
    occupied[45:56, 55:66] = True  # a 1.1 m shelf round (6, 5)
    grid = OccupancyGrid(occupied, 0.1, (0.0, 0.0))
    world = World(grid.workspace, grid=grid)
    plan = _plan(world, [[2.0, 5.0], [10.0, 5.0]])
    assert plan.detours >= 1 and plan.crossings_m == ()
    assert _least_clearance(world, plan) >= NEED - 0.1  # the map's distances have one cell's resolution


def test_what_cannot_be_gone_round_is_reported_and_the_goal_stays():
    # The goal inside a circle: the robot cannot get there, and the page marks the stretch.
    world = World(Workspace(), circles=[Circle((8.0, 5.0), 0.5)])
    plan = _plan(world, [[2.0, 5.0], [8.0, 5.0]])
    assert plan.waypoints_m[-1].tolist() == [8.0, 5.0]
    assert len(plan.crossings_m) == 1
    assert np.hypot(*(plan.crossings_m[0][-1] - [8.0, 5.0])) < 0.05
    # A wall of circles across the whole workspace: no way round; the crossing is reported.
    wall = World(Workspace(), circles=[Circle((6.0, y), 0.45) for y in np.arange(0.25, 10.0, 0.5)])
    plan = _plan(wall, [[2.0, 5.0], [10.0, 5.0]])
    assert plan.detours == 0 and len(plan.crossings_m) == 1


def test_without_a_world_or_its_obstacles_nothing_changes():
    route = [[2.0, 5.0], [6.0, 5.0], [10.0, 7.0]]
    bare = plan_route(np.array(route), ROBOT, tolerance_m=0.05, start_pose=(2.0, 5.0, 0.0), extract=False)
    empty = _plan(World(Workspace()), route)
    np.testing.assert_array_equal(bare.segments_m, empty.segments_m)
    assert empty.detours == 0 and empty.crossings_m == ()


@settings(max_examples=25, deadline=None)
@given(st.floats(4.0, 8.0), st.floats(3.0, 7.0), st.floats(0.15, 0.8))
def test_a_planned_path_keeps_clear_of_a_circle_or_says_where_it_does_not(cx, cy, r):
    world = World(Workspace(), circles=[Circle((cx, cy), r)])
    plan = _plan(world, [[1.0, 5.0], [11.0, 5.0]])
    least = _least_clearance(world, plan)
    assert least >= NEED - 0.02 or plan.crossings_m or least >= RADIUS


def test_the_free_space_is_kept_with_the_world_until_an_obstacle_changes():
    world = World(Workspace(), circles=[Circle((6.0, 5.0), 0.4)])
    space = detour.free_space(world, 0.1)
    assert detour.free_space(world, 0.1) is space
    r, c = space.cell(np.array([6.0, 5.0]))
    assert space.clearance_m[r, c] == pytest.approx(-0.4, abs=0.08)
    world.add_circle(Circle((2.0, 2.0), 0.3))
    assert detour.free_space(world, 0.1) is not space


def test_a_robot_drives_round_a_circle_on_its_route_without_a_loop():
    """Issue 24, item 3: a circle on the route made the robot loop in front of it, stop BLOCKED or skip
    the waypoint behind it. Planned round it, it drives round at once and gets there."""
    sim = Simulator(World(Workspace(), circles=[Circle((6.0, 5.0), 0.4)]), tracker_params=DYNAMIC_TRACKING)
    sim.add_robot("r", ROBOT, (2.0, 5.0, 0.0))
    plan = sim.drive("r", np.array([[2.0, 5.0], [6.0, 5.0], [10.0, 5.0]]), tolerance_m=0.05)
    assert plan.detours == 1
    headings, least = [], math.inf
    for _ in range(round(20.0 / sim.dt_s)):
        result = sim.step()
        least = min(least, float(result.contacts[0, 0]))
        headings.append(float(sim.plant.heading_rad[0]))
        if result.status[0] >= Status.BLOCKED:
            break
    assert result.status[0] == Status.GOAL_REACHED
    assert least > 0.05
    turned = float(np.abs(np.diff(np.unwrap(headings))).sum())
    tangent = np.diff(sample(plan.segments_m, 100), axis=0)
    planned = float(np.abs(np.diff(np.unwrap(np.arctan2(tangent[:, 1], tangent[:, 0])))).sum())
    assert turned - planned < 2.0  # out and back in, a little wider than planned: no loop


def test_circles_close_together_on_an_arc_are_gone_round_as_one():
    """Two circles 2 m apart on a drawn arc: a way round one would end inside the other, and neither
    was gone round (a spiral's two circles, corpus seed circles-0025). Now the two are gone round as
    one, keeping near the arc: round the circles' inner side, not straight across from lead to lead."""
    a = np.radians(np.arange(-90.0, 91.0, 5.0))
    arc = np.column_stack([7.0 + 3.0 * np.cos(a), 5.0 + 3.0 * np.sin(a)])
    circles = [
        Circle((7.0 + 3.0 * math.cos(t), 5.0 + 3.0 * math.sin(t)), 0.3) for t in np.radians([-20.0, 20.0])
    ]
    world = World(Workspace(), circles=circles)
    plan = _plan(world, arc, heading=0.0)
    assert plan.detours >= 1
    assert not plan.crossings_m
    assert _least_clearance(world, plan) >= NEED - 0.01
    path = sample(plan.segments_m, 200)
    off = np.hypot(*(path[:, None, :] - arc[None, :, :]).transpose(2, 0, 1)).min(axis=1)
    assert off.max() < 1.3  # the line from lead to lead is 1.37 m off the arc at its middle


def test_a_robot_on_a_way_round_keeps_to_it():
    """Issue 24, item 7: the avoid schema's 1.2 m sphere pushed a robot 0.43 m off a way round that
    already keeps clear of the circle. An obstacle the path clears now pushes only a robot nearer to it
    than the path: the robot keeps within 0.15 m of the way round; with the paper's schema alone
    (``planned_clearance=False``) it does not."""
    off = {}
    for planned in (True, False):
        sim = Simulator(
            World(Workspace(), circles=[Circle((6.0, 5.0), 0.4)]),
            tracker_params=DYNAMIC_TRACKING,
            schemas=SchemaParams(planned_clearance=planned),
        )
        sim.add_robot("r", ROBOT, (2.0, 5.0, 0.0))
        status, off[planned] = _farthest_off_the_plan(sim, [[2.0, 5.0], [6.0, 5.0], [10.0, 5.0]], 20.0)
        assert status == Status.GOAL_REACHED
    assert off[True] < 0.15
    assert off[False] > 0.3


def test_a_curve_that_bulges_into_a_circle_beside_a_hairpin_keeps_its_clearance():
    """Issue 24, item 7: the long segment after a hairpin sagged 0.2 m into a circle that its chord
    cleared (corpus seed circles-0200). Three rounds of ways round still left it inside the engine's
    safety margin, where the avoid schema's whole sphere swung the robot 0.6 m off the path. Its
    handles are now shortened until it keeps the clearance, and the robot keeps to it."""
    circle = Circle((4.77, 1.34), 0.376)
    world = World(Workspace(), circles=[circle])
    route = np.array([[1.0, 4.0], [3.1, 1.6], [6.4, 2.7], [7.3, 5.1]])
    plan = _plan(world, route, heading=-1.2)
    assert _least_clearance(world, plan) >= NEED - 1e-3 and not plan.crossings_m
    sim = Simulator(world, tracker_params=DYNAMIC_TRACKING)
    sim.add_robot("r", ROBOT, (1.0, 4.0, -1.2))
    status, worst = _farthest_off_the_plan(sim, route, 25.0)
    assert status == Status.GOAL_REACHED
    assert worst < 0.2


def test_straightening_shortens_handles_only_as_much_as_the_clearance_needs():
    # One segment that sags 0.9 m below its chord, into a circle the chord clears by 0.7 m.
    seg = np.array([[[0.0, 0.0], [1.3, -1.2], [2.7, -1.2], [4.0, 0.0]]])
    world = World(
        Workspace(x_m=-2.0, y_m=-4.0, width_m=8.0, height_m=8.0), circles=[Circle((2.0, -1.0), 0.3)]
    )

    def clearance(p):
        return clearance_at(world, p)

    assert clearance(sample(seg, 200)).min() < 0.0
    out = detour.straighten(seg, clearance, (0.5, NEED), 0.02)
    np.testing.assert_array_equal(out[:, [0, 3]], seg[:, [0, 3]])  # the waypoints stay
    for end, handle in ((0, 1), (3, 2)):  # the handles keep their directions, only shorter
        a, b = out[0, handle] - out[0, end], seg[0, handle] - seg[0, end]
        assert abs(float(a[0] * b[1] - a[1] * b[0])) < 1e-12 and 0.1 <= float(a @ b) / float(b @ b) < 1.0
    least = clearance(sample(out, 400)).min()
    assert 0.5 - 1e-3 <= least < 0.5 + 0.02  # the first clearance asked for, and little more
    # Where even straight it cannot keep the first clearance, it keeps the next.
    near = World(Workspace(x_m=-2.0, y_m=-4.0, width_m=8.0, height_m=8.0), circles=[Circle((2.0, -0.8), 0.3)])
    out = detour.straighten(seg, lambda p: clearance_at(near, p), (0.5, NEED), 0.02)
    assert NEED - 1e-3 <= clearance_at(near, sample(out, 400)).min() < 0.5
