"""The reference wheel speeds (Sec. III.D, spec §8): eq. (8) from the heading error's turn rate, scaled
to the centrifugal bound of eqs. (9)-(10); beyond the paper, that bound kept by the robot itself
(:func:`held_by_robot`)."""

import cython

if not cython.compiled:  # compiled, reference.pxd cimports these
    from fingerdrive.online.libm import INFINITY, fabs, len2d, max2, sqrt

# The iterative bound (eq. 10 through the circle of three poses) stops after this many rounds, or once
# the speed moves less than _SETTLED_M_S; a speed within _ABOVE_M_S of the bound is within it.
_ROUNDS = cython.declare(cython.int, 20)
_SETTLED_M_S = cython.declare(cython.double, 1e-4)
_ABOVE_M_S = cython.declare(cython.double, 1e-6)
# Three poses closer to a line than this twice-area (m^2) are on a straight: no bound.
_COLLINEAR_M2 = cython.declare(cython.double, 1e-12)


@cython.cfunc
@cython.exceptval(check=False)
def eq8(
    rate: cython.double, vmax: cython.double, track: cython.double
) -> tuple[cython.double, cython.double]:
    """Eq. (8): the outer wheel at vmax, the inner one slowed so the pair turns at ``rate`` rad/s."""
    half: cython.double = 0.5 * track * rate
    inner_left: cython.double = vmax * (vmax - half) / (vmax + fabs(half))
    inner_right: cython.double = vmax * (vmax + half) / (vmax + fabs(half))
    vr: cython.double = vmax if rate > 0 else (inner_right if rate < 0 else vmax)
    vl: cython.double = inner_left if rate > 0 else vmax
    return vr, vl


@cython.cfunc
@cython.exceptval(check=False)
def circumradius(
    ax: cython.double,
    ay: cython.double,
    cx: cython.double,
    cy: cython.double,
    ex: cython.double,
    ey: cython.double,
) -> cython.double:
    """The radius of the circle through three points; infinite for collinear ones."""
    area2: cython.double = fabs(ax * cy + cx * ey + ex * ay - ay * cx - cy * ex - ey * ax)
    u: cython.double = len2d(cx - ax, cy - ay)
    v: cython.double = len2d(ex - cx, ey - cy)
    w: cython.double = len2d(ex - ax, ey - ay)
    return u * v * w / (2.0 * max2(area2, _COLLINEAR_M2)) if area2 > _COLLINEAR_M2 else INFINITY


@cython.cfunc
@cython.exceptval(check=False)
def centrifugal(
    vr: cython.double,
    vl: cython.double,
    prev_x: cython.double,
    prev_y: cython.double,
    px: cython.double,
    py: cython.double,
    dir_x: cython.double,
    dir_y: cython.double,
    dt: cython.double,
    amax: cython.double,
    closed_form: cython.bint,
    rate: cython.double,
    vmax: cython.double,
) -> tuple[cython.double, cython.double]:
    """Eqs. (9)-(10): the wheel pair scaled so that v^2 / R stays within ``amax``. Closed form: R = v /
    |rate| at the commanded pair; else R through the previous pose, this one and the next along
    ``dir``, iterated as the speed (and so the next pose) changes."""
    vf: cython.double = 0.5 * (vr + vl)
    bound: cython.double
    scale: cython.double
    settled: cython.bint
    if closed_form:
        bound = sqrt(amax * vmax / max2(fabs(rate), 1e-300))
        scale = bound / (vf if vf > 0 else 1.0) if vf > bound else 1.0
        return vr * scale, vl * scale
    for _it in range(_ROUNDS):
        bound = sqrt(circumradius(prev_x, prev_y, px, py, px + vf * dt * dir_x, py + vf * dt * dir_y) * amax)
        if not (vf > bound + _ABOVE_M_S):
            break
        scale = bound / (vf if vf > 0 else 1.0)
        vr *= scale
        vl *= scale
        settled = fabs(vf - bound) < _SETTLED_M_S
        vf = bound
        if settled:
            break
    return vr, vl


@cython.cfunc
@cython.exceptval(check=False)
def held_by_robot(
    vr: cython.double,
    vl: cython.double,
    v_now: cython.double,
    w_now: cython.double,
    track: cython.double,
    amax: cython.double,
) -> tuple[cython.double, cython.double]:
    """The pair held to v |w| <= amax with the robot's own speed and turn rate as well as the pair's.

    A dynamic robot's wheels lag the command (the PD, the torque bound). A command that turns harder
    while the robot is still fast, or speeds up while it still turns, keeps the bound itself while
    taking the robot past it. So the turn rate is held to amax / max(|v|, |v_now|), then the speed to
    amax / max(|w|, |w_now|): along the way from now to the command, the robot's speed and turn rate
    each stay within the larger of the two ends.
    """
    v: cython.double = 0.5 * (vr + vl)
    w: cython.double = (vr - vl) / track
    fast: cython.double = max2(fabs(v), fabs(v_now))
    if fabs(w) * fast > amax:
        w = (amax / fast) * (1.0 if w > 0 else -1.0)
    turn: cython.double = max2(fabs(w), fabs(w_now))
    if fabs(v) * turn > amax:
        v = (amax / turn) * (1.0 if v > 0 else -1.0)
    return v + 0.5 * track * w, v - 0.5 * track * w


# Python entry points to the functions above (planning.profile's array forms and the tests).


def py_eq8(rate: cython.double, vmax: cython.double, track: cython.double) -> tuple:
    return eq8(rate, vmax, track)


def py_circumradius(
    ax: cython.double,
    ay: cython.double,
    cx: cython.double,
    cy: cython.double,
    ex: cython.double,
    ey: cython.double,
) -> float:
    return circumradius(ax, ay, cx, cy, ex, ey)


def py_centrifugal(
    vr: cython.double,
    vl: cython.double,
    prev_x: cython.double,
    prev_y: cython.double,
    px: cython.double,
    py: cython.double,
    dir_x: cython.double,
    dir_y: cython.double,
    dt: cython.double,
    amax: cython.double,
    closed_form: cython.bint,
    rate: cython.double,
    vmax: cython.double,
) -> tuple:
    return centrifugal(vr, vl, prev_x, prev_y, px, py, dir_x, dir_y, dt, amax, closed_form, rate, vmax)


def py_held_by_robot(
    vr: cython.double,
    vl: cython.double,
    v_now: cython.double,
    w_now: cython.double,
    track: cython.double,
    amax: cython.double,
) -> tuple:
    return held_by_robot(vr, vl, v_now, w_now, track, amax)
