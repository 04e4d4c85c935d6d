"""The 200 Hz thread's place in the scheduler: SCHED_FIFO where allowed, else a short EEVDF slice."""

import os
import platform
import shutil
import subprocess
import sys
import threading

import pytest

from fingerdrive.server.scheduling import SLICE_NS, prioritise, slice_ns

pytestmark = pytest.mark.skipif(platform.system() != "Linux", reason="Linux scheduling")


def _kernel_has_custom_slices() -> bool:
    major, minor = (int(x) for x in platform.release().split(".")[:2])
    return (major, minor) >= (6, 12) and platform.machine() in ("x86_64", "aarch64")


def _in_a_fresh_thread(policy, nice=0):
    """A stand-in loop thread (at ``nice``), prioritised from another thread, as the server does."""
    ready, release = threading.Event(), threading.Event()
    ids = {}

    def loop():
        ids["loop"] = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, ids["loop"], nice)
        ready.set()
        release.wait()

    thread = threading.Thread(target=loop)
    thread.start()
    ready.wait()
    try:
        policy_text = prioritise(ids["loop"], policy)
        return {
            "policy": policy_text,
            "scheduler": os.sched_getscheduler(ids["loop"]),
            "slice_ns": slice_ns(ids["loop"]),
            "nice": os.getpriority(os.PRIO_PROCESS, ids["loop"]),
            "caller_nice": os.getpriority(os.PRIO_PROCESS, threading.get_native_id()),
        }
    finally:
        release.set()
        thread.join()


def test_none_leaves_the_thread_as_it_is():
    got = _in_a_fresh_thread("none")
    assert got["policy"] == "normal priority"
    assert got["scheduler"] == os.SCHED_OTHER
    assert got["slice_ns"] != SLICE_NS


def test_realtime_takes_sched_fifo_where_allowed():
    got = _in_a_fresh_thread("realtime")
    if got["policy"] == "SCHED_FIFO 10":  # allowed here (CAP_SYS_NICE)
        assert got["scheduler"] == os.SCHED_FIFO
    else:
        assert "SCHED_FIFO refused" in got["policy"] and got["scheduler"] == os.SCHED_OTHER
    before = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    assert got["caller_nice"] == before  # the socket side is left as it was


@pytest.mark.skipif(not _kernel_has_custom_slices(), reason="custom slices need Linux 6.12+")
def test_the_slice_is_asked_for_and_the_nice_value_kept():
    got = _in_a_fresh_thread("slice", nice=3)
    assert got["policy"] == "normal priority, 0.5 ms slice"
    assert got["scheduler"] == os.SCHED_OTHER
    assert got["slice_ns"] == SLICE_NS
    # sched_setattr sets the nice value too: the thread keeps its own, not the caller's.
    assert got["nice"] == 3


@pytest.mark.skipif(not _kernel_has_custom_slices(), reason="custom slices need Linux 6.12+")
@pytest.mark.skipif(
    shutil.which("setpriv") is None or os.geteuid() != 0, reason="drops CAP_SYS_NICE with setpriv, as root"
)
def test_without_cap_sys_nice_realtime_falls_back_to_the_slice():
    probe = (
        "import os, threading\n"
        "from fingerdrive.server.scheduling import prioritise, slice_ns\n"
        "t = threading.get_native_id()\n"
        "print(prioritise(t, 'realtime'))\n"
        "print(os.sched_getscheduler(t), slice_ns(t))\n"
    )
    out = subprocess.run(
        ["setpriv", "--bounding-set=-sys_nice", "--inh-caps=-sys_nice", sys.executable, "-c", probe],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout.splitlines()
    assert out[0].startswith("normal priority, 0.5 ms slice (SCHED_FIFO refused: Operation not permitted")
    assert out[1] == f"{os.SCHED_OTHER} {SLICE_NS}"
