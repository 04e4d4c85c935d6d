"""``fingerdrive serve``: the page and one WebSocket over Starlette, the world stepped at 200 Hz.

Safe by default: the server binds 127.0.0.1; the page and the socket need a per-launch token (an
operator token that may command, a viewer token that may only watch), compared in constant time; the
socket's ``Origin`` must be the page's own; each connection has a message-rate budget. A bad message
gets an ``error`` reply and the connection, the other clients and the 200 Hz loop carry on.

The world is stepped at 200 Hz in a process of its own (:mod:`fingerdrive.server.loop`), so that
nothing here shares its GIL; every client gets the state at 30 Hz through its own one-slot mailbox, so
a slow reader only misses frames.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import hmac
import logging
import secrets
import time
from collections.abc import AsyncIterator, Callable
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
from .loop import LocalLoop, LoopProcess, LoopStoppedError, Published
from .scheduling import LOOP_PRIORITIES, LoopPriority
from .session import Session

__all__ = ["TRANSPORT_MAX_BYTES", "Server", "Tokens", "create_app", "uvicorn_config"]

log = logging.getLogger("fingerdrive.serve")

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
    """The clients, their access, and the loop that steps the session.

    ``session`` is either a :class:`Session`, kept in this process and stepped by the caller (tests),
    or a picklable callable that builds one, which then lives and is stepped at 200 Hz in a process of
    its own (:class:`LoopProcess`, as ``fingerdrive serve`` runs it) at ``loop_priority``."""

    def __init__(
        self,
        session: Session | Callable[[], Session],
        tokens: Tokens | None = None,
        *,
        loop_priority: LoopPriority = "realtime",
    ) -> None:
        _check.one_of("loop_priority", loop_priority, LOOP_PRIORITIES)
        self.loop: LocalLoop | LoopProcess = (
            LocalLoop(session) if isinstance(session, Session) else LoopProcess(session, loop_priority)
        )
        self.tokens = tokens or Tokens()
        self.clients: set[Client] = set()
        self.counters = Counters()

    @property
    def ticks(self) -> int:
        return self.loop.ticks

    @property
    def deadline_misses(self) -> int:
        return self.loop.deadline_misses

    @property
    def loop_policy(self) -> str:
        return self.loop.policy

    def deliver(self, frame: Published) -> None:
        """On the event loop: hand a state frame and its events to every client."""
        for c in list(self.clients):
            c.offer_state(frame.state, frame.tick)
            for e in frame.events:
                c.send_soon(e)

    def broadcast(self, *, with_paths: bool) -> None:
        """Send the state now, where the caller steps the session (the loop does this at 33 Hz)."""
        assert isinstance(self.loop, LocalLoop), "the loop's process sends the state itself"
        self.deliver(self.loop.publish(with_paths=with_paths))

    def send_all(self, text: str) -> None:
        for c in list(self.clients):
            c.send_soon(text)

    def _count_clients(self) -> None:
        with contextlib.suppress(LoopStoppedError):
            self.loop.call(Session.watched_by, len(self.clients))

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
        try:
            welcome = self.loop.call(Session.welcome)
        except LoopStoppedError as exc:
            await ws.close(code=1011, reason=str(exc)[:120])
            return
        client = Client(ws, role)
        self.clients.add(client)
        self._count_clients()
        await ws.send_text(encode("welcome", version=PROTOCOL_VERSION, role=role, **welcome))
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
            self._count_clients()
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
                # Planning a long stroke takes milliseconds: here, on what the session was, not where
                # the session lives.
                view = self.loop.call(Session.snapshot)
                if msg.preview:
                    return encode("preview", **Session.preview(msg, view))
                plans = Session.plan_stroke(msg, view)
                self.loop.call(Session.start, plans, msg)
                for rid, plan in plans:
                    self.send_all(encode("plan", **Session.plan_message(rid, plan)))
                return None
            return self._apply(msg)
        except ProtocolError as exc:
            self.counters.bad_messages += 1
            return encode("error", message=str(exc))
        except LoopStoppedError as exc:
            return encode("error", message=str(exc))
        except FingerdriveError as exc:
            self.counters.bad_messages += 1
            return encode("error", message=str(exc))

    def _apply(self, msg: object) -> str | None:
        """An operator's command; returns the reply for that client."""
        if isinstance(msg, Control):
            self.loop.call(Session.control, msg)
            self.send_all(encode("control", action=msg.action, robot=msg.robot))
            return None
        if isinstance(msg, SetParams):
            return encode("settings", tolerance_m=self.loop.call(Session.settings, msg))
        if isinstance(msg, AddObstacle):
            world = self.loop.call(Session.add_obstacle, msg)
        else:
            assert isinstance(msg, RemoveObstacle)
            world = self.loop.call(Session.remove_obstacle, msg)
        self.send_all(encode("world", **world))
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
        server.loop.attach(server.deliver)
        log.info("200 Hz loop: %s", server.loop_policy)
        try:
            yield
        finally:
            server.loop.close()
            if server.loop.failure is None:
                log.info("stopped: every robot commanded to rest, recording (if any) closed")
            else:  # nothing was left to stop the robots: a ROS 2 robot's own watchdog does
                log.error("stopped without its loop: a ROS 2 robot now stops only by its own cmd_vel timeout")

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
