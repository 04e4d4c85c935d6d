"""Piecewise cubic Bezier curves (PCBC) through waypoints (paper Sec. III.A, spec §4).

A path is a ``(K, 4, 2)`` float64 array: segment ``k`` has control points ``P0..P3`` in metres, with
``P0 = W_k`` and ``P3 = W_{k+1}``. A point on it is addressed by ``(k, t)``, ``t in [0, 1]``. Every
function here is pure and vectorised over many ``(k, t)`` pairs.

Interior control points follow the neighbour-tangent rule (the paper cites "Jensen's" method via
Bourke; its text is lost, see spec §4.2): the tangent at ``W_i`` is parallel to ``W_{i+1} - W_{i-1}``,
so the handles on both sides of every waypoint are collinear (G1). The first handle points along the
robot's start heading, the last one along the final heading when one is given (paper Sec. III.A).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from fingerdrive import _check
from fingerdrive._check import FloatArray
from fingerdrive.errors import PathError

__all__ = [
    "HandleMethod",
    "control_points",
    "curvature",
    "derivative",
    "evaluate",
    "power_coefficients",
    "sample",
    "sample_parameters",
    "second_derivative",
]

HandleMethod = Literal["tangent", "catmull_rom", "shemanarev"]
_METHODS: tuple[str, ...] = ("tangent", "catmull_rom", "shemanarev")

# Waypoints closer than this (m) are the same place: a segment between them has no direction.
COINCIDENT_M = 1e-9
# A turn whose chords' cosine is below this (about 179.9 degrees) is a reversal: the neighbour tangent
# would lie along the chords and the curve would stop at a cusp (spec §4.2 names the exact case).
_REVERSAL_COS = -1.0 + 1e-6


def _unit(v: FloatArray) -> FloatArray:
    n = np.hypot(v[..., 0], v[..., 1])[..., None]
    out: FloatArray = v / np.where(n > 0, n, 1.0)
    return out


def _heading(name: str, value: float | None) -> FloatArray | None:
    if value is None:
        return None
    h = _check.finite(name, value, "rad")
    return np.array([np.cos(h), np.sin(h)])


def control_points(
    waypoints: object,
    *,
    start_heading_rad: float | None = None,
    end_heading_rad: float | None = None,
    method: HandleMethod = "tangent",
    alpha: float = 1.0 / 3.0,
    tension: float = 1.0,
    smoothness: float = 1.0,
) -> FloatArray:
    """Control points of the PCBC through ``waypoints``.

    Args:
        waypoints: ``(K + 1, 2)`` points, m, ``K >= 1``; consecutive points must differ by more than
            1e-9 m.
        start_heading_rad: Robot heading at ``W_0`` (REP 103: counter-clockwise from +x). ``None``:
            the curve leaves along ``W_1 - W_0``. A heading opposite to the route makes the curve loop
            behind the robot first, as in the paper; nothing is reversed for you.
        end_heading_rad: Heading required at the last waypoint, or ``None`` to arrive along the last chord.
        method: Handle length rule (spec §4.2): ``tangent`` (default, ``alpha * L_i`` on a unit tangent),
            ``catmull_rom`` (``|W_{i+1} - W_{i-1}| / (6 tension)``) or ``shemanarev`` (chord-ratio split
            times ``smoothness``).
        alpha, tension, smoothness: The parameter of the chosen method.

    Every handle is clamped to half the shorter of its own and the adjacent chord, which keeps the
    curve from looping at sharp corners and on uneven spacing. At an exact reversal (a hairpin) the
    tangent is taken perpendicular to the chord, so the curve turns round in a U instead of stopping
    at a cusp; it is the limit of the rule for nearly reversed routes.

    Returns:
        ``(K, 4, 2)`` control points.

    Raises:
        PathError: fewer than two waypoints, non-finite values, or coincident consecutive waypoints.
    """
    w = _check.points("waypoints", waypoints, min_rows=2)
    _check.one_of("method", method, _METHODS)
    _check.positive("alpha", alpha)
    _check.positive("tension", tension)
    _check.positive("smoothness", smoothness)
    chords = np.diff(w, axis=0)
    lengths = np.hypot(chords[:, 0], chords[:, 1])
    if (lengths <= COINCIDENT_M).any():
        k = int(np.flatnonzero(lengths <= COINCIDENT_M)[0])
        raise PathError(
            f"waypoints {k} and {k + 1} coincide ({w[k].tolist()}): remove repeated waypoints first"
        )
    n_seg = chords.shape[0]
    # Neighbour spans W_{i+1} - W_{i-1}, with the ends mirrored (phantom W_{-1}, W_{K+1}).
    span = np.empty((n_seg + 1, 2))
    span[1:-1] = w[2:] - w[:-2]
    span[0] = 2.0 * chords[0]
    span[-1] = 2.0 * chords[-1]
    span_len = np.hypot(span[:, 0], span[:, 1])
    tangent = _unit(span)
    reversal = np.zeros(n_seg + 1, dtype=bool)
    if n_seg >= 2:
        unit_chords = chords / lengths[:, None]
        turn_cos = (unit_chords[:-1] * unit_chords[1:]).sum(axis=1)
        reversal[1:-1] = turn_cos <= _REVERSAL_COS
        if reversal.any():
            out_dir = _unit(chords[1:][reversal[1:-1]])
            tangent[1:-1][reversal[1:-1]] = np.column_stack([-out_dir[:, 1], out_dir[:, 0]])
    start = _heading("start_heading_rad", start_heading_rad)
    end = _heading("end_heading_rad", end_heading_rad)
    if start is not None:
        tangent[0] = start
    if end is not None:
        tangent[-1] = end

    prev_len = np.concatenate([lengths[:1], lengths[:-1]])  # L_{i-1}, mirrored at the start
    next_len = np.concatenate([lengths[1:], lengths[-1:]])  # L_{i+1}, mirrored at the end
    if method == "tangent":
        out_len = alpha * lengths
        in_len = alpha * lengths
    elif method == "catmull_rom":
        out_len = span_len[:-1] / (6.0 * tension)
        in_len = span_len[1:] / (6.0 * tension)
    else:
        out_len = smoothness * lengths / (prev_len + lengths) * span_len[:-1] / 2.0
        in_len = smoothness * lengths / (lengths + next_len) * span_len[1:] / 2.0
    # At a reversal the neighbour span vanishes, and with it the span-based handles: use alpha L there.
    out_len = np.where(reversal[:-1], alpha * lengths, out_len)
    in_len = np.where(reversal[1:], alpha * lengths, in_len)
    # Only interior handles have a neighbour to respect; the end handles use their own chord alone.
    out_cap = 0.5 * np.minimum(lengths, np.where(np.arange(n_seg) > 0, prev_len, lengths))
    in_cap = 0.5 * np.minimum(lengths, np.where(np.arange(n_seg) < n_seg - 1, next_len, lengths))
    out_len = np.minimum(out_len, out_cap)
    in_len = np.minimum(in_len, in_cap)

    seg = np.empty((n_seg, 4, 2))
    seg[:, 0] = w[:-1]
    seg[:, 3] = w[1:]
    seg[:, 1] = w[:-1] + out_len[:, None] * tangent[:-1]
    seg[:, 2] = w[1:] - in_len[:, None] * tangent[1:]
    return seg


def fit_inside(
    segments: FloatArray, box: tuple[float, float, float, float], floor: float = 0.1
) -> FloatArray:
    """``segments`` with each handle shortened, along its own direction, until its control point lies
    in ``box`` = ``(x0, y0, x1, y1)``, m: by the convex hull property the curve then stays in the box
    wherever its waypoints do. Directions are kept (so the headings and G1 joints are), lengths only
    shortened; a handle from a waypoint on or beyond the box's edge that points out keeps ``floor`` of
    its length (the robot starting there). A new array."""
    x0, y0, x1, y1 = box
    seg = np.array(segments, dtype=np.float64, copy=True)
    for anchor, handle in ((0, 1), (3, 2)):
        a = seg[:, anchor]
        h = seg[:, handle] - a
        scale = np.ones(seg.shape[0])
        for axis, (lo, hi) in enumerate(((x0, x1), (y0, y1))):
            d = h[:, axis]
            with np.errstate(divide="ignore", invalid="ignore"):
                room = np.where(d > 0, (hi - a[:, axis]) / d, np.where(d < 0, (lo - a[:, axis]) / d, np.inf))
            scale = np.minimum(scale, room)
        # A waypoint on or beyond the box's edge with its handle pointing out keeps ``floor`` of it.
        scale = np.where(scale > 0.0, np.minimum(scale, 1.0), floor)
        seg[:, handle] = a + scale[:, None] * h
    return seg


def power_coefficients(segments: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Coefficients of eq. (2), ``p(t) = a t^3 + b t^2 + c t + p0``, each ``(K, 2)``."""
    p0, p1, p2, p3 = segments[:, 0], segments[:, 1], segments[:, 2], segments[:, 3]
    c = 3.0 * (p1 - p0)
    b = 3.0 * (p2 - p1) - c
    a = p3 - p0 - b - c
    return a, b, c, p0


