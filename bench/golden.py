"""Golden runs of the on-line tick: record every tick of many runs with one engine, check another.

    python bench/golden.py record OUT.npz [--engine online] [--set full|small] [--plain] [--only ...]
    python bench/golden.py check GOLDEN.npz [--engine online] [--tol-m 1e-6] [--tol-rad 1e-6] [--only ...]
    python bench/golden.py list [--set full|small]

The full set: every shipped scenario (the hour-long ``ros2_default`` and ``serve_default`` 6000 ticks),
the closed-loop route suite of ``bench_tracking.py`` (our follower; the baselines do not use the
simulator), the obstacle suite of ``bench_obstacles.py`` (both followers, which are both the simulator:
stop-and-wait caps its speed from outside) and the safety-bench seeds the tests run, 8000 ticks each.
The bench suites run exactly as their benches run them (their own runners, which stop at the goal),
with every tick recorded. The small set is ``tests/data/golden_tick.npz`` (``tests/test_golden.py``).
The runs, the file format and the comparison are in ``tests/golden_runs.py``.

``check`` prints per run the largest position (m) and heading (rad) difference over all ticks and robots,
the status mismatches (robot-ticks) and the first tick over the tolerance; it exits 1 if any run differs
by more than the tolerance, in a status, or in its number of ticks. ``--only`` takes names, prefixes
(``safety``, ``obstacles/crossing``) or glob patterns (``safety/*-noshield``); ``--jobs N`` runs them
in N processes.
"""

from __future__ import annotations

import argparse
import contextlib
import fnmatch
import functools
import hashlib
import multiprocessing
import platform
import subprocess
import sys
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
if str(ROOT / "bench") not in sys.path:
    sys.path.insert(0, str(ROOT / "bench"))

import bench_obstacles  # noqa: E402
import bench_tracking  # noqa: E402
import golden_runs as gr  # noqa: E402
from fingerdrive.planning.mapping import Workspace  # noqa: E402
from fingerdrive.synthetic import route_suite  # noqa: E402
from fingerdrive.world.obstacles import World  # noqa: E402

TRACKING_ROUTES = 20  # bench_tracking.run's defaults
TRACKING_SEED = 11
OBSTACLE_SEEDS = 60  # bench_obstacles.run's default


@contextlib.contextmanager
def _recorded(module: Any, engine: str | None) -> Iterator[list[gr.Recorder]]:
    """While open, the simulators ``module`` (a bench) makes run ``engine`` and record every tick."""
    original = module.Simulator
    recorders: list[gr.Recorder] = []

    def make(*args: Any, **kwargs: Any) -> Any:
        sim = original(*args, **kwargs)
        if engine is not None:
            sim.engine = engine
        recorder = gr.Recorder()
        recorders.append(recorder)
        step = sim.step

        def recorded_step() -> Any:
            result = step()
            recorder.add(sim)
            return result

        sim.step = recorded_step
        return sim

    module.Simulator = make
    try:
        yield recorders
    finally:
        module.Simulator = original


def _one(recorders: list[gr.Recorder]) -> gr.Trace:
    assert len(recorders) == 1, f"expected one simulator per run, got {len(recorders)}"
    return recorders[0].trace()


@functools.cache
def _routes() -> list[tuple[Any, tuple[float, float, float]]]:
    return route_suite(TRACKING_ROUTES, seed=TRACKING_SEED, robot=bench_tracking.ROBOT)


def _tracking_ticks(i: int) -> int:
    plan, _ = _routes()[i]
    return int((plan.profile.duration_s * 3 + 20) / bench_tracking.DT)


def _drive_tracking(i: int, engine: str | None, _ticks: int) -> gr.Trace:
    plan, pose = _routes()[i]
    with _recorded(bench_tracking, engine) as recorders:
        bench_tracking.run_ours(plan, pose, _tracking_ticks(i))
    return _one(recorders)


@functools.cache
def _obstacle_route() -> Any:
    return bench_obstacles.plan()


def _drive_obstacles(kind: str | None, seed: int, follower: str, engine: str | None, _ticks: int) -> gr.Trace:
    if kind is None:  # the free run each table row is measured against
        circles, moving = [], []
    else:
        circles, moving = bench_obstacles.obstacle(
            kind, np.random.default_rng([bench_obstacles.KINDS.index(kind), seed])
        )
    world = World(Workspace(), circles=list(circles), moving=list(moving))
    runner = bench_obstacles.run_ours if follower == "ours" else bench_obstacles.run_stop_and_wait
    with _recorded(bench_obstacles, engine) as recorders:
        runner(world, _obstacle_route())
    return _one(recorders)


