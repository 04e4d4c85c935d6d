import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("ci", max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("long", max_examples=2000, deadline=None)
settings.load_profile("ci")

GOLDEN = Path(__file__).parent / "golden"


@pytest.fixture
def golden():
    def load(name: str):
        return json.loads((GOLDEN / name).read_text())

    return load


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
