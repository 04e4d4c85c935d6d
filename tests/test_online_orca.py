"""Robots meeting robots by ORCA (fingerdrive.online.orca): the half-plane of each pair, the nearest
allowed velocity, the least violation where nothing is allowed, compiled and interpreted alike; and two
robots driving at each other pass without chatter where dodging each other made them collide
(issue 24, item 2)."""

import importlib
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fingerdrive.online.schema_params import SchemaParams
from fingerdrive.online.tracker import DYNAMIC_TRACKING, Status
from fingerdrive.planning.mapping import Workspace
from fingerdrive.sim.fleet import Simulator
from fingerdrive.world.obstacles import MovingObstacle, World
from fingerdrive.world.robot import preset
from online_interpreted import interpreted

COMPILED = importlib.import_module("fingerdrive.online.orca")
INTERPRETED, _ = interpreted("orca")


def _allowed(lines, vx, vy, slack=1e-9):
    """Whether (vx, vy) lies on the left of (or on) every line."""
    return all(
        lines.dx[k] * (vy - lines.py[k]) - lines.dy[k] * (vx - lines.px[k]) >= -slack
        for k in range(lines.count)
    )


@pytest.mark.parametrize("orca", [COMPILED, INTERPRETED], ids=["compiled", "interpreted"])
def test_head_on_each_takes_half_and_both_keep_right(orca):
    a, b = orca.Lines(2), orca.Lines(2)
    # 3 m apart, each at 1 m/s towards the other; radii and margin 0.6 m, horizon 2 s.
    orca.add_robot(a, 3.0, 0.0, 2.0, 0.0, 0.6, 2.0, 0.005, 1.0, 0.0, 0.5)
    orca.add_robot(b, -3.0, 0.0, -2.0, 0.0, 0.6, 2.0, 0.005, -1.0, 0.0, 0.5)
    orca.solve(a, 1.6, 1.0, 0.0)
    orca.solve(b, 1.6, -1.0, 0.0)
    assert (a.vx, a.vy) == pytest.approx((-b.vx, -b.vy), abs=1e-12)  # reciprocal
    assert a.vy < 0 < b.vy  # each to its own right
    # Together they leave the truncated cone: at the new velocities the gap stays above 0.6 m for 2 s.
    wx, wy = a.vx - b.vx, a.vy - b.vy
    t = np.linspace(0.0, 2.0, 201)
    assert np.hypot(3.0 - wx * t, 0.0 - wy * t).min() >= 0.6 - 1e-6
    # A robot that does not drive leaves all of it to the other: twice the change.
    c = orca.Lines(1)
    orca.add_robot(c, 3.0, 0.0, 1.0, 0.0, 0.6, 2.0, 0.005, 1.0, 0.0, orca.share_of(False))
    orca.solve(c, 1.6, 1.0, 0.0)
    assert orca.share_of(False) == 1.0 and orca.share_of(True) == 0.5
    assert np.hypot(3.0 - c.vx * t, 0.0 - c.vy * t).min() >= 0.6 - 1e-6


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(-4, 4), st.floats(-4, 4), st.floats(-2, 2), st.floats(-2, 2)),
        min_size=1,
        max_size=6,
    ),
    st.floats(-1.6, 1.6),
    st.floats(-1.6, 1.6),
)
def test_the_velocity_is_allowed_by_every_robot_and_the_speed_bound_when_it_can_be(others, px, py):
    for orca in (COMPILED, INTERPRETED):
        lines = orca.Lines(len(others))
        for rx, ry, wx, wy in others:
            if math.hypot(rx, ry) > 0.7:
                orca.add_robot(lines, rx, ry, wx, wy, 0.6, 2.0, 0.005, 0.3, 0.1, 0.5)
        orca.solve(lines, 1.6, px, py)
        assert math.hypot(lines.vx, lines.vy) <= 1.6 + 1e-9
        # Feasible where the preferred velocity itself is allowed: then it is the answer.
        if _allowed(lines, px, py) and math.hypot(px, py) <= 1.6:
            assert (lines.vx, lines.vy) == pytest.approx((px, py), abs=1e-9)
    c, i = COMPILED.Lines(len(others)), INTERPRETED.Lines(len(others))
    for lines, orca in ((c, COMPILED), (i, INTERPRETED)):
        for rx, ry, wx, wy in others:
            if math.hypot(rx, ry) > 0.7:
                orca.add_robot(lines, rx, ry, wx, wy, 0.6, 2.0, 0.005, 0.3, 0.1, 0.5)
        orca.solve(lines, 1.6, px, py)
    assert (c.vx, c.vy) == (i.vx, i.vy)


