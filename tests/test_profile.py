import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from fingerdrive.errors import ParameterError
from fingerdrive.planning.bezier import control_points, curvature
from fingerdrive.planning.profile import centrifugal_limit, circumradius, eq8_wheel_speeds, speed_profile


def test_eq8_and_centrifugal_match_the_spec_table(golden):
    """Steady turn of radius R: eq. (8) realises curvature 1/R, then eq. (9) bounds V_f (spec §8.4)."""
    g = golden("turn_speeds.json")
    track, amax = g["track_m"], g["max_lateral_accel_m_s2"]
    for row in g["rows"]:
        r, vmax = row["radius_m"], row["v_max"]
        rate = vmax / r  # eq. (8) fixes kappa = rate / V_max
        vr, vl = eq8_wheel_speeds(rate, vmax, track)
        vf = (vr + vl) / 2
        scale = min(1.0, np.sqrt(amax * r) / vf)
        assert vf * scale == pytest.approx(row["v_f"], abs=g["tolerance_m_s"])
        assert vr * scale == pytest.approx(row["outer"], abs=g["tolerance_m_s"])
        assert vl * scale == pytest.approx(row["inner"], abs=g["tolerance_m_s"])


def test_eq8_symmetry_and_spin_limit():
    vr, vl = eq8_wheel_speeds(np.array([2.0, -2.0, 0.0, 1e9]), 1.6, 0.4)
    assert vr[0] == 1.6 and vl[1] == 1.6 and vr[1] == pytest.approx(vl[0])
    assert vr[2] == vl[2] == 1.6
    assert vl[3] == pytest.approx(-1.6, rel=1e-6)


def test_circumradius_of_points_on_a_circle():
    a = np.linspace(0, 2, 3)
    p = 3.0 * np.c_[np.cos(a), np.sin(a)]
    assert circumradius(p[0], p[1], p[2]) == pytest.approx(3.0)
    assert circumradius(np.zeros(2), np.ones(2), 2 * np.ones(2)) == np.inf


@given(st.floats(0.002, 0.5), st.floats(0.5, 3.0))
def test_three_point_fixed_point_satisfies_its_own_equation(turn_rad, vmax):
    dt, amax = 0.005, 3.0
    p_prev, p_now = np.array([-vmax * dt, 0.0]), np.zeros(2)
    direction = np.array([np.cos(turn_rad), np.sin(turn_rad)])
    vr, vl = eq8_wheel_speeds(turn_rad / dt, vmax, 0.4)
    vr2, vl2 = centrifugal_limit(
        vr, vl, p_prev=p_prev, p_now=p_now, direction=direction, dt_s=dt, max_lateral_accel_m_s2=amax
    )
    vf = (vr2 + vl2) / 2
    r = circumradius(p_prev, p_now, p_now + vf * dt * direction)
    assert vf**2 / r <= amax * (1 + 1e-3)
    assert vr2 / vl2 == pytest.approx(vr / vl) if vl != 0 else True


def test_spec_example_converges_to_1_265():
    """Spec §8.3: a 0.02 rad turn at 3 m/s converges to 1.265 m/s (faithful three-point mode)."""
    dt = 0.005
    vr, vl = np.array(3.0), np.array(3.0)
    d = np.array([np.cos(0.02), np.sin(0.02)])
    vr2, vl2 = centrifugal_limit(
        vr,
        vl,
        p_prev=np.array([-3 * dt, 0.0]),
        p_now=np.zeros(2),
        direction=d,
        dt_s=dt,
        max_lateral_accel_m_s2=3.0,
    )
    assert (vr2 + vl2) / 2 == pytest.approx(1.265, abs=2e-3)


@given(st.floats(0.01, 100.0), st.floats(0.5, 3.0))
def test_closed_form_keeps_v_omega_within_amax(rate, vmax):
    track, amax = 0.4, 3.0
    vr, vl = eq8_wheel_speeds(rate, vmax, track)
    vr2, vl2 = centrifugal_limit(
        vr,
        vl,
        p_prev=np.zeros(2),
        p_now=np.zeros(2),
        direction=np.array([1.0, 0]),
        dt_s=0.005,
        max_lateral_accel_m_s2=amax,
        mode="closed_form",
        turn_rate_rad_s=rate,
        max_wheel_speed_m_s=vmax,
    )
    v, omega = (vr2 + vl2) / 2, (vr2 - vl2) / track
    assert abs(v * omega) <= amax * (1 + 1e-9)
    assert max(abs(vr2), abs(vl2)) <= vmax + 1e-12


