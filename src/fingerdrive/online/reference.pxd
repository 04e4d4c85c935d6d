from fingerdrive.online.libm cimport INFINITY, fabs, len2d, max2, sqrt

cdef (double, double) eq8(double rate, double vmax, double track) noexcept
cdef double circumradius(double ax, double ay, double cx, double cy, double ex, double ey) noexcept
cdef (double, double) centrifugal(double vr, double vl, double prev_x, double prev_y, double px, double py,
                                  double dir_x, double dir_y, double dt, double amax, bint closed_form,
                                  double rate, double vmax) noexcept
cdef (double, double) held_by_robot(double vr, double vl, double v_now, double w_now, double track,
                                    double amax) noexcept
