"""The shield: the last check of each tick's wheel command against where the moving discs and the other
robots will be, one robot at a time (the rule and its knobs: ``fingerdrive.online.shield_params``).

The robot is predicted over the dodge horizon as a differential drive whose wheels ramp to the command
(:func:`ramp_to`), each disc on its present velocity. A command that lets a disc into the collision
zone is replaced by the nearest pair of a grid over the wheel-speed range that keeps every disc out
without closing in on a static obstacle or the edge (:func:`shield_one`); where no pair held throughout
does, by an escape in two phases (:func:`shield_escape`). Discs and static columns that cannot matter
within the horizon are left out, and the pairs are tried nearest first: that changes no choice.
"""

import cython
import numpy as np

if not cython.compiled:  # compiled, shield.pxd cimports these
    from fingerdrive.online.layout import *
    from fingerdrive.online.libm import INFINITY, cos, fabs, floor, len2d, lround, max2, min2, sin, sqrt
    from fingerdrive.online.plant import wheel_coupling
    from fingerdrive.online.scene import Neighbours, Statics, World
    from fingerdrive.online.schemas import column_surface, static_surfaces

# The shield's knobs are ShieldParams's (fingerdrive.online.shield_params, documented there), in the
# parameter vector (P_SHIELD_*); the tick's ShieldScratch and its Shields take them from there. What
# follows are the
# numerics, not knobs.
# A gap that fell by less than this over the last step, m, is not closing.
SHIELD_CLOSING_M: cython.double = 1e-9
# Scores closer than this are a tie.
SHIELD_TIE: cython.double = 1e-9
# A robot backing (or, at rest, moving) faster than this, m/s, is one the shield set going.
SHIELD_BACKING_M_S: cython.double = 1e-3
# A robot the shield does not steer makes it act only on a predicted gap below this, m.
SHIELD_ROBOT_CONTACT_M: cython.double = 0.0


@cython.cclass
class Ramp:
    """The wheels' way from now to command: each wheel gains ``first`` until the first arrives at
    ``t1``, then ``hold`` until it arrives at ``t2``, then keeps its command."""

    def __init__(self):
        self.now_r = self.now_l = self.command_r = self.command_l = 0.0
        self.first_r = self.first_l = self.t1 = self.at_t1_r = self.at_t1_l = 0.0
        self.hold_r = self.hold_l = self.t2_r = self.t2_l = 0.0


@cython.cclass
class Shield:
    """One robot's prediction: pose, wheels, the discs and static columns it is judged against."""

    def __init__(self, discs, unit, dist, allowed, circles, par):
        self.step_s = par[P_SHIELD_STEP]
        self.later_m_s = par[P_SHIELD_LATER]
        self.clearance_m = par[P_SHIELD_CLEARANCE]
        self.floor_m = par[P_SHIELD_FLOOR]
        self.discs = discs
        self.unit = unit
        self.dist = dist
        self.allowed = allowed
        self.circles = circles
        self.ramp = Ramp()
        self.px = self.py = self.psi = self.wheel_r = self.wheel_l = 0.0
        self.radius = self.track = self.accel = self.coupling = 0.0
        self.steps = 0
        self.viable = -INFINITY
        self.discs_from = self.n_discs = self.n_statics = self.n_circles = 0
        self.wx0 = self.wy0 = self.wx1 = self.wy1 = 0.0
        self.edge_left = self.edge_bottom = self.edge_right = self.edge_top = 0.0
        self.tracing = False
        self.trace = np.zeros(0)


@cython.cclass
class ShieldScratch:
    """Scratch for :func:`shield_robot`, built once per tick: room for the world's discs and every
    robot's, ``columns`` static columns (the most any robot has) and ``n_circles`` circles."""

    def __init__(self, n_moving, n, columns, n_circles, par):
        self.grid = cython.cast(cython.int, par[P_SHIELD_GRID])
        self.n_cand = 1 + self.grid * self.grid
        self.hold = par[P_SHIELD_HOLD]
        self.hold_gap_m = par[P_SHIELD_HOLD_GAP]
        self.escape_blocks = cython.cast(cython.int, par[P_SHIELD_BLOCKS])
        self.n_switch_steps = cython.cast(cython.int, par[P_SHIELD_SWITCHES])
        self.switch_steps = np.array(
            [int(par[P_SHIELD_SWITCH_0 + k]) for k in range(self.n_switch_steps)], dtype=np.intc
        )
        self.discs = np.zeros(5 * (n_moving + n) + 4)
        self.unit = np.zeros(2 * columns + 1)
        self.dist = np.zeros(columns + 1)
        self.allowed = np.zeros(columns + 1)
        self.circles = np.zeros(4 * n_circles + 4)
        self.cand = np.zeros(2 * self.n_cand)
        self.gaps = np.zeros(self.n_cand)
        self.key = np.zeros(self.n_cand)
        self.intrusion = np.zeros(self.n_cand)
        self.near_floor = np.zeros(self.n_cand)
        self.change = np.zeros(self.n_cand)
        self.order = np.zeros(self.n_cand, dtype=np.intc)
        self.sh = Shield(self.discs, self.unit, self.dist, self.allowed, self.circles, par)
        self.prefix = Shield(self.discs, self.unit, self.dist, self.allowed, self.circles, par)
        self.others = Shield(self.discs, self.unit, self.dist, self.allowed, self.circles, par)


