"""The on-line motor schemas (fingerdrive.online.schemas): compiled and interpreted agree, the static
columns are the geometry, and the schemas follow their rules."""

import importlib
import importlib.util
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hst

from fingerdrive.online import layout as lay
from fingerdrive.online import schema_params as ms
from fingerdrive.planning.mapping import Workspace
from fingerdrive.world.obstacles import Circle, Polygon, World
from online_interpreted import interpreted as online_interpreted

_TOL = 1e-12


def _engines():
    """(schemas, scene) compiled and interpreted: the interpreted schemas sees the interpreted scene and
    reference."""
    compiled = importlib.import_module("fingerdrive.online.schemas")
    scene_c = importlib.import_module("fingerdrive.online.scene")
    interpreted, deps = online_interpreted("schemas", "scene", "reference", "curve")
    scene_i = deps["scene"]
    return {"compiled": (compiled, scene_c), "interpreted": (interpreted, scene_i)}


@pytest.fixture(scope="module")
def engines():
    if not importlib.import_module("fingerdrive.online.schemas").__file__.endswith((".so", ".pyd")):
        pytest.skip("fingerdrive.online.schemas is not compiled")
    return _engines()


def _params(**over: float) -> np.ndarray:
    sp = ms.SchemaParams()
    par = np.zeros(lay.P_COUNT)
    values = {
        "P_DT": 0.005,
        "P_HEADING_TIME": 0.3,
        "P_OBSTACLE_BRAKE": 1.0,
        "P_CREEP": 0.1,
        "P_PATH_GAIN": sp.path_gain,
        "P_OBSTACLE_GAIN": sp.obstacle_gain,
        "P_INFLUENCE": sp.influence_m,
        "P_SWIRL": 1.0,
        "P_WALL_INFLUENCE": sp.wall_influence_m,
        "P_MAP_INFLUENCE": sp.map_influence_m,
        "P_DODGE_GAIN": sp.dodge_gain,
        "P_DODGE_RANGE": sp.dodge_range_m,
        "P_HORIZON": sp.horizon_s,
        "P_MIN_TIME": sp.min_time_s,
        "P_DODGE_MARGIN": sp.dodge_margin_m,
        "P_REPEL_ZONE": 0.0,
        "P_DODGE_TAPER": sp.dodge_taper_m,
        "P_BLOCKED_STANDOFF": 0.3,
    }
    values.update(over)
    for name, v in values.items():
        par[getattr(lay, name)] = v
    return par


_WORLD = World(
    workspace=Workspace(x_m=0.0, y_m=0.0, width_m=6.0, height_m=4.0),
    circles=[Circle((2.0, 2.0), 0.5)],
    polygons=[Polygon(((4.0, 1.0), (5.0, 1.0), (5.0, 2.0), (4.0, 2.0)))],
)
_POINTS = [(1.2, 2.1), (2.1, 2.2), (4.5, 1.5), (3.9, 2.4), (5.8, 0.3), (2.0, 2.0), (0.2, 3.9)]
# A synthetic occupancy grid: 2 rows, 3 columns of 1 m cells, one sector of one cell empty.
_GRID_META = np.array([2.0, 3.0, 1.0, 0.0, 0.0, 1.0])


def _grid():
    rng = np.random.default_rng(7)
    nearest = rng.uniform(0.0, 3.0, (2, 3, 8, 2))
    dist = rng.uniform(0.1, 2.0, (2, 3, 8))
    dist[1, 2, 3] = np.inf
    return nearest, dist


def _scene_world(scene, grid: bool, moving=None):
    moving = np.zeros((0, 5)) if moving is None else moving
    k = _WORLD.kernel_arrays()
    if grid:
        nearest, dist = _grid()
        return scene.World(k.circles, k.edges, k.n_polygons, nearest, dist, _GRID_META, moving, (0, 0, 6, 4))
    return scene.World(
        k.circles, k.edges, k.n_polygons, k.grid_nearest, k.grid_distance, k.grid_meta, moving, (0, 0, 6, 4)
    )


