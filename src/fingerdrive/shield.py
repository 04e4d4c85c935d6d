"""A last check of each tick's wheel command against the moving discs (beyond the paper).

The motor schemas sum vectors; they do not look at where the robot will be. Among fast discs and
clutter that is not enough: a robot whose path crosses a disc's lane is pushed along the lane by the
disc's repulsion and pulled across it by the path, slows while its heading swings between the two, and
is caught. The shield predicts, over the dodge horizon, where the robot goes under its command and
where each disc goes on its present velocity. When the command would bring a disc within the
collision zone, it is replaced by the nearest wheel pair, on a grid over the whole wheel-speed range,
that keeps every disc and robot out of it without closing in on a static obstacle or the workspace
edge. When no pair held throughout does, the shield looks for an escape in two
phases: one pair held for 0.1 to 0.8 s, then another (a robot wedged between circles must often turn
before it can drive out of a disc's lane); it keeps to the escape it found while it stays good. Until
it finds one, it takes the manoeuvre that keeps the discs farthest off, single pair or two phases.
Static obstacles come first: where every pair closes in on one, only those that close in least are
considered. But the single pair that keeps the discs farthest off, where none keeps them out, may come
nearer a static obstacle than the shield otherwise keeps, down to a floor (``_STATIC_FLOOR_M``): beside
a circle, the only ways clear of a disc may pass nearer the circle than the clearance.

Later predicted gaps get a credit (``_LATER_M_S``): a meeting 2 s away can still be mended next tick.
But only while there is a way out then: a pair that ends the horizon nearer than the margin to a disc
and still closing on it gets no credit for that disc; otherwise a robot may creep towards a disc,
each pair clear by the credit, until none is.

Only the shield drives backwards. While a robot it sent backing is still backing, a command that
would close in on a static obstacle or the edge makes it act too: the tracker's turn on the spot does
not slow a backing robot (one wheel speeds up as the other slows). The same holds for a robot at its
goal or ``BLOCKED`` that still moves either way: it was set moving by the shield, its dodge or its
back-off, and the dodge's turn on the spot may leave it driving on into a circle.

A disc is predicted on its present velocity, but a blind one turns without warning at its
waypoints: a robot driving or resting beside a disc's lane just beyond the margin has no escape once
the disc turns onto it. So a disc is kept out by as far again as it moves in
``SchemaParams.shield_turn_s`` (0.15 s: 12 cm at 0.8 m/s), the time a robot needs to start getting out
of the way of a disc that has turned onto it. Robots are not widened: none turns blindly (how the
shield treats them follows).

Robots keep clear of one another by their schemas, so another robot makes the shield act as a disc
does only while the shield steers it: fleeing a disc, it does not keep clear, and the robot it backs
into makes way for it as for a disc. Any other robot makes it act only where the command is predicted
to end in contact with it, where the schemas' own keeping clear fails.

The robot is predicted as a differential drive whose wheels ramp to the commanded rim speeds, sampled
every ``STEP_S``; the discs keep their velocity. In the simulator the wheels ramp as fast as the torque
bound lets them, coupled through the body (``wheel_accelerations``): the Pioneer's PD saturates, so a
ramp at ``max_accel_m_s2`` for each wheel on its own strays by metres over the horizon and the escapes
found under it are left after a tick or two; the coupled ramp stays within 2.4 cm over 2 s. Circles
are judged by their true distance along the path. The other static obstacles (polygons, the map,
sensed points) by their distance at the robot's present position, extended along the surface normal:
for a convex obstacle that is a lower bound of the true distance, which can forbid the way out between
two circles. The workspace edge is exact.

Why each rule, and what was measured and tried: ``docs/decisions/0001`` to ``0008``.

Every function works on many robots at once, like :mod:`fingerdrive.motor_schemas`; ``_tick.c``
reproduces them (``shield_robot``), leaving out the discs that cannot come within the margin and the
static obstacles the robot cannot come nearer than allowed to within the horizon, trying the pairs
nearest first and giving up on an escape's first pair as soon as its first phase fails, which changes
no choice.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ._check import FloatArray
from .dynamics import wheel_coupling
from .motor_schemas import FAR_M
from .robot import Robots

__all__ = [
    "ESCAPE_BLOCKS",
    "ESCAPE_FLEET_BLOCKS",
    "ESCAPE_SWITCH_STEPS",
    "GRID",
    "STEP_S",
    "WheelRamp",
    "WheelResponse",
    "candidate_wheels",
    "predict",
    "shield",
    "wheel_accelerations",
    "wheel_ramp",
]

WheelResponse = Literal["torque", "ramp"]

#: Wheel speeds per wheel in the candidate grid, over ``[-V_max, V_max]`` (0 among them).
GRID = 9
#: An escape's first pair is held for one of these many prediction steps (0.1 to 0.8 s), then the
#: second: where no single pair keeps the discs out, a robot wedged between circles must often turn
#: before it can drive out of a disc's lane.
ESCAPE_SWITCH_STEPS = (2, 4, 6, 10, 16)
#: (First pair, switch time) blocks of the escape search, each with every second pair, judged per
#: tick: the whole search (82 x 5 blocks, 33,620 manoeuvres) takes far longer than the 5 ms tick where
#: there is no way out. With 16 the search goes round in 26 ticks
#: (``docs/decisions/0004-shield-two-phase-escapes-and-budgets.md``).
ESCAPE_BLOCKS = 16
#: Blocks the escape search may take a tick over the whole fleet: three robots' ``ESCAPE_BLOCKS``, as
#: many as the safety bench's three robots can take, about 3 ms of the 5 ms tick. Robots that searched
#: last tick share it evenly (more than three pinned robots at once would fill the tick otherwise);
#: a robot that starts searching gets what they leave, in the fleet's order.
ESCAPE_FLEET_BLOCKS = 3 * ESCAPE_BLOCKS
#: Prediction step, s: at the closing speeds here (up to 2.4 m/s) a disc moves 12 cm between samples,
#: less than the collision zone's margin and the robot's radius together.
STEP_S = 0.05
# Later predicted gaps count for this much more per second, m/s: a meeting 2 s away can still be
# mended next tick, one 0.1 s away cannot (but see _disc_gaps' viable_m).
_LATER_M_S = 0.1
# A gap that fell by less than this over the last prediction step, m, is not closing (both engines round
# differently where a gap stays the same).
_CLOSING_M = 1e-9
# Moving away from last tick's choice costs this much of the distance from the command (both squared,
# in units of V_max): without it a robot between a disc and a wall picks a different escape every few
# ticks and spins in place. Without a clear pair, the gap given up for a change, m per unit.
_HOLD = 1.0
_HOLD_GAP_M = 0.02
# Scores closer than this are a tie (see _tie).
_TIE = 1e-9
# A wheel pair may not bring the robot's rim nearer than this to a static obstacle or the workspace
# edge, nor nearer than it already is, m.
_STATIC_CLEARANCE_M = 0.05
# Where no pair keeps the discs out, the single pair that keeps them farthest off may come this near,
# nor nearer than it already is, m (an escape in two phases keeps the clearance): where a blind disc
# turns onto a robot beside a circle, the only ways clear may pass within the clearance of the circle.
# Half the clearance leaves room for the prediction's error (2.4 cm at most over 2 s, see the module's
# docstring).
_STATIC_FLOOR_M = 0.025
# Only the shield drives backwards (the schemas never do), so a robot backing faster than this, m/s, is
# one it set going: until it no longer is, a command that would close in on a static obstacle or the
# edge makes the shield act as a disc does. A robot sent backing away from a disc and handed back to
# the tracker gets a turn on the spot, which leaves it backing at the same speed (one wheel speeding up
# as the other slows) into what is behind it. A robot at its goal or BLOCKED moving faster than this
# either way is watched the same way (``resting``).
_BACKING_M_S = 1e-3
# Robots keep clear of one another by their schemas, so one the shield does not steer makes it act
# only when the command is predicted to bring the two into contact (gap + _LATER_M_S t below this, m):
# two robots beside a circle, with no disc near, can meet by their schemas alone.
_ROBOT_CONTACT_M = 0.0


def _tie(value: FloatArray) -> FloatArray:
    """``value`` on a grid of ``_TIE``: mirror-image pairs that differ only by rounding tie, and go to the
    first in the grid's order in both engines."""
    out: FloatArray = np.floor(value / _TIE + 0.5)
    return out


