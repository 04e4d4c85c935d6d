"""Run the benchmarks and write bench/RESULTS.md: ``python bench/run.py [SECTION ...]``.

Sections: plan, arclength, profile, waypoints, sim, engine, tracking, obstacles, safety,
server, ros2, load, estop, fuzz, page, corpus. Nothing here is collected by the tests. Running some sections
replaces only those in RESULTS.md and keeps the others, each with the date and machine it was
run on (the file stays entirely generated).
"""

from __future__ import annotations

import argparse
import datetime
import re
import sys
import time
from pathlib import Path

import bench_arclength
import bench_corpus
import bench_engine
import bench_estop
import bench_fuzz
import bench_load
import bench_obstacles
import bench_page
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
    "engine": bench_engine.run,
    "tracking": bench_tracking.run,
    "obstacles": bench_obstacles.run,
    "safety": bench_safety.run,
    "server": bench_server.run,
    "ros2": bench_ros2.run,
    "load": bench_load.run,
    "estop": bench_estop.run,
    "fuzz": bench_fuzz.run,
    "page": bench_page.run,
    "corpus": bench_corpus.run,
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


# A section in RESULTS.md begins with this line: its name, when, on what and with which versions.
_MARK = re.compile(r"^<!-- section (\w+) \| (.*?) \| (.*?) \| (.*?) -->$", re.MULTILINE)


def _sections(text: str) -> dict[str, tuple[str, str, str, str]]:
    """RESULTS.md's sections: name -> (written, machine, versions, text)."""
    marks = list(_MARK.finditer(text))
    out = {}
    for m, nxt in zip(marks, [*marks[1:], None][: len(marks)], strict=True):
        body = text[m.end() : nxt.start() if nxt else len(text)].strip()
        out[m.group(1)] = (m.group(2), m.group(3), m.group(4), body)
    return out


def _write(path: Path, sections: dict[str, tuple[str, str, str, str]], command: str) -> None:
    ordered = [(name, sections[name]) for name in SECTIONS if name in sections]
    runs: dict[tuple[str, str, str], list[str]] = {}
    for name, (when, where, vers, _) in ordered:
        runs.setdefault((when, where, vers), []).append(name)
    header = [
        "# Benchmark results",
        f"Last written by `{command}`. Each section was run as listed below (times UTC); "
        "times are medians with the interquartile range; ratios come from the same run.",
        "\n".join(
            f"- {', '.join(f'`{n}`' for n in names)}: {when} on {where}; versions: {vers}"
            for (when, where, vers), names in sorted(runs.items())
        ),
    ]
    body = [
        f"<!-- section {name} | {when} | {where} | {vers} -->\n\n{text}"
        for name, (when, where, vers, text) in ordered
    ]
    path.write_text("\n\n".join(header + body) + "\n", encoding="utf-8")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("sections", nargs="*", choices=[*SECTIONS, []], help="default: all")
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("RESULTS.md"))
    args = parser.parse_args()
    chosen = args.sections or list(SECTIONS)
    old = args.out.read_text("utf-8") if args.out.exists() else ""
    sections = _sections(old)
    where, versions_now = machine(), versions(*PEERS)
    for name in chosen:
        t0 = time.perf_counter()
        print(f"bench: {name} ...", file=sys.stderr, flush=True)
        text = SECTIONS[name]()
        when = f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M}"
        sections[name] = (when, where, versions_now, text.strip())
        # Written after every section, so that a later failure keeps what was measured.
        _write(args.out, sections, f"bash scripts/bench.sh {' '.join(args.sections)}".rstrip())
        print(f"bench: {name} done in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
