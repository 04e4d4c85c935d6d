import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from fingerdrive.errors import PathError
from fingerdrive.planning.arclength import (
    advance,
    cumulative_lengths,
    nearest_ahead,
    partial_length,
    project,
    rk4_step,
    segment_lengths,
)
from fingerdrive.planning.bezier import control_points, curvature, derivative, evaluate

waypoint_sets = arrays(np.float64, st.tuples(st.integers(2, 10), st.just(2)), elements=st.floats(-20, 20))


def simpson_length(seg, k, n=2000):
    t = np.linspace(0, 1, n + 1)
    s = np.hypot(*derivative(seg, np.full(n + 1, k), t).T)
    return (1 / (3 * n)) * (s[0] + s[-1] + 4 * s[1:-1:2].sum() + 2 * s[2:-1:2].sum())


@given(waypoint_sets)
def test_lengths_match_an_independent_quadrature(w):
    assume((np.hypot(*np.diff(w, axis=0).T) > 0.05).all())
    seg = control_points(w)
    ref = np.array([simpson_length(seg, k) for k in range(len(seg))])
    assert np.allclose(segment_lengths(seg), ref, rtol=1e-6)
    cum = cumulative_lengths(seg)
    assert (np.diff(cum) > 0).all()


# advance() corrects each RK4 step by Newton on the quadrature length; what remains on routes whose
# speed dips (hairpins) is the fixed 8-interval rule for the remaining length, ~1e-4 relative
# (hypothesis-found, [[1, 0], [8, 0], [0, 0]]). Smooth routes are checked at 1e-7 below.
RK4_RTOL_ANY_ROUTE = 1e-3


@settings(max_examples=30)
@given(waypoint_sets, st.floats(0.008, 0.04))
def test_rk4_advance_tracks_arc_length(w, ds):
    """Summing RK4 steps of Δs reproduces the quadrature length (spec §5.4), and t is monotone."""
    assume((np.hypot(*np.diff(w, axis=0).T) > 0.5).all())
    seg = control_points(w)
    total = cumulative_lengths(seg)[-1]
    ds = max(ds, total / 800)  # at most 800 steps: a 200 m route at 8 mm would take minutes
    k, t = np.array([0]), np.array([0.0])
    travelled, steps, prev = 0.0, 0, (0, 0.0)
    while True:
        k, t, end = advance(seg, k, t, np.array([ds]), len(seg) - 1)
        assert (int(k[0]), float(t[0])) >= prev
        prev = (int(k[0]), float(t[0]))
        steps += 1
        if end[0]:
            break
        travelled += ds
    # The last step is partial: the total lies within one step of steps * ds.
    assert travelled <= total * (1 + RK4_RTOL_ANY_ROUTE)
    assert total <= (travelled + ds) * (1 + RK4_RTOL_ANY_ROUTE)
    # Measured exactly: the length up to the current point after n steps equals n * ds.
    k, t = np.array([0]), np.array([0.0])
    n = int(0.5 * total / ds)
    for _ in range(n):
        k, t, _ = advance(seg, k, t, np.array([ds]), len(seg) - 1)
    done = cumulative_lengths(seg)[k[0]] + partial_length(seg, k, np.zeros(1), t)[0]
    assert abs(done - n * ds) <= RK4_RTOL_ANY_ROUTE * max(1.0, n * ds)


def test_rk4_on_a_smooth_route_is_accurate_to_1e_7():
    w = np.array([[0, 0], [4, 1], [8, -1], [12, 2], [16, 0.0]])
    seg = control_points(w, start_heading_rad=0.2)
    k, t, ds = np.array([0]), np.array([0.0]), 0.015
    n = int(cumulative_lengths(seg)[-1] / ds) - 1
    for _ in range(n):
        k, t, _ = advance(seg, k, t, np.array([ds]), len(seg) - 1)
    done = cumulative_lengths(seg)[k[0]] + partial_length(seg, k, np.zeros(1), t)[0]
    assert abs(done - n * ds) <= 1e-7 * n * ds


@pytest.mark.parametrize(
    ("w", "heading"),
    [  # Speed dips found by hypothesis: |p'| falls to ~0.12-0.15 of a ~1.5 mean.
        ([[1.0, 0.0], [0.0, 0.0]], 0.3),
        ([[0.0, 4.0], [-1.0, -1.0], [-1.0, 0.0]], None),
    ],
)
def test_length_of_segments_whose_speed_dips(w, heading):
    seg = control_points(np.array(w), start_heading_rad=heading)
    ref = np.array([simpson_length(seg, k, n=200_000) for k in range(len(seg))])
    assert np.allclose(segment_lengths(seg), ref, rtol=1e-9, atol=0)


