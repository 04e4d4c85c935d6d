"""Scenario files: a world, robots with their routes, and how long to run (``docs/formats.md``).

:func:`load_scenario` decodes and checks a scenario document once, naming the field at fault;
:meth:`Scenario.build` turns it into a ready :class:`~fingerdrive.sim.fleet.Simulator` with every route
planned. Routes are strokes (the stroke format, drawn on a pad and mapped onto the workspace) or waypoints in
metres. Routes may start later than time 0 (``start_s``); :meth:`Scenario.run` starts them on time.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from fingerdrive.errors import FingerdriveError, FormatError
from fingerdrive.io.formats import _number, _object, load_json, parse_stroke, parse_workspace
from fingerdrive.online.schema_params import SchemaParams
from fingerdrive.online.tracker import TrackerParams
from fingerdrive.planning.mapping import Mapping, Workspace
from fingerdrive.planning.plan import PlanParams
from fingerdrive.planning.stroke import Stroke
from fingerdrive.sim.fleet import Simulator, StepResult
from fingerdrive.world.dynamics import ControllerParams
from fingerdrive.world.obstacles import Circle, MovingObstacle, Polygon, World, load_map
from fingerdrive.world.robot import RobotParams, preset, with_track

__all__ = ["RobotSpec", "Scenario", "builtin_names", "load_scenario", "parse_scenario", "resolve"]

SCENARIO_VERSION = 1


@dataclass(frozen=True, eq=False)
class RobotSpec:
    """One robot of a scenario and its route (either ``stroke`` or ``waypoints_m``)."""

    id: str
    params: RobotParams
    start_pose: tuple[float, float, float]
    stroke: Stroke | None = None
    waypoints_m: np.ndarray | None = None
    start_s: float = 0.0


@dataclass(frozen=True, eq=False)
class Scenario:
    """A decoded scenario; :meth:`build` makes the simulator."""

    name: str
    description: str
    world: World
    robots: list[RobotSpec]
    duration_s: float
    mode: str = "dynamic"
    seed: int = 0
    position_noise_m: float = 0.0
    mapping: str = "stretch"
    tolerance_m: float | None = None
    tracker: TrackerParams = field(default_factory=TrackerParams)
    schemas: SchemaParams = field(default_factory=SchemaParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    planning: PlanParams = field(default_factory=PlanParams)
    map_path: str | None = None

    def with_mode(self, mode: str) -> Scenario:
        return dataclasses.replace(self, mode=mode)

    def build(self, *, start_routes: bool = True) -> Simulator:
        """The simulator with every robot placed; routes starting at 0 are already planned and started
        (with ``start_routes``; else call :meth:`start_initial_routes`, e.g. once a recorder listens).

        Raises:
            FormatError: a robot overlapping an obstacle or another robot, or a route that cannot be
                planned (the message names the robot).
        """
        sim = Simulator(
            self.world,
            mode=self.mode,  # type: ignore[arg-type]
            tracker_params=self.tracker,
            schemas=self.schemas,
            controller=self.controller,
            planning=self.planning,
            seed=self.seed,
            position_noise_m=self.position_noise_m,
        )
        for spec in self.robots:
            try:
                sim.add_robot(spec.id, spec.params, spec.start_pose)
            except FingerdriveError as exc:
                raise FormatError(f"scenario robot {spec.id!r}: {exc}") from None
        if start_routes:
            self.start_initial_routes(sim)
        return sim

    def start_initial_routes(self, sim: Simulator) -> None:
        for spec in self.robots:
            if spec.start_s <= 0 and (spec.stroke is not None or spec.waypoints_m is not None):
                self.start_route(sim, spec)

    def route_points(self, spec: RobotSpec) -> tuple[np.ndarray, bool]:
        """The route of ``spec`` in workspace metres, and whether it still needs waypoint extraction."""
        if spec.waypoints_m is not None:
            return spec.waypoints_m, False
        assert spec.stroke is not None
        mapping = Mapping(
            workspace=self.world.workspace,
            pad_aspect=spec.stroke.pad.width / spec.stroke.pad.height,
            mode=self.mapping,  # type: ignore[arg-type]
        )
        return mapping.to_workspace(spec.stroke.pad_fractions(self.planning.touch_filter)), True

    def tolerance_for(self, spec: RobotSpec) -> float:
        if self.tolerance_m is not None:
            return self.tolerance_m
        if self.planning.tolerance_m is not None:
            return self.planning.tolerance_m
        if spec.stroke is None:
            return 0.01  # waypoints are used as given; only repeated points are dropped
        mapping = Mapping(
            workspace=self.world.workspace,
            pad_aspect=spec.stroke.pad.width / spec.stroke.pad.height,
            mode=self.mapping,  # type: ignore[arg-type]
        )
        return self.planning.tolerance_pad_fraction * mapping.metres_per_pad_width

    def start_route(self, sim: Simulator, spec: RobotSpec) -> None:
        from fingerdrive.planning.plan import plan_route

        points, extract = self.route_points(spec)
        try:
            plan = plan_route(
                points,
                spec.params,
                self.planning,
                tolerance_m=self.tolerance_for(spec),
                start_pose=sim.pose(spec.id),
                extract=extract,
                world=sim.world,
            )
        except FingerdriveError as exc:
            raise FormatError(f"scenario robot {spec.id!r}: route: {exc}") from None
        sim.follow(spec.id, plan)

    def run(self, sim: Simulator, *, on_step: Callable[[Simulator, StepResult], None] | None = None) -> None:
        """Run ``sim`` (from :meth:`build`) for the scenario's duration, starting late routes on time."""
        pending = sorted(
            (s for s in self.robots if s.start_s > 0 and (s.stroke is not None or s.waypoints_m is not None)),
            key=lambda s: s.start_s,
        )
        ticks = round(self.duration_s / sim.dt_s)
        for _ in range(ticks):
            while pending and sim.time_s >= pending[0].start_s - 1e-12:
                self.start_route(sim, pending.pop(0))
            result = sim.step()
            if on_step is not None:
                on_step(sim, result)


