"""Distance along a PCBC: lengths by Gauss–Legendre quadrature, the paper's RK4 advance of ``t`` by a
distance (eqs. 4–5, spec §5), and projection of points onto the path.

The parameter ``t`` of a Bezier segment is not distance. The paper integrates ``dt/ds = 1 / |p'(t)|``
with fourth-order Runge–Kutta in the distance the robot advanced, so the follower always knows where
on the curve it is, whatever the speed. All functions are vectorised over many ``(k, t)`` pairs: one
call advances a whole fleet.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fingerdrive import _check
from fingerdrive._check import FloatArray
from fingerdrive.errors import PathError
from fingerdrive.online.curve import py_s_min_m as _s_min_m
from fingerdrive.online.curve import segment_lengths as _compiled_lengths
from fingerdrive.planning.bezier import derivative, evaluate, second_derivative

__all__ = [
    "S_MIN_M",
    "advance",
    "cumulative_lengths",
    "nearest_ahead",
    "partial_length",
    "project",
    "rk4_step",
    "segment_lengths",
]

IntArray = NDArray[np.intp]

#: Guard on ``|p'(t)|``, m per unit t, for the RK4 step (spec §5.2): avoids dividing by zero at a
#: cusp. With the heading handles of ``bezier`` the speed is positive everywhere on real routes. The
#: engine's (``online.curve.S_MIN_M``), written there once.
S_MIN_M: float = _s_min_m()

# Composite five-point Gauss–Legendre (online.curve): |p'| is the root of a quartic; segment_lengths
# refines until two estimates agree to 1e-10, which the tests check against a 200,000-interval Simpson
# rule at 1e-9 on hypothesis-found worst cases.
_SUBINTERVALS = 8
_MAX_SUBINTERVALS = 1024
_LENGTH_RTOL = 1e-10


def _flat(segments: FloatArray) -> FloatArray:
    return np.ascontiguousarray(segments, dtype=np.float64).reshape(-1)


def partial_length(
    segments: FloatArray, k: object, t0: object, t1: object, *, subintervals: int = _SUBINTERVALS
) -> FloatArray:
    """Arc length of segment ``k`` from ``t0`` to ``t1``, m (composite 5-point Gauss–Legendre), element by
    element: the on-line engine's rule (:func:`fingerdrive.online.curve.partial_length`).

    ``subintervals`` (default 8) suits whole segments; short pieces, such as the steps between
    speed-profile samples, are exact enough with 1.
    """
    from fingerdrive.online.curve import py_partial_length

    flat = _flat(segments)
    kk, a, b = np.broadcast_arrays(
        np.asarray(k, dtype=np.intp), np.asarray(t0, dtype=np.float64), np.asarray(t1, dtype=np.float64)
    )
    rows = zip(kk.flat, a.flat, b.flat, strict=True)
    out = np.array(
        [py_partial_length(flat, 8 * int(q), float(x), float(y), subintervals) for q, x, y in rows]
    )
    return out.reshape(kk.shape)


def segment_lengths(segments: FloatArray) -> FloatArray:
    """Length of every segment, m, ``(K,)``.

    Sub-intervals double on the segments where two successive estimates differ by more than 1e-10
    relative: a dip of the speed towards zero puts a singularity of ``|p'|`` near the real axis
    and slows any fixed rule, and only those segments pay for the refinement. The loop is compiled
    (``fingerdrive.online.curve.segment_lengths``).
    """
    segs = np.ascontiguousarray(segments, dtype=np.float64)
    if segs.ndim != 3 or segs.shape[1:] != (4, 2):
        raise PathError(f"segments must have shape (K, 4, 2), got {segs.shape}")
    out = np.empty(segs.shape[0])
    _compiled_lengths(segs, out, _LENGTH_RTOL, _SUBINTERVALS, _MAX_SUBINTERVALS)
    return out


def cumulative_lengths(segments: FloatArray) -> FloatArray:
    """Arc length at the start of each segment and at the end, m, ``(K + 1,)``; the last is the total."""
    return np.concatenate([[0.0], np.cumsum(segment_lengths(segments))])


def rk4_step(segments: FloatArray, k: object, t: object, ds: object) -> FloatArray:
    """One RK4 step of ``dt/ds = 1 / max(|p'(t)|, S_MIN_M)`` over distance ``ds`` (eq. 5), element by
    element: the on-line engine's rule (:func:`fingerdrive.online.curve.rk4_step`).

    The paper prints the first and last stages; the middle ones are the standard half steps. The
    step may leave ``[0, 1]``: the cubic is a polynomial, and :func:`advance` handles segment ends.
    """
    from fingerdrive.online.curve import py_rk4_step

    flat = _flat(segments)
    kk, tt, h = np.broadcast_arrays(
        np.asarray(k, dtype=np.intp), np.asarray(t, dtype=np.float64), np.asarray(ds, dtype=np.float64)
    )
    out = np.array(
        [
            py_rk4_step(flat, 8 * int(q), float(x), float(d))
            for q, x, d in zip(kk.flat, tt.flat, h.flat, strict=True)
        ]
    )
    return out.reshape(kk.shape)


def advance(
    segments: FloatArray, k: object, t: object, ds: object, last: object
) -> tuple[IntArray, FloatArray, NDArray[np.bool_]]:
    """Advance each ``(k, t)`` by a distance ``ds >= 0`` m along the path, crossing segment ends: the
    on-line engine's rule (:func:`fingerdrive.online.curve.advance`: the RK4 step of eq. 5, then Newton
    on the quadrature length), robot by robot.

    Args:
        segments: ``(S, 4, 2)`` control points; several robots' paths may share one array.
        k, t: Current segment index and parameter, one per robot.
        ds: Distance to advance, m (negative values are treated as 0).
        last: Index of each robot's final segment.

    Returns:
        ``(k, t, at_end)``: the new position and whether the end of the final segment was reached
        (then ``t == 1``). The remaining length of the segment is measured by quadrature (spec §5.5):
        a step longer than it carries the distance left over into the next segment exactly, so short
        segments are crossed in one call.
    """
    from fingerdrive.online.curve import py_advance

    flat = _flat(segments)
    kk = np.array(k, dtype=np.intp, ndmin=1)
    tt = np.array(t, dtype=np.float64, ndmin=1)
    left = np.broadcast_to(np.maximum(np.array(ds, dtype=np.float64, ndmin=1), 0.0), kk.shape)
    lst = np.broadcast_to(np.asarray(last, dtype=np.intp), kk.shape)
    at_end = np.zeros(kk.shape, dtype=bool)
    for i in range(kk.size):
        at_end[i], kk[i], tt[i] = py_advance(flat, 0, int(kk[i]), float(tt[i]), float(left[i]), int(lst[i]))
    return kk, tt, at_end


def nearest_ahead(segments: FloatArray, t: FloatArray, points: FloatArray) -> FloatArray:
    """The parameter of the point of each segment ``(n, 4, 2)`` nearest each point ``(n, 2)`` ahead of
    ``t``: the first local minimum of the distance on ``[t, 1]``, bracketed on even steps of the
    parameter and refined by guarded Newton steps (the on-line engine's rule,
    :func:`fingerdrive.online.curve.nearest_ahead`, which the tracker's ``catch_up`` uses).

    Started where the last tick left it, it follows the nearest point as it moves and cannot jump to a
    far part of a segment that comes back near the point (as ``project``'s table could), nor overshoot
    to the segment's end as unguarded Newton steps can on a long, unevenly parametrised segment.
    """
    from fingerdrive.online.curve import py_nearest_ahead

    segs = np.ascontiguousarray(segments, dtype=np.float64).reshape(-1, 8)
    ts = np.asarray(t, dtype=np.float64)
    pts = np.asarray(points, dtype=np.float64)
    rows = range(len(segs))
    return np.array(
        [py_nearest_ahead(segs[i], 0, float(ts[i]), float(pts[i, 0]), float(pts[i, 1])) for i in rows]
    )


def project(
    segments: FloatArray, points: object, *, k_first: int = 0, k_last: int | None = None, samples: int = 32
) -> tuple[IntArray, FloatArray, FloatArray]:
    """Nearest point of segments ``k_first..k_last`` to each point (spec §5.6).

    A lookup table of ``samples`` parameters per segment picks the start, Newton on
    ``g(t) = (p(t) - P) · p'(t)`` refines it, clamped to ``[0, 1]``. Restrict the window to the
    current and next segment to keep a follower from jumping across a self-intersecting route.

    Returns:
        ``(k, t, distance_m)`` per point.
    """
    pts = _check.points("points", points, min_rows=1)
    last = segments.shape[0] - 1 if k_last is None else k_last
    ks = np.arange(k_first, last + 1)
    ts = np.linspace(0.0, 1.0, samples)
    kg = np.repeat(ks, samples)
    tg = np.tile(ts, ks.size)
    table = evaluate(segments, kg, tg)  # (G, 2)
    d2 = ((pts[:, None, :] - table[None, :, :]) ** 2).sum(axis=-1)
    best = np.argmin(d2, axis=1)
    k = kg[best]
    t = tg[best].copy()
    for _ in range(8):
        p = evaluate(segments, k, t)
        d1 = derivative(segments, k, t)
        dd = second_derivative(segments, k, t)
        r = p - pts
        g = (r * d1).sum(axis=1)
        gp = (d1 * d1).sum(axis=1) + (r * dd).sum(axis=1)
        step = np.where(gp > 0, g / np.where(gp > 0, gp, 1.0), 0.0)
        t = np.clip(t - step, 0.0, 1.0)
    dist = np.hypot(*(evaluate(segments, k, t) - pts).T)
    return k.astype(np.intp), t, dist