def _surfaces(engine, grid: bool, par):
    schemas, scene = engine
    w = _scene_world(scene, grid)
    st = scene.Statics(w.n_static, np.zeros(0))
    rows = []
    for px, py in _POINTS:
        schemas.static_surfaces(w, par, px, py, st)
        rows.append(
            (
                np.asarray(st.surf).copy(),
                np.asarray(st.dist).copy(),
                np.asarray(st.influence).copy(),
                np.asarray(st.object).copy(),
            )
        )
    return rows


@pytest.mark.parametrize("grid", [False, True])
def test_static_surfaces_compiled_matches_interpreted(engines, grid):
    par = _params()
    for a, b in zip(
        _surfaces(engines["compiled"], grid, par), _surfaces(engines["interpreted"], grid, par), strict=True
    ):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


def _box_distance(px: float, py: float) -> float:
    """Signed distance to the square [4, 5] x [1, 2] (the box's distance function, < 0 inside)."""
    qx, qy = abs(px - 4.5) - 0.5, abs(py - 1.5) - 0.5
    return math.hypot(max(qx, 0.0), max(qy, 0.0)) + min(max(qx, qy), 0.0)


def test_static_surfaces_are_the_geometry(engines):
    """Each column is the exact distance to its obstacle: the circle's, the square's (its distance
    function, negative inside), the workspace edge's; each surface point lies on its obstacle at that
    distance. The circle and the square are objects swirled round, with the obstacles' influence; the
    edge is not, with the wall's."""
    par = _params()
    for name in engines:
        for (px, py), (s, d, inf, obj) in zip(_POINTS, _surfaces(engines[name], False, par), strict=True):
            expected = [
                math.hypot(px - 2.0, py - 2.0) - 0.5,
                _box_distance(px, py),
                min(px, py, 6.0 - px, 4.0 - py),
            ]
            np.testing.assert_allclose(d, expected, atol=1e-12)
            assert math.hypot(s[0] - 2.0, s[1] - 2.0) == pytest.approx(0.5, abs=1e-12)
            assert _box_distance(s[2], s[3]) == pytest.approx(0.0, abs=1e-12)
            for k in range(3):
                assert math.dist((px, py), s[2 * k : 2 * k + 2]) == pytest.approx(abs(expected[k]), abs=1e-12)
            np.testing.assert_array_equal(inf, [par[lay.P_INFLUENCE]] * 2 + [par[lay.P_WALL_INFLUENCE]])
            np.testing.assert_array_equal(obj, [1, 1, 0])


def _avoid_statics(engine, par, px, py, margin, swirl, sensed=None, plan=None, grid=True):
    schemas, scene = engine
    w = _scene_world(scene, grid)
    st = scene.Statics(w.n_static, np.zeros(0) if sensed is None else sensed)
    if sensed is not None:
        st.sensed_to = len(sensed) // 3
    acc = schemas.Avoid()
    ux, uy = 0.6, 0.8
    if plan is not None:
        # The planned path: straight segments through the points given (one point: a path of none).
        q = np.array([plan] if isinstance(plan[0], float) else plan, dtype=float)
        q = np.vstack([q, q[-1:]]) if len(q) == 1 else q
        st.path = np.concatenate([np.linspace(a, b, 4).ravel() for a, b in itertools.pairwise(q)])
        st.path_o, st.path_k, st.path_t, st.path_last = 0, 0, 0.0, len(q) - 2
    schemas.avoid_statics(
        acc, w, st, par, px, py, margin, swirl, ux, uy, 0.8, -0.6, par[lay.P_OBSTACLE_BRAKE], plan is not None
    )  # fmt: skip
    return acc.vx, acc.vy, acc.strongest, acc.stop


def test_avoid_statics_compiled_matches_interpreted(engines):
    par = _params()
    sensed = np.array([1.5, 1.0, 0.2, 2.8, 1.2, 0.3])
    for px, py in _POINTS:
        for swirl in (False, True):
            for plan in (None, (px - 0.2, py + 0.1), (px, py), [(px, py), (px + 0.3, py - 0.2)]):
                a = _avoid_statics(engines["compiled"], par, px, py, 0.32, swirl, sensed, plan)
                b = _avoid_statics(engines["interpreted"], par, px, py, 0.32, swirl, sensed, plan)
                assert a == b


