"""The robot below the tracker: the wheel PD with its speed governor (spec §9.3) and the plant, the
Table I dynamics integrated by RK4 or the kinematic arc of the paper's Figure 9. One robot at a time:
robot i's state is item i of the :class:`Plant` arrays, its parameters row i of the robot matrix
(offset ``ro = i * R_COUNT``). :func:`drive_wheels` runs the PD and the dynamics for a whole Plant from
Python (the ROS 2 simbot, the benches); ``dynamics.py`` keeps the parameters and the state.
"""

import cython

if not cython.compiled:  # compiled, plant.pxd cimports these
    from fingerdrive.online.layout import *
    from fingerdrive.online.libm import clamp, cos, fabs, max2, min2, sin

# Below this turn in a tick, rad, the arc's sin(x)/x and (1 - cos x)/x are their series (exact when
# straight).
_STRAIGHT_RAD = cython.declare(cython.double, 1e-9)


@cython.cclass
class Plant:
    """The fleet's plant state, one item per robot, written in place: position x, y (m), heading psi
    (rad), speed v (m/s), yaw rate w (rad/s) and the wheel angles pr, pl (rad)."""

    def __init__(self, x, y, psi, v, w, pr, pl):
        self.x = x
        self.y = y
        self.psi = psi
        self.v = v
        self.w = w
        self.pr = pr
        self.pl = pl


@cython.cfunc
@cython.exceptval(check=False)
def body_inertia(robots: cython.double[::1], ro: cython.Py_ssize_t) -> tuple[cython.double, cython.double]:
    """(mass kg, yaw inertia kg m^2) the wheel torques drive, the wheels' own included."""
    r: cython.double = robots[ro + R_WHEEL]
    mass: cython.double = robots[ro + R_MASS] + 2.0 * robots[ro + R_IY] / (r * r)
    inertia: cython.double = robots[ro + R_IZ] + robots[ro + R_IY] * robots[ro + R_TRACK] * robots[
        ro + R_TRACK
    ] / (2.0 * r * r)
    return mass, inertia


@cython.cfunc
@cython.exceptval(check=False)
def wheel_coupling(robots: cython.double[::1], ro: cython.Py_ssize_t) -> tuple[cython.double, cython.double]:
    """(a, b) of the wheel accelerations phi''_r = a tau_r + b tau_l, phi''_l = b tau_r + a tau_l,
    rad/s^2 per N m."""
    r: cython.double = robots[ro + R_WHEEL]
    mass: cython.double
    inertia: cython.double
    mass, inertia = body_inertia(robots, ro)
    common: cython.double = 1.0 / (r * r * mass)
    differential: cython.double = robots[ro + R_TRACK] * robots[ro + R_TRACK] / (4.0 * r * r * inertia)
    return common + differential, common - differential


@cython.cfunc
@cython.exceptval(check=False)
def derivatives(
    psi: cython.double,
    v: cython.double,
    w: cython.double,
    tr_in: cython.double,
    tl_in: cython.double,
    r: cython.double,
    half: cython.double,
    mass: cython.double,
    inertia: cython.double,
    friction: cython.double,
) -> tuple[
    cython.double, cython.double, cython.double, cython.double, cython.double, cython.double, cython.double
]:
    """d/dt of (x, y, psi, v, w, phi_r, phi_l) under the wheel torques less viscous friction (Table I),
    for wheels of radius ``r`` ``2 half`` apart driving ``mass`` and ``inertia`` (:func:`body_inertia`).
    Only psi, v and w of the state enter."""
    rate_r: cython.double = (v + w * half) / r
    rate_l: cython.double = (v - w * half) / r
    tr: cython.double = tr_in - friction * rate_r
    tl: cython.double = tl_in - friction * rate_l
    return (
        v * cos(psi),
        v * sin(psi),
        w,
        (tr + tl) / (r * mass),
        half * (tr - tl) / (r * inertia),
        rate_r,
        rate_l,
    )


