"""The supervised world behind ``fingerdrive serve``: the simulator, what operators may do to it, and the
state the page draws. No sockets here: :mod:`fingerdrive.server.app` carries messages in and out.

Strokes arrive in canvas pixels; the page draws the workspace to scale, centred (``uniform`` mapping),
so the same mapping turns pixels back into metres. A stroke for several robots is driven as a formation:
each robot gets the route shifted sideways by its place in the row.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from fingerdrive.errors import FingerdriveError
from fingerdrive.io.scenario import Scenario
from fingerdrive.planning.bezier import sample, sample_parameters
from fingerdrive.planning.mapping import Mapping, Workspace
from fingerdrive.planning.plan import Plan, PlanParams, plan_route
from fingerdrive.planning.stroke import Pad, Stroke
from fingerdrive.server.protocol import (
    AddObstacle,
    Control,
    ProtocolError,
    RemoveObstacle,
    RouteMessage,
    SetParams,
    StrokeMessage,
)
from fingerdrive.sim.fleet import Event, Simulator, StepResult
from fingerdrive.world.obstacles import Circle, MovingObstacle, OccupancyGrid, World
from fingerdrive.world.robot import RobotParams

if TYPE_CHECKING:
    from fingerdrive.io.record import Recorder

__all__ = ["FORMATION_SPACING_M", "Session", "formation_offsets_m"]

#: Lateral distance between robots driving one stroke as a formation, m.
FORMATION_SPACING_M = 1.0
# Up to this many robots, every assignment of robots to places is tried (6! = 720 orders, ~7 ms).
_FORMATION_SEARCH = 6
# A route's direction at a point is taken over this much of its length either side, m.
_DIRECTION_WINDOW_M = 0.25
# Points per Bezier segment when a path is sent to the page.
_PATH_POINTS = 16
# Speed-profile spacing for paths planned here, m (the profile only colours the page).
_PAGE_PROFILE_M = 0.25
#: Routes kept per robot for undo: an operator drawing all day must not grow the server's memory.
UNDO_DEPTH = 20
#: Events the simulator keeps (the recorder listens to every one): likewise.
EVENT_HISTORY = 1_000


def _points(points: np.ndarray) -> list[list[float]]:
    """Points as the page gets them: to 0.1 mm."""
    out: list[list[float]] = np.round(points, 4).tolist()
    return out


def _polyline(segments: np.ndarray) -> list[list[float]]:
    return _points(sample(segments, _PATH_POINTS))


def _map_runs(grid: OccupancyGrid) -> dict[str, Any]:
    """The occupancy grid as runs of occupied cells, ``[row, first column, length]`` (row 0 at the top),
    which the page paints as the background: a few hundred runs instead of every cell."""
    occ = grid.occupied
    padded = np.pad(occ, ((0, 0), (1, 1)))
    edges = np.diff(padded.astype(np.int8), axis=1)
    starts = np.argwhere(edges == 1)
    ends = np.argwhere(edges == -1)
    runs = np.column_stack([starts[:, 0], starts[:, 1], ends[:, 1] - starts[:, 1]])
    return {
        "origin_m": list(grid.origin_m),
        "resolution_m": grid.resolution_m,
        "rows": int(occ.shape[0]),
        "cols": int(occ.shape[1]),
        "runs": runs.tolist(),
    }


def _path_fields(plan: Plan) -> dict[str, Any]:
    path = _polyline(plan.segments_m)
    prof = plan.profile
    # The planned speed at each drawn point, for colouring: nearest profile sample by segment and t.
    k, t = sample_parameters(plan.segments_m.shape[0], _PATH_POINTS)
    key = prof.segment + prof.t
    idx = np.clip(np.searchsorted(key, k + t), 0, len(key) - 1)
    return {
        "waypoints_m": _points(plan.waypoints_m),
        "path_m": path,
        "speed_m_s": np.round(prof.speed_m_s[idx], 3).tolist(),
        "crossings_m": [np.round(c[:: max(len(c) // 32, 1)], 3).tolist() for c in plan.crossings_m],
    }


def _page_planning(planning: PlanParams) -> PlanParams:
    """``planning`` for the routes planned here. The tracker needs only the path; the profile colours
    the page, which draws 16 points per segment: a coarser profile starts the robot sooner on long
    routes and makes a preview (10-20 a second while a finger draws) cheaper."""
    return dataclasses.replace(planning, profile_spacing_m=max(planning.profile_spacing_m, _PAGE_PROFILE_M))


def _left_normals(points: np.ndarray) -> np.ndarray:
    """The unit normal to the left of the direction of travel at each point, the direction taken
    across ``_DIRECTION_WINDOW_M`` of arc length either side, so that a finger's jitter between
    neighbouring samples does not turn it."""
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    if arc[-1] <= 1e-9:
        return np.tile([0.0, 1.0], (len(points), 1))
    ahead = np.clip(arc + _DIRECTION_WINDOW_M, 0.0, arc[-1])
    behind = np.clip(arc - _DIRECTION_WINDOW_M, 0.0, arc[-1])
    d = np.column_stack(
        [np.interp(ahead, arc, points[:, j]) - np.interp(behind, arc, points[:, j]) for j in range(2)]
    )
    norm = np.hypot(d[:, 0], d[:, 1])
    ok = norm > 1e-9
    d[ok] /= norm[ok, None]
    d[~ok] = d[ok][0] if ok.any() else (1.0, 0.0)
    return np.column_stack([-d[:, 1], d[:, 0]])


def _lateral_offset(points: np.ndarray, offset_m: float) -> np.ndarray:
    """``points`` shifted ``offset_m`` to the left of the direction of travel (right if negative)."""
    if offset_m == 0.0 or len(points) < 2:
        return points
    out: np.ndarray = points + offset_m * _left_normals(points)
    return out


def _robots_for(msg: StrokeMessage, view: Snapshot, points_m: np.ndarray) -> list[str]:
    """The robots a stroke is for: ``msg.robots``, or the robot it starts on.

    Raises:
        ProtocolError: no robot, or a robot that is not in the world.
    """
    robots = list(msg.robots) or [r for r in [view.robot_at(tuple(points_m[0]))] if r is not None]
    if not robots:
        raise ProtocolError("the stroke starts on no robot and no robot is selected: tap a robot first")
    unknown = [r for r in robots if r not in view.ids]
    if unknown:
        raise ProtocolError(f"unknown robot(s): {', '.join(unknown)}")
    return robots


def formation_offsets_m(n: int) -> np.ndarray:
    """The sideways offset of each of ``n`` places in a formation, right to left, m (left positive)."""
    return (np.arange(n) - (n - 1) / 2.0) * FORMATION_SPACING_M


def _crosses(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray) -> bool:
    """Whether the segments ``a0 a1`` and ``b0 b1`` cross (each one's ends strictly either side)."""

    def side(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> float:
        return float((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))

    return side(a0, a1, b0) * side(a0, a1, b1) < 0 and side(b0, b1, a0) * side(b0, b1, a1) < 0


def _formation_order(robots: list[str], view: Snapshot, points_m: np.ndarray) -> list[str]:
    """``robots`` in the order of their places (:func:`_lateral_offset`'s, right to left), chosen so
    that no two cross on the way to their places' starts: of the orders whose straight ways there do
    not cross, the one with the least sum of squared distances (robots standing in a line with the
    places keep their turn). Every order is tried for up to ``_FORMATION_SEARCH`` robots; beyond, the
    robots take places by the side of the route they stand on."""
    if len(robots) == 1:
        return robots
    n = len(robots)
    left = _left_normals(points_m)[0]
    slots = points_m[0] + np.outer(formation_offsets_m(n), left)
    at = np.array([view.poses[r][:2] for r in robots])
    if n > _FORMATION_SEARCH:
        side = (at - points_m[0]) @ left
        return [robots[i] for i in np.argsort(side, kind="stable")]
    orders = np.array(list(itertools.permutations(range(n))))
    squares = ((at[orders] - slots) ** 2).sum(axis=(1, 2))
    for order in orders[np.argsort(squares, kind="stable")]:
        starts = at[order]
        if not any(
            _crosses(starts[i], slots[i], starts[j], slots[j]) for i in range(n) for j in range(i + 1, n)
        ):
            return [robots[i] for i in order]
    # Not reached: the order with the least sum of distances never crosses (two ways that cross can
    # be swapped for two shorter ones); kept for rounding at the edge of a crossing.
    return [
        robots[i] for i in orders[np.argmin(np.hypot(*(at[orders] - slots).transpose(2, 0, 1)).sum(axis=1))]
    ]


@dataclass(frozen=True, eq=False)
class Snapshot:
    """The part of the world that planning a stroke reads (:meth:`Session.snapshot`)."""

    ids: tuple[str, ...]
    poses: dict[str, tuple[float, float, float]]
    params: dict[str, RobotParams]
    workspace: Workspace
    planning: PlanParams
    tolerance_m: float
    estopped: bool
    #: Which static obstacles there are: it changes whenever one is added or removed.
    statics_version: int = 0
    #: The static obstacles, for planning round them (``Session.static_world``); ``None``: only the
    #: workspace.
    world: World | None = None

    def robot_at(self, point_m: tuple[float, float], slack_m: float = 0.3) -> str | None:
        """The robot whose body (plus ``slack_m``) contains ``point_m``, the nearest if several."""
        best, best_d = None, math.inf
        for rid in self.ids:
            x, y, _ = self.poses[rid]
            d = math.hypot(x - point_m[0], y - point_m[1]) - self.params[rid].radius_m
            if d < best_d:
                best, best_d = rid, d
        return best if best_d <= slack_m else None


class FleetLink(Protocol):
    """Robots outside the simulator (``ros2.bridge.Ros2Fleet``): the session's simulator then runs in
    mode ``external`` and the link carries measurements in and commands out around each tick."""

    def build(self, scenario: Scenario) -> Simulator: ...
    def before_step(self, sim: Simulator) -> None: ...
    def after_step(self, sim: Simulator, result: StepResult) -> None: ...
    def hold(self, sim: Simulator) -> None: ...
    def routes_started(self, plans: list[tuple[str, Plan]]) -> None: ...
    def stopped(self, robot: str | None) -> None: ...
    def close(self, sim: Simulator) -> None: ...


@dataclass(eq=False)
class Session:
    """One supervised world: operators send strokes and controls, every client receives the state."""

    scenario: Scenario
    link: FleetLink | None = None
    recorder_factory: Callable[[Simulator], Recorder] | None = None
    sim: Simulator = field(init=False)
    paused: bool = False
    estopped: bool = False
    tolerance_m: float = 0.375
    plans: dict[str, list[Plan]] = field(default_factory=dict)
    events: list[Event] = field(default_factory=list)
    #: Connections watching, as the server last counted them (the page shows it).
    clients: int = 0
    #: Whether the scenario's scripted routes have started (they start with the first watcher).
    routes_started: bool = field(init=False, default=False)
    #: Counts the changes to the static obstacles (``Snapshot.statics_version``).
    statics_version: int = field(init=False, default=0)

    def __post_init__(self) -> None:
        self.sim = (
            self.scenario.build(start_routes=False) if self.link is None else self.link.build(self.scenario)
        )
        self.sim.keep_events(EVENT_HISTORY)
        self.recorder = None if self.recorder_factory is None else self.recorder_factory(self.sim)
        # A ROS 2 session drives no scripted routes; a simulated one starts them when watched.
        self.routes_started = self.link is not None

    @property
    def robot_ids(self) -> list[str]:
        return list(self.sim.ids)

    def snapshot(self) -> Snapshot:
        """What planning reads, copied, so that plans can be made while the world moves on (the static
        obstacles are fetched apart, once per ``statics_version``: :meth:`static_world`)."""
        sim = self.sim
        return Snapshot(
            ids=tuple(sim.ids),
            poses={rid: sim.pose(rid) for rid in sim.ids},
            params={rid: p for rid, p in zip(sim.ids, sim.robot_params, strict=True)},
            workspace=sim.world.workspace,
            planning=sim.planning,
            tolerance_m=self.tolerance_m,
            estopped=self.estopped,
            statics_version=self.statics_version,
        )

    def static_world(self) -> World:
        """The static obstacles and the workspace, for planning elsewhere (the server's planning thread
        keeps one copy per ``statics_version``)."""
        w = self.sim.world
        return World(w.workspace, circles=list(w.circles), polygons=list(w.polygons), grid=w.grid)

    @staticmethod
    def plan_stroke(msg: StrokeMessage, view: Snapshot) -> list[tuple[str, Plan]]:
        """The plans for a stroke: for ``msg.robots``, or for the robot it starts on; several robots
        as a formation. Reads only ``view``, so it may run outside the session lock, or outside the
        session's process.

        Raises:
            ProtocolError: no robot to drive, an unknown robot, or a route that cannot be planned.
        """
        pad = Pad(width=msg.width, height=msg.height, y_down=True)
        try:
            stroke = Stroke.from_samples(pad, np.array(msg.samples, dtype=np.float64))
        except FingerdriveError as exc:
            raise ProtocolError(f"stroke: {exc}") from None
        mapping = Mapping(workspace=view.workspace, pad_aspect=msg.width / msg.height, mode="uniform")
        points = mapping.to_workspace(stroke.pad_fractions(view.planning.touch_filter))
        robots = _robots_for(msg, view, points)
        if view.estopped:
            raise ProtocolError("emergency stop is on: release it before sending routes")
        robots = _formation_order(robots, view, points)
        plans = []
        planning = _page_planning(view.planning)
        for rid, offset in zip(robots, formation_offsets_m(len(robots)).tolist(), strict=True):
            route = view.workspace.clip(_lateral_offset(points, offset))
            try:
                plan = plan_route(
                    route,
                    view.params[rid],
                    planning,
                    tolerance_m=view.tolerance_m,
                    start_pose=view.poses[rid],
                    within=view.workspace,
                    world=view.world,
                )
            except FingerdriveError as exc:
                raise ProtocolError(f"route for {rid}: {exc}") from None
            plans.append((rid, plan))
        return plans

    def start(self, plans: list[tuple[str, Plan]], stroke: StrokeMessage | None = None) -> None:
        """Start planned routes (under the session lock). Their ``plan`` messages come from
        :meth:`plan_message`, which needs no lock: the robots start before their speed profiles (for the
        page's colours) are computed."""
        if self.estopped:
            raise ProtocolError("emergency stop is on: release it before sending routes")
        if self.recorder is not None and stroke is not None:
            self.recorder.stroke(
                [rid for rid, _ in plans], [list(s) for s in stroke.samples], stroke.width, stroke.height
            )
        for rid, plan in plans:
            self.sim.follow(rid, plan)
            history = self.plans.setdefault(rid, [])
            history.append(plan)
            del history[:-UNDO_DEPTH]
        if self.link is not None:
            self.link.routes_started(plans)

    @staticmethod
    def preview(msg: StrokeMessage, v: Snapshot) -> dict[str, Any]:
        """The significant points and the Bezier path of a stroke still being drawn, coloured by the
        planned speed, for the robot it is for, and in ``formation`` every robot's (nothing is
        started); or ``robot: null`` and a ``note`` saying why there is none. Reads only ``v``."""
        try:
            plans = Session.plan_stroke(msg, v)
        except FingerdriveError as exc:
            return {"robot": None, "waypoints_m": [], "path_m": [], "speed_m_s": [], "note": str(exc)}
        rid = msg.robots[0] if msg.robots else plans[0][0]
        main = next(plan for r, plan in plans if r == rid)
        formation = [Session.plan_message(r, plan) for r, plan in plans] if len(plans) > 1 else []
        return {"robot": rid, **_path_fields(main), "formation": formation}

    @staticmethod
    def plan_route(msg: RouteMessage, view: Snapshot) -> Plan:
        """The plan for an edited route: from the robot's pose through exactly ``msg.waypoints_m``.

        Raises:
            ProtocolError: an unknown robot, the emergency stop on, or a route that cannot be planned.
        """
        if msg.robot not in view.ids:
            raise ProtocolError(f"unknown robot(s): {msg.robot}")
        if view.estopped:
            raise ProtocolError("emergency stop is on: release it before sending routes")
        route = view.workspace.clip(np.array(msg.waypoints_m, dtype=np.float64))
        try:
            return plan_route(
                route,
                view.params[msg.robot],
                _page_planning(view.planning),
                tolerance_m=view.tolerance_m,
                start_pose=view.poses[msg.robot],
                extract=False,
                within=view.workspace,
                world=view.world,
            )
        except FingerdriveError as exc:
            raise ProtocolError(f"route for {msg.robot}: {exc}") from None

    @staticmethod
    def plan_message(rid: str, plan: Plan) -> dict[str, Any]:
        return {"robot": rid, **_path_fields(plan)}

    def control(self, msg: Control) -> None:
        if msg.action == "estop":
            self.sim.stop_all()
            self.estopped = True
            if self.link is not None:
                self.link.stopped(None)
        elif msg.action == "release":
            self.estopped = False
        elif msg.action == "pause":
            self.paused = True
        elif msg.action == "resume":
            self.paused = False
        elif msg.action == "undo":
            if msg.robot is None or msg.robot not in self.sim.ids:
                raise ProtocolError("undo needs the id of a robot")
            history = self.plans.get(msg.robot, [])
            if not history:
                raise ProtocolError(f"{msg.robot} has no route to undo")
            history.pop()
            self.sim.stop(msg.robot)
            if self.link is not None:
                self.link.stopped(msg.robot)

    def settings(self, msg: SetParams) -> float:
        """Apply ``msg``; returns the tolerance now in effect, m."""
        for rid, _ in msg.speed_limits_m_s:
            if rid not in self.sim.ids:
                raise ProtocolError(f"unknown robot {rid!r}")
        if msg.tolerance_m is not None:
            self.tolerance_m = msg.tolerance_m
        for rid, limit in msg.speed_limits_m_s:
            self.sim.set_speed_limit(rid, limit)
        return self.tolerance_m

    def add_obstacle(self, msg: AddObstacle) -> dict[str, Any]:
        """Add an obstacle; returns the new :meth:`world_message`."""
        if not self.sim.world.workspace.contains(np.array([msg.center_m]))[0]:
            raise ProtocolError(f"obstacle centre {list(msg.center_m)} is outside the workspace")
        if msg.velocity_m_s is None:
            self.sim.add_circle(Circle(msg.center_m, msg.radius_m))
            self.statics_version += 1
        else:
            # Walkers shuttle across the workspace rather than leave it.
            ws = self.sim.world.workspace
            v = np.array(msg.velocity_m_s)
            speed = float(np.hypot(*v))
            if speed <= 0:
                raise ProtocolError("a moving obstacle needs a non-zero velocity")
            end = ws.clip(np.array([msg.center_m]) + v / speed * 2.0 * max(ws.width_m, ws.height_m))[0]
            self.sim.add_moving(
                MovingObstacle(
                    msg.radius_m, waypoints_m=(msg.center_m, (float(end[0]), float(end[1]))), speed_m_s=speed
                )
            )
        return self.world_message()

    def remove_obstacle(self, msg: RemoveObstacle) -> dict[str, Any]:
        """Remove an obstacle; returns the new :meth:`world_message`."""
        w = self.sim.world
        items = w.circles if msg.kind == "static" else w.moving
        if msg.index >= len(items):
            raise ProtocolError(f"there is no {msg.kind} obstacle {msg.index}")
        (self.sim.remove_circle if msg.kind == "static" else self.sim.remove_moving)(msg.index)
        self.statics_version += msg.kind == "static"
        return self.world_message()

    def welcome(self) -> dict[str, Any]:
        """What a new connection is told first, besides its role: the world, the tolerance and the
        plans of the robots driving (as their ``plan`` messages were)."""
        driving = [
            self.plan_message(rid, self.sim.plans[rid])
            for i, rid in enumerate(self.sim.ids)
            if self.sim.tracker.status[i] in (1, 2) and rid in self.sim.plans
        ]
        return {"world": self.world_message(), "tolerance_m": self.tolerance_m, "plans": driving}

    def watched_by(self, clients: int) -> None:
        """The server counted ``clients`` connections; the scenario's scripted routes start when the
        first one comes, so that nobody misses them."""
        self.clients = clients
        if clients > 0 and not self.routes_started:
            self.routes_started = True
            self.scenario.start_initial_routes(self.sim)

    def step(self) -> None:
        """One tick, unless paused."""
        if self.paused:
            if self.link is not None:
                self.link.hold(self.sim)
            return
        if self.link is not None:
            self.link.before_step(self.sim)
        result = self.sim.step()
        self.events.extend(result.events)
        if self.link is not None:
            self.link.after_step(self.sim, result)
        if self.recorder is not None:
            self.recorder(self.sim, result)

    def close(self) -> None:
        """At shutdown: every robot is stopped, the recording closed."""
        self.sim.stop_all()
        if self.link is not None:
            self.link.close(self.sim)
        if self.recorder is not None:
            self.recorder.close()

    def world_message(self) -> dict[str, Any]:
        """What does not change every tick: the workspace, the static obstacles, the robots' sizes."""
        w = self.sim.world
        ws = w.workspace
        return {
            "workspace": {"x_m": ws.x_m, "y_m": ws.y_m, "width_m": ws.width_m, "height_m": ws.height_m},
            "circles": [{"center_m": list(c.center_m), "radius_m": c.radius_m} for c in w.circles],
            "polygons": [[list(v) for v in p.vertices_m] for p in w.polygons],
            "moving_radii_m": [m.radius_m for m in w.moving],
            "robots": [
                {"id": rid, "radius_m": p.radius_m, "max_wheel_speed_m_s": p.max_wheel_speed_m_s}
                for rid, p in zip(self.sim.ids, self.sim.robot_params, strict=True)
            ],
            "dt_s": self.sim.dt_s,
            "map": None if w.grid is None else _map_runs(w.grid),
        }

    def state_message(self, *, with_paths: bool) -> dict[str, Any]:
        """The live state; ``with_paths`` adds each robot's on-line modified path (sent less often)."""
        sim = self.sim
        p = sim.plant
        vr, vl = p.wheel_speeds_m_s(sim.robots)
        mo, _, _ = sim.world.moving_state(sim.time_s)
        robots = []
        for i, rid in enumerate(sim.ids):
            item: dict[str, Any] = {
                "id": rid,
                "pose": [
                    round(float(p.x_m[i]), 4),
                    round(float(p.y_m[i]), 4),
                    round(float(p.heading_rad[i]), 4),
                ],
                "wheels_m_s": [round(float(vr[i]), 3), round(float(vl[i]), 3)],
                "status": int(sim.tracker.status[i]),
            }
            if sim.tracker.status[i] in (1, 2):
                item["segment"] = int(sim.tracker.k[i])
            if with_paths and sim.tracker.status[i] in (1, 2):
                item["path_m"] = _points(sim.tracker.path_ahead(i, _PATH_POINTS))
            robots.append(item)
        return {
            "tick": sim.tick_count,
            "time_s": round(sim.time_s, 3),
            "paused": self.paused,
            "estop": self.estopped,
            "robots": robots,
            "moving_m": np.round(mo, 3).tolist(),
            "clients": self.clients,
        }

    def drain_events(self) -> list[dict[str, object]]:
        out = [e.to_json() for e in self.events]
        self.events.clear()
        return out


def headline(session: Session) -> str:
    """One line for logs: robots and obstacles."""
    w = session.sim.world
    ws = w.workspace
    n_static = len(w.circles) + len(w.polygons)
    return (
        f"{len(session.robot_ids)} robots ({', '.join(session.robot_ids)}), {n_static} static and "
        f"{len(w.moving)} moving obstacles, workspace {ws.width_m:g} x {ws.height_m:g} m"
    )
