"""Differential-drive dynamics and the wheel PD of the paper's simulation (spec §9), for many robots.

The state of a fleet is a struct of arrays, one entry per robot: the pose ``(x, y, ψ)`` of the axle
midpoint in the ``map`` frame (REP 103: x forward, heading counter-clockwise from +x), its forward and
yaw rates ``(v, ω)``, and the wheel angles ``(φ_r, φ_l)``. Newton–Euler with the centre of mass on the
axle (Table I gives no offset) and rolling without slip:

    (M + 2 I_y / R²) v̇ = (τ_r + τ_l) / R,        (I_z + I_y D² / (2 R²)) ω̇ = (D / 2) (τ_r − τ_l) / R

with optional viscous friction at each wheel. The controller runs at the tick (5 ms at 200 Hz) and
holds its torques while the plant is integrated with RK4 over fixed substeps (1 ms by default); the
``kinematic`` mode is the idealised model of the paper's Figure 9: wheel speeds applied directly.

The model itself is written once, in the on-line engine (:mod:`fingerdrive.online.plant`); this module
holds its parameters and state, and :func:`drive_wheels` runs it for a fleet outside the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from fingerdrive import _check
from fingerdrive._check import FloatArray
from fingerdrive.errors import ParameterError
from fingerdrive.world.robot import RobotArrays, Robots

__all__ = [
    "ControllerParams",
    "PDMode",
    "PlantState",
    "drive_wheels",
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

    def engine_values(self) -> dict[str, float]:
        """The on-line engine's parameters for these settings, by their names in ``online/layout.pxd``."""
        return {
            "kp_n_m_rad": self.kp_n_m_rad,
            "kd_n_m_s_rad": self.kd_n_m_s_rad,
            "max_lag_rad": self.max_lag_rad,
            "pd_velocity": float(self.mode == "velocity"),
            "substeps": float(self.substeps),
            "wheel_friction_n_m_s_rad": self.wheel_friction_n_m_s_rad,
        }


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


def drive_wheels(
    plant: PlantState,
    robots: RobotArrays,
    controller: ControllerParams,
    ref_angle_rad: FloatArray,
    prev_rate_error_rad_s: FloatArray,
    v_right_m_s: FloatArray,
    v_left_m_s: FloatArray,
    dt_s: float,
) -> tuple[FloatArray, FloatArray]:
    """One tick of every robot of ``plant`` (updated in place) towards the rim speeds, m/s, by the
    on-line engine's wheel PD and plant (:func:`fingerdrive.online.plant.drive_wheels`): the torques
    ``(τ_r, τ_l)``, N m. ``ref_angle_rad`` and ``prev_rate_error_rad_s`` (``(n, 2)`` C-contiguous
    float64, right and left) are the controllers' state and are updated in place."""
    from fingerdrive.online import plant as online_plant
    from fingerdrive.online.layout import param_vector

    par = param_vector({**controller.engine_values(), "dt_s": dt_s})
    n = plant.n
    for name in plant.__dataclass_fields__:
        setattr(plant, name, np.ascontiguousarray(getattr(plant, name), dtype=np.float64))
    pl = online_plant.Plant(  # type: ignore[no-untyped-call]
        plant.x_m,
        plant.y_m,
        plant.heading_rad,
        plant.speed_m_s,
        plant.yaw_rate_rad_s,
        plant.wheel_right_rad,
        plant.wheel_left_rad,
    )
    tau = np.empty(2 * n)
    online_plant.drive_wheels(
        pl,
        np.ascontiguousarray(v_right_m_s, dtype=np.float64).reshape(n),
        np.ascontiguousarray(v_left_m_s, dtype=np.float64).reshape(n),
        robots.matrix().reshape(-1),
        par,
        ref_angle_rad.reshape(-1),
        prev_rate_error_rad_s.reshape(-1),
        tau,
    )
    return tau[0::2].copy(), tau[1::2].copy()
