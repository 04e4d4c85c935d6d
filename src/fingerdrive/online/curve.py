"""Following the path (spec §5): a cubic Bezier segment's point and derivatives, its arc length by
Gauss-Legendre quadrature, the paper's RK4 advance of ``t`` by a distance (eqs. 4-5) and the nearest
point ahead of ``t``. A segment is 8 doubles ``P0x, P0y, .., P3x, P3y`` at offset ``o`` of a flat array;
a robot's path is a block of such segments. ``arclength.py`` is the same rule in NumPy, vectorised.
"""

import cython

if not cython.compiled:  # compiled, curve.pxd cimports these
    from fingerdrive.online.libm import clamp, fabs, len2d, max2

# The guard on |p'(t)| in the RK4 step (spec §5.2), m per unit t: no division by zero at a cusp
# (arclength.S_MIN_M reads it: py_s_min_m). It and GL_X, GL_W are C globals, typed in curve.pxd.
S_MIN_M = 1e-6
# Five-point Gauss-Legendre on [0, 1]: exact for degree 9 on each sub-interval.
GL_X = [0.04691007703066802, 0.23076534494715845, 0.5, 0.7692346550528415, 0.9530899229693319]
GL_W = [0.11846344252809454, 0.2393143352496832, 0.28444444444444444, 0.2393143352496832, 0.11846344252809454]
NEAREST_SAMPLES = 16
NEAREST_NEWTON = 6


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def bz_eval(
    s: cython.double[::1], o: cython.Py_ssize_t, t: cython.double
) -> tuple[cython.double, cython.double]:
    """The point p(t) of the segment (Bernstein form, eq. 1)."""
    u: cython.double = 1.0 - t
    x: cython.double = (
        u * u * u * s[o] + 3.0 * u * u * t * s[o + 2] + 3.0 * u * t * t * s[o + 4] + t * t * t * s[o + 6]
    )
    y: cython.double = (
        u * u * u * s[o + 1] + 3.0 * u * u * t * s[o + 3] + 3.0 * u * t * t * s[o + 5] + t * t * t * s[o + 7]
    )
    return x, y


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def bz_d1(
    s: cython.double[::1], o: cython.Py_ssize_t, t: cython.double
) -> tuple[cython.double, cython.double]:
    """The derivative p'(t), m per unit t."""
    u: cython.double = 1.0 - t
    x: cython.double = 3.0 * (
        u * u * (s[o + 2] - s[o]) + 2.0 * u * t * (s[o + 4] - s[o + 2]) + t * t * (s[o + 6] - s[o + 4])
    )
    y: cython.double = 3.0 * (
        u * u * (s[o + 3] - s[o + 1]) + 2.0 * u * t * (s[o + 5] - s[o + 3]) + t * t * (s[o + 7] - s[o + 5])
    )
    return x, y


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def bz_d2(
    s: cython.double[::1], o: cython.Py_ssize_t, t: cython.double
) -> tuple[cython.double, cython.double]:
    """The second derivative p''(t)."""
    x: cython.double = 6.0 * (
        (1.0 - t) * (s[o + 4] - 2.0 * s[o + 2] + s[o]) + t * (s[o + 6] - 2.0 * s[o + 4] + s[o + 2])
    )
    y: cython.double = 6.0 * (
        (1.0 - t) * (s[o + 5] - 2.0 * s[o + 3] + s[o + 1]) + t * (s[o + 7] - 2.0 * s[o + 5] + s[o + 3])
    )
    return x, y


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def bz_speed(s: cython.double[::1], o: cython.Py_ssize_t, t: cython.double) -> cython.double:
    """|p'(t)|, m per unit t."""
    dx: cython.double
    dy: cython.double
    dx, dy = bz_d1(s, o, t)
    return len2d(dx, dy)


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
@cython.nogil
def partial_length(
    s: cython.double[::1], o: cython.Py_ssize_t, a: cython.double, b: cython.double, sub: cython.int
) -> cython.double:
    """The length of the segment from t = a to b, m: composite 5-point Gauss-Legendre over ``sub``
    sub-intervals, |p'| from the power form p'(t) = 3 A t^2 + 2 B t + C (eq. 2; arclength.partial_length)."""
    cx: cython.double = 3.0 * (s[o + 2] - s[o])
    cy: cython.double = 3.0 * (s[o + 3] - s[o + 1])
    bx: cython.double = 3.0 * (s[o + 4] - s[o + 2]) - cx
    by: cython.double = 3.0 * (s[o + 5] - s[o + 3]) - cy
    ax: cython.double = s[o + 6] - s[o] - bx - cx
    ay: cython.double = s[o + 7] - s[o + 1] - by - cy
    h: cython.double = (b - a) / sub
    total: cython.double = 0.0
    i: cython.int
    j: cython.int
    tn: cython.double
    dx: cython.double
    dy: cython.double
    for i in range(sub):
        for j in range(5):
            tn = a + h * (i + GL_X[j])
            dx = (3.0 * ax * tn + 2.0 * bx) * tn + cx
            dy = (3.0 * ay * tn + 2.0 * by) * tn + cy
            total += len2d(dx, dy) * GL_W[j]
    return total * h


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def rk4_step(
    s: cython.double[::1], o: cython.Py_ssize_t, t: cython.double, h: cython.double
) -> cython.double:
    """One RK4 step of dt/ds = 1 / max(|p'(t)|, S_MIN_M) over the distance h (eq. 5; the paper prints
    the first and last stages, the middle ones are the standard half steps)."""
    f1: cython.double = 1.0 / max2(bz_speed(s, o, t), S_MIN_M)
    f2: cython.double = 1.0 / max2(bz_speed(s, o, t + 0.5 * h * f1), S_MIN_M)
    f3: cython.double = 1.0 / max2(bz_speed(s, o, t + 0.5 * h * f2), S_MIN_M)
    f4: cython.double = 1.0 / max2(bz_speed(s, o, t + h * f3), S_MIN_M)
    return t + h * (f1 + 2.0 * f2 + 2.0 * f3 + f4) / 6.0


