"""STOP to the zero command at every robot, with no load and under a flood of maximum-size legal messages
beside 50 viewers and 5 drawing operators; and the state rate every operator gets meanwhile.

Each side is a real ``fingerdrive`` executable from its own environment: this interpreter's (or
``FINGERDRIVE_AFTER``) and, when ``FINGERDRIVE_BEFORE`` names one, another (a worktree of an earlier
commit with its own venv); the configurations alternate between them. Simulated robots (``fingerdrive
serve``) and ``fingerdrive simbot`` robots over Cyclone DDS on loopback (``serve --ros2``), whose
``cmd_vel`` a watcher in the same environment subscribes to. The flood and the crowd run in processes
of their own, so the measuring client shares its interpreter with neither.

    python bench/bench_estop.py [--stops N] [--robots sim,dds] [--loads none,operator,viewer,crowd]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import multiprocessing as mp
import os
import queue
import random
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import websockets

from bench_load import _cpu_times, _steal_percent
from common import table

STOPS = int(os.environ.get("FINGERDRIVE_ESTOP_STOPS", "100"))
KINDS = ("sim", "dds")
LOADS = ("none", "operator", "viewer")
VIEWERS, OPERATORS = 50, 5
ROBOTS = ("r1", "r2", "r3")
LANE_M = {"r1": 2.0, "r2": 5.0, "r3": 8.0}  # serve_default's robots start at x = 1.5 m on these lanes
SHUTTLE_M = (5.0, 7.5)  # each robot drives to and fro between these x, clear of the obstacles
HELLO = json.dumps({"type": "hello", "version": 1})
MAX_MESSAGE_BYTES = 256 * 1024  # fingerdrive.server.protocol.MAX_MESSAGE_BYTES, the same on both sides
TARGET_P99_S = 0.050
TARGET_STATES_PER_S = 30.0
MOVING_M_S = 0.05  # a robot is moving when a wheel turns faster than this
REST_M_S = 0.005  # and at rest when neither does
MOVE_TIMEOUT_S = 10.0
STOP_TIMEOUT_S = 10.0  # a STOP not seen through by then counts as this long (shown as "> 10 s")
REST_TIMEOUT_S = 3.0
WARM_UP_S = 3.0
# The load's processes run at this nice level: its clients would be other machines, and on two cores
# at the server's priority their own work (about a core for the crowd) delays the server as much as
# anything it does.
LOAD_NICE = 10
WATCH_DDS = """
import sys, time
from fingerdrive.ros2 import msgs
from fingerdrive.ros2.dds import SENSOR_QOS, Node
node = Node.create()
readers = {ns: node.reader(ns, "cmd_vel", msgs.Twist, SENSOR_QOS) for ns in sys.argv[1:]}
moving = dict.fromkeys(readers)
print("ready", flush=True)
while True:
    for ns, r in readers.items():
        for s in r.take(64):
            if s.sample_info.valid_data:
                m = s.linear.x != 0.0 or s.angular.z != 0.0
                if m != moving[ns]:
                    moving[ns] = m
                    print(ns, int(m), repr(time.monotonic()), flush=True)
    time.sleep(0.001)
"""


def _cpu_s(pid: int) -> float:
    """CPU seconds process ``pid`` has used (all its threads; not its children)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _url(port: int, token: str) -> str:
    return f"ws://127.0.0.1:{port}/ws?token={token}"


def _connect(port: int, token: str, **kw: Any) -> Any:
    """A client as the page is one (permessage-deflate); no client pings: a flooded server may answer
    late, and its own pings are answered by the library whenever we read."""
    return websockets.connect(_url(port, token), max_size=2**22, open_timeout=120, ping_interval=None, **kw)


def _flood_message() -> str:
    """A legal stroke preview of about 15,000 samples (a zigzag over a 750 x 500 px canvas), as
    compact JSON just under ``MAX_MESSAGE_BYTES``."""
    n = 15_000
    j = np.arange(n)
    u = 100 + np.abs((j % 1000) - 500)
    v = 50 + (400 * j) // n
    t = np.round(j * 0.01, 2)
    samples = [[int(a), int(b), float(c)] for a, b, c in zip(u, v, t, strict=True)]
    while True:
        msg = {"type": "stroke", "samples": samples, "width": 750, "height": 500, "robots": ["r1"]}
        text = json.dumps({**msg, "preview": True}, separators=(",", ":"))
        if len(text.encode()) <= MAX_MESSAGE_BYTES - 16:
            return text
        del samples[-100:]


