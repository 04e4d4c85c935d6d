"""Routes as people draw them (issue 24): the corpus of ``fingerdrive.synthetic`` (gestures, letters,
spirals; against walls, through circles, across a disc's way, several robots, the warehouse map), run
in the 200 Hz simulation and judged from the poses with geometry of its own, never from the run's
status or summary.

    python bench/bench_corpus.py --seeds 0:250 [--kind disc] [--jobs 2] [--save DIR]
    python bench/bench_corpus.py --only disc-0137 [--plot run.png]     # one run, every check
    python bench/bench_corpus.py --scenario DIR/disc-0137.json         # judge a saved run again

A seed is one run; its kind is ``seed % 6`` (``KINDS``) unless ``--kind`` names one. ``--save DIR``
writes each failing run as a scenario file (``fingerdrive simulate DIR/NAME.json`` replays it) beside
its verdict (``NAME.verdict.json``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import multiprocessing
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from common import table
from fingerdrive.bezier import sample
from fingerdrive.errors import FingerdriveError
from fingerdrive.mapping import Workspace
from fingerdrive.scenario import Scenario, parse_scenario
from fingerdrive.stroke import Stroke
from fingerdrive.synthetic import (
    TEMPLATES,
    Variation,
    circles_on_path,
    crossing_disc,
    draw_template,
    shelf_route,
    wall_stroke,
)
from fingerdrive.tracker import I_COLUMNS, Status
from fingerdrive.world import OccupancyGrid, load_map

KINDS = ("free-dyn", "free-kin", "circles", "disc", "robots", "warehouse")
#: Kinds with nothing in the way but the workspace's edge.
FREE = ("free-dyn", "free-kin")
MAP = Path(str(resources.files("fingerdrive").joinpath("data", "maps", "warehouse.yaml")))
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
#: A goal is reached when the run ends this close to it, m; beyond 5 mm it is a residual (issue 24).
REACHED_M = 0.1
RESIDUAL_M = 0.005
#: Extra turning beyond the plan's that makes a loop, rad; sign flips of a wheel reference in 1 s that
#: make chatter (issue 24). A reference within 0.01 m/s of zero has no sign.
LOOP_RAD = 5.0
CHATTER_FLIPS = 6
CHATTER_DEADBAND_M_S = 0.01
#: Spec §10.2-3 as issue 24 asks: wheel speeds and v|ω| from the poses within 2 % of the limits.
LIMIT_SLACK = 1.02
#: Spec §10.5: the curve passes within this of the robot after every modification, m; not on the last
#: segment beyond ``PIN_T``, where the pinned goal's eq. (7) weight reaches its floor.
CURVE_RESIDUAL_M = 1e-9
PIN_T = 0.98
#: An arrival later than this times the plan's duration, with no obstacle, fails (issue 24).
LATE_RATIO = 2.0
#: Arrival: the robot stays within this of the goal from then on, m.
ARRIVED_M = 0.05

SERIOUS = ("collision", "exit", "missed_waypoint", "goal_not_reached", "loop", "chatter")
OTHER = ("residual", "late")
S10 = ("s10_waypoints", "s10_wheel", "s10_centrifugal", "s10_curve", "s10_contact")


# --- Building the runs ------------------------------------------------------------------------------


def _stroke_doc(stroke: Stroke) -> dict[str, Any]:
    p = stroke.pad
    return {
        "format_version": 1,
        "pad": {"width": p.width, "height": p.height, "y_down": p.y_down},
        "samples": stroke.samples.tolist(),
    }


def _start_pose(stroke: Stroke, ws: Workspace, rng: np.random.Generator) -> tuple[float, float, float]:
    """The robot where the finger came down, facing within ±30° of the way the stroke first goes."""
    uv = stroke.pad_fractions()
    xy = np.array([ws.x_m, ws.y_m]) + uv * np.array([ws.width_m, ws.height_m])
    run = np.hypot(*(xy - xy[0]).T)
    ahead = xy[int(np.argmax(run > 0.5))] if (run > 0.5).any() else xy[-1]
    lead = ahead - xy[0]
    heading = math.atan2(lead[1], lead[0]) + math.radians(float(rng.uniform(-30.0, 30.0)))
    return float(xy[0, 0]), float(xy[0, 1]), heading


def _doc(name: str, kind: str, mode: str, robots: list[dict[str, Any]], **world: Any) -> dict[str, Any]:
    doc: dict[str, Any] = {
        "format_version": 1,
        "name": name,
        "description": json.dumps({"kind": kind}),
        "mode": mode,
        "duration_s": 60.0,
        "robots": robots,
    }
    if mode == "dynamic":
        doc["tracker"] = {"centrifugal": "closed_form", "heading_time_s": 0.05}
    if "map" in world:
        doc["map"] = str(world["map"])
    else:
        ws = Workspace()
        doc["workspace"] = {"x_m": ws.x_m, "y_m": ws.y_m, "width_m": ws.width_m, "height_m": ws.height_m}
    if world.get("obstacles"):
        doc["obstacles"] = world["obstacles"]
    return doc


def _robot(rid: str, preset_name: str, stroke: Stroke, pose: tuple[float, float, float]) -> dict[str, Any]:
    return {
        "id": rid,
        "preset": preset_name,
        "start_pose": list(pose),
        "route": {"stroke": _stroke_doc(stroke)},
    }


def _planned(doc: dict[str, Any]) -> tuple[Scenario, dict[str, Any]]:
    """The scenario and its simulator's plans (raises FingerdriveError if a route cannot be planned)."""
    scenario = parse_scenario(doc, base_dir=MAP.parent)
    sim = scenario.build()
    return scenario, sim.plans


