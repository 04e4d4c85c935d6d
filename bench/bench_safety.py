"""Safety over many random scenarios (issue 7 §6): several robots among static circles and blind moving
discs (``synthetic.random_scenario``), in the 200 Hz dynamic simulation: does a robot ever leave the
workspace or enter a static obstacle, and how often does a moving disc touch a robot (by what the robot
was doing)? Run as shipped and without the shield (``ShieldParams.enabled``), the same seeds.

Each contact is then put to an oracle (``_escape``): knowing the disc's true motion, could the robot
have kept clear from the moment the disc last turned (at most ``ORACLE_LEAD_S`` before the contact)?
The contacts it escapes are the ones a better controller could avoid; the others, where a blind disc
turned onto the robot at close range, no manoeuvre of the oracle's family avoids."""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np
from numpy.typing import NDArray

from common import table
from fingerdrive._check import FloatArray
from fingerdrive.io.scenario import parse_scenario
from fingerdrive.online.schemas import clearance_at
from fingerdrive.online.shield_params import ShieldParams
from fingerdrive.online.tracker import Status
from fingerdrive.sim.fleet import Simulator
from fingerdrive.synthetic import random_scenario
from fingerdrive.world.robot import RobotParams

#: Seeds per table (six tables); ``FINGERDRIVE_SAFETY_SEEDS`` sets fewer for a shorter run.
SEEDS = int(os.environ.get("FINGERDRIVE_SAFETY_SEEDS", "100"))
#: The shield's wheel speeds per wheel, which the oracle's grid takes too.
GRID = ShieldParams().grid
#: The oracle starts at the disc's last change of velocity, but no earlier than this before the contact,
#: and must keep clear until ``ORACLE_AFTER_S`` after it, s.
ORACLE_LEAD_S = 2.0
ORACLE_AFTER_S = 0.5
#: The oracle's integration step, s, and when its manoeuvres switch from the first wheel pair to the
#: second, s after the start.
ORACLE_STEP_S = 0.02
ORACLE_SWITCH_S = (0.1, 0.2, 0.3, 0.5, 0.8)


# The oracle's own model of the robot, a checking tool kept apart from the engine it checks: the
# shield's wheel grid and its torque-bound wheel ramp (``fingerdrive.online.shield``, ``ramp_to``).


def _candidate_wheels(params: RobotParams) -> FloatArray:
    """``(GRID * GRID, 2)`` right and left rim speeds on a grid over ``[-V_max, V_max]`` per wheel, each
    pair scaled down (keeping its curvature) to the centrifugal bound ``|v w| <= a_max``."""
    levels = np.linspace(-1.0, 1.0, GRID)
    right, left = np.meshgrid(levels, levels, indexing="ij")
    pairs = np.stack([right.ravel(), left.ravel()], axis=-1) * params.max_wheel_speed_m_s
    v = 0.5 * (pairs[:, 0] + pairs[:, 1])
    w = (pairs[:, 0] - pairs[:, 1]) / params.track_m
    lateral = np.abs(v * w)
    amax = params.max_lateral_accel_m_s2
    scale = np.where(lateral > amax, np.sqrt(amax / np.where(lateral > 0, lateral, 1.0)), 1.0)
    out: FloatArray = pairs * scale[:, None]
    return out


def _wheel_accelerations(params: RobotParams) -> tuple[float, float]:
    """``(A, B)``, m/s²: both wheels driven at ``U_max`` through the body (Table I), each gains ``A``
    from its own drive and ``B`` times the other's direction from the other's."""
    r, d, iy = params.wheel_radius_m, params.track_m, params.wheel_inertia_kg_m2
    mass = params.mass_kg + 2.0 * iy / r**2
    inertia = params.yaw_inertia_kg_m2 + iy * d**2 / (2.0 * r**2)
    common, differential = 1.0 / (r**2 * mass), d**2 / (4.0 * r**2 * inertia)
    scale = r * params.max_torque_n_m
    return (common + differential) * scale, (common - differential) * scale


