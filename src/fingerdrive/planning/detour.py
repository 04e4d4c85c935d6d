"""Detours round known static obstacles (beyond the paper).

The paper's robot meets its obstacles on-line, through the motor schemas. A route drawn through an
obstacle that is already known (a circle, a polygon, a map's occupied cells) then leads the robot into
the schemas' local minimum in front of it: the path pulls it in while the obstacle pushes it out. It
loops there until the waypoint is given up, or takes the narrow side between the obstacle and a wall.

So where a planned path comes nearer a static obstacle than the robot's radius plus a clearance, that
stretch is replaced by a short way round, found in a grid of the free space. The search is A* (Hart,
Nilsson & Raphael 1968) over 8-connected cells that leave the robot that clearance. Each step costs its
length, plus a penalty for coming nearer than a comfortable distance, as a ROS costmap's inflation
does. The way found is thinned into waypoints by a linear tolerance (``waypoints.significant_points``),
and the path is planned through them again. The clearances are the on-line engine's own
(``online.schemas.clearance_at``).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from fingerdrive._check import FloatArray
from fingerdrive.planning.bezier import evaluate, spaced_parameters
from fingerdrive.planning.waypoints import significant_points
from fingerdrive.world.obstacles import World

__all__ = [
    "FreeSpace",
    "blocked_runs",
    "find_way",
    "free_space",
    "leads",
    "path_samples",
    "runs_of",
    "straighten",
]

#: Cells searched round the way's two ends, beyond the box they span, m: the window A* searches in.
WINDOW_M = 3.0
#: A way's ends may move this far to the nearest cell that leaves the clearance, m.
SNAP_M = 0.3
#: What a step nearer than the comfortable distance costs beyond its length, per metre of the shortfall
#: over the comfortable distance's excess over the clearance.
PENALTY = 2.0
#: What a step costs beyond its length per metre it lies off the stretch it replaces: of two ways round,
#: the one that keeps nearer to what was drawn (round a circle on a spiral's arc, not across the spiral).
OFFSET_COST = 2.0
#: Along the ways round, a straight line cuts a corner of the way found only where it keeps this near
#: it, m: corners round a circle are cut, not the middle of a spiral whose arc the way kept to.
SHORTCUT_M = 0.35


@dataclass(frozen=True, eq=False)
class FreeSpace:
    """The clearance of a world's static obstacles and edge on a grid of cell centres: row ``r``,
    column ``c`` at ``(x0_m + c * resolution_m, y0_m + r * resolution_m)``, m."""

    x0_m: float
    y0_m: float
    resolution_m: float
    clearance_m: FloatArray

    def cell(self, xy: FloatArray) -> tuple[int, int]:
        rows, cols = self.clearance_m.shape
        c = min(max(round((float(xy[0]) - self.x0_m) / self.resolution_m), 0), cols - 1)
        r = min(max(round((float(xy[1]) - self.y0_m) / self.resolution_m), 0), rows - 1)
        return r, c

    def centre(self, r: int, c: int) -> FloatArray:
        return np.array([self.x0_m + c * self.resolution_m, self.y0_m + r * self.resolution_m])


def free_space(world: World, resolution_m: float = 0.05) -> FreeSpace:
    """The free space of ``world``'s static obstacles (kept with the world until an obstacle changes)."""
    from fingerdrive.online.schemas import clearance_at  # the engine's distances, written once there

    key = ("free_space", resolution_m)
    cached = world.derived.get(key)
    if isinstance(cached, FreeSpace):
        return cached
    derived = world.derived  # a world changed meanwhile (another thread) keeps its own
    ws = world.workspace
    cols = max(int(ws.width_m / resolution_m), 1)
    rows = max(int(ws.height_m / resolution_m), 1)
    x0 = ws.x_m + 0.5 * (ws.width_m - (cols - 1) * resolution_m)
    y0 = ws.y_m + 0.5 * (ws.height_m - (rows - 1) * resolution_m)
    gx, gy = np.meshgrid(x0 + resolution_m * np.arange(cols), y0 + resolution_m * np.arange(rows))
    clearance = clearance_at(world, np.column_stack([gx.ravel(), gy.ravel()])).reshape(rows, cols)
    space = FreeSpace(x0, y0, resolution_m, clearance)
    derived[key] = space
    return space


