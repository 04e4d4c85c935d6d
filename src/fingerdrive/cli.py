"""The ``fingerdrive`` command line.

Errors print one line on stderr and exit with status 1; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import io
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fingerdrive import __version__
from fingerdrive.errors import FingerdriveError, FormatError
from fingerdrive.server.scheduling import LOOP_PRIORITIES

if TYPE_CHECKING:
    from fingerdrive.io.record import Recorder
    from fingerdrive.io.scenario import Scenario
    from fingerdrive.ros2.bridge import Ros2Fleet
    from fingerdrive.server.session import Session
    from fingerdrive.sim.fleet import Simulator, StepResult

__all__ = ["main"]


def _workspace_arg(text: str) -> tuple[float, float, float, float]:
    try:
        x, y, w, h = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X_M,Y_M,WIDTH_M,HEIGHT_M, got {text!r}") from None
    return x, y, w, h


def _cmd_plan(args: argparse.Namespace) -> int:
    from fingerdrive.io.formats import load_json, parse_stroke, plan_to_json
    from fingerdrive.planning.mapping import Mapping, Workspace
    from fingerdrive.planning.plan import PlanParams, plan_stroke
    from fingerdrive.planning.stroke import OneEuro
    from fingerdrive.world.robot import preset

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
    if args.touch_filter:
        params = dataclasses.replace(params, touch_filter=OneEuro())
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
    from fingerdrive.io.scenario import load_scenario, resolve
    from fingerdrive.io.trace import Trace
    from fingerdrive.sim.realtime import run_realtime

    if args.out is None and args.record is None:
        raise FingerdriveError("say where the run goes: --out RUN.json, --record RUN.mcap, or both")
    scenario = load_scenario(args.scenario)
    if args.kinematic:
        scenario = scenario.with_mode("kinematic")
    sim = scenario.build(start_routes=False)
    recorder = _recorder(
        args.record, scenario, resolve(args.scenario), sim, "simulate", realtime=args.realtime
    )
    scenario.start_initial_routes(sim)
    trace = Trace(sim, every=args.every)

    def on_step(s: Simulator, result: StepResult) -> None:
        trace(s, result)
        if recorder is not None:
            recorder(s, result)

    try:
        if args.realtime:
            stats = run_realtime(sim, scenario.duration_s, on_step=on_step)
            timing = (
                f"; real time: {stats.deadline_misses} of {stats.ticks} ticks missed their deadline, "
                f"CPU {100 * stats.cpu_share:.1f} %"
            )
        else:
            scenario.run(sim, on_step=on_step)
            timing = ""
    finally:
        if recorder is not None:
            recorder.close()
    doc = trace.to_json(sim, scenario=scenario.name or Path(args.scenario).stem)
    if args.out is not None:
        Path(args.out).write_text(json.dumps(doc, separators=(",", ":")), "utf-8")
    summary = doc["summary"]
    goals = [
        f"{rid} {r['goal_reached_s']:.2f} s"
        for rid, r in summary["robots"].items()
        if r["goal_reached_s"] is not None
    ]
    print(
        f"{args.out or args.record}: {sim.time_s:.2f} s simulated ({sim.mode}), {len(sim.ids)} robot(s); "
        f"goals reached: {', '.join(goals) or 'none'}; collisions: {summary['collisions']}; "
        f"blocked: {summary['blocked']}{timing}"
    )
    return 0


def _recorder(
    path: str | None,
    scenario: Scenario | None,
    source: Path | None,
    sim: Simulator,
    command: str,
    *,
    realtime: bool = False,
) -> Recorder | None:
    if path is None:
        return None
    try:
        from fingerdrive.io.record import Recorder, scenario_metadata
    except ImportError as exc:
        raise FingerdriveError(
            f"--record needs the record extra (pip install 'fingerdrive[record]'): {exc}"
        ) from None
    meta: dict[str, object] = {"command": command, "argv": sys.argv[1:]}
    if scenario is not None:
        meta = scenario_metadata(scenario, source, sim, **meta)
    else:
        meta |= {"mode": sim.mode, "engine": sim.engine}
    return Recorder(path, metadata=meta, wall_clock=command != "simulate" or realtime).attach(sim)


def _recorder_for_session(path: str, scenario: Scenario, source: Path | None, sim: Simulator) -> Recorder:
    recorder = _recorder(path, scenario, source, sim, "serve")
    assert recorder is not None
    return recorder


def _cmd_replay(args: argparse.Namespace) -> int:
    from fingerdrive.io.record import replay

    report = replay(args.recording)
    verdict = "reproduces" if report.reproduces else "does NOT reproduce"
    where = (
        ""
        if report.first_divergent_tick is None
        else f"; first difference at tick {report.first_divergent_tick}"
    )
    print(
        f"{args.recording}: {verdict}: {report.ticks} of {report.recorded_ticks} recorded ticks re-run with "
        f"{report.inputs} inputs; largest difference {report.max_pose_error_m:.3g} m, "
        f"{report.max_heading_error_rad:.3g} rad{where}"
    )
    return 0 if report.reproduces else 3


def _cmd_recover(args: argparse.Namespace) -> int:
    from fingerdrive.io.record import recover

    source = Path(args.recording)
    stem = source.name.removesuffix(".mcap")
    target = Path(args.out) if args.out is not None else source.with_name(f"{stem}.recovered.mcap")
    r = recover(source, target, overwrite=args.force)
    if r.complete:
        state = "it was complete (closed in order): rewritten as it was"
    elif r.error is not None:
        state = f"it had no summary, and reading stopped early ({r.error}): {r.dropped_bytes} bytes dropped"
    elif r.truncated:
        state = (
            f"it had no summary, and its tail was truncated: the last {r.dropped_bytes} bytes, "
            "a record cut short, dropped"
        )
    else:
        state = "it had no summary (the recorder was killed); the tail was not truncated"
    print(
        f"{source}: recovered {r.messages} messages ({r.channels} channels, {r.schemas} schemas, "
        f"{r.metadata} metadata, {r.attachments} attachments) into {target}, with index and summary; "
        f"{state}" + (f"; {r.skipped} messages of undefined channels skipped" if r.skipped else "")
    )
    return 0


def _serve_session(args: argparse.Namespace) -> Session:
    """The session ``fingerdrive serve`` supervises, built in the loop's process: the ROS 2 link and
    the recording are made there, where they are used."""
    from fingerdrive.io.scenario import load_scenario, resolve
    from fingerdrive.server.session import Session

    ros2 = args.ros2 is not None or args.ros2_config is not None
    scenario = load_scenario(args.scenario or ("ros2_default" if ros2 else "serve_default"))
    if args.robots is not None:
        scenario = _with_robots(scenario, args.robots)
    link = _ros2_fleet(args) if ros2 else None
    source = None if ros2 else resolve(args.scenario or "serve_default")
    factory = None
    if args.record is not None:
        factory = functools.partial(_recorder_for_session, args.record, scenario, source)
    return Session(scenario, link, factory)


def _qr(text: str) -> str:
    """``text`` as a QR code drawn with block characters, for a phone's camera (segno, if installed)."""
    try:
        import segno
    except ImportError:
        return "  (pip install segno to see the link as a QR code here)\n"
    out = io.StringIO()
    segno.make(text, error="m").terminal(out=out, compact=True, border=2)
    return out.getvalue()


