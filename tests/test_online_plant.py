"""online/plant: compiled and interpreted agree (RK4 dynamics, kinematic arc, wheel PD with its speed
governor) robot by robot, and ``drive_wheels`` is the PD and the dynamics of each robot in turn."""

from __future__ import annotations

import dataclasses
from types import ModuleType

import numpy as np
import pytest

from fingerdrive.online import layout
from fingerdrive.online import plant as compiled
from fingerdrive.world import dynamics
from fingerdrive.world.robot import RobotArrays, preset
from online_interpreted import load

N = 4
interpreted = load("plant")
ENGINES = [compiled, interpreted]
FIELDS = ("x_m", "y_m", "heading_rad", "speed_m_s", "yaw_rate_rad_s", "wheel_right_rad", "wheel_left_rad")


def _robots() -> RobotArrays:
    base = preset("pioneer-2dxe")
    fleet = [
        base,
        preset("pioneer-2dxe-fig9"),
        dataclasses.replace(base, track_m=0.4, mass_kg=12.0),
        dataclasses.replace(base, wheel_radius_m=0.05, max_torque_n_m=2.0),
    ]
    return RobotArrays.stack(fleet)


def _state(seed: int) -> dynamics.PlantState:
    rng = np.random.default_rng(seed)
    return dynamics.PlantState(
        x_m=rng.normal(0, 2, N),
        y_m=rng.normal(0, 2, N),
        heading_rad=rng.uniform(-np.pi, np.pi, N),
        speed_m_s=rng.uniform(-0.3, 0.8, N),
        yaw_rate_rad_s=rng.uniform(-1.0, 1.0, N),
        wheel_right_rad=rng.normal(0, 5, N),
        wheel_left_rad=rng.normal(0, 5, N),
    )


def _plant(engine: ModuleType, s: dynamics.PlantState) -> object:
    return engine.Plant(*(np.array(getattr(s, f), dtype=np.float64) for f in FIELDS))


def _arrays(p: object) -> list[np.ndarray]:
    return [np.asarray(getattr(p, a)) for a in ("x", "y", "psi", "v", "w", "pr", "pl")]


def _params(c: dynamics.ControllerParams, dt: float) -> np.ndarray:
    return layout.param_vector({**c.engine_values(), "dt_s": dt})


def test_compiled_is_compiled() -> None:
    assert compiled.__file__.endswith((".so", ".pyd")), "build the extension first (setup.py build_ext)"
    assert not interpreted.__file__.endswith((".so", ".pyd"))


def test_wheel_coupling_is_table_i_through_the_body() -> None:
    robots = _robots()
    matrix = robots.matrix().ravel()
    r, d, iy = robots.wheel_radius_m, robots.track_m, robots.wheel_inertia_kg_m2
    mass = robots.mass_kg + 2.0 * iy / r**2
    inertia = robots.yaw_inertia_kg_m2 + iy * d**2 / (2.0 * r**2)
    a = 1.0 / (r**2 * mass) + d**2 / (4.0 * r**2 * inertia)
    b = 1.0 / (r**2 * mass) - d**2 / (4.0 * r**2 * inertia)
    for i in range(N):
        got = [m.py_wheel_coupling(matrix, i * layout.R_COUNT) for m in ENGINES]
        assert got[0] == got[1]
        assert got[0] == pytest.approx((a[i], b[i]), rel=1e-12)


@pytest.mark.parametrize("friction", [0.0, 0.3])
def test_dynamic_step_compiled_matches_interpreted(friction: float) -> None:
    robots = _robots()
    matrix = robots.matrix().ravel()
    c = dynamics.ControllerParams(substeps=5, wheel_friction_n_m_s_rad=friction)
    dt = 0.005
    par = _params(c, dt)
    rng = np.random.default_rng(11)
    tau_r, tau_l = rng.uniform(-3, 3, N), rng.uniform(-3, 3, N)
    start = _state(1)
    results = []
    for m in ENGINES:
        p = _plant(m, start)
        for _ in range(3):
            for i in range(N):
                m.py_dynamic_step(p, i, tau_r[i], tau_l[i], matrix, i * layout.R_COUNT, par)
        results.append(_arrays(p))
    for got_c, got_i, f in zip(results[0], results[1], FIELDS, strict=True):
        np.testing.assert_array_equal(got_c, got_i)
        assert not np.array_equal(got_c, getattr(start, f)) or f in ("wheel_right_rad", "wheel_left_rad")


