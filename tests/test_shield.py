"""The shield's rules (fingerdrive.online.shield) on one robot at the origin: the wheel ramp, the gaps to
the discs and their credit, the static clearance and its floor, the robots, the turn time and the
two-phase escape. The scenarios and numbers are those of the NumPy shield's tests (before 4a91edc)."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fingerdrive.online import layout
from fingerdrive.online import shield as sh_mod
from fingerdrive.online.plant import py_wheel_coupling
from fingerdrive.online.shield_params import ShieldParams
from fingerdrive.world.dynamics import ControllerParams, PlantState, drive_wheels
from fingerdrive.world.robot import PRESETS, RobotArrays

# The shield's knobs as shipped, and the engine's parameter vector with them.
SHIELD = ShieldParams()
GRID, STEP_S, ESCAPE_SWITCH_STEPS = SHIELD.grid, SHIELD.step_s, SHIELD.escape_switch_steps
ESCAPE_BLOCKS, ESCAPE_FLEET_BLOCKS = SHIELD.escape_blocks, SHIELD.escape_fleet_blocks
_STATIC_CLEARANCE_M, _STATIC_FLOOR_M = SHIELD.static_clearance_m, SHIELD.static_floor_m
PAR = layout.param_vector(SHIELD.engine_values())
# Scores closer than this are a tie (online.shield's SHIELD_TIE).
_TIE = 1e-9

# The Pioneer 2-DXE (Table I): radius, V_max, track, a_max lateral, tangential. The shield's logic is
# tested with the wheels ramping on their own at ACCEL (``ramp``: no coupling).
RADIUS, VMAX, TRACK, LATERAL, ACCEL = 0.22, 1.6, 0.4, 3.0, 2.0
COUPLING = 0.0
MARGIN = 0.1
DT = 0.005
STEPS = 40  # the 2 s horizon


def make_shield(
    discs=(), statics=(), circles=None, bounds=(-100.0, -100.0, 100.0, 100.0), wheels=(0.0, 0.0), heading=0.0,
    viable=-math.inf,
):  # fmt: skip
    """A ShieldScratch whose Shield is a robot at the origin: ``discs`` rows ``(x, y, vx, vy, r)``,
    ``statics`` columns ``(surface_x, surface_y, distance)``, the first of them the ``circles``
    ``(x, y, r)``, the static clearance kept as the tick keeps it (the least of the present distance
    and the rim + clearance). The scratch's Shields share its arrays, as in the engine."""
    discs = [tuple(d) for d in discs]
    statics = [tuple(s) for s in statics]
    circles = [] if circles is None else [tuple(c) for c in circles]
    sc = sh_mod.ShieldScratch(len(discs), 0, len(statics), len(circles), PAR)
    d, unit, dist, allowed, circ = (
        np.asarray(a) for a in (sc.discs, sc.unit, sc.dist, sc.allowed, sc.circles)
    )
    d[: 5 * len(discs)] = np.array(discs, dtype=float).reshape(-1)
    kept = 0
    for m, (sx, sy, distance) in enumerate(statics):
        allow = min(distance, RADIUS + _STATIC_CLEARANCE_M)
        if m < len(circles):
            circ[4 * m : 4 * m + 4] = (*circles[m], allow)
            continue
        norm = math.hypot(sx, sy)
        flip = -1.0 if distance < 0 else 1.0
        unit[2 * kept : 2 * kept + 2] = (flip * -sx / norm, flip * -sy / norm)
        dist[kept] = distance
        allowed[kept] = allow
        kept += 1
    s = sc.sh
    s.px = s.py = 0.0
    s.psi = heading
    s.wheel_r, s.wheel_l = wheels
    s.radius, s.track, s.accel, s.coupling = RADIUS, TRACK, ACCEL, COUPLING
    s.steps = STEPS
    s.viable = viable
    s.n_discs = len(discs)
    s.n_statics = kept
    s.n_circles = len(circles)
    s.wx0, s.wy0, s.wx1, s.wy1 = bounds
    clear = RADIUS + _STATIC_CLEARANCE_M
    s.edge_left, s.edge_bottom = min(-bounds[0], clear), min(-bounds[1], clear)
    s.edge_right, s.edge_top = min(bounds[2], clear), min(bounds[3], clear)
    return sc


def one(command, **kwargs):
    """``shield_of`` without the plan."""
    out, acted, _ = shield_of(command, **kwargs)
    return out, acted


