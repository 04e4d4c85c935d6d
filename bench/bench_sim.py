"""The 200 Hz loop: one robot's full tick, fleets of 1 to 10,000 robots, robots the shield has pinned,
CPU share in real time."""

from __future__ import annotations

import math
import time

import numpy as np

from common import table
from fingerdrive.online.shield_params import ShieldParams
from fingerdrive.online.tracker import DYNAMIC_TRACKING
from fingerdrive.planning.mapping import Workspace
from fingerdrive.sim.fleet import Simulator
from fingerdrive.sim.realtime import run_realtime
from fingerdrive.world.obstacles import Circle, MovingObstacle, World
from fingerdrive.world.robot import preset

DYNAMIC = DYNAMIC_TRACKING


def one_robot() -> Simulator:
    """A Pioneer 2-DXE on a 40 m route with 20 static circles beside it, several within range."""
    rng = np.random.default_rng(20)
    xs = np.linspace(4.0, 38.0, 20)
    circles = [Circle((float(x), float(5.0 + rng.choice([-1, 1]) * rng.uniform(1.0, 2.0))), 0.3) for x in xs]
    world = World(Workspace(x_m=0.0, y_m=0.0, width_m=42.0, height_m=10.0), circles=circles)
    sim = Simulator(world, tracker_params=DYNAMIC)
    sim.add_robot("r", preset("pioneer-2dxe"), (1.0, 5.0, 0.0))
    sim.drive("r", [[1.0, 5.0], [10.0, 5.5], [20.0, 4.5], [30.0, 5.5], [40.0, 5.0]], tolerance_m=0.01)
    return sim


def tick_times(sim: Simulator, ticks: int) -> np.ndarray:
    out = np.empty(ticks)
    for i in range(ticks):
        t0 = time.perf_counter()
        sim.step()
        out[i] = time.perf_counter() - t0
    return out