@settings(max_examples=200, deadline=None)
@given(
    S=hst.floats(0.5, 3.0),
    planned=hst.floats(-1.0, 4.0),
    margin=hst.floats(0.0, 0.45),
)
def test_an_obstacle_the_path_clears_acts_only_nearer_than_the_path(S, planned, margin):
    """planned_influence: the whole sphere where the path comes PLANNED_BLEND_M within the margin, the
    path's own clearance (no more than the sphere, no less than the margin and PLANNED_BLEND_M) where
    it keeps the margin, continuous and never below the margin in between."""
    from fingerdrive.online import schemas

    blend = schemas.PLANNED_BLEND_M
    got = schemas.planned_influence(S, planned, margin)
    assert margin < got <= S
    if planned <= margin - blend:
        assert got == S
    elif planned >= margin:
        assert got == pytest.approx(min(S, max(planned, margin + blend)))
    eps = 1e-7
    assert abs(schemas.planned_influence(S, planned + eps, margin) - got) <= (S / blend + 1.0) * 2 * eps


def test_a_robot_on_a_path_that_clears_the_circle_is_not_pushed_off_it(engines):
    """The circle of radius 0.5 at (2, 2): a robot 0.6 m from its surface, on a path that passes as far,
    feels neither push nor swirl; 0.1 m nearer than the path, the push is the paper's slope times
    0.1 m; braking looks as far as without a path; a path through the circle, where the robot is or
    a little ahead, changes nothing."""
    par = _params(P_OBSTACLE_BRAKE=0.0, P_WALL_INFLUENCE=0.01)
    gain, S, margin = par[lay.P_OBSTACLE_GAIN], par[lay.P_INFLUENCE], 0.32
    on = (2.0, 3.1)
    for name in engines:
        vx, vy, strongest, _ = _avoid_statics(engines[name], par, *on, margin, True, plan=on, grid=False)
        assert (vx, vy, strongest) == (0.0, 0.0, 0.0)
        vx, vy, strongest, _ = _avoid_statics(
            engines[name], par, 2.0, 3.0, margin, False, plan=on, grid=False
        )
        assert strongest == pytest.approx(gain * 0.1 / (S - margin))
        assert (vx, vy) == pytest.approx((0.0, strongest))
        paper = _avoid_statics(engines[name], par, *on, margin, True, grid=False)
        assert paper[2] == pytest.approx(gain * (S - 0.6) / (S - margin))
        through = _avoid_statics(engines[name], par, *on, margin, True, plan=(2.0, 2.3), grid=False)
        assert through == paper
        # Clear where the robot is, but running into the circle a little ahead: not gone round.
        later = _avoid_statics(engines[name], par, *on, margin, True, plan=[on, (2.0, 2.6)], grid=False)
        assert later == paper
    braking = _params(P_OBSTACLE_BRAKE=1.0, P_WALL_INFLUENCE=0.01)
    for name in engines:
        stop = _avoid_statics(engines[name], braking, 2.0, 3.0, margin, False, plan=on, grid=False)[3]
        assert stop == _avoid_statics(engines[name], braking, 2.0, 3.0, margin, False, grid=False)[3]
        assert math.isfinite(stop)


def _arkin(px, py, sx, sy, d, S, margin, gain, hux=None, huy=None, swirl=False):
    """Arkin's avoid for one surface, written out from the rule: away from the surface (out through it
    if inside, d < 0), 0 beyond S, growing linearly to the gain at the margin, 1e3 times the gain
    within; plus, for an object ahead of the heading unit, a swirl round it on the robot's side (left
    on a tie) of min(magnitude, gain) times how far ahead it lies. (vx, vy, magnitude)."""
    a = np.array([px - sx, py - sy])
    n = np.hypot(*a)
    u = a / n if n > 0 else np.zeros(2)
    if d < 0:
        u = -u
    mag = 0.0 if d > S else (gain * (S - d) / (S - margin) if d > margin else 1e3 * gain)
    v = mag * u
    if hux is not None and swirl:
        ahead = -(u[0] * hux + u[1] * huy)
        side = 1.0 if u[0] * huy - u[1] * hux > 0 else -1.0
        v = v + min(mag, gain) * min(max(ahead, 0.0), 1.0) * side * np.array([-u[1], u[0]])
    return float(v[0]), float(v[1]), mag


