"""Closed-loop tracking in the 200 Hz dynamic simulation: the paper's follower against pure pursuit and
regulated pure pursuit on the same routes, the same Pioneer 2-DXE dynamics and torque-bounded PD."""

from __future__ import annotations

import math
import time

import numpy as np

from baselines import PurePursuit, RegulatedPurePursuit
from common import table
from fingerdrive.online.tracker import DYNAMIC_TRACKING, Status
from fingerdrive.planning.bezier import sample
from fingerdrive.planning.mapping import Workspace
from fingerdrive.sim.fleet import Simulator
from fingerdrive.synthetic import route_suite
from fingerdrive.world.dynamics import ControllerParams, PlantState, drive_wheels
from fingerdrive.world.obstacles import World
from fingerdrive.world.robot import RobotArrays, preset

ROBOT = preset("pioneer-2dxe")
DT = 0.005
DONE_RADIUS_M = 0.1
DONE_SPEED_M_S = 0.05


def dense_path(segments: np.ndarray) -> np.ndarray:
    return sample(segments, 400)


def cross_track(xy: np.ndarray, path: np.ndarray) -> np.ndarray:
    """Distance of each position to the polyline (to its vertices, 1-2 cm apart: the error of that is
    below 1 mm)."""
    out = np.empty(len(xy))
    for a in range(0, len(xy), 512):
        chunk = xy[a : a + 512]
        d = np.hypot(chunk[:, None, 0] - path[None, :, 0], chunk[:, None, 1] - path[None, :, 1])
        out[a : a + 512] = d.min(axis=1)
    return out


def done_tick(xy: np.ndarray, speed: np.ndarray, goal: np.ndarray) -> int | None:
    ok = np.flatnonzero((np.hypot(*(xy - goal).T) < DONE_RADIUS_M) & (np.abs(speed) < DONE_SPEED_M_S))
    return int(ok[0]) if ok.size else None


