"""The on-line trajectory of the paper (Sec. III.B–D, spec §1, §5–§8): its parameters and the
tracker's state, for a whole fleet.

Per robot and per 5 ms tick the on-line engine (:mod:`fingerdrive.online.tick`):

1. advances ``t`` by the distance actually travelled along the previous tangent (RK4, eq. 5), crossing
   segment ends;
2. rewrites one control point of the current segment so the curve passes through the robot at ``t``
   (eq. 7, all four cases), then restores the joint with the next segment (``propagate_joints``);
3. takes the direction vector ``p'(t)`` (eq. 6), summed with the avoid and dodge schemas;
4. turns the heading error to that direction into the wheel pair of eq. (8), scaled by the centrifugal
   bound of eqs. (9)–(10) (and, beyond the paper, slowed to stop at the goal);
5. beyond the paper, the shield (:mod:`fingerdrive.online.shield_params`) checks that wheel pair
   against where the moving discs will be, and replaces it if it would let one in.

:class:`Tracker` keeps every per-robot quantity in one array (struct of arrays) that the engine reads
and writes in place. Routes arrive rarely and are copied in by :meth:`Tracker.assign`. Outcomes are
:class:`Status` values, never exceptions.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from fingerdrive import _check
from fingerdrive._check import FloatArray
from fingerdrive.errors import ParameterError, PathError
from fingerdrive.online import layout
from fingerdrive.online.schema_params import SchemaParams
from fingerdrive.online.shield_params import ShieldParams
from fingerdrive.planning.arclength import S_MIN_M, segment_lengths
from fingerdrive.planning.bezier import derivative, evaluate, sample
from fingerdrive.planning.profile import CentrifugalMode

__all__ = [
    "DYNAMIC_TRACKING",
    "REAL_ROBOT_TRACKING",
    "DsSource",
    "Status",
    "Tracker",
    "TrackerParams",
]

DsSource = Literal["displacement", "commanded"]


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
            off it goes on); so has one on its last segment that moves away from the goal within 5 cm
            of it, its nearest approach (``docs/decisions/0036-the-goal-at-the-nearest-approach.md``).
            With ``pin_goal``, catching up stops where ``B_2`` reaches its floor, so
            eq. (7) still meets the robot. ``False``: ``t`` from eq. (5) alone.
        ds_source: What advances ``t``: the robot's ``displacement`` along the previous tangent
            (default, spec §5.3) or the ``commanded`` distance ``V_f Δt``.
        goal_radius_m: The goal counts as reached within this distance of the final waypoint, m (the
            end of the parameter, ``t = 1`` on the last segment, also counts).
        goal_decel_m_s2: Beyond the paper: cap the speed at ``sqrt(2 a s_left)`` to stop at the goal,
            m/s². ``None``: no slow-down (the paper's behaviour; the robot brakes only at the goal).
        goal_tolerance_m: A robot whose path ends farther than this from its original goal (an
            obstacle kept it away) ends ``BLOCKED``, not ``GOAL_REACHED``, m. A robot at its goal that
            is moved farther than this off it (it made way for a disc) drives back to it once no disc
            or robot is within the sphere of influence.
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
        shield: The shield's knobs (:class:`~fingerdrive.online.shield_params.ShieldParams`): the last
            check of each wheel command against where the moving discs and the other robots will be.
    """

    dt_s: float = 0.005
    heading_time_s: float | None = None
    centrifugal: CentrifugalMode = "three_point"
    propagate_joints: bool = True
    pin_goal: bool = True
    catch_up: bool = True
    ds_source: DsSource = "displacement"
    goal_radius_m: float = 0.002
    goal_decel_m_s2: float | None = 2.0
    goal_tolerance_m: float = 0.3
    obstacle_brake_m_s2: float | None = 1.0
    creep_speed_m_s: float = 0.2
    blocked_after_s: float = 3.0
    blocked_progress_m: float = 0.05
    blocked_standoff_m: float = 0.4
    shield: ShieldParams = field(default_factory=ShieldParams)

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
        if not isinstance(self.shield, ShieldParams):
            raise ParameterError(f"shield must be a ShieldParams, got {self.shield!r}")


#: The tracker settings of the shipped dynamic scenarios: eq. (8)'s heading error turned in 50 ms and the
#: closed-form centrifugal bound. The defaults are the paper's literal reading (the 5 ms tick and the
#: three-point radius), under which the heading lag of the real dynamics holds the Pioneer to a mean of
#: 0.87 m/s on a route it drives at 1.50 m/s with these (bench/README.md).
DYNAMIC_TRACKING = TrackerParams(centrifugal="closed_form", heading_time_s=0.05)
#: The same for real robots (the ROS 2 bridge and the on-robot follower): a ``BLOCKED`` robot stays
#: where it stopped. Behind a real robot there may be what neither its map nor its scan shows. Its
#: wheels are taken to ramp at ``max_accel_m_s2``: a real base's own controller limits them.
REAL_ROBOT_TRACKING = replace(
    DYNAMIC_TRACKING, blocked_standoff_m=0.0, shield=ShieldParams(wheel_response="ramp")
)


