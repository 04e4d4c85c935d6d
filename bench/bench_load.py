"""Load on loopback (issue 7 §2, §4): 50 viewers and 5 operators drawing continuously against one
`fingerdrive serve`, for two minutes, beside two viewers that never read: the 200 Hz loop's deadline
misses under each loop-priority policy, the state rate each client gets, when the server drops the
clients that never read, and the server's memory in the steady state."""

from __future__ import annotations

import asyncio
import gc
import json
import multiprocessing as mp
import time
from typing import Any

import websockets

import bench_server
from common import table

VIEWERS, OPERATORS = 50, 5
SECONDS = 120.0
WARM_UP_S = 20.0  # memory is compared from here (connection buffers and first-use allocations are made)
POLICIES = ("realtime", "slice", "none")


def _rss_mib(pid: int | str = "self") -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def _cpu_times() -> list[int]:
    """The machine's CPU time so far by kind (user, nice, system, idle, iowait, irq, softirq, steal...)."""
    with open("/proc/stat") as f:
        return [int(x) for x in f.readline().split()[1:]]


def _steal_percent(before: list[int], after: list[int]) -> float:
    """The share of CPU time the hypervisor gave to others between two readings (a virtual machine's
    "steal"): a tick due while its vCPU is not running is late whatever the scheduler does."""
    spent = [b - a for a, b in zip(before, after, strict=True)]
    return 100.0 * spent[7] / max(sum(spent[:8]), 1)


def _clients(port: int, seconds: float, out: mp.Queue) -> None:
    async def viewer(i: int, counts: list[int]) -> None:
        async with websockets.connect(f"ws://127.0.0.1:{port}/ws?token=view", max_size=2**22) as ws:
            await ws.send(bench_server.HELLO)
            await ws.recv()
            end = time.perf_counter() + seconds
            while time.perf_counter() < end:
                m = json.loads(await asyncio.wait_for(ws.recv(), timeout=5))
                if m["type"] == "state":
                    counts[i] += 1

    async def operator(i: int, sent: list[int], errors: list[int]) -> None:
        robot = ["r1", "r2", "r3"][i % 3]
        y = {"r1": 400.0, "r2": 250.0, "r3": 100.0}[robot]
        async with websockets.connect(f"ws://127.0.0.1:{port}/ws?token=op", max_size=2**22) as ws:
            await ws.send(bench_server.HELLO)
            await ws.recv()

            async def drain() -> None:
                while True:
                    m = json.loads(await ws.recv())
                    if m["type"] == "error":
                        errors[i] += 1

            reader = asyncio.create_task(drain())
            end = time.perf_counter() + seconds
            k = 0
            while time.perf_counter() < end:
                # A finger drawing: previews at 10 Hz as the stroke grows, the stroke itself on lift.
                n = 10 + (k % 20) * 3
                samples = [[75.0 + 10.0 * j, y - 0.3 * j * (k % 3), 0.01 * j] for j in range(n)]
                msg = {"type": "stroke", "samples": samples, "width": 750, "height": 500, "robots": [robot]}
                if k % 20 == 19:
                    await ws.send(json.dumps(msg))
                else:
                    await ws.send(json.dumps({**msg, "preview": True}))
                sent[i] += 1
                k += 1
                await asyncio.sleep(0.1)
            reader.cancel()

    async def never_reads() -> None:
        """Opens the socket, then never reads: the server's pings go unanswered."""
        reader, writer = await asyncio.open_connection("127.0.0.1", port, limit=4096)
        writer.write(
            f"GET /ws?token=view HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
            "Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
            "Sec-WebSocket-Version: 13\r\n\r\n".encode()
        )
        await reader.readuntil(b"\r\n\r\n")
        writer.transport.pause_reading()  # type: ignore[attr-defined]
        await asyncio.sleep(seconds)
        writer.close()

    async def main() -> None:
        counts = [0] * VIEWERS
        sent, errors = [0] * OPERATORS, [0] * OPERATORS
        await asyncio.gather(
            *(viewer(i, counts) for i in range(VIEWERS)),
            *(operator(i, sent, errors) for i in range(OPERATORS)),
            never_reads(),
            never_reads(),
        )
        out.put({"rates": [c / seconds for c in counts], "sent": sent, "errors": errors})

    asyncio.run(main())


