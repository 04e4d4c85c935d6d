"""Differential-drive dynamics and the wheel PD of the paper's simulation (spec §9), for many robots.

The state of a fleet is a struct of arrays, one entry per robot: the pose ``(x, y, ψ)`` of the axle
midpoint in the ``map`` frame (REP 103: x forward, heading counter-clockwise from +x), its forward and
yaw rates ``(v, ω)``, and the wheel angles ``(φ_r, φ_l)``. Newton–Euler with the centre of mass on the
axle (Table I gives no offset) and rolling without slip:

    (M + 2 I_y / R²) v̇ = (τ_r + τ_l) / R,        (I_z + I_y D² / (2 R²)) ω̇ = (D / 2) (τ_r − τ_l) / R

with optional viscous friction at each wheel. The controller runs at the tick (5 ms at 200 Hz) and
holds its torques while the plant is integrated with RK4 over fixed substeps (1 ms by default).
:func:`kinematic_step` is the idealised model of the paper's Figure 9: wheel speeds applied directly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from . import _check
from ._check import FloatArray
from .errors import ParameterError
from .robot import Robots

__all__ = [
    "ControllerParams",
    "PDMode",
    "PlantState",
    "dynamic_step",
    "kinematic_step",
    "pd_torques",
    "speed_governor",
    "wheel_coupling",
]

PDMode = Literal["angle", "velocity"]
_PD_MODES: tuple[str, ...] = ("angle", "velocity")


@dataclass(frozen=True, kw_only=True)
class ControllerParams:
    """The wheel PD with its torque bound (spec §9.3) and the plant integration.

    Attributes:
        kp_n_m_rad: Proportional gain on the wheel-angle error, N m/rad (``angle`` mode), or on the
            wheel-speed error, N m s/rad (``velocity`` mode).
        kd_n_m_s_rad: Derivative gain on the wheel-speed error, N m s/rad (``angle`` mode), or on its
            rate, N m s²/rad (``velocity`` mode).
        max_lag_rad: Anti-windup: the reference angle is dragged to stay within this of the wheel, rad.
            The spec's 0.5 rad lets the wheels overshoot V_max by about 23 % after a torque-limited
            start (the stored angle error is paid back); 0.05 rad keeps it within about 2 %.
        mode: ``angle`` tracks the integrated wheel-speed reference (default); ``velocity`` tracks the
            speed reference alone.
        substeps: RK4 substeps of the plant per control tick (5 → 1 kHz at 200 Hz).
        wheel_friction_n_m_s_rad: Viscous friction at each wheel, N m s/rad (0: none, the default).
    """

    kp_n_m_rad: float = 40.0
    kd_n_m_s_rad: float = 4.0
    max_lag_rad: float = 0.05
    mode: PDMode = "angle"
    substeps: int = 5
    wheel_friction_n_m_s_rad: float = 0.0

    def __post_init__(self) -> None:
        _check.non_negative("kp_n_m_rad", self.kp_n_m_rad, "N m/rad")
        _check.non_negative("kd_n_m_s_rad", self.kd_n_m_s_rad, "N m s/rad")
        _check.positive("max_lag_rad", self.max_lag_rad, "rad")
        _check.one_of("mode", self.mode, _PD_MODES)
        _check.positive_int("substeps", self.substeps)
        _check.non_negative("wheel_friction_n_m_s_rad", self.wheel_friction_n_m_s_rad, "N m s/rad")


@dataclass(eq=False)
class PlantState:
    """Positions and rates of ``n`` robots, one array entry each (mutated in place by the steps).

    Attributes:
        x_m, y_m, heading_rad: Pose of the axle midpoint in the ``map`` frame.
        speed_m_s, yaw_rate_rad_s: Forward speed and yaw rate.
        wheel_right_rad, wheel_left_rad: Wheel angles.
    """

    x_m: FloatArray
    y_m: FloatArray
    heading_rad: FloatArray
    speed_m_s: FloatArray
    yaw_rate_rad_s: FloatArray
    wheel_right_rad: FloatArray
    wheel_left_rad: FloatArray

    @classmethod
    def at_rest(cls, poses: object) -> PlantState:
        """Robots at rest at ``poses``, ``(n, 3)`` rows of ``x_m, y_m, heading_rad``."""
        p = np.array(poses, dtype=np.float64, ndmin=2)
        if p.ndim != 2 or p.shape[1] != 3 or not np.isfinite(p).all():
            raise ParameterError(f"poses must be finite (n, 3) rows of x_m, y_m, heading_rad, got {p.shape}")
        n = p.shape[0]
        return cls(*(p[:, i].copy() for i in range(3)), *(np.zeros(n) for _ in range(4)))

    @property
    def n(self) -> int:
        return int(self.x_m.shape[0])

    def positions_m(self) -> FloatArray:
        return np.column_stack([self.x_m, self.y_m])

    def wheel_speeds_m_s(self, robot: Robots) -> tuple[FloatArray, FloatArray]:
        """Rim speeds ``(V_r, V_l)``, m/s, from the body rates."""
        half = 0.5 * robot.track_m * self.yaw_rate_rad_s
        return self.speed_m_s + half, self.speed_m_s - half

    def append(self, other: PlantState) -> None:
        for name in self.__dataclass_fields__:
            setattr(self, name, np.concatenate([getattr(self, name), getattr(other, name)]))

    def select(self, keep: object) -> None:
        for name in self.__dataclass_fields__:
            setattr(self, name, getattr(self, name)[keep])


def pd_torques(
    ref_angle_rad: FloatArray,
    ref_rate_rad_s: FloatArray,
    angle_rad: FloatArray,
    rate_rad_s: FloatArray,
    prev_rate_error_rad_s: FloatArray,
    dt_s: float,
    params: ControllerParams,
    max_torque_n_m: object,
) -> FloatArray:
    """Wheel torques ``sat(Kp e + Kd ė)``, N m, each within ``±U_max`` (spec §9.3).

    ``angle`` mode: ``e`` is the angle error, ``ė`` the speed error. ``velocity`` mode: ``e`` is the
    speed error, ``ė`` its change since the previous tick.
    """
    rate_error = ref_rate_rad_s - rate_rad_s
    if params.mode == "angle":
        raw = params.kp_n_m_rad * (ref_angle_rad - angle_rad) + params.kd_n_m_s_rad * rate_error
    else:
        raw = (
            params.kp_n_m_rad * rate_error + params.kd_n_m_s_rad * (rate_error - prev_rate_error_rad_s) / dt_s
        )
    umax = np.asarray(max_torque_n_m, dtype=np.float64)
    out: FloatArray = np.clip(raw, -umax, umax)
    return out


def _body_inertia(robot: Robots) -> tuple[FloatArray, FloatArray]:
    """The mass and yaw inertia the wheel torques drive, the wheels' own included: kg, kg m²."""
    r = np.asarray(robot.wheel_radius_m)
    wheel = np.asarray(robot.wheel_inertia_kg_m2)
    mass = robot.mass_kg + 2.0 * wheel / r**2
    inertia = robot.yaw_inertia_kg_m2 + wheel * np.asarray(robot.track_m) ** 2 / (2.0 * r**2)
    return mass, inertia


