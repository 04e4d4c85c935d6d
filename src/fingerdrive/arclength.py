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

from . import _check
from ._check import FloatArray
from .bezier import derivative, evaluate, power_coefficients, second_derivative

__all__ = [
    "S_MIN_M",
    "advance",
    "cumulative_lengths",
    "partial_length",
    "project",
    "rk4_step",
    "segment_lengths",
]

IntArray = NDArray[np.intp]

#: Guard on ``|p'(t)|``, m per unit t, for the RK4 step (spec §5.2): avoids dividing by zero at a
#: cusp. With the heading handles of ``bezier`` the speed is positive everywhere on real routes.
S_MIN_M = 1e-6

# Five-point Gauss–Legendre on [0, 1]; composite over sub-intervals (exact for polynomials of degree 9
# per sub-interval; |p'| is the root of a quartic, and 8 sub-intervals bring a hairpin segment to
# better than 1e-9 relative, checked against a 2,000-interval Simpson rule in the tests).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(5)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W
_SUBINTERVALS = 8


def _speed(segments: FloatArray, k: object, t: object) -> FloatArray:
    d = derivative(segments, k, t)
    out: FloatArray = np.hypot(d[..., 0], d[..., 1])
    return out


def partial_length(
    segments: FloatArray, k: object, t0: object, t1: object, *, subintervals: int = _SUBINTERVALS
) -> FloatArray:
    """Arc length of segment ``k`` from ``t0`` to ``t1``, m (composite 5-point Gauss–Legendre).

    ``subintervals`` (default 8) suits whole segments; short pieces, such as the steps between
    speed-profile samples, are exact enough with 1.
    """
    kk = np.asarray(k, dtype=np.intp)
    a = np.asarray(t0, dtype=np.float64)
    b = np.asarray(t1, dtype=np.float64)
    kk, a, b = np.broadcast_arrays(kk, a, b)
    h = (b - a) / subintervals
    offsets = (np.arange(subintervals)[:, None] + _GL_X[None, :]).ravel()
    nodes = a[..., None] + h[..., None] * offsets
    # p'(t) = 3 A t² + 2 B t + C with eq. (2)'s coefficients, gathered once per piece, not per node.
    ca, cb, cc, _ = power_coefficients(segments)
    A, B, C = 3.0 * ca[kk][..., None, :], 2.0 * cb[kk][..., None, :], cc[kk][..., None, :]
    tn = nodes[..., None]
    d = (A * tn + B) * tn + C
    speed = np.hypot(d[..., 0], d[..., 1])
    out: FloatArray = (speed @ np.tile(_GL_W, subintervals)) * h
    return out


def segment_lengths(segments: FloatArray) -> FloatArray:
    """Length of every segment, m, ``(K,)``."""
    k = np.arange(segments.shape[0])
    return partial_length(segments, k, np.zeros(k.size), np.ones(k.size))


def cumulative_lengths(segments: FloatArray) -> FloatArray:
    """Arc length at the start of each segment and at the end, m, ``(K + 1,)``; the last is the total."""
    return np.concatenate([[0.0], np.cumsum(segment_lengths(segments))])


def rk4_step(segments: FloatArray, k: object, t: object, ds: object) -> FloatArray:
    """One RK4 step of ``dt/ds = 1 / max(|p'(t)|, S_MIN_M)`` over distance ``ds`` (eq. 5).

    The paper prints the first and last stages; the middle ones are the standard half steps. The
    step may leave ``[0, 1]``: the cubic is a polynomial, and :func:`advance` handles segment ends.
    """
    tt = np.asarray(t, dtype=np.float64)
    h = np.asarray(ds, dtype=np.float64)

    def f(x: FloatArray) -> FloatArray:
        out: FloatArray = 1.0 / np.maximum(_speed(segments, k, x), S_MIN_M)
        return out

    f1 = f(tt)
    f2 = f(tt + 0.5 * h * f1)
    f3 = f(tt + 0.5 * h * f2)
    f4 = f(tt + h * f3)
    out: FloatArray = tt + h * (f1 + 2.0 * f2 + 2.0 * f3 + f4) / 6.0
    return out


def advance(
    segments: FloatArray, k: object, t: object, ds: object, last: object
) -> tuple[IntArray, FloatArray, NDArray[np.bool_]]:
    """Advance each ``(k, t)`` by a distance ``ds >= 0`` m along the path, crossing segment ends.

    Args:
        segments: ``(S, 4, 2)`` control points; several robots' paths may share one array.
        k, t: Current segment index and parameter, one per robot.
        ds: Distance to advance, m (negative values are treated as 0).
        last: Index of each robot's final segment.

    Returns:
        ``(k, t, at_end)``: the new position and whether the end of the final segment was reached
        (then ``t == 1``). Where a step crosses ``t = 1``, the distance left over is carried into the
        next segment exactly (the remaining length is measured by quadrature), so short segments are
        crossed in one call.
    """
    kk = np.array(k, dtype=np.intp, ndmin=1)
    tt = np.array(t, dtype=np.float64, ndmin=1)
    left = np.maximum(np.array(ds, dtype=np.float64, ndmin=1), 0.0)
    lst = np.broadcast_to(np.asarray(last, dtype=np.intp), kk.shape)
    at_end = np.zeros(kk.shape, dtype=bool)
    active = left > 0
    # Each pass either finishes a robot inside a segment or moves it to the next one, so the number of
    # passes is bounded by the number of segments crossed in this call (one or two at robot speeds).
    while active.any():
        idx = np.flatnonzero(active)
        t_next = rk4_step(segments, kk[idx], tt[idx], left[idx])
        inside = t_next < 1.0
        done = idx[inside]
        tt[done] = t_next[inside]
        active[done] = False
        cross = idx[~inside]
        if cross.size == 0:
            break
        remaining = partial_length(segments, kk[cross], tt[cross], np.ones(cross.size))
        left[cross] = np.maximum(left[cross] - remaining, 0.0)
        final = kk[cross] >= lst[cross]
        ends = cross[final]
        tt[ends] = 1.0
        at_end[ends] = True
        active[ends] = False
        moving = cross[~final]
        kk[moving] += 1
        tt[moving] = 0.0
        active[moving] = left[moving] > 0
    return kk, tt, at_end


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
