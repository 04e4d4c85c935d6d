"""Obstacles over many seeds: the paper's on-line modification with motor schemas against a
stop-and-wait baseline (the same path follower, blind to obstacles, halted while one is close ahead),
in the 200 Hz dynamic simulation."""

from __future__ import annotations

import math

import numpy as np

from common import table
from fingerdrive.online.tracker import DYNAMIC_TRACKING, Status
from fingerdrive.planning.mapping import Workspace
from fingerdrive.planning.plan import Plan, plan_route
from fingerdrive.sim.fleet import Simulator
from fingerdrive.world.obstacles import Circle, MovingObstacle, World
from fingerdrive.world.robot import preset

ROBOT = preset("pioneer-2dxe")
START = (2.0, 5.0, 0.0)
ROUTE = np.array([[2.0, 5.0], [7.5, 5.0], [13.0, 5.0]])
KINDS = ("crossing", "head-on", "overtaking", "static block")
STOP_GAP_M = 0.6  # stop-and-wait: halt while an obstacle ahead is closer than this (surface to surface)
DT = 0.005
TIMEOUT_S = 30.0
_HALT_M_S = 1e-6  # stop-and-wait's halt: the wheel-speed limit while an obstacle is close ahead


def obstacle(kind: str, rng: np.random.Generator) -> tuple[list[Circle], list[MovingObstacle]]:
    if kind == "crossing":
        u = rng.uniform(0.3, 0.8)
        x0 = float(np.clip(2.0 + 1.5 * 4.0 / u + rng.uniform(-1.0, 1.0), 4.0, 12.0))
        side = rng.choice([-1.0, 1.0])
        return [], [MovingObstacle(0.3, start_m=(x0, 5.0 - 4.0 * side), velocity_m_s=(0.0, u * side))]
    if kind == "head-on":
        u = rng.uniform(0.3, 0.8)
        return [], [MovingObstacle(0.3, start_m=(13.5, 5.0 + rng.uniform(-0.2, 0.2)), velocity_m_s=(-u, 0.0))]
    if kind == "overtaking":
        u = rng.uniform(0.2, 0.5)
        return [], [MovingObstacle(0.3, start_m=(4.0, 5.0 + rng.uniform(-0.2, 0.2)), velocity_m_s=(u, 0.0))]
    r = rng.uniform(0.3, 0.6)
    return [Circle((rng.uniform(5.0, 10.0), 5.0 + rng.uniform(-0.2, 0.2)), r)], []


def plan() -> Plan:
    return plan_route(ROUTE, ROBOT, tolerance_m=0.01, start_pose=START, extract=False)


def gaps(world: World, xy: np.ndarray, time_s: float) -> np.ndarray:
    """Surface-to-surface gaps from the robot to each obstacle (static circles, then moving)."""
    out = [np.hypot(*(xy - c.center_m)) - c.radius_m - ROBOT.radius_m for c in world.circles]
    mo_p, _, mo_r = world.moving_state(time_s)
    out += list(np.hypot(*(mo_p - xy).T) - mo_r - ROBOT.radius_m)
    return np.array(out)


def run_ours(world: World, route: Plan) -> tuple[float, float]:
    sim = Simulator(world, tracker_params=DYNAMIC_TRACKING)
    sim.add_robot("r", ROBOT, START)
    sim.follow("r", route)
    closest = math.inf
    for _ in range(int(TIMEOUT_S / DT)):
        sim.step()
        xy = np.array([sim.plant.x_m[0], sim.plant.y_m[0]])
        closest = min(closest, float(gaps(world, xy, sim.time_s).min(initial=math.inf)))
        if sim.tracker.status[0] == Status.GOAL_REACHED:
            return sim.time_s, closest
        if sim.tracker.status[0] == Status.BLOCKED:
            break
    return math.nan, closest