#: Columns of ``Tracker.state_f``, ``Tracker.state_i`` and ``Tracker.shield_state``, by their names in
#: ``layout.pxd`` (the engine's order).
F_COLUMNS = layout.names("FloatColumn")
I_COLUMNS = layout.names("IntColumn")
S_COLUMNS = layout.names("ShieldColumn")


class Tracker:
    """Tracker state of ``n`` robots (struct of arrays), updated each tick by the on-line engine.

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
        # Every per-robot scalar lives in a row-per-robot matrix (the compiled tick reads them as they
        # are): the tracker's floats and integers, and the shield's state; the named attributes below
        # are column views.
        self.state_f = np.zeros((0, len(F_COLUMNS)))
        self.state_i = np.zeros((0, len(I_COLUMNS)), dtype=np.int64)
        self.shield_state = np.zeros((0, len(S_COLUMNS)))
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
        """The wheel pair the shield sent last tick, ``(n, 2)`` view, m/s."""
        i = S_COLUMNS.index("last_right_m_s")
        return self.shield_state[:, i : i + 2]

    @property
    def shield_plan(self) -> FloatArray:
        """The escape under way or searched for, ``(n, 4)`` view: its second pair, m/s, the time left on
        its first, s, and the blocks searched."""
        i = S_COLUMNS.index("next_right_m_s")
        return self.shield_state[:, i : i + 4]

    @property
    def shielding(self) -> FloatArray:
        """1 where the shield replaced the command last tick."""
        return self.shield_state[:, S_COLUMNS.index("acted")]

    def path_ahead(self, i: int, per_segment: int) -> FloatArray:
        """Robot ``i``'s on-line path from where it is to its goal, ``(N, 2)`` points, m: what it will
        follow next (eq. 7 passes the current segment through the robot at t; the segments it has
        left behind, bent as it passed, are not part of it). ``per_segment`` points on each segment."""
        k, n, t = int(self.k[i]), int(self.n_segments[i]), float(self.t[i])
        if n == 0:
            return np.zeros((0, 2))
        k = min(k, n - 1)
        first = evaluate(self.segments[i, k : k + 1], 0, np.linspace(t, 1.0, per_segment))
        rest = sample(self.segments[i, k + 1 : n], per_segment)
        out: FloatArray = np.vstack([first, rest])
        return out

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
        self.shield_state = np.pad(self.shield_state, (*rows, (0, 0)))
        self.n += extra

    def remove(self, keep: NDArray[np.bool_]) -> None:
        """Keep only the robots where ``keep`` is true."""
        for name in ("segments", "original", "suffix_m", "state_f", "state_i", "shield_state"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[keep]))
        self.n = int(np.count_nonzero(keep))

    def assign(
        self,
        robot: int,
        segments: FloatArray,
        position_m: FloatArray,
        heading_rad: float,
        segment_lengths_m: FloatArray | None = None,
        speed_m_s: float = 0.0,
    ) -> None:
        """Give robot ``robot`` the path ``segments`` ``(K, 4, 2)`` to drive from ``position_m``
        (``segment_lengths_m``: ``arclength.segment_lengths(segments)`` if the caller has them), moving
        at ``speed_m_s``: a dynamic robot's command speeds up from there (``online.tick``)."""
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
        # Not on the way back to a goal it was moved off (tick.goal_left).
        self.state_i[robot, I_COLUMNS.index("returning")] = 0
        # The bends ahead are looked at on the first tick (tick.bend_speed).
        self.state_f[robot, F_COLUMNS.index("bend_from_m")] = -math.inf
        # Either wheel may start turning either way (tick.wheel_dwell).
        self.state_f[robot, F_COLUMNS.index("right_wheel_sign")] = 0.0
        self.state_f[robot, F_COLUMNS.index("left_wheel_sign")] = 0.0
        self.state_f[robot, F_COLUMNS.index("right_wheel_reversed_s")] = math.inf
        self.state_f[robot, F_COLUMNS.index("left_wheel_reversed_s")] = math.inf
        self.commanded_m[robot] = max(float(speed_m_s), 0.0) * self.params.dt_s

    def stop(self, robots: NDArray[np.intp] | None = None) -> None:
        """Drop the routes of ``robots`` (all if ``None``): they become idle and are commanded to rest."""
        idx = np.arange(self.n) if robots is None else np.asarray(robots, dtype=np.intp)
        self.status[idx] = Status.IDLE

    def goal_m(self) -> FloatArray:
        """The final waypoint of each robot's original path, ``(n, 2)`` (zeros for robots without one)."""
        last = np.maximum(self.n_segments - 1, 0)
        out: FloatArray = self.original[np.arange(self.n), last, 3]
        return out
