"""The on-line trajectory of the paper (Sec. III.B–D, spec §1, §5–§8), for a whole fleet each tick.

Per robot and per 5 ms tick:

1. advance ``t`` by the distance actually travelled along the previous tangent (RK4, eq. 5), crossing
   segment ends;
2. rewrite one control point of the current segment so the curve passes through the robot at ``t``
   (eq. 7, all four cases), then restore the joint with the next segment (``propagate_joints``);
3. the direction vector ``p'(t)`` (eq. 6), summed with the avoid and dodge schemas;
4. the heading error to that direction gives the wheel pair of eq. (8), scaled by the centrifugal
   bound of eqs. (9)–(10) (and, beyond the paper, slowed to stop at the goal);
5. beyond the paper, the shield (:mod:`fingerdrive.shield`) checks that wheel pair against where the
   moving discs will be, and replaces it if it would let one in.

:class:`Tracker` keeps every per-robot quantity in one array (struct of arrays): a tick costs the same
number of vectorised operations for one robot or ten thousand. Routes arrive rarely and are copied in
by :meth:`Tracker.assign`. Outcomes are :class:`Status` values, never exceptions.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from . import _check
from ._check import FloatArray
from .arclength import S_MIN_M, advance, nearest_ahead, partial_length, segment_lengths
from .bezier import derivative, evaluate, second_derivative
from .errors import PathError
from .motor_schemas import FAR_M, SchemaParams, avoid, dodge, yield_speed
from .profile import CentrifugalMode, centrifugal_limit, eq8_wheel_speeds
from .robot import Robots
from .shield import WheelResponse, shield, wheel_accelerations

__all__ = [
    "DYNAMIC_TRACKING",
    "REAL_ROBOT_TRACKING",
    "DsSource",
    "Status",
    "TickResult",
    "Tracker",
    "TrackerParams",
    "bernstein",
    "rewrite_through",
]

DsSource = Literal["displacement", "commanded"]

# The slowest the goal slow-down commands, m/s: the last millimetres take a fraction of a second.
_GOAL_CRAWL_M_S = 0.05
# A robot at rest stepping out of a disc's way drives straight when that is within this of the way out.
_REST_STRAIGHT_RAD = math.radians(60.0)
# A BLOCKED robot backs away from the obstacles within this cosine of its heading (60 degrees).
_BACK_OFF_COS = 0.5
# The least Bernstein weight eq. (7) divides by when the goal is pinned (B_2 -> 0 as t -> 1).
_PIN_MIN_WEIGHT = 0.05
# Where B_2 = 3 t^2 (1 - t) falls to _PIN_MIN_WEIGHT (the root of the cubic in (0.75, 1)).
_PIN_LAST_T = 0.9827428545280977


class Status(enum.IntEnum):
    """What a robot is doing; reported every tick."""

    IDLE = 0
    FOLLOWING = 1
    AVOIDING = 2
    BLOCKED = 3
    GOAL_REACHED = 4


@dataclass(frozen=True, kw_only=True)
class TrackerParams:
    """Parameters of the on-line loop.

    Attributes:
        dt_s: Control period, s (the paper's 200 Hz).
        heading_time_s: ``Δt`` of eq. (8), the time in which the heading error is to be turned, s.
            ``None``: the control period (the paper's literal reading, spec §8.1); 0.05–0.3 s softens it.
        centrifugal: ``three_point`` (eqs. 9–10, the paper's) or ``closed_form`` (``v |ω| <= a_max``).
        propagate_joints: After eq. (7) moves ``P2`` or ``P3``, restore G1 (and C0) with the next
            segment (spec §6.3). ``False`` is the paper's one-point-per-step mode.
        pin_goal: Beyond the paper: on the last segment eq. (7) moves ``P2`` where it would move ``P3``,
            so the goal stays where it was drawn (the curve still passes through the robot: the
            tangent there points at the goal). ``False``: the paper's rule, under which a robot that
            avoids something in the last quarter of its route drags the goal along and may end
            ``BLOCKED`` beside it (``docs/decisions/0010-catch-up-and-pinned-goal.md``).
        catch_up: Beyond the paper: ``t`` is never behind the robot's nearest point of the segment
            as planned (followed forward from ``t``, ``arclength.nearest_ahead``). Avoiding, the robot
            moves across the tangent, which eq. (5)'s displacement along it does not count: ``t``
            falls behind, eq. (7) bends the rest of the segment ever harder to meet the joint, the
            robot overshoots it and loops (``docs/decisions/0010-catch-up-and-pinned-goal.md``). A
            robot whose nearest point is the goal, past the line through it square to the route,
            within ``goal_tolerance_m`` of it, has reached it (otherwise it circles the goal; farther
            off it goes on). With ``pin_goal``, catching up stops where ``B_2`` reaches its floor, so
            eq. (7) still meets the robot. ``False``: ``t`` from eq. (5) alone.
        ds_source: What advances ``t``: the robot's ``displacement`` along the previous tangent
            (default, spec §5.3) or the ``commanded`` distance ``V_f Δt``.
        goal_radius_m: The goal counts as reached within this distance of the final waypoint, m (the
            end of the parameter, ``t = 1`` on the last segment, also counts).
        goal_decel_m_s2: Beyond the paper: cap the speed at ``sqrt(2 a s_left)`` to stop at the goal,
            m/s². ``None``: no slow-down (the paper's behaviour; the robot brakes only at the goal).
        goal_tolerance_m: A robot whose path ends farther than this from its original goal (an
            obstacle kept it away) ends ``BLOCKED``, not ``GOAL_REACHED``, m.
        obstacle_brake_m_s2: Beyond the paper: cap the speed towards each obstacle in range so the robot
            could still stop, at this deceleration, before the safety margin, m/s²: that speed takes
            the place of ``V_max`` in eq. (8). ``None``: the paper's full speed.
        creep_speed_m_s: The lowest such limit, so a robot at the margin can still turn away, m/s.
        blocked_after_s: A robot avoiding obstacles that in this long gets less than
            ``blocked_progress_m`` closer to the end of its current segment (and stays on it) is
            ``BLOCKED`` and stops, s.
        blocked_progress_m: See ``blocked_after_s``, m.
        blocked_standoff_m: Beyond the paper: a ``BLOCKED`` robot backs straight away, at
            ``creep_speed_m_s`` and braked for what lies behind it, from the obstacles ahead of it until
            its rim is this far from them, m (0: it stays where it stopped). It stopped at the safety
            margin, 0.1 m off the obstacle that blocked it, where it has no room to step out of a
            disc's way, and a robot blocked while turning hard may coast on into the obstacle
            (``docs/decisions/0009-blocked-robots-back-off.md``).
        wheel_response: How the shield predicts the wheels' answer to a command
            (:func:`fingerdrive.shield.wheel_accelerations`): ``torque``, as fast as ``U_max`` drives
            them through the body, as the simulator's PD does; ``ramp``, each at the robot's
            ``max_accel_m_s2``, for a robot whose own controller ramps its wheels.
    """

    dt_s: float = 0.005
    heading_time_s: float | None = None
    centrifugal: CentrifugalMode = "three_point"
    propagate_joints: bool = True
    pin_goal: bool = True
    catch_up: bool = True
    ds_source: DsSource = "displacement"
    goal_radius_m: float = 0.02
    goal_decel_m_s2: float | None = 2.0
    goal_tolerance_m: float = 0.3
    obstacle_brake_m_s2: float | None = 1.0
    creep_speed_m_s: float = 0.2
    blocked_after_s: float = 3.0
    blocked_progress_m: float = 0.05
    blocked_standoff_m: float = 0.4
    wheel_response: WheelResponse = "torque"

    def __post_init__(self) -> None:
        _check.in_range("dt_s", self.dt_s, 1e-5, 1.0, "s")
        if self.heading_time_s is not None:
            # Turning the heading error in less than one control period means nothing, and a
            # vanishing one makes eq. (8)'s rate infinite.
            _check.in_range("heading_time_s", self.heading_time_s, self.dt_s, 1e3, "s")
        _check.one_of("centrifugal", self.centrifugal, ("three_point", "closed_form"))
        _check.boolean("propagate_joints", self.propagate_joints)
        _check.boolean("pin_goal", self.pin_goal)
        _check.boolean("catch_up", self.catch_up)
        _check.one_of("ds_source", self.ds_source, ("displacement", "commanded"))
        _check.positive("goal_radius_m", self.goal_radius_m, "m")
        if self.goal_decel_m_s2 is not None:
            _check.positive("goal_decel_m_s2", self.goal_decel_m_s2, "m/s^2")
        _check.positive("goal_tolerance_m", self.goal_tolerance_m, "m")
        if self.obstacle_brake_m_s2 is not None:
            _check.positive("obstacle_brake_m_s2", self.obstacle_brake_m_s2, "m/s^2")
        _check.positive("creep_speed_m_s", self.creep_speed_m_s, "m/s")
        _check.positive("blocked_after_s", self.blocked_after_s, "s")
        _check.non_negative("blocked_progress_m", self.blocked_progress_m, "m")
        _check.in_range("blocked_standoff_m", self.blocked_standoff_m, 0.0, 10.0, "m")
        _check.one_of("wheel_response", self.wheel_response, ("torque", "ramp"))


#: The tracker settings of the shipped dynamic scenarios: eq. (8)'s heading error turned in 50 ms and the
#: closed-form centrifugal bound. The defaults are the paper's literal reading (the 5 ms tick and the
#: three-point radius), under which the heading lag of the real dynamics holds the Pioneer to a mean of
#: 0.87 m/s on a route it drives at 1.50 m/s with these (bench/README.md).
DYNAMIC_TRACKING = TrackerParams(centrifugal="closed_form", heading_time_s=0.05)
#: The same for real robots (the ROS 2 bridge and the on-robot follower): a ``BLOCKED`` robot stays
#: where it stopped. Behind a real robot there may be what neither its map nor its scan shows. Its
#: wheels are taken to ramp at ``max_accel_m_s2``: a real base's own controller limits them.
REAL_ROBOT_TRACKING = replace(DYNAMIC_TRACKING, blocked_standoff_m=0.0, wheel_response="ramp")


def bernstein(t: FloatArray) -> FloatArray:
    """The cubic Bernstein weights ``(..., 4)`` at ``t``."""
    u = 1.0 - t
    out: FloatArray = np.stack([u**3, 3.0 * t * u**2, 3.0 * t**2 * u, t**3], axis=-1)
    return out


def rewrite_through(
    segments: FloatArray, t: FloatArray, point_m: FloatArray, pin_end: NDArray[np.bool_] | None = None
) -> tuple[FloatArray, NDArray[np.intp]]:
    """Eq. (7): move one control point of each segment ``(n, 4, 2)`` so that ``p(t) = point``.

    The point moved is the one with the largest Bernstein weight at ``t`` — ``P0`` for ``t <= 0.25``,
    ``P1`` up to 0.5, ``P2`` up to 0.75, ``P3`` above (spec §6.2) — which moves it least:
    ``ΔP_j = (P - p(t)) / B_j(t)`` with ``B_j >= 0.375``. Where ``pin_end``, ``P2`` moves instead of
    ``P3`` (its weight floored at 0.05: the curve then misses the robot by a little as ``t → 1``).
    Returns the new segments and ``j``.
    """
    w = bernstein(t)
    j = np.where(t <= 0.25, 0, np.where(t <= 0.5, 1, np.where(t <= 0.75, 2, 3))).astype(np.intp)
    if pin_end is not None:
        j = np.where(pin_end & (j == 3), 2, j)
    current = np.einsum("nj,njd->nd", w, segments)
    rows = np.arange(segments.shape[0])
    out = segments.copy()
    out[rows, j] += (point_m - current) / np.maximum(w[rows, j], _PIN_MIN_WEIGHT)[:, None]
    return out, j


def _stopping_speed(
    position_m: FloatArray,
    heading_unit: FloatArray,
    surface_m: FloatArray,
    distance_m: FloatArray,
    margin_m: FloatArray,
    decel_m_s2: float,
    influence_m: object,
) -> FloatArray:
    """The largest forward speed from which each robot could stop before the safety margin of every
    obstacle in range (``d <= influence_m``) it is heading towards: ``v cos(angle) <= sqrt(2 a (d - s))``,
    m/s."""
    away = position_m[:, None, :] - surface_m
    norm = np.hypot(away[..., 0], away[..., 1])
    unit = away / np.where(norm > 0, norm, 1.0)[..., None]
    unit = np.where((distance_m < 0)[..., None], -unit, unit)
    closing = -(unit * heading_unit[:, None, :]).sum(axis=-1)
    room = np.maximum(distance_m - margin_m[:, None], 0.0)
    in_range = (closing > 1e-3) & (distance_m <= np.asarray(influence_m, dtype=np.float64))
    cap = np.where(in_range, np.sqrt(2.0 * decel_m_s2 * room) / np.maximum(closing, 1e-3), np.inf)
    out: FloatArray = cap.min(axis=1, initial=np.inf)
    return out


def _wrap_pi(angle_rad: FloatArray) -> FloatArray:
    """Angles in ``[-pi, pi)``."""
    out: FloatArray = (angle_rad + np.pi) % (2.0 * np.pi) - np.pi
    return out


def _moving_surfaces(
    position_m: FloatArray, centres_m: FloatArray, radii_m: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """For robots ``(N, 2)`` and the moving discs each sees ``(N, Q, 2)``, ``(N, Q)``: the offset from
    each disc's centre to the robot, the disc's nearest surface point (its centre if the two coincide,
    as in ``_tick.c``) and the distance to it, ``(N, Q, 2)``, ``(N, Q, 2)``, ``(N, Q)``."""
    away = position_m[:, None, :] - centres_m
    dist_c = np.hypot(away[..., 0], away[..., 1])
    surface = centres_m + away / np.where(dist_c > 0, dist_c, 1.0)[..., None] * radii_m[..., None]
    return away, surface, dist_c - radii_m


class _Seen(NamedTuple):
    """What :meth:`Tracker.tick` was given, for the shield (step 5)."""

    position_m: FloatArray
    heading_rad: FloatArray
    velocity_m_s: FloatArray
    robots: Robots
    static_surface_m: FloatArray
    static_distance_m: FloatArray
    moving_m: FloatArray
    moving_velocity_m_s: FloatArray
    moving_radius_m: FloatArray
    moving_is_robot: NDArray[np.bool_]
    yaw_rate_rad_s: FloatArray | None
    workspace_bounds_m: FloatArray | None
    static_circles_m: FloatArray | None


@dataclass(frozen=True, eq=False)
class TickResult:
    """What the tracker commands for every robot this tick (the statuses are ``Tracker.status``).

    Attributes:
        v_right_m_s, v_left_m_s: Reference wheel rim speeds, m/s.
        residual_m: ``|p(t) - robot|`` after eq. (7) (0 for robots without a route), m.
    """

    v_right_m_s: FloatArray
    v_left_m_s: FloatArray
    residual_m: FloatArray


#: Columns of ``Tracker.state_f`` and ``Tracker.state_i``; the compiled tick uses the same order.
F_COLUMNS = (
    "t",
    "prev_x_m",
    "prev_y_m",
    "prev_ux",
    "prev_uy",
    "heading_goal_rad",
    "progress_m",
    "window_start_m",
    "commanded_m",
    "shield_right_m_s",
    "shield_left_m_s",
    "shield_next_right_m_s",
    "shield_next_left_m_s",
    "shield_switch_s",
    "shield_searched",
)
I_COLUMNS = ("k", "n_segments", "status", "window_ticks", "window_k", "shielding")


class Tracker:
    """Tracker state of ``n`` robots (struct of arrays) and the tick that updates it.

    ``segments[r, :n_segments[r]]`` is robot ``r``'s current (on-line modified) curve and ``original``
    the one it was given (Figure 11 shows both).
    """

    def __init__(
        self, n: int, params: TrackerParams | None = None, schemas: SchemaParams | None = None
    ) -> None:
        self.params = params or TrackerParams()
        self.schemas = schemas or SchemaParams()
        self.n = 0
        self.capacity_segments = 1
        self.segments = np.zeros((0, 1, 4, 2))
        self.original = np.zeros((0, 1, 4, 2))
        self.suffix_m = np.zeros((0, 2))
        # Every per-robot scalar lives in one of two row-per-robot matrices (the compiled tick reads
        # them as they are); the named attributes below are column views.
        self.state_f = np.zeros((0, len(F_COLUMNS)))
        self.state_i = np.zeros((0, len(I_COLUMNS)), dtype=np.int64)
        self.grow(n)

    @property
    def t(self) -> FloatArray:
        return self.state_f[:, F_COLUMNS.index("t")]

    @property
    def prev_position_m(self) -> FloatArray:
        """Where each robot was at the previous tick, ``(n, 2)`` view, m."""
        i = F_COLUMNS.index("prev_x_m")
        return self.state_f[:, i : i + 2]

    @property
    def prev_unit(self) -> FloatArray:
        """The unit tangent of the previous tick, ``(n, 2)`` view."""
        i = F_COLUMNS.index("prev_ux")
        return self.state_f[:, i : i + 2]

    @property
    def heading_goal_rad(self) -> FloatArray:
        return self.state_f[:, F_COLUMNS.index("heading_goal_rad")]

    @property
    def progress_m(self) -> FloatArray:
        """Distance advanced along the path since the route started, m."""
        return self.state_f[:, F_COLUMNS.index("progress_m")]

    @property
    def window_start_m(self) -> FloatArray:
        return self.state_f[:, F_COLUMNS.index("window_start_m")]

    @property
    def commanded_m(self) -> FloatArray:
        return self.state_f[:, F_COLUMNS.index("commanded_m")]

    @property
    def shield_m_s(self) -> FloatArray:
        """The wheel pair the shield chose last tick, where ``shielding``, ``(n, 2)`` view, m/s."""
        i = F_COLUMNS.index("shield_right_m_s")
        return self.state_f[:, i : i + 2]

    @property
    def shield_plan(self) -> FloatArray:
        """The escape under way or searched for (``shield.shield``'s ``plan``), ``(n, 4)`` view: second
        pair, m/s, the time left on the first, s, and the blocks searched."""
        i = F_COLUMNS.index("shield_next_right_m_s")
        return self.state_f[:, i : i + 4]

    @property
    def shielding(self) -> NDArray[np.int64]:
        """1 where the shield replaced the command last tick."""
        return self.state_i[:, I_COLUMNS.index("shielding")]

    @property
    def k(self) -> NDArray[np.int64]:
        return self.state_i[:, I_COLUMNS.index("k")]

    @property
    def n_segments(self) -> NDArray[np.int64]:
        return self.state_i[:, I_COLUMNS.index("n_segments")]

    @property
    def status(self) -> NDArray[np.int64]:
        """``Status`` of each robot."""
        return self.state_i[:, I_COLUMNS.index("status")]

    @property
    def window_ticks(self) -> NDArray[np.int64]:
        return self.state_i[:, I_COLUMNS.index("window_ticks")]

    @property
    def window_k(self) -> NDArray[np.int64]:
        return self.state_i[:, I_COLUMNS.index("window_k")]

    def grow(self, extra: int) -> None:
        """Add ``extra`` idle robots."""
        rows = ((0, extra),)
        self.segments = np.pad(self.segments, rows + ((0, 0),) * 3)
        self.original = np.pad(self.original, rows + ((0, 0),) * 3)
        self.suffix_m = np.pad(self.suffix_m, (*rows, (0, 0)))
        self.state_f = np.pad(self.state_f, (*rows, (0, 0)))
        self.state_i = np.pad(self.state_i, (*rows, (0, 0)))  # zero: Status.IDLE
        self.n += extra

    def remove(self, keep: NDArray[np.bool_]) -> None:
        """Keep only the robots where ``keep`` is true."""
        for name in ("segments", "original", "suffix_m", "state_f", "state_i"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[keep]))
        self.n = int(np.count_nonzero(keep))

    def assign(
        self,
        robot: int,
        segments: FloatArray,
        position_m: FloatArray,
        heading_rad: float,
        segment_lengths_m: FloatArray | None = None,
    ) -> None:
        """Give robot ``robot`` the path ``segments`` ``(K, 4, 2)`` to drive from ``position_m``
        (``segment_lengths_m``: ``arclength.segment_lengths(segments)`` if the caller has them)."""
        seg = np.asarray(segments, dtype=np.float64)
        if seg.ndim != 3 or seg.shape[1:] != (4, 2) or seg.shape[0] < 1 or not np.isfinite(seg).all():
            raise PathError(f"segments must be a finite (K, 4, 2) array with K >= 1, got shape {seg.shape}")
        if not 0 <= robot < self.n:
            raise PathError(f"robot index {robot} out of range for {self.n} robots")
        K = seg.shape[0]
        if self.capacity_segments < K:
            extra = K - self.capacity_segments
            self.segments = np.pad(self.segments, ((0, 0), (0, extra), (0, 0), (0, 0)))
            self.original = np.pad(self.original, ((0, 0), (0, extra), (0, 0), (0, 0)))
            self.suffix_m = np.pad(self.suffix_m, ((0, 0), (0, extra)))
            self.capacity_segments = K
        self.segments[robot] = 0.0
        self.segments[robot, :K] = seg
        self.original[robot] = self.segments[robot]
        lengths = segment_lengths(seg) if segment_lengths_m is None else np.asarray(segment_lengths_m)
        self.suffix_m[robot] = 0.0
        self.suffix_m[robot, : K + 1] = np.concatenate([np.cumsum(lengths[::-1])[::-1], [0.0]])
        self.n_segments[robot] = K
        self.k[robot] = 0
        self.t[robot] = 0.0
        self.status[robot] = Status.FOLLOWING
        self.prev_position_m[robot] = position_m
        tangent = derivative(seg, 0, 0.0)
        norm = math.hypot(*tangent)
        self.prev_unit[robot] = (
            tangent / norm if norm > S_MIN_M else (math.cos(heading_rad), math.sin(heading_rad))
        )
        self.heading_goal_rad[robot] = heading_rad
        self.progress_m[robot] = 0.0
        self.window_start_m[robot] = math.dist(seg[0, 3], position_m)
        self.window_k[robot] = 0
        self.window_ticks[robot] = 0
        self.commanded_m[robot] = 0.0

    def stop(self, robots: NDArray[np.intp] | None = None) -> None:
        """Drop the routes of ``robots`` (all if ``None``): they become idle and are commanded to rest."""
        idx = np.arange(self.n) if robots is None else np.asarray(robots, dtype=np.intp)
        self.status[idx] = Status.IDLE

    def goal_m(self) -> FloatArray:
        """The final waypoint of each robot's original path, ``(n, 2)`` (zeros for robots without one)."""
        last = np.maximum(self.n_segments - 1, 0)
        out: FloatArray = self.original[np.arange(self.n), last, 3]
        return out

    def _dodge_at_rest(
        self,
        pos: FloatArray,
        heading_rad: FloatArray,
        velocity_m_s: FloatArray,
        radius_m: FloatArray,
        vmax: FloatArray,
        track_m: FloatArray,
        amax: FloatArray,
        static_surface_m: FloatArray,
        static_distance_m: FloatArray,
        static_influence_m: FloatArray,
        moving_m: FloatArray,
        moving_velocity_m_s: FloatArray,
        moving_radius_m: FloatArray,
        moving_is_robot: NDArray[np.bool_],
    ) -> tuple[FloatArray, FloatArray]:
        """Wheel speeds of robots at rest (at their goal or ``BLOCKED``) that a moving disc would hit.

        They step aside as :func:`dodge` says, from the discs that are not robots (robots see them and
        keep clear: dodging those too, robots at rest backed into them), pushed off whatever is near
        (:func:`avoid`, no swirl), forwards or backwards, whichever is the smaller turn. Within
        ``_REST_STRAIGHT_RAD`` of the way out they drive straight at ``V_max``, braked for what lies in
        the direction of travel: a robot at rest that turns first is still turning when the disc
        arrives (``docs/decisions/0001-shield-a-last-check-of-each-command.md``). Zero when nothing
        comes; idle robots, which the operator stopped, never move by themselves.
        """
        sch = self.schemas
        p = self.params
        margin = sch.margin_for(radius_m)
        heading_unit = np.column_stack([np.cos(heading_rad), np.sin(heading_rad)])
        v_dodge, soonest = dodge(
            pos,
            velocity_m_s,
            radius_m,
            np.where(moving_is_robot[:, None], FAR_M, moving_m),
            moving_velocity_m_s,
            moving_radius_m,
            heading_unit,
            sch,
            margin,
        )
        away, surface, surface_dist = _moving_surfaces(pos, moving_m, moving_radius_m)
        # Neither pushed away from nor braked for a disc that comes at the robot: that push is along the
        # disc's own path.
        coming = (moving_velocity_m_s * away).sum(axis=-1) > 0.0
        surface_dist = np.where(coming, np.inf, surface_dist)
        v_static, _ = avoid(
            pos,
            static_surface_m,
            static_distance_m,
            influence_m=static_influence_m,
            margin_m=margin,
            gain=sch.obstacle_gain,
        )
        v_near, _ = avoid(
            pos, surface, surface_dist, influence_m=sch.influence_m, margin_m=margin, gain=sch.obstacle_gain
        )
        escape = v_dodge + v_static + v_near
        threat = np.isfinite(soonest) & (np.hypot(*v_dodge.T) > 1e-6) & (np.hypot(*escape.T) > 1e-6)
        theta = _wrap_pi(np.arctan2(escape[:, 1], escape[:, 0]) - heading_rad)
        # A differential drive steps aside backwards as well as forwards: no turn beyond 90 degrees.
        backwards = np.abs(theta) > 0.5 * np.pi
        theta = np.where(backwards, _wrap_pi(theta + np.pi), theta)
        travel = np.where(backwards[:, None], -heading_unit, heading_unit)
        speed = vmax
        if p.obstacle_brake_m_s2 is not None:
            stop = np.minimum(
                _stopping_speed(
                    pos,
                    travel,
                    static_surface_m,
                    static_distance_m,
                    margin,
                    p.obstacle_brake_m_s2,
                    static_influence_m,
                ),
                _stopping_speed(
                    pos,
                    travel,
                    surface,
                    surface_dist,
                    margin,
                    p.obstacle_brake_m_s2,
                    sch.influence_m,
                ),
            )
            speed = np.clip(stop, np.minimum(p.creep_speed_m_s, vmax), vmax)
        rate = np.where(np.abs(theta) <= _REST_STRAIGHT_RAD, 0.0, theta / (p.heading_time_s or p.dt_s))
        r_ref, l_ref = eq8_wheel_speeds(rate, speed, track_m)
        # The closed form whatever the mode: the three-point radius needs a path driven before.
        r_ref, l_ref = centrifugal_limit(
            r_ref,
            l_ref,
            p_prev=pos,
            p_now=pos,
            direction=travel,
            dt_s=p.dt_s,
            max_lateral_accel_m_s2=amax,
            mode="closed_form",
            turn_rate_rad_s=rate,
            max_wheel_speed_m_s=speed,
        )
        # Backwards at the same yaw rate: each wheel takes the other's speed, reversed.
        r_ref, l_ref = np.where(backwards, -l_ref, r_ref), np.where(backwards, -r_ref, l_ref)
        return np.where(threat, r_ref, 0.0), np.where(threat, l_ref, 0.0)

    def _back_off(
        self,
        pos: FloatArray,
        heading_rad: FloatArray,
        radius_m: FloatArray,
        vmax: FloatArray,
        static_surface_m: FloatArray,
        static_distance_m: FloatArray,
        static_influence_m: object,
        moving_m: FloatArray,
        moving_radius_m: FloatArray,
        is_robot: NDArray[np.bool_],
    ) -> FloatArray:
        """How fast each ``BLOCKED`` robot backs away from the obstacles ahead of it (within 60 degrees
        of its heading, nearer than ``blocked_standoff_m`` to its rim), m/s (0: none, or no room
        behind: static obstacles and other robots, ``moving_m`` where ``is_robot``)."""
        p = self.params
        heading_unit = np.column_stack([np.cos(heading_rad), np.sin(heading_rad)])
        toward = static_surface_m - pos[:, None, :]
        norm = np.hypot(toward[..., 0], toward[..., 1])
        unit = toward / np.where(norm > 0, norm, 1.0)[..., None]
        ahead = (unit * heading_unit[:, None, :]).sum(axis=-1) > _BACK_OFF_COS
        near = static_distance_m - radius_m[:, None] < p.blocked_standoff_m
        speed = np.where(
            (ahead & near & (static_distance_m > 0)).any(axis=1), np.minimum(p.creep_speed_m_s, vmax), 0.0
        )
        if p.obstacle_brake_m_s2 is not None:
            # Other robots count too: one beside it may be backing off as well.
            _, robot_surface, robot_distance = _moving_surfaces(pos, moving_m, moving_radius_m)
            robot_distance = np.where(is_robot[None, :], robot_distance, np.inf)
            m = static_surface_m.shape[1]
            influence = np.concatenate(
                [
                    np.broadcast_to(np.asarray(static_influence_m, dtype=np.float64), (m,)),
                    np.full(is_robot.shape, self.schemas.influence_m),
                ]
            )
            behind = _stopping_speed(
                pos,
                -heading_unit,
                np.concatenate([static_surface_m, robot_surface], axis=1),
                np.concatenate([static_distance_m, robot_distance], axis=1),
                self.schemas.margin_for(radius_m),
                p.obstacle_brake_m_s2,
                influence,
            )
            speed = np.minimum(speed, behind)
        return speed

    def _fleeing(self, is_robot: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """Which discs are robots the shield steered last tick (the discs marked as robots are the
        fleet's, in order, when there are as many as robots)."""
        out = np.zeros(is_robot.shape, dtype=bool)
        if int(is_robot.sum()) == self.n:
            out[is_robot] = self.shielding != 0
        return out

    def _shield(self, result: TickResult, seen: _Seen) -> TickResult:
        """Step 5: the schemas' commands through :func:`fingerdrive.shield.shield`."""
        self.shielding[self.status == Status.IDLE] = 0
        if not self.schemas.shield or bool(seen.moving_is_robot.all()):
            return result
        watched = np.flatnonzero(self.status != Status.IDLE)
        if watched.size == 0:
            return result
        n = self.n

        def watched_of(value: object) -> FloatArray:
            out: FloatArray = np.broadcast_to(np.asarray(value, dtype=np.float64), (n,))[watched]
            return out

        heading = seen.heading_rad[watched]
        heading_unit = np.column_stack([np.cos(heading), np.sin(heading)])
        speed = (seen.velocity_m_s[watched] * heading_unit).sum(axis=1)
        track = watched_of(seen.robots.track_m)
        spin = 0.5 * track * watched_of(0.0 if seen.yaw_rate_rad_s is None else seen.yaw_rate_rad_s)
        command = np.column_stack([result.v_right_m_s[watched], result.v_left_m_s[watched]])
        accel, coupling = wheel_accelerations(seen.robots, self.params.wheel_response)
        shielded, changed, plan = shield(
            seen.position_m[watched],
            heading,
            np.column_stack([speed + spin, speed - spin]),
            command,
            watched_of(seen.robots.body_length_m) * 0.5,
            watched_of(seen.robots.max_wheel_speed_m_s),
            track,
            watched_of(seen.robots.max_lateral_accel_m_s2),
            watched_of(accel),
            watched_of(coupling),
            seen.moving_m[watched],
            seen.moving_velocity_m_s[watched],
            seen.moving_radius_m[watched],
            seen.moving_is_robot,
            self._fleeing(seen.moving_is_robot),
            seen.static_surface_m[watched],
            seen.static_distance_m[watched],
            seen.workspace_bounds_m,
            self.shield_m_s[watched],
            self.shielding[watched] != 0,
            self.shield_plan[watched],
            horizon_s=self.schemas.horizon_s,
            margin_m=self.schemas.dodge_margin_m,
            range_m=self.schemas.dodge_range_m,
            dt_s=self.params.dt_s,
            turn_s=self.schemas.shield_turn_s,
            circles_m=seen.static_circles_m,
            resting=(self.status[watched] == Status.GOAL_REACHED) | (self.status[watched] == Status.BLOCKED),
        )
        vr, vl = result.v_right_m_s.copy(), result.v_left_m_s.copy()
        vr[watched], vl[watched] = shielded[:, 0], shielded[:, 1]
        self.shielding[:] = 0
        self.shielding[watched] = changed
        self.shield_m_s[watched] = shielded
        self.shield_plan[:] = 0.0
        self.shield_plan[watched] = plan
        # A driving robot the shield steers is avoiding; one at rest keeps its status.
        steered = watched[changed & (self.status[watched] == Status.FOLLOWING)]
        self.status[steered] = Status.AVOIDING
        driving = watched[
            (self.status[watched] == Status.FOLLOWING) | (self.status[watched] == Status.AVOIDING)
        ]
        self.commanded_m[driving] = 0.5 * (vr[driving] + vl[driving]) * self.params.dt_s
        return TickResult(vr, vl, result.residual_m)

    def tick(
        self,
        position_m: FloatArray,
        heading_rad: FloatArray,
        velocity_m_s: FloatArray,
        robots: Robots,
        *,
        static_surface_m: FloatArray,
        static_distance_m: FloatArray,
        static_influence_m: FloatArray,
        static_swirl: NDArray[np.bool_] | None = None,
        moving_m: FloatArray,
        moving_velocity_m_s: FloatArray,
        moving_radius_m: FloatArray,
        moving_is_robot: NDArray[np.bool_] | None = None,
        yaw_rate_rad_s: FloatArray | None = None,
        workspace_bounds_m: FloatArray | None = None,
        static_circles_m: FloatArray | None = None,
    ) -> TickResult:
        """One control tick for every robot.

        Args:
            position_m, heading_rad, velocity_m_s: ``(n, 2)``, ``(n,)``, ``(n, 2)`` measured state.
            robots: Parameters, shared or per robot.
            static_surface_m, static_distance_m, static_influence_m: ``(n, M, 2)``, ``(n, M)``, ``(M,)``
                static obstacles as :meth:`World.static_surfaces` gives them.
            static_swirl: ``(M,)`` which of them the swirl goes round (``World.static_is_object``).
            moving_m, moving_velocity_m_s, moving_radius_m: ``(n, Q, 2)``, ``(n, Q, 2)``, ``(n, Q)``
                moving discs as each robot sees them (other robots included, itself excluded).
            moving_is_robot: ``(Q,)`` which of those discs are robots (``None``: none): a robot at rest
                steps out of the way of the others only, since robots see it and keep clear. Where there
                are as many as robots, they are taken as the fleet's, in order, so that a robot the
                shield steered last tick (fleeing a disc) is made way for like a disc.
            yaw_rate_rad_s: ``(n,)`` measured yaw rate, for the shield's prediction (``None``: 0).
            workspace_bounds_m: ``(4,)`` ``x0, y0, x1, y1`` the shield keeps the robots inside.
            static_circles_m: ``(K, 3)`` centre and radius of the circles that are the first ``K``
                static columns, which the shield then judges exactly (``World.circles``).
        """
        is_robot = np.zeros(moving_m.shape[1], dtype=bool) if moving_is_robot is None else moving_is_robot
        seen = _Seen(
            position_m,
            heading_rad,
            velocity_m_s,
            robots,
            static_surface_m,
            static_distance_m,
            moving_m,
            moving_velocity_m_s,
            moving_radius_m,
            is_robot,
            yaw_rate_rad_s,
            workspace_bounds_m,
            static_circles_m,
        )
        p = self.params
        n = self.n
        cap = self.capacity_segments
        radius = np.broadcast_to(np.asarray(robots.body_length_m, dtype=np.float64) * 0.5, (n,))
        vmax = np.broadcast_to(np.asarray(robots.max_wheel_speed_m_s, dtype=np.float64), (n,))
        track = np.broadcast_to(np.asarray(robots.track_m, dtype=np.float64), (n,))
        amax = np.broadcast_to(np.asarray(robots.max_lateral_accel_m_s2, dtype=np.float64), (n,))
        vr = np.zeros(n)
        vl = np.zeros(n)
        residual = np.zeros(n)
        # Robots at rest dodge only what is not a robot: without such discs there is nothing to do.
        discs = int((~is_robot).sum())
        if self.schemas.dodge_at_rest and discs:
            rest = np.flatnonzero((self.status == Status.GOAL_REACHED) | (self.status == Status.BLOCKED))
            if rest.size:
                vr[rest], vl[rest] = self._dodge_at_rest(
                    position_m[rest],
                    heading_rad[rest],
                    velocity_m_s[rest],
                    radius[rest],
                    vmax[rest],
                    track[rest],
                    amax[rest],
                    static_surface_m[rest],
                    static_distance_m[rest],
                    static_influence_m,
                    moving_m[rest],
                    moving_velocity_m_s[rest],
                    moving_radius_m[rest],
                    is_robot,
                )
        if p.blocked_standoff_m > 0:
            backing = np.flatnonzero((self.status == Status.BLOCKED) & (vr == 0.0) & (vl == 0.0))
            if backing.size:
                vr[backing] = vl[backing] = -self._back_off(
                    position_m[backing],
                    heading_rad[backing],
                    radius[backing],
                    vmax[backing],
                    static_surface_m[backing],
                    static_distance_m[backing],
                    static_influence_m,
                    moving_m[backing],
                    moving_radius_m[backing],
                    is_robot,
                )
        live = np.flatnonzero((self.status == Status.FOLLOWING) | (self.status == Status.AVOIDING))
        if live.size == 0:
            return self._shield(TickResult(vr, vl, residual), seen)

        pos = position_m[live]
        # 1. Distance advanced along the previous tangent (spec §5.3), then RK4 in distance (eq. 5).
        if p.ds_source == "displacement":
            ds = np.maximum(((pos - self.prev_position_m[live]) * self.prev_unit[live]).sum(axis=1), 0.0)
        else:
            ds = self.commanded_m[live]
        flat = self.segments.reshape(-1, 4, 2)
        gk = live * cap + self.k[live]
        last = live * cap + self.n_segments[live] - 1
        gk, t, at_end = advance(flat, gk, self.t[live], ds, last)
        on_last = gk == last
        passed = np.zeros(live.size, dtype=bool)
        if p.catch_up:
            planned = self.original.reshape(-1, 4, 2)[gk]
            caught = nearest_ahead(planned, t, pos)
            # Nearest to the goal and past the line through it square to the route: within the
            # tolerance the goal is reached (instead of circling it); farther off the robot goes on.
            beyond = ((pos - planned[:, 3]) * (planned[:, 3] - planned[:, 2])).sum(axis=1) > 0
            passed = on_last & (caught >= 1.0) & beyond
            if p.pin_goal:
                # Past this the pinned rewrite cannot reach a robot beside the goal.
                caught = np.where(on_last, np.minimum(caught, np.maximum(t, _PIN_LAST_T)), caught)
            t = caught
        self.k[live] = gk - live * cap
        self.t[live] = t
        self.progress_m[live] += ds

        # 2. Eq. (7): the curve is made to pass through the robot at t, then the joint is restored.
        seg, moved = rewrite_through(flat[gk], t, pos, (gk == last) if p.pin_goal else None)
        flat[gk] = seg
        residual[live] = np.hypot(*(evaluate(seg, np.arange(live.size), t) - pos).T)
        if p.propagate_joints:
            has_next = gk < last
            fix = np.flatnonzero(has_next & (moved >= 2))
            if fix.size:
                nxt = gk[fix] + 1
                p2, p3 = seg[fix, 2], seg[fix, 3]
                handle = np.hypot(*(flat[nxt, 1] - flat[nxt, 0]).T)
                out = p3 - p2
                out_norm = np.hypot(*out.T)
                ok = out_norm > S_MIN_M
                direction = out / np.where(ok, out_norm, 1.0)[:, None]
                flat[nxt[ok], 0] = p3[ok]
                flat[nxt[ok], 1] = p3[ok] + handle[ok, None] * direction[ok]

        # 3. Direction vector (eq. 6); where |p'| vanishes, p'' gives the direction (spec §5.2).
        d1 = derivative(flat, gk, t)
        speed = np.hypot(*d1.T)
        cusp = speed < S_MIN_M
        if cusp.any():
            d1[cusp] = second_derivative(flat, gk[cusp], t[cusp])
            speed[cusp] = np.hypot(*d1[cusp].T)
        u_path = d1 / np.where(speed > 0, speed, 1.0)[:, None]

        sch = self.schemas
        margin = sch.margin_for(radius[live])
        v_avoid, strongest = avoid(
            pos,
            static_surface_m[live],
            static_distance_m[live],
            influence_m=static_influence_m,
            margin_m=margin,
            gain=sch.obstacle_gain,
            heading_unit=u_path if sch.swirl else None,
            swirl_columns=static_swirl,
        )
        heading_unit = np.column_stack([np.cos(heading_rad[live]), np.sin(heading_rad[live])])
        yield_limit = np.full(live.size, np.inf)
        # Moving discs and other robots are obstacles too when close; dodge looks ahead in time.
        if moving_m.shape[1]:
            seen_m = moving_m[live]
            if sch.yield_to_crossing:
                yield_limit, yielded = yield_speed(
                    pos,
                    heading_unit,
                    radius[live],
                    seen_m,
                    moving_velocity_m_s[live],
                    moving_radius_m[live],
                    vmax[live],
                    sch,
                )
                # What the robot yields to passes in front of it: neither dodged nor pushed away from.
                seen_m = np.where(yielded[..., None], FAR_M, seen_m)
            away, surface, surface_dist = _moving_surfaces(pos, seen_m, moving_radius_m[live])
            v_near, strongest_m = avoid(
                pos,
                surface,
                surface_dist,
                influence_m=sch.influence_m,
                margin_m=margin,
                gain=sch.obstacle_gain,
                heading_unit=u_path if sch.swirl else None,
            )
            v_dodge, soonest = dodge(
                pos,
                velocity_m_s[live],
                radius[live],
                seen_m,
                moving_velocity_m_s[live],
                moving_radius_m[live],
                u_path,
                sch,
                margin,
            )
            v_avoid = v_avoid + v_near
            strongest = np.maximum(strongest, strongest_m)
        else:
            v_dodge = np.zeros_like(pos)
            soonest = np.full(live.size, np.inf)
            surface = np.zeros((live.size, 0, 2))
            surface_dist = np.zeros((live.size, 0))
        combined = sch.path_gain * u_path + v_avoid + v_dodge
        norm = np.hypot(*combined.T)
        psi_d = np.where(norm > 1e-6, np.arctan2(combined[:, 1], combined[:, 0]), self.heading_goal_rad[live])
        direction = np.stack([np.cos(psi_d), np.sin(psi_d)], axis=1)

        # Beyond the paper: near obstacles, eq. (8)'s V_max becomes a speed from which the robot could
        # still stop before the safety margin (never below a creep speed, so it can turn away).
        speed_limit = vmax[live]
        if p.obstacle_brake_m_s2 is not None:
            stop = _stopping_speed(
                pos,
                heading_unit,
                static_surface_m[live],
                static_distance_m[live],
                margin,
                p.obstacle_brake_m_s2,
                static_influence_m,
            )
            if moving_m.shape[1]:
                # Braking cannot keep clear of a disc that comes towards the robot: only dodging can.
                approaching = (moving_velocity_m_s[live] * away).sum(axis=-1) > 0.0
                stop = np.minimum(
                    stop,
                    _stopping_speed(
                        pos,
                        heading_unit,
                        surface,
                        np.where(approaching, np.inf, surface_dist),
                        margin,
                        p.obstacle_brake_m_s2,
                        sch.influence_m,
                    ),
                )
            speed_limit = np.clip(stop, np.minimum(p.creep_speed_m_s, speed_limit), speed_limit)
        speed_limit = np.minimum(speed_limit, yield_limit)

        # 4. Eq. (8) on the heading error, then the centrifugal bound (eqs. 9-10).
        theta = _wrap_pi(psi_d - heading_rad[live])
        rate = theta / (p.heading_time_s or p.dt_s)
        r_ref, l_ref = eq8_wheel_speeds(rate, speed_limit, track[live])
        r_ref, l_ref = centrifugal_limit(
            r_ref,
            l_ref,
            p_prev=self.prev_position_m[live],
            p_now=pos,
            direction=direction,
            dt_s=p.dt_s,
            max_lateral_accel_m_s2=amax[live],
            mode=p.centrifugal,
            turn_rate_rad_s=rate,
            max_wheel_speed_m_s=speed_limit,
        )
        if p.goal_decel_m_s2 is not None:
            left = partial_length(flat, gk, t, np.ones(live.size)) + self.suffix_m[live, self.k[live] + 1]
            # Never below a crawl: with the PD lagging, sqrt(2 a s) alone nears the end but never gets there.
            cap_speed = np.maximum(np.sqrt(2.0 * p.goal_decel_m_s2 * np.maximum(left, 0.0)), _GOAL_CRAWL_M_S)
            vf = 0.5 * (r_ref + l_ref)
            scale = np.where(vf > cap_speed, cap_speed / np.where(vf > 0, vf, 1.0), 1.0)
            r_ref, l_ref = r_ref * scale, l_ref * scale

        # Status: goal, blocked, avoiding, following.
        goal = self.goal_m()[live]
        to_goal = np.hypot(*(pos - goal).T)
        ended = at_end | (passed & (to_goal <= p.goal_tolerance_m)) | (on_last & (to_goal < p.goal_radius_m))
        reached = ended & (to_goal <= p.goal_tolerance_m)
        yielding = np.isfinite(yield_limit)
        avoiding = (strongest > 0) | np.isfinite(soonest) | yielding
        self.window_ticks[live] += 1
        window_full = self.window_ticks[live] * p.dt_s >= p.blocked_after_s
        # Progress: nearer the end of the current segment, or on a later one.
        to_next = np.hypot(*(pos - self.original[live, self.k[live], 3]).T)
        gained = np.where(self.k[live] != self.window_k[live], np.inf, self.window_start_m[live] - to_next)
        blocked = (ended & ~reached) | (avoiding & window_full & (gained < p.blocked_progress_m))
        # Waiting for a crossing obstacle to pass is not being blocked.
        window_full = window_full | yielding
        restart = live[window_full]
        self.window_start_m[restart] = to_next[window_full]
        self.window_k[restart] = self.k[restart]
        self.window_ticks[restart] = 0
        new_status = np.where(
            reached,
            Status.GOAL_REACHED,
            np.where(blocked, Status.BLOCKED, np.where(avoiding, Status.AVOIDING, Status.FOLLOWING)),
        ).astype(np.int64)
        stopped = new_status >= Status.BLOCKED
        r_ref = np.where(stopped, 0.0, r_ref)
        l_ref = np.where(stopped, 0.0, l_ref)
        self.status[live] = new_status
        vr[live], vl[live] = r_ref, l_ref
        self.prev_position_m[live] = pos
        self.prev_unit[live] = u_path
        self.heading_goal_rad[live] = psi_d
        self.commanded_m[live] = 0.5 * (r_ref + l_ref) * p.dt_s
        return self._shield(TickResult(vr, vl, residual), seen)
