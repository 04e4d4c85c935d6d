import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from fingerdrive.errors import ParameterError
from fingerdrive.planning.mapping import Mapping, Workspace

WS = Workspace(x_m=-2.0, y_m=1.0, width_m=20.0, height_m=8.0)
fractions = arrays(np.float64, st.tuples(st.integers(1, 30), st.just(2)), elements=st.floats(0, 1))


def warped() -> Mapping:
    m = Mapping.identity_grid(WS, 3, 2, pad_aspect=1.5)
    gm = m.grid_m.copy()
    gm[1, 1] += [2.0, 0.5]  # the left room gets more pad area
    gm[1, 2] += [1.0, -0.5]
    return Mapping(
        workspace=WS, pad_aspect=1.5, mode="topological", grid_u=m.grid_u, grid_v=m.grid_v, grid_m=gm
    )


def test_stretch_corners():
    m = Mapping(workspace=WS, pad_aspect=1.5)
    out = m.to_workspace(np.array([[0, 0], [1, 1], [0.5, 0.5]]))
    assert out.tolist() == [[-2.0, 1.0], [18.0, 9.0], [8.0, 5.0]]


def test_uniform_keeps_shape_and_centres():
    m = Mapping(workspace=WS, pad_aspect=1.5, mode="uniform")
    # 20 x 8 workspace on a 1.5:1 pad: width binds, so the image is letterboxed vertically.
    origin, size = m._uniform_frame()
    assert size[0] == pytest.approx(1.0)
    assert size[1] == pytest.approx((8 / 20) * 1.5)
    a, b = (
        m.to_workspace(np.array([[0.2, 0.5], [0.3, 0.5]])),
        m.to_workspace(np.array([[0.2, 0.5], [0.2, 0.5 + 0.1 * 1.5]])),
    )
    assert np.hypot(*(a[1] - a[0])) == pytest.approx(np.hypot(*(b[1] - b[0])))
    # Outside the image of the workspace: clipped onto its edge.
    assert m.to_workspace(np.array([[0.5, 0.0]]))[0, 1] == pytest.approx(WS.y_m)


def test_identity_grid_equals_stretch():
    uv = np.random.default_rng(3).random((50, 2))
    g = Mapping.identity_grid(WS, 4, 3)
    s = Mapping(workspace=WS, pad_aspect=1.5)
    assert np.allclose(g.to_workspace(uv), s.to_workspace(uv))


@given(fractions, st.sampled_from(["stretch", "uniform", "topological"]))
def test_round_trip(uv, mode):
    m = warped() if mode == "topological" else Mapping(workspace=WS, pad_aspect=1.5, mode=mode)
    xy = m.to_workspace(uv)
    assert WS.contains(xy, margin_m=-1e-9).all()
    back = m.to_workspace(m.to_pad(xy))
    assert np.allclose(back, xy, atol=1e-7)
    if mode != "uniform":
        assert np.allclose(m.to_pad(xy), uv, atol=1e-7)


def test_topological_keeps_order_along_a_line():
    m = warped()
    u = np.linspace(0, 1, 200)
    xy = m.to_workspace(np.c_[u, np.full_like(u, 0.5)])
    assert (np.diff(xy[:, 0]) > 0).all()


def test_folded_grid_is_refused():
    m = Mapping.identity_grid(WS, 2, 2)
    gm = m.grid_m.copy()
    gm[1, 1] = gm[0, 0] - 1.0
    with pytest.raises(ParameterError, match="folds"):
        Mapping(workspace=WS, mode="topological", grid_u=m.grid_u, grid_v=m.grid_v, grid_m=gm)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"mode": "topological"},
        {"mode": "warp"},
        {"mode": "topological", "grid_u": [0, 0.5], "grid_v": [0, 1], "grid_m": np.zeros((2, 2, 2))},
        {"mode": "topological", "grid_u": [0, 1], "grid_v": [0, 1], "grid_m": np.zeros((3, 2, 2))},
        {"mode": "topological", "grid_u": [0, 1], "grid_v": [0, 1], "grid_m": [["x"]]},
    ],
)
def test_bad_mapping(kwargs):
    with pytest.raises(ParameterError):
        Mapping(workspace=WS, **kwargs)


def test_bad_workspace():
    with pytest.raises(ParameterError, match=r"workspace.width_m must be > 0 m, got -1"):
        Workspace(width_m=-1)