# ---- the environments and the processes of one configuration ----


@dataclass(frozen=True)
class Side:
    name: str  # "before" or "after"
    exe: Path  # its fingerdrive executable
    code: str  # the commit it runs, and whether its tree has changes


def _describe_code(exe: Path) -> str:
    src = subprocess.run(
        [
            str(exe.with_name("python")),
            "-c",
            "import fingerdrive, os; print(os.path.dirname(fingerdrive.__file__))",
        ],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    rev = subprocess.run(["git", "-C", src, "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    if rev.returncode != 0:
        return "?"
    dirty = subprocess.run(
        ["git", "-C", src, "status", "--porcelain", "--", "."], capture_output=True, text=True
    )
    return rev.stdout.strip() + (" + working tree" if dirty.stdout.strip() else "")


def sides() -> list[Side]:
    after = Path(os.environ.get("FINGERDRIVE_AFTER") or Path(sys.executable).with_name("fingerdrive"))
    out = [Side("after", after, _describe_code(after))]
    if before := os.environ.get("FINGERDRIVE_BEFORE"):
        out.insert(0, Side("before", Path(before), _describe_code(Path(before))))
    return out


class Watcher:
    """Reads the cmd_vel watcher's lines: each robot's command switching between moving and zero."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.proc = proc
        self.lock = threading.Lock()
        self.moving = dict.fromkeys(ROBOTS, False)
        self.zeros: dict[str, list[float]] = {r: [] for r in ROBOTS}
        self.ready = threading.Event()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            parts = line.split()
            if parts == ["ready"]:
                self.ready.set()
            elif len(parts) == 3 and parts[0] in self.moving:
                with self.lock:
                    self.moving[parts[0]] = parts[1] == "1"
                    if parts[1] == "0":
                        self.zeros[parts[0]].append(float(parts[2]))

    def all_moving(self) -> bool:
        with self.lock:
            return all(self.moving.values())

    def all_zero_since(self, t0: float) -> float | None:
        """When the last robot got its first zero command at or after ``t0``; None while one has not."""
        with self.lock:
            firsts = [next((t for t in self.zeros[r] if t >= t0), None) for r in ROBOTS]
        return None if any(t is None for t in firsts) else max(t for t in firsts if t is not None)


class Served:
    """One ``fingerdrive serve`` from one environment; for DDS robots also its three ``simbot``
    processes and a cmd_vel watcher, in a ROS domain of their own. Every process is its own session
    leader, so that closing it reaches what it started."""

    def __init__(self, exe: Path, kind: str, domain: int, logs: Path) -> None:
        self.procs: list[subprocess.Popen[str]] = []
        self.logs = logs
        env = {**os.environ, "PYTHONUNBUFFERED": "1", "ROS_DOMAIN_ID": str(domain)}
        env.pop("CYCLONEDDS_URI", None)  # loopback only
        self.env = env
        self.port = _port()
        self.watcher: Watcher | None = None
        args = [str(exe), "serve", "--port", str(self.port)]
        try:
            if kind == "dds":
                for rid in ROBOTS:
                    self._spawn(
                        "simbot-" + rid, [str(exe), "simbot", "--ns", rid, "--pose", f"1.5,{LANE_M[rid]},0"]
                    )
                watch = self._spawn(
                    "watch", [str(exe.with_name("python")), "-c", WATCH_DDS, *ROBOTS], pipe=True
                )
                self.watcher = Watcher(watch)
                if not self.watcher.ready.wait(60):
                    raise RuntimeError("the cmd_vel watcher did not start")
                args += ["--ros2", ",".join(ROBOTS), "--odom-wait-s", "60"]
            server = self._spawn("serve", args, pipe=True)
            self.pid = server.pid
            self.operator, self.viewer = self._tokens(server)
            self._listening(server)
        except BaseException:
            self.close()
            raise

    def _spawn(self, name: str, args: list[str], *, pipe: bool = False) -> subprocess.Popen[str]:
        err = open(self.logs / f"{name}.log", "w")  # noqa: SIM115 (the process keeps it)
        p = subprocess.Popen(
            args,
            env=self.env,
            stdout=subprocess.PIPE if pipe else err,
            stderr=err,
            text=True,
            start_new_session=True,
        )
        self.procs.append(p)
        return p

    def _tokens(self, p: subprocess.Popen[str]) -> tuple[str, str]:
        lines: queue.Queue[str] = queue.Queue()

        def drain() -> None:
            assert p.stdout is not None
            for line in p.stdout:
                lines.put(line)

        threading.Thread(target=drain, daemon=True).start()
        found: dict[str, str] = {}
        deadline = time.monotonic() + 120
        while len(found) < 2:
            try:
                line = lines.get(timeout=max(0.1, deadline - time.monotonic()))
            except queue.Empty:
                raise RuntimeError(f"fingerdrive serve printed no links; see {self.logs}") from None
            for role in ("operator", "viewer"):
                if line.strip().startswith(role) and "token=" in line:
                    found[role] = line.strip().rsplit("token=", 1)[1]
        return found["operator"], found["viewer"]

    def _listening(self, p: subprocess.Popen[str]) -> None:
        """The links are printed before uvicorn binds: wait until it does."""
        deadline = time.monotonic() + 60
        while True:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", self.port)) == 0:
                    return
            if p.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"fingerdrive serve does not listen on {self.port}; see {self.logs}")
            time.sleep(0.05)

    def close(self) -> None:
        for p in reversed(self.procs):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in reversed(self.procs):
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.pid, signal.SIGKILL)
                p.wait(5)
        self.procs.clear()


async def _first(*coros: Any) -> None:
    """Run ``coros`` until one ends; cancel the others; raise what the first raised."""
    tasks = [asyncio.ensure_future(c) for c in coros]
    try:
        finished, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
    for t in finished:
        t.result()


# ---- the load: a crowd of viewers and drawing operators, and one flooding client ----


def _crowd(port: int, operator: str, viewer: str, ready: Any, measure: Any, done: Any, out: Any) -> None:
    """50 viewers and 5 operators drawing as in ``bench_load`` (a preview every 0.1 s, the stroke every
    2 s), each reconnecting if dropped; counts the states each receives while ``measure`` is set."""
    os.nice(LOAD_NICE)
    counting = [False]
    viewers, operators = [0] * VIEWERS, [0] * OPERATORS
    drops = [0]
    connected: set[tuple[str, int]] = set()

    async def read(ws: Any, counts: list[int], i: int) -> None:
        async for text in ws:
            if counting[0] and json.loads(text).get("type") == "state":
                counts[i] += 1

    async def draw(ws: Any, i: int) -> None:
        robot = ROBOTS[i % 3]
        y = {"r1": 400.0, "r2": 250.0, "r3": 100.0}[robot]
        k = 0
        while True:
            n = 10 + (k % 20) * 3
            samples = [[75.0 + 10.0 * j, y - 0.3 * j * (k % 3), 0.01 * j] for j in range(n)]
            msg = {"type": "stroke", "samples": samples, "width": 750, "height": 500, "robots": [robot]}
            await ws.send(json.dumps(msg if k % 20 == 19 else {**msg, "preview": True}))
            k += 1
            await asyncio.sleep(0.1)

    async def client(role: str, i: int) -> None:
        while not done.is_set():
            with contextlib.suppress(websockets.ConnectionClosed, OSError, TimeoutError):
                async with _connect(port, operator if role == "operator" else viewer) as ws:
                    await ws.send(HELLO)
                    connected.add((role, i))
                    if role == "operator":
                        await _first(read(ws, operators, i), draw(ws, i))
                    else:
                        await read(ws, viewers, i)
            drops[0] += 1
            await asyncio.sleep(0.5)

    async def main() -> None:
        tasks = [asyncio.create_task(client("viewer", i)) for i in range(VIEWERS)]
        tasks += [asyncio.create_task(client("operator", i)) for i in range(OPERATORS)]
        while len(connected) < VIEWERS + OPERATORS:
            await asyncio.sleep(0.1)
        ready.put("crowd")
        while not measure.is_set():
            await asyncio.sleep(0.05)
        drops[0], counting[0], t0 = 0, True, time.monotonic()
        while not done.is_set():
            await asyncio.sleep(0.05)
        seconds = time.monotonic() - t0
        counting[0] = False
        out.put(
            {
                "viewers": [c / seconds for c in viewers],
                "operators": [c / seconds for c in operators],
                "drops": drops[0],
            }
        )
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)

    asyncio.run(main())


def _flood(port: int, token: str, ready: Any, measure: Any, done: Any, out: Any) -> None:
    """One client sending ``_flood_message`` as fast as its socket takes it (no compression), reading
    and discarding what comes back; reconnects if dropped."""
    os.nice(LOAD_NICE)
    text = _flood_message()
    sent, replies, drops = [0], [0], [0]
    started = [False]

    async def drain(ws: Any) -> None:
        async for _ in ws:
            replies[0] += measure.is_set()

    async def send(ws: Any) -> None:
        while not done.is_set():
            await ws.send(text)
            sent[0] += measure.is_set()

    async def main() -> None:
        while not done.is_set():
            try:
                async with _connect(port, token, compression=None) as ws:
                    await ws.send(HELLO)
                    if not started[0]:
                        started[0] = True
                        ready.put("flood")
                    await _first(drain(ws), send(ws))
            except (websockets.ConnectionClosed, OSError, TimeoutError):
                drops[0] += measure.is_set()
                await asyncio.sleep(0.2)
        out.put({"flood": {"sent": sent[0], "replies": replies[0], "drops": drops[0]}})

    asyncio.run(main())


# ---- the measuring operator ----


@dataclass
class Stop:
    echo_s: float
    state_s: float  # a state frame with the e-stop on (the loop has stopped the robots)
    rest_s: float  # a state frame with every wheel at rest (includes the braking)
    dds_s: float  # the last robot's first zero cmd_vel (DDS robots only)


@dataclass
class Probe:
    """The operator that presses STOP, and what it receives."""

    robots: list[dict[str, Any]] = field(default_factory=list)
    armed: float | None = None
    echo: float | None = None
    flagged: float | None = None
    rest: float | None = None
    counting: bool = False
    states: int = 0
    first: tuple[int, int] | None = None  # (tick, deadline_misses) of the first state counted
    last: tuple[int, int] | None = None
    changed: asyncio.Event = field(default_factory=asyncio.Event)

    async def read(self, ws: Any) -> None:
        async for text in ws:
            now = time.monotonic()
            m = json.loads(text)
            kind = m.get("type")
            if kind == "state":
                self.robots = m["robots"]
                if self.counting:
                    self.states += 1
                    self.last = (int(m["tick"]), int(m.get("deadline_misses", 0)))
                    self.first = self.first or self.last
                if self.armed is not None and m["estop"]:
                    self.flagged = self.flagged or now
                    if self.rest is None and all(
                        max(map(abs, r["wheels_m_s"])) < REST_M_S for r in m["robots"]
                    ):
                        self.rest = now
            elif kind == "control" and m.get("action") == "estop" and self.armed is not None:
                self.echo = self.echo or now
            self.changed.set()

    async def until(self, done: Any, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while not done():
            left = end - time.monotonic()
            if left <= 0:
                return False
            self.changed.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self.changed.wait(), min(left, 0.005))
        return True

    def moving(self) -> bool:
        return len(self.robots) == len(ROBOTS) and all(
            r["status"] in (1, 2) and max(map(abs, r["wheels_m_s"])) > MOVING_M_S for r in self.robots
        )


def _route(robot: dict[str, Any], heading: dict[str, int]) -> str:
    """From where the robot is to the end of its shuttle on its lane (1500 x 1000 px, 100 px per m)."""
    rid = robot["id"]
    x, y = robot["pose"][0], robot["pose"][1]
    if x >= SHUTTLE_M[1] - 0.3:
        heading[rid] = -1
    elif x <= SHUTTLE_M[0] + 0.3:
        heading[rid] = 1
    goal = np.array([SHUTTLE_M[1] if heading[rid] > 0 else SHUTTLE_M[0], LANE_M[rid]])
    n = max(2, int(np.hypot(goal[0] - x, goal[1] - y) / 0.05))
    pts = np.linspace([x, y], goal, n)
    samples = [
        [round(100.0 * a, 1), round(1000.0 - 100.0 * b, 1), round(0.01 * i, 2)]
        for i, (a, b) in enumerate(pts)
    ]
    return json.dumps({"type": "stroke", "samples": samples, "width": 1500, "height": 1000, "robots": [rid]})


async def _measure(served: Served, measure: Any, stops: int, seed: int) -> dict[str, Any]:
    rng = random.Random(seed)
    probe = Probe()
    watcher = served.watcher
    heading = dict.fromkeys(ROBOTS, 1)
    out: list[Stop] = []
    skipped = 0

    def moving() -> bool:
        return probe.moving() and (watcher is None or watcher.all_moving())

    def seen_through() -> bool:
        assert probe.armed is not None
        return (
            probe.echo is not None
            and probe.flagged is not None
            and (watcher is None or watcher.all_zero_since(probe.armed) is not None)
        )

    async with _connect(served.port, served.operator) as ws:
        await ws.send(HELLO)
        reader = asyncio.create_task(probe.read(ws))
        if not await probe.until(lambda: bool(probe.robots), 60):
            raise RuntimeError("no state from the server")
        await asyncio.sleep(WARM_UP_S)
        measure.set()
        probe.counting, t_start = True, time.monotonic()
        cpu0, server0 = _cpu_times(), _cpu_s(served.pid)
        deadline = t_start + 60.0 + 6.0 * stops
        while len(out) < stops and time.monotonic() < deadline:
            probe.armed = None
            await ws.send(json.dumps({"type": "control", "action": "release"}))
            for r in probe.robots:
                await ws.send(_route(r, heading))
            if not await probe.until(moving, MOVE_TIMEOUT_S):
                skipped += 1
                continue
            await asyncio.sleep(rng.uniform(0.05, 0.25))  # out of step with the 30 Hz states and 200 Hz ticks
            if not moving():
                skipped += 1
                continue
            probe.echo = probe.flagged = probe.rest = None
            t0 = probe.armed = time.monotonic()
            await ws.send(json.dumps({"type": "control", "action": "estop"}))
            await probe.until(seen_through, STOP_TIMEOUT_S)
            await probe.until(lambda: probe.rest is not None, REST_TIMEOUT_S)
            dds = None if watcher is None else watcher.all_zero_since(t0)

            def since(t: float | None, t0: float = t0) -> float:
                return math.inf if t is None else t - t0

            out.append(Stop(since(probe.echo), since(probe.flagged), since(probe.rest), since(dds)))
        seconds = time.monotonic() - t_start
        probe.counting = False
        steal, server_cpu = (
            _steal_percent(cpu0, _cpu_times()),
            100.0 * (_cpu_s(served.pid) - server0) / seconds,
        )
        reader.cancel()
    (tick0, miss0), (tick1, miss1) = probe.first or (0, 0), probe.last or (0, 0)
    return {
        "stops": out,
        "skipped": skipped,
        "rate": probe.states / seconds,
        "ticks": tick1 - tick0,
        "misses": miss1 - miss0,
        "seconds": seconds,
        "steal": steal,
        "server_cpu": server_cpu,
    }


def _configuration(side: Side, kind: str, load: str, stops: int, domain: int, logs: Path) -> dict[str, Any]:
    print(f"bench estop: {side.name} {kind} load={load} ...", file=sys.stderr, flush=True)
    t_begin = time.monotonic()
    served = Served(side.exe, kind, domain, logs)
    ctx = mp.get_context("spawn")
    ready, out = ctx.Queue(), ctx.Queue()
    measure, done = ctx.Event(), ctx.Event()
    loaders = []
    try:
        if load != "none":
            token = served.operator if load == "operator" else served.viewer
            loaders.append(
                ctx.Process(
                    target=_crowd,
                    args=(served.port, served.operator, served.viewer, ready, measure, done, out),
                )
            )
            if load != "crowd":
                loaders.append(
                    ctx.Process(target=_flood, args=(served.port, token, ready, measure, done, out))
                )
            for p in loaders:
                p.start()
                ready.get(timeout=180)
        result = asyncio.run(_measure(served, measure, stops, seed=domain))
        done.set()
        for _ in loaders:
            result.update(out.get(timeout=120))
    finally:
        done.set()
        for p in loaders:
            if p.pid is None:  # never started
                continue
            p.join(30)
            if p.is_alive():
                p.kill()
        served.close()
    result.update(side=side, kind=kind, load=load)
    s = result["stops"]
    print(
        f"bench estop: {side.name} {kind} load={load}: {len(s)} STOPs, echo p50 "
        f"{_ms(np.median([x.echo_s for x in s])) if s else '-'} ms, state rate {result['rate']:.1f}/s, "
        f"{time.monotonic() - t_begin:.0f} s",
        file=sys.stderr,
        flush=True,
    )
    return result


# ---- the report ----


def _ms(v: float) -> str:
    if not math.isfinite(v):
        return f"> {STOP_TIMEOUT_S:.0f} s"
    return f"{v * 1e3:.1f}" if v < 1.0 else f"{v * 1e3:,.0f}"


def _stats(xs: list[float]) -> tuple[float, float, float]:
    if not xs:
        return math.nan, math.nan, math.nan
    a = np.array(xs)
    return (
        float(np.percentile(a, 50, method="nearest")),
        float(np.percentile(a, 99, method="nearest")),
        float(a.max()),
    )


def _cell(xs: list[float]) -> str:
    if not xs:
        return "-"
    return " / ".join(_ms(v) for v in _stats(xs))


def _rates(xs: list[float]) -> str:
    return "-" if not xs else f"{min(xs):.1f} / {float(np.median(xs)):.1f}"


LOAD_NAMES = {
    "none": "none",
    "crowd": "crowd only",
    "operator": "flood from an operator link + crowd",
    "viewer": "flood from a viewer link + crowd",
}


def report(results: list[dict[str, Any]]) -> str:
    stop_rows, rate_rows = [], []
    for r in results:
        s: list[Stop] = r["stops"]
        key = [
            {"sim": "simulated", "dds": "DDS"}[r["kind"]],
            LOAD_NAMES[r["load"]],
            f"{r['side'].name} ({r['side'].code})",
        ]
        primary = [x.dds_s if r["kind"] == "dds" else x.echo_s for x in s]
        p99 = _stats(primary)[1]
        stop_rows.append(
            [
                *key,
                f"{len(s)}" + (f" ({r['skipped']} skipped)" if r["skipped"] else ""),
                _cell([x.echo_s for x in s]),
                _cell([x.state_s for x in s]),
                _cell([x.dds_s for x in s]) if r["kind"] == "dds" else "-",
                _cell([x.rest_s for x in s]),
                "yes" if p99 <= TARGET_P99_S else "no",
            ]
        )
        operators = [r["rate"], *r.get("operators", [])]
        flood = r.get("flood")
        seconds = r["seconds"]
        rate_rows.append(
            [
                *key,
                _rates(operators),
                _rates(r.get("viewers", [])),
                "-" if flood is None else f"{flood['sent'] / seconds:.0f} ({flood['replies'] / seconds:.0f})",
                str(r.get("drops", 0) + (0 if flood is None else flood["drops"])),
                f"{r['server_cpu']:.0f}",
                f"{r['misses']} of {r['ticks']:,}",
                f"{r['steal']:.1f}",
                "yes" if min(operators) >= TARGET_STATES_PER_S else "no",
            ]
        )
    n = max((len(r["stops"]) for r in results), default=0)
    return "\n\n".join(
        [
            "## Emergency stop under load",
            "A real `fingerdrive serve` (serve_default: 3 robots, 2 walkers) from each side's own "
            "environment on 127.0.0.1; for DDS robots `serve --ros2 r1,r2,r3` and three `fingerdrive "
            "simbot` on loopback, in a ROS domain of their own. The measuring operator, in a process of "
            f"its own, sends `hello` and then, {n} times: `release`, a route for each robot (to and fro on "
            "its lane), waits until every robot moves, and 50–250 ms later STOP (`control` `estop`). From "
            "the STOP sent to: the server's `control` echo at that operator (the server sends it once "
            "the loop has stopped every robot: the zero command of the simulated robots); the first state "
            "frame with the e-stop on (states come every 30 ms); the first zero `cmd_vel` at every DDS "
            "robot, as a subscriber from the same environment sees it; the first state with every wheel "
            "at rest (< 5 mm/s; the plant's speeds, so this includes the braking). Load: one client "
            f"sending stroke previews of about 15,000 samples (just under {MAX_MESSAGE_BYTES // 1024} KiB, "
            "uncompressed) as fast as its socket takes them, from an operator or a viewer link, beside "
            f"{VIEWERS} viewers and {OPERATORS} operators drawing as in `load` (a preview every 0.1 s, the "
            "stroke every 2 s), each group in a process of its own at nice 10 (their clients would be "
            "other machines: on these two cores at the server's priority the crowd's own work, about a "
            "core, delays the server as much as anything the server does). Server CPU is its process's "
            "(event loop and threads), not the 200 Hz loop's process. Targets: the zero command (the "
            f"echo; DDS: `cmd_vel`) p99 ≤ {TARGET_P99_S * 1e3:.0f} ms under load; "
            f"≥ {TARGET_STATES_PER_S:.0f} states/s to every operator.",
            "STOP to (ms, p50 / p99 / max; nearest rank):",
            table(
                [
                    "robots",
                    "load",
                    "code",
                    "STOPs",
                    "`control` echo",
                    "state with e-stop on",
                    "zero `cmd_vel` at every robot",
                    "state with wheels at rest",
                    "p99 ≤ 50 ms",
                ],
                stop_rows,
            ),
            "Meanwhile, states per second (min / median; operators: the measuring one and the 5 drawing):",
            table(
                [
                    "robots",
                    "load",
                    "code",
                    "operators",
                    "viewers",
                    "flood messages/s sent (replies)",
                    "clients dropped",
                    "server CPU % (of one core)",
                    "loop ticks missed",
                    "CPU steal %",
                    "≥ 30/s each",
                ],
                rate_rows,
            ),
        ]
    )


def run(
    stops: int = STOPS,
    kinds: tuple[str, ...] = KINDS,
    loads: tuple[str, ...] = LOADS,
) -> str:
    # A SIGTERM (a timeout) ends the run through the ``finally`` clauses that stop the servers.
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    chosen = sides()
    logs = Path(tempfile.mkdtemp(prefix="fingerdrive-estop-"))
    print(f"bench estop: logs in {logs}; sides {[(s.name, s.code) for s in chosen]}", file=sys.stderr)
    results = []
    k = 0
    for kind in kinds:
        for load in loads:
            order = chosen if k % 2 == 0 else chosen[::-1]
            for side in order:
                k += 1
                domain = 101 + (os.getpid() * 7 + k) % 120
                sub = logs / f"{k:02d}-{side.name}-{kind}-{load}"
                sub.mkdir()
                results.append(_configuration(side, kind, load, stops, domain, sub))
    rank = {s.name: i for i, s in enumerate(chosen)}
    results.sort(key=lambda r: (kinds.index(r["kind"]), loads.index(r["load"]), rank[r["side"].name]))
    return report(results)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--stops", type=int, default=STOPS)
    parser.add_argument("--robots", default=",".join(KINDS), help="sim, dds or both")
    parser.add_argument(
        "--loads", default=",".join(LOADS), help="none, operator, viewer (or crowd: no flood)"
    )
    args = parser.parse_args()
    print(run(args.stops, tuple(args.robots.split(",")), tuple(args.loads.split(","))))


if __name__ == "__main__":
    main()
