# Following the path: Bezier evaluation, arc length, the eq. (5) advance and the nearest point ahead.
# A segment is 8 doubles (P0..P3) at offset o of a flat array.
from fingerdrive.online.libm cimport clamp, fabs, len2d, max2
cdef double S_MIN_M  # the guard on |p'(t)|, m per unit t (arclength.S_MIN_M reads it)
cdef double GL_X[5]  # 5-point Gauss-Legendre nodes on [0, 1]
cdef double GL_W[5]  # and weights
cdef int NEAREST_SAMPLES  # nearest_ahead brackets the nearest point on this many steps of t
cdef int NEAREST_NEWTON  # and refines it by this many guarded Newton steps
cdef (double, double) bz_eval(double[::1] s, Py_ssize_t o, double t) noexcept
cdef (double, double) bz_d1(double[::1] s, Py_ssize_t o, double t) noexcept
cdef (double, double) bz_d2(double[::1] s, Py_ssize_t o, double t) noexcept
cdef double bz_speed(double[::1] s, Py_ssize_t o, double t) noexcept
cdef double partial_length(double[::1] s, Py_ssize_t o, double a, double b, int sub) noexcept nogil
cdef double rk4_step(double[::1] s, Py_ssize_t o, double t, double h) noexcept
cdef double corrected_step(double[::1] s, Py_ssize_t o, double t, double ds) noexcept
# (at_end, k, t): segment k of the robot's block at offset o, moved ds metres on.
cdef (bint, long long, double) advance(double[::1] segs, Py_ssize_t o, long long k, double t, double ds,
                                       long long last) noexcept
cdef double _dist2(double[::1] s, Py_ssize_t o, double t, double px, double py) noexcept
cdef double nearest_ahead(double[::1] s, Py_ssize_t o, double t, double px, double py) noexcept
