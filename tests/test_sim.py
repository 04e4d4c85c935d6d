import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from fingerdrive.errors import ParameterError
from fingerdrive.io.scenario import builtin_names, load_scenario
from fingerdrive.io.trace import Trace
from fingerdrive.judge import reference_spikes
from fingerdrive.online.layout import RETURNING_BACKWARDS
from fingerdrive.online.schema_params import SchemaParams
from fingerdrive.online.shield_params import ShieldParams
from fingerdrive.online.tracker import DYNAMIC_TRACKING, I_COLUMNS, Status, TrackerParams
from fingerdrive.planning import bezier
from fingerdrive.planning.mapping import Workspace
from fingerdrive.planning.plan import Plan, PlanParams, plan_route
from fingerdrive.planning.profile import circumradius
from fingerdrive.sim.fleet import Simulator
from fingerdrive.sim.realtime import run_realtime
from fingerdrive.world.obstacles import Circle, MovingObstacle, World
from fingerdrive.world.robot import preset


def run(scenario):
    sim = scenario.build()
    trace = Trace(sim)
    scenario.run(sim, on_step=trace)
    return sim, trace, trace.summary(sim)


def driven():
    """The shipped scenarios in which every robot has a route (serve_default waits for an operator)."""
    return [
        n
        for n in builtin_names()
        if all(r.stroke is not None or r.waypoints_m is not None for r in load_scenario(n).robots)
    ]


@pytest.fixture(scope="module")
def shipped():
    return {name: run(load_scenario(name)) for name in driven()}


def test_no_collision_and_no_limit_broken_in_any_shipped_scenario(shipped):
    assert len(shipped) >= 7
    for name, (_, _, summary) in shipped.items():
        assert summary["collisions"] == 0, name
        assert summary["left_workspace"] == 0, name
        for rid, r in summary["robots"].items():
            vmax = r["max_wheel_speed_limit_m_s"]
            assert r["max_wheel_reference_m_s"] <= vmax + 1e-12, (name, rid)
            # The PD overshoots its reference a little after torque-limited transients (spec §9.3).
            assert r["max_wheel_speed_m_s"] <= 1.02 * vmax, (name, rid)
            assert r["max_torque_n_m"] <= 3.0 + 1e-12, (name, rid)
            # Eq. (7) passes through the robot exactly but for the last ~2 % of a route, where the pinned
            # goal (TrackerParams.pin_goal) floors B_2 (tests/test_tracker.py): 2.9 mm at most there, in
            # goal_in_obstacle, where the robot slides round the circle its goal lies in (1 mm before
            # TrackerParams.catch_up, which brings t that far while the robot is still beside the goal).
            assert r["max_residual_m"] <= 5e-3, (name, rid)
            assert r["min_static_clearance_m"] > 0 and r["min_moving_clearance_m"] > 0, (name, rid)
            assert r["min_robot_clearance_m"] > 0, (name, rid)


def test_every_robot_of_the_shipped_scenarios_reaches_its_goal_or_reports_it_blocked(shipped):
    for name, (_, _, summary) in shipped.items():
        for rid, r in summary["robots"].items():
            expected = "blocked" if name == "goal_in_obstacle" else "goal_reached"
            assert r["status"] == expected, (name, rid)
    sim, _, summary = shipped["goal_in_obstacle"]
    kinds = [e.kind for e in sim.events]
    assert "goal_in_obstacle" in kinds and "blocked" in kinds
    assert sim.plant.speed_m_s[0] == pytest.approx(0.0, abs=1e-3)  # stopped, not just slow


def test_several_robots_crossing_keep_apart(shipped):
    _, _, summary = shipped["crossing_robots"]
    assert len(summary["robots"]) == 4
    assert min(r["min_robot_clearance_m"] for r in summary["robots"].values()) > 0.05


def without_obstacles(name):
    sc = load_scenario(name)
    return dataclasses.replace(sc, world=World(sc.world.workspace))


@pytest.mark.parametrize(("name", "tolerance_m"), [("fig9_kinematic", 0.05), ("fig10_dynamic", 0.15)])
def test_without_obstacles_every_waypoint_is_passed(name, tolerance_m):
    sim, _, summary = run(without_obstacles(name))
    r = summary["robots"]["pioneer"]
    assert r["status"] == "goal_reached"
    assert max(r["waypoint_miss_m"]) <= tolerance_m, r["waypoint_miss_m"]


def test_the_centrifugal_bound_holds_in_both_modes():
    # Faithful: the three-point radius of the robot's own successive positions (eqs. 9-10).
    sc = without_obstacles("fig9_kinematic")
    sim, trace, _ = run(sc)
    pose = np.array(trace.pose)[:, 0, :2]
    r3 = circumradius(pose[:-2], pose[1:-1], pose[2:])
    vf = np.hypot(*np.diff(pose, axis=0).T)[1:] / sim.dt_s
    assert (vf**2 / r3 <= 3.0 * 1.01).all()
    # Closed form: v |omega| <= a_max within 5 %.
    sc = dataclasses.replace(sc, tracker=TrackerParams(centrifugal="closed_form"))
    _, trace, summary = run(sc)
    assert summary["robots"]["pioneer"]["max_lateral_accel_m_s2"] <= 3.0 * 1.05


def test_the_same_seed_gives_a_bit_identical_trace():
    sc = dataclasses.replace(
        load_scenario("fig11_moving_obstacle"), position_noise_m=0.01, seed=7, duration_s=3.0
    )
    a = run(sc)[1].to_json(sc.build())["rows"]
    b = run(sc)[1].to_json(sc.build())["rows"]
    c = run(dataclasses.replace(sc, seed=8))[1].to_json(sc.build())["rows"]
    assert a == b
    assert a["pose"] != c["pose"]


def test_a_robot_overlapping_an_obstacle_or_another_robot_is_refused():
    world = World(Workspace(x_m=0, y_m=0, width_m=10, height_m=10), circles=[Circle((5.0, 5.0), 1.0)])
    sim = Simulator(world)
    with pytest.raises(ParameterError, match="overlaps an obstacle"):
        sim.add_robot("a", preset("pioneer-2dxe"), (5.9, 5.0, 0.0))
    with pytest.raises(ParameterError, match="overlaps an obstacle or the workspace edge"):
        sim.add_robot("a", preset("pioneer-2dxe"), (0.1, 5.0, 0.0))
    sim.add_robot("a", preset("pioneer-2dxe"), (2.0, 2.0, 0.0))
    with pytest.raises(ParameterError, match="overlaps robot 'a'"):
        sim.add_robot("b", preset("pioneer-2dxe"), (2.3, 2.0, 0.0))
    with pytest.raises(ParameterError, match="already in use"):
        sim.add_robot("a", preset("pioneer-2dxe"), (8.0, 8.0, 0.0))


def test_the_loop_carries_on_with_hundreds_of_obstacles_and_a_fast_moving_one():
    rng = np.random.default_rng(1)
    circles = [Circle(tuple(c), 0.05) for c in rng.uniform([1, 6], [19, 9.5], (300, 2))]
    world = World(
        Workspace(x_m=0, y_m=0, width_m=20, height_m=10),
        circles=circles,
        moving=[MovingObstacle(0.3, start_m=(12.0, 0.5), velocity_m_s=(0.0, 4.0))],
    )
    sim = Simulator(world)
    sim.add_robot("r", preset("pioneer-2dxe"), (1.0, 3.0, 0.0))
    sim.drive("r", [[1, 3], [10, 3], [19, 3]], tolerance_m=0.01)
    for _ in range(1000):
        r = sim.step()
        assert np.isfinite(r.v_right_ref_m_s).all() and np.isfinite(sim.plant.x_m).all()
    # A moving obstacle four times faster than the robot is a documented risk: it is counted, not raised.
    assert {e.kind for e in sim.events} <= {"route", "collision", "goal_reached", "blocked"}


def test_removing_a_robot_keeps_the_others_running():
    sim = Simulator(World(Workspace(x_m=0, y_m=0, width_m=10, height_m=10)))
    for i, y in enumerate((2.0, 5.0, 8.0)):
        sim.add_robot(f"r{i}", preset("pioneer-2dxe"), (1.0, y, 0.0))
        sim.drive(f"r{i}", [[1, y], [9, y]], tolerance_m=0.01)
    for _ in range(50):
        sim.step()
    sim.remove_robot("r1")
    assert sim.ids == ["r0", "r2"] and sim.tracker.n == 2
    for _ in range(50):
        r = sim.step()
    assert (r.status == Status.FOLLOWING).all()


