"""The path followers users would otherwise pick, written here from their published descriptions, for
the closed-loop comparison (bench_tracking.py).

* Pure pursuit (R. C. Coulter, "Implementation of the Pure Pursuit Path Tracking Algorithm", CMU-RI-
  TR-92-01, 1992): steer onto the arc through the path point one lookahead distance ahead,
  ``κ = 2 y_L / L²`` in the robot frame, at a constant speed.
* Regulated pure pursuit (S. Macenski, S. Singh, F. Martín, J. Ginés, "Regulated Pure Pursuit for
  Robot Path Tracking", Autonomous Robots 2023; Nav2's ``nav2_regulated_pure_pursuit_controller``
  defaults): lookahead proportional to speed (``lookahead_time`` 1.5 s, clamped to 0.3–0.9 m),
  curvature regulation below ``regulated_linear_scaling_min_radius`` (0.9 m), approach slow-down within
  ``approach_velocity_scaling_dist`` (0.6 m) to at least ``min_approach_linear_velocity`` (0.05 m/s),
  rotate to heading first when the path starts more than 0.785 rad off (1.8 rad/s).

Both command ``(v, ω)``; like a real base, the commanded wheel speeds are scaled together so neither
exceeds V_max (keeping the curvature), and RPP also respects the centripetal bound it is given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass
class PathTracker:
    """Nearest-point bookkeeping on a dense polyline ``(N, 2)`` with its arc length."""

    path: np.ndarray
    s: np.ndarray = field(init=False)
    index: int = 0

    def __post_init__(self) -> None:
        self.s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(self.path, axis=0).T))])

    def nearest(self, p: np.ndarray, window: int = 400) -> int:
        """Progress monotonically: search a window ahead of the last nearest point."""
        hi = min(len(self.path), self.index + window)
        d = np.hypot(*(self.path[self.index : hi] - p).T)
        self.index += int(np.argmin(d))
        return self.index

    def lookahead_point(self, p: np.ndarray, distance: float) -> np.ndarray:
        i = self.nearest(p)
        d = np.hypot(*(self.path[i:] - p).T)
        beyond = np.flatnonzero(d >= distance)
        return self.path[i + int(beyond[0])] if beyond.size else self.path[-1]

    def remaining(self) -> float:
        return float(self.s[-1] - self.s[self.index])


def _curvature_to(point: np.ndarray, pose: tuple[float, float, float]) -> tuple[float, float]:
    x, y, h = pose
    dx, dy = point[0] - x, point[1] - y
    ly = -math.sin(h) * dx + math.cos(h) * dy  # lateral offset in the robot frame
    dist2 = dx * dx + dy * dy
    return (2.0 * ly / dist2 if dist2 > 1e-12 else 0.0), math.sqrt(dist2)


def saturate(v: float, w: float, vmax: float, track: float) -> tuple[float, float]:
    """Scale ``(v, ω)`` together so both wheels stay within ±V_max (the curvature is kept)."""
    vr, vl = v + 0.5 * track * w, v - 0.5 * track * w
    peak = max(abs(vr), abs(vl))
    scale = vmax / peak if peak > vmax else 1.0
    return v * scale, w * scale


@dataclass
class PurePursuit:
    path: np.ndarray
    speed_m_s: float
    lookahead_m: float
    vmax: float
    track: float
    goal_radius_m: float = 0.05

    def __post_init__(self) -> None:
        self.tracker = PathTracker(self.path)

    def command(self, pose: tuple[float, float, float]) -> tuple[float, float]:
        p = np.array(pose[:2])
        target = self.tracker.lookahead_point(p, self.lookahead_m)
        # Coulter's follower has no speed planning: it stops where the path ends, at the goal or
        # once its nearest path point is the last one (it has passed the end).
        if np.hypot(*(p - self.path[-1])) < self.goal_radius_m or self.tracker.index >= len(self.path) - 1:
            return 0.0, 0.0
        kappa, _ = _curvature_to(target, pose)
        return saturate(self.speed_m_s, self.speed_m_s * kappa, self.vmax, self.track)


@dataclass
class RegulatedPurePursuit:
    path: np.ndarray
    desired_speed_m_s: float
    vmax: float
    track: float
    max_lateral_accel_m_s2: float
    lookahead_time_s: float = 1.5
    min_lookahead_m: float = 0.3
    max_lookahead_m: float = 0.9
    min_radius_m: float = 0.9
    approach_dist_m: float = 0.6
    min_approach_speed_m_s: float = 0.05
    rotate_threshold_rad: float = 0.785
    rotate_speed_rad_s: float = 1.8
    goal_radius_m: float = 0.05
    speed: float = 0.0

    def __post_init__(self) -> None:
        self.tracker = PathTracker(self.path)
        self.rotating = True

    def command(self, pose: tuple[float, float, float], speed_m_s: float) -> tuple[float, float]:
        p = np.array(pose[:2])
        if np.hypot(*(p - self.path[-1])) < self.goal_radius_m:
            return 0.0, 0.0
        lookahead = min(
            max(abs(speed_m_s) * self.lookahead_time_s, self.min_lookahead_m), self.max_lookahead_m
        )
        target = self.tracker.lookahead_point(p, lookahead)
        kappa, _ = _curvature_to(target, pose)
        if self.rotating:
            angle = math.remainder(math.atan2(target[1] - pose[1], target[0] - pose[0]) - pose[2], math.tau)
            if abs(angle) > self.rotate_threshold_rad:
                return 0.0, math.copysign(self.rotate_speed_rad_s, angle)
            self.rotating = False
        v = self.desired_speed_m_s
        radius = 1.0 / abs(kappa) if abs(kappa) > 1e-9 else math.inf
        if radius < self.min_radius_m:
            v *= radius / self.min_radius_m
        remaining = self.tracker.remaining() + float(np.hypot(*(self.path[self.tracker.index] - p)))
        if remaining < self.approach_dist_m:
            v = max(v * remaining / self.approach_dist_m, self.min_approach_speed_m_s)
        if abs(kappa) > 1e-9:
            v = min(v, math.sqrt(self.max_lateral_accel_m_s2 / abs(kappa)))
        return saturate(v, v * kappa, self.vmax, self.track)