def tracking_runs() -> list[gr.Run]:
    return [
        gr.Run(
            f"tracking/{i:02d}",
            functools.partial(_drive_tracking, i),
            _tracking_ticks(i),
            fixed=False,
        )
        for i in range(TRACKING_ROUTES)
    ]


def obstacle_runs() -> list[gr.Run]:
    cap = int(bench_obstacles.TIMEOUT_S / bench_obstacles.DT)
    runs = []
    for follower in ("ours", "stop-and-wait"):
        drive = functools.partial(_drive_obstacles, None, 0, follower)
        runs.append(gr.Run(f"obstacles/free/{follower}", drive, cap, fixed=False))
    for kind in bench_obstacles.KINDS:
        for seed in range(OBSTACLE_SEEDS):
            for follower in ("ours", "stop-and-wait"):
                drive = functools.partial(_drive_obstacles, kind, seed, follower)
                name = f"obstacles/{kind.replace(' ', '-')}/{seed:02d}/{follower}"
                runs.append(gr.Run(name, drive, cap, fixed=False))
    return runs


@functools.cache
def all_runs(which: str) -> dict[str, gr.Run]:
    if which == "small":
        runs = gr.small_runs()
    else:
        runs = gr.scenario_runs() + tracking_runs() + obstacle_runs() + gr.safety_runs()
    return {r.name: r for r in runs}


def select(names: list[str], only: list[str] | None) -> list[str]:
    if not only:
        return names
    chosen = [
        n
        for n in names
        if any(n == p or n.startswith(p.rstrip("/") + "/") or fnmatch.fnmatchcase(n, p) for p in only)
    ]
    if not chosen:
        sys.exit(f"--only {' '.join(only)}: no run matches")
    return chosen


def _drive(which: str, name: str, engine: str | None, ticks: int) -> tuple[gr.Trace, float]:
    t0 = time.perf_counter()
    trace = all_runs(which)[name].drive(engine, ticks)
    return trace, time.perf_counter() - t0


def _traces(which: str, jobs: list[tuple[str, int]], engine: str, workers: int) -> Iterator[Any]:
    """``(name, trace, seconds)`` for each ``(name, ticks)``, in order."""
    if workers <= 1:
        for name, ticks in jobs:
            yield (name, *_drive(which, name, engine, ticks))
        return
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=context) as pool:
        futures = [pool.submit(_drive, which, name, engine, ticks) for name, ticks in jobs]
        for (name, _), future in zip(jobs, futures, strict=True):
            yield (name, *future.result())


def _git(*args: str) -> str:
    try:
        done = subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return done.stdout.strip()


def _sources_sha256(engine: str) -> dict[str, str]:
    src = ROOT / "src" / "fingerdrive"
    files = sorted((src / "online").glob("*.p*")) if engine == "online" else []
    files += [src / "sim.py"]
    return {
        str(f.relative_to(ROOT)): hashlib.sha256(f.read_bytes()).hexdigest()[:16] for f in files if f.exists()
    }


def _progress(i: int, total: int, name: str, ticks: int, seconds: float) -> None:
    print(f"[{i:4d}/{total}] {name:<40} {ticks:6d} ticks {seconds:7.2f} s", file=sys.stderr, flush=True)


def record(args: argparse.Namespace) -> int:
    runs = all_runs(args.set)
    names = select(list(runs), args.only)
    start = time.perf_counter()
    traces: dict[str, gr.Trace] = {}
    jobs = [(n, runs[n].ticks) for n in names]
    for i, (name, trace, seconds) in enumerate(_traces(args.set, jobs, args.engine, args.jobs), 1):
        traces[name] = trace
        _progress(i, len(names), name, trace.ticks, seconds)
    meta = {
        "set": args.set,
        "engine": args.engine,
        "git_commit": _git("rev-parse", "HEAD"),
        "git_dirty": _git("status", "--porcelain", "--", "src").splitlines(),
        "sources_sha256": _sources_sha256(args.engine),
        "recorded_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
    }
    gr.save(args.out, traces, meta, packed=not args.plain)
    elapsed = time.perf_counter() - start
    size = Path(args.out).stat().st_size
    total = sum(t.ticks for t in traces.values())
    print(
        f"recorded {len(traces)} runs, {total} ticks, engine {args.engine}, in {elapsed:.1f} s: "
        f"{args.out} ({size / 1e6:.2f} MB)"
    )
    return 0