@cython.cclass
class EscapeBudget:
    """The escape search's blocks over the fleet this tick: ``left``, and each robot's ``share``."""

    def __init__(self, left, share):
        self.left = left
        self.share = share


@cython.cfunc
@cython.exceptval(check=False)
def sign_of(x: cython.double) -> cython.double:
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


@cython.cfunc
@cython.exceptval(check=False)
def ramp_to(
    m: Ramp,
    now_r: cython.double,
    now_l: cython.double,
    cr: cython.double,
    cl: cython.double,
    accel: cython.double,
    coupling: cython.double,
) -> cython.void:
    """The wheel ramp into ``m``: each wheel gains ``accel`` towards its command plus ``coupling`` times
    the other's direction until the first arrives; that one is held, the other goes on at
    ``accel - coupling^2 / accel``."""
    sign_r: cython.double = sign_of(cr - now_r)
    sign_l: cython.double = sign_of(cl - now_l)
    arrive_r: cython.double
    arrive_l: cython.double
    m.now_r = now_r
    m.now_l = now_l
    m.command_r = cr
    m.command_l = cl
    m.first_r = accel * sign_r + coupling * sign_l
    arrive_r = fabs(m.command_r - m.now_r) / (fabs(m.first_r) if sign_r != 0 else 1.0)
    m.first_l = accel * sign_l + coupling * sign_r
    arrive_l = fabs(m.command_l - m.now_l) / (fabs(m.first_l) if sign_l != 0 else 1.0)
    m.t1 = min2(arrive_r, arrive_l)
    m.at_t1_r = m.now_r + m.first_r * m.t1
    m.hold_r = (accel - coupling * coupling / accel) * sign_r
    m.t2_r = (
        m.t1
        if arrive_r <= m.t1
        else m.t1 + fabs(m.command_r - m.at_t1_r) / (fabs(m.hold_r) if sign_r != 0 else 1.0)
    )
    m.at_t1_l = m.now_l + m.first_l * m.t1
    m.hold_l = (accel - coupling * coupling / accel) * sign_l
    m.t2_l = (
        m.t1
        if arrive_l <= m.t1
        else m.t1 + fabs(m.command_l - m.at_t1_l) / (fabs(m.hold_l) if sign_l != 0 else 1.0)
    )


@cython.cfunc
@cython.exceptval(check=False)
def ramp_at(m: Ramp, j: cython.int, t: cython.double) -> cython.double:
    """The rim speed of wheel j (0 right, 1 left), t into the ramp."""
    if j == 0:
        if t < m.t1:
            return m.now_r + m.first_r * t
        if t < m.t2_r:
            return m.at_t1_r + m.hold_r * (t - m.t1)
        return m.command_r
    if t < m.t1:
        return m.now_l + m.first_l * t
    if t < m.t2_l:
        return m.at_t1_l + m.hold_l * (t - m.t1)
    return m.command_l


@cython.cfunc
@cython.exceptval(check=False)
def shield_centrifugal(
    right: cython.double, left: cython.double, track: cython.double, amax: cython.double
) -> tuple[cython.double, cython.double]:
    """A wheel pair scaled down, keeping its curvature, to |v w| <= amax."""
    v: cython.double = 0.5 * (right + left)
    om: cython.double = (right - left) / track
    lateral: cython.double = fabs(v * om)
    scale: cython.double
    if lateral > amax:
        scale = sqrt(amax / lateral)
        right *= scale
        left *= scale
    return right, left


@cython.cfunc
@cython.exceptval(check=False)
def shield_copy(dst: Shield, src: Shield) -> cython.void:
    """``dst = src`` but for the arrays, which the Shields of a scratch share."""
    dst.px = src.px
    dst.py = src.py
    dst.psi = src.psi
    dst.wheel_r = src.wheel_r
    dst.wheel_l = src.wheel_l
    dst.radius = src.radius
    dst.track = src.track
    dst.accel = src.accel
    dst.coupling = src.coupling
    dst.steps = src.steps
    dst.viable = src.viable
    dst.discs_from = src.discs_from
    dst.n_discs = src.n_discs
    dst.n_statics = src.n_statics
    dst.n_circles = src.n_circles
    dst.wx0 = src.wx0
    dst.wy0 = src.wy0
    dst.wx1 = src.wx1
    dst.wy1 = src.wy1
    dst.edge_left = src.edge_left
    dst.edge_bottom = src.edge_bottom
    dst.edge_right = src.edge_right
    dst.edge_top = src.edge_top
    dst.step_s = src.step_s
    dst.later_m_s = src.later_m_s
    dst.clearance_m = src.clearance_m
    dst.floor_m = src.floor_m


