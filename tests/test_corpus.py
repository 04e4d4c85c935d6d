"""The corpus of human-like routes (``synthetic``) and the judge of ``bench/bench_corpus.py``
(``fingerdrive.judge``): every template makes a stroke that plans, the variation is seeded, and each
check of the judge catches its failure on a small hand-made trace and passes a clean one."""

import math

import numpy as np
import pytest

from fingerdrive.judge import Geometry, RobotRun, Trace, judge, reference_spikes
from fingerdrive.online.tracker import Status
from fingerdrive.planning.mapping import Mapping, Workspace
from fingerdrive.planning.plan import plan_route, plan_stroke
from fingerdrive.synthetic import (
    TEMPLATES,
    Variation,
    circles_on_path,
    crossing_disc,
    draw_template,
    map_clearance,
    shelf_route,
    shelves,
    wall_stroke,
)
from fingerdrive.world.obstacles import OccupancyGrid
from fingerdrive.world.robot import preset

ROBOT = preset("pioneer-2dxe")
WS = Workspace()
DT = 0.005


def _plan_of(stroke, robot=ROBOT):
    mapping = Mapping(workspace=WS, pad_aspect=stroke.pad.aspect)
    first = mapping.to_workspace(stroke.pad_fractions()[:1])[0]
    return plan_stroke(stroke, mapping, robot, start_pose=(float(first[0]), float(first[1]), 0.3))


@pytest.mark.parametrize("name", sorted(TEMPLATES))
def test_every_template_draws_a_stroke_inside_the_pad_that_plans(name):
    for seed in range(3):
        stroke = draw_template(np.random.default_rng(seed), name)
        assert len(stroke) >= 20 and stroke.clipped == 0
        assert np.all(np.diff(stroke.samples[:, 2]) >= 0)
        plan = _plan_of(stroke)
        assert plan.waypoints_m.shape[0] >= 3
        assert WS.contains(plan.waypoints_m).all()
        # The drawing keeps the pad margin: the start is clear of the walls for the robot.
        assert min(plan.waypoints_m[0].min(), (np.array([15.0, 10.0]) - plan.waypoints_m[0]).min()) > 0.4


def test_the_variation_is_seeded_and_deterministic():
    a = draw_template(np.random.default_rng(7), "star")
    b = draw_template(np.random.default_rng(7), "star")
    c = draw_template(np.random.default_rng(8), "star")
    assert np.array_equal(a.samples, b.samples)
    assert a.samples.shape != c.samples.shape or not np.array_equal(a.samples, c.samples)
    assert Variation.draw(np.random.default_rng(3)) == Variation.draw(np.random.default_rng(3))


def test_variation_spans_sizes_speeds_and_rates():
    vs = [Variation.draw(np.random.default_rng(s)) for s in range(200)]
    sizes = [v.size for v in vs]
    assert min(sizes) < 0.35 and max(sizes) > 0.85
    assert len({v.rate_hz for v in vs}) == 5
    speeds = [v.speed_pad_s for v in vs]
    assert min(speeds) < 0.8 and max(speeds) > 3.0
    # A slower finger takes longer over the same gesture.
    slow = draw_template(np.random.default_rng(0), "v", variation=Variation(size=0.6, speed_pad_s=0.6))
    fast = draw_template(np.random.default_rng(0), "v", variation=Variation(size=0.6, speed_pad_s=3.0))
    assert slow.duration_s > 3.0 * fast.duration_s


def test_the_finger_slows_into_corners():
    stroke = draw_template(
        np.random.default_rng(0),
        "v",
        variation=Variation(size=0.8, corner_slowing=1.0, tremor_pad=0.0, jitter_pad=0.0, rate_hz=240.0),
    )
    uv = stroke.pad_fractions()
    speed = np.hypot(*np.diff(uv, axis=0).T)
    corner = int(np.argmin(uv[:, 1]))  # the v's point
    assert speed[corner - 2 : corner + 2].mean() < 0.5 * np.median(speed)


def test_wall_strokes_come_close_to_an_edge():
    for seed in range(10):
        stroke = wall_stroke(np.random.default_rng(seed), "rectangle", workspace=WS)
        xy = Mapping(workspace=WS, pad_aspect=stroke.pad.aspect).to_workspace(stroke.pad_fractions())
        gap = np.minimum(xy, np.array([15.0, 10.0]) - xy).min()
        assert 0.2 < gap < 0.8, seed


