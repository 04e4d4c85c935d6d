import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fingerdrive.errors import StrokeError
from fingerdrive.online.tracker import DYNAMIC_TRACKING, Status
from fingerdrive.planning.bezier import derivative, evaluate, sample
from fingerdrive.planning.mapping import Mapping, Workspace
from fingerdrive.planning.plan import ROBOT_START, PlanParams, plan_route, plan_stroke, without_close_pairs
from fingerdrive.planning.stroke import PAPER_PAD, OneEuro, Stroke
from fingerdrive.planning.waypoints import segment_distances, significant_points
from fingerdrive.sim.fleet import Simulator
from fingerdrive.synthetic import SHAPES, Variation, draw_template, finger_stroke
from fingerdrive.world.obstacles import World
from fingerdrive.world.robot import preset

ROBOT = preset("pioneer-2dxe")
MAPPING = Mapping(workspace=Workspace(), pad_aspect=1.5)


@given(
    st.sampled_from(sorted(SHAPES)),
    st.integers(0, 10_000),
    st.sampled_from([None, (1.0, 2.0, 0.0), (1.0, 2.0, math.pi)]),
)
def test_plan_of_a_noisy_stroke_has_every_property(shape, seed, pose):
    stroke = finger_stroke(np.random.default_rng(seed), shape=shape, n_samples=300)
    plan = plan_stroke(stroke, MAPPING, ROBOT, start_pose=pose)
    w, idx, seg = plan.waypoints_m, plan.waypoint_sample_indices, plan.segments_m
    assert len(idx) == len(w) == len(seg) + 1
    samples = idx[idx != ROBOT_START]
    assert (np.diff(samples) > 0).all()
    assert np.allclose(plan.mapped_stroke_m[samples], w[idx != ROBOT_START])
    assert samples[-1] == len(stroke) - 1
    if pose is None:
        assert idx[0] == 0
        # Every sample lies within the tolerance of the waypoint polyline.
        d = segment_distances(plan.mapped_stroke_m[:, None], w[None, :-1], w[None, 1:]).min(axis=1)
        assert d.max() <= plan.tolerance_m * (1 + 1e-12)
    else:
        assert idx[0] == ROBOT_START and np.allclose(w[0], pose[:2])
        tangent = derivative(seg, 0, 0.0)
        assert np.allclose(tangent / np.linalg.norm(tangent), [math.cos(pose[2]), math.sin(pose[2])])
    assert np.allclose(evaluate(seg, np.arange(len(seg)), np.zeros(len(seg))), w[:-1])
    assert np.isfinite(plan.profile.speed_m_s).all() and plan.length_m > 0
    assert np.abs(plan.profile.right_wheel_m_s).max() <= ROBOT.max_wheel_speed_m_s * (1 + 1e-9)


def test_tolerance_defaults_to_1_5_mm_on_the_paper_pad():
    stroke = finger_stroke(np.random.default_rng(0), n_samples=100)
    assert plan_stroke(stroke, MAPPING, ROBOT).tolerance_m == pytest.approx(0.375)
    assert plan_stroke(stroke, MAPPING, ROBOT, PlanParams(tolerance_m=0.1)).tolerance_m == 0.1


def test_join_rule():
    pts = np.c_[np.linspace(2, 8, 50), np.full(50, 3.0)]
    near = plan_route(pts, ROBOT, tolerance_m=0.2, start_pose=(2.1, 3.0, 0.0))
    assert len(near.waypoints_m) == 2 and np.allclose(near.waypoints_m[0], [2.1, 3.0])
    far = plan_route(pts, ROBOT, tolerance_m=0.2, start_pose=(0.0, 0.0, 0.0))
    assert len(far.waypoints_m) == 3 and far.waypoint_sample_indices.tolist() == [ROBOT_START, 0, 49]


def test_degenerate_routes():
    same = np.full((20, 2), 4.0)
    with pytest.raises(StrokeError, match="no extent"):
        plan_route(same, ROBOT, tolerance_m=0.2)
    go_to = plan_route(same, ROBOT, tolerance_m=0.2, start_pose=(1.0, 1.0, 0.0))
    assert go_to.waypoints_m.tolist() == [[1.0, 1.0], [4.0, 4.0]]
    with pytest.raises(StrokeError, match="ends where it starts"):
        plan_route(same, ROBOT, tolerance_m=0.2, start_pose=(4.0, 4.1, 0.0))
    with pytest.raises(StrokeError):
        plan_route(np.zeros((0, 2)), ROBOT, tolerance_m=0.2)
    with pytest.raises(StrokeError):
        plan_route([[0, 0], [1, np.nan]], ROBOT, tolerance_m=0.2)