def test_avoid_statics_follows_the_rule_over_every_column(engines):
    """Without a grid, the summed vector and the strongest magnitude are Arkin's avoid over
    the engine's static columns, swirled round the objects (not the walls)."""
    par = _params(P_OBSTACLE_BRAKE=0.0)
    columns = _surfaces(engines["compiled"], False, par)
    acted = 0
    for n, (px, py) in enumerate(_POINTS):
        parts = [
            _arkin(px, py, *surf[2 * m : 2 * m + 2], dist[m], influence[m], 0.32, par[lay.P_OBSTACLE_GAIN], 0.6,
                   0.8, bool(is_object[m]))
            for surf, dist, influence, is_object in [columns[n]]
            for m in range(len(influence))
        ]  # fmt: skip
        expected = (sum(p[0] for p in parts), sum(p[1] for p in parts), max(p[2] for p in parts))
        acted += expected[2] > 0
        for name in engines:
            schemas, scene = engines[name]
            w = _scene_world(scene, False)
            st = scene.Statics(w.n_static, np.zeros(0))
            acc = schemas.Avoid()
            schemas.avoid_statics(acc, w, st, par, px, py, 0.32, True, 0.6, 0.8, 0.6, 0.8, 0.0, False)
            assert acc.vx == pytest.approx(expected[0], abs=1e-9)
            assert acc.vy == pytest.approx(expected[1], abs=1e-9)
            assert acc.strongest == pytest.approx(expected[2], abs=_TOL)
            assert acc.stop == np.inf
    assert acted >= 3


_AVOID_CASES = [
    # px, py, sx, sy, distance, S, margin, gain, has_unit, hux, huy, swirl, rhx, rhy, brake
    (0.0, 0.0, 0.5, 0.1, 0.51, 1.2, 0.32, 1.2, True, 1.0, 0.0, True, 1.0, 0.0, 1.0),
    (0.0, 0.0, 0.5, -0.1, 0.2, 1.2, 0.32, 1.2, True, 1.0, 0.0, True, 0.8, 0.6, 1.0),
    (0.0, 0.0, 0.3, 0.0, -0.1, 1.2, 0.32, 1.2, True, 0.0, 1.0, True, 1.0, 0.0, 0.5),
    (0.0, 0.0, 2.0, 0.0, 2.0, 1.2, 0.32, 1.2, True, 1.0, 0.0, True, 1.0, 0.0, 1.0),
    (1.0, 1.0, 1.0, 1.0, 0.0, 1.2, 0.32, 1.2, False, 0.0, 0.0, False, 1.0, 0.0, 0.0),
    (0.0, 0.0, -0.4, 0.4, 0.6, 0.5, 0.32, 0.0, True, -1.0, 0.0, False, -1.0, 0.0, 2.0),
]


def test_avoid_one(engines):
    results = {}
    for name, (schemas, _) in engines.items():
        acc = schemas.Avoid()
        out = []
        for case in _AVOID_CASES:
            schemas.avoid_one(acc, *case)
            out.append((acc.vx, acc.vy, acc.strongest, acc.stop))
        results[name] = out
    assert results["compiled"] == results["interpreted"]
    # One case at a time against the rule (without braking; swirl only with a unit).
    schemas = engines["compiled"][0]
    for px, py, sx, sy, d, S, margin, gain, has_unit, hux, huy, swirl, *_ in _AVOID_CASES:
        acc = schemas.Avoid()
        schemas.avoid_one(acc, px, py, sx, sy, d, S, margin, gain, has_unit, hux, huy, swirl, 0.0, 0.0, 0.0)
        vx, vy, mag = _arkin(px, py, sx, sy, d, S, margin, gain, *((hux, huy) if has_unit else ()), swirl)
        assert (acc.vx, acc.vy) == pytest.approx((vx, vy), abs=_TOL)
        assert acc.strongest == pytest.approx(mag, abs=_TOL)