def test_obstacles_are_put_on_the_path_and_the_disc_is_on_time():
    rng = np.random.default_rng(1)
    plan = plan_route(
        [[1.0, 5.0], [7.0, 5.5], [13.0, 5.0]], ROBOT, tolerance_m=0.01, start_pose=(1.0, 5.0, 0.0)
    )
    circles = circles_on_path(rng, plan, count=2)
    assert len(circles) == 2
    from fingerdrive.planning.bezier import sample

    path = sample(plan.segments_m, 400)
    for c in circles:
        assert np.hypot(*(path - c.center_m).T).min() <= 0.15 + 1e-9
        assert math.dist(c.center_m, (1.0, 5.0)) > c.radius_m + ROBOT.radius_m + 0.8
    disc = crossing_disc(np.random.default_rng(2), plan, timing_s=0.0)
    times = np.linspace(0.0, plan.profile.duration_s, 2000)
    where = np.array(disc.start_m) + times[:, None] * np.array(disc.velocity_m_s)
    k = int(np.argmin([np.hypot(*(path - w).T).min() for w in where]))
    assert np.hypot(*(path - where[k]).T).min() < 0.05
    s = np.interp(times[k], plan.profile.time_s, plan.profile.s_m)
    on_time = plan.profile.s_m[np.argmin(np.abs(plan.profile.s_m - s))]
    robot_at = path[np.argmin(np.abs(np.linspace(0, plan.length_m, path.shape[0]) - on_time))]
    assert math.dist(robot_at, where[k]) < 0.5
    assert math.hypot(*disc.velocity_m_s) == pytest.approx(0.8)


def _small_map():
    """An 8 x 6 m map with a wall round it and two shelves 0.5 x 3 m (a small warehouse_map)."""
    occ = np.zeros((120, 160), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    occ[30:90, 40:50] = occ[30:90, 110:120] = True
    return OccupancyGrid(occupied=occ, resolution_m=0.05)


@pytest.mark.parametrize("kind", ["along", "through", "around"])
def test_shelf_routes_start_and_end_in_free_space(kind):
    grid = _small_map()
    assert len(shelves(grid)) == 2
    for seed in range(3):
        stroke = shelf_route(np.random.default_rng(seed), grid, kind)
        ws = grid.workspace
        xy = stroke.pad_fractions() * [ws.width_m, ws.height_m]
        assert (map_clearance(grid, xy[[0, -1]]) > 0.3).all()
        if kind == "through":
            assert (map_clearance(grid, xy) == 0).any()  # it crosses a shelf


# --- The judge on hand-made traces ------------------------------------------------------------------

PLAN = plan_route(
    [[1.0, 5.0], [7.0, 5.0], [13.0, 5.0]], ROBOT, tolerance_m=0.01, start_pose=(1.0, 5.0, 0.0), extract=False
)
RUN = RobotRun.from_plan(PLAN)
EMPTY = Geometry(WS, np.zeros((0, 3)), np.zeros((0, 5)), np.zeros((0, 2)), 0.0)


def _trace(xy, *, refs=None, curve_offset=0.0, rest_s=1.0):
    """A trace along the points ``xy`` (one per tick), the heading along the motion, then ``rest_s``
    at rest; the curve after each tick a straight cubic through the robot (shifted by
    ``curve_offset``)."""
    xy = np.vstack([xy, np.repeat(xy[-1:], int(rest_s / DT), axis=0)])
    step = np.diff(xy, axis=0)
    moving = np.hypot(*step.T) > 1e-12
    heading = np.zeros(xy.shape[0])
    ang = np.arctan2(step[:, 1], step[:, 0])
    for k in range(1, xy.shape[0]):
        heading[k] = ang[k - 1] if moving[k - 1] else heading[k - 1]
    heading = np.unwrap(heading)
    poses = np.column_stack([xy, heading])[:, None, :]
    ticks = xy.shape[0] - 1
    if refs is None:
        speed = np.hypot(*step.T) / DT
        refs = np.column_stack([speed, speed])
    p = xy[:-1] + np.array([0.0, curve_offset])
    along = np.array([1.0, 0.0])
    curve = np.stack([p - 0.5 * along, p - along / 6, p + along / 6, p + 0.5 * along], axis=1)[:, None]
    status = np.where(moving, Status.FOLLOWING, Status.GOAL_REACHED).astype(np.int64)[:, None]
    return Trace(poses, np.asarray(refs, dtype=float)[:, None, :], status, curve, np.zeros((ticks, 1), bool))


def _line(a, b, speed=1.0):
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = max(int(math.dist(a, b) / (speed * DT)), 1)
    return a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)


def _clean():
    return _line((1.0, 5.0), (13.0, 5.0))


def _judge(trace, geometry=EMPTY, mode="dynamic", free=True, runs=None):
    return judge("test", "test", mode, trace, geometry, runs or [RUN], free=free)


def test_a_clean_run_passes_every_check():
    v = _judge(_trace(_clean()))
    assert v.failures == {}
    assert v.metrics["arrival_ratio"] < 2.0
    assert v.metrics["cross_track_m"] < 1e-9
    assert abs(v.metrics["extra_turn_rad_0"]) < 1e-9