def candidate_wheels(
    max_wheel_speed_m_s: FloatArray, track_m: FloatArray, max_lateral_m_s2: FloatArray
) -> FloatArray:
    """``(N, GRID * GRID, 2)`` right and left rim speeds on a grid over ``[-V_max, V_max]`` per wheel,
    each pair scaled down (keeping its curvature) to the centrifugal bound ``|v ω| <= a_max``."""
    levels = np.linspace(-1.0, 1.0, GRID)
    right, left = np.meshgrid(levels, levels, indexing="ij")
    pairs = np.stack([right.ravel(), left.ravel()], axis=-1)[None] * max_wheel_speed_m_s[:, None, None]
    return _centrifugal(pairs, track_m, max_lateral_m_s2)


def _centrifugal(pairs: FloatArray, track_m: FloatArray, max_lateral_m_s2: FloatArray) -> FloatArray:
    v = 0.5 * (pairs[..., 0] + pairs[..., 1])
    w = (pairs[..., 0] - pairs[..., 1]) / track_m[:, None]
    lateral = np.abs(v * w)
    scale = np.where(
        lateral > max_lateral_m_s2[:, None],
        np.sqrt(max_lateral_m_s2[:, None] / np.where(lateral > 0, lateral, 1.0)),
        1.0,
    )
    out: FloatArray = pairs * scale[..., None]
    return out