_DODGE_CASES = [
    # robot p, v, r; obstacle o, v, r; path unit
    ((0.0, 0.0), (0.5, 0.0), 0.22, (2.0, 0.02), (-0.8, 0.0), 0.3, (1.0, 0.0)),  # head-on
    ((0.0, 0.0), (0.5, 0.0), 0.22, (2.0, -0.3), (-0.8, 0.0), 0.3, (1.0, 0.0)),  # offset
    ((0.0, 0.0), (0.5, 0.0), 0.22, (1.5, -1.2), (0.0, 1.0), 0.3, (1.0, 0.0)),  # crossing
    ((0.0, 0.0), (0.5, 0.0), 0.22, (1.0, 0.6), (0.0, 0.0), 0.3, (1.0, 0.0)),  # still, taper
    ((0.0, 0.0), (0.5, 0.0), 0.22, (-2.0, 0.0), (-0.8, 0.0), 0.3, (1.0, 0.0)),  # receding
    ((0.0, 0.0), (0.5, 0.0), 0.22, (5.0, 0.0), (-0.8, 0.0), 0.3, (1.0, 0.0)),  # out of range
    ((0.0, 0.0), (0.0, 0.0), 0.22, (0.6, 0.0), (-1.0, 0.0), 0.3, (0.0, 1.0)),  # urgent
]


def _closest(p, v, o, vo):
    """The time of closest approach of two discs on their velocities, and the distance then."""
    r, w = np.subtract(o, p), np.subtract(vo, v)
    t = -float(r @ w) / float(w @ w) if w @ w > 1e-9 else 0.0
    return t, float(np.hypot(*(r + w * t)))


@pytest.mark.parametrize("repel", [0.0, 1.0])
def test_dodge_one(engines, repel):
    """The dodge is active where the closest approach lies ahead within the horizon, in range and
    nearer than the zone plus the taper; its push is gain x urgency x fade, sideways off the disc's
    path (sidestep) or away from where the robot will be then (repel_zone), added to (vx, vy)."""
    par = _params(P_REPEL_ZONE=repel)
    active = 0
    for p, v, r, o, vo, ro, up in _DODGE_CASES:
        got = [
            schemas.dodge_one(0.1, -0.2, *p, *v, r, *o, *vo, ro, *up, par, 0.32)
            for schemas, _ in engines.values()
        ]
        assert got[0] == got[1]
        t_star, vx, vy = got[0]
        push = np.array([vx - 0.1, vy + 0.2])
        t, d_star = _closest(p, v, o, vo)
        zone = r + ro + par[lay.P_DODGE_MARGIN]
        taper = par[lay.P_DODGE_TAPER]
        horizon, min_time = par[lay.P_HORIZON], par[lay.P_MIN_TIME]
        if not (
            0 < t <= horizon
            and d_star <= zone + taper
            and np.hypot(*np.subtract(o, p)) <= par[lay.P_DODGE_RANGE]
        ):
            assert t_star == np.inf and push.tolist() == [0.0, 0.0]
            continue
        active += 1
        assert t_star == pytest.approx(t, abs=_TOL)
        fade = 1.0 if d_star <= zone else (zone + taper - d_star) / taper
        urgency = 1.0 if t < min_time else (horizon - t) / (horizon - min_time)
        if repel:
            away = -np.asarray(v) * t
            assert push @ away >= 0.0
            continue
        assert np.hypot(*push) == pytest.approx(par[lay.P_DODGE_GAIN] * urgency * fade, abs=1e-9)
        b = np.asarray(vo) if np.hypot(*vo) > 1e-6 else np.subtract(vo, v)
        assert abs(push @ b) <= 1e-9, "perpendicular to the disc's path"
    assert active >= 3