def _gesture(rng: np.random.Generator, template: str, wall: bool, size: tuple[float, float]) -> Stroke:
    if wall:
        return wall_stroke(rng, template, workspace=Workspace())
    return draw_template(rng, template, variation=Variation.draw(rng, size=size))


def build(kind: str, seed: int) -> dict[str, Any]:
    """The scenario document of run ``kind-seed``: drawn from ``default_rng([kind index, seed])``."""
    rng = np.random.default_rng([KINDS.index(kind), seed])
    name = f"{kind}-{seed:04d}"
    ws = Workspace()
    names = sorted(TEMPLATES)
    for _ in range(50):
        template = names[int(rng.integers(len(names)))]
        try:
            if kind in FREE:
                wall = rng.uniform() < 0.3
                stroke = _gesture(rng, template, wall, (0.3, 0.9))
                label = f"{template}{' by a wall' if wall else ''}"
                dyn = kind == "free-dyn"
                robot = _robot(
                    "r1", "pioneer-2dxe" if dyn else "pioneer-2dxe-fig9", stroke, _start_pose(stroke, ws, rng)
                )
                doc = _doc(name, kind, "dynamic" if dyn else "kinematic", [robot])
                _planned(doc)
            elif kind in ("circles", "disc"):
                stroke = _gesture(rng, template, False, (0.5, 0.95))
                label = template
                doc = _doc(
                    name,
                    kind,
                    "dynamic",
                    [_robot("r1", "pioneer-2dxe", stroke, _start_pose(stroke, ws, rng))],
                )
                _, plans = _planned(doc)
                plan = plans["r1"]
                if kind == "circles":
                    circles = circles_on_path(rng, plan, count=int(rng.integers(1, 3)))
                    if not circles:
                        continue
                    doc["obstacles"] = {
                        "circles": [{"center_m": list(c.center_m), "radius_m": c.radius_m} for c in circles]
                    }
                else:
                    disc = crossing_disc(rng, plan)
                    doc["obstacles"] = {
                        "moving": [
                            {
                                "radius_m": disc.radius_m,
                                "start_m": list(disc.start_m or ()),
                                "velocity_m_s": list(disc.velocity_m_s or ()),
                            }
                        ]
                    }
                _planned(doc)
            elif kind == "robots":
                count = int(rng.integers(2, 4))
                robots, poses, goals, labels = [], [], [], []
                for i in range(count):
                    t = names[int(rng.integers(len(names)))] if i else template
                    var = dataclasses.replace(
                        Variation.draw(rng, size=(0.3, 0.6)),
                        place_u=float(rng.uniform(0.25, 0.75)),
                        place_v=float(rng.uniform(0.25, 0.75)),
                    )
                    stroke = draw_template(rng, t, variation=var)
                    pose = _start_pose(stroke, ws, rng)
                    uv = stroke.pad_fractions()[-1]
                    robots.append(_robot(f"r{i + 1}", "pioneer-2dxe", stroke, pose))
                    poses.append(np.array(pose[:2]))
                    goals.append(uv * [ws.width_m, ws.height_m])
                    labels.append(t)
                apart = all(
                    math.dist(poses[i], poses[j]) >= 1.5
                    and math.dist(goals[i], goals[j]) >= 1.2
                    and math.dist(goals[i], poses[j]) >= 1.0
                    for i in range(count)
                    for j in range(count)
                    if i != j
                )
                if not apart:
                    continue
                label = "+".join(labels)
                doc = _doc(name, kind, "dynamic", robots)
                _planned(doc)
            else:
                grid = _grid()
                shelf = ("along", "through", "around")[seed % 3]
                stroke = shelf_route(rng, grid, shelf)  # type: ignore[arg-type]
                label = f"{shelf} a shelf"
                pose = _start_pose(stroke, grid.workspace, rng)
                doc = _doc(name, kind, "dynamic", [_robot("r1", "pioneer-2dxe", stroke, pose)], map=MAP)
                _planned(doc)
        except FingerdriveError:
            continue
        doc["description"] = json.dumps({"kind": kind, "seed": seed, "route": label})
        return doc
    raise RuntimeError(f"{name}: no scenario could be built in 50 tries")


