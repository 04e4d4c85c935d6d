"""fingerdrive serve on loopback: finger lift to the plan and to the robot moving; the state stream to
20 clients while the 200 Hz loop runs."""

from __future__ import annotations

import asyncio
import functools
import json
import multiprocessing
import socket
import threading
import time

import numpy as np
import uvicorn
import websockets

from common import table
from fingerdrive.io.scenario import load_scenario
from fingerdrive.server.app import Server, Tokens, uvicorn_config
from fingerdrive.server.protocol import PROTOCOL_VERSION, Control
from fingerdrive.server.session import Session

# Every client's first message (the server refuses anything else before it).
HELLO = json.dumps({"type": "hello", "version": PROTOCOL_VERSION})


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _start(loop_priority: str = "realtime") -> tuple[Server, uvicorn.Server, int]:
    server = Server(
        functools.partial(Session, load_scenario("serve_default")),
        Tokens(operator="op", viewer="view"),
        loop_priority=loop_priority,  # type: ignore[arg-type]
    )
    port = _port()
    uv = uvicorn.Server(uvicorn_config(server, "127.0.0.1", port))
    threading.Thread(target=uv.run, daemon=True).start()
    while not uv.started:
        time.sleep(0.02)
    return server, uv, port


def _stroke(y_px: float) -> str:
    # 750 x 500 px canvas: 50 px per metre; robots stand at x = 1.5 m (75 px).
    samples = [[75.0 + 15.0 * i, y_px, 0.01 * i] for i in range(60)]
    return json.dumps({"type": "stroke", "samples": samples, "width": 750, "height": 500, "robots": ["r1"]})


async def _latency(port: int, server: Server, trials: int) -> tuple[list[float], list[float]]:
    to_plan, to_move = [], []
    async with websockets.connect(f"ws://127.0.0.1:{port}/ws?token=op") as ws:
        await ws.send(HELLO)
        await ws.recv()
        for k in range(trials):
            for action in ("estop", "release"):  # r1 at rest for the next stroke
                server.loop.call(Session.control, Control(action, None))
            await asyncio.sleep(0.3)
            t0 = time.perf_counter()
            await ws.send(_stroke(400.0 - (k % 2) * 5))
            planned = moving = None
            while planned is None or moving is None:
                m = json.loads(await ws.recv())
                now = time.perf_counter()
                if m["type"] == "plan" and planned is None:
                    planned = now - t0
                if m["type"] == "state" and planned is not None and moving is None:
                    r1 = m["robots"][0]
                    if r1["status"] in (1, 2) and max(abs(v) for v in r1["wheels_m_s"]) > 0:
                        moving = now - t0
            to_plan.append(planned)
            to_move.append(moving)
    return to_plan, to_move


async def _stream(port: int, clients: int, seconds: float) -> list[float]:
    counts = [0] * clients

    async def one(i: int) -> None:
        async with websockets.connect(f"ws://127.0.0.1:{port}/ws?token=view") as ws:
            await ws.send(HELLO)
            await ws.recv()
            end = time.perf_counter() + seconds
            while time.perf_counter() < end:
                m = json.loads(await asyncio.wait_for(ws.recv(), timeout=2))
                if m["type"] == "state":
                    counts[i] += 1

    await asyncio.gather(*(one(i) for i in range(clients)))
    return [c / seconds for c in counts]


def stroke_to_motion(n_samples: int, repeats: int = 15) -> list[float]:
    """In-process: a finished stroke of ``n_samples`` to the first tick that commands r1's wheels."""
    from fingerdrive import synthetic
    from fingerdrive.server.protocol import StrokeMessage

    rng = np.random.default_rng(n_samples)
    out = []
    for _ in range(repeats):
        session = Session(load_scenario("serve_default"))
        # A scribble on a 1500 x 1000 surface starting on r1 at (1.5, 2.0) m (100 px per metre).
        stroke = synthetic.scribble(rng, n_samples=n_samples, rate_hz=120.0)
        uv = stroke.pad_fractions() * [1500.0, 1000.0]
        uv[:, 1] = 1000.0 - uv[:, 1]
        uv += np.array([150.0, 800.0]) - uv[0]
        uv = np.clip(uv, 0.0, [1500.0, 1000.0])
        samples = tuple(
            (float(u), float(v), float(t)) for (u, v), t in zip(uv, stroke.samples[:, 2], strict=True)
        )
        msg = StrokeMessage(samples=samples, width=1500.0, height=1000.0, robots=("r1",), pointer="touch")
        t0 = time.perf_counter()
        # As the server does it: plan on a snapshot, start, and the next tick commands the wheels
        # (the page's plan message is built after, outside the lock).
        session.start(session.plan_stroke(msg, session.snapshot()), msg)
        while True:
            r = session.sim.step()
            if r.v_right_ref_m_s[0] != 0.0 or r.v_left_ref_m_s[0] != 0.0:
                break
        out.append(time.perf_counter() - t0)
    return out