def test_a_loop_is_caught():
    xy = _clean()
    k = xy.shape[0] // 3
    a = np.linspace(0.0, 2.0 * np.pi, 700)
    loop = xy[k] + 0.5 * np.column_stack([np.sin(a), 1.0 - np.cos(a)])
    v = _judge(_trace(np.vstack([xy[:k], loop, xy[k + 1 :]])))
    assert "loop" in v.failures and v.failures["loop"] == pytest.approx(2.0 * np.pi, abs=0.1)
    assert "loop" in v.serious


def test_chatter_is_caught_and_a_few_reversals_are_not():
    xy = _clean()
    ticks = xy.shape[0] + int(1.0 / DT) - 1
    refs = np.ones((ticks, 2))
    refs[400:600:25, 0] = -1.0  # 8 reversals (16 flips) within 1 s
    assert "chatter" in _judge(_trace(xy, refs=refs)).failures
    refs = np.ones((ticks, 2))
    refs[400:2400:500, 1] = -1.0  # 4 reversals 2.5 s apart
    assert "chatter" not in _judge(_trace(xy, refs=refs)).failures
    refs = np.ones((ticks, 2))
    refs[400:600:25, 0] = -0.005  # within the dead band: no sign
    assert "chatter" not in _judge(_trace(xy, refs=refs)).failures


def test_a_spike_of_the_reference_is_caught_and_a_step_is_not():
    xy = _clean()
    ticks = xy.shape[0] + int(1.0 / DT) - 1
    refs = np.ones((ticks, 2))
    refs[400, 0] = 0.2  # down by 0.8 m/s and straight back
    refs[700:702, 1] = 1.6  # up by 0.6 m/s for two ticks: a step up, then one down, not a spike
    refs[900, 1] = 0.45  # down by 0.55 m/s and back: a spike of the other wheel
    v = _judge(_trace(xy, refs=refs))
    assert v.failures["spikes"] == 2.0 and "spikes" not in v.serious
    assert reference_spikes(np.column_stack([np.linspace(0.0, 1.6, 50), np.zeros(50)])) == 0


def test_a_missed_waypoint_is_caught_at_both_tolerances():
    far = np.vstack([_line((1.0, 5.0), (7.0, 5.5)), _line((7.0, 5.5), (13.0, 5.0))[1:]])
    v = _judge(_trace(far))
    assert v.failures["missed_waypoint"] == pytest.approx(0.5, abs=0.01)
    near = np.vstack([_line((1.0, 5.0), (7.0, 5.1)), _line((7.0, 5.1), (13.0, 5.0))[1:]])
    dyn, kin = _judge(_trace(near)), _judge(_trace(near), mode="kinematic")
    assert "missed_waypoint" not in dyn.failures and "s10_waypoints" not in dyn.failures
    assert "missed_waypoint" not in kin.failures and kin.failures["s10_waypoints"] == pytest.approx(
        0.1, abs=0.01
    )
    # With a circle within 1.2 m of the waypoint, missing it is excused.
    blocked = Geometry(WS, np.array([[7.0, 4.7, 0.4]]), np.zeros((0, 5)), np.zeros((0, 2)), 0.0)
    v = _judge(_trace(far), geometry=blocked)
    assert "missed_waypoint" not in v.failures


def test_an_overshoot_leaves_a_residual_and_a_stop_short_misses_the_goal():
    over = np.vstack([_clean(), _line((13.0, 5.0), (13.3, 5.0))[1:], _line((13.3, 5.0), (13.02, 5.0))[1:]])
    v = _judge(_trace(over))
    assert v.failures["residual"] == pytest.approx(0.02, abs=1e-6)
    assert not v.serious
    # Stopping 0.15 m past it: a residual, not a goal missed; it arrives 5 cm before its end.
    past = np.vstack([_clean(), _line((13.0, 5.0), (13.15, 5.0))[1:]])
    v = _judge(_trace(past))
    assert v.failures["residual"] == pytest.approx(0.15, abs=1e-6) and not v.serious
    assert v.metrics["arrival_ratio"] == pytest.approx(
        11.8 / PLAN.profile.duration_s, rel=0.01
    )  # within 5 cm of its end
    short = _line((1.0, 5.0), (12.0, 5.0))
    v = _judge(_trace(short))
    assert v.failures["goal_not_reached"] == pytest.approx(1.0, abs=1e-6)
    assert v.metrics["arrival_ratio"] == math.inf
    # Not reachable (the goal inside a circle): not a failure of the robot.
    walled = Geometry(WS, np.array([[13.0, 5.0, 0.5]]), np.zeros((0, 5)), np.zeros((0, 2)), 0.0)
    stop = _line((1.0, 5.0), (12.2, 5.0))
    assert "goal_not_reached" not in _judge(_trace(stop), geometry=walled).failures


