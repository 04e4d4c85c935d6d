"""``fingerdrive serve``: the page and one WebSocket over Starlette, the world stepped at 200 Hz.

Safe by default: the server binds 127.0.0.1; the page and the socket need a per-launch token (an
operator token that may command, a viewer token that may only watch), compared in constant time; the
socket's ``Origin`` must be the page's own. A bad message gets an ``error`` reply and the connection,
the other clients and the 200 Hz loop carry on.

STOP comes first: each message is charged to its connection's budget (messages and bytes) as it
arrives, and a connection in debt is left unread until it recovers; a short control is applied at
once, on the event loop; everything else waits in the connection's bounded queue for the one planning
thread, which decodes and plans off the event loop, one message of each connection in turn.

The world is stepped at 200 Hz in a process of its own (:mod:`fingerdrive.server.loop`), so that
nothing here shares its GIL; every client gets the state at 30 Hz through its own one-slot mailbox, so
a slow reader only misses frames.
"""

from __future__ import annotations

import asyncio
import collections
import concurrent.futures
import contextlib
import dataclasses
import hmac
import logging
import os
import secrets
import socket
import struct
import sys
import threading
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

from fingerdrive import _check
from fingerdrive.errors import FingerdriveError
from fingerdrive.server.loop import LocalLoop, LoopProcess, LoopStoppedError, Published
from fingerdrive.server.protocol import (
    CONTROL_MAX_BYTES,
    PROTOCOL_VERSION,
    Ack,
    AddObstacle,
    ClientMessage,
    Control,
    Hello,
    ProtocolError,
    RemoveObstacle,
    RouteMessage,
    SetParams,
    StrokeAssembly,
    StrokeMessage,
    decode,
    encode,
)
from fingerdrive.server.scheduling import LOOP_PRIORITIES, LoopPriority
from fingerdrive.server.session import Session, Snapshot
from fingerdrive.world.obstacles import World

__all__ = ["TRANSPORT_MAX_BYTES", "Server", "Tokens", "create_app", "uvicorn_config"]

log = logging.getLogger("fingerdrive.serve")

# Budget per connection, charged when a message arrives: a finger at 240 Hz sending a preview every
# 50 ms of only its new samples uses about 20 messages and 4 KiB a second; a whole 15,000-sample
# stroke in one message is 240 KiB.
RATE_PER_S = 60.0
RATE_BURST = 120.0
BYTES_PER_S = 512 * 1024
BYTES_BURST = 1024 * 1024
# A message up to protocol.MAX_MESSAGE_BYTES is decoded; one a little longer gets an error reply; beyond
# this uvicorn closes the connection (code 1009) without buffering the rest.
TRANSPORT_MAX_BYTES = 300_000
URGENT_DEPTH = 256
WS_QUEUE = 4
#: The planning thread's nice value: below the event loop that answers STOP and sends states.
PLANNER_NICE = 10
#: Messages of one connection waiting to be decoded or planned, at most, besides one for each robot of
#: the world (so that an operator can send every robot a route at once); one more is refused (busy).
WORK_DEPTH = 16
# States sent and not yet acknowledged, at most, to a client that acknowledges: two, so a page one
# network round trip of up to 66 ms away still gets the full 30 Hz.
MAX_UNACKED = 2
# An acknowledgement is a few dozen bytes ({"type": "ack", "tick": 9223372036854775807} is 45).
_ACK_BYTES = 64
# While the planning thread runs Python, the event loop waits at most this long for the GIL, s
# (CPython's default is 5 ms: a STOP would wait that long several times over).
_SWITCH_INTERVAL_S = 0.0005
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


class _Bucket:
    """A token bucket: ``rate`` a second, at most ``burst`` saved. What arrives is charged whether or
    not it is accepted, so the allowance can go into debt, down to ``-burst``."""

    def __init__(self, rate: float, burst: float) -> None:
        self.rate, self.burst = rate, burst
        self.allowance = burst
        self.last = time.monotonic()

    def spend(self, amount: float) -> bool:
        """Charge ``amount``; whether the allowance covered it."""
        now = time.monotonic()
        self.allowance = min(self.burst, self.allowance + (now - self.last) * self.rate)
        self.last = now
        covered = self.allowance >= amount
        self.allowance = max(self.allowance - amount, -self.burst)
        return covered

    def debt_s(self) -> float:
        """How long until the allowance is out of debt, s."""
        owed = -(self.allowance + (time.monotonic() - self.last) * self.rate)
        return max(owed, 0.0) / self.rate