def test_hairpin_and_closed_loop_give_finite_plans():
    out = np.c_[np.linspace(1, 10, 40), np.full(40, 5.0)]
    back = out[::-1][1:]
    for route in (
        np.vstack([out, back]),
        np.c_[5 + 3 * np.cos(np.linspace(0, 2 * np.pi, 200)), 5 + 3 * np.sin(np.linspace(0, 2 * np.pi, 200))],
    ):
        plan = plan_route(route, ROBOT, tolerance_m=0.2)
        assert np.isfinite(plan.segments_m).all() and np.isfinite(plan.profile.time_s).all()


def test_samples_outside_the_pad_are_clipped():
    s = Stroke.from_samples(PAPER_PAD, [[-0.01, 0.02, 0.0], [0.03, 0.02, 0.5], [0.08, 0.02, 1.0]])
    plan = plan_stroke(s, MAPPING, ROBOT)
    assert s.clipped == 2
    assert plan.waypoints_m[0, 0] == 0.0 and plan.waypoints_m[-1, 0] == 15.0


@pytest.mark.filterwarnings("error")
def test_huge_finite_coordinates_are_refused_without_an_overflow_warning():
    # Their sum overflows in the finiteness check (the hypothesis property below found it).
    with pytest.raises(StrokeError, match="1e"):
        plan_route([[1e308, 0.0], [1e308, 1.0]], preset("pioneer-2dxe"), tolerance_m=0.01)


hostile_values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-1e300, 1e300),
    st.floats(-1e-300, 1e-300),
    st.sampled_from([0.0, 1.0, 1.0 + 1e-15]),
)


@given(st.lists(st.tuples(hostile_values, hostile_values), min_size=0, max_size=40), st.floats(1e-9, 1e9))
def test_any_route_gives_a_finite_plan_or_a_clear_error(points, tolerance_m):
    # NaN and inf, huge and tiny coordinates, repeats and reversals: a plan whose every number is
    # finite, or a StrokeError / PathError / ParameterError; never a crash, a hang or a NaN plan.
    from fingerdrive.errors import FingerdriveError

    plan, message = None, ""
    try:
        plan = plan_route(np.array(points, dtype=np.float64).reshape(-1, 2), ROBOT, tolerance_m=tolerance_m)
    except FingerdriveError as exc:
        message = str(exc)
    if plan is None:
        assert message
        return
    assert np.isfinite(plan.segments_m).all() and np.isfinite(plan.segment_lengths_m).all()
    assert plan.waypoints_m.shape[0] >= 2


@pytest.mark.slow
def test_a_million_samples_plan_with_bounded_memory():
    import tracemalloc

    rng = np.random.default_rng(6)
    # A finger wandering for an hour and a half at 200 Hz, self-intersecting at will.
    centre, corner = np.array([7.5, 5.0]), np.array([15.0, 10.0])
    walk = np.clip(np.cumsum(rng.normal(0.0, 0.01, (1_000_000, 2)), axis=0) + centre, 0.0, corner)
    tracemalloc.start()
    plan = plan_route(walk, ROBOT, tolerance_m=0.05)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert np.isfinite(plan.segments_m).all() and len(plan.waypoints_m) > 100
    assert peak < 400 * 2**20, f"peak {peak / 2**20:.0f} MiB"  # the input alone is 16 MiB


def test_a_route_drawn_along_a_wall_is_planned_inside_the_workspace():
    """Issue 24, item 3: a triangle drawn with its base along the bottom wall gave a curve that bulged
    through the wall (and the robot looped along it). Planned ``within`` the workspace, every control
    point, and so the whole curve, keeps the robot's radius and the wall clearance off the edge, and the
    handles keep their directions (the headings at the waypoints)."""
    robot = preset("pioneer-2dxe")
    ws = Workspace()
    triangle = np.array([[3.0, 3.0], [0.6, 0.5], [5.5, 0.4], [3.0, 3.0], [2.0, 4.0]])
    loose = plan_route(triangle, robot, tolerance_m=0.01, extract=False)
    fitted = plan_route(triangle, robot, tolerance_m=0.01, extract=False, within=ws)
    inset = 0.5 * robot.body_length_m + PlanParams().wall_clearance_m
    assert loose.segments_m[..., 1].min() < inset - 0.1, "the loose curve bulges past the inset"
    curve = sample(fitted.segments_m, 200)
    assert curve[:, 1].min() >= inset - 1e-9 and curve[:, 0].min() >= inset - 1e-9
    handles = fitted.segments_m[:, 1] - fitted.segments_m[:, 0]
    loose_handles = loose.segments_m[:, 1] - loose.segments_m[:, 0]
    moved = np.linalg.norm(fitted.segments_m[:, 0] - loose.segments_m[:, 0], axis=1) < 1e-12
    cross = handles[:, 0] * loose_handles[:, 1] - handles[:, 1] * loose_handles[:, 0]
    assert np.allclose(cross[moved], 0.0, atol=1e-12), "directions kept where the waypoint stayed"


