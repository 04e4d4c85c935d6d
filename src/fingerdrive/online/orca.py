"""Robots meeting robots (beyond the paper): optimal reciprocal collision avoidance, ORCA (van den Berg,
Guy, Lin & Manocha, "Reciprocal n-body collision avoidance", ISRR 2009; the RVO2 library's method).

Each other robot near enough gives a half-plane of velocities: those that keep the two apart for the
time horizon if the other does its half. A robot the other cannot be counted on to move for (one
that does not drive) gets the whole of it, over a shorter horizon (``ORCA_STILL_HORIZON_S``). The
robot's velocity is the one nearest the velocity it prefers (the motor schemas' heading at its speed
limit) within every half-plane and its speed bound, found by the randomised-incremental 2-D linear
program of the paper (:func:`solve`); where the half-planes leave nothing, the velocity that
violates the worst of them least (:func:`least_violation`). A differential-drive robot then steers
to that velocity's direction at its speed.
"""

import cython
import numpy as np

if not cython.compiled:  # compiled, orca.pxd cimports these
    from fingerdrive.online.libm import fabs, len2d, max2, min2, sqrt

# Lines whose directions are nearer parallel than this (their cross product) are taken as parallel.
ORCA_PARALLEL = cython.declare(cython.double, 1e-9)
# A robot that does not drive (at its goal, BLOCKED, idle) is met as a static obstacle is in the RVO2
# library, over a horizon of its own, s. Over the 2 s of robots that drive, the half-planes of two
# standing a little ahead on either side both ran through the origin (a velocity obstacle's leg ends
# at its apex) and left a robot driving between them no speed but zero: it stayed BLOCKED 4.4 m from
# a free goal (issue 24, corpus robots-0050). Over 1 s, one 2.8 m ahead does not bind below 2.2 m/s.
ORCA_STILL_HORIZON_S = cython.declare(cython.double, 1.0)
# Two robots already nearer than their radii and margin are asked to be apart within this, s: the time
# step of the RVO2 library's examples, not the 5 ms tick. Within one tick, a robot 1 cm inside the
# margin was asked for 2 m/s away, more than it has, and turned round to flee (issue 24: loops).
ORCA_RESOLVE_S = cython.declare(cython.double, 0.1)


@cython.cclass
class Lines:
    """Half-planes of velocity, ``count`` of them: the allowed side of line ``k`` (through point
    (px[k], py[k]) along the unit direction (dx[k], dy[k])) is its left; room for ``capacity``, and
    scratch for the fallback's projected lines."""

    def __init__(self, capacity):
        n = max(int(capacity), 1)
        self.px = np.zeros(n)
        self.py = np.zeros(n)
        self.dx = np.zeros(n)
        self.dy = np.zeros(n)
        self.qx = np.zeros(n)
        self.qy = np.zeros(n)
        self.ex = np.zeros(n)
        self.ey = np.zeros(n)
        self.count = 0
        self.vx = 0.0
        self.vy = 0.0


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def det(ax: cython.double, ay: cython.double, bx: cython.double, by: cython.double) -> cython.double:
    return ax * by - ay * bx


