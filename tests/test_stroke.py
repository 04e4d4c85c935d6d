import numpy as np
import pytest

from fingerdrive.errors import ParameterError, StrokeError
from fingerdrive.planning.stroke import (
    PAPER_PAD,
    Gesture,
    GestureParams,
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