def path_samples(segments: FloatArray, spacing_m: float) -> tuple[FloatArray, NDArray[np.intp]]:
    """Points along ``segments`` ``(K, 4, 2)`` about ``spacing_m`` apart (at least 8 a segment), and the
    segment of each."""
    chord = np.hypot(*np.diff(segments, axis=1).transpose(2, 0, 1)).sum(axis=1)  # at least the length
    k, t = spaced_parameters(chord, spacing_m)
    return evaluate(segments, k, t), k


def runs_of(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """The runs ``(first, last)`` of true samples in ``mask``."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def blocked_runs(clearance_m: FloatArray, need_m: float, comfort_m: float) -> list[tuple[int, int]]:
    """The runs ``(first, last)`` of samples nearer an obstacle than ``comfort_m`` that come nearer
    than ``need_m`` somewhere, with a sample on either side (a run at the start or the end of the path
    is left out: the robot is where it is, the goal where it was put). A way round then leaves and
    rejoins the path where it is comfortably clear."""
    near = clearance_m < comfort_m
    inner = [(a, b) for a, b in runs_of(near) if a > 0 and b < near.size - 1]
    return [(a, b) for a, b in inner if bool((clearance_m[a : b + 1] < need_m).any())]


def leads(
    runs: list[tuple[int, int]], clearance_m: FloatArray, lead: int, need_m: float
) -> list[tuple[int, int]]:
    """The stretches ``(first, last)`` of samples the ways round replace: each run widened by ``lead``
    samples on either side, and on until the samples just outside it keep ``need_m`` clear; runs whose
    stretches meet are gone round as one (two circles close together along the path)."""
    n = clearance_m.shape[0]
    out: list[tuple[int, int]] = []
    for a, b in runs:
        a, b = max(a - lead, 1), min(b + lead, n - 2)
        while a > 1 and clearance_m[a - 1] < need_m:
            a -= 1
        while b < n - 2 and clearance_m[b + 1] < need_m:
            b += 1
        if out and a <= out[-1][1] + 1:
            a = out.pop()[0]
        out.append((a, b))
    return out


def _snap(space: FreeSpace, xy: FloatArray, need_m: float) -> tuple[int, int] | None:
    """The free cell nearest ``xy`` within :data:`SNAP_M`."""
    r, c = space.cell(xy)
    reach = max(int(SNAP_M / space.resolution_m), 1)
    rows, cols = space.clearance_m.shape
    r0, r1, c0, c1 = max(r - reach, 0), min(r + reach + 1, rows), max(c - reach, 0), min(c + reach + 1, cols)
    window = space.clearance_m[r0:r1, c0:c1] >= need_m
    if not window.any():
        return None
    rr, cc = np.nonzero(window)
    best = int(np.argmin((rr + r0 - r) ** 2 + (cc + c0 - c) ** 2))
    return int(rr[best] + r0), int(cc[best] + c0)


def find_way(
    space: FreeSpace,
    start_xy: FloatArray,
    goal_xy: FloatArray,
    need_m: float,
    comfort_m: float,
    along_xy: FloatArray | None = None,
) -> FloatArray | None:
    """The cheapest way ``(N, 2)`` from ``start_xy`` to ``goal_xy`` through cells whose clearance is at
    least ``need_m``, each step costing its length times ``1 + PENALTY * shortfall``, the shortfall
    being how far the clearance falls below ``comfort_m`` as a fraction of ``comfort_m - need_m``, plus
    ``OFFSET_COST`` per metre the cell lies off ``along_xy`` (points of the stretch replaced); or
    ``None`` if there is none within the search window. Its first and last points are the two ends."""
    start = _snap(space, start_xy, need_m)
    goal = _snap(space, goal_xy, need_m)
    if start is None or goal is None:
        return None
    res = space.resolution_m
    pad = int(WINDOW_M / res)
    rows, cols = space.clearance_m.shape
    r0 = max(min(start[0], goal[0]) - pad, 0)
    r1 = min(max(start[0], goal[0]) + pad + 1, rows)
    c0 = max(min(start[1], goal[1]) - pad, 0)
    c1 = min(max(start[1], goal[1]) + pad + 1, cols)
    clear = space.clearance_m[r0:r1, c0:c1]
    h, w = clear.shape
    span = max(comfort_m - need_m, 1e-9)
    weight = np.where(clear >= need_m, 1.0 + PENALTY * np.clip((comfort_m - clear) / span, 0.0, 1.0), np.inf)
    if along_xy is not None and along_xy.shape[0]:
        weight = weight + OFFSET_COST * _offsets(space, along_xy, r0, r1, c0, c1)
    cost = weight.ravel().tolist()
    s = (start[0] - r0) * w + (start[1] - c0)
    g = (goal[0] - r0) * w + (goal[1] - c0)
    gr, gc = divmod(g, w)
    steps = [(-1, -1, math.sqrt(2.0)), (-1, 0, 1.0), (-1, 1, math.sqrt(2.0)), (0, -1, 1.0), (0, 1, 1.0),
             (1, -1, math.sqrt(2.0)), (1, 0, 1.0), (1, 1, math.sqrt(2.0))]  # fmt: skip
    best = [math.inf] * (h * w)
    came = [-1] * (h * w)
    best[s] = 0.0
    frontier = [(0.0, s)]
    while frontier:
        _, u = heapq.heappop(frontier)
        if u == g:
            break
        ur, uc = divmod(u, w)
        bu = best[u]
        for dr, dc, length in steps:
            vr, vc = ur + dr, uc + dc
            if not (0 <= vr < h and 0 <= vc < w):
                continue
            v = vr * w + vc
            step = 0.5 * (cost[u] + cost[v]) * length
            if step == math.inf or bu + step >= best[v]:
                continue
            best[v] = bu + step
            came[v] = u
            # Octile distance: admissible, each step costing at least its length.
            dy, dx = abs(gr - vr), abs(gc - vc)
            heapq.heappush(frontier, (best[v] + max(dx, dy) + (math.sqrt(2.0) - 1.0) * min(dx, dy), v))
    if best[g] == math.inf:
        return None
    cells = [g]
    while cells[-1] != s:
        cells.append(came[cells[-1]])
    rc = np.array([divmod(c, w) for c in reversed(cells)], dtype=np.float64)
    way = np.column_stack([space.x0_m + (rc[:, 1] + c0) * res, space.y0_m + (rc[:, 0] + r0) * res])
    way[0], way[-1] = start_xy, goal_xy
    if along_xy is None:
        return shortcut(space, way, need_m)

    # A corner is cut only where the straight line keeps near the way it replaces: else the line of
    # sight would cut across what was drawn (a spiral's middle) that the costs kept the way to.
    def near(i: int, j: int) -> bool:
        line = line_points(way[i], way[j], 0.5 * res)
        part = way[i : j + 1]
        gap = ((line[:, None, :] - part[None, :, :]) ** 2).sum(axis=2).min(axis=1)
        return bool(gap.max() <= SHORTCUT_M**2)

    return shortcut(space, way, need_m, near)


def _offsets(space: FreeSpace, along_xy: FloatArray, r0: int, r1: int, c0: int, c1: int) -> FloatArray:
    """Each cell's distance to the nearest of the points ``along_xy``, over rows r0:r1, columns c0:c1, m."""
    res = space.resolution_m
    ys = space.y0_m + res * np.arange(r0, r1)
    xs = space.x0_m + res * np.arange(c0, c1)
    dy2 = (ys[:, None] - along_xy[None, :, 1]) ** 2  # (rows, points)
    dx2 = (xs[:, None] - along_xy[None, :, 0]) ** 2  # (cols, points)
    best = np.full((ys.size, xs.size), np.inf)
    for k in range(along_xy.shape[0]):
        np.minimum(best, dy2[:, k, None] + dx2[None, :, k], out=best)
    out: FloatArray = np.sqrt(best)
    return out


def line_points(a: FloatArray, b: FloatArray, spacing_m: float) -> FloatArray:
    """Points from ``a`` to ``b``, both ends included, at most ``spacing_m`` apart, ``(N, 2)``."""
    n = max(math.ceil(float(np.hypot(*(b - a))) / spacing_m), 1)
    out: FloatArray = a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)
    return out


