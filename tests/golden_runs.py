"""Golden runs of the on-line tick: what they are, how one is driven and recorded, how two are compared.

A run drives one simulation and keeps, after every tick, each robot's plant ``x``, ``y`` and heading
(float64) and its tracker status (int8). ``bench/golden.py`` records the full set with one engine and
checks another against it; ``tests/test_golden.py`` checks the default engine against the small set in
``tests/data/golden_tick.npz`` (recorded with ``_tick.c``). Both take their runs from here: the shipped
scenarios and the safety-bench seeds (the bench's own suites, which need ``bench/``, are added by
``bench/golden.py``).

File format (``numpy.savez_compressed``): per run ``<name>:status`` ``(ticks, robots)`` int8 and the
poses, row ``k`` the state after tick ``k + 1``: either plain, ``<name>:pose`` ``(ticks, robots, 3)``
float64, or packed, ``<name>:pose_packed`` (:func:`pack`: the same float64 bits, exactly, in a form
that compresses to half the size); ``meta`` is a JSON string (engine, git commit, the ticks and robots
of every run, ...). Read it with :func:`load`.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fingerdrive.io.scenario import Scenario, builtin_names, load_scenario, parse_scenario
from fingerdrive.sim.fleet import Simulator
from fingerdrive.synthetic import random_scenario

#: Shipped scenarios that last an hour run this many ticks (30 s).
LONG_SCENARIO_TICKS = 6000
LONG_SCENARIOS = ("ros2_default", "serve_default")
#: The safety-bench seeds the tests run (``tests/test_sim.py``, ``tests/test_shield.py``) and 0-9.
SAFETY_SEEDS = (*range(10), 14, 17, 55, 249, 256, 264, 292, 303, 422, 455, 484, 808, 1080)
#: The variants the tests run with the shield changed: ``(seed, label, ShieldParams changes)``.
SAFETY_VARIANTS: tuple[tuple[int, str, dict[str, Any]], ...] = (
    (3, "noshield", {"enabled": False}),
    (6, "noshield", {"enabled": False}),
    (303, "noturn", {"turn_s": 0.0}),
    (1080, "noturn", {"turn_s": 0.0}),
)
#: The small set (``tests/data/golden_tick.npz``): every shipped scenario and these seeds, this long.
SMALL_SEEDS = (55, 422, 808)
SMALL_TICKS = 1200
SMALL_PATH = Path(__file__).parent / "data" / "golden_tick.npz"


@dataclass(frozen=True)
class Trace:
    """Every tick of one run: ``pose`` ``(ticks, robots, 3)`` x, y (m) and heading (rad) after each
    tick; ``status`` ``(ticks, robots)`` the tracker's statuses."""

    pose: np.ndarray
    status: np.ndarray

    @property
    def ticks(self) -> int:
        return int(self.pose.shape[0])


class Recorder:
    """Collects a simulator's state after each tick (``on_step`` of ``Scenario.run``, or call
    :meth:`add`)."""

    def __init__(self) -> None:
        self.poses: list[np.ndarray] = []
        self.statuses: list[np.ndarray] = []

    def add(self, sim: Simulator) -> None:
        p = sim.plant
        self.poses.append(np.column_stack([p.x_m, p.y_m, p.heading_rad]))
        self.statuses.append(sim.tracker.status.astype(np.int8))

    def __call__(self, sim: Simulator, _result: object) -> None:
        self.add(sim)

    def trace(self) -> Trace:
        if not self.poses:
            return Trace(np.zeros((0, 0, 3)), np.zeros((0, 0), dtype=np.int8))
        return Trace(np.array(self.poses, dtype=np.float64), np.array(self.statuses, dtype=np.int8))


@dataclass(frozen=True)
class Run:
    """One golden run. ``drive(engine, ticks)`` runs it and returns its trace (``engine`` ``None``: the
    simulator's default). ``fixed``: it runs exactly ``ticks`` ticks (a check reruns as many as were
    recorded); else it ends by its own rule, as its benchmark does, at most ``ticks``."""

    name: str
    drive: Callable[[str | None, int], Trace]
    ticks: int
    fixed: bool = True


