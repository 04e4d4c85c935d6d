"""A stroke to a full plan (mapping, significant points, Bezier path, arc length, speed profile)."""

from __future__ import annotations

import numpy as np

from common import table, time_calls
from fingerdrive import synthetic
from fingerdrive.planning.mapping import Mapping, Workspace
from fingerdrive.planning.plan import plan_stroke
from fingerdrive.world.robot import preset


def run() -> str:
    robot = preset("pioneer-2dxe")
    mapping = Mapping(workspace=Workspace(x_m=0.0, y_m=0.0, width_m=15.0, height_m=10.0), pad_aspect=1.5)
    rows = []
    for n in (1_000, 10_000):
        rng = np.random.default_rng(n)
        for label, stroke in (
            ("s_bend (Figure 4 route)", synthetic.finger_stroke(rng, shape="s_bend", n_samples=n)),
            ("scribble, 120 Hz", synthetic.scribble(rng, n_samples=n, rate_hz=120.0)),
        ):
            plan = plan_stroke(stroke, mapping, robot)
            t = time_calls(lambda stroke=stroke: plan_stroke(stroke, mapping, robot), min_time_s=1.0)
            rows.append([label, f"{n:,}", str(len(plan.waypoints_m)), f"{plan.length_m:.1f}", t.ms()])
    return (
        "## Stroke to plan\n\n"
        + (
            "`plan_stroke` on the paper's 60 × 40 mm pad mapped to a 15 × 10 m workspace, Pioneer 2-DXE, "
            "default tolerance (0.375 m in the workspace). Target (issue 2): ≤ 2 ms median for "
            "1,000 samples.\n\n"
        )
        + table(["stroke", "samples", "waypoints", "length m", "time"], rows)
    )