def test_collisions_and_exits_are_caught():
    circle = Geometry(WS, np.array([[10.0, 5.1, 0.3]]), np.zeros((0, 5)), np.zeros((0, 2)), 0.0)
    v = _judge(_trace(_clean()), geometry=circle)
    assert v.failures["collision"] == pytest.approx(0.3 + ROBOT.radius_m - 0.1, abs=1e-6)
    assert "s10_contact" in v.failures and not v.passes_s10
    # A disc crossing x = 7 at the time the robot gets there (6 s).
    disc = Geometry(
        WS, np.zeros((0, 3)), np.array([[7.0, 5.0 - 0.8 * 6.0, 0.0, 0.8, 0.3]]), np.zeros((0, 2)), 0.0
    )
    assert "collision" in _judge(_trace(_clean()), geometry=disc).failures
    # Two robots through the same point at the same time.
    other = _line((7.0, 1.0), (7.0, 9.0), speed=8.0 / 12.0)  # at (7, 5) when the first robot is
    other = np.vstack([other, np.repeat(other[-1:], _clean().shape[0] - other.shape[0], axis=0)])
    plan2 = plan_route([[7.0, 1.0], [7.0, 9.0]], ROBOT, tolerance_m=0.01, start_pose=(7.0, 1.0, math.pi / 2))
    a, b = _trace(_clean()), _trace(other)
    both = Trace(
        np.concatenate([a.poses, b.poses], axis=1),
        np.concatenate([a.refs, b.refs], axis=1),
        np.concatenate([a.status, b.status], axis=1),
        np.concatenate([a.curve, b.curve], axis=1),
        np.concatenate([a.last, b.last], axis=1),
    )
    v = _judge(both, runs=[RUN, RobotRun.from_plan(plan2)])
    assert "collision" in v.failures
    # A map cell in the way.
    cells = Geometry(WS, np.zeros((0, 3)), np.zeros((0, 5)), np.array([[4.0, 5.2]]), 0.025)
    assert _judge(_trace(_clean()), geometry=cells).failures["collision"] == pytest.approx(
        ROBOT.radius_m - 0.175, abs=1e-9
    )
    # Over the edge.
    edge = np.vstack([_line((1.0, 5.0), (7.0, 9.9)), _line((7.0, 9.9), (13.0, 5.0))[1:]])
    assert _judge(_trace(edge)).failures["exit"] == pytest.approx(ROBOT.radius_m - 0.1, abs=0.01)


def test_the_limits_are_measured_from_the_poses():
    fast = _line((1.0, 5.0), (13.0, 5.0), speed=1.7)
    v = _judge(_trace(fast))
    assert v.failures["s10_wheel"] == pytest.approx(1.7 / 1.6, rel=1e-3)
    assert "s10_wheel" not in _judge(_trace(_line((1.0, 5.0), (13.0, 5.0), speed=1.62))).failures
    # A turn of radius 0.5 m at 1.3 m/s: v|ω| = 3.38 m/s² > 1.02 × 3.
    a = np.linspace(0.0, np.pi, int(np.pi * 0.5 / (1.3 * DT)))
    turn = np.column_stack([7.0 + 0.5 * np.sin(a), 5.5 - 0.5 * np.cos(a)])
    path = np.vstack([_line((1.0, 5.0), (7.0, 5.0)), turn[1:], _line((7.0, 6.0), (1.0, 6.0))[1:]])
    v = _judge(_trace(path), free=False)
    assert v.failures["s10_centrifugal"] == pytest.approx(1.3**2 / 0.5 / 3.0, rel=0.03)


def test_the_curve_must_pass_through_the_robot():
    assert _judge(_trace(_clean(), curve_offset=1e-12)).failures == {}
    v = _judge(_trace(_clean(), curve_offset=1e-6))
    assert v.failures["s10_curve"] == pytest.approx(1e-6, rel=1e-3)
    # A segment bent hard by eq. (7) (free-kin-0121, tick 1752), through the robot at t = 0.8253,
    # where the distance has another local minimum 9.6 mm off at t = 0.896: still passes.
    trace = _trace(_clean())
    bent = np.array([[0.7135, -2.4416], [0.7622, -1.6429], [-0.3055, 0.5763], [0.0848, -0.1219]])
    t = 0.8252984598673931
    w = np.array([(1 - t) ** 3, 3 * t * (1 - t) ** 2, 3 * t**2 * (1 - t), t**3])
    at = w @ bent
    trace.curve[:, 0] = bent[None] + (trace.poses[:-1, 0, :2] - at)[:, None, :]
    assert "s10_curve" not in _judge(trace).failures


def test_a_late_arrival_is_caught_without_obstacles_only():
    slow = _line((1.0, 5.0), (13.0, 5.0), speed=0.3)
    assert _judge(_trace(slow)).failures["late"] > 2.0
    assert "late" not in _judge(_trace(slow), free=False).failures
