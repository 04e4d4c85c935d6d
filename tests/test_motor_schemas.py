import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fingerdrive.errors import ParameterError
from fingerdrive.online import layout as lay
from fingerdrive.online import schemas as online
from fingerdrive.online.schema_params import SchemaParams

P = SchemaParams()


def params_of(sp: SchemaParams = P) -> np.ndarray:
    """The on-line engine's parameter vector for the schemas' fields of ``sp`` (as the simulator fills
    it)."""
    par = np.zeros(lay.P_COUNT)
    values = {
        "P_DT": 0.005,
        "P_PATH_GAIN": sp.path_gain,
        "P_OBSTACLE_GAIN": sp.obstacle_gain,
        "P_INFLUENCE": sp.influence_m,
        "P_SWIRL": float(sp.swirl),
        "P_WALL_INFLUENCE": sp.wall_influence_m,
        "P_MAP_INFLUENCE": sp.map_influence_m,
        "P_DODGE_GAIN": sp.dodge_gain,
        "P_DODGE_RANGE": sp.dodge_range_m,
        "P_HORIZON": sp.horizon_s,
        "P_MIN_TIME": sp.min_time_s,
        "P_DODGE_MARGIN": sp.dodge_margin_m,
        "P_REPEL_ZONE": float(sp.dodge_mode == "repel_zone"),
        "P_DODGE_TAPER": sp.dodge_taper_m,
        "P_YIELD": float(sp.yield_to_crossing),
    }
    for name, v in values.items():
        par[getattr(lay, name)] = v
    return par


def avoid_sum(surfaces, *, heading=None, swirl=True, gain=1.2):
    """``online.avoid_one`` summed over ``surfaces`` ``(x, y, distance)`` for a robot at the origin
    (influence 1.2 m, margin 0.32 m, no braking): (vx, vy, strongest)."""
    acc = online.Avoid()
    hx, hy = (0.0, 0.0) if heading is None else heading
    for sx, sy, d in surfaces:
        online.avoid_one(
            acc, 0.0, 0.0, sx, sy, d, 1.2, 0.32, gain, heading is not None, hx, hy, swirl, 0, 0, 0
        )
    return acc.vx, acc.vy, acc.strongest


def one(distance, *, heading=None, swirl=True):
    """A robot at the origin, an obstacle surface ``distance`` m away along +x."""
    return avoid_sum([(distance, 0.0, distance)], heading=heading, swirl=swirl)


def test_avoid_follows_arkins_magnitude_profile():
    assert one(1.5)[:2] == (0.0, 0.0)
    vx, vy, strongest = one(0.76)
    assert vx == pytest.approx(-1.2 * (1.2 - 0.76) / (1.2 - 0.32))
    assert vy == 0.0 and strongest == pytest.approx(-vx)
    assert one(0.3)[0] == pytest.approx(-1.2e3)


def test_avoid_sums_over_obstacles_and_pushes_out_of_one_it_is_inside():
    # Inside the third: its surface is behind the centre.
    vx, vy, _ = avoid_sum([(0.8, 0.0, 0.8), (0.0, 0.8, 0.8), (-0.1, 0.0, -0.1)], gain=1.0)
    m = (1.2 - 0.8) / 0.88
    assert vy == pytest.approx(-m)
    assert vx == pytest.approx(-m - 1e3)  # out through the near surface, i.e. towards -x


def test_swirl_goes_round_on_the_robots_side_and_left_on_a_tie():
    h = (1.0, 0.0)
    assert one(0.76, heading=h)[1] > 0  # dead ahead: round to the left
    # The obstacle ahead and slightly to the left: go round on the right.
    assert avoid_sum([(0.7, 0.1, 0.7)], heading=h)[1] < 0
    # Walls have no "round".
    assert one(0.76, heading=h, swirl=False)[1] == 0.0


def dodge_one(obstacle, velocity, *, robot_velocity=(1.0, 0.0), path=(1.0, 0.0), params=P):
    """``online.dodge_one`` for a robot at the origin (radius 0.22 m, margin 0.32 m) and a disc of
    radius 0.3 m: (soonest t*, (vx, vy))."""
    t_star, vx, vy = online.dodge_one(
        0.0, 0.0, 0.0, 0.0, *robot_velocity, 0.22, *obstacle, *velocity, 0.3, *path, params_of(params), 0.32
    )
    return (vx, vy), t_star


def test_dodge_steps_out_of_a_crossing_obstacles_line_of_travel():
    # Crossing from the right (moving +y) with a collision predicted 1 s ahead: step back along -y side.
    vec, soonest = dodge_one((1.0, -1.0), (0.0, 1.0))
    assert soonest == pytest.approx(1.0)
    assert vec[1] == 0.0 or abs(vec[0]) > abs(vec[1])  # perpendicular to the obstacle's motion
    assert vec[0] < 0  # the robot is behind the obstacle's line of travel (its -x side)
    assert np.hypot(*vec) == pytest.approx(1.5 * (2.0 - 1.0) / (2.0 - 0.3))


def test_dodge_is_inactive_without_a_predicted_collision():
    assert np.isinf(dodge_one((1.0, -1.0), (0.0, -1.0))[1])  # moving away
    assert np.isinf(dodge_one((1.0, -5.0), (0.0, 1.0))[1])  # passes well behind
    assert np.isinf(dodge_one((4.0, -4.0), (0.0, 4.0))[1])  # beyond the dodge range
    assert np.isinf(dodge_one((1.0, 0.0), (1.0, 0.0))[1])  # same velocity: no relative motion


def test_head_on_dodge_picks_the_side_of_the_path():
    vec, soonest = dodge_one((2.0, 0.0), (-1.0, 0.0), path=(0.6, 0.8))
    assert np.isfinite(soonest) and vec[1] > 0
    vec, _ = dodge_one((2.0, 0.0), (-1.0, 0.0), path=(0.6, -0.8))
    assert vec[1] < 0