@cython.cfunc
@cython.exceptval(check=False)
def shield_path2(
    sh: Shield,
    cr: cython.double,
    cl: cython.double,
    switch_k: cython.int,
    br: cython.double,
    bl: cython.double,
    upto: cython.Py_ssize_t,
    judge: cython.bint,
    give_up: cython.double,
) -> tuple[cython.double, cython.double, cython.double]:
    """The prediction of one command, (cr, cl) for the first switch_k steps and
    (br, bl) after (switch_k >= steps: one command): (the least gap + later credit over the first upto
    discs, intrusion, near_floor). With judge, intrusion is how far the path comes nearer than allowed
    to a static column or the edge at worst and near_floor the same down to
    sh.floor_m, on the grid of SHIELD_TIE; without, both 0. A path whose least gap falls
    below give_up stops there (the least gap only falls), with intrusion and near_floor infinite."""
    x: cython.double = sh.px
    y: cython.double = sh.py
    psi: cython.double = sh.psi
    ramp: Ramp = sh.ramp
    ramp_to(ramp, sh.wheel_r, sh.wheel_l, cr, cl, sh.accel, sh.coupling)
    # Down to the floor a column allows min(allowed, radius + floor): allowed is already the least of
    # the present distance and radius + clearance, and the floor is below the clearance.
    least: cython.double = INFINITY
    worst: cython.double = 0.0
    worst_floor: cython.double = 0.0
    floor_m: cython.double = sh.radius + sh.floor_m
    step: cython.double = sh.step_s
    later: cython.double = sh.later_m_s
    k0: cython.int = 0
    k: cython.int
    q: cython.Py_ssize_t
    m: cython.Py_ssize_t
    o: cython.Py_ssize_t
    t_end: cython.double
    t_mid: cython.double
    wr: cython.double
    wl: cython.double
    v: cython.double
    om: cython.double
    mid: cython.double
    prev_x: cython.double
    prev_y: cython.double
    t: cython.double
    dx: cython.double
    dy: cython.double
    gap: cython.double
    ex: cython.double
    ey: cython.double
    mx: cython.double
    my: cython.double
    d: cython.double
    a_r: cython.double
    a_l: cython.double
    for k in range(sh.steps):
        if k == switch_k:
            # The wheels where the first ramp left them, ramping on to the second command.
            t_end = k * step
            a_r = ramp_at(ramp, 0, t_end)
            a_l = ramp_at(ramp, 1, t_end)
            ramp_to(ramp, a_r, a_l, br, bl, sh.accel, sh.coupling)
            k0 = k
        # The pose a step on, the wheels as the ramp has them at the step's middle (midpoint rule).
        t_mid = (k - k0 + 0.5) * step
        wr = ramp_at(ramp, 0, t_mid)
        wl = ramp_at(ramp, 1, t_mid)
        v = 0.5 * (wr + wl)
        om = (wr - wl) / sh.track
        mid = psi + 0.5 * step * om
        prev_x = x
        prev_y = y
        x = x + step * v * cos(mid)
        y = y + step * v * sin(mid)
        psi = psi + step * om
        if sh.tracing:
            sh.trace[2 * k] = x
            sh.trace[2 * k + 1] = y
        t = (k + 1.0) * step
        for q in range(upto):
            o = sh.discs_from + 5 * q
            dx = x - (sh.discs[o] + sh.discs[o + 2] * t)
            dy = y - (sh.discs[o + 1] + sh.discs[o + 3] * t)
            gap = sqrt(dx * dx + dy * dy) - sh.radius - sh.discs[o + 4]
            least = min2(least, gap + later * t)
            if k == sh.steps - 1 and k > 0 and gap < sh.viable:
                ex = prev_x - (sh.discs[o] + sh.discs[o + 2] * (t - step))
                ey = prev_y - (sh.discs[o + 1] + sh.discs[o + 3] * (t - step))
                if gap < sqrt(ex * ex + ey * ey) - sh.radius - sh.discs[o + 4] - SHIELD_CLOSING_M:
                    least = min2(least, gap)
        # The least gap only falls: a path that has come below give_up is done with.
        if least < give_up:
            if judge:
                return least, INFINITY, INFINITY
            return least, 0.0, 0.0
        if judge:
            mx = x - sh.px
            my = y - sh.py
            for m in range(sh.n_circles):
                o = 4 * m
                d = len2d(x - sh.circles[o], y - sh.circles[o + 1]) - sh.circles[o + 2]
                worst = max2(worst, sh.circles[o + 3] - d)
                worst_floor = max2(worst_floor, min2(sh.circles[o + 3], floor_m) - d)
            for m in range(sh.n_statics):
                d = sh.dist[m] + (mx * sh.unit[2 * m] + my * sh.unit[2 * m + 1])
                worst = max2(worst, sh.allowed[m] - d)
                worst_floor = max2(worst_floor, min2(sh.allowed[m], floor_m) - d)
            # The edge: left, bottom, right, top.
            d = x - sh.wx0
            worst = max2(worst, sh.edge_left - d)
            worst_floor = max2(worst_floor, min2(sh.edge_left, floor_m) - d)
            d = y - sh.wy0
            worst = max2(worst, sh.edge_bottom - d)
            worst_floor = max2(worst_floor, min2(sh.edge_bottom, floor_m) - d)
            d = sh.wx1 - x
            worst = max2(worst, sh.edge_right - d)
            worst_floor = max2(worst_floor, min2(sh.edge_right, floor_m) - d)
            d = sh.wy1 - y
            worst = max2(worst, sh.edge_top - d)
            worst_floor = max2(worst_floor, min2(sh.edge_top, floor_m) - d)
    if judge:
        return least, floor(worst / SHIELD_TIE + 0.5), floor(worst_floor / SHIELD_TIE + 0.5)
    return least, 0.0, 0.0