def _cmd_serve(args: argparse.Namespace) -> int:
    try:
        import uvicorn

        from fingerdrive.server.app import Server, describe, uvicorn_config
        from fingerdrive.server.loop import LoopProcess
    except ImportError as exc:
        raise FingerdriveError(
            f"serve needs the server extra (pip install 'fingerdrive[server]'): {exc}"
        ) from None
    import logging

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    server = Server(functools.partial(_serve_session, args), loop_priority=args.loop_priority)
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        logging.getLogger("fingerdrive.serve").warning(
            "binding to %s: anyone on this network who has the link can drive the robots, and the link "
            "travels unencrypted (http): use a network you trust, and stop the server when done",
            args.host,
        )
    loop = server.loop
    assert isinstance(loop, LoopProcess)
    try:
        loop.start()
        urls = describe(server, args.host, args.port)
        print(f"fingerdrive serve: {loop.headline}")
        print(f"  operator (can drive):  {urls['operator_url']}")
        print(f"  viewer (watch only):   {urls['viewer_url']}")
        for lan in urls["lan"]:
            print(f"  from a phone on this network, operator: {lan['operator_url']}")
            print(f"                                viewer:   {lan['viewer_url']}")
        if urls["lan"]:
            print(_qr(urls["lan"][0]["operator_url"]), end="")
            print("  (scan it with the phone's camera: the operator link above)")
        elif args.host in ("0.0.0.0", "::"):
            print("  (no network address found for this machine: use its address in place of 127.0.0.1)")
        sys.stdout.flush()
        uv = uvicorn.Server(uvicorn_config(server, args.host, args.port))
        # A server without its loop can command nothing: it stops, for whatever restarts it.
        loop.on_failure = lambda: setattr(uv, "should_exit", True)
        uv.run()
    finally:
        loop.close()
    if loop.failure is not None:
        raise FingerdriveError(loop.failure)
    return 0