def _once(seconds: float, policy: str) -> dict[str, Any]:
    server, uv, port = bench_server._start(loop_priority=policy)
    time.sleep(1.0)
    ticks0, misses0 = server.ticks, server.deadline_misses
    cpu0 = _cpu_times()
    ctx = mp.get_context("spawn")
    out: mp.Queue = ctx.Queue()
    p = ctx.Process(target=_clients, args=(port, seconds, out))
    p.start()
    t0 = time.perf_counter()
    full = VIEWERS + OPERATORS + 2
    rss: dict[str, float] = {}
    reached = dropped = None
    while out.empty() and time.perf_counter() - t0 < seconds + 30:
        time.sleep(0.25)
        now = time.perf_counter() - t0
        n = len(server.clients)
        if reached is None and n == full:
            reached = now
        if reached is not None and dropped is None and n <= full - 2:
            dropped = now - reached
        if "warm" not in rss and now >= WARM_UP_S:
            gc.collect()
            rss["warm"], rss["loop_warm"] = _rss_mib(), _rss_mib(server.loop.pid)
        if "end" not in rss and now >= seconds - 2.0:
            gc.collect()
            rss["end"], rss["loop_end"] = _rss_mib(), _rss_mib(server.loop.pid)
    result = out.get(timeout=60)
    p.join(10)
    ticks, misses = server.ticks - ticks0, server.deadline_misses - misses0
    steal = _steal_percent(cpu0, _cpu_times())
    uv.should_exit = True
    time.sleep(1.0)
    return {
        **result,
        "ticks": ticks,
        "misses": misses,
        "policy": server.loop_policy,
        "rss": rss,
        "dropped_s": dropped,
        "steal_percent": steal,
    }


def run(seconds: float = SECONDS) -> str:
    runs = [_once(seconds, policy) for policy in POLICIES]
    intro = (
        f"One `fingerdrive serve` (serve_default, 3 robots, 2 walkers) on 127.0.0.1; {VIEWERS} viewer and "
        f"{OPERATORS} operator WebSockets in another process for {seconds:.0f} s, with two more viewers "
        "that never read. Each operator draws continuously: a growing stroke as a preview every 0.1 s "
        "and, every 2 s, the stroke itself (replanning and restarting its robot). Run once per "
        "`--loop-priority`: `realtime` (SCHED_FIFO for the 200 Hz thread, the default; granted here, "
        "as root), `slice` (a 0.5 ms EEVDF slice at normal priority: what `realtime` comes to without "
        "CAP_SYS_NICE on Linux 6.12 and later) and `none` (the default scheduler, as on older "
        "kernels); the 200 Hz thread runs in a process of its own, the socket work in the server's. "
        "Memory is the RSS of the process the server runs in (in a full `bench.sh` run it holds every "
        "section's imports, about 130 MiB more: the growth is what counts) and of the loop's process, "
        f"from {WARM_UP_S:.0f} s into the run (every connection open) to its end. Targets (issue 7): "
        "< 0.1 % missed ticks, >= 30 Hz to every client, no growth in memory."
    )
    rows = []
    for r in runs:
        rates = sorted(r["rates"])
        rss = r["rss"]
        rows.append(
            [
                str(r["policy"]),
                f"{r['ticks']:,}",
                f"{r['misses']} ({100.0 * r['misses'] / max(r['ticks'], 1):.3f} %)",
                f"{rates[0]:.1f} / {rates[len(rates) // 2]:.1f}",
                "-" if r["dropped_s"] is None else f"{r['dropped_s']:.1f}",
                f"{sum(r['sent']):,} ({sum(r['errors'])})",
                f"{rss.get('warm', float('nan')):.1f} → {rss.get('end', float('nan')):.1f}",
                f"{rss.get('loop_warm', float('nan')):.1f} → {rss.get('loop_end', float('nan')):.1f}",
                f"{r['steal_percent']:.1f}",
            ]
        )
    return "\n\n".join(
        [
            "## Load: 50 viewers and 5 operators drawing",
            intro,
            table(
                [
                    "200 Hz thread",
                    "ticks",
                    "missed deadline",
                    "state msg/s per viewer, min / median",
                    "never-reading clients dropped after s",
                    "operator messages (errors)",
                    "server RSS MiB, warm → end",
                    "loop process RSS MiB",
                    "CPU steal %",
                ],
                rows,
            ),
            "The clients that never read are dropped by the keepalive (a ping every 5 s, 10 s to answer); "
            "until then the kernel's socket buffers hold what they were sent, and each client has a "
            "one-slot state mailbox, so nothing piles up in the server. CPU steal is the share of the "
            "machine's CPU time the hypervisor gave to other guests during the run (`/proc/stat`): a tick "
            "due while its vCPU is not running is late under any policy.",
        ]
    )


if __name__ == "__main__":
    print(run())
