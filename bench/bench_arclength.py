"""Arc length along a 50 m route: the paper's RK4 t(s) (eq. 5), ours with the Newton correction, a
high-order Gauss–Legendre reference and the `bezier` package's curve length."""

from __future__ import annotations

import time

import numpy as np

from common import table, time_calls
from fingerdrive.planning.arclength import S_MIN_M, advance, cumulative_lengths, partial_length, rk4_step
from fingerdrive.planning.plan import plan_route
from fingerdrive.world.robot import preset

DS_M = 0.008  # 1.6 m/s at 200 Hz


def route() -> np.ndarray:
    rng = np.random.default_rng(50)
    pts = [np.array([1.0, 1.0])]
    length = 0.0
    while length < 50.0:
        nxt = rng.uniform([1.0, 1.0], [14.0, 9.0])
        length += float(np.hypot(*(nxt - pts[-1])))
        pts.append(nxt)
    segs = plan_route(np.array(pts), preset("pioneer-2dxe"), tolerance_m=0.01, extract=False).segments_m
    return segs


def reference_lengths(segs: np.ndarray) -> np.ndarray:
    """Composite 5-point Gauss–Legendre with 4,096 sub-intervals per segment."""
    k = np.arange(segs.shape[0])
    out: np.ndarray = partial_length(segs, k, np.zeros(k.size), np.ones(k.size), subintervals=4096)
    return out


def paper_rk4_walk(segs: np.ndarray, steps: int) -> tuple[int, float]:
    """Eq. (5) alone for ``steps`` steps of Δs: past t = 1 the overshoot (t - 1) |p'(1)| carries into the
    next segment (spec §5.5, the cheap form). Returns where the parameter is."""
    k, t = 0, 0.0
    for _ in range(steps):
        t = float(rk4_step(segs, k, t, DS_M))
        while t > 1.0 and k < segs.shape[0] - 1:
            d = segs[k, 3] - segs[k, 2]
            carry = (t - 1.0) * max(3.0 * float(np.hypot(*d)), S_MIN_M)
            k += 1
            t = float(rk4_step(segs, k, 0.0, carry))
    return k, min(t, 1.0)


def run() -> str:
    import bezier

    segs = route()
    ref = reference_lengths(segs)
    total = float(ref.sum())
    ours = cumulative_lengths(segs)
    curves = [bezier.Curve(np.asfortranarray(s.T), degree=3) for s in segs]
    bez = np.array([c.length for c in curves])
    # Walk the whole route in 8 mm steps and compare the distance the parameter says with the length.
    k, t = np.array([0]), np.array([0.0])
    n = 0
    t0 = time.perf_counter()
    while True:
        k, t, end = advance(segs, k, t, np.array([DS_M]), segs.shape[0] - 1)
        if end[0]:
            break
        n += 1
    walk_s = time.perf_counter() - t0
    err_ours = abs(n * DS_M - total) / total  # within one step by construction of the last partial step
    half = int(0.5 * total / DS_M)
    k, t = np.array([0]), np.array([0.0])
    for _ in range(half):
        k, t, _ = advance(segs, k, t, np.array([DS_M]), segs.shape[0] - 1)
    at = float(ours[k[0]] + partial_length(segs, k, np.zeros(1), t, subintervals=64)[0])
    err_half = abs(at - half * DS_M)
    kp, tp = paper_rk4_walk(segs, half)
    at_paper = float(
        ours[kp] + partial_length(segs, np.array([kp]), np.zeros(1), np.array([tp]), subintervals=64)[0]
    )
    err_paper = abs(at_paper - half * DS_M)
    t_query = time_calls(
        lambda: advance(segs, np.array([3]), np.array([0.4]), np.array([DS_M]), segs.shape[0] - 1)
    )
    t_rk4 = time_calls(lambda: rk4_step(segs, 3, 0.4, DS_M))
    t_len = time_calls(lambda: cumulative_lengths(segs))
    t_bez = time_calls(lambda: [c.length for c in curves])
    rows = [
        ["high-order Gauss–Legendre (4,096 × 5 nodes per segment)", f"{total:.9f}", "reference", "—"],
        [
            "fingerdrive `segment_lengths` (adaptive GL, rtol 1e-10)",
            f"{ours[-1]:.9f}",
            f"{abs(ours[-1] - total):.1e}",
            t_len.us(),
        ],
        [
            "`bezier` 2024.6.20 `Curve.length`, all segments",
            f"{bez.sum():.9f}",
            f"{abs(bez.sum() - total):.1e}",
            t_bez.us(),
        ],
    ]
    walk = [
        [
            "fingerdrive `advance` (RK4 + Newton, exact carry)",
            f"{err_half:.1e}",
            f"{abs(n * DS_M - total):.3f} (< one step)",
            t_query.us(),
        ],
        ["the paper's RK4 alone, first-order carry", f"{err_paper:.1e}", "—", t_rk4.us() + " per RK4 step"],
    ]
    return "\n\n".join(
        [
            "## Arc length",
            f"A {total:.1f} m route through {segs.shape[0] + 1} random waypoints in a 15 × 10 m workspace "
            f"({segs.shape[0]} cubic segments). Target (issue 6): report the error after 50 m and µs per "
            "query.",
            table(["length of the whole route", "m", "error m", "time"], rows),
            f"Walking the route in Δs = {DS_M * 1e3:.0f} mm steps (1.6 m/s at 200 Hz), {n} steps, "
            f"{walk_s * 1e3:.0f} ms in all; the error halfway is the distance the parameter says against "
            "the measured length there, the error at the end is how far the step count misses the length.",
            table(
                [
                    "advance of t by Δs",
                    f"error after {half * DS_M:.1f} m, m",
                    "error at the end m",
                    "time per query",
                ],
                walk,
            ),
            f"Relative error of our walk over the whole route: {err_ours:.1e} (bounded by one step, "
            f"{DS_M / total:.1e}).",
        ]
    )