@dataclasses.dataclass(frozen=True)
class _WheelRamp:
    """The wheels' way from ``now`` to ``command`` (``(..., 2)``): each gains ``accel`` in the direction
    of its gap plus ``coupling`` in the other's until the first arrives (``t1``), which is then held;
    the other goes on at ``accel - coupling² / accel`` until it arrives (``t2``)."""

    now: FloatArray
    command: FloatArray
    first: FloatArray
    t1: FloatArray
    at_t1: FloatArray
    hold: FloatArray
    t2: FloatArray

    @classmethod
    def to(cls, now: FloatArray, command: FloatArray, accel: float, coupling: float) -> _WheelRamp:
        sign = np.sign(command - now)
        first = accel * sign + coupling * sign[..., ::-1]
        arrive = np.abs(command - now) / np.where(sign != 0, np.abs(first), 1.0)
        t1 = arrive.min(axis=-1, keepdims=True)
        at_t1 = now + first * t1
        hold = (accel - coupling * coupling / accel) * sign
        rest = np.abs(command - at_t1) / np.where(sign != 0, np.abs(hold), 1.0)
        return cls(now, command, first, t1, at_t1, hold, np.where(arrive <= t1, t1, t1 + rest))

    def at(self, t_s: FloatArray | float) -> FloatArray:
        """The rim speeds ``t_s`` (broadcast against ``(..., 1)``) into the ramp."""
        out: FloatArray = np.where(
            t_s < self.t1,
            self.now + self.first * t_s,
            np.where(t_s < self.t2, self.at_t1 + self.hold * (t_s - self.t1), self.command),
        )
        return out


def _escape(sim: Simulator, state: FloatArray, robot: int, start: int, until: int) -> bool:
    """Whether some manoeuvre keeps ``robot`` clear of every disc, robot, static obstacle and the edge
    from tick ``start`` to tick ``until``, with the discs' true motion and the other robots where they
    went (``state`` ``(ticks + 1, n, 5)``: every robot's x, y, heading, speed and yaw rate per tick).

    The manoeuvres: every pair of wheel commands of the shield's grid (:func:`_candidate_wheels`),
    the first held until one of ``ORACLE_SWITCH_S``, the second after, the wheels ramping as the
    torque bound drives them (:class:`_WheelRamp`): the shield's model of the robot, which is within
    3 cm of the dynamics over 2 s (``tests/test_shield.py``)."""
    params = sim.robot_params[robot]
    grid = _candidate_wheels(params)
    c = grid.shape[0]
    first = np.repeat(grid, c, axis=0)
    second = np.tile(grid, (c, 1))
    switch = np.repeat(np.array(ORACLE_SWITCH_S), first.shape[0])
    first, second = np.tile(first, (len(ORACLE_SWITCH_S), 1)), np.tile(second, (len(ORACLE_SWITCH_S), 1))
    x, y, psi, v, w = (np.full(first.shape[0], state[start, robot, k]) for k in range(5))
    half = 0.5 * params.track_m
    wheels = np.column_stack([v + w * half, v - w * half])
    ticks = max(round(ORACLE_STEP_S / sim.dt_s), 1)
    step_s = ticks * sim.dt_s
    radius = params.radius_m
    others = np.arange(sim.n) != robot
    accel, coupling = _wheel_accelerations(params)
    ramp = _WheelRamp.to(wheels, first, accel, coupling)
    switched = _WheelRamp.to(ramp.at(switch[:, None]), second, accel, coupling)

    def clear_of(points: FloatArray, centres: FloatArray, radii: FloatArray) -> NDArray[np.bool_]:
        gap = np.hypot(*(points[:, None, :] - centres[None]).transpose(2, 0, 1)) - radii[None] - radius
        out: NDArray[np.bool_] = gap.min(axis=1, initial=np.inf) > 0
        return out

    ok = np.ones(first.shape[0], dtype=bool)
    for k in range(start + ticks, until + 1, ticks):
        t = (k - start) * sim.dt_s
        mid_s = t - 0.5 * step_s
        wheels = np.where((mid_s < switch)[:, None], ramp.at(mid_s), switched.at((mid_s - switch)[:, None]))
        v, w = 0.5 * (wheels[:, 0] + wheels[:, 1]), (wheels[:, 0] - wheels[:, 1]) / params.track_m
        mid = psi + 0.5 * step_s * w
        x, y, psi = x + step_s * v * np.cos(mid), y + step_s * v * np.sin(mid), psi + step_s * w
        points = np.column_stack([x, y])
        ok &= clearance_at(sim.world, points) >= radius
        discs, _, disc_r = sim.world.moving_state(k * sim.dt_s)
        ok &= clear_of(points, discs, disc_r)
        ok &= clear_of(points, state[k, others, :2], sim.robots.radius_m[others])
        if not ok.any():
            return False
    return True