@cython.cfunc
@cython.exceptval(check=False)
def shield_path(
    sh: Shield, cr: cython.double, cl: cython.double, upto: cython.Py_ssize_t, judge: cython.bint
) -> tuple[cython.double, cython.double, cython.double]:
    """:func:`shield_path2` for one command held throughout."""
    return shield_path2(sh, cr, cl, sh.steps, cr, cl, upto, judge, -INFINITY)


@cython.cfunc
@cython.exceptval(check=False)
def shield_take(
    state: cython.double[::1],
    si: cython.Py_ssize_t,
    first_r: cython.double,
    first_l: cython.double,
    second_r: cython.double,
    second_l: cython.double,
    left: cython.double,
) -> tuple[cython.double, cython.double]:
    """An escape taken: its second pair and the time left on the first to the plan; the first pair."""
    po: cython.Py_ssize_t = si + S_PLAN_R
    state[po] = second_r
    state[po + 1] = second_l
    state[po + 2] = left
    return first_r, first_l


@cython.cfunc
@cython.exceptval(check=False)
def shield_escape(
    sh: Shield,
    vr: cython.double,
    vl: cython.double,
    sc: ShieldScratch,
    n_cand: cython.int,
    least_intrusion: cython.double,
    margin: cython.double,
    fallback_gap: cython.double,
    has_previous: cython.bint,
    state: cython.double[::1],
    si: cython.Py_ssize_t,
    dt: cython.double,
    budget: EscapeBudget,
) -> tuple[cython.bint, cython.double, cython.double]:
    """Where no single pair keeps the discs out, a two-phase manoeuvre that does, its
    first pair held for one of sc.switch_steps, then the second (candidates sc.cand in the order
    sc.order). Last tick's, while it stays good; else the search goes on through sc.escape_blocks
    more (first pair, switch) blocks, in the order of the first pairs (nearest the command first), then
    of the switch times, each with every second pair in the same order. Without a good one, the
    manoeuvre that keeps the discs farthest off: last tick's, or one of this tick's blocks that keeps
    them sc.hold_gap_m farther off, if it keeps them that much farther off than the best single
    pair (fallback_gap, on the grid of SHIELD_TIE). Returns (taken, vr, vl), the rest of the manoeuvre
    in the plan (second pair, time left on the first, 1 + the blocks searched: 0, no search under way);
    the blocks come out of budget."""
    cand: cython.double[::1] = sc.cand
    order: cython.int[::1] = sc.order
    switch_steps: cython.int[::1] = sc.switch_steps
    prefix: Shield = sc.prefix
    po: cython.Py_ssize_t = si + S_PLAN_R
    n_switch: cython.int = 0
    while n_switch < sc.n_switch_steps and switch_steps[n_switch] < sh.steps:
        n_switch += 1
    intrusion: cython.double
    hold: cython.double = sc.hold_gap_m / SHIELD_TIE
    # What a manoeuvre must keep the discs beyond to be taken, on the grid of SHIELD_TIE.
    beat: cython.double = fallback_gap + hold
    # Last tick's manoeuvre where it keeps the discs farthest off so far (its second pair stays in plan).
    keep: cython.bint = False
    k: cython.int
    gap: cython.double
    tied: cython.double
    _unused: cython.double
    if has_previous and state[po + 2] > 0.0:
        k = cython.cast(cython.int, lround(state[po + 2] / sh.step_s))
        if k > 0:
            gap, intrusion, _unused = shield_path2(
                sh, state[si + S_LAST_R], state[si + S_LAST_L], k, state[po], state[po + 1], sh.n_discs, True,
                -INFINITY,
            )  # fmt: skip
            if intrusion <= least_intrusion:
                if gap >= margin:
                    vr = state[si + S_LAST_R]
                    vl = state[si + S_LAST_L]
                    state[po + 2] -= dt
                    return True, vr, vl
                tied = floor(gap / SHIELD_TIE + 0.5)
                if tied > beat:
                    keep = True
                    beat = tied + hold
    blocks: cython.int = n_cand * n_switch
    start: cython.int = cython.cast(cython.int, state[po + 3]) - 1
    if start < 0 or start >= blocks:
        start = 0
    allowance: cython.int = sc.escape_blocks
    allowance = budget.share if budget.share < allowance else allowance
    allowance = budget.left if budget.left < allowance else allowance
    budget.left -= allowance
    to: cython.int = start + allowance if start + allowance < blocks else blocks
    failed_from: cython.int = blocks  # the first block of the present first pair whose first phase failed
    # The best of this tick's blocks: its gap on the grid, first pair, switch, second pair.
    found: cython.double = -INFINITY
    found_a: cython.int = -1
    found_s: cython.int = 0
    found_b: cython.int = 0
    j: cython.int
    a: cython.int
    s: cython.int
    b: cython.int
    first: cython.Py_ssize_t
    second: cython.Py_ssize_t
    floor_gap: cython.double
    for j in range(start, to):
        a = j // n_switch
        s = j % n_switch
        first = 2 * order[a]
        if s == 0 or j == start:
            failed_from = blocks
        if j >= failed_from:
            continue
        # Below this a manoeuvre can be neither good nor taken.
        floor_gap = min2(margin, max2(found, beat) * SHIELD_TIE)
        # A first phase that already fails fails longer too.
        shield_copy(prefix, sh)
        prefix.steps = switch_steps[s]
        prefix.viable = -INFINITY  # the path goes on past the prefix's end
        gap, intrusion, _unused = shield_path2(
            prefix, cand[first], cand[first + 1], prefix.steps, cand[first], cand[first + 1], sh.n_discs,
            True, floor_gap,
        )  # fmt: skip
        if gap < floor_gap or intrusion > least_intrusion:
            failed_from = j
            continue
        for b in range(n_cand):
            second = 2 * order[b]
            floor_gap = min2(margin, max2(found, beat) * SHIELD_TIE)
            gap, intrusion, _unused = shield_path2(
                sh, cand[first], cand[first + 1], switch_steps[s], cand[second], cand[second + 1], sh.n_discs,
                True, floor_gap,
            )  # fmt: skip
            if intrusion > least_intrusion:
                continue
            if gap >= margin:
                vr, vl = shield_take(
                    state, si, cand[first], cand[first + 1], cand[second], cand[second + 1],
                    switch_steps[s] * sh.step_s - dt,
                )  # fmt: skip
                state[po + 3] = 0.0
                return True, vr, vl
            tied = floor(gap / SHIELD_TIE + 0.5)
            if tied > found and tied > beat:
                found = tied
                found_a = a
                found_s = s
                found_b = b
    state[po + 3] = 1.0 + to
    if found_a >= 0:
        first = 2 * order[found_a]
        second = 2 * order[found_b]
        vr, vl = shield_take(
            state, si, cand[first], cand[first + 1], cand[second], cand[second + 1],
            switch_steps[found_s] * sh.step_s - dt,
        )  # fmt: skip
        return True, vr, vl
    if keep:
        vr = state[si + S_LAST_R]
        vl = state[si + S_LAST_L]
        state[po + 2] -= dt
        return True, vr, vl
    state[po] = 0.0
    state[po + 1] = 0.0
    state[po + 2] = 0.0
    return False, vr, vl


