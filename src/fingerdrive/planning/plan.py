"""The planning pipeline composed: stroke → mapping → significant points → Bezier path → speed profile.

:func:`plan_stroke` takes what the finger drew; :func:`plan_route` takes points already in workspace
metres. Both return a :class:`Plan` with every intermediate result, so a user interface can draw each
stage and a file can carry it (``docs/formats.md``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from fingerdrive import _check
from fingerdrive._check import FloatArray
from fingerdrive.errors import ParameterError, StrokeError
from fingerdrive.planning import detour
from fingerdrive.planning.arclength import segment_lengths
from fingerdrive.planning.bezier import COINCIDENT_M, HandleMethod, control_points, fit_inside
from fingerdrive.planning.mapping import Mapping, Workspace
from fingerdrive.planning.profile import SpeedProfile, speed_profile
from fingerdrive.planning.stroke import OneEuro, Stroke, distinct_indices
from fingerdrive.planning.waypoints import SleeveMode, segment_distances, significant_points
from fingerdrive.world.obstacles import World
from fingerdrive.world.robot import RobotParams

__all__ = ["DETOUR", "ROBOT_START", "Plan", "PlanParams", "plan_route", "plan_stroke"]

#: Sample index recorded for a waypoint that is the robot's own start position, not a stroke sample.
ROBOT_START = -1
#: Sample index recorded for a waypoint of a way round an obstacle (``detour``), not a stroke sample.
DETOUR = -2
#: Rounds of detours: each plans the path through the new waypoints and looks again.
DETOUR_ROUNDS = 3
#: A segment that bulges nearer an obstacle than the clearance is straightened to keep halfway from
#: ``need`` to the comfortable distance where it can, else ``need`` and this much more, else ``need``:
#: each centimetre beyond the on-line engine's margin is room for the robot's tracking error.
STRAIGHT_SLACK_M = 0.05


@dataclass(frozen=True, kw_only=True)
class PlanParams:
    """Parameters of the planning stages.

    Attributes:
        tolerance_m: Linear tolerance ε, m. ``None``: ``tolerance_pad_fraction`` of the pad width,
            mapped to the workspace (spec §3.2: 1.5 mm on the 60 mm pad, 0.375 m on a 15 m workspace).
        tolerance_pad_fraction: Used when ``tolerance_m`` is ``None``.
        sleeve_mode: ``all_interior`` (default) or ``last_only`` (see ``waypoints``).
        handle_method, alpha: Control-point rule of ``bezier.control_points``.
        join_radius_m: A route starting farther than this from the robot gets the robot's position
            prepended as its first waypoint; a nearer start is moved onto the robot (spec §2.2), m.
        end_heading_rad: Heading required at the end of the route, rad, or ``None``.
        profile_spacing_m: Arc length between speed-profile samples, m.
        wall_clearance_m: Planned within a workspace, the path keeps this far in beyond the robot's
            radius, m (see ``plan_route``'s ``within``): by default 5 cm beyond the on-line engine's
            safety margin (the radius and 0.1 m), inside which the wall pushes at a thousand times the
            gain, as ``obstacle_clearance_m``: there the wall no longer pushes a robot on its path
            (``online.schemas.planned_influence``). At 0.05 m a goal drawn by a wall could not be
            reached by 12 cm; at 0.12 m a robot was pushed 0.16 m off a path along the wall.
        obstacle_clearance_m: Planned in a world, a stretch of path nearer a static obstacle than the
            robot's radius plus this is replaced by a way round it (``detour``), and a segment that
            bulges nearer is straightened (``detour.straighten``), m: by default 5 cm beyond the
            on-line engine's safety margin. At the margin itself (0.1), a robot a few centimetres
            off its path met the margin, where the avoid schema turns it on the spot.
        detour_comfort_m: A way round keeps this far beyond the robot's radius where there is room, m
            (at least ``obstacle_clearance_m``).
        detour_lead_m: A way round leaves the path this much earlier, and rejoins it this much later,
            than where it comes nearer than ``detour_comfort_m``, so that it bends gently, m.
        detour_resolution_m: The cell size of the grid the ways round are searched in, m.
        touch_filter: The 1€ filter a drawn route is read through (``stroke.OneEuro``), or ``None``
            (default) for the samples as they are: for a jittery sensor. It cuts corners by its lag
            (decision 0035).
    """

    tolerance_m: float | None = None
    tolerance_pad_fraction: float = 0.025
    sleeve_mode: SleeveMode = "all_interior"
    handle_method: HandleMethod = "tangent"
    alpha: float = 1.0 / 3.0
    join_radius_m: float = 0.3
    end_heading_rad: float | None = None
    profile_spacing_m: float = 0.05
    wall_clearance_m: float = 0.15
    obstacle_clearance_m: float = 0.15
    detour_comfort_m: float = 0.3
    detour_lead_m: float = 1.2
    detour_resolution_m: float = 0.05
    touch_filter: OneEuro | None = None

    def __post_init__(self) -> None:
        if self.tolerance_m is not None:
            _check.positive("tolerance_m", self.tolerance_m, "m")
        _check.in_range("tolerance_pad_fraction", self.tolerance_pad_fraction, 1e-6, 1.0)
        _check.non_negative("join_radius_m", self.join_radius_m, "m")
        _check.positive("profile_spacing_m", self.profile_spacing_m, "m")
        _check.in_range("wall_clearance_m", self.wall_clearance_m, 0.0, 10.0, "m")
        _check.in_range("obstacle_clearance_m", self.obstacle_clearance_m, 0.0, 10.0, "m")
        _check.in_range("detour_comfort_m", self.detour_comfort_m, self.obstacle_clearance_m, 10.0, "m")
        _check.in_range("detour_resolution_m", self.detour_resolution_m, 0.005, 1.0, "m")
        _check.in_range("detour_lead_m", self.detour_lead_m, 0.0, 10.0, "m")
        if self.end_heading_rad is not None:
            _check.finite("end_heading_rad", self.end_heading_rad, "rad")
        if self.touch_filter is not None and not isinstance(self.touch_filter, OneEuro):
            raise ParameterError(f"touch_filter must be a OneEuro or None, got {self.touch_filter!r}")


#: The largest route coordinate accepted, m: ten thousand kilometres, far beyond any workspace.
MAX_COORDINATE_M = 1e7


@dataclass(frozen=True, kw_only=True, eq=False)
class Plan:
    """Everything the planner produced for one route.

    Attributes:
        mapped_stroke_m: ``(N, 2)`` the samples in workspace metres, one row per sample as given.
        waypoints_m: ``(K + 1, 2)`` waypoints, m.
        waypoint_sample_indices: ``(K + 1,)`` index of each waypoint in the samples, or ``ROBOT_START``
            (-1) for the robot's own position when a start pose was given.
        segments_m: ``(K, 4, 2)`` Bezier control points, m.
        segment_lengths_m: ``(K,)`` arc length of each segment, m.
        tolerance_m: The linear tolerance used, m.
        start_heading_rad: Heading the path leaves with, rad.
        robot: The robot it was planned for (its limits shape :attr:`profile`).
        profile_spacing_m: Arc length between the profile's samples, m.
        detours: How many ways round static obstacles replaced stretches of the path.
        crossings_m: Stretches of the path that still come nearer a static obstacle than the robot's
            radius (no way round was found), each ``(M, 2)`` points along the path, m: the robot will
            stop there, BLOCKED, or skip them (a preview marks them).
    """

    mapped_stroke_m: FloatArray
    waypoints_m: FloatArray
    waypoint_sample_indices: NDArray[np.intp]
    segments_m: FloatArray
    segment_lengths_m: FloatArray
    tolerance_m: float
    start_heading_rad: float
    robot: RobotParams
    profile_spacing_m: float
    detours: int = 0
    crossings_m: tuple[FloatArray, ...] = ()

    @property
    def length_m(self) -> float:
        """Path length, m."""
        return float(self.segment_lengths_m.sum())

    @functools.cached_property
    def profile(self) -> SpeedProfile:
        """Speed along the path (``profile.speed_profile``), computed when first asked for: the tracker
        does not need it, so a robot can start before its plan's profile exists."""
        r = self.robot
        return speed_profile(
            self.segments_m,
            max_wheel_speed_m_s=r.max_wheel_speed_m_s,
            track_m=r.track_m,
            max_lateral_accel_m_s2=r.max_lateral_accel_m_s2,
            max_accel_m_s2=r.max_accel_m_s2,
            spacing_m=self.profile_spacing_m,
            segment_lengths_m=self.segment_lengths_m,
        )


def plan_stroke(
    stroke: Stroke,
    mapping: Mapping,
    robot: RobotParams,
    params: PlanParams | None = None,
    *,
    start_pose: tuple[float, float, float] | None = None,
    within: Workspace | None = None,
) -> Plan:
    """Plan the route a finger drew on ``stroke.pad``, mapped into ``mapping.workspace`` (and kept
    inside ``within``: see :func:`plan_route`)."""
    p = params or PlanParams()
    points = mapping.to_workspace(stroke.pad_fractions(p.touch_filter))
    tol = (
        p.tolerance_m
        if p.tolerance_m is not None
        else p.tolerance_pad_fraction * mapping.metres_per_pad_width
    )
    return plan_route(points, robot, p, tolerance_m=tol, start_pose=start_pose, within=within)


def plan_route(
    points_m: object,
    robot: RobotParams,
    params: PlanParams | None = None,
    *,
    tolerance_m: float | None = None,
    start_pose: tuple[float, float, float] | None = None,
    extract: bool = True,
    within: Workspace | None = None,
    world: World | None = None,
) -> Plan:
    """Plan a route given as workspace points, m.

    Args:
        points_m: ``(N, 2)`` route samples in order, m.
        robot: Limits for the speed profile.
        params: Planning parameters; ``tolerance_m`` here overrides ``params.tolerance_m``.
        start_pose: ``(x_m, y_m, heading_rad)`` of the robot that will drive it, or ``None``.
        extract: ``False``: the points are the waypoints already (no significant-point extraction;
            repeated points are still dropped).
        within: The workspace the path must stay in, or ``None``. The waypoints (but the robot's own
            position) are moved in to the robot's radius plus ``PlanParams.wall_clearance_m`` from
            its edge, and the handles shortened until the curve's control points are that far in
            (:func:`bezier.fit_inside`): a curve drawn along a wall no longer bulges through it.
        world: The world the path is for, or ``None``: planned within its workspace, and where the path
            comes nearer a static obstacle than the robot's radius plus
            ``PlanParams.obstacle_clearance_m``, that stretch goes round it (:mod:`detour`); what no way
            round was found for is in :attr:`Plan.crossings_m`.

    Defined results: repeated samples are ignored; a route whose samples all coincide is a
    go-to-point command when a start pose is given. A start heading opposite to the route gives a
    path that loops round behind the robot (the paper's behaviour).

    Raises:
        StrokeError: no samples, non-finite samples, a route with no extent and no start pose, or a
            route that ends where the robot already is.
        ParameterError: a non-positive tolerance or bad start pose.
    """
    p = params or PlanParams()
    if world is not None and within is None:
        within = world.workspace
    tol = tolerance_m if tolerance_m is not None else p.tolerance_m
    if tol is None:
        raise StrokeError("plan_route needs a tolerance: pass tolerance_m or set PlanParams.tolerance_m")
    tol = _check.positive("tolerance_m", tol, "m")
    pts = _check.points("route points", points_m, min_rows=1, error=StrokeError)
    pose = None
    if start_pose is not None:
        if len(start_pose) != 3:
            raise StrokeError(f"start_pose must be (x_m, y_m, heading_rad), got {start_pose!r}")
        pose = tuple(
            _check.finite(n, v)
            for n, v in zip(("start x_m", "start y_m", "start heading_rad"), start_pose, strict=True)
        )

    # Beyond this the squared speeds of the path overflow.
    if pts.size and float(np.abs(pts).max()) > MAX_COORDINATE_M:
        raise StrokeError(
            f"route coordinates must lie within ±{MAX_COORDINATE_M:g} m; got {float(np.abs(pts).max()):g}"
        )
    distinct = distinct_indices(pts)
    if distinct.size == 1 and pose is None:
        raise StrokeError(
            f"the route has no extent: all {pts.shape[0]} sample(s) are at {pts[0].tolist()}; "
            "a tap is not a route (give a start pose for a go-to-point command)"
        )
    indices = distinct[significant_points(pts[distinct], tol, mode=p.sleeve_mode)] if extract else distinct
    if extract:
        indices = without_close_pairs(pts, indices, tol)
    waypoints = pts[indices]
    box = None
    if within is not None:
        inset = 0.5 * robot.body_length_m + p.wall_clearance_m
        box = (
            within.x_m + inset,
            within.y_m + inset,
            within.x_m + within.width_m - inset,
            within.y_m + within.height_m - inset,
        )
        if box[0] < box[2] and box[1] < box[3]:
            waypoints = np.column_stack(
                [np.clip(waypoints[:, 0], box[0], box[2]), np.clip(waypoints[:, 1], box[1], box[3])]
            )
        else:
            box = None
    if pose is not None:
        robot_xy = np.array(pose[:2])
        if math.dist(waypoints[0], robot_xy) > p.join_radius_m:
            waypoints = np.vstack([robot_xy, waypoints])
            indices = np.concatenate([[ROBOT_START], indices])
        else:
            waypoints[0] = robot_xy
            indices[0] = ROBOT_START
    # Drop waypoints that repeat their predecessor (a route returning exactly onto its last waypoint).
    gap = np.hypot(*np.diff(waypoints, axis=0).T)
    keep = np.concatenate([[True], gap > COINCIDENT_M])
    waypoints, indices = waypoints[keep], indices[keep].astype(np.intp)
    if waypoints.shape[0] < 2:
        raise StrokeError(f"the route ends where it starts, at {waypoints[0].tolist()}: nothing to drive")

    chord = waypoints[1] - waypoints[0]
    heading = float(pose[2]) if pose is not None else math.atan2(chord[1], chord[0])
    segments = _curve(waypoints, heading, p, box)
    detours = 0
    crossings: tuple[FloatArray, ...] = ()
    if world is not None and (world.circles or world.polygons or world.grid is not None):
        waypoints, indices, segments, detours, crossings = _round_obstacles(
            waypoints, indices, segments, heading, p, box, world, robot, tol
        )
    lengths = segment_lengths(segments)
    return Plan(
        mapped_stroke_m=pts,
        waypoints_m=waypoints,
        waypoint_sample_indices=indices,
        segments_m=segments,
        segment_lengths_m=lengths,
        tolerance_m=tol,
        start_heading_rad=heading,
        robot=robot,
        profile_spacing_m=p.profile_spacing_m,
        detours=detours,
        crossings_m=crossings,
    )


def without_close_pairs(
    points_m: FloatArray, indices: NDArray[np.intp], tolerance_m: float
) -> NDArray[np.intp]:
    """``indices`` of significant points without those nearer than ``tolerance_m`` to the next one,
    where the chord that replaces the two keeps every point it spans within ``tolerance_m``, as the
    sleeve test does (spec §3.2): of a pair, the later goes (the chord from the earlier to the one
    after), else the earlier (from the one before); the start and the goal stay.

    The sleeve test measures the distance to a chord *segment*, so where the finger slows, a jittered
    sample just past a chord's end leaves the sleeve and becomes a waypoint centimetres from the last:
    a segment pointing anywhere, which the robot turns on the spot into and back (corpus run
    circles-20108: two such pairs, 0.10 m apart, 5.0 rad of extra turning). At the end, the finger's
    flick as it lifts made a hook the robot could not turn into, passing the goal by centimetres (corpus
    free-dyn-10116: 10 cm long, turning 70 degrees, the goal missed by 6 cm)."""
    idx = [int(i) for i in indices]

    def fits(a: int, c: int) -> bool:
        off = segment_distances(points_m[a : c + 1], points_m[a], points_m[c])
        return float(off.max()) <= tolerance_m

    k = 0
    while k + 1 < len(idx) and len(idx) > 2:
        if math.dist(points_m[idx[k]], points_m[idx[k + 1]]) >= tolerance_m:
            k += 1
        elif k + 2 < len(idx) and fits(idx[k], idx[k + 2]):
            del idx[k + 1]
        elif k >= 1 and fits(idx[k - 1], idx[k + 1]):
            del idx[k]
            k -= 1
        else:
            k += 1
    return np.array(idx, dtype=np.intp)


def _curve(
    waypoints: FloatArray, heading: float, p: PlanParams, box: tuple[float, float, float, float] | None
) -> FloatArray:
    segments = control_points(
        waypoints,
        start_heading_rad=heading,
        end_heading_rad=p.end_heading_rad,
        method=p.handle_method,
        alpha=p.alpha,
    )
    return fit_inside(segments, box) if box is not None else segments


def _round_obstacles(
    waypoints: FloatArray,
    indices: NDArray[np.intp],
    segments: FloatArray,
    heading: float,
    p: PlanParams,
    box: tuple[float, float, float, float] | None,
    world: World,
    robot: RobotParams,
    tolerance_m: float,
) -> tuple[FloatArray, NDArray[np.intp], FloatArray, int, tuple[FloatArray, ...]]:
    """The path with each stretch nearer a static obstacle than the robot's radius plus the clearance
    replaced by a way round it (:func:`detour.find_way`), thinned into waypoints; planned again and
    looked at again, :data:`DETOUR_ROUNDS` times at most, the thinning finer each round. Returns the
    waypoints, their sample indices (:data:`DETOUR` for the new ones), the path, how many ways round
    it took, and the stretches that still cross an obstacle."""
    from fingerdrive.online.schemas import clearance_at  # the engine's distances, written once there

    radius = 0.5 * robot.body_length_m
    need = radius + p.obstacle_clearance_m
    comfort = radius + p.detour_comfort_m
    clearances = (0.5 * (need + comfort), need + STRAIGHT_SLACK_M, need)
    spacing = 0.5 * p.detour_resolution_m
    thinning = min(tolerance_m, 2.0 * p.detour_resolution_m)
    space = None
    detours = 0

    def clearance_of(points: FloatArray) -> FloatArray:
        return clearance_at(world, points)

    segments = detour.straighten(segments, clearance_of, clearances, spacing)
    for round_ in range(DETOUR_ROUNDS + 1):
        # The path's clearance: looked at again after each round, and once more after the last.
        pts, seg_of = detour.path_samples(segments, spacing)
        clearance = clearance_at(world, pts)
        runs = detour.blocked_runs(clearance, need, comfort)
        if not runs or round_ == DETOUR_ROUNDS:
            break
        space = space or detour.free_space(world, p.detour_resolution_m)
        new_w: list[FloatArray] = [waypoints[0]]
        new_i: list[int] = [int(indices[0])]
        j = 1  # the next planned waypoint to keep
        lead = int(p.detour_lead_m / spacing)
        done = 0  # the way round starts no earlier than where the last one ended
        for a, b in detour.leads(runs, clearance, lead, need):
            a = max(a, done + 1)
            way = detour.find_way(space, pts[a - 1], pts[b + 1], need, comfort, pts[a - 1 : b + 2 : 4])
            if way is None:
                continue
            done = b + 1
            # The waypoints up to the start of the entry's segment stay; those up to the end of the
            # exit's segment give way to the way round.
            while j <= seg_of[a - 1]:
                new_w.append(waypoints[j])
                new_i.append(int(indices[j]))
                j += 1
            j = max(j, int(seg_of[b + 1]) + 1)
            for q in detour.thin(way, thinning):
                new_w.append(q)
                new_i.append(DETOUR)
            detours += 1
        if len(new_w) == 1:
            break
        new_w.extend(waypoints[j:])
        new_i.extend(int(i) for i in indices[j:])
        w = np.array(new_w)
        keep = np.concatenate([[True], np.hypot(*np.diff(w, axis=0).T) > max(COINCIDENT_M, 0.5 * spacing)])
        if not keep[-1]:  # the goal stays where it was put: the point before it goes instead
            before = np.flatnonzero(keep[:-1])[-1]
            keep[before] = before == 0
            keep[-1] = True
        waypoints, indices = w[keep], np.array(new_i, dtype=np.intp)[keep]
        segments = detour.straighten(_curve(waypoints, heading, p, box), clearance_of, clearances, spacing)
        thinning *= 0.5
    crossings = tuple(pts[a : b + 1] for a, b in detour.runs_of(clearance < radius))
    return waypoints, indices, segments, detours, crossings