def test_kinematic_step_compiled_matches_interpreted() -> None:
    robots = _robots()
    matrix = robots.matrix().ravel()
    dt = 0.005
    # Straight (vr == vl: the series branch), turning, spinning in place, reversing.
    vr = np.array([0.4, 0.5, 0.3, -0.2])
    vl = np.array([0.4, 0.1, -0.3, -0.25])
    start = _state(2)
    results = []
    for m in ENGINES:
        p = _plant(m, start)
        for i in range(N):
            m.py_kinematic_step(p, i, vr[i], vl[i], matrix, i * layout.R_COUNT, dt)
        results.append(_arrays(p))
    for got_c, got_i in zip(results[0], results[1], strict=True):
        np.testing.assert_array_equal(got_c, got_i)
    # The speeds are applied directly: v and w are the pair's.
    np.testing.assert_allclose(results[0][3], 0.5 * (vr + vl), rtol=1e-12)
    np.testing.assert_allclose(results[0][4], (vr - vl) / robots.track_m, rtol=1e-12)


@pytest.mark.parametrize("mode", ["angle", "velocity"])
def test_pd_compiled_matches_interpreted(mode: str) -> None:
    robots = _robots()
    matrix = robots.matrix().ravel()
    c = dynamics.ControllerParams(mode=mode)  # type: ignore[arg-type]
    dt = 0.005
    par = _params(c, dt)
    s = _state(3)
    # Robot 0 at its top wheel speed (the governor holds it), the others below it.
    r0 = robots.wheel_radius_m[0]
    s.speed_m_s[0], s.yaw_rate_rad_s[0] = robots.max_wheel_speed_m_s[0] + 0.01, 0.0
    s.speed_m_s[1] = -robots.max_wheel_speed_m_s[1] - 0.01
    vr = np.array([0.8, -0.7, 0.2, 0.5])
    vl = np.array([0.8, -0.6, 0.4, -0.5])
    rng = np.random.default_rng(5)
    angle = np.column_stack([s.wheel_right_rad, s.wheel_left_rad])
    ref_angle0 = angle + rng.uniform(-0.1, 0.1, (N, 2))
    prev0 = rng.uniform(-1, 1, (N, 2))
    assert r0 > 0
    results = []
    for m in ENGINES:
        p = _plant(m, s)
        ra, pe = ref_angle0.ravel().copy(), prev0.ravel().copy()
        taus = [m.py_pd(p, i, vr[i], vl[i], matrix, i * layout.R_COUNT, par, ra, pe) for i in range(N)]
        results.append((np.array(taus), ra, pe))
    (tc, rac, pec), (ti, rai, pei) = results
    np.testing.assert_array_equal(tc, ti)
    np.testing.assert_array_equal(rac, rai)
    np.testing.assert_array_equal(pec, pei)
    # Within the torque bound; the reference angle dragged within max_lag of the wheel (anti-windup).
    assert (np.abs(tc) <= robots.max_torque_n_m[:, None] + 1e-12).all()
    assert (np.abs(rac - angle.ravel()) <= c.max_lag_rad + 1e-12).all()
    # The governor: robot 0, both wheels above the top speed, is not driven faster (each torque at most
    # the one that cancels the other's through the body, so their sum is not positive).
    assert tc[0].sum() <= 1e-12


def test_drive_wheels_is_the_pd_then_the_dynamics_of_each_robot() -> None:
    robots = _robots()
    matrix = robots.matrix().ravel()
    c = dynamics.ControllerParams()
    dt = 0.005
    par = _params(c, dt)
    vr = np.array([0.8, -0.7, 0.2, 0.5])
    vl = np.array([0.8, -0.6, 0.4, -0.5])
    one, many = _plant(compiled, _state(4)), _plant(compiled, _state(4))
    ra1, pe1, ra2, pe2 = (np.zeros(2 * N) for _ in range(4))
    tau = np.empty(2 * N)
    for _ in range(20):
        want = []
        for i in range(N):
            t = compiled.py_pd(one, i, vr[i], vl[i], matrix, i * layout.R_COUNT, par, ra1, pe1)
            compiled.py_dynamic_step(one, i, t[0], t[1], matrix, i * layout.R_COUNT, par)
            want += list(t)
        compiled.drive_wheels(many, vr, vl, matrix, par, ra2, pe2, tau)
        np.testing.assert_array_equal(tau, want)
    for a, b in zip(_arrays(one), _arrays(many), strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ra1, ra2)


def test_dynamics_drive_wheels_reaches_the_reference_speeds() -> None:
    robots = _robots()
    s = dynamics.PlantState.at_rest(np.zeros((N, 3)))
    ref_angle, prev = np.zeros((N, 2)), np.zeros((N, 2))
    vr, vl = np.full(N, 0.3), np.full(N, 0.2)
    for _ in range(400):
        tau_r, tau_l = dynamics.drive_wheels(
            s, robots, dynamics.ControllerParams(), ref_angle, prev, vr, vl, 0.005
        )
    right, left = s.wheel_speeds_m_s(robots)
    np.testing.assert_allclose(right, 0.3, atol=2e-3)
    np.testing.assert_allclose(left, 0.2, atol=2e-3)
    assert (np.abs(tau_r) <= robots.max_torque_n_m).all()
