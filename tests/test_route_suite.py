"""The closed-loop suite of bench/bench_tracking.py, as properties: every route of the suite is driven
to its goal in the dynamic simulation, close to the planned path, within the wheel-speed limit."""

import numpy as np
import pytest

from fingerdrive.online.tracker import DYNAMIC_TRACKING, Status
from fingerdrive.planning.bezier import sample
from fingerdrive.planning.mapping import Workspace
from fingerdrive.sim.fleet import Simulator
from fingerdrive.synthetic import route_suite
from fingerdrive.world.obstacles import World
from fingerdrive.world.robot import preset

ROBOT = preset("pioneer-2dxe")


def test_the_suite_is_reproducible_and_inside_the_workspace():
    a, b = route_suite(5, seed=11, robot=ROBOT), route_suite(5, seed=11, robot=ROBOT)
    for (pa, sa), (pb, sb) in zip(a, b, strict=True):
        assert sa == sb and np.array_equal(pa.segments_m, pb.segments_m)
        assert Workspace().contains(pa.waypoints_m).all()
        assert (np.hypot(*np.diff(pa.waypoints_m, axis=0).T) >= 1.5 - 1e-9).all()


@pytest.mark.slow
def test_every_route_of_the_suite_is_followed_to_its_goal():
    for plan, pose in route_suite(20, seed=11, robot=ROBOT):
        sim = Simulator(World(Workspace()), tracker_params=DYNAMIC_TRACKING)
        sim.add_robot("r", ROBOT, pose)
        sim.follow("r", plan)
        path = sample(plan.segments_m, 200)
        worst_error = worst_wheel = 0.0
        for _ in range(int((plan.profile.duration_s * 2 + 10) / sim.dt_s)):
            sim.step()
            p = sim.plant
            worst_error = max(worst_error, float(np.hypot(*(path - [p.x_m[0], p.y_m[0]]).T).min()))
            vr, vl = p.wheel_speeds_m_s(sim.robots)
            worst_wheel = max(worst_wheel, float(max(abs(vr[0]), abs(vl[0]))))
            if sim.tracker.status[0] != Status.FOLLOWING:
                break
        assert sim.tracker.status[0] == Status.GOAL_REACHED, pose
        assert np.hypot(p.x_m[0] - plan.waypoints_m[-1, 0], p.y_m[0] - plan.waypoints_m[-1, 1]) < 0.05
        # bench/RESULTS.md: worst 0.56 m (a start facing 60° off the first leg); median 0.17 m.
        assert worst_error < 0.7
        # The speed governor lets a wheel gain at most ~0.03 m/s over V_max within a tick.
        assert worst_wheel <= ROBOT.max_wheel_speed_m_s + 0.035
