# The shield: the last check of the wheel command against where the moving discs and the other robots
# will be (fingerdrive.online.shield_params). The tick builds one ShieldScratch and one EscapeBudget a tick and calls
# shield_robot for every robot that is not idle.
from fingerdrive.online.layout cimport *
from fingerdrive.online.libm cimport (
    INFINITY,
    cos,
    fabs,
    floor,
    len2d,
    lround,
    max2,
    min2,
    sin,
    sqrt,
)
from fingerdrive.online.plant cimport wheel_coupling
from fingerdrive.online.scene cimport Neighbours, Statics, World
from fingerdrive.online.schemas cimport column_surface, static_surfaces

# The wheels' way from now to command, right (_r) and left (_l).
cdef class Ramp:
    cdef public double now_r, now_l, command_r, command_l, first_r, first_l, t1, at_t1_r, at_t1_l
    cdef public double hold_r, hold_l, t2_r, t2_l

# One robot's prediction: its pose and wheels, the discs (rows of 5 from offset discs_from of discs), the
# static columns and circles it is judged against, the workspace edge. The Shields of one ShieldScratch
# share its arrays; a copy (shield_copy) copies the rest.
cdef class Shield:
    cdef public double px, py, psi, wheel_r, wheel_l
    cdef public double radius, track, accel, coupling
    cdef public int steps
    cdef public double viable
    cdef public double[::1] discs
    cdef public Py_ssize_t discs_from, n_discs
    cdef public double[::1] unit, dist, allowed
    cdef public Py_ssize_t n_statics
    cdef public double[::1] circles
    cdef public Py_ssize_t n_circles
    cdef public double wx0, wy0, wx1, wy1
    cdef public double edge_left, edge_bottom, edge_right, edge_top
    cdef public double step_s, later_m_s, clearance_m, floor_m
    cdef public Ramp ramp
    cdef public bint tracing        # record the path's positions in trace (the tests)
    cdef public double[::1] trace

# Scratch for shield_robot, built once per tick: disc rows (the world's and every robot's), static columns,
# circles, the candidate pairs and their scores, and the Shields.
cdef class ShieldScratch:
    cdef public double[::1] discs, unit, dist, allowed, circles
    cdef public double[::1] cand, gaps, key, intrusion, near_floor, change
    cdef public int[::1] order, switch_steps
    cdef public int n_switch_steps, grid, n_cand, escape_blocks
    cdef public double hold, hold_gap_m
    cdef public Shield sh, prefix, others

# The escape search's blocks over the fleet this tick: those left, and each robot's share.
cdef class EscapeBudget:
    cdef public int left, share

cdef double sign_of(double x) noexcept
cdef void ramp_to(Ramp m, double now_r, double now_l, double cr, double cl, double accel,
                  double coupling) noexcept
cdef double ramp_at(Ramp m, int j, double t) noexcept
cdef (double, double) shield_centrifugal(double r, double l, double track, double amax) noexcept
cdef void shield_copy(Shield dst, Shield src) noexcept
# (least gap, intrusion, near_floor); intrusion and near_floor only if judge (else 0).
cdef (double, double, double) shield_path2(Shield sh, double cr, double cl, int switch_k, double br, double bl,
                                           Py_ssize_t upto, bint judge, double give_up) noexcept
cdef (double, double, double) shield_path(Shield sh, double cr, double cl, Py_ssize_t upto, bint judge) noexcept
cdef (double, double) shield_take(double[::1] state, Py_ssize_t si, double first_r, double first_l, double second_r,
                                  double second_l, double left) noexcept
# (taken, vr, vl).
cdef (bint, double, double) shield_escape(Shield sh, double vr, double vl, ShieldScratch sc, int n_cand,
                                          double least_intrusion, double margin, double fallback_gap,
                                          bint has_previous, double[::1] state, Py_ssize_t si, double dt,
                                          EscapeBudget budget) noexcept
cdef (bint, double, double) shield_one(Shield sh, double vr, double vl, double vmax, double amax, double margin,
                                       bint has_previous, double[::1] state, Py_ssize_t si, double dt,
                                       EscapeBudget budget, ShieldScratch sc) noexcept
cdef Py_ssize_t shield_add_robots(double[::1] discs, Py_ssize_t nd, Neighbours nb, Py_ssize_t k, bint fleeing,
                                  double px, double py, double radius, double range_m, double horizon,
                                  double reach, double margin) noexcept
# (acted, vr, vl): robot nb.i's command through the shield. previous (last tick's pair) is
# state[si + S_LAST_R], state[si + S_LAST_L] when has_previous; plan is state[si + S_PLAN_R .. S_PLAN_SEARCHED],
# written in place.
cdef (bint, double, double) shield_robot(double vr, double vl, bint has_previous, double[::1] state, Py_ssize_t si,
                                         World w, Statics st, Neighbours nb, double[::1] par, double[::1] robots,
                                         Py_ssize_t ro, double px, double py, double psi, double yaw_rate,
                                         bint at_rest, ShieldScratch scratch, EscapeBudget budget) noexcept
# (acted, vr, vl): the shield as one stage, with its own state state[si : si + S_COUNT].
cdef (bint, double, double) shield_stage(double vr, double vl, double[::1] state, Py_ssize_t si, World w,
                                         Statics st, Neighbours nb, double[::1] par, double[::1] robots,
                                         Py_ssize_t ro, double px, double py, double psi, double yaw_rate,
                                         bint at_rest, ShieldScratch scratch, EscapeBudget budget) noexcept
cdef void shield_forget(double[::1] state, Py_ssize_t si) noexcept

# The module's numerics (their values and meaning in shield.py; the knobs are in the parameter vector).
cdef double SHIELD_CLOSING_M, SHIELD_TIE, SHIELD_BACKING_M_S, SHIELD_ROBOT_CONTACT_M
