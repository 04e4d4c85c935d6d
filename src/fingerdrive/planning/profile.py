"""Reference velocities (paper Sec. III.D, eqs. 8–10, spec §8) and, beyond the paper, a speed profile
over arc length with acceleration limits.

On-line, each tick, the paper turns the heading error into the fastest wheel pair that realises the
turn (eq. 8: the outer wheel at ``V_max``), then lowers both wheels together until the centrifugal
acceleration ``V² / R`` is within ``a_max`` (eq. 9), ``R`` being the circumradius of the robot's
previous, current and predicted positions (eq. 10), found by fixed-point iteration. Everything here is
vectorised over robots.

Off-line, :func:`speed_profile` gives the time-optimal speed along a planned path under the same
two limits (wheel speed, centrifugal) and a tangential acceleration bound, by a forward and a backward
pass, starting and ending at rest: the preview the interface colours the path with, and the time the
route will take.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from fingerdrive import _check
from fingerdrive._check import FloatArray
from fingerdrive.planning.arclength import partial_length, segment_lengths
from fingerdrive.planning.bezier import curvature, spaced_parameters

__all__ = [
    "CentrifugalMode",
    "SpeedProfile",
    "centrifugal_limit",
    "circumradius",
    "eq8_wheel_speeds",
    "speed_profile",
]

CentrifugalMode = Literal["three_point", "closed_form"]
_CENTRIFUGAL_MODES: tuple[str, ...] = ("three_point", "closed_form")

# Sub-intervals per profile step on which the curvature bound is looked up.
_GUARD_POINTS = 8


def eq8_wheel_speeds(
    turn_rate_rad_s: object, max_wheel_speed_m_s: object, track_m: object
) -> tuple[FloatArray, FloatArray]:
    """Eq. (8): the wheel pair ``(V_r, V_l)``, m/s, that turns at the commanded rate with the outer wheel
    at ``V_max``, element by element (the on-line engine's rule, :func:`fingerdrive.online.reference.eq8`).

    ``turn_rate_rad_s`` is ``theta / Δt``, positive to the left. The ratio of the pair fixes the
    curvature ``turn_rate / V_max``; as the rate grows the inner wheel slows, stops and reverses,
    tending to ``-V_max`` (a spin in place).
    """
    from fingerdrive.online.reference import py_eq8

    rate, vmax, track = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.float64) for a in (turn_rate_rad_s, max_wheel_speed_m_s, track_m))
    )
    pairs = [
        py_eq8(float(r), float(v), float(b)) for r, v, b in zip(rate.flat, vmax.flat, track.flat, strict=True)
    ]
    out = np.array(pairs, dtype=np.float64).reshape(*rate.shape, 2)
    return out[..., 0], out[..., 1]


def circumradius(p_prev: FloatArray, p_now: FloatArray, p_next: FloatArray) -> FloatArray:
    """Eq. (10): ``R = |u v w / (2 E)|`` of three points ``(..., 2)``, m; ``inf`` when collinear
    (:func:`fingerdrive.online.reference.circumradius`, element by element).

    ``E = |ad + cf + eb - bc - de - fa|`` is the shoelace sum, twice the triangle's area, so this is
    the circumradius ``u v w / (4 A)``.
    """
    from fingerdrive.online.reference import py_circumradius

    a, b, c = np.broadcast_arrays(*(np.asarray(p, dtype=np.float64) for p in (p_prev, p_now, p_next)))
    rows = zip(a.reshape(-1, 2), b.reshape(-1, 2), c.reshape(-1, 2), strict=True)
    out = np.array([py_circumradius(*p, *q, *r) for p, q, r in rows], dtype=np.float64)
    return out.reshape(a.shape[:-1])


def centrifugal_limit(
    v_right: FloatArray,
    v_left: FloatArray,
    *,
    p_prev: FloatArray,
    p_now: FloatArray,
    direction: FloatArray,
    dt_s: float,
    max_lateral_accel_m_s2: object,
    mode: CentrifugalMode = "three_point",
    turn_rate_rad_s: object = None,
    max_wheel_speed_m_s: object = None,
) -> tuple[FloatArray, FloatArray]:
    """Scale each wheel pair so the centrifugal acceleration stays within ``a_max`` (eqs. 9–10), the
    on-line engine's rule (:func:`fingerdrive.online.reference.centrifugal`) element by element.

    ``three_point`` (the paper's): iterate ``p_next = p_now + V_f dt û``, ``R`` = circumradius,
    ``V_f <- sqrt(R a_max)`` (spec §8.3). ``closed_form``: since eq. (8) fixes the curvature at
    ``turn_rate / V_max``, bound ``V_f <= sqrt(a_max V_max / |turn_rate|)``, i.e. ``v |ω| <= a_max``
    (needs ``turn_rate_rad_s`` and ``max_wheel_speed_m_s``). Scaling both wheels by one factor keeps
    the curvature. Returns the scaled ``(V_r, V_l)``, m/s.
    """
    from fingerdrive.online.reference import py_centrifugal

    _check.one_of("mode", mode, _CENTRIFUGAL_MODES)
    closed = mode == "closed_form"
    vr, vl = np.broadcast_arrays(np.asarray(v_right, dtype=np.float64), np.asarray(v_left, dtype=np.float64))
    shape = vr.shape
    n = vr.size
    amax = np.broadcast_to(np.asarray(max_lateral_accel_m_s2, dtype=np.float64), shape).reshape(-1)
    rate = np.broadcast_to(
        np.asarray(0.0 if turn_rate_rad_s is None else turn_rate_rad_s, dtype=np.float64), shape
    )
    vmax = np.broadcast_to(
        np.asarray(0.0 if max_wheel_speed_m_s is None else max_wheel_speed_m_s, dtype=np.float64), shape
    )
    if closed:
        prev = now = dirs = np.zeros((n, 2))
    else:
        prev = np.broadcast_to(np.asarray(p_prev, dtype=np.float64), (*shape, 2)).reshape(-1, 2)
        now = np.broadcast_to(np.asarray(p_now, dtype=np.float64), (*shape, 2)).reshape(-1, 2)
        dirs = np.broadcast_to(np.asarray(direction, dtype=np.float64), (*shape, 2)).reshape(-1, 2)
    out = np.empty((n, 2))
    r_flat, l_flat, rate_flat, vmax_flat = vr.reshape(-1), vl.reshape(-1), rate.reshape(-1), vmax.reshape(-1)
    for i in range(n):
        out[i] = py_centrifugal(
            float(r_flat[i]), float(l_flat[i]), float(prev[i, 0]), float(prev[i, 1]), float(now[i, 0]),
            float(now[i, 1]), float(dirs[i, 0]), float(dirs[i, 1]), float(dt_s), float(amax[i]), closed,
            float(rate_flat[i]), float(vmax_flat[i]),
        )  # fmt: skip
    return out[:, 0].reshape(shape), out[:, 1].reshape(shape)


@dataclass(frozen=True, kw_only=True, eq=False)
class SpeedProfile:
    """Speed along a path, one entry per sample, all arrays of equal length.

    Attributes:
        segment, t: Where each sample lies on the path.
        s_m: Arc length from the start, m, non-decreasing.
        time_s: Time to reach the sample from rest at the start, s.
        speed_m_s: Forward speed of the axle midpoint, m/s.
        left_wheel_m_s, right_wheel_m_s: Wheel rim speeds, m/s.
        curvature_1_m: Signed curvature, 1/m, positive turning left.
    """

    segment: NDArray[np.intp]
    t: FloatArray
    s_m: FloatArray
    time_s: FloatArray
    speed_m_s: FloatArray
    left_wheel_m_s: FloatArray
    right_wheel_m_s: FloatArray
    curvature_1_m: FloatArray

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1])


def speed_profile(
    segments: FloatArray,
    *,
    max_wheel_speed_m_s: float,
    track_m: float,
    max_lateral_accel_m_s2: float,
    max_accel_m_s2: float,
    max_decel_m_s2: float | None = None,
    spacing_m: float = 0.05,
    segment_lengths_m: FloatArray | None = None,
) -> SpeedProfile:
    """Time-optimal speed along ``segments`` from rest to rest (beyond the paper).

    At every sample the speed is bounded by the outer wheel, ``v (1 + |κ| D / 2) <= V_max``, and by the
    centrifugal acceleration, ``v² |κ| <= a_max``; between samples the tangential acceleration is
    bounded by ``max_accel_m_s2`` speeding up and ``max_decel_m_s2`` slowing down. The two passes are
    the min-plus recurrences ``v²_{i+1} = min(lim²_{i+1}, v²_i + 2 a Δs)`` written with cumulative
    minima, so they cost a few array operations whatever the path length.

    Args:
        segments: ``(K, 4, 2)`` path, m.
        spacing_m: Target arc length between samples, m (at least 8 samples per segment).
        segment_lengths_m: ``arclength.segment_lengths(segments)`` if the caller has it already.
    """
    vmax = _check.positive("max_wheel_speed_m_s", max_wheel_speed_m_s, "m/s")
    track = _check.positive("track_m", track_m, "m")
    alat = _check.positive("max_lateral_accel_m_s2", max_lateral_accel_m_s2, "m/s^2")
    acc = _check.positive("max_accel_m_s2", max_accel_m_s2, "m/s^2")
    dec = acc if max_decel_m_s2 is None else _check.positive("max_decel_m_s2", max_decel_m_s2, "m/s^2")
    _check.positive("spacing_m", spacing_m, "m")
    lengths = segment_lengths(segments) if segment_lengths_m is None else segment_lengths_m
    seg, t = spaced_parameters(np.asarray(lengths, dtype=np.float64), spacing_m)
    # Arc length between consecutive samples; a step onto the next segment starts at its t = 0.
    t_end = np.where(seg[1:] == seg[:-1], t[1:], 1.0)
    ds = partial_length(segments, seg[:-1], t[:-1], t_end, subintervals=1)
    s = np.concatenate([[0.0], np.cumsum(ds)])
    kappa = curvature(segments, seg, t)
    # Between two samples v² is linear (constant acceleration) while |κ| may peak: bound each sample by
    # the largest |κ| on both intervals next to it, looked up on a sub-grid, so the limits hold along
    # the path, not only at the samples (the pointwise rule exceeds them between samples on ordinary
    # bends; docs/decisions/0018-speed-profile-holds-between-samples.md).
    frac = np.linspace(0.0, 1.0, _GUARD_POINTS + 1)
    tt = t[:-1, None] + (t_end - t[:-1])[:, None] * frac[None, :]
    # k as a column: each row's control points are gathered once, not once per sub-point.
    k_sub = np.abs(curvature(segments, seg[:-1, None], tt))
    k_interval = k_sub.max(axis=1)
    # Where |κ| peaks inside an interval (a bend's apex, a near-cusp at a hairpin) the peak may fall
    # between sub-points: look again there, 32 times finer.
    inner = k_sub.argmax(axis=1)
    peaky = np.flatnonzero((inner > 0) & (inner < _GUARD_POINTS))
    if peaky.size:
        fine = np.linspace(0.0, 1.0, _GUARD_POINTS * 32 + 1)
        tf = t[peaky, None] + (t_end[peaky] - t[peaky])[:, None] * fine[None, :]
        k_fine = np.abs(curvature(segments, seg[peaky, None], tf)).max(axis=1)
        k_interval[peaky] = np.maximum(k_interval[peaky], k_fine)
    abs_k = np.abs(kappa)
    abs_k[:-1] = np.maximum(abs_k[:-1], k_interval)
    abs_k[1:] = np.maximum(abs_k[1:], k_interval)
    wheel_lim = vmax / (1.0 + 0.5 * track * abs_k)
    lat_lim = np.sqrt(alat / np.maximum(abs_k, 1e-300))
    lim2 = np.minimum(wheel_lim, lat_lim) ** 2
    lim2[0] = 0.0
    lim2[-1] = 0.0
    # Forward: v²_i = S_i + min_{j<=i}(lim²_j - S_j), S = cumulative 2 a Δs.
    sf = np.concatenate([[0.0], np.cumsum(2.0 * acc * ds)])
    v2 = sf + np.minimum.accumulate(lim2 - sf)
    # Backward, on the reversed path with the deceleration bound.
    sb = np.concatenate([[0.0], np.cumsum(2.0 * dec * ds[::-1])])
    v2b = (sb + np.minimum.accumulate(v2[::-1] - sb))[::-1]
    # The passes work on cumulative sums, whose rounding (~1e-14 m²/s² over a long path) is a large
    # relative error where a spin-like curvature keeps v tiny: clip onto the pointwise limits.
    v = np.minimum(np.sqrt(np.maximum(v2b, 0.0)), np.sqrt(lim2))
    mean = v[1:] + v[:-1]
    dt = np.where(mean > 0, 2.0 * ds / np.where(mean > 0, mean, 1.0), 0.0)
    time = np.concatenate([[0.0], np.cumsum(dt)])
    half = 0.5 * track * kappa
    return SpeedProfile(
        segment=seg.astype(np.intp),
        t=t,
        s_m=s,
        time_s=time,
        speed_m_s=v,
        left_wheel_m_s=v * (1.0 - half),
        right_wheel_m_s=v * (1.0 + half),
        curvature_1_m=kappa,
    )
