"""Speed profile along a path: ours (forward/backward min-plus passes) against toppra's time-optimal
parameterisation and WPILib's trajectory parameterizer (robotpy-wpimath), under the same limits, on
the same paths."""

from __future__ import annotations

import time

import numpy as np

from common import table, time_calls
from fingerdrive.planning.plan import plan_route
from fingerdrive.planning.profile import speed_profile
from fingerdrive.world.robot import preset

VMAX, TRACK, ALAT, ACC = 1.6, 0.4, 3.0, 2.0
SPACING_M = 0.05


def routes(n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    out = []
    for _ in range(n):
        pts = rng.uniform([1.0, 1.0], [14.0, 9.0], (int(rng.integers(3, 8)), 2))
        out.append(plan_route(pts, preset("pioneer-2dxe"), tolerance_m=0.01, extract=False).segments_m)
    return out


def limits(kappa: np.ndarray) -> np.ndarray:
    """The pointwise speed limit: outer wheel ≤ V_max and centripetal ≤ a_max."""
    out: np.ndarray = np.minimum(VMAX / (1.0 + 0.5 * TRACK * kappa), np.sqrt(ALAT / np.maximum(kappa, 1e-12)))
    return out


def ours(segs: np.ndarray):
    return speed_profile(
        segs,
        max_wheel_speed_m_s=VMAX,
        track_m=TRACK,
        max_lateral_accel_m_s2=ALAT,
        max_accel_m_s2=ACC,
        spacing_m=SPACING_M,
    )


def toppra_profile(s_ref: np.ndarray, vlim_ref: np.ndarray, length: float):
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    path = ta.SplineInterpolator(np.linspace(0.0, length, 20), np.linspace(0.0, length, 20)[:, None])
    vel = constraint.JointVelocityConstraintVarying(
        lambda s: np.array([[-np.interp(s, s_ref, vlim_ref), np.interp(s, s_ref, vlim_ref)]])
    )
    acc = constraint.JointAccelerationConstraint(np.array([[-ACC, ACC]]))
    grid = np.linspace(0.0, length, int(length / SPACING_M) + 1)
    inst = algo.TOPPRA([vel, acc], path, gridpoints=grid, parametrizer="ParametrizeConstAccel")
    return inst.compute_trajectory(0, 0)


def wpimath_profile(segs: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, float]:
    """WPILib on our exact path: each Bezier segment as the cubic Hermite spline it is (end points and
    end tangents 3 (P1 - P0), 3 (P3 - P2)), its spline sampler, then its time parameterizer with the
    differential-drive wheel-speed and centripetal constraints. Returns duration, s, v², seconds."""
    from wpimath.kinematics import DifferentialDriveKinematics
    from wpimath.spline import CubicHermiteSpline
    from wpimath.trajectory import TrajectoryGenerator, TrajectoryParameterizer
    from wpimath.trajectory.constraint import (
        CentripetalAccelerationConstraint,
        DifferentialDriveKinematicsConstraint,
    )

    t0 = time.perf_counter()
    splines = []
    for p0, p1, p2, p3 in segs:
        d0, d1 = 3.0 * (p1 - p0), 3.0 * (p3 - p2)
        splines.append(CubicHermiteSpline((p0[0], d0[0]), (p3[0], d1[0]), (p0[1], d0[1]), (p3[1], d1[1])))
    points = TrajectoryGenerator.splinePointsFromSplines(splines)
    constraints = [
        DifferentialDriveKinematicsConstraint(DifferentialDriveKinematics(TRACK), VMAX),
        CentripetalAccelerationConstraint(ALAT),
    ]
    traj = TrajectoryParameterizer.timeParameterizeTrajectory(points, constraints, 0.0, 0.0, VMAX, ACC, False)
    elapsed = time.perf_counter() - t0
    states = traj.states()
    xy = np.array([[st.pose.X(), st.pose.Y()] for st in states])
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    v2 = np.array([st.velocity for st in states]) ** 2
    return traj.totalTime(), s, v2, elapsed


def worst_violation(
    s: np.ndarray, v2: np.ndarray, s_ref: np.ndarray, vlim_ref: np.ndarray
) -> tuple[float, float]:
    """Largest relative excess over the speed limit on the dense reference grid (v² linear between
    samples, as constant acceleration gives), and over the acceleration bound between samples."""
    v_dense = np.sqrt(np.maximum(np.interp(s_ref, s, v2), 0.0))
    speed = float(np.max(v_dense / vlim_ref - 1.0))
    ds = np.diff(s)
    ok = ds > 1e-9
    accel = float(np.max(np.abs(np.diff(v2)[ok]) / (2.0 * ds[ok])) / ACC - 1.0)
    return max(speed, 0.0), max(accel, 0.0)


def run() -> str:
    import toppra as ta

    ta.setup_logging("WARNING")
    rows = []
    ratios, ours_t, top_t = [], [], []
    wpi_ratios, wpi_t = [], []
    worst = [0.0, 0.0, 0.0, 0.0]
    worst_wpi = [0.0, 0.0]
    for i, segs in enumerate(routes(20)):
        # The ground truth: curvature on a 5 mm grid, the same limits for both.
        dense = speed_profile(
            segs,
            max_wheel_speed_m_s=VMAX,
            track_m=TRACK,
            max_lateral_accel_m_s2=ALAT,
            max_accel_m_s2=ACC,
            spacing_m=0.005,
        )
        s_ref, vlim_ref = dense.s_m, limits(np.abs(dense.curvature_1_m))
        vlim_ref[[0, -1]] = np.maximum(vlim_ref[[0, -1]], 1e-9)
        length = float(s_ref[-1])
        p = ours(segs)
        t_ours = time_calls(lambda segs=segs: ours(segs), min_time_s=0.1, max_repeats=30).median_s
        t0 = time.perf_counter()
        traj = toppra_profile(s_ref, vlim_ref, length)
        t_top = time.perf_counter() - t0
        ts = np.linspace(0.0, traj.duration, 4000)
        s_top = traj(ts)[:, 0]
        v2_top = traj(ts, 1)[:, 0] ** 2
        vo = worst_violation(p.s_m, p.speed_m_s**2, s_ref, vlim_ref)
        vt = worst_violation(s_top, v2_top, s_ref, vlim_ref)
        t_wpi, s_wpi, v2_wpi, c_wpi = wpimath_profile(segs)
        c_wpi = min(c_wpi, *(wpimath_profile(segs)[3] for _ in range(4)))
        # Its chord lengths fall short of the arc by ~1e-5 relative: align the two arc-length axes.
        vw = worst_violation(s_wpi * (length / s_wpi[-1]), v2_wpi, s_ref, vlim_ref)
        worst_wpi = [max(worst_wpi[0], vw[0]), max(worst_wpi[1], vw[1])]
        wpi_ratios.append(p.duration_s / t_wpi)
        wpi_t.append(c_wpi)
        worst = [max(worst[0], vo[0]), max(worst[1], vo[1]), max(worst[2], vt[0]), max(worst[3], vt[1])]
        ratio = p.duration_s / traj.duration
        ratios.append(ratio)
        ours_t.append(t_ours)
        top_t.append(t_top)
        if i < 5:
            rows.append(
                [
                    f"{i}",
                    f"{length:.1f}",
                    f"{p.duration_s:.3f}",
                    f"{traj.duration:.3f}",
                    f"{ratio:.4f}",
                    f"{t_ours * 1e3:.2f}",
                    f"{t_top * 1e3:.1f}",
                    f"{t_wpi:.3f}",
                    f"{c_wpi * 1e3:.2f}",
                ]
            )
    speedup = float(np.median(np.array(top_t) / np.array(ours_t)))
    wpi_speed = float(np.median(np.array(wpi_t) / np.array(ours_t)))
    summary = (
        f"Over 20 routes: traversal time ours / toppra {min(ratios):.4f}–{max(ratios):.4f} (median "
        f"{np.median(ratios):.4f}; target ≤ 1.02). Compute time median {np.median(ours_t) * 1e3:.2f} ms "
        f"against {np.median(top_t) * 1e3:.1f} ms: toppra takes {speedup:.1f}× as long (target ≥ 10×). "
        "Worst violation on a 5 mm grid, speed limit / acceleration bound: ours "
        f"{worst[0]:.1e} / {worst[1]:.1e}, toppra {worst[2]:.1e} / {worst[3]:.1e} (relative).\n\n"
        f"WPILib (robotpy-wpimath, its TrajectoryParameterizer on the same splines): ours / WPILib traversal "
        f"time {min(wpi_ratios):.4f}–{max(wpi_ratios):.4f} (median {np.median(wpi_ratios):.4f}); compute "
        f"{np.median(wpi_t) * 1e3:.2f} ms median (WPILib takes {wpi_speed:.2f}× as long as ours); "
        f"worst violation speed / acceleration {worst_wpi[0]:.1e} / {worst_wpi[1]:.1e}."
    )
    return "\n\n".join(
        [
            "## Speed profile against toppra and WPILib",
            f"The same paths (random waypoints, our Bezier path), the same limits: each wheel ≤ {VMAX} m/s "
            f"on a {TRACK} m track, centripetal ≤ {ALAT} m/s², tangential ≤ {ACC} m/s², from rest to rest; "
            f"both on a {SPACING_M * 100:.0f} cm grid. toppra 0.6.10 gets the pointwise limit as a "
            "varying velocity constraint on s.",
            table(
                [
                    "route",
                    "length m",
                    "ours s",
                    "toppra s",
                    "ratio",
                    "ours ms",
                    "toppra ms",
                    "WPILib s",
                    "WPILib ms",
                ],
                rows,
            ),
            summary,
        ]
    )
