"""Differential-drive robot parameters and the named presets.

The paper's robot is a Pioneer 2-DXE (Table I). Every field is SI with the unit in its name; the
preset cites where each value comes from (spec §9.1 for the meanings chosen where Table I is terse).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from fingerdrive import _check
from fingerdrive._check import FloatArray
from fingerdrive.errors import ParameterError, UnknownPresetError

__all__ = [
    "PRESETS",
    "RobotArrays",
    "RobotParams",
    "Robots",
    "TrackFrom",
    "preset",
    "preset_names",
    "with_track",
]

TrackFrom = Literal["D", "b"]


@dataclass(frozen=True, kw_only=True)
class RobotParams:
    """A differential-drive robot.

    Attributes:
        name: Preset or user name, for records.
        track_m: Distance between the wheels, m (Table I's ``D``; eq. 8 uses ``D / 2`` as the lever arm).
        body_length_m: Footprint diameter, m (Table I's ``b``); the collision radius is half of it.
        wheel_radius_m: Wheel radius, m (Table I's ``R``).
        mass_kg: Total mass, kg (``M``).
        yaw_inertia_kg_m2: Yaw inertia of the platform about the axle midpoint, kg m² (``I_z``).
        wheel_inertia_kg_m2: Spin inertia of one wheel with its drive, kg m² (``I_y``).
        max_wheel_speed_m_s: Wheel rim speed limit, m/s (``V_max``).
        max_torque_n_m: Torque bound per wheel, N m (``U_max``).
        max_lateral_accel_m_s2: Centrifugal acceleration bound of eq. (9), m/s².
        max_accel_m_s2: Tangential acceleration (and deceleration) bound of the speed profile, m/s².
        source: Where the values come from.
    """

    name: str = "custom"
    track_m: float
    body_length_m: float
    wheel_radius_m: float
    mass_kg: float
    yaw_inertia_kg_m2: float
    wheel_inertia_kg_m2: float
    max_wheel_speed_m_s: float
    max_torque_n_m: float
    max_lateral_accel_m_s2: float = 3.0
    max_accel_m_s2: float = 2.0
    source: str = ""

    def __post_init__(self) -> None:
        for f, unit in (
            ("track_m", "m"),
            ("body_length_m", "m"),
            ("wheel_radius_m", "m"),
            ("mass_kg", "kg"),
            ("yaw_inertia_kg_m2", "kg m^2"),
            ("wheel_inertia_kg_m2", "kg m^2"),
            ("max_wheel_speed_m_s", "m/s"),
            ("max_torque_n_m", "N m"),
            ("max_lateral_accel_m_s2", "m/s^2"),
            ("max_accel_m_s2", "m/s^2"),
        ):
            _check.positive(f, getattr(self, f), unit)

    @property
    def radius_m(self) -> float:
        """Collision radius, m: half the footprint."""
        return 0.5 * self.body_length_m

    def replace(self, **changes: object) -> RobotParams:
        """A copy with some fields changed (validated again); unknown field names raise ParameterError."""
        known = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise ParameterError(
                f"unknown robot parameter(s): {', '.join(unknown)}; known: {', '.join(sorted(known))}"
            )
        return dataclasses.replace(self, **changes)  # type: ignore[arg-type]


_TABLE_I = (
    "Hwang, Arkin & Kwon, 'Mobile robots at your fingertip', IROS 2003, Table I (Pioneer 2-DXE): "
    "D=0.4 m, b=0.44 m, R=0.1 m, M=9 kg, Iz=1.0741 kg m^2, Iy=0.0075 kg m^2, Vmax=1.6 m/s, Umax=3 N m. "
    "a_max=3 m/s^2 is the paper's Fig. 9 value, assumed for Fig. 10 (spec §8.4, §12.11); "
    "the 2 m/s^2 tangential bound is fingerdrive's choice (spec §9.3)."
)

PRESETS: dict[str, RobotParams] = {
    "pioneer-2dxe": RobotParams(
        name="pioneer-2dxe",
        track_m=0.4,
        body_length_m=0.44,
        wheel_radius_m=0.1,
        mass_kg=9.0,
        yaw_inertia_kg_m2=1.0741,
        wheel_inertia_kg_m2=0.0075,
        max_wheel_speed_m_s=1.6,
        max_torque_n_m=3.0,
        max_lateral_accel_m_s2=3.0,
        max_accel_m_s2=2.0,
        source=_TABLE_I,
    ),
}
# Figure 9 of the paper runs the same robot idealised, with V_max = 3 m/s and a_max = 3 m/s².
PRESETS["pioneer-2dxe-fig9"] = PRESETS["pioneer-2dxe"].replace(
    name="pioneer-2dxe-fig9",
    max_wheel_speed_m_s=3.0,
    source=_TABLE_I + " Fig. 9 variant: Vmax=3 m/s, a_max=3 m/s^2 (paper Sec. III.D).",
)


def preset_names() -> list[str]:
    return sorted(PRESETS)


def preset(name: str) -> RobotParams:
    """The registered preset ``name``.

    Raises:
        UnknownPresetError: with the list of known names.
    """
    try:
        return PRESETS[name]
    except (KeyError, TypeError):  # TypeError: not even a string (e.g. a list from a JSON file)
        raise UnknownPresetError(
            f"unknown robot preset {name!r}; known presets: {', '.join(preset_names())}"
        ) from None


def with_track(robot: RobotParams, track_from: TrackFrom) -> RobotParams:
    """``robot`` with its track taken from Table I's ``D`` (the default reading, spec §9.1) or ``b``.

    ``D`` = 0.4 m is read as the distance between the wheels, ``b`` = 0.44 m as the footprint. Some
    platform models call the half-track ``b``; 0.44 m is implausible for that, so the alternative
    offered is ``b`` as the full track: eq. (8)'s lever arm and the yaw dynamics change by about 10 %.
    """
    _check.one_of("track_from", track_from, ("D", "b"))
    if track_from == "D":
        return robot
    return robot.replace(name=f"{robot.name}(track=b)", track_m=robot.body_length_m)


_ARRAY_FIELDS = (
    "track_m",
    "body_length_m",
    "wheel_radius_m",
    "mass_kg",
    "yaw_inertia_kg_m2",
    "wheel_inertia_kg_m2",
    "max_wheel_speed_m_s",
    "max_torque_n_m",
    "max_lateral_accel_m_s2",
    "max_accel_m_s2",
)


@dataclass(frozen=True, eq=False)
class RobotArrays:
    """The numeric fields of several :class:`RobotParams`, one array entry per robot (a fleet may mix
    presets). The field names and units are those of :class:`RobotParams`."""

    track_m: FloatArray
    body_length_m: FloatArray
    wheel_radius_m: FloatArray
    mass_kg: FloatArray
    yaw_inertia_kg_m2: FloatArray
    wheel_inertia_kg_m2: FloatArray
    max_wheel_speed_m_s: FloatArray
    max_torque_n_m: FloatArray
    max_lateral_accel_m_s2: FloatArray
    max_accel_m_s2: FloatArray

    @classmethod
    def stack(cls, robots: Sequence[RobotParams]) -> RobotArrays:
        return cls(*(np.array([getattr(r, f) for r in robots], dtype=np.float64) for f in _ARRAY_FIELDS))

    @property
    def radius_m(self) -> FloatArray:
        out: FloatArray = 0.5 * self.body_length_m
        return out

    def matrix(self) -> FloatArray:
        """One row per robot, the fields in declaration order (as the compiled tick reads them)."""
        out: FloatArray = np.ascontiguousarray(
            np.column_stack([getattr(self, f) for f in _ARRAY_FIELDS]).reshape(-1, len(_ARRAY_FIELDS))
        )
        return out


#: What the vectorised stages accept: one robot's parameters (shared) or one entry per robot.
Robots = RobotParams | RobotArrays
