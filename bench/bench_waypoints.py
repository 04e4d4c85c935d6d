"""Significant points: our sleeve test (batch, streaming) against simplification's Douglas–Peucker and
Visvalingam–Whyatt and shapely's simplify, on the same synthetic finger strokes."""

from __future__ import annotations

from functools import partial
from itertools import pairwise

import numpy as np

from common import table, time_calls, time_interleaved
from fingerdrive import synthetic
from fingerdrive.planning.stroke import PAPER_PAD
from fingerdrive.planning.waypoints import StreamingExtractor, segment_distances, significant_points

SIZES = (100, 1_000, 10_000, 100_000)
STROKES = ((0.0002, 240.0), (0.001, 60.0))  # (jitter, pad units = m on the paper's 6 cm pad; rate, Hz)
CORNER_DEG = 45.0
FINGER_SPEED_PAD_S = 0.05


def span_deviation(pts: np.ndarray, idx: np.ndarray) -> float:
    """Largest distance of a sample from the kept chord that spans it."""
    worst = 0.0
    for a, b in pairwise(idx):
        if b > a + 1:
            worst = max(worst, float(segment_distances(pts[a + 1 : b], pts[a], pts[b]).max()))
    return worst


def corners(stroke_shape: np.ndarray) -> np.ndarray:
    """Interior route points where the drawn route turns by at least CORNER_DEG."""
    d_in = stroke_shape[1:-1] - stroke_shape[:-2]
    d_out = stroke_shape[2:] - stroke_shape[1:-1]
    cos = (d_in * d_out).sum(1) / (np.hypot(*d_in.T) * np.hypot(*d_out.T))
    turn = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    return stroke_shape[1:-1][turn >= CORNER_DEG]


def recall(kept: np.ndarray, true_corners: np.ndarray, radius: float) -> float:
    if len(true_corners) == 0:
        return float("nan")
    d = np.hypot(*(true_corners[:, None, :] - kept[None, :, :]).transpose(2, 0, 1)).min(axis=1)
    return float((d <= radius).mean())


def shapely_indices(pts: np.ndarray, simplified: np.ndarray) -> np.ndarray:
    """shapely keeps original vertices: find them in order."""
    out, j = [], 0
    for p in simplified:
        while not (pts[j] == p).all():
            j += 1
        out.append(j)
    return np.array(out)


def run() -> str:
    import shapely
    from simplification.cutil import simplify_coords_idx, simplify_coords_vw_idx

    rng = np.random.default_rng(2003)
    rows = []
    ratios = []
    for jitter, rate in STROKES:
        for n in SIZES:
            pad = PAPER_PAD
            route = synthetic.scribble_route(rng, length_pad=n * FINGER_SPEED_PAD_S / rate, pad=pad)
            stroke = synthetic.finger_stroke(rng, shape=route, n_samples=n, jitter_pad=jitter, rate_hz=rate)
            scale = np.array([pad.width, pad.height])
            true_corners = corners(np.array(route) * scale)

            pts = np.ascontiguousarray(stroke.samples[:, :2])
            pts[:, 1] = pad.height - pts[:, 1]
            eps = 0.025 * pad.width
            line = shapely.LineString(pts)
            methods = {
                "fingerdrive sleeve": partial(significant_points, pts, eps),
                "simplification DP": partial(simplify_coords_idx, pts, eps),
                "simplification VW": partial(simplify_coords_vw_idx, pts, eps * eps),
                "shapely simplify": partial(shapely.simplify, line, eps, preserve_topology=False),
            }
            times = time_interleaved(methods, rounds=25 if n <= 10_000 else 9)
            results = {}
            for name, fn in methods.items():
                r = fn()
                idx = (
                    shapely_indices(pts, shapely.get_coordinates(r))
                    if name.startswith("shapely")
                    else np.asarray(r, dtype=np.intp)
                )
                results[name] = idx
            for name, idx in results.items():
                t = times[name]
                rows.append(
                    [
                        f"{jitter * 1e3:.1f} mm, {rate:.0f} Hz",
                        f"{n:,}",
                        name,
                        t.us(),
                        f"{n / t.median_s / 1e6:.2f}",
                        str(len(idx)),
                        f"{span_deviation(pts, idx) * 1e3:.3f}",
                        f"{recall(pts[idx], true_corners, 2 * eps):.2f}",
                    ]
                )
            peers = [k for k in methods if not k.startswith("fingerdrive")]
            fastest = min(peers, key=lambda k: times[k].median_s)
            ratios.append(
                f"- {jitter * 1e3:.1f} mm jitter at {rate:.0f} Hz, {n:,} samples: fastest peer {fastest}; "
                f"its time / ours = {times[fastest].median_s / times['fingerdrive sleeve'].median_s:.2f}"
            )

    stream_rows = []
    for n in (1_000, 10_000):
        stroke = synthetic.scribble(np.random.default_rng(n), n_samples=n, rate_hz=120.0)
        pts = np.ascontiguousarray(stroke.samples[:, :2])
        eps = 0.025 * stroke.pad.width

        def streaming(pts: np.ndarray = pts, eps: float = eps) -> None:
            ex = StreamingExtractor(eps)
            for p in pts:
                ex.push(p)
            ex.finish()

        t = time_calls(streaming, min_time_s=1.0, max_repeats=30)
        stream_rows.append([f"{n:,}", f"{t.median_s / n * 1e6:.2f} µs", t.ms()])

    tol = "tolerance 1.5 mm (2.5 % of the 60 mm pad); VW area threshold = tolerance²"
    return "\n\n".join(
        [
            "## Significant points\n\n"
            f"Synthetic finger scribbles (`synthetic.scribble`, finger at 5 cm/s), {tol}. Deviation: the "
            f"largest distance of a sample from the kept chord spanning it. Recall: route turns ≥ "
            f"{CORNER_DEG:.0f}° with a kept point within 2 × tolerance. Interleaved timing, same run.",
            table(
                ["stroke", "samples", "method", "time", "Msamples/s", "kept", "max dev. mm", "corner recall"],
                rows,
            ),
            "Peer time over ours (> 1: we are faster):\n\n" + "\n".join(ratios),
            "Streaming (`StreamingExtractor.push` per sample, Python call included):",
            table(["samples", "per sample", "whole stroke"], stream_rows),
        ]
    )
