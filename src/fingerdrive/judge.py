"""Judging a run from its poses (issue 24's corpus bench, ``bench/bench_corpus.py``): independent
geometry on what the robots did, never the run's own status or summary.

:func:`judge` takes a :class:`Trace` (poses, reference wheel speeds and the curve after each tick), the
world as :class:`Geometry` and each robot's plan as :class:`RobotRun`, and returns a :class:`Verdict`
naming every failed check with a number that says how badly. The serious checks are issue 24's
(:data:`SERIOUS`); the others are spec §10's acceptance checks at their own tolerance (:data:`S10`) and
issue 24's residual and lateness (:data:`OTHER`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from fingerdrive._check import FloatArray
from fingerdrive.online.tracker import Status
from fingerdrive.planning.bezier import sample
from fingerdrive.planning.mapping import Workspace

if TYPE_CHECKING:
    from fingerdrive.io.scenario import Scenario
    from fingerdrive.planning.plan import Plan

__all__ = [
    "OTHER",
    "S10",
    "SERIOUS",
    "Geometry",
    "RobotRun",
    "Trace",
    "Verdict",
    "geometry",
    "judge",
    "reference_spikes",
    "robot_runs",
]

#: Control period of the runs judged, s (200 Hz).
DT_S = 0.005
# The judge's thresholds. The serious ones are issue 24's; the others spec §10's (acceptance checks).
#: A waypoint missed by more than this with no obstacle near is a serious failure, m.
MISS_SERIOUS_M = 0.3
#: Spec §10.1: every waypoint within this of the robot's path, m (kinematic, dynamic).
WAYPOINT_TOL_M = {"kinematic": 0.05, "dynamic": 0.15}
#: An obstacle counts as near a waypoint when its surface is within the schemas' sphere of influence
#: (spec §11, S = 1.2 m) of it; a moving one, within 2 s of the robot's closest approach.
NEAR_M = 1.2
NEAR_S = 2.0
#: A goal is reached when the run ends this close to it, m: as a waypoint is passed (the tracker's own
#: ``goal_tolerance_m`` between GOAL_REACHED and BLOCKED). Beyond 5 mm it is a residual (issue 24).
REACHED_M = 0.3
RESIDUAL_M = 0.005
#: Extra turning beyond the plan's that makes a loop, rad; sign flips of a wheel reference in 1 s that
#: make chatter (issue 24). A reference within 0.01 m/s of zero has no sign.
LOOP_RAD = 5.0
CHATTER_FLIPS = 6
CHATTER_DEADBAND_M_S = 0.01
#: A spike: a wheel reference that jumps by more than this, m/s, and back by more than this on the next
#: tick (issue 24, item 7: the reference has no spikes), sign or no sign.
SPIKE_M_S = 0.5
#: Spec §10.2-3 as issue 24 asks: wheel speeds and v|ω| from the poses within 2 % of the limits.
LIMIT_SLACK = 1.02
#: Spec §10.5: the curve passes within this of the robot after every modification, m; not on the last
#: segment beyond ``PIN_T``, where the pinned goal's eq. (7) weight reaches its floor.
CURVE_RESIDUAL_M = 1e-9
PIN_T = 0.98
#: An arrival later than this times the plan's duration, with no obstacle, fails (issue 24).
LATE_RATIO = 2.0
#: Arrival: from then on the robot stays within this of where it ends, measured as distance to the
#: goal (``final + ARRIVED_M``), m; a goal not reached has no arrival.
ARRIVED_M = 0.05


SERIOUS = ("collision", "exit", "missed_waypoint", "goal_not_reached", "loop", "chatter")
OTHER = ("residual", "late", "spikes")
S10 = ("s10_waypoints", "s10_wheel", "s10_centrifugal", "s10_curve", "s10_contact")


@dataclass
class Trace:
    """What a run recorded, tick by tick (``T`` ticks, ``n`` robots)."""

    poses: FloatArray  # (T + 1, n, 3): x, y, heading after each tick (row 0: the start)
    refs: FloatArray  # (T, n, 2): reference wheel speeds (right, left) of each tick, m/s
    status: NDArray[np.int64]  # (T, n): status after each tick (only for which ticks modify the curve)
    curve: FloatArray  # (T, n, 4, 2): the current segment after each tick's eq. (7)
    last: NDArray[np.bool_]  # (T, n) bool: that segment is the route's last


# --- The judge --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Geometry:
    """The world as the judge sees it, from the scenario's definition."""

    workspace: Workspace
    circles: FloatArray  # (C, 3): x, y, r
    discs: FloatArray  # (Q, 5): x0, y0, vx, vy, r (straight-line motion)
    cells: FloatArray  # (M, 2) centres of the map's occupied boundary cells
    half_cell_m: float