@dataclass(frozen=True)
class _Outcome:
    """What the planning thread made of one message: the reply for its client, the messages for every
    client, and whether it was refused (counted as a bad message)."""

    reply: str | None = None
    to_all: tuple[str, ...] = ()
    refused: bool = False

    @staticmethod
    def failed(exc: FingerdriveError, stroke_id: int | None = None) -> _Outcome:
        """An ``error`` reply, naming the stroke a piece of which was refused (the page then sends it
        again from its start); a refusal unless the loop has stopped (nothing the client did)."""
        refused = not isinstance(exc, LoopStoppedError)
        fields: dict[str, Any] = {} if stroke_id is None else {"stroke": stroke_id}
        return _Outcome(reply=encode("error", message=str(exc), **fields), refused=refused)


class Client:
    """One connection: its role, its replies and events in order, and a one-slot mailbox for state
    (newest wins), so a client that reads slowly misses state frames and nothing piles up here.

    What was already written can still pile up in the socket buffers and the client's own queue (a
    browser's WebSocket has no backpressure): a client that acknowledges states (:class:`Ack`, as the
    page does) is sent a new one only while fewer than ``MAX_UNACKED`` are unacknowledged.

    Its messages that take time (strokes, and anything longer than a control) wait in ``work``, at most
    ``work_depth`` (``WORK_DEPTH`` and one for each of the world's ``robots``), for the planning thread,
    one at a time; ``strokes`` joins the pieces of its strokes there."""

    def __init__(self, ws: WebSocket, role: str, robots: int = 0) -> None:
        self.ws = ws
        self.role = role
        self.work_depth = WORK_DEPTH + robots
        self.greeted = False
        self.latest_state: str | None = None
        self.latest_tick = 0
        self.acknowledges = False
        self.unacked: collections.deque[int] = collections.deque()
        self.urgent: collections.deque[str] = collections.deque(maxlen=URGENT_DEPTH)
        self.states_dropped = 0
        self.wake = asyncio.Event()
        self.messages = _Bucket(RATE_PER_S, RATE_BURST)
        self.bytes = _Bucket(BYTES_PER_S, BYTES_BURST)
        self.work: collections.deque[str | ClientMessage] = collections.deque()
        self.has_work = asyncio.Event()
        self.strokes = StrokeAssembly()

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

    def spend(self, size_bytes: int) -> str | None:
        """Charge one message of ``size_bytes`` on arrival; the reason if it is over the budget."""
        messages, size = self.messages.spend(1.0), self.bytes.spend(size_bytes)
        if not messages:
            return f"too many messages: at most {RATE_PER_S:g} per second"
        if not size:
            return f"too many bytes: at most {BYTES_PER_S // 1024} KiB per second"
        return None

    def throttle_s(self) -> float:
        """How long to leave this connection unread, s: until its budget is out of debt. Unread, its
        messages wait in the transport and then in TCP, which slows the sender down to the budget,
        at no cost here."""
        return max(self.messages.debt_s(), self.bytes.debt_s())

    def superseded(self, msg: StrokeMessage) -> bool:
        """A preview not worth planning: a later piece of its stroke is already waiting (or a message
        not yet decoded, which may be one)."""
        return any(
            isinstance(m, str) or (isinstance(m, StrokeMessage) and m.stroke_id == msg.stroke_id)
            for m in self.work
        )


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
        #: The one thread that decodes long messages and plans strokes, off the event loop.
        self.planner = concurrent.futures.ThreadPoolExecutor(
            1, thread_name_prefix="fingerdrive-planner", initializer=_background
        )
        #: The static obstacles as the planning thread last fetched them: (version, world).
        self._statics: tuple[int, World] | None = None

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
        tokens = ws.query_params.getlist("token")
        role = self.tokens.role(tokens[0]) if len(tokens) == 1 else None
        if not self.origin_ok(ws):
            self.counters.refused_origin += 1
            log.warning("refused a WebSocket from origin %r", ws.headers.get("origin"))
            await ws.close(code=4403)
            return
        if role is None:
            self.counters.refused_token += 1
            log.warning("refused a WebSocket with a missing or wrong token, or more than one")
            await ws.close(code=4401)
            return
        await ws.accept()
        try:
            welcome = self.loop.call(Session.welcome)
        except LoopStoppedError as exc:
            await ws.close(code=1011, reason=str(exc)[:120])
            return
        client = Client(ws, role, robots=len(welcome["world"]["robots"]))
        self.clients.add(client)
        self._count_clients()
        await ws.send_text(encode("welcome", version=PROTOCOL_VERSION, role=role, **welcome))
        helpers = [asyncio.create_task(self._sender(client)), asyncio.create_task(self._worker(client))]
        try:
            while True:
                message = await ws.receive()
                if message["type"] == "websocket.disconnect":
                    break
                text = message.get("text")
                reply = self.arrive(client, text if text is not None else message.get("bytes", b""))
                if reply is not None:
                    client.send_soon(reply)
                if (wait_s := client.throttle_s()) > 0.0:
                    await asyncio.sleep(wait_s)
        except WebSocketDisconnect:
            pass
        finally:
            self.clients.discard(client)
            self._count_clients()
            log.info("%s left; %d state frames were skipped for it", _a(role), client.states_dropped)
            for task in helpers:
                task.cancel()
            for task in helpers:
                with contextlib.suppress(asyncio.CancelledError):
                    await task

    async def _sender(self, client: Client) -> None:
        try:
            while True:
                await client.wake.wait()
                client.wake.clear()
                while (text := client.next_message()) is not None:
                    await client.ws.send_text(text)
        except (WebSocketDisconnect, RuntimeError, OSError):
            return

    def arrive(self, client: Client, raw: str | bytes) -> str | None:
        """A message as it arrives, on the event loop: charged to the budget, and then either answered
        at once (a short message: decoded here; a control other than ``undo`` is applied here, ahead of
        any work waiting) or queued for the planning thread. Returns the reply for that client (or
        ``None``)."""
        size = len(raw) if isinstance(raw, bytes) or raw.isascii() else len(raw.encode("utf-8", "replace"))
        # An acknowledgement of a state sent is not charged to the budget (it comes with every state);
        # anything else short that claims to be one is, below. A short message decoded here is not
        # decoded again.
        msg: ClientMessage | None = None
        if client.greeted and isinstance(raw, str) and size <= _ACK_BYTES and client.unacked:
            with contextlib.suppress(ProtocolError):
                msg = decode(raw)
            if isinstance(msg, Ack) and client.acknowledge(msg.tick):
                return None
        if (over := client.spend(size)) is not None:
            # STOP gets through whatever the budget: a short message is decoded to see if it is one.
            if (
                client.greeted
                and client.role == "operator"
                and isinstance(raw, str)
                and size <= CONTROL_MAX_BYTES
            ):
                with contextlib.suppress(ProtocolError):
                    msg = msg or decode(raw)
                if isinstance(msg, Control) and msg.action == "estop":
                    return self._outcome(self._apply(msg))
            self.counters.rate_limited += 1
            return encode("error", message=over)
        if isinstance(raw, bytes):
            return self._refused("binary frames are not accepted: send JSON text")
        if client.role != "operator" and size > CONTROL_MAX_BYTES:
            return self._refuse_command("a long message")
        if size > CONTROL_MAX_BYTES:
            if not client.greeted:
                return self._refused(_HELLO_FIRST)
            return self._queue(client, raw)
        try:
            if msg is None:
                msg = decode(raw)
        except ProtocolError as exc:
            return self._refused(str(exc))
        if isinstance(msg, Hello):
            client.greeted = True
            return None
        if not client.greeted:
            return self._refused(_HELLO_FIRST)
        if isinstance(msg, Ack):
            client.acknowledge(msg.tick)
            return None
        if client.role != "operator":
            return self._refuse_command(type(msg).__name__)
        if isinstance(msg, Control) and msg.action != "undo":
            return self._outcome(self._apply(msg))
        return self._queue(client, msg)

    def _refused(self, message: str) -> str:
        self.counters.bad_messages += 1
        return encode("error", message=message)

    def _refuse_command(self, what: str) -> str:
        self.counters.refused_command += 1
        log.warning("refused %s from a viewer", what)
        return encode("error", message="this link is read-only: commands need the operator link")

    def _queue(self, client: Client, item: str | ClientMessage) -> str | None:
        if len(client.work) >= client.work_depth:
            self.counters.rate_limited += 1
            return encode(
                "error",
                message=f"busy: {len(client.work)} messages of this link are waiting; this one was dropped",
            )
        client.work.append(item)
        client.has_work.set()
        return None

    def _outcome(self, outcome: _Outcome) -> str | None:
        """Send what a message came to; returns the reply for its own client."""
        if outcome.refused:
            self.counters.bad_messages += 1
        for text in outcome.to_all:
            self.send_all(text)
        return outcome.reply

    async def _worker(self, client: Client) -> None:
        """The client's waiting messages, one at a time, through the planning thread (shared by every
        connection, first come first served, so no connection can hold it for the others)."""
        loop = asyncio.get_running_loop()
        while True:
            await client.has_work.wait()
            client.has_work.clear()
            while client.work:
                item = client.work.popleft()
                skip = isinstance(item, StrokeMessage) and item.preview and client.superseded(item)
                try:
                    outcome = await loop.run_in_executor(self.planner, self._work, client, item, skip)
                except Exception as exc:  # a bug, not the client's doing: say so, keep the connection
                    log.exception("a message could not be handled")
                    outcome = _Outcome(reply=encode("error", message=f"internal error: {type(exc).__name__}"))
                if (reply := self._outcome(outcome)) is not None:
                    client.send_soon(reply)

    def _work(self, client: Client, item: str | ClientMessage, skip_preview: bool) -> _Outcome:
        """In the planning thread: decode (a long message), join a stroke's pieces, plan. Touches no
        client state but the stroke pieces, which only this thread uses."""
        try:
            msg = decode(item) if isinstance(item, str) else item
        except ProtocolError as exc:
            return _Outcome.failed(exc)
        if isinstance(msg, Hello | Ack):
            return _Outcome()
        if isinstance(msg, RouteMessage):
            return self._route(msg)
        if not isinstance(msg, StrokeMessage):
            return self._apply(msg)
        try:
            stroke = client.strokes.add(msg)
            if stroke.preview and skip_preview:
                return _Outcome()
            # Planning a long stroke takes milliseconds: here, on what the session was, not where the
            # session lives.
            view = self._with_statics(self.loop.call(Session.snapshot))
            if stroke.preview:
                preview = Session.preview(stroke, view)
                return _Outcome(reply=encode("preview", stroke=stroke.stroke_id, **preview))
            plans = Session.plan_stroke(stroke, view)
            self.loop.call(Session.start, plans, stroke)
            return _Outcome(to_all=tuple(encode("plan", **Session.plan_message(r, p)) for r, p in plans))
        except FingerdriveError as exc:
            return _Outcome.failed(exc, msg.stroke_id)

    def _with_statics(self, view: Snapshot) -> Snapshot:
        """In the planning thread: ``view`` with the static obstacles, fetched from the session only
        when they have changed (a map's distances are megabytes; the ways round them are cached with
        the copy)."""
        if self._statics is None or self._statics[0] != view.statics_version:
            self._statics = (view.statics_version, self.loop.call(Session.static_world))
        return dataclasses.replace(view, world=self._statics[1])

    def _route(self, msg: RouteMessage) -> _Outcome:
        """In the planning thread: an edited route, previewed or started."""
        try:
            view = self._with_statics(self.loop.call(Session.snapshot))
            plan = Session.plan_route(msg, view)
            if msg.preview:
                preview = Session.plan_message(msg.robot, plan)
                return _Outcome(reply=encode("preview", stroke=msg.route_id, **preview, formation=[]))
            self.loop.call(Session.start, [(msg.robot, plan)])
            return _Outcome(to_all=(encode("plan", **Session.plan_message(msg.robot, plan)),))
        except FingerdriveError as exc:
            return _Outcome.failed(exc, msg.route_id)

    def _apply(self, msg: ClientMessage) -> _Outcome:
        """An operator's command other than a stroke."""
        try:
            if isinstance(msg, Control):
                self.loop.call(Session.control, msg)
                return _Outcome(to_all=(encode("control", action=msg.action, robot=msg.robot),))
            if isinstance(msg, SetParams):
                return _Outcome(reply=encode("settings", tolerance_m=self.loop.call(Session.settings, msg)))
            if isinstance(msg, AddObstacle):
                world = self.loop.call(Session.add_obstacle, msg)
            else:
                assert isinstance(msg, RemoveObstacle)
                world = self.loop.call(Session.remove_obstacle, msg)
            return _Outcome(to_all=(encode("world", **world),))
        except FingerdriveError as exc:
            return _Outcome.failed(exc)


