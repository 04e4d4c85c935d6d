"""The ``fingerdrive`` command line.

Errors print one line on stderr and exit with status 1; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from . import __version__
from .errors import FingerdriveError, FormatError

if TYPE_CHECKING:
    from .scenario import Scenario

__all__ = ["main"]


def _workspace_arg(text: str) -> tuple[float, float, float, float]:
    try:
        x, y, w, h = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X_M,Y_M,WIDTH_M,HEIGHT_M, got {text!r}") from None
    return x, y, w, h


def _cmd_plan(args: argparse.Namespace) -> int:
    from .formats import load_json, parse_stroke, plan_to_json
    from .mapping import Mapping, Workspace
    from .plan import PlanParams, plan_stroke
    from .robot import preset

    robot = preset(args.preset)
    doc = parse_stroke(load_json(args.stroke))
    if args.workspace is not None:
        x, y, w, h = args.workspace
        workspace = Workspace(x_m=x, y_m=y, width_m=w, height_m=h)
    else:
        workspace = doc.workspace or Workspace()
    start_pose = doc.start_pose
    if args.start_pose is not None:
        x, y, heading_deg = args.start_pose
        start_pose = (x, y, math.radians(heading_deg))
    if args.mapping == "topological":
        if args.grid is None:
            raise FormatError("--mapping topological needs --grid GRID.json (docs/formats.md § Grid)")
        grid = load_json(args.grid)
        if not isinstance(grid, dict) or set(grid) != {"grid_u", "grid_v", "grid_m"}:
            raise FormatError(f"{args.grid} must be an object with exactly grid_u, grid_v and grid_m")
        mapping = Mapping(workspace=workspace, pad_aspect=doc.stroke.pad.aspect, mode="topological", **grid)
    else:
        mapping = Mapping(workspace=workspace, pad_aspect=doc.stroke.pad.aspect, mode=args.mapping)
    params = PlanParams(
        tolerance_m=args.tolerance_m,
        sleeve_mode=args.sleeve_mode,
        end_heading_rad=None if args.end_heading_deg is None else math.radians(args.end_heading_deg),
    )
    plan = plan_stroke(doc.stroke, mapping, robot, params, start_pose=start_pose)
    out = plan_to_json(plan, robot=robot.name, mapping=mapping.mode)
    text = json.dumps(out, separators=(",", ":"))
    if args.out == "-":
        sys.stdout.write(text + "\n")
    else:
        Path(args.out).write_text(text, "utf-8")
        print(
            f"{args.out}: {len(plan.waypoints_m)} waypoints from {len(doc.stroke)} samples, "
            f"{plan.length_m:.2f} m, {plan.profile.duration_s:.1f} s at up to "
            f"{plan.profile.speed_m_s.max():.2f} m/s (tolerance {plan.tolerance_m:.3f} m)"
        )
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .scenario import load_scenario
    from .sim import run_realtime
    from .trace import Trace

    scenario = load_scenario(args.scenario)
    if args.kinematic:
        scenario = scenario.with_mode("kinematic")
    sim = scenario.build()
    trace = Trace(sim, every=args.every)
    if args.realtime:
        stats = run_realtime(sim, scenario.duration_s, on_step=trace)
        timing = (
            f"; real time: {stats.deadline_misses} of {stats.ticks} ticks missed their deadline, "
            f"CPU {100 * stats.cpu_share:.1f} %"
        )
    else:
        scenario.run(sim, on_step=trace)
        timing = ""
    doc = trace.to_json(sim, scenario=scenario.name or Path(args.scenario).stem)
    Path(args.out).write_text(json.dumps(doc, separators=(",", ":")), "utf-8")
    summary = doc["summary"]
    goals = [
        f"{rid} {r['goal_reached_s']:.2f} s"
        for rid, r in summary["robots"].items()
        if r["goal_reached_s"] is not None
    ]
    print(
        f"{args.out}: {sim.time_s:.2f} s simulated ({sim.mode}), {len(sim.ids)} robot(s); "
        f"goals reached: {', '.join(goals) or 'none'}; collisions: {summary['collisions']}; "
        f"blocked: {summary['blocked']}{timing}"
    )
    return 0


def _cmd_serve(args: argparse.Namespace) -> int:
    try:
        import uvicorn

        from .server.app import Server, create_app, describe
        from .server.session import Session, headline
    except ImportError as exc:
        raise FingerdriveError(
            f"serve needs the server extra (pip install 'fingerdrive[server]'): {exc}"
        ) from None
    import logging

    from .scenario import load_scenario

    scenario = load_scenario(args.scenario)
    if args.robots is not None:
        scenario = _with_robots(scenario, args.robots)
    session = Session(scenario)
    server = Server(session)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        logging.getLogger("fingerdrive.serve").warning(
            "binding to %s: anyone who can reach this address and has the link can drive the robots",
            args.host,
        )
    urls = describe(server, args.host, args.port)
    print(f"fingerdrive serve: {headline(session)}")
    print(f"  operator (can drive):  {urls['operator_url']}")
    print(f"  viewer (watch only):   {urls['viewer_url']}", flush=True)
    uvicorn.run(create_app(server), host=args.host, port=args.port, log_level="warning", ws_max_size=300_000)
    return 0


def _with_robots(scenario: Scenario, n: int) -> Scenario:
    """The scenario with ``n`` idle Pioneer robots in a column on the left of the workspace."""
    import dataclasses

    from .robot import preset
    from .scenario import RobotSpec

    if n < 1:
        raise FingerdriveError(f"--robots must be at least 1, got {n}")
    ws = scenario.world.workspace
    gap = ws.height_m / n
    robots = [
        RobotSpec(f"r{i + 1}", preset("pioneer-2dxe"), (ws.x_m + 1.0, ws.y_m + gap * (i + 0.5), 0.0))
        for i in range(n)
    ]
    return dataclasses.replace(scenario, robots=robots)


def _cmd_figures(args: argparse.Namespace) -> int:
    try:
        from .figures import write_all
    except ImportError as exc:
        raise FingerdriveError(f"figures need matplotlib (pip install 'fingerdrive[plots]'): {exc}") from None
    for path in write_all(Path(args.out)):
        print(path)
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fingerdrive",
        description="Drive mobile robots by drawing routes with a finger (Hwang, Arkin & Kwon, IROS 2003).",
    )
    p.add_argument("--version", action="version", version=f"fingerdrive {__version__}")
    p.add_argument("--debug", action="store_true", help="show tracebacks instead of one-line errors")
    sub = p.add_subparsers(dest="command", required=True)

    plan = sub.add_parser(
        "plan", help="turn a stroke file into a plan: waypoints, Bezier path, speed profile"
    )
    plan.add_argument("stroke", help="stroke JSON (docs/formats.md)")
    plan.add_argument("--out", required=True, help="plan JSON to write, or - for stdout")
    plan.add_argument("--preset", default="pioneer-2dxe", help="robot preset (default: pioneer-2dxe)")
    plan.add_argument(
        "--workspace",
        type=_workspace_arg,
        metavar="X,Y,W,H",
        help="workspace rectangle in metres (default: file's, else 0,0,15,10)",
    )
    plan.add_argument("--mapping", choices=["stretch", "uniform", "topological"], default="stretch")
    plan.add_argument("--grid", help="grid JSON for --mapping topological")
    plan.add_argument(
        "--tolerance-m",
        type=float,
        help="linear tolerance in workspace metres (default: 1/40 of the pad width, mapped)",
    )
    plan.add_argument("--sleeve-mode", choices=["all_interior", "last_only"], default="all_interior")
    plan.add_argument(
        "--start-pose",
        type=float,
        nargs=3,
        metavar=("X_M", "Y_M", "HEADING_DEG"),
        help="robot pose (default: file's, else none)",
    )
    plan.add_argument("--end-heading-deg", type=float, help="heading required at the end of the route")
    plan.set_defaults(func=_cmd_plan)

    simulate = sub.add_parser("simulate", help="run a scenario file and write the trace")
    simulate.add_argument(
        "scenario", help="scenario JSON (docs/formats.md), or the name of a shipped one (e.g. fig9_kinematic)"
    )
    simulate.add_argument("--out", required=True, help="run JSON to write")
    simulate.add_argument("--kinematic", action="store_true", help="apply wheel speeds directly (Figure 9)")
    simulate.add_argument("--realtime", action="store_true", help="pace the 200 Hz loop to the wall clock")
    simulate.add_argument("--every", type=int, default=1, help="record every N-th tick (default: all)")
    simulate.set_defaults(func=_cmd_simulate)

    serve = sub.add_parser("serve", help="the touch interface in the browser, on the simulated world")
    serve.add_argument(
        "--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)"
    )
    serve.add_argument("--port", type=int, default=8765)
    serve.add_argument(
        "--scenario", default="serve_default", help="scenario file or shipped name (default: serve_default)"
    )
    serve.add_argument("--robots", type=int, help="replace the scenario's robots by N idle Pioneer 2-DXE")
    serve.set_defaults(func=_cmd_serve)

    fig = sub.add_parser("figures", help="reproduce the paper's figures as PNG")
    fig.add_argument("--out", default="figures", help="output folder (default: figures)")
    fig.set_defaults(func=_cmd_figures)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        code: int = args.func(args)
        return code
    except (FingerdriveError, OSError) as exc:
        if args.debug:
            raise
        print(f"fingerdrive {args.command}: error: {exc}", file=sys.stderr)
        return 1
