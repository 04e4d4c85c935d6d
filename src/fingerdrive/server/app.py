"""``fingerdrive serve``: the page and one WebSocket over Starlette, the world stepped at 200 Hz.

Safe by default: the server binds 127.0.0.1; the page and the socket need a per-launch token (an
operator token that may command, a viewer token that may only watch), compared in constant time; the
socket's ``Origin`` must be the page's own; each connection has a message-rate budget. A bad message
gets an ``error`` reply and the connection, the other clients and the 200 Hz loop carry on.

The loop paces ticks with a fixed-step accumulator against the monotonic clock (asyncio timers jitter
by milliseconds) and counts deadline misses; every client gets the state at 30 Hz through its own
one-slot mailbox, so a slow reader only misses frames.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import gc
import hmac
import logging
import secrets
import sys
import threading
import time
from collections.abc import AsyncIterator
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import HTMLResponse, PlainTextResponse, Response
from starlette.routing import Mount, Route, WebSocketRoute
from starlette.staticfiles import StaticFiles
from starlette.websockets import WebSocket, WebSocketDisconnect

from .. import _check
from ..errors import FingerdriveError
from ..protocol import (
    PROTOCOL_VERSION,
    Ack,
    AddObstacle,
    ClientMessage,
    Control,
    Hello,
    ProtocolError,
    RemoveObstacle,
    SetParams,
    StrokeMessage,
    decode,
    encode,
)
from .scheduling import LOOP_PRIORITIES, LoopPriority, prioritise
from .session import Session

__all__ = ["TRANSPORT_MAX_BYTES", "Server", "Tokens", "create_app", "uvicorn_config"]

log = logging.getLogger("fingerdrive.serve")

STATE_HZ = 30.0
# Every fifth state message carries the on-line modified paths (6 Hz): they change slowly.
_PATHS_EVERY = 5
# Message budget per connection: a finger at 240 Hz with previews at 20 Hz stays far below it.
RATE_PER_S = 60.0
RATE_BURST = 120.0
# A message up to protocol.MAX_MESSAGE_BYTES is decoded; one a little longer gets an error reply; beyond
# this uvicorn closes the connection (code 1009) without buffering the rest.
TRANSPORT_MAX_BYTES = 300_000
URGENT_DEPTH = 256
# States sent and not yet acknowledged, at most, to a client that acknowledges: two, so a page one
# network round trip of up to 66 ms away still gets the full 30 Hz.
MAX_UNACKED = 2
# An acknowledgement is a few dozen bytes ({"type": "ack", "tick": 9223372036854775807} is 45).
_ACK_BYTES = 64
PING_INTERVAL_S = 5.0
PING_TIMEOUT_S = 10.0


@dataclass(frozen=True)
class Tokens:
    """The per-launch secrets: ``operator`` may command, ``viewer`` may watch."""

    operator: str = field(default_factory=lambda: secrets.token_urlsafe(24))
    viewer: str = field(default_factory=lambda: secrets.token_urlsafe(24))

    def role(self, presented: str | None) -> str | None:
        """``operator``, ``viewer`` or ``None``; both comparisons always run, in constant time."""
        given = (presented or "").encode()
        is_operator = hmac.compare_digest(given, self.operator.encode())
        is_viewer = hmac.compare_digest(given, self.viewer.encode())
        return "operator" if is_operator else "viewer" if is_viewer else None


@dataclass
class Counters:
    """What the access and input checks refused, for logs and tests."""

    refused_token: int = 0
    refused_origin: int = 0
    refused_command: int = 0
    bad_messages: int = 0
    rate_limited: int = 0


class Client:
    """One connection: its role, its replies and events in order, and a one-slot mailbox for state
    (newest wins), so a client that reads slowly misses state frames and nothing piles up here.

    What was already written can still pile up in the socket buffers and the client's own queue (a
    browser's WebSocket has no backpressure): a client that acknowledges states (:class:`Ack`, as the
    page does) is sent a new one only while fewer than ``MAX_UNACKED`` are unacknowledged."""

    def __init__(self, ws: WebSocket, role: str) -> None:
        self.ws = ws
        self.role = role
        self.latest_state: str | None = None
        self.latest_tick = 0
        self.acknowledges = False
        self.unacked: collections.deque[int] = collections.deque()
        self.urgent: collections.deque[str] = collections.deque(maxlen=URGENT_DEPTH)
        self.states_dropped = 0
        self.wake = asyncio.Event()
        self.allowance = RATE_BURST
        self.last = time.monotonic()

    def offer_state(self, text: str, tick: int) -> None:
        if self.latest_state is not None:
            self.states_dropped += 1
        self.latest_state = text
        self.latest_tick = tick
        self.wake.set()

    def acknowledge(self, tick: int) -> bool:
        """The client has the state of ``tick``; False if no state sent to it was waiting for that."""
        self.acknowledges = True
        if not self.unacked or self.unacked[0] > tick:
            return False
        while self.unacked and self.unacked[0] <= tick:
            self.unacked.popleft()
        self.wake.set()
        return True

    def send_soon(self, text: str) -> None:
        """Replies and events: kept in order; a client that lets URGENT_DEPTH pile up loses the oldest."""
        self.urgent.append(text)
        self.wake.set()

    def next_message(self) -> str | None:
        """What to send next: replies and events first, then the newest state."""
        if self.urgent:
            return self.urgent.popleft()
        if self.latest_state is None or (self.acknowledges and len(self.unacked) >= MAX_UNACKED):
            return None
        text, self.latest_state = self.latest_state, None
        if self.acknowledges:
            self.unacked.append(self.latest_tick)
        return text

    def spend(self) -> bool:
        now = time.monotonic()
        self.allowance = min(RATE_BURST, self.allowance + (now - self.last) * RATE_PER_S)
        self.last = now
        if self.allowance < 1.0:
            return False
        self.allowance -= 1.0
        return True


class Server:
    """The session, its clients and the real-time loop."""

    def __init__(
        self,
        session: Session,
        tokens: Tokens | None = None,
        *,
        realtime: bool = True,
        loop_priority: LoopPriority = "realtime",
    ) -> None:
        _check.one_of("loop_priority", loop_priority, LOOP_PRIORITIES)
        self.session = session
        self.tokens = tokens or Tokens()
        self.realtime = realtime
        self.loop_priority = loop_priority
        self.loop_policy = "not started"
        self.clients: set[Client] = set()
        self.counters = Counters()
        self.ticks = 0
        self.deadline_misses = 0
        self.tick_rate_hz = 0.0
        # The loop thread and the event loop both touch the session: one lock, held for a tick
        # (~30 us) or for planning one stroke (~1 ms).
        self.lock = threading.Lock()

    # ---- the loop ----

    def run_loop(self, stop: threading.Event, loop: asyncio.AbstractEventLoop) -> None:
        """The 200 Hz loop, in its own thread: a tick must not wait for the event loop's socket work.
        Ticks are paced by a fixed-step accumulator on the monotonic clock; state goes to the clients
        through ``loop``."""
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
                    state = (
                        self.state_text(with_paths=(n // state_every) % _PATHS_EVERY == 0)
                        if n % state_every == 0
                        else None
                    )
                    events = self.session.drain_events() if state is not None else []
                    tick = self.session.sim.tick_count
                self.ticks += 1
                n += 1
                if time.monotonic() > start + n * dt:
                    self.deadline_misses += 1
                if state is not None:
                    loop.call_soon_threadsafe(self.deliver, state, tick, events)
                    t0, c0 = rate_window
                    if time.monotonic() - t0 >= 1.0:
                        self.tick_rate_hz = (self.ticks - c0) / (time.monotonic() - t0)
                        rate_window = (time.monotonic(), self.ticks)
            except Exception:  # the robots must keep being commanded: log, stop them, carry on
                log.exception("tick %d failed; every robot is stopped", self.ticks)
                with self.lock:
                    self.session.control(Control("estop", None))
                n += 1

    def state_text(self, *, with_paths: bool) -> str:
        state = self.session.state_message(with_paths=with_paths)
        state["tick_rate_hz"] = round(self.tick_rate_hz, 1)
        state["deadline_misses"] = self.deadline_misses
        state["clients"] = len(self.clients)
        return encode("state", **state)

    def deliver(self, state: str, tick: int, events: list[dict[str, object]]) -> None:
        """On the event loop: hand the state frame of ``tick`` and the events to every client."""
        for c in list(self.clients):
            c.offer_state(state, tick)
            for e in events:
                c.send_soon(encode("event", **e))

    def broadcast(self, *, with_paths: bool) -> None:
        """Send the state now (from the event loop; the loop thread does this at 33 Hz)."""
        with self.lock:
            text = self.state_text(with_paths=with_paths)
            tick = self.session.sim.tick_count
            events = self.session.drain_events()
        self.deliver(text, tick, events)

    def send_all(self, text: str) -> None:
        for c in list(self.clients):
            c.send_soon(text)

    # ---- one connection ----

    def origin_ok(self, ws: WebSocket) -> bool:
        origin = ws.headers.get("origin")
        if origin is None:
            return True  # not a browser: the token alone decides
        host = ws.headers.get("host", "")
        return origin in (f"http://{host}", f"https://{host}")

    async def connection(self, ws: WebSocket) -> None:
        role = self.tokens.role(ws.query_params.get("token"))
        if not self.origin_ok(ws):
            self.counters.refused_origin += 1
            log.warning("refused a WebSocket from origin %r", ws.headers.get("origin"))
            await ws.close(code=4403)
            return
        if role is None:
            self.counters.refused_token += 1
            log.warning("refused a WebSocket with a missing or wrong token")
            await ws.close(code=4401)
            return
        await ws.accept()
        client = Client(ws, role)
        self.clients.add(client)
        with self.lock:
            welcome = encode(
                "welcome",
                version=PROTOCOL_VERSION,
                role=role,
                world=self.session.world_message(),
                tolerance_m=self.session.tolerance_m,
            )
        await ws.send_text(welcome)
        sender = asyncio.create_task(self._sender(client))
        try:
            while True:
                message = await ws.receive()
                if message["type"] == "websocket.disconnect":
                    break
                text = message.get("text")
                reply = self.handle(client, text if text is not None else message.get("bytes", b""))
                if reply is not None:
                    client.send_soon(reply)
        except WebSocketDisconnect:
            pass
        finally:
            self.clients.discard(client)
            log.info("a %s left; %d state frames were skipped for it", role, client.states_dropped)
            sender.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await sender

    async def _sender(self, client: Client) -> None:
        try:
            while True:
                await client.wake.wait()
                client.wake.clear()
                while (text := client.next_message()) is not None:
                    await client.ws.send_text(text)
        except (WebSocketDisconnect, RuntimeError, OSError):
            return

    def handle(self, client: Client, raw: str | bytes) -> str | None:
        """One client message; returns the reply for that client (or ``None``)."""
        # An acknowledgement of a state sent is not charged to the message budget (it comes with every
        # state); anything else short that claims to be one is, below. A short message decoded here is
        # not decoded again.
        msg: ClientMessage | None = None
        if isinstance(raw, str) and len(raw) <= _ACK_BYTES and client.unacked:
            with contextlib.suppress(ProtocolError):
                msg = decode(raw)
            if isinstance(msg, Ack) and client.acknowledge(msg.tick):
                return None
        if not client.spend():
            self.counters.rate_limited += 1
            return encode("error", message=f"too many messages: at most {RATE_PER_S:g} per second")
        try:
            if msg is None:
                msg = decode(raw)
            if isinstance(msg, Hello):
                return None
            if isinstance(msg, Ack):
                client.acknowledge(msg.tick)
                return None
            if client.role != "operator":
                self.counters.refused_command += 1
                log.warning("refused %s from a viewer", type(msg).__name__)
                raise ProtocolError("this link is read-only: commands need the operator link")
            if isinstance(msg, StrokeMessage):
                # Planning a long stroke takes milliseconds: not while holding up the 200 Hz thread.
                with self.lock:
                    view = self.session.snapshot()
                if msg.preview:
                    return encode("preview", **self.session.preview(msg, view))
                plans = self.session.plan_stroke(msg, view)
                with self.lock:
                    self.session.start(plans, msg)
                for rid, plan in plans:
                    self.send_all(encode("plan", **self.session.plan_message(rid, plan)))
                return None
            with self.lock:
                return self._apply(msg)
        except ProtocolError as exc:
            self.counters.bad_messages += 1
            return encode("error", message=str(exc))
        except FingerdriveError as exc:
            self.counters.bad_messages += 1
            return encode("error", message=str(exc))

    def _apply(self, msg: object) -> str | None:
        """An operator's command, under the session lock; returns the reply for that client."""
        if isinstance(msg, Control):
            self.session.control(msg)
            self.send_all(encode("control", action=msg.action, robot=msg.robot))
            return None
        if isinstance(msg, SetParams):
            self.session.settings(msg)
            return encode("settings", tolerance_m=self.session.tolerance_m)
        if isinstance(msg, AddObstacle):
            self.session.add_obstacle(msg)
        elif isinstance(msg, RemoveObstacle):
            self.session.remove_obstacle(msg)
        self.send_all(encode("world", **self.session.world_message()))
        return None


