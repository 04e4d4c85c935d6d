import pytest

from fingerdrive.errors import ParameterError, UnknownPresetError
from fingerdrive.world.robot import RobotParams, preset, preset_names


def test_pioneer_preset_is_table_i():
    p = preset("pioneer-2dxe")
    assert (p.track_m, p.body_length_m, p.wheel_radius_m, p.mass_kg) == (0.4, 0.44, 0.1, 9.0)
    assert (p.yaw_inertia_kg_m2, p.wheel_inertia_kg_m2, p.max_wheel_speed_m_s, p.max_torque_n_m) == (
        1.0741,
        0.0075,
        1.6,
        3.0,
    )
    assert "Table I" in p.source and p.radius_m == 0.22
    assert preset("pioneer-2dxe-fig9").max_wheel_speed_m_s == 3.0
    assert preset_names() == ["pioneer-2dxe", "pioneer-2dxe-fig9"]


def test_validation_messages():
    with pytest.raises(ParameterError, match=r"max_wheel_speed_m_s must be > 0 m/s, got -0.3"):
        preset("pioneer-2dxe").replace(max_wheel_speed_m_s=-0.3)
    with pytest.raises(ParameterError, match="unknown robot parameter"):
        preset("pioneer-2dxe").replace(speed=1)
    with pytest.raises(UnknownPresetError, match="known presets"):
        preset("nope")
    with pytest.raises(TypeError):
        RobotParams(0.4)  # keyword-only
