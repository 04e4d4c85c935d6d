import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fingerdrive.dynamics import ControllerParams, PlantState, dynamic_step, wheel_pd
from fingerdrive.robot import preset
from fingerdrive.shield import (
    _STATIC_CLEARANCE_M,
    _STATIC_FLOOR_M,
    ESCAPE_BLOCKS,
    ESCAPE_SWITCH_STEPS,
    GRID,
    STEP_S,
    _centrifugal,
    _disc_gaps,
    _intrusion,
    candidate_wheels,
    predict,
    shield,
    wheel_accelerations,
)

# The Pioneer 2-DXE (Table I): radius, V_max, track, a_max lateral, tangential. The shield's logic is
# tested with the wheels ramping on their own at ACCEL (``ramp``: no coupling).
RADIUS, VMAX, TRACK, LATERAL, ACCEL = 0.22, 1.6, 0.4, 3.0, 2.0
COUPLING = 0.0
MARGIN = 0.1
DT = 0.005


def one(command, **kwargs):
    """``shield_of`` without the plan."""
    out, acted, _ = shield_of(command, **kwargs)
    return out, acted


def shield_of(
    command,
    *,
    wheels=(0.0, 0.0),
    heading=0.0,
    discs=(),
    robots=(),
    fleeing=(),
    statics=(),
    bounds=(-100.0, -100.0, 100.0, 100.0),
    previous=None,
    plan=(0.0, 0.0, 0.0, 0.0),
    circles=None,
    turn_s=0.0,
):
    """A robot at the origin; ``discs``, ``robots`` and ``fleeing`` robots (the shield steered them last
    tick) as ``(x, y, vx, vy, r)``, ``statics`` as ``(surface_x, surface_y, distance)``, the first of
    them the ``circles`` ``(x, y, r)``. The discs' zones are not widened unless ``turn_s`` says so.
    Returns the command, whether the shield acted and the plan."""
    rows = list(discs) + list(robots) + list(fleeing)
    d = np.array(rows, dtype=float).reshape(1, -1, 5)
    s = np.array(statics, dtype=float).reshape(1, -1, 3)
    out, acted, plan_out = shield(
        np.zeros((1, 2)),
        np.array([heading]),
        np.array([wheels], dtype=float),
        np.array([command], dtype=float),
        np.array([RADIUS]),
        np.array([VMAX]),
        np.array([TRACK]),
        np.array([LATERAL]),
        np.array([ACCEL]),
        np.array([COUPLING]),
        d[..., :2],
        d[..., 2:4],
        d[..., 4],
        np.array([False] * len(discs) + [True] * (len(robots) + len(fleeing)), dtype=bool),
        np.array([False] * (len(discs) + len(robots)) + [True] * len(fleeing), dtype=bool),
        s[..., :2],
        s[..., 2],
        np.array(bounds),
        np.zeros((1, 2)) if previous is None else np.array([previous], dtype=float),
        np.array([previous is not None]),
        np.array([plan], dtype=float),
        horizon_s=2.0,
        margin_m=MARGIN,
        range_m=3.0,
        dt_s=DT,
        turn_s=turn_s,
        circles_m=None if circles is None else np.array(circles, dtype=float).reshape(-1, 3),
    )
    return out[0], bool(acted[0]), plan_out[0]


def path_of(command, wheels=(0.0, 0.0), heading=0.0, steps=40):
    return predict(
        np.zeros((1, 2)),
        np.array([heading]),
        np.array([wheels], dtype=float),
        np.array([[command]], dtype=float),
        np.array([TRACK]),
        np.array([ACCEL]),
        np.array([COUPLING]),
        steps,
    )[0, 0]


def least_gap(command, disc, wheels=(0.0, 0.0), viable_m=None):
    """The least gap + later term the shield sees along the path of ``command`` (with ``viable_m``, as
    it judges the pairs it may take: see ``_disc_gaps``)."""
    path = path_of(command, wheels)[None, None]
    d = np.array([disc], dtype=float).reshape(1, 1, 5)
    return float(_disc_gaps(path, np.array([RADIUS]), d[..., :2], d[..., 2:4], d[..., 4], viable_m)[0, 0])


