"""The on-line shield (fingerdrive.online.shield): compiled and interpreted agree exactly, tick after tick
(the shield's own state carried from tick to tick), on a robot heading at a moving disc, one at
rest, one among other robots and one boxed in between circles and the edge (the two-phase escape)."""

import importlib
import importlib.util

import numpy as np
import pytest

from fingerdrive.online import layout
from fingerdrive.online import schema_params as ms
from fingerdrive.online.shield_params import ShieldParams
from fingerdrive.planning.mapping import Workspace
from fingerdrive.world.obstacles import Circle, World
from fingerdrive.world.robot import PRESETS, RobotArrays
from online_interpreted import interpreted as online_interpreted

_DT = 0.005


@pytest.fixture(scope="module")
def engines():
    """(shield, scene) compiled and interpreted: the interpreted shield sees the interpreted scene,
    reference, schemas and plant."""
    compiled = importlib.import_module("fingerdrive.online.shield")
    if not compiled.__file__.endswith((".so", ".pyd")):
        pytest.skip("fingerdrive.online.shield is not compiled")
    scene_c = importlib.import_module("fingerdrive.online.scene")
    interpreted, deps = online_interpreted("shield", "scene", "reference", "curve", "schemas", "plant")
    scene_i = deps["scene"]
    return {"compiled": (compiled, scene_c), "interpreted": (interpreted, scene_i)}


def _params(torque: bool) -> np.ndarray:
    sp = ms.SchemaParams()
    par = layout.param_vector(ShieldParams(wheel_response="torque" if torque else "ramp").engine_values())
    values = {
        "P_DT": _DT,
        "P_INFLUENCE": sp.influence_m,
        "P_WALL_INFLUENCE": sp.wall_influence_m,
        "P_MAP_INFLUENCE": sp.map_influence_m,
        "P_DODGE_RANGE": sp.dodge_range_m,
        "P_HORIZON": sp.horizon_s,
        "P_DODGE_MARGIN": sp.dodge_margin_m,
        "P_WALL_X1": 6.0,
        "P_WALL_Y1": 4.0,
    }
    for name, v in values.items():
        par[getattr(layout, name)] = v
    return par


def _run(engine, case: dict, ticks: int):
    """Robot 0 through the shield stage for ``ticks`` ticks, the discs moving on, its state carried:
    [(acted, vr, vl, the shield's state, escape blocks left)] per tick."""
    shield, scene = engine
    world = World(
        workspace=Workspace(x_m=0.0, y_m=0.0, width_m=6.0, height_m=4.0),
        circles=[Circle(c, r) for c, r in case["circles"]],
    )
    k = world.kernel_arrays()
    moving = np.array(case["moving"], dtype=float).reshape(-1, 5)
    bots = np.array(case["robots"], dtype=float).reshape(-1, 5)  # x, y, psi, speed, yaw rate
    n = len(bots)
    robots = RobotArrays.stack([PRESETS["pioneer-2dxe"]] * n).matrix().reshape(-1)
    par = _params(case.get("torque", False))
    rx, ry = bots[:, 0].copy(), bots[:, 1].copy()
    rvx, rvy = bots[:, 3] * np.cos(bots[:, 2]), bots[:, 3] * np.sin(bots[:, 2])
    rr = np.full(n, 0.5 * PRESETS["pioneer-2dxe"].body_length_m)
    fleeing = np.array(case.get("fleeing", [0] * n), dtype=np.uint8)
    sensed = np.array(case.get("sensed", []), dtype=float)
    state = np.zeros(n * layout.S_COUNT)
    out = []
    for _ in range(ticks):
        w = scene.World(
            k.circles,
            k.edges,
            k.n_polygons,
            k.grid_nearest,
            k.grid_distance,
            k.grid_meta,
            moving,
            (0, 0, 6, 4),
        )
        st = scene.Statics(w.n_static, sensed)
        st.sensed_to = len(sensed) // 3
        grid = scene.Grid()
        grid.build(rx, ry, n, max(par[layout.P_DODGE_RANGE], 1e-3))
        nb = scene.Neighbours(
            grid, rx, ry, rvx, rvy, rr, fleeing, bool(fleeing.any()), np.ones(len(rx), dtype=np.uint8)
        )
        nb.i = 0
        scratch = shield.ShieldScratch(w.n_moving, n, w.n_static + st.sensed_to, w.n_circles, par)
        searching = int(state[layout.S_PLAN_SEARCHED] > 0.0)
        share = 48 // max(searching, 1)
        budget = shield.EscapeBudget(48, max(share, 1))
        x, y, psi, _, yaw = bots[0]
        acted, vr, vl = shield.run_shield_stage(
            case["command"][0], case["command"][1], state, 0, w, st, nb, par, robots, 0, x, y, psi, yaw,
            case.get("at_rest", False), scratch, budget,
        )  # fmt: skip
        assert state[layout.S_ACTED] == float(acted) and (state[layout.S_LAST_R], state[layout.S_LAST_L]) == (
            vr,
            vl,
        )
        out.append((bool(acted), vr, vl, state[: layout.S_COUNT].copy(), budget.left))
        moving = moving.copy()
        moving[:, 0:2] += _DT * moving[:, 2:4]
    return out