def _ros2_fleet(args: argparse.Namespace) -> Ros2Fleet:
    try:
        from fingerdrive.ros2.bridge import Ros2Fleet, load_config, parse_robot_list
    except ImportError as exc:
        raise FingerdriveError(
            f"--ros2 needs the ros2 extra (pip install 'fingerdrive[ros2]'): {exc}"
        ) from None
    robots = load_config(args.ros2_config) if args.ros2_config else parse_robot_list(args.ros2)
    fleet = Ros2Fleet(robots)
    print(
        f"fingerdrive serve: waiting for odometry from {', '.join('/' + r.namespace for r in robots)}",
        flush=True,
    )
    fleet.wait_for_odometry(args.odom_wait_s)
    return fleet


def _pose_arg(text: str) -> tuple[float, float, float]:
    try:
        x, y, heading_deg = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X_M,Y_M,HEADING_DEG, got {text!r}") from None
    return x, y, math.radians(heading_deg)


def _run_node(step: Callable[[], None], dt_s: float, shutdown: Callable[[], None], name: str) -> None:
    """``step`` every ``dt_s`` until SIGINT or SIGTERM, then ``shutdown`` (which stops the robot)."""
    import signal

    from fingerdrive.sim.realtime import pace

    stopping = []

    def on_signal(signum: int, frame: object) -> None:
        stopping.append(signum)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        stats = pace(step, dt_s, should_stop=lambda: bool(stopping))
    finally:
        shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    print(
        f"fingerdrive {name}: stopped after {stats.ticks} ticks ({stats.wall_s:.1f} s), "
        f"{stats.deadline_misses} missed their deadline",
        flush=True,
    )


def _cmd_simbot(args: argparse.Namespace) -> int:
    from fingerdrive.ros2.dds import Node
    from fingerdrive.ros2.simbot import SimBot
    from fingerdrive.world.robot import preset

    world = None
    if args.scenario is not None:
        from fingerdrive.io.scenario import load_scenario

        world = load_scenario(args.scenario).world
    bot = SimBot(
        Node.create(), args.ns, preset(args.preset), args.pose, world=world, odom_rate_hz=args.odom_rate_hz
    )
    x, y, h = args.pose
    print(
        f"fingerdrive simbot: /{args.ns} at ({x:.2f}, {y:.2f}) m, {math.degrees(h):.0f}°: "
        f"obeys /{args.ns}/cmd_vel, publishes /{args.ns}/odom"
        + (f" and /{args.ns}/scan" if world is not None else ""),
        flush=True,
    )
    _run_node(bot.step, bot.dt_s, lambda: None, "simbot")
    return 0


