import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from fingerdrive.errors import ParameterError, PathError
from fingerdrive.planning.waypoints import (
    StreamingExtractor,
    douglas_peucker,
    kcosine_corners,
    kcosine_values,
    segment_distances,
    significant_points,
)


def reference_sleeve(pts, eps, last_only=False):
    """The flowchart of spec §3.2 written literally, O(N·L): the oracle for the compiled kernel."""
    n = len(pts)
    if n <= 2:
        return list(range(n))
    keep, a, i = [0], 0, 2
    while i <= n - 1:
        interior = pts[i - 1 : i] if last_only else pts[a + 1 : i]
        if (segment_distances(interior, pts[a], pts[i]) > eps).any():
            keep.append(i - 1)
            a, i = i - 1, i + 1
        else:
            i += 1
    if keep[-1] != n - 1:
        keep.append(n - 1)
    return keep


coords = st.floats(-50, 50, allow_nan=False, allow_infinity=False)
point_arrays = arrays(np.float64, st.tuples(st.integers(1, 80), st.just(2)), elements=coords)
grid_arrays = arrays(
    np.float64, st.tuples(st.integers(1, 60), st.just(2)), elements=st.integers(-4, 4).map(float)
)
tolerances = st.sampled_from([0.05, 0.5, 1.0, 2**0.5, 2.0, 5.0])


def _jittery_walk(seed: int, n: int, jitter: float) -> np.ndarray:
    """Dense, noisy, slowly turning samples: long chords that back-track, as a finger's are."""
    gen = np.random.default_rng(seed)
    heading = np.cumsum(gen.normal(0.0, 0.05, n))
    steps = 0.05 * np.column_stack([np.cos(heading), np.sin(heading)])
    return np.cumsum(steps, axis=0) + gen.normal(0.0, jitter, (n, 2))


# Long enough that chords span many of the kernel's 32-point blocks.
walk_arrays = st.builds(
    _jittery_walk, st.integers(0, 2**32), st.integers(40, 600), st.sampled_from([0.0, 0.1, 0.4])
)


def polyline_distance(points, poly):
    return segment_distances(points[:, None, :], poly[None, :-1, :], poly[None, 1:, :]).min(axis=1)


@given(point_arrays | grid_arrays | walk_arrays, tolerances)
def test_matches_the_literal_flowchart(pts, eps):
    assert significant_points(pts, eps).tolist() == reference_sleeve(pts, eps)
    assert significant_points(pts, eps, mode="last_only").tolist() == reference_sleeve(
        pts, eps, last_only=True
    )


@pytest.mark.parametrize("jitter", [0.1, 0.4])
@pytest.mark.parametrize("eps", [0.5, 1.0, 2.0])
def test_block_boxes_match_the_flowchart_on_back_tracking_walks(jitter, eps):
    # Chords over many blocks whose ends back-track: the kernel's block-box shortcut decides them.
    for seed in range(25):
        pts = _jittery_walk(seed, 400, jitter)
        assert significant_points(pts, eps).tolist() == reference_sleeve(pts, eps), seed
    # Out and back along a line by just over eps: only points beyond the chord's end fail.
    for back in (0.9, 1.1, 1.25):
        out = np.linspace(0.0, 10.0, 300)
        ret = np.linspace(10.0, 10.0 - back * eps, 60)
        pts = np.column_stack([np.concatenate([out, ret]), np.zeros(360)])
        assert significant_points(pts, eps).tolist() == reference_sleeve(pts, eps), back


@given(point_arrays | grid_arrays, tolerances)
def test_subset_with_both_ends_and_dropped_points_within_tolerance(pts, eps):
    idx = significant_points(pts, eps)
    assert idx[0] == 0 and idx[-1] == len(pts) - 1
    assert (np.diff(idx) > 0).all()
    if len(idx) >= 2:
        d = polyline_distance(pts, pts[idx])
        assert d.max() <= eps * (1 + 1e-12)


@given(point_arrays | grid_arrays | walk_arrays, tolerances, st.sampled_from(["all_interior", "last_only"]))
def test_streaming_equals_batch(pts, eps, mode):
    ex = StreamingExtractor(eps, mode=mode)
    emitted = []
    for p in pts:
        emitted += ex.push(p)
    emitted += ex.finish()
    assert emitted == significant_points(pts, eps, mode=mode).tolist()
    assert ex.indices == emitted