_GRID: OccupancyGrid | None = None


def _grid() -> OccupancyGrid:
    global _GRID
    if _GRID is None:
        _GRID = load_map(MAP)
    return _GRID


# --- Running ----------------------------------------------------------------------------------------


@dataclass
class Trace:
    """What a run recorded, tick by tick (``T`` ticks, ``n`` robots)."""

    poses: np.ndarray  # (T + 1, n, 3): x, y, heading after each tick (row 0: the start)
    refs: np.ndarray  # (T, n, 2): reference wheel speeds (right, left) of each tick, m/s
    status: np.ndarray  # (T, n): status after each tick (only for which ticks modify the curve)
    curve: np.ndarray  # (T, n, 4, 2): the current segment after each tick's eq. (7)
    last: np.ndarray  # (T, n) bool: that segment is the route's last


def run_scenario(scenario: Scenario) -> tuple[Trace, dict[str, Any]]:
    """Run until every robot has been at rest at its goal for 1 s, or every robot has stopped for 3 s
    (with no disc left in the workspace), or twice the longest plan's duration and 15 s more."""
    sim = scenario.build()
    n = sim.n
    plans = dict(sim.plans)
    limit = 2.0 * max(p.profile.duration_s for p in plans.values()) + 15.0
    ticks = round(limit / DT_S)
    poses = np.empty((ticks + 1, n, 3))
    refs = np.empty((ticks, n, 2))
    status = np.empty((ticks, n), dtype=np.int64)
    curve = np.empty((ticks, n, 4, 2))
    last = np.empty((ticks, n), dtype=bool)
    kcol, ncol = I_COLUMNS.index("k"), I_COLUMNS.index("n_segments")
    p = sim.plant
    poses[0] = np.column_stack([p.x_m, p.y_m, p.heading_rad])
    rows = np.arange(n)
    rest = 0
    ws = sim.world.workspace
    for k in range(ticks):
        result = sim.step()
        poses[k + 1] = np.column_stack([p.x_m, p.y_m, p.heading_rad])
        refs[k, :, 0], refs[k, :, 1] = result.v_right_ref_m_s, result.v_left_ref_m_s
        status[k] = result.status
        seg = sim.tracker.state_i[:, kcol]
        curve[k] = sim.tracker.segments[rows, seg]
        last[k] = seg == sim.tracker.state_i[:, ncol] - 1
        moving = np.abs(poses[k + 1] - poses[k]).max() > 1e-7
        rest = 0 if moving else rest + 1
        done = (result.status == Status.GOAL_REACHED).all() and rest * DT_S >= 1.0
        stopped = not np.isin(result.status, (Status.FOLLOWING, Status.AVOIDING)).any() and rest * DT_S >= 3.0
        if stopped and sim.world.moving:
            discs = sim.world.moving_state(sim.time_s)[0]
            stopped = not ws.contains(discs).any()
        if done or stopped:
            ticks = k + 1
            break
    trace = Trace(poses[: ticks + 1], refs[:ticks], status[:ticks], curve[:ticks], last[:ticks])
    return trace, plans


# --- The judge --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Geometry:
    """The world as the judge sees it, from the scenario's definition."""

    workspace: Workspace
    circles: np.ndarray  # (C, 3): x, y, r
    discs: np.ndarray  # (Q, 5): x0, y0, vx, vy, r (straight-line motion)
    cells: np.ndarray  # (M, 2) centres of the map's occupied boundary cells
    half_cell_m: float


