"""Arkin's motor schemas as the paper combines them (Sec. III.C, spec §7): follow the path, avoid static
obstacles, dodge moving ones; each a vector, summed with gains, no arbitration.

Only the direction of the sum steers the robot; the speed comes from eqs. (8)–(10). The schemas are
written once, in the on-line engine (:mod:`fingerdrive.online.schemas`); this module holds their
parameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from fingerdrive import _check
from fingerdrive._check import FloatArray
from fingerdrive.errors import ParameterError

__all__ = ["DodgeMode", "RobotAvoidance", "SchemaParams"]

DodgeMode = Literal["sidestep", "repel_zone"]
_DODGE_MODES: tuple[str, ...] = ("sidestep", "repel_zone")
RobotAvoidance = Literal["orca", "dodge"]
_ROBOT_AVOIDANCE: tuple[str, ...] = ("orca", "dodge")
DiscAvoidance = Literal["orca", "dodge"]
_DISC_AVOIDANCE: tuple[str, ...] = ("orca", "dodge")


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
            travel slows down and lets it pass in front (``online.schemas.yield_one``) instead of dodging it;
            those obstacles are then neither dodged nor avoided while the yield holds. ``False``: the
            paper's schemas alone, under which the repulsion of a disc approaching from the side can
            turn the robot along the disc's own lane
            (``docs/decisions/0012-obstacles-yield-no-brake-taper.md``).
        robot_avoidance: How a driving robot meets other robots: ``orca`` (beyond the paper): each
            takes half of the avoiding, by optimal reciprocal collision avoidance, its velocity the
            nearest to the schemas' that keeps the two apart for ``horizon_s`` (``online.orca``), and
            not also pushed away from them by the avoid schema (decision 0030);
            ``dodge``: as it meets moving discs, each dodging the other on its own.
        disc_avoidance: How a driving robot meets moving discs it does not yield to or follow:
            ``orca`` (beyond the paper): the velocity nearest to the schemas' (their heading at the
            speed limit) that keeps the disc out of the collision zone for ``horizon_s``, the robot
            taking all of the avoiding, since a disc does not avoid (ORCA's half-plane for an agent
            that does not react, taken at the preferred velocity: the truncated velocity obstacle of
            Fiorini & Shiller 1998); not also dodged or pushed away from. A disc ahead moving away at
            less than 0.4 of the top speed is not followed but overtaken, over a longer horizon and
            with more room (decision 0034). The default: on the corpus's disc runs it has a quarter
            of the dodge's serious failures (decision 0033).
            ``dodge``: the paper's avoid-moving and dodge schemas.
        dodge_at_rest: Beyond the paper: a robot at its goal or ``BLOCKED`` steps out of the way of a
            moving disc that would hit a robot standing where it is, then stops again
            (``online.schemas.dodge_at_rest``); moved off its goal, it drives back, backwards if the goal
            is behind it (decision 0038), once no disc will come by it or the goal and no driving robot
            is near (0039). Idle robots, which the operator stopped, never move by
            themselves. ``False``: robots at rest stand
            still whatever comes (``docs/decisions/0001-shield-a-last-check-of-each-command.md``).
        planned_clearance: Beyond the paper: a static obstacle that the planned path already clears by
            more than the safety margin (a way round it, ``planning.detour``) repels the robot only
            where the robot comes nearer to it than the path does: its sphere of influence shrinks to
            the path's clearance (``online.schemas.planned_influence``). ``False``: every static
            obstacle acts over its whole sphere of influence, as in the paper, and pushes the robot
            off a way round that already keeps clear of it
            (``docs/decisions/0028-obstacles-the-plan-goes-round.md``).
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
    robot_avoidance: RobotAvoidance = "orca"
    disc_avoidance: DiscAvoidance = "orca"
    planned_clearance: bool = True

    def __post_init__(self) -> None:
        for flag in ("swirl", "yield_to_crossing", "dodge_at_rest", "planned_clearance"):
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
        _check.one_of("robot_avoidance", self.robot_avoidance, _ROBOT_AVOIDANCE)
        _check.one_of("disc_avoidance", self.disc_avoidance, _DISC_AVOIDANCE)
        _check.non_negative("dodge_taper_m", self.dodge_taper_m, "m")

    def margin_for(self, robot_radius_m: object) -> FloatArray:
        """The safety margin ``s`` for robots of these radii, m."""
        r = np.asarray(robot_radius_m, dtype=np.float64)
        out: FloatArray = r + 0.1 if self.safety_margin_m is None else np.full(r.shape, self.safety_margin_m)
        return out