@cython.cfunc
@cython.exceptval(check=False)
def dynamic_step(
    pl: Plant,
    i: cython.Py_ssize_t,
    tau_r: cython.double,
    tau_l: cython.double,
    robots: cython.double[::1],
    ro: cython.Py_ssize_t,
    par: cython.double[::1],
) -> cython.void:
    """Robot i over one tick dt under torques held constant: classic RK4 with P_SUBSTEPS substeps. The
    state is seven scalars; the stages' intermediate states need only psi, v and w, the only ones the
    derivatives read."""
    x: cython.double = pl.x[i]
    y: cython.double = pl.y[i]
    psi: cython.double = pl.psi[i]
    v: cython.double = pl.v[i]
    w: cython.double = pl.w[i]
    pr: cython.double = pl.pr[i]
    pw: cython.double = pl.pl[i]
    sub: cython.int = cython.cast(cython.int, par[P_SUBSTEPS])
    h: cython.double = par[P_DT] / sub
    fr: cython.double = par[P_FRICTION]
    r: cython.double = robots[ro + R_WHEEL]
    half: cython.double = 0.5 * robots[ro + R_TRACK]
    mass: cython.double
    inertia: cython.double
    mass, inertia = body_inertia(robots, ro)
    _s: cython.int
    # Stage j's derivative of x, y, psi, v, w, phi_r, phi_l.
    k1x: cython.double
    k1y: cython.double
    k1p: cython.double
    k1v: cython.double
    k1w: cython.double
    k1r: cython.double
    k1l: cython.double
    k2x: cython.double
    k2y: cython.double
    k2p: cython.double
    k2v: cython.double
    k2w: cython.double
    k2r: cython.double
    k2l: cython.double
    k3x: cython.double
    k3y: cython.double
    k3p: cython.double
    k3v: cython.double
    k3w: cython.double
    k3r: cython.double
    k3l: cython.double
    k4x: cython.double
    k4y: cython.double
    k4p: cython.double
    k4v: cython.double
    k4w: cython.double
    k4r: cython.double
    k4l: cython.double
    for _s in range(sub):
        k1x, k1y, k1p, k1v, k1w, k1r, k1l = derivatives(psi, v, w, tau_r, tau_l, r, half, mass, inertia, fr)
        k2x, k2y, k2p, k2v, k2w, k2r, k2l = derivatives(
            psi + 0.5 * h * k1p,
            v + 0.5 * h * k1v,
            w + 0.5 * h * k1w,
            tau_r,
            tau_l,
            r,
            half,
            mass,
            inertia,
            fr,
        )
        k3x, k3y, k3p, k3v, k3w, k3r, k3l = derivatives(
            psi + 0.5 * h * k2p,
            v + 0.5 * h * k2v,
            w + 0.5 * h * k2w,
            tau_r,
            tau_l,
            r,
            half,
            mass,
            inertia,
            fr,
        )
        k4x, k4y, k4p, k4v, k4w, k4r, k4l = derivatives(
            psi + h * k3p, v + h * k3v, w + h * k3w, tau_r, tau_l, r, half, mass, inertia, fr
        )
        x = x + (h / 6.0) * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        y = y + (h / 6.0) * (k1y + 2.0 * k2y + 2.0 * k3y + k4y)
        psi = psi + (h / 6.0) * (k1p + 2.0 * k2p + 2.0 * k3p + k4p)
        v = v + (h / 6.0) * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        w = w + (h / 6.0) * (k1w + 2.0 * k2w + 2.0 * k3w + k4w)
        pr = pr + (h / 6.0) * (k1r + 2.0 * k2r + 2.0 * k3r + k4r)
        pw = pw + (h / 6.0) * (k1l + 2.0 * k2l + 2.0 * k3l + k4l)
    pl.x[i] = x
    pl.y[i] = y
    pl.psi[i] = psi
    pl.v[i] = v
    pl.w[i] = w
    pl.pr[i] = pr
    pl.pl[i] = pw


