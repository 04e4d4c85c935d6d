"""Touch space to workspace (paper Sec. II.A, spec §2): scaling or topological mapping, and back.

Input is pad fractions ``(u, v)`` in ``[0, 1]²`` with ``v`` up (see :meth:`Stroke.pad_fractions`); output
is workspace metres in the ``map`` frame (REP 103: x forward/east, y left/north). The inverse maps the
workspace back onto the pad, to draw robots and obstacles under the finger.

Three modes:

* ``stretch`` — each axis scaled on its own to fill the workspace rectangle (circles become ellipses
  when the aspect ratios differ, which the paper notes they do);
* ``uniform`` — one scale for both axes, the workspace centred on the pad (letterbox); pad points
  outside the workspace's image are clipped onto its edge;
* ``topological`` — a rubber sheet: a grid of pad cells, each mapped bilinearly onto a quadrilateral of
  the workspace (rooms of different real size can get equal pad area). The identity grid is ``stretch``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from fingerdrive import _check
from fingerdrive._check import FloatArray
from fingerdrive.errors import ParameterError

__all__ = ["Mapping", "MappingMode", "Workspace"]

MappingMode = Literal["stretch", "uniform", "topological"]
_MODES: tuple[str, ...] = ("stretch", "uniform", "topological")


@dataclass(frozen=True, kw_only=True)
class Workspace:
    """The axis-aligned rectangle the robots operate in, ``map`` frame.

    Attributes:
        x_m, y_m: Lower-left corner, m.
        width_m, height_m: Extent along x and y, m.
    """

    x_m: float = 0.0
    y_m: float = 0.0
    width_m: float = 15.0
    height_m: float = 10.0

    def __post_init__(self) -> None:
        _check.finite("workspace.x_m", self.x_m, "m")
        _check.finite("workspace.y_m", self.y_m, "m")
        _check.positive("workspace.width_m", self.width_m, "m")
        _check.positive("workspace.height_m", self.height_m, "m")

    @property
    def lower(self) -> FloatArray:
        return np.array([self.x_m, self.y_m])

    @property
    def size(self) -> FloatArray:
        return np.array([self.width_m, self.height_m])

    def contains(self, points: FloatArray, margin_m: float = 0.0) -> np.ndarray:
        """Which points lie inside the rectangle shrunk by ``margin_m`` on every side."""
        p = np.asarray(points, dtype=np.float64)
        lo = self.lower + margin_m
        hi = self.lower + self.size - margin_m
        return np.asarray(((p >= lo) & (p <= hi)).all(axis=-1))

    def clip(self, points: FloatArray) -> FloatArray:
        return np.clip(points, self.lower, self.lower + self.size)


@dataclass(frozen=True, kw_only=True, eq=False)
class Mapping:
    """A pad-to-workspace mapping.

    Attributes:
        workspace: Target rectangle.
        pad_aspect: Pad width over height (``uniform`` needs it to keep shapes).
        mode: ``stretch``, ``uniform`` or ``topological``.
        grid_u, grid_v: ``topological`` only: increasing pad-fraction breakpoints from 0 to 1 along u
            and v (``m + 1`` and ``n + 1`` values for ``m x n`` cells).
        grid_m: ``topological`` only: ``(n + 1, m + 1, 2)`` workspace points, m, that the pad grid
            corners map to (row ``j`` is ``v = grid_v[j]``). Every cell must stay a convex,
            counter-clockwise quadrilateral, so the sheet does not fold.
    """

    workspace: Workspace
    pad_aspect: float = 1.5
    mode: MappingMode = "stretch"
    grid_u: FloatArray | None = field(default=None)
    grid_v: FloatArray | None = field(default=None)
    grid_m: FloatArray | None = field(default=None)

    def __post_init__(self) -> None:
        _check.positive("pad_aspect", self.pad_aspect)
        _check.one_of("mode", self.mode, _MODES)
        if self.mode != "topological":
            if self.grid_m is not None:
                raise ParameterError(f"grid_m is only used with mode='topological', got mode={self.mode!r}")
            return
        if self.grid_u is None or self.grid_v is None or self.grid_m is None:
            raise ParameterError("mode='topological' needs grid_u, grid_v and grid_m")
        try:
            gu = np.array(self.grid_u, dtype=np.float64)
            gv = np.array(self.grid_v, dtype=np.float64)
            gm = np.array(self.grid_m, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"grid_u, grid_v and grid_m must be arrays of numbers: {exc}") from None
        for name, g in (("grid_u", gu), ("grid_v", gv)):
            if g.ndim != 1 or g.size < 2 or g[0] != 0.0 or g[-1] != 1.0 or (np.diff(g) <= 0).any():
                raise ParameterError(f"{name} must increase strictly from 0 to 1, got {g.tolist()}")
        if gm.shape != (gv.size, gu.size, 2) or not np.isfinite(gm).all():
            raise ParameterError(
                f"grid_m must be finite with shape (len(grid_v), len(grid_u), 2) = "
                f"({gv.size}, {gu.size}, 2), got {gm.shape}"
            )
        corners = [gm[:-1, :-1], gm[:-1, 1:], gm[1:, 1:], gm[1:, :-1]]  # counter-clockwise
        for c in range(4):
            e1 = corners[(c + 1) % 4] - corners[c]
            e0 = corners[c] - corners[c - 1]
            turn = e0[..., 0] * e1[..., 1] - e0[..., 1] * e1[..., 0]
            if (turn <= 0).any():
                j, i = np.argwhere(turn <= 0)[0]
                raise ParameterError(
                    f"grid_m folds or is not convex at cell (row {j}, column {i}): every cell must be a "
                    "convex counter-clockwise quadrilateral"
                )
        object.__setattr__(self, "grid_u", gu)
        object.__setattr__(self, "grid_v", gv)
        object.__setattr__(self, "grid_m", gm)

    @classmethod
    def identity_grid(
        cls, workspace: Workspace, cells_u: int, cells_v: int, pad_aspect: float = 1.5
    ) -> Mapping:
        """A ``topological`` mapping whose grid reproduces ``stretch`` (a starting point to warp)."""
        gu = np.linspace(0.0, 1.0, _check.positive_int("cells_u", cells_u) + 1)
        gv = np.linspace(0.0, 1.0, _check.positive_int("cells_v", cells_v) + 1)
        uu, vv = np.meshgrid(gu, gv)
        gm = workspace.lower + np.stack([uu, vv], axis=-1) * workspace.size
        return cls(
            workspace=workspace, pad_aspect=pad_aspect, mode="topological", grid_u=gu, grid_v=gv, grid_m=gm
        )

    def _uniform_frame(self) -> tuple[FloatArray, FloatArray]:
        """Pad-fraction origin and size of the workspace's image on the pad (``uniform`` mode)."""
        ws = self.workspace
        # Pad in units of its height: width = aspect, height = 1. One scale s (m per pad-height unit).
        s = max(ws.width_m / self.pad_aspect, ws.height_m)
        size = np.array([ws.width_m / (s * self.pad_aspect), ws.height_m / s])
        return (1.0 - size) / 2.0, size

    @property
    def metres_per_pad_width(self) -> float:
        """Nominal scale: workspace metres per pad width (geometric mean of the axes for ``stretch``)."""
        ws = self.workspace
        if self.mode == "uniform":
            _, size = self._uniform_frame()
            return float(ws.width_m / size[0])
        return float(np.sqrt(ws.width_m * ws.height_m * self.pad_aspect))

    def to_workspace(self, uv: FloatArray) -> FloatArray:
        """Pad fractions ``(N, 2)`` (v up) to workspace metres ``(N, 2)``."""
        p = np.clip(np.asarray(uv, dtype=np.float64), 0.0, 1.0)
        ws = self.workspace
        if self.mode == "stretch":
            return ws.lower + p * ws.size
        if self.mode == "uniform":
            origin, size = self._uniform_frame()
            return ws.lower + np.clip((p - origin) / size, 0.0, 1.0) * ws.size
        return self._grid_forward(p)

    def to_pad(self, xy: FloatArray) -> FloatArray:
        """Workspace metres ``(N, 2)`` to pad fractions ``(N, 2)`` (v up): inverse of :meth:`to_workspace`.

        Points outside the workspace are clipped onto its edge first.
        """
        p = self.workspace.clip(np.asarray(xy, dtype=np.float64))
        ws = self.workspace
        frac = (p - ws.lower) / ws.size
        if self.mode == "stretch":
            return frac
        if self.mode == "uniform":
            origin, size = self._uniform_frame()
            return origin + frac * size
        return self._grid_inverse(p)

    def _grid_forward(self, p: FloatArray) -> FloatArray:
        gu, gv, gm = self._grid()
        i = np.clip(np.searchsorted(gu, p[:, 0], side="right") - 1, 0, gu.size - 2)
        j = np.clip(np.searchsorted(gv, p[:, 1], side="right") - 1, 0, gv.size - 2)
        s = ((p[:, 0] - gu[i]) / (gu[i + 1] - gu[i]))[:, None]
        t = ((p[:, 1] - gv[j]) / (gv[j + 1] - gv[j]))[:, None]
        out: FloatArray = (
            (1 - s) * (1 - t) * gm[j, i]
            + s * (1 - t) * gm[j, i + 1]
            + s * t * gm[j + 1, i + 1]
            + (1 - s) * t * gm[j + 1, i]
        )
        return out

    def _grid_inverse(self, xy: FloatArray) -> FloatArray:
        """Invert the bilinear sheet: Newton in every cell, keep the cell whose solution lies inside it."""
        gu, gv, gm = self._grid()
        n = xy.shape[0]
        result = np.full((n, 2), np.nan)
        best = np.full(n, np.inf)
        for j in range(gv.size - 1):
            for i in range(gu.size - 1):
                q00, q10, q11, q01 = gm[j, i], gm[j, i + 1], gm[j + 1, i + 1], gm[j + 1, i]
                st = np.full((n, 2), 0.5)
                for _ in range(30):
                    s, t = st[:, :1], st[:, 1:]
                    f = (1 - s) * (1 - t) * q00 + s * (1 - t) * q10 + s * t * q11 + (1 - s) * t * q01 - xy
                    ds = (1 - t) * (q10 - q00) + t * (q11 - q01)
                    dt = (1 - s) * (q01 - q00) + s * (q11 - q10)
                    det = ds[:, 0] * dt[:, 1] - ds[:, 1] * dt[:, 0]
                    step_s = (f[:, 0] * dt[:, 1] - f[:, 1] * dt[:, 0]) / det
                    step_t = (ds[:, 0] * f[:, 1] - ds[:, 1] * f[:, 0]) / det
                    st = np.clip(st - np.column_stack([step_s, step_t]), -0.5, 1.5)
                # Distance outside the unit cell: 0 for points inside, so the cell that holds them wins.
                outside = np.abs(st - np.clip(st, 0.0, 1.0)).sum(axis=1)
                better = outside < best
                best[better] = outside[better]
                u = gu[i] + np.clip(st[:, 0], 0.0, 1.0) * (gu[i + 1] - gu[i])
                v = gv[j] + np.clip(st[:, 1], 0.0, 1.0) * (gv[j + 1] - gv[j])
                result[better] = np.column_stack([u, v])[better]
        return result

    def _grid(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        assert self.grid_u is not None
        assert self.grid_v is not None
        assert self.grid_m is not None
        return self.grid_u, self.grid_v, self.grid_m