def test_streaming_emits_waypoints_while_the_finger_moves():
    ex = StreamingExtractor(0.1)
    route = [(0, 0), (1, 0), (2, 0), (2, 1), (2, 2), (3, 2)]
    out = [ex.push(p) for p in route]
    assert out[3] == [2], "the corner is final as soon as the next point leaves the sleeve"
    with pytest.raises(PathError):
        ex.finish()
        ex.push((4, 2))


def test_hairpin_is_detected_by_segment_not_line_distance():
    # Out to x=10 and back to x=5 along the same line: a line test never fires, the segment test does.
    out = np.c_[np.linspace(0, 10, 21), np.zeros(21)]
    back = np.c_[np.linspace(9.5, 5, 10), np.zeros(10)]
    pts = np.vstack([out, back])
    idx = significant_points(pts, 0.3)
    assert 20 in idx.tolist(), "the turning point at x=10 must be kept"


def test_fewer_points_than_kcosine_on_noisy_input(rng):
    t = np.linspace(0, 4 * np.pi, 800)
    pts = np.c_[t, 2 * np.sin(t)] + rng.normal(0, 0.03, (800, 2))
    ours = significant_points(pts, 0.3)
    corners = kcosine_corners(pts, k=7, threshold=-0.85)
    assert len(ours) * 3 < len(corners)


def test_kcosine_values_straight_and_reversal():
    line = np.c_[np.arange(10.0), np.zeros(10)]
    c = kcosine_values(line, 2)
    assert np.allclose(c[2:-2], -1.0) and np.isnan(c[:2]).all()
    spike = np.array([[0, 0], [1, 0], [2, 0], [1, 0], [0, 0]], dtype=float)
    assert kcosine_values(spike, 1)[2] == pytest.approx(1.0)


def test_kcosine_finds_the_corner_of_an_l():
    pts = np.vstack([np.c_[np.arange(20.0), np.zeros(20)], np.c_[np.full(19, 19.0), np.arange(1.0, 20)]])
    for mode in ("fixed", "adaptive"):
        idx = kcosine_corners(pts, k=5, threshold=-0.5, mode=mode).tolist()
        assert idx[0] == 0 and idx[-1] == len(pts) - 1
        assert 19 in idx, mode
        assert len(idx) == 3, (mode, idx)


def test_douglas_peucker_within_tolerance(rng):
    pts = np.cumsum(rng.normal(0, 1, (300, 2)), axis=0)
    idx = douglas_peucker(pts, 1.5)
    assert polyline_distance(pts, pts[idx]).max() <= 1.5


@pytest.mark.parametrize(
    ("points", "tol", "error"),
    [
        (np.zeros((0, 2)), 1.0, PathError),
        (np.array([[0.0, np.nan], [1, 1]]), 1.0, PathError),
        (np.zeros((3, 3)), 1.0, PathError),
        (np.zeros((3, 2)), 0.0, ParameterError),
        (np.zeros((3, 2)), -1.0, ParameterError),
    ],
)
def test_bad_input_is_refused(points, tol, error):
    with pytest.raises(error):
        significant_points(points, tol)


def test_degenerate_inputs_have_defined_results():
    assert significant_points(np.zeros((5, 2)), 0.1).tolist() == [0, 4]
    assert significant_points(np.array([[1.0, 2.0]]), 0.1).tolist() == [0]
    assert douglas_peucker(np.zeros((5, 2)), 0.1).tolist() == [0, 4]
    assert kcosine_corners(np.zeros((2, 2))).tolist() == [0, 1]


def test_a_million_samples():
    t = np.linspace(0, 100, 1_000_000)
    pts = np.c_[t, np.sin(t)]
    idx = significant_points(pts, 0.05)
    assert 50 < len(idx) < 2000
    assert idx[-1] == 999_999
    assert polyline_distance(pts[::97], pts[idx]).max() <= 0.05


def test_caller_array_is_not_modified():
    pts = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, 0.0]])
    before = pts.copy()
    significant_points(pts, 0.1)
    kcosine_corners(pts)
    assert (pts == before).all()