@cython.cfunc
@cython.inline
@cython.exceptval(check=False)
def corrected_step(
    s: cython.double[::1], o: cython.Py_ssize_t, t: cython.double, ds: cython.double
) -> cython.double:
    """The RK4 step, then three Newton steps on the quadrature length L(t, t') = ds, kept in [t, 1]:
    RK4 alone misses by per cent where the speed dips (a sharp reversal). The step ends in the segment."""
    tn: cython.double = clamp(rk4_step(s, o, t, ds), t, 1.0)
    _i: cython.int
    measured: cython.double
    speed: cython.double
    for _i in range(3):
        measured = partial_length(s, o, t, tn, 4)
        speed = max2(bz_speed(s, o, tn), S_MIN_M)
        tn = clamp(tn + (ds - measured) / speed, t, 1.0)
    return tn


@cython.cfunc
@cython.exceptval(check=False)
def advance(
    segs: cython.double[::1],
    o: cython.Py_ssize_t,
    k: cython.longlong,
    t: cython.double,
    ds: cython.double,
    last: cython.longlong,
) -> tuple[cython.bint, cython.longlong, cython.double]:
    """(at_end, k, t) moved ``ds`` m (negative: 0) along the robot's path at ``segs[o:]`` from segment k,
    parameter t, crossing segment ends with the distance left over (spec §5.5; arclength.advance). At
    the end of segment ``last`` it stops at t = 1 with at_end set."""
    left: cython.double = max2(ds, 0.0)
    so: cython.Py_ssize_t
    remaining: cython.double
    while left > 0:
        so = o + 8 * k
        remaining = partial_length(segs, so, t, 1.0, 8)
        if left < remaining:
            return False, k, corrected_step(segs, so, t, left)
        left -= remaining
        if k >= last:
            return True, k, 1.0
        k += 1
        t = 0.0
    return False, k, t


@cython.cfunc
@cython.exceptval(check=False)
def _dist2(
    s: cython.double[::1], o: cython.Py_ssize_t, t: cython.double, px: cython.double, py: cython.double
) -> cython.double:
    bx: cython.double
    by: cython.double
    bx, by = bz_eval(s, o, t)
    return (bx - px) * (bx - px) + (by - py) * (by - py)


@cython.cfunc
@cython.exceptval(check=False)
def nearest_ahead(
    s: cython.double[::1], o: cython.Py_ssize_t, t: cython.double, px: cython.double, py: cython.double
) -> cython.double:
    """The parameter of the segment's point nearest (px, py) ahead of t: the first local minimum of the
    distance on [t, 1] (t itself where the distance grows from there). It is bracketed on NEAREST_SAMPLES
    even steps of t, then refined in its bracket by Newton steps on g(t) = (p(t) - P) . p'(t) = d(d^2/2)/dt,
    each kept inside the bracket (bisection where a step would leave it, or where g' <= 0). Unguarded
    Newton from t could jump to a later pass of the curve, or to its end (arclength.nearest_ahead)."""
    start: cython.double = t
    h: cython.double = (1.0 - start) / NEAREST_SAMPLES
    if h <= 0.0:
        return start
    j: cython.int = 0
    here: cython.double = _dist2(s, o, start, px, py)
    nxt: cython.double = _dist2(s, o, start + h, px, py)
    while j < NEAREST_SAMPLES and nxt < here:
        j += 1
        here = nxt
        if j < NEAREST_SAMPLES:
            nxt = _dist2(s, o, start + (j + 1) * h, px, py)
    lo: cython.double = start + (j - 1) * h if j > 0 else start
    hi: cython.double = start + (j + 1) * h if j < NEAREST_SAMPLES else 1.0
    t = start + j * h
    _i: cython.int
    bx: cython.double
    by: cython.double
    d1x: cython.double
    d1y: cython.double
    d2x: cython.double
    d2y: cython.double
    rx: cython.double
    ry: cython.double
    g: cython.double
    gp: cython.double
    flat: cython.bint
    step: cython.double
    for _i in range(NEAREST_NEWTON):
        bx, by = bz_eval(s, o, t)
        d1x, d1y = bz_d1(s, o, t)
        d2x, d2y = bz_d2(s, o, t)
        rx = bx - px
        ry = by - py
        g = rx * d1x + ry * d1y
        gp = d1x * d1x + d1y * d1y + rx * d2x + ry * d2y
        # The minimum lies where g changes from - to +: shrink the bracket to that side of t. At a
        # maximum of the distance (the robot on the normal at t, the curve bending towards it: g is 0
        # there, or a rounding error off it, and g' < 0), the minimum lies ahead.
        flat = fabs(g) <= 1e-12 * len2d(rx, ry) * len2d(d1x, d1y)
        if g > 0 and not (flat and gp < 0):
            hi = t
        elif g < 0 or gp < 0:
            lo = t
        else:
            break
        step = t - g / gp if gp > 0 else 0.5 * (lo + hi)
        if not lo <= step <= hi:
            step = 0.5 * (lo + hi)
        if step == t:
            break
        t = step
    return clamp(t, start, 1.0)