@cython.cfunc
@cython.exceptval(check=False)
def kinematic_step(
    pl: Plant,
    i: cython.Py_ssize_t,
    vr: cython.double,
    vl: cython.double,
    robots: cython.double[::1],
    ro: cython.Py_ssize_t,
    dt: cython.double,
) -> cython.void:
    """Robot i with the wheel speeds applied directly for dt (the paper's Figure 9): the exact arc of a
    unicycle."""
    v: cython.double = 0.5 * (vr + vl)
    w: cython.double = (vr - vl) / robots[ro + R_TRACK]
    dpsi: cython.double = w * dt
    small: cython.bint = fabs(dpsi) < _STRAIGHT_RAD
    safe: cython.double = 1.0 if small else dpsi
    sinc: cython.double = 1.0 - dpsi * dpsi / 6.0 if small else sin(safe) / safe
    cosc: cython.double = dpsi / 2.0 if small else (1.0 - cos(safe)) / safe
    psi: cython.double = pl.psi[i]
    dist: cython.double = v * dt
    pl.x[i] += dist * (cos(psi) * sinc - sin(psi) * cosc)
    pl.y[i] += dist * (sin(psi) * sinc + cos(psi) * cosc)
    pl.psi[i] = psi + dpsi
    pl.v[i] = v
    pl.w[i] = w
    pl.pr[i] += vr * dt / robots[ro + R_WHEEL]
    pl.pl[i] += vl * dt / robots[ro + R_WHEEL]


@cython.cfunc
@cython.exceptval(check=False)
def _wheel_torque(
    ref_angle: cython.double[::1],
    j: cython.Py_ssize_t,
    ref_rate: cython.double,
    angle: cython.double,
    rate: cython.double,
    prev_err: cython.double,
    par: cython.double[::1],
    umax: cython.double,
) -> cython.double:
    """One wheel's PD torque sat(Kp e + Kd e'), N m; first the reference angle,
    ref_angle[j], integrates the reference rate and is dragged within P_MAX_LAG of the wheel
    (anti-windup). P_PD_VELOCITY = 0 (angle mode): e the angle error, e' the rate error; else e the
    rate error, e' its change since the last tick."""
    lag: cython.double = par[P_MAX_LAG]
    dt: cython.double = par[P_DT]
    ref_angle[j] = clamp(ref_angle[j] + ref_rate * dt, angle - lag, angle + lag)
    err: cython.double = ref_rate - rate
    raw: cython.double
    if par[P_PD_VELOCITY] == 0.0:
        raw = par[P_KP] * (ref_angle[j] - angle) + par[P_KD] * err
    else:
        raw = par[P_KP] * err + par[P_KD] * (err - prev_err) / dt
    return clamp(raw, -umax, umax)


@cython.cfunc
@cython.exceptval(check=False)
def _governed(
    tau: cython.double, hold: cython.double, rate: cython.double, limit: cython.double, umax: cython.double
) -> cython.double:
    """The speed governor on one wheel: at +-limit rad/s its torque is brought
    to ``hold``, the one that cancels what the other wheel's torque does to it through the body, as a
    motor at its no-load speed."""
    t: cython.double = tau
    if rate >= limit:
        t = min2(t, hold)
    elif rate <= -limit:
        t = max2(t, hold)
    return clamp(t, -umax, umax)


