# C's maths for the compiled modules (interpreted, libm.py gives the same names in Python), and the
# small helpers every stage uses, as the C engine wrote them (a < b ? a : b keeps signed zeros as C did).
from libc.math cimport INFINITY, M_PI, atan2, cos, fabs, floor, fmod, isfinite, lround, sin, sqrt


cdef inline double min2(double a, double b) noexcept nogil:
    return a if a < b else b


cdef inline double max2(double a, double b) noexcept nogil:
    return a if a > b else b


cdef inline double clamp(double x, double lo, double hi) noexcept nogil:
    return lo if x < lo else (hi if x > hi else x)


cdef inline double len2d(double x, double y) noexcept nogil:
    return sqrt(x * x + y * y)


cdef inline double wrap_pi(double a) noexcept nogil:
    """An angle in [-pi, pi)."""
    cdef double t = fmod(a + M_PI, 2.0 * M_PI)
    return (t + 2.0 * M_PI if t < 0 else t) - M_PI