def test_realtime_runner_paces_ticks_and_counts_deadline_misses():
    sim = Simulator(World(Workspace(x_m=0, y_m=0, width_m=10, height_m=10)))
    now = [0.0]
    slept = []

    def clock():
        return now[0]

    def sleep(s):
        slept.append(s)
        now[0] += s

    def slow_every_tenth(s, _):
        now[0] += 0.012 if s.tick_count % 10 == 0 else 0.001

    stats = run_realtime(sim, 0.5, on_step=slow_every_tenth, clock=clock, sleep=sleep)
    assert stats.ticks == 100
    assert stats.deadline_misses >= 10
    assert sum(slept) > 0 and 0 < stats.cpu_share < 1
    assert now[0] == pytest.approx(0.5, abs=0.02)


def crowded():
    """Everything close at once: a map, a circle and a polygon on the routes, a crossing walker, robots
    heading at each other, in both modes and both dodge modes."""
    from fingerdrive.io.scenario import resolve

    doc = {
        "map": str(resolve("warehouse_map").parent.parent / "maps" / "warehouse.yaml"),
        "duration_s": 3.0,
        "obstacles": {
            "circles": [{"center_m": [2.6, 1.2], "radius_m": 0.3}],
            "polygons": [{"vertices_m": [[4.6, 6.2], [5.2, 6.2], [5.2, 6.9], [4.6, 6.9]]}],
            "moving": [{"radius_m": 0.3, "start_m": [4.5, 0.4], "velocity_m_s": [0.0, 0.7]}],
        },
        "robots": [
            {
                "id": "a",
                "start_pose": [1.0, 1.2, 0.0],
                "route": {"waypoints_m": [[1.0, 1.2], [5.0, 1.3], [5.5, 6.5]]},
            },
            {"id": "b", "start_pose": [5.0, 1.0, 3.1], "route": {"waypoints_m": [[5.0, 1.0], [1.5, 1.0]]}},
            {"id": "c", "start_pose": [4.0, 6.5, 0.0], "route": {"waypoints_m": [[4.0, 6.5], [7.0, 6.6]]}},
        ],
    }
    return doc


@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"mode": "kinematic"},
        {"schemas": {"dodge_mode": "repel_zone"}, "tracker": {"centrifugal": "closed_form"}},
    ],
)
def test_everything_close_at_once_exercises_the_schemas(changes):
    from fingerdrive.io.scenario import parse_scenario

    sim = parse_scenario({**crowded(), **changes}).build()
    avoiding = 0
    for _ in range(500):
        r = sim.step()
        avoiding += int((r.status == Status.AVOIDING).sum())
        assert np.isfinite(sim.plant.x_m).all() and np.isfinite(r.torque_left_n_m).all()
    assert avoiding > 300  # the schemas were exercised


def _external_pair() -> Simulator:
    sim = Simulator(World(Workspace()), mode="external")
    sim.add_robot("a", preset("pioneer-2dxe"), (2.0, 5.0, 0.0))
    sim.add_robot("b", preset("pioneer-2dxe"), (2.0, 2.0, 0.0))
    for rid, y in (("a", 5.0), ("b", 2.0)):
        sim.drive(rid, np.array([[2.0, y], [9.0, y]]), tolerance_m=0.01)
    return sim


def test_the_contacts_of_a_tick_are_judged_where_the_discs_are_at_its_end():
    """Issue 24, item 9: a step's gaps to the moving discs were taken at the discs' positions before
    the tick, 4 mm off at 0.8 m/s. They are where the discs are when the tick ends."""
    disc = MovingObstacle(0.3, start_m=(9.0, 5.0), velocity_m_s=(-0.8, 0.0))
    sim = Simulator(World(Workspace(), moving=[disc]), tracker_params=DYNAMIC_TRACKING)
    sim.add_robot("r", preset("pioneer-2dxe"), (2.0, 5.0, 0.0))
    sim.drive("r", np.array([[2.0, 5.0], [6.0, 5.0]]), tolerance_m=0.01)
    for _ in range(200):
        result = sim.step()
        (disc_xy,), _, (disc_r,) = sim.world.moving_state(sim.time_s)
        gap = math.dist(disc_xy, (sim.plant.x_m[0], sim.plant.y_m[0])) - disc_r - sim.robots.radius_m[0]
        assert result.contacts[0, 3] == pytest.approx(gap, abs=1e-9)
        assert result.contacts[0, 3] != pytest.approx(gap + 0.8 * sim.dt_s, abs=1e-4)


def test_a_step_result_keeps_its_values_when_the_next_tick_runs():
    """The engine writes into buffers kept from tick to tick; a StepResult holds copies of them."""
    sim = _external_pair()
    first = sim.step()
    kept = [a.copy() for a in (first.v_right_ref_m_s, first.v_left_ref_m_s, first.residual_m, first.contacts)]
    sim.measured("a", (3.0, 5.5, 0.4), 0.5, 0.2)
    second = sim.step()
    assert not np.array_equal(second.v_right_ref_m_s, kept[0]), "the second tick differs"
    for now, then in zip(
        (first.v_right_ref_m_s, first.v_left_ref_m_s, first.residual_m, first.contacts), kept, strict=True
    ):
        np.testing.assert_array_equal(now, then)


def test_a_waypoint_the_robot_cannot_get_to_is_skipped_and_it_goes_on_to_its_goal():
    """Issue 24, item 2 (corpus run circles-0146, an "M"): wedged between a circle and the wall short of
    its first waypoint, the robot stopped BLOCKED for good at 15 s, 8.9 m from a free goal. It gives up a
    waypoint it has made no progress towards for ``blocked_after_s`` and goes on: at its goal at 33 s."""
    circles = [Circle((0.8299, 5.3133), 0.329), Circle((3.6088, 4.8876), 0.468)]
    sim = Simulator(World(Workspace(), circles=circles), tracker_params=DYNAMIC_TRACKING)
    sim.add_robot("r", preset("pioneer-2dxe"), (2.426, 0.681, 1.653))
    route = np.array([[2.426, 0.681], [0.918, 7.379], [5.031, 4.312], [6.155, 9.216], [9.074, 3.083]])
    sim.drive("r", route, tolerance_m=0.01)
    statuses = []
    for _ in range(int(45.0 / sim.dt_s)):
        result = sim.step()
        statuses.append(int(result.status[0]))
        if result.status[0] == Status.GOAL_REACHED:
            break
    assert Status.BLOCKED not in statuses
    assert result.status[0] == Status.GOAL_REACHED
    assert (result.contacts[:, [0, 2]] >= 0).all()


def test_a_robot_blocked_by_another_at_its_goal_resumes_when_that_one_leaves():
    """Issue 24, item 2: a robot BLOCKED by another never resumed after the other had left. Robot b
    stands on a's goal; a is BLOCKED short of it, then b drives off, and a goes on to its goal."""
    sim = Simulator(World(Workspace()), tracker_params=DYNAMIC_TRACKING)
    sim.add_robot("a", preset("pioneer-2dxe"), (2.0, 5.0, 0.0))
    sim.add_robot("b", preset("pioneer-2dxe"), (8.0, 5.0, 0.0))
    sim.drive("a", np.array([[2.0, 5.0], [8.0, 5.0]]), tolerance_m=0.01)
    statuses = []
    for _ in range(int(20.0 / sim.dt_s)):
        statuses.append(sim.step().status[0])
        if statuses[-1] == Status.BLOCKED:
            break
    assert statuses[-1] == Status.BLOCKED, "a cannot reach a goal another robot stands on"
    sim.drive("b", np.array([[8.0, 5.0], [8.0, 1.5]]), tolerance_m=0.01)
    for _ in range(int(20.0 / sim.dt_s)):
        result = sim.step()
        if result.status[0] == Status.GOAL_REACHED:
            break
    assert result.status[0] == Status.GOAL_REACHED
    assert np.hypot(*(np.array(sim.pose("a")[:2]) - (8.0, 5.0))) <= DYNAMIC_TRACKING.goal_tolerance_m