def wheel_accelerations(robots: Robots, response: WheelResponse) -> tuple[FloatArray, FloatArray]:
    """``(A, B)``, ``(N,)`` each, m/s²: a wheel ramping to its command gains ``A`` from its own drive
    and ``B`` times the other's direction from the other's (see :func:`predict`).

    ``torque``: both wheels driven at ``U_max`` through the body (Table I's masses and inertias,
    :func:`fingerdrive.dynamics.wheel_coupling`), as the simulator's PD drives them while they are
    far from their references: on the Pioneer 5.7 m/s² when both speed up, 2.1 when they part, 3.1
    with the other wheel held. ``ramp``: each wheel at ``max_accel_m_s2`` on its own, for a robot whose
    own controller ramps its wheels.
    """
    if response == "ramp":
        accel = np.asarray(robots.max_accel_m_s2, dtype=np.float64)
        return accel, np.zeros_like(accel)
    a, b = wheel_coupling(robots)
    scale = np.asarray(robots.wheel_radius_m) * np.asarray(robots.max_torque_n_m)
    return np.asarray(a * scale, dtype=np.float64), np.asarray(b * scale, dtype=np.float64)


def wheel_ramp(
    now_m_s: FloatArray, command_m_s: FloatArray, accel: FloatArray, coupling: FloatArray
) -> WheelRamp:
    """The wheels' way from ``now_m_s`` to ``command_m_s`` (``(..., 2)``): each gains ``accel`` in
    the direction of its gap plus ``coupling`` in the other's until the first arrives, which is then
    held there (its drive cancels what the other's does to it); the other goes on at
    ``accel - coupling² / accel``. ``accel``, ``coupling`` broadcast against ``(...)``."""
    accel = accel[..., None]
    coupling = coupling[..., None]
    sign = np.sign(command_m_s - now_m_s)
    first = accel * sign + coupling * sign[..., ::-1]
    gap = np.abs(command_m_s - now_m_s)
    arrive = gap / np.where(sign != 0, np.abs(first), 1.0)
    t1 = arrive.min(axis=-1, keepdims=True)
    at_t1 = now_m_s + first * t1
    hold = (accel - coupling * coupling / accel) * sign
    t2 = np.where(arrive <= t1, t1, t1 + np.abs(command_m_s - at_t1) / np.where(sign != 0, np.abs(hold), 1.0))
    return WheelRamp(now_m_s, command_m_s, first, t1, at_t1, hold, t2)


@dataclass(frozen=True)
class WheelRamp:
    """See :func:`wheel_ramp`: the wheels' start, command, first acceleration, time the first arrives, the
    wheels then, the second acceleration and each wheel's arrival."""

    now_m_s: FloatArray
    command_m_s: FloatArray
    first: FloatArray
    t1_s: FloatArray
    at_t1_m_s: FloatArray
    hold: FloatArray
    t2_s: FloatArray

    def at(self, t_s: FloatArray | float) -> FloatArray:
        """The rim speeds ``t_s`` (broadcast against ``(..., 1)``) into the ramp."""
        out: FloatArray = np.where(
            t_s < self.t1_s,
            self.now_m_s + self.first * t_s,
            np.where(t_s < self.t2_s, self.at_t1_m_s + self.hold * (t_s - self.t1_s), self.command_m_s),
        )
        return out


