import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from fingerdrive.errors import ParameterError, PathError
from fingerdrive.planning.bezier import (
    control_points,
    curvature,
    derivative,
    evaluate,
    power_coefficients,
    sample,
    sample_parameters,
)

waypoint_sets = arrays(np.float64, st.tuples(st.integers(2, 12), st.just(2)), elements=st.floats(-20, 20))
headings = st.none() | st.floats(-math.pi, math.pi)
methods = st.sampled_from(["tangent", "catmull_rom", "shemanarev"])


def distinct(w):
    return (np.hypot(*np.diff(w, axis=0).T) > 1e-3).all()


def unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@given(waypoint_sets, headings, headings, methods)
def test_passes_through_waypoints_with_continuous_tangent(w, h0, h1, method):
    assume(distinct(w))
    seg = control_points(w, start_heading_rad=h0, end_heading_rad=h1, method=method)
    k = np.arange(len(seg))
    assert np.allclose(evaluate(seg, k, np.zeros(len(seg))), w[:-1])
    assert np.allclose(evaluate(seg, k, np.ones(len(seg))), w[1:])
    # G1: the arriving and leaving tangents at every interior waypoint point the same way.
    arrive = derivative(seg, k[:-1], np.ones(len(seg) - 1))
    leave = derivative(seg, k[1:], np.zeros(len(seg) - 1))
    if len(seg) > 1:
        assert np.allclose(unit(arrive), unit(leave), atol=1e-9)
    if h0 is not None:
        assert np.allclose(unit(derivative(seg, 0, 0.0)), [math.cos(h0), math.sin(h0)])
    if h1 is not None:
        assert np.allclose(unit(derivative(seg, len(seg) - 1, 1.0)), [math.cos(h1), math.sin(h1)])


@given(waypoint_sets, methods)
def test_handles_respect_the_clamp(w, method):
    assume(distinct(w))
    seg = control_points(w, method=method)
    lengths = np.hypot(*np.diff(w, axis=0).T)
    assert (np.hypot(*(seg[:, 1] - seg[:, 0]).T) <= 0.5 * lengths + 1e-12).all()
    assert (np.hypot(*(seg[:, 3] - seg[:, 2]).T) <= 0.5 * lengths + 1e-12).all()


def test_power_basis_equals_bernstein():
    seg = control_points(np.array([[0, 0], [2, 1], [3, 4.0]]))
    a, b, c, p0 = power_coefficients(seg)
    t = np.linspace(0, 1, 7)
    for k in range(len(seg)):
        poly = a[k] * t[:, None] ** 3 + b[k] * t[:, None] ** 2 + c[k] * t[:, None] + p0[k]
        assert np.allclose(poly, evaluate(seg, np.full(7, k), t))


def test_straight_evenly_spaced_route_is_uniform():
    w = np.c_[np.arange(5.0), np.zeros(5)]
    seg = control_points(w)
    t = np.linspace(0, 1, 11)
    speed = np.hypot(*derivative(seg, np.full(11, 2), t).T)
    assert np.allclose(speed, 1.0)
    assert np.allclose(curvature(seg, np.full(11, 2), t), 0.0)


def test_curvature_sign_and_circle():
    # Quarter circle of radius 2 as a Bezier (kappa ~ 0.5, turning left).
    c = 0.5523 * 2
    seg = np.array([[[2, 0], [2, c], [c, 2], [0, 2]]], dtype=float)
    kap = curvature(seg, np.zeros(5, dtype=int), np.linspace(0, 1, 5))
    assert np.allclose(kap, 0.5, rtol=3e-2)  # the cubic circle approximation
    assert (curvature(seg[:, ::-1], np.zeros(5, dtype=int), np.linspace(0, 1, 5)) < 0).all()


def test_hairpin_turns_round_without_a_cusp():
    w = np.array([[0, 0], [5, 0], [0, 0.0]])
    seg = control_points(w)
    t = np.linspace(0, 1, 200)
    for k in (0, 1):
        assert np.hypot(*derivative(seg, np.full(200, k), t).T).min() > 0.1


def test_start_heading_opposite_the_route_loops_behind():
    seg = control_points(np.array([[0, 0], [5, 0.0]]), start_heading_rad=math.pi)
    assert evaluate(seg, 0, 0.1)[0] < 0


@pytest.mark.parametrize(
    ("w", "kwargs", "error"),
    [
        ([[0, 0]], {}, PathError),
        ([[0, 0], [0, 0]], {}, PathError),
        ([[0, 0], [1, np.nan]], {}, PathError),
        ([[0, 0], [1, 1]], {"method": "jensen"}, ParameterError),
        ([[0, 0], [1, 1]], {"alpha": 0}, ParameterError),
        ([[0, 0], [1, 1]], {"start_heading_rad": np.inf}, ParameterError),
    ],
)
def test_bad_input(w, kwargs, error):
    with pytest.raises(error):
        control_points(np.array(w, dtype=float), **kwargs)


def test_sampling_runs_segment_after_segment_through_both_ends():
    segs = control_points(np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 3.0], [5.0, 4.0]]), start_heading_rad=0.0)
    k, t = sample_parameters(segs.shape[0], 5)
    assert k.tolist() == [0] * 5 + [1] * 5 + [2] * 5
    assert t[:5].tolist() == [0.0, 0.25, 0.5, 0.75, 1.0] and t.shape == (15,)
    pts = sample(segs, 5)
    np.testing.assert_array_equal(pts[::5], segs[:, 0])
    np.testing.assert_array_equal(pts[4::5], segs[:, 3])
    np.testing.assert_array_equal(pts, evaluate(segs, k, t))