def _static_dir() -> Path:
    return Path(str(resources.files("fingerdrive").joinpath("server", "static")))


def create_app(server: Server) -> Starlette:
    """The Starlette application: ``/`` the page, ``/static`` its files, ``/ws`` the socket."""
    page = (_static_dir() / "index.html").read_text("utf-8")

    async def index(request: Request) -> Response:
        if server.tokens.role(request.query_params.get("token")) is None:
            server.counters.refused_token += 1
            log.warning("refused the page without a valid token")
            return PlainTextResponse(
                "fingerdrive: open the link printed by `fingerdrive serve` (it carries the token)", 401
            )
        return HTMLResponse(page, headers={"Cache-Control": "no-store", "X-Frame-Options": "DENY"})

    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        stop = threading.Event()
        thread = None
        if server.realtime:
            # A thread that wants the GIL gets it within 0.5 ms instead of the default 5 ms: the tick
            # thread must not wait a whole period behind socket work.
            sys.setswitchinterval(0.0005)
            # A full collection holds the GIL for as long as it takes to walk every object: 27-30 ms
            # with the server's modules loaded, six missed ticks each time. What exists at start-up
            # lives as long as the server, so it is taken out of the collector's walk.
            gc.collect()
            gc.freeze()
            thread = threading.Thread(
                target=server.run_loop,
                args=(stop, asyncio.get_running_loop()),
                name="fingerdrive-200hz",
                daemon=True,
            )
            thread.start()
            server.loop_policy = (
                "normal priority"
                if thread.native_id is None
                else prioritise(thread.native_id, server.loop_priority)
            )
            log.info("200 Hz loop: %s", server.loop_policy)
        try:
            yield
        finally:
            stop.set()
            if thread is not None:
                thread.join(timeout=2.0)
            with server.lock:
                server.session.close()
            log.info("stopped: every robot commanded to rest, recording (if any) closed")

    return Starlette(
        routes=[
            Route("/", index),
            WebSocketRoute("/ws", server.connection),
            Mount("/static", StaticFiles(directory=_static_dir()), name="static"),
        ],
        lifespan=lifespan,
    )


def uvicorn_config(
    server: Server,
    host: str,
    port: int,
    *,
    ping_interval_s: float = PING_INTERVAL_S,
    ping_timeout_s: float = PING_TIMEOUT_S,
) -> Any:
    """How ``fingerdrive serve`` runs the app (the tests run the same). A client that answers no
    WebSocket ping for ``ping_timeout_s`` (it stopped reading, or its network went away without a
    word) is disconnected: browsers answer pings by themselves, even from a busy page."""
    import uvicorn

    return uvicorn.Config(
        create_app(server),
        host=host,
        port=port,
        log_level="warning",
        ws_max_size=TRANSPORT_MAX_BYTES,
        ws_ping_interval=ping_interval_s,
        ws_ping_timeout=ping_timeout_s,
    )


def describe(server: Server, host: str, port: int) -> dict[str, Any]:
    base = f"http://{'127.0.0.1' if host in ('0.0.0.0', '::') else host}:{port}/"
    return {
        "operator_url": f"{base}?token={server.tokens.operator}",
        "viewer_url": f"{base}?token={server.tokens.viewer}",
    }