def _cmd_follow(args: argparse.Namespace) -> int:
    from fingerdrive.ros2.dds import Node
    from fingerdrive.ros2.follower import Follower
    from fingerdrive.world.robot import preset

    kwargs: dict[str, Any] = {}
    if args.scenario is not None:
        from fingerdrive.io.scenario import load_scenario

        kwargs["world"] = load_scenario(args.scenario).world
    if args.extract_tolerance_m is not None:
        kwargs["extract_tolerance_m"] = args.extract_tolerance_m
    follower = Follower(
        Node.create(),
        args.ns,
        preset(args.preset),
        odom_in_map=args.odom_in_map,
        end_heading_from_path=not args.free_end_heading,
        use_scan=not args.no_scan,
        **kwargs,
    )
    follower.on_step = _recorder(args.record, None, None, follower.sim, "follow")
    printed = 0

    def step() -> None:
        nonlocal printed
        follower.step()
        for line in follower.log[printed:]:
            print(f"fingerdrive follow: /{args.ns}: {line}", flush=True)
        printed = len(follower.log)

    def shutdown() -> None:
        follower.shutdown()
        if follower.on_step is not None:
            follower.on_step.close()

    print(
        f"fingerdrive follow: /{args.ns}: waiting for /{args.ns}/odom and routes on /{args.ns}/route",
        flush=True,
    )
    _run_node(step, follower.dt_s, shutdown, "follow")
    return 0


