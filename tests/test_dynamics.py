import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fingerdrive.errors import ParameterError
from fingerdrive.online import layout, plant
from fingerdrive.world.dynamics import ControllerParams, PlantState
from fingerdrive.world.robot import RobotArrays, RobotParams, preset, with_track

ROBOT = preset("pioneer-2dxe")
CTRL = ControllerParams()
FIELDS = ("x_m", "y_m", "heading_rad", "speed_m_s", "yaw_rate_rad_s", "wheel_right_rad", "wheel_left_rad")


def _params(c: ControllerParams, dt: float) -> np.ndarray:
    return layout.param_vector({**c.engine_values(), "dt_s": dt})


def _matrix(robot: RobotParams | RobotArrays) -> np.ndarray:
    arrays = robot if isinstance(robot, RobotArrays) else RobotArrays.stack([robot])
    return arrays.matrix().ravel()


def _plant(s: PlantState) -> object:
    for f in FIELDS:
        setattr(s, f, np.ascontiguousarray(getattr(s, f), dtype=np.float64))
    return plant.Plant(*(getattr(s, f) for f in FIELDS))


def dynamic_step(s, tau_r, tau_l, dt, robot, params):
    """The on-line engine's RK4 step of every robot of ``s`` (in place)."""
    pl, m, par = _plant(s), _matrix(robot), _params(params, dt)
    for i in range(s.n):
        plant.py_dynamic_step(pl, i, float(tau_r[i]), float(tau_l[i]), m, i * layout.R_COUNT, par)


def kinematic_step(s, vr, vl, dt, robot):
    """The on-line engine's kinematic arc of every robot of ``s`` (in place)."""
    pl, m = _plant(s), _matrix(robot)
    for i in range(s.n):
        plant.py_kinematic_step(pl, i, float(vr[i]), float(vl[i]), m, i * layout.R_COUNT, dt)


def run(torque_r, torque_l, seconds, *, robot=ROBOT, params=CTRL, dt=0.005):
    s = PlantState.at_rest([[0.0, 0.0, 0.0]])
    for _ in range(round(seconds / dt)):
        dynamic_step(s, np.array([torque_r]), np.array([torque_l]), dt, robot, params)
    return s


def test_equal_torques_drive_straight_at_the_table_i_acceleration():
    s = run(3.0, 3.0, 0.2)
    assert abs(s.y_m[0]) < 1e-12 and abs(s.heading_rad[0]) < 1e-12
    # (M + 2 Iy / R^2) dv/dt = 2 U / R: 6 / 0.1 / 10.5 = 5.71 m/s^2 (spec §9.2).
    assert s.speed_m_s[0] == pytest.approx(0.2 * 60.0 / 10.5, rel=1e-9)
    assert s.x_m[0] == pytest.approx(0.5 * 60.0 / 10.5 * 0.2**2, rel=1e-9)


def test_opposite_torques_spin_in_place():
    s = run(3.0, -3.0, 0.3)
    assert math.hypot(s.x_m[0], s.y_m[0]) < 1e-12
    assert abs(s.speed_m_s[0]) < 1e-12
    # (Iz + Iy D^2 / (2 R^2)) dw/dt = (D / 2) (2 U) / R (spec §9.2).
    inertia = 1.0741 + 0.0075 * 0.4**2 / (2 * 0.1**2)
    assert s.yaw_rate_rad_s[0] == pytest.approx(0.3 * 0.2 * 6.0 / 0.1 / inertia, rel=1e-9)
    assert s.heading_rad[0] > 0


def test_rolling_without_slip_ties_wheel_angles_to_the_motion():
    s = PlantState.at_rest([[0.0, 0.0, 0.0]])
    travelled = 0.0
    for _ in range(200):
        x, y = s.x_m[0], s.y_m[0]
        dynamic_step(s, np.array([2.0]), np.array([1.0]), 0.005, ROBOT, CTRL)
        travelled += math.hypot(s.x_m[0] - x, s.y_m[0] - y)
    vr, vl = s.wheel_speeds_m_s(ROBOT)
    assert vr[0] > vl[0] > 0
    # The axle midpoint travels the mean of the two rims; its heading is their difference over the track.
    mean_rim = 0.5 * (s.wheel_right_rad[0] + s.wheel_left_rad[0]) * ROBOT.wheel_radius_m
    assert mean_rim == pytest.approx(travelled, rel=1e-4)
    diff = (s.wheel_right_rad[0] - s.wheel_left_rad[0]) * ROBOT.wheel_radius_m / ROBOT.track_m
    assert diff == pytest.approx(s.heading_rad[0], rel=1e-9)


