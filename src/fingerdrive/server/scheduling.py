"""Putting the 200 Hz thread before the socket work, with whatever right the process has.

Under the default scheduler the thread, waking from its sleep while both cores run socket work, waited
up to a whole slice (p99 3.7 ms, 0.36 % missed ticks under the 55-client load). Two remedies, tried in
this order:

* ``SCHED_FIFO`` at a low real-time priority: the thread runs as soon as it wakes. It needs
  CAP_SYS_NICE (or an RTPRIO limit); the thread sleeps every tick, so it cannot starve the machine, and
  Linux caps real-time threads at 95 % of a core regardless.
* a short EEVDF slice (Linux 6.12 and later): ``sched_setattr`` with ``sched_runtime`` asks the fair
  scheduler for a shorter request, which earns an earlier virtual deadline and lets the thread preempt
  on wake-up. Any thread may ask it of itself or of its own process's threads; no privilege is needed,
  and the thread's share of the CPU stays that of its nice value.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import platform
import struct
from typing import Literal

__all__ = [
    "LOOP_PRIORITIES",
    "RT_PRIORITY",
    "RT_PRIORITY_REQUESTS",
    "SLICE_NS",
    "LoopPriority",
    "prioritise",
    "slice_ns",
]

LoopPriority = Literal["realtime", "slice", "none"]
LOOP_PRIORITIES: tuple[str, ...] = ("realtime", "slice", "none")
#: SCHED_FIFO priority of the 200 Hz thread (1-99: low, below the kernel's own real-time threads).
RT_PRIORITY = 10
#: That of the loop process's thread that answers the server (STOP among its requests): below the
#: tick, which it must not delay, above the socket work. It sleeps until a request comes.
RT_PRIORITY_REQUESTS = 9
#: The slice asked for: about the tick's run time under load at the 95th percentile (the kernel's
#: advice), 0.5 ms; 0.1 ms let the tick itself be preempted mid-way (0.08 % missed against 0.05 %).
SLICE_NS = 500_000

# struct sched_attr up to sched_util_max (SCHED_ATTR_SIZE_VER1), in the kernel's layout.
_ATTR = struct.Struct("=IIQiIQQQII")
# The system calls have no libc wrapper in glibc before 2.41: their numbers, where they are known.
_SETATTR = {"x86_64": 314, "aarch64": 274}
_GETATTR = {"x86_64": 315, "aarch64": 275}


def _syscall() -> ctypes._NamedFuncPointer | None:
    if platform.system() != "Linux" or platform.machine() not in _SETATTR:
        return None
    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    call: ctypes._NamedFuncPointer = libc.syscall
    return call


def slice_ns(tid: int) -> int | None:
    """The slice thread ``tid`` asked for (``sched_runtime``), or ``None`` where it cannot be read."""
    call = _syscall()
    if call is None:
        return None
    buf = ctypes.create_string_buffer(_ATTR.size)
    if call(_GETATTR[platform.machine()], tid, buf, _ATTR.size, 0) != 0:
        return None
    runtime: int = _ATTR.unpack(buf.raw)[5]
    return runtime


def _request_slice(tid: int) -> str | None:
    """Ask for a SLICE_NS slice for thread ``tid`` at its present nice value; why not, or ``None``."""
    call = _syscall()
    if call is None:
        return f"sched_setattr is not known here ({platform.system()} {platform.machine()})"
    nice = os.getpriority(os.PRIO_PROCESS, tid)
    attr = ctypes.create_string_buffer(
        _ATTR.pack(_ATTR.size, os.SCHED_OTHER, 0, nice, 0, SLICE_NS, 0, 0, 0, 0)
    )
    if call(_SETATTR[platform.machine()], tid, attr, 0) != 0:
        return os.strerror(ctypes.get_errno())
    # Kernels before 6.12 take the call and ignore sched_runtime for fair threads.
    if slice_ns(tid) != SLICE_NS:
        return "the kernel has no custom slices (Linux 6.12 or later)"
    return None


def prioritise(tid: int, policy: LoopPriority, rt_priority: int = RT_PRIORITY) -> str:
    """Give thread ``tid`` (the 200 Hz loop, or the thread that answers the server's requests) the
    CPU before the socket work; says what it got.

    ``realtime`` asks for SCHED_FIFO at ``rt_priority`` and, where that is refused, for the short
    slice; ``slice`` asks only for the slice; ``none`` leaves the thread as it is."""
    if policy == "none" or not hasattr(os, "sched_setscheduler"):
        return "normal priority"
    fifo_refused = None
    if policy == "realtime":
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(rt_priority))
        except OSError as exc:
            fifo_refused = f"SCHED_FIFO refused: {exc.strerror}, grant CAP_SYS_NICE"
        else:
            return f"SCHED_FIFO {rt_priority}"
    why = _request_slice(tid)
    got = "normal priority" if why is not None else f"normal priority, {SLICE_NS / 1e6:g} ms slice"
    notes = [n for n in (fifo_refused, why and f"no short slice: {why}") if n]
    return f"{got} ({'; '.join(notes)})" if notes else got