def test_a_pair_that_ends_the_horizon_closing_on_a_disc_inside_the_margin_is_not_clear():
    """Seed 1080 of the safety bench: a robot crept towards a disc for 2 s, every pair clear by the
    credit for later gaps, until no pair was and it was caught. A disc comes head-on at 0.5 m/s, 0.3 m
    off: backing at 0.4 m/s, the nearest pair to the zero command that the credit passes (the gap
    closes at 0.1 m/s), ends the horizon 6 cm from the disc and still closing. The shield takes a pair
    that backs out of the disc's lane instead, clear at the end as throughout."""
    disc = (RADIUS + 0.3 + 0.3, 0.0, -0.5, 0.0, 0.3)
    creeping = (-0.4, -0.4)
    assert least_gap(creeping, disc) >= MARGIN, "clear by the credit"
    assert least_gap(creeping, disc, viable_m=MARGIN) < MARGIN
    out, acted = one((0.0, 0.0), discs=[disc])
    assert acted
    assert tuple(out) != creeping
    assert least_gap(tuple(out), disc, viable_m=MARGIN) >= MARGIN
    assert abs(out[0] - out[1]) > 0.0, "turning out of the lane"


def test_the_wheels_ramp_to_the_command_at_the_robots_acceleration():
    path = path_of((1.0, 1.0))
    # 0.5 s of ramp at 2 m/s^2 (0.25 m), then 1.5 s at 1 m/s.
    assert path[9, 0] == pytest.approx(0.5 * ACCEL * (10 * STEP_S) ** 2)
    assert path[-1, 0] == pytest.approx(0.25 + 1.5)
    assert np.abs(path[:, 1]).max() == 0.0
    spin = path_of((1.0, -1.0))
    assert np.abs(spin).max() < 1e-12, "turning on the spot stays on the spot"


def test_the_pioneers_wheels_ramp_as_fast_as_its_torque_bound_drives_them_through_the_body():
    a, b = wheel_accelerations(preset("pioneer-2dxe"), "torque")
    assert float(a + b) == pytest.approx(5.714, abs=1e-3), "both wheels speeding up"
    assert float(a - b) == pytest.approx(2.116, abs=1e-3), "the wheels parting: turning on the spot"
    assert float(a - b * b / a) == pytest.approx(3.089, abs=1e-3), "one wheel, the other held"
    assert wheel_accelerations(preset("pioneer-2dxe"), "ramp") == (2.0, 0.0)


def test_the_torque_ramp_predicts_where_the_simulated_pioneer_goes():
    """Twelve robots driven by the simulator's PD (Table I), each settled at one wheel pair and then
    given another for 2 s: the coupled torque ramp predicts their paths within 3 cm; the ramp at
    max_accel_m_s2 for each wheel on its own is off by decimetres."""
    robot = preset("pioneer-2dxe")
    rng = np.random.default_rng(7)
    n = 12
    start = rng.uniform(-0.8, 0.8, (n, 2)) * VMAX
    levels = np.linspace(-1.0, 1.0, GRID) * VMAX
    command = _centrifugal(
        rng.choice(levels, (n, 1, 2)), np.full(n, robot.track_m), np.full(n, robot.max_lateral_accel_m_s2)
    )[:, 0]
    plant = PlantState.at_rest(np.zeros((n, 3)))
    controller = ControllerParams()
    ref, prev = np.zeros((n, 2)), np.zeros((n, 2))

    def drive(wheels, ticks):
        out = []
        for _ in range(ticks):
            tau = wheel_pd(plant, robot, controller, ref, prev, wheels[:, 0], wheels[:, 1], DT)
            dynamic_step(plant, *tau, DT, robot, controller)
            out.append(plant.positions_m())
        return np.array(out)

    drive(start, 400)
    position, heading = plant.positions_m(), plant.heading_rad.copy()
    wheels = np.column_stack(plant.wheel_speeds_m_s(robot))
    driven = drive(command, 400)[9::10].transpose(1, 0, 2)

    def error(response):
        accel, coupling = wheel_accelerations(robot, response)
        path = predict(
            position,
            heading,
            wheels,
            command[:, None],
            np.full(n, robot.track_m),
            np.full(n, accel),
            np.full(n, coupling),
            40,
        )[:, 0]
        return np.hypot(*(path - driven).transpose(2, 0, 1)).max()

    assert error("torque") < 0.03
    assert error("ramp") > 0.3