def _params(cls: type[Any], doc: Any, where: str) -> Any:
    if doc is None:
        return cls()
    known = {f.name for f in dataclasses.fields(cls)}
    fields_doc = dict(_object(doc, where, set(), known))
    # Nested parameter objects (TrackerParams.shield, PlanParams.touch_filter: an object, or null).
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        value = fields_doc.get(f.name)
        nested = [
            t
            for t in (hints[f.name], *typing.get_args(hints[f.name]))
            if isinstance(t, type) and dataclasses.is_dataclass(t)
        ]
        if isinstance(value, dict) and nested:
            fields_doc[f.name] = _params(nested[0], value, f"{where}.{f.name}")
    try:
        return cls(**fields_doc)
    except (FingerdriveError, TypeError) as exc:
        raise FormatError(f"{where}: {exc}") from None


def _point(value: Any, where: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise FormatError(f"{where} must be [x_m, y_m], got {value!r}")
    return _number(value[0], f"{where}[0]"), _number(value[1], f"{where}[1]")


def _points(value: Any, where: str, min_rows: int) -> list[tuple[float, float]]:
    if not isinstance(value, list) or len(value) < min_rows:
        raise FormatError(f"{where} must be a list of at least {min_rows} [x_m, y_m] points")
    return [_point(p, f"{where}[{i}]") for i, p in enumerate(value)]


def _obstacles(doc: Any) -> tuple[list[Circle], list[Polygon], list[MovingObstacle]]:
    top = _object(doc, "scenario.obstacles", set(), {"circles", "polygons", "moving"})
    circles: list[Circle] = []
    polygons: list[Polygon] = []
    moving: list[MovingObstacle] = []
    try:
        for i, c in enumerate(top.get("circles", [])):
            w = f"scenario.obstacles.circles[{i}]"
            c = _object(c, w, {"center_m", "radius_m"}, set())
            circles.append(
                Circle(_point(c["center_m"], f"{w}.center_m"), _number(c["radius_m"], f"{w}.radius_m"))
            )
        for i, p in enumerate(top.get("polygons", [])):
            w = f"scenario.obstacles.polygons[{i}]"
            p = _object(p, w, {"vertices_m"}, set())
            polygons.append(Polygon(tuple(_points(p["vertices_m"], f"{w}.vertices_m", 3))))
        for i, m in enumerate(top.get("moving", [])):
            w = f"scenario.obstacles.moving[{i}]"
            m = _object(m, w, {"radius_m"}, {"start_m", "velocity_m_s", "waypoints_m", "speed_m_s"})
            moving.append(
                MovingObstacle(
                    _number(m["radius_m"], f"{w}.radius_m"),
                    start_m=_point(m["start_m"], f"{w}.start_m") if "start_m" in m else None,
                    velocity_m_s=_point(m["velocity_m_s"], f"{w}.velocity_m_s")
                    if "velocity_m_s" in m
                    else None,
                    waypoints_m=tuple(_points(m["waypoints_m"], f"{w}.waypoints_m", 2))
                    if "waypoints_m" in m
                    else None,
                    speed_m_s=_number(m["speed_m_s"], f"{w}.speed_m_s") if "speed_m_s" in m else None,
                )
            )
    except FingerdriveError as exc:
        if isinstance(exc, FormatError):
            raise
        raise FormatError(f"scenario.obstacles: {exc}") from None
    return circles, polygons, moving


def _robot(doc: Any, i: int, workspace: Workspace) -> RobotSpec:
    w = f"scenario.robots[{i}]"
    r = _object(doc, w, {"id", "start_pose"}, {"preset", "track_from", "overrides", "route"})
    rid = r["id"]
    if not isinstance(rid, str) or not rid:
        raise FormatError(f"{w}.id must be a non-empty string, got {rid!r}")
    try:
        params = preset(r.get("preset", "pioneer-2dxe"))
        params = with_track(params, r.get("track_from", "D"))
        if "overrides" in r:
            ov = _object(
                r["overrides"], f"{w}.overrides", set(), {f.name for f in dataclasses.fields(RobotParams)}
            )
            params = params.replace(**ov)
    except FingerdriveError as exc:
        raise FormatError(f"{w}: {exc}") from None
    sp = r["start_pose"]
    if not isinstance(sp, list) or len(sp) != 3:
        raise FormatError(f"{w}.start_pose must be [x_m, y_m, heading_rad], got {sp!r}")
    pose = (
        _number(sp[0], f"{w}.start_pose[0]"),
        _number(sp[1], f"{w}.start_pose[1]"),
        _number(sp[2], f"{w}.start_pose[2]"),
    )
    if "route" not in r:
        return RobotSpec(rid, params, pose)  # idle until given a route (fingerdrive serve)
    route = _object(r["route"], f"{w}.route", set(), {"stroke", "waypoints_m", "start_s"})
    if ("stroke" in route) == ("waypoints_m" in route):
        raise FormatError(f"{w}.route needs exactly one of stroke or waypoints_m")
    start_s = _number(route.get("start_s", 0.0), f"{w}.route.start_s")
    if start_s < 0:
        raise FormatError(f"{w}.route.start_s must be >= 0 s, got {start_s}")
    if "stroke" in route:
        stroke = parse_stroke(route["stroke"]).stroke
        return RobotSpec(rid, params, pose, stroke=stroke, start_s=start_s)
    pts = np.array(_points(route["waypoints_m"], f"{w}.route.waypoints_m", 1))
    outside = ~workspace.contains(pts)
    if outside.any():
        j = int(np.flatnonzero(outside)[0])
        raise FormatError(f"{w}.route.waypoints_m[{j}] = {pts[j].tolist()} is outside the workspace")
    return RobotSpec(rid, params, pose, waypoints_m=pts, start_s=start_s)


def parse_scenario(doc: Any, base_dir: Path | None = None) -> Scenario:
    """Decode a scenario document (``docs/formats.md`` § Scenario); ``map`` paths are relative to
    ``base_dir``."""
    optional = {
        "format_version",
        "name",
        "description",
        "workspace",
        "map",
        "mode",
        "seed",
        "position_noise_m",
        "mapping",
        "tolerance_m",
        "obstacles",
        "tracker",
        "schemas",
        "controller",
        "planning",
    }
    top = _object(doc, "scenario", {"robots", "duration_s"}, optional)
    if top.get("format_version", SCENARIO_VERSION) != SCENARIO_VERSION:
        raise FormatError(
            f"scenario.format_version must be {SCENARIO_VERSION}, got {top['format_version']!r}"
        )
    if ("workspace" in top) == ("map" in top):
        raise FormatError("scenario needs exactly one of workspace or map")
    grid = None
    map_path = None
    if "map" in top:
        if not isinstance(top["map"], str):
            raise FormatError(f"scenario.map must be a path to a map_server YAML file, got {top['map']!r}")
        map_path = top["map"]
        grid = load_map((base_dir or Path.cwd()) / map_path)
        workspace = grid.workspace
    else:
        workspace = parse_workspace(top["workspace"], "scenario.workspace")
    circles, polygons, moving = _obstacles(top["obstacles"]) if "obstacles" in top else ([], [], [])
    world = World(workspace, circles=circles, polygons=polygons, moving=moving, grid=grid)
    robots_doc = top["robots"]
    if not isinstance(robots_doc, list) or not robots_doc:
        raise FormatError("scenario.robots must be a non-empty list")
    robots = [_robot(r, i, workspace) for i, r in enumerate(robots_doc)]
    ids = [r.id for r in robots]
    if len(set(ids)) != len(ids):
        raise FormatError(f"scenario.robots ids must be unique, got {ids}")
    duration = _number(top["duration_s"], "scenario.duration_s")
    if duration <= 0:
        raise FormatError(f"scenario.duration_s must be > 0 s, got {duration}")
    mode = top.get("mode", "dynamic")
    if mode not in ("dynamic", "kinematic"):
        raise FormatError(f"scenario.mode must be dynamic or kinematic, got {mode!r}")
    mapping = top.get("mapping", "stretch")
    if mapping not in ("stretch", "uniform"):
        raise FormatError(f"scenario.mapping must be stretch or uniform, got {mapping!r}")
    seed = top.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise FormatError(f"scenario.seed must be an integer >= 0, got {seed!r}")
    tol = top.get("tolerance_m")
    if tol is not None and _number(tol, "scenario.tolerance_m") <= 0:
        raise FormatError(f"scenario.tolerance_m must be > 0 m, got {tol}")
    noise = _number(top.get("position_noise_m", 0.0), "scenario.position_noise_m")
    if noise < 0:
        raise FormatError(f"scenario.position_noise_m must be >= 0 m, got {noise}")
    name = top.get("name", "")
    description = top.get("description", "")
    if not isinstance(name, str) or not isinstance(description, str):
        raise FormatError("scenario.name and scenario.description must be strings")
    return Scenario(
        name=name,
        description=description,
        world=world,
        robots=robots,
        duration_s=duration,
        mode=mode,
        seed=seed,
        position_noise_m=noise,
        mapping=mapping,
        tolerance_m=None if tol is None else float(tol),
        tracker=_params(TrackerParams, top.get("tracker"), "scenario.tracker"),
        schemas=_params(SchemaParams, top.get("schemas"), "scenario.schemas"),
        controller=_params(ControllerParams, top.get("controller"), "scenario.controller"),
        planning=_params(PlanParams, top.get("planning"), "scenario.planning"),
        map_path=map_path,
    )


def _builtin_dir() -> Path:
    return Path(str(resources.files("fingerdrive").joinpath("data", "scenarios")))


def builtin_names() -> list[str]:
    """The scenarios shipped with the package (``fingerdrive/data/scenarios``)."""
    return sorted(p.stem for p in _builtin_dir().glob("*.json"))


def resolve(path_or_name: str | Path) -> Path:
    """A scenario file: ``path_or_name`` itself if it exists, else the shipped scenario of that name.

    Raises:
        FormatError: neither exists (the message lists the shipped names).
    """
    p = Path(path_or_name)
    if p.exists():
        return p
    shipped = _builtin_dir() / f"{p.stem}.json"
    if p.suffix in ("", ".json") and p.parent == Path(".") and shipped.exists():
        return shipped
    raise FormatError(
        f"no scenario file {str(p)!r} and no shipped scenario of that name; "
        f"shipped: {', '.join(builtin_names())}"
    )


def load_scenario(path_or_name: str | Path) -> Scenario:
    """Read and decode a scenario file, or a shipped scenario by name (``fig9_kinematic``)."""
    p = resolve(path_or_name)
    return parse_scenario(load_json(p), base_dir=p.parent)
