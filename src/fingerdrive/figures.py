"""The paper's figures, reproduced with matplotlib (Agg). Imported only by ``fingerdrive figures``.

* Figure 4 compares the k-cosine corner detector of eq. (1) with the linear-tolerance method of
  Figure 3 on the same noisy finger stroke; the legend carries the point counts.
* Figures 9–11 run the shipped scenarios ``fig9_kinematic``, ``fig10_dynamic`` and
  ``fig11_moving_obstacle`` (spec §10) and plot their traces: the planned curve (grey), the curve as
  modified on-line and the robot's path, the wheel speeds against time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from fingerdrive.io.scenario import load_scenario
from fingerdrive.io.trace import Trace
from fingerdrive.planning.bezier import sample
from fingerdrive.planning.mapping import Mapping, Workspace
from fingerdrive.planning.stroke import distinct_indices
from fingerdrive.planning.waypoints import kcosine_corners, significant_points
from fingerdrive.sim.fleet import Simulator
from fingerdrive.synthetic import finger_stroke

__all__ = ["figure4", "figure9", "figure10", "figure11", "figure_from_recording", "run_scenario", "write_all"]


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


def run_scenario(name: str) -> tuple[Simulator, Trace]:
    """Run a scenario (a shipped name or a path) to its end, recording every tick."""
    scenario = load_scenario(name)
    sim = scenario.build()
    trace = Trace(sim)
    scenario.run(sim, on_step=trace)
    return sim, trace


def _curve(segments: np.ndarray) -> np.ndarray:
    return sample(segments, 40)


def _world(ax: object, sim: Simulator) -> None:
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Polygon as PolygonPatch

    w = sim.world
    for c in w.circles:
        ax.add_patch(CirclePatch(c.center_m, c.radius_m, color="0.25", alpha=0.8))  # type: ignore[attr-defined]
    for p in w.polygons:
        ax.add_patch(PolygonPatch(p.array, color="0.25", alpha=0.8))  # type: ignore[attr-defined]


def _path_panel(ax: object, sim: Simulator, trace: Trace, robot: int, *, stroke: bool) -> None:
    rid = sim.ids[robot]
    plan = sim.plans[rid]
    pose = np.array(trace.pose)[:, robot]
    a = ax  # matplotlib Axes
    if stroke:
        a.plot(*plan.mapped_stroke_m.T, ":", color="0.55", lw=1, label="finger route (mapped)")  # type: ignore[attr-defined]
    a.plot(*_curve(plan.segments_m).T, color="0.7", lw=3, label="planned PCBC")  # type: ignore[attr-defined]
    final = sim.tracker.segments[robot, : sim.tracker.n_segments[robot]]
    a.plot(*_curve(final).T, color="tab:orange", lw=1.2, label="PCBC modified on-line")  # type: ignore[attr-defined]
    a.plot(pose[:, 0], pose[:, 1], color="tab:blue", lw=1, label="robot path")  # type: ignore[attr-defined]
    a.plot(*plan.waypoints_m.T, "o", ms=4, mfc="white", mec="k", label=f"waypoints ({len(plan.waypoints_m)})")  # type: ignore[attr-defined]
    _world(a, sim)
    a.set_aspect("equal")  # type: ignore[attr-defined]
    a.set_xlabel("x (m)")  # type: ignore[attr-defined]
    a.set_ylabel("y (m)")  # type: ignore[attr-defined]
    a.grid(alpha=0.3)  # type: ignore[attr-defined]


def _wheel_panel(ax: object, time_s: np.ndarray, speeds: np.ndarray, vmax: float, ylabel: str) -> None:
    """Right and left wheel speeds ``(T, 2)`` against time, with the V_max line."""
    a = ax  # matplotlib Axes
    a.plot(time_s, speeds[:, 0], lw=0.9, label="right wheel")  # type: ignore[attr-defined]
    a.plot(time_s, speeds[:, 1], lw=0.9, label="left wheel")  # type: ignore[attr-defined]
    a.axhline(vmax, color="k", ls="--", lw=0.8, label=f"V_max = {vmax:.1f} m/s")  # type: ignore[attr-defined]
    # The time axis ends a second after the wheels last moved.
    moving = np.flatnonzero(np.abs(speeds).max(axis=1) > 1e-3)
    if moving.size:
        a.set_xlim(min(float(time_s[0]), 0.0), float(time_s[moving[-1]]) + 1.0)  # type: ignore[attr-defined]
    a.set_xlabel("time (s)")  # type: ignore[attr-defined]
    a.set_ylabel(ylabel)  # type: ignore[attr-defined]
    a.grid(alpha=0.3)  # type: ignore[attr-defined]
    # Beside the plot, clear of the traces.
    a.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)  # type: ignore[attr-defined]


def _save(fig: Figure, out_dir: Path, name: str) -> Path:
    fig.tight_layout()
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / name
    fig.savefig(path, dpi=130)
    return path


def figure9(out_dir: Path, run: tuple[Simulator, Trace] | None = None) -> Path:
    """Figure 9: the idealised kinematic run (V_max = 3 m/s): (a) the trace, (b) the loop with positions
    every 0.1 s, (c) the reference wheel speeds."""
    sim, trace = run or run_scenario("fig9_kinematic")
    fig = Figure(figsize=(13, 8.5))
    grid = fig.add_gridspec(2, 2, height_ratios=[1.3, 1])
    ax_a = fig.add_subplot(grid[0, 0])
    ax_b = fig.add_subplot(grid[0, 1])
    ax_c = fig.add_subplot(grid[1, :])
    _path_panel(ax_a, sim, trace, 0, stroke=True)
    ax_a.set_title("(a) overall trace: PCBC modified on the fly around two obstacles", fontsize=10)
    ax_a.legend(loc="upper center", bbox_to_anchor=(0.5, -0.24), ncol=3, fontsize=7)
    pose = np.array(trace.pose)[:, 0]
    time_s = np.array(trace.tick) * sim.dt_s
    # The loop is the first full turn of the heading: show it with the positions at equal times.
    heading = np.unwrap(pose[:, 2])
    turned = np.flatnonzero(heading - heading[0] >= 2 * np.pi)
    end = int(turned[0]) if turned.size else len(pose) - 1
    start = int(np.flatnonzero(heading - heading[0] >= 0.2)[0]) if (heading - heading[0] >= 0.2).any() else 0
    sl = slice(max(start - 40, 0), end + 40)
    every = round(0.1 / sim.dt_s)
    ax_b.plot(pose[sl, 0], pose[sl, 1], color="tab:blue", lw=0.8)
    ax_b.plot(
        pose[sl, 0][::every], pose[sl, 1][::every], "o", ms=3, color="tab:blue", label="robot every 0.1 s"
    )
    ax_b.plot(*_curve(sim.plans[sim.ids[0]].segments_m).T, color="0.7", lw=3, zorder=0, label="planned PCBC")
    xs, ys = pose[sl, 0], pose[sl, 1]
    ax_b.set_xlim(xs.min() - 0.5, xs.max() + 0.5)
    ax_b.set_ylim(ys.min() - 0.5, ys.max() + 0.5)
    ax_b.set_aspect("equal")
    ax_b.grid(alpha=0.3)
    ax_b.set_xlabel("x (m)")
    ax_b.set_ylabel("y (m)")
    ax_b.legend(loc="upper left", fontsize=7)
    ax_b.set_title("(b) the circle zone: spacing shows the speed", fontsize=10)
    ref = np.array(trace.ref)[:, 0]
    _wheel_panel(
        ax_c, time_s[1:], ref[1:], float(sim.robots.max_wheel_speed_m_s[0]), "reference wheel speed (m/s)"
    )
    ax_c.set_title(
        "(c) reference wheel speeds, eqs. (8)-(10), slowed before bends, sped up at the tangential bound",
        fontsize=10,
    )
    fig.suptitle("Figure 9: kinematic simulation, V_max = 3 m/s, a_max = 3 m/s²")
    return _save(fig, out_dir, "figure9.png")


def figure10(out_dir: Path, run: tuple[Simulator, Trace] | None = None) -> Path:
    """Figure 10: the realistic run (Table I dynamics, torque-bounded PD, 1.6 m/s): (a) the trace with the
    finger route dotted, (b) the actual wheel speeds."""
    sim, trace = run or run_scenario("fig10_dynamic")
    fig = Figure(figsize=(13, 5.2))
    ax_a, ax_b = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.2, 1]})
    _path_panel(ax_a, sim, trace, 0, stroke=True)
    ax_a.set_title("(a) finger route, waypoints and the robot's path", fontsize=10)
    ax_a.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, fontsize=7)
    time_s = np.array(trace.tick) * sim.dt_s
    wheel = np.array(trace.wheel)[:, 0]
    _wheel_panel(ax_b, time_s, wheel, float(sim.robots.max_wheel_speed_m_s[0]), "actual wheel speed (m/s)")
    ax_b.set_title("(b) wheel speeds: torque-limited slopes, below V_max in sharp turns", fontsize=10)
    fig.suptitle(
        "Figure 10: dynamic simulation of the Pioneer 2-DXE (Table I), PD with |τ| ≤ 3 N m at 200 Hz"
    )
    return _save(fig, out_dir, "figure10.png")


def figure11(out_dir: Path, run: tuple[Simulator, Trace] | None = None) -> Path:
    """Figure 11: dodging a moving obstacle; the unmodified PCBC in grey, the modified one coloured, the
    obstacle and the robot at the same instants."""
    from matplotlib.patches import Circle as CirclePatch

    sim, trace = run or run_scenario("fig11_moving_obstacle")
    fig = Figure(figsize=(12, 5.5))
    ax = fig.add_subplot(1, 1, 1)
    _path_panel(ax, sim, trace, 0, stroke=False)
    pose = np.array(trace.pose)[:, 0]
    moving = np.array(trace.moving)[:, 0]
    radius = sim.world.moving[0].radius_m
    ax.plot(moving[:, 0], moving[:, 1], "--", color="tab:red", lw=0.8, label="obstacle path")
    gap = np.hypot(*(pose[:, :2] - moving).T)
    closest = int(np.argmin(gap))
    every = round(0.5 / sim.dt_s)
    for i in range(max(closest - 4 * every, 0), min(closest + 4 * every, len(pose)), every):
        ax.add_patch(CirclePatch(tuple(moving[i]), radius, fill=False, color="tab:red", lw=0.8))
        ax.add_patch(
            CirclePatch(
                tuple(pose[i, :2]), float(sim.robots.radius_m[0]), fill=False, color="tab:blue", lw=0.8
            )
        )
        ax.annotate(
            f"{trace.tick[i] * sim.dt_s:.1f} s",
            moving[i],
            fontsize=7,
            color="tab:red",
            ha="left",
            va="bottom",
        )
    ax.set_ylim(min(pose[:, 1].min(), moving[:, 1].min(), 3.0) - 0.5, max(pose[:, 1].max(), 7.0) + 0.5)
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title(
        f"closest approach {gap[closest] - radius - float(sim.robots.radius_m[0]):.2f} m between the "
        "surfaces; circles every 0.5 s",
        fontsize=10,
    )
    fig.suptitle(
        "Figure 11: dodging a moving obstacle (r = 0.3 m, 0.8 m/s); the robot keeps the locally modified "
        "curve"
    )
    return _save(fig, out_dir, "figure11.png")


def figure_from_recording(recording: Path, out_dir: Path, robot: str | None = None) -> Path:
    """Figure 10b from a recording (``--record RUN.mcap``): a robot's actual wheel speeds against time,
    its references dotted, and its path."""
    from fingerdrive.errors import FormatError
    from fingerdrive.io.record import json_messages

    time_s: list[float] = []
    wheel: list[tuple[float, float]] = []
    ref: list[tuple[float, float]] = []
    xy: list[tuple[float, float]] = []
    chosen = robot
    for rec in json_messages(recording, "/fingerdrive/tick"):
        if chosen is None and rec["robots"]:
            chosen = rec["robots"][0]
        if chosen not in rec["robots"]:
            continue
        i = rec["robots"].index(chosen)
        time_s.append(rec["time_s"])
        wheel.append((rec["v_right_m_s"][i], rec["v_left_m_s"][i]))
        ref.append((rec["v_right_ref_m_s"][i], rec["v_left_ref_m_s"][i]))
        xy.append((rec["pose"][i][0], rec["pose"][i][1]))
    if not time_s:
        raise FormatError(f"{recording}: no ticks of robot {chosen!r} recorded")
    t, w, r, p = np.array(time_s), np.array(wheel), np.array(ref), np.array(xy)
    fig = Figure(figsize=(13, 5.2))
    ax_a, ax_b = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.2]})
    ax_a.plot(p[:, 0], p[:, 1], color="tab:blue", lw=1.2)
    ax_a.plot(p[:1, 0], p[:1, 1], "o", color="tab:blue", label="start")
    ax_a.set_aspect("equal")
    ax_a.grid(alpha=0.3)
    ax_a.set_xlabel("x (m)")
    ax_a.set_ylabel("y (m)")
    ax_a.legend(loc="best", fontsize=7)
    ax_a.set_title(f"(a) path of {chosen}", fontsize=10)
    ax_b.plot(t, r[:, 0], ":", lw=0.8, color="tab:blue", label="right reference")
    ax_b.plot(t, r[:, 1], ":", lw=0.8, color="tab:orange", label="left reference")
    ax_b.plot(t, w[:, 0], lw=0.9, color="tab:blue", label="right wheel")
    ax_b.plot(t, w[:, 1], lw=0.9, color="tab:orange", label="left wheel")
    ax_b.set_xlabel("time (s)")
    ax_b.set_ylabel("wheel speed (m/s)")
    ax_b.grid(alpha=0.3)
    ax_b.legend(loc="lower right", fontsize=8)
    ax_b.set_title("(b) wheel speeds, as Figure 10b", fontsize=10)
    fig.suptitle(f"{recording.name}: {chosen}, {t[-1] - t[0]:.1f} s recorded")
    return _save(fig, out_dir, f"{recording.stem}-{chosen}-wheels.png")


def write_all(out_dir: Path) -> list[Path]:
    """Every figure this version reproduces, as PNG files in ``out_dir``."""
    return [figure4(out_dir), figure9(out_dir), figure10(out_dir), figure11(out_dir)]
