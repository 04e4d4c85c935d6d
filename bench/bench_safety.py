"""Safety over many random scenarios (issue 7 §6): several robots among static circles and blind moving
discs (``synthetic.random_scenario``), in the 200 Hz dynamic simulation: does a robot ever leave the
workspace or enter a static obstacle, and how often does a moving disc touch a robot (by what the robot
was doing)? Run as shipped and without the shield (``SchemaParams.shield``), the same seeds."""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from common import table
from fingerdrive.scenario import parse_scenario
from fingerdrive.synthetic import random_scenario
from fingerdrive.tracker import Status

SEEDS = 100


def _run(seed: int, shield: bool = True) -> dict[str, Any]:
    scenario = parse_scenario(random_scenario(seed))
    scenario = dataclasses.replace(scenario, schemas=dataclasses.replace(scenario.schemas, shield=shield))
    sim = scenario.build()
    closest = np.full(4, np.inf)
    touching = np.zeros((sim.n, 2), dtype=bool)
    hits = {"driving": 0, "at rest": 0, "robot-robot": 0}
    for _ in range(int(scenario.duration_s / sim.dt_s)):
        result = sim.step()
        c = result.contacts
        closest = np.minimum(closest, c[:, [0, 2, 3, 5]].min(axis=0))
        now = np.column_stack([c[:, 3] < 0, c[:, 5] < 0])
        fresh = now & ~touching
        touching = now
        for i in np.flatnonzero(fresh[:, 0]):
            driving = result.status[i] in (Status.FOLLOWING, Status.AVOIDING)
            hits["driving" if driving else "at rest"] += 1
        hits["robot-robot"] += int(fresh[:, 1].sum()) // 2
    status = sim.tracker.status
    return {
        "closest": closest,
        "hits": hits,
        "robots": sim.n,
        "goal": int((status == Status.GOAL_REACHED).sum()),
        "blocked": int((status == Status.BLOCKED).sum()),
    }


def _summary(runs: list[dict[str, Any]]) -> dict[str, Any]:
    closest = np.array([r["closest"] for r in runs])
    hits = {k: sum(r["hits"][k] for r in runs) for k in ("driving", "at rest", "robot-robot")}
    return {
        "closest": closest,
        "hits": hits,
        "with_hits": sum(1 for r in runs if r["hits"]["driving"] or r["hits"]["at rest"]),
        "robots": sum(int(r["robots"]) for r in runs),
        "goal": sum(int(r["goal"]) for r in runs),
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
        row("robots at their goal at 40 s", lambda s: f"{s['goal']} of {s['robots']}", None),
        row("robots BLOCKED at 40 s", lambda s: s["blocked"], None),
    ]
    return table(["event", "as shipped", "without the shield"], rows)


def run(seeds: int = SEEDS) -> str:
    return "\n\n".join(
        [
            "## Safety over random scenarios",
            "Seeds of `synthetic.random_scenario` (3 robots, 4-8 static circles, 1-3 blind discs looping at "
            "0.2-0.8 m/s, routes that may cross circles), 40 s each at 200 Hz, compiled engine; as shipped "
            "and, on the same seeds, without the shield (`SchemaParams(shield=False)`). Robots end BLOCKED "
            "where a waypoint lies inside or behind a circle; the others were still driving.",
            f"Seeds 0-{seeds - 1}, the ones the shield was developed on:",
            _table(range(seeds)),
            f"Seeds {seeds}-{2 * seeds - 1}, held out (first run once the shield was done):",
            _table(range(seeds, 2 * seeds)),
            f"Seeds {2 * seeds}-{4 * seeds - 1}: {2 * seeds}-{3 * seeds - 1} were looked at while a robot "
            f"the shield steers was made to count as a disc for the others (seed 228), "
            f"{3 * seeds}-{4 * seeds - 1} first run with it:",
            _table(range(2 * seeds, 4 * seeds)),
        ]
    )


if __name__ == "__main__":
    print(run())
