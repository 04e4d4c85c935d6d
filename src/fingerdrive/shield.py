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
nearer a static obstacle than the shield otherwise keeps, down to a floor (``SHIELD_STATIC_FLOOR_M``): beside
a circle, the only ways clear of a disc may pass nearer the circle than the clearance.

Later predicted gaps get a credit (``SHIELD_LATER_M_S``): a meeting 2 s away can still be mended next tick.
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
bound lets them, coupled through the body (``online.shield.ramp_to``): the Pioneer's PD saturates, so a
ramp at ``max_accel_m_s2`` for each wheel on its own strays by metres over the horizon and the escapes
found under it are left after a tick or two; the coupled ramp stays within 2.4 cm over 2 s. Circles
are judged by their true distance along the path. The other static obstacles (polygons, the map,
sensed points) by their distance at the robot's present position, extended along the surface normal:
for a convex obstacle that is a lower bound of the true distance, which can forbid the way out between
two circles. The workspace edge is exact.

Why each rule, and what was measured and tried: ``docs/decisions/0001`` to ``0008``.

The shield is written once, in the on-line engine (:mod:`fingerdrive.online.shield`, one robot at a
time), which leaves out the discs that cannot come within the margin and the static obstacles the
robot cannot come nearer than allowed to within the horizon, tries the pairs nearest first and gives
up on an escape's first pair as soon as its first phase fails, which changes no choice. This module
names its public constants.
"""

from __future__ import annotations

from typing import Literal

__all__ = [
    "ESCAPE_BLOCKS",
    "ESCAPE_FLEET_BLOCKS",
    "ESCAPE_SWITCH_STEPS",
    "GRID",
    "STEP_S",
    "WheelResponse",
]

#: How the shield predicts the wheels: ``torque``, both driven at ``U_max`` through the body, as the
#: simulator's PD drives them far from their references; ``ramp``, each at ``max_accel_m_s2`` on its
#: own, for a robot whose own controller ramps its wheels.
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
