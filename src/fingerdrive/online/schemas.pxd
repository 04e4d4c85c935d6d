# The motor schemas (Sec. III.C): avoid-static, avoid-moving, dodge, yield; and the behaviours at rest.
from fingerdrive.online.layout cimport *
from fingerdrive.online.libm cimport (
    INFINITY,
    M_PI,
    atan2,
    clamp,
    fabs,
    floor,
    isfinite,
    len2d,
    max2,
    min2,
    sqrt,
    wrap_pi,
)
from fingerdrive.online.curve cimport advance, bz_eval
from fingerdrive.online.reference cimport centrifugal, eq8
from fingerdrive.online.scene cimport Neighbours, Statics, World

# The module's constants, as C globals (their values and meaning: schemas.py).
cdef Py_ssize_t SECTORS
cdef double INSIDE_MARGIN_FACTOR, HEAD_ON_M, CROSSING_SIN, YIELD_FLOOR_M_S, REST_STRAIGHT_RAD, BACK_OFF_COS
cdef double FOLLOW_GAP_S
cdef double OVERTAKE_BELOW
cdef int YIELD_BISECTIONS

cdef class Avoid:
    cdef public double vx, vy       # the summed vector
    cdef public double strongest    # the largest magnitude
    cdef public double stop         # the stopping-speed limit (INFINITY: none)
    cdef void reset(self) noexcept

# One robot meeting moving discs (the world's and the other robots): its context and what it sums.
cdef class Meeting:
    cdef public double px, py       # the robot's position
    cdef public double hx, hy       # its heading (unit)
    cdef public double upx, upy     # the path's direction (unit)
    cdef public double vx, vy       # its velocity
    cdef public bint has_swirl      # swirl about (sux, suy) (C: swirl_up != NULL)
    cdef public double sux, suy
    cdef public double[::1] par
    cdef public double radius, vmax, margin, brake
    cdef public bint yields         # C: yield (yield to crossing discs)
    cdef public bint at_rest
    cdef public Avoid acc           # the avoid vector the discs add to (not reset by setup)
    cdef public double dvx, dvy     # the summed dodge vector
    cdef public double soonest      # the least dodge t* (INFINITY: none)
    cdef public double yield_limit  # the least yield speed (INFINITY: none)
    cdef public Py_ssize_t robots   # how many other robots meet_all found (nb.grid.found[:robots])
    # Every field for a new robot; dvx, dvy = 0, soonest, yield_limit = INFINITY.
    cdef void setup(self, double px, double py, double hx, double hy, double upx, double upy, double vx,
                    double vy, double[::1] par, bint has_swirl, double sux, double suy, double radius,
                    double vmax, double margin, double brake, bint yields, bint at_rest, Avoid acc) noexcept

# The functions are cpdef so that tests can call them from Python; from Cython they are plain C calls.

# Fills st.surf, st.dist, st.influence, st.object for the point (px, py): every static column.
cpdef void static_surfaces(World w, double[::1] par, double px, double py, Statics st) noexcept
# (distance, surface x, surface y) of the sensed disc at row o (offset 3 * row) of sensed.
cpdef (double, double, double) sensed_surface(double[::1] sensed, Py_ssize_t o, double px, double py) noexcept
# (distance, surface x, surface y) of static column m (columns from M on: the discs the robot senses).
cpdef (double, double, double) column_surface(Statics st, double px, double py, Py_ssize_t m,
                                              Py_ssize_t M) noexcept
# (distance, surface x, surface y) of a moving disc.
cpdef (double, double, double) moving_surface(double ox, double oy, double r_o, double px, double py) noexcept
cpdef void avoid_one(Avoid acc, double px, double py, double sx, double sy, double distance, double S,
                     double margin, double gain, bint has_unit, double hux, double huy, bint swirl,
                     double rhx, double rhy, double brake) noexcept
# The unit vector from a surface point out of the obstacle.
cpdef (double, double) away(double px, double py, double sx, double sy, double distance) noexcept
cpdef void brake_short(Avoid acc, double ux, double uy, double distance, double S, double margin, double rhx,
                       double rhy, double brake) noexcept
cpdef double planned_influence(double S, double planned, double margin) noexcept
# How many points of st.path from the robot's on, every PLAN_STEP_M within reach, into st.plan_pts.
cpdef Py_ssize_t plan_ahead(Statics st, double reach) noexcept
cpdef void avoid_statics(Avoid acc, World w, Statics st, double[::1] par, double px, double py, double margin,
                         bint has_swirl, double sux, double suy, double hx, double hy, double brake,
                         bint has_plan) noexcept
cpdef bint approaching(double ax, double ay, double vox, double voy) noexcept
# (when, within [t_min, t_max], and how far) a disc at offset (rx, ry), moving at (wx, wy) relative, is nearest.
cpdef (double, double) closest_approach(double rx, double ry, double wx, double wy, double t_min,
                                        double t_max) noexcept
cpdef bint overtaken(double hx, double hy, double vox, double voy, double vmax) noexcept
# (t_star or INFINITY if inactive, vx, vy): vx, vy with the dodge of one moving disc added.
cpdef (double, double, double) dodge_one(double vx, double vy, double px, double py, double vrx, double vry,
                                         double r_r, double ox, double oy, double vox, double voy, double r_o,
                                         double upx, double upy, double[::1] par, double margin) noexcept
cpdef bint in_velocity_obstacle(double v, double hx, double hy, double rx, double ry, double vox, double voy,
                                double a, double s0) noexcept
# The speed to follow at, or INFINITY if the disc is not followed.
cpdef double follow_one(double rx, double ry, double hx, double hy, double zone, double vox, double voy,
                        double reach) noexcept
# The speed to yield at, or INFINITY if the disc is not yielded to.
cpdef double yield_one(double px, double py, double hx, double hy, double r_r, double ox, double oy,
                       double vox, double voy, double r_o, double vmax, double[::1] par) noexcept
cpdef void meet_disc(Meeting m, double ox, double oy, double vox, double voy, double r_o, bint is_robot) noexcept
# moving: rows of 5 (x, y, vx, vy, r), n_moving of them (w.moving, w.n_moving).
cpdef void meet_all(Meeting m, double[::1] moving, Py_ssize_t n_moving, Neighbours nb) noexcept
# (vr, vl) given in and returned; robot row at robots[ro:]; meet is scratch (it and meet.acc are reset
# here; meet.acc must be an Avoid).
cpdef bint comes_by(World w, double[::1] par, double px, double py, double radius, double within_s) noexcept
cpdef bint would_dodge(Meeting meet, World w, Neighbours nb, double[::1] par, double px, double py, double hx,
                       double hy, double radius, double vmax, double margin) noexcept
cpdef (double, double) dodge_at_rest(double vr, double vl, World w, Statics st, Neighbours nb, double[::1] par,
                                     double[::1] robots, Py_ssize_t ro, double px, double py, double hx,
                                     double hy, double vx, double vy, double margin, double vmax, double brake,
                                     double psi, double dt, Meeting meet) noexcept
# The back-off speed (>= 0; the driver sets vr = vl = -speed); behind is scratch (reset here).
cpdef double back_off(World w, Statics st, Neighbours nb, double[::1] par, double px, double py, double hx,
                      double hy, double radius, double vmax, double margin, double brake, Avoid behind) noexcept