def _buffer(obj: object, what: str, count: cython.Py_ssize_t, writable: cython.bint) -> memoryview:
    """``obj``'s buffer as a flat memoryview of doubles, checked as _tick.c's get() checks it: C-contiguous,
    format "d", ``count`` items (``count < 0``: any), writable if asked."""
    view = memoryview(obj)  # TypeError if obj has no buffer, as PyObject_GetBuffer
    if view.format != "d" or not view.c_contiguous:
        raise ValueError(f"segment_lengths: {what} must be a C-contiguous float64 array")
    if writable and view.readonly:
        raise ValueError(f"segment_lengths: {what} must be writable")
    n: cython.Py_ssize_t = view.nbytes // 8
    if count >= 0 and n != count:
        raise ValueError(f"segment_lengths: {what} must have {count} items, got {n}")
    return view.cast("B").cast("d")


def segment_lengths(
    segments: object, out: object, rtol: cython.double, subintervals: cython.int, max_subintervals: cython.int
) -> None:
    """The length of every segment of ``segments`` (K, 4, 2) into ``out`` (K,), m (arclength.segment_lengths):
    sub-intervals double, from ``subintervals``, until two estimates agree to ``rtol`` relative or
    ``max_subintervals`` is reached; a dip of the speed towards zero slows any fixed rule, and only those
    segments pay for the refinement."""
    sv = _buffer(segments, "segments", -1, False)
    k: cython.Py_ssize_t = sv.nbytes // 64
    if sv.nbytes != k * 64:
        raise ValueError("segment_lengths: segments must be (K, 4, 2)")
    s: cython.double[::1] = sv
    o: cython.double[::1] = _buffer(out, "out", k, True)
    i: cython.Py_ssize_t
    n: cython.int
    length: cython.double
    finer: cython.double
    settled: cython.bint
    with cython.nogil:
        for i in range(k):
            n = subintervals
            length = partial_length(s, 8 * i, 0.0, 1.0, n)
            while n < max_subintervals:
                n *= 2
                finer = partial_length(s, 8 * i, 0.0, 1.0, n)
                settled = fabs(finer - length) <= rtol * finer
                length = finer
                if settled:
                    break
            o[i] = length


# Python entry points to the functions above, for the tests (the engine calls the cfuncs directly).


def py_s_min_m() -> float:
    """S_MIN_M, for Python (planning.arclength names it)."""
    return S_MIN_M


def py_bz(s: cython.double[::1], o: cython.Py_ssize_t, t: cython.double) -> tuple:
    """(p(t), p'(t), p''(t)), each an (x, y) pair."""
    return bz_eval(s, o, t), bz_d1(s, o, t), bz_d2(s, o, t)


def py_partial_length(
    s: cython.double[::1], o: cython.Py_ssize_t, a: cython.double, b: cython.double, sub: cython.int
) -> float:
    return partial_length(s, o, a, b, sub)


def py_rk4_step(s: cython.double[::1], o: cython.Py_ssize_t, t: cython.double, h: cython.double) -> float:
    return rk4_step(s, o, t, h)


def py_corrected_step(
    s: cython.double[::1], o: cython.Py_ssize_t, t: cython.double, ds: cython.double
) -> float:
    return corrected_step(s, o, t, ds)


def py_advance(
    segs: cython.double[::1],
    o: cython.Py_ssize_t,
    k: cython.longlong,
    t: cython.double,
    ds: cython.double,
    last: cython.longlong,
) -> tuple:
    """(at_end, k, t)."""
    return advance(segs, o, k, t, ds, last)


def py_nearest_ahead(
    s: cython.double[::1], o: cython.Py_ssize_t, t: cython.double, px: cython.double, py: cython.double
) -> float:
    return nearest_ahead(s, o, t, px, py)