def check(args: argparse.Namespace) -> int:
    golden, meta = gr.load(args.golden)
    which = meta.get("set", "full")
    runs = all_runs(which)
    unknown = [n for n in golden if n not in runs]
    if unknown:
        sys.exit(f"{args.golden}: runs this script does not know: {', '.join(unknown[:5])}")
    names = select(list(golden), args.only)
    print(
        f"golden {args.golden}: engine {meta['engine']}, commit {meta['git_commit'][:12]}"
        f"{' (src dirty)' if meta.get('git_dirty') else ''}, {len(golden)} runs; "
        f"checking engine {args.engine}, {len(names)} runs, tolerance {args.tol_m:g} m / {args.tol_rad:g} rad"
    )
    header = (
        f"{'run':<40} {'ticks':>6} {'max dpos m':>10} {'max dhead rad':>13} {'status':>6} {'first bad':>9} "
        f"{'s':>6}"
    )
    print(header)
    start = time.perf_counter()
    jobs = [(n, golden[n].ticks if runs[n].fixed else runs[n].ticks) for n in names]
    failed: list[str] = []
    worst_m = worst_rad = 0.0
    mismatches = 0
    total_ticks = 0
    for name, trace, seconds in _traces(which, jobs, args.engine, args.jobs):
        total_ticks += trace.ticks
        d = gr.compare(golden[name], trace, args.tol_m, args.tol_rad)
        ticks = f"{d.ticks}" if d.ticks == d.golden_ticks else f"{d.ticks}!={d.golden_ticks}"
        first = "-" if d.first_bad_tick is None else str(d.first_bad_tick)
        print(
            f"{name:<40} {ticks:>6} {d.max_position_m:10.3g} {d.max_heading_rad:13.3g} "
            f"{d.status_mismatches:6d} {first:>9} {seconds:6.2f}",
            flush=True,
        )
        worst_m, worst_rad = max(worst_m, d.max_position_m), max(worst_rad, d.max_heading_rad)
        mismatches += d.status_mismatches
        if not d.ok():
            failed.append(name)
    elapsed = time.perf_counter() - start
    print(
        f"{'total':<40} {total_ticks:>6} {worst_m:10.3g} {worst_rad:13.3g} {mismatches:6d} "
        f"{len(failed):>5} bad {elapsed:6.1f}"
    )
    print(
        f"{len(names) - len(failed)}/{len(names)} runs within {args.tol_m:g} m and {args.tol_rad:g} rad "
        f"with equal statuses ({elapsed:.1f} s)"
    )
    if failed:
        print("differ: " + " ".join(failed[:20]) + (" ..." if len(failed) > 20 else ""))
    return 1 if failed else 0


def list_runs(args: argparse.Namespace) -> int:
    for name in select(list(all_runs(args.set)), args.only):
        run = all_runs(args.set)[name]
        print(f"{name:<40} {run.ticks:6d}{'' if run.fixed else ' (at most)'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    engines = ("online",)

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("--only", nargs="+", metavar="NAME", help="run names, prefixes or glob patterns")
        p.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")

    p = sub.add_parser("record", help="record golden runs")
    p.add_argument("out", type=Path)
    p.add_argument("--engine", choices=engines, default="online")
    p.add_argument("--set", choices=("full", "small"), default="full")
    p.add_argument("--plain", action="store_true", help="store the poses as float64 arrays, not packed")
    common(p)
    p.set_defaults(func=record)
    p = sub.add_parser("check", help="rerun and compare against golden runs")
    p.add_argument("golden", type=Path)
    p.add_argument("--engine", choices=engines, default="online")
    p.add_argument("--tol-m", type=float, default=1e-6, help="position tolerance, m")
    p.add_argument("--tol-rad", type=float, default=1e-6, help="heading tolerance, rad")
    common(p)
    p.set_defaults(func=check)
    p = sub.add_parser("list", help="list the runs")
    p.add_argument("--set", choices=("full", "small"), default="full")
    common(p)
    p.set_defaults(func=list_runs)
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
