"""The simulator: a fleet of robots in a world, stepped in integer ticks of 5 ms (200 Hz).

Each tick the tracker turns every robot's route and surroundings into reference wheel speeds; then
either the wheel PD drives the Table I dynamics (``dynamic``, the paper's Figure 10) or the speeds are
applied directly (``kinematic``, Figure 9). Robots, obstacles and the tracker all live in arrays; the
tick itself is one call of the on-line engine (:mod:`fingerdrive.online`). Time is ``tick * dt_s``; the only
randomness (optional position noise) comes from the seeded generator, so a seed gives a bit-identical run.

:class:`Simulator` runs as fast as it can (tests, batch work); :mod:`fingerdrive.sim.realtime` paces it
against the wall clock.
"""

from __future__ import annotations

import collections
import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from fingerdrive import _check
from fingerdrive._check import FloatArray
from fingerdrive.errors import ParameterError, PathError
from fingerdrive.online.layout import param_vector
from fingerdrive.online.schema_params import SchemaParams
from fingerdrive.online.tracker import Status, Tracker, TrackerParams
from fingerdrive.planning.plan import Plan, PlanParams, plan_route
from fingerdrive.world.dynamics import ControllerParams, PlantState
from fingerdrive.world.obstacles import Circle, MovingObstacle, World
from fingerdrive.world.robot import RobotArrays, RobotParams

__all__ = ["Event", "Input", "Mode", "Simulator", "StepResult"]

#: The contact columns that are gaps (static, edge, disc, robot; the others are indices).
_CONTACT_GAPS = np.array([0, 2, 3, 5])
#: The moving discs of a world without any, as the engine reads them (empty: nothing to write).
_NO_DISCS = np.zeros((0, 5))

Mode = Literal["dynamic", "kinematic", "external"]
Engine = Literal["online"]


@dataclass(frozen=True)
class Event:
    """Something that happened: ``kind`` is one of ``route``, ``goal_reached``, ``blocked``,
    ``goal_in_obstacle``, ``collision``, ``left_workspace``, ``stop``."""

    tick: int
    time_s: float
    robot: str | None
    kind: str
    detail: str = ""

    def to_json(self) -> dict[str, object]:
        return {
            "tick": self.tick,
            "time_s": self.time_s,
            "robot": self.robot,
            "kind": self.kind,
            "detail": self.detail,
        }


@dataclass(frozen=True, eq=False)
class Input:
    """Something done to the simulation from outside, applied before tick ``tick + 1``: a recording
    that keeps these can run the simulation again (``record.replay``). ``kind`` is one of
    ``follow`` (``data``: the path), ``stop``, ``stop_all``, ``speed_limit``, ``add_circle``,
    ``add_moving``, ``remove_circle``, ``remove_moving``."""

    tick: int
    kind: str
    robot: str | None
    data: dict[str, Any]


@dataclass(frozen=True, eq=False)
class StepResult:
    """The commands and measurements of one tick, one entry per robot.

    ``contacts`` ``(n, 7)``, at the robots' new positions (the engine's ``contacts_at``): the gap to the
    nearest static obstacle and its index, the gap to the workspace edge, to the nearest moving obstacle
    and its index, to the nearest robot and its index (gaps between surfaces, m; < 0 is a contact;
    index -1 when there is none). Other robots count within :meth:`Simulator.neighbour_range_m` of the
    centre."""

    tick: int
    v_right_ref_m_s: FloatArray
    v_left_ref_m_s: FloatArray
    torque_right_n_m: FloatArray
    torque_left_n_m: FloatArray
    status: NDArray[np.int64]
    residual_m: FloatArray
    contacts: FloatArray
    events: list[Event]