def run_ours(plan, pose, ticks: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    sim = Simulator(World(Workspace()), tracker_params=DYNAMIC_TRACKING)
    sim.add_robot("r", ROBOT, pose)
    sim.follow("r", plan)
    xy, speed, rate = [], [], []
    busy = 0.0
    for _ in range(ticks):
        t0 = time.perf_counter()
        sim.step()
        busy += time.perf_counter() - t0
        p = sim.plant
        xy.append((p.x_m[0], p.y_m[0]))
        speed.append(p.speed_m_s[0])
        rate.append(p.yaw_rate_rad_s[0])
        if sim.tracker.status[0] in (Status.GOAL_REACHED, Status.BLOCKED) and abs(p.speed_m_s[0]) < 1e-3:
            break
    return np.array(xy), np.array(speed), np.array(rate), busy / len(xy)


def run_baseline(controller, pose, ticks: int, *, needs_speed: bool) -> tuple[np.ndarray, ...]:
    plant = PlantState.at_rest([pose])
    robots = RobotArrays.stack([ROBOT])
    ref_angle, prev_err = np.zeros((1, 2)), np.zeros((1, 2))
    ctl = ControllerParams()
    xy, speed, rate = [], [], []
    busy = 0.0
    for _ in range(ticks):
        current = (float(plant.x_m[0]), float(plant.y_m[0]), float(plant.heading_rad[0]))
        t0 = time.perf_counter()
        v, w = (
            controller.command(current, float(plant.speed_m_s[0]))
            if needs_speed
            else controller.command(current)
        )
        busy += time.perf_counter() - t0
        half = 0.5 * ROBOT.track_m * w
        drive_wheels(plant, robots, ctl, ref_angle, prev_err, np.array([v + half]), np.array([v - half]), DT)
        xy.append((plant.x_m[0], plant.y_m[0]))
        speed.append(plant.speed_m_s[0])
        rate.append(plant.yaw_rate_rad_s[0])
        if v == 0.0 and w == 0.0 and abs(plant.speed_m_s[0]) < 1e-3:
            break
    return np.array(xy), np.array(speed), np.array(rate), busy / len(xy)


def metrics(xy, speed, rate, path, goal) -> dict[str, float]:
    end = done_tick(xy, speed, goal)
    upto = len(xy) if end is None else end + 1
    e = cross_track(xy[:upto], path)
    vr, vl = speed + 0.5 * ROBOT.track_m * rate, speed - 0.5 * ROBOT.track_m * rate
    wheel = float(np.max(np.maximum(np.abs(vr), np.abs(vl))) / ROBOT.max_wheel_speed_m_s - 1.0)
    lateral = float(np.max(np.abs(speed * rate)) / ROBOT.max_lateral_accel_m_s2 - 1.0)
    return {
        "driven": float(np.hypot(*np.diff(xy[:upto], axis=0).T).sum()),
        "rms": float(np.sqrt(np.mean(e**2))),
        "max": float(e.max()),
        "time": math.nan if end is None else (end + 1) * DT,
        "wheel_violation": max(wheel, 0.0),
        "lateral_violation": max(lateral, 0.0),
    }


def run(n_routes: int = 20) -> str:
    results: dict[str, list[dict[str, float]]] = {
        "ours": [],
        "pure pursuit": [],
        "regulated pure pursuit": [],
    }
    step_us: dict[str, list[float]] = {k: [] for k in results}
    for plan, pose in route_suite(n_routes, seed=11, robot=ROBOT):
        path = dense_path(plan.segments_m)
        goal = plan.waypoints_m[-1]
        ticks = int((plan.profile.duration_s * 3 + 20) / DT)
        runs = {
            "ours": run_ours(plan, pose, ticks),
            "pure pursuit": run_baseline(
                PurePursuit(
                    path, ROBOT.max_wheel_speed_m_s, 0.8, ROBOT.max_wheel_speed_m_s, ROBOT.track_m, 0.1
                ),
                pose,
                ticks,
                needs_speed=False,
            ),
            "regulated pure pursuit": run_baseline(
                RegulatedPurePursuit(
                    path,
                    ROBOT.max_wheel_speed_m_s,
                    ROBOT.max_wheel_speed_m_s,
                    ROBOT.track_m,
                    ROBOT.max_lateral_accel_m_s2,
                    goal_radius_m=0.05,
                ),
                pose,
                ticks,
                needs_speed=True,
            ),
        }
        for name, (xy, speed, rate, us) in runs.items():
            results[name].append(metrics(xy, speed, rate, path, goal))
            step_us[name].append(us * 1e6)
    rows = []
    for name, rs in results.items():
        times = np.array([r["time"] for r in rs])
        done = np.isfinite(times)
        rows.append(
            [
                name,
                f"{np.median([r['rms'] for r in rs]) * 100:.1f}",
                f"{np.median([r['max'] for r in rs]) * 100:.1f}",
                f"{max(r['max'] for r in rs) * 100:.1f}",
                f"{np.median(times[done]):.2f}" if done.any() else "-",
                f"{int(done.sum())}/{len(rs)}",
                f"{max(r['wheel_violation'] for r in rs) * 100:.1f} / "
                f"{max(r['lateral_violation'] for r in rs) * 100:.1f}",
                f"{np.median(step_us[name]):.0f}",
            ]
        )
    ours, rpp = results["ours"], results["regulated pure pursuit"]
    both = [i for i in range(len(ours)) if math.isfinite(ours[i]["time"]) and math.isfinite(rpp[i]["time"])]
    wins_rms = sum(ours[i]["rms"] < rpp[i]["rms"] for i in range(len(ours)))
    wins_max = sum(ours[i]["max"] < rpp[i]["max"] for i in range(len(ours)))
    faster = sum(ours[i]["time"] <= rpp[i]["time"] for i in both)
    time_ratio = np.median([ours[i]["time"] / rpp[i]["time"] for i in both]) if both else math.nan
    driven_ratio = np.median([ours[i]["driven"] / rpp[i]["driven"] for i in both]) if both else math.nan
    speed_ratio = (
        np.median([(ours[i]["driven"] / ours[i]["time"]) / (rpp[i]["driven"] / rpp[i]["time"]) for i in both])
        if both
        else math.nan
    )
    return "\n\n".join(
        [
            "## Closed-loop tracking against pure pursuit and regulated pure pursuit",
            f"{n_routes} random routes (`synthetic.route_suite`, seed 11: 3-6 waypoints in the 15 x 10 m "
            "workspace, the robot starting off the first leg's direction), planned once; each follower "
            "drives the same Table I dynamics through the same torque-bounded wheel PD at 200 Hz, no "
            "obstacles. Cross-track error: distance to the planned path until the run is done (within "
            f"{DONE_RADIUS_M * 100:.0f} cm of the goal, below {DONE_SPEED_M_S} m/s). Pure pursuit: 1.6 m/s, "
            "lookahead 0.8 m. Regulated pure pursuit: Nav2's defaults at 1.6 m/s with the centripetal bound "
            "(bench/baselines.py). Violations: actual wheel speed over V_max / centripetal acceleration over "
            "a_max, worst run, per cent. µs per step: ours is the whole compiled tick (tracker, PD and "
            "dynamics); the baselines' is their Python controller alone.",
            table(
                [
                    "follower",
                    "RMS error cm (median)",
                    "max error cm (median)",
                    "max error cm (worst)",
                    "time s (median)",
                    "done",
                    "violations %",
                    "µs/step",
                ],
                rows,
            ),
            f"Ours against regulated pure pursuit, route by route: lower RMS error on {wins_rms}/"
            f"{len(ours)}, lower max error on {wins_max}/{len(ours)}, equal or shorter completion time on "
            f"{faster}/{len(both)} routes both completed (median time ratio ours / RPP {time_ratio:.3f}). "
            f"Distance driven, ours / RPP: median {driven_ratio:.3f}; mean speed ours / RPP "
            f"{speed_ratio:.3f}: where "
            "RPP arrives sooner it drives a shorter way than the planned path, cutting towards its "
            "lookahead point (hence its larger errors), not faster.",
        ]
    )


if __name__ == "__main__":
    print(run())
