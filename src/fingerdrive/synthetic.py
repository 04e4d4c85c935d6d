"""Synthetic finger strokes and routes for figures, tests and benchmarks.

A stroke is drawn along a smooth route (a Catmull–Rom curve through a few pad-fraction points), sampled
at a fixed rate with the finger slowing into bends, plus Gaussian jitter of a given size in pad units.
Randomness comes only from the ``numpy.random.Generator`` passed in.

The corpus of human-like routes (``bench/bench_corpus.py``): :data:`TEMPLATES` holds the classic
single-stroke gestures of the $1 recognizer (Wobbrock, Wilson & Li, UIST 2007), a few letters and
spirals; :func:`draw_template` draws one with a person's variation (:class:`Variation`: size,
position, rotation, speed that drops into corners by the two-thirds power law, tremor, jitter,
sample rate). :func:`wall_stroke`, :func:`circles_on_path`, :func:`crossing_disc` and
:func:`shelf_route` build routes that pass near walls, through obstacles and along shelves.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from fingerdrive import _check
from fingerdrive._check import FloatArray
from fingerdrive.errors import ParameterError
from fingerdrive.planning.mapping import Workspace
from fingerdrive.planning.stroke import PAPER_PAD, Pad, Stroke

if TYPE_CHECKING:
    from fingerdrive.planning.plan import Plan
    from fingerdrive.world.obstacles import Circle, MovingObstacle, OccupancyGrid
    from fingerdrive.world.robot import RobotParams

__all__ = [
    "SHAPES",
    "TEMPLATES",
    "ShelfKind",
    "Template",
    "Variation",
    "circles_on_path",
    "crossing_disc",
    "draw_route",
    "draw_template",
    "finger_stroke",
    "layout",
    "map_clearance",
    "random_scenario",
    "route_suite",
    "scribble",
    "scribble_route",
    "shelf_route",
    "shelves",
    "wall_stroke",
]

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


# --- The corpus of human-like routes -----------------------------------------------------------------

Point = tuple[float, float]


@dataclass(frozen=True)
class Template:
    """A single-stroke gesture as a person means it, in a unit box (v up).

    Attributes:
        name: The gesture's name (:data:`TEMPLATES`' key).
        pieces: Runs of points drawn in order; a run of three or more points is smooth (a Catmull–Rom
            curve through them), a run of two a straight line. Consecutive runs share their end
            point, where the finger turns a corner.
        closed: The stroke is a loop (a circle) that a person may start anywhere along, either way.
    """

    name: str
    pieces: tuple[tuple[Point, ...], ...]
    closed: bool = False

    def __post_init__(self) -> None:
        if not self.pieces or any(len(p) < 2 for p in self.pieces):
            raise ParameterError(f"template {self.name!r}: every piece needs at least two points")
        for a, b in zip(self.pieces, self.pieces[1:], strict=False):
            if a[-1] != b[0]:
                raise ParameterError(f"template {self.name!r}: a piece must start where the last ended")

    def dense(self, spacing: float = 0.004) -> FloatArray:
        """The gesture as ``(N, 2)`` points about ``spacing`` apart, scaled so its larger side is 1."""
        parts: list[FloatArray] = []
        for piece in self.pieces:
            pts = np.array(piece, dtype=np.float64)
            if pts.shape[0] == 2:
                n = max(int(np.hypot(*(pts[1] - pts[0])) / spacing), 2)
                line = pts[0] + np.linspace(0.0, 1.0, n + 1)[:, None] * (pts[1] - pts[0])
                parts.append(line if not parts else line[1:])
            else:
                curve = _catmull_rom(pts, 50)
                parts.append(curve if not parts else curve[1:])
        out = _resample(np.vstack(parts), spacing)
        lo, hi = out.min(axis=0), out.max(axis=0)
        scaled: FloatArray = (out - lo) / max(float((hi - lo).max()), 1e-12)
        return scaled


def _lines(*points: Point) -> tuple[tuple[Point, ...], ...]:
    """Straight strokes between consecutive points, a corner at each."""
    return tuple((a, b) for a, b in itertools.pairwise(points))


def _arc(cx: float, cy: float, r: float, a0_deg: float, a1_deg: float, n: int) -> tuple[Point, ...]:
    a = np.radians(np.linspace(a0_deg, a1_deg, n))
    return tuple((float(cx + r * math.cos(t)), float(cy + r * math.sin(t))) for t in a)


def _spiral(turns: float, inward: bool) -> tuple[Point, ...]:
    theta = np.linspace(0.0, 2.0 * np.pi * turns, int(24 * turns) + 1)
    r = 0.08 + 0.42 * theta / theta[-1]
    pts = np.column_stack([0.5 + r * np.cos(theta), 0.5 + r * np.sin(theta)])
    return tuple((float(x), float(y)) for x, y in (pts[::-1] if inward else pts))


def _star() -> tuple[tuple[Point, ...], ...]:
    corners = [
        (0.5 + 0.5 * math.cos(math.radians(a)), 0.5 + 0.5 * math.sin(math.radians(a)))
        for a in (234.0, 90.0, 306.0, 162.0, 18.0, 234.0)
    ]
    return _lines(*corners)


#: The corpus's gestures: the sixteen single-stroke gestures of the $1 recognizer's set (triangle, x,
#: rectangle, circle, check, caret, zig-zag, arrow, left and right square bracket, v, delete mark, left
#: and right curly brace, star, pigtail; question mark), the letters S, M, W, e and a, and spirals.
TEMPLATES: dict[str, Template] = {
    t.name: t
    for t in (
        Template("triangle", _lines((0.0, 0.0), (0.5, 0.9), (1.0, 0.0), (0.03, 0.02))),
        Template("x", _lines((0.0, 1.0), (1.0, 0.0), (1.0, 1.0), (0.0, 0.0))),
        Template("rectangle", _lines((0.0, 0.0), (0.0, 0.7), (1.0, 0.7), (1.0, 0.0), (0.02, 0.0))),
        Template("circle", (_arc(0.5, 0.5, 0.5, 90.0, 450.0 + 15.0, 26),), closed=True),
        Template("check", _lines((0.0, 0.5), (0.3, 0.0), (1.0, 1.0))),
        Template("caret", _lines((0.0, 0.0), (0.5, 1.0), (1.0, 0.0))),
        Template("zigzag", _lines((0.0, 1.0), (0.25, 0.0), (0.5, 1.0), (0.75, 0.0), (1.0, 1.0))),
        Template("arrow", _lines((0.0, 0.0), (1.0, 1.0), (0.55, 0.95), (1.0, 1.0), (0.95, 0.55))),
        Template("left_square_bracket", _lines((0.6, 1.0), (0.0, 1.0), (0.0, 0.0), (0.6, 0.0))),
        Template("right_square_bracket", _lines((0.0, 1.0), (0.6, 1.0), (0.6, 0.0), (0.0, 0.0))),
        Template("v", _lines((0.0, 1.0), (0.5, 0.0), (1.0, 1.0))),
        Template("delete", _lines((0.0, 1.0), (1.0, 0.0), (0.0, 0.0), (1.0, 1.0))),
        Template(
            "left_curly_brace",
            (
                ((0.6, 1.0), (0.35, 0.95), (0.3, 0.7), (0.25, 0.55), (0.0, 0.5)),
                ((0.0, 0.5), (0.25, 0.45), (0.3, 0.3), (0.35, 0.05), (0.6, 0.0)),
            ),
        ),
        Template(
            "right_curly_brace",
            (
                ((0.0, 1.0), (0.25, 0.95), (0.3, 0.7), (0.35, 0.55), (0.6, 0.5)),
                ((0.6, 0.5), (0.35, 0.45), (0.3, 0.3), (0.25, 0.05), (0.0, 0.0)),
            ),
        ),
        Template("star", _star()),
        Template(
            "pigtail",
            (((0.0, 0.0), (0.5, 0.45), (0.75, 0.85), (0.55, 1.0), (0.35, 0.8), (0.6, 0.45), (1.0, 0.3)),),
        ),
        Template(
            "question_mark",
            (
                ((0.1, 0.75), (0.3, 0.98), (0.65, 1.0), (0.85, 0.78), (0.7, 0.52), (0.5, 0.42)),
                ((0.5, 0.42), (0.5, 0.05)),
            ),
        ),
        Template(
            "S",
            (
                (
                    (0.9, 0.9),
                    (0.5, 1.0),
                    (0.1, 0.8),
                    (0.3, 0.55),
                    (0.7, 0.45),
                    (0.9, 0.2),
                    (0.5, 0.0),
                    (0.1, 0.1),
                ),
            ),
        ),
        Template("M", _lines((0.0, 0.0), (0.1, 1.0), (0.5, 0.35), (0.9, 1.0), (1.0, 0.0))),
        Template("W", _lines((0.0, 1.0), (0.25, 0.0), (0.5, 0.7), (0.75, 0.0), (1.0, 1.0))),
        Template(
            "e",
            (
                (
                    (0.1, 0.5),
                    (0.9, 0.55),
                    (0.8, 0.9),
                    (0.45, 1.0),
                    (0.1, 0.7),
                    (0.2, 0.2),
                    (0.6, 0.05),
                    (1.0, 0.2),
                ),
            ),
        ),
        Template(
            "a",
            (
                ((0.75, 0.85), (0.4, 1.0), (0.05, 0.6), (0.3, 0.1), (0.7, 0.35), (0.78, 0.85)),
                ((0.78, 0.85), (0.78, 0.15), (0.95, 0.0)),
            ),
        ),
        Template("spiral", (_spiral(2.25, inward=False),)),
        Template("spiral_in", (_spiral(2.0, inward=True),)),
    )
}


def _resample(points: FloatArray, spacing: float) -> FloatArray:
    """The polyline ``points`` at equal arc-length steps of about ``spacing`` (both ends kept)."""
    step = np.hypot(*np.diff(points, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(step)])
    n = max(math.ceil(s[-1] / spacing), 1)
    target = np.linspace(0.0, s[-1], n + 1)
    return np.column_stack([np.interp(target, s, points[:, 0]), np.interp(target, s, points[:, 1])])


@dataclass(frozen=True, kw_only=True)
class Variation:
    """How one person draws one gesture, in pad-independent units (pad heights, seconds).

    Attributes:
        size: The gesture's larger side, pad heights (it is shrunk to fit the pad if it must be).
        place_u, place_v: Where the gesture lies in the room the pad leaves it, 0 (left, bottom) to 1.
        rotation_rad: Rotation about its centre, counter-clockwise, rad.
        speed_pad_s: Finger speed on straight stretches, pad heights per second.
        corner_slowing: How much the finger slows into bends: 0 keeps the speed, 1 follows the
            two-thirds power law of human drawing (speed ∝ curvature^(-1/3); Lacquaniti, Terzuolo &
            Viviani 1983), floored at a tenth of ``speed_pad_s``.
        rate_hz: Touch sample rate, Hz.
        tremor_pad, tremor_hz: Amplitude (pad heights) and frequency (Hz) of the hand's tremor.
        jitter_pad: Standard deviation of the sensor's white jitter, pad heights.
        start_fraction, clockwise: For a closed gesture: where along it the finger starts (0–1) and
            whether it goes round clockwise.
    """

    size: float
    place_u: float = 0.5
    place_v: float = 0.5
    rotation_rad: float = 0.0
    speed_pad_s: float = 1.5
    corner_slowing: float = 0.8
    rate_hz: float = 120.0
    tremor_pad: float = 0.002
    tremor_hz: float = 9.0
    jitter_pad: float = 0.005
    start_fraction: float = 0.0
    clockwise: bool = False

    def __post_init__(self) -> None:
        _check.in_range("size", self.size, 0.02, 10.0, "pad heights")
        _check.in_range("place_u", self.place_u, 0.0, 1.0)
        _check.in_range("place_v", self.place_v, 0.0, 1.0)
        _check.finite("rotation_rad", self.rotation_rad, "rad")
        _check.positive("speed_pad_s", self.speed_pad_s, "pad heights/s")
        _check.in_range("corner_slowing", self.corner_slowing, 0.0, 1.0)
        _check.positive("rate_hz", self.rate_hz, "Hz")
        _check.non_negative("tremor_pad", self.tremor_pad, "pad heights")
        _check.non_negative("tremor_hz", self.tremor_hz, "Hz")
        _check.non_negative("jitter_pad", self.jitter_pad, "pad heights")
        _check.in_range("start_fraction", self.start_fraction, 0.0, 1.0)

    @classmethod
    def draw(
        cls,
        rng: np.random.Generator,
        *,
        size: tuple[float, float] = (0.3, 0.9),
        max_rotation_deg: float = 25.0,
    ) -> Variation:
        """A person's variation: size uniform in ``size`` (pad heights), anywhere on the pad, rotated up
        to ``max_rotation_deg`` either way; on the paper's 40 mm high pad the finger moves at 25–140
        mm/s with a 5–15 Hz tremor of 0.04–0.3 mm and 0.05–0.35 mm of jitter, sampled at 50–240 Hz.
        Draws a fixed count of numbers from ``rng``, so one seed gives one variation."""
        u = rng.uniform(0.0, 1.0, 14)
        lo, hi = size
        return cls(
            size=float(lo + (hi - lo) * u[0]),
            place_u=float(u[1]),
            place_v=float(u[2]),
            rotation_rad=math.radians(max_rotation_deg) * float(2.0 * u[3] - 1.0),
            speed_pad_s=float(np.exp(np.log(0.6) + (np.log(3.5) - np.log(0.6)) * u[4])),
            corner_slowing=float(0.4 + 0.6 * u[5]),
            rate_hz=float((50.0, 60.0, 90.0, 120.0, 240.0)[int(u[6] * 5) % 5]),
            tremor_pad=float(0.001 + 0.0065 * u[7]),
            tremor_hz=float(5.0 + 10.0 * u[8]),
            jitter_pad=float(0.00125 + 0.0075 * u[9]),
            start_fraction=float(u[10]),
            clockwise=bool(u[11] < 0.5),
        )


def draw_route(
    rng: np.random.Generator,
    route: object,
    *,
    variation: Variation,
    pad: Pad = PAPER_PAD,
) -> Stroke:
    """A stroke drawn along ``route`` (``(N, 2)`` pad fractions, v up) as a person would: the finger
    speeds up from rest, slows into bends (``variation.corner_slowing``) and to the lift, its speed
    wanders by ±10 %, the hand trembles and the sensor jitters; samples at ``variation.rate_hz``,
    clipped onto the pad. The position and size in ``variation`` are not used (the route is where it
    is). Randomness: ``rng`` only."""
    pts = _check.points("route", route, min_rows=2)
    aspect = pad.width / pad.height
    v = variation
    path = _resample(pts * np.array([aspect, 1.0]), 0.002)  # pad heights
    if path.shape[0] < 3:
        raise ParameterError("route must be longer than a few thousandths of the pad")
    step = np.hypot(*np.diff(path, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(step)])
    length = float(s[-1])
    # Curvature of the path as the hand smooths it (over about 0.4 mm on the 40 mm pad).
    kernel = np.exp(-0.5 * (np.arange(-15, 16) / 5.0) ** 2)
    kernel /= kernel.sum()
    padded = np.pad(path, ((15, 15), (0, 0)), mode="edge")
    smooth = np.column_stack([np.convolve(padded[:, i], kernel, mode="valid") for i in range(2)])
    d1 = np.gradient(smooth, s, axis=0)
    d2 = np.gradient(d1, s, axis=0)
    curvature = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.maximum(
        np.hypot(d1[:, 0], d1[:, 1]) ** 3, 1e-12
    )
    # Two-thirds power law: v ∝ κ^(-1/3), full speed on bends wider than a tenth of the pad height.
    law = np.minimum(1.0, (10.0 / np.maximum(curvature, 1e-9)) ** (1.0 / 3.0))
    speed = v.speed_pad_s * np.maximum(law**v.corner_slowing, 0.1)
    ramp = np.minimum(1.0, 0.3 + 0.7 * np.minimum(s, length - s) / max(0.04 * length, 1e-9))
    phase, cycles = rng.uniform(0.0, 2.0 * np.pi), rng.uniform(0.5, 2.0)
    speed = speed * ramp * (1.0 + 0.1 * np.sin(2.0 * np.pi * cycles * s / length + phase))
    time = np.concatenate([[0.0], np.cumsum(step / (0.5 * (speed[1:] + speed[:-1])))])
    n = int(time[-1] * v.rate_hz)
    t = (
        np.append(np.arange(n + 1) / v.rate_hz, time[-1])
        if time[-1] * v.rate_hz > n
        else np.arange(n + 1) / v.rate_hz
    )
    uv = np.column_stack([np.interp(t, time, path[:, 0]), np.interp(t, time, path[:, 1])])
    tremor_phase = rng.uniform(0.0, 2.0 * np.pi, 2)
    uv = uv + v.tremor_pad * np.sin(2.0 * np.pi * v.tremor_hz * t[:, None] + tremor_phase[None])
    uv = uv + rng.normal(0.0, v.jitter_pad, uv.shape)
    samples = np.column_stack([uv[:, 0] / aspect * pad.width, uv[:, 1] * pad.height, t])
    samples[:, 0] = np.clip(samples[:, 0], 0.0, pad.width)
    samples[:, 1] = np.clip(samples[:, 1], 0.0, pad.height)
    if pad.y_down:
        samples[:, 1] = pad.height - samples[:, 1]
    return Stroke.from_samples(pad, samples)


def _closed_start(dense: FloatArray, variation: Variation) -> FloatArray:
    """A loop started at ``variation.start_fraction`` of its way round, in its direction."""
    loop = dense[::-1] if variation.clockwise else dense
    k = int(variation.start_fraction * (loop.shape[0] - 1))
    # The template overlaps its start by a little; keep that overlap after the new start.
    overlap = int(0.04 * loop.shape[0])
    body = loop[: loop.shape[0] - overlap]
    out: FloatArray = np.vstack([body[k:], body[: k + overlap]])
    return out


def layout(
    template: Template, variation: Variation, *, pad: Pad = PAPER_PAD, margin: float = 0.06
) -> FloatArray:
    """Where ``template`` lies on the pad as ``variation`` places it: ``(N, 2)`` pad fractions, v up,
    at least ``margin`` pad heights from every edge (the gesture is shrunk if it does not fit)."""
    aspect = pad.width / pad.height
    pts = template.dense()
    if template.closed:
        pts = _closed_start(pts, variation)
    c, s = math.cos(variation.rotation_rad), math.sin(variation.rotation_rad)
    pts = (pts - 0.5) @ np.array([[c, s], [-s, c]]) * variation.size
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    room = np.array([aspect, 1.0]) - 2.0 * margin
    fit = float(min(1.0, *(room / np.maximum(hi - lo, 1e-12))))
    pts, lo, hi = pts * fit, lo * fit, hi * fit
    free = room - (hi - lo)
    corner = margin + free * np.array([variation.place_u, variation.place_v]) - lo
    out: FloatArray = (pts + corner) / np.array([aspect, 1.0])
    return out


def draw_template(
    rng: np.random.Generator,
    template: str | Template,
    *,
    variation: Variation | None = None,
    pad: Pad = PAPER_PAD,
    margin: float = 0.06,
) -> Stroke:
    """A stroke of ``template`` (a :data:`TEMPLATES` name) drawn with ``variation``, or with a variation
    drawn from ``rng`` (:meth:`Variation.draw`); ``margin``: see :func:`layout`."""
    tpl = TEMPLATES[template] if isinstance(template, str) else template
    var = variation if variation is not None else Variation.draw(rng)
    return draw_route(rng, layout(tpl, var, pad=pad, margin=margin), variation=var, pad=pad)


def wall_stroke(
    rng: np.random.Generator,
    template: str | Template,
    *,
    workspace: Workspace,
    pad: Pad = PAPER_PAD,
    gap_m: tuple[float, float] = (0.3, 0.7),
) -> Stroke:
    """``template`` drawn against one edge of the pad (chosen by ``rng``): mapped onto ``workspace``
    (stretched), its nearest point lies ``gap_m`` (uniform) from that wall; the other edges keep the
    usual margin."""
    var = Variation.draw(rng)
    edge = int(rng.integers(4))
    gap = float(rng.uniform(*gap_m)) / workspace.height_m  # pad heights (stretch keeps the aspect)
    if edge < 2:
        var = dataclasses.replace(var, place_u=float(edge))
    else:
        var = dataclasses.replace(var, place_v=float(edge - 2))
    tpl = TEMPLATES[template] if isinstance(template, str) else template
    return draw_route(rng, layout(tpl, var, pad=pad, margin=gap), variation=var, pad=pad)


def _path_points(plan: Plan, spacing_m: float = 0.02) -> tuple[FloatArray, FloatArray]:
    from fingerdrive.planning.bezier import sample

    per = max(int(plan.segment_lengths_m.max() / spacing_m), 8)
    pts = sample(plan.segments_m, per)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    return pts, s


def circles_on_path(
    rng: np.random.Generator,
    plan: Plan,
    *,
    count: int,
    radius_m: tuple[float, float] = (0.3, 0.5),
    ends_clear_m: float = 0.8,
    spacing_m: float = 2.0,
    offset_m: float = 0.15,
) -> list[Circle]:
    """Up to ``count`` static circles placed on the planned path (the centre within ``offset_m`` of
    it), ``spacing_m`` apart along it, their surfaces at least ``ends_clear_m`` clear of the robot at
    the start and at the goal: fewer where the path is too short."""
    from fingerdrive.world.obstacles import Circle

    _check.positive_int("count", count)
    pts, s = _path_points(plan)
    start, goal = plan.waypoints_m[0], plan.waypoints_m[-1]
    out: list[Circle] = []
    taken: list[float] = []  # arc length at each circle, m
    for _ in range(20 * count):
        if len(out) == count:
            break
        k = int(rng.integers(1, pts.shape[0]))
        r = float(rng.uniform(*radius_m))
        tangent = pts[k] - pts[k - 1]
        normal = np.array([-tangent[1], tangent[0]]) / max(float(np.hypot(*tangent)), 1e-12)
        centre = pts[k] + normal * rng.uniform(-offset_m, offset_m)
        clear = min(math.dist(centre, start), math.dist(centre, goal)) - r - plan.robot.radius_m
        if clear < ends_clear_m:
            continue
        if any(abs(s[k] - sk) < spacing_m for sk in taken) or any(
            math.dist(centre, c.center_m) < r + c.radius_m + 1.0 for c in out
        ):
            continue
        out.append(Circle((float(centre[0]), float(centre[1])), round(r, 3)))
        taken.append(float(s[k]))
    return out


def crossing_disc(
    rng: np.random.Generator,
    plan: Plan,
    *,
    speed_m_s: float = 0.8,
    radius_m: float = 0.3,
    timing_s: float = 0.5,
) -> MovingObstacle:
    """A disc crossing the planned path square to it at ``speed_m_s``, timed (±``timing_s``) to reach
    it where the robot, driving the plan's speed profile, will be then: somewhere in the middle 20–80 %
    of the path, from either side (the side keeping its start away from the robot's)."""
    from fingerdrive.world.obstacles import MovingObstacle

    pts, s = _path_points(plan)
    target = float(rng.uniform(0.2, 0.8)) * s[-1]
    k = int(np.searchsorted(s, target).clip(1, pts.shape[0] - 1))
    tangent = (pts[k] - pts[k - 1]) / max(float(np.hypot(*(pts[k] - pts[k - 1]))), 1e-12)
    normal = np.array([-tangent[1], tangent[0]])
    prof = plan.profile
    when = float(np.interp(target, prof.s_m, prof.time_s)) + float(rng.uniform(-timing_s, timing_s))
    side = 1.0 if rng.uniform() < 0.5 else -1.0
    begin = pts[k] - side * normal * speed_m_s * max(when, 0.0)
    if math.dist(begin, plan.waypoints_m[0]) < 1.5:
        side = -side
        begin = pts[k] - side * normal * speed_m_s * max(when, 0.0)
    velocity = side * normal * speed_m_s
    return MovingObstacle(
        radius_m,
        start_m=(float(begin[0]), float(begin[1])),
        velocity_m_s=(float(velocity[0]), float(velocity[1])),
    )


Box = tuple[float, float, float, float]
ShelfKind = Literal["along", "through", "around"]


def shelves(grid: OccupancyGrid) -> list[Box]:
    """The map's shelves: bounding boxes ``(x0, y0, x1, y1)``, m, of the groups of occupied cells
    (4-connected) that do not touch the map's border."""
    occ = grid.occupied
    rows, cols = occ.shape
    seen = np.zeros_like(occ)
    out: list[Box] = []
    for r0, c0 in zip(*np.nonzero(occ), strict=True):
        if seen[r0, c0]:
            continue
        stack, cells = [(int(r0), int(c0))], []
        seen[r0, c0] = True
        while stack:
            r, c = stack.pop()
            cells.append((r, c))
            for rr, cc in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)):
                if 0 <= rr < rows and 0 <= cc < cols and occ[rr, cc] and not seen[rr, cc]:
                    seen[rr, cc] = True
                    stack.append((rr, cc))
        arr = np.array(cells)
        if (
            arr[:, 0].min() == 0
            or arr[:, 1].min() == 0
            or arr[:, 0].max() == rows - 1
            or arr[:, 1].max() == cols - 1
        ):
            continue
        res = grid.resolution_m
        x0 = grid.origin_m[0] + arr[:, 1].min() * res
        x1 = grid.origin_m[0] + (arr[:, 1].max() + 1) * res
        y0 = grid.origin_m[1] + (rows - 1 - arr[:, 0].max()) * res
        y1 = grid.origin_m[1] + (rows - arr[:, 0].min()) * res
        out.append((float(x0), float(y0), float(x1), float(y1)))
    return out