@given(
    st.floats(0.1, 3.0),
    st.floats(0.2, 1.0),
    st.floats(0.5, 5.0),
)
def test_candidates_keep_to_the_wheel_and_centrifugal_limits(vmax, track, lateral):
    pairs = candidate_wheels(np.array([vmax]), np.array([track]), np.array([lateral]))[0]
    assert pairs.shape == (GRID * GRID, 2)
    assert np.abs(pairs).max() <= vmax * (1 + 1e-12)
    v = 0.5 * (pairs[:, 0] + pairs[:, 1])
    w = (pairs[:, 0] - pairs[:, 1]) / track
    assert np.abs(v * w).max() <= lateral * (1 + 1e-9)
    assert [0.0, 0.0] in pairs.tolist(), "standing still is always a candidate"


def test_a_command_with_nothing_in_its_way_is_left_alone():
    assert one((1.2, 1.0)) == (pytest.approx([1.2, 1.0]), False)
    far_disc = (0.0, 5.0, 1.0, 0.0, 0.3)  # passes 5 m to the side
    assert one((1.2, 1.2), discs=[far_disc]) == (pytest.approx([1.2, 1.2]), False)
    # Robots that come near but not into contact do not make it act: they keep clear by themselves.
    passing = (2.0, 0.5, -1.0, 0.0, 0.22)  # 0.5 m to the side, the gap 0.06 m as it passes
    assert one((1.2, 1.2), robots=[passing]) == (pytest.approx([1.2, 1.2]), False)


def test_a_command_predicted_to_end_in_contact_with_another_robot_is_replaced():
    """Fresh seed 484 of the safety bench: the schemas' keeping clear of robots failed, and a robot
    drove at 0.26 m/s into another, nearly stopped (0.6 cm deep). A command that the prediction says
    ends in contact makes the shield act, and the pair it takes keeps the other robot out of the zone."""
    standing = (0.8, 0.0, 0.0, 0.0, 0.22)
    command = (0.3, 0.3)
    assert least_gap(command, standing, wheels=command) < 0.0
    out, acted = one(command, wheels=command, robots=[standing])
    assert acted
    assert least_gap(out, standing, wheels=command) >= MARGIN
    # Farther ahead: within the zone by the shield's reckoning (a gap t seconds ahead counts 0.1 t m
    # more) but not in contact: a disc there makes it act, a robot does not.
    ahead = (0.9, 0.0, 0.0, 0.0, 0.22)
    assert 0.0 < least_gap(command, ahead, wheels=command) < MARGIN
    assert one(command, wheels=command, robots=[ahead]) == (pytest.approx(command), False)
    assert one(command, wheels=command, discs=[ahead])[1]


def test_a_robot_fleeing_a_disc_is_made_way_for_like_a_disc():
    # Another robot backing at the one at rest (a gap of 0.26 m closing at 0.2 m/s, within the zone
    # but not in contact after 2 s): one the shield steered last tick is fleeing a disc and will not
    # keep clear, so it is made way for; one driving its own route keeps clear by itself, and one
    # beyond range_m is not looked at.
    coming = (0.7, 0.0, -0.2, 0.0, 0.22)
    assert one((0.0, 0.0), robots=[coming]) == (pytest.approx([0.0, 0.0]), False)
    out, acted = one((0.0, 0.0), fleeing=[coming])
    assert acted and not np.allclose(out, 0.0)
    assert least_gap(out, coming) >= MARGIN
    far = (3.5, 0.0, -1.6, 0.0, 0.22)
    assert one((0.0, 0.0), fleeing=[far]) == (pytest.approx([0.0, 0.0]), False)