def test_halving_the_substep_converges_at_fourth_order():
    ref = run(3.0, 1.0, 1.0, params=ControllerParams(substeps=40))
    errs = []
    for sub in (1, 2, 4):
        s = run(3.0, 1.0, 1.0, params=ControllerParams(substeps=sub))
        errs.append(math.hypot(s.x_m[0] - ref.x_m[0], s.y_m[0] - ref.y_m[0]))
    assert errs[0] > errs[1] > errs[2]
    assert errs[0] / errs[1] > 8  # RK4: 16 in the limit


def test_the_track_can_be_read_as_b():
    assert with_track(ROBOT, "D").track_m == 0.4
    assert with_track(ROBOT, "b").track_m == 0.44
    a = run(3.0, -3.0, 0.3)
    b = run(3.0, -3.0, 0.3, robot=with_track(ROBOT, "b"))
    assert b.yaw_rate_rad_s[0] != a.yaw_rate_rad_s[0]


def test_per_robot_parameters_give_the_same_as_one_robot_each():
    fig9 = preset("pioneer-2dxe-fig9").replace(mass_kg=12.0)
    arrays = RobotArrays.stack([ROBOT, fig9])
    s = PlantState.at_rest([[0, 0, 0], [0, 0, 0]])
    for _ in range(100):
        dynamic_step(s, np.array([3.0, 3.0]), np.array([1.0, 1.0]), 0.005, arrays, CTRL)
    single = [run(3.0, 1.0, 0.5, robot=r) for r in (ROBOT, fig9)]
    for i, one in enumerate(single):
        assert s.x_m[i] == pytest.approx(one.x_m[0], rel=1e-12)
        assert s.heading_rad[i] == pytest.approx(one.heading_rad[0], rel=1e-12)


@given(
    st.floats(-1e3, 1e3),
    st.floats(-1e3, 1e3),
    st.floats(-100, 100),
    st.floats(-100, 100),
    st.sampled_from(["angle", "velocity"]),
)
def test_torques_never_exceed_the_bound(angle_err, rate_err, prev_err, umax_scale, mode):
    params = ControllerParams(mode=mode, max_lag_rad=1e4)
    robot = ROBOT.replace(max_torque_n_m=3.0)
    s = PlantState.at_rest([[0.0, 0.0, 0.0]])
    pl = _plant(s)
    # The wheels at rest; the reference angle ahead by angle_err, the reference speed rate_err.
    ref_angle = np.array([angle_err, -angle_err]) - rate_err * 0.005
    prev = np.array([prev_err, -prev_err])
    v = rate_err * robot.wheel_radius_m
    tau = plant.py_pd(pl, 0, v, -v, _matrix(robot), 0, _params(params, 0.005), ref_angle, prev)
    assert max(abs(tau[0]), abs(tau[1])) <= 3.0
    if abs(angle_err) > 1.0 and mode == "angle":
        assert max(abs(tau[0]), abs(tau[1])) == 3.0  # saturated


def test_kinematic_step_is_the_exact_arc():
    s = PlantState.at_rest([[1.0, 2.0, 0.5]])
    # Right 1.2, left 0.8 on a 0.4 m track: v = 1, w = 1 rad/s, radius 1 m.
    for _ in range(200):
        kinematic_step(s, np.array([1.2]), np.array([0.8]), 0.005, ROBOT)
    centre = np.array([1.0 - math.sin(0.5), 2.0 + math.cos(0.5)])
    assert math.hypot(s.x_m[0] - centre[0], s.y_m[0] - centre[1]) == pytest.approx(1.0, abs=1e-12)
    assert s.heading_rad[0] == pytest.approx(1.5, abs=1e-12)
    straight = PlantState.at_rest([[0.0, 0.0, 0.0]])
    kinematic_step(straight, np.array([2.0]), np.array([2.0]), 0.5, ROBOT)
    assert straight.x_m[0] == 1.0 and straight.y_m[0] == 0.0


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("kp_n_m_rad", -1.0),
        ("max_lag_rad", 0.0),
        ("mode", "torque"),
        ("substeps", 0),
        ("wheel_friction_n_m_s_rad", -1.0),
    ],
)
def test_bad_controller_parameters_are_refused(field, value):
    with pytest.raises(ParameterError, match=field):
        ControllerParams(**{field: value})


def test_bad_poses_are_refused():
    with pytest.raises(ParameterError, match="poses"):
        PlantState.at_rest([[0.0, math.nan, 0.0]])
