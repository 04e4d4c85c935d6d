import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fingerdrive.errors import FormatError, ParameterError
from fingerdrive.online.schemas import clearance_at, surfaces_at
from fingerdrive.planning.mapping import Workspace
from fingerdrive.world.obstacles import (
    SECTORS,
    Circle,
    MovingObstacle,
    OccupancyGrid,
    Polygon,
    World,
    load_map,
    read_pgm,
)

WS = Workspace(x_m=0.0, y_m=0.0, width_m=10.0, height_m=8.0)


def test_circle_surface_and_signed_distance():
    w = World(WS, circles=[Circle((5.0, 4.0), 1.0)])
    s, d = surfaces_at(w, np.array([[8.0, 4.0], [5.5, 4.0]]))
    assert d[:, 0].tolist() == pytest.approx([2.0, -0.5])
    assert s[0, 0].tolist() == pytest.approx([6.0, 4.0])


def test_polygon_distance_is_negative_inside_and_exact_outside():
    square = Polygon(((2.0, 2.0), (4.0, 2.0), (4.0, 4.0), (2.0, 4.0)))
    w = World(WS, polygons=[square])
    pts = np.array([[3.0, 3.0], [5.0, 3.0], [5.0, 5.0], [3.0, 1.5]])
    s, d = surfaces_at(w, pts)
    assert d[:, 0].tolist() == pytest.approx([-1.0, 1.0, math.sqrt(2), 0.5])
    assert s[2, 0].tolist() == pytest.approx([4.0, 4.0])


def test_the_workspace_edge_is_the_last_column():
    w = World(WS)
    s, d = surfaces_at(w, np.array([[1.0, 5.0], [9.5, 0.2]]))
    assert d[:, -1].tolist() == pytest.approx([1.0, 0.2])
    assert s[1, -1].tolist() == pytest.approx([9.5, 0.0])
    assert clearance_at(w, np.array([[-1.0, 4.0]]))[0] == pytest.approx(-1.0)


@given(st.floats(0.0, 100.0))
def test_looping_obstacle_stays_on_its_loop_at_its_speed(time_s):
    m = MovingObstacle(0.3, waypoints_m=((0.0, 0.0), (4.0, 0.0), (4.0, 3.0)), speed_m_s=1.5)
    p, v = m.state(time_s)
    assert np.hypot(*v) == pytest.approx(1.5)
    legs = [((0.0, 0.0), (4.0, 0.0)), ((4.0, 0.0), (4.0, 3.0)), ((4.0, 3.0), (0.0, 0.0))]
    dists = []
    for a, b in legs:
        a, b = np.array(a), np.array(b)
        lam = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0, 1)
        dists.append(np.hypot(*(a + lam * (b - a) - p)))
    assert min(dists) < 1e-9
    # One lap of 12 m takes 8 s.
    assert np.allclose(m.state(time_s + 8.0)[0], p, atol=1e-9)


def test_constant_velocity_obstacle():
    m = MovingObstacle(0.3, start_m=(1.0, 2.0), velocity_m_s=(0.5, -0.25))
    p, v = m.state(4.0)
    assert p.tolist() == [3.0, 1.0] and v.tolist() == [0.5, -0.25]


@pytest.mark.parametrize(
    "make",
    [
        lambda: Circle((0.0, 0.0), 0.0),
        lambda: Polygon(((0.0, 0.0), (1.0, 1.0), (2.0, 2.0))),
        lambda: MovingObstacle(0.3),
        lambda: MovingObstacle(
            0.3, start_m=(0, 0), velocity_m_s=(1, 0), waypoints_m=((0, 0), (1, 0)), speed_m_s=1
        ),
        lambda: MovingObstacle(0.3, waypoints_m=((1.0, 1.0), (1.0, 1.0)), speed_m_s=1.0),
    ],
)
def test_bad_obstacles_are_refused(make):
    with pytest.raises(ParameterError):
        make()


def write_map(tmp_path, pixels, *, header="P5", negate=0, extra=""):
    h, w = pixels.shape
    if header == "P5":
        data = f"P5\n# comment\n{w} {h}\n255\n".encode() + pixels.astype(np.uint8).tobytes()
    else:
        data = (f"P2\n{w} {h}\n255\n" + " ".join(str(int(v)) for v in pixels.ravel())).encode()
    (tmp_path / "m.pgm").write_bytes(data)
    yaml = tmp_path / "m.yaml"
    yaml.write_text(
        f"image: m.pgm\nresolution: 0.1\norigin: [-1.0, -2.0, 0.0]\nnegate: {negate}\n"
        f"occupied_thresh: 0.65\nfree_thresh: 0.196\n{extra}"
    )
    return yaml


