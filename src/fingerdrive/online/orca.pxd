# ORCA for robots meeting robots (orca.py).
from fingerdrive.online.libm cimport fabs, len2d, max2, min2, sqrt

cdef double ORCA_PARALLEL, ORCA_STILL_HORIZON_S, ORCA_RESOLVE_S

cdef class Lines:
    cdef public double[::1] px, py, dx, dy   # the half-planes: a point and a unit direction each
    cdef public double[::1] qx, qy, ex, ey   # scratch: the fallback's projected lines
    cdef public Py_ssize_t count
    cdef public double vx, vy                # the velocity found

cdef double det(double ax, double ay, double bx, double by) noexcept
cpdef void add_robot(Lines lines, double rx, double ry, double wx, double wy, double combined, double horizon,
                     double resolve_s, double vx, double vy, double share) noexcept
cdef bint _on_line(double[::1] px, double[::1] py, double[::1] dx, double[::1] dy, Py_ssize_t k, double speed,
                   double ox, double oy, bint direction, Lines lines) noexcept
cdef Py_ssize_t _program(double[::1] px, double[::1] py, double[::1] dx, double[::1] dy, Py_ssize_t n,
                         double speed, double ox, double oy, bint direction, Lines lines) noexcept
cdef void least_violation(Lines lines, Py_ssize_t start, double speed) noexcept
cpdef void solve(Lines lines, double speed, double prefer_x, double prefer_y) noexcept
cpdef double share_of(bint other_drives) noexcept