_CASES = {
    # Driving at 0.6 m/s straight at a disc coming the other way.
    "head_on": {
        "circles": [((2.0, 3.2), 0.4)],
        "moving": [(3.0, 2.0, -0.8, 0.0, 0.3)],
        "robots": [(1.0, 2.0, 0.0, 0.5, 0.0)],
        "command": (0.6, 0.6),
        "torque": True,
    },
    # At its goal, a disc crossing its place.
    "at_rest": {
        "circles": [((1.0, 1.0), 0.3)],
        "moving": [(1.0, 3.5, 0.0, -0.8, 0.25)],
        "robots": [(1.0, 2.0, 0.3, 0.0, 0.0)],
        "command": (0.0, 0.0),
        "at_rest": True,
        "sensed": [(1.6, 2.0, 0.1)],
    },
    # Among robots: one fleeing a disc ahead, one that is not crossing its way; the disc far off.
    "robots": {
        "circles": [((4.0, 3.0), 0.4)],
        "moving": [(5.5, 0.5, 0.0, 0.5, 0.2)],
        "robots": [(1.0, 2.0, 0.0, 0.6, 0.1), (1.9, 2.1, 3.0, 0.5, 0.0), (1.6, 2.9, -1.5, 0.7, 0.0)],
        "fleeing": [0, 1, 0],
        "command": (0.8, 0.7),
    },
    # Boxed in against the left edge between two circles, a fast disc coming down the corridor.
    "boxed": {
        "circles": [((0.45, 2.75), 0.4), ((0.45, 1.25), 0.4), ((1.5, 2.6), 0.3), ((1.5, 1.4), 0.3)],
        "moving": [(2.2, 2.0, -1.2, 0.0, 0.35)],
        "robots": [(0.4, 2.0, 0.0, 0.0, 0.0)],
        "command": (0.0, 0.0),
        "at_rest": True,
        "torque": True,
    },
    # At rest in a gap between circles by the edge: an escape keeps the disc out (taken, then kept).
    "escape_good": {
        "circles": [((0.9285, 2.6505), 0.2536), ((1.1114, 0.3198), 0.2787), ((1.1687, 0.6601), 0.3899),
                    ((1.075, 2.766), 0.3962)],
        "moving": [(2.5375, 0.6618, -1.0041, 0.4631, 0.3621)],
        "robots": [(0.4481, 1.6254, -0.994, 0.0, 0.0)],
        "command": (0.0, 0.0),
        "at_rest": True,
        "torque": True,
    },
    # Among circles, a disc coming from above: the first tick's blocks find nothing, the next ones do.
    "escape_none": {
        "circles": [((0.5462, 1.9395), 0.4684), ((1.1722, 2.3043), 0.2073), ((1.749, 3.4249), 0.448),
                    ((2.2367, 2.5452), 0.2737)],
        "moving": [(0.7225, 4.2238, 0.1468, -1.2565, 0.2125)],
        "robots": [(0.8754, 2.9152, 2.0451, 0.0, 0.0)],
        "command": (0.0, 0.0),
        "at_rest": True,
        "torque": True,
    },
}  # fmt: skip


@pytest.mark.parametrize("name", ["head_on", "at_rest", "robots"])
def test_compiled_matches_interpreted(engines, name):
    a = _run(engines["compiled"], _CASES[name], 6)
    b = _run(engines["interpreted"], _CASES[name], 6)
    assert any(t[0] for t in a), "the shield should act"
    for x, y in zip(a, b, strict=True):
        assert x[:3] == y[:3]
        np.testing.assert_array_equal(x[3], y[3])
        assert x[4] == y[4]


@pytest.mark.parametrize("name", ["boxed", "escape_good", "escape_none"])
def test_escape_compiled_matches_interpreted(engines, monkeypatch, name):
    """Where no single pair keeps the disc out, the two-phase escape (its plan kept over the ticks): the
    best found so far, one that keeps the disc out, and a tick whose blocks find none."""
    interpreted = engines["interpreted"][0]
    calls = []
    escape = interpreted.shield_escape

    def counted(*args):
        calls.append(1)
        return escape(*args)

    monkeypatch.setattr(interpreted, "shield_escape", counted)
    a = _run(engines["compiled"], _CASES[name], 3)
    b = _run(engines["interpreted"], _CASES[name], 3)
    assert calls, "the escape search should run"
    for x, y in zip(a, b, strict=True):
        assert x[:3] == y[:3]
        np.testing.assert_array_equal(x[3], y[3])
        assert x[4] == y[4]


def test_every_shield_knob_has_its_place_in_the_parameter_vector():
    """ShieldParams fills exactly the engine's shield_* parameters, and no knob is left behind as a
    module constant of the engine."""
    names = {n for n in layout.PARAM_NAMES if n.startswith("shield_")}
    assert set(ShieldParams().engine_values()) == names
    mod = importlib.import_module("fingerdrive.online.shield")
    knobs = ("GRID", "STEP_S", "LATER", "CLEARANCE", "FLOOR", "HOLD", "SWITCH", "BLOCKS")
    assert not [a for a in dir(mod) if a.startswith("SHIELD_") and any(k in a for k in knobs)]