def fleet(n: int) -> Simulator:
    """``n`` robots 4 m apart on a square grid, each driving 20 m east and back north-east."""
    side = math.ceil(math.sqrt(n))
    ws = Workspace(x_m=0.0, y_m=0.0, width_m=4.0 * side + 30.0, height_m=4.0 * side + 30.0)
    sim = Simulator(World(ws), tracker_params=DYNAMIC)
    for i in range(n):
        x, y = 5.0 + 4.0 * (i % side), 5.0 + 4.0 * (i // side)
        sim.add_robot(f"r{i}", preset("pioneer-2dxe"), (x, y, 0.0))
    for i in range(n):
        x, y, _ = sim.pose(f"r{i}")
        sim.drive(f"r{i}", [[x, y], [x + 10.0, y + 1.0], [x + 20.0, y + 3.0]], tolerance_m=0.01)
    return sim


def pinned(rows: int) -> tuple[Simulator, list[tuple[float, float]]]:
    """``4 rows`` robots, each at rest with a circle 0.28 m behind it and a disc 0.43 m ahead coming at
    it at 0.8 m/s: no manoeuvre keeps the disc out, so each searches for an escape every tick (as
    ``tests/test_sim.py``). External robots, held where they are by :func:`pinned_tick_times`."""
    spots = [(float(x), float(y)) for y in np.linspace(1.0, 9.0, rows) for x in (2.0, 5.5, 9.0, 12.5)]
    world = World(
        Workspace(),
        circles=[Circle((x - 0.68, y), 0.4) for x, y in spots],
        moving=[MovingObstacle(0.3, start_m=(x + 0.65, y), velocity_m_s=(-0.8, 0.0)) for x, y in spots],
    )
    sim = Simulator(world, mode="external", tracker_params=DYNAMIC)
    for k, (x, y) in enumerate(spots):
        sim.add_robot(f"r{k}", preset("pioneer-2dxe"), (x, y, 0.0))
        sim.drive(f"r{k}", [[x, y], [x, y + 0.5]], tolerance_m=0.01)
    return sim, spots


def pinned_tick_times(sim: Simulator, spots: list[tuple[float, float]], ticks: int) -> np.ndarray:
    out = np.empty(ticks)
    for i in range(ticks):
        for k, (x, y) in enumerate(spots):
            sim.measured(f"r{k}", (x, y, 0.0), 0.0, 0.0)
        t0 = time.perf_counter()
        sim.step()
        out[i] = time.perf_counter() - t0
    return out


def run() -> str:
    rows = []
    for engine in ("online",):
        sim = one_robot()
        ticks = 4000
        t = tick_times(sim, ticks)
        rows.append(
            [
                engine,
                str(ticks),
                f"{np.median(t) * 1e6:.1f}",
                f"{np.percentile(t, 99) * 1e6:.1f}",
                f"{t.max() * 1e6:.0f}",
            ]
        )
    fleet_rows = []
    for n in (1, 10, 100, 1_000, 10_000):
        sim = fleet(n)
        ticks = 400 if n <= 1_000 else 60
        tick_times(sim, 5)
        t = tick_times(sim, ticks)
        med = float(np.median(t))
        fleet_rows.append(
            [
                f"{n:,}",
                str(ticks),
                f"{med * 1e3:.3f}",
                f"{np.percentile(t, 99) * 1e3:.3f}",
                f"{med / n * 1e6:.1f}",
                f"{0.005 / med:.1f}",
            ]
        )
    pinned_rows = []
    for rows_of_four in (1, 2, 3, 5):
        sim, spots = pinned(rows_of_four)
        pinned_tick_times(sim, spots, 5)
        # The disc reaches the robot after about 70 ticks; it is pinned until then.
        t = pinned_tick_times(sim, spots, 50)
        searching = int((sim.tracker.shield_plan[:, 3] > 0).sum())
        pinned_rows.append(
            [
                str(len(spots)),
                str(searching),
                f"{np.median(t) * 1e3:.2f}",
                f"{np.percentile(t, 99) * 1e3:.2f}",
                f"{t.max() * 1e3:.2f}",
            ]
        )
    sim = one_robot()
    stats = run_realtime(sim, 10.0)
    realtime = (
        f"One robot paced to the wall clock for 10 s (2,000 ticks): CPU share {100 * stats.cpu_share:.2f} % "
        f"of one core, {stats.deadline_misses} deadline misses, worst lateness "
        f"{stats.worst_late_s * 1e3:.2f} ms. "
        "The paper reports < 1 % on a Pentium III-800."
    )
    return "\n\n".join(
        [
            "## The 200 Hz loop",
            "One Pioneer 2-DXE (Table I dynamics, PD, RK4 at 1 kHz), 20 static circles along its 40 m route: "
            "the full `Simulator.step` (tracker, schemas, eqs. 8-10, PD, dynamics, contact checks, events). "
            "Target (issue 3): p99 <= 100 µs.",
            table(["engine", "ticks", "median µs", "p99 µs", "max µs"], rows),
            "Fleets on one core, online engine; robots 4 m apart, all driving (each sees its neighbours "
            "as moving discs). Target: 1,000 robots within the 5 ms period.",
            table(["robots", "ticks", "median ms", "p99 ms", "µs per robot", "real-time factor"], fleet_rows),
            "Robots the shield has pinned, online engine: each at rest before a circle with a disc "
            "coming at it that no manoeuvre keeps out, so each searches for an escape every tick (50 ticks "
            "after 5). "
            f"The fleet searches at most {ShieldParams().escape_fleet_blocks} (first pair, switch time) "
            "blocks a tick, "
            "shared evenly by the robots that searched the tick before; the rest of each robot's shield "
            "(its 82 single pairs, judged in full) grows with their number.",
            table(["robots", "searching", "median ms", "p99 ms", "max ms"], pinned_rows),
            realtime,
        ]
    )