def test_a_disc_is_kept_out_by_as_far_again_as_it_moves_in_the_turn_time():
    """Seeds 256 and 303 of the safety bench: a robot driving beside a disc's lane, 1-2 cm beyond the
    margin, was caught when the blind disc turned onto it at its waypoint, and from the turn no
    manoeuvre kept clear. With ``turn_s`` the disc is kept out by as far again as it moves in that
    time: here 0.12 m at 0.8 m/s, which a disc passing the robot at rest 0.1 m beyond the margin
    (by the shield's reckoning) is not."""
    passing = (-0.8, 0.62, 0.8, 0.0, 0.3)
    assert MARGIN < least_gap((0.0, 0.0), passing) < MARGIN + 0.15 * 0.8
    assert one((0.0, 0.0), discs=[passing]) == (pytest.approx([0.0, 0.0]), False)
    out, acted = one((0.0, 0.0), discs=[passing], turn_s=0.15)
    assert acted
    assert least_gap(out, passing) >= MARGIN + 0.15 * 0.8
    # A robot, even one fleeing a disc, is not widened: it does not turn blindly. Nor is a disc at rest.
    assert one((0.0, 0.0), fleeing=[passing], turn_s=0.15) == (pytest.approx([0.0, 0.0]), False)
    standing = (0.0, 0.62, 0.0, 0.0, 0.3)
    assert least_gap((0.0, 0.0), standing) < MARGIN + 0.15 * 0.8
    assert one((0.0, 0.0), discs=[standing], turn_s=0.15) == (pytest.approx([0.0, 0.0]), False)


def test_a_disc_crossing_ahead_gets_a_command_that_keeps_it_out_of_the_zone():
    disc = (1.28, -0.96, 0.0, 0.8, 0.3)  # where the robot at full speed is in 1.2 s, at 0.8 m/s
    command = (1.6, 1.6)
    assert least_gap(command, disc) < MARGIN
    out, acted = one(command, discs=[disc])
    assert acted and not np.allclose(out, command)
    assert least_gap(out, disc) >= MARGIN


def test_nothing_clear_gives_the_pair_that_keeps_the_disc_farthest_off():
    # A disc on top of the robot's path, almost touching it: no pair keeps it out of the zone.
    disc = (0.56, 0.0, -0.8, 0.0, 0.3)
    out, acted = one((0.5, 0.5), discs=[disc])
    assert acted
    candidates = candidate_wheels(np.array([VMAX]), np.array([TRACK]), np.array([LATERAL]))[0]
    best = max(least_gap(c, disc) for c in candidates)
    assert best < MARGIN
    assert least_gap(out, disc) == pytest.approx(best)
    assert out[0] + out[1] < 0.0, "it backs away"


def test_the_shield_does_not_escape_into_a_wall_or_a_static_obstacle():
    disc = (1.2, 0.0, -0.8, 0.0, 0.3)  # head-on
    free, _ = one((1.0, 1.0), discs=[disc])
    # The same with the workspace edge 0.35 m behind the robot and a circle's surface 0.4 m to each side.
    walled, acted = one(
        (1.0, 1.0),
        discs=[disc],
        bounds=(-0.35, -100.0, 100.0, 100.0),
        statics=[(0.0, 0.4, 0.4), (0.0, -0.4, 0.4)],
    )
    assert acted and not np.allclose(walled, free)
    path = path_of(walled)
    assert path[:, 0].min() >= -0.35 + RADIUS + 0.05 - 1e-9
    assert np.abs(path[:, 1]).max() <= 0.4 - RADIUS - 0.05 + 1e-9