@cython.ccall
@cython.exceptval(check=False)
def add_robot(
    lines: Lines,
    rx: cython.double,
    ry: cython.double,
    wx: cython.double,
    wy: cython.double,
    combined: cython.double,
    horizon: cython.double,
    resolve_s: cython.double,
    vx: cython.double,
    vy: cython.double,
    share: cython.double,
) -> cython.void:
    """The half-plane for another robot at (rx, ry) from this one, the two velocities' difference
    (wx, wy) = own - other's, the two radii and the margin ``combined``: the least change u that takes
    the relative velocity out of the velocity obstacle truncated at ``horizon`` (within ``resolve_s`` if
    they already overlap), ``share`` of it this robot's, through (vx, vy) + share u."""
    if lines.count >= lines.px.shape[0]:
        return
    dist2: cython.double = rx * rx + ry * ry
    r2: cython.double = combined * combined
    inv: cython.double
    cx: cython.double
    cy: cython.double
    w2: cython.double
    dot1: cython.double
    wl: cython.double
    ux: cython.double
    uy: cython.double
    ldx: cython.double
    ldy: cython.double
    leg: cython.double
    dot2: cython.double
    if dist2 > r2:
        inv = 1.0 / horizon
        cx = wx - inv * rx
        cy = wy - inv * ry
        w2 = cx * cx + cy * cy
        dot1 = cx * rx + cy * ry
        if dot1 < 0.0 and dot1 * dot1 > r2 * w2:
            # Out through the cut-off circle.
            wl = sqrt(w2)
            ux = cx / wl
            uy = cy / wl
            ldx = uy
            ldy = -ux
            ux *= combined * inv - wl
            uy *= combined * inv - wl
        else:
            # Out across a leg of the cone.
            leg = sqrt(dist2 - r2)
            if det(rx, ry, cx, cy) > 0.0:
                ldx = (rx * leg - ry * combined) / dist2
                ldy = (rx * combined + ry * leg) / dist2
            else:
                ldx = -(rx * leg + ry * combined) / dist2
                ldy = -(-rx * combined + ry * leg) / dist2
            dot2 = wx * ldx + wy * ldy
            ux = dot2 * ldx - wx
            uy = dot2 * ldy - wy
    else:
        # Overlapping: apart within resolve_s.
        inv = 1.0 / resolve_s
        cx = wx - inv * rx
        cy = wy - inv * ry
        wl = len2d(cx, cy)
        if wl <= 0.0:
            return
        ux = cx / wl
        uy = cy / wl
        ldx = uy
        ldy = -ux
        ux *= combined * inv - wl
        uy *= combined * inv - wl
    k: cython.Py_ssize_t = lines.count
    lines.px[k] = vx + share * ux
    lines.py[k] = vy + share * uy
    lines.dx[k] = ldx
    lines.dy[k] = ldy
    lines.count = k + 1


@cython.cfunc
@cython.exceptval(check=False)
def _on_line(
    px: cython.double[::1],
    py: cython.double[::1],
    dx: cython.double[::1],
    dy: cython.double[::1],
    k: cython.Py_ssize_t,
    speed: cython.double,
    ox: cython.double,
    oy: cython.double,
    direction: cython.bint,
    lines: Lines,
) -> cython.bint:
    """The best point of line k within the speed circle and lines 0..k-1, nearest (ox, oy) or, with
    ``direction``, farthest along it, into lines.vx, vy; False if there is none."""
    dot: cython.double = px[k] * dx[k] + py[k] * dy[k]
    disc: cython.double = dot * dot + speed * speed - (px[k] * px[k] + py[k] * py[k])
    if disc < 0.0:
        return False
    root: cython.double = sqrt(disc)
    t_left: cython.double = -dot - root
    t_right: cython.double = -dot + root
    j: cython.Py_ssize_t
    den: cython.double
    num: cython.double
    t: cython.double
    for j in range(k):
        den = det(dx[k], dy[k], dx[j], dy[j])
        num = det(dx[j], dy[j], px[k] - px[j], py[k] - py[j])
        if fabs(den) <= ORCA_PARALLEL:
            if num < 0.0:
                return False
            continue
        t = num / den
        if den >= 0.0:
            t_right = min2(t_right, t)
        else:
            t_left = max2(t_left, t)
        if t_left > t_right:
            return False
    if direction:
        t = t_right if ox * dx[k] + oy * dy[k] > 0.0 else t_left
    else:
        t = dx[k] * (ox - px[k]) + dy[k] * (oy - py[k])
        t = t_left if t < t_left else (t_right if t > t_right else t)
    lines.vx = px[k] + t * dx[k]
    lines.vy = py[k] + t * dy[k]
    return True


