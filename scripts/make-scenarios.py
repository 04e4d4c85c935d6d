"""Regenerate the shipped scenarios and map (src/fingerdrive/data/scenarios, src/fingerdrive/data/maps).

Run from the repository root: ``.venv/bin/python scripts/make-scenarios.py``. The output is committed;
this script documents how it was made (spec §10 "Reproduction scenarios") and makes it reproducible.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from fingerdrive import synthetic
from fingerdrive.io.scenario import parse_scenario
from fingerdrive.planning.mapping import Mapping, Workspace
from fingerdrive.planning.plan import PlanParams, plan_stroke
from fingerdrive.world.robot import preset

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "src" / "fingerdrive" / "data" / "scenarios"
MAPS = ROOT / "src" / "fingerdrive" / "data" / "maps"
WS = Workspace(x_m=0.0, y_m=0.0, width_m=15.0, height_m=10.0)
WS_DOC = {"x_m": 0.0, "y_m": 0.0, "width_m": 15.0, "height_m": 10.0}
# The dynamic runs use the softened reading of eq. (8) and the closed-form centrifugal bound: with the
# literal 5 ms and the three-point radius, heading lag under dynamics collapses the speed (bench/README.md).
DYNAMIC_TRACKER = {"centrifugal": "closed_form", "heading_time_s": 0.05}
DYNAMIC_TRACKING_DOC = DYNAMIC_TRACKER


def arc(center: tuple[float, float], radius: float, a0: float, a1: float, n: int = 60) -> np.ndarray:
    a = np.linspace(a0, a1, n)
    return np.column_stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)])


def line(p0: tuple[float, float], p1: tuple[float, float], n: int = 30) -> np.ndarray:
    s = np.linspace(0.0, 1.0, n)[:, None]
    return np.asarray(p0) * (1 - s) + np.asarray(p1) * s


def stroke_doc(route_m: np.ndarray, rng: np.random.Generator, n_samples: int) -> dict:
    """A finger stroke on the paper's pad tracing ``route_m`` (jitter 0.3 mm, 120 Hz)."""
    frac = (route_m - [WS.x_m, WS.y_m]) / [WS.width_m, WS.height_m]
    shape = [(float(u), float(v)) for u, v in frac[:: max(1, len(frac) // 120)]] + [tuple(frac[-1])]
    stroke = synthetic.finger_stroke(rng, shape=shape, n_samples=n_samples, jitter_pad=0.0003)
    return {
        "pad": {"width": stroke.pad.width, "height": stroke.pad.height, "y_down": stroke.pad.y_down},
        "samples": [[round(u, 6), round(v, 6), round(t, 5)] for u, v, t in stroke.samples.tolist()],
    }


def on_path(
    doc: dict, pose: tuple[float, float, float], fractions: list[float], robot: str
) -> list[list[float]]:
    """Points at the given fractions of arc length along the path planned for ``doc``."""
    from fingerdrive.io.formats import parse_stroke

    stroke = parse_stroke(doc).stroke
    plan = plan_stroke(
        stroke, Mapping(workspace=WS, pad_aspect=1.5), preset(robot), PlanParams(), start_pose=pose
    )
    prof = plan.profile
    from fingerdrive.planning.bezier import evaluate

    out = []
    for f in fractions:
        i = int(np.searchsorted(prof.s_m, f * prof.s_m[-1]))
        out.append([round(v, 3) for v in evaluate(plan.segments_m, prof.segment[i], prof.t[i]).tolist()])
    return out


def write(name: str, doc: dict) -> None:
    parse_scenario(doc, base_dir=OUT)  # refuse to ship a scenario that does not load
    (OUT / f"{name}.json").write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    print("wrote", OUT / f"{name}.json")


def fig9(rng: np.random.Generator) -> None:
    pose = (1.5, 2.0, 0.0)
    route = np.vstack(
        [
            line((1.5, 2.0), (5.0, 2.0)),
            arc((5.0, 3.5), 1.5, -math.pi / 2, 1.5 * math.pi, 120),  # the loop, radius 1.5 m
            line((5.0, 2.0), (8.5, 2.0)),
            arc((8.5, 2.8), 0.8, -math.pi / 2, 0.0),  # S-bend of radius 0.8 m
            line((9.3, 2.8), (9.3, 5.2)),
            arc((10.1, 5.2), 0.8, math.pi, math.pi / 2, 40),
            line((10.1, 6.0), (13.5, 6.0)),
        ]
    )
    doc = stroke_doc(route, rng, 900)
    obstacles = on_path(doc, pose, [0.60, 0.88], "pioneer-2dxe-fig9")
    write(
        "fig9_kinematic",
        {
            "format_version": 1,
            "name": "Figure 9: idealised kinematic run",
            "description": "Straight run, a loop of radius 1.5 m, an S-bend of radius 0.8 m; two static "
            "circles (r = 0.4 m) placed on the planned path. Vmax = 3 m/s, a_max = 3 m/s^2, wheel speeds "
            "applied directly.",
            "workspace": WS_DOC,
            "mode": "kinematic",
            "duration_s": 25.0,
            "obstacles": {"circles": [{"center_m": c, "radius_m": 0.4} for c in obstacles]},
            "robots": [
                {
                    "id": "pioneer",
                    "preset": "pioneer-2dxe-fig9",
                    "start_pose": list(pose),
                    "route": {"stroke": doc},
                }
            ],
        },
    )


def fig10(rng: np.random.Generator) -> None:
    pose = (1.5, 8.0, 0.0)
    route = np.vstack(
        [
            line((1.5, 8.0), (6.0, 8.0)),
            arc((6.0, 6.5), 1.5, math.pi / 2, -math.pi / 2, 60),
            line((6.0, 5.0), (3.5, 5.0)),
            arc((3.5, 3.5), 1.5, math.pi / 2, 1.5 * math.pi, 60),
            line((3.5, 2.0), (12.0, 2.0)),
            arc((12.0, 4.0), 2.0, -math.pi / 2, 0.0, 40),
            line((14.0, 4.0), (14.0, 8.0)),
        ]
    )
    doc = stroke_doc(route, rng, 1100)
    obstacles = on_path(doc, pose, [0.70], "pioneer-2dxe")
    write(
        "fig10_dynamic",
        {
            "format_version": 1,
            "name": "Figure 10: realistic run",
            "description": "A finger route with two U-turns, full Table I dynamics with the torque-bounded "
            "PD, Vmax = 1.6 m/s, one static circle (r = 0.4 m) on the planned path.",
            "workspace": WS_DOC,
            "mode": "dynamic",
            "duration_s": 40.0,
            "tracker": DYNAMIC_TRACKER,
            "obstacles": {"circles": [{"center_m": c, "radius_m": 0.4} for c in obstacles]},
            "robots": [
                {
                    "id": "pioneer",
                    "preset": "pioneer-2dxe",
                    "start_pose": list(pose),
                    "route": {"stroke": doc},
                }
            ],
        },
    )


def time_at_x(doc: dict, x: float) -> float:
    """When the robot of the Figure 11 scenario, without the obstacle, reaches ``x``."""
    sc = parse_scenario(doc, base_dir=OUT)
    sim = sc.build()
    while sim.plant.x_m[0] < x and sim.time_s < sc.duration_s:
        sim.step()
    return sim.time_s


def fig11() -> None:
    base = {
        "format_version": 1,
        "name": "Figure 11: moving obstacle",
        "description": "A gently curved path; an obstacle (r = 0.3 m) crosses it perpendicularly at 0.8 m/s, "
        "timed to meet the robot, so a collision is predicted 2 s ahead; the robot dodges and keeps the "
        "locally modified curve.",
        "workspace": WS_DOC,
        "mode": "dynamic",
        "duration_s": 14.0,
        "tracker": DYNAMIC_TRACKER,
        "robots": [
            {
                "id": "pioneer",
                "preset": "pioneer-2dxe",
                "start_pose": [1.5, 5.0, 0.0],
                "route": {"waypoints_m": [[1.5, 5.0], [5.0, 5.3], [9.0, 5.3], [13.5, 5.0]]},
            }
        ],
    }
    meet = time_at_x(base, 7.5)
    speed = 0.8
    doc = dict(base)
    doc["obstacles"] = {
        "moving": [
            {"radius_m": 0.3, "start_m": [7.5, round(5.3 - speed * meet, 3)], "velocity_m_s": [0.0, speed]}
        ]
    }
    write("fig11_moving_obstacle", doc)


def crossing() -> None:
    robots = [
        ("north", (7.5, 9.0, -math.pi / 2), [[7.5, 9.0], [7.4, 5.0], [7.5, 1.0]]),
        ("east", (1.0, 5.0, 0.0), [[1.0, 5.0], [7.5, 5.1], [14.0, 5.0]]),
        ("south_west", (2.0, 1.5, math.pi / 4), [[2.0, 1.5], [7.5, 5.0], [12.5, 8.5]]),
        ("west", (14.0, 3.0, math.pi), [[14.0, 3.0], [7.5, 4.8], [1.5, 7.5]]),
    ]
    write(
        "crossing_robots",
        {
            "format_version": 1,
            "name": "Four robots crossing at the centre",
            "description": "Routes that all cross near (7.5, 5) m; each robot is a moving obstacle for "
            "the others.",
            "workspace": WS_DOC,
            "mode": "dynamic",
            "duration_s": 25.0,
            "tracker": DYNAMIC_TRACKER,
            "robots": [
                {
                    "id": rid,
                    "preset": "pioneer-2dxe",
                    "start_pose": [round(v, 4) for v in pose],
                    "route": {"waypoints_m": wp},
                }
                for rid, pose, wp in robots
            ],
        },
    )


def goal_in_obstacle() -> None:
    write(
        "goal_in_obstacle",
        {
            "format_version": 1,
            "name": "Goal inside an obstacle",
            "description": "The route ends inside a static circle: the robot must stop safely, report it "
            "blocked, and not collide.",
            "workspace": WS_DOC,
            "mode": "dynamic",
            "duration_s": 20.0,
            "tracker": DYNAMIC_TRACKER,
            "obstacles": {"circles": [{"center_m": [11.0, 5.0], "radius_m": 1.0}]},
            "robots": [
                {
                    "id": "pioneer",
                    "preset": "pioneer-2dxe",
                    "start_pose": [2.0, 5.0, 0.0],
                    "route": {"waypoints_m": [[2.0, 5.0], [6.0, 5.5], [11.0, 5.0]]},
                }
            ],
        },
    )


def patrol() -> None:
    write(
        "patrol_and_crossing",
        {
            "format_version": 1,
            "name": "Looping patrol, a head-on walker and a static block",
            "description": "A moving obstacle patrolling a loop across the route, another walking "
            "head-on along it, and a polygon block; dodge and avoid together.",
            "workspace": WS_DOC,
            "mode": "dynamic",
            "duration_s": 30.0,
            "tracker": DYNAMIC_TRACKER,
            "obstacles": {
                "polygons": [{"vertices_m": [[9.0, 4.2], [10.0, 4.2], [10.0, 5.0], [9.0, 5.0]]}],
                "moving": [
                    {"radius_m": 0.3, "waypoints_m": [[5.0, 2.0], [5.0, 8.0]], "speed_m_s": 0.6},
                    {"radius_m": 0.3, "start_m": [14.5, 6.2], "velocity_m_s": [-0.5, 0.0]},
                ],
            },
            "robots": [
                {
                    "id": "pioneer",
                    "preset": "pioneer-2dxe",
                    "start_pose": [1.5, 5.5, 0.0],
                    "route": {"waypoints_m": [[1.5, 5.5], [7.0, 5.8], [13.5, 6.0]]},
                }
            ],
        },
    )


def warehouse_map() -> None:
    """A 12 x 8 m map at 5 cm with outer walls and three shelves, saved as map_server would."""
    res = 0.05
    rows, cols = 160, 240
    img = np.full((rows, cols), 254, dtype=np.uint8)  # free
    img[:3, :] = img[-3:, :] = 0
    img[:, :3] = img[:, -3:] = 0
    for c0 in (60, 120, 180):  # shelves 0.5 m wide, from y = 2 m to y = 5.5 m
        img[rows - int(5.5 / res) : rows - int(2.0 / res), c0 : c0 + 10] = 0
    img[10:20, 200:230] = 205  # an unknown patch the SLAM run never saw
    MAPS.mkdir(parents=True, exist_ok=True)
    header = f"P5\n# fingerdrive example map\n{cols} {rows}\n255\n".encode()
    (MAPS / "warehouse.pgm").write_bytes(header + img.tobytes())
    (MAPS / "warehouse.yaml").write_text(
        "image: warehouse.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n",
        encoding="utf-8",
    )
    write(
        "warehouse_map",
        {
            "format_version": 1,
            "name": "Warehouse occupancy map",
            "description": "A map_server map (YAML + PGM) as the workspace and its static obstacles; a robot "
            "weaves between the shelves.",
            "map": "../maps/warehouse.yaml",
            "mode": "dynamic",
            "duration_s": 35.0,
            "tracker": DYNAMIC_TRACKER,
            "robots": [
                {
                    "id": "pioneer",
                    "preset": "pioneer-2dxe",
                    "start_pose": [1.5, 1.2, 0.0],
                    "route": {
                        "waypoints_m": [
                            [1.5, 1.2],
                            [4.5, 1.2],
                            [4.5, 6.6],
                            [7.5, 6.6],
                            [7.5, 1.2],
                            [10.5, 1.2],
                            [10.5, 6.5],
                        ]
                    },
                }
            ],
        },
    )


# The static obstacles of the world `fingerdrive serve` shows, with simulated robots or real ones.
SERVE_STATIC_OBSTACLES = {
    "circles": [{"center_m": [6.0, 6.5], "radius_m": 0.5}, {"center_m": [10.5, 3.0], "radius_m": 0.4}],
    "polygons": [{"vertices_m": [[8.0, 7.5], [9.5, 7.5], [9.5, 8.2], [8.0, 8.2]]}],
}


def serve_default() -> None:
    write(
        "serve_default",
        {
            "format_version": 1,
            "name": "fingerdrive serve: three robots waiting for routes",
            "description": "The world `fingerdrive serve` starts with: three Pioneer 2-DXE at rest, two static "
            "circles, a block and two walkers on loops. Draw a route from a robot to send it.",
            "workspace": WS_DOC,
            "mode": "dynamic",
            "duration_s": 3600.0,
            "tracker": DYNAMIC_TRACKING_DOC,
            "obstacles": {
                **SERVE_STATIC_OBSTACLES,
                "moving": [
                    {"radius_m": 0.3, "waypoints_m": [[4.0, 2.0], [4.0, 8.0]], "speed_m_s": 0.5},
                    {
                        "radius_m": 0.3,
                        "waypoints_m": [[11.0, 5.0], [13.5, 7.5], [13.5, 5.0]],
                        "speed_m_s": 0.4,
                    },
                ],
            },
            "robots": [
                {"id": "r1", "preset": "pioneer-2dxe", "start_pose": [1.5, 2.0, 0.0]},
                {"id": "r2", "preset": "pioneer-2dxe", "start_pose": [1.5, 5.0, 0.0]},
                {"id": "r3", "preset": "pioneer-2dxe", "start_pose": [1.5, 8.0, 0.0]},
            ],
        },
    )


def ros2_default() -> None:
    write(
        "ros2_default",
        {
            "format_version": 1,
            "name": "fingerdrive serve --ros2: the world of real robots",
            "description": "The map `fingerdrive serve --ros2` supervises real (or DDS-simulated) robots in: the "
            "15 x 10 m workspace and static obstacles of serve_default, no simulated walkers. The robot listed "
            "here is only the file format's placeholder: --ros2 replaces it by the robots named there, at the "
            "poses their odometry reports.",
            "workspace": WS_DOC,
            "mode": "dynamic",
            "duration_s": 3600.0,
            "tracker": DYNAMIC_TRACKING_DOC,
            "obstacles": {
                **SERVE_STATIC_OBSTACLES,
            },
            "robots": [{"id": "placeholder", "preset": "pioneer-2dxe", "start_pose": [1.5, 2.0, 0.0]}],
        },
    )


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(2003)
    fig9(rng)
    fig10(rng)
    fig11()
    crossing()
    goal_in_obstacle()
    patrol()
    warehouse_map()
    serve_default()
    ros2_default()


if __name__ == "__main__":
    main()
