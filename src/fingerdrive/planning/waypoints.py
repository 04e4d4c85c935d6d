"""Significant points of a route: the paper's linear-tolerance test and the detectors it is compared with.

Every function takes an ``(N, 2)`` array of points in workspace metres and returns sorted indices into
it, always including the first and the last point.

* :func:`significant_points` — the paper's method (Sec. II.B, Fig. 3), reconstructed as the
  anchor–chord "sleeve" test of spec §3.2 (compiled: ``_sleeve.c``): grow a chord from the last
  waypoint (the anchor) to the newest point while every point in between stays within
  ``tolerance_m`` of that chord *segment*; when one leaves it, the point before the newest becomes
  a waypoint and the new anchor.
* :class:`StreamingExtractor` — the same test fed one point at a time while the finger moves; it emits
  the same indices as the batch function.
* :func:`kcosine_corners` — the k-cosine corner detector of eq. (1), fixed ``k`` or Rosenfeld–Johnston's
  adaptive region of support.
* :func:`douglas_peucker` — the classic global simplifier, as a baseline.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from fingerdrive import _check
from fingerdrive._check import FloatArray
from fingerdrive.errors import PathError
from fingerdrive.planning import _sleeve

__all__ = [
    "SleeveMode",
    "StreamingExtractor",
    "douglas_peucker",
    "kcosine_corners",
    "kcosine_values",
    "segment_distances",
    "significant_points",
]

IntArray = NDArray[np.intp]
SleeveMode = Literal["all_interior", "last_only"]
_SLEEVE_MODES: tuple[str, ...] = ("all_interior", "last_only")

# Chords shorter than this (m) are degenerate: the distance to the segment is the distance to its start.
_DEGENERATE_CHORD_M = 1e-12


def segment_distances(p: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance from points ``p`` to the segments ``a``–``b`` (all broadcast over leading axes).

    A segment shorter than 1e-12 m is treated as the point ``a`` (spec §3.2).
    """
    abx = b[..., 0] - a[..., 0]
    aby = b[..., 1] - a[..., 1]
    apx = p[..., 0] - a[..., 0]
    apy = p[..., 1] - a[..., 1]
    den = abx * abx + aby * aby
    degenerate = den < _DEGENERATE_CHORD_M**2
    lam = np.clip((apx * abx + apy * aby) / np.where(degenerate, 1.0, den), 0.0, 1.0)
    lam = np.where(degenerate, 0.0, lam)
    dx = apx - lam * abx
    dy = apy - lam * aby
    result: FloatArray = np.sqrt(dx * dx + dy * dy)
    return result


def _validate(points: object, tolerance_m: float) -> FloatArray:
    pts = _check.points("points", points, min_rows=1, copy=False)
    _check.positive("tolerance_m", tolerance_m, "m")
    return pts


def significant_points(points: object, tolerance_m: float, *, mode: SleeveMode = "all_interior") -> IntArray:
    """Waypoint indices by the paper's linear-tolerance test (spec §3.2).

    Args:
        points: ``(N, 2)`` route points, m.
        tolerance_m: Linear tolerance ε, m: the half-width of the sleeve around each chord.
        mode: ``"all_interior"`` (default) tests every point between the anchor and the newest point;
            ``"last_only"`` tests only the point just before the newest, the cheaper reading of
            Figure 3 kept for comparison.

    Returns:
        Sorted indices, first and last included. In ``all_interior`` mode every dropped point lies
        within ``tolerance_m`` of the polyline through the returned points.

    Examples:
        >>> import numpy as np
        >>> significant_points(np.array([[0, 0], [1, 0.01], [2, 0], [2, 1]]), 0.1).tolist()
        [0, 2, 3]
    """
    pts = _check.points("points", points, min_rows=1, copy=False, finite=False)
    _check.positive("tolerance_m", tolerance_m, "m")
    _check.one_of("mode", mode, _SLEEVE_MODES)
    n = pts.shape[0]
    out = np.empty(n, dtype=np.intp)
    count = _sleeve.significant_points(pts, tolerance_m, mode == "last_only", out)
    if count < 0:
        _check.points("points", pts)  # raises, naming the row
    if n <= 2:
        return np.arange(n, dtype=np.intp)
    # A view keeps the whole scratch array alive: harmless up to a few thousand samples, not beyond.
    return out[:count] if n <= 4096 else out[:count].copy()


_EMPTY_STATE = np.frombuffer(_sleeve.new_state(), dtype=np.float64)