def map_clearance(grid: OccupancyGrid, points_m: object) -> FloatArray:
    """Exact distance from each point to the nearest occupied cell (a square) of ``grid``, m (0 inside
    one); the map's outside does not count."""
    pts = _check.points("points_m", points_m, min_rows=1)
    rows, cols = np.nonzero(grid.occupied)
    centres = grid.cell_centers(rows, cols)
    half = 0.5 * grid.resolution_m
    out = np.empty(pts.shape[0])
    for i in range(0, pts.shape[0], 256):
        d = np.abs(pts[i : i + 256, None, :] - centres[None]) - half
        out[i : i + 256] = np.hypot(*np.maximum(d, 0.0).transpose(2, 0, 1)).min(axis=1)
    return out


def shelf_route(
    rng: np.random.Generator,
    grid: OccupancyGrid,
    kind: ShelfKind,
    *,
    pad: Pad = PAPER_PAD,
    clearance_m: float = 0.45,
) -> Stroke:
    """A stroke on a map (mapped by stretching the pad onto the map's extent) that runs ``along`` a
    shelf's long side 0.4–0.8 m off its face, ``through`` a shelf (start and goal free, 0.8–2 m either
    side), or ``around`` one end of a shelf from one side to the other. Start and goal are at least
    ``clearance_m`` from every occupied cell; the drawing wobbles as a person's does."""
    ws = grid.workspace
    boxes = shelves(grid)
    if not boxes:
        raise ParameterError("the map has no shelves (occupied areas away from its border)")
    for _ in range(200):
        x0, y0, x1, y1 = boxes[int(rng.integers(len(boxes)))]
        vertical = (y1 - y0) >= (x1 - x0)
        # Work in the shelf's frame: a runs along its long axis, b across it.
        a0, a1, b0, b1 = (y0, y1, x0, x1) if vertical else (x0, x1, y0, y1)
        side = 1.0 if rng.uniform() < 0.5 else -1.0
        face = b1 if side > 0 else b0
        if kind == "along":
            off = face + side * rng.uniform(0.4, 0.8)
            ends = (a0 - rng.uniform(0.6, 1.5), a1 + rng.uniform(0.6, 1.5))
            a = np.linspace(*ends, 5)
            b = off + rng.normal(0.0, 0.04, 5)
        elif kind == "through":
            mid = rng.uniform(a0 + 0.2 * (a1 - a0), a1 - 0.2 * (a1 - a0))
            near, far = (b0, b1) if side > 0 else (b1, b0)
            b = np.array([near - side * rng.uniform(0.8, 2.0), far + side * rng.uniform(0.8, 2.0)])
            a = np.array([mid, mid + rng.normal(0.0, 0.2)])
        else:
            end = a1 if rng.uniform() < 0.5 else a0
            sign = 1.0 if end == a1 else -1.0
            off = rng.uniform(0.5, 0.9)
            a = np.array(
                [
                    end - sign * rng.uniform(1.0, 2.0),
                    end + sign * off,
                    end + sign * off,
                    end - sign * rng.uniform(1.0, 2.0),
                ]
            )
            b = np.array(
                [
                    face + side * off,
                    face + side * off,
                    (b0 if side > 0 else b1) - side * off,
                    (b0 if side > 0 else b1) - side * off,
                ]
            )
        pts = np.column_stack([b, a]) if vertical else np.column_stack([a, b])
        lo, hi = np.array([ws.x_m, ws.y_m]) + 0.5, np.array([ws.x_m + ws.width_m, ws.y_m + ws.height_m]) - 0.5
        if (pts < lo).any() or (pts > hi).any():
            continue
        if (map_clearance(grid, pts[[0, -1]]) < clearance_m).any():
            continue
        frac = (pts - [ws.x_m, ws.y_m]) / [ws.width_m, ws.height_m]
        route = _catmull_rom(frac, 40) if kind == "around" else _resample(frac, 0.01)
        return draw_route(rng, route, variation=Variation.draw(rng), pad=pad)
    raise ParameterError(f"no {kind!r} shelf route fits this map in 200 tries")
