"""Run the benchmarks and write bench/RESULTS.md: ``python bench/run.py [SECTION ...]``.

Sections: plan, arclength, profile, waypoints, sim, tracking, obstacles, safety,
server, ros2, load. Nothing here is collected by the tests.
"""

from __future__ import annotations

import argparse
import datetime
import sys
import time
from pathlib import Path

import bench_arclength
import bench_load
import bench_obstacles
import bench_plan
import bench_profile
import bench_ros2
import bench_safety
import bench_server
import bench_sim
import bench_tracking
import bench_waypoints
from common import machine, versions

SECTIONS = {
    "plan": bench_plan.run,
    "arclength": bench_arclength.run,
    "profile": bench_profile.run,
    "waypoints": bench_waypoints.run,
    "sim": bench_sim.run,
    "tracking": bench_tracking.run,
    "obstacles": bench_obstacles.run,
    "safety": bench_safety.run,
    "server": bench_server.run,
    "ros2": bench_ros2.run,
    "load": bench_load.run,
}
PEERS = (
    "fingerdrive",
    "numpy",
    "simplification",
    "shapely",
    "bezier",
    "toppra",
    "robotpy-wpimath",
    "starlette",
    "uvicorn",
    "websockets",
    "cyclonedds",
    "mcap",
    "foxglove-sdk",
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("sections", nargs="*", choices=[*SECTIONS, []], help="default: all")
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("RESULTS.md"))
    args = parser.parse_args()
    chosen = args.sections or list(SECTIONS)
    parts = [
        "# Benchmark results",
        f"Written by `bash scripts/bench.sh {' '.join(args.sections)}`".rstrip() + f" on "
        f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC.\n\n"
        f"- Machine: {machine()}\n- Versions: {versions(*PEERS)}\n"
        "- Times are medians with the interquartile range; ratios come from the same run.",
    ]
    for name in chosen:
        t0 = time.perf_counter()
        print(f"bench: {name} ...", file=sys.stderr, flush=True)
        parts.append(SECTIONS[name]())
        print(f"bench: {name} done in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    args.out.write_text("\n\n".join(parts) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