def run_stop_and_wait(world: World, route: Plan) -> tuple[float, float]:
    # The follower drives in an empty world (blind to obstacles, and nothing to touch); the gate sees the
    # real one and halts the robot by capping its wheel speeds near zero (the PD then brakes at its
    # torque bound).
    sim = Simulator(World(world.workspace), tracker_params=DYNAMIC_TRACKING)
    sim.add_robot("r", ROBOT, START)
    sim.follow("r", route)
    closest = math.inf
    halted = False
    for _ in range(int(TIMEOUT_S / DT)):
        t = sim.time_s
        xy = np.array([sim.plant.x_m[0], sim.plant.y_m[0]])
        heading = float(sim.plant.heading_rad[0])
        g = gaps(world, xy, t)
        centres = [np.array(c.center_m) for c in world.circles] + list(world.moving_state(t)[0])
        ahead = [float(np.dot(c - xy, [math.cos(heading), math.sin(heading)])) > 0 for c in centres]
        halt = any(gap < STOP_GAP_M and front for gap, front in zip(g, ahead, strict=True))
        if halt != halted:
            sim.set_speed_limit("r", _HALT_M_S if halt else ROBOT.max_wheel_speed_m_s)
            halted = halt
        sim.step()
        xy = np.array([sim.plant.x_m[0], sim.plant.y_m[0]])
        closest = min(closest, float(gaps(world, xy, sim.time_s).min(initial=math.inf)))
        if sim.tracker.status[0] == Status.GOAL_REACHED:
            return sim.time_s, closest
    return math.nan, closest


def run(seeds: int = 60) -> str:
    route = plan()
    free, _ = run_ours(World(Workspace()), route)
    free_wait, _ = run_stop_and_wait(World(Workspace()), route)
    rows = []
    collisions = {"ours": 0, "stop-and-wait": 0}
    for kind in KINDS:
        stats: dict[str, list[tuple[float, float]]] = {"ours": [], "stop-and-wait": []}
        for seed in range(seeds):
            circles, moving = obstacle(kind, np.random.default_rng([KINDS.index(kind), seed]))
            for name, runner in (("ours", run_ours), ("stop-and-wait", run_stop_and_wait)):
                world = World(Workspace(), circles=list(circles), moving=list(moving))
                stats[name].append(runner(world, route))
        for name, rs in stats.items():
            times = np.array([t for t, _ in rs])
            clear = np.array([c for _, c in rs])
            hits = int((clear < 0).sum())
            collisions[name] += hits
            done = np.isfinite(times)
            base = free if name == "ours" else free_wait
            rows.append(
                [
                    kind,
                    name,
                    f"{hits}/{len(rs)}",
                    f"{clear.min() * 100:.0f}",
                    f"{np.median(clear) * 100:.0f}",
                    f"{int(done.sum())}/{len(rs)}",
                    f"{np.median(times[done]) - base:.2f}" if done.any() else "-",
                ]
            )
    return "\n\n".join(
        [
            "## Obstacles: on-line modification against stop-and-wait",
            f"{seeds} seeds per kind. The route: {ROUTE.tolist()} m from a robot facing along it, "
            f"{free:.2f} s without obstacles (stop-and-wait's follower: {free_wait:.2f} s). Crossing: a "
            "0.3 m disc at 0.3-0.8 m/s across the route, timed to meet the robot ±1 m; head-on: the "
            "same along the route towards the robot; overtaking: one ahead at 0.2-0.5 m/s the same "
            "way; static block: a 0.3-0.6 m circle on the route. Obstacles do not avoid the robot. "
            "Stop-and-wait: the same path follower, blind to obstacles, halted while an obstacle ahead "
            f"is closer than {STOP_GAP_M} m surface to surface; a run is not done if the robot has not "
            f"reached the goal in {TIMEOUT_S:.0f} s.",
            table(
                [
                    "kind",
                    "follower",
                    "collisions",
                    "min clearance cm",
                    "median clearance cm",
                    "done",
                    "extra time s (median)",
                ],
                rows,
            ),
            f"Collisions over all {len(KINDS) * seeds} runs: ours {collisions['ours']}, stop-and-wait "
            f"{collisions['stop-and-wait']} (target for ours: zero).",
        ]
    )


if __name__ == "__main__":
    print(run())