def test_where_every_pair_closes_in_on_a_circle_the_one_that_closes_in_least_is_taken():
    """Backing at 0.8 m/s with a circle's surface 0.28 m behind it, the robot cannot stop before its
    allowed 0.27 m; its command drives it at a disc coming head-on, and backing on would escape the disc
    (seed 264 of the safety bench, where a robot backed into the circle)."""
    wheels = (-0.8, -0.8)
    circle = (-0.28, 0.0, 0.28)
    disc = (1.0, 0.0, -0.8, 0.0, 0.3)
    out, acted = one((0.5, 0.5), wheels=wheels, discs=[disc], statics=[circle])
    assert acted
    candidates = candidate_wheels(np.array([VMAX]), np.array([TRACK]), np.array([LATERAL]))[0]
    paths = predict(
        np.zeros((1, 2)),
        np.zeros(1),
        np.array([wheels]),
        np.vstack([candidates, out])[None],
        np.array([TRACK]),
        np.array([ACCEL]),
        np.array([COUPLING]),
        40,
    )
    intrusion = _intrusion(
        np.zeros((1, 2)),
        paths,
        np.array([RADIUS]),
        np.array([[circle[:2]]]),
        np.array([[circle[2]]]),
        None,
        None,
    )[0]
    assert intrusion[:-1].min() > 0.0, "every pair closes in"
    assert intrusion[-1] == pytest.approx(intrusion[:-1].min(), abs=1e-9)


def test_a_choice_is_kept_while_it_stays_clear():
    disc = (1.28, -0.96, 0.0, 0.8, 0.3)
    first, _ = one((1.6, 1.6), discs=[disc])
    # The clear pair next nearest the command, chosen last tick, is kept.
    clear = [
        c
        for c in candidate_wheels(np.array([VMAX]), np.array([TRACK]), np.array([LATERAL]))[0]
        if least_gap(c, disc) >= MARGIN and not np.allclose(c, first)
    ]
    runner_up = min(clear, key=lambda c: float(np.sum((c - 1.6) ** 2)))
    kept, _ = one((1.6, 1.6), discs=[disc], previous=runner_up)
    assert kept == pytest.approx(runner_up)
    assert one((1.6, 1.6), discs=[disc], previous=first)[0] == pytest.approx(first)


@given(
    st.floats(-np.pi, np.pi),
    st.floats(0.5, 3.0),
    st.floats(-np.pi, np.pi),
    st.floats(0.2, 0.8),
    st.floats(-1.6, 1.6),
    st.floats(-1.6, 1.6),
    st.sampled_from([0.0, 0.15]),
)
def test_the_shield_keeps_a_disc_out_whenever_some_pair_can(
    bearing, distance, heading, speed, right, left, turn_s
):
    """Whatever the command: if it keeps the disc out it is kept, else the pair chosen keeps the disc out
    whenever any candidate does, and always lies within the wheel limits; with ``turn_s``, out of the
    zone widened by as far as the disc moves in that time."""
    start = (distance * np.cos(bearing), distance * np.sin(bearing))
    velocity = (speed * np.cos(heading), speed * np.sin(heading))
    out, acted = one((right, left), discs=[(*start, *velocity, 0.3)], turn_s=turn_s)
    disc = (*start, *velocity, 0.3 + turn_s * speed)
    assert np.abs(out).max() <= VMAX + 1e-12
    if least_gap((right, left), disc) >= MARGIN:
        assert not acted and out == pytest.approx([right, left])
        return
    assert acted
    candidates = candidate_wheels(np.array([VMAX]), np.array([TRACK]), np.array([LATERAL]))[0]
    if any(least_gap(c, disc) >= MARGIN for c in candidates):
        assert least_gap(out, disc) >= MARGIN


# A circle 0.08 m behind the robot's rim (centre, radius) and its column (surface, distance), and a disc
# 1.4 m ahead coming head-on at 0.8 m/s.
_BEHIND = (-0.6, 0.0, 0.3)
_BEHIND_COLUMN = (-0.3, 0.0, 0.3)
_HEAD_ON = (1.4, 0.0, -0.8, 0.0, 0.3)


