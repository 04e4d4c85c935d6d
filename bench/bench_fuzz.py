"""The client-message decoder fuzzed for minutes (issue 22): random bytes, random JSON trees, and
valid messages mutated byte by byte and field by field, through ``protocol.decode``; strokes that
decode go on through ``StrokeAssembly`` and the session's preview and planning, as the server's
planning thread takes them. Counted: what was accepted, what was refused with a ``ProtocolError`` (or
a ``FingerdriveError`` from planning), and anything else (a bug: its type and the input are kept);
the process's memory once a minute, which must stay flat."""

from __future__ import annotations

import gc
import json
import time
from collections import Counter
from typing import Any

import numpy as np

from common import table
from fingerdrive.errors import FingerdriveError
from fingerdrive.io.scenario import load_scenario
from fingerdrive.server.protocol import ProtocolError, StrokeAssembly, StrokeMessage, decode
from fingerdrive.server.session import Session

SECONDS = 600.0
SEED = 22
_ALPHABET = [*'{}[]",:0123456789.-+eE \\tnulrfasNIy\n\x00é\ud800', '"type"', '"stroke"', "1e999", "NaN"]
_TYPES = ["hello", "ack", "stroke", "control", "set", "add_obstacle", "remove_obstacle", "dance"]
_FIELDS = [
    "version",
    "tick",
    "samples",
    "width",
    "height",
    "robots",
    "preview",
    "id",
    "offset",
    "action",
    "robot",
    "center_m",
    "radius_m",
    "velocity_m_s",
    "kind",
    "index",
    "tolerance_m",
    "speed_limits_m_s",
]


def _rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def _tree(rng: np.random.Generator, depth: int) -> Any:
    kind = rng.integers(0, 9 if depth > 0 else 6)
    if kind == 0:
        return None
    if kind == 1:
        return bool(rng.integers(0, 2))
    if kind == 2:
        return int(rng.integers(-(2**62), 2**62)) * int(rng.choice([1, 10**20, 10**300]))
    if kind == 3:
        return float(rng.choice([rng.normal() * 10.0 ** rng.integers(-5, 300), np.inf, -np.inf, np.nan]))
    if kind in (4, 5):
        return "".join(rng.choice(_ALPHABET[:-4], size=int(rng.integers(0, 12))))
    if kind in (6, 7):
        return [_tree(rng, depth - 1) for _ in range(int(rng.integers(0, 6)))]
    return {str(rng.choice(_FIELDS)): _tree(rng, depth - 1) for _ in range(int(rng.integers(0, 5)))}


def _valid(rng: np.random.Generator) -> dict[str, Any]:
    n = int(rng.integers(1, 400))
    u = 75.0 + np.cumsum(rng.normal(3.0, 5.0, n))
    v = 400.0 + np.cumsum(rng.normal(0.0, 5.0, n))
    t = np.cumsum(rng.uniform(0.0, 0.02, n))
    samples = np.round(np.column_stack([u, v, t]), 1).tolist()
    yes = True
    choices: list[dict[str, Any]] = [
        {"type": "hello", "version": 1},
        {"type": "ack", "tick": int(rng.integers(0, 10**6))},
        {"type": "stroke", "samples": samples, "width": 750, "height": 500, "robots": ["r1"], "preview": yes},
        {
            "type": "stroke",
            "samples": samples,
            "width": 750,
            "height": 500,
            "id": int(rng.integers(0, 4)),
            "offset": int(rng.choice([0, 0, n, 400])),
            "preview": bool(rng.integers(0, 2)),
        },
        {"type": "control", "action": str(rng.choice(["estop", "release", "undo"])), "robot": "r1"},
        {"type": "set", "tolerance_m": float(rng.uniform(0.0, 12.0)), "speed_limits_m_s": {"r1": 0.5}},
        {"type": "add_obstacle", "center_m": [3.0, 4.0], "radius_m": 0.3, "velocity_m_s": [0.5, -0.2]},
        {"type": "remove_obstacle", "kind": "moving", "index": 0},
    ]
    return choices[int(rng.integers(0, len(choices)))]


