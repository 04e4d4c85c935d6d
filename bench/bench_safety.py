"""Safety over many random scenarios (issue 7 §6): several robots among static circles and blind moving
discs (``synthetic.random_scenario``), in the 200 Hz dynamic simulation: does a robot ever leave the
workspace or enter a static obstacle, and how often does a moving disc touch a robot (by what the robot
was doing)?"""

from __future__ import annotations

import numpy as np

from common import table
from fingerdrive.scenario import parse_scenario
from fingerdrive.synthetic import random_scenario
from fingerdrive.tracker import Status

SEEDS = 100


def _run(seed: int) -> dict[str, object]:
    scenario = parse_scenario(random_scenario(seed))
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


def run(seeds: int = SEEDS) -> str:
    runs = [_run(seed) for seed in range(seeds)]
    closest = np.array([r["closest"] for r in runs])
    hits = {k: sum(r["hits"][k] for r in runs) for k in ("driving", "at rest", "robot-robot")}  # type: ignore[index]
    with_hits = sum(1 for r in runs if r["hits"]["driving"] or r["hits"]["at rest"])  # type: ignore[index]
    robots = sum(int(r["robots"]) for r in runs)  # type: ignore[call-overload]
    rows = [
        [
            "a robot inside a static obstacle",
            f"{int((closest[:, 0] < 0).sum())} of {seeds} runs",
            f"{closest[:, 0].min() * 100:.1f}",
        ],
        [
            "a robot outside the workspace",
            f"{int((closest[:, 1] < 0).sum())} of {seeds} runs",
            f"{closest[:, 1].min() * 100:.1f}",
        ],
        ["robot-robot contacts", str(hits["robot-robot"]), f"{closest[:, 3].min() * 100:.1f}"],
        ["moving disc touching a driving robot", str(hits["driving"]), f"{closest[:, 2].min() * 100:.1f}"],
        ["moving disc touching a robot at rest (goal reached, blocked)", str(hits["at rest"]), ""],
    ]
    goal = sum(int(r["goal"]) for r in runs)  # type: ignore[call-overload]
    blocked = sum(int(r["blocked"]) for r in runs)  # type: ignore[call-overload]
    return "\n\n".join(
        [
            "## Safety over random scenarios",
            f"{seeds} seeds of `synthetic.random_scenario` (3 robots, 4-8 static circles, 1-3 blind discs "
            "looping at 0.2-0.8 m/s, routes that may cross circles), 40 s each at 200 Hz, compiled engine.",
            table(["event", "count", "least gap cm"], rows),
            f"Runs with a moving-disc contact: {with_hits} of {seeds}. Of {robots} robots, {goal} reached "
            f"their goal, {blocked} ended BLOCKED (a waypoint inside or behind a circle), the rest were "
            "still driving at 40 s.",
        ]
    )


if __name__ == "__main__":
    print(run())