def wheel_coupling(robot: Robots) -> tuple[FloatArray, FloatArray]:
    """``(a, b)`` of the wheel accelerations ``φ̈_r = a τ_r + b τ_l``, ``φ̈_l = b τ_r + a τ_l``,
    rad/s² per N m."""
    r, d = np.asarray(robot.wheel_radius_m), np.asarray(robot.track_m)
    mass, inertia = _body_inertia(robot)
    common, differential = 1.0 / (r**2 * mass), d**2 / (4.0 * r**2 * inertia)
    return np.asarray(common + differential), np.asarray(common - differential)


def speed_governor(
    torque_n_m: FloatArray,
    rate_rad_s: FloatArray,
    max_rate_rad_s: object,
    robot: Robots,
    max_torque_n_m: object,
) -> FloatArray:
    """Torques ``(n, 2)`` (right, left) changed so that a wheel at ``±max_rate_rad_s`` (``V_max / R``)
    does not speed up further, as a motor at its no-load speed: its torque is lowered to the one that
    cancels what the other wheel's torque does to it through the body. Within a tick it can still gain
    the acceleration of the other wheel's change, about 0.03 m/s on the Pioneer (spec §9.3 has no such
    limit; without it the PD overshoots V_max by several per cent)."""
    a, b = wheel_coupling(robot)
    ratio = np.broadcast_to(b / a, torque_n_m.shape[:1])[:, None]
    other = torque_n_m[:, ::-1]
    hold = -ratio * other  # the torque that keeps this wheel's speed
    limit = np.asarray(max_rate_rad_s, dtype=np.float64)
    umax = np.asarray(max_torque_n_m, dtype=np.float64)
    fast = rate_rad_s >= limit
    slow = rate_rad_s <= -limit
    out = np.where(
        fast, np.minimum(torque_n_m, hold), np.where(slow, np.maximum(torque_n_m, hold), torque_n_m)
    )
    result: FloatArray = np.clip(out, -umax, umax)
    return result