@dataclass(frozen=True)
class RobotRun:
    """One robot's plan as the judge needs it."""

    waypoints: FloatArray  # (K + 1, 2)
    path: FloatArray  # (P, 2) the planned path, densely sampled
    duration_s: float
    radius_m: float
    track_m: float
    max_wheel_m_s: float
    max_lateral_m_s2: float

    @classmethod
    def from_plan(cls, plan: Plan) -> RobotRun:
        """The waypoints, the path sampled every 5 mm or closer, the duration and the robot's limits."""
        r = plan.robot
        per = max(int(plan.segment_lengths_m.max() / 0.005), 8)
        return cls(
            plan.waypoints_m.copy(),
            sample(plan.segments_m, per),
            plan.profile.duration_s,
            r.radius_m,
            r.track_m,
            r.max_wheel_speed_m_s,
            r.max_lateral_accel_m_s2,
        )


@dataclass
class Verdict:
    """The checks of one run: ``failures`` names each failed check with a number that says how badly."""

    name: str
    kind: str
    route: str = ""
    failures: dict[str, float] = field(default_factory=dict)
    metrics: dict[str, float] = field(default_factory=dict)

    @property
    def serious(self) -> list[str]:
        return [f for f in SERIOUS if f in self.failures]

    @property
    def passes_s10(self) -> bool:
        return not any(f in self.failures for f in S10)


def geometry(scenario: Scenario) -> Geometry:
    w = scenario.world
    circles = np.array([[*c.center_m, c.radius_m] for c in w.circles]).reshape(-1, 3)
    discs = np.array(
        [[*m.start_m, *m.velocity_m_s, m.radius_m] for m in w.moving if m.start_m and m.velocity_m_s]
    ).reshape(-1, 5)
    cells, half = np.zeros((0, 2)), 0.0
    if w.grid is not None:
        occ = w.grid.occupied
        pad = np.pad(occ, 1, constant_values=False)
        boundary = occ & ~(pad[:-2, 1:-1] & pad[2:, 1:-1] & pad[1:-1, :-2] & pad[1:-1, 2:])
        r, c = np.nonzero(boundary)
        cells, half = w.grid.cell_centers(r, c), 0.5 * w.grid.resolution_m
    return Geometry(w.workspace, circles, discs, cells, half)


def robot_runs(scenario: Scenario, plans: dict[str, Plan]) -> list[RobotRun]:
    """Each robot's :class:`RobotRun`, in the scenario's order."""
    return [RobotRun.from_plan(plans[spec.id]) for spec in scenario.robots]