_YIELD_CASES = [
    # robot p, heading, r; obstacle o, v, r; vmax
    ((0.0, 0.0), (1.0, 0.0), 0.22, (1.5, -1.5), (0.0, 1.0), 0.3, 0.6),  # crossing ahead: yield
    ((0.0, 0.0), (1.0, 0.0), 0.22, (1.0, -2.0), (0.0, 1.2), 0.3, 0.6),
    ((0.0, 0.0), (1.0, 0.0), 0.22, (2.0, 0.0), (-1.0, 0.0), 0.3, 0.6),  # head-on: no
    ((0.0, 0.0), (1.0, 0.0), 0.22, (0.3, 0.0), (0.0, 1.0), 0.3, 0.6),  # inside the zone: no
    ((0.0, 0.0), (0.0, 1.0), 0.22, (-1.5, 1.2), (1.0, 0.0), 0.3, 0.6),
    ((0.0, 0.0), (1.0, 0.0), 0.22, (0.8, -0.9), (0.0, 1.5), 0.3, 0.6),  # near the floor
]


def _closest_within_horizon(speed, p, h, o, vo, horizon_s=2.0):
    t = np.linspace(0.0, horizon_s, 20001)[:, None]
    gap = np.asarray(o) + np.asarray(vo) * t - (np.asarray(p) + np.asarray(h) * speed * t)
    return float(np.hypot(*gap.T).min())


def test_follow_one(engines):
    """A disc ahead, its zone across the heading, moving away along it, is followed at the speed that
    closes the gap to its zone in FOLLOW_GAP_S; at its zone, at its own speed; the others not."""
    zone, reach = 0.62, 4.0
    cases = {
        "ahead, away": ((2.0, 0.1), (0.5, 0.2)),
        "at the zone": ((0.6, 0.0), (0.3, 0.0)),
        "behind": ((-2.0, 0.0), (0.5, 0.0)),
        "coming": ((2.0, 0.0), (-0.5, 0.0)),
        "beside": ((2.0, 0.7), (0.5, 0.0)),
        "beyond reach": ((4.5, 0.0), (0.5, 0.0)),
    }
    got = {}
    for name, (r, vo) in cases.items():
        both = [schemas.follow_one(*r, 1.0, 0.0, zone, *vo, reach) for schemas, _ in engines.values()]
        assert both[0] == both[1], name
        got[name] = both[0]
    gap = 2.0 - math.sqrt(zone**2 - 0.1**2)
    assert got["ahead, away"] == pytest.approx(0.5 + gap / engines["interpreted"][0].FOLLOW_GAP_S)
    assert got["at the zone"] == pytest.approx(0.3)
    assert all(got[k] == np.inf for k in ("behind", "coming", "beside", "beyond reach"))


def test_yield_one(engines):
    """A yielded-to disc would enter the zone within the horizon at V_max; the limit is the fastest
    speed that keeps it out (to bisection accuracy) or the 0.01 m/s crawl; the others are not yielded
    to (INFINITY)."""
    par = _params()
    yielded = 0
    for p, h, r, o, vo, ro, vmax in _YIELD_CASES:
        got = [schemas.yield_one(*p, *h, r, *o, *vo, ro, vmax, par) for schemas, _ in engines.values()]
        assert got[0] == got[1]
        limit = got[0]
        zone = r + ro + par[lay.P_DODGE_MARGIN]
        if not np.isfinite(limit):
            continue
        yielded += 1
        assert _closest_within_horizon(vmax, p, h, o, vo) < zone
        assert 0.01 <= limit < vmax
        if limit > 0.01:
            assert _closest_within_horizon(limit, p, h, o, vo) >= zone - 1e-3
            assert _closest_within_horizon(min(limit + 1e-3, vmax), p, h, o, vo) < zone + 1e-3
        else:
            assert _closest_within_horizon(0.0, p, h, o, vo) >= zone - 1e-6
    assert yielded >= 2
    # Head-on and inside the zone are not yielded to.
    schemas = engines["compiled"][0]
    for k in (2, 3):
        p, h, r, o, vo, ro, vmax = _YIELD_CASES[k]
        assert schemas.yield_one(*p, *h, r, *o, *vo, ro, vmax, par) == np.inf


