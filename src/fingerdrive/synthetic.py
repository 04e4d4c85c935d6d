"""Synthetic finger strokes and routes for figures, tests and benchmarks.

A stroke is drawn along a smooth route (a Catmull–Rom curve through a few pad-fraction points), sampled
at a fixed rate with the finger slowing into bends, plus Gaussian jitter of a given size in pad units.
Randomness comes only from the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from fingerdrive import _check
from fingerdrive._check import FloatArray
from fingerdrive.planning.mapping import Workspace
from fingerdrive.planning.stroke import PAPER_PAD, Pad, Stroke

if TYPE_CHECKING:
    from fingerdrive.planning.plan import Plan
    from fingerdrive.world.robot import RobotParams

__all__ = ["SHAPES", "finger_stroke", "random_scenario", "route_suite", "scribble", "scribble_route"]

#: Named routes in pad fractions (v up), used by Figure 4 and the benchmarks.
SHAPES: dict[str, list[tuple[float, float]]] = {
    "s_bend": [(0.08, 0.2), (0.3, 0.25), (0.45, 0.7), (0.65, 0.75), (0.8, 0.35), (0.92, 0.3)],
    "loop": [(0.08, 0.3), (0.4, 0.3), (0.6, 0.45), (0.55, 0.8), (0.35, 0.7), (0.45, 0.35), (0.92, 0.25)],
    "zigzag": [(0.08, 0.2), (0.25, 0.8), (0.42, 0.2), (0.58, 0.8), (0.75, 0.2), (0.92, 0.8)],
    "hook": [(0.1, 0.15), (0.8, 0.2), (0.85, 0.75), (0.3, 0.8), (0.35, 0.45)],
}


def _catmull_rom(points: FloatArray, per_segment: int) -> FloatArray:
    p = np.vstack([2 * points[0] - points[1], points, 2 * points[-1] - points[-2]])
    t = np.linspace(0.0, 1.0, per_segment, endpoint=False)[:, None]
    out = []
    for i in range(1, p.shape[0] - 2):
        p0, p1, p2, p3 = p[i - 1], p[i], p[i + 1], p[i + 2]
        out.append(
            0.5
            * (
                2 * p1
                + (-p0 + p2) * t
                + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t**2
                + (-p0 + 3 * p1 - 3 * p2 + p3) * t**3
            )
        )
    out.append(points[-1:])
    return np.vstack(out)


def finger_stroke(
    rng: np.random.Generator,
    *,
    shape: str | list[tuple[float, float]] = "s_bend",
    n_samples: int = 400,
    jitter_pad: float = 0.0003,
    rate_hz: float = 120.0,
    pad: Pad = PAPER_PAD,
) -> Stroke:
    """A noisy stroke along ``shape`` with ``n_samples`` samples at ``rate_hz``.

    Args:
        rng: Source of the jitter.
        shape: A name from :data:`SHAPES` or pad-fraction points (v up).
        jitter_pad: Standard deviation of the jitter, pad units (0.3 mm on the paper's pad).
    """
    route = np.array(SHAPES[shape] if isinstance(shape, str) else shape, dtype=np.float64)
    _check.positive_int("n_samples", n_samples)
    _check.non_negative("jitter_pad", jitter_pad, "pad units")
    _check.positive("rate_hz", rate_hz, "Hz")
    dense = _catmull_rom(route, 200) * np.array([pad.width, pad.height])
    step = np.hypot(*np.diff(dense, axis=0).T)
    # Fingers slow down in bends: sample density grows with the local turning.
    heading = np.unwrap(np.arctan2(*np.diff(dense, axis=0).T[::-1]))
    turn = np.abs(np.gradient(heading)) / np.maximum(step, 1e-12)
    weight = step * (1.0 + 0.02 * pad.width * turn)
    s = np.concatenate([[0.0], np.cumsum(weight)])
    target = np.linspace(0.0, s[-1], n_samples)
    uv = np.column_stack([np.interp(target, s, dense[:, 0]), np.interp(target, s, dense[:, 1])])
    uv = uv + rng.normal(0.0, jitter_pad, uv.shape) if jitter_pad > 0 else uv
    uv = np.clip(uv, 0.0, [pad.width, pad.height])
    if pad.y_down:
        uv[:, 1] = pad.height - uv[:, 1]
    t = np.arange(n_samples) / rate_hz
    return Stroke.from_samples(pad, np.column_stack([uv, t]))


def scribble_route(
    rng: np.random.Generator, *, length_pad: float, pad: Pad = PAPER_PAD
) -> list[tuple[float, float]]:
    """Random pad-fraction points (at least three) whose polyline is at least ``length_pad`` long."""
    _check.positive("length_pad", length_pad, "pad units")
    scale = np.array([pad.width, pad.height])
    points = [rng.uniform(0.05, 0.95, 2)]
    length = 0.0
    while length < length_pad or len(points) < 3:
        nxt = rng.uniform(0.05, 0.95, 2)
        length += float(np.hypot(*((nxt - points[-1]) * scale)))
        points.append(nxt)
    return [(float(u), float(v)) for u, v in points]


def scribble(
    rng: np.random.Generator,
    *,
    n_samples: int,
    rate_hz: float = 120.0,
    finger_speed_pad_s: float = 0.05,
    jitter_pad: float = 0.0003,
    pad: Pad = PAPER_PAD,
) -> Stroke:
    """A long random stroke with a finger's sample spacing, about ``finger_speed_pad_s / rate_hz``.

    The route wanders through random points of the pad (:func:`scribble_route`) until it is as long as
    ``n_samples`` samples at that spacing need, so more samples mean a longer drawing, not a denser
    one, as with a real finger. Used by the benchmarks.
    """
    _check.positive_int("n_samples", n_samples)
    _check.positive("rate_hz", rate_hz, "Hz")
    _check.positive("finger_speed_pad_s", finger_speed_pad_s, "pad units/s")
    route = scribble_route(rng, length_pad=n_samples * finger_speed_pad_s / rate_hz, pad=pad)
    return finger_stroke(
        rng, shape=route, n_samples=n_samples, jitter_pad=jitter_pad, rate_hz=rate_hz, pad=pad
    )


def route_suite(
    n: int, *, seed: int, robot: RobotParams, workspace: Workspace | None = None
) -> list[tuple[Plan, tuple[float, float, float]]]:
    """``n`` planned routes with their start poses, for closed-loop comparisons (tests, benchmarks).

    Each route has 3 to 6 waypoints at least 1.5 m apart inside the workspace (1.5 m from its edges),
    so that no leg is shorter than a robot's turning needs; the robot starts on the first waypoint
    facing up to 60° away from the first leg, and the path leaves along that heading.
    """
    from fingerdrive.planning.plan import plan_route

    _check.positive_int("n", n)
    ws = workspace or Workspace()
    rng = np.random.default_rng(seed)
    lo = np.array([ws.x_m + 1.5, ws.y_m + 1.5])
    hi = np.array([ws.x_m + ws.width_m - 1.5, ws.y_m + ws.height_m - 1.5])
    out: list[tuple[Plan, tuple[float, float, float]]] = []
    while len(out) < n:
        count = int(rng.integers(3, 7))
        pts = [rng.uniform(lo, hi)]
        while len(pts) < count:
            nxt = rng.uniform(lo, hi)
            if np.hypot(*(nxt - pts[-1])) >= 1.5:
                pts.append(nxt)
        route = np.array(pts)
        lead = route[1] - route[0]
        heading = float(np.arctan2(lead[1], lead[0]) + rng.uniform(-np.pi / 3, np.pi / 3))
        pose = (float(route[0, 0]), float(route[0, 1]), heading)
        out.append((plan_route(route, robot, tolerance_m=0.01, start_pose=pose, extract=False), pose))
    return out


def random_scenario(seed: int, *, robots: int = 3, duration_s: float = 40.0) -> dict[str, object]:
    """A random scenario document (``docs/formats.md`` § Scenario) for safety runs over many seeds.

    On the default 15 × 10 m workspace: 4 to 8 static circles (0.3–0.8 m), 1 to 3 discs (0.2–0.4 m)
    looping at 0.2–0.8 m/s through 3 or 4 random points (blind: they cross circles and do not avoid
    robots), and ``robots`` Pioneer 2-DXE at least 1.5 m apart and 0.5 m clear of every circle and of
    every disc's starting point, each with a route of 3 to 5 waypoints anywhere 1 m inside the edges (a
    route may cross a circle: going round it is the robot's task). Drawn from
    ``numpy.random.default_rng(seed)``.
    """
    _check.positive_int("robots", robots)
    rng = np.random.default_rng(seed)
    ws = Workspace()
    lo, hi = (
        np.array([ws.x_m + 1.0, ws.y_m + 1.0]),
        np.array([ws.x_m + ws.width_m - 1.0, ws.y_m + ws.height_m - 1.0]),
    )
    circles = [(rng.uniform(lo, hi), float(rng.uniform(0.3, 0.8))) for _ in range(int(rng.integers(4, 9)))]
    discs = [
        (
            float(rng.uniform(0.2, 0.4)),
            rng.uniform(lo, hi, (int(rng.integers(3, 5)), 2)),
            float(rng.uniform(0.2, 0.8)),
        )
        for _ in range(int(rng.integers(1, 4)))
    ]
    moving = [
        {"radius_m": round(r, 3), "waypoints_m": w.round(3).tolist(), "speed_m_s": round(v, 3)}
        for r, w, v in discs
    ]
    starts: list[FloatArray] = []
    while len(starts) < robots:
        p = rng.uniform(lo, hi)
        clear = all(np.hypot(*(p - c)) - r >= 0.5 + 0.22 for c, r in circles)
        # Nor does a disc start on a robot: no one could keep clear of that.
        clear = clear and all(np.hypot(*(p - w[0])) - r >= 0.5 + 0.22 for r, w, _ in discs)
        if clear and all(np.hypot(*(p - q)) >= 1.5 for q in starts):
            starts.append(p)
    specs = []
    for i, start in enumerate(starts):
        route = np.vstack([start, rng.uniform(lo, hi, (int(rng.integers(2, 5)), 2))])
        lead = route[1] - route[0]
        specs.append(
            {
                "id": f"r{i + 1}",
                "start_pose": [
                    round(float(start[0]), 3),
                    round(float(start[1]), 3),
                    float(np.arctan2(lead[1], lead[0])),
                ],
                "route": {"waypoints_m": route.round(3).tolist()},
            }
        )
    return {
        "workspace": {"x_m": ws.x_m, "y_m": ws.y_m, "width_m": ws.width_m, "height_m": ws.height_m},
        "duration_s": duration_s,
        "seed": seed,
        "obstacles": {
            "circles": [{"center_m": c.round(3).tolist(), "radius_m": round(r, 3)} for c, r in circles],
            "moving": moving,
        },
        "robots": specs,
    }