@cython.cfunc
@cython.exceptval(check=False)
def shield_one(
    sh: Shield,
    vr: cython.double,
    vl: cython.double,
    vmax: cython.double,
    amax: cython.double,
    margin: cython.double,
    has_previous: cython.bint,
    state: cython.double[::1],
    si: cython.Py_ssize_t,
    dt: cython.double,
    budget: EscapeBudget,
    sc: ShieldScratch,
) -> tuple[cython.bint, cython.double, cython.double]:
    """The shield: replaces (vr, vl), which would let a disc into the collision zone, by the nearest
    wheel pair of the grid that keeps the discs out; returns (True, vr, vl). The pairs are tried nearest
    first, so the usual case, a clear pair next to the command, costs a few predictions, not 82."""
    cand: cython.double[::1] = sc.cand
    gaps: cython.double[::1] = sc.gaps
    key: cython.double[::1] = sc.key
    intrusion: cython.double[::1] = sc.intrusion
    near_floor: cython.double[::1] = sc.near_floor
    change: cython.double[::1] = sc.change
    order: cython.int[::1] = sc.order
    po: cython.Py_ssize_t = si + S_PLAN_R
    grid: cython.int = sc.grid
    n_cand: cython.int = sc.n_cand
    a: cython.int
    b: cython.int
    c: cython.int
    k: cython.int
    o: cython.Py_ssize_t
    at: cython.int
    dr: cython.double
    dl: cython.double
    er: cython.double
    el: cython.double
    cand[0] = vr
    cand[1] = vl
    for a in range(grid):
        for b in range(grid):
            o = 2 * (1 + a * grid + b)
            cand[o] = (-1.0 + a * (2.0 / (grid - 1))) * vmax
            cand[o + 1] = (-1.0 + b * (2.0 / (grid - 1))) * vmax
            cand[o], cand[o + 1] = shield_centrifugal(cand[o], cand[o + 1], sh.track, amax)
    vmax2: cython.double = vmax * vmax
    for c in range(n_cand):
        dr = cand[2 * c] - vr
        dl = cand[2 * c + 1] - vl
        change[c] = 0.0
        if has_previous:
            er = cand[2 * c] - state[si + S_LAST_R]
            el = cand[2 * c + 1] - state[si + S_LAST_L]
            change[c] = (er * er + el * el) / vmax2
        # On a grid of SHIELD_TIE: mirror-image pairs that differ only by rounding tie.
        key[c] = floor(((dr * dr + dl * dl) / vmax2 + sc.hold * change[c]) / SHIELD_TIE + 0.5)
        # Insertion by (key, index): ties go to the first in the grid's order, as numpy's argmin.
        at = c
        while at > 0 and key[order[at - 1]] > key[c]:
            order[at] = order[at - 1]
            at -= 1
        order[at] = c
    best: cython.int = -1
    k = 0
    while k < n_cand and best < 0:
        c = order[k]
        gaps[c], intrusion[c], near_floor[c] = shield_path(sh, cand[2 * c], cand[2 * c + 1], sh.n_discs, True)
        if intrusion[c] == 0.0 and gaps[c] >= margin:
            best = c
        k += 1
    least_intrusion: cython.double
    least_near_floor: cython.double
    best_key: cython.double
    best_gap: cython.double
    kept_off: cython.double
    best_clear: cython.int
    best_any: cython.int
    taken: cython.bint
    if best < 0:
        # Every pair was predicted: of those that close in least on a static obstacle,
        # the nearest clear one; without one, of those that close in least down to the floor, the one
        # that keeps the discs farthest off.
        least_intrusion = INFINITY
        least_near_floor = INFINITY
        best_key = INFINITY
        best_gap = -INFINITY
        best_clear = -1
        best_any = -1
        for c in range(n_cand):
            least_intrusion = min2(least_intrusion, intrusion[c])
            least_near_floor = min2(least_near_floor, near_floor[c])
        for c in range(n_cand):
            if intrusion[c] <= least_intrusion and gaps[c] >= margin and key[c] < best_key:
                best_key = key[c]
                best_clear = c
            if near_floor[c] > least_near_floor:
                continue
            kept_off = floor((gaps[c] - sc.hold_gap_m * change[c]) / SHIELD_TIE + 0.5)
            if kept_off > best_gap:
                best_gap = kept_off
                best_any = c
        if best_clear < 0:
            taken, vr, vl = shield_escape(
                sh, vr, vl, sc, n_cand, least_intrusion, margin, floor(gaps[best_any] / SHIELD_TIE + 0.5),
                has_previous, state, si, dt, budget,
            )  # fmt: skip
            if taken:
                return True, vr, vl
        if best_clear >= 0:
            state[po] = 0.0
            state[po + 1] = 0.0
            state[po + 2] = 0.0
            state[po + 3] = 0.0
        best = best_clear if best_clear >= 0 else best_any
    else:
        state[po] = 0.0
        state[po + 1] = 0.0
        state[po + 2] = 0.0
        state[po + 3] = 0.0
    if best >= 0:
        vr = cand[2 * best]
        vl = cand[2 * best + 1]
    return True, vr, vl