def _set_engine(sim: Simulator, engine: str | None) -> Simulator:
    if engine is not None:
        sim.engine = engine  # type: ignore[assignment]
    return sim


def _scenario_ticks(scenario: Scenario) -> int:
    return round(scenario.duration_s / scenario.tracker.dt_s)


def drive_scenario(scenario: Scenario, engine: str | None, ticks: int) -> Trace:
    """``Scenario.run`` (late routes started on time) for ``ticks`` ticks."""
    scenario = dataclasses.replace(scenario, duration_s=ticks * scenario.tracker.dt_s)
    assert _scenario_ticks(scenario) == ticks
    sim = _set_engine(scenario.build(), engine)
    recorder = Recorder()
    scenario.run(sim, on_step=recorder)
    return recorder.trace()


def safety_scenario(seed: int, **shield: Any) -> Scenario:
    scenario = parse_scenario(random_scenario(seed))
    tracker = scenario.tracker
    return dataclasses.replace(
        scenario, tracker=dataclasses.replace(tracker, shield=dataclasses.replace(tracker.shield, **shield))
    )


def drive_safety(seed: int, engine: str | None, ticks: int, **shield: Any) -> Trace:
    """As ``bench/bench_safety.py`` and ``tests/test_sim.py`` run a seed: build, then step."""
    sim = _set_engine(safety_scenario(seed, **shield).build(), engine)
    recorder = Recorder()
    for _ in range(ticks):
        sim.step()
        recorder.add(sim)
    return recorder.trace()


def scenario_runs(max_ticks: int | None = None) -> list[Run]:
    """Every shipped scenario, its whole duration (the hour-long ones :data:`LONG_SCENARIO_TICKS`),
    at most ``max_ticks``."""
    runs = []
    for name in builtin_names():
        ticks = _scenario_ticks(load_scenario(name))
        if name in LONG_SCENARIOS:
            ticks = min(ticks, LONG_SCENARIO_TICKS)
        if max_ticks is not None:
            ticks = min(ticks, max_ticks)

        def drive(engine: str | None, n: int, name: str = name) -> Trace:
            return drive_scenario(load_scenario(name), engine, n)

        runs.append(Run(f"scenario/{name}", drive, ticks))
    return runs


def safety_runs(
    seeds: Iterable[int] = SAFETY_SEEDS,
    variants: Iterable[tuple[int, str, dict[str, Any]]] = SAFETY_VARIANTS,
    max_ticks: int | None = None,
) -> list[Run]:
    """``synthetic.random_scenario(seed)`` for its duration (40 s), at most ``max_ticks``."""
    runs = []
    for seed, label, shield in [(s, "", {}) for s in seeds] + list(variants):
        scenario = safety_scenario(seed, **shield)
        ticks = int(scenario.duration_s / scenario.tracker.dt_s)
        if max_ticks is not None:
            ticks = min(ticks, max_ticks)

        def drive(engine: str | None, n: int, seed: int = seed, shield: dict[str, Any] = shield) -> Trace:
            return drive_safety(seed, engine, n, **shield)

        runs.append(Run(f"safety/{seed}{'-' + label if label else ''}", drive, ticks))
    return runs


def small_runs() -> list[Run]:
    """The test suite's set: the shipped scenarios and :data:`SMALL_SEEDS`, :data:`SMALL_TICKS` each."""
    return scenario_runs(SMALL_TICKS) + safety_runs(SMALL_SEEDS, (), SMALL_TICKS)


#: The order of the differences :func:`pack` takes along the ticks.
PACK_ORDER = 3