def _with_robots(scenario: Scenario, n: int) -> Scenario:
    """The scenario with ``n`` idle Pioneer robots in a column on the left of the workspace."""
    import dataclasses

    from fingerdrive.io.scenario import RobotSpec
    from fingerdrive.world.robot import preset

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
        from fingerdrive.figures import write_all
    except ImportError as exc:
        raise FingerdriveError(f"figures need matplotlib (pip install 'fingerdrive[plots]'): {exc}") from None
    if args.from_recording is not None:
        from fingerdrive.figures import figure_from_recording

        print(figure_from_recording(Path(args.from_recording), Path(args.out), args.robot))
        return 0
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
        "--touch-filter",
        action="store_true",
        help="read the stroke through the 1€ filter (stroke.OneEuro) before planning: for a jittery sensor",
    )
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
    simulate.add_argument("--out", help="run JSON to write")
    simulate.add_argument("--record", metavar="RUN.mcap", help="record the run as MCAP (opens in Foxglove)")
    simulate.add_argument("--kinematic", action="store_true", help="apply wheel speeds directly (Figure 9)")
    simulate.add_argument("--realtime", action="store_true", help="pace the 200 Hz loop to the wall clock")
    simulate.add_argument("--every", type=int, default=1, help="record every N-th tick (default: all)")
    simulate.set_defaults(func=_cmd_simulate)

    serve = sub.add_parser("serve", help="the touch interface in the browser, on the simulated world")
    serve.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1: this machine only; 0.0.0.0: reachable from a phone on "
        "the same network, which prints the network link and its QR code)",
    )
    serve.add_argument("--port", type=int, default=8765)
    serve.add_argument(
        "--scenario",
        help="scenario file or shipped name (default: serve_default; with --ros2: ros2_default, its world)",
    )
    serve.add_argument("--robots", type=int, help="replace the scenario's robots by N idle Pioneer 2-DXE")
    serve.add_argument(
        "--ros2",
        metavar="NS[,NS...]",
        help="drive these ROS 2 robots (namespaces) over DDS instead of simulated ones",
    )
    serve.add_argument(
        "--ros2-config", metavar="TOML", help="ROS 2 robots with presets, odometry frames, trackers"
    )
    serve.add_argument("--record", metavar="RUN.mcap", help="record the session as MCAP (opens in Foxglove)")
    serve.add_argument(
        "--loop-priority",
        choices=LOOP_PRIORITIES,
        default="realtime",
        help="realtime: the 200 Hz thread at SCHED_FIFO 10 where the system allows it, else a short "
        "scheduler slice (default); slice: only the short slice (Linux 6.12+, no privilege); none",
    )
    serve.add_argument(
        "--odom-wait-s",
        type=float,
        default=30.0,
        help="how long to wait for the robots' odometry (default 30)",
    )
    serve.set_defaults(func=_cmd_serve)

    simbot = sub.add_parser(
        "simbot", help="a simulated Pioneer 2-DXE behind ROS 2 topics (cmd_vel in, odom out)"
    )
    simbot.add_argument("--ns", required=True, help="ROS namespace of the robot, e.g. robot1")
    simbot.add_argument("--pose", type=_pose_arg, default=(2.0, 2.0, 0.0), metavar="X,Y,HEADING_DEG")
    simbot.add_argument("--preset", default="pioneer-2dxe")
    simbot.add_argument("--scenario", help="world whose obstacles the simulated laser (/NS/scan) sees")
    simbot.add_argument("--odom-rate-hz", type=float, default=50.0)
    simbot.set_defaults(func=_cmd_simbot)

    follow = sub.add_parser("follow", help="the 200 Hz route follower on the robot: route in, cmd_vel out")
    follow.add_argument("--ns", required=True, help="ROS namespace of the robot, e.g. robot1")
    follow.add_argument("--preset", default="pioneer-2dxe")
    follow.add_argument(
        "--odom-in-map",
        type=_pose_arg,
        default=(0.0, 0.0, 0.0),
        metavar="X,Y,YAW_DEG",
        help="pose of the robot's odometry frame in the routes' map frame (default: the same frame)",
    )
    follow.add_argument(
        "--extract-tolerance-m",
        type=float,
        help="extract the route's waypoints with this linear tolerance (default: 0.01, which drops collinear "
        "ones; a planner's dense path: 0.1)",
    )
    follow.add_argument("--free-end-heading", action="store_true", help="ignore the last pose's orientation")
    follow.add_argument("--no-scan", action="store_true", help="do not use /NS/scan as obstacles")
    follow.add_argument("--scenario", help="known obstacles (a scenario's world), in map")
    follow.add_argument("--record", metavar="RUN.mcap", help="record what the follower did as MCAP")
    follow.set_defaults(func=_cmd_follow)

    rep = sub.add_parser("replay", help="re-run a simulation recording and say whether it reproduces")
    rep.add_argument("recording", help="RUN.mcap written by --record")
    rep.set_defaults(func=_cmd_replay)

    rec = sub.add_parser(
        "recover", help="rewrite a recording left by a killed process (no summary) as a complete MCAP"
    )
    rec.add_argument("recording", help="RUN.mcap, e.g. left by a process killed while recording")
    rec.add_argument("-o", "--out", metavar="OUT.mcap", help="file to write (default: RUN.recovered.mcap)")
    rec.add_argument("--force", action="store_true", help="replace OUT.mcap if it exists (never the input)")
    rec.set_defaults(func=_cmd_recover)

    fig = sub.add_parser("figures", help="reproduce the paper's figures as PNG")
    fig.add_argument("--out", default="figures", help="output folder (default: figures)")
    fig.add_argument(
        "--from",
        dest="from_recording",
        metavar="RUN.mcap",
        help="plot a recording's wheel speeds (Figure 10b)",
    )
    fig.add_argument("--robot", help="with --from: the robot to plot (default: the first)")
    fig.set_defaults(func=_cmd_figures)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        code: int = args.func(args)
        return code
    except KeyboardInterrupt:
        # Ctrl-C: what was running has shut down in order (uvicorn raises it again once it has).
        if args.debug:
            raise
        return 130
    except (FingerdriveError, OSError) as exc:
        if args.debug:
            raise
        print(f"fingerdrive {args.command}: error: {exc}", file=sys.stderr)
        return 1