@cython.cfunc
@cython.exceptval(check=False)
def _program(
    px: cython.double[::1],
    py: cython.double[::1],
    dx: cython.double[::1],
    dy: cython.double[::1],
    n: cython.Py_ssize_t,
    speed: cython.double,
    ox: cython.double,
    oy: cython.double,
    direction: cython.bint,
    lines: Lines,
) -> cython.Py_ssize_t:
    """The velocity within the speed circle and the n half-planes nearest (ox, oy) (or, with
    ``direction``, farthest along the unit (ox, oy)), into lines.vx, vy; the first line it cannot meet
    (n if none)."""
    norm: cython.double = len2d(ox, oy)
    if direction:
        lines.vx = ox * speed
        lines.vy = oy * speed
    elif norm > speed:
        lines.vx = ox / norm * speed
        lines.vy = oy / norm * speed
    else:
        lines.vx = ox
        lines.vy = oy
    k: cython.Py_ssize_t
    keep_x: cython.double
    keep_y: cython.double
    for k in range(n):
        if det(dx[k], dy[k], px[k] - lines.vx, py[k] - lines.vy) > 0.0:
            keep_x = lines.vx
            keep_y = lines.vy
            if not _on_line(px, py, dx, dy, k, speed, ox, oy, direction, lines):
                lines.vx = keep_x
                lines.vy = keep_y
                return k
    return n


@cython.cfunc
@cython.exceptval(check=False)
def least_violation(lines: Lines, start: cython.Py_ssize_t, speed: cython.double) -> cython.void:
    """Where the half-planes leave no velocity: from line ``start`` on, the velocity (within the speed
    circle) that the worst violated line is violated by least, into lines.vx, vy."""
    distance: cython.double = 0.0
    i: cython.Py_ssize_t
    j: cython.Py_ssize_t
    m: cython.Py_ssize_t
    d: cython.double
    x: cython.double
    y: cython.double
    n: cython.double
    keep_x: cython.double
    keep_y: cython.double
    for i in range(start, lines.count):
        if det(lines.dx[i], lines.dy[i], lines.px[i] - lines.vx, lines.py[i] - lines.vy) <= distance:
            continue
        m = 0
        for j in range(i):
            d = det(lines.dx[i], lines.dy[i], lines.dx[j], lines.dy[j])
            if fabs(d) <= ORCA_PARALLEL:
                if lines.dx[i] * lines.dx[j] + lines.dy[i] * lines.dy[j] > 0.0:
                    continue
                lines.qx[m] = 0.5 * (lines.px[i] + lines.px[j])
                lines.qy[m] = 0.5 * (lines.py[i] + lines.py[j])
            else:
                x = det(lines.dx[j], lines.dy[j], lines.px[i] - lines.px[j], lines.py[i] - lines.py[j]) / d
                lines.qx[m] = lines.px[i] + x * lines.dx[i]
                lines.qy[m] = lines.py[i] + x * lines.dy[i]
            x = lines.dx[j] - lines.dx[i]
            y = lines.dy[j] - lines.dy[i]
            n = len2d(x, y)
            if n <= 0.0:
                continue
            lines.ex[m] = x / n
            lines.ey[m] = y / n
            m += 1
        keep_x = lines.vx
        keep_y = lines.vy
        # Farthest along the line's outward normal within the projected lines: least violation.
        if (
            _program(lines.qx, lines.qy, lines.ex, lines.ey, m, speed, -lines.dy[i], lines.dx[i], True, lines)
            < m
        ):
            lines.vx = keep_x
            lines.vy = keep_y
        distance = det(lines.dx[i], lines.dy[i], lines.px[i] - lines.vx, lines.py[i] - lines.vy)


@cython.ccall
@cython.exceptval(check=False)
def solve(
    lines: Lines, speed: cython.double, prefer_x: cython.double, prefer_y: cython.double
) -> cython.void:
    """The velocity nearest (prefer_x, prefer_y) within ``speed`` and every half-plane (or violating the
    worst of them least), into lines.vx, vy."""
    failed: cython.Py_ssize_t = _program(
        lines.px, lines.py, lines.dx, lines.dy, lines.count, speed, prefer_x, prefer_y, False, lines
    )
    if failed < lines.count:
        least_violation(lines, failed, speed)


@cython.ccall
@cython.exceptval(check=False)
def share_of(other_drives: cython.bint) -> cython.double:
    """How much of the avoiding this robot does: half of it if the other drives (it runs ORCA too), all
    of it if not. Judged by its speed (under 0.05 m/s), a robot turning on the spot to avoid was taken
    to stand still one tick and to drive the next, and the half-plane another took for it jumped from
    one tick to the next: the other's wheels flipped 6 times in 0.4 s (corpus robots-0001)."""
    return 0.5 if other_drives else 1.0