@cython.cfunc
@cython.exceptval(check=False)
def pd(
    pl: Plant,
    i: cython.Py_ssize_t,
    vr: cython.double,
    vl: cython.double,
    robots: cython.double[::1],
    ro: cython.Py_ssize_t,
    par: cython.double[::1],
    ref_angle: cython.double[::1],
    prev_err: cython.double[::1],
) -> tuple[cython.double, cython.double]:
    """(tau_r, tau_l), N m: the PD on both wheels of robot i towards the rim speeds vr, vl, then the
    speed governor. The controller state, ref_angle and prev_err at 2 i (right) and
    2 i + 1 (left), is updated in place."""
    r: cython.double = robots[ro + R_WHEEL]
    half: cython.double = 0.5 * robots[ro + R_TRACK] * pl.w[i]
    ref_rate_r: cython.double = vr / r
    ref_rate_l: cython.double = vl / r
    rate_r: cython.double = (pl.v[i] + half) / r
    rate_l: cython.double = (pl.v[i] - half) / r
    umax: cython.double = robots[ro + R_UMAX]
    tau_r: cython.double = _wheel_torque(
        ref_angle, 2 * i, ref_rate_r, pl.pr[i], rate_r, prev_err[2 * i], par, umax
    )
    tau_l: cython.double = _wheel_torque(
        ref_angle, 2 * i + 1, ref_rate_l, pl.pl[i], rate_l, prev_err[2 * i + 1], par, umax
    )
    a: cython.double
    b: cython.double
    a, b = wheel_coupling(robots, ro)
    ratio: cython.double = b / a
    limit: cython.double = robots[ro + R_VMAX] / r
    out_r: cython.double = _governed(tau_r, -ratio * tau_l, rate_r, limit, umax)
    out_l: cython.double = _governed(tau_l, -ratio * tau_r, rate_l, limit, umax)
    prev_err[2 * i] = ref_rate_r - rate_r
    prev_err[2 * i + 1] = ref_rate_l - rate_l
    return out_r, out_l


# Python entry points to the functions above, for the tests (the engine calls the cfuncs directly).


def py_wheel_coupling(robots: cython.double[::1], ro: cython.Py_ssize_t) -> tuple:
    return wheel_coupling(robots, ro)


def py_dynamic_step(
    pl: Plant,
    i: cython.Py_ssize_t,
    tau_r: cython.double,
    tau_l: cython.double,
    robots: cython.double[::1],
    ro: cython.Py_ssize_t,
    par: cython.double[::1],
) -> None:
    dynamic_step(pl, i, tau_r, tau_l, robots, ro, par)


def py_kinematic_step(
    pl: Plant,
    i: cython.Py_ssize_t,
    vr: cython.double,
    vl: cython.double,
    robots: cython.double[::1],
    ro: cython.Py_ssize_t,
    dt: cython.double,
) -> None:
    kinematic_step(pl, i, vr, vl, robots, ro, dt)


def py_pd(
    pl: Plant,
    i: cython.Py_ssize_t,
    vr: cython.double,
    vl: cython.double,
    robots: cython.double[::1],
    ro: cython.Py_ssize_t,
    par: cython.double[::1],
    ref_angle: cython.double[::1],
    prev_err: cython.double[::1],
) -> tuple:
    """(tau_r, tau_l); ref_angle and prev_err updated in place."""
    return pd(pl, i, vr, vl, robots, ro, par, ref_angle, prev_err)


def drive_wheels(
    pl: Plant,
    vr: cython.double[::1],
    vl: cython.double[::1],
    robots: cython.double[::1],
    par: cython.double[::1],
    ref_angle: cython.double[::1],
    prev_err: cython.double[::1],
    tau: cython.double[::1],
) -> None:
    """One tick dt of every robot of ``pl`` towards the rim speeds ``vr[i]``, ``vl[i]``, m/s: the wheel PD
    (:func:`pd`), then the Table I dynamics under its torques (:func:`dynamic_step`), as the engine's
    ``dynamic`` mode does. ``tau[2 i]``, ``tau[2 i + 1]`` get robot i's torques, N m; the controller
    state ``ref_angle`` and ``prev_err`` (pair at 2 i) is updated in place."""
    i: cython.Py_ssize_t
    ro: cython.Py_ssize_t
    tau_r: cython.double
    tau_l: cython.double
    for i in range(pl.x.shape[0]):
        ro = i * R_COUNT
        tau_r, tau_l = pd(pl, i, vr[i], vl[i], robots, ro, par, ref_angle, prev_err)
        tau[2 * i] = tau_r
        tau[2 * i + 1] = tau_l
        dynamic_step(pl, i, tau_r, tau_l, robots, ro, par)
