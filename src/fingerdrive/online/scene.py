"""What one tick sees: the world's obstacles (:class:`World`), scratch rows for one robot's static
columns (:class:`Statics`), and the other robots as they were before the plant moved, found through a
hash grid rebuilt every tick (:class:`Grid`, :class:`Neighbours`), so that the cost grows with the
robots nearby, not with the fleet.
"""

import cython
import numpy as np

if not cython.compiled:  # compiled, scene.pxd cimports these
    from math import floor

from fingerdrive.world.obstacles import SECTORS as _SECTORS

SECTORS = cython.declare(cython.Py_ssize_t, _SECTORS)
_MASK = cython.declare(cython.ulonglong, 0xFFFFFFFFFFFFFFFF)
_HASH_X = cython.declare(cython.ulonglong, 0x9E3779B97F4A7C15)
_HASH_Y = cython.declare(cython.ulonglong, 0xC2B2AE3D27D4EB4F)


# The most points of the planned path ahead that avoid_statics measures the obstacles from.
PLAN_POINTS_MAX = 8


def _flat(a: object) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1)


@cython.cclass
class World:
    """The static world as the tick reads it (``world.World.kernel_arrays``), the workspace edge and the
    moving discs at this tick."""

    def __init__(self, circles, edges, n_polygons, grid_nearest, grid_dist, grid_meta, moving, bounds_m):
        self.circles = _flat(circles)
        self.n_circles = self.circles.shape[0] // 3
        self.edges = _flat(edges)
        self.n_edges = self.edges.shape[0] // 5
        self.n_polygons = n_polygons
        self.grid_nearest = _flat(grid_nearest)
        self.grid_dist = _flat(grid_dist)
        meta = _flat(grid_meta)
        self.grid_rows = int(meta[0])
        self.grid_cols = int(meta[1])
        self.grid_res = meta[2]
        self.grid_ox = meta[3]
        self.grid_oy = meta[4]
        self.has_grid = meta[5] != 0.0
        if self.has_grid and (
            self.grid_dist.shape[0] != self.grid_rows * self.grid_cols * SECTORS
            or self.grid_nearest.shape[0] != self.grid_rows * self.grid_cols * SECTORS * 2
        ):
            raise ValueError("step: grid arrays do not match grid_meta")
        self.wx0, self.wy0, self.wx1, self.wy1 = (float(b) for b in bounds_m)
        self.moving = _flat(moving)
        self.n_moving = self.moving.shape[0] // 5
        self.n_static = self.n_circles + self.n_polygons + (SECTORS if self.has_grid else 0) + 1


@cython.cclass
class Statics:
    """Scratch rows for :func:`schemas.static_surfaces` at one point, and the discs only this robot
    senses (its laser scan), rows ``sensed_from`` to ``sensed_to`` of ``sensed``; ``path`` from
    ``path_o``: the robot's planned path, on segment ``path_k`` of ``path_last`` at ``path_t``;
    ``plan_pts``: points of it from the robot's on (at most PLAN_POINTS_MAX), ``planned``: each static
    column's least distance over them, ``plan``: scratch rows for one of them."""

    def __init__(self, n_static, sensed, plan=True):
        self.surf = np.zeros(2 * n_static)
        self.dist = np.zeros(n_static)
        self.influence = np.zeros(n_static)
        self.object = np.zeros(n_static, dtype=np.intc)
        self.sensed = _flat(sensed)
        self.sensed_from = 0
        self.sensed_to = 0
        self.plan = Statics(n_static, np.zeros(0), False) if plan else None
        self.plan_pts = np.zeros(2 * PLAN_POINTS_MAX)
        self.planned = np.zeros(n_static)
        self.path = np.zeros(8)
        self.path_o = 0
        self.path_k = 0
        self.path_last = 0
        self.path_t = 0.0


@cython.cfunc
@cython.exceptval(check=False)
def cell_hash(cx: cython.longlong, cy: cython.longlong, size: cython.Py_ssize_t) -> cython.Py_ssize_t:
    h: cython.ulonglong = ((cython.cast(cython.ulonglong, cx) * _HASH_X) & _MASK) ^ (
        (cython.cast(cython.ulonglong, cy) * _HASH_Y) & _MASK
    )
    return cython.cast(cython.Py_ssize_t, (h ^ (h >> 29)) & cython.cast(cython.ulonglong, size - 1))


@cython.cfunc
@cython.exceptval(check=False)
def cell_of(x: cython.double, cell: cython.double) -> cython.longlong:
    return cython.cast(cython.longlong, floor(x / cell))


@cython.cclass
class Grid:
    """Robot positions hashed by square cells of side ``cell``: ``head`` per bucket, ``next`` per robot."""

    def __init__(self, capacity=0):
        self.size = 0
        self.cell = 1.0
        self.head = np.zeros(0, dtype=np.intp)
        self.next = np.zeros(0, dtype=np.intp)
        self.x = np.zeros(0)
        self.y = np.zeros(0)
        self.found = np.empty(max(capacity, 1), dtype=np.intp)

    @cython.ccall
    def build(
        self, x: cython.double[::1], y: cython.double[::1], n: cython.Py_ssize_t, cell: cython.double
    ) -> cython.void:
        i: cython.Py_ssize_t
        b: cython.Py_ssize_t
        size: cython.Py_ssize_t = 1
        while size < 2 * n:
            size *= 2
        self.size = size
        self.cell = cell
        self.x = x
        self.y = y
        if self.found.shape[0] < n:
            self.found = np.empty(n, dtype=np.intp)
        if self.head.shape[0] != size:
            self.head = np.empty(size, dtype=np.intp)
        if self.next.shape[0] < n:
            self.next = np.empty(n, dtype=np.intp)
        for i in range(size):
            self.head[i] = -1
        for i in range(n):
            b = cell_hash(cell_of(x[i], cell), cell_of(y[i], cell), size)
            self.next[i] = self.head[b]
            self.head[b] = i

    @cython.cfunc
    @cython.exceptval(check=False)
    def near(self, px: cython.double, py: cython.double, i: cython.Py_ssize_t) -> cython.Py_ssize_t:
        """The robots other than ``i`` in the 3x3 cells round (px, py), in the grid's order, written to
        ``found``; how many."""
        cell: cython.double = self.cell
        k: cython.Py_ssize_t = 0
        jj: cython.Py_ssize_t
        ox: cython.longlong
        oy: cython.longlong
        cx: cython.longlong = cell_of(px, cell)
        cy: cython.longlong = cell_of(py, cell)
        for ox in range(-1, 2):
            for oy in range(-1, 2):
                jj = self.head[cell_hash(cx + ox, cy + oy, self.size)]
                while jj >= 0:
                    if (
                        jj != i
                        and cell_of(self.x[jj], cell) == cx + ox
                        and cell_of(self.y[jj], cell) == cy + oy
                    ):
                        self.found[k] = jj
                        k += 1
                    jj = self.next[jj]
        return k


@cython.cclass
class Neighbours:
    """Robot ``i`` and the others before the plant moved: positions, velocities and radii, in a grid;
    ``fleeing`` marks the robots the shield steered last tick (``any_fleeing`` if any did), ``driving``
    those following or avoiding (``online.orca.share_of``)."""

    def __init__(self, grid, rx, ry, rvx, rvy, rr, fleeing, any_fleeing, driving):
        self.grid = grid
        self.i = 0
        self.rx, self.ry, self.rvx, self.rvy, self.rr = rx, ry, rvx, rvy, rr
        self.fleeing = fleeing
        self.any_fleeing = any_fleeing
        self.driving = driving