def pack(pose: np.ndarray) -> np.ndarray:
    """Float64 poses ``(ticks, robots, 3)`` as bytes that deflate well, losslessly: each value's 64 bits
    as an integer, differenced :data:`PACK_ORDER` times along the ticks (wrapping; smooth motion leaves
    small numbers), zigzag-coded, robot by robot and coordinate by coordinate, then split into 8 byte
    planes ``(8, robots * 3 * ticks)``, most significant plane last."""
    r = np.ascontiguousarray(pose, dtype=np.float64).view(np.int64).copy()
    for _ in range(PACK_ORDER):
        r[1:] = r[1:] - r[:-1]
    zigzag = ((r << 1) ^ (r >> 63)).view(np.uint64)
    planes: np.ndarray = np.ascontiguousarray(zigzag.transpose(1, 2, 0)).reshape(-1).view(np.uint8)
    return np.ascontiguousarray(planes.reshape(-1, 8).T)


def unpack(planes: np.ndarray, ticks: int, robots: int) -> np.ndarray:
    """The poses :func:`pack` packed, bit for bit."""
    zigzag = np.ascontiguousarray(planes.T).reshape(-1).view(np.uint64).reshape(robots, 3, ticks)
    r = ((zigzag >> np.uint64(1)) ^ -(zigzag & np.uint64(1))).view(np.int64).transpose(2, 0, 1)
    for _ in range(PACK_ORDER):
        r = np.cumsum(r, axis=0, dtype=np.int64)
    return np.ascontiguousarray(r).view(np.float64)


def save(path: str | Path, traces: dict[str, Trace], meta: dict[str, Any], *, packed: bool = True) -> None:
    arrays: dict[str, np.ndarray] = {}
    for name, t in traces.items():
        if packed:
            arrays[f"{name}:pose_packed"] = pack(t.pose)
        else:
            arrays[f"{name}:pose"] = t.pose
        arrays[f"{name}:status"] = t.status
    meta = {
        **meta,
        "runs": {n: {"ticks": t.ticks, "robots": int(t.pose.shape[1])} for n, t in traces.items()},
    }
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, meta=np.array(json.dumps(meta)), **arrays)


def load(path: str | Path) -> tuple[dict[str, Trace], dict[str, Any]]:
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(z["meta"].item())
        traces = {}
        for n, shape in meta["runs"].items():
            if f"{n}:pose" in z.files:
                pose = z[f"{n}:pose"]
            else:
                pose = unpack(z[f"{n}:pose_packed"], shape["ticks"], shape["robots"])
            traces[n] = Trace(pose, z[f"{n}:status"])
    return traces, meta


@dataclass(frozen=True)
class Difference:
    """How a trace differs from its golden one (over the ticks both have)."""

    ticks: int
    golden_ticks: int
    max_position_m: float
    max_heading_rad: float
    status_mismatches: int
    #: The first tick (1-based) with a difference over the tolerance or a status mismatch, else None.
    first_bad_tick: int | None

    def ok(self) -> bool:
        return self.first_bad_tick is None and self.ticks == self.golden_ticks


def _abs_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``|a - b|``, 0 where both are the same (inf or nan included), inf where one is not finite."""
    d = np.abs(a - b)
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    return np.where(same, 0.0, np.where(np.isfinite(d), d, np.inf))


def compare(golden: Trace, trace: Trace, tol_m: float = 1e-6, tol_rad: float = 1e-6) -> Difference:
    t = min(golden.ticks, trace.ticks)
    if golden.pose.shape[1:] != trace.pose.shape[1:]:
        return Difference(trace.ticks, golden.ticks, math.inf, math.inf, t, 1)
    g, r = golden.pose[:t], trace.pose[:t]
    dx, dy = _abs_diff(g[..., 0], r[..., 0]), _abs_diff(g[..., 1], r[..., 1])
    position = np.hypot(dx, dy).max(axis=1, initial=0.0)  # per tick
    heading = _abs_diff(g[..., 2], r[..., 2]).max(axis=1, initial=0.0)
    status = (golden.status[:t] != trace.status[:t]).sum(axis=1)
    bad = np.flatnonzero((position > tol_m) | (heading > tol_rad) | (status > 0))
    first = int(bad[0]) + 1 if bad.size else (t + 1 if trace.ticks != golden.ticks else None)
    return Difference(
        trace.ticks,
        golden.ticks,
        float(position.max(initial=0.0)),
        float(heading.max(initial=0.0)),
        int(status.sum()),
        first,
    )