def test_rk4_step_straight_line_is_exact():
    seg = control_points(np.array([[0, 0], [10, 0.0]]))
    t = rk4_step(seg, 0, 0.2, 1.0)
    assert np.isclose(evaluate(seg, 0, t)[0], 3.0)


def test_advance_crosses_several_short_segments_in_one_call():
    w = np.c_[np.linspace(0, 1, 11), np.zeros(11)]
    seg = control_points(w)
    k, t, end = advance(seg, np.array([0]), np.array([0.0]), np.array([0.35]), 9)
    assert k[0] == 3 and np.isclose(t[0], 0.5) and not end[0]
    k, t, end = advance(seg, k, t, np.array([5.0]), 9)
    assert end[0] and t[0] == 1.0 and k[0] == 9


def test_advance_is_vectorised_over_robots_with_their_own_paths():
    a = control_points(np.array([[0, 0], [1, 0], [2, 0.0]]))
    b = control_points(np.array([[0, 5], [0, 7.0]]))
    seg = np.concatenate([a, b])
    k, t, end = advance(seg, np.array([0, 2]), np.array([0.0, 0.0]), np.array([1.5, 3.0]), np.array([1, 2]))
    assert k.tolist() == [1, 2] and np.isclose(t[0], 0.5) and end.tolist() == [False, True]
    k2, t2, _ = advance(seg, np.array([0]), np.array([0.3]), np.array([-1.0]), 1)
    assert k2[0] == 0 and t2[0] == 0.3


def test_project_recovers_points_on_the_curve(rng):
    seg = control_points(np.array([[0, 0], [3, 2], [6, -1], [9, 1.0]]))
    k = rng.integers(0, 3, 40)
    t = rng.random(40)
    p = evaluate(seg, k, t)
    pk, pt, d = project(seg, p)
    assert np.allclose(d, 0.0, atol=1e-9)
    assert np.allclose(evaluate(seg, pk, pt), p, atol=1e-9)
    off = p + np.array([0.0, 0.05])
    assert (project(seg, off)[2] <= 0.05 + 1e-9).all()


def test_nearest_ahead_follows_the_foot_of_the_perpendicular_but_never_back():
    line = np.array([[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]])
    beside = np.array([[1.8, 0.7]])
    assert np.isclose(nearest_ahead(line, np.array([0.2]), beside)[0], 0.6)
    assert nearest_ahead(line, np.array([0.8]), beside)[0] == 0.8  # the point is behind t
    assert nearest_ahead(line, np.array([0.9]), np.array([[5.0, 1.0]]))[0] == 1.0


def test_nearest_ahead_does_not_jump_to_where_a_segment_comes_back():
    # A hairpin whose end comes back within 0.1 m of its start: a robot at the start stays at the start
    # (a global nearest point, as project's table finds, would be the end).
    hairpin = np.array([[[0.0, 0.0], [4.0, 0.0], [4.0, 0.1], [0.0, 0.1]]])
    near_end = np.array([[0.0, 0.09]])
    assert nearest_ahead(hairpin, np.array([0.0]), near_end)[0] < 0.01
    assert project(hairpin, near_end)[1][0] > 0.99


def test_nearest_ahead_does_not_overshoot_on_a_long_unevenly_parametrised_segment():
    """Issue 24's first item: on a nearly straight 6.9 m segment whose handles differ, three unguarded
    Newton steps from t = 0.061 ran to t = 1, 6.5 m ahead of a robot 0.48 m along it; eq. 7 then moved
    the control point onto the robot and the waypoint was skipped. The nearest point is at t = 0.138."""
    seg = np.array([[[0.0, 0.0], [0.46, -0.105], [6.332, -0.387], [6.919, 0.0]]])
    robot = np.array([[0.475, -0.038]])
    t = nearest_ahead(seg, np.array([0.0609]), robot)[0]
    dense = np.linspace(0.0609, 1.0, 20001)
    foot = dense[np.argmin(np.hypot(*(evaluate(seg, np.zeros(dense.size, dtype=np.intp), dense) - robot).T))]
    assert abs(t - foot) < (1.0 - 0.0609) / 20000 and t == pytest.approx(0.1384, abs=1e-3)