def test_where_nothing_is_allowed_the_worst_violation_is_least():
    # Overlapping three robots on three sides: no velocity within the bound gets it out of all three.
    lines = COMPILED.Lines(3)
    for ang in (0.0, 2.1, 4.2):
        rx, ry = 0.5 * math.cos(ang), 0.5 * math.sin(ang)
        COMPILED.add_robot(lines, rx, ry, -rx, -ry, 0.6, 2.0, 0.005, 0.0, 0.0, 0.5)
    COMPILED.solve(lines, 1.6, 1.0, 0.0)
    worst = max(
        lines.dx[k] * (lines.py[k] - lines.vy) - lines.dy[k] * (lines.px[k] - lines.vx) for k in range(3)
    )
    assert worst > 0.0 and math.hypot(lines.vx, lines.vy) <= 1.6 + 1e-9
    for vx, vy in np.random.default_rng(1).uniform(-1.6, 1.6, (300, 2)):
        if math.hypot(vx, vy) <= 1.6:
            other = max(lines.dx[k] * (lines.py[k] - vy) - lines.dy[k] * (lines.px[k] - vx) for k in range(3))
            assert other >= worst - 1e-6


def _head_on(avoidance: str):
    sim = Simulator(
        World(Workspace()), tracker_params=DYNAMIC_TRACKING, schemas=SchemaParams(robot_avoidance=avoidance)
    )
    robot = preset("pioneer-2dxe")
    sim.add_robot("a", robot, (2.0, 5.0, 0.0))
    sim.add_robot("b", robot, (12.0, 5.0, math.pi))
    sim.drive("a", np.array([[2.0, 5.0], [12.0, 5.0]]), tolerance_m=0.05)
    sim.drive("b", np.array([[12.0, 5.0], [2.0, 5.0]]), tolerance_m=0.05)
    least, refs = math.inf, []
    for _ in range(round(30.0 / sim.dt_s)):
        result = sim.step()
        least = min(least, float(result.contacts[:, 5].min()))
        refs.append(np.concatenate([result.v_right_ref_m_s, result.v_left_ref_m_s]))
        if (result.status >= Status.BLOCKED).all():
            break
    refs = np.array(refs)
    flips = 0
    for wheel in refs.T:  # sign flips of a wheel reference within any second
        sign = np.sign(np.where(np.abs(wheel) > 0.05, wheel, 0.0))
        ticks = np.flatnonzero(sign)
        at = ticks[1:][np.diff(sign[ticks]) != 0]
        flips = max(flips, max((int(((at >= t) & (at < t + 200)).sum()) for t in at), default=0))
    return result.status, least, flips, len(refs) * sim.dt_s


def test_two_robots_driving_at_each_other_pass_without_chatter():
    """Issue 24, item 2: two robots head-on crept at each other, their wheels flipping every tick, and
    one stayed BLOCKED. Each taking half by ORCA they pass, right of each other, in 8 s."""
    status, least, flips, seconds = _head_on("orca")
    assert (status == Status.GOAL_REACHED).all()
    assert least > 0.1 and flips < 6 and seconds < 10.0
    # Each dodging the other as a disc, they met: a contact, chatter, and both BLOCKED.
    status, least, flips, _ = _head_on("dodge")
    assert least < 0.0 or flips >= 6 or (status != Status.GOAL_REACHED).any()


