"""One 5 ms tick of the whole fleet: the tracker (eq. 5 advance, eq. 7 rewrite, the motor schemas,
eqs. 8-10), the shield, the wheel PD with its speed governor, the plant and the contact checks.

:meth:`Engine.step` runs robot by robot, in place on the simulator's buffers (laid out in
``layout.pxd``). A following robot goes through the paper's steps, each a function below:
:func:`advance_along`, :func:`rewrite_through`, :func:`direction`, :func:`steer` (the schemas),
:func:`reference_speeds` and :func:`update_status`. A robot at its goal or blocked steps out of a
moving disc's way or backs off.
"""

import cython
import numpy as np

if not cython.compiled:  # compiled, tick.pxd cimports these
    from fingerdrive.online.curve import (
        advance,
        bz_d1,
        bz_d2,
        bz_eval,
        nearest_ahead,
        partial_length,
    )
    from fingerdrive.online.layout import *
    from fingerdrive.online.libm import (
        INFINITY,
        M_PI,
        atan2,
        clamp,
        cos,
        fabs,
        fmod,
        isfinite,
        len2d,
        max2,
        min2,
        sin,
        sqrt,
        wrap_pi,
    )
    from fingerdrive.online.orca import (
        ORCA_RESOLVE_S,
        ORCA_STILL_HORIZON_S,
        Lines,
        add_robot,
        share_of,
        solve,
    )
    from fingerdrive.online.plant import Plant, dynamic_step, kinematic_step, pd
    from fingerdrive.online.reference import centrifugal, eq8, held_by_robot
    from fingerdrive.online.scene import Grid, Neighbours, Statics, World
    from fingerdrive.online.schemas import (
        Avoid,
        Meeting,
        avoid_statics,
        back_off,
        comes_by,
        dodge_at_rest,
        meet_all,
        overtaken,
        static_surfaces,
        would_dodge,
    )
    from fingerdrive.online.shield import EscapeBudget, ShieldScratch, shield_forget, shield_stage


# The least Bernstein weight eq. (7) divides by when the goal is pinned (B_2 -> 0 as t -> 1), and where
# B_2 = 3 t^2 (1 - t) falls to it (the root of the cubic in (0.75, 1)).
PIN_MIN_WEIGHT = cython.declare(cython.double, 0.05)
PIN_LAST_T = cython.declare(cython.double, 0.9827428545280977)
# The slowest the goal slow-down commands, m/s: the last millimetres take a fraction of a second.
GOAL_CRAWL_M_S = cython.declare(cython.double, 0.05)
# Within this of the goal (m) the robot aims at it (reference_speeds), and within the second its turn
# rate tapers to nothing.
GOAL_STRAIGHT_M = cython.declare(cython.double, 0.05)
GOAL_STEADY_M = cython.declare(cython.double, 0.01)
GOAL_CAPTURE_M = cython.declare(cython.double, 0.05)
# The goal slow-down: at most the distance left over this time (m/s per m), so that the last
# centimetres are slow enough to aim.
GOAL_APPROACH_S = cython.declare(cython.double, 0.1)
# The default safety margin (safety_margin_m < 0): the robot's radius and this much more, m.
MARGIN_BEYOND_RADIUS_M = cython.declare(cython.double, 0.1)
# Below this command speed (m/s) the speed-up bound leaves the turn rate as asked (a robot starting
# from rest may turn on the spot); above it, it keeps the turn radius.
TURN_KEPT_M_S = cython.declare(cython.double, 0.3)
# A segment handle shorter than this (m) gives no direction to restore the joint along.
HANDLE_MIN_M = cython.declare(cython.double, 1e-6)
# A direction vector shorter than this keeps the last heading goal.
DIRECTION_MIN = cython.declare(cython.double, 1e-6)
# The look ahead for bends (bend_limit): this many points along the stopping distance and this much
# beyond it, m.
LOOK_STEPS = cython.declare(cython.int, 12)
LOOK_BEYOND_M = cython.declare(cython.double, 0.3)
# The bends ahead are looked at again after this much progress, m (bend_speed; less than LOOK_BEYOND_M,
# so that a bend coming into view is seen before it can matter).
LOOK_REFRESH_M = cython.declare(cython.double, 0.1)
# A wheel reference turns the other way slower than WHEEL_CREEP_M_S at most once in WHEEL_DWELL_S
# (wheel_dwell); and a wheel slower than WHEEL_REST_M_S, m/s, turns neither way.
WHEEL_DWELL_S = cython.declare(cython.double, 0.25)
WHEEL_CREEP_M_S = cython.declare(cython.double, 0.1)
WHEEL_REST_M_S = cython.declare(cython.double, 0.01)
# ORCA changed the velocity the schemas preferred by more than this, m/s: the robot is avoiding.
ORCA_CHANGED_M_S = cython.declare(cython.double, 1e-3)
# A disc to overtake (schemas.overtaken) is met by ORCA over this horizon, not the schemas' own: the
# side of its velocity obstacle, not the truncation, is then the nearest way out, and the robot moves
# over to pass instead of slowing to the disc's speed behind it (decision 0034).
OVERTAKE_HORIZON_S = cython.declare(cython.double, 10.0)
# ... and with this much more room than the margin: alongside at the margin, the shield cut the speed
# to the disc's every few ticks, and the robot drove beside it for 25 s (obstacles bench seed 22).
OVERTAKE_CLEARANCE_M = cython.declare(cython.double, 0.2)


# ---- The paper's steps for one following robot -------------------------------------------------


@cython.cclass
class Follow:
    """What the steps of one following robot pass on: where it is on its path and what it meets."""

    k: cython.longlong
    last: cython.longlong
    t: cython.double
    at_end: cython.bint
    passed: cython.bint
    upx: cython.double
    upy: cython.double
    psi_d: cython.double
    limit: cython.double
    avoiding: cython.bint
    yielding: cython.bint
    lines: Lines  # the ORCA half-planes of the robots it meets (scratch)