def test_external_robots_are_commanded_from_their_measured_state_not_integrated():
    sim = _external_pair()
    for _ in range(20):
        result = sim.step()
    assert sim.pose("a") == (2.0, 5.0, 0.0)  # nothing integrates an external robot
    assert (result.v_right_ref_m_s > 0).all() and (result.torque_right_n_m == 0).all()
    sim.measured("a", (3.0, 5.2, 0.1), 0.5, 0.0)
    assert sim.pose("a") == (3.0, 5.2, 0.1)
    with pytest.raises(ParameterError, match="external"):
        Simulator(World(Workspace())).measured("a", (0.0, 0.0, 0.0), 0.0, 0.0)


def test_sensed_obstacles_bend_only_the_robot_that_sensed_them():
    plain, sensing = _external_pair(), _external_pair()
    sensing.sensed("a", np.array([[2.9, 5.05]]), np.array([0.3]))
    for _ in range(5):
        p, s = plain.step(), sensing.step()
    assert not np.isclose(
        p.v_right_ref_m_s[0] - p.v_left_ref_m_s[0], s.v_right_ref_m_s[0] - s.v_left_ref_m_s[0]
    )
    assert p.v_right_ref_m_s[1] == s.v_right_ref_m_s[1] and p.v_left_ref_m_s[1] == s.v_left_ref_m_s[1]
    with pytest.raises(ParameterError, match="radii"):
        sensing.sensed("a", np.array([[1.0, 1.0]]), np.array([-1.0]))


def test_inputs_are_reported_with_the_tick_they_apply_before():
    sim = Simulator(World(Workspace()))
    sim.add_robot("a", preset("pioneer-2dxe"), (2.0, 5.0, 0.0))
    seen = []
    sim.input_listeners.append(seen.append)
    sim.drive("a", np.array([[2.0, 5.0], [6.0, 5.0]]))
    for _ in range(3):
        sim.step()
    sim.add_circle(Circle((9.0, 9.0), 0.3))
    sim.set_speed_limit("a", 0.5)
    sim.stop("a")
    sim.remove_circle(0)
    sim.stop_all()
    assert [(n.tick, n.kind, n.robot) for n in seen] == [
        (0, "follow", "a"),
        (3, "add_circle", None),
        (3, "speed_limit", "a"),
        (3, "stop", "a"),
        (3, "remove_circle", None),
        (3, "stop_all", None),
    ]
    assert seen[0].data["plan"] is sim.plans["a"] and seen[2].data == {"limit_m_s": 0.5}


STRESS = """
import threading
import numpy as np
from fingerdrive.planning.mapping import Workspace
from fingerdrive.world.robot import preset
from fingerdrive.sim.fleet import Simulator
from fingerdrive.world.obstacles import World

# Few robots: the neighbour grid is then small enough for the object allocator's pools.
sim = Simulator(World(Workspace(width_m=60.0, height_m=60.0)))
for i in range(3):
    x, y = 2.0 + 5.5 * i, 2.0
    sim.add_robot(f"r{i}", preset("pioneer-2dxe"), (x, y, 0.0))
    sim.drive(f"r{i}", np.array([[x, y], [x + 3.0, y + 1.0]]), tolerance_m=0.01)
done = threading.Event()

def churn():
    while not done.is_set():
        junk = [{"k": str(i), "v": [i] * 8} for i in range(2000)]
        del junk

t = threading.Thread(target=churn)
t.start()
for _ in range(30000):
    sim.step()
done.set()
t.join()
print("ok")
"""


@pytest.mark.slow
def test_the_compiled_tick_runs_beside_busy_threads_without_corrupting_the_heap():
    # The tick releases the GIL; it once allocated its neighbour grid with PyMem_Malloc there, and
    # `fingerdrive serve` under load (bench/bench_load.py) crashed with a segmentation fault.
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", STRESS], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "ok", (r.returncode, r.stderr[-2000:])


def test_sensed_discs_follow_robots_being_added_and_removed():
    sim = _external_pair()
    sim.sensed("a", np.array([[4.0, 5.0]]), np.array([0.3]))
    sim.step()
    sim.add_robot("c", preset("pioneer-2dxe"), (2.0, 8.0, 0.0))  # the compiled tick checks the table's size
    sim.step()
    sim.sensed("c", np.array([[3.0, 8.0], [3.5, 8.5]]), np.array([0.2, 0.2]))
    table, start = sim._sensed_table()
    assert start.tolist() == [0, 1, 1, 3] and table.shape == (3, 3)
    sim.remove_robot("a")
    sim.step()
    table, start = sim._sensed_table()
    assert start.tolist() == [0, 0, 2] and table.shape == (2, 3)


# bench/bench_obstacles.py encounters that ended in a collision before robots yielded to crossing
# obstacles and stopped braking for discs coming at them (crossing seed 1; head-on seeds 15 of 60).
# The crossing disc starts at x = 9.5 m (it was 10.17): the robot's command now speeds up no faster
# than the robot may, and it came by later.
ENCOUNTERS = {
    "crossing": MovingObstacle(0.3, start_m=(9.5, 9.0), velocity_m_s=(0.0, -0.7448693956390671)),
    "head-on": MovingObstacle(
        0.3, start_m=(13.5, 5.052929183192863), velocity_m_s=(-0.7774581207035638, 0.0)
    ),
}


def _encounter(kind: str, schemas: SchemaParams | None = None, ticks: int = 6000, tracker=DYNAMIC_TRACKING):
    sim = Simulator(
        World(Workspace(), moving=[ENCOUNTERS[kind]]),
        tracker_params=tracker,
        schemas=schemas or SchemaParams(),
    )
    robot = preset("pioneer-2dxe")
    sim.add_robot("r", robot, (2.0, 5.0, 0.0))
    route = np.array([[2.0, 5.0], [7.5, 5.0], [13.0, 5.0]])
    sim.follow("r", plan_route(route, robot, tolerance_m=0.01, start_pose=(2.0, 5.0, 0.0), extract=False))
    closest = np.inf
    poses = []
    for _ in range(ticks):
        closest = min(closest, float(sim.step().contacts[0, 3]))
        poses.append((sim.plant.x_m[0], sim.plant.y_m[0]))
        if sim.tracker.status[0] >= Status.BLOCKED:
            break
    return Status(int(sim.tracker.status[0])), closest, np.array(poses)


@pytest.mark.parametrize("kind", ENCOUNTERS)
def test_moving_obstacles_that_once_hit_the_robot_are_let_past_or_dodged(kind):
    status, closest, _ = _encounter(kind)
    assert status == Status.GOAL_REACHED
    assert closest >= 0.09  # the dodge margin (0.1 m), to within the PD's lag


PAPER_SCHEMAS = SchemaParams(yield_to_crossing=False, dodge_taper_m=0.0, disc_avoidance="dodge")
DODGING = SchemaParams(disc_avoidance="dodge")
NO_SHIELD = dataclasses.replace(DYNAMIC_TRACKING, shield=ShieldParams(enabled=False))


def test_without_the_yield_the_crossing_encounter_is_a_collision():
    """The encounter is a real test: with the paper's schemas alone, the disc's repulsion turns the robot
    into the disc's own lane and it is run into."""
    _, closest, _ = _encounter("crossing", schemas=PAPER_SCHEMAS, tracker=NO_SHIELD)
    assert closest < 0.0


def test_the_shield_alone_keeps_the_crossing_disc_off_the_papers_schemas():
    status, closest, _ = _encounter("crossing", schemas=PAPER_SCHEMAS)
    assert status == Status.GOAL_REACHED
    assert closest >= 0.09


