"""Load on loopback (issue 7 §4): 50 viewers and 5 operators drawing continuously against one
`fingerdrive serve`, for two minutes: the 200 Hz loop's deadline misses, the state rate each client
gets, and the server's memory before and after."""

from __future__ import annotations

import asyncio
import gc
import json
import multiprocessing as mp
import time

import websockets

import bench_server

VIEWERS, OPERATORS = 50, 5
SECONDS = 120.0


def _rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def _clients(port: int, seconds: float, out: mp.Queue) -> None:
    async def viewer(i: int, counts: list[int]) -> None:
        async with websockets.connect(f"ws://127.0.0.1:{port}/ws?token=view", max_size=2**22) as ws:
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

    async def main() -> None:
        counts = [0] * VIEWERS
        sent, errors = [0] * OPERATORS, [0] * OPERATORS
        await asyncio.gather(
            *(viewer(i, counts) for i in range(VIEWERS)),
            *(operator(i, sent, errors) for i in range(OPERATORS)),
        )
        out.put({"rates": [c / seconds for c in counts], "sent": sent, "errors": errors})

    asyncio.run(main())


def run(seconds: float = SECONDS) -> str:
    server, uv, port = bench_server._start()
    time.sleep(1.0)
    gc.collect()
    rss_before = _rss_mib()
    ticks0, misses0 = server.ticks, server.deadline_misses
    ctx = mp.get_context("spawn")
    out: mp.Queue = ctx.Queue()
    p = ctx.Process(target=_clients, args=(port, seconds, out))
    p.start()
    result = out.get(timeout=seconds + 60)
    p.join(10)
    ticks, misses = server.ticks - ticks0, server.deadline_misses - misses0
    time.sleep(1.0)
    gc.collect()
    rss_after = _rss_mib()
    uv.should_exit = True
    rates = sorted(result["rates"])
    intro = (
        f"One `fingerdrive serve` (serve_default, 3 robots, 2 walkers) on 127.0.0.1; {VIEWERS} viewer and "
        f"{OPERATORS} operator WebSockets in another process for {seconds:.0f} s. Each operator draws "
        "continuously: a growing stroke as a preview every 0.1 s and, every 2 s, the stroke itself "
        "(replanning and restarting its robot). Targets (issue 7): < 0.1 % missed ticks, >= 30 Hz to "
        "every client, no growth in memory."
    )
    figures = [
        f"- Ticks: {ticks:,}, missed their deadline: {misses} ({100.0 * misses / max(ticks, 1):.3f} %).",
        f"- State messages per viewer: min {rates[0]:.1f}/s, median {rates[len(rates) // 2]:.1f}/s, "
        f"max {rates[-1]:.1f}/s.",
        f"- Operator messages sent: {sum(result['sent']):,} ({sum(result['errors'])} answered with an "
        "error).",
        f"- Server memory (RSS): {rss_before:.1f} MiB before, {rss_after:.1f} MiB after "
        f"({rss_after - rss_before:+.1f} MiB).",
    ]
    return "\n\n".join(["## Load: 50 viewers and 5 operators drawing", intro, "\n".join(figures)])


if __name__ == "__main__":
    print(run())