@cython.cfunc
@cython.exceptval(check=False)
def shield_add_robots(
    discs: cython.double[::1],
    nd: cython.Py_ssize_t,
    nb: Neighbours,
    k: cython.Py_ssize_t,
    fleeing: cython.bint,
    px: cython.double,
    py: cython.double,
    radius: cython.double,
    range_m: cython.double,
    horizon: cython.double,
    reach: cython.double,
    margin: cython.double,
) -> cython.Py_ssize_t:
    """Appends to the disc rows at nd the robots among the k nearby ones (nb.grid.found) that are (fleeing) or
    are not fleeing a disc, within range and able to come within the margin over the horizon; returns
    the new count."""
    a: cython.Py_ssize_t
    jj: cython.Py_ssize_t
    o: cython.Py_ssize_t
    dx: cython.double
    dy: cython.double
    flees: cython.bint
    for a in range(k):
        jj = nb.grid.found[a]
        dx = nb.rx[jj] - px
        dy = nb.ry[jj] - py
        flees = nb.any_fleeing and nb.fleeing[jj] != 0
        if (
            flees != fleeing
            or dx * dx + dy * dy > range_m * range_m
            or len2d(dx, dy) - radius - nb.rr[jj] - len2d(nb.rvx[jj], nb.rvy[jj]) * horizon - reach
            >= margin + 1e-6
        ):
            continue
        o = 5 * nd
        nd += 1
        discs[o] = nb.rx[jj]
        discs[o + 1] = nb.ry[jj]
        discs[o + 2] = nb.rvx[jj]
        discs[o + 3] = nb.rvy[jj]
        discs[o + 4] = nb.rr[jj]
    return nd