@cython.cclass
class Buffers:
    """The simulator's arrays, flat, as the stages read and write them (passed as one object: a
    memoryview passed to a function is a struct copied whole)."""

    f: cython.double[::1]  # tracker state, F_COUNT per robot
    iv: cython.longlong[::1]  # tracker state, I_COUNT per robot
    sh: cython.double[::1]  # the shield's state, S_COUNT per robot
    segs: cython.double[::1]  # each robot's path as modified on-line, cap segments of 8
    orig: cython.double[::1]  # the paths as planned
    sfx: cython.double[::1]  # the planned length beyond each segment, cap + 1 per robot
    rb: cython.double[::1]  # the robot matrix, R_COUNT per robot
    par: cython.double[::1]  # the parameter vector
    ra: cython.double[::1]  # the PD's reference wheel angles, 2 per robot
    pe: cython.double[::1]  # the PD's previous rate errors, 2 per robot
    out: cython.double[::1]  # outputs, O_COUNT per robot
    ct: cython.double[::1]  # contacts, C_COUNT per robot
    seen: cython.double[::1]  # the positions the tracker is given, 2 per robot
    ss: cython.longlong[::1]  # where each robot's sensed discs start


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def advance_along(
    b: Buffers,
    fl: Follow,
    fo: cython.Py_ssize_t,
    so: cython.Py_ssize_t,
    px: cython.double,
    py: cython.double,
    returning: cython.bint,
) -> cython.void:
    """Step 1, eq. (5): advance t by the distance travelled along the previous tangent (or commanded),
    then, with ``catch_up``, to the nearest point ahead on the drawn segment: on the way back to a goal
    the robot was moved off (goal_left), on that straight way, from where it set off back to the goal.
    (Caught up on the drawn segment, a robot pushed beyond its goal was put at the segment's end, and
    crawled on away from it; not caught up at all, it circled the goal 1 cm from it.)"""
    ds: cython.double
    if b.par[P_DS_COMMANDED] != 0.0:
        ds = b.f[fo + F_COMMANDED]
    else:
        ds = max2(
            (px - b.f[fo + F_PREV_X]) * b.f[fo + F_PREV_UX] + (py - b.f[fo + F_PREV_Y]) * b.f[fo + F_PREV_UY],
            0.0,
        )
    fl.at_end, fl.k, fl.t = advance(b.segs, so, fl.k, b.f[fo + F_T], ds, fl.last)
    fl.passed = False
    planned: cython.Py_ssize_t
    caught: cython.double
    beyond: cython.double
    ax: cython.double
    ay: cython.double
    gx: cython.double
    gy: cython.double
    along: cython.double
    if b.par[P_CATCH_UP] != 0.0:
        planned = so + 8 * fl.k
        if returning:  # on the last segment, set by goal_left
            ax = b.f[fo + F_BACK_X]
            ay = b.f[fo + F_BACK_Y]
            gx = b.orig[planned + 6] - ax
            gy = b.orig[planned + 7] - ay
            along = ((px - ax) * gx + (py - ay) * gy) / max2(gx * gx + gy * gy, 1e-12)
            caught = max2(fl.t, clamp(along, 0.0, 1.0))
            fl.passed = along >= 1.0
        else:
            caught = nearest_ahead(b.orig, planned, fl.t, px, py)
            if fl.k == fl.last:
                beyond = (px - b.orig[planned + 6]) * (b.orig[planned + 6] - b.orig[planned + 4]) + (
                    py - b.orig[planned + 7]
                ) * (b.orig[planned + 7] - b.orig[planned + 5])
                fl.passed = caught >= 1.0 and beyond > 0
        if fl.k == fl.last and b.par[P_PIN_GOAL] != 0.0:
            caught = min2(caught, max2(fl.t, PIN_LAST_T))
        fl.t = caught
    b.f[fo + F_T] = fl.t
    b.f[fo + F_PROGRESS] += ds


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def rewrite_through(
    b: Buffers,
    fl: Follow,
    so: cython.Py_ssize_t,
    px: cython.double,
    py: cython.double,
) -> cython.double:
    """Step 2, eq. (7): move the control point nearest t so the segment passes through the robot, then
    restore the joint with the next segment; the distance left between curve and robot."""
    s: cython.Py_ssize_t = so + 8 * fl.k
    t: cython.double = fl.t
    u: cython.double = 1.0 - t
    w0: cython.double = u * u * u
    w1: cython.double = 3.0 * t * u * u
    w2: cython.double = 3.0 * t * t * u
    w3: cython.double = t * t * t
    j: cython.int = 0 if t <= 0.25 else (1 if t <= 0.5 else (2 if t <= 0.75 else 3))
    if j == 3 and fl.k == fl.last and b.par[P_PIN_GOAL] != 0.0:
        j = 2  # the goal stays where it was drawn
    weight: cython.double = w0 if j == 0 else (w1 if j == 1 else (w2 if j == 2 else w3))
    cx: cython.double = w0 * b.segs[s] + w1 * b.segs[s + 2] + w2 * b.segs[s + 4] + w3 * b.segs[s + 6]
    cy: cython.double = w0 * b.segs[s + 1] + w1 * b.segs[s + 3] + w2 * b.segs[s + 5] + w3 * b.segs[s + 7]
    b.segs[s + 2 * j] += (px - cx) / max2(weight, PIN_MIN_WEIGHT)
    b.segs[s + 2 * j + 1] += (py - cy) / max2(weight, PIN_MIN_WEIGHT)
    bx: cython.double
    by: cython.double
    bx, by = bz_eval(b.segs, s, t)
    residual: cython.double = len2d(bx - px, by - py)
    nx: cython.Py_ssize_t = s + 8
    handle: cython.double
    ox: cython.double
    oy: cython.double
    on: cython.double
    if b.par[P_PROPAGATE] != 0.0 and fl.k < fl.last and j >= 2:
        handle = len2d(b.segs[nx + 2] - b.segs[nx], b.segs[nx + 3] - b.segs[nx + 1])
        ox = b.segs[s + 6] - b.segs[s + 4]
        oy = b.segs[s + 7] - b.segs[s + 5]
        on = len2d(ox, oy)
        if on > HANDLE_MIN_M:
            b.segs[nx] = b.segs[s + 6]
            b.segs[nx + 1] = b.segs[s + 7]
            b.segs[nx + 2] = b.segs[s + 6] + handle * ox / on
            b.segs[nx + 3] = b.segs[s + 7] + handle * oy / on
    return residual


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def direction(
    b: Buffers,
    fl: Follow,
    so: cython.Py_ssize_t,
) -> cython.void:
    """Step 3, eq. (6): the unit direction vector p'(t) (p''(t) where the curve stops, at a cusp)."""
    s: cython.Py_ssize_t = so + 8 * fl.k
    dx: cython.double
    dy: cython.double
    dx, dy = bz_d1(b.segs, s, fl.t)
    sp: cython.double = len2d(dx, dy)
    if sp < HANDLE_MIN_M:
        dx, dy = bz_d2(b.segs, s, fl.t)
        sp = len2d(dx, dy)
    fl.upx = dx / sp if sp > 0 else dx
    fl.upy = dy / sp if sp > 0 else dy


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def safety_margin(
    b: Buffers,
    body_m: cython.double,
) -> cython.double:
    return 0.5 * body_m + MARGIN_BEYOND_RADIUS_M if b.par[P_SAFETY_MARGIN] < 0 else b.par[P_SAFETY_MARGIN]


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def steer(
    b: Buffers,
    fl: Follow,
    acc: Avoid,
    meet: Meeting,
    w: World,
    st: Statics,
    nb: Neighbours,
    ro: cython.Py_ssize_t,
    so: cython.Py_ssize_t,
    px: cython.double,
    py: cython.double,
    psi: cython.double,
    vx: cython.double,
    vy: cython.double,
    heading_goal: cython.double,
) -> cython.void:
    """Step 3, the motor schemas: the path direction summed with avoid-static, avoid-moving and dodge
    gives the heading to steer to; braking and yielding bound the speed. With P_PLANNED, the static
    obstacles are measured from the planned path too (schemas.plan_ahead, planned_influence)."""
    margin: cython.double = safety_margin(b, b.rb[ro + R_BODY])
    hx: cython.double = cos(psi)
    hy: cython.double = sin(psi)
    brake: cython.double = b.par[P_OBSTACLE_BRAKE]
    swirl: cython.bint = b.par[P_SWIRL] != 0.0
    # The planned path, which avoid_statics measures the obstacles from (when one is within its sphere).
    st.path = b.orig
    st.path_o = so
    st.path_k = fl.k
    st.path_last = fl.last
    st.path_t = fl.t
    acc.reset()
    avoid_statics(
        acc, w, st, b.par, px, py, margin, swirl, fl.upx, fl.upy, hx, hy, brake, b.par[P_PLANNED] != 0.0
    )  # fmt: skip
    meet.setup(
        px, py, hx, hy, fl.upx, fl.upy, vx, vy, b.par, swirl, fl.upx, fl.upy, 0.5 * b.rb[ro + R_BODY],
        b.rb[ro + R_VMAX], margin, brake, b.par[P_YIELD] != 0.0, False, acc,
    )  # fmt: skip
    meet_all(meet, w.moving, w.n_moving, nb)
    cvx: cython.double = b.par[P_PATH_GAIN] * fl.upx + acc.vx + meet.dvx
    cvy: cython.double = b.par[P_PATH_GAIN] * fl.upy + acc.vy + meet.dvy
    fl.psi_d = atan2(cvy, cvx) if len2d(cvx, cvy) > DIRECTION_MIN else heading_goal
    vmax: cython.double = b.rb[ro + R_VMAX]
    limit: cython.double = vmax
    if brake > 0:
        limit = clamp(acc.stop, min2(b.par[P_CREEP], vmax), vmax)
    fl.limit = min2(limit, meet.yield_limit)
    fl.yielding = isfinite(meet.yield_limit)
    fl.avoiding = acc.strongest > 0 or isfinite(meet.soonest) or fl.yielding
    robots: cython.Py_ssize_t = meet.robots if b.par[P_ORCA] != 0.0 else 0
    discs: cython.Py_ssize_t = w.n_moving if b.par[P_ORCA_DISCS] != 0.0 else 0
    if robots > 0 or discs > 0:
        fl.avoiding = (
            among_others(b, fl, nb, w, robots, discs, ro, px, py, vx, vy, hx, hy, limit) or fl.avoiding
        )


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def among_others(
    b: Buffers,
    fl: Follow,
    nb: Neighbours,
    w: World,
    k: cython.Py_ssize_t,
    discs: cython.Py_ssize_t,
    ro: cython.Py_ssize_t,
    px: cython.double,
    py: cython.double,
    vx: cython.double,
    vy: cython.double,
    hx: cython.double,
    hy: cython.double,
    bound: cython.double,
) -> cython.bint:
    """Step 3 among other robots and moving discs (beyond the paper; ``online.orca``): the velocity
    the schemas prefer (their heading at the speed limit) changed as little as keeps every robot and
    disc within range apart for the horizon, each robot taking half the avoiding (all of it from one
    that does not drive, over ORCA_STILL_HORIZON_S) and all of it from a disc, which does not avoid;
    its direction is the heading to steer to and its length the speed limit. The robots are the k
    nearby that meet_all found (nb.grid.found[:k]), the discs the world's first ``discs``; one to
    overtake (schemas.overtaken, heading (hx, hy)) over OVERTAKE_HORIZON_S, with
    OVERTAKE_CLEARANCE_M more room. The speed may be up to ``bound``, the limit before any yield or
    follow: those slow the velocity preferred, not the way out of a disc's way (yielding at 0.04 m/s
    to a disc that then came at it, a robot had no velocity to get out of its way by, and the shield
    backed it to and fro: corpus disc-0082). Whether any was near enough to change the velocity."""
    lines: Lines = fl.lines
    lines.count = 0
    a: cython.Py_ssize_t
    jj: cython.Py_ssize_t
    rx: cython.double
    ry: cython.double
    reach: cython.double = b.par[P_DODGE_RANGE]
    r_i: cython.double = 0.5 * b.rb[ro + R_BODY]
    prefer_x: cython.double = fl.limit * cos(fl.psi_d)
    prefer_y: cython.double = fl.limit * sin(fl.psi_d)
    drives: cython.bint
    passing: cython.bint
    ox: cython.double
    oy: cython.double
    for a in range(k):
        jj = nb.grid.found[a]
        rx = nb.rx[jj] - px
        ry = nb.ry[jj] - py
        if rx * rx + ry * ry > reach * reach:
            continue
        drives = nb.driving[jj] != 0
        # Round one that does not drive, the half-plane is taken at the preferred velocity, not the
        # robot's own (van den Berg et al. 2011, on choosing v_opt: v_pref): the robot passes on the side
        # its path goes. From its own velocity, a robot that had drifted to the other side kept to it,
        # slowing as the preferred velocity turned into the robot standing there, and stopped.
        ox = vx if drives else prefer_x
        oy = vy if drives else prefer_y
        add_robot(
            lines, rx, ry, ox - nb.rvx[jj], oy - nb.rvy[jj], r_i + nb.rr[jj] + b.par[P_DODGE_MARGIN],
            b.par[P_HORIZON] if drives else min2(b.par[P_HORIZON], ORCA_STILL_HORIZON_S),
            ORCA_RESOLVE_S, ox, oy, share_of(drives),
        )  # fmt: skip
    q: cython.Py_ssize_t
    o: cython.Py_ssize_t
    for q in range(discs):
        o = 5 * q
        rx = w.moving[o] - px
        ry = w.moving[o + 1] - py
        if rx * rx + ry * ry > reach * reach:
            continue
        passing = overtaken(hx, hy, w.moving[o + 2], w.moving[o + 3], b.rb[ro + R_VMAX])
        # Taken at the preferred velocity, as round a robot standing still: the nearest edge of the
        # truncated velocity obstacle. Taken at the robot's own, twice the runs were serious (0033).
        add_robot(
            lines, rx, ry, prefer_x - w.moving[o + 2], prefer_y - w.moving[o + 3],
            r_i + w.moving[o + 4] + b.par[P_DODGE_MARGIN] + (OVERTAKE_CLEARANCE_M if passing else 0.0),
            OVERTAKE_HORIZON_S if passing else b.par[P_HORIZON],
            ORCA_RESOLVE_S, prefer_x, prefer_y, 1.0,
        )  # fmt: skip
    if lines.count == 0:
        return False
    solve(lines, bound, prefer_x, prefer_y)
    speed: cython.double = len2d(lines.vx, lines.vy)
    changed: cython.bint = len2d(lines.vx - prefer_x, lines.vy - prefer_y) > ORCA_CHANGED_M_S
    if speed > DIRECTION_MIN:
        fl.psi_d = atan2(lines.vy, lines.vx)
    fl.limit = speed
    return changed


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def bend_allows(
    kappa: cython.double,
    amax: cython.double,
    vmax: cython.double,
    half_track: cython.double,
    creep: cython.double,
) -> cython.double:
    """The fastest a bend of curvature ``kappa`` allows: the centrifugal bound of eqs. 9-10 and the
    outer wheel's V_max. Never below the creep speed: at a cusp (a hairpin's tip) the bend allows
    nothing, and a robot come to rest just short of its sample would never pass it (issue 24: a
    triangle's tip held a robot for 37 s, until the waypoint was given up)."""
    return max2(min2(sqrt(amax / max2(kappa, 1e-12)), vmax / (1.0 + half_track * kappa)), creep)


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def bend_limit(
    b: Buffers,
    fl: Follow,
    so: cython.Py_ssize_t,
    ro: cython.Py_ssize_t,
    progress: cython.double,
) -> tuple[cython.double, cython.double]:
    """Beyond the paper: the fastest the robot may go now and still slow, at its tangential bound, to
    what each bend ahead allows (the centrifugal bound of eqs. 9-10 and the outer wheel's V_max at the
    bend's curvature), looked at where the robot is and in LOOK_STEPS points along its stopping
    distance and LOOK_BEYOND_M more of the path as modified on-line; and the slowest any of those bends
    allows. A point's bend is the sharper of its curvature and the tangent's turn from the point
    before over their distance. What the planned
    speed profile does for the whole route, done on the path the robot will drive next. The points
    are at whole steps of the route's ``progress``, so that looked at again they are the same points
    (a grid that slid with the robot could see a bend's sharpest point now and miss it next); the
    steps the bound still rises by are left to the speed-up bound (reference_speeds, decision 0029)."""
    decel: cython.double = b.rb[ro + R_ACCEL]
    amax: cython.double = b.rb[ro + R_AMAX]
    vmax: cython.double = b.rb[ro + R_VMAX]
    half_track: cython.double = 0.5 * b.rb[ro + R_TRACK]
    creep: cython.double = min2(b.par[P_CREEP], vmax)
    reach: cython.double = vmax * vmax / (2.0 * decel) + LOOK_BEYOND_M
    ds: cython.double = reach / LOOK_STEPS
    k: cython.longlong = fl.k
    t: cython.double = fl.t
    o: cython.Py_ssize_t = so + 8 * k
    limit: cython.double = INFINITY
    slowest: cython.double = INFINITY
    along: cython.double = 0.0
    step: cython.double = ds - fmod(max2(progress, 0.0), ds)
    _step: cython.int
    dx: cython.double
    dy: cython.double
    ex: cython.double
    ey: cython.double
    sp: cython.double
    kappa: cython.double
    bend: cython.double
    dx, dy = bz_d1(b.segs, o, t)
    sp = len2d(dx, dy)
    ux: cython.double = dx / sp if sp >= HANDLE_MIN_M else 0.0
    uy: cython.double = dy / sp if sp >= HANDLE_MIN_M else 0.0
    if sp >= HANDLE_MIN_M:
        # The bend the robot is in, so that it allows the same speed wherever the points fall.
        ex, ey = bz_d2(b.segs, o, t)
        limit = bend_allows(fabs(dx * ey - dy * ex) / (sp * sp * sp), amax, vmax, half_track, creep)
        slowest = limit
    turned: cython.double
    for _step in range(LOOK_STEPS):
        # sp is |p'(t)| where the step starts (the robot's point, or the last point looked at).
        t += step / max2(sp, HANDLE_MIN_M)
        if t > 1.0:
            if k >= fl.last:
                break
            k += 1
            o += 8
            t = 0.0
        along += step
        dx, dy = bz_d1(b.segs, o, t)
        ex, ey = bz_d2(b.segs, o, t)
        sp = len2d(dx, dy)
        if sp < HANDLE_MIN_M:
            step = ds
            continue
        kappa = fabs(dx * ey - dy * ex) / (sp * sp * sp)
        # A bend sharper than the points show: the tangent turned by more between them than their
        # curvature says (a hairpin's tip lies between two points, and is never at one).
        turned = fabs(atan2(ux * dy - uy * dx, ux * dx + uy * dy))
        kappa = max2(kappa, turned / step)
        ux = dx / sp
        uy = dy / sp
        step = ds
        bend = bend_allows(kappa, amax, vmax, half_track, creep)
        limit = min2(limit, sqrt(bend * bend + 2.0 * decel * along))
        slowest = min2(slowest, bend)
    return limit, slowest


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def bend_speed(
    b: Buffers,
    fl: Follow,
    fo: cython.Py_ssize_t,
    so: cython.Py_ssize_t,
    ro: cython.Py_ssize_t,
) -> cython.double:
    """:func:`bend_limit`, looked at again each LOOK_REFRESH_M of progress; in between, what it allowed
    less what the robot has since come nearer the bends (v^2 - 2 a s: where the bound binds, the same),
    but never below the slowest of those bends (nearer, none allows less)."""
    progress: cython.double = b.f[fo + F_PROGRESS]
    since: cython.double = progress - b.f[fo + F_BEND_FROM]
    speed: cython.double
    slowest: cython.double
    if since >= 0.0 and since < LOOK_REFRESH_M:
        return max2(
            sqrt(max2(b.f[fo + F_BEND_V2] - 2.0 * b.rb[ro + R_ACCEL] * since, 0.0)), b.f[fo + F_BEND_SLOWEST]
        )
    speed, slowest = bend_limit(b, fl, so, ro, progress)
    b.f[fo + F_BEND_V2] = speed * speed
    b.f[fo + F_BEND_SLOWEST] = slowest
    b.f[fo + F_BEND_FROM] = progress
    return speed


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def wheel_dwell(
    b: Buffers, at: cython.Py_ssize_t, since: cython.Py_ssize_t, v: cython.double, hold: cython.bint
) -> cython.double:
    """Beyond the paper: a wheel reference that would turn the wheel the other way at less than
    WHEEL_CREEP_M_S, within WHEEL_DWELL_S of its last reversal, holds the wheel at rest (a motor
    drive's reversal delay, for a wheel hovering about rest). Where the turn radius is near half the
    track, the inner wheel is near rest, and each tick's small change of the turn rate flipped it
    (issue 24: chatter in tight corners and hairpins). A reversal beyond that speed is a turn asked
    for and goes through at once: delayed, a robot turning on the spot swung to and fro about its
    heading for seconds (safety seed 0). Only with ``hold``: an avoiding robot turns away at once
    (held, one backed into a disc, safety seed 133). b.f[at] keeps the wheel's last direction,
    b.f[since] the time since it last changed."""
    b.f[since] += b.par[P_DT]
    if fabs(v) <= WHEEL_REST_M_S:
        return v
    way: cython.double = 1.0 if v > 0.0 else -1.0
    if way != b.f[at]:
        if hold and b.f[at] != 0.0 and b.f[since] < WHEEL_DWELL_S and fabs(v) < WHEEL_CREEP_M_S:
            return 0.0
        b.f[at] = way
        b.f[since] = 0.0
    return v


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def reference_speeds(
    b: Buffers,
    fl: Follow,
    fo: cython.Py_ssize_t,
    so: cython.Py_ssize_t,
    sfo: cython.Py_ssize_t,
    ro: cython.Py_ssize_t,
    px: cython.double,
    py: cython.double,
    psi: cython.double,
    v_now: cython.double,
    w_now: cython.double,
) -> tuple[cython.double, cython.double]:
    """Step 4: eq. (8) from the heading error, the centrifugal bound of eqs. (9)-(10), and (beyond the
    paper) the speed that stops at the goal, the speed the robot can slow down from before the bends
    ahead (``bend_limit``), a speed-up no faster than its tangential bound and, on a robot with
    dynamics, the centrifugal bound kept by the robot as well as by the command (``held_by_robot``)."""
    dt: cython.double = b.par[P_DT]
    theta: cython.double = wrap_pi(fl.psi_d - psi)
    rate: cython.double = theta / (b.par[P_HEADING_TIME] if b.par[P_HEADING_TIME] > 0 else dt)
    left: cython.double = INFINITY
    if b.par[P_GOAL_DECEL] > 0:
        left = partial_length(b.segs, so + 8 * fl.k, fl.t, 1.0, 8) + b.sfx[sfo + fl.k + 1]
        # The last few centimetres aim at the goal itself, ever more gently: eq. (7) bends what is left
        # of the path ever harder through a robot a few millimetres off it, and following that bend
        # only takes the robot round the goal.
        if left < GOAL_STRAIGHT_M:
            goal: cython.Py_ssize_t = so + 8 * fl.last + 6
            aim: cython.double = wrap_pi(atan2(b.segs[goal + 1] - py, b.segs[goal] - px) - psi)
            if cos(aim) > 0.0:
                theta = aim
            rate = theta / (b.par[P_HEADING_TIME] if b.par[P_HEADING_TIME] > 0 else dt)
            rate *= min2(max2(left, 0.0) / GOAL_STEADY_M, 1.0)
    vr: cython.double
    vl: cython.double
    limit: cython.double = min2(fl.limit, bend_speed(b, fl, fo, so, ro))
    vr, vl = eq8(rate, limit, b.rb[ro + R_TRACK])
    vr, vl = centrifugal(
        vr, vl, b.f[fo + F_PREV_X], b.f[fo + F_PREV_Y], px, py, cos(fl.psi_d), sin(fl.psi_d), dt,
        b.rb[ro + R_AMAX], b.par[P_CLOSED_FORM] != 0.0, rate, limit,
    )  # fmt: skip
    cap_speed: cython.double
    vf: cython.double
    wf: cython.double
    scale: cython.double
    if b.par[P_GOAL_DECEL] > 0:
        cap_speed = max2(
            min2(sqrt(2.0 * b.par[P_GOAL_DECEL] * max2(left, 0.0)), left / GOAL_APPROACH_S), GOAL_CRAWL_M_S
        )
        vf = 0.5 * (vr + vl)
        scale = cap_speed / (vf if vf > 0 else 1.0) if vf > cap_speed else 1.0
        vr *= scale
        vl *= scale
    if b.par[P_KINEMATIC] == 0.0:
        vr, vl = held_by_robot(vr, vl, v_now, w_now, b.rb[ro + R_TRACK], b.rb[ro + R_AMAX])
    # The command speeds up from the last one no faster than the robot may (its tangential bound), at
    # the turn radius asked: every bound above can rise in a step as what limits it passes (a bend,
    # the robot's own turn rate), and the wheels were sent from one speed to another in a tick.
    # Slowing down is never held back. (A route starts from the robot's speed: Tracker.assign.) The
    # kinematic robot too, though it could follow the step: its reference is Figure 9c's (decision
    # 0032).
    vf = 0.5 * (vr + vl)
    cap_speed = max2(b.f[fo + F_COMMANDED] / dt, 0.0) + b.rb[ro + R_ACCEL] * dt
    if vf > cap_speed:
        # The turn rate falls with the speed (the turn radius is kept) when driving; starting from
        # rest it stays (a robot may turn on the spot), blended up to TURN_KEPT_M_S.
        scale = cap_speed / vf
        wf = 0.5 * (vr - vl) * (scale + (1.0 - scale) * max2(1.0 - cap_speed / TURN_KEPT_M_S, 0.0))
        vr = cap_speed + wf
        vl = cap_speed - wf
    asked: cython.double = vr - vl
    vr = wheel_dwell(b, fo + F_SIGN_R, fo + F_SINCE_R, vr, not fl.avoiding)
    vl = wheel_dwell(b, fo + F_SIGN_L, fo + F_SINCE_L, vl, not fl.avoiding)
    if vr - vl != asked:
        # A wheel held at rest turns the robot about it: both slow to keep the centrifugal bound.
        vf = 0.5 * (vr + vl)
        wf = (vr - vl) / b.rb[ro + R_TRACK]
        if fabs(vf * wf) > b.rb[ro + R_AMAX]:
            scale = sqrt(b.rb[ro + R_AMAX] / fabs(vf * wf))
            vr *= scale
            vl *= scale
    return vr, vl


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def update_status(
    b: Buffers,
    fl: Follow,
    fo: cython.Py_ssize_t,
    io: cython.Py_ssize_t,
    so: cython.Py_ssize_t,
    px: cython.double,
    py: cython.double,
) -> cython.longlong:
    """Step 5: GOAL_REACHED within the goal tolerance; where avoiding has made too little progress
    towards the next waypoint for ``blocked_after_s`` (waiting for a crossing obstacle is not being
    blocked), that waypoint is skipped and the robot goes on to the next (:func:`skip_waypoint`), or,
    the waypoint being the goal, BLOCKED; BLOCKED too where the path ended away from the goal; else
    AVOIDING or FOLLOWING. A robot BLOCKED by something that moves (a disc or a robot nearer than any
    static obstacle) is marked so, and resumes once it has gone (:func:`way_cleared`)."""
    dt: cython.double = b.par[P_DT]
    goal: cython.Py_ssize_t = so + 8 * fl.last + 6
    to_goal: cython.double = len2d(px - b.orig[goal], py - b.orig[goal + 1])
    # Past its nearest approach, within GOAL_CAPTURE_M of the goal on the last segment: a robot that
    # came in off its path (it had been avoiding) and passed the goal a few centimetres off would
    # otherwise turn round and circle it (corpus robots-0080: 2.8 cm off, then 6.5 rad of turning).
    leaving: cython.bint = (
        fl.k == fl.last
        and to_goal <= GOAL_CAPTURE_M
        and to_goal > len2d(b.f[fo + F_PREV_X] - b.orig[goal], b.f[fo + F_PREV_Y] - b.orig[goal + 1])
    )
    ended: cython.bint = (
        fl.at_end
        or (fl.passed and to_goal <= b.par[P_GOAL_TOLERANCE])
        or (fl.k == fl.last and to_goal < b.par[P_GOAL_RADIUS])
        or leaving
    )
    reached: cython.bint = ended and to_goal <= b.par[P_GOAL_TOLERANCE]
    b.iv[io + I_WINDOW_TICKS] += 1
    window_full: cython.bint = b.iv[io + I_WINDOW_TICKS] * dt >= b.par[P_BLOCKED_AFTER]
    seg_end: cython.Py_ssize_t = so + 8 * fl.k + 6
    to_next: cython.double = len2d(px - b.orig[seg_end], py - b.orig[seg_end + 1])
    gained: cython.double = INFINITY if fl.k != b.iv[io + I_WINDOW_K] else b.f[fo + F_WINDOW_START] - to_next
    stuck: cython.bint = fl.avoiding and window_full and gained < b.par[P_BLOCKED_PROGRESS]
    if window_full or fl.yielding:
        b.f[fo + F_WINDOW_START] = to_next
        b.iv[io + I_WINDOW_K] = fl.k
        b.iv[io + I_WINDOW_TICKS] = 0
    if reached:
        return ST_GOAL
    if stuck and not ended and fl.k < fl.last:
        skip_waypoint(b, fo, io, so, fl.k + 1, px, py)
        return ST_AVOIDING
    c: cython.Py_ssize_t = (io // I_COUNT) * C_COUNT
    if stuck or (ended and not reached):
        b.iv[io + I_BLOCKED_BY_MOVING] = min2(b.ct[c + C_MOVING], b.ct[c + C_ROBOT]) < b.ct[c + C_STATIC]
        return ST_BLOCKED
    return ST_AVOIDING if fl.avoiding else ST_FOLLOWING


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def skip_waypoint(
    b: Buffers,
    fo: cython.Py_ssize_t,
    io: cython.Py_ssize_t,
    so: cython.Py_ssize_t,
    k: cython.longlong,
    px: cython.double,
    py: cython.double,
) -> cython.void:
    """Go on to segment k from its start (the waypoint before it is given up): eq. 7 then bends the
    segment through the robot, and progress is measured towards its end anew."""
    seg_end: cython.Py_ssize_t = so + 8 * k + 6
    b.iv[io + I_K] = k
    b.f[fo + F_T] = 0.0
    b.iv[io + I_WINDOW_K] = k
    b.iv[io + I_WINDOW_TICKS] = 0
    b.f[fo + F_WINDOW_START] = len2d(px - b.orig[seg_end], py - b.orig[seg_end + 1])


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def nothing_moving_near(b: Buffers, i: cython.Py_ssize_t) -> cython.bint:
    """Whether no disc and no other robot is within the schemas' sphere of influence of robot i (by
    last tick's contacts): a robot at rest may set off again."""
    c: cython.Py_ssize_t = i * C_COUNT
    return min2(b.ct[c + C_MOVING], b.ct[c + C_ROBOT]) > b.par[P_INFLUENCE]


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def driving_near(
    b: Buffers, i: cython.Py_ssize_t, nb: Neighbours, px: cython.double, py: cython.double
) -> cython.bint:
    """Whether another robot that drives (nb, this tick) is within the schemas' sphere of influence of
    robot i. One that does not (at its goal, BLOCKED) will not move out of the way, and the way back
    meets it by ORCA and the shield: waiting for it too, a robot that had made way for a disc stayed
    1.06 m off its goal for good, 0.5 m from one standing at its own (issue 24)."""
    reach: cython.double = b.par[P_INFLUENCE]
    k: cython.Py_ssize_t = nb.grid.near(px, py, i)
    a: cython.Py_ssize_t
    jj: cython.Py_ssize_t
    for a in range(k):
        jj = nb.grid.found[a]
        if nb.driving[jj] != 0 and len2d(nb.rx[jj] - px, nb.ry[jj] - py) - nb.rr[jj] - nb.rr[i] <= reach:
            return True
    return False


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def way_cleared(
    b: Buffers, i: cython.Py_ssize_t, so: cython.Py_ssize_t, px: cython.double, py: cython.double
) -> cython.bint:
    """Whether robot i, BLOCKED by something that moves, may go on: no disc and no other robot within
    the schemas' sphere of influence any more (by last tick's contacts). It resumes AVOIDING, with its
    progress measured anew."""
    io: cython.Py_ssize_t = i * I_COUNT
    if b.iv[io + I_BLOCKED_BY_MOVING] == 0 or not nothing_moving_near(b, i):
        return False
    k: cython.longlong = b.iv[io + I_K]
    seg_end: cython.Py_ssize_t = so + 8 * k + 6
    b.iv[io + I_BLOCKED_BY_MOVING] = 0
    b.iv[io + I_WINDOW_K] = k
    b.iv[io + I_WINDOW_TICKS] = 0
    b.f[i * F_COUNT + F_WINDOW_START] = len2d(px - b.orig[seg_end], py - b.orig[seg_end + 1])
    b.iv[io + I_STATUS] = ST_AVOIDING
    return True


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def goal_left(
    b: Buffers,
    i: cython.Py_ssize_t,
    so: cython.Py_ssize_t,
    nb: Neighbours,
    meet: Meeting,
    w: World,
    px: cython.double,
    py: cython.double,
    psi: cython.double,
) -> cython.bint:
    """Whether robot i (heading psi), at its goal, has been moved off it by more than the goal
    tolerance (it made way for a disc or the shield backed it away) and may go back: no other robot
    that drives within the schemas' sphere of influence (driving_near), and no disc that a robot
    standing here would have to dodge (schemas.would_dodge) or that comes by the goal (comes_by). Its
    last segment becomes the straight way back, from where it is to the goal, driven from its start
    (skip_waypoint) without catching up on the drawn segment (I_RETURNING), AVOIDING. A robot a disc
    had pushed 0.71 m off its goal stayed there (issue 24, corpus disc-0106); sent back along the drawn
    segment, one pushed beyond the goal was caught up to the segment's end and crawled on away from it.
    A goal behind the robot (more than 90 degrees off its heading) is driven back to backwards
    (RETURNING_BACKWARDS), as the dodge at rest drove it off: turned round to drive forwards, robots
    that had made way for a disc turned 5 to 7 rad in all, and looped (issue 24, corpus disc-0168,
    disc-50091)."""
    io: cython.Py_ssize_t = i * I_COUNT
    fo: cython.Py_ssize_t = i * F_COUNT
    last: cython.longlong = b.iv[io + I_NSEG] - 1
    goal: cython.Py_ssize_t = so + 8 * last + 6
    gx: cython.double = b.orig[goal]
    gy: cython.double = b.orig[goal + 1]
    if len2d(px - gx, py - gy) <= b.par[P_GOAL_TOLERANCE] or driving_near(b, i, nb, px, py):
        return False
    # A disc that a robot standing here would have to dodge, or that will come by the goal before the
    # robot is back there (at half its top speed) and the dodge's horizon more, holds the way back; one
    # that will pass both does not, however near it is now. (While any disc was within the sphere of
    # influence, 60 of the safety bench's 900 robots waited 0.3-2.9 m off their goals at 40 s, as
    # looping discs came by again. Judged at the goal over the dodge's 2 s horizon alone, a slow disc
    # 2.5 s off let the robot drive back into its way.)
    ro: cython.Py_ssize_t = i * R_COUNT
    radius: cython.double = 0.5 * b.rb[ro + R_BODY]
    vmax: cython.double = b.rb[ro + R_VMAX]
    margin: cython.double = safety_margin(b, b.rb[ro + R_BODY])
    hx: cython.double = cos(psi)
    hy: cython.double = sin(psi)
    if would_dodge(meet, w, nb, b.par, px, py, hx, hy, radius, vmax, margin) or comes_by(
        w, b.par, gx, gy, radius, b.par[P_HORIZON] + len2d(px - gx, py - gy) / (0.5 * vmax)
    ):
        return False
    s: cython.Py_ssize_t = so + 8 * last
    j: cython.int
    for j in range(4):
        b.segs[s + 2 * j] = px + (gx - px) * j / 3.0
        b.segs[s + 2 * j + 1] = py + (gy - py) * j / 3.0
    skip_waypoint(b, fo, io, so, last, px, py)
    # Eq. (5) measures the first step along the way back, not along the tangent it arrived on.
    away: cython.double = len2d(gx - px, gy - py)
    b.f[fo + F_PREV_X] = px
    b.f[fo + F_PREV_Y] = py
    b.f[fo + F_PREV_UX] = (gx - px) / away
    b.f[fo + F_PREV_UY] = (gy - py) / away
    b.f[fo + F_BACK_X] = px
    b.f[fo + F_BACK_Y] = py
    b.f[fo + F_HEADING_GOAL] = atan2(gy - py, gx - px)
    backwards: cython.bint = (gx - px) * cos(psi) + (gy - py) * sin(psi) < 0.0
    b.iv[io + I_RETURNING] = RETURNING_BACKWARDS if backwards else RETURNING_FORWARDS
    # Set off from rest, the wheels have no last direction (backing, they also swap sides).
    b.f[fo + F_SIGN_R] = 0.0
    b.f[fo + F_SIGN_L] = 0.0
    b.iv[io + I_STATUS] = ST_AVOIDING
    return True


# ---- The tick ------------------------------------------------------------------------------------


def _flat(a: object, name: str, kind: str, count: int, writable: bool) -> np.ndarray:
    """``a`` as the flat view the tick reads (and writes): C-contiguous, float64 or int64, ``count``
    items (any if negative)."""
    dtype = np.float64 if kind == "d" else np.int64
    if not isinstance(a, np.ndarray) or a.dtype != dtype or not a.flags.c_contiguous:
        raise ValueError(f"step: {name} must be a C-contiguous {np.dtype(dtype).name} array")
    if writable and not a.flags.writeable:
        raise ValueError(f"step: {name} must be writable")
    if count >= 0 and a.size != count:
        raise ValueError(f"step: {name} must have {count} items, not {a.size}")
    return a.reshape(-1)


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def drive(
    b: Buffers,
    i: cython.Py_ssize_t,
    fl: Follow,
    acc: Avoid,
    meet: Meeting,
    w: World,
    st: Statics,
    nb: Neighbours,
    pl: Plant,
    cap: cython.Py_ssize_t,
    px: cython.double,
    py: cython.double,
) -> tuple[cython.double, cython.double]:
    """A following (or avoiding) robot through the paper's steps; its reference wheel speeds. On the
    way back to its goal backwards (goal_left), the steps see the robot turned round, its rear for its
    front, and the wheels it is sent are swapped and reversed."""
    fo: cython.Py_ssize_t = i * F_COUNT
    io: cython.Py_ssize_t = i * I_COUNT
    ro: cython.Py_ssize_t = i * R_COUNT
    so: cython.Py_ssize_t = i * cap * 8
    backwards: cython.bint = b.iv[io + I_RETURNING] == RETURNING_BACKWARDS
    psi: cython.double = wrap_pi(pl.psi[i] + M_PI) if backwards else pl.psi[i]
    v_now: cython.double = -pl.v[i] if backwards else pl.v[i]
    fl.k = b.iv[io + I_K]
    fl.last = b.iv[io + I_NSEG] - 1
    advance_along(b, fl, fo, so, px, py, b.iv[io + I_RETURNING] != 0)
    b.iv[io + I_K] = fl.k
    b.out[i * O_COUNT + O_RESIDUAL] = rewrite_through(b, fl, so, px, py)
    direction(b, fl, so)
    steer(
        b,
        fl,
        acc,
        meet,
        w,
        st,
        nb,
        ro,
        so,
        px,
        py,
        psi,
        nb.rvx[i],
        nb.rvy[i],
        b.f[fo + F_HEADING_GOAL],
    )
    vr: cython.double
    vl: cython.double
    vr, vl = reference_speeds(b, fl, fo, so, i * (cap + 1), ro, px, py, psi, v_now, pl.w[i])
    status: cython.longlong = update_status(b, fl, fo, io, so, px, py)
    if status >= ST_BLOCKED:
        vr = 0.0
        vl = 0.0
    if status == ST_GOAL:
        # Arrived: the wheels are held where they are, not brought on to where the reference had run.
        b.ra[2 * i] = pl.pr[i]
        b.ra[2 * i + 1] = pl.pl[i]
    b.iv[io + I_STATUS] = status
    b.f[fo + F_PREV_X] = px
    b.f[fo + F_PREV_Y] = py
    b.f[fo + F_PREV_UX] = fl.upx
    b.f[fo + F_PREV_UY] = fl.upy
    b.f[fo + F_HEADING_GOAL] = fl.psi_d
    if backwards:
        vr, vl = -vl, -vr
    return vr, vl


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def rest(
    b: Buffers,
    i: cython.Py_ssize_t,
    meet: Meeting,
    acc: Avoid,
    w: World,
    st: Statics,
    nb: Neighbours,
    pl: Plant,
    px: cython.double,
    py: cython.double,
) -> tuple[cython.double, cython.double]:
    """A robot at its goal or blocked: out of a moving disc's way, or (blocked) backing off what is
    ahead of it."""
    ro: cython.Py_ssize_t = i * R_COUNT
    vr: cython.double = 0.0
    vl: cython.double = 0.0
    psi: cython.double = pl.psi[i]
    margin: cython.double = safety_margin(b, b.rb[ro + R_BODY])
    vmax: cython.double = b.rb[ro + R_VMAX]
    brake: cython.double = b.par[P_OBSTACLE_BRAKE]
    speed: cython.double
    if b.par[P_DODGE_AT_REST] != 0.0 and w.n_moving > 0:
        vr, vl = dodge_at_rest(
            vr, vl, w, st, nb, b.par, b.rb, ro, px, py, cos(psi), sin(psi), nb.rvx[i], nb.rvy[i], margin,
            vmax, brake, psi, b.par[P_DT], meet,
        )  # fmt: skip
    if (
        b.iv[i * I_COUNT + I_STATUS] == ST_BLOCKED
        and vr == 0.0
        and vl == 0.0
        and b.par[P_BLOCKED_STANDOFF] > 0.0
    ):
        speed = back_off(
            w, st, nb, b.par, px, py, cos(psi), sin(psi), 0.5 * b.rb[ro + R_BODY], vmax, margin, brake, acc
        )
        vr = -speed
        vl = -speed
    return vr, vl


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def contacts_at(
    b: Buffers,
    i: cython.Py_ssize_t,
    w: World,
    st: Statics,
    pl: Plant,
    grid: Grid,
) -> cython.void:
    """The nearest static obstacle, wall, moving disc and robot at robot i's new position, a tick on
    (the discs carried on by their velocity over the tick; the robots only within the grid's cell)."""
    px: cython.double = pl.x[i]
    py: cython.double = pl.y[i]
    r_i: cython.double = 0.5 * b.rb[i * R_COUNT + R_BODY]
    c: cython.Py_ssize_t = i * C_COUNT
    M: cython.Py_ssize_t = w.n_static
    m: cython.Py_ssize_t
    q: cython.Py_ssize_t
    a: cython.Py_ssize_t
    jj: cython.Py_ssize_t
    gap: cython.double
    centres: cython.double
    static_surfaces(w, b.par, px, py, st)
    b.ct[c + C_STATIC] = INFINITY
    b.ct[c + C_STATIC_INDEX] = -1
    for m in range(M - 1):
        if st.dist[m] - r_i < b.ct[c + C_STATIC]:
            b.ct[c + C_STATIC] = st.dist[m] - r_i
            b.ct[c + C_STATIC_INDEX] = m
    b.ct[c + C_WALL] = st.dist[M - 1] - r_i
    b.ct[c + C_MOVING] = INFINITY
    b.ct[c + C_MOVING_INDEX] = -1
    dt: cython.double = b.par[P_DT]
    for q in range(w.n_moving):
        gap = (
            len2d(
                px - (w.moving[5 * q] + dt * w.moving[5 * q + 2]),
                py - (w.moving[5 * q + 1] + dt * w.moving[5 * q + 3]),
            )
            - w.moving[5 * q + 4]
            - r_i
        )
        if gap < b.ct[c + C_MOVING]:
            b.ct[c + C_MOVING] = gap
            b.ct[c + C_MOVING_INDEX] = q
    b.ct[c + C_ROBOT] = INFINITY
    b.ct[c + C_ROBOT_INDEX] = -1
    k: cython.Py_ssize_t = grid.near(px, py, i)
    for a in range(k):
        jj = grid.found[a]
        centres = len2d(px - pl.x[jj], py - pl.y[jj])
        gap = centres - r_i - 0.5 * b.rb[jj * R_COUNT + R_BODY]
        if centres <= grid.cell and gap < b.ct[c + C_ROBOT]:
            b.ct[c + C_ROBOT] = gap
            b.ct[c + C_ROBOT_INDEX] = jj


_PLANT_NAMES = ("x", "y", "heading", "speed", "yaw rate", "wheel right", "wheel left")


@cython.cclass
class Fleet:
    """Per-tick scratch for n robots among n_moving discs: the robots as they were before the plant
    moved (positions, velocities, radii, who the shield steered), their grid, and the stages'
    accumulators (ORCA's half-planes: one for each other robot and each disc)."""

    rx: cython.double[::1]
    ry: cython.double[::1]
    rvx: cython.double[::1]
    rvy: cython.double[::1]
    rr: cython.double[::1]
    fleeing: cython.uchar[::1]
    driving: cython.uchar[::1]
    grid: Grid
    nb: Neighbours
    fl: Follow
    acc: Avoid
    meet: Meeting

    def __init__(self, n, n_moving):
        self.rx, self.ry, self.rvx, self.rvy, self.rr = (np.zeros(n + 1) for _ in range(5))
        self.fleeing = np.zeros(n + 1, dtype=np.uint8)
        self.driving = np.zeros(n + 1, dtype=np.uint8)
        self.grid = Grid(n + 1)
        self.nb = Neighbours(
            self.grid, self.rx, self.ry, self.rvx, self.rvy, self.rr, self.fleeing, False, self.driving
        )
        self.fl = Follow()
        self.fl.lines = Lines(n + n_moving + 1)
        self.acc = Avoid()
        self.meet = Meeting()
        self.meet.acc = self.acc


@cython.cfunc
@cython.exceptval(check=False)
def _most_sensed(ss: cython.longlong[::1], n: cython.Py_ssize_t) -> cython.longlong:
    """The most discs one robot senses; -1 if ``sensed_start`` decreases somewhere."""
    most: cython.longlong = 0
    i: cython.Py_ssize_t
    for i in range(n):
        if ss[i + 1] < ss[i]:
            return -1
        most = max(most, ss[i + 1] - ss[i])
    return most


@cython.cclass
class Engine:
    """The tick of one simulator, with what it keeps from tick to tick: the checked views of the
    simulator's arrays (it hands the same ones every tick; any that changes is checked again), the
    world, and scratch sized for the fleet."""

    held: list
    pl: Plant
    b: Buffers
    world: World
    sizes: tuple
    most_sensed: cython.longlong
    st: Statics
    scratch: ShieldScratch
    fleet: Fleet

    def __init__(self):
        self.held = []
        self.b = Buffers()
        self.sizes = ()
        self.most_sensed = 0

    def step(
        self, x, y, psi, v, w, phi_r, phi_l, robots, tracker_f, tracker_i, shield_state, segments, original,
        suffix, ref_angle, prev_rate_error, circles, edges, grid_nearest, grid_dist, grid_meta, moving,
        params, out, contacts, seen, sensed, sensed_start, cap, n_polygons,
    ) -> None:  # fmt: skip
        """One tick of every robot, in place (see ``sim.Simulator``). ``seen`` (n, 2) are the positions
        the tracker is given (with any noise); robot i alone sees the discs ``sensed[sensed_start[i]:
        sensed_start[i + 1]]`` (rows of x, y, r). Arrays handed again (the same objects) are not checked
        again; ``moving`` is read anew every tick."""
        held = [x, y, psi, v, w, phi_r, phi_l, robots, tracker_f, tracker_i, shield_state, segments, original]
        held += [suffix, ref_angle, prev_rate_error, params, cap, out, contacts, seen, sensed, sensed_start]
        held += [circles, edges, grid_nearest, grid_dist, grid_meta, n_polygons]
        k: cython.Py_ssize_t
        same: cython.bint = len(self.held) == len(held)
        if same:
            for k in range(len(held)):
                if held[k] is not self.held[k]:
                    same = False
                    break
        if not same:
            self._hold(held)
        world: World = self.world
        world.moving = _flat(moving, "moving", "d", -1, False)
        world.n_moving = world.moving.shape[0] // 5
        n: cython.Py_ssize_t = self.pl.x.shape[0]
        sizes = (world.n_static, world.n_moving, n, self.most_sensed, world.n_circles)
        if sizes != self.sizes:
            self.sizes = sizes
            self.st = Statics(world.n_static, self.held[21])  # sensed, checked in _hold
            self.scratch = ShieldScratch(
                world.n_moving, n, world.n_static + self.most_sensed, world.n_circles, self.b.par
            )
            self.fleet = Fleet(n, world.n_moving)
        _tick(self.b, n, self.pl, world, self.st, self.scratch, self.fleet, cap)

    def _hold(self, held: list) -> None:
        """Check the simulator's arrays and keep their views (``held``: as :meth:`step` lists them)."""
        self.sizes = ()  # the scratch is built anew for new parameters
        x, y, psi, v, w, phi_r, phi_l, robots, tracker_f, tracker_i, shield_state = held[:11]
        segments, original, suffix = held[11:14]
        ref_angle, prev_rate_error, params, cap, out, contacts, seen, sensed, sensed_start = held[14:23]
        circles, edges, grid_nearest, grid_dist, grid_meta, n_polygons = held[23:]
        n = _flat(x, "x", "d", -1, True).shape[0]
        plant = (x, y, psi, v, w, phi_r, phi_l)
        self.pl = Plant(*(_flat(a, name, "d", n, True) for a, name in zip(plant, _PLANT_NAMES, strict=True)))
        b: Buffers = self.b
        b.rb = _flat(robots, "robots", "d", n * R_COUNT, False)
        b.f = _flat(tracker_f, "tracker_f", "d", n * F_COUNT, True)
        b.iv = _flat(tracker_i, "tracker_i", "i", n * I_COUNT, True)
        b.sh = _flat(shield_state, "shield_state", "d", n * S_COUNT, True)
        b.segs = _flat(segments, "segments", "d", n * cap * 8, True)
        b.orig = _flat(original, "original", "d", n * cap * 8, False)
        b.sfx = _flat(suffix, "suffix", "d", n * (cap + 1), False)
        b.ra = _flat(ref_angle, "ref_angle", "d", 2 * n, True)
        b.pe = _flat(prev_rate_error, "prev_rate_error", "d", 2 * n, True)
        b.par = _flat(params, "params", "d", P_COUNT, False)
        b.out = _flat(out, "out", "d", n * O_COUNT, True)
        b.ct = _flat(contacts, "contacts", "d", n * C_COUNT, True)
        b.seen = _flat(seen, "seen", "d", 2 * n, False)
        b.ss = _flat(sensed_start, "sensed_start", "i", n + 1, False)
        sensed_v: cython.double[::1] = _flat(sensed, "sensed", "d", -1, False)
        if b.ss[n] * 3 > sensed_v.shape[0] or b.ss[0] != 0:
            raise ValueError("step: sensed_start does not index sensed")
        self.most_sensed = _most_sensed(b.ss, n)
        if self.most_sensed < 0:
            raise ValueError("step: sensed_start must not decrease")
        self.world = World(
            circles, edges, n_polygons, grid_nearest, grid_dist, grid_meta, np.zeros(0), (0,) * 4
        )
        par: cython.double[::1] = b.par
        self.world.wx0, self.world.wy0, self.world.wx1, self.world.wy1 = (
            par[P_WALL_X0],
            par[P_WALL_Y0],
            par[P_WALL_X1],
            par[P_WALL_Y1],
        )
        self.held = list(held)


@cython.cfunc
def _tick(
    b: Buffers,
    n: cython.Py_ssize_t,
    pl: Plant,
    w: World,
    st: Statics,
    scratch: ShieldScratch,
    fleet: Fleet,
    cap: cython.Py_ssize_t,
) -> cython.void:
    i: cython.Py_ssize_t
    # The robots before the plant moves: the discs every robot sees this tick.
    rxv: cython.double[::1] = fleet.rx
    ryv: cython.double[::1] = fleet.ry
    rvxv: cython.double[::1] = fleet.rvx
    rvyv: cython.double[::1] = fleet.rvy
    rrv: cython.double[::1] = fleet.rr
    fv: cython.uchar[::1] = fleet.fleeing
    dv: cython.uchar[::1] = fleet.driving
    rmax: cython.double = 0.0
    any_fleeing: cython.bint = False
    searching: cython.int = 0
    for i in range(n):
        searching += b.iv[i * I_COUNT + I_STATUS] != ST_IDLE and b.sh[i * S_COUNT + S_PLAN_SEARCHED] > 0.0
        rxv[i] = pl.x[i]
        ryv[i] = pl.y[i]
        rvxv[i] = pl.v[i] * cos(pl.psi[i])
        rvyv[i] = pl.v[i] * sin(pl.psi[i])
        rrv[i] = 0.5 * b.rb[i * R_COUNT + R_BODY]
        rmax = max2(rmax, rrv[i])
        fv[i] = b.sh[i * S_COUNT + S_ACTED] != 0.0 and b.iv[i * I_COUNT + I_STATUS] != ST_IDLE
        any_fleeing = any_fleeing or fv[i] != 0
        dv[i] = b.iv[i * I_COUNT + I_STATUS] in (ST_FOLLOWING, ST_AVOIDING)
    # The robots that searched last tick share the fleet's escape blocks.
    fleet_blocks: cython.int = cython.cast(cython.int, b.par[P_SHIELD_FLEET_BLOCKS])
    share: cython.int = fleet_blocks // (searching if searching > 0 else 1)
    budget: EscapeBudget = EscapeBudget(fleet_blocks, share if share > 0 else 1)
    cell: cython.double = max2(max2(b.par[P_DODGE_RANGE], b.par[P_INFLUENCE] + 2.0 * rmax), 1e-3)
    grid: Grid = fleet.grid
    grid.build(rxv, ryv, n, cell)
    nb: Neighbours = fleet.nb
    nb.any_fleeing = any_fleeing
    fl: Follow = fleet.fl
    acc: Avoid = fleet.acc
    meet: Meeting = fleet.meet
    dt: cython.double = b.par[P_DT]
    vr: cython.double
    vl: cython.double
    px: cython.double
    py: cython.double
    status: cython.longlong
    acted: cython.bint
    drove: cython.bint
    backing: cython.bint
    fo: cython.Py_ssize_t
    tau_r: cython.double
    tau_l: cython.double
    for i in range(n):
        fo = i * F_COUNT
        vr = 0.0
        vl = 0.0
        b.out[i * O_COUNT + O_RESIDUAL] = 0.0
        nb.i = i
        px = b.seen[2 * i]
        py = b.seen[2 * i + 1]
        st.sensed_from = b.ss[i]
        st.sensed_to = b.ss[i + 1]
        status = b.iv[i * I_COUNT + I_STATUS]
        # Back on its way: BLOCKED by something that has moved off, or moved off its goal.
        if (status == ST_BLOCKED and way_cleared(b, i, i * cap * 8, px, py)) or (
            status == ST_GOAL and goal_left(b, i, i * cap * 8, nb, meet, w, px, py, pl.psi[i])
        ):
            status = ST_AVOIDING
        drove = status in (ST_FOLLOWING, ST_AVOIDING)
        backing = b.iv[i * I_COUNT + I_RETURNING] == RETURNING_BACKWARDS
        if drove:
            vr, vl = drive(b, i, fl, acc, meet, w, st, nb, pl, cap, px, py)
        elif status in (ST_GOAL, ST_BLOCKED):
            vr, vl = rest(b, i, meet, acc, w, st, nb, pl, px, py)
        status = b.iv[i * I_COUNT + I_STATUS]
        if status == ST_IDLE:
            shield_forget(b.sh, i * S_COUNT)
        if b.par[P_SHIELD] != 0.0 and w.n_moving > 0 and status != ST_IDLE:
            acted, vr, vl = shield_stage(
                vr, vl, b.sh, i * S_COUNT, w, st, nb, b.par, b.rb, i * R_COUNT, px, py, pl.psi[i], pl.w[i],
                status in (ST_GOAL, ST_BLOCKED), scratch, budget,
            )  # fmt: skip
            # A driving robot the shield steers is avoiding; one at rest keeps its status.
            if acted and status == ST_FOLLOWING:
                b.iv[i * I_COUNT + I_STATUS] = ST_AVOIDING
        if drove:
            # The distance commanded along the way, after the shield (backing onto the goal, the backward
            # one); none once the robot has arrived or is BLOCKED.
            b.f[fo + F_COMMANDED] = (
                (-0.5 if backing else 0.5) * (vr + vl) * dt
                if b.iv[i * I_COUNT + I_STATUS] in (ST_FOLLOWING, ST_AVOIDING)
                else 0.0
            )
        b.out[i * O_COUNT + O_VR] = vr
        b.out[i * O_COUNT + O_VL] = vl
        # The wheels and the plant (an external robot moves by itself: it is measured, not integrated).
        if b.par[P_EXTERNAL] != 0.0:
            b.out[i * O_COUNT + O_TAU_R] = 0.0
            b.out[i * O_COUNT + O_TAU_L] = 0.0
        elif b.par[P_KINEMATIC] != 0.0:
            kinematic_step(pl, i, vr, vl, b.rb, i * R_COUNT, dt)
            b.out[i * O_COUNT + O_TAU_R] = 0.0
            b.out[i * O_COUNT + O_TAU_L] = 0.0
        else:
            tau_r, tau_l = pd(pl, i, vr, vl, b.rb, i * R_COUNT, b.par, b.ra, b.pe)
            dynamic_step(pl, i, tau_r, tau_l, b.rb, i * R_COUNT, b.par)
            b.out[i * O_COUNT + O_TAU_R] = tau_r
            b.out[i * O_COUNT + O_TAU_L] = tau_l
    # Contacts at the new positions.
    grid.build(pl.x, pl.y, n, cell)
    for i in range(n):
        contacts_at(b, i, w, st, pl, grid)