def shield_of(
    command, *, wheels=(0.0, 0.0), heading=0.0, discs=(), robots=(), fleeing=(), statics=(),
    bounds=(-100.0, -100.0, 100.0, 100.0), previous=None, plan=(0.0, 0.0, 0.0, 0.0), circles=None, turn_s=0.0,
):  # fmt: skip
    """A robot at the origin; ``discs``, ``robots`` and ``fleeing`` robots (the shield steered them last
    tick) as ``(x, y, vx, vy, r)``, ``statics`` as ``(surface_x, surface_y, distance)``, the first of
    them the ``circles`` ``(x, y, r)``. The discs' zones are widened by ``turn_s`` times their speed.
    As :func:`shield_robot` gates it: the discs and the fleeing robots make the shield act on a gap
    below the margin, the other robots (beyond range_m left out) on a contact; then the shield looks at
    the statics and the edge too. Returns the command, whether the shield acted and the plan."""
    range_m = 3.0
    rows = [(x, y, vx, vy, r + turn_s * math.hypot(vx, vy)) for x, y, vx, vy, r in discs]
    rows += [row for row in fleeing if math.hypot(row[0], row[1]) <= range_m]
    nd = len(rows)
    rows += [row for row in robots if math.hypot(row[0], row[1]) <= range_m]
    sc = make_shield(rows, statics, circles, bounds, wheels, heading)
    s = sc.sh
    threat = nd > 0 and sh_mod.py_shield_path2(s, *command, STEPS, *command, nd, False)[0] < MARGIN
    if not threat and len(rows) > nd:
        others = make_shield(rows[nd:], (), None, bounds, wheels, heading).sh
        threat = sh_mod.py_shield_path2(others, *command, STEPS, *command, len(rows) - nd, False)[0] < 0.0
    if not threat:
        return tuple(command), False, tuple(plan)
    s.viable = MARGIN
    state = np.zeros(layout.S_COUNT)
    if previous is not None:
        state[layout.S_LAST_R], state[layout.S_LAST_L] = previous
    state[layout.S_PLAN_R : layout.S_PLAN_R + 4] = plan
    budget = sh_mod.EscapeBudget(ESCAPE_FLEET_BLOCKS, ESCAPE_FLEET_BLOCKS)
    acted, vr, vl = sh_mod.py_shield_one(
        s, command[0], command[1], VMAX, LATERAL, MARGIN, previous is not None, state, 0, DT, budget, sc
    )
    return (vr, vl), bool(acted), tuple(state[layout.S_PLAN_R : layout.S_PLAN_R + 4])


def candidate_wheels(vmax=VMAX, track=TRACK, lateral=LATERAL):
    """The grid of wheel pairs the shield tries (after the command), as :func:`shield_one` builds it."""
    sc = make_shield()
    s = sc.sh
    s.track = track
    state = np.zeros(layout.S_COUNT)
    sh_mod.py_shield_one(
        s, 0.0, 0.0, vmax, lateral, MARGIN, False, state, 0, DT, sh_mod.EscapeBudget(0, 0), sc
    )
    return np.asarray(sc.cand)[2:].reshape(GRID * GRID, 2).copy()


def path_of(command, wheels=(0.0, 0.0), heading=0.0, steps=STEPS, switch_steps=None, second=None):
    s = make_shield(wheels=wheels, heading=heading).sh
    s.steps = steps
    second = command if second is None else second
    return np.array(sh_mod.py_predict(s, *command, steps if switch_steps is None else switch_steps, *second))


def least_gap(command, disc, wheels=(0.0, 0.0), viable_m=None):
    """The least gap + later term the shield sees along the path of ``command`` (with ``viable_m``, as
    it judges the pairs it may take)."""
    s = make_shield([disc], wheels=wheels, viable=-math.inf if viable_m is None else viable_m).sh
    return sh_mod.py_shield_path2(s, *command, STEPS, *command, 1, False)[0]


def intrusion_of(command, statics, circles=None, wheels=(0.0, 0.0), near_floor=False):
    """How far the path of ``command`` comes nearer than allowed to the statics, m (to the floor)."""
    s = make_shield((), statics, circles, wheels=wheels).sh
    return sh_mod.py_shield_path2(s, *command, STEPS, *command, 0, True)[2 if near_floor else 1] * _TIE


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
    robots = RobotArrays.stack([PRESETS["pioneer-2dxe"]]).matrix().reshape(-1)
    scale = robots[layout.R_WHEEL] * robots[layout.R_UMAX]
    a, b = (scale * x for x in py_wheel_coupling(robots, 0))
    assert float(a + b) == pytest.approx(5.714, abs=1e-3), "both wheels speeding up"
    assert float(a - b) == pytest.approx(2.116, abs=1e-3), "the wheels parting: turning on the spot"
    assert float(a - b * b / a) == pytest.approx(3.089, abs=1e-3), "one wheel, the other held"
    # The ramp the shield uses: one wheel driven, the other held where it is.
    assert sh_mod.py_ramp_at(0.0, 0.0, 1.0, 0.0, a, b, [0.01]) == [
        pytest.approx((0.01 * (a - b * b / a), 0.0))
    ]
    assert robots[layout.R_ACCEL] == 2.0, "ramp: max_accel_m_s2 on its own"