def _background() -> None:
    """The planning thread yields the CPU to the event loop (STOP, states): nice 10, which any thread
    may take for itself."""
    with contextlib.suppress(OSError, AttributeError):
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), PLANNER_NICE)


_HELLO_FIRST = f'send hello first: {{"type": "hello", "version": {PROTOCOL_VERSION}}}'


def _a(role: str) -> str:
    return f"an {role}" if role[0] in "aeiou" else f"a {role}"


def _static_dir() -> Path:
    return Path(str(resources.files("fingerdrive").joinpath("server", "static")))


def create_app(server: Server) -> Starlette:
    """The Starlette application: ``/`` the page, ``/static`` its files, ``/ws`` the socket."""
    page = (_static_dir() / "index.html").read_text("utf-8")

    async def index(request: Request) -> Response:
        tokens = request.query_params.getlist("token")
        if len(tokens) != 1 or server.tokens.role(tokens[0]) is None:
            server.counters.refused_token += 1
            log.warning("refused the page without a valid token (or with more than one)")
            return PlainTextResponse(
                "fingerdrive: open the link printed by `fingerdrive serve` (it carries the token)", 401
            )
        return HTMLResponse(page, headers={"Cache-Control": "no-store", "X-Frame-Options": "DENY"})

    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        server.loop.attach(server.deliver)
        log.info("200 Hz loop: %s", server.loop_policy)
        switch_interval_s = sys.getswitchinterval()
        sys.setswitchinterval(_SWITCH_INTERVAL_S)
        try:
            yield
        finally:
            sys.setswitchinterval(switch_interval_s)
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
        # Messages the transport reads ahead of the server, per connection: beyond, the socket is not
        # read (TCP slows the sender down), so a connection left unread costs at most this many.
        ws_max_queue=WS_QUEUE,
        # No compression: inflating a flood of compressed 256 KiB messages, and deflating every state
        # for every client, cost the event loop more CPU than the bandwidth saved is worth here.
        ws_per_message_deflate=False,
        ws_ping_interval=ping_interval_s,
        ws_ping_timeout=ping_timeout_s,
    )