def predict(
    position_m: FloatArray,
    heading_rad: FloatArray,
    wheels_m_s: FloatArray,
    commands_m_s: FloatArray,
    track_m: FloatArray,
    accel_m_s2: FloatArray,
    coupling_m_s2: FloatArray,
    steps: int,
    switch_steps: NDArray[np.int64] | None = None,
    then_m_s: FloatArray | None = None,
) -> FloatArray:
    """Where each robot is at ``STEP_S, 2 STEP_S, ...`` under each command, ``(N, C, steps, 2)``.

    Args:
        position_m, heading_rad: ``(N, 2)``, ``(N,)`` present pose.
        wheels_m_s: ``(N, 2)`` present right and left rim speeds.
        commands_m_s: ``(N, C, 2)`` commanded rim speeds; the wheels ramp to them (see :func:`wheel_ramp`)
            and hold them.
        track_m: ``(N,)`` wheel separation.
        accel_m_s2, coupling_m_s2: ``(N,)`` the ramp's ``A`` and ``B`` (:func:`wheel_accelerations`).
        switch_steps, then_m_s: ``(C,)``, ``(N, C, 2)``: after this many steps the wheels ramp on,
            from where they are, to the second command (an escape, see ``ESCAPE_SWITCH_STEPS``);
            ``None``: one command throughout.
    """
    n, c = commands_m_s.shape[:2]
    x = np.broadcast_to(position_m[:, None, 0], (n, c)).copy()
    y = np.broadcast_to(position_m[:, None, 1], (n, c)).copy()
    psi = np.broadcast_to(heading_rad[:, None], (n, c)).copy()
    accel = accel_m_s2[:, None]
    coupling = coupling_m_s2[:, None]
    now = np.broadcast_to(wheels_m_s[:, None, :], commands_m_s.shape)
    ramp = wheel_ramp(now, commands_m_s, accel, coupling)
    since = np.zeros(c, dtype=np.int64)
    out = np.empty((n, c, steps, 2))
    for k in range(steps):
        if switch_steps is not None and then_m_s is not None and (switch_steps == k).any():
            # The wheels where the first ramp left them, ramping on to the second command (the
            # others' ramps, made again from their start, are the same).
            on = (switch_steps == k)[None, :, None]
            now = np.where(on, ramp.at(k * STEP_S), ramp.now_m_s)
            ramp = wheel_ramp(now, np.where(on, then_m_s, ramp.command_m_s), accel, coupling)
            since[switch_steps == k] = k
        # The wheels at the middle of the step, on their ramp.
        wheel = ramp.at(((k - since) + 0.5)[None, :, None].astype(np.float64) * STEP_S)
        v = 0.5 * (wheel[..., 0] + wheel[..., 1])
        w = (wheel[..., 0] - wheel[..., 1]) / track_m[:, None]
        mid = psi + 0.5 * STEP_S * w
        x = x + STEP_S * v * np.cos(mid)
        y = y + STEP_S * v * np.sin(mid)
        psi = psi + STEP_S * w
        out[:, :, k, 0] = x
        out[:, :, k, 1] = y
    return out


def _disc_gaps(
    path_m: FloatArray,
    radius_m: FloatArray,
    disc_m: FloatArray,
    disc_velocity_m_s: FloatArray,
    disc_radius_m: FloatArray,
    viable_m: float | None = None,
) -> FloatArray:
    """The least over discs and steps of ``gap + _LATER_M_S t``, ``(N, C)`` (``inf`` without discs), m.

    With ``viable_m``, a disc the path ends nearer than ``viable_m`` to and still closing on is given no
    credit: its gap at the end counts as it is."""
    steps = path_m.shape[2]
    t = (np.arange(steps) + 1.0) * STEP_S
    centres = (
        disc_m[:, None, None, :, :] + disc_velocity_m_s[:, None, None, :, :] * t[None, None, :, None, None]
    )
    d = path_m[:, :, :, None, :] - centres
    gap = (
        np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1])
        - radius_m[:, None, None, None]
        - disc_radius_m[:, None, None, :]
    )
    later = gap + _LATER_M_S * t[None, None, :, None]
    out: FloatArray = later.min(axis=(2, 3), initial=np.inf)
    if viable_m is not None and steps > 1:
        end = gap[:, :, -1, :]
        closing = (end < viable_m) & (end < gap[:, :, -2, :] - _CLOSING_M)
        out = np.minimum(out, np.where(closing, end, np.inf).min(axis=2, initial=np.inf))
    return out


