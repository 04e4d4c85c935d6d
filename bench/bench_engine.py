"""The on-line engine against an earlier one, side by side in one run: per-tick median and p99 at 1, 1,000
and 10,000 robots, and the cold start of ``fingerdrive plan`` and of ``serve`` to its printed link.

The earlier engine runs from another environment, named by ``FINGERDRIVE_BEFORE`` (its ``fingerdrive``
executable: a worktree of an earlier commit with its own venv, as for ``bench_estop``). Each side keeps
one worker process with its fleets built; the parent has them step in turn, block by block, so that a
change in the machine's speed falls on both.

    FINGERDRIVE_BEFORE=/tmp/fd-before/.venv/bin/fingerdrive python bench/bench_engine.py [--rounds N]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np

from bench_estop import sides
from common import table

HERE = Path(__file__).resolve().parent
FLEETS = (1, 1000, 10000)
# Ticks per block (per side, per round): about 50 ms of work a block.
BLOCK = {1: 500, 1000: 25, 10000: 3}

# The worker: builds the fleets with its environment's default engine, then steps one on request.
WORKER = """
import json, sys, time, types
sys.path.insert(0, sys.argv[1])
try:
    import fingerdrive.sim.fleet
except ImportError:  # a build from before the package layout (0023): today's names for its modules
    import fingerdrive.mapping, fingerdrive.robot, fingerdrive.sim, fingerdrive.tracker, fingerdrive.world
    shield = types.ModuleType("fingerdrive.online.shield_params")
    shield.ShieldParams = lambda: types.SimpleNamespace(escape_fleet_blocks=48)
    sys.modules.update({
        "fingerdrive.sim.fleet": fingerdrive.sim, "fingerdrive.sim.realtime": fingerdrive.sim,
        "fingerdrive.online.tracker": fingerdrive.tracker,
        "fingerdrive.planning.mapping": fingerdrive.mapping,
        "fingerdrive.world.obstacles": fingerdrive.world, "fingerdrive.world.robot": fingerdrive.robot,
        "fingerdrive.online.shield_params": shield,
    })
from bench_sim import fleet, one_robot
from fingerdrive.sim.fleet import Simulator
engine = Simulator.__dataclass_fields__["engine"].default
sims = {1: one_robot()}
for n in map(int, sys.argv[2:]):
    sims[n] = fleet(n)
for s in sims.values():
    for _ in range(3):
        s.step()
print(json.dumps({"engine": engine}), flush=True)
for line in sys.stdin:
    n, ticks = map(int, line.split())
    out = []
    for _ in range(ticks):
        t = time.perf_counter()
        sims[n].step()
        out.append(time.perf_counter() - t)
    print(json.dumps(out), flush=True)
"""


class Worker:
    def __init__(self, python: Path, fleets: tuple[int, ...]) -> None:
        args = [str(python), "-c", WORKER, str(HERE), *(str(n) for n in fleets if n > 1)]
        self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout is not None
        self.engine = json.loads(self.proc.stdout.readline())["engine"]

    def step(self, n: int, ticks: int) -> list[float]:
        assert self.proc.stdin is not None
        assert self.proc.stdout is not None
        self.proc.stdin.write(f"{n} {ticks}\n")
        self.proc.stdin.flush()
        return json.loads(self.proc.stdout.readline())

    def close(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        self.proc.wait(30)


def _cold(exe: Path, args: list[str], until: str | None) -> float:
    """Seconds from starting ``exe args`` to its exit, or to ``until`` in its output (then stopped)."""
    t = time.perf_counter()
    if until is None:
        subprocess.run([str(exe), *args], capture_output=True, check=True)
        return time.perf_counter() - t
    p = subprocess.Popen([str(exe), *args], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert p.stdout is not None
    for line in p.stdout:
        if until in line:
            break
    elapsed = time.perf_counter() - t
    p.terminate()
    p.wait(10)
    return elapsed


def run(rounds: int = 12, cold_runs: int = 7) -> str:
    found = sides()
    workers = {s.name: Worker(s.exe.with_name("python"), FLEETS) for s in found}
    times: dict[tuple[str, int], list[float]] = {(s, n): [] for s in workers for n in FLEETS}
    try:
        for _ in range(rounds):
            for n in FLEETS:
                for name, w in workers.items():
                    times[name, n] += w.step(n, BLOCK[n])
    finally:
        for w in workers.values():
            w.close()
    example = str(HERE.parent / "examples" / "stroke_s_bend.json")
    cold: dict[tuple[str, str], list[float]] = {}
    for _ in range(cold_runs):
        for s in found:
            plan = ["plan", example, "--out", os.devnull]
            cold.setdefault((s.name, "plan"), []).append(_cold(s.exe, plan, None))
            serve = ["serve", "--port", "8931"]
            cold.setdefault((s.name, "serve"), []).append(_cold(s.exe, serve, "http://"))
    rows = []
    names = list(workers)
    for n in FLEETS:
        row = [f"{n:,}"]
        for name in names:
            v = np.array(times[name, n]) * 1e3
            row += [f"{np.median(v):.3f}", f"{np.percentile(v, 99):.3f}"]
        if len(names) == 2:
            a, b = (np.array(times[k, n]) for k in names)
            row += [f"{np.median(b) / np.median(a):.2f}"]
            row += [f"{np.percentile(b, 99) / np.percentile(a, 99):.2f}"]
        rows.append(row)
    head = ["robots"] + [f"{k} {what}" for k in names for what in ("median ms", "p99 ms")]
    if len(names) == 2:
        head += ["median ratio", "p99 ratio"]
    starts = []
    for what in ("plan", "serve"):
        row = [what] + [f"{np.median(cold[k, what]):.3f}" for k in names]
        if len(names) == 2:
            before, after = (np.median(cold[k, what]) for k in names)
            row.append(f"{after - before:+.3f}")
        starts.append(row)
    described = "; ".join(f"{s.name}: {s.code}, engine {workers[s.name].engine}" for s in found)
    return "\n\n".join(
        [
            f"One tick of the whole fleet, {rounds} rounds of alternating blocks ({described}). "
            "1 robot: a Pioneer 2-DXE on a 40 m route beside 20 circles; fleets: robots 4 m apart, "
            "all driving (`bench_sim`).",
            table(head, rows),
            f"Cold start, median of {cold_runs}: `fingerdrive plan examples/stroke_s_bend.json` to its "
            "exit, and `fingerdrive serve` to its printed link, s.",
            table(["command", *names, "difference"] if len(names) == 2 else ["command", *names], starts),
        ]
    )


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=12)
    ap.add_argument("--cold-runs", type=int, default=7)
    a = ap.parse_args()
    print(run(a.rounds, a.cold_runs))