def test_the_torque_ramp_predicts_where_the_simulated_pioneer_goes():
    """Twelve robots driven by the simulator's PD (Table I), each settled at one wheel pair and then
    given another for 2 s: the coupled torque ramp predicts their paths within 3 cm; the ramp at
    max_accel_m_s2 for each wheel on its own is off by decimetres."""
    n = 12
    rng = np.random.default_rng(7)
    robots = RobotArrays.stack([PRESETS["pioneer-2dxe"]] * n)
    row = robots.matrix().reshape(n, -1)[0]
    start = rng.uniform(-0.8, 0.8, (n, 2)) * VMAX
    command = candidate_wheels()[rng.integers(0, GRID * GRID, n)]
    plant = PlantState.at_rest(np.zeros((n, 3)))
    controller = ControllerParams()
    ref, prev = np.zeros((n, 2)), np.zeros((n, 2))

    def drive(wheels, ticks):
        out = []
        for _ in range(ticks):
            drive_wheels(plant, robots, controller, ref, prev, wheels[:, 0].copy(), wheels[:, 1].copy(), DT)
            out.append(plant.positions_m())
        return np.array(out)

    drive(start, 400)
    position, heading = plant.positions_m(), plant.heading_rad.copy()
    wheels = np.column_stack(plant.wheel_speeds_m_s(robots))
    driven = drive(command, 400)[9::10]
    scale = row[layout.R_WHEEL] * row[layout.R_UMAX]
    torque = tuple(scale * x for x in py_wheel_coupling(row, 0))

    def error(accel, coupling):
        worst = 0.0
        for i in range(n):
            s = make_shield(wheels=tuple(wheels[i]), heading=heading[i]).sh
            s.px, s.py = position[i]
            s.track, s.accel, s.coupling = row[layout.R_TRACK], accel, coupling
            path = np.array(sh_mod.py_predict(s, *command[i], STEPS, *command[i]))
            worst = max(worst, float(np.hypot(*(path - driven[:, i]).T).max()))
        return worst

    assert error(*torque) < 0.03
    assert error(row[layout.R_ACCEL], 0.0) > 0.3


@given(
    st.floats(0.1, 3.0),
    st.floats(0.2, 1.0),
    st.floats(0.5, 5.0),
)
def test_candidates_keep_to_the_wheel_and_centrifugal_limits(vmax, track, lateral):
    pairs = candidate_wheels(vmax, track, lateral)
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
    candidates = candidate_wheels()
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
    candidates = candidate_wheels()
    intrusion = np.array([intrusion_of(c, [circle], wheels=wheels) for c in [*candidates, out]])
    assert intrusion[:-1].min() > 0.0, "every pair closes in"
    assert intrusion[-1] == pytest.approx(intrusion[:-1].min(), abs=1e-9)


def test_a_choice_is_kept_while_it_stays_clear():
    disc = (1.28, -0.96, 0.0, 0.8, 0.3)
    first, _ = one((1.6, 1.6), discs=[disc])
    # The clear pair next nearest the command, chosen last tick, is kept.
    clear = [c for c in candidate_wheels() if least_gap(c, disc) >= MARGIN and not np.allclose(c, first)]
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
    candidates = candidate_wheels()
    if any(least_gap(c, disc) >= MARGIN for c in candidates):
        assert least_gap(out, disc) >= MARGIN


# A circle 0.08 m behind the robot's rim (centre, radius) and its column (surface, distance), and a disc
# 1.4 m ahead coming head-on at 0.8 m/s.
_BEHIND = (-0.6, 0.0, 0.3)
_BEHIND_COLUMN = (-0.3, 0.0, 0.3)
_HEAD_ON = (1.4, 0.0, -0.8, 0.0, 0.3)


def escape_gap(first, switch_steps, second, disc=_HEAD_ON, clearance_m=_STATIC_CLEARANCE_M):
    """The least gap + later term of the two-phase manoeuvre to ``disc``, and its static intrusion
    (nearer than ``clearance_m``: the clearance or the floor)."""
    assert clearance_m in (_STATIC_CLEARANCE_M, _STATIC_FLOOR_M)
    s = make_shield([disc], [_BEHIND_COLUMN], [_BEHIND]).sh
    gap, intrusion, near_floor = sh_mod.py_shield_path2(s, *first, switch_steps, *second, 1, True)
    return float(gap), (intrusion if clearance_m == _STATIC_CLEARANCE_M else near_floor) * _TIE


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
    singles = candidate_wheels()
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
    singles = candidate_wheels()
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
    singles = candidate_wheels()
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
    surface = centre * (1.0 - 0.32 / 0.6)
    column = (*surface, 0.28)
    assert intrusion_of((1.0, 1.0), [column]) > 0.01
    assert intrusion_of((1.0, 1.0), [column], circles=[(*centre, 0.32)]) == 0.0