def escape_gap(first, switch_steps, second, disc=_HEAD_ON, clearance_m=_STATIC_CLEARANCE_M):
    """The least gap + later term of the two-phase manoeuvre to ``disc``, and its static intrusion
    (nearer than ``clearance_m``)."""
    path = predict(
        np.zeros((1, 2)),
        np.zeros(1),
        np.zeros((1, 2)),
        np.array([[first]], dtype=float),
        np.array([TRACK]),
        np.array([ACCEL]),
        np.array([COUPLING]),
        40,
        np.array([switch_steps]),
        np.array([[second]], dtype=float),
    )
    d = np.array([disc]).reshape(1, 1, 5)
    gap = _disc_gaps(path, np.array([RADIUS]), d[..., :2], d[..., 2:4], d[..., 4])[0, 0]
    circle = np.array([_BEHIND])
    column = np.array([[_BEHIND_COLUMN]])
    intrusion = _intrusion(
        np.zeros((1, 2)), path, np.array([RADIUS]), column[..., :2], column[..., 2], None, circle, clearance_m
    )
    return float(gap), float(intrusion[0, 0])


def against_the_circle(disc, previous, plan):
    """``shield_of`` for a robot at rest backed against ``_BEHIND``, with ``disc`` coming at it."""
    return shield_of(
        (0.0, 0.0), discs=[disc], statics=[_BEHIND_COLUMN], circles=[_BEHIND], previous=previous, plan=plan
    )


def switch_steps_of(plan):
    """The steps left on an escape's first pair when it was taken, one tick before ``plan``."""
    return round((plan[2] + DT) / STEP_S)


def escape_is_clear(first, switch_steps, second):
    """Whether the two-phase manoeuvre keeps the head-on disc out and closes in on no static obstacle."""
    gap, intrusion = escape_gap(first, switch_steps, second)
    return gap >= MARGIN and intrusion == 0.0


def test_a_robot_that_no_single_pair_gets_clear_turns_then_drives_out():
    """Backed against a circle with a disc coming head-on, no wheel pair held throughout keeps the disc
    out (seed 55 of the safety bench, where the robot spun on the spot until it was hit): the shield
    turns the robot, then drives it out of the disc's lane, and keeps to that plan."""
    singles = candidate_wheels(np.array([VMAX]), np.array([TRACK]), np.array([LATERAL]))[0]
    assert not any(escape_is_clear(c, 40, c) for c in singles), "no single pair escapes"
    # The search goes a few blocks a tick (the robot, as if it stood still meanwhile); until it finds a
    # good one it takes the manoeuvre that keeps the disc farthest off, and goes on searching.
    plan, previous, farthest = (0.0, 0.0, 0.0, 0.0), None, []
    for _ in range(5):
        out, acted, plan = against_the_circle(_HEAD_ON, previous, plan)
        assert acted
        previous = out
        if plan[2] > 0 and plan[3] == 0:
            break
        if plan[2] > 0:
            farthest.append(escape_gap(out, switch_steps_of(plan), plan[:2])[0])
    assert farthest, "a manoeuvre taken while the search goes on"
    assert farthest == sorted(farthest), "each one taken keeps the disc farther off"
    switch_steps = switch_steps_of(plan)
    assert switch_steps in ESCAPE_SWITCH_STEPS
    assert escape_is_clear(out, switch_steps, plan[:2])
    assert not np.allclose(out, plan[:2]), "two phases"
    # Next tick (from the same state, as if it had not moved yet) it keeps to the plan.
    again, acted, kept = against_the_circle(_HEAD_ON, out, plan)
    assert acted
    np.testing.assert_array_equal(again, out)
    np.testing.assert_allclose(kept, [plan[0], plan[1], plan[2] - DT, 0.0])


