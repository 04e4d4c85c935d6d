"""The on-line engine written once (fingerdrive.online): run interpreted, it gives the numbers it gives
compiled (tests/test_golden.py holds it to the C tick it replaced)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

from fingerdrive.io.scenario import load_scenario, parse_scenario
from fingerdrive.online import layout, tracker
from fingerdrive.sim.fleet import Simulator
from fingerdrive.synthetic import random_scenario


def _scenario(name: str):
    return parse_scenario(random_scenario(int(name[4:]))) if name.startswith("seed") else load_scenario(name)


def _state(sim: Simulator) -> np.ndarray:
    p = sim.plant
    parts = [p.x_m, p.y_m, p.heading_rad, p.speed_m_s, p.yaw_rate_rad_s, p.wheel_right_rad, p.wheel_left_rad]
    t = sim.tracker
    return np.concatenate(
        [
            *parts,
            t.state_f.ravel(),
            t.state_i.ravel().astype(float),
            t.shield_state.ravel(),
            t.segments.ravel(),
        ]
    )


def _run(name: str, engine: str, ticks: int) -> np.ndarray:
    scenario = _scenario(name)
    sim = scenario.build()
    sim.engine = engine  # type: ignore[assignment]
    rows = []
    for _ in range(ticks):
        result = sim.step()
        rows.append(np.concatenate([_state(sim), result.v_right_ref_m_s, result.contacts.ravel()]))
    return np.array(rows)


def test_the_engine_run_interpreted_gives_the_compiled_numbers():
    script = (
        "import json, sys, numpy as np\n"
        "sys.path.insert(0, sys.argv[1])\n"
        "import test_online_tick as t\n"
        "import fingerdrive.online.tick as k\n"
        "assert k.__file__.endswith('.py'), k.__file__\n"
        "print(json.dumps({n: t._run(n, 'online', 150).tolist() for n in ('crossing_robots', 'seed808')}))\n"
    )
    env = {**os.environ, "FINGERDRIVE_ENGINE": "interpreted"}
    here = os.path.dirname(__file__)
    done = subprocess.run(
        [sys.executable, "-c", script, here], env=env, capture_output=True, text=True, check=True
    )
    interpreted = json.loads(done.stdout)
    for name, rows in interpreted.items():
        np.testing.assert_allclose(np.array(rows), _run(name, "online", 150), rtol=0, atol=1e-12)


def test_the_buffer_layout_is_read_from_one_file():
    # The parameter vector is named in layout.pxd, and the simulator fills it by those names.
    assert len(layout.PARAM_NAMES) == layout.P_COUNT
    assert layout.PARAM_NAMES[layout.P_DT] == "dt_s"
    assert layout.columns("Status") == ("ST_IDLE", "ST_FOLLOWING", "ST_AVOIDING", "ST_BLOCKED", "ST_GOAL")
    assert len(layout.columns("FloatColumn")) == layout.F_COUNT
    # The state columns are named there too, and the tracker's views are those columns.
    assert layout.names("FloatColumn") == tracker.F_COLUMNS and len(tracker.S_COLUMNS) == layout.S_COUNT
    t = tracker.Tracker(2)
    t.shield_state[1, layout.S_PLAN_SEARCHED] = 3.0
    t.state_f[1, layout.F_WINDOW_START] = 2.0
    assert t.shield_plan[1, 3] == 3.0 and t.window_start_m[1] == 2.0