def _stream_process(port: int, clients: int, seconds: float) -> list[float]:
    return asyncio.run(_stream(port, clients, seconds))


def _slow_viewer_process(port: int, read_every_s: float, seconds: float, acknowledge: bool) -> list[float]:
    """A viewer that takes ``read_every_s`` over each message (acknowledging each state, as the page
    does, or not): how old is each state when it is read, s? The loop runs in real time, so a state's
    age is the wall time since the first (fresh) state minus the ticks between them over 200 Hz."""
    from websockets.sync.client import connect

    ages = []
    with connect(f"ws://127.0.0.1:{port}/ws?token=view") as ws:
        ws.send(HELLO)
        first: tuple[float, int] | None = None
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            msg = json.loads(ws.recv())
            if msg.get("type") != "state":
                continue
            now = time.monotonic()
            if first is None:
                first = (now, msg["tick"])
            ages.append((now - first[0]) - (msg["tick"] - first[1]) / 200.0)
            if acknowledge:
                ws.send(json.dumps({"type": "ack", "tick": msg["tick"]}))
            time.sleep(read_every_s)
    return ages


def run() -> str:
    server, uv, port = _start()
    try:
        time.sleep(1.0)
        to_plan, to_move = asyncio.run(_latency(port, server, 20))
        misses_before = server.deadline_misses
        ticks_before = server.ticks
        # The clients run in another process, as browsers would: here they would share the GIL.
        with multiprocessing.get_context("spawn").Pool(1) as pool:
            rates = pool.apply(_stream_process, (port, 20, 10.0))
        misses = server.deadline_misses - misses_before
        ticks = server.ticks - ticks_before
        with multiprocessing.get_context("spawn").Pool(1) as pool:
            slow = {ack: pool.apply(_slow_viewer_process, (port, 0.1, 20.0, ack)) for ack in (False, True)}
    finally:
        uv.should_exit = True
    behind = slow[False]
    motion = {n: stroke_to_motion(n) for n in (1_000, 10_000)}
    lat = table(
        ["", "median ms", "p90 ms", "max ms"],
        [
            [
                "finger lift → plan message",
                *(f"{v * 1e3:.1f}" for v in (np.median(to_plan), np.percentile(to_plan, 90), max(to_plan))),
            ],
            [
                "finger lift → state with the robot moving",
                *(f"{v * 1e3:.1f}" for v in (np.median(to_move), np.percentile(to_move, 90), max(to_move))),
            ],
        ],
    )
    motion_rows = [
        [f"{n:,}", f"{np.median(v) * 1e3:.2f}", f"{np.percentile(v, 90) * 1e3:.2f}", f"{max(v) * 1e3:.2f}"]
        for n, v in motion.items()
    ]
    return "\n\n".join(
        [
            "## Stroke to motion",
            "In-process (no sockets): a finished finger scribble to the first tick that commands the robot's "
            "wheels: mapping, significant points, Bezier path, tracker start, one tick (the plan's speed "
            "profile, which only colours the page, comes after). "
            "Target (issue 6): ≤ 2 ms for 1,000 samples, ≤ 20 ms for 10,000.",
            table(["samples", "median ms", "p90 ms", "max ms"], motion_rows),
            "## The touch interface on loopback",
            "A real `uvicorn` server with the serve_default world (3 robots, 2 walkers); a WebSocket client "
            "sends a 60-sample stroke for r1, 20 times. Target (issue 4): lift to the plan drawn and the "
            "robot moving ≤ 50 ms.",
            lat,
            f"State stream to 20 viewer connections (another process) for 10 s while the loop runs: "
            f"{min(rates):.1f}–{max(rates):.1f} messages/s per client (target ≥ 30), {misses} of {ticks} "
            "ticks missed their deadline "
            f"({100 * misses / max(ticks, 1):.2f} %).",
            "A viewer that reads slowly (one state per 0.1 s, a third of the stream's rate) for 20 s: "
            f"without acknowledgements the state it reads after 10 s is {behind[len(behind) // 2]:.1f}"
            f" s old, the last {behind[-1]:.1f} s (the client mailbox keeps only the newest state, but "
            "the socket buffers and the client's queue hold what was written before); acknowledging each "
            f"state, as the page does, the oldest it reads is {max(slow[True]):.2f} s old.",
        ]
    )
