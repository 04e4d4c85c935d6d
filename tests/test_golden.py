"""The on-line tick against its golden runs: ``tests/data/golden_tick.npz`` holds every tick of the
shipped scenarios and three safety-bench seeds (the first 1200 ticks: plant x, y, heading and tracker
statuses). First recorded with the C tick (``_tick.c``) before it went, re-recorded with the online
engine where a rule changed on purpose (``docs/decisions/0024``). The default engine must reproduce
them. Rerecord only on purpose: ``python bench/golden.py record tests/data/golden_tick.npz --set
small`` (and say why in the commit); ``bench/golden.py check`` runs the much larger full set."""

from __future__ import annotations

import numpy as np
import pytest

import golden_runs as gr

RUNS = {r.name: r for r in gr.small_runs()}


@pytest.fixture(scope="module")
def golden():
    traces, meta = gr.load(gr.SMALL_PATH)
    return traces, meta


def test_the_golden_file_holds_the_small_set(golden):
    traces, meta = golden
    assert meta["engine"] == "online"
    assert set(traces) == set(RUNS)
    for name, run in RUNS.items():
        assert traces[name].ticks == run.ticks == gr.SMALL_TICKS, name
        assert traces[name].status.shape == traces[name].pose.shape[:2]


@pytest.mark.parametrize("name", list(RUNS))
def test_the_default_engine_reproduces_the_golden_run(golden, name):
    expected = golden[0][name]
    trace = RUNS[name].drive(None, expected.ticks)
    assert trace.pose.shape == expected.pose.shape
    position = np.hypot(*(trace.pose[..., :2] - expected.pose[..., :2]).transpose(2, 0, 1))
    heading = np.abs(trace.pose[..., 2] - expected.pose[..., 2])
    bad = np.flatnonzero(
        ~(position <= 1e-6).all(axis=1)
        | ~(heading <= 1e-6).all(axis=1)
        | (trace.status != expected.status).any(axis=1)
    )
    assert bad.size == 0, (
        f"{name}: first differs at tick {bad[0] + 1 if bad.size else None} of {expected.ticks}: "
        f"max position difference {np.nanmax(position, initial=0.0):.3g} m, heading "
        f"{np.nanmax(heading, initial=0.0):.3g} rad, {int((trace.status != expected.status).sum())} "
        "status mismatches"
    )
    assert gr.compare(expected, trace).ok()