def _static_distances(
    position_m: FloatArray,
    path_m: FloatArray,
    static_surface_m: FloatArray,
    static_distance_m: FloatArray,
    bounds_m: FloatArray | None,
    circles_m: FloatArray | None,
) -> tuple[FloatArray, FloatArray]:
    """The distances :func:`_intrusion` judges: along the predicted path ``(N, C, steps, M')`` and now
    ``(N, M')``, m, to each static column and then (``bounds_m`` given) to the four edges. The first
    ``K`` columns are the circles ``circles_m`` ``(K, 3)`` (centre, radius), whose distance along the
    path is exact; the others are extended along their surface normal."""
    away = position_m[:, None, :] - static_surface_m
    norm = np.sqrt(away[..., 0] * away[..., 0] + away[..., 1] * away[..., 1])
    unit = away / np.where(norm > 0, norm, 1.0)[..., None]
    unit = np.where((static_distance_m < 0)[..., None], -unit, unit)
    moved = path_m - position_m[:, None, None, :]
    along = (
        moved[:, :, :, None, 0] * unit[:, None, None, :, 0]
        + moved[:, :, :, None, 1] * unit[:, None, None, :, 1]
    )
    distance = static_distance_m[:, None, None, :] + along
    if circles_m is not None and circles_m.shape[0]:
        k = min(circles_m.shape[0], distance.shape[-1])
        d = path_m[:, :, :, None, :] - circles_m[None, None, None, :k, :2]
        distance[..., :k] = np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) - circles_m[:k, 2]
    if bounds_m is None:
        return distance, static_distance_m
    lo, hi = bounds_m[:2], bounds_m[2:]
    gaps_now = np.concatenate([position_m - lo, hi - position_m], axis=1)
    gaps = np.concatenate([path_m - lo, hi - path_m], axis=-1)
    return np.concatenate([distance, gaps], axis=-1), np.concatenate([static_distance_m, gaps_now], axis=1)


def _nearer_than(
    distances: tuple[FloatArray, FloatArray], radius_m: FloatArray, clearance_m: float
) -> FloatArray:
    """``(N, C)``: how far the path comes nearer than ``clearance_m`` from the rim (or than it is now,
    if nearer) to any column of ``distances`` (:func:`_static_distances`), at worst, m (0 where it
    keeps its distance)."""
    along, now = distances
    allowed = np.minimum(now, radius_m[:, None] + clearance_m)
    worst: FloatArray = np.maximum((allowed[:, None, None, :] - along).max(axis=(2, 3), initial=0.0), 0.0)
    return worst


def _intrusion(
    position_m: FloatArray,
    path_m: FloatArray,
    radius_m: FloatArray,
    static_surface_m: FloatArray,
    static_distance_m: FloatArray,
    bounds_m: FloatArray | None,
    circles_m: FloatArray | None,
    clearance_m: float = _STATIC_CLEARANCE_M,
) -> FloatArray:
    """``(N, C)``: how far the predicted path comes nearer than allowed (``clearance_m`` from the rim,
    or where it is now if nearer) to a static obstacle or the edge, at worst, m (0 where it keeps its
    distance). The first ``K`` columns are the circles ``circles_m`` ``(K, 3)`` (centre, radius), whose
    distance along the path is exact."""
    distances = _static_distances(
        position_m, path_m, static_surface_m, static_distance_m, bounds_m, circles_m
    )
    return _nearer_than(distances, radius_m, clearance_m)