@cython.cfunc
@cython.exceptval(check=False)
def shield_robot(
    vr: cython.double,
    vl: cython.double,
    has_previous: cython.bint,
    state: cython.double[::1],
    si: cython.Py_ssize_t,
    w: World,
    st: Statics,
    nb: Neighbours,
    par: cython.double[::1],
    robots: cython.double[::1],
    ro: cython.Py_ssize_t,
    px: cython.double,
    py: cython.double,
    psi: cython.double,
    yaw_rate: cython.double,
    at_rest: cython.bint,
    scratch: ShieldScratch,
    budget: EscapeBudget,
) -> tuple[cython.bint, cython.double, cython.double]:
    """Robot nb.i's command (vr, vl) through the shield: (acted, vr, vl). Discs that cannot come within
    the margin over the horizon, whatever the robot does, are left out (they change no choice;
    the rule considers them all), and the static columns are gathered only once the command is
    found wanting. Last tick's pair is state[si + S_LAST_R], state[si + S_LAST_L] when has_previous; the
    escape's plan is state[si + S_PLAN_R ...]."""
    i: cython.Py_ssize_t = nb.i
    discs: cython.double[::1] = scratch.discs
    margin: cython.double = par[P_DODGE_MARGIN]
    radius: cython.double = 0.5 * robots[ro + R_BODY]
    range_m: cython.double = par[P_DODGE_RANGE]
    speed: cython.double = nb.rvx[i] * cos(psi) + nb.rvy[i] * sin(psi)
    spin: cython.double = 0.5 * robots[ro + R_TRACK] * yaw_rate
    steps: cython.int = cython.cast(cython.int, lround(par[P_HORIZON] / par[P_SHIELD_STEP]))
    steps = 1 if steps < 1 else steps
    horizon: cython.double = steps * par[P_SHIELD_STEP]
    vmax: cython.double = robots[ro + R_VMAX]
    reach: cython.double = (
        max2(max2(vmax, max2(fabs(vr), fabs(vl))), max2(fabs(speed + spin), fabs(speed - spin))) * horizon
    )
    nd: cython.Py_ssize_t = 0
    q: cython.Py_ssize_t
    mo: cython.Py_ssize_t
    o: cython.Py_ssize_t
    disc_speed: cython.double
    r_o: cython.double
    apart: cython.double
    for q in range(w.n_moving):
        # Widened by as far as the disc moves in shield_turn_s.
        mo = 5 * q
        disc_speed = len2d(w.moving[mo + 2], w.moving[mo + 3])
        r_o = w.moving[mo + 4] + par[P_SHIELD_TURN] * disc_speed
        apart = len2d(w.moving[mo] - px, w.moving[mo + 1] - py) - radius - r_o
        if apart - disc_speed * horizon - reach < margin + 1e-6:
            o = 5 * nd
            nd += 1
            discs[o] = w.moving[mo]
            discs[o + 1] = w.moving[mo + 1]
            discs[o + 2] = w.moving[mo + 2]
            discs[o + 3] = w.moving[mo + 3]
            discs[o + 4] = r_o
    # Robots the shield steers (fleeing a disc) do not keep clear: like the world's discs they make it
    # act. The others keep clear by their schemas and make it act only on a predicted
    # contact. A robot backing (the shield set it going, or it backs onto its goal) has the shield
    # watch the static obstacles too until it no longer backs, or, at its goal or BLOCKED, no longer
    # moves.
    backing: cython.bint = speed < -SHIELD_BACKING_M_S or (at_rest and fabs(speed) > SHIELD_BACKING_M_S)
    k: cython.Py_ssize_t = nb.grid.near(px, py, i)
    nd = shield_add_robots(discs, nd, nb, k, True, px, py, radius, range_m, horizon, reach, margin)
    # The wheel accelerations (torque: through the body; ramp: max_accel_m_s2 each)
    accel: cython.double = robots[ro + R_ACCEL]
    coupling: cython.double = 0.0
    if par[P_TORQUE_RESPONSE] != 0.0:
        accel, coupling = wheel_coupling(robots, ro)
        accel *= robots[ro + R_WHEEL] * robots[ro + R_UMAX]
        coupling *= robots[ro + R_WHEEL] * robots[ro + R_UMAX]
    sh: Shield = scratch.sh
    sh.px = px
    sh.py = py
    sh.psi = psi
    sh.wheel_r = speed + spin
    sh.wheel_l = speed - spin
    sh.radius = radius
    sh.track = robots[ro + R_TRACK]
    sh.accel = accel
    sh.coupling = coupling
    sh.steps = steps
    sh.viable = -INFINITY
    sh.discs_from = 0
    sh.n_discs = nd
    sh.n_statics = 0
    sh.n_circles = 0
    sh.wx0 = w.wx0
    sh.wy0 = w.wy0
    sh.wx1 = w.wx1
    sh.wy1 = w.wy1
    sh.edge_left = 0.0
    sh.edge_bottom = 0.0
    sh.edge_right = 0.0
    sh.edge_top = 0.0
    gap: cython.double
    intrusion: cython.double
    _unused: cython.double
    threat: cython.bint = False
    if nd > 0:
        gap, _unused, _unused = shield_path(sh, vr, vl, nd, False)
        threat = gap < margin
    n_all: cython.Py_ssize_t = shield_add_robots(
        discs, nd, nb, k, False, px, py, radius, range_m, horizon, reach, margin
    )
    others: Shield
    if not threat and n_all > nd:
        others = scratch.others
        shield_copy(others, sh)
        others.discs_from = 5 * nd
        gap, _unused, _unused = shield_path(others, vr, vl, n_all - nd, False)
        threat = gap < SHIELD_ROBOT_CONTACT_M
    if not threat and not backing:
        return False, vr, vl
    sh.n_discs = n_all
    sh.viable = margin
    # The static columns as the shield takes them: the obstacles, the edge, the sensed discs; the
    # circles first, judged by their exact distance. A column the robot cannot come nearer than allowed
    # to, moving at most reach over the horizon, changes no choice and is left out.
    static_surfaces(w, par, px, py, st)
    M: cython.Py_ssize_t = w.n_static
    columns: cython.Py_ssize_t = M + (st.sensed_to - st.sensed_from)
    exact: cython.Py_ssize_t = w.n_circles if w.n_circles < columns else columns
    kept: cython.Py_ssize_t = 0
    kept_circles: cython.Py_ssize_t = 0
    m: cython.Py_ssize_t
    d: cython.double
    sx: cython.double
    sy: cython.double
    allowed: cython.double
    ax: cython.double
    ay: cython.double
    norm: cython.double
    flip: cython.double
    for m in range(columns):
        d, sx, sy = column_surface(st, px, py, m, M)
        allowed = min2(d, radius + par[P_SHIELD_CLEARANCE])
        if m < exact:
            o = 3 * m
            if len2d(px - w.circles[o], py - w.circles[o + 1]) - w.circles[o + 2] - reach > allowed + 1e-9:
                continue
            scratch.circles[4 * kept_circles] = w.circles[o]
            scratch.circles[4 * kept_circles + 1] = w.circles[o + 1]
            scratch.circles[4 * kept_circles + 2] = w.circles[o + 2]
            scratch.circles[4 * kept_circles + 3] = allowed
            kept_circles += 1
            continue
        if d - reach > allowed + 1e-9:
            continue
        ax = px - sx
        ay = py - sy
        norm = sqrt(ax * ax + ay * ay)
        flip = -1.0 if d < 0 else 1.0
        scratch.unit[2 * kept] = flip * (ax / norm if norm > 0 else ax)
        scratch.unit[2 * kept + 1] = flip * (ay / norm if norm > 0 else ay)
        scratch.dist[kept] = d
        scratch.allowed[kept] = allowed
        kept += 1
    sh.n_statics = kept
    sh.n_circles = kept_circles
    sh.edge_left = min2(px - w.wx0, radius + par[P_SHIELD_CLEARANCE])
    sh.edge_bottom = min2(py - w.wy0, radius + par[P_SHIELD_CLEARANCE])
    sh.edge_right = min2(w.wx1 - px, radius + par[P_SHIELD_CLEARANCE])
    sh.edge_top = min2(w.wy1 - py, radius + par[P_SHIELD_CLEARANCE])
    if not threat:
        _unused, intrusion, _unused = shield_path(sh, vr, vl, 0, True)
        if intrusion == 0.0:
            return False, vr, vl
    return shield_one(
        sh, vr, vl, vmax, robots[ro + R_AMAX], margin, has_previous, state, si, par[P_DT], budget, scratch
    )


