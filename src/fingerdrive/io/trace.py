"""What a simulation did, tick by tick, and the checks of spec §10 computed from it.

:class:`Trace` is an ``on_step`` callback for :meth:`Simulator.run` or :meth:`Scenario.run`. It keeps
every ``every``-th tick (all by default) of each robot's pose, wheel speeds, reference speeds, torques,
status, position on the path and the current segment's control points (rewritten by eq. 7 every tick),
and all events. :meth:`Trace.summary` gives the acceptance figures; :meth:`Trace.to_json` the run file
(``docs/formats.md`` § Run).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fingerdrive._check import FloatArray
from fingerdrive.online.tracker import Status
from fingerdrive.sim.fleet import Simulator, StepResult

__all__ = ["Trace"]

RUN_VERSION = 1


class Trace:
    """Recorder of one run with a fixed set of robots."""

    def __init__(self, sim: Simulator, *, every: int = 1) -> None:
        if every < 1:
            raise ValueError("every must be >= 1")
        self.every = every
        self.ids = list(sim.ids)
        self.tick: list[int] = []
        self.pose: list[FloatArray] = []
        self.wheel: list[FloatArray] = []
        self.ref: list[FloatArray] = []
        self.torque: list[FloatArray] = []
        self.status: list[np.ndarray] = []
        self.segment: list[np.ndarray] = []
        self.t: list[FloatArray] = []
        self.control_points: list[FloatArray] = []
        self.residual: list[FloatArray] = []
        self.moving: list[FloatArray] = []
        # Every tick, not only recorded ones: the checks must not miss a peak between rows.
        self.max_wheel_ref_m_s = np.zeros(sim.n)
        self.max_wheel_m_s = np.zeros(sim.n)
        self.max_torque_n_m = np.zeros(sim.n)
        self.max_residual_m = np.zeros(sim.n)
        self.max_lateral_accel_m_s2 = np.zeros(sim.n)
        self.min_static_clearance_m = np.full(sim.n, np.inf)
        self.min_moving_clearance_m = np.full(sim.n, np.inf)
        self.min_robot_clearance_m = np.full(sim.n, np.inf)
        self.waypoint_miss_m: dict[str, FloatArray] = {}
        self._record(sim, None)

    def __call__(self, sim: Simulator, result: StepResult) -> None:
        if sim.ids != self.ids:
            raise ValueError("the robots changed during the run; start a new Trace")
        self._checks(sim, result)
        if result.tick % self.every == 0:
            self._record(sim, result)

    def _record(self, sim: Simulator, result: StepResult | None) -> None:
        p = sim.plant
        n = sim.n
        self.tick.append(sim.tick_count)
        self.pose.append(np.column_stack([p.x_m, p.y_m, p.heading_rad]))
        vr, vl = p.wheel_speeds_m_s(sim.robots)
        self.wheel.append(np.column_stack([vr, vl]))
        if result is None:
            self.ref.append(np.zeros((n, 2)))
            self.torque.append(np.zeros((n, 2)))
            self.residual.append(np.zeros(n))
        else:
            self.ref.append(np.column_stack([result.v_right_ref_m_s, result.v_left_ref_m_s]))
            self.torque.append(np.column_stack([result.torque_right_n_m, result.torque_left_n_m]))
            self.residual.append(result.residual_m.copy())
        tr = sim.tracker
        self.status.append(tr.status.copy())
        self.segment.append(tr.k.copy())
        self.t.append(tr.t.copy())
        self.control_points.append(tr.segments[np.arange(n), tr.k].copy())
        mo_p, _, _ = sim.world.moving_state(sim.time_s)
        self.moving.append(mo_p)

    def _checks(self, sim: Simulator, result: StepResult) -> None:
        p = sim.plant
        vr, vl = p.wheel_speeds_m_s(sim.robots)
        self.max_wheel_m_s = np.maximum(self.max_wheel_m_s, np.maximum(np.abs(vr), np.abs(vl)))
        self.max_wheel_ref_m_s = np.maximum(
            self.max_wheel_ref_m_s, np.maximum(np.abs(result.v_right_ref_m_s), np.abs(result.v_left_ref_m_s))
        )
        self.max_torque_n_m = np.maximum(
            self.max_torque_n_m, np.maximum(np.abs(result.torque_right_n_m), np.abs(result.torque_left_n_m))
        )
        self.max_residual_m = np.maximum(self.max_residual_m, result.residual_m)
        self.max_lateral_accel_m_s2 = np.maximum(
            self.max_lateral_accel_m_s2, np.abs(p.speed_m_s * p.yaw_rate_rad_s)
        )
        c = result.contacts
        self.min_static_clearance_m = np.minimum(self.min_static_clearance_m, c[:, 0])
        self.min_moving_clearance_m = np.minimum(self.min_moving_clearance_m, c[:, 3])
        self.min_robot_clearance_m = np.minimum(self.min_robot_clearance_m, c[:, 5])
        pos = p.positions_m()
        for i, rid in enumerate(self.ids):
            plan = sim.plans.get(rid)
            if plan is None:
                continue
            miss = self.waypoint_miss_m.get(rid)
            d = np.hypot(*(plan.waypoints_m - pos[i]).T)
            self.waypoint_miss_m[rid] = d if miss is None or miss.shape != d.shape else np.minimum(miss, d)

    def summary(self, sim: Simulator) -> dict[str, Any]:
        """The acceptance figures of the run so far (spec §10), per robot and overall."""
        robots = {}
        for i, rid in enumerate(self.ids):
            goal = [e.time_s for e in sim.events if e.robot == rid and e.kind == "goal_reached"]
            miss = self.waypoint_miss_m.get(rid)
            robots[rid] = {
                "status": Status(int(sim.tracker.status[i])).name.lower(),
                "goal_reached_s": goal[0] if goal else None,
                "waypoint_miss_m": [] if miss is None else miss.tolist(),
                "max_wheel_speed_m_s": float(self.max_wheel_m_s[i]),
                "max_wheel_reference_m_s": float(self.max_wheel_ref_m_s[i]),
                "max_wheel_speed_limit_m_s": float(sim.robots.max_wheel_speed_m_s[i]),
                "max_torque_n_m": float(self.max_torque_n_m[i]),
                "max_lateral_accel_m_s2": float(self.max_lateral_accel_m_s2[i]),
                "max_residual_m": float(self.max_residual_m[i]),
                "min_static_clearance_m": float(self.min_static_clearance_m[i]),
                "min_moving_clearance_m": float(self.min_moving_clearance_m[i]),
                "min_robot_clearance_m": float(self.min_robot_clearance_m[i]),
            }
        kinds = [e.kind for e in sim.events]
        return {
            "collisions": kinds.count("collision"),
            "left_workspace": kinds.count("left_workspace"),
            "goals_reached": kinds.count("goal_reached"),
            "blocked": kinds.count("blocked"),
            "robots": robots,
        }

    def to_json(self, sim: Simulator, *, scenario: str = "") -> dict[str, Any]:
        """The run document (``docs/formats.md`` § Run)."""
        from fingerdrive import __version__

        def rows(values: list[np.ndarray]) -> list[Any]:
            out: list[Any] = np.array(values).tolist()
            return out

        w = sim.world
        return {
            "format_version": RUN_VERSION,
            "fingerdrive_version": __version__,
            "scenario": scenario,
            "mode": sim.mode,
            "seed": sim.seed,
            "dt_s": sim.dt_s,
            "every_ticks": self.every,
            "robots": [
                {
                    "id": rid,
                    "preset": sim.robot_params[i].name,
                    "radius_m": sim.robot_params[i].radius_m,
                    "track_m": sim.robot_params[i].track_m,
                    "max_wheel_speed_m_s": sim.robot_params[i].max_wheel_speed_m_s,
                }
                for i, rid in enumerate(self.ids)
            ],
            "workspace": {
                "x_m": w.workspace.x_m,
                "y_m": w.workspace.y_m,
                "width_m": w.workspace.width_m,
                "height_m": w.workspace.height_m,
            },
            "obstacles": {
                "circles": [{"center_m": list(c.center_m), "radius_m": c.radius_m} for c in w.circles],
                "polygons": [{"vertices_m": [list(v) for v in p.vertices_m]} for p in w.polygons],
                "moving": [{"radius_m": m.radius_m} for m in w.moving],
                "moving_positions_m": rows(self.moving),
            },
            "plans": {
                rid: {
                    "waypoints_m": plan.waypoints_m.tolist(),
                    "segments_m": plan.segments_m.tolist(),
                    "mapped_stroke_m": plan.mapped_stroke_m.tolist(),
                }
                for rid, plan in sim.plans.items()
            },
            "final_segments_m": {
                rid: sim.tracker.segments[i, : sim.tracker.n_segments[i]].tolist()
                for i, rid in enumerate(self.ids)
            },
            "rows": {
                "tick": self.tick,
                "time_s": [t * sim.dt_s for t in self.tick],
                "pose": rows(self.pose),
                "wheel_speed_m_s": rows(self.wheel),
                "wheel_reference_m_s": rows(self.ref),
                "torque_n_m": rows(self.torque),
                "status": rows(self.status),
                "segment": rows(self.segment),
                "t": rows(self.t),
                "control_points_m": rows(self.control_points),
                "residual_m": rows(self.residual),
            },
            "events": [e.to_json() for e in sim.events],
            "summary": self.summary(sim),
        }