def test_the_dodge_fades_out_beyond_the_zone_instead_of_ending_at_its_edge():
    # Closest approach 1 s ahead at lateral offsets around the zone (0.22 + 0.3 + 0.1 = 0.62 m).
    def magnitude(offset, params=P):
        vec, _ = dodge_one((1.0, offset), (-0.0, 0.0), robot_velocity=(1.0, 0.0), params=params)
        return float(np.hypot(*vec))

    full = 1.5 * (2.0 - 1.0) / (2.0 - 0.3)
    assert magnitude(0.6) == pytest.approx(full)
    assert magnitude(0.62 + 0.15) == pytest.approx(full / 2)
    assert magnitude(0.62 + 0.31) == 0.0
    assert magnitude(0.63, SchemaParams(dodge_taper_m=0.0)) == 0.0  # spec §7.4: the zone's edge


def test_repel_zone_mode_pushes_away_from_the_predicted_zone():
    vec, soonest = dodge_one((1.0, -1.0), (0.0, 1.0), params=SchemaParams(dodge_mode="repel_zone"))
    assert np.isfinite(soonest) and vec[0] < 0


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"influence_m": 0.0}, "influence_m"),
        ({"safety_margin_m": 2.0}, "safety_margin_m"),
        ({"min_time_s": 3.0}, "min_time_s"),
        ({"dodge_mode": "flee"}, "dodge_mode"),
        ({"path_gain": -1.0}, "path_gain"),
        # A scenario's "false" would otherwise switch the rule on.
        ({"yield_to_crossing": "false"}, "yield_to_crossing"),
        ({"swirl": 0}, "swirl"),
        ({"dodge_at_rest": None}, "dodge_at_rest"),
    ],
)
def test_bad_schema_parameters_are_refused(changes, field):
    with pytest.raises(ParameterError, match=field):
        SchemaParams(**changes)


def test_default_margin_is_the_robot_radius_plus_a_decimetre():
    assert P.margin_for(0.22).tolist() == pytest.approx(0.32)
    assert SchemaParams(safety_margin_m=0.5).margin_for(np.array([0.22, 0.3])).tolist() == [0.5, 0.5]


def closest_within_horizon(speed, obstacle, velocity, horizon_s=2.0):
    t = np.linspace(0.0, horizon_s, 20001)[:, None]
    gap = np.asarray(obstacle) + np.asarray(velocity) * t - np.array([speed, 0.0]) * t
    return float(np.hypot(*gap.T).min())


def yield_one(obstacle, velocity, *, heading=(1.0, 0.0), vmax=1.6, params=P):
    """``online.yield_one`` for a robot at the origin (radius 0.22 m) and a disc of radius 0.3 m: (the
    speed limit, whether it yields). The tick asks it only with ``yield_to_crossing``."""
    if not params.yield_to_crossing:
        return np.inf, False
    limit = online.yield_one(0.0, 0.0, *heading, 0.22, *obstacle, *velocity, 0.3, vmax, params_of(params))
    return float(limit), bool(np.isfinite(limit))


@given(
    x=st.floats(0.8, 2.8),
    side=st.sampled_from([-1.0, 1.0]),
    lateral_m=st.floats(0.7, 2.5),
    speed_m_s=st.floats(0.2, 1.5),
    slant=st.floats(-0.5, 0.5),
)
def test_a_yielding_robot_lets_the_crossing_obstacle_pass_clear_of_the_zone(
    x, side, lateral_m, speed_m_s, slant
):
    """Yielding means: at V_max the zone would be entered within the horizon, at the yield speed not,
    and no faster speed below V_max stays clear (the largest safe speed, to bisection accuracy)."""
    obstacle = (x, side * lateral_m)
    velocity = (slant * speed_m_s, -side * speed_m_s)
    limit, yielded = yield_one(obstacle, velocity)
    zone = 0.22 + 0.3 + 0.1
    if not yielded:
        assert limit == np.inf
        return
    assert closest_within_horizon(1.6, obstacle, velocity) < zone
    assert 0.01 <= limit < 1.6
    if limit == 0.01:  # the crawl eq. (8) needs: standing still is safe, the crawl costs < 2 cm of margin
        assert closest_within_horizon(0.0, obstacle, velocity) >= zone - 1e-6
        assert closest_within_horizon(limit, obstacle, velocity) >= zone - 0.01 * 2.0
        return
    assert closest_within_horizon(limit, obstacle, velocity) >= zone - 1e-3
    faster = min(limit + 1e-3, 1.6)
    assert closest_within_horizon(faster, obstacle, velocity) < zone + 1e-3


def test_only_obstacles_crossing_the_line_of_travel_are_yielded_to():
    assert yield_one((2.0, 1.5), (0.0, -0.8))[1]  # from the left, timed to meet the robot
    assert not yield_one((2.0, 1.5), (0.0, -0.8), params=SchemaParams(yield_to_crossing=True, horizon_s=0.5))[
        1
    ]
    assert not yield_one((3.0, 0.1), (-0.6, 0.0))[1]  # head-on: no speed avoids it
    assert not yield_one((1.0, 0.1), (0.3, 0.0))[1]  # overtaking: left to the dodge
    assert not yield_one((1.5, 0.0), (0.0, 0.0))[1]  # standing still: avoided, not waited for
    assert not yield_one((4.0, 3.2), (0.0, -1.6))[1]  # beyond the dodge range
    assert not yield_one((0.5, 0.3), (0.0, -0.5))[1]  # already inside the zone: the schemas push out
    assert not yield_one((1.0, 2.5), (0.0, -0.5))[1]  # passes ahead of a robot at full speed