def _bow_and_hook(bow_m=0.4, hook_deg=110.0):
    """A 6 m stroke bowed ``bow_m`` to the left, ending in a 10 cm flick back at ``hook_deg``."""
    s = np.linspace(0.0, 1.0, 120)
    arc = np.column_stack([2.0 + 6.0 * s, 5.0 + bow_m * np.sin(np.pi * s)])
    a = math.radians(hook_deg)
    hook = np.array([8.0, 5.0]) + np.outer(np.linspace(0.02, 0.1, 5), [math.cos(a), math.sin(a)])
    return np.vstack([arc, hook])


def test_a_flick_at_the_end_of_a_stroke_is_not_a_segment_of_its_own():
    """Issue 24, item 4 (corpus seed free-dyn-10116): the sleeve test, run from the start, closed a
    waypoint 0.3 m before the goal, where the finger flicked as it lifted: the robot could not turn
    into that short last segment and passed the goal 4 cm off (at f2c606f). Every point from the
    waypoint before lies within the tolerance of the chord to the goal, so the flick's waypoint goes,
    and the robot stops within 2 mm of where the finger lifted."""
    route = _bow_and_hook()
    indices = significant_points(route, 0.375)
    assert indices.tolist() == [0, 114, 124]  # the greedy sleeve closes before the flick
    assert without_close_pairs(route, indices, 0.375).tolist() == [0, 124]
    # A bow wider than the tolerance keeps its waypoint: the chord would leave points out of it.
    wide = _bow_and_hook(bow_m=0.45)
    assert without_close_pairs(wide, significant_points(wide, 0.375), 0.375).size == 3
    sim = Simulator(World(Workspace()), tracker_params=DYNAMIC_TRACKING)
    sim.add_robot("r", ROBOT, (2.0, 5.0, 0.0))
    plan = sim.drive("r", route, tolerance_m=0.375)
    assert plan.waypoints_m.shape[0] == 2
    for _ in range(round(15.0 / sim.dt_s)):
        result = sim.step()
        if result.status[0] >= Status.BLOCKED and abs(sim.plant.speed_m_s[0]) < 1e-4:
            break
    assert result.status[0] == Status.GOAL_REACHED
    assert math.dist((sim.plant.x_m[0], sim.plant.y_m[0]), route[-1]) < 0.005  # 1.8 mm; 4.2 cm before


def _jittered_plans(params: PlanParams) -> list[tuple[np.ndarray, np.ndarray]]:
    """(clean, jittered) waypoints of a right square bracket, a check and a star, 20 ways each, drawn
    without jitter and with the most the corpus draws (0.35 mm on the 40 mm pad: 0.09 m here)."""
    ws = Workspace(width_m=15.0, height_m=10.0)
    robot = preset("pioneer-2dxe")
    out = []
    for name in ("right_square_bracket", "check", "star"):
        for seed in range(20):
            var = Variation.draw(np.random.default_rng(seed))
            pair = []
            for jitter in (0.0, 0.00875):
                s = draw_template(
                    np.random.default_rng(seed), name, variation=replace(var, jitter_pad=jitter)
                )
                mapping = Mapping(workspace=ws, pad_aspect=s.pad.aspect)
                pair.append(plan_stroke(s, mapping, robot, params, within=ws).waypoints_m)
            out.append((pair[0], pair[1]))
    return out


def test_jitter_where_the_finger_slows_makes_no_waypoints_centimetres_apart():
    """The sensor's jitter where the finger slows into a corner made waypoints centimetres apart, each
    a turn on the spot (corpus run circles-20108: two pairs 10 cm apart, 5.0 rad of extra turning; at
    e21c449 3 of these 60 jittered strokes had a pair nearer than 0.15 m). A waypoint nearer the next
    than the tolerance goes where the chord replacing it keeps the stroke within the tolerance
    (``plan.without_close_pairs``)."""
    plans = _jittered_plans(PlanParams())
    assert sum(int((np.hypot(*np.diff(w, axis=0).T) < 0.15).any()) for _, w in plans) == 0


def test_through_the_one_euro_filter_a_jittered_route_gets_the_waypoints_of_a_clean_one():
    plans = _jittered_plans(PlanParams(touch_filter=OneEuro()))
    clean, jittered = (sum(p[i].shape[0] for p in plans) for i in (0, 1))
    assert abs(jittered - clean) <= 0.02 * clean  # raw: 389 against 260