def clear_line(space: FreeSpace, a: FloatArray, b: FloatArray, need_m: float) -> bool:
    """Whether the straight line from ``a`` to ``b`` keeps ``need_m`` clear, looked up in the grid
    every half cell (a cell's clearance less half its diagonal: the least anywhere in it)."""
    pts = line_points(a, b, 0.5 * space.resolution_m)
    rows, cols = space.clearance_m.shape
    c = np.clip(np.rint((pts[:, 0] - space.x0_m) / space.resolution_m).astype(np.intp), 0, cols - 1)
    r = np.clip(np.rint((pts[:, 1] - space.y0_m) / space.resolution_m).astype(np.intp), 0, rows - 1)
    return bool((space.clearance_m[r, c] - 0.71 * space.resolution_m >= need_m).all())


def shortcut(
    space: FreeSpace, way: FloatArray, need_m: float, keeps: Callable[[int, int], bool] | None = None
) -> FloatArray:
    """The way with its corners cut wherever a straight line keeps ``need_m`` clear (and, given
    ``keeps``, where ``keeps(i, j)`` holds of the line from point i to point j): from each point
    kept, straight to the farthest point of the way it can see (the string pulling of grid planners)."""
    kept = [0]
    i = 0
    last = way.shape[0] - 1
    while i < last:
        j = last
        while j > i + 1 and not (
            clear_line(space, way[i], way[j], need_m) and (keeps is None or keeps(i, j))
        ):
            j -= 1
        kept.append(j)
        i = j
    out: FloatArray = way[kept]
    return out


