"""Routes as people draw them (issue 24): the corpus of ``fingerdrive.synthetic`` (gestures, letters,
spirals; against walls, through circles, across a disc's way, several robots, the warehouse map), run
in the 200 Hz simulation and judged from the poses with geometry of its own, never from the run's
status or summary.

    python bench/bench_corpus.py --seeds 0:250 [--kind disc] [--jobs 2] [--save DIR]
    python bench/bench_corpus.py --only disc-0137 [--plot run.png]     # one run, every check
    python bench/bench_corpus.py --scenario DIR/disc-0137.json         # judge a saved run again

A seed is one run; its kind is ``seed % 6`` (``KINDS``) unless ``--kind`` names one. ``--save DIR``
writes each run with a serious or a spec §10 failure as a scenario file (``fingerdrive simulate
DIR/NAME.json`` replays it) beside its verdict (``NAME.verdict.json``). The judge's checks and
thresholds: ``fingerdrive.judge``.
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
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from common import table
from fingerdrive.errors import FingerdriveError
from fingerdrive.io.scenario import Scenario, parse_scenario
from fingerdrive.judge import OTHER, S10, SERIOUS, Trace, Verdict, geometry, judge, robot_runs
from fingerdrive.online.tracker import I_COLUMNS, Status
from fingerdrive.planning.bezier import sample
from fingerdrive.planning.mapping import Workspace
from fingerdrive.planning.stroke import Stroke
from fingerdrive.synthetic import (
    TEMPLATES,
    Variation,
    circles_on_path,
    crossing_disc,
    draw_template,
    shelf_route,
    wall_stroke,
)
from fingerdrive.world.obstacles import OccupancyGrid, World, load_map

KINDS = ("free-dyn", "free-kin", "circles", "disc", "robots", "warehouse")
#: Kinds with nothing in the way but the workspace's edge.
FREE = ("free-dyn", "free-kin")
MAP = Path(str(resources.files("fingerdrive").joinpath("data", "maps", "warehouse.yaml")))
DT_S = 0.005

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


def scenario_of(doc: dict[str, Any], base_dir: Path = MAP.parent) -> Scenario:
    """``parse_scenario``, with the warehouse map loaded once per process (it takes seconds)."""
    if doc.get("map") != str(MAP):
        return parse_scenario(doc, base_dir=base_dir)
    grid = _grid()
    ws = grid.workspace
    bare = {k: v for k, v in doc.items() if k != "map"}
    bare["workspace"] = {"x_m": ws.x_m, "y_m": ws.y_m, "width_m": ws.width_m, "height_m": ws.height_m}
    s = parse_scenario(bare)
    world = World(ws, circles=s.world.circles, polygons=s.world.polygons, moving=s.world.moving, grid=grid)
    return dataclasses.replace(s, world=world, map_path=str(MAP))


def _planned(doc: dict[str, Any]) -> tuple[Scenario, dict[str, Any]]:
    """The scenario and its simulator's plans (raises FingerdriveError if a route cannot be planned)."""
    scenario = scenario_of(doc)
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
        _, plans = _planned(doc)
        # As long as the bench runs it, so that ``fingerdrive simulate`` replays the same span.
        doc["duration_s"] = round(2.0 * max(p.profile.duration_s for p in plans.values()) + 15.0, 3)
        return doc
    raise RuntimeError(f"{name}: no scenario could be built in 50 tries")


_GRID: OccupancyGrid | None = None


def _grid() -> OccupancyGrid:
    global _GRID
    if _GRID is None:
        _GRID = load_map(MAP)
    return _GRID


# --- Running ----------------------------------------------------------------------------------------


def run_scenario(scenario: Scenario) -> tuple[Trace, dict[str, Any]]:
    """Run until every robot has been at rest at its goal (within the goal tolerance: one pushed
    farther off goes back) for 1 s, or every robot has stopped for 3 s
    (with no disc left in the workspace), or for the scenario's duration (``build``: twice the
    longest plan's and 15 s more)."""
    sim = scenario.build()
    n = sim.n
    plans = dict(sim.plans)
    ticks = round(scenario.duration_s / DT_S)
    poses = np.empty((ticks + 1, n, 3))
    refs = np.empty((ticks, n, 2))
    status = np.empty((ticks, n), dtype=np.int64)
    curve = np.empty((ticks, n, 4, 2))
    last = np.empty((ticks, n), dtype=bool)
    kcol, ncol = I_COLUMNS.index("k"), I_COLUMNS.index("n_segments")
    p = sim.plant
    poses[0] = np.column_stack([p.x_m, p.y_m, p.heading_rad])
    rows = np.arange(n)
    goals = sim.tracker.goal_m()
    tolerance = sim.tracker.params.goal_tolerance_m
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
        done = (
            (result.status == Status.GOAL_REACHED).all()
            and rest * DT_S >= 1.0
            and (np.hypot(*(poses[k + 1, :, :2] - goals).T) <= tolerance).all()
        )
        stopped = not np.isin(result.status, (Status.FOLLOWING, Status.AVOIDING)).any() and rest * DT_S >= 3.0
        if stopped and sim.world.moving:
            discs = sim.world.moving_state(sim.time_s)[0]
            stopped = not ws.contains(discs).any()
        if done or stopped:
            ticks = k + 1
            break
    trace = Trace(poses[: ticks + 1], refs[:ticks], status[:ticks], curve[:ticks], last[:ticks])
    return trace, plans


# --- Running a set ------------------------------------------------------------------------------------


def judged(scenario: Scenario, name: str, kind: str) -> Verdict:
    trace, plans = run_scenario(scenario)
    return judge(
        name, kind, scenario.mode, trace, geometry(scenario), robot_runs(scenario, plans), free=kind in FREE
    )


def one(job: tuple[str, int, str | None]) -> tuple[Verdict, dict[str, Any] | None]:
    """Build, run and judge ``kind-seed``; the scenario document too when the run fails."""
    kind, seed, save = job
    doc = build(kind, seed)
    verdict = judged(scenario_of(doc), doc["name"], kind)
    verdict.route = json.loads(doc["description"])["route"]
    return verdict, (doc if save and (verdict.serious or not verdict.passes_s10) else None)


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
        "spikes",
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
            v.route,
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
        "reachable goal not reached (> 0.3 m at the end), a loop (≥ 5 rad more turning than the plan), "
        "chatter (≥ 6 sign flips of a wheel reference in 1 s). Not serious: a residual > 5 mm, arriving "
        "later than twice the plan, and spikes (a wheel reference that jumps by > 0.5 m/s and straight "
        "back on the next tick; the column counts runs). Spec §10 at its own tolerance: waypoints "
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
    ax.set_title(f"{verdict.name}: {verdict.route}")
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
        scenario = scenario_of(doc, base)
        trace, plans = run_scenario(scenario)
        verdict = judge(
            name,
            kind,
            scenario.mode,
            trace,
            geometry(scenario),
            robot_runs(scenario, plans),
            free=kind in FREE,
        )
        verdict.route = json.loads(doc["description"]).get("route", "")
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