@cython.cfunc
@cython.exceptval(check=False)
def shield_stage(
    vr: cython.double,
    vl: cython.double,
    state: cython.double[::1],
    si: cython.Py_ssize_t,
    w: World,
    st: Statics,
    nb: Neighbours,
    par: cython.double[::1],
    robots: cython.double[::1],
    ro: cython.Py_ssize_t,
    px: cython.double,
    py: cython.double,
    psi: cython.double,
    yaw_rate: cython.double,
    at_rest: cython.bint,
    scratch: ShieldScratch,
    budget: EscapeBudget,
) -> tuple[cython.bint, cython.double, cython.double]:
    """The shield as one stage of the tick: robot nb.i's command in, the command out (acted, vr, vl).
    Its state is its own, state[si : si + S_COUNT]: whether it acted last tick and the pair it sent, and
    the escape under way, which lasts only while it acts."""
    acted: cython.bint
    acted, vr, vl = shield_robot(
        vr, vl, state[si + S_ACTED] != 0.0, state, si, w, st, nb, par, robots, ro, px, py, psi, yaw_rate,
        at_rest, scratch, budget,
    )  # fmt: skip
    state[si + S_ACTED] = 1.0 if acted else 0.0
    if not acted:
        state[si + S_PLAN_R] = 0.0
        state[si + S_PLAN_L] = 0.0
        state[si + S_PLAN_S] = 0.0
        state[si + S_PLAN_SEARCHED] = 0.0
    state[si + S_LAST_R] = vr
    state[si + S_LAST_L] = vl
    return acted, vr, vl


@cython.cfunc
@cython.exceptval(check=False)
def shield_forget(state: cython.double[::1], si: cython.Py_ssize_t) -> cython.void:
    """An idle robot: the shield did not act (the pair it sent and any escape are kept, and unused)."""
    state[si + S_ACTED] = 0.0


def run_shield_stage(
    vr, vl, state, si, w, st, nb, par, robots, ro, px, py, psi, yaw_rate, at_rest, scratch, budget
):
    """:func:`shield_stage` callable from Python (the tests): (acted, vr, vl)."""
    return shield_stage(
        vr, vl, state, si, w, st, nb, par, robots, ro, px, py, psi, yaw_rate, at_rest, scratch, budget
    )


# Python entry points to the functions above, for the tests (the engine calls the cfuncs directly).


def py_ramp_at(now_r, now_l, cr, cl, accel, coupling, times) -> list:
    """Test entry point: :func:`ramp_to`, then :func:`ramp_at` at each of ``times``."""
    m: Ramp = Ramp()
    ramp_to(m, now_r, now_l, cr, cl, accel, coupling)
    return [(ramp_at(m, 0, t), ramp_at(m, 1, t)) for t in times]


def py_predict(sh: Shield, cr, cl, switch_k, br, bl) -> list:
    """Test entry point: the positions after each step of :func:`shield_path2`'s path."""
    sh.trace = np.zeros(2 * sh.steps)
    sh.tracing = True
    shield_path2(sh, cr, cl, switch_k, br, bl, 0, False, -INFINITY)
    sh.tracing = False
    return [(sh.trace[2 * k], sh.trace[2 * k + 1]) for k in range(sh.steps)]


def py_shield_path2(sh: Shield, cr, cl, switch_k, br, bl, upto, judge) -> tuple:
    """Test entry point: :func:`shield_path2` without give-up: (gap, intrusion, near_floor)."""
    return shield_path2(sh, cr, cl, switch_k, br, bl, upto, judge, -INFINITY)


def py_shield_one(sh: Shield, vr, vl, vmax, amax, margin, has_previous, state, si, dt, budget, sc) -> tuple:
    """Test entry point: :func:`shield_one`: (acted, vr, vl)."""
    return shield_one(sh, vr, vl, vmax, amax, margin, has_previous, state, si, dt, budget, sc)
