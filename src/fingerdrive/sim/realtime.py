"""Pacing to the wall clock: a fixed-step accumulator that calls the tick every ``dt_s`` and counts the
deadlines it misses (:func:`pace`), and a :class:`~fingerdrive.sim.fleet.Simulator` run that way
(:func:`run_realtime`)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from fingerdrive.sim.fleet import Simulator, StepResult

__all__ = ["RealtimeStats", "pace", "run_realtime"]


@dataclass(frozen=True)
class RealtimeStats:
    """How a real-time run kept up: ticks run, ticks that ended after their deadline, the worst lateness."""

    ticks: int
    deadline_misses: int
    worst_late_s: float
    busy_s: float
    wall_s: float

    @property
    def cpu_share(self) -> float:
        """Fraction of the wall-clock time spent computing ticks."""
        return self.busy_s / self.wall_s if self.wall_s > 0 else math.nan


def pace(
    step: Callable[[], object],
    dt_s: float,
    ticks: int | None = None,
    *,
    should_stop: Callable[[], bool] = lambda: False,
    clock: Callable[[], float] = time.perf_counter,
    sleep: Callable[[float], None] = time.sleep,
    max_catch_up_ticks: int = 20,
) -> RealtimeStats:
    """Call ``step`` every ``dt_s`` of wall-clock time (``ticks`` times, or until ``should_stop()``):
    call ``i`` is due at ``start + i dt`` and missed if it ends after ``start + (i + 1) dt``. A loop that
    falls more than ``max_catch_up_ticks`` behind drops the backlog (counted as misses) instead of
    racing to catch up."""
    origin = start = clock()
    misses = 0
    worst = 0.0
    busy = 0.0
    i = 0
    while (ticks is None or i < ticks) and not should_stop():
        due = start + i * dt_s
        now = clock()
        if now < due:
            sleep(due - now)
        t0 = clock()
        step()
        t1 = clock()
        busy += t1 - t0
        late = t1 - (start + (i + 1) * dt_s)
        if late > 0:
            misses += 1
            worst = max(worst, late)
        i += 1
        behind = int((t1 - start) / dt_s) - i
        if behind > max_catch_up_ticks:
            misses += behind
            start += behind * dt_s
    return RealtimeStats(i, misses, worst, busy, clock() - origin)


def run_realtime(
    sim: Simulator,
    duration_s: float,
    *,
    on_step: Callable[[Simulator, StepResult], None] | None = None,
    clock: Callable[[], float] = time.perf_counter,
    sleep: Callable[[float], None] = time.sleep,
    max_catch_up_ticks: int = 20,
) -> RealtimeStats:
    """Run ``sim`` for ``duration_s`` paced to the wall clock (see :func:`pace`)."""

    def tick() -> None:
        result = sim.step()
        if on_step is not None:
            on_step(sim, result)

    return pace(
        tick,
        sim.dt_s,
        round(duration_s / sim.dt_s),
        clock=clock,
        sleep=sleep,
        max_catch_up_ticks=max_catch_up_ticks,
    )