@dataclass(frozen=True)
class RobotRun:
    """One robot's plan as the judge needs it."""

    waypoints: np.ndarray  # (K + 1, 2)
    path: np.ndarray  # (P, 2) the planned path, densely sampled
    duration_s: float
    radius_m: float
    track_m: float
    max_wheel_m_s: float
    max_lateral_m_s2: float


@dataclass
class Verdict:
    """The checks of one run: ``failures`` names each failed check with a number that says how badly."""

    name: str
    kind: str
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


def robot_runs(scenario: Scenario, plans: dict[str, Any]) -> list[RobotRun]:
    out = []
    for spec in scenario.robots:
        plan = plans[spec.id]
        r = spec.params
        per = max(int(plan.segment_lengths_m.max() / 0.005), 8)
        out.append(
            RobotRun(
                plan.waypoints_m.copy(),
                sample(plan.segments_m, per),
                plan.profile.duration_s,
                r.radius_m,
                r.track_m,
                r.max_wheel_speed_m_s,
                r.max_lateral_accel_m_s2,
            )
        )
    return out


def _dist_to_points(q: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """For each of ``q`` (N, 2), the distance to the nearest of ``pts`` (M, 2), chunked."""
    out = np.full(q.shape[0], np.inf)
    if pts.shape[0] == 0:
        return out
    step = max(1, 2_000_000 // max(pts.shape[0], 1))
    for i in range(0, q.shape[0], step):
        d = q[i : i + step, None, :] - pts[None]
        out[i : i + step] = np.sqrt((d * d).sum(-1)).min(axis=1)
    return out


def _dist_to_polyline(q: np.ndarray, line: np.ndarray) -> np.ndarray:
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


def _cell_gap(q: np.ndarray, g: Geometry) -> np.ndarray:
    """Distance from each of ``q`` to the nearest map cell (a square), m."""
    out = np.full(q.shape[0], np.inf)
    if g.cells.shape[0] == 0:
        return out
    step = max(1, 2_000_000 // g.cells.shape[0])
    for i in range(0, q.shape[0], step):
        d = np.maximum(np.abs(q[i : i + step, None, :] - g.cells[None]) - g.half_cell_m, 0.0)
        out[i : i + step] = np.sqrt((d * d).sum(-1)).min(axis=1)
    return out


def _static_gap(q: np.ndarray, g: Geometry) -> np.ndarray:
    """Surface distance from each of ``q`` to the nearest circle or map cell (not the edge), m."""
    out = _cell_gap(q, g)
    if g.circles.shape[0]:
        d = np.hypot(*(q[:, None, :] - g.circles[None, :, :2]).transpose(2, 0, 1)) - g.circles[None, :, 2]
        out = np.minimum(out, d.min(axis=1))
    return out


def _edge_gap(q: np.ndarray, ws: Workspace) -> np.ndarray:
    lo, hi = np.array([ws.x_m, ws.y_m]), np.array([ws.x_m + ws.width_m, ws.y_m + ws.height_m])
    return np.minimum(q - lo, hi - q).min(axis=1)


def _disc_positions(g: Geometry, times: np.ndarray) -> np.ndarray:
    """(T, Q, 2) disc centres at ``times``."""
    return g.discs[None, :, :2] + times[:, None, None] * g.discs[None, :, 2:4]


_FREE: dict[tuple[int, bytes, float], np.ndarray] = {}  # the free cells of each world seen, per radius


def _reachable(start: np.ndarray, goal: np.ndarray, radius: float, g: Geometry) -> bool:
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

    def cell(p: np.ndarray) -> tuple[int, int]:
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


def _curve_residual(curve: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance from each ``p`` (T, 2) to its cubic ``curve`` (T, 4, 2) and the nearest parameter:
    the best of 33 samples, then Newton on the squared distance."""
    t = np.linspace(0.0, 1.0, 33)

    def bez(tt: np.ndarray, order: int) -> np.ndarray:
        tt = tt[..., None]
        u = 1.0 - tt
        c0, c1, c2, c3 = (curve[:, None, i] if tt.ndim == 3 else curve[:, i] for i in range(4))
        if order == 0:
            return u**3 * c0 + 3 * tt * u**2 * c1 + 3 * tt**2 * u * c2 + tt**3 * c3
        if order == 1:
            return 3 * u**2 * (c1 - c0) + 6 * u * tt * (c2 - c1) + 3 * tt**2 * (c3 - c2)
        return 6 * u * (c2 - 2 * c1 + c0) + 6 * tt * (c3 - 2 * c2 + c1)

    grid = np.broadcast_to(t, (curve.shape[0], t.size))
    d = bez(grid, 0) - p[:, None]
    tt = t[(d * d).sum(-1).argmin(axis=1)]
    for _ in range(8):
        e, d1, d2 = bez(tt, 0) - p, bez(tt, 1), bez(tt, 2)
        g1 = (e * d1).sum(-1)
        g2 = (d1 * d1).sum(-1) + (e * d2).sum(-1)
        tt = np.clip(tt - g1 / np.where(np.abs(g2) > 1e-300, g2, 1e-300), 0.0, 1.0)
    return np.hypot(*(bez(tt, 0) - p).T), tt


def judge(name: str, kind: str, mode: str, trace: Trace, g: Geometry, robots: list[RobotRun]) -> Verdict:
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
        free = ~near
        if (miss[free] > MISS_SERIOUS_M).any():
            worst("missed_waypoint", float(miss[free].max()))
        if (miss[free] > WAYPOINT_TOL_M[mode]).any():
            worst("s10_waypoints", float(miss[free].max()))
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
            worst("residual", final)  # it came within 0.1 m: the goal is reachable
        away = np.flatnonzero(np.hypot(*(xy - goal).T) > ARRIVED_M)
        arrived = (away[-1] + 1) * DT_S if away.size else 0.0
        ratio = arrived / rr.duration_s if final <= ARRIVED_M else math.inf
        arrival.append(ratio)
        if kind in FREE and ratio > LATE_RATIO:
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
        if kind in FREE:
            cross.append(float(_dist_to_polyline(xy[::2], rr.path).max()))
        if g.circles.shape[0] and kind == "circles":
            off = _dist_to_polyline(xy, rr.path)
            for cx, cy, cr in g.circles:
                need = max(0.0, cr + r - float(_dist_to_polyline(np.array([[cx, cy]]), rr.path)[0]))
                close = np.hypot(xy[:, 0] - cx, xy[:, 1] - cy) < cr + r + 1.5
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


# --- Running a set ------------------------------------------------------------------------------------


def judged(scenario: Scenario, name: str, kind: str) -> Verdict:
    trace, plans = run_scenario(scenario)
    return judge(name, kind, scenario.mode, trace, geometry(scenario), robot_runs(scenario, plans))


def one(job: tuple[str, int, str | None]) -> tuple[Verdict, dict[str, Any] | None]:
    """Build, run and judge ``kind-seed``; the scenario document too when the run fails."""
    kind, seed, save = job
    doc = build(kind, seed)
    verdict = judged(parse_scenario(doc, base_dir=MAP.parent), doc["name"], kind)
    verdict.metrics["route"] = json.loads(doc["description"])["route"]  # type: ignore[assignment]
    return verdict, (doc if save and (verdict.failures) else None)


def parse_seeds(text: str) -> range:
    a, _, b = text.partition(":")
    return range(int(a), int(b)) if b else range(int(a), int(a) + 1)


def jobs_for(seeds: range, kind: str | None, runs: int | None) -> list[tuple[str, int]]:
    out = [(kind or KINDS[s % len(KINDS)], s) for s in seeds]
    return out[:runs] if runs is not None else out


def run_set(jobs: list[tuple[str, int]], *, workers: int = 2, save: Path | None = None) -> list[Verdict]:
    work = [(k, s, str(save) if save else None) for k, s in jobs]
    if workers > 1:
        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            results = list(pool.map(one, work, chunksize=4))
    else:
        results = [one(w) for w in work]
    if save is not None:
        save.mkdir(parents=True, exist_ok=True)
        for verdict, doc in results:
            if doc is not None:
                (save / f"{verdict.name}.json").write_text(json.dumps(doc), encoding="utf-8")
                (save / f"{verdict.name}.verdict.json").write_text(
                    json.dumps(dataclasses.asdict(verdict), indent=1), encoding="utf-8"
                )
    return [v for v, _ in results]


def summary_table(verdicts: list[Verdict]) -> str:
    rows = []
    for kind in [*KINDS, "all"]:
        vs = [v for v in verdicts if v.kind == kind or kind == "all"]
        if not vs:
            continue
        counts = {f: sum(f in v.failures for v in vs) for f in (*SERIOUS, *OTHER)}
        ratios = [v.metrics["arrival_ratio"] for v in vs]
        cross = [v.metrics["cross_track_m"] for v in vs if "cross_track_m" in v.metrics]
        excess = [v.metrics["detour_excess_m"] for v in vs if "detour_excess_m" in v.metrics]
        rows.append(
            [
                kind,
                str(len(vs)),
                str(sum(bool(v.serious) for v in vs)),
                *(str(counts[f]) for f in (*SERIOUS, *OTHER)),
                f"{100.0 * sum(v.passes_s10 for v in vs) / len(vs):.0f} %",
                f"{statistics.median(ratios):.2f}" if ratios else "-",
                f"{max(cross):.2f}" if cross else "-",
                f"{max(excess):.2f}" if excess else "-",
            ]
        )
    header = [
        "kind",
        "runs",
        "serious",
        "collision",
        "exit",
        "missed wp",
        "goal not reached",
        "loop",
        "chatter",
        "residual > 5 mm",
        "late > 2×",
        "pass §10",
        "median arrival / plan",
        "worst cross-track m",
        "worst detour excess m",
    ]
    return table(header, rows)


def s10_table(verdicts: list[Verdict]) -> str:
    rows = []
    for kind in [*KINDS, "all"]:
        vs = [v for v in verdicts if v.kind == kind or kind == "all"]
        if vs:
            rows.append([kind, *(str(sum(f in v.failures for v in vs)) for f in S10)])
    return table(
        ["kind", "waypoint tol", "wheel > 1.02 V_max", "v|ω| > 1.02 a_max", "curve residual", "contact"], rows
    )


def _severity(v: Verdict) -> tuple[float, ...]:
    f = v.failures
    return (
        len(v.serious),
        f.get("collision", 0.0) + f.get("exit", 0.0),
        f.get("goal_not_reached", 0.0),
        f.get("loop", 0.0),
        f.get("missed_waypoint", 0.0),
        f.get("chatter", 0.0),
    )


def worst_table(verdicts: list[Verdict], count: int = 10) -> str:
    bad = sorted((v for v in verdicts if v.serious), key=_severity, reverse=True)[:count]
    rows = [
        [
            f"`{v.name}`",
            str(v.metrics.get("route", "")),
            ", ".join(f"{k} {v.failures[k]:.2f}" for k in v.serious),
            f"`python bench/bench_corpus.py --only {v.name}`",
        ]
        for v in bad
    ]
    return table(["run", "route", "serious failures (m, rad, flips)", "replay"], rows)


def report(verdicts: list[Verdict], label: str) -> str:
    serious = sum(bool(v.serious) for v in verdicts)
    return "\n\n".join(
        [
            f"{label}: {len(verdicts)} runs; with a serious failure: {serious}.",
            summary_table(verdicts),
            "Spec §10 checks failed (runs):",
            s10_table(verdicts),
            "Worst runs:",
            worst_table(verdicts),
        ]
    )


def run(dev: str = "0:250", fresh: str = "10000:10250") -> str:
    """bench/run.py's section: the dev seeds and a fresh range, 2 workers."""
    parts = [
        "## Routes as people draw them (issue 24)",
        "The corpus of `fingerdrive.synthetic` (24 gesture templates with human variation; 30 % drawn "
        "against a wall in the free kinds), one run per seed in six kinds: no obstacles dynamic "
        "(`free-dyn`) and kinematic (`free-kin`, Fig. 9's robot), 1-2 circles on the planned path, a "
        "0.3 m disc crossing at 0.8 m/s on time, 2-3 robots with crossing routes, routes along, through "
        "and round the shelves of `warehouse_map`. Judged from the poses by `bench_corpus.judge`: "
        "serious = collision or exit, a waypoint missed by > 0.3 m with no obstacle within 1.2 m, a "
        "reachable goal not reached (> 0.1 m at the end), a loop (≥ 5 rad more turning than the plan), "
        "chatter (≥ 6 sign flips of a wheel reference in 1 s). Spec §10 at its own tolerance: waypoints "
        "0.05 m kinematic / 0.15 m dynamic, wheels and v|ω| from the poses within 2 %, curve residual "
        "≤ 1e-9 m (not in the pinned goal's last 2 %), no contact.",
    ]
    for label, seeds in (("Seeds " + dev + " (development)", dev), ("Seeds " + fresh + " (fresh)", fresh)):
        parts.append(report(run_set(jobs_for(parse_seeds(seeds), None, None)), label))
    return "\n\n".join(parts)


def _plot(path: Path, scenario: Scenario, trace: Trace, plans: dict[str, Any], verdict: Verdict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = geometry(scenario)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(16, 6), gridspec_kw={"width_ratios": [3, 2]})
    ws = g.workspace
    ax.add_patch(plt.Rectangle((ws.x_m, ws.y_m), ws.width_m, ws.height_m, fill=False))
    if g.cells.shape[0]:
        ax.plot(*g.cells.T, "s", color="0.6", ms=1)
    for cx, cy, cr in g.circles:
        ax.add_patch(plt.Circle((cx, cy), cr, color="0.5"))
    for k, spec in enumerate(scenario.robots):
        plan = plans[spec.id]
        ax.plot(*plan.mapped_stroke_m.T, ".", color="0.7", ms=2)
        ax.plot(*sample(plan.segments_m, 40).T, "-", color="0.4", lw=1)
        ax.plot(*plan.waypoints_m.T, "o", mfc="none", color="k", ms=6)
        ax.plot(*trace.poses[:, k, :2].T, "-", lw=1.2, label=spec.id)
        bx.plot(np.arange(trace.refs.shape[0]) * DT_S, trace.refs[:, k], lw=0.8)
    for q in range(g.discs.shape[0]):
        t = np.arange(0, trace.poses.shape[0], 200) * DT_S
        ax.plot(*(g.discs[q, :2] + t[:, None] * g.discs[q, 2:4]).T, "x", color="r", ms=4)
    ax.set_aspect("equal")
    ax.set_xlim(ws.x_m - 0.5, ws.x_m + ws.width_m + 0.5)
    ax.set_ylim(ws.y_m - 0.5, ws.y_m + ws.height_m + 0.5)
    ax.set_title(f"{verdict.name}: {verdict.metrics.get('route', '')}")
    ax.legend()
    bx.set_xlabel("time, s")
    bx.set_ylabel("reference wheel speeds, m/s")
    bx.set_title(", ".join(f"{k} {x:.2f}" for k, x in verdict.failures.items()) or "passes")
    fig.tight_layout()
    fig.savefig(path, dpi=80)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", default="0:500", help="A:B, one run per seed (default 0:500)")
    parser.add_argument("--runs", type=int, help="only the first N runs of the seeds")
    parser.add_argument("--jobs", type=int, default=2, choices=(1, 2), help="worker processes (2 cores max)")
    parser.add_argument("--kind", choices=KINDS, help="every seed in this kind (default: seed %% 6)")
    parser.add_argument("--only", metavar="NAME", help="one run, e.g. disc-0137: every check and metric")
    parser.add_argument("--scenario", type=Path, help="judge a saved scenario file (from --save)")
    parser.add_argument("--plot", type=Path, help="with --only or --scenario: plot the run to this PNG")
    parser.add_argument("--save", type=Path, metavar="DIR", help="write the failing runs' scenarios here")
    args = parser.parse_args()
    if args.only or args.scenario:
        if args.scenario:
            doc = json.loads(args.scenario.read_text("utf-8"))
            kind = json.loads(doc["description"])["kind"]
            name = doc["name"]
            base = args.scenario.parent
        else:
            kind, _, seed = args.only.rpartition("-")
            doc, name, base = build(kind, int(seed)), args.only, MAP.parent
        scenario = parse_scenario(doc, base_dir=base)
        trace, plans = run_scenario(scenario)
        verdict = judge(name, kind, scenario.mode, trace, geometry(scenario), robot_runs(scenario, plans))
        verdict.metrics["route"] = json.loads(doc["description"]).get("route", "")
        print(doc["description"])
        print(json.dumps(dataclasses.asdict(verdict), indent=1))
        if args.plot:
            _plot(args.plot, scenario, trace, plans, verdict)
            print(f"wrote {args.plot}")
        return
    t0 = time.perf_counter()
    jobs = jobs_for(parse_seeds(args.seeds), args.kind, args.runs)
    verdicts = run_set(jobs, workers=args.jobs, save=args.save)
    print(report(verdicts, f"Seeds {args.seeds}"))
    print(f"\n{len(verdicts)} runs in {time.perf_counter() - t0:.0f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
