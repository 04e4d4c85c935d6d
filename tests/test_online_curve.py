"""online/curve: compiled and interpreted agree, and both match the NumPy rule in arclength/bezier and the
interpreted segment_lengths."""

from __future__ import annotations

from types import ModuleType

import numpy as np
import pytest

from fingerdrive.online import curve as compiled
from fingerdrive.planning import arclength, bezier
from online_interpreted import load

interpreted = load("curve")
ENGINES = [compiled, interpreted]


@pytest.fixture(scope="module")
def segments() -> np.ndarray:
    """A path of six joined segments with varied, some sharp, turns: (6, 4, 2)."""
    rng = np.random.default_rng(7)
    out = np.empty((6, 4, 2))
    start = np.zeros(2)
    for k in range(6):
        pts = start + np.cumsum(rng.normal(0.0, 0.8, size=(4, 2)), axis=0)
        pts[0] = start
        out[k] = pts
        start = pts[3]
    return out


def test_compiled_is_compiled() -> None:
    assert compiled.__file__.endswith((".so", ".pyd")), "build the extension first (setup.py build_ext)"
    assert not interpreted.__file__.endswith((".so", ".pyd"))


def test_bezier_matches_numpy(segments: np.ndarray) -> None:
    flat = segments.ravel()
    for k in range(segments.shape[0]):
        for t in (0.0, 0.13, 0.5, 0.87, 1.0):
            want = (
                bezier.evaluate(segments, k, t),
                bezier.derivative(segments, k, t),
                bezier.second_derivative(segments, k, t),
            )
            results = [m.py_bz(flat, 8 * k, t) for m in ENGINES]
            assert results[0] == results[1]
            for got, ref in zip(results[0], want, strict=True):
                np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)


def _simpson_length(segments: np.ndarray, k: int, a: float, b: float, n: int = 4000) -> float:
    """|p'| integrated by Simpson's rule on n intervals: a check independent of the engine's rule."""
    t = np.linspace(a, b, n + 1)
    d = bezier.derivative(segments, np.full(t.size, k), t)
    speed = np.hypot(d[:, 0], d[:, 1])
    return float(
        (b - a) / (3 * n) * (speed[0] + speed[-1] + 4 * speed[1:-1:2].sum() + 2 * speed[2:-1:2].sum())
    )


def test_partial_length_compiled_and_interpreted_agree_and_measure_the_length(segments: np.ndarray) -> None:
    flat = segments.ravel()
    for k in range(segments.shape[0]):
        for a, b, sub in ((0.0, 1.0, 8), (0.2, 0.7, 4), (0.31, 0.32, 1), (0.9, 1.0, 8)):
            got = [m.py_partial_length(flat, 8 * k, a, b, sub) for m in ENGINES]
            assert got[0] == got[1]
            assert got[0] == pytest.approx(_simpson_length(segments, k, a, b), rel=1e-4, abs=1e-12)


def test_segment_lengths_match_interpreted_and_simpson(segments: np.ndarray) -> None:
    # A near-cusp segment makes the refinement run several doublings.
    segs = np.concatenate([segments, [[[0.0, 0.0], [1.0, 1.0], [0.0, 1.0], [1.0, 0.0]]]])
    outs = []
    for m in ENGINES:
        outs.append(np.empty(segs.shape[0]))
        m.segment_lengths(segs, outs[-1], 1e-10, 8, 1024)
    np.testing.assert_array_equal(outs[0], outs[1])
    want = [_simpson_length(segs, k, 0.0, 1.0, 200_000) for k in range(segs.shape[0])]
    np.testing.assert_allclose(outs[0], want, rtol=1e-9)


@pytest.mark.parametrize("engine", ENGINES, ids=["compiled", "interpreted"])
def test_segment_lengths_rejects_bad_buffers(engine: ModuleType, segments: np.ndarray) -> None:
    out = np.empty(segments.shape[0])
    with pytest.raises(ValueError, match="segments must be a C-contiguous float64"):
        engine.segment_lengths(segments.astype(np.float32), out, 1e-10, 8, 1024)
    with pytest.raises(ValueError, match="segments must be a C-contiguous float64"):
        engine.segment_lengths(np.asfortranarray(segments.reshape(-1, 8)), out, 1e-10, 8, 1024)
    with pytest.raises(ValueError, match=r"segments must be \(K, 4, 2\)"):
        engine.segment_lengths(segments.ravel()[:-2], out, 1e-10, 8, 1024)
    with pytest.raises(ValueError, match="out must have 6 items"):
        engine.segment_lengths(segments, np.empty(5), 1e-10, 8, 1024)
    with pytest.raises(ValueError, match="out must be a C-contiguous float64"):
        engine.segment_lengths(segments, np.empty(6, dtype=np.int64), 1e-10, 8, 1024)
    readonly = np.empty(6)
    readonly.flags.writeable = False
    with pytest.raises(ValueError, match="out must be writable"):
        engine.segment_lengths(segments, readonly, 1e-10, 8, 1024)
    with pytest.raises(TypeError):
        engine.segment_lengths([1.0] * 8, out, 1e-10, 8, 1024)


def test_rk4_and_corrected_step_agree_and_the_corrected_step_travels_ds(segments: np.ndarray) -> None:
    flat = segments.ravel()
    for k in range(segments.shape[0]):
        for t, ds in ((0.0, 0.015), (0.4, 0.05), (0.7, 0.2)):
            got = [m.py_rk4_step(flat, 8 * k, t, ds) for m in ENGINES]
            assert got[0] == got[1]
            got = [m.py_corrected_step(flat, 8 * k, t, ds) for m in ENGINES]
            assert got[0] == got[1]
            if got[0] < 1.0:
                assert _simpson_length(segments, k, t, got[0]) == pytest.approx(ds, rel=1e-4)


def test_advance_agrees_and_travels_ds(segments: np.ndarray) -> None:
    # A second robot's block behind the first: offsets index into one shared array.
    both = np.concatenate([segments[::-1], segments])
    flat = both.ravel()
    o = 8 * segments.shape[0]
    last = segments.shape[0] - 1
    total = float(arclength.segment_lengths(segments).sum())
    for k, t, ds in (
        (0, 0.0, 0.015),
        (0, 0.9, 0.5),
        (2, 0.3, 3.0),
        (4, 0.5, total),
        (5, 0.99, 0.1),
        (1, 0.2, -1),
    ):
        got = [m.py_advance(flat, o, k, t, ds, last) for m in ENGINES]
        assert got[0] == got[1]
        at_end, kk, tt = got[0]
        lengths = arclength.segment_lengths(segments)
        travelled = (
            _simpson_length(segments, k, t, 1.0)
            + lengths[k + 1 : kk].sum()
            + _simpson_length(segments, kk, 0.0, tt)
            if kk > k
            else _simpson_length(segments, k, t, tt)
        )
        left = lengths[k:].sum() - _simpson_length(segments, k, 0.0, t)
        assert travelled == pytest.approx(max(min(ds, left), 0.0), rel=1e-6, abs=1e-9)
        assert bool(at_end) == (ds >= left)


def test_nearest_ahead_compiled_and_interpreted_agree(segments: np.ndarray) -> None:
    flat = segments.ravel()
    rng = np.random.default_rng(3)
    for k in range(segments.shape[0]):
        for t in (0.0, 0.25, 0.6):
            p = bezier.evaluate(segments, k, min(t + 0.1, 1.0)) + rng.normal(0.0, 0.2, 2)
            got = [m.py_nearest_ahead(flat, 8 * k, t, p[0], p[1]) for m in ENGINES]
            assert got[0] == got[1]
            assert t <= got[0] <= 1.0