@pytest.mark.parametrize("header", ["P5", "P2"])
def test_map_server_maps_load_with_their_origin_and_thresholds(tmp_path, header):
    img = np.full((20, 30), 254)
    img[0, :] = 0  # top row: a wall at the largest y
    img[10, 10] = 205  # unknown
    grid = load_map(write_map(tmp_path, img, header=header))
    ws = grid.workspace
    assert (ws.x_m, ws.y_m, ws.width_m, ws.height_m) == pytest.approx((-1.0, -2.0, 3.0, 2.0))
    assert grid.occupied[0].all() and grid.occupied[10, 10] and grid.occupied.sum() == 31
    # Cell (row 0, col 5) spans y in [-0.1, 0.0] and x in [-0.5, -0.4].
    assert grid.is_occupied(np.array([[-0.45, -0.05], [-0.45, -0.5], [5.0, 0.0]])).tolist() == [
        True,
        False,
        True,
    ]
    loose = load_map(tmp_path / "m.yaml", unknown_is_occupied=False)
    assert not loose.occupied[10, 10]


def test_negated_maps_invert(tmp_path):
    img = np.full((4, 4), 0)
    img[1, 1] = 254
    grid = load_map(write_map(tmp_path, img, negate=1))
    assert grid.occupied.sum() == 1 and grid.occupied[1, 1]


def test_grid_nearest_obstacle_per_sector_matches_brute_force():
    rng = np.random.default_rng(3)
    occ = rng.random((40, 50)) < 0.04
    grid = OccupancyGrid(occ, 0.1, (0.0, 0.0), max_range_m=1.0)
    rows, cols = np.nonzero(occ)
    centres = grid.cell_centers(rows, cols)
    pts = rng.uniform([0.5, 0.5], [4.5, 3.5], (50, 2))
    # Query at cell centres so that the one-cell resolution does not enter the comparison.
    q_rows, q_cols, _ = grid._cells(pts)
    q = grid.cell_centers(q_rows, q_cols)
    # The engine's map columns (after no circles or polygons): one per sector, then the edge.
    surface, dist = surfaces_at(World(grid.workspace, grid=grid), q)
    assert surface.shape == (50, SECTORS + 1, 2)
    dist = dist[:, :SECTORS]
    for i in range(len(q)):
        if occ[q_rows[i], q_cols[i]]:
            assert (dist[i] < 0).all()
            continue
        diff = centres - q[i]
        d = np.hypot(*diff.T)
        sector = (
            np.floor((np.arctan2(diff[:, 1], diff[:, 0]) + np.pi) / (2 * np.pi) * SECTORS).astype(int)
            % SECTORS
        )
        for k in range(SECTORS):
            in_k = d[(sector == k) & (d <= 1.0)]
            if in_k.size:
                assert dist[i, k] == pytest.approx(in_k.min() - 0.05, abs=1e-9)
            else:
                assert dist[i, k] == np.inf or dist[i, k] >= 1.0 - 0.05 - 1e-9


@pytest.mark.parametrize(
    ("yaml", "match"),
    [
        ("image: m.pgm\nresolution: 0.1\n", "origin"),
        ("image: m.pgm\nresolution: -1\norigin: [0, 0, 0]\n", "resolution"),
        ("image: m.png\nresolution: 0.1\norigin: [0, 0, 0]\n", "PGM"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, 0]\n", "origin"),
        ("image: m.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nmode: fuzzy\n", "mode"),
        ("no colon here\n", "key: value"),
    ],
)
def test_bad_map_files_name_the_problem(tmp_path, yaml, match):
    (tmp_path / "m.pgm").write_bytes(b"P5\n2 2\n255\n\x00\x00\x00\x00")
    (tmp_path / "m.yaml").write_text(yaml)
    with pytest.raises(FormatError, match=match):
        load_map(tmp_path / "m.yaml")


def test_truncated_pgm_is_refused(tmp_path):
    (tmp_path / "m.pgm").write_bytes(b"P5\n20 20\n255\n\x00\x00")
    with pytest.raises(FormatError, match="pixels"):
        read_pgm(tmp_path / "m.pgm")


def test_missing_map_file(tmp_path):
    with pytest.raises(FormatError, match="cannot read"):
        load_map(tmp_path / "nope.yaml")


def test_hundreds_of_obstacles_give_a_column_each():
    rng = np.random.default_rng(0)
    circles = [Circle(tuple(c), 0.1) for c in rng.uniform(1, 7, (300, 2))]
    w = World(WS, circles=circles)
    s, d = surfaces_at(w, rng.uniform(0, 8, (40, 2)))
    assert s.shape == (40, 301, 2) and d.shape == (40, 301)