def test_a_robot_goes_round_one_standing_on_its_route():
    """A robot standing still gets no share of the avoiding: the driving one goes round it at ORCA's
    margin (0.1 m between the bodies) and on to its goal. Pushed away from it as well, as an obstacle
    (at 66f2226, inside the margin at a thousand times the gain), it swung 1.11 m off its line and
    turned 2.5 rad; dodging it as a disc swings it as far."""
    runs = {}
    for avoidance in ("orca", "dodge"):
        sim = Simulator(
            World(Workspace()),
            tracker_params=DYNAMIC_TRACKING,
            schemas=SchemaParams(robot_avoidance=avoidance),
        )
        robot = preset("pioneer-2dxe")
        sim.add_robot("a", robot, (2.0, 5.0, 0.0))
        sim.add_robot("b", robot, (6.0, 5.0, 0.0))
        sim.drive("a", np.array([[2.0, 5.0], [10.0, 5.0]]), tolerance_m=0.05)
        least, off, turned, heading = math.inf, 0.0, 0.0, float(sim.plant.heading_rad[0])
        for _ in range(round(20.0 / sim.dt_s)):
            result = sim.step()
            least = min(least, float(result.contacts[0, 5]))
            off = max(off, abs(float(sim.plant.y_m[0]) - 5.0))
            turned += abs(math.remainder(float(sim.plant.heading_rad[0]) - heading, math.tau))
            heading = float(sim.plant.heading_rad[0])
            if result.status[0] >= Status.BLOCKED:
                break
        assert result.status[0] == Status.GOAL_REACHED, avoidance
        runs[avoidance] = least, off, turned
    least, off, turned = runs["orca"]
    assert least > 0.09 and off < 0.7 and turned < 2.0  # 0.10 m, 0.57 m, 1.2 rad
    assert runs["dodge"][1] > 1.0  # 1.12 m off the line


def _merging_disc(avoidance: str) -> tuple[Status, float, float, float]:
    """A robot driving west 1.2 m from the bottom wall, and a disc ahead on its right crossing its line
    at a shallow angle, at 0.8 m/s, down towards the wall (corpus disc-0045's last side): its status,
    how much it turned, how far it came off its line, its least gap to the disc."""
    disc = MovingObstacle(0.3, start_m=(11.0, 3.8), velocity_m_s=(-0.8 * math.cos(1.1), -0.8 * math.sin(1.1)))
    sim = Simulator(
        World(Workspace(), moving=[disc]),
        tracker_params=DYNAMIC_TRACKING,
        schemas=SchemaParams(disc_avoidance=avoidance),
    )
    sim.add_robot("a", preset("pioneer-2dxe"), (13.0, 1.2, math.pi))
    sim.drive("a", np.array([[13.0, 1.2], [3.0, 1.2]]), tolerance_m=0.05)
    turned, off, least, heading = 0.0, 0.0, math.inf, float(sim.plant.heading_rad[0])
    for _ in range(round(20.0 / sim.dt_s)):
        result = sim.step()
        turned += abs(math.remainder(float(sim.plant.heading_rad[0]) - heading, math.tau))
        heading = float(sim.plant.heading_rad[0])
        off = max(off, abs(float(sim.plant.y_m[0]) - 1.2))
        least = min(least, float(result.contacts[0, 3]))
        if result.status[0] >= Status.BLOCKED:
            break
    return Status(int(result.status[0])), turned, off, least


def test_a_disc_crossing_ahead_at_a_shallow_angle_is_passed_on_the_line():
    """Issue 24 (corpus disc-0045, disc-0033, disc-10185: loops round a disc). Dodged, a disc crossing
    ahead is stepped away from, off its lane, which here is along with it and towards the wall: the
    robot swung 0.73 m off its line and turned 2.1 rad. By ORCA, the disc taking no share, the robot
    keeps to its line (its speed is already out of the disc's way) and turns not at all."""
    status, turned, off, least = _merging_disc("orca")
    assert status == Status.GOAL_REACHED
    assert turned < 0.3 and off < 0.05 and least > 0.3  # 0.0 rad, 0.00 m, 0.42 m
    status, turned, off, least = _merging_disc("dodge")
    assert turned > 1.5 and off > 0.5  # 2.1 rad, 0.73 m


def _behind_a_disc(speed_m_s: float) -> tuple[Status, float, float, float]:
    """A robot driving east along y = 5 m behind a disc on its line 2 m ahead, moving east at
    ``speed_m_s`` (the obstacles bench's overtaking, seed 22): its status, the time, how far ahead of
    the disc it got by 10 s, and its least gap to the disc."""
    disc = MovingObstacle(0.3, start_m=(4.0, 5.0), velocity_m_s=(speed_m_s, 0.0))
    sim = Simulator(World(Workspace(), moving=[disc]), tracker_params=DYNAMIC_TRACKING)
    sim.add_robot("a", preset("pioneer-2dxe"), (2.0, 5.0, 0.0))
    sim.drive("a", np.array([[2.0, 5.0], [7.5, 5.0], [13.0, 5.0]]), tolerance_m=0.01)
    least, ahead = math.inf, -math.inf
    for _ in range(round(30.0 / sim.dt_s)):
        result = sim.step()
        least = min(least, float(result.contacts[0, 3]))
        if sim.time_s <= 10.0:
            ahead = float(sim.plant.x_m[0]) - (4.0 + speed_m_s * sim.time_s)
        if result.status[0] >= Status.BLOCKED:
            break
    return Status(int(result.status[0])), sim.time_s, ahead, least