waypoint_sets = arrays(np.float64, st.tuples(st.integers(2, 8), st.just(2)), elements=st.floats(-15, 15))


@given(waypoint_sets, st.floats(0.5, 3.0), st.floats(0.5, 4.0))
def test_profile_respects_every_limit(w, vmax, acc):
    assume((np.hypot(*np.diff(w, axis=0).T) > 0.05).all())
    seg = control_points(w)
    track, alat = 0.4, 3.0
    p = speed_profile(
        seg, max_wheel_speed_m_s=vmax, track_m=track, max_lateral_accel_m_s2=alat, max_accel_m_s2=acc
    )
    n = len(p.s_m)
    for arr in (p.time_s, p.speed_m_s, p.left_wheel_m_s, p.right_wheel_m_s, p.curvature_1_m, p.t):
        assert len(arr) == n and np.isfinite(arr).all()
    assert (np.diff(p.s_m) >= 0).all() and (np.diff(p.time_s) >= 0).all()
    assert p.speed_m_s[0] == 0 and p.speed_m_s[-1] == 0
    assert np.maximum(np.abs(p.left_wheel_m_s), np.abs(p.right_wheel_m_s)).max() <= vmax * (1 + 1e-9)
    assert (p.speed_m_s**2 * np.abs(p.curvature_1_m) <= alat * (1 + 1e-9)).all()
    ds = np.diff(p.s_m)
    dv2 = np.diff(p.speed_m_s**2)
    ok = ds > 1e-12
    assert (dv2[ok] <= 2 * acc * ds[ok] * (1 + 1e-9) + 1e-12).all()
    assert (-dv2[ok] <= 2 * acc * ds[ok] * (1 + 1e-9) + 1e-12).all()


def test_straight_line_profile_is_trapezoidal():
    seg = control_points(np.array([[0, 0], [10, 0.0]]))
    p = speed_profile(seg, max_wheel_speed_m_s=1.6, track_m=0.4, max_lateral_accel_m_s2=3, max_accel_m_s2=2)
    # Accelerate 0 -> 1.6 over 0.64 m, cruise, decelerate: T = 10/1.6 + 1.6/2.
    assert p.duration_s == pytest.approx(10 / 1.6 + 1.6 / 2, rel=1e-3)
    assert p.speed_m_s.max() == pytest.approx(1.6)


def test_bad_limits():
    seg = control_points(np.array([[0, 0], [1, 0.0]]))
    with pytest.raises(ParameterError, match="max_wheel_speed_m_s must be > 0 m/s"):
        speed_profile(seg, max_wheel_speed_m_s=-0.3, track_m=0.4, max_lateral_accel_m_s2=3, max_accel_m_s2=2)


@given(waypoint_sets, st.floats(0.5, 3.0))
def test_limits_hold_between_the_samples_too(w, vmax):
    assume((np.hypot(*np.diff(w, axis=0).T) > 0.05).all())
    seg = control_points(w)
    track, alat = 0.4, 3.0
    p = speed_profile(
        seg, max_wheel_speed_m_s=vmax, track_m=track, max_lateral_accel_m_s2=alat, max_accel_m_s2=2.0
    )
    # Between samples v² is linear in s; check it against the curvature on a grid 3x finer than the guard's.
    t_end = np.where(p.segment[1:] == p.segment[:-1], p.t[1:], 1.0)
    frac = np.linspace(0.0, 1.0, 25)
    tt = p.t[:-1, None] + (t_end - p.t[:-1])[:, None] * frac
    k = np.abs(curvature(seg, p.segment[:-1, None], tt))
    v2 = p.speed_m_s[:-1, None] ** 2 + (p.speed_m_s[1:, None] ** 2 - p.speed_m_s[:-1, None] ** 2) * frac
    lim = np.minimum(vmax / (1 + 0.5 * track * k), np.sqrt(alat / np.maximum(k, 1e-300)))
    # 2 mm/s of slack: at a near-cusp (radius of microns, where the robot all but turns on the spot)
    # the peak can fall between the guard's points; the pointwise rule broke ordinary bends by 0.1 m/s.
    assert (np.sqrt(v2) <= lim * 1.02 + 2e-3).all()
