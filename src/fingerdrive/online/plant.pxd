# The robot: the wheel PD with its speed governor, and the plant (Table I dynamics by RK4, or the
# kinematic arc). Robot i's parameters are row i of the robot matrix (offset ro = i * R_COUNT).
from fingerdrive.online.layout cimport *
from fingerdrive.online.libm cimport clamp, cos, fabs, max2, min2, sin

cdef class Plant:
    cdef public double[::1] x, y, psi, v, w, pr, pl

# (mass, yaw inertia) the wheel torques drive, the wheels' own included.
cdef (double, double) body_inertia(double[::1] robots, Py_ssize_t ro) noexcept
# (a, b): phi''_r = a tau_r + b tau_l, phi''_l = b tau_r + a tau_l.
cdef (double, double) wheel_coupling(double[::1] robots, Py_ssize_t ro) noexcept
# d/dt of (x, y, psi, v, w, phi_r, phi_l); only psi, v, w enter.
cdef (double, double, double, double, double, double, double) derivatives(
    double psi, double v, double w, double tr_in, double tl_in, double r, double half, double mass,
    double inertia, double friction) noexcept
cdef void dynamic_step(Plant pl, Py_ssize_t i, double tau_r, double tau_l, double[::1] robots, Py_ssize_t ro,
                       double[::1] par) noexcept
cdef void kinematic_step(Plant pl, Py_ssize_t i, double vr, double vl, double[::1] robots, Py_ssize_t ro,
                         double dt) noexcept
# (tau_r, tau_l); ref_angle and prev_err hold robot i's pair at 2 i.
cdef (double, double) pd(Plant pl, Py_ssize_t i, double vr, double vl, double[::1] robots, Py_ssize_t ro,
                         double[::1] par, double[::1] ref_angle, double[::1] prev_err) noexcept
