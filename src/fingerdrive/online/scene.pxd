# What one tick sees: the world's obstacles, scratch rows for one robot's static columns, the other
# robots through a hash grid (scene.py).
from libc.math cimport floor

cdef class World:
    cdef public double[::1] circles      # rows of 3: x, y, r
    cdef public Py_ssize_t n_circles
    cdef public double[::1] edges        # rows of 5: ax, ay, bx, by, owner polygon
    cdef public Py_ssize_t n_edges, n_polygons
    cdef public double[::1] grid_nearest  # (rows, cols, SECTORS, 2) flat
    cdef public double[::1] grid_dist     # (rows, cols, SECTORS) flat
    cdef public Py_ssize_t grid_rows, grid_cols
    cdef public double grid_res, grid_ox, grid_oy
    cdef public bint has_grid
    cdef public double wx0, wy0, wx1, wy1
    cdef public double[::1] moving       # rows of 5: x, y, vx, vy, r
    cdef public Py_ssize_t n_moving
    cdef public Py_ssize_t n_static      # static columns: circles, polygons, map sectors, the edge

cdef class Statics:
    cdef public double[::1] surf         # (M, 2) flat
    cdef public double[::1] dist
    cdef public double[::1] influence
    cdef public int[::1] object
    cdef public double[::1] sensed       # rows of 3: x, y, r
    cdef public Py_ssize_t sensed_from, sensed_to
    cdef public Statics plan             # scratch: the same columns at a point of the planned path
    cdef public double[::1] plan_pts     # points of the planned path ahead, rows of 2 (PLAN_POINTS_MAX)
    cdef public double[::1] planned      # each column's least distance over those points
    cdef public double[::1] path         # the planned path (the tracker's segments, rows of 8) ...
    cdef public Py_ssize_t path_o        # ... this robot's from here,
    cdef public long long path_k, path_last  # the segment the robot is on and the last,
    cdef public double path_t            # and its parameter there

cdef class Grid:
    cdef public Py_ssize_t[::1] head
    cdef public Py_ssize_t[::1] next
    cdef public double[::1] x, y          # the positions it was built from
    cdef public Py_ssize_t[::1] found     # what near() found
    cdef public Py_ssize_t size
    cdef public double cell
    cpdef void build(self, double[::1] x, double[::1] y, Py_ssize_t n, double cell)
    cdef Py_ssize_t near(self, double px, double py, Py_ssize_t i) noexcept

cdef class Neighbours:
    cdef public Grid grid
    cdef public Py_ssize_t i
    cdef public double[::1] rx, ry, rvx, rvy, rr
    cdef public unsigned char[::1] fleeing, driving
    cdef public bint any_fleeing

cdef Py_ssize_t cell_hash(long long cx, long long cy, Py_ssize_t size) noexcept
cdef long long cell_of(double x, double cell) noexcept