def thin(way: FloatArray, tolerance_m: float) -> FloatArray:
    """The way's significant points at ``tolerance_m`` (its two ends included)."""
    return way[significant_points(way, tolerance_m)]


def straighten(
    segments: FloatArray,
    clearance_of: Callable[[FloatArray], FloatArray],
    keep_m: tuple[float, ...],
    spacing_m: float,
    floor: float = 0.1,
    steps: int = 8,
) -> FloatArray:
    """``segments`` with the handles of each one whose curve comes nearer an obstacle than the first
    clearance of ``keep_m`` (falling, m) shortened, both by the same factor along their own directions,
    as little as keeps the curve that far off (by bisection, ``steps`` halvings, down to ``floor`` of their
    length); where not even the floor does, the next clearance is tried, and so on. A curve through
    waypoints that clear an obstacle can still bulge into it where its handles are long, beside a
    hairpin of the way round; nearer its chord it keeps clear. A segment too near even so is left as
    it was: that is for a way round. Directions, and so headings and G1 joints, are kept. A new
    array."""
    seg = np.array(segments, dtype=np.float64, copy=True)

    def nearest(subset: FloatArray) -> FloatArray:
        pts, k = path_samples(subset, spacing_m)
        least = np.full(subset.shape[0], np.inf)
        np.minimum.at(least, k, clearance_of(pts))
        return least

    def scaled(rows: NDArray[np.intp], scale: FloatArray) -> FloatArray:
        s = seg[rows].copy()
        s[:, 1] = s[:, 0] + scale[:, None] * (s[:, 1] - s[:, 0])
        s[:, 2] = s[:, 3] + scale[:, None] * (s[:, 2] - s[:, 3])
        return s

    # Each curve is measured once as it is and once at the floor: the clearances asked for fall, so a
    # segment straightened to one keeps every later one, and only those left are looked at again.
    least = nearest(seg)
    todo = np.flatnonzero(least < keep_m[0])
    if todo.size == 0:
        return seg
    as_is, at_floor = least[todo], nearest(scaled(todo, np.full(todo.size, floor)))
    for keep in keep_m:
        fixable = (as_is < keep) & (at_floor >= keep)
        bad = todo[fixable]
        todo, as_is, at_floor = todo[~fixable], as_is[~fixable], at_floor[~fixable]
        if bad.size == 0:
            continue
        lo = np.full(bad.size, floor)
        hi = np.ones(bad.size)
        for _ in range(steps):
            mid = 0.5 * (lo + hi)
            ok = nearest(scaled(bad, mid)) >= keep
            lo = np.where(ok, mid, lo)
            hi = np.where(ok, hi, mid)
        seg[bad] = scaled(bad, lo)
    return seg