@dataclass(eq=False)
class Simulator:
    """A world, its robots and their controllers.

    Args:
        world: Workspace and obstacles.
        mode: ``dynamic`` (PD and Table I dynamics), ``kinematic`` (wheel speeds applied directly) or
            ``external``: the robots are real (or simulated elsewhere); the caller sets their measured
            state with :meth:`measured` before each tick and sends the tick's reference wheel speeds.
        tracker, schemas, controller, planning: Parameters of each stage.
        seed: Seed of the generator behind ``position_noise_m``.
        position_noise_m: Standard deviation of Gaussian noise on the positions the tracker sees, m.
        engine: ``online``, the only one: :mod:`fingerdrive.online`, the tick written once in
            Cython's pure-Python mode (kept so recordings name it).
    """

    world: World
    mode: Mode = "dynamic"
    tracker_params: TrackerParams = field(default_factory=TrackerParams)
    schemas: SchemaParams = field(default_factory=SchemaParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    planning: PlanParams = field(default_factory=PlanParams)
    seed: int = 0
    position_noise_m: float = 0.0
    engine: Engine = "online"

    def __post_init__(self) -> None:
        _check.one_of("mode", self.mode, ("dynamic", "kinematic", "external"))
        _check.one_of("engine", self.engine, ("online",))
        _check.non_negative("position_noise_m", self.position_noise_m, "m")
        self.rng = np.random.default_rng(self.seed)
        self.tick_count = 0
        self._engine: Any = None  # the online engine's state between ticks
        # The engine's output, contact and seen-position buffers, kept while the fleet's size is.
        self._buffers: tuple[FloatArray, FloatArray, FloatArray] | None = None
        self.ids: list[str] = []
        self.robot_params: list[RobotParams] = []
        self._base_params: list[RobotParams] = []
        self.robots = RobotArrays.stack([])
        self.plant = PlantState.at_rest(np.zeros((0, 3)))
        self.tracker = Tracker(0, self.tracker_params, self.schemas)
        self.ref_angle_rad = np.zeros((0, 2))
        self.prev_rate_error = np.zeros((0, 2))
        self.plans: dict[str, Plan] = {}
        self.events: collections.deque[Event] = collections.deque()
        self.event_listeners: list[Callable[[Event], None]] = []
        self._touching = np.zeros((0, 4), dtype=bool)
        self._robot_matrix = self.robots.matrix()
        self._params: FloatArray | None = None
        self._sensed: dict[str, tuple[FloatArray, FloatArray]] = {}
        # Built once per change of the sensed discs or of the robots, not every tick.
        self._sensed_rows: tuple[FloatArray, NDArray[np.int64]] | None = None
        self.input_listeners: list[Callable[[Input], None]] = []

    @property
    def dt_s(self) -> float:
        return self.tracker_params.dt_s

    @property
    def time_s(self) -> float:
        return self.tick_count * self.dt_s

    @property
    def n(self) -> int:
        return len(self.ids)

    def index(self, robot_id: str) -> int:
        try:
            return self.ids.index(robot_id)
        except ValueError:
            raise PathError(f"no robot {robot_id!r}; robots: {', '.join(self.ids) or 'none'}") from None

    def _input(self, kind: str, robot: str | None, **data: Any) -> None:
        if self.input_listeners:
            note = Input(self.tick_count, kind, robot, data)
            for listener in self.input_listeners:
                listener(note)

    def keep_events(self, count: int) -> None:
        """From now on keep only the latest ``count`` events in :attr:`events` (a server that runs for
        days); :attr:`event_listeners` still get every one."""
        self.events = collections.deque(self.events, maxlen=_check.positive_int("count", count))

    def _event(self, robot: int | None, kind: str, detail: str = "") -> Event:
        e = Event(self.tick_count, self.time_s, None if robot is None else self.ids[robot], kind, detail)
        self.events.append(e)
        for listener in self.event_listeners:
            listener(e)
        return e

    def add_robot(self, robot_id: str, params: RobotParams, pose: tuple[float, float, float]) -> int:
        """Place a robot at rest at ``pose`` (``x_m, y_m, heading_rad``); returns its index.

        Raises:
            ParameterError: a duplicate id, a pose outside the workspace or overlapping a static
                obstacle or another robot.
        """
        if robot_id in self.ids:
            raise ParameterError(f"robot id {robot_id!r} is already in use")
        x, y, psi = (_check.finite(n, v) for n, v in zip(("x_m", "y_m", "heading_rad"), pose, strict=True))
        xy = np.array([[x, y]])
        from fingerdrive.online.schemas import clearance_at

        clearance = float(clearance_at(self.world, xy)[0])
        if clearance < params.radius_m:
            raise ParameterError(
                f"robot {robot_id!r} at ({x:.3f}, {y:.3f}) m overlaps an obstacle or the workspace edge "
                f"(clearance {clearance:.3f} m < radius {params.radius_m} m)"
            )
        if self.n:
            gaps = np.hypot(self.plant.x_m - x, self.plant.y_m - y) - self.robots.radius_m - params.radius_m
            if (gaps < 0).any():
                other = self.ids[int(np.argmin(gaps))]
                raise ParameterError(f"robot {robot_id!r} at ({x:.3f}, {y:.3f}) m overlaps robot {other!r}")
        self.ids.append(robot_id)
        self.robot_params.append(params)
        self._base_params.append(params)
        self.robots = RobotArrays.stack(self.robot_params)
        self.plant.append(PlantState.at_rest([[x, y, psi]]))
        self.tracker.grow(1)
        self.ref_angle_rad = np.vstack([self.ref_angle_rad, np.zeros((1, 2))])
        self.prev_rate_error = np.vstack([self.prev_rate_error, np.zeros((1, 2))])
        self._touching = np.vstack([self._touching, np.zeros((1, 4), dtype=bool)])
        self._robot_matrix = self.robots.matrix()
        self._sensed_rows = None
        return self.n - 1

    def remove_robot(self, robot_id: str) -> None:
        i = self.index(robot_id)
        keep = np.ones(self.n, dtype=bool)
        keep[i] = False
        del self.ids[i]
        del self.robot_params[i]
        del self._base_params[i]
        self.plans.pop(robot_id, None)
        self._sensed.pop(robot_id, None)
        self._sensed_rows = None
        self.robots = RobotArrays.stack(self.robot_params)
        self.plant.select(keep)
        self.tracker.remove(keep)
        self.ref_angle_rad = self.ref_angle_rad[keep]
        self.prev_rate_error = self.prev_rate_error[keep]
        self._touching = self._touching[keep]
        self._robot_matrix = self.robots.matrix()

    def set_speed_limit(self, robot_id: str, limit_m_s: float) -> None:
        """Lower (or restore, up to its preset's) the wheel-speed limit of one robot, m/s."""
        i = self.index(robot_id)
        base = self._base_params[i]
        limit = min(_check.positive("limit_m_s", limit_m_s, "m/s"), base.max_wheel_speed_m_s)
        self.robot_params[i] = base.replace(max_wheel_speed_m_s=limit)
        self.robots = RobotArrays.stack(self.robot_params)
        self._robot_matrix = self.robots.matrix()
        self._input("speed_limit", robot_id, limit_m_s=limit)

    def add_circle(self, circle: Circle) -> None:
        self.world.add_circle(circle)
        self._input("add_circle", None, center_m=list(circle.center_m), radius_m=circle.radius_m)

    def add_moving(self, obstacle: MovingObstacle) -> None:
        self.world.add_moving(obstacle)
        self._input("add_moving", None, **dataclasses.asdict(obstacle))

    def remove_circle(self, index: int) -> None:
        self.world.remove_circle(index)
        self._input("remove_circle", None, index=index)

    def remove_moving(self, index: int) -> None:
        self.world.remove_moving(index)
        self._input("remove_moving", None, index=index)

    def pose(self, robot_id: str) -> tuple[float, float, float]:
        i = self.index(robot_id)
        return float(self.plant.x_m[i]), float(self.plant.y_m[i]), float(self.plant.heading_rad[i])

    def measured(
        self, robot_id: str, pose: tuple[float, float, float], speed_m_s: float, yaw_rate_rad_s: float
    ) -> None:
        """The state of an ``external`` robot as last measured (e.g. its odometry)."""
        if self.mode != "external":
            raise ParameterError("measured states are for mode 'external'; this simulator integrates its own")
        i = self.index(robot_id)
        p = self.plant
        p.x_m[i], p.y_m[i], p.heading_rad[i] = pose
        p.speed_m_s[i], p.yaw_rate_rad_s[i] = speed_m_s, yaw_rate_rad_s

    def sensed(self, robot_id: str, centres_m: FloatArray, radii_m: FloatArray) -> None:
        """Obstacles only this robot sees (its laser scan, as discs: ``(M, 2)`` centres and ``(M,)``
        radii, m), replacing the previous ones; still discs for the schemas until the next call."""
        self.index(robot_id)
        c = _check.points("centres_m", centres_m, min_rows=0)
        r = np.asarray(radii_m, dtype=np.float64).reshape(-1)
        if r.shape[0] != c.shape[0] or not (np.isfinite(r).all() and (r > 0).all()):
            raise ParameterError(f"radii_m must be {c.shape[0]} positive numbers, one per centre")
        self._sensed[robot_id] = (c, r)
        self._sensed_rows = None

    def drive(self, robot_id: str, route_m: object, *, tolerance_m: float | None = None) -> Plan:
        """Plan ``route_m`` (``(N, 2)`` workspace points as drawn) from the robot's pose and start it.

        Raises:
            StrokeError, ParameterError: as :func:`plan.plan_route`.
        """
        i = self.index(robot_id)
        plan = plan_route(
            route_m,
            self.robot_params[i],
            self.planning,
            tolerance_m=tolerance_m if tolerance_m is not None else self.planning.tolerance_m or 0.375,
            start_pose=self.pose(robot_id),
            world=self.world,
        )
        self.follow(robot_id, plan)
        return plan

    def follow(self, robot_id: str, plan: Plan) -> None:
        """Start the robot on an already planned path."""
        i = self.index(robot_id)
        self._input("follow", robot_id, plan=plan)
        self.plans[robot_id] = plan
        self.tracker.assign(
            i,
            plan.segments_m,
            np.array([self.plant.x_m[i], self.plant.y_m[i]]),
            self.plant.heading_rad[i],
            plan.segment_lengths_m,
            float(self.plant.speed_m_s[i]),
        )
        goal = plan.waypoints_m[-1:]
        from fingerdrive.online.schemas import clearance_at

        clearance = float(clearance_at(self.world, goal)[0])
        self._event(i, "route", f"{plan.segments_m.shape[0]} segments, {plan.length_m:.2f} m")
        if clearance < self.robot_params[i].radius_m:
            self._event(
                i,
                "goal_in_obstacle",
                f"goal ({goal[0, 0]:.2f}, {goal[0, 1]:.2f}) m has clearance {clearance:.2f} m, less than the "
                "robot's radius; the robot will stop when blocked",
            )

    def stop(self, robot_id: str, reason: str = "") -> None:
        """One robot drops its route and is commanded to rest; ``reason`` is the ``stop`` event's
        detail (why it was stopped)."""
        self._input("stop", robot_id)
        self.tracker.stop(np.array([self.index(robot_id)]))
        self._event(self.index(robot_id), "stop", reason)

    def stop_all(self) -> None:
        """Emergency stop: every robot drops its route and is commanded to rest."""
        self._input("stop_all", None)
        self.tracker.stop()
        self._event(None, "stop", "all robots")

    def step(self) -> StepResult:
        """Advance one tick."""
        before = self.tracker.status.copy()
        vr, vl, tau_r, tau_l, residual, contacts = self._step_online()
        self.tick_count += 1
        status = self.tracker.status.copy()
        events: list[Event] = []
        changed = status != before
        if changed.any():
            for i in np.flatnonzero(changed):
                s = Status(int(status[i]))
                if s in (Status.GOAL_REACHED, Status.BLOCKED):
                    events.append(self._event(int(i), s.name.lower()))
        events += self._contact_events(contacts)
        return StepResult(self.tick_count, vr, vl, tau_r, tau_l, status, residual, contacts, events)

    def _step_online(self) -> tuple[FloatArray, ...]:
        """The tick in one call of the on-line engine (:mod:`fingerdrive.online`). The engine reads and
        writes buffers kept from tick to tick (it checks an array again only when it is a new one);
        what is returned is copied out of them."""
        n = self.n
        tr = self.tracker
        p = self.plant
        w = self.world.kernel_arrays()
        mo_p, mo_v, mo_r = self.world.moving_state(self.time_s)
        moving = np.column_stack([mo_p, mo_v, mo_r]) if mo_r.size else _NO_DISCS
        if self._buffers is None or self._buffers[0].shape[0] != n:
            self._buffers = (np.empty((n, 5)), np.empty((n, 7)), np.empty((n, 2)))
        out, contacts, seen = self._buffers
        # The positions the tracker is given (with any noise).
        seen[:, 0] = p.x_m
        seen[:, 1] = p.y_m
        if self.position_noise_m > 0:
            seen += self.rng.normal(0.0, self.position_noise_m, seen.shape)
        if self._engine is None:
            from fingerdrive.online.tick import Engine

            self._engine = Engine()  # type: ignore[no-untyped-call]
        self._engine.step(
            p.x_m,
            p.y_m,
            p.heading_rad,
            p.speed_m_s,
            p.yaw_rate_rad_s,
            p.wheel_right_rad,
            p.wheel_left_rad,
            self._robot_matrix,
            tr.state_f,
            tr.state_i,
            tr.shield_state,
            tr.segments,
            tr.original,
            tr.suffix_m,
            self.ref_angle_rad,
            self.prev_rate_error,
            w.circles,
            w.edges,
            w.grid_nearest,
            w.grid_distance,
            w.grid_meta,
            moving,
            self._params_vector(),
            out,
            contacts,
            seen,
            *self._sensed_table(),
            tr.capacity_segments,
            w.n_polygons,
        )
        o = out.T.copy()
        return o[0], o[1], o[2], o[3], o[4], contacts.copy()

    def _sensed_table(self) -> tuple[FloatArray, NDArray[np.int64]]:
        """The sensed discs of all robots as one ``(S, 3)`` table, robot ``i``'s at rows
        ``start[i]:start[i + 1]``."""
        if self._sensed_rows is not None:
            return self._sensed_rows
        parts = [self._sensed.get(rid) for rid in self.ids]
        counts = np.array([0 if p is None else len(p[1]) for p in parts], dtype=np.int64)
        start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        rows = [np.column_stack([c, r]) for c, r in (p for p in parts if p is not None)]
        table = np.ascontiguousarray(np.vstack(rows)) if rows else np.zeros((0, 3))
        self._sensed_rows = (table, start)
        return self._sensed_rows

    def _params_vector(self) -> FloatArray:
        if self._params is None:
            t, sc, c = self.tracker_params, self.schemas, self.controller
            ws = self.world.workspace
            values = {
                "dt_s": t.dt_s,
                "heading_time_s": t.heading_time_s or 0.0,
                "closed_form": t.centrifugal == "closed_form",
                "propagate_joints": t.propagate_joints,
                "ds_commanded": t.ds_source == "commanded",
                "goal_radius_m": t.goal_radius_m,
                "goal_decel_m_s2": t.goal_decel_m_s2 or 0.0,
                "goal_tolerance_m": t.goal_tolerance_m,
                "obstacle_brake_m_s2": t.obstacle_brake_m_s2 or 0.0,
                "creep_speed_m_s": t.creep_speed_m_s,
                "blocked_after_s": t.blocked_after_s,
                "blocked_progress_m": t.blocked_progress_m,
                "path_gain": sc.path_gain,
                "obstacle_gain": sc.obstacle_gain,
                "influence_m": sc.influence_m,
                "safety_margin_m": -1.0 if sc.safety_margin_m is None else sc.safety_margin_m,
                "swirl": sc.swirl,
                "wall_influence_m": sc.wall_influence_m,
                "map_influence_m": sc.map_influence_m,
                "dodge_gain": sc.dodge_gain,
                "dodge_range_m": sc.dodge_range_m,
                "horizon_s": sc.horizon_s,
                "min_time_s": sc.min_time_s,
                "dodge_margin_m": sc.dodge_margin_m,
                "repel_zone": sc.dodge_mode == "repel_zone",
                **c.engine_values(),
                "kinematic": self.mode == "kinematic",
                "external": self.mode == "external",
                "pin_goal": t.pin_goal,
                "catch_up": t.catch_up,
                "blocked_standoff_m": t.blocked_standoff_m,
                "yield_to_crossing": sc.yield_to_crossing,
                "dodge_taper_m": sc.dodge_taper_m,
                "dodge_at_rest": sc.dodge_at_rest,
                "orca": sc.robot_avoidance == "orca",
                "orca_discs": sc.disc_avoidance == "orca",
                "planned_clearance": sc.planned_clearance,
                **t.shield.engine_values(),
                "wall_x0_m": ws.x_m,
                "wall_y0_m": ws.y_m,
                "wall_x1_m": ws.x_m + ws.width_m,
                "wall_y1_m": ws.y_m + ws.height_m,
            }
            self._params = param_vector(values, complete=True)
        return self._params

    def neighbour_range_m(self) -> float:
        """How far, centre to centre, a robot looks for other robots: beyond it neither avoid nor dodge
        can act (the compiled tick's neighbour grid uses it as its cell size), m."""
        rmax = float(self.robots.radius_m.max(initial=0.0))
        return max(self.schemas.dodge_range_m, self.schemas.influence_m + 2.0 * rmax, 1e-3)

    def _contact_events(self, contacts: FloatArray) -> list[Event]:
        """Collision and workspace events, reported when a robot's contact of that kind begins."""
        touching = contacts[:, _CONTACT_GAPS] < 0
        if self._touching.shape != touching.shape:
            self._touching = np.zeros_like(touching)
        new = touching & ~self._touching
        self._touching = touching
        events: list[Event] = []
        if not new.any():
            return events
        for i, kind in zip(*np.nonzero(new), strict=True):
            c = contacts[i]
            if kind == 0:
                events.append(self._event(int(i), "collision", f"static obstacle {int(c[1])}"))
            elif kind == 1:
                events.append(self._event(int(i), "left_workspace", f"clearance to the edge {c[2]:.3f} m"))
            elif kind == 2:
                events.append(self._event(int(i), "collision", f"moving obstacle {int(c[4])}"))
            else:
                other = int(c[6])
                if not (new[other, 3] and int(contacts[other, 6]) == i and other < i):  # once per pair
                    events.append(self._event(int(i), "collision", f"robot {self.ids[other]}"))
        return events

    def run(self, duration_s: float, on_step: Callable[[Simulator, StepResult], None] | None = None) -> None:
        """Step for ``duration_s`` of simulated time, as fast as possible."""
        _check.non_negative("duration_s", duration_s, "s")
        for _ in range(round(duration_s / self.dt_s)):
            result = self.step()
            if on_step is not None:
                on_step(self, result)
