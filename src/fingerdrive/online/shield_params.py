"""A last check of each tick's wheel command against the moving discs (beyond the paper).

The motor schemas sum vectors; they do not look at where the robot will be. Among fast discs and
clutter that is not enough: a robot whose path crosses a disc's lane is pushed along the lane by the
disc's repulsion and pulled across it by the path, slows while its heading swings between the two, and
is caught. The shield predicts, over the dodge horizon, where the robot goes under its command and
where each disc goes on its present velocity. When the command would bring a disc within the collision
zone, it is replaced by the nearest wheel pair, on a grid over the whole wheel-speed range, that keeps
every disc and robot out of it without closing in on a static obstacle or the workspace edge. When no
pair held throughout does, the shield looks for an escape in two phases: one pair held for 0.1 to 0.8
s, then another (a robot wedged between circles must often turn before it can drive out of a disc's
lane); it keeps to the escape it found while it stays good. Until it finds one, it takes the manoeuvre
that keeps the discs farthest off, single pair or two phases. Static obstacles come first: where every
pair closes in on one, only those that close in least are considered. But the single pair that keeps
the discs farthest off, where none keeps them out, may come nearer a static obstacle than the shield
otherwise keeps, down to a floor (``ShieldParams.static_floor_m``): beside a circle, the only ways
clear of a disc may pass nearer the circle than the clearance.

Later predicted gaps get a credit (``ShieldParams.later_credit_m_s``): a meeting 2 s away can still be
mended next tick. But only while there is a way out then: a pair that ends the horizon nearer than the
margin to a disc and still closing on it gets no credit for that disc; otherwise a robot may creep
towards a disc, each pair clear by the credit, until none is.

Of a driving robot, only the shield, and the way back onto a goal behind the robot (decision 0038),
drive backwards. While a robot backs, a command that would close in on a static obstacle or the
edge makes it act too: the tracker's turn on the spot does not slow a backing robot (one wheel
speeds up as the other slows). The same holds for a robot at its
goal or ``BLOCKED`` that still moves either way: it was set moving by the shield, its dodge or its
back-off, and the dodge's turn on the spot may leave it driving on into a circle.

A disc is predicted on its present velocity, but a blind one turns without warning at its
waypoints: a robot driving or resting beside a disc's lane just beyond the margin has no escape once
the disc turns onto it. So a disc is kept out by as far again as it moves in
``ShieldParams.turn_s`` (0.15 s: 12 cm at 0.8 m/s), the time a robot needs to start getting out
of the way of a disc that has turned onto it. Robots are not widened: none turns blindly (how the
shield treats them follows).

Robots keep clear of one another by their schemas, so another robot makes the shield act as a disc
does only while the shield steers it: fleeing a disc, it does not keep clear, and the robot it backs
into makes way for it as for a disc. Any other robot makes it act only where the command is predicted
to end in contact with it, where the schemas' own keeping clear fails.

The robot is predicted as a differential drive whose wheels ramp to the commanded rim speeds, sampled
every ``ShieldParams.step_s``; the discs keep their velocity. In the simulator the wheels ramp as fast
as the torque bound lets them, coupled through the body (``online.shield.ramp_to``): the Pioneer's PD
saturates, so a ramp at ``max_accel_m_s2`` for each wheel on its own strays by metres over the horizon
and the escapes found under it are left after a tick or two; the coupled ramp stays within 2.4 cm over
2 s. Circles are judged by their true distance along the path. The other static obstacles (polygons,
the map, sensed points) by their distance at the robot's present position, extended along the surface
normal: for a convex obstacle that is a lower bound of the true distance, which can forbid the way out
between two circles. The workspace edge is exact.

Why each rule, and what was measured and tried: ``docs/decisions/0001`` to ``0008``.

The shield is written once, in the on-line engine (:mod:`fingerdrive.online.shield`, one robot at a
time), which leaves out the discs that cannot come within the margin and the static obstacles the
robot cannot come nearer than allowed to within the horizon, tries the pairs nearest first and gives
up on an escape's first pair as soon as its first phase fails, which changes no choice. This module
holds its knobs: :class:`ShieldParams`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from fingerdrive import _check
from fingerdrive.errors import ParameterError

__all__ = ["ShieldParams", "WheelResponse"]

#: How the shield predicts the wheels: ``torque``, both driven at ``U_max`` through the body, as the
#: simulator's PD drives them far from their references; ``ramp``, each at ``max_accel_m_s2`` on its
#: own, for a robot whose own controller ramps its wheels.
WheelResponse = Literal["torque", "ramp"]


@dataclass(frozen=True)
class ShieldParams:
    """Every knob of the shield (``TrackerParams.shield``). The defaults are what the safety bench
    measures; why each is what it is: ``docs/decisions/0001`` to ``0008``.

    Attributes:
        enabled: Check each command at all (``False``: the schemas' command goes to the wheels).
        turn_s: A moving disc (not a robot) is kept out of a zone widened by as far as it moves in this
            long, s: the time a robot needs to start getting out of the way of a blind disc that has
            turned onto it (12 cm at 0.8 m/s).
        wheel_response: How the wheels answer a command in the prediction (:data:`WheelResponse`).
        step_s: Prediction step, s: at the closing speeds here (up to 2.4 m/s) a disc moves 12 cm
            between samples, less than the collision zone's margin and the robot's radius together.
        grid: Wheel speeds per wheel in the candidate grid over ``[-V_max, V_max]``; odd, so that 0 is
            one of them.
        later_credit_m_s: A gap predicted t seconds ahead counts this much more per second, m/s: a
            meeting 2 s away can still be mended next tick.
        static_clearance_m: A pair may not bring the rim nearer than this to a static obstacle or the
            edge, nor nearer than it already is, m.
        static_floor_m: Where no pair keeps the discs out, the pair that keeps them farthest off may
            come this near, m (at most ``static_clearance_m``).
        hold: Moving away from last tick's choice costs this much of the distance from the command.
        hold_gap_m: Without a clear manoeuvre, one is given up for another only if that keeps the discs
            this much farther off, m.
        escape_switch_steps: Where no single pair keeps the discs out, an escape's first pair is held
            for one of these many steps (0.1 to 0.8 s), then the second: a robot wedged between circles
            must often turn before it can drive out of a disc's lane. Ascending, 1 to 5 of them.
        escape_blocks: (First pair, switch time) blocks of the escape search, each with every second
            pair, judged per robot and tick: the whole search (82 x 5 blocks, 33,620 manoeuvres) takes
            far longer than the 5 ms tick where there is no way out; with 16 it goes round in 26 ticks.
        escape_fleet_blocks: Blocks the search may take a tick over the whole fleet (about 3 ms of the
            tick at 48). Robots that searched last tick share it evenly; a robot that starts searching
            gets what they leave, in the fleet's order.
    """

    enabled: bool = True
    turn_s: float = 0.15
    wheel_response: WheelResponse = "torque"
    step_s: float = 0.05
    grid: int = 9
    later_credit_m_s: float = 0.1
    static_clearance_m: float = 0.05
    static_floor_m: float = 0.025
    hold: float = 1.0
    hold_gap_m: float = 0.02
    escape_switch_steps: tuple[int, ...] = (2, 4, 6, 10, 16)
    escape_blocks: int = 16
    escape_fleet_blocks: int = 48

    def __post_init__(self) -> None:
        _check.boolean("enabled", self.enabled)
        _check.non_negative("turn_s", self.turn_s, "s")
        _check.one_of("wheel_response", self.wheel_response, ("torque", "ramp"))
        _check.in_range("step_s", self.step_s, 1e-3, 1.0, "s")
        _check.positive_int("grid", self.grid)
        if self.grid < 3 or self.grid % 2 == 0 or self.grid > 21:
            raise ParameterError(f"grid must be odd, 3 to 21 (0 among the speeds), got {self.grid}")
        _check.non_negative("later_credit_m_s", self.later_credit_m_s, "m/s")
        _check.in_range("static_clearance_m", self.static_clearance_m, 0.0, 1.0, "m")
        _check.in_range("static_floor_m", self.static_floor_m, 0.0, self.static_clearance_m, "m")
        _check.non_negative("hold", self.hold)
        _check.non_negative("hold_gap_m", self.hold_gap_m, "m")
        steps = tuple(self.escape_switch_steps)
        object.__setattr__(self, "escape_switch_steps", steps)
        if (
            not 1 <= len(steps) <= MAX_SWITCHES
            or any(not isinstance(k, int) or isinstance(k, bool) or k < 1 for k in steps)
            or list(steps) != sorted(set(steps))
        ):
            raise ParameterError(
                f"escape_switch_steps must be 1 to {MAX_SWITCHES} ascending whole steps >= 1, got {steps!r}"
            )
        _check.positive_int("escape_blocks", self.escape_blocks)
        _check.positive_int("escape_fleet_blocks", self.escape_fleet_blocks)

    def engine_values(self) -> dict[str, float]:
        """The on-line engine's parameters for these knobs, by their names in ``online/layout.pxd``."""
        values = {
            "shield_enabled": float(self.enabled),
            "shield_turn_s": self.turn_s,
            "shield_torque_response": float(self.wheel_response == "torque"),
            "shield_step_s": self.step_s,
            "shield_grid": float(self.grid),
            "shield_later_credit_m_s": self.later_credit_m_s,
            "shield_static_clearance_m": self.static_clearance_m,
            "shield_static_floor_m": self.static_floor_m,
            "shield_hold": self.hold,
            "shield_hold_gap_m": self.hold_gap_m,
            "shield_escape_blocks": float(self.escape_blocks),
            "shield_escape_fleet_blocks": float(self.escape_fleet_blocks),
            "shield_escape_switches": float(len(self.escape_switch_steps)),
        }
        for k in range(MAX_SWITCHES):
            steps = self.escape_switch_steps
            values[f"shield_escape_switch_{k}"] = float(steps[k]) if k < len(steps) else 0.0
        return values


#: The most switch times an escape may have (the engine's parameter vector has room for this many).
MAX_SWITCHES = 5
