"""Timing and reporting shared by the benchmarks: medians and spreads, the machine, the versions."""

from __future__ import annotations

import gc
import importlib.metadata
import os
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class Timing:
    """Seconds per call: median and interquartile range over ``repeats`` timed calls."""

    median_s: float
    p25_s: float
    p75_s: float
    repeats: int

    def us(self) -> str:
        return f"{self.median_s * 1e6:.1f} µs (IQR {self.p25_s * 1e6:.1f}–{self.p75_s * 1e6:.1f})"

    def ms(self) -> str:
        return f"{self.median_s * 1e3:.2f} ms (IQR {self.p25_s * 1e3:.2f}–{self.p75_s * 1e3:.2f})"


def _quartiles(samples: list[float]) -> tuple[float, float, float]:
    q = statistics.quantiles(samples, n=4) if len(samples) >= 2 else samples * 3
    return q[0], statistics.median(samples), q[2]


def time_calls(fn: Callable[[], object], *, min_time_s: float = 0.3, max_repeats: int = 200) -> Timing:
    """Time ``fn`` repeatedly (after one warm-up call) for about ``min_time_s``; GC off while timing."""
    fn()
    samples: list[float] = []
    gc.disable()
    try:
        start = time.perf_counter()
        while len(samples) < max_repeats and (len(samples) < 5 or time.perf_counter() - start < min_time_s):
            t0 = time.perf_counter()
            fn()
            samples.append(time.perf_counter() - t0)
    finally:
        gc.enable()
    p25, med, p75 = _quartiles(samples)
    return Timing(med, p25, p75, len(samples))


def time_interleaved(fns: dict[str, Callable[[], object]], *, rounds: int = 15) -> dict[str, Timing]:
    """Time several functions in alternation, so that load on the shared machine hits all alike."""
    for fn in fns.values():
        fn()
    samples: dict[str, list[float]] = {name: [] for name in fns}
    gc.disable()
    try:
        for _ in range(rounds):
            for name, fn in fns.items():
                t0 = time.perf_counter()
                fn()
                samples[name].append(time.perf_counter() - t0)
    finally:
        gc.enable()
    out = {}
    for name, s in samples.items():
        p25, med, p75 = _quartiles(s)
        out[name] = Timing(med, p25, p75, len(s))
    return out


def versions(*packages: str) -> str:
    found = []
    for name in packages:
        try:
            found.append(f"{name} {importlib.metadata.version(name)}")
        except importlib.metadata.PackageNotFoundError:
            found.append(f"{name} (not installed)")
    return ", ".join(found)


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} logical CPUs, Python {platform.python_version()}, {platform.system()}"


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)
