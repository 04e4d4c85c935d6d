import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fingerdrive.errors import ParameterError, StrokeError
from fingerdrive.planning.stroke import (
    PAPER_PAD,
    Gesture,
    GestureParams,
    OneEuro,
    Pad,
    Stroke,
    classify,
    distinct_indices,
)


def test_pad_fractions_flip_y_down_and_clip():
    s = Stroke.from_samples(PAPER_PAD, [[0.0, 0.0, 0.0], [0.06, 0.04, 0.1], [0.07, -0.01, 0.2]])
    assert s.pad_fractions().tolist() == [[0.0, 1.0], [1.0, 0.0], [1.0, 1.0]]
    assert s.clipped == 1
    up = Stroke.from_samples(Pad(width=100, height=50, y_down=False), [[25, 10, 0]])
    assert up.pad_fractions().tolist() == [[0.25, 0.2]]


def test_samples_without_time_get_zero_time():
    s = Stroke.from_samples(PAPER_PAD, [[0.01, 0.01], [0.02, 0.02]])
    assert s.samples[:, 2].tolist() == [0.0, 0.0]


@pytest.mark.parametrize(
    ("samples", "message"),
    [
        ([], "at least one sample"),
        ([[0.0, np.nan, 0.0]], "not finite"),
        ([[0.0, np.inf, 0.0]], "not finite"),
        ([[0, 0, 1.0], [0, 0, 0.5]], "must not decrease"),
        ([[0, 0, 0, 0]], "shape"),
        ([["a", 0, 0]], "numbers"),
    ],
)
def test_bad_samples(samples, message):
    with pytest.raises(StrokeError, match=message):
        Stroke.from_samples(PAPER_PAD, samples)


def test_bad_pad():
    with pytest.raises(ParameterError, match=r"pad.width must be > 0"):
        Pad(width=0, height=1)


def test_tap_and_drag():
    tap = Stroke.from_samples(PAPER_PAD, [[0.03, 0.02, 0.0], [0.0305, 0.02, 0.08]])
    assert classify(tap) is Gesture.TAP
    quick_flick = Stroke.from_samples(PAPER_PAD, [[0.01, 0.02, 0.0], [0.05, 0.02, 0.1]])
    assert classify(quick_flick) is Gesture.TAP
    drag = Stroke.from_samples(PAPER_PAD, [[0.01, 0.02, 0.0], [0.03, 0.02, 0.3], [0.05, 0.03, 0.6]])
    assert classify(drag) is Gesture.DRAG
    untimed = Stroke.from_samples(PAPER_PAD, [[0.01, 0.02], [0.05, 0.02]])
    assert classify(untimed) is Gesture.DRAG
    assert classify(drag, GestureParams(tap_max_duration_s=1.0)) is Gesture.TAP


def test_distinct_indices_drops_repeats_only():
    pts = np.array([[0, 0], [0, 0], [1, 0], [1, 0], [1, 0], [0, 0]], dtype=float)
    assert distinct_indices(pts).tolist() == [0, 2, 5]
    assert distinct_indices(np.zeros((0, 2))).tolist() == []


def _line_stroke(
    speed_ph_s: float, jitter_ph: float, length_ph: float = 0.5, rate_hz: float = 120.0
) -> Stroke:
    """A straight stroke along u at ``speed_ph_s`` pad heights a second, with white jitter."""
    rng = np.random.default_rng(0)
    t = np.arange(0.0, length_ph / speed_ph_s, 1.0 / rate_hz)
    u = 0.1 + speed_ph_s * t
    uv = np.column_stack([u, np.full_like(u, 0.5)]) + rng.normal(0.0, jitter_ph, (t.size, 2))
    pad = Pad(width=1.5, height=1.0, y_down=False)
    return Stroke.from_samples(pad, np.column_stack([uv, t]))


def test_the_one_euro_filter_takes_out_the_jitter_of_a_slow_finger():
    s = _line_stroke(0.1, 0.005)
    raw = s.pad_fractions()[1:-1, 1]
    smooth = s.pad_fractions(OneEuro())[1:-1, 1]
    # The jitter across the line, pad heights: a third of the raw at most.
    assert np.std(smooth - 0.5) < np.std(raw - 0.5) / 3.0


def test_the_one_euro_filter_lags_a_fast_finger_by_at_most_one_over_two_pi_beta():
    params = OneEuro()
    s = _line_stroke(3.0, 0.0, length_ph=1.3)
    fractions = s.pad_fractions(params)
    lag = (s.pad_fractions() - fractions)[:, 0] * s.pad.aspect  # pad heights
    # Once the speed estimate has caught up (its own cut-off, 1 Hz: 0.16 s); the finger starts from
    # rest in a real stroke.
    steady = lag[round(0.16 * 120) : -1]
    assert steady.max() <= 1.0 / (2.0 * np.pi * params.beta)
    assert steady.min() > 0.5 / (2.0 * np.pi * params.beta)  # it does lag, behind the finger
    np.testing.assert_allclose(fractions[[0, -1]], s.pad_fractions()[[0, -1]], atol=1e-15)


def test_the_one_euro_filter_leaves_untimed_samples_and_survives_coalesced_events():
    untimed = Stroke.from_samples(PAPER_PAD, [[0.01, 0.01], [0.02, 0.03], [0.03, 0.01], [0.04, 0.02]])
    np.testing.assert_allclose(untimed.pad_fractions(OneEuro()), untimed.pad_fractions(), atol=1e-15)
    coalesced = Stroke.from_samples(
        PAPER_PAD, [[0.01, 0.01, 0.0], [0.02, 0.01, 0.01], [0.03, 0.01, 0.01], [0.04, 0.01, 0.02]]
    )
    out = coalesced.pad_fractions(OneEuro())
    assert np.isfinite(out).all()
    assert (np.diff(out[:, 0]) > 0).all()


@settings(max_examples=60, deadline=None)
@given(
    st.integers(3, 60).flatmap(
        lambda n: st.tuples(
            st.lists(st.tuples(st.floats(-0.01, 0.07), st.floats(-0.01, 0.05)), min_size=n, max_size=n),
            st.lists(st.floats(0.0, 0.05), min_size=n - 1, max_size=n - 1),
        )
    ),
    st.floats(0.01, 100.0),
    st.floats(0.0, 1000.0),
)
def test_the_one_euro_filter_stays_inside_the_samples_and_keeps_the_ends(case, cutoff, beta):
    points, steps = case
    t = np.concatenate([[0.0], np.cumsum(steps)])
    s = Stroke.from_samples(PAPER_PAD, np.column_stack([np.array(points), t]))
    raw, out = s.pad_fractions(), s.pad_fractions(OneEuro(min_cutoff_hz=cutoff, beta=beta))
    assert out.shape == raw.shape
    # Each output is a blend of what came before it: within the samples' box, and so on the pad.
    assert (out >= raw.min(axis=0) - 1e-12).all() and (out <= raw.max(axis=0) + 1e-12).all()
    np.testing.assert_array_equal(out[[0, -1]], raw[[0, -1]])


def test_one_euro_parameters_are_validated():
    with pytest.raises(ParameterError, match="min_cutoff_hz"):
        OneEuro(min_cutoff_hz=0.0)
    with pytest.raises(ParameterError, match="beta"):
        OneEuro(beta=-1.0)