class StreamingExtractor:
    """The linear-tolerance test fed one point at a time (spec §3.2, "Streaming").

    The test only looks back to the current anchor, so a waypoint is final as soon as the point after
    it leaves the sleeve. :meth:`push` returns the waypoints that became final with that point;
    :meth:`finish` closes the route. The indices equal :func:`significant_points` on the same points.

    Examples:
        >>> ex = StreamingExtractor(tolerance_m=0.1)
        >>> [ex.push(p) for p in [(0, 0), (1, 0.01), (2, 0), (2, 1)]]
        [[0], [], [], [2]]
        >>> ex.finish()
        [3]
    """

    def __init__(self, tolerance_m: float, *, mode: SleeveMode = "all_interior") -> None:
        self.tolerance_m = _check.positive("tolerance_m", tolerance_m, "m")
        self.mode = _check.one_of("mode", mode, _SLEEVE_MODES)
        self._pts = np.empty((256, 2), dtype=np.float64)
        self._farthest = np.empty(256, dtype=np.float64)
        self._boxes = np.empty(_sleeve.boxes_size(256), dtype=np.float64)
        self._state = _EMPTY_STATE.copy()
        self._n = 0
        self._anchor = 0
        self._indices: list[int] = []
        self._finished = False

    @property
    def indices(self) -> list[int]:
        """Waypoint indices final so far (a copy)."""
        return list(self._indices)

    @property
    def points(self) -> FloatArray:
        """The points pushed so far (a copy)."""
        return self._pts[: self._n].copy()

    def push(self, point: object) -> list[int]:
        """Add the next point, m; return the indices that became waypoints with it."""
        if self._finished:
            raise PathError("push() after finish(): start a new StreamingExtractor for a new route")
        try:
            x, y = (float(c) for c in point)  # type: ignore[attr-defined]
        except (TypeError, ValueError):
            raise PathError(f"point must be two numbers (x, y), got {point!r}") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise PathError(f"point has a non-finite value: {[x, y]}")
        if self._n == self._pts.shape[0]:
            self._pts = np.concatenate([self._pts, np.empty_like(self._pts)])
            self._farthest = np.concatenate([self._farthest, np.empty_like(self._farthest)])
            grown = np.empty(_sleeve.boxes_size(self._pts.shape[0]), dtype=np.float64)
            grown[: self._boxes.shape[0]] = self._boxes
            self._boxes = grown
        i = self._n
        self._pts[i, 0] = x
        self._pts[i, 1] = y
        self._n += 1
        if i == 0:
            self._indices.append(0)
            return [0]
        # The batch kernel, resumed from the wedge state of the points so far: the chord to ``i`` is
        # decided by the same instructions, so streaming and batch agree index for index.
        last_only = self.mode == "last_only"
        pts = self._pts[: i + 1]
        if (
            _sleeve.scan(
                pts, self._farthest, self._boxes, self._state, self._anchor, i, self.tolerance_m, last_only
            )
            != i
        ):
            return []
        self._anchor = i - 1
        self._state[:] = _EMPTY_STATE
        _sleeve.scan(
            pts, self._farthest, self._boxes, self._state, self._anchor, i, self.tolerance_m, last_only
        )
        self._indices.append(i - 1)
        return [i - 1]

    def finish(self) -> list[int]:
        """Close the route: the last point is a waypoint. Returns it (empty if nothing was pushed)."""
        self._finished = True
        if self._n == 0 or self._indices[-1] == self._n - 1:
            return []
        self._indices.append(self._n - 1)
        return [self._n - 1]


def kcosine_values(points: FloatArray, k: int) -> FloatArray:
    """The k-cosine ``C^k(i)`` of eq. (1) for every ``i``; ``nan`` where ``i - k`` or ``i + k`` is outside.

    ``C = -1`` on a straight run and ``+1`` at a reversal. A zero-length arm (a route returning exactly
    onto itself) carries no direction and counts as straight (-1).
    """
    n = points.shape[0]
    c = np.full(n, np.nan)
    if n < 2 * k + 1:
        return c
    mid = points[k : n - k]
    a = mid - points[2 * k :]
    b = mid - points[: n - 2 * k]
    norm = np.hypot(a[:, 0], a[:, 1]) * np.hypot(b[:, 0], b[:, 1])
    dot = (a * b).sum(axis=1)
    c[k : n - k] = np.where(norm > 0, dot / np.where(norm > 0, norm, 1.0), -1.0)
    return c