_LOOPBACK = ("127.0.0.1", "localhost", "::1")
_EVERY_ADDRESS = ("0.0.0.0", "::", "")
_SIOCGIFADDR = 0x8915


def _interface_addresses() -> list[str]:
    """The IPv4 address of each network interface, asked of the kernel (``SIOCGIFADDR``; Linux),
    which sends nothing: an empty list elsewhere."""
    try:
        import fcntl
    except ImportError:
        return []
    out = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for _, name in socket.if_nameindex():
            request = struct.pack("256s", name[:15].encode())
            with contextlib.suppress(OSError):  # no IPv4 address on that interface
                out.append(socket.inet_ntoa(fcntl.ioctl(s.fileno(), _SIOCGIFADDR, request)[20:24]))
    return out


def lan_addresses(host: str) -> list[str]:
    """The addresses a phone on the same network can reach this server at, bound to ``host``: none
    for a loopback address; ``host`` itself for one address; for every address (``0.0.0.0``), this
    machine's IPv4 addresses other than loopback: its interfaces' and what its name resolves to (on
    Debian the name often resolves to 127.0.1.1 alone). No packet is sent."""
    if host in _LOOPBACK:
        return []
    if host not in _EVERY_ADDRESS:
        return [host]
    found = set(_interface_addresses())
    with contextlib.suppress(OSError):
        found |= {str(i[4][0]) for i in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET)}
    return sorted(a for a in found if not a.startswith("127."))


def describe(server: Server, host: str, port: int) -> dict[str, Any]:
    """The links to print: this machine's (``operator_url``, ``viewer_url``) and, when the server is
    reachable from the network, each network address's (``lan``: a list of the same two)."""
    local = "127.0.0.1" if host in _EVERY_ADDRESS else host

    def links(address: str) -> dict[str, str]:
        base = f"http://{f'[{address}]' if ':' in address else address}:{port}/"
        return {
            "operator_url": f"{base}?token={server.tokens.operator}",
            "viewer_url": f"{base}?token={server.tokens.viewer}",
        }

    return {**links(local), "lan": [links(a) for a in lan_addresses(host)]}