def test_a_slow_disc_ahead_is_overtaken_and_a_fast_one_followed():
    """Issue 24 (decision 0034). Under ORCA alone a robot behind a slower disc slows to its speed: the
    nearest way out of the velocity obstacle is its truncation, not its side. With the follow first
    it kept behind a 0.25 m/s disc and was 2.1 m short of its goal at 30 s (f2683b9, ORCA for discs;
    dodging it, 9.2 s). A disc ahead slower than 0.4 V_max is now met over a 10 s horizon with 0.2 m
    more room: the robot changes lane early and passes. A faster one (0.8 m/s) is still followed."""
    status, time_s, ahead, least = _behind_a_disc(0.25)
    assert status == Status.GOAL_REACHED
    assert time_s < 10.0 and ahead > 3.0 and least > 0.2  # 8.4 s, 6.9 m ahead, 0.30 m
    status, time_s, ahead, least = _behind_a_disc(0.8)
    assert status == Status.GOAL_REACHED
    assert time_s > 11.0 and ahead < 0.0 and least > 0.1  # 12.5 s, 0.73 m behind at 10 s, 0.22 m


def test_a_robot_that_set_off_towards_the_wrong_side_of_one_standing_still_passes_on_its_paths_side():
    """Issue 24, item 2 (corpus seed robots-10138): a robot setting off down-right, towards the far
    side of one standing 1.2 m below its path, kept to that side, since ORCA's half-plane was taken at
    its own velocity. Its path then led into the standing robot: it slowed to nothing at ORCA's margin
    and was still there when the run ended. Taken at the preferred velocity it turns back to its path
    and passes on that side (at f2c606f: 8.7 s, 0.54 m centre to centre, the margin)."""
    sim = Simulator(World(Workspace()), tracker_params=DYNAMIC_TRACKING)
    robot = preset("pioneer-2dxe")
    sim.add_robot("standing", robot, (7.28, 2.12, 0.0))
    sim.add_robot("b", robot, (4.38, 2.89, -0.6))
    sim.drive("b", np.array([[4.38, 2.89], [7.23, 3.35], [8.31, 4.33]]), tolerance_m=0.05)
    least = math.inf
    for _ in range(round(20.0 / sim.dt_s)):
        result = sim.step()
        gap = math.hypot(sim.plant.x_m[1] - sim.plant.x_m[0], sim.plant.y_m[1] - sim.plant.y_m[0])
        least = min(least, gap)
        if result.status[1] >= Status.BLOCKED:
            break
    assert result.status[1] == Status.GOAL_REACHED
    assert sim.time_s < 5.5  # 4.2 s
    assert least > 0.8  # 1.15 m: never at the margin


def test_a_robot_driving_between_two_standing_still_is_not_left_without_a_speed():
    """Issue 24, item 2 (corpus robots-0050): a robot driving past one standing at its goal 0.6 m to the
    side, with another 2.8 m ahead on the other side, stopped at the first and went BLOCKED 4.4 m from its
    free goal. Over the 2 s horizon of robots that drive, the half-planes for the two both ran through
    the origin (each velocity obstacle's leg ends at its apex) and left it zero. Met as static obstacles
    over 1 s (ORCA_STILL_HORIZON_S), the far one does not bind below 2.2 m/s, and it drives on (before:
    BLOCKED beside the first at 6 s)."""
    sim = Simulator(World(Workspace()), tracker_params=DYNAMIC_TRACKING)
    robot = preset("pioneer-2dxe")
    sim.add_robot("beside", robot, (7.25, 3.77, 0.0))
    sim.add_robot("ahead", robot, (4.73, 2.53, 0.0))
    sim.add_robot("b", robot, (10.5, 3.6, math.atan2(3.29 - 3.6, 3.06 - 10.5)))
    sim.drive("b", np.array([[10.5, 3.6], [3.06, 3.29]]), tolerance_m=0.05)
    least = math.inf
    for _ in range(round(15.0 / sim.dt_s)):
        result = sim.step()
        least = min(least, float(result.contacts[2, 5]))
        if result.status[2] >= Status.BLOCKED:
            break
    assert result.status[2] == Status.GOAL_REACHED
    assert least > 0.0
