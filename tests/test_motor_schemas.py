import numpy as np
import pytest

from fingerdrive.errors import ParameterError
from fingerdrive.motor_schemas import SchemaParams

P = SchemaParams()


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"influence_m": 0.0}, "influence_m"),
        ({"safety_margin_m": 2.0}, "safety_margin_m"),
        ({"min_time_s": 3.0}, "min_time_s"),
        ({"dodge_mode": "flee"}, "dodge_mode"),
        ({"path_gain": -1.0}, "path_gain"),
        # A scenario's "false" would otherwise switch the shield on.
        ({"shield": "false"}, "shield"),
        ({"swirl": 0}, "swirl"),
        ({"dodge_at_rest": None}, "dodge_at_rest"),
    ],
)
def test_bad_schema_parameters_are_refused(changes, field):
    with pytest.raises(ParameterError, match=field):
        SchemaParams(**changes)


def test_default_margin_is_the_robot_radius_plus_a_decimetre():
    assert P.margin_for(0.22).tolist() == pytest.approx(0.32)
    assert SchemaParams(safety_margin_m=0.5).margin_for(np.array([0.22, 0.3])).tolist() == [0.5, 0.5]


def closest_within_horizon(speed, obstacle, velocity, horizon_s=2.0):
    t = np.linspace(0.0, horizon_s, 20001)[:, None]
    gap = np.asarray(obstacle) + np.asarray(velocity) * t - np.array([speed, 0.0]) * t
    return float(np.hypot(*gap.T).min())
