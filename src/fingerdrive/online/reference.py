"""The reference wheel speeds (Sec. III.D, spec §8): eq. (8) from the heading error's turn rate, scaled
to the centrifugal bound of eqs. (9)-(10)."""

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
