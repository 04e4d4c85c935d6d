"""The 200 Hz loop and the session it steps, in a process of their own (:class:`LoopProcess`, as
``fingerdrive serve`` runs it) or in the caller's, stepped by the caller (:class:`LocalLoop`, for tests).

As a thread beside the socket work the loop shared one GIL with it: a socket thread the kernel
preempted while it held the GIL held up the tick behind it. Under the load bench at normal priority
the thread missed 0.42-0.63 % of its deadlines; in a process of its own, 0.02-0.08 % in the same
hour (``docs/decisions/0013-200-hz-loop-in-its-own-process.md``). Its only company there is two
small threads: one answers the server's requests, one writes the state frames to it, so a tick
never waits for the server.

The server reaches the session through ``call(fn, *args)``: ``fn(session, *args)`` runs under the
session lock where the session lives, and its result or exception comes back (pickled, from the loop's
process). State frames come the other way at 33 Hz through a one-slot mailbox (the newest state wins,
events are kept), on a pipe the server reads from its event loop.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import dataclasses
import gc
import json
import logging
import multiprocessing as mp
import pickle
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from typing import Any, TypeVar

from fingerdrive.errors import FingerdriveError, ParameterError
from fingerdrive.server.protocol import Control, encode
from fingerdrive.server.scheduling import RT_PRIORITY_REQUESTS, LoopPriority, prioritise
from fingerdrive.server.session import EVENT_HISTORY, Session, headline

__all__ = ["CALL_TIMEOUT_S", "LocalLoop", "LoopProcess", "LoopStoppedError", "Published"]

log = logging.getLogger("fingerdrive.serve")

STATE_HZ = 30.0
# Every fifth state message carries the on-line modified paths (6 Hz): they change slowly.
_PATHS_EVERY = 5
#: How long the server waits for the loop's process to answer a request, s (a request takes well
#: under a millisecond; the loop's process is stuck or gone if it takes this long).
CALL_TIMEOUT_S = 5.0
# How long the loop's process may take to build its session: a ROS 2 session first waits for every
# robot's odometry (``--odom-wait-s``), so this only catches a process that never starts.
_START_TIMEOUT_S = 300.0

T = TypeVar("T")


class LoopStoppedError(FingerdriveError):
    """The loop's process has ended or stopped answering: nothing more can be commanded."""


@dataclass(frozen=True)
class Published:
    """What the loop hands the server at 33 Hz: the state frame of ``tick`` and the events since the
    last frame, encoded, with the loop's own counts."""

    state: str
    tick: int
    events: tuple[str, ...]
    ticks: int
    deadline_misses: int


def _publish(
    session: Session, *, with_paths: bool, tick_rate_hz: float, ticks: int, deadline_misses: int
) -> Published:
    """The session's state now and the events since the last frame, encoded."""
    state = encode(
        "state",
        **session.state_message(with_paths=with_paths),
        tick_rate_hz=round(tick_rate_hz, 1),
        deadline_misses=deadline_misses,
    )
    events = tuple(encode("event", **e) for e in session.drain_events())
    return Published(state, session.sim.tick_count, events, ticks, deadline_misses)