@pytest.mark.parametrize(
    ("speed_m_s", "disc_x_m", "response"),
    # Backing (no pair keeps off the circle), standing, driving on; a disc so near that nothing keeps
    # it out of the zone, standing and driving on; the disc farther off, where only a turn and then a
    # drive out keep it out (shield._escape); with the wheels driven at the torque bound and ramping at
    # 2 m/s^2 each. In every case two-phase manoeuvres are taken: escapes, or where none is found, the
    # one that keeps the disc farthest off.
    [
        (-0.8, 6.2, "torque"),
        (0.0, 6.2, "torque"),
        (0.6, 6.2, "torque"),
        (0.0, 5.65, "torque"),
        (0.3, 5.7, "torque"),
        (0.0, 6.2, "ramp"),
        (0.0, 6.4, "ramp"),
    ],
)
def test_the_compiled_shield_chooses_as_the_reference_between_a_disc_and_a_circle(
    speed_m_s, disc_x_m, response
):
    """A robot at (5, 5) driving at a disc head-on with a circle 0.28 m behind it: the shield picks a
    pair and searches escapes, for an external robot whose state is set (30 ticks)."""
    picked = {}
    for engine in ("online",):
        world = World(
            Workspace(),
            circles=[Circle((4.32, 5.0), 0.4)],
            moving=[MovingObstacle(0.3, start_m=(disc_x_m, 5.0), velocity_m_s=(-0.8, 0.0))],
        )
        tracking = dataclasses.replace(DYNAMIC_TRACKING, shield=ShieldParams(wheel_response=response))
        sim = Simulator(world, mode="external", tracker_params=tracking, engine=engine)
        sim.add_robot("r", preset("pioneer-2dxe"), (5.0, 5.0, 0.0))
        sim.drive("r", np.array([[5.0, 5.0], [9.0, 5.0]]), tolerance_m=0.01)
        sim.measured("r", (5.0, 5.0, 0.0), speed_m_s, 0.0)
        rows = []
        for _ in range(30):
            result = sim.step()
            plan = sim.tracker.shield_plan[0]
            rows.append(
                [result.v_right_ref_m_s[0], result.v_left_ref_m_s[0], sim.tracker.shielding[0], *plan]
            )
        picked[engine] = np.array(rows)
    assert (picked["online"][:, 2] == 1).all(), "the shield acts"
    assert (picked["online"][:, 5] > 0).any(), "two phases taken"