def shield(
    position_m: FloatArray,
    heading_rad: FloatArray,
    wheels_m_s: FloatArray,
    command_m_s: FloatArray,
    radius_m: FloatArray,
    max_wheel_speed_m_s: FloatArray,
    track_m: FloatArray,
    max_lateral_m_s2: FloatArray,
    accel_m_s2: FloatArray,
    coupling_m_s2: FloatArray,
    disc_m: FloatArray,
    disc_velocity_m_s: FloatArray,
    disc_radius_m: FloatArray,
    disc_is_robot: NDArray[np.bool_],
    disc_fleeing: NDArray[np.bool_],
    static_surface_m: FloatArray,
    static_distance_m: FloatArray,
    bounds_m: FloatArray | None,
    previous_m_s: FloatArray,
    previous_on: NDArray[np.bool_],
    plan: FloatArray,
    *,
    horizon_s: float,
    margin_m: float,
    range_m: float,
    dt_s: float,
    turn_s: float,
    circles_m: FloatArray | None = None,
    resting: NDArray[np.bool_] | None = None,
) -> tuple[FloatArray, NDArray[np.bool_], FloatArray]:
    """The wheel commands after the check, ``(N, 2)``, which robots it changed ``(N,)``, and the
    escapes under way or searched for ``(N, 4)`` (see ``plan``).

    Args:
        position_m, heading_rad, wheels_m_s: ``(N, 2)``, ``(N,)``, ``(N, 2)`` present state (rim speeds
            right, left).
        command_m_s: ``(N, 2)`` the tracker's wheel command.
        radius_m, max_wheel_speed_m_s, track_m, max_lateral_m_s2: ``(N,)`` robots.
        accel_m_s2, coupling_m_s2: ``(N,)`` how their wheels ramp (:func:`wheel_accelerations`).
        disc_m, disc_velocity_m_s, disc_radius_m: ``(N, Q, 2)``, ``(N, Q, 2)``, ``(N, Q)`` moving discs as
            each robot sees them; ``disc_is_robot`` ``(Q,)``: other robots are kept clear of, but only
            a disc that is not a robot makes the shield act (robots see one another and keep clear),
            or a robot within ``range_m`` that ``disc_fleeing`` ``(Q,)`` marks: one the shield steered
            last tick, which is fleeing a disc and does not keep clear either. Another robot within
            ``range_m`` makes it act where the command is predicted to end in contact with it.
        static_surface_m, static_distance_m: ``(N, M, 2)``, ``(N, M)`` as :meth:`World.static_surfaces`.
        bounds_m: ``(4,)`` the workspace ``x0, y0, x1, y1`` (``None``: unbounded).
        previous_m_s, previous_on: ``(N, 2)``, ``(N,)`` the pair chosen last tick, where the shield acted:
            a choice is kept while it stays good (see ``_HOLD``).
        plan: ``(N, 4)`` the escape under way where the shield acted last tick (see
            ``ESCAPE_SWITCH_STEPS``): its second pair, the time left on the first, s (0: none), and,
            while one is searched for, 1 + the blocks searched (0: no search under way; see
            ``ESCAPE_BLOCKS`` and ``ESCAPE_FLEET_BLOCKS``).
        horizon_s: How far ahead to look, s.
        margin_m: Clearance beyond the two radii that counts as keeping out, m.
        range_m: Robots farther than this are not considered (discs always are), m.
        dt_s: The control tick, s: how much of an escape's first phase one tick uses.
        turn_s: A disc that is not a robot is kept out by as far again as it moves in this time, s
            (see ``SchemaParams.shield_turn_s``).
        circles_m: ``(K, 3)`` the circles (centre, radius) that are the first ``K`` static columns,
            judged by their exact distance along each path (``None``: none).
        resting: ``(N,)`` robots at their goal or ``BLOCKED`` (``None``: none): one that moves was set
            moving by the shield, or by its own dodge or back-off, and is watched as a backing robot
            is (see ``_BACKING_M_S``).
    """
    steps = max(round(horizon_s / STEP_S), 1)
    disc_radius_m = disc_radius_m + np.where(
        disc_is_robot[None, :], 0.0, turn_s * np.hypot(disc_velocity_m_s[..., 0], disc_velocity_m_s[..., 1])
    )
    offset = disc_m - position_m[:, None, :]
    far = disc_is_robot[None, :] & (
        offset[..., 0] * offset[..., 0] + offset[..., 1] * offset[..., 1] > range_m * range_m
    )
    near_m = np.where(far[..., None], FAR_M, disc_m)
    trigger_m = np.where((disc_is_robot & ~disc_fleeing)[None, :, None], FAR_M, near_m)
    nominal_path = predict(
        position_m,
        heading_rad,
        wheels_m_s,
        command_m_s[:, None, :],
        track_m,
        accel_m_s2,
        coupling_m_s2,
        steps,
    )
    threat = _disc_gaps(nominal_path, radius_m, trigger_m, disc_velocity_m_s, disc_radius_m)[:, 0] < margin_m
    others_m = np.where((disc_is_robot & ~disc_fleeing)[None, :, None], near_m, FAR_M)
    contact = _disc_gaps(nominal_path, radius_m, others_m, disc_velocity_m_s, disc_radius_m)[:, 0]
    threat |= contact < _ROBOT_CONTACT_M
    speed = 0.5 * (wheels_m_s[:, 0] + wheels_m_s[:, 1])
    moving = speed < -_BACKING_M_S
    if resting is not None:
        moving |= resting & (np.abs(speed) > _BACKING_M_S)
    b = np.flatnonzero(~threat & moving)
    if b.size:
        closing = _tie(
            _intrusion(
                position_m[b],
                nominal_path[b],
                radius_m[b],
                static_surface_m[b],
                static_distance_m[b],
                bounds_m,
                circles_m,
            )
        )[:, 0]
        threat[b[closing > 0]] = True
    out = command_m_s.copy()
    plan_out = np.zeros((position_m.shape[0], 4))
    acting = np.flatnonzero(threat)
    if acting.size == 0:
        return out, threat, plan_out
    i = acting
    near_m = near_m[i]
    candidates = np.concatenate(
        [command_m_s[i, None, :], candidate_wheels(max_wheel_speed_m_s[i], track_m[i], max_lateral_m_s2[i])],
        axis=1,
    )
    path = predict(
        position_m[i],
        heading_rad[i],
        wheels_m_s[i],
        candidates,
        track_m[i],
        accel_m_s2[i],
        coupling_m_s2[i],
        steps,
    )
    gaps = _disc_gaps(path, radius_m[i], near_m, disc_velocity_m_s[i], disc_radius_m[i], margin_m)
    # Judged against the clearance and against the floor: the distances once.
    distances = _static_distances(
        position_m[i], path, static_surface_m[i], static_distance_m[i], bounds_m, circles_m
    )
    intrusion = _tie(_nearer_than(distances, radius_m[i], _STATIC_CLEARANCE_M))
    # Keeping off static obstacles comes first: only the pairs that close in on one least (not at all,
    # where some pair does not) are considered. Were every pair that closes in allowed, a robot backing
    # towards a circle, which no pair could stop in time, would back into it.
    allowed = intrusion <= intrusion.min(axis=1, keepdims=True)
    near_floor = _tie(_nearer_than(distances, radius_m[i], _STATIC_FLOOR_M))
    fallback = near_floor <= near_floor.min(axis=1, keepdims=True)
    vmax2 = (max_wheel_speed_m_s[i] * max_wheel_speed_m_s[i])[:, None]
    d = candidates - command_m_s[i, None, :]
    cost = (d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) / vmax2
    e = candidates - previous_m_s[i, None, :]
    change = np.where(previous_on[i, None], (e[..., 0] * e[..., 0] + e[..., 1] * e[..., 1]) / vmax2, 0.0)
    clear = allowed & (gaps >= margin_m)
    key = _tie(cost + _HOLD * change)
    # The clear pair nearest the command; without one, the pair that keeps the discs farthest off, down
    # to _STATIC_FLOOR_M from a static obstacle.
    best = np.where(
        clear.any(axis=1),
        np.argmin(np.where(clear, key, np.inf), axis=1),
        np.argmax(np.where(fallback, _tie(gaps - _HOLD_GAP_M * change), -np.inf), axis=1),
    )
    out[i] = candidates[np.arange(i.size), best]
    budget = ESCAPE_FLEET_BLOCKS
    share = max(ESCAPE_FLEET_BLOCKS // max(int((plan[:, 3] > 0).sum()), 1), 1)
    for j in np.flatnonzero(~clear.any(axis=1)):
        r = i[j]
        allowance = min(ESCAPE_BLOCKS, share, budget)
        found, plan_out[r] = _escape(
            _Escaping(
                position_m[r],
                heading_rad[r],
                wheels_m_s[r],
                radius_m[r],
                track_m[r],
                accel_m_s2[r],
                coupling_m_s2[r],
                near_m[j],
                disc_velocity_m_s[r],
                disc_radius_m[r],
                static_surface_m[r],
                static_distance_m[r],
                bounds_m,
                circles_m,
                steps,
                margin_m,
                float(intrusion[j].min()),
            ),
            candidates[j][np.argsort(key[j], kind="stable")],
            previous_m_s[r] if previous_on[r] else None,
            plan[r],
            dt_s,
            float(_tie(gaps[j, best[j]])),
            allowance,
        )
        budget -= allowance
        if found is not None:
            out[r] = found
    return out, threat, plan_out


@dataclass(frozen=True)
class _Escaping:
    """One robot, as :func:`_escape` judges its manoeuvres."""

    position_m: FloatArray
    heading_rad: float
    wheels_m_s: FloatArray
    radius_m: float
    track_m: float
    accel_m_s2: float
    coupling_m_s2: float
    disc_m: FloatArray
    disc_velocity_m_s: FloatArray
    disc_radius_m: FloatArray
    static_surface_m: FloatArray
    static_distance_m: FloatArray
    bounds_m: FloatArray | None
    circles_m: FloatArray | None
    steps: int
    margin_m: float
    least_intrusion: float

    def judge(
        self, first: FloatArray, switch: NDArray[np.int64], second: FloatArray
    ) -> tuple[FloatArray, NDArray[np.bool_]]:
        """The manoeuvres ``first`` ``(C, 2)`` for ``switch`` ``(C,)`` steps, then ``second``: the least gap
        + later term to the discs ``(C,)``, m, and which close in on no static obstacle more than the
        best single pair does ``(C,)``."""
        path = predict(
            self.position_m[None],
            np.array([self.heading_rad]),
            self.wheels_m_s[None],
            first[None],
            np.array([self.track_m]),
            np.array([self.accel_m_s2]),
            np.array([self.coupling_m_s2]),
            self.steps,
            switch,
            second[None],
        )
        radius = np.array([self.radius_m])
        gaps = _disc_gaps(
            path,
            radius,
            self.disc_m[None],
            self.disc_velocity_m_s[None],
            self.disc_radius_m[None],
            self.margin_m,
        )
        intrusion = _tie(
            _intrusion(
                self.position_m[None],
                path,
                radius,
                self.static_surface_m[None],
                self.static_distance_m[None],
                self.bounds_m,
                self.circles_m,
            )
        )
        return gaps[0], (intrusion <= self.least_intrusion)[0]


def _escape(
    robot: _Escaping,
    ordered_m_s: FloatArray,
    previous_m_s: FloatArray | None,
    plan: FloatArray,
    dt_s: float,
    fallback_gap: float,
    allowance: int,
) -> tuple[FloatArray | None, FloatArray]:
    """Where no single pair keeps the discs out: a two-phase manoeuvre that does, its first pair held
    for one of ``ESCAPE_SWITCH_STEPS``, then the second. Last tick's, while it stays good; else the
    search goes on through ``allowance`` more blocks of (first pair, switch time), in the order of
    ``ordered_m_s`` ``(C, 2)`` (nearest the command first), then of the switch times, each with every
    second pair in the same order. Without a good one, the manoeuvre that keeps the discs farthest off:
    last tick's, or one of this tick's blocks that keeps them ``_HOLD_GAP_M`` farther off, where it
    keeps them that much farther off than the best single pair (``fallback_gap``, on the grid of
    ``_TIE``): without it a robot wedged between circles that no manoeuvre gets clear by the margin
    turns on the spot until it is hit, where one would have kept the discs a few centimetres off.

    Returns the first pair taken (``None``: none) and the plan: the second pair, the time left on the
    first after this tick, and 1 + the blocks searched so far (0 once a good one is found)."""
    hold = _HOLD_GAP_M / _TIE
    beat = fallback_gap + hold
    # Last tick's manoeuvre where it keeps the discs farthest off so far (its second pair stays in plan).
    kept_m_s: FloatArray | None = None
    if previous_m_s is not None and plan[2] > 0:
        left = int(np.floor(plan[2] / STEP_S + 0.5))
        if left > 0:
            gap, ok = robot.judge(previous_m_s[None], np.array([left]), plan[None, :2])
            if ok[0] and gap[0] >= robot.margin_m:
                return previous_m_s.copy(), np.array([plan[0], plan[1], plan[2] - dt_s, plan[3]])
            tied = float(_tie(gap)[0])
            if ok[0] and tied > beat:
                kept_m_s = previous_m_s
                beat = tied + hold

    def without_a_new_one(searched: float) -> tuple[FloatArray | None, FloatArray]:
        if kept_m_s is not None:
            return kept_m_s.copy(), np.array([plan[0], plan[1], plan[2] - dt_s, searched])
        return None, np.array([0.0, 0.0, 0.0, searched])

    switches = np.array([k for k in ESCAPE_SWITCH_STEPS if k < robot.steps], dtype=np.int64)
    c = ordered_m_s.shape[0]
    blocks = c * switches.size
    if blocks == 0:
        return without_a_new_one(0.0)
    start = int(plan[3]) - 1 if 0 < int(plan[3]) <= blocks else 0
    stop = min(start + allowance, blocks)
    searched = 1.0 + stop
    if stop == start:
        return without_a_new_one(searched)
    block = np.arange(start, stop)
    # Manoeuvres in the order taken: first pair, then switch time, then second pair.
    first = np.repeat(ordered_m_s[block // switches.size], c, axis=0)
    switch = np.repeat(switches[block % switches.size], c)
    second = np.tile(ordered_m_s, (block.size, 1))
    gap, ok = robot.judge(first, switch, second)

    def taken(m: int, searched: float) -> tuple[FloatArray | None, FloatArray]:
        return first[m].copy(), np.array([second[m, 0], second[m, 1], switch[m] * STEP_S - dt_s, searched])

    good = np.flatnonzero(ok & (gap >= robot.margin_m))
    if good.size:
        return taken(int(good[0]), 0.0)
    farthest = np.where(ok, _tie(gap), -np.inf)
    m = int(np.argmax(farthest))
    if farthest[m] > beat:
        return taken(m, searched)
    return without_a_new_one(searched)