def test_without_a_way_out_the_search_goes_round_a_few_blocks_a_tick():
    """The disc 1.0 m ahead leaves no escape that keeps it out. Each tick searches ESCAPE_BLOCKS more
    (first pair, switch time) blocks, so that a tick keeps within its budget, and the whole search goes
    round in 26 ticks; meanwhile the manoeuvre that keeps the disc farthest off is taken, in two
    phases where they keep it farther off than the best single pair, which may come nearer the circle
    than the clearance, down to the floor."""
    disc = (1.0, 0.0, -0.8, 0.0, 0.3)
    singles = candidate_wheels(np.array([VMAX]), np.array([TRACK]), np.array([LATERAL]))[0]
    best_single = max(
        gap
        for gap, intrusion in (escape_gap(c, 40, c, disc, _STATIC_FLOOR_M) for c in singles)
        if intrusion == 0.0
    )
    blocks = (GRID * GRID + 1) * len(ESCAPE_SWITCH_STEPS)
    plan, previous, searched, taken = (0.0, 0.0, 0.0, 0.0), None, [], []
    for _ in range(-(-blocks // ESCAPE_BLOCKS)):
        out, acted, plan = against_the_circle(disc, previous, plan)
        assert acted
        searched.append(int(plan[3]))
        switch = switch_steps_of(plan) if plan[2] > 0 else 40
        second = plan[:2] if plan[2] > 0 else out
        floor = escape_gap(out, switch, second, disc, _STATIC_FLOOR_M)[1]
        taken.append((*escape_gap(out, switch, second, disc), floor, plan[2] > 0))
        previous = out
    # 1 + the blocks searched so far: 0 means no search under way.
    assert searched == [1 + b for b in (*range(ESCAPE_BLOCKS, blocks, ESCAPE_BLOCKS), blocks)]
    assert all(floor == 0.0 for *_, floor, _ in taken)
    assert all(intrusion == 0.0 for _, intrusion, _, two_phases in taken if two_phases)
    gaps = [gap for gap, *_ in taken]
    assert max(gaps) < MARGIN, "no escape"
    assert min(gaps) >= best_single - 1e-9
    # 20 cm nearer than the margin against 34 (seed 292 of the safety bench: 3 cm clear against a
    # 20 cm deep contact).
    assert max(gaps) > best_single + 0.1, "two phases keep it farther off than any single pair"


def test_without_a_clear_pair_the_farthest_off_may_come_nearer_a_circle_down_to_the_floor():
    """Fresh seed 808 of the safety bench: a blind disc turned onto a robot beside a circle, and the only
    ways clear passed 4 to 5 cm from the circle, nearer than the 5 cm the shield keeps (2.1 cm deep).
    Backed against a circle with a disc 1.0 m ahead coming head-on, no pair keeps the disc out but
    those that drive into the circle. The one taken keeps the disc farther off than any that keeps the
    clearance, coming nearer the circle than the clearance but not than the floor: the farthest off of
    all that keep the floor."""
    disc = (1.0, 0.0, -0.8, 0.0, 0.3)
    singles = candidate_wheels(np.array([VMAX]), np.array([TRACK]), np.array([LATERAL]))[0]
    judged = [(escape_gap(c, 40, c, disc), escape_gap(c, 40, c, disc, _STATIC_FLOOR_M)[1]) for c in singles]
    keeping_clearance = max(gap for (gap, intrusion), _ in judged if intrusion == 0.0)
    keeping_floor = max(gap for (gap, _), floor in judged if floor == 0.0)
    assert keeping_floor < MARGIN, "no pair that keeps off the circle keeps the disc out"
    out, acted, _ = against_the_circle(disc, None, (0.0, 0.0, 0.0, 0.0))
    assert acted
    gap, intrusion = escape_gap(out, 40, out, disc)
    assert intrusion > 0.0, "nearer the circle than the clearance"
    assert escape_gap(out, 40, out, disc, _STATIC_FLOOR_M)[1] == 0.0, "not than the floor"
    assert gap > keeping_clearance
    assert gap == pytest.approx(keeping_floor, abs=1e-9)


def test_a_path_past_a_circle_is_judged_by_its_true_distance():
    """A circle 85 degrees to the left, its rim 0.06 m from the robot's: driving straight on, the
    distance extended along the normal closes in (a lower bound), while the true distance never comes
    below the allowed 0.27 m (0.05 m from the rim)."""
    angle = np.radians(85.0)
    centre = 0.6 * np.array([np.cos(angle), np.sin(angle)])
    circle = np.array([[*centre, 0.32]])
    surface = centre * (1.0 - 0.32 / 0.6)
    path = path_of((1.0, 1.0))[None, None]
    columns = (np.zeros((1, 2)), path, np.array([RADIUS]), surface[None, None], np.array([[0.28]]), None)
    assert _intrusion(*columns, None)[0, 0] > 0.01
    assert _intrusion(*columns, circle)[0, 0] == 0.0
