"""The motor schemas (Sec. III.C) for one robot: avoid-static (circles, polygons, map sectors, the
workspace edge and the discs the robot senses), avoid-moving, dodge (the closest approach of a moving
disc within the horizon) and yield (slow down for a disc crossing ahead); and the behaviours of a robot
at rest: stepping out of a moving disc's way and backing off when blocked.

Everything is for one robot at one point; the accumulators (:class:`Avoid`, :class:`Meeting`) are
allocated once per tick by the driver and reset per robot.
"""

import cython
import numpy as np

if not cython.compiled:  # compiled, schemas.pxd cimports these
    from fingerdrive.online.curve import advance, bz_eval
    from fingerdrive.online.layout import *
    from fingerdrive.online.libm import (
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
    from fingerdrive.online.reference import centrifugal, eq8
    from fingerdrive.online.scene import Neighbours, Statics, World

from fingerdrive.world.obstacles import SECTORS as _SECTORS

# The map's sectors per grid cell (world.SECTORS).
SECTORS: cython.Py_ssize_t = _SECTORS

# Inside the safety margin the avoid magnitude is this many times the gain.
INSIDE_MARGIN_FACTOR: cython.double = 1e3
# A disc whose path passes nearer than this (m) to the robot is head-on: dodge to the path's side.
HEAD_ON_M: cython.double = 0.05
# Yield only to a disc crossing the heading at more than asin(0.5) = 30 degrees.
CROSSING_SIN: cython.double = 0.5
# The least yield speed, m/s: a yielding robot creeps.
YIELD_FLOOR_M_S: cython.double = 0.01
# Bisections of the yield speed between 0 and vmax.
YIELD_BISECTIONS: cython.int = 24
# The time gap a robot keeps behind a disc moving ahead of it the same way, s (follow_one): the
# intelligent driver model's T (Treiber, Hennecke and Helbing 2000), at the least an adaptive cruise
# control may offer (0.8 s, ISO 15622) and some.
FOLLOW_GAP_S: cython.double = 1.0
# A disc ahead moving away slower than this fraction of the robot's top speed is overtaken (ORCA).
OVERTAKE_BELOW: cython.double = 0.4
# At rest, a way out within this angle of the heading (or of its reverse) is driven straight, no turn
# (M_PI / 3.0, as the C engine had it).
REST_STRAIGHT_RAD: cython.double = M_PI / 3.0
# A blocked robot backs off from what lies within acos(0.5) = 60 degrees of its heading.
BACK_OFF_COS: cython.double = 0.5
# A planned path that keeps an obstacle's safety margin shrinks the obstacle's sphere of influence to
# its clearance (never below the margin plus this, m); one this much within the margin or more leaves
# the sphere whole; in between, the sphere shrinks gradually.
PLANNED_BLEND_M: cython.double = 0.05
# The planned path is measured from the obstacles every this far ahead of the robot (m): at 0.3 m,
# a path that comes within the safety margin of one is seen within 3.3 cm of it.
PLAN_STEP_M: cython.double = 0.3


@cython.cclass
class Avoid:
    """The avoid schemas' sum for one robot: the vector, the largest magnitude and the stopping-speed
    limit of braking for what lies ahead."""

    def __init__(self):
        self.reset()

    @cython.cfunc
    @cython.exceptval(check=False)
    def reset(self) -> cython.void:
        self.vx = 0.0
        self.vy = 0.0
        self.strongest = 0.0
        self.stop = INFINITY


@cython.cclass
class Meeting:
    """One robot meeting moving discs (the world's and the other robots): its context, and what it
    sums: the avoid vector (into ``acc``), the dodge vector, the soonest dodge and the yield limit."""

    def __init__(self):
        self.par = None
        self.acc = None
        self.px = self.py = self.hx = self.hy = self.upx = self.upy = self.vx = self.vy = 0.0
        self.has_swirl = False
        self.sux = self.suy = 0.0
        self.radius = self.vmax = self.margin = self.brake = 0.0
        self.yields = False
        self.at_rest = False
        self.dvx = self.dvy = 0.0
        self.soonest = INFINITY
        self.yield_limit = INFINITY
        self.robots = 0

    @cython.cfunc
    @cython.exceptval(check=False)
    def setup(
        self,
        px: cython.double,
        py: cython.double,
        hx: cython.double,
        hy: cython.double,
        upx: cython.double,
        upy: cython.double,
        vx: cython.double,
        vy: cython.double,
        par: cython.double[::1],
        has_swirl: cython.bint,
        sux: cython.double,
        suy: cython.double,
        radius: cython.double,
        vmax: cython.double,
        margin: cython.double,
        brake: cython.double,
        yields: cython.bint,
        at_rest: cython.bint,
        acc: Avoid,
    ) -> cython.void:
        """Every field for a new robot; the sums start empty (acc is kept as given)."""
        self.px = px
        self.py = py
        self.hx = hx
        self.hy = hy
        self.upx = upx
        self.upy = upy
        self.vx = vx
        self.vy = vy
        self.par = par
        self.has_swirl = has_swirl
        self.sux = sux
        self.suy = suy
        self.radius = radius
        self.vmax = vmax
        self.margin = margin
        self.brake = brake
        self.yields = yields
        self.at_rest = at_rest
        self.acc = acc
        self.dvx = 0.0
        self.dvy = 0.0
        self.soonest = INFINITY
        self.yield_limit = INFINITY


@cython.ccall
@cython.exceptval(check=False)
def static_surfaces(
    w: World, par: cython.double[::1], px: cython.double, py: cython.double, st: Statics
) -> cython.void:
    """Each static column's nearest surface point, signed distance (< 0 inside), influence range and
    whether it is an object (swirled about) at (px, py): the circles, the polygons (nearest edge foot,
    inside by ray crossings), the map's sectors of the cell round the point and the workspace edge
    (over many points, for the world's own queries: :func:`surfaces_at`)."""
    surf: cython.double[::1] = st.surf
    dist: cython.double[::1] = st.dist
    influence: cython.double[::1] = st.influence
    obj: cython.int[::1] = st.object
    circles: cython.double[::1] = w.circles
    edges: cython.double[::1] = w.edges
    m: cython.Py_ssize_t = 0
    c: cython.Py_ssize_t
    q: cython.Py_ssize_t
    e: cython.Py_ssize_t
    k: cython.Py_ssize_t
    o: cython.Py_ssize_t
    crossings: cython.int
    dx: cython.double
    dy: cython.double
    norm: cython.double
    ux: cython.double
    uy: cython.double
    best: cython.double
    fx: cython.double
    fy: cython.double
    abx: cython.double
    aby: cython.double
    lam: cython.double
    footx: cython.double
    footy: cython.double
    d: cython.double
    xc: cython.double
    for c in range(w.n_circles):
        o = 3 * c
        dx = px - circles[o]
        dy = py - circles[o + 1]
        norm = len2d(dx, dy)
        ux = dx / norm if norm > 0 else 1.0
        uy = dy / norm if norm > 0 else 0.0
        surf[2 * m] = circles[o] + ux * circles[o + 2]
        surf[2 * m + 1] = circles[o + 1] + uy * circles[o + 2]
        dist[m] = norm - circles[o + 2]
        influence[m] = par[P_INFLUENCE]
        obj[m] = 1
        m += 1
    for q in range(w.n_polygons):
        best = INFINITY
        fx = 0.0
        fy = 0.0
        crossings = 0
        for e in range(w.n_edges):
            o = 5 * e
            if cython.cast(cython.Py_ssize_t, edges[o + 4]) != q:
                continue
            abx = edges[o + 2] - edges[o]
            aby = edges[o + 3] - edges[o + 1]
            lam = clamp(
                ((px - edges[o]) * abx + (py - edges[o + 1]) * aby) / max2(abx * abx + aby * aby, 1e-300),
                0.0,
                1.0,
            )
            footx = edges[o] + lam * abx
            footy = edges[o + 1] + lam * aby
            d = len2d(px - footx, py - footy)
            if d < best:
                best = d
                fx = footx
                fy = footy
            if (edges[o + 1] > py) != (edges[o + 3] > py):
                xc = edges[o] + (py - edges[o + 1]) * abx / (
                    edges[o + 3] - edges[o + 1] if edges[o + 3] != edges[o + 1] else 1.0
                )
                if px < xc:
                    crossings += 1
        surf[2 * m] = fx
        surf[2 * m + 1] = fy
        dist[m] = (-1.0 if crossings % 2 else 1.0) * best
        influence[m] = par[P_INFLUENCE]
        obj[m] = 1
        m += 1
    col: cython.Py_ssize_t
    row: cython.Py_ssize_t
    cn: cython.Py_ssize_t
    cd: cython.Py_ssize_t
    half: cython.double
    nearest: cython.double[::1]
    gdist: cython.double[::1]
    if w.has_grid:
        nearest = w.grid_nearest
        gdist = w.grid_dist
        col = cython.cast(cython.Py_ssize_t, floor((px - w.grid_ox) / w.grid_res))
        row = w.grid_rows - 1 - cython.cast(cython.Py_ssize_t, floor((py - w.grid_oy) / w.grid_res))
        col = 0 if col < 0 else (w.grid_cols - 1 if col >= w.grid_cols else col)
        row = 0 if row < 0 else (w.grid_rows - 1 if row >= w.grid_rows else row)
        cn = (row * w.grid_cols + col) * SECTORS * 2
        cd = (row * w.grid_cols + col) * SECTORS
        half = 0.5 * w.grid_res
        for k in range(SECTORS):
            influence[m] = par[P_MAP_INFLUENCE]
            obj[m] = 0
            if not isfinite(gdist[cd + k]):
                surf[2 * m] = px
                surf[2 * m + 1] = py
                dist[m] = INFINITY
                m += 1
                continue
            dx = px - nearest[cn + 2 * k]
            dy = py - nearest[cn + 2 * k + 1]
            norm = len2d(dx, dy)
            ux = dx / norm if norm > 0 else 0.0
            uy = dy / norm if norm > 0 else 0.0
            surf[2 * m] = nearest[cn + 2 * k] + ux * half
            surf[2 * m + 1] = nearest[cn + 2 * k + 1] + uy * half
            dist[m] = norm - half
            m += 1
    # The workspace edge: the nearest of left, bottom, right, top (ties: the first, as argmin).
    g0: cython.double = px - w.wx0
    g1: cython.double = py - w.wy0
    g2: cython.double = w.wx1 - px
    g3: cython.double = w.wy1 - py
    side: cython.int = 0
    gap: cython.double = g0
    if g1 < gap:
        side = 1
        gap = g1
    if g2 < gap:
        side = 2
        gap = g2
    if g3 < gap:
        side = 3
        gap = g3
    surf[2 * m] = px
    surf[2 * m + 1] = py
    if side == 0:
        surf[2 * m] = w.wx0
    elif side == 1:
        surf[2 * m + 1] = w.wy0
    elif side == 2:
        surf[2 * m] = w.wx1
    else:
        surf[2 * m + 1] = w.wy1
    dist[m] = gap
    influence[m] = par[P_WALL_INFLUENCE]
    obj[m] = 0


@cython.ccall
@cython.exceptval(check=False)
def avoid_one(
    acc: Avoid,
    px: cython.double,
    py: cython.double,
    sx: cython.double,
    sy: cython.double,
    distance: cython.double,
    S: cython.double,
    margin: cython.double,
    gain: cython.double,
    has_unit: cython.bint,
    hux: cython.double,
    huy: cython.double,
    swirl: cython.bint,
    rhx: cython.double,
    rhy: cython.double,
    brake: cython.double,
) -> cython.void:
    """Avoid one surface: away from it, growing linearly from 0 at the influence
    range S to the gain at the margin and INSIDE_MARGIN_FACTOR times it within; swirled round an object
    lying ahead of the path direction (hux, huy); and the speed from which braking at ``brake`` stops
    short of the margin, driving along (rhx, rhy) towards it."""
    ux: cython.double
    uy: cython.double
    ux, uy = away(px, py, sx, sy, distance)
    mag: cython.double = (
        0.0
        if distance > S
        else (
            gain * (S - distance) / max2(S - margin, 1e-12)
            if distance > margin
            else INSIDE_MARGIN_FACTOR * gain
        )
    )
    acc.vx += mag * ux
    acc.vy += mag * uy
    ahead: cython.double
    side: cython.double
    sign: cython.double
    sw: cython.double
    if has_unit and swirl:
        ahead = -(ux * hux + uy * huy)
        side = ux * huy - uy * hux
        sign = 1.0 if side > 0 else -1.0
        sw = min2(mag, gain) * clamp(ahead, 0.0, 1.0)
        acc.vx += sw * (-uy) * sign
        acc.vy += sw * ux * sign
    acc.strongest = max2(acc.strongest, mag)
    brake_short(acc, ux, uy, distance, S, margin, rhx, rhy, brake)


@cython.ccall
@cython.exceptval(check=False)
def away(
    px: cython.double, py: cython.double, sx: cython.double, sy: cython.double, distance: cython.double
) -> tuple[cython.double, cython.double]:
    """The unit vector from the surface point (sx, sy) to the robot at (px, py): out of the obstacle
    (towards the surface when the robot is inside, ``distance`` < 0)."""
    ax: cython.double = px - sx
    ay: cython.double = py - sy
    norm: cython.double = len2d(ax, ay)
    ux: cython.double = ax / norm if norm > 0 else 0.0
    uy: cython.double = ay / norm if norm > 0 else 0.0
    if distance < 0:
        return -ux, -uy
    return ux, uy


@cython.ccall
@cython.exceptval(check=False)
def brake_short(
    acc: Avoid,
    ux: cython.double,
    uy: cython.double,
    distance: cython.double,
    S: cython.double,
    margin: cython.double,
    rhx: cython.double,
    rhy: cython.double,
    brake: cython.double,
) -> cython.void:
    """Bound acc.stop by the speed from which braking at ``brake`` stops short of the margin of a
    surface within S, driving along (rhx, rhy) towards it (away from it along (ux, uy))."""
    closing: cython.double
    room: cython.double
    if brake > 0:
        closing = -(ux * rhx + uy * rhy)
        if closing > 1e-3 and distance <= S:
            room = max2(distance - margin, 0.0)
            acc.stop = min2(acc.stop, sqrt(2.0 * brake * room) / max2(closing, 1e-3))


@cython.ccall
@cython.exceptval(check=False)
def sensed_surface(
    sensed: cython.double[::1], o: cython.Py_ssize_t, px: cython.double, py: cython.double
) -> tuple[cython.double, cython.double, cython.double]:
    """The nearest surface point of the sensed disc (x, y, r) at sensed[o:] to (px, py), and the
    distance to it (< 0 inside)."""
    ax: cython.double = px - sensed[o]
    ay: cython.double = py - sensed[o + 1]
    dc: cython.double = len2d(ax, ay)
    sx: cython.double = sensed[o] + (ax / dc if dc > 0 else 1.0) * sensed[o + 2]
    sy: cython.double = sensed[o + 1] + (ay / dc if dc > 0 else 0.0) * sensed[o + 2]
    return dc - sensed[o + 2], sx, sy


@cython.ccall
@cython.exceptval(check=False)
def column_surface(
    st: Statics, px: cython.double, py: cython.double, m: cython.Py_ssize_t, M: cython.Py_ssize_t
) -> tuple[cython.double, cython.double, cython.double]:
    """Static column m once static_surfaces has filled st: its signed distance and nearest surface
    point. The columns from the world's M on are the discs this robot senses."""
    if m < M:
        return st.dist[m], st.surf[2 * m], st.surf[2 * m + 1]
    return sensed_surface(st.sensed, 3 * (st.sensed_from + m - M), px, py)


@cython.ccall
@cython.exceptval(check=False)
def planned_influence(S: cython.double, planned: cython.double, margin: cython.double) -> cython.double:
    """The sphere of influence of an obstacle that the planned path clears by ``planned``: the path's
    clearance (at least the margin and PLANNED_BLEND_M) where the path keeps the margin, as a way
    round does (the robot on its path is not pushed off it, one nearer is pushed back, with the gain
    scaled to keep the profile's slope); S where the path comes PLANNED_BLEND_M or more within the
    margin (what the plan does not go round, as in the paper); in between, blended."""
    if not planned > margin - PLANNED_BLEND_M:
        return S
    target: cython.double = min2(S, max2(planned, margin + PLANNED_BLEND_M))
    return S + min2((planned - margin + PLANNED_BLEND_M) / PLANNED_BLEND_M, 1.0) * (target - S)


@cython.ccall
@cython.exceptval(check=False)
def plan_ahead(st: Statics, reach: cython.double) -> cython.Py_ssize_t:
    """Points of the robot's planned path (st.path: with its ways round, not the curve eq. 7
    rewrites) into st.plan_pts: the robot's, at t, and every PLAN_STEP_M ahead of it within ``reach``:
    an obstacle the path clears at the robot but runs into a little later is not one it goes round.
    How many."""
    k: cython.longlong = st.path_k
    t: cython.double = st.path_t
    at_end: cython.bint = False
    n: cython.Py_ssize_t = 0
    x: cython.double
    y: cython.double
    most: cython.Py_ssize_t = st.plan_pts.shape[0] // 2
    while n < most:
        x, y = bz_eval(st.path, st.path_o + 8 * k, t)
        st.plan_pts[2 * n] = x
        st.plan_pts[2 * n + 1] = y
        n += 1
        if at_end or n * PLAN_STEP_M > reach + 0.5 * PLAN_STEP_M:
            break
        at_end, k, t = advance(st.path, st.path_o, k, t, PLAN_STEP_M, st.path_last)
    return n


@cython.ccall
@cython.exceptval(check=False)
def avoid_statics(
    acc: Avoid,
    w: World,
    st: Statics,
    par: cython.double[::1],
    px: cython.double,
    py: cython.double,
    margin: cython.double,
    has_swirl: cython.bint,
    sux: cython.double,
    suy: cython.double,
    hx: cython.double,
    hy: cython.double,
    brake: cython.double,
    has_plan: cython.bint,
) -> cython.void:
    """avoid_one over every static obstacle and every sensed disc at (px, py). With ``has_plan``, and an
    obstacle within its sphere, the obstacles are measured from the planned path too (st.path, from
    the robot's point and ahead within the sphere of influence: plan_ahead): one the path clears at
    all of them acts only where the robot comes nearer than the path does (planned_influence)."""
    static_surfaces(w, par, px, py, st)
    M: cython.Py_ssize_t = w.n_static
    m: cython.Py_ssize_t
    q: cython.Py_ssize_t
    d: cython.double
    sx: cython.double
    sy: cython.double
    surf: cython.double[::1] = st.surf
    dist: cython.double[::1] = st.dist
    influence: cython.double[::1] = st.influence
    obj: cython.int[::1] = st.object
    planned: cython.double[::1] = st.planned
    relative: cython.bint = False
    p: cython.Py_ssize_t
    n_plan: cython.Py_ssize_t
    if has_plan:
        for m in range(M):
            if dist[m] <= influence[m]:
                relative = True
                break
        if relative:
            n_plan = plan_ahead(st, par[P_INFLUENCE])
            for m in range(M):
                planned[m] = INFINITY
            for p in range(n_plan):
                static_surfaces(w, par, st.plan_pts[2 * p], st.plan_pts[2 * p + 1], st.plan)
                for m in range(M):
                    planned[m] = min2(planned[m], st.plan.dist[m])
    reach: cython.double
    ux: cython.double
    uy: cython.double
    for m in range(M):
        reach = planned_influence(influence[m], planned[m], margin) if relative else influence[m]
        avoid_one(
            acc,
            px,
            py,
            surf[2 * m],
            surf[2 * m + 1],
            dist[m],
            reach,
            margin,
            # The same slope as over the whole sphere: the push grows with how much nearer than the
            # path the robot is, as gently as the paper's does with how near it is.
            par[P_OBSTACLE_GAIN] * (reach - margin) / max2(influence[m] - margin, 1e-12),
            has_swirl,
            sux,
            suy,
            obj[m] != 0,
            hx,
            hy,
            brake if reach == influence[m] else 0.0,
        )
        if reach != influence[m]:
            # Braking short of the margin is not a push off the path: it looks as far as ever.
            ux, uy = away(px, py, surf[2 * m], surf[2 * m + 1], dist[m])
            brake_short(acc, ux, uy, dist[m], influence[m], margin, hx, hy, brake)
    for q in range(st.sensed_from, st.sensed_to):
        d, sx, sy = sensed_surface(st.sensed, 3 * q, px, py)
        avoid_one(
            acc,
            px,
            py,
            sx,
            sy,
            d,
            par[P_INFLUENCE],
            margin,
            par[P_OBSTACLE_GAIN],
            has_swirl,
            sux,
            suy,
            True,
            hx,
            hy,
            brake,
        )


@cython.ccall
@cython.exceptval(check=False)
def approaching(ax: cython.double, ay: cython.double, vox: cython.double, voy: cython.double) -> cython.bint:
    """Whether a disc at offset -(ax, ay) from the robot moves towards it: braking cannot keep clear."""
    return vox * ax + voy * ay > 0.0


@cython.ccall
@cython.exceptval(check=False)
def closest_approach(
    rx: cython.double,
    ry: cython.double,
    wx: cython.double,
    wy: cython.double,
    t_min: cython.double,
    t_max: cython.double,
) -> tuple[cython.double, cython.double]:
    """When a disc at offset (rx, ry), moving at (wx, wy) relative to the robot, is nearest it, the time
    kept within [t_min, t_max] (0 without relative motion), and how far off it is then."""
    w2: cython.double = wx * wx + wy * wy
    t: cython.double = min2(max2(-(rx * wx + ry * wy) / (w2 if w2 > 1e-9 else 1.0), t_min), t_max)
    return t, len2d(rx + wx * t, ry + wy * t)


@cython.ccall
@cython.exceptval(check=False)
def overtaken(
    hx: cython.double, hy: cython.double, vox: cython.double, voy: cython.double, vmax: cython.double
) -> cython.bint:
    """Whether a disc moving at (vox, voy) is one to overtake: it moves away along the heading (hx, hy),
    within the crossing angle of it, at less than OVERTAKE_BELOW of the robot's top speed ``vmax``.
    With ORCA for discs such a disc is not followed but passed (tick.among_others): kept behind a
    0.25 m/s disc, a robot was 2.1 m short of its goal at 30 s (decision 0034). A faster one is
    followed: overtaking every disc ahead, 0.8 m/s ones too, gave 9 serious runs of 250 in the corpus's
    disc kind against 5 (loops, waypoints missed)."""
    lead: cython.double = vox * hx + voy * hy
    return (
        lead > 0.0
        and lead < OVERTAKE_BELOW * vmax
        and fabs(hx * voy - hy * vox) <= CROSSING_SIN * len2d(vox, voy)
    )


@cython.ccall
@cython.exceptval(check=False)
def dodge_one(
    vx: cython.double,
    vy: cython.double,
    px: cython.double,
    py: cython.double,
    vrx: cython.double,
    vry: cython.double,
    r_r: cython.double,
    ox: cython.double,
    oy: cython.double,
    vox: cython.double,
    voy: cython.double,
    r_o: cython.double,
    upx: cython.double,
    upy: cython.double,
    par: cython.double[::1],
    margin: cython.double,
) -> tuple[cython.double, cython.double, cython.double]:
    """Dodge one moving disc: active if its closest approach t* lies within the
    horizon and nearer than the zone (plus the taper it fades over), urgent as t* nears min_time; aside
    off the disc's path (to the path direction's side if head-on), or (repel_zone) away from where the
    robot will be at t*. (t* or INFINITY if inactive, vx, vy with the push added)."""
    rx: cython.double = ox - px
    ry: cython.double = oy - py
    wx: cython.double = vox - vrx
    wy: cython.double = voy - vry
    w2: cython.double = wx * wx + wy * wy
    t_star: cython.double
    d_star: cython.double
    t_star, d_star = closest_approach(rx, ry, wx, wy, -INFINITY, INFINITY)
    zone: cython.double = r_r + r_o + par[P_DODGE_MARGIN]
    dist: cython.double = len2d(rx, ry)
    taper: cython.double = par[P_DODGE_TAPER]
    active: cython.bint = (
        dist <= par[P_DODGE_RANGE]
        and w2 > 1e-9
        and t_star > 0
        and t_star <= par[P_HORIZON]
        and d_star <= zone + taper
    )
    if not active:
        return INFINITY, vx, vy
    urgency: cython.double = clamp((par[P_HORIZON] - t_star) / (par[P_HORIZON] - par[P_MIN_TIME]), 0.0, 1.0)
    fade: cython.double = 1.0 if d_star <= zone else (zone + taper - d_star) / taper
    mag: cython.double = par[P_DODGE_GAIN] * (1.0 if t_star < par[P_MIN_TIME] else urgency) * fade
    vo_norm: cython.double
    bx: cython.double
    by: cython.double
    wn: cython.double
    nx: cython.double
    ny: cython.double
    offset: cython.double
    toward: cython.double
    sign: cython.double
    ts: cython.double
    centre_x: cython.double
    centre_y: cython.double
    ax: cython.double
    ay: cython.double
    an: cython.double
    ux: cython.double
    uy: cython.double
    sd: cython.double
    S: cython.double
    rep: cython.double
    if par[P_REPEL_ZONE] == 0.0:
        vo_norm = len2d(vox, voy)
        if vo_norm > 1e-6:
            bx = vox / vo_norm
            by = voy / vo_norm
        else:
            wn = len2d(wx, wy)
            bx = wx / wn if wn > 0 else 0.0
            by = wy / wn if wn > 0 else 0.0
        nx = -by
        ny = bx
        offset = -(nx * rx + ny * ry)
        toward = nx * upx + ny * upy
        sign = (
            (1.0 if toward >= 0 else -1.0)
            if fabs(offset) < HEAD_ON_M
            else (1.0 if offset > 0 else (-1.0 if offset < 0 else 0.0))
        )
        vx += mag * sign * nx
        vy += mag * sign * ny
    else:
        ts = max2(t_star, 0.0)
        centre_x = px + vrx * ts
        centre_y = py + vry * ts
        ax = px - centre_x
        ay = py - centre_y
        an = len2d(ax, ay)
        ux = ax / an if an > 0 else 0.0
        uy = ay / an if an > 0 else 0.0
        sd = an - zone
        S = par[P_INFLUENCE]
        rep = 0.0 if sd > S else ((S - sd) / max2(S - margin, 1e-12) if sd > margin else INSIDE_MARGIN_FACTOR)
        vx += par[P_DODGE_GAIN] * rep * fade * ux
        vy += par[P_DODGE_GAIN] * rep * fade * uy
    return t_star, vx, vy


@cython.ccall
@cython.exceptval(check=False)
def in_velocity_obstacle(
    v: cython.double,
    hx: cython.double,
    hy: cython.double,
    rx: cython.double,
    ry: cython.double,
    vox: cython.double,
    voy: cython.double,
    a: cython.double,
    s0: cython.double,
) -> cython.bint:
    """Whether driving at v along (hx, hy) meets the zone of a disc at offset (rx, ry) moving at
    (vox, voy) within 1 / s0 seconds (a = |r|^2 - zone^2)."""
    wx: cython.double = v * hx - vox
    wy: cython.double = v * hy - voy
    wr: cython.double = wx * rx + wy * ry
    s: cython.double = max2(wr / a, s0)
    return a * s * s - 2.0 * wr * s + (wx * wx + wy * wy) <= 0.0


@cython.ccall
@cython.exceptval(check=False)
def yield_one(
    px: cython.double,
    py: cython.double,
    hx: cython.double,
    hy: cython.double,
    r_r: cython.double,
    ox: cython.double,
    oy: cython.double,
    vox: cython.double,
    voy: cython.double,
    r_o: cython.double,
    vmax: cython.double,
    par: cython.double[::1],
) -> cython.double:
    """Yield to one disc (beyond the paper): for a disc in range crossing the heading, outside its zone,
    that full speed would meet within the horizon and standing still would not, the fastest speed (by
    bisection) that lets it pass first; INFINITY if it is not yielded to."""
    rx: cython.double = ox - px
    ry: cython.double = oy - py
    zone: cython.double = r_r + r_o + par[P_DODGE_MARGIN]
    dist2: cython.double = rx * rx + ry * ry
    a: cython.double = dist2 - zone * zone
    speed_o: cython.double = len2d(vox, voy)
    if (
        not (a > 0)
        or dist2 > par[P_DODGE_RANGE] * par[P_DODGE_RANGE]
        or not (speed_o > 1e-6)
        or not (fabs(hx * voy - hy * vox) > CROSSING_SIN * speed_o)
    ):
        return INFINITY
    s0: cython.double = 1.0 / par[P_HORIZON]
    if not in_velocity_obstacle(vmax, hx, hy, rx, ry, vox, voy, a, s0) or in_velocity_obstacle(
        0.0, hx, hy, rx, ry, vox, voy, a, s0
    ):
        return INFINITY
    lo: cython.double = 0.0
    hi: cython.double = vmax
    mid: cython.double
    _b: cython.int
    for _b in range(YIELD_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if in_velocity_obstacle(mid, hx, hy, rx, ry, vox, voy, a, s0):
            hi = mid
        else:
            lo = mid
    return max2(lo, YIELD_FLOOR_M_S)


@cython.ccall
@cython.exceptval(check=False)
def follow_one(
    rx: cython.double,
    ry: cython.double,
    hx: cython.double,
    hy: cython.double,
    zone: cython.double,
    vox: cython.double,
    voy: cython.double,
    reach: cython.double,
) -> cython.double:
    """Follow one disc (beyond the paper): for a disc at offset (rx, ry), within ``reach``, ahead of the
    heading (hx, hy) with its zone (radius ``zone``) across it, moving away along it at (vox, voy),
    the speed that closes the gap to the zone in FOLLOW_GAP_S: the disc's own speed along the heading
    and the gap over the time gap; INFINITY if it is not followed. A robot that passed close behind
    a disc crossing away from it, as the yield lets it, met the disc where it turned back (safety
    seed 199)."""
    along: cython.double = rx * hx + ry * hy
    side: cython.double = fabs(rx * hy - ry * hx)
    lead: cython.double = vox * hx + voy * hy
    if not (along > 0) or side >= zone or not (lead > 0) or rx * rx + ry * ry > reach * reach:
        return INFINITY
    return lead + max2(along - sqrt(zone * zone - side * side), 0.0) / FOLLOW_GAP_S


@cython.ccall
@cython.exceptval(check=False)
def moving_surface(
    ox: cython.double, oy: cython.double, r_o: cython.double, px: cython.double, py: cython.double
) -> tuple[cython.double, cython.double, cython.double]:
    """The distance from (px, py) to a moving disc (centre o, radius r_o) and its nearest surface point,
    the centre if the two coincide."""
    ax: cython.double = px - ox
    ay: cython.double = py - oy
    dc: cython.double = len2d(ax, ay)
    sx: cython.double = ox + (ax / dc if dc > 0 else 0.0) * r_o
    sy: cython.double = oy + (ay / dc if dc > 0 else 0.0) * r_o
    return dc - r_o, sx, sy


@cython.ccall
@cython.exceptval(check=False)
def meet_disc(
    m: Meeting,
    ox: cython.double,
    oy: cython.double,
    vox: cython.double,
    voy: cython.double,
    r_o: cython.double,
    is_robot: cython.bint,
) -> cython.void:
    """One moving disc: followed at a time gap where it moves away ahead (follow_one); yielded to (then
    neither dodged nor pushed away from, as it passes in front), or avoided and dodged; braking only if it
    does not come towards the robot. A robot at rest is not pushed away from a disc that comes at it (that
    push is along the disc's own path), and does not dodge other robots: they see it at rest and keep
    clear. With ORCA (P_ORCA), a driving robot neither yields to, dodges nor is pushed away from another
    robot: online.orca takes its share of their avoiding, and the shield judges the command. (Pushed away
    as well, inside the margin at a thousand times the gain, it turned round to flee a robot ORCA was
    already steering it past, and looped: issue 24.) With ORCA for discs (P_ORCA_DISCS), a driving robot
    still follows (but one to overtake: overtaken) and yields to a disc, but one it does not yield to is
    left to online.orca (all of the avoiding is the robot's), neither dodged nor pushed away from: dodging
    a disc that crossed ahead at a shallow angle, off its lane, drove the robot along with the disc into a
    wall, and it looped (issue 24, corpus disc-0045)."""
    par: cython.double[::1] = m.par
    y: cython.double
    zone: cython.double
    # With ORCA a driving robot meets the other robots through online.orca alone.
    if is_robot and par[P_ORCA] != 0.0 and not m.at_rest:
        return
    # A disc a driving robot meets by online.orca (P_ORCA_DISCS).
    by_orca: cython.bint = not is_robot and par[P_ORCA_DISCS] != 0.0 and not m.at_rest
    if m.yields:
        zone = m.radius + r_o + par[P_DODGE_MARGIN]
        if not (by_orca and overtaken(m.hx, m.hy, vox, voy, m.vmax)):
            m.yield_limit = min2(
                m.yield_limit,
                follow_one(ox - m.px, oy - m.py, m.hx, m.hy, zone, vox, voy, par[P_DODGE_RANGE]),
            )
        y = yield_one(m.px, m.py, m.hx, m.hy, m.radius, ox, oy, vox, voy, r_o, m.vmax, par)
        if isfinite(y):
            m.yield_limit = min2(m.yield_limit, y)
            return
    if by_orca:
        return
    distance: cython.double
    sx: cython.double
    sy: cython.double
    distance, sx, sy = moving_surface(ox, oy, r_o, m.px, m.py)
    coming: cython.bint = approaching(m.px - ox, m.py - oy, vox, voy)
    if not (m.at_rest and coming):
        avoid_one(
            m.acc,
            m.px,
            m.py,
            sx,
            sy,
            distance,
            par[P_INFLUENCE],
            m.margin,
            par[P_OBSTACLE_GAIN],
            m.has_swirl,
            m.sux,
            m.suy,
            True,
            m.hx,
            m.hy,
            0.0 if coming else m.brake,
        )
    t_star: cython.double
    dvx: cython.double
    dvy: cython.double
    if not (m.at_rest and is_robot):
        t_star, dvx, dvy = dodge_one(
            m.dvx, m.dvy, m.px, m.py, m.vx, m.vy, m.radius, ox, oy, vox, voy, r_o, m.upx, m.upy, par, m.margin
        )
        m.dvx = dvx
        m.dvy = dvy
        m.soonest = min2(m.soonest, t_star)


@cython.ccall
@cython.exceptval(check=False)
def meet_all(
    m: Meeting, moving: cython.double[::1], n_moving: cython.Py_ssize_t, nb: Neighbours
) -> cython.void:
    """Robot nb.i meets the world's moving discs (rows of 5: x, y, vx, vy, r) and the other robots of the
    3x3 grid cells round it (left in nb.grid.found[:m.robots])."""
    q: cython.Py_ssize_t
    a: cython.Py_ssize_t
    jj: cython.Py_ssize_t
    o: cython.Py_ssize_t
    for q in range(n_moving):
        o = 5 * q
        meet_disc(m, moving[o], moving[o + 1], moving[o + 2], moving[o + 3], moving[o + 4], False)
    k: cython.Py_ssize_t = nb.grid.near(m.px, m.py, nb.i)
    m.robots = k
    for a in range(k):
        jj = nb.grid.found[a]
        meet_disc(m, nb.rx[jj], nb.ry[jj], nb.rvx[jj], nb.rvy[jj], nb.rr[jj], True)


@cython.ccall
@cython.exceptval(check=False)
def would_dodge(
    meet: Meeting,
    w: World,
    nb: Neighbours,
    par: cython.double[::1],
    px: cython.double,
    py: cython.double,
    hx: cython.double,
    hy: cython.double,
    radius: cython.double,
    vmax: cython.double,
    margin: cython.double,
) -> cython.bint:
    """Whether a robot standing still at (px, py), heading (hx, hy), has to dodge a moving disc (robots
    are not dodged at rest); ``meet`` keeps the dodge it sums, and its ``acc`` is reset. Judged for the
    robot standing still, as it will if it does not dodge: judged on its present velocity, the dodge at
    rest stopped as soon as it had set the robot moving out of the disc's way, and started again once
    the robot had slowed, tick by tick (issue 24)."""
    acc: Avoid = meet.acc
    acc.reset()
    meet.setup(
        px, py, hx, hy, hx, hy, 0.0, 0.0, par, False, 0.0, 0.0, radius, vmax, margin, 0.0, False, True, acc
    )
    meet_all(meet, w.moving, w.n_moving, nb)
    return isfinite(meet.soonest) and len2d(meet.dvx, meet.dvy) > 1e-6


@cython.ccall
@cython.exceptval(check=False)
def comes_by(
    w: World,
    par: cython.double[::1],
    px: cython.double,
    py: cython.double,
    radius: cython.double,
    within_s: cython.double,
) -> cython.bint:
    """Whether a moving disc is, or on its present velocity will be within ``within_s``, within the dodge
    zone and its taper of a robot of ``radius`` standing at (px, py): what the dodge at rest would dodge
    there, over a horizon of the caller's and at any range."""
    q: cython.Py_ssize_t
    o: cython.Py_ssize_t
    _when: cython.double
    d_star: cython.double
    for q in range(w.n_moving):
        o = 5 * q
        _when, d_star = closest_approach(
            w.moving[o] - px, w.moving[o + 1] - py, w.moving[o + 2], w.moving[o + 3], 0.0, within_s
        )
        if d_star <= radius + w.moving[o + 4] + par[P_DODGE_MARGIN] + par[P_DODGE_TAPER]:
            return True
    return False


@cython.ccall
@cython.exceptval(check=False)
def dodge_at_rest(
    vr: cython.double,
    vl: cython.double,
    w: World,
    st: Statics,
    nb: Neighbours,
    par: cython.double[::1],
    robots: cython.double[::1],
    ro: cython.Py_ssize_t,
    px: cython.double,
    py: cython.double,
    hx: cython.double,
    hy: cython.double,
    vx: cython.double,
    vy: cython.double,
    margin: cython.double,
    vmax: cython.double,
    brake: cython.double,
    psi: cython.double,
    dt: cython.double,
    meet: Meeting,
) -> tuple[cython.double, cython.double]:
    """A robot at rest steps out of a moving disc's way: the dodge of the
    world's moving discs (robots are not dodged at rest) plus the push off whatever is near, driven
    forwards or backwards (no turn beyond 90 degrees), straight if within REST_STRAIGHT_RAD, at vmax
    braked for what lies in the direction of travel. (vr, vl), unchanged if there is nothing to do.
    ``meet`` and its ``acc`` are scratch."""
    acc: Avoid = meet.acc
    radius: cython.double = 0.5 * robots[ro + R_BODY]
    if not would_dodge(meet, w, nb, par, px, py, hx, hy, radius, vmax, margin):
        return vr, vl
    avoid_statics(acc, w, st, par, px, py, margin, False, 0.0, 0.0, hx, hy, 0.0, False)
    ex: cython.double = meet.dvx + acc.vx
    ey: cython.double = meet.dvy + acc.vy
    if not (len2d(ex, ey) > 1e-6):
        return vr, vl
    theta: cython.double = wrap_pi(atan2(ey, ex) - psi)
    # Backwards as well as forwards: no turn beyond 90 degrees.
    backwards: cython.bint = fabs(theta) > 0.5 * M_PI
    if backwards:
        theta = wrap_pi(theta + M_PI)
    tx: cython.double = -hx if backwards else hx
    ty: cython.double = -hy if backwards else hy
    speed: cython.double = vmax
    if brake > 0:
        # Again, braking for what lies in the direction of travel (the C engine's second Meeting and
        # Avoid: meet and acc are done with, so they are reset and reused).
        acc.reset()
        meet.setup(
            px,
            py,
            tx,
            ty,
            hx,
            hy,
            vx,
            vy,
            par,
            False,
            0.0,
            0.0,
            radius,
            vmax,
            margin,
            brake,
            False,
            True,
            acc,
        )
        avoid_statics(acc, w, st, par, px, py, margin, False, 0.0, 0.0, tx, ty, brake, False)
        meet_all(meet, w.moving, w.n_moving, nb)
        speed = clamp(acc.stop, min2(par[P_CREEP], vmax), vmax)
    rate: cython.double = (
        0.0
        if fabs(theta) <= REST_STRAIGHT_RAD
        else theta / (par[P_HEADING_TIME] if par[P_HEADING_TIME] > 0 else dt)
    )
    vr, vl = eq8(rate, speed, robots[ro + R_TRACK])
    vr, vl = centrifugal(vr, vl, px, py, px, py, tx, ty, dt, robots[ro + R_AMAX], True, rate, speed)
    if backwards:
        vr, vl = -vl, -vr
    return vr, vl


@cython.ccall
@cython.exceptval(check=False)
def back_off(
    w: World,
    st: Statics,
    nb: Neighbours,
    par: cython.double[::1],
    px: cython.double,
    py: cython.double,
    hx: cython.double,
    hy: cython.double,
    radius: cython.double,
    vmax: cython.double,
    margin: cython.double,
    brake: cython.double,
    behind: Avoid,
) -> cython.double:
    """How fast a blocked robot backs away from the obstacles ahead of it:
    within 60 degrees of its heading and nearer than blocked_standoff_m to its rim, at the creep speed
    braked for the statics and the other robots behind it; 0 if nothing is near ahead. ``behind`` is
    scratch."""
    static_surfaces(w, par, px, py, st)
    M: cython.Py_ssize_t = w.n_static
    columns: cython.Py_ssize_t = M + (st.sensed_to - st.sensed_from)
    near_ahead: cython.bint = False
    m: cython.Py_ssize_t = 0
    d: cython.double
    sx: cython.double
    sy: cython.double
    tx: cython.double
    ty: cython.double
    norm: cython.double
    ahead: cython.double
    while m < columns and not near_ahead:
        d, sx, sy = column_surface(st, px, py, m, M)
        tx = sx - px
        ty = sy - py
        norm = len2d(tx, ty)
        ahead = (tx * hx + ty * hy) / norm if norm > 0 else 0.0
        near_ahead = ahead > BACK_OFF_COS and d - radius < par[P_BLOCKED_STANDOFF] and d > 0
        m += 1
    if not near_ahead:
        return 0.0
    speed: cython.double = min2(par[P_CREEP], vmax)
    k: cython.Py_ssize_t
    a: cython.Py_ssize_t
    jj: cython.Py_ssize_t
    if brake > 0:
        behind.reset()
        avoid_statics(behind, w, st, par, px, py, margin, False, 0.0, 0.0, -hx, -hy, brake, False)
        # And for the other robots: one beside it, backing off too, was backed into (seed 422).
        k = nb.grid.near(px, py, nb.i)
        for a in range(k):
            jj = nb.grid.found[a]
            d, sx, sy = moving_surface(nb.rx[jj], nb.ry[jj], nb.rr[jj], px, py)
            avoid_one(
                behind,
                px,
                py,
                sx,
                sy,
                d,
                par[P_INFLUENCE],
                margin,
                0.0,
                False,
                0.0,
                0.0,
                False,
                -hx,
                -hy,
                brake,
            )
        speed = min2(speed, behind.stop)
    return speed


# The static columns as the tick sees them, for the world's own queries (a robot's placement, a goal's
# clearance, the benches' checks): the same rule, point by point.


def _scene_of(world) -> tuple:
    """The tick's view of ``world``'s static obstacles, with scratch rows and a parameter vector."""
    k = world.kernel_arrays()
    ws = world.workspace
    bounds = (ws.x_m, ws.y_m, ws.x_m + ws.width_m, ws.y_m + ws.height_m)
    w: World = World(
        k.circles, k.edges, k.n_polygons, k.grid_nearest, k.grid_distance, k.grid_meta, np.zeros(0), bounds
    )
    return w, Statics(w.n_static, np.zeros(0)), np.zeros(P_COUNT)


def surfaces_at(world, points_m) -> tuple:
    """The static columns of ``world`` (a ``world.obstacles.World``) at each point ``(N, 2)``, as
    :func:`static_surfaces` finds them: the nearest surface point ``(N, M, 2)`` and the signed distance
    ``(N, M)``, m (< 0 inside). The columns are the circles, the polygons, the map's sectors and, last,
    the workspace edge."""
    pts = np.ascontiguousarray(points_m, dtype=np.float64).reshape(-1, 2)
    w: World
    st: Statics
    w, st, par = _scene_of(world)
    n: cython.Py_ssize_t = pts.shape[0]
    surf = np.empty((n, w.n_static, 2))
    dist = np.empty((n, w.n_static))
    i: cython.Py_ssize_t
    for i in range(n):
        static_surfaces(w, par, pts[i, 0], pts[i, 1], st)
        surf[i] = np.asarray(st.surf).reshape(-1, 2)
        dist[i] = st.dist
    return surf, dist


def clearance_at(world, points_m) -> np.ndarray:
    """The signed distance from each point ``(N, 2)`` to the nearest static obstacle or the workspace
    edge of ``world``, m: the least of :func:`surfaces_at`'s columns."""
    pts_a = np.ascontiguousarray(points_m, dtype=np.float64).reshape(-1, 2)
    pts: cython.double[:, ::1] = pts_a
    w: World
    st: Statics
    w, st, par_a = _scene_of(world)
    par: cython.double[::1] = par_a
    n: cython.Py_ssize_t = pts_a.shape[0]
    out_a = np.empty(n)
    out: cython.double[::1] = out_a
    dist: cython.double[::1] = st.dist
    i: cython.Py_ssize_t
    m: cython.Py_ssize_t
    d: cython.double
    for i in range(n):
        static_surfaces(w, par, pts[i, 0], pts[i, 1], st)
        d = INFINITY
        for m in range(w.n_static):
            d = min2(d, dist[m])
        out[i] = d
    return out_a