@pytest.mark.parametrize("shield", [ShieldParams(), ShieldParams(escape_blocks=5, escape_fleet_blocks=12)])
def test_robots_pinned_at_once_share_the_fleets_escape_blocks(shield):
    """Six robots, each at rest before a circle with a disc so near that nothing keeps it out (as in the
    test above), all search for an escape every tick. The fleet searches at most escape_fleet_blocks a
    tick: on the first, the first robots take escape_blocks each until the fleet's are gone; from then
    on each of the six gets an even share. External robots, their state set every tick."""
    spots = [(x, y) for y in (2.5, 7.5) for x in (3.0, 7.5, 12.0)]
    searched = {}
    for engine in ("online",):
        world = World(
            Workspace(),
            circles=[Circle((x - 0.68, y), 0.4) for x, y in spots],
            moving=[MovingObstacle(0.3, start_m=(x + 0.65, y), velocity_m_s=(-0.8, 0.0)) for x, y in spots],
        )
        tracking = dataclasses.replace(DYNAMIC_TRACKING, shield=shield)
        sim = Simulator(world, mode="external", tracker_params=tracking, engine=engine)
        for k, (x, y) in enumerate(spots):
            sim.add_robot(f"r{k}", preset("pioneer-2dxe"), (x, y, 0.0))
            sim.drive(f"r{k}", np.array([[x, y], [x, y + 2.0]]), tolerance_m=0.01)
        rows = []
        for _ in range(8):
            for k, (x, y) in enumerate(spots):
                sim.measured(f"r{k}", (x, y, 0.0), 0.0, 0.0)
            result = sim.step()
            rows.append([*result.v_right_ref_m_s, *result.v_left_ref_m_s, *sim.tracker.shield_plan[:, 3]])
        searched[engine] = np.array(rows)
    blocks = np.diff(np.vstack([np.ones(6), searched["online"][:, 12:]]), axis=0)
    first = [
        min(shield.escape_blocks, max(shield.escape_fleet_blocks - k * shield.escape_blocks, 0))
        for k in range(6)
    ]
    assert blocks[0].tolist() == first
    assert (blocks[1:] == min(shield.escape_fleet_blocks // 6, shield.escape_blocks)).all()


def test_a_robot_makes_way_for_another_that_flees_a_disc():
    """Robot b, driving at a (as far as its route goes) at 0.3 m/s, too slowly to be in contact with
    it within the horizon, is caught by a disc coming down on it and flees from it; a's shield takes b
    as it would a disc from the next tick on, though no disc threatens a. External robots, their state
    set every tick. The command a's shield judges is the dodge schemas' (``disc_avoidance="dodge"``),
    which turn a towards b; by ORCA, a's command keeps clear of the fleeing b by itself."""
    picked = {}
    for engine in ("online",):
        world = World(Workspace(), moving=[MovingObstacle(0.3, start_m=(5.8, 6.0), velocity_m_s=(0.0, -0.8))])
        sim = Simulator(
            world, mode="external", tracker_params=DYNAMIC_TRACKING, engine=engine, schemas=DODGING
        )
        sim.add_robot("a", preset("pioneer-2dxe"), (5.0, 5.0, np.pi / 2))
        sim.add_robot("b", preset("pioneer-2dxe"), (5.8, 5.0, np.pi))
        sim.drive("a", np.array([[5.0, 5.0], [5.0, 9.0]]), tolerance_m=0.01)
        sim.drive("b", np.array([[5.8, 5.0], [2.0, 5.0]]), tolerance_m=0.01)
        rows = []
        for _ in range(4):
            sim.measured("a", (5.0, 5.0, np.pi / 2), 0.3, 0.0)
            sim.measured("b", (5.8, 5.0, np.pi), 0.3, 0.0)
            result = sim.step()
            rows.append([*result.v_right_ref_m_s, *result.v_left_ref_m_s, *sim.tracker.shielding])
        picked[engine] = np.array(rows)
    shielding = picked["online"][:, 4:]
    assert shielding[:, 1].all(), "b flees the disc"
    assert not shielding[0, 0] and shielding[1:, 0].all(), "a makes way once b is fleeing"


def _three_ticks_held(
    engine: str,
    circles: list[Circle],
    route: list[list[float]],
    pose: tuple[float, float, float],
    speed_m_s: float,
    disc: MovingObstacle | None = None,
    schemas: SchemaParams | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A robot on ``route`` measured at ``pose`` and ``speed_m_s`` every tick, among ``circles``, with
    ``disc`` (``None``: a still disc far off, so that the shield runs). The wheel commands, shielding
    flags and statuses of three ticks."""
    if disc is None:
        disc = MovingObstacle(0.3, start_m=(13.0, 9.0), velocity_m_s=(0.0, 0.0))
    world = World(Workspace(), circles=circles, moving=[disc])
    sim = Simulator(
        world,
        mode="external",
        tracker_params=DYNAMIC_TRACKING,
        engine=engine,
        schemas=schemas or SchemaParams(),
    )
    sim.add_robot("a", preset("pioneer-2dxe"), (*route[0], 0.0))
    sim.drive("a", np.array(route), tolerance_m=0.01)
    rows = []
    for _ in range(3):
        sim.measured("a", pose, speed_m_s, 0.0)
        result = sim.step()
        rows.append(
            [
                result.v_right_ref_m_s[0],
                result.v_left_ref_m_s[0],
                sim.tracker.shielding[0],
                sim.tracker.status[0],
            ]
        )
    out = np.array(rows)
    return out[:, :2], out[:, 2], out[:, 3]


def _backing(engine: str, speed_m_s: float, circle: bool) -> tuple[np.ndarray, np.ndarray]:
    """A robot at (4.8, 5) on a route along +x but facing +y, so that the tracker turns it right on the
    spot, measured at ``speed_m_s``, with a circle 0.18 m behind it (or none). The wheel commands and
    shielding flags of three ticks."""
    circles = [Circle((4.8, 4.3), 0.3)] if circle else []
    wheels, shielding, _ = _three_ticks_held(
        engine, circles, [[4.8, 5.0], [8.0, 5.0]], (4.8, 5.0, np.pi / 2), speed_m_s
    )
    return wheels, shielding


def test_a_robot_the_shield_set_backing_is_kept_off_the_circle_behind_it():
    """Seed 455 of the safety bench: a robot the shield had sent backing away from a disc was handed
    back to the tracker, whose turn on the spot left it backing at 0.8 m/s (one wheel speeding up as the
    other slowed) into a circle behind it. Backing, a command that would close in on a static obstacle
    makes the shield act; driving forwards, or with nothing behind, the command goes through."""
    cases = ((-0.8, True), (0.8, True), (-0.8, False))
    runs = {(engine, *case): _backing(engine, *case) for engine in ("online",) for case in cases}
    for engine in ("online",):
        wheels, shielding = runs[engine, -0.8, True]
        assert shielding.all(), engine
        # The spin keeps the robot backing at 0.8 m/s for 0.4 s, 0.32 m: the pair taken brakes. (With the
        # command's speed-up held to the robot's bound, a circle 0.28 m behind is no longer reached.)
        assert 0.5 * (wheels[0, 0] + wheels[0, 1]) > -0.8, engine
        for speed, circle in cases[1:]:
            wheels, shielding = runs[engine, speed, circle]
            assert not shielding.any(), (engine, speed, circle)
            assert wheels[0, 0] < 0 < wheels[0, 1], "the tracker's turn on the spot, to the right"


def _coasting_at_goal(engine: str, circle: bool) -> tuple[np.ndarray, np.ndarray]:
    """A robot at its goal (5, 5) facing +x, measured still moving at 1.2 m/s, with a circle whose rim is
    0.13 m ahead of its own (or none). The wheel commands and shielding flags of three ticks."""
    circles = [Circle((5.65, 5.0), 0.3)] if circle else []
    wheels, shielding, status = _three_ticks_held(
        engine, circles, [[4.8, 5.0], [5.0, 5.0]], (5.0, 5.0, 0.0), 1.2
    )
    assert (status == Status.GOAL_REACHED).all()
    return wheels, shielding


def test_a_robot_at_rest_still_moving_is_kept_off_the_circle_ahead():
    """Seed 72 of the safety bench: a BLOCKED robot the shield had sent forwards was handed back to its
    dodge, whose turn on the spot left it driving on at 0.5 m/s into a circle (0.5 cm short). A robot at
    its goal or BLOCKED moves only as the shield, its dodge or its back-off set it moving, so while it
    moves a command that would close in on a static obstacle makes the shield act, as for a backing
    robot. Braking from 1.2 m/s takes 13 cm, past the 5 cm the shield keeps off a circle; with nothing
    ahead the command goes through."""
    runs = {
        (engine, circle): _coasting_at_goal(engine, circle)
        for engine in ("online",)
        for circle in (True, False)
    }
    for engine in ("online",):
        assert runs[engine, True][1].all(), engine
        assert not runs[engine, False][1].any(), engine


def test_without_a_clear_pair_the_shield_may_come_nearer_a_circle_down_to_the_floor():
    """Fresh seed 808 of the safety bench (see ``test_shield``): a robot at rest with a circle 8 cm
    behind its rim and a disc 0.58 m ahead coming head-on at 0.8 m/s. No pair keeps the disc out; the
    one that keeps it farthest off turns the robot away backing, nearer the circle than the 5 cm the
    shield keeps but not than the 2.5 cm floor. The command judged is the dodge schemas': ORCA's, which
    turns the robot aside, the shield mends with a turn on the spot."""
    pioneer = preset("pioneer-2dxe")
    centre = 5.0 - pioneer.radius_m - 0.08 - 0.3
    disc = MovingObstacle(0.3, start_m=(5.8, 5.0), velocity_m_s=(-0.8, 0.0))
    runs = {
        engine: _three_ticks_held(
            engine,
            [Circle((centre, 5.0), 0.3)],
            [[5.0, 5.0], [9.0, 5.0]],
            (5.0, 5.0, 0.0),
            0.0,
            disc,
            DODGING,
        )
        for engine in ("online",)
    }
    for engine, (_, shielding, _) in runs.items():
        assert shielding.all(), engine
    wheels = runs["online"][0]
    path = _ramped_path(pioneer, (5.0, 5.0, 0.0), wheels[0], 40)
    rim_gap = np.hypot(path[:, 0] - centre, path[:, 1] - 5.0).min() - 0.3 - pioneer.radius_m
    assert wheels[0, 0] + wheels[0, 1] < 0.0, "backing"
    assert 0.025 <= rim_gap < 0.05


def _ramped_path(robot, pose, command, steps, step_s=0.05):
    """Where a robot at rest at ``pose`` goes under the wheel command ``command`` (right, left), every
    ``step_s``: the shield's model, both wheels driven at U_max through the body (Table I) until the
    first arrives, which is then held, the other going on more slowly."""
    r, d, iy = robot.wheel_radius_m, robot.track_m, robot.wheel_inertia_kg_m2
    mass = robot.mass_kg + 2.0 * iy / r**2
    inertia = robot.yaw_inertia_kg_m2 + iy * d**2 / (2.0 * r**2)
    common, differential = 1.0 / (r**2 * mass), d**2 / (4.0 * r**2 * inertia)
    accel, coupling = (
        (common + differential) * r * robot.max_torque_n_m,
        (common - differential) * r * robot.max_torque_n_m,
    )
    command = np.asarray(command, dtype=float)
    sign = np.sign(command)
    first = accel * sign + coupling * sign[::-1]
    arrive = np.abs(command) / np.where(sign != 0, np.abs(first), 1.0)
    t1 = arrive.min()
    at_t1 = first * t1
    hold = (accel - coupling * coupling / accel) * sign
    t2 = np.where(arrive <= t1, t1, t1 + np.abs(command - at_t1) / np.where(sign != 0, np.abs(hold), 1.0))

    def wheels(t):
        return np.where(t < t1, first * t, np.where(t < t2, at_t1 + hold * (t - t1), command))

    x, y, psi = pose
    out = np.empty((steps, 2))
    for k in range(steps):
        wr, wl = wheels((k + 0.5) * step_s)
        v, w = 0.5 * (wr + wl), (wr - wl) / d
        mid = psi + 0.5 * step_s * w
        x, y, psi = x + step_s * v * np.cos(mid), y + step_s * v * np.sin(mid), psi + step_s * w
        out[k] = x, y
    return out


def _towards_robot(engine: str, gap_m: float, avoidance: str = "dodge", speed_m_s: float = 0.6) -> np.ndarray:
    """Robot a at (5, 5) on a route along +x, measured at 0.6 m/s, with robot b standing on the route
    ``gap_m`` ahead; a still disc far off, so that the shield runs. a's wheel commands and shielding
    flags over three ticks."""
    world = World(Workspace(), moving=[MovingObstacle(0.3, start_m=(13.0, 9.0), velocity_m_s=(0.0, 0.0))])
    sim = Simulator(
        world,
        mode="external",
        tracker_params=DYNAMIC_TRACKING,
        schemas=SchemaParams(robot_avoidance=avoidance),
        engine=engine,
    )
    pioneer = preset("pioneer-2dxe")
    b = (5.0 + 2.0 * pioneer.radius_m + gap_m, 5.0, 0.0)
    sim.add_robot("a", pioneer, (5.0, 5.0, 0.0))
    sim.add_robot("b", pioneer, b)
    sim.drive("a", np.array([[5.0, 5.0], [9.0, 5.0]]), tolerance_m=0.01)
    rows = []
    for _ in range(3):
        sim.measured("a", (5.0, 5.0, 0.0), speed_m_s, 0.0)
        sim.measured("b", b, 0.0, 0.0)
        result = sim.step()
        rows.append([result.v_right_ref_m_s[0], result.v_left_ref_m_s[0], sim.tracker.shielding[0]])
    return np.array(rows)


def test_a_robot_driving_into_another_is_turned_aside_by_the_shield():
    """Fresh seed 484 of the safety bench: a robot drove into another (0.6 cm deep) with no disc near.
    Dodging robots as discs, a robot at 1.6 m/s 0.15 m short of a standing robot cannot turn away in
    time: the shield acts (it brakes, backing); 0.3 m short it turns away by itself, and the shield
    lets that be. (At 0.6 m/s and 1.2 m short, the tracker's command, which speeds up no faster than
    the robot may, no longer drives at it at full speed.) By ORCA (the default), which meets a robot
    standing still over 1 s (decision 0037), the robot turns off its line to pass it by itself at
    0.8 m, barely driving on (and goes round it: tests/test_online_orca.py); at 1.4 m it still drives
    straight on, as slowly (from 1.2 m on, the standing robot binds only above the top speed). The
    shield lets both be."""
    close = _towards_robot("online", 0.15, speed_m_s=1.6)
    assert close[:, 2].all()
    assert (close[:, :2] < 0.0).all(), "it brakes"
    turning = _towards_robot("online", 0.3, speed_m_s=1.6)
    assert not turning[:, 2].any() and turning[0, 0] != turning[0, 1], "it turns by itself"
    orca = _towards_robot("online", 0.8, "orca")
    assert not orca[:, 2].any() and (orca[:, :2].mean(axis=1) < 0.6).all()
    assert (np.abs(orca[:, 0] - orca[:, 1]) > 0.5).all(), "it turns"
    farther = _towards_robot("online", 1.4, "orca")
    assert not farther[:, 2].any() and (farther[:, :2].mean(axis=1) < 0.6).all()
    assert (farther[:, 0] == farther[:, 1]).all(), "it drives straight on"


def _random_run(seed: int, tracker: dict | None = None, **schemas) -> np.ndarray:
    """The least gaps of a ``synthetic.random_scenario`` run: static, workspace, moving disc, robot."""
    from fingerdrive.io.scenario import parse_scenario
    from fingerdrive.synthetic import random_scenario

    scenario = parse_scenario(random_scenario(seed))
    scenario = dataclasses.replace(
        scenario,
        schemas=dataclasses.replace(scenario.schemas, **schemas),
        tracker=dataclasses.replace(scenario.tracker, **(tracker or {})),
    )
    sim = scenario.build()
    closest = np.full(4, np.inf)
    for _ in range(int(scenario.duration_s / sim.dt_s)):
        contacts = sim.step().contacts
        closest = np.minimum(closest, contacts[:, [0, 2, 3, 5]].min(axis=0))
    return closest


# Seed 264: a robot at rest backed into a circle when every wheel pair the shield had closed in on it.
# Seed 455 (fresh seeds 400-599): a robot the shield had sent backing backed on into a circle.
# Seed 484 (fresh): a robot drove into another, no disc near (the schemas' keeping clear failed).
# Seeds 2 and 14 since TrackerParams.catch_up: a robot BLOCKED 0.1 m from a circle (between two, at
# seed 2) had no room to step out of a disc's way; it backs off to blocked_standoff_m first. Since the
# shield's two-phase escapes and its torque-bound wheel ramp it gets out without the back-off too.
# Seed 55: a robot BLOCKED between two circles spun on the spot until a disc ran into it (24 cm): no
# single wheel pair got it out of the disc's lane, and the normal-extended distance forbade the way out
# between the circles; it turns, then drives out (shield._escape, circles judged exactly).
# Seed 422 (fresh, with those escapes): two robots BLOCKED side by side backed off into each other; a
# robot now backs off only as far as it can stop before the others' margin too.
# Seed 249: escapes were left after a tick or two as the robot strayed from the shield's prediction
# (each wheel ramping at 2 m/s^2 on its own); the wheels now ramp as the torque bound drives them.
# Seed 292: a robot wedged between two circles, which no manoeuvre got clear of a disc by the margin,
# spun on the spot until hit (20 cm); it now takes the manoeuvre that keeps the disc farthest off.
# Seeds 17, 256 and 303: a disc turned at its waypoint onto a robot beside its lane just beyond the
# margin (driving at 256 and 303; at 17 BLOCKED between two circles), and from the turn no manoeuvre
# kept clear; a disc is now kept out by as far again as it moves in ShieldParams.turn_s.
# Seed 1080 (fresh): two slow discs closed on a robot from ahead and behind, and it crept towards the
# one ahead, each pair clear by the credit for later gaps, until none was; a pair that ends the horizon
# closing on a disc inside the margin is now not clear.
# Seed 808 (fresh): a blind disc turned onto a BLOCKED robot beside a circle, and the only ways clear
# passed 4 to 5 cm from the circle; without a clear pair, the farthest-off may now come within 2.5 cm.


@pytest.mark.parametrize(
    "seed", [0, 1, 2, 3, 4, 5, 14, 17, 55, 249, 256, 264, 292, 303, 422, 455, 484, 808, 1080]
)
def test_random_scenarios_never_leave_the_workspace_or_touch_an_obstacle(seed):
    """Issue 7 §6 in short (bench/bench_safety.py runs 600 seeds)."""
    closest = _random_run(seed)
    assert closest[0] > 0.0, "a robot entered a static obstacle"
    assert closest[1] > 0.0, "a robot left the workspace"
    assert closest[2] > 0.0, "a moving disc touched a robot"
    assert closest[3] > 0.0, "two robots touched"


@pytest.mark.parametrize("seed", [1, 2])
def test_without_the_shield_moving_discs_touch_robots_in_those_scenarios(seed):
    """The short safety runs can fail: without the shield, a disc catches a robot in seeds 1 and 2 (and
    in 3, 5, 6, 10 and 13 of 0-15)."""
    assert _random_run(seed, tracker={"shield": ShieldParams(enabled=False)})[2] < 0.0


@pytest.mark.parametrize("seed", [128])
def test_without_the_turn_time_a_disc_turning_at_its_waypoint_catches_a_robot_beside_its_lane(seed):
    # Seed 128: 11 cm clear with the allowance, caught by 8 cm without it. (Seeds 27 and, before it,
    # the ones it was found on no longer meet the disc where it turns: the robots' timing changed.)
    shield = {"shield": ShieldParams(turn_s=0.0)}
    assert _random_run(seed, tracker=shield)[2] < 0.0
    assert _random_run(seed)[2] > 0.0


# Discs aimed at a robot standing at its goal (5, 5), facing +x: across its heading (it drives straight
# out of the way), head-on and from behind (it turns first; 6 degrees off its axis, where an exact
# one leaves the side and the choice of forwards or backwards to rounding), at 45 degrees.
AT_REST = {
    "from the side": MovingObstacle(0.3, start_m=(5.0, 9.0), velocity_m_s=(0.0, -0.6)),
    "head-on": MovingObstacle(0.3, start_m=(9.0, 5.4), velocity_m_s=(-0.6, -0.06)),
    "from behind": MovingObstacle(0.3, start_m=(1.0, 4.6), velocity_m_s=(0.6, 0.06)),
    "oblique": MovingObstacle(0.3, start_m=(8.0, 8.0), velocity_m_s=(-0.45, -0.45)),
}


def _at_rest(disc: MovingObstacle, *, stop: bool = False, tracker=DYNAMIC_TRACKING, **schemas):
    """The robot drives 2 m to (5, 5) (about 2 s), then the disc arrives (after 6 s); 20 s in all (time
    to drive back to the goal). (Its closest gap, poses, statuses and reference wheel speeds.)"""
    sim = Simulator(
        World(Workspace(x_m=0, y_m=0, width_m=10, height_m=10), moving=[disc]),
        tracker_params=tracker,
        schemas=SchemaParams(**schemas),
    )
    sim.add_robot("r", preset("pioneer-2dxe"), (3.0, 5.0, 0.0))
    sim.drive("r", np.array([[3.0, 5.0], [5.0, 5.0]]))
    closest, poses, statuses, refs = np.inf, [], [], []
    for _ in range(int(20.0 / sim.dt_s)):
        if stop and sim.tracker.status[0] == Status.GOAL_REACHED:
            sim.stop("r")
        result = sim.step()
        closest = min(closest, float(result.contacts[0, 3]))
        poses.append(sim.pose("r"))
        statuses.append(int(result.status[0]))
        refs.append((result.v_right_ref_m_s[0], result.v_left_ref_m_s[0]))
    return closest, np.array(poses), statuses, np.array(refs)


@pytest.mark.parametrize("kind", AT_REST)
def test_a_robot_at_its_goal_steps_out_of_the_way_of_a_disc_that_would_hit_it(kind):
    closest, poses, statuses, refs = _at_rest(AT_REST[kind])
    assert closest > 0.1
    # Issue 24, item 7: the dodge is judged for the robot standing still. Judged on its velocity, it
    # stopped once it had set the robot moving and started again once it had slowed: the reference
    # jumped between 0 and 1.6 m/s and back every tick or two, 318 to 1,040 times in these runs.
    assert reference_spikes(refs) == 0
    assert statuses[-1] == Status.GOAL_REACHED
    assert np.abs(poses[-200:] - poses[-1]).max() < 1e-3, "it stops again once the disc has passed"
    # Moved off by more than the goal tolerance, it has driven back (goal_left).
    assert np.hypot(*(poses[-1, :2] - (5.0, 5.0))) <= DYNAMIC_TRACKING.goal_tolerance_m
    # The disc is aimed: standing still, the robot is hit; the shield alone keeps it off.
    assert _at_rest(AT_REST[kind], dodge_at_rest=False, tracker=NO_SHIELD)[0] < 0.0
    assert _at_rest(AT_REST[kind], dodge_at_rest=False)[0] > 0.0


def test_a_robot_moved_off_its_goal_by_a_disc_goes_back_to_it_once_the_disc_has_passed():
    """Issue 24 (corpus disc-0106): a robot at its goal made way for a disc that drove over the goal,
    0.71 m, and stayed where it had got to. Moved off by more than the goal tolerance, it now drives
    back once nothing moving is within the sphere of influence (``online.tick.goal_left``)."""
    disc = MovingObstacle(0.3, start_m=(6.1, 10.5), velocity_m_s=(0.0, -0.8))
    sim = Simulator(World(Workspace(), moving=[disc]), tracker_params=DYNAMIC_TRACKING)
    sim.add_robot("a", preset("pioneer-2dxe"), (2.0, 5.0, 0.0))
    sim.drive("a", np.array([[2.0, 5.0], [6.0, 5.0]]), tolerance_m=0.05)
    farthest, arrived, closest = 0.0, False, math.inf
    for _ in range(round(20.0 / sim.dt_s)):
        result = sim.step()
        closest = min(closest, float(result.contacts[0, 3]))
        arrived = arrived or result.status[0] == Status.GOAL_REACHED
        if arrived:
            farthest = max(farthest, math.dist(sim.pose("a")[:2], (6.0, 5.0)))
    assert farthest > 0.5  # 0.83 m: it made way
    assert closest > 0.0
    assert result.status[0] == Status.GOAL_REACHED
    assert math.dist(sim.pose("a")[:2], (6.0, 5.0)) < 0.01  # 2 mm


@pytest.mark.parametrize("speed_m_s", [0.2, 0.3, 0.6])
def test_a_robot_that_made_way_goes_back_as_soon_as_the_disc_will_miss_the_goal(speed_m_s):
    """Issue 24: a robot that had made way for a disc went back only once no disc was within the sphere
    of influence (1.2 m), here 1.1-2.3 s after the disc had passed; on the safety bench, looping discs
    kept robots waiting up to 2.9 m off their goals. It now goes back once the disc would pass both
    where it is and the goal (``online.schemas.comes_by``, ``would_dodge``), and the disc is still
    near. Judged over the dodge's 2 s horizon alone, the slowest disc was still to come, 2.5 s off: the
    robot drove back into its way and ended BLOCKED 1.5 m from its goal."""
    start = (5.0, 5.0 + 6.0 * speed_m_s + 1.0)  # on the goal at 6 s
    closest, poses, statuses, _ = _at_rest(MovingObstacle(0.3, start_m=start, velocity_m_s=(0.0, -speed_m_s)))
    assert closest > 0.1
    arrived = statuses.index(Status.GOAL_REACHED)
    back = next(k for k in range(arrived, len(statuses)) if statuses[k] != Status.GOAL_REACHED)  # way back
    off = np.hypot(poses[arrived:back, 0] - 5.0, poses[arrived:back, 1] - 5.0)
    assert off.max() > 0.5  # it made way
    t_s = (back + 1) * DYNAMIC_TRACKING.dt_s
    disc = np.array(start) + t_s * np.array([0.0, -speed_m_s])
    gap = math.dist(poses[back][:2], disc) - 0.3 - preset("pioneer-2dxe").radius_m
    assert gap < SchemaParams().influence_m
    assert statuses[-1] == Status.GOAL_REACHED
    assert math.dist(poses[-1][:2], (5.0, 5.0)) < 0.01


def test_a_robot_moved_off_its_goal_goes_back_beside_a_robot_standing_at_its_own():
    """Issue 24: a robot that had made way for a disc waited for every robot within the sphere of
    influence to leave, also one standing at its own goal, which never would: here it stayed 1.06 m off
    its goal for good, 0.5 m from the other. A robot that does not drive does not hold the way back
    (``online.tick.nothing_driving_near``); ORCA and the shield meet it on the way."""
    disc = MovingObstacle(0.3, start_m=(6.1, 10.5), velocity_m_s=(0.0, -0.8))
    sim = Simulator(World(Workspace(), moving=[disc]), tracker_params=DYNAMIC_TRACKING)
    sim.add_robot("a", preset("pioneer-2dxe"), (2.0, 5.0, 0.0))
    sim.drive("a", np.array([[2.0, 5.0], [6.0, 5.0]]), tolerance_m=0.05)
    sim.add_robot("b", preset("pioneer-2dxe"), (5.9, 5.8, math.pi))
    sim.drive("b", np.array([[5.9, 5.8], [4.4, 5.8]]), tolerance_m=0.05)
    farthest, arrived, closest = 0.0, False, math.inf
    for _ in range(round(30.0 / sim.dt_s)):
        result = sim.step()
        closest = min(closest, float(result.contacts[0, 3]), float(result.contacts[0, 5]))
        arrived = arrived or result.status[0] == Status.GOAL_REACHED
        if arrived:
            farthest = max(farthest, math.dist(sim.pose("a")[:2], (6.0, 5.0)))
    assert farthest > 0.5  # it made way, towards the robot standing at (4.4, 5.8)
    assert closest > 0.0
    assert result.status.tolist() == [Status.GOAL_REACHED, Status.GOAL_REACHED]
    assert math.dist(sim.pose("b")[:2], (4.4, 5.8)) < 0.01
    assert math.dist(sim.pose("a")[:2], (6.0, 5.0)) < 0.01


def test_a_robot_that_made_way_beyond_its_goal_backs_onto_it_without_turning_round():
    """Issue 24 (corpus disc-0168, disc-50091): a robot that made way for a disc, forwards past its goal,
    turned round on the spot to drive back to it, and round again at the goal: 6.6 rad of turning
    here, a loop. The goal behind it, it now backs onto it (``online.tick.goal_left``)."""
    disc = MovingObstacle(0.3, start_m=(5.6, 10.5), velocity_m_s=(0.0, -0.8))
    sim = Simulator(World(Workspace(), moving=[disc]), tracker_params=DYNAMIC_TRACKING)
    sim.add_robot("a", preset("pioneer-2dxe"), (2.0, 5.0, 0.0))
    sim.drive("a", np.array([[2.0, 5.0], [6.0, 5.0]]), tolerance_m=0.05)
    returning = I_COLUMNS.index("returning")
    arrived, turned, closest = False, 0.0, math.inf
    heading, beyond, backing = 0.0, 0.0, 0.0
    for _ in range(round(20.0 / sim.dt_s)):
        result = sim.step()
        closest = min(closest, float(result.contacts[0, 3]))
        pose = sim.pose("a")
        if arrived:
            beyond = max(beyond, pose[0] - 6.0)
            turned += abs(math.remainder(pose[2] - heading, math.tau))
            if sim.tracker.state_i[0, returning] == RETURNING_BACKWARDS:
                backing = min(backing, float(sim.plant.speed_m_s[0]))
        arrived = arrived or result.status[0] == Status.GOAL_REACHED
        heading = pose[2]
    assert beyond > 0.5  # 0.74 m: it made way forwards, past the goal
    assert backing < -0.5  # -1.2 m/s: it came back backwards
    assert turned < 1.5  # 0.8 rad
    assert closest > 0.0
    assert result.status[0] == Status.GOAL_REACHED
    assert math.dist(sim.pose("a")[:2], (6.0, 5.0)) < 0.005  # 2 mm off


def test_an_idle_robot_is_never_moved_by_itself():
    """Idle is what the operator's stop (and the e-stop) leaves: the robot is held where it is."""
    closest, poses, statuses, _ = _at_rest(AT_REST["from the side"], stop=True)
    assert statuses[-1] == Status.IDLE
    assert closest < 0.0
    stopped = statuses.index(Status.IDLE)
    assert np.abs(poses[stopped + 400 :] - poses[stopped + 400]).max() < 1e-9  # the PD settling


def test_a_robot_at_rest_leaves_keeping_clear_to_the_robots_that_pass_it():
    sim = Simulator(World(Workspace(x_m=0, y_m=0, width_m=10, height_m=10)), tracker_params=DYNAMIC_TRACKING)
    robot = preset("pioneer-2dxe")
    sim.add_robot("resting", robot, (5.0, 5.0, 0.0))
    sim.add_robot("passing", robot, (1.0, 5.3, 0.0))
    sim.drive("resting", np.array([[5.0, 5.0], [5.5, 5.0]]))
    for _ in range(400):
        sim.step()
    assert sim.tracker.status[0] == Status.GOAL_REACHED
    sim.drive("passing", np.array([[1.0, 5.3], [5.0, 5.3], [9.0, 5.3]]))
    at_rest = sim.pose("resting")
    closest = np.inf
    for _ in range(int(8.0 / sim.dt_s)):
        result = sim.step()
        assert result.v_right_ref_m_s[0] == 0.0 and result.v_left_ref_m_s[0] == 0.0
        closest = min(closest, float(result.contacts[0, 5]))
    assert sim.pose("resting") == pytest.approx(at_rest)
    assert closest > 0.0 and sim.tracker.status[1] == Status.GOAL_REACHED


@given(
    st.floats(0.0, 2.0 * np.pi),
    st.floats(0.0, 2.0 * np.pi),
    st.floats(0.2, 0.8),
)
def test_a_robot_at_rest_never_moves_for_a_disc_that_would_pass_it_by(start_angle, heading, speed):
    # A disc from 4 m away; its closest approach to the robot standing at (5, 5) is beyond the dodge
    # zone (0.22 + 0.3 + 0.1 m) and its taper (0.3 m), or it moves away.
    start = (5.0 + 4.0 * np.cos(start_angle), 5.0 + 4.0 * np.sin(start_angle))
    velocity = speed * np.array([np.cos(heading), np.sin(heading)])
    towards = np.array([5.0, 5.0]) - start
    miss = abs(towards[0] * velocity[1] - towards[1] * velocity[0]) / speed
    assume(towards @ velocity <= 0.0 or miss > 0.62 + 0.3 + 0.05)
    sim = Simulator(
        World(
            Workspace(x_m=-10, y_m=-10, width_m=30, height_m=30),
            moving=[MovingObstacle(0.3, start_m=start, velocity_m_s=tuple(velocity))],
        ),
        tracker_params=DYNAMIC_TRACKING,
    )
    sim.add_robot("r", preset("pioneer-2dxe"), (3.0, 5.0, 0.0))
    sim.drive("r", np.array([[3.0, 5.0], [5.0, 5.0]]))
    at_rest = False
    for _ in range(int(8.0 / sim.dt_s)):
        result = sim.step()
        if at_rest:
            assert result.v_right_ref_m_s[0] == 0.0 and result.v_left_ref_m_s[0] == 0.0
        at_rest = sim.tracker.status[0] == Status.GOAL_REACHED


def test_the_pinned_goals_last_t_is_where_its_weight_floors():
    # The pinned goal's last t is where eq. (7)'s weight B_2 = 3 t^2 (1 - t) falls to its floor.
    import re
    from pathlib import Path

    import fingerdrive.online

    source = (Path(fingerdrive.online.__file__).parent / "tick.py").read_text()
    _PIN_MIN_WEIGHT, _PIN_LAST_T = (
        float(re.search(rf"^{name} = cython.declare\(cython.double, ([0-9.e-]+)\)", source, re.M).group(1))
        for name in ("PIN_MIN_WEIGHT", "PIN_LAST_T")
    )
    weight = 3.0 * _PIN_LAST_T**2 * (1.0 - _PIN_LAST_T)
    assert weight == pytest.approx(_PIN_MIN_WEIGHT, abs=1e-15)
    assert 0.75 < _PIN_LAST_T < 1.0  # the falling side, past B_2's peak at t = 2/3


def _by_the_wall(
    clearance_m: float, pose: tuple[float, float, float], route: list[list[float]]
) -> tuple[Simulator, Plan]:
    """A Pioneer at ``pose`` given ``route``, planned ``clearance_m`` beyond its radius off the walls."""
    sim = Simulator(
        World(Workspace()),
        tracker_params=DYNAMIC_TRACKING,
        planning=PlanParams(wall_clearance_m=clearance_m),
    )
    sim.add_robot("a", preset("pioneer-2dxe"), pose)
    return sim, sim.drive("a", np.array(route), tolerance_m=0.05)


def test_a_goal_drawn_against_a_wall_is_reached():
    """Issue 24, item 3 (corpus run free-dyn-0198): a route drawn down the right wall was planned to end
    0.27 m from it, inside the on-line engine's safety margin (the radius and 0.1 m), where the wall
    pushes at a thousand times the gain, and the robot stopped 10 cm short of its goal. Planned 0.15 m
    beyond its radius off the wall (``PlanParams.wall_clearance_m``), it ends within 1 cm."""
    ends = {}
    for clearance in (PlanParams().wall_clearance_m, 0.05):
        sim, plan = _by_the_wall(clearance, (12.0, 8.0, 0.0), [[12.0, 8.0], [14.9, 7.5], [14.95, 4.6]])
        for _ in range(round(20.0 / sim.dt_s)):
            result = sim.step()
            if result.status[0] >= Status.BLOCKED:
                break
        assert result.status[0] == Status.GOAL_REACHED
        ends[clearance] = math.dist((sim.plant.x_m[0], sim.plant.y_m[0]), plan.waypoints_m[-1])
    assert ends[PlanParams().wall_clearance_m] < 0.01 and ends[0.05] > 0.05  # 7 mm and 10 cm


def test_a_path_drawn_along_a_wall_is_driven_without_being_pushed_off_it():
    """Issue 24 (corpus free-dyn-10188, 0.16 m cross-track): planned 0.12 m beyond the radius off the
    wall, 2 cm outside the engine's margin, the path was nearer the wall than the planned-clearance
    blend (``schemas.PLANNED_BLEND_M``), so the wall pushed the robot on it off it. At 0.15 m, as
    round obstacles, it does not (0.056 m off the path, against 0.12 m)."""
    off = {}
    for clearance in (PlanParams().wall_clearance_m, 0.12):
        sim, plan = _by_the_wall(
            clearance, (3.0, 9.0, 0.5), [[3.0, 9.0], [7.0, 9.95], [9.0, 9.95], [12.0, 8.5]]
        )
        path = bezier.sample(plan.segments_m, 400)
        off[clearance] = 0.0
        for _ in range(round(20.0 / sim.dt_s)):
            result = sim.step()
            xy = (sim.plant.x_m[0], sim.plant.y_m[0])
            off[clearance] = max(off[clearance], float(np.hypot(*(path - xy).T).min()))
            if result.status[0] >= Status.BLOCKED:
                break
        assert result.status[0] == Status.GOAL_REACHED
    assert off[PlanParams().wall_clearance_m] < 0.08 and off[0.12] > 0.09  # 0.056 m and 0.12 m


def test_a_robot_does_not_stop_at_a_hairpins_tip():
    """Issue 24 (corpus run circles-0014): a triangle's tip, a 7 cm segment folding back on itself beside
    a circle, is a cusp, where the bend look-ahead allows no speed at all. A robot that came to rest just
    short of that sample never passed it: it stood 23 s, until the waypoint was given up. No bend now asks
    for less than the creep speed; with a creep of next to nothing the robot stands there again (31 s,
    and BLOCKED)."""
    waypoints = np.array(
        [[4.9286, 1.116], [4.9126, 7.4156], [6.875, 8.375], [7.6295, 9.0871], [7.6841, 9.0516],
         [12.2914, 3.5842], [5.0325, 1.2538]]
    )  # fmt: skip
    robot = preset("pioneer-2dxe")
    stood = {}
    for creep in (DYNAMIC_TRACKING.creep_speed_m_s, 1e-6):
        sim = Simulator(
            World(Workspace(), circles=[Circle((6.0615, 8.8945), 0.432)]),
            tracker_params=dataclasses.replace(DYNAMIC_TRACKING, creep_speed_m_s=creep),
        )
        sim.add_robot("a", robot, (4.9286, 1.116, 1.6255))
        plan = plan_route(waypoints, robot, tolerance_m=0.05, extract=False, start_pose=sim.pose("a"))
        assert plan.segment_lengths_m[3] < 0.08  # the tip
        sim.follow("a", plan)
        still = longest = 0
        for _ in range(round(60.0 / sim.dt_s)):
            result = sim.step()
            still = 0 if abs(float(sim.plant.speed_m_s[0])) > 0.01 else still + 1
            longest = max(longest, still)
            if result.status[0] >= Status.BLOCKED:
                break
        assert result.status[0] == Status.GOAL_REACHED or creep < 1e-3
        stood[creep] = longest * sim.dt_s
    assert stood[DYNAMIC_TRACKING.creep_speed_m_s] < 1.0 and stood[1e-6] > 10.0  # 0.4 s and 31 s