def _case(rng: np.random.Generator) -> str | bytes:
    """One input: a fifth random bytes, a fifth random trees, the rest valid messages mutated."""
    pick = rng.integers(0, 10)
    if pick < 2:
        data = rng.integers(0, 256, size=int(rng.integers(0, 3000)), dtype=np.uint8).tobytes()
        return data if pick == 0 else data.decode("utf-8", "surrogateescape")
    if pick < 4:
        tree = _tree(rng, int(rng.integers(1, 8)))
        if pick == 3:
            tree = {"type": str(rng.choice(_TYPES)), **({} if not isinstance(tree, dict) else tree)}
        return json.dumps(tree)
    doc = _valid(rng)
    if pick < 7:  # a field replaced by a random tree, or a random field added
        doc[str(rng.choice(_FIELDS))] = _tree(rng, int(rng.integers(0, 5)))
        return json.dumps(doc)
    text = list(json.dumps(doc))  # byte-level edits
    for _ in range(int(rng.integers(1, 8))):
        at = int(rng.integers(0, len(text) + 1))
        op = rng.integers(0, 3)
        token = str(rng.choice(_ALPHABET))
        if op == 0:
            text.insert(at, token * int(rng.choice([1, 1, 1, 50, 2000])))
        elif op == 1 and text:
            del text[min(at, len(text) - 1)]
        elif text:
            text[min(at, len(text) - 1)] = token
    return "".join(text)


def fuzz(seconds: float, seed: int = SEED) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    session = Session(load_scenario("serve_default"))
    view = session.snapshot()
    strokes = StrokeAssembly()
    outcomes: Counter[str] = Counter()
    bugs: list[tuple[str, str]] = []
    memory: list[float] = []
    start = time.monotonic()
    next_sample = start + 60.0
    n = 0
    gc.collect()
    memory.append(_rss_mib())
    while time.monotonic() - start < seconds:
        raw = _case(rng)
        n += 1
        try:
            msg = decode(raw)
        except ProtocolError:
            outcomes["refused by decode"] += 1
            continue
        except Exception as exc:
            outcomes["other exception"] += 1
            bugs.append((type(exc).__name__, repr(raw)[:200]))
            continue
        outcomes["accepted"] += 1
        if isinstance(msg, StrokeMessage):
            try:
                whole = strokes.add(msg)
                if whole.preview:
                    Session.preview(whole, view)
                else:
                    Session.plan_stroke(whole, view)
                outcomes["stroke planned"] += 1
            except FingerdriveError:
                outcomes["stroke refused"] += 1
            except Exception as exc:
                outcomes["other exception"] += 1
                bugs.append((type(exc).__name__, repr(raw)[:200]))
        if time.monotonic() >= next_sample:
            gc.collect()
            memory.append(_rss_mib())
            next_sample += 60.0
    gc.collect()
    memory.append(_rss_mib())
    return {
        "inputs": n,
        "seconds": time.monotonic() - start,
        "outcomes": outcomes,
        "bugs": bugs,
        "memory": memory,
    }


def run(seconds: float = SECONDS) -> str:
    r = fuzz(seconds)
    out = r["outcomes"]
    mem = r["memory"]
    rows = [
        [
            f"{r['seconds']:.0f}",
            f"{r['inputs']:,}",
            f"{out['accepted']:,}",
            f"{out['refused by decode']:,}",
            f"{out['stroke planned']:,} / {out['stroke refused']:,}",
            str(out["other exception"]),
            f"{mem[1] if len(mem) > 2 else mem[0]:.1f} → {mem[-1]:.1f}",
        ],
    ]
    kinds = Counter(name for name, _ in r["bugs"])
    found = "" if not kinds else " Other exceptions: " + ", ".join(f"{k} × {v}" for k, v in kinds.items())
    return "\n\n".join(
        [
            "## Fuzzing the client-message decoder",
            f"`protocol.decode` for {seconds:.0f} s (seed {SEED}): random bytes (as bytes and as text), "
            "random JSON trees (huge and non-finite numbers, deep nesting, stray fields), and valid "
            "messages with a field replaced by a random tree or with random byte edits (some 2,000 "
            "characters long). "
            "Strokes that decode are joined by a `StrokeAssembly` and previewed or planned on a snapshot "
            "of `serve_default`, as the planning thread does. Target (issue 22): no exception other than "
            "`ProtocolError` from decoding and `FingerdriveError` from planning; flat memory (the RSS after "
            f"the first minute against the end).{found}",
            table(
                [
                    "s",
                    "inputs",
                    "accepted",
                    "refused",
                    "strokes planned / refused",
                    "other exceptions",
                    "RSS MiB, 1 min → end",
                ],
                rows,
            ),
        ]
    )


if __name__ == "__main__":
    import sys

    result = fuzz(float(sys.argv[1]) if len(sys.argv) > 1 else 20.0)
    print(result["inputs"], dict(result["outcomes"]), result["memory"])
    for bug in result["bugs"][:20]:
        print(bug)