# A small fleet for the meeting, the dodge at rest and the back-off: robots as (x, y, vx, vy, r).
_ROBOTS = np.array(
    [
        [3.0, 2.6, 0.0, 0.0, 0.22],
        [3.4, 2.7, 0.3, -0.1, 0.22],
        [2.6, 3.1, -0.2, 0.2, 0.22],
        [3.2, 2.0, 0.0, 0.4, 0.22],
        [5.5, 3.5, 0.1, 0.0, 0.22],
    ]
)
_MOVING = np.array([[3.0, 1.3, 0.0, 0.9, 0.3], [4.6, 2.8, -0.8, -0.1, 0.25]])


def _neighbours(scene, i):
    x, y, vx, vy, r = (np.ascontiguousarray(_ROBOTS[:, k]) for k in range(5))
    g = scene.Grid()
    g.build(x, y, len(x), 3.0)
    nb = scene.Neighbours(
        g, x, y, vx, vy, r, np.zeros(len(x), dtype=np.uint8), False, np.ones(len(x), dtype=np.uint8)
    )
    nb.i = i
    return nb


def _meet(engine, yields, at_rest, swirl):
    schemas, scene = engine
    w = _scene_world(scene, False, _MOVING)
    par = _params()
    out = []
    for i in range(len(_ROBOTS)):
        m = schemas.Meeting()
        m.acc = schemas.Avoid()
        m.px, m.py, m.vx, m.vy, m.radius = _ROBOTS[i]
        m.hx, m.hy = 0.8, 0.6
        m.upx, m.upy = 1.0, 0.0
        m.has_swirl, m.sux, m.suy = swirl, 1.0, 0.0
        m.par = par
        m.vmax, m.margin, m.brake = 0.6, 0.32, 1.0
        m.yields, m.at_rest = yields, at_rest
        schemas.meet_all(m, w.moving, w.n_moving, _neighbours(scene, i))
        out.append((m.acc.vx, m.acc.vy, m.acc.strongest, m.acc.stop, m.dvx, m.dvy, m.soonest, m.yield_limit))
    return out


@pytest.mark.parametrize(
    ("yields", "at_rest", "swirl"), [(True, False, True), (False, False, False), (False, True, False)]
)
def test_meet_all_compiled_matches_interpreted(engines, yields, at_rest, swirl):
    a = _meet(engines["compiled"], yields, at_rest, swirl)
    assert a == _meet(engines["interpreted"], yields, at_rest, swirl)
    assert any(np.isfinite(row[6]) for row in a)


def _at_rest(engine, brake):
    schemas, scene = engine
    w = _scene_world(scene, False, _MOVING)
    par = _params(P_OBSTACLE_BRAKE=brake)
    robots = np.zeros(2 * lay.R_COUNT)
    robots[lay.R_COUNT + lay.R_TRACK] = 0.33
    robots[lay.R_COUNT + lay.R_BODY] = 0.44
    robots[lay.R_COUNT + lay.R_AMAX] = 1.5
    meet = schemas.Meeting()
    meet.acc = schemas.Avoid()
    behind = schemas.Avoid()
    out = []
    for i in range(len(_ROBOTS)):
        x, y, vx, vy, r = _ROBOTS[i]
        nb = _neighbours(scene, i)
        st = scene.Statics(w.n_static, np.array([x + 0.5, y, 0.1]))
        st.sensed_to = 1
        for psi in (0.0, 1.2, 2.9, -2.0):
            h = (np.cos(psi), np.sin(psi))
            vr_vl = schemas.dodge_at_rest(
                0.0,
                0.0,
                w,
                st,
                nb,
                par,
                robots,
                lay.R_COUNT,
                x,
                y,
                *h,
                vx,
                vy,
                0.32,
                0.6,
                brake,
                psi,
                0.005,
                meet,
            )
            speed = schemas.back_off(w, st, nb, par, x, y, *h, r, 0.6, 0.32, brake, behind)
            out.append((*vr_vl, speed))
    return out


@pytest.mark.parametrize("brake", [0.0, 1.0])
def test_at_rest_compiled_matches_interpreted(engines, brake):
    a = _at_rest(engines["compiled"], brake)
    assert a == _at_rest(engines["interpreted"], brake)
    assert any(row[0] != 0.0 or row[1] != 0.0 for row in a)
    assert any(row[2] > 0.0 for row in a)