def _local_maxima(values: FloatArray, radius: IntArray) -> NDArray[np.bool_]:
    """``values[i]`` >= every value within ``radius[i]`` (strictly greater than earlier ones: the first
    index of a plateau wins); ``nan`` compares as missing."""
    n = values.shape[0]
    ok = ~np.isnan(values)
    filled = np.where(ok, values, -np.inf)
    for off in range(1, int(radius.max(initial=0)) + 1):
        active = radius >= off
        left = np.full(n, -np.inf)
        left[off:] = filled[:-off]
        right = np.full(n, -np.inf)
        right[:-off] = filled[off:]
        ok &= ~active | ((filled > left) & (filled >= right))
    return ok


def kcosine_corners(
    points: object,
    *,
    k: int = 7,
    threshold: float = -0.85,
    mode: Literal["fixed", "adaptive"] = "fixed",
    max_support: int | None = None,
) -> IntArray:
    """Corner indices by the k-cosine detector of eq. (1), for comparison with the paper's method.

    Args:
        points: ``(N, 2)`` route points, m. Consecutive repeats are not removed here: pass distinct
            points (:func:`fingerdrive.planning.stroke.distinct_indices`).
        k: Test interval in samples (``mode="fixed"``).
        threshold: ``i`` is a corner only where ``C(i) > threshold``; ``cos(pi - a)`` keeps turns of at
            least ``a`` rad (-0.85 keeps turns of about 32 degrees or more).
        mode: ``"fixed"``: the paper's rule, local maximum within ``ceil(k/2)`` samples.
            ``"adaptive"``: Rosenfeld–Johnston's region of support ``h_i <= max_support`` (default
            ``N // 10``), local maximum within ``h_i / 2``.

    Returns:
        Sorted indices, first and last included.
    """
    pts = _check.points("points", points, min_rows=1)
    _check.in_range("threshold", threshold, -1.0, 1.0)
    _check.one_of("mode", mode, ("fixed", "adaptive"))
    n = pts.shape[0]
    if n <= 2:
        return np.arange(n, dtype=np.intp)
    if mode == "fixed":
        _check.positive_int("k", k)
        c = kcosine_values(pts, k)
        radius = np.full(n, math.ceil(k / 2), dtype=np.intp)
    else:
        m = max(1, n // 10) if max_support is None else _check.positive_int("max_support", max_support)
        c, support = _rosenfeld_johnston(pts, m)
        radius = support // 2
    corners = np.flatnonzero(_local_maxima(c, radius) & (np.nan_to_num(c, nan=-2.0) > threshold))
    inner = corners[(corners > 0) & (corners < n - 1)]
    return np.concatenate([[0], inner, [n - 1]]).astype(np.intp)


def _rosenfeld_johnston(pts: FloatArray, m: int) -> tuple[FloatArray, IntArray]:
    """Smoothed cosine ``c_{i,h_i}`` and region of support ``h_i`` (Rosenfeld & Johnston 1973)."""
    n = pts.shape[0]
    ks = range(1, m + 1)
    table = np.stack([kcosine_values(pts, k) for k in ks], axis=1)  # (n, m), column k-1
    support = np.ones(n, dtype=np.intp)
    settled = np.zeros(n, dtype=bool)
    # h_i is the largest k with c_{i,m} < ... < c_{i,k} >= c_{i,k-1}; nan (outside) entries are skipped.
    for k in range(m, 1, -1):
        ck, ck1 = table[:, k - 1], table[:, k - 2]
        valid = ~np.isnan(ck) & ~np.isnan(ck1)
        hit = valid & ~settled & (ck >= ck1)
        support[hit] = k
        settled |= hit
    smoothed = table[np.arange(n), support - 1]
    return smoothed, support


def douglas_peucker(points: object, tolerance_m: float) -> IntArray:
    """Indices kept by Douglas–Peucker with segment distance (a baseline for the comparisons).

    Every dropped point lies within ``tolerance_m`` of the result polyline.
    """
    pts = _validate(points, tolerance_m)
    n = pts.shape[0]
    if n <= 2:
        return np.arange(n, dtype=np.intp)
    keep = np.zeros(n, dtype=bool)
    keep[[0, n - 1]] = True
    stack = [(0, n - 1)]
    while stack:
        lo, hi = stack.pop()
        if hi - lo < 2:
            continue
        d = segment_distances(pts[lo + 1 : hi], pts[lo], pts[hi])
        j = int(np.argmax(d))
        if d[j] > tolerance_m:
            mid = lo + 1 + j
            keep[mid] = True
            stack.append((lo, mid))
            stack.append((mid, hi))
    return np.flatnonzero(keep).astype(np.intp)