def _run(seed: int, shield: bool = True) -> dict[str, Any]:
    scenario = parse_scenario(random_scenario(seed))
    tracker = dataclasses.replace(
        scenario.tracker, shield=dataclasses.replace(scenario.tracker.shield, enabled=shield)
    )
    scenario = dataclasses.replace(scenario, tracker=tracker)
    sim = scenario.build()
    ticks = int(scenario.duration_s / sim.dt_s)
    # The plant's x, y, heading, speed and yaw rate, and the discs' velocities, at every tick (0: the
    # start), for the oracle.
    state = np.empty((ticks + 1, sim.n, 5))
    disc_velocity = np.empty((ticks + 1, len(sim.world.moving), 2))
    contacts: list[tuple[int, int, int]] = []

    def record(k: int) -> None:
        p = sim.plant
        state[k] = np.column_stack([p.x_m, p.y_m, p.heading_rad, p.speed_m_s, p.yaw_rate_rad_s])
        disc_velocity[k] = sim.world.moving_state(sim.time_s)[1]

    record(0)
    closest = np.full(4, np.inf)
    touching = np.zeros((sim.n, 2), dtype=bool)
    hits = {"driving": 0, "at rest": 0, "robot-robot": 0}
    for k in range(1, ticks + 1):
        result = sim.step()
        record(k)
        c = result.contacts
        closest = np.minimum(closest, c[:, [0, 2, 3, 5]].min(axis=0))
        now = np.column_stack([c[:, 3] < 0, c[:, 5] < 0])
        fresh = now & ~touching
        touching = now
        for i in np.flatnonzero(fresh[:, 0]):
            driving = result.status[i] in (Status.FOLLOWING, Status.AVOIDING)
            hits["driving" if driving else "at rest"] += 1
            contacts.append((int(i), k, int(c[i, 4])))
        hits["robot-robot"] += int(fresh[:, 1].sum()) // 2
    escapable = 0
    for robot, k, disc in contacts:
        turn = k
        while turn > 0 and np.array_equal(disc_velocity[turn, disc], disc_velocity[turn - 1, disc]):
            turn -= 1
        turn = max(turn, k - round(ORACLE_LEAD_S / sim.dt_s))
        until = min(k + round(ORACLE_AFTER_S / sim.dt_s), ticks)
        escapable += _escape(sim, state, robot, turn, until)
    status = sim.tracker.status
    # At its goal: GOAL_REACHED and within the goal tolerance of it. A robot that made way for a disc
    # stays GOAL_REACHED where it waits to go back.
    p = sim.plant
    off = np.hypot(*(sim.tracker.goal_m() - np.column_stack([p.x_m, p.y_m])).T)
    reached = status == Status.GOAL_REACHED
    near = off <= sim.tracker.params.goal_tolerance_m
    return {
        "closest": closest,
        "hits": hits,
        "escapable": escapable,
        "robots": sim.n,
        "goal": int((reached & near).sum()),
        "waiting": int((reached & ~near).sum()),
        "blocked": int((status == Status.BLOCKED).sum()),
    }


def _summary(runs: list[dict[str, Any]]) -> dict[str, Any]:
    closest = np.array([r["closest"] for r in runs])
    hits = {k: sum(r["hits"][k] for r in runs) for k in ("driving", "at rest", "robot-robot")}
    return {
        "closest": closest,
        "hits": hits,
        "with_hits": sum(1 for r in runs if r["hits"]["driving"] or r["hits"]["at rest"]),
        "escapable": sum(int(r["escapable"]) for r in runs),
        "robots": sum(int(r["robots"]) for r in runs),
        "goal": sum(int(r["goal"]) for r in runs),
        "waiting": sum(int(r["waiting"]) for r in runs),
        "blocked": sum(int(r["blocked"]) for r in runs),
    }