@dataclass(eq=False)
class _Ticker:
    """The 200 Hz loop over one session, in the loop's process."""

    session: Session
    lock: threading.Lock = field(default_factory=threading.Lock)
    ticks: int = 0
    deadline_misses: int = 0
    tick_rate_hz: float = 0.0

    def run(self, stop: threading.Event, publish: Callable[[Published], None]) -> None:
        """Ticks paced by a fixed-step accumulator on the monotonic clock (timers jitter by
        milliseconds); a tick that ends after the next one was due is a deadline miss."""
        dt = self.session.sim.dt_s
        # At least STATE_HZ: 200 Hz / 6 = 33 Hz.
        state_every = max(1, int(1.0 / (STATE_HZ * dt)))
        start = time.monotonic()
        rate_window = (start, 0)
        n = 0
        while not stop.is_set():
            due = start + n * dt
            now = time.monotonic()
            if now < due:
                time.sleep(due - now)
            elif now - due > 0.25:  # far behind (the machine stalled): drop the backlog, count it
                skipped = int((now - due) / dt)
                self.deadline_misses += skipped
                start += skipped * dt
                continue
            try:
                with self.lock:
                    self.session.step()
                    frame = None
                    if n % state_every == 0:
                        frame = _publish(
                            self.session,
                            with_paths=(n // state_every) % _PATHS_EVERY == 0,
                            tick_rate_hz=self.tick_rate_hz,
                            ticks=self.ticks + 1,
                            deadline_misses=self.deadline_misses,
                        )
                self.ticks += 1
                n += 1
                if time.monotonic() > start + n * dt:
                    self.deadline_misses += 1
                if frame is not None:
                    publish(frame)
                    t0, c0 = rate_window
                    if time.monotonic() - t0 >= 1.0:
                        self.tick_rate_hz = (self.ticks - c0) / (time.monotonic() - t0)
                        rate_window = (time.monotonic(), self.ticks)
            except Exception:  # the robots must keep being commanded: log, stop them, carry on
                log.exception("tick %d failed; every robot is stopped", self.ticks)
                with self.lock:
                    self.session.control(Control("estop", None))
                n += 1


class _Mailbox:
    """The newest state frame and every event not yet written, and the thread that writes them to the
    server: the tick never blocks on the pipe, whatever the server is doing."""

    def __init__(self, out: Connection) -> None:
        self.out = out
        self.frame: Published | None = None
        self.events: collections.deque[str] = collections.deque(maxlen=EVENT_HISTORY)
        self.ready = threading.Condition()
        self.closed = False
        self.thread = threading.Thread(target=self._write, name="fingerdrive-states", daemon=True)
        self.thread.start()

    def put(self, frame: Published) -> None:
        with self.ready:
            self.frame = frame
            self.events.extend(frame.events)
            self.ready.notify()

    def close(self) -> None:
        with self.ready:
            self.closed = True
            self.ready.notify()
        self.thread.join(timeout=2.0)

    def _write(self) -> None:
        while True:
            with self.ready:
                while self.frame is None and not self.closed:
                    self.ready.wait()
                if self.frame is None:
                    return
                frame = dataclasses.replace(self.frame, events=tuple(self.events))
                self.frame = None
                self.events.clear()
            try:
                self.out.send(frame)
            except OSError:  # the server is gone; the request thread notices and closes the session
                return


def _on_sigterm(signum: int, frame: object) -> None:
    raise SystemExit(0)


def _serve_loop(
    build: Callable[[], Session],
    requests: Connection,
    states: Connection,
    priority: LoopPriority,
    log_level: int,
) -> None:
    """The loop's process: build the session, tick it, answer requests until told to stop or until
    the server is gone (killed: its end of the pipe closes), then stop every robot and close the
    recording."""
    logging.basicConfig(level=log_level, format="%(asctime)s %(name)s: %(message)s")
    # Ctrl-C in a terminal reaches the whole process group: the server stops this process in order.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        session = build()
    except Exception as exc:
        requests.send((False, FingerdriveError(f"the session could not be built: {exc}")))
        return
    ticker = _Ticker(session)
    # A thread that wants the GIL gets it within 0.5 ms instead of the default 5 ms.
    sys.setswitchinterval(0.0005)
    # A full collection holds the GIL for as long as it takes to walk every object (27-30 ms with the
    # server's modules loaded, six missed ticks each time). What exists now lives as long as the loop.
    gc.collect()
    gc.freeze()
    stop = threading.Event()
    mailbox = _Mailbox(states)
    thread = threading.Thread(target=ticker.run, args=(stop, mailbox.put), name="fingerdrive-200hz")
    thread.start()
    assert thread.native_id is not None
    try:
        policy = prioritise(thread.native_id, priority)
        # This thread answers the server, STOP among its requests: next after the tick.
        prioritise(threading.get_native_id(), priority, RT_PRIORITY_REQUESTS)
        requests.send((True, (policy, headline(session))))
        while True:
            try:
                request = requests.recv()
            except EOFError:
                log.warning("the server is gone: every robot is stopped")
                break
            if request is None:
                break
            fn, args = request
            try:
                with ticker.lock:
                    reply: tuple[bool, object] = (True, fn(session, *args))
            except Exception as exc:
                reply = (False, exc)
            try:
                requests.send(reply)
            except Exception as exc:  # an exception or a value that does not pickle
                requests.send((False, FingerdriveError(f"{type(exc).__name__}: {exc}")))
    finally:
        stop.set()
        thread.join(timeout=2.0)
        with ticker.lock:
            session.close()
        with contextlib.suppress(OSError):
            requests.send((None, "closed"))
        mailbox.close()


class LocalLoop:
    """The session in this process with no loop of its own: the caller steps it (tests)."""

    def __init__(self, session: Session) -> None:
        self.session = session
        self.lock = threading.Lock()
        self.ticks = 0
        self.deadline_misses = 0
        self.policy = "stepped by the caller"
        self.failure: str | None = None

    def call(self, fn: Callable[..., T], *args: Any) -> T:
        with self.lock:
            return fn(self.session, *args)

    def attach(self, deliver: Callable[[Published], None]) -> None:
        """Nothing runs here: states reach the clients when the caller broadcasts them."""

    def publish(self, *, with_paths: bool) -> Published:
        """The state now, and the events since the last one."""
        with self.lock:
            return _publish(self.session, with_paths=with_paths, tick_rate_hz=0.0, ticks=0, deadline_misses=0)

    def close(self) -> None:
        with self.lock:
            self.session.close()


class LoopProcess:
    """The session built by ``build`` (picklable: it is sent to the new process) and stepped at 200 Hz
    in a process of its own, at ``priority``."""

    def __init__(self, build: Callable[[], Session], priority: LoopPriority) -> None:
        self.build = build
        self.priority = priority
        self.ticks = 0
        self.deadline_misses = 0
        self.policy = "not started"
        self.headline = ""
        self.latest_state: str | None = None
        self.process: Any = None
        self._requests: Connection | None = None
        self._states: Connection | None = None
        self._calling = threading.Lock()
        self._stopped: str | None = "not started"
        #: Why the loop ended on its own (killed, crashed), if it did; ``on_failure`` is then called,
        #: on the event loop: ``fingerdrive serve`` stops the server.
        self.failure: str | None = None
        self.on_failure: Callable[[], None] | None = None
        self._deliver: Callable[[Published], None] | None = None
        self._event_loop: asyncio.AbstractEventLoop | None = None

    @property
    def pid(self) -> int | None:
        return None if self.process is None else int(self.process.pid)

    def start(self) -> None:
        """Start the process and wait for its session (a ROS 2 session waits for odometry first).

        Raises:
            FingerdriveError: the session could not be built.
        """
        if self.process is not None:
            return
        ctx = mp.get_context("spawn")  # not fork: the server may already hold threads, DDS, files
        self._requests, child_requests = ctx.Pipe()
        self._states, child_states = ctx.Pipe(duplex=False)
        self.process = ctx.Process(
            target=_serve_loop,
            args=(
                self.build,
                child_requests,
                child_states,
                self.priority,
                logging.getLogger().getEffectiveLevel(),
            ),
            name="fingerdrive-loop",
            daemon=True,
        )
        try:
            self.process.start()
        except (pickle.PicklingError, AttributeError, TypeError) as exc:
            self.process = None
            for conn in (self._requests, child_requests, self._states, child_states):
                conn.close()
            raise ParameterError(
                "session: what builds it is sent to the loop's process, so it must pickle (a module-level "
                f"function, or a functools.partial of one): {exc}"
            ) from None
        child_requests.close()
        child_states.close()
        self._stopped = None
        self.policy, self.headline = self._answer(_START_TIMEOUT_S, "start")

    def attach(self, deliver: Callable[[Published], None]) -> None:
        """Hand every state frame to ``deliver``, on the running event loop."""
        self.start()
        assert self._states is not None
        self._deliver = deliver
        self._event_loop = asyncio.get_running_loop()
        self._event_loop.add_reader(self._states.fileno(), self._read_states)

    def _read_states(self) -> None:
        assert self._states is not None
        assert self._deliver is not None
        try:
            while self._states.poll():
                frame: Published = self._states.recv()
                self.ticks, self.deadline_misses = frame.ticks, frame.deadline_misses
                self.latest_state = frame.state
                self._deliver(frame)
        except (EOFError, OSError):
            self._detach()
            if self._stopped is None:
                self.process.join(1.0)
                self._stopped = f"the 200 Hz loop's process has ended (exit code {self.process.exitcode})"
                self.failure = self._stopped
                log.error("%s", self._stopped)
                if self.on_failure is not None:
                    self.on_failure()

    def _detach(self) -> None:
        if self._event_loop is not None and self._states is not None:
            self._event_loop.remove_reader(self._states.fileno())
        self._event_loop = None

    def latest(self) -> dict[str, Any] | None:
        """The newest state frame the server has, parsed."""
        text = self.latest_state
        return None if text is None else dict(json.loads(text))

    def call(self, fn: Callable[..., T], *args: Any) -> T:
        if self._stopped is not None:
            raise LoopStoppedError(f"{self._stopped}: nothing can be commanded")
        assert self._requests is not None
        with self._calling:
            try:
                self._requests.send((fn, args))
            except OSError:
                self._stopped = "the 200 Hz loop's process has ended"
                raise LoopStoppedError(self._stopped) from None
            value: T = self._answer(CALL_TIMEOUT_S, getattr(fn, "__name__", "a request"))
        return value

    def _answer(self, timeout_s: float, what: str) -> Any:
        assert self._requests is not None
        try:
            if not self._requests.poll(timeout_s):
                self._stopped = f"the 200 Hz loop's process did not answer {what} in {timeout_s:g} s"
                raise LoopStoppedError(self._stopped)
            ok, value = self._requests.recv()
        except (EOFError, OSError):
            self._stopped = "the 200 Hz loop's process has ended"
            raise LoopStoppedError(self._stopped) from None
        if ok is None:  # it stopped (SIGTERM) instead of answering
            self._stopped = "the 200 Hz loop has stopped"
            raise LoopStoppedError(self._stopped)
        if not ok:
            assert isinstance(value, BaseException)
            raise value
        return value

    def close(self, timeout_s: float = 10.0) -> None:
        """Stop the loop: every robot stopped, the recording closed; the process ends."""
        if self.process is None:
            return
        if self._stopped is None and self._requests is not None:
            with self._calling, contextlib.suppress(OSError, EOFError):
                self._requests.send(None)
                if self._requests.poll(timeout_s):
                    self._requests.recv()
        self._stopped = "the 200 Hz loop was stopped"
        self._detach()
        for conn in (self._requests, self._states):
            if conn is not None:
                conn.close()  # a frame the loop is still writing fails at once instead of blocking
        self.process.join(timeout_s)
        if self.process.is_alive():
            log.error("the 200 Hz loop's process did not end; killing it")
            self.process.kill()
            self.process.join(timeout_s)
