"""The paper's figures, reproduced with matplotlib (Agg). Imported only by ``fingerdrive figures``.

Figure 4 compares the k-cosine corner detector of eq. (1) with the linear-tolerance method of
Figure 3 on the same noisy finger stroke; the legend carries the point counts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .mapping import Mapping, Workspace
from .stroke import distinct_indices
from .synthetic import finger_stroke
from .waypoints import kcosine_corners, significant_points

__all__ = ["figure4", "write_all"]


def figure4(out_dir: Path, *, seed: int = 4) -> Path:
    """Figure 4: k-cosine corners vs linear-tolerance significant points on one noisy stroke."""
    rng = np.random.default_rng(seed)
    stroke = finger_stroke(rng, shape="loop", n_samples=600, jitter_pad=0.0003)
    mapping = Mapping(workspace=Workspace(width_m=15.0, height_m=10.0), pad_aspect=stroke.pad.aspect)
    pts = mapping.to_workspace(stroke.pad_fractions())
    pts = pts[distinct_indices(pts)]
    tol = 0.025 * mapping.metres_per_pad_width
    k, threshold = 7, -0.85
    corners = kcosine_corners(pts, k=k, threshold=threshold)
    sig = significant_points(pts, tol)
    # Figure objects render with Agg without touching pyplot's global backend state.
    fig = Figure(figsize=(11, 4.2))
    axes = fig.subplots(1, 2, sharex=True, sharey=True)
    panels = [
        (axes[0], corners, f"(a) k-cosine, eq. (1): k={k}, threshold={threshold}", "tab:red"),
        (axes[1], sig, f"(b) linear tolerance, Fig. 3: ε={tol:.3f} m", "tab:blue"),
    ]
    for ax, idx, title, colour in panels:
        ax.plot(pts[:, 0], pts[:, 1], ".", ms=2, color="0.6", label=f"finger route ({len(pts)} samples)")
        ax.plot(
            pts[idx, 0],
            pts[idx, 1],
            "-o",
            ms=5,
            color=colour,
            lw=1.2,
            label=f"significant points: {len(idx)}",
        )
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("x (m)")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    axes[0].set_ylabel("y (m)")
    fig.suptitle("Figure 4: comparison of significant point extraction algorithms (same noisy stroke)")
    fig.tight_layout()
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "figure4.png"
    fig.savefig(path, dpi=130)
    return path


def write_all(out_dir: Path) -> list[Path]:
    """Every figure this version reproduces, as PNG files in ``out_dir``."""
    return [figure4(out_dir)]