def _table(seeds: range) -> str:
    # The runs are independent and deterministic: one process per core (spawned: the bench process may
    # have threads from earlier sections).
    with ProcessPoolExecutor(os.cpu_count(), mp_context=multiprocessing.get_context("spawn")) as pool:
        ours, bare = (
            _summary(list(pool.map(_run, seeds, [shield] * len(seeds)))) for shield in (True, False)
        )

    def row(event: str, count: Callable[[dict[str, Any]], object], gap_column: int | None) -> list[str]:
        cells = [event]
        for summary in (ours, bare):
            gap = (
                ""
                if gap_column is None
                else f" (least gap {summary['closest'][:, gap_column].min() * 100:.1f} cm)"
            )
            cells.append(f"{count(summary)}{gap}")
        return cells

    rows = [
        row("a robot inside a static obstacle", lambda s: f"{int((s['closest'][:, 0] < 0).sum())} runs", 0),
        row("a robot outside the workspace", lambda s: f"{int((s['closest'][:, 1] < 0).sum())} runs", 1),
        row("robot-robot contacts", lambda s: s["hits"]["robot-robot"], 3),
        row("moving disc touching a driving robot", lambda s: s["hits"]["driving"], 2),
        row(
            "moving disc touching a robot at rest (goal reached, blocked)",
            lambda s: s["hits"]["at rest"],
            None,
        ),
        row("runs with a moving-disc contact", lambda s: s["with_hits"], None),
        row(
            f"moving-disc contacts the oracle keeps clear of (from the disc's last turn, at most "
            f"{ORACLE_LEAD_S:g} s before)",
            lambda s: f"{s['escapable']} of {s['hits']['driving'] + s['hits']['at rest']}",
            None,
        ),
        row("robots at their goal at 40 s", lambda s: f"{s['goal']} of {s['robots']}", None),
        row(
            "robots that made way, waiting off their goal at 40 s (farther than the goal tolerance)",
            lambda s: s["waiting"],
            None,
        ),
        row("robots BLOCKED at 40 s", lambda s: s["blocked"], None),
    ]
    return table(["event", "as shipped", "without the shield"], rows)


def run(seeds: int = SEEDS) -> str:
    return "\n\n".join(
        [
            "## Safety over random scenarios",
            "Seeds of `synthetic.random_scenario` (3 robots, 4-8 static circles, 1-3 blind discs looping at "
            "0.2-0.8 m/s, routes that may cross circles), 40 s each at 200 Hz, compiled engine; as shipped "
            "and, on the same seeds, without the shield (`ShieldParams(enabled=False)`). Robots end BLOCKED "
            "where a waypoint lies inside or behind a circle; the others were still driving.",
            "Each disc contact is put to an oracle (`_escape`): from the disc's last turn (at most "
            f"{ORACLE_LEAD_S:g} s before the contact) to {ORACLE_AFTER_S:g} s after it, a search over "
            f"{GRID**4 * len(ORACLE_SWITCH_S):,} two-phase manoeuvres (the shield's {GRID**2} wheel "
            f"pairs, then any of them from {', '.join(f'{t:g}' for t in ORACLE_SWITCH_S)} s) with the "
            "disc's true motion and the other robots where they went, the wheels ramping as the torque "
            "bound drives them (the shield's torque-bound ramp). A contact it keeps clear of is one a better "
            "controller could have "
            "avoided; one it does not, no manoeuvre of that family avoids once the disc has turned.",
            f"Seeds 0-{seeds - 1}, the ones the shield was developed on:",
            _table(range(seeds)),
            f"Seeds {seeds}-{2 * seeds - 1}, held out (first run once the shield was done):",
            _table(range(seeds, 2 * seeds)),
            f"Seeds {2 * seeds}-{4 * seeds - 1}: {2 * seeds}-{3 * seeds - 1} were looked at while a robot "
            f"the shield steers was made to count as a disc for the others (seed 228), "
            f"{3 * seeds}-{4 * seeds - 1} first run with it:",
            _table(range(2 * seeds, 4 * seeds)),
            f"Seeds {4 * seeds}-{6 * seeds - 1}: first run with the backing rule (seed 455), then looked at "
            "while a predicted contact with any robot was made to trigger the shield (seed 484):",
            _table(range(4 * seeds, 6 * seeds)),
        ]
    )


if __name__ == "__main__":
    print(run())