def _dist_to_points(q: FloatArray, pts: FloatArray) -> FloatArray:
    """For each of ``q`` (N, 2), the distance to the nearest of ``pts`` (M, 2), chunked."""
    out = np.full(q.shape[0], np.inf)
    if pts.shape[0] == 0:
        return out
    step = max(1, 2_000_000 // max(pts.shape[0], 1))
    for i in range(0, q.shape[0], step):
        d = q[i : i + step, None, :] - pts[None]
        out[i : i + step] = np.sqrt((d * d).sum(-1)).min(axis=1)
    return out


def _dist_to_polyline(q: FloatArray, line: FloatArray) -> FloatArray:
    """Distance from each of ``q`` to the polyline ``line``: nearest vertex, then its two edges."""
    out = np.empty(q.shape[0])
    step = max(1, 2_000_000 // line.shape[0])
    for i in range(0, q.shape[0], step):
        d = q[i : i + step, None, :] - line[None]
        j = (d * d).sum(-1).argmin(axis=1)
        best = np.sqrt((d[np.arange(j.size), j] ** 2).sum(-1))
        for a, b in ((j - 1, j), (j, j + 1)):
            a, b = np.clip(a, 0, line.shape[0] - 1), np.clip(b, 0, line.shape[0] - 1)
            ab = line[b] - line[a]
            lam = np.clip(
                ((q[i : i + step] - line[a]) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0, 1
            )
            foot = line[a] + lam[:, None] * ab
            best = np.minimum(best, np.hypot(*(q[i : i + step] - foot).T))
        out[i : i + step] = best
    return out


def _cell_gap(q: FloatArray, g: Geometry) -> FloatArray:
    """Distance from each of ``q`` to the nearest map cell (a square), m."""
    out = np.full(q.shape[0], np.inf)
    if g.cells.shape[0] == 0:
        return out
    step = max(1, 2_000_000 // g.cells.shape[0])
    for i in range(0, q.shape[0], step):
        d = np.maximum(np.abs(q[i : i + step, None, :] - g.cells[None]) - g.half_cell_m, 0.0)
        out[i : i + step] = np.sqrt((d * d).sum(-1)).min(axis=1)
    return out


def _static_gap(q: FloatArray, g: Geometry) -> FloatArray:
    """Surface distance from each of ``q`` to the nearest circle or map cell (not the edge), m."""
    out = _cell_gap(q, g)
    if g.circles.shape[0]:
        d = np.hypot(*(q[:, None, :] - g.circles[None, :, :2]).transpose(2, 0, 1)) - g.circles[None, :, 2]
        out = np.minimum(out, d.min(axis=1))
    return out


def _edge_gap(q: FloatArray, ws: Workspace) -> FloatArray:
    lo, hi = np.array([ws.x_m, ws.y_m]), np.array([ws.x_m + ws.width_m, ws.y_m + ws.height_m])
    out: FloatArray = np.minimum(q - lo, hi - q).min(axis=1)
    return out


def _disc_positions(g: Geometry, times: FloatArray) -> FloatArray:
    """(T, Q, 2) disc centres at ``times``."""
    return g.discs[None, :, :2] + times[:, None, None] * g.discs[None, :, 2:4]


_FREE: dict[tuple[int, bytes, float], NDArray[np.bool_]] = {}  # the free cells of each world seen, per radius


def _reachable(start: FloatArray, goal: FloatArray, radius: float, g: Geometry) -> bool:
    """Whether a robot of ``radius`` fits at ``goal`` and a free way joins it to ``start``: a flood fill
    over 5 cm cells of the free configuration space (static obstacles and the edge)."""
    ws = g.workspace
    h = 0.05
    xs = ws.x_m + h * (np.arange(int(ws.width_m / h)) + 0.5)
    ys = ws.y_m + h * (np.arange(int(ws.height_m / h)) + 0.5)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    key = (g.cells.shape[0], g.circles.tobytes(), radius)
    if key not in _FREE:
        q = np.column_stack([X.ravel(), Y.ravel()])
        _FREE[key] = ((_static_gap(q, g) >= radius + 0.01) & (_edge_gap(q, ws) >= radius + 0.01)).reshape(
            X.shape
        )
    free = _FREE[key].copy()
    goal_ok = _static_gap(goal[None], g)[0] >= radius + 0.01 and _edge_gap(goal[None], ws)[0] >= radius + 0.01
    if not goal_ok:
        return False

    def cell(p: FloatArray) -> tuple[int, int]:
        return (
            int(np.clip((p[0] - ws.x_m) / h, 0, X.shape[0] - 1)),
            int(np.clip((p[1] - ws.y_m) / h, 0, X.shape[1] - 1)),
        )

    a, b = cell(start), cell(goal)
    free[a] = free[b] = True  # the robot is there (or will be): its own cell
    seen = np.zeros_like(free)
    seen[a] = True
    frontier = [a]
    while frontier:
        nxt = []
        for i, j in frontier:
            for ii, jj in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
                if 0 <= ii < free.shape[0] and 0 <= jj < free.shape[1] and free[ii, jj] and not seen[ii, jj]:
                    seen[ii, jj] = True
                    nxt.append((ii, jj))
        if seen[b]:
            return True
        frontier = nxt
    return bool(seen[b])


def _curve_residual(curve: FloatArray, p: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Distance from each ``p`` (T, 2) to its cubic ``curve`` (T, 4, 2) and the nearest parameter:
    Newton on the squared distance from the nearest of 33 evenly spaced samples and, where that does
    not reach the curve, from all 33 (a curve bent hard by eq. (7) has several local minima), the
    best kept."""
    c0, c1, c2, c3 = (curve[:, None, i] for i in range(4))

    def bez(tt: FloatArray, order: int) -> FloatArray:
        t3 = tt[..., None]
        u = 1.0 - t3
        if order == 0:
            out: FloatArray = u**3 * c0 + 3 * t3 * u**2 * c1 + 3 * t3**2 * u * c2 + t3**3 * c3
        elif order == 1:
            out = 3 * u**2 * (c1 - c0) + 6 * u * t3 * (c2 - c1) + 3 * t3**2 * (c3 - c2)
        else:
            out = 6 * u * (c2 - 2 * c1 + c0) + 6 * t3 * (c3 - 2 * c2 + c1)
        return out

    def newton(tt: FloatArray, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        for _ in range(12):
            e, d1, d2 = bez(tt, 0) - q, bez(tt, 1), bez(tt, 2)
            g1 = (e * d1).sum(-1)
            g2 = (d1 * d1).sum(-1) + (e * d2).sum(-1)
            # Where the distance is not locally convex, a small step downhill instead of Newton's.
            step = np.where(g2 > 1e-300, g1 / np.where(g2 > 1e-300, g2, 1.0), np.sign(g1) * 0.01)
            tt = np.clip(tt - np.clip(step, -0.1, 0.1), 0.0, 1.0)
        return np.hypot(*(bez(tt, 0) - q).transpose(2, 0, 1)), tt

    # First from the nearest of 33 samples; where that leaves more than the tolerance, from all 33.
    grid = np.linspace(0.0, 1.0, 33)
    q = p[:, None, :]
    d = bez(np.broadcast_to(grid, (curve.shape[0], 33)), 0) - q
    dist, tt = newton(grid[(d * d).sum(-1).argmin(axis=1)][:, None], q)
    dist, tt = dist[:, 0], tt[:, 0]
    again = np.flatnonzero(dist > 1e-12)
    if again.size:
        c0, c1, c2, c3 = (curve[again, None, i] for i in range(4))  # what bez reads from now on
        d_all, t_all = newton(np.broadcast_to(grid, (again.size, 33)).copy(), q[again])
        best = d_all.argmin(axis=1)
        rows = np.arange(again.size)
        dist[again], tt[again] = d_all[rows, best], t_all[rows, best]
    return dist, tt


def reference_spikes(refs: FloatArray) -> int:
    """How many times a wheel reference jumps by more than ``SPIKE_M_S`` and straight back on the next
    tick: refs (T, 2), the reference wheel speeds of each tick, m/s."""
    step = np.diff(refs, axis=0)
    big = np.abs(step) > SPIKE_M_S
    return int((big[:-1] & big[1:] & (np.sign(step[:-1]) != np.sign(step[1:]))).sum())


def judge(
    name: str, kind: str, mode: str, trace: Trace, g: Geometry, robots: list[RobotRun], *, free: bool
) -> Verdict:
    """Every check of issue 24 and spec §10 from the poses (and the reference wheel speeds, for chatter;
    the recorded curve, for §10.5)."""
    v = Verdict(name, kind)
    fail = v.failures
    pos = trace.poses
    T = pos.shape[0] - 1
    n = pos.shape[1]
    times = np.arange(T + 1) * DT_S
    discs = _disc_positions(g, times) if g.discs.shape[0] else None

    def worst(key: str, value: float) -> None:
        fail[key] = max(fail.get(key, -math.inf), value)

    arrival, cross, excess = [], [], []
    for i, rr in enumerate(robots):
        xy, psi = pos[:, i, :2], pos[:, i, 2]
        r = rr.radius_m
        # Contacts and the edge.
        gap = _static_gap(xy, g) - r
        if gap.min() < 0:
            worst("collision", -float(gap.min()))
        if discs is not None:
            dg = np.hypot(*(xy[:, None] - discs[:, :, :]).transpose(2, 0, 1)) - g.discs[None, :, 4] - r
            if dg.min() < 0:
                worst("collision", -float(dg.min()))
        for j in range(i + 1, n):
            rg = np.hypot(*(xy - pos[:, j, :2]).T) - r - robots[j].radius_m
            if rg.min() < 0:
                worst("collision", -float(rg.min()))
        edge = _edge_gap(xy, g.workspace) - r
        if edge.min() < 0:
            worst("exit", -float(edge.min()))
        # Waypoints, with or without an obstacle near.
        wps = rr.waypoints[1:]
        dist = np.hypot(*(xy[:, None, :] - wps[None]).transpose(2, 0, 1))  # (T + 1, W)
        miss = dist.min(axis=0)
        closest = dist.argmin(axis=0)
        near = (_static_gap(wps, g) < NEAR_M) | (_edge_gap(wps, g.workspace) < r + 0.05)
        window = int(NEAR_S / DT_S)
        for w in range(wps.shape[0]):
            sl = slice(max(closest[w] - window, 0), closest[w] + window + 1)
            if discs is not None:
                dd = np.hypot(*(discs[sl] - wps[w]).transpose(2, 0, 1)) - g.discs[None, :, 4]
                near[w] |= bool(dd.min() < NEAR_M)
            for j in range(n):
                if j != i:
                    near[w] |= bool(
                        (np.hypot(*(pos[sl, j, :2] - wps[w]).T) - robots[j].radius_m).min() < NEAR_M
                    )
        open_ = ~near
        if (miss[open_] > MISS_SERIOUS_M).any():
            worst("missed_waypoint", float(miss[open_].max()))
        if (miss[open_] > WAYPOINT_TOL_M[mode]).any():
            worst("s10_waypoints", float(miss[open_].max()))
        # The goal.
        goal = rr.waypoints[-1]
        final = float(np.hypot(*(xy[-1] - goal)))
        v.metrics[f"goal_m_{i}"] = final
        blocked_by_robot = any(
            np.hypot(*(pos[-1, j, :2] - goal)) < r + robots[j].radius_m for j in range(n) if j != i
        )
        if final > REACHED_M:
            if not blocked_by_robot and _reachable(xy[0], goal, r, g):
                worst("goal_not_reached", final)
        elif final > RESIDUAL_M:
            worst("residual", final)  # it came within 0.3 m: the goal is reachable
        away = np.flatnonzero(np.hypot(*(xy - goal).T) > final + ARRIVED_M)
        arrived = (away[-1] + 1) * DT_S if away.size else 0.0
        ratio = arrived / rr.duration_s if final <= REACHED_M else math.inf
        arrival.append(ratio)
        if free and ratio > LATE_RATIO:
            worst("late", ratio)
        # Loops: turning beyond the plan's own.
        turned = float(np.abs(np.diff(np.unwrap(psi))).sum())
        tangent = np.diff(rr.path, axis=0)
        keep = np.hypot(*tangent.T) > 1e-9
        ang = np.unwrap(np.arctan2(tangent[keep, 1], tangent[keep, 0]))
        planned = float(np.abs(np.diff(ang)).sum())
        v.metrics[f"extra_turn_rad_{i}"] = turned - planned
        if turned - planned >= LOOP_RAD:
            worst("loop", turned - planned)
        # Chatter of the reference wheel speeds.
        for wheel in range(2):
            ref = trace.refs[:, i, wheel]
            sign = np.sign(np.where(np.abs(ref) > CHATTER_DEADBAND_M_S, ref, 0.0))
            ticks = np.flatnonzero(sign)
            flips = ticks[1:][np.diff(sign[ticks]) != 0]
            if flips.size >= CHATTER_FLIPS:
                spans = flips[CHATTER_FLIPS - 1 :] - flips[: flips.size - CHATTER_FLIPS + 1]
                if (spans < round(1.0 / DT_S)).any():
                    worst("chatter", float(flips.size))
        spikes = reference_spikes(trace.refs[:, i])
        v.metrics[f"spikes_{i}"] = float(spikes)
        if spikes:
            worst("spikes", float(spikes))
        # Spec §10.2-3 from the poses: per tick, the unicycle's arc between consecutive poses.
        dpsi = np.diff(np.unwrap(psi))
        step = np.diff(xy, axis=0)
        mid = psi[:-1] + 0.5 * dpsi
        along = step[:, 0] * np.cos(mid) + step[:, 1] * np.sin(mid)
        half = 0.5 * dpsi
        arc = np.where(np.abs(half) > 1e-9, half / np.sin(np.where(np.abs(half) > 1e-9, half, 1.0)), 1.0)
        speed = along * arc / DT_S
        omega = dpsi / DT_S
        wheel = np.abs(
            np.column_stack([speed + 0.5 * rr.track_m * omega, speed - 0.5 * rr.track_m * omega])
        ).max()
        v.metrics[f"wheel_ratio_{i}"] = float(wheel / rr.max_wheel_m_s)
        if wheel > LIMIT_SLACK * rr.max_wheel_m_s:
            worst("s10_wheel", float(wheel / rr.max_wheel_m_s))
        lateral = float(np.abs(speed * omega).max(initial=0.0))
        v.metrics[f"lateral_ratio_{i}"] = lateral / rr.max_lateral_m_s2
        if lateral > LIMIT_SLACK * rr.max_lateral_m_s2:
            worst("s10_centrifugal", lateral / rr.max_lateral_m_s2)
        # Spec §10.5: after each tick's eq. (7), the curve passes through where the robot was.
        on = np.isin(trace.status[:, i], (Status.FOLLOWING, Status.AVOIDING))
        if on.any():
            res, tt = _curve_residual(trace.curve[on, i], xy[:-1][on])
            counted = ~(trace.last[on, i] & (tt > PIN_T))
            if counted.any() and res[counted].max() > CURVE_RESIDUAL_M:
                worst("s10_curve", float(res[counted].max()))
        # Cross-track error and the detour round each circle.
        chords = np.vstack([rr.path[::4], rr.path[-1:]])  # 2 cm chords: < 0.5 mm off a 0.1 m bend
        if free:
            cross.append(float(_dist_to_polyline(xy[::2], chords).max()))
        if g.circles.shape[0]:
            off = _dist_to_polyline(xy[::2], chords)
            for cx, cy, cr in g.circles:
                need = max(0.0, cr + r - float(_dist_to_polyline(np.array([[cx, cy]]), chords)[0]))
                close = np.hypot(xy[::2, 0] - cx, xy[::2, 1] - cy) < cr + r + 1.5
                if close.any():
                    excess.append(float(off[close].max()) - need)
    if "collision" in fail:
        fail["s10_contact"] = fail["collision"]
    v.metrics["arrival_ratio"] = max(arrival)
    if cross:
        v.metrics["cross_track_m"] = max(cross)
    if excess:
        v.metrics["detour_excess_m"] = max(excess)
    v.metrics["ticks"] = float(T)
    return v
