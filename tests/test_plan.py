import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fingerdrive.bezier import derivative, evaluate
from fingerdrive.errors import StrokeError
from fingerdrive.mapping import Mapping, Workspace
from fingerdrive.plan import ROBOT_START, PlanParams, plan_route, plan_stroke
from fingerdrive.robot import preset
from fingerdrive.stroke import PAPER_PAD, Stroke
from fingerdrive.synthetic import SHAPES, finger_stroke
from fingerdrive.waypoints import segment_distances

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
