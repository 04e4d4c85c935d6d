"""C's maths under their C names and the stages' small helpers, for the engine run interpreted;
compiled, ``libm.pxd`` gives the same (its inline functions are these, line for line)."""

import math

INFINITY = math.inf
M_PI = math.pi
atan2 = math.atan2
cos = math.cos
fabs = math.fabs
fmod = math.fmod
isfinite = math.isfinite
sin = math.sin
sqrt = math.sqrt


def floor(x: float) -> float:
    """C's floor: a float, and infinities and NaN as they are (math.floor gives an int or raises)."""
    return float(math.floor(x)) if math.isfinite(x) else x


def lround(x: float) -> int:
    """C's lround: halves away from zero (Python's round goes to even)."""
    t = math.trunc(x)
    return t + (int(math.copysign(1.0, x)) if math.fabs(x - t) >= 0.5 else 0)


def min2(a: float, b: float) -> float:
    return a if a < b else b


def max2(a: float, b: float) -> float:
    return a if a > b else b


def clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else (hi if x > hi else x)


def len2d(x: float, y: float) -> float:
    return math.sqrt(x * x + y * y)


def wrap_pi(a: float) -> float:
    """An angle in [-pi, pi)."""
    t = math.fmod(a + M_PI, 2.0 * M_PI)
    return (t + 2.0 * M_PI if t < 0 else t) - M_PI
