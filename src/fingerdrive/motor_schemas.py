"""Arkin's motor schemas as the paper combines them (Sec. III.C, spec §7): follow the path, avoid static
obstacles, dodge moving ones; each a vector, summed with gains, no arbitration.

Every function works on many robots at once: positions ``(N, 2)``, obstacles as ``(N, M, ...)`` or
``(M, ...)`` arrays, results ``(N, 2)``. Only the direction of the sum steers the robot; the speed comes
from eqs. (8)–(10).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from . import _check
from ._check import FloatArray
from .errors import ParameterError

__all__ = ["FAR_M", "DodgeMode", "SchemaParams", "avoid", "dodge", "yield_speed"]

DodgeMode = Literal["sidestep", "repel_zone"]
_DODGE_MODES: tuple[str, ...] = ("sidestep", "repel_zone")

#: A position no schema reacts to, m: where a disc that is to be ignored is moved.
FAR_M = 1e9
# Arkin's "infinite" repulsion inside the safety margin, as a multiple of the gain (spec §7.3).
_INSIDE_MARGIN_FACTOR = 1e3
# Below this lateral offset from a moving obstacle's line of travel (m) the encounter is head-on and
# the side is chosen from the path direction (spec §7.4).
_HEAD_ON_M = 0.05
# A moving obstacle is crossing the robot's line of travel when its velocity makes more than this
# sine with the robot's heading (30 degrees); along the line (overtaking, head-on) yielding cannot help.
_CROSSING_SIN = 0.5
# The slowest a yielding robot is commanded, m/s (eq. 8 needs a positive V_max): where only standing
# still is safe it crawls, at most 2 cm into the dodge margin over the 2 s horizon.
_YIELD_FLOOR_M_S = 0.01
_YIELD_BISECTIONS = 24


@dataclass(frozen=True, kw_only=True)
class SchemaParams:
    """Gains and ranges of the motor schemas (spec §7, §11).

    Attributes:
        path_gain: ``G_path`` of the follow-path vector (unit direction of eq. 6).
        obstacle_gain: ``G_obs`` of avoid-static-obstacle.
        influence_m: Sphere of influence ``S``: farther obstacle surfaces are ignored, m.
        safety_margin_m: ``s``: inside it the repulsion is "infinite" (10³ G), m. ``None``: the robot's
            radius plus 0.1 m (0.32 m for the Pioneer 2-DXE).
        swirl: Add a tangential component to the repulsion of an obstacle ahead, so that a robot
            heading straight at it goes round instead of stopping in the local minimum. Beyond the
            paper; the side follows the robot's offset from the obstacle, left on an exact tie.
        wall_influence_m: Sphere of influence of the workspace boundary, m (kept small so routes may
            run near the edge).
        map_influence_m: Sphere of influence of occupancy-grid cells, m (aisles between shelves are
            narrower than two spheres of ``influence_m``).
        dodge_gain: ``G_dodge``.
        dodge_range_m: ``S_dodge``: moving obstacles farther than this are not of concern, m.
        horizon_s: ``T_h``: predicted collisions later than this are not of concern, s.
        min_time_s: ``T_min``: a predicted collision sooner than this gets the full dodge, s.
        dodge_margin_m: ``m``: extra clearance added to the two radii for the collision zone, m.
        dodge_mode: ``sidestep`` (step perpendicular to the obstacle's motion) or ``repel_zone``
            (avoid-obstacle applied to the predicted collision zone).
        dodge_taper_m: Beyond the reconstruction: the dodge fades out linearly over this distance
            beyond the collision zone instead of ending at its edge, m. With 0 (spec §7.4) a robot
            that has just stepped out of the zone is pulled back by the path and steps out again,
            and may be turning the wrong way when an obstacle coming head-on arrives.
        yield_to_crossing: Beyond the paper: a robot that would meet an obstacle crossing its line of
            travel slows down and lets it pass in front (:func:`yield_speed`) instead of dodging it;
            those obstacles are then neither dodged nor avoided while the yield holds. ``False``: the
            paper's schemas alone, under which the repulsion of a disc approaching from the side can
            turn the robot along the disc's own lane
            (``docs/decisions/0012-obstacles-yield-no-brake-taper.md``).
        dodge_at_rest: Beyond the paper: a robot at its goal or ``BLOCKED`` steps out of the way of a
            moving disc that would hit it, then stops again (``Tracker._dodge_at_rest``). Idle robots,
            which the operator stopped, never move by themselves. ``False``: robots at rest stand
            still whatever comes (``docs/decisions/0001-shield-a-last-check-of-each-command.md``).
        shield: Beyond the paper: the last check of every robot's wheel command that is not idle
            (:mod:`fingerdrive.shield`): a command that would let a moving disc (not a robot) into the
            collision zone within ``horizon_s`` is replaced by the nearest one that keeps every disc and
            robot out of it; so is one predicted to end in contact with another robot, and one that
            would close in on a static obstacle while the robot backs (only the shield drives
            backwards). ``False``: the schemas' command goes to the wheels as
            it is.
        shield_turn_s: The shield keeps a moving disc (not a robot) out of a zone widened by as far
            as the disc moves in this time, s: a blind disc turns without warning, and a robot at
            the margin beside its lane has no escape once it turns onto it
            (``docs/decisions/0005-shield-turn-allowance-for-blind-discs.md``). 0: the collision zone
            alone.
    """

    path_gain: float = 1.0
    obstacle_gain: float = 1.2
    influence_m: float = 1.2
    safety_margin_m: float | None = None
    swirl: bool = True
    wall_influence_m: float = 0.5
    map_influence_m: float = 0.6
    dodge_gain: float = 1.5
    dodge_range_m: float = 3.0
    horizon_s: float = 2.0
    min_time_s: float = 0.3
    dodge_margin_m: float = 0.1
    dodge_mode: DodgeMode = "sidestep"
    dodge_taper_m: float = 0.3
    yield_to_crossing: bool = True
    dodge_at_rest: bool = True
    shield: bool = True
    shield_turn_s: float = 0.15

    def __post_init__(self) -> None:
        for flag in ("swirl", "yield_to_crossing", "dodge_at_rest", "shield"):
            _check.boolean(flag, getattr(self, flag))
        _check.positive("path_gain", self.path_gain)
        _check.non_negative("obstacle_gain", self.obstacle_gain)
        _check.positive("influence_m", self.influence_m, "m")
        if self.safety_margin_m is not None:
            _check.non_negative("safety_margin_m", self.safety_margin_m, "m")
            if self.safety_margin_m >= self.influence_m:
                raise ParameterError(
                    f"safety_margin_m must be < influence_m ({self.influence_m} m), "
                    f"got {self.safety_margin_m}"
                )
        _check.positive("wall_influence_m", self.wall_influence_m, "m")
        _check.positive("map_influence_m", self.map_influence_m, "m")
        _check.non_negative("dodge_gain", self.dodge_gain)
        _check.positive("dodge_range_m", self.dodge_range_m, "m")
        _check.positive("horizon_s", self.horizon_s, "s")
        _check.non_negative("min_time_s", self.min_time_s, "s")
        if self.min_time_s >= self.horizon_s:
            raise ParameterError(
                f"min_time_s must be < horizon_s ({self.horizon_s} s), got {self.min_time_s}"
            )
        _check.non_negative("dodge_margin_m", self.dodge_margin_m, "m")
        _check.one_of("dodge_mode", self.dodge_mode, _DODGE_MODES)
        _check.non_negative("dodge_taper_m", self.dodge_taper_m, "m")
        _check.non_negative("shield_turn_s", self.shield_turn_s, "s")

    def margin_for(self, robot_radius_m: object) -> FloatArray:
        """The safety margin ``s`` for robots of these radii, m."""
        r = np.asarray(robot_radius_m, dtype=np.float64)
        out: FloatArray = r + 0.1 if self.safety_margin_m is None else np.full(r.shape, self.safety_margin_m)
        return out


def _unit(v: FloatArray) -> tuple[FloatArray, FloatArray]:
    norm = np.hypot(v[..., 0], v[..., 1])
    unit: FloatArray = v / np.where(norm > 0, norm, 1.0)[..., None]
    return unit, norm


def avoid(
    position_m: FloatArray,
    surface_m: FloatArray,
    distance_m: FloatArray,
    *,
    influence_m: object,
    margin_m: FloatArray,
    gain: float,
    heading_unit: FloatArray | None = None,
    swirl_columns: NDArray[np.bool_] | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Avoid-obstacle (spec §7.3), summed over obstacles.

    Args:
        position_m: ``(N, 2)`` robot centres.
        surface_m: ``(N, M, 2)`` nearest surface point of each obstacle to each robot.
        distance_m: ``(N, M)`` signed distance from the robot centre to that surface (< 0 inside), m.
        influence_m: ``S``, scalar or ``(M,)``.
        margin_m: ``(N,)`` safety margin ``s`` per robot.
        heading_unit: ``(N, 2)`` follow-path directions; with it, obstacles ahead add the swirl
            component (see :class:`SchemaParams`), only those of ``swirl_columns`` ``(M,)`` if given
            (walls and map cells have no "round" to go).

    Returns:
        ``(N, 2)`` summed vectors and ``(N,)`` the largest single magnitude (0 when none is in range).
    """
    away = position_m[:, None, :] - surface_m
    unit, _ = _unit(away)
    # Inside an obstacle the surface point lies ahead of the centre: push out through the surface.
    unit = np.where((distance_m < 0)[..., None], -unit, unit)
    S = np.asarray(influence_m, dtype=np.float64)
    s = margin_m[:, None]
    magnitude = np.where(
        distance_m > S,
        0.0,
        np.where(
            distance_m > s, gain * (S - distance_m) / np.maximum(S - s, 1e-12), _INSIDE_MARGIN_FACTOR * gain
        ),
    )
    vec = magnitude[..., None] * unit
    if heading_unit is not None:
        h = heading_unit[:, None, :]
        ahead = -(unit * h).sum(axis=-1)  # cos of the angle between the heading and the obstacle
        side = unit[..., 0] * h[..., 1] - unit[..., 1] * h[..., 0]
        sign = np.where(side > 0, 1.0, -1.0)  # go round on the side the robot already is (left on a tie)
        tangent = np.stack([-unit[..., 1], unit[..., 0]], axis=-1) * sign[..., None]
        # Capped like the radial part so the swirl cannot dominate inside the margin.
        swirl = np.minimum(magnitude, gain) * np.clip(ahead, 0.0, 1.0)
        if swirl_columns is not None:
            swirl = swirl * swirl_columns
        vec = vec + swirl[..., None] * tangent
    out: FloatArray = vec.sum(axis=1)
    strongest: FloatArray = magnitude.max(axis=1, initial=0.0)
    return out, strongest


def dodge(
    position_m: FloatArray,
    velocity_m_s: FloatArray,
    radius_m: FloatArray,
    obstacle_m: FloatArray,
    obstacle_velocity_m_s: FloatArray,
    obstacle_radius_m: FloatArray,
    path_unit: FloatArray,
    params: SchemaParams,
    margin_m: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Dodge moving obstacles (spec §7.4, reconstructed), summed over obstacles.

    Args:
        position_m, velocity_m_s, radius_m: ``(N, 2)``, ``(N, 2)``, ``(N,)`` robots.
        obstacle_m, obstacle_velocity_m_s, obstacle_radius_m: ``(N, Q, 2)``, ``(N, Q, 2)``, ``(N, Q)``
            moving obstacles as each robot sees them (other robots included; pad with far-away
            entries of radius 0 to mask).
        path_unit: ``(N, 2)`` follow-path directions, for the head-on tie-break.
        margin_m: ``(N,)`` safety margin, used by ``repel_zone``.

    Returns:
        ``(N, 2)`` summed dodge vectors and ``(N,)`` the time to the most urgent predicted
        collision, s (``inf`` if none).
    """
    p = position_m[:, None, :]
    r = obstacle_m - p
    w = obstacle_velocity_m_s - velocity_m_s[:, None, :]
    w2 = (w * w).sum(axis=-1)
    t_star = -(r * w).sum(axis=-1) / np.where(w2 > 1e-9, w2, 1.0)
    closest = r + w * t_star[..., None]
    d_star = np.hypot(closest[..., 0], closest[..., 1])
    zone = radius_m[:, None] + obstacle_radius_m + params.dodge_margin_m
    dist = np.hypot(r[..., 0], r[..., 1])
    taper = params.dodge_taper_m
    active = (
        (dist <= params.dodge_range_m)
        & (w2 > 1e-9)
        & (t_star > 0)
        & (t_star <= params.horizon_s)
        & (d_star <= zone + taper)
    )
    urgency = np.clip((params.horizon_s - t_star) / (params.horizon_s - params.min_time_s), 0.0, 1.0)
    fade = np.where(d_star <= zone, 1.0, (zone + taper - d_star) / (taper if taper > 0 else 1.0))
    magnitude = np.where(
        active, params.dodge_gain * np.where(t_star < params.min_time_s, 1.0, urgency) * fade, 0.0
    )
    if params.dodge_mode == "sidestep":
        vo_unit, vo_norm = _unit(obstacle_velocity_m_s)
        # A still obstacle approached by the robot: step sideways from the relative motion instead.
        rel_unit, _ = _unit(w)
        base = np.where((vo_norm > 1e-6)[..., None], vo_unit, rel_unit)
        n = np.stack([-base[..., 1], base[..., 0]], axis=-1)
        offset = (n * -r).sum(axis=-1)  # n · (p - o)
        toward_path = (n * path_unit[:, None, :]).sum(axis=-1)
        sign = np.where(np.abs(offset) < _HEAD_ON_M, np.where(toward_path >= 0, 1.0, -1.0), np.sign(offset))
        vec = (magnitude * sign)[..., None] * n
    else:
        centre = p + velocity_m_s[:, None, :] * np.maximum(t_star, 0.0)[..., None]
        away_unit, away_norm = _unit(p - centre)
        surface_dist = away_norm - zone
        S = params.influence_m
        s = margin_m[:, None]
        rep = np.where(
            surface_dist > S,
            0.0,
            np.where(surface_dist > s, (S - surface_dist) / np.maximum(S - s, 1e-12), _INSIDE_MARGIN_FACTOR),
        )
        vec = (np.where(active, params.dodge_gain * rep * fade, 0.0))[..., None] * away_unit
    out: FloatArray = vec.sum(axis=1)
    soonest: FloatArray = np.where(active, t_star, np.inf).min(axis=1, initial=np.inf)
    return out, soonest


def _in_velocity_obstacle(
    speed_m_s: FloatArray, heading_unit: FloatArray, r: FloatArray, v_o: FloatArray, a: FloatArray, s0: float
) -> NDArray[np.bool_]:
    """Whether driving at ``speed_m_s`` along ``heading_unit`` meets the zone within ``1 / s0`` seconds.

    The robot at ``v h`` meets a zone of radius ``R`` around an obstacle at relative position ``r`` with
    velocity ``v_o`` at time ``t`` when ``|r - (v h - v_o) t| <= R``; with ``s = 1/t`` that is
    ``f(s) = a s^2 - 2 (w.r) s + |w|^2 <= 0`` for ``w = v h - v_o``, ``a = |r|^2 - R^2 > 0``: f is convex,
    so its least value on ``s >= s0`` is at ``max(s*, s0)``.
    """
    w = speed_m_s[..., None] * heading_unit - v_o
    wr = (w * r).sum(axis=-1)
    s = np.maximum(wr / a, s0)
    out: NDArray[np.bool_] = a * s * s - 2.0 * wr * s + (w * w).sum(axis=-1) <= 0.0
    return out


def yield_speed(
    position_m: FloatArray,
    heading_unit: FloatArray,
    radius_m: FloatArray,
    obstacle_m: FloatArray,
    obstacle_velocity_m_s: FloatArray,
    obstacle_radius_m: FloatArray,
    max_speed_m_s: FloatArray,
    params: SchemaParams,
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Yield to obstacles crossing the robot's line of travel (beyond the paper).

    Path-velocity decomposition (Kant & Zucker 1986): the robot keeps its heading and chooses its
    speed. Holding heading ``h`` and speed ``v``, it would come within the collision zone (the two radii
    plus ``dodge_margin_m``) of an obstacle holding its velocity within ``horizon_s`` when ``v h`` lies
    in the truncated velocity obstacle, a convex set: the speeds that collide form one interval. When
    ``V_max`` is in it and standing still is not, the robot yields at the interval's lower end, found by
    bisection. Only obstacles in ``dodge_range_m``, moving, and crossing the heading (more than 30°
    from it) are yielded to; overtaking and head-on encounters are left to :func:`dodge`.

    Args:
        position_m, heading_unit, radius_m: ``(N, 2)``, ``(N, 2)``, ``(N,)`` robots.
        obstacle_m, obstacle_velocity_m_s, obstacle_radius_m: ``(N, Q, 2)``, ``(N, Q, 2)``, ``(N, Q)``.
        max_speed_m_s: ``(N,)`` the speed the robot would otherwise drive at.

    Returns:
        ``(N,)`` the speed limit, m/s (``inf`` where nothing is yielded to), and ``(N, Q)`` which
        obstacles it yields to.
    """
    r = obstacle_m - position_m[:, None, :]
    zone = radius_m[:, None] + obstacle_radius_m + params.dodge_margin_m
    dist2 = (r * r).sum(axis=-1)
    a = dist2 - zone * zone
    h = heading_unit[:, None, :]
    v_o = obstacle_velocity_m_s
    speed_o = np.hypot(v_o[..., 0], v_o[..., 1])
    crossing = np.abs(h[..., 0] * v_o[..., 1] - h[..., 1] * v_o[..., 0]) > _CROSSING_SIN * speed_o
    vmax = np.broadcast_to(max_speed_m_s[:, None], a.shape)
    s0 = 1.0 / params.horizon_s
    safe_a = np.where(a > 0, a, 1.0)
    candidate = (
        (a > 0)
        & (dist2 <= params.dodge_range_m**2)
        & (speed_o > 1e-6)
        & crossing
        & _in_velocity_obstacle(vmax, h, r, v_o, safe_a, s0)
        & ~_in_velocity_obstacle(np.zeros_like(vmax), h, r, v_o, safe_a, s0)
    )
    lo, hi = np.zeros_like(vmax), vmax.copy()
    if candidate.any():
        for _ in range(_YIELD_BISECTIONS):
            mid = 0.5 * (lo + hi)
            hits = _in_velocity_obstacle(mid, h, r, v_o, safe_a, s0)
            hi = np.where(hits, mid, hi)
            lo = np.where(hits, lo, mid)
    limit = np.where(candidate, np.maximum(lo, _YIELD_FLOOR_M_S), np.inf)
    out: FloatArray = limit.min(axis=1, initial=np.inf)
    return out, candidate