@given(
    st.floats(3.0, 7.0),
    st.floats(-1.2, 1.2),
    st.floats(-1.2, 1.2),
    st.floats(0.05, 0.34),
    st.floats(0.05, 0.34),
    st.floats(0.0, 0.2),
    st.floats(0.0, 0.05),
    st.floats(-0.6, 0.6),
    st.floats(-0.6, 0.6),
)
def test_nearest_ahead_is_the_first_local_minimum_of_the_distance_ahead(L, a0, a1, h0, h1, t0, ahead, dx, dy):
    """On planned-like segments (handles up to a third of the chord, up to 70 degrees off it) and a robot
    near the curve just ahead of t, the result is the first local minimum of the distance on [t, 1]."""
    seg = np.array(
        [
            [
                [0.0, 0.0],
                [h0 * L * np.cos(a0), h0 * L * np.sin(a0)],
                [L - h1 * L * np.cos(a1), h1 * L * np.sin(a1)],
                [L, 0.0],
            ]
        ]
    )
    k = np.zeros(1, dtype=np.intp)
    robot = evaluate(seg, k, np.array([min(t0 + ahead, 1.0)])) + np.array([[dx, dy]])
    got = nearest_ahead(seg, np.array([t0]), robot)[0]
    dense = np.linspace(t0, 1.0, 4001)
    d = np.hypot(*(evaluate(seg, np.zeros(dense.size, dtype=np.intp), dense) - robot).T)
    rising = np.flatnonzero(np.diff(d) > 0)
    first = dense[rising[0]] if rising.size else 1.0
    # Within two dense steps of it, or as near as it in distance (a flat minimum).
    near = abs(got - first) <= 2 * (1.0 - t0) / 4000
    as_near = (
        np.hypot(*(evaluate(seg, k, np.array([got])) - robot)[0])
        <= d[min(rising[0] if rising.size else -1, d.size - 1)] + 1e-9
    )
    assert t0 <= got <= 1.0
    assert near or as_near


@given(waypoint_sets, st.floats(0.05, 0.95), st.floats(-0.02, 0.02), st.floats(0.0, 0.02))
def test_nearest_ahead_finds_the_foot_of_the_perpendicular_just_ahead(w, t0, offset_m, behind_m):
    try:
        seg = control_points(w)
    except PathError:
        assume(False)
    k = np.zeros(1, dtype=np.intp)
    d1 = derivative(seg, k, np.array([t0]))
    speed = float(np.hypot(*d1[0]))
    # Well inside the centre of curvature, where the nearest point is the foot of the perpendicular.
    assume(speed > 0.5 and abs(curvature(seg, k, np.array([t0]))[0]) * 0.02 < 0.2)
    normal = np.array([-d1[0, 1], d1[0, 0]]) / speed
    point = evaluate(seg, k, np.array([t0])) + offset_m * normal
    # The point's foot on the curve is t0: from up to 2 cm behind it (a tick at 3 m/s is 1.5 cm) the three
    # Newton steps come nearer it (to a micrometre where the speed along the segment is even, as on the
    # line above; less where it dips towards a reversal), and from t0 they stay there.
    start = max(t0 - behind_m / speed, 0.0)
    out = nearest_ahead(seg[:1], np.array([start]), point)[0]
    assert start <= out and abs(out - t0) <= abs(start - t0) + 1e-12
    assert abs(nearest_ahead(seg[:1], np.array([t0]), point)[0] - t0) < 1e-9


def test_segment_lengths_refuses_a_wrong_shape():
    from fingerdrive.errors import PathError

    with pytest.raises(PathError, match="shape"):
        segment_lengths(np.zeros((3, 3, 2)))


def test_nearest_ahead_leaves_a_maximum_of_the_distance_at_t():
    """A robot on the normal at t = 0, 0.5 m off a curve that bends towards it: the distance is
    stationary there but falls ahead (to 0.4997 m at t = 0.037). The search stopped at t, where
    g = 0 (hypothesis found it)."""
    seg = np.array(
        [[[0.0, 0.0], [0.1875, 0.0], [3.0 - 0.375 * np.cos(1.0), 0.375 * np.sin(1.0)], [3.0, 0.0]]]
    )
    dense = np.linspace(0.0, 0.2, 20001)
    for dx in (0.0, 1e-14, -1e-14):  # and a rounding error off the normal either way
        robot = np.array([[dx, 0.5]])
        t = nearest_ahead(seg, np.array([0.0]), robot)[0]
        d = np.hypot(*(evaluate(seg, np.zeros(dense.size, dtype=np.intp), dense) - robot).T)
        assert t == pytest.approx(dense[np.argmin(d)], abs=1e-4) and t > 0.03