def _gather(segments: FloatArray, k: object, t: object) -> tuple[FloatArray, FloatArray]:
    kk = np.asarray(k, dtype=np.intp)
    tt = np.asarray(t, dtype=np.float64)[..., None]
    return segments[kk], tt


def sample_parameters(n_segments: int, per_segment: int) -> tuple[NDArray[np.intp], FloatArray]:
    """``(k, t)`` of ``per_segment`` evenly spaced parameters on each of ``n_segments`` segments, both
    ends included, segment after segment: the grid paths are drawn and sent on."""
    k = np.repeat(np.arange(n_segments), per_segment)
    t: FloatArray = np.tile(np.linspace(0.0, 1.0, per_segment), n_segments)
    return k, t


def spaced_parameters(
    lengths_m: FloatArray, spacing_m: float, least: int = 8
) -> tuple[NDArray[np.intp], FloatArray]:
    """``(k, t)`` about ``spacing_m`` apart along segments of lengths ``lengths_m`` (at least ``least``
    a segment, evenly in ``t``), segment after segment, and the path's end (``t = 1`` on the last)."""
    counts = np.maximum(least, np.ceil(lengths_m / spacing_m).astype(np.intp))
    k = np.repeat(np.arange(lengths_m.shape[0]), counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    t = (np.arange(k.size) - np.repeat(first, counts)) / np.repeat(counts, counts)
    return np.append(k, lengths_m.shape[0] - 1), np.append(t, 1.0)


def sample(segments: FloatArray, per_segment: int) -> FloatArray:
    """The path ``(K, 4, 2)`` as ``(K * per_segment, 2)`` points on :func:`sample_parameters`' grid."""
    return evaluate(segments, *sample_parameters(segments.shape[0], per_segment))


def evaluate(segments: FloatArray, k: object, t: object) -> FloatArray:
    """Points ``p_k(t)``, m; ``k`` and ``t`` broadcast together, result has shape ``(..., 2)``."""
    s, t3 = _gather(segments, k, t)
    u = 1.0 - t3
    out: FloatArray = (
        u * u * u * s[..., 0, :]
        + 3.0 * u * u * t3 * s[..., 1, :]
        + 3.0 * u * t3 * t3 * s[..., 2, :]
        + t3**3 * s[..., 3, :]
    )
    return out


def derivative(segments: FloatArray, k: object, t: object) -> FloatArray:
    """First derivative ``dp/dt`` (eq. 3), m per unit ``t``: the direction vector of eq. (6)."""
    s, t3 = _gather(segments, k, t)
    u = 1.0 - t3
    d0 = s[..., 1, :] - s[..., 0, :]
    d1 = s[..., 2, :] - s[..., 1, :]
    d2 = s[..., 3, :] - s[..., 2, :]
    out: FloatArray = 3.0 * (u * u * d0 + 2.0 * u * t3 * d1 + t3 * t3 * d2)
    return out


def second_derivative(segments: FloatArray, k: object, t: object) -> FloatArray:
    """Second derivative ``d²p/dt²``, m per unit ``t``²."""
    s, t3 = _gather(segments, k, t)
    e0 = s[..., 2, :] - 2.0 * s[..., 1, :] + s[..., 0, :]
    e1 = s[..., 3, :] - 2.0 * s[..., 2, :] + s[..., 1, :]
    out: FloatArray = 6.0 * ((1.0 - t3) * e0 + t3 * e1)
    return out


def curvature(segments: FloatArray, k: object, t: object) -> NDArray[np.float64]:
    """Signed curvature, 1/m, positive turning left (counter-clockwise); 0 where the speed vanishes."""
    d1 = derivative(segments, k, t)
    d2 = second_derivative(segments, k, t)
    cross = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
    speed = np.hypot(d1[..., 0], d1[..., 1])
    out: NDArray[np.float64] = np.where(speed > 0, cross / np.where(speed > 0, speed, 1.0) ** 3, 0.0)
    return out
