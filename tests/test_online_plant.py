"""online/plant: compiled and interpreted agree, and both match the NumPy model in dynamics.py (RK4
dynamics, kinematic arc, wheel PD with its speed governor) robot by robot."""

from __future__ import annotations

import dataclasses
from types import ModuleType

import numpy as np
import pytest

from fingerdrive import dynamics
from fingerdrive.online import layout
from fingerdrive.online import plant as compiled
from fingerdrive.robot import RobotArrays, preset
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
    par = np.zeros(layout.P_COUNT)
    par[layout.P_DT] = dt
    par[layout.P_KP] = c.kp_n_m_rad
    par[layout.P_KD] = c.kd_n_m_s_rad
    par[layout.P_MAX_LAG] = c.max_lag_rad
    par[layout.P_PD_VELOCITY] = 0.0 if c.mode == "angle" else 1.0
    par[layout.P_SUBSTEPS] = c.substeps
    par[layout.P_FRICTION] = c.wheel_friction_n_m_s_rad
    return par


def test_compiled_is_compiled() -> None:
    assert compiled.__file__.endswith((".so", ".pyd")), "build the extension first (setup.py build_ext)"
    assert not interpreted.__file__.endswith((".so", ".pyd"))


def test_wheel_coupling_matches_numpy() -> None:
    robots = _robots()
    matrix = robots.matrix().ravel()
    a, b = dynamics.wheel_coupling(robots)
    for i in range(N):
        got = [m.py_wheel_coupling(matrix, i * layout.R_COUNT) for m in ENGINES]
        assert got[0] == got[1]
        assert got[0] == pytest.approx((a[i], b[i]), rel=1e-12)


@pytest.mark.parametrize("friction", [0.0, 0.3])
def test_dynamic_step_matches_numpy(friction: float) -> None:
    robots = _robots()
    matrix = robots.matrix().ravel()
    c = dynamics.ControllerParams(substeps=5, wheel_friction_n_m_s_rad=friction)
    dt = 0.005
    par = _params(c, dt)
    rng = np.random.default_rng(11)
    tau_r, tau_l = rng.uniform(-3, 3, N), rng.uniform(-3, 3, N)
    ref = _state(1)
    start = dataclasses.replace(ref, **{f: getattr(ref, f).copy() for f in FIELDS})
    for _ in range(3):
        dynamics.dynamic_step(ref, tau_r, tau_l, dt, robots, c)
    results = []
    for m in ENGINES:
        p = _plant(m, start)
        for _ in range(3):
            for i in range(N):
                m.py_dynamic_step(p, i, tau_r[i], tau_l[i], matrix, i * layout.R_COUNT, par)
        results.append(_arrays(p))
    for got_c, got_i, f in zip(results[0], results[1], FIELDS, strict=True):
        np.testing.assert_array_equal(got_c, got_i)
        np.testing.assert_allclose(got_c, getattr(ref, f), rtol=1e-12, atol=1e-12)


def test_kinematic_step_matches_numpy() -> None:
    robots = _robots()
    matrix = robots.matrix().ravel()
    dt = 0.005
    # Straight (vr == vl: the series branch), turning, spinning in place, reversing.
    vr = np.array([0.4, 0.5, 0.3, -0.2])
    vl = np.array([0.4, 0.1, -0.3, -0.25])
    ref = _state(2)
    start = dataclasses.replace(ref, **{f: getattr(ref, f).copy() for f in FIELDS})
    dynamics.kinematic_step(ref, vr, vl, dt, robots)
    results = []
    for m in ENGINES:
        p = _plant(m, start)
        for i in range(N):
            m.py_kinematic_step(p, i, vr[i], vl[i], matrix, i * layout.R_COUNT, dt)
        results.append(_arrays(p))
    for got_c, got_i, f in zip(results[0], results[1], FIELDS, strict=True):
        np.testing.assert_array_equal(got_c, got_i)
        np.testing.assert_allclose(got_c, getattr(ref, f), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("mode", ["angle", "velocity"])
def test_pd_matches_numpy(mode: str) -> None:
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
    ref_angle, prev = ref_angle0.copy(), prev0.copy()
    want_r, want_l = dynamics.wheel_pd(s, robots, c, ref_angle, prev, vr, vl, dt)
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
    np.testing.assert_allclose(tc, np.column_stack([want_r, want_l]), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(rac, ref_angle.ravel(), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(pec, prev.ravel(), rtol=1e-12, atol=1e-12)