def wheel_pd(
    plant: PlantState,
    robot: Robots,
    controller: ControllerParams,
    ref_angle_rad: FloatArray,
    prev_rate_error_rad_s: FloatArray,
    v_right_m_s: FloatArray,
    v_left_m_s: FloatArray,
    dt_s: float,
) -> tuple[FloatArray, FloatArray]:
    """One tick of the wheel controllers: torques ``(τ_r, τ_l)``, N m, that drive the rim speeds to the
    references. ``ref_angle_rad`` and ``prev_rate_error_rad_s`` (``(n, 2)``, right and left) are the
    controllers' state and are updated in place."""
    r = np.asarray(robot.wheel_radius_m)
    ref_rate = np.column_stack([v_right_m_s, v_left_m_s]) / np.reshape(r, (-1, 1))
    angle = np.column_stack([plant.wheel_right_rad, plant.wheel_left_rad])
    v_r, v_l = plant.wheel_speeds_m_s(robot)
    rate = np.column_stack([v_r, v_l]) / np.reshape(r, (-1, 1))
    # The reference angle integrates the reference speed; anti-windup drags it within max_lag.
    lag = controller.max_lag_rad
    ref_angle_rad[:] = np.clip(ref_angle_rad + ref_rate * dt_s, angle - lag, angle + lag)
    umax = np.reshape(np.asarray(robot.max_torque_n_m, dtype=np.float64), (-1, 1))
    tau = pd_torques(ref_angle_rad, ref_rate, angle, rate, prev_rate_error_rad_s, dt_s, controller, umax)
    tau = speed_governor(
        tau, rate, np.reshape(np.asarray(robot.max_wheel_speed_m_s) / r, (-1, 1)), robot, umax
    )
    prev_rate_error_rad_s[:] = ref_rate - rate
    return tau[:, 0].copy(), tau[:, 1].copy()


def _derivatives(
    state: FloatArray, tau_r: FloatArray, tau_l: FloatArray, robot: Robots, friction: float
) -> FloatArray:
    """d/dt of the rows ``(x, y, ψ, v, ω, φ_r, φ_l)`` of ``state``, shape ``(7, n)``."""
    _, _, psi, v, w, _, _ = state
    r, half_track = robot.wheel_radius_m, 0.5 * robot.track_m
    rate_r = (v + w * half_track) / r
    rate_l = (v - w * half_track) / r
    tr = tau_r - friction * rate_r
    tl = tau_l - friction * rate_l
    mass, inertia = _body_inertia(robot)
    return np.stack(
        [
            v * np.cos(psi),
            v * np.sin(psi),
            w,
            (tr + tl) / (r * mass),
            half_track * (tr - tl) / (r * inertia),
            rate_r,
            rate_l,
        ]
    )


def _pack(s: PlantState) -> FloatArray:
    return np.stack(
        [s.x_m, s.y_m, s.heading_rad, s.speed_m_s, s.yaw_rate_rad_s, s.wheel_right_rad, s.wheel_left_rad]
    )


def _unpack(y: FloatArray, s: PlantState) -> None:
    s.x_m, s.y_m, s.heading_rad, s.speed_m_s, s.yaw_rate_rad_s, s.wheel_right_rad, s.wheel_left_rad = (
        y[i].copy() for i in range(7)
    )


def dynamic_step(
    state: PlantState,
    torque_right_n_m: FloatArray,
    torque_left_n_m: FloatArray,
    dt_s: float,
    robot: Robots,
    params: ControllerParams,
) -> None:
    """Advance ``state`` by ``dt_s`` under torques held constant, RK4 with ``params.substeps`` substeps."""
    y = _pack(state)
    h = dt_s / params.substeps
    fr = params.wheel_friction_n_m_s_rad
    for _ in range(params.substeps):
        k1 = _derivatives(y, torque_right_n_m, torque_left_n_m, robot, fr)
        k2 = _derivatives(y + 0.5 * h * k1, torque_right_n_m, torque_left_n_m, robot, fr)
        k3 = _derivatives(y + 0.5 * h * k2, torque_right_n_m, torque_left_n_m, robot, fr)
        k4 = _derivatives(y + h * k3, torque_right_n_m, torque_left_n_m, robot, fr)
        y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    _unpack(y, state)


def kinematic_step(
    state: PlantState, v_right_m_s: FloatArray, v_left_m_s: FloatArray, dt_s: float, robot: Robots
) -> None:
    """Apply wheel speeds directly for ``dt_s`` (the paper's Figure 9): the exact arc of a unicycle."""
    v = 0.5 * (v_right_m_s + v_left_m_s)
    w = (v_right_m_s - v_left_m_s) / robot.track_m
    dpsi = w * dt_s
    # sin(x)/x written to stay exact for straight runs (dpsi = 0).
    small = np.abs(dpsi) < 1e-9
    safe = np.where(small, 1.0, dpsi)
    sinc = np.where(small, 1.0 - dpsi**2 / 6.0, np.sin(safe) / safe)
    cosc = np.where(small, dpsi / 2.0, (1.0 - np.cos(safe)) / safe)
    psi = state.heading_rad
    dist = v * dt_s
    state.x_m = state.x_m + dist * (np.cos(psi) * sinc - np.sin(psi) * cosc)
    state.y_m = state.y_m + dist * (np.sin(psi) * sinc + np.cos(psi) * cosc)
    state.heading_rad = psi + dpsi
    state.speed_m_s = np.asarray(v, dtype=np.float64).copy()
    state.yaw_rate_rad_s = np.asarray(w, dtype=np.float64).copy()
    state.wheel_right_rad = state.wheel_right_rad + v_right_m_s * dt_s / robot.wheel_radius_m
    state.wheel_left_rad = state.wheel_left_rad + v_left_m_s * dt_s / robot.wheel_radius_m
