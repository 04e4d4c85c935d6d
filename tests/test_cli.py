import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest

from fingerdrive.cli import main
from fingerdrive.errors import FormatError
from fingerdrive.io.formats import parse_stroke, schema

EXAMPLE = Path(__file__).parents[1] / "examples" / "stroke_s_bend.json"


def test_example_stroke_follows_its_schema():
    jsonschema.validate(json.loads(EXAMPLE.read_text()), schema("stroke"))


def test_plan_writes_a_valid_plan(tmp_path, capsys):
    out = tmp_path / "plan.json"
    assert main(["plan", str(EXAMPLE), "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    jsonschema.validate(doc, schema("plan"))
    n = len(doc["profile"]["s_m"])
    assert all(len(v) == n for v in doc["profile"].values())
    assert len(doc["mapped_stroke_m"]) == len(json.loads(EXAMPLE.read_text())["samples"])
    assert doc["waypoint_sample_indices"][0] == -1  # the example carries a start pose
    assert "waypoints" in capsys.readouterr().out


def test_plan_to_stdout_with_options(capsys):
    args = [
        "plan",
        str(EXAMPLE),
        "--out",
        "-",
        "--mapping",
        "uniform",
        "--tolerance-m",
        "0.2",
        "--workspace",
        "0,0,20,10",
        "--start-pose",
        "1",
        "1",
        "90",
        "--end-heading-deg",
        "0",
    ]
    assert main(args) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["tolerance_m"] == 0.2 and doc["mapping"] == "uniform"


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("{not json", "not valid JSON"),
        ('{"pad": {"width": 1, "height": 1}}', "missing field(s): samples"),
        ('{"pad": {"width": 1, "height": 1}, "samples": [], "extra": 1}', "unknown field(s): extra"),
        ('{"pad": {"width": 0, "height": 1}, "samples": [[0, 0, 0]]}', "pad.width must be > 0"),
        ('{"pad": {"width": 1, "height": 1}, "samples": [[0, 0, 1], [1, 1, 0]]}', "must not decrease"),
        ('{"pad": {"width": 1, "height": 1}, "samples": [[0.5, 0.5, 0]]}', "no extent"),
        (
            '{"pad": {"width": 1, "height": 1}, "samples": [[0, 0, 0], [1, 1]]}',
            "samples[1] must be [u, v, t_s]",
        ),
    ],
)
def test_bad_files_give_one_line_errors(tmp_path, capsys, content, message):
    f = tmp_path / "s.json"
    f.write_text(content)
    assert main(["plan", str(f), "--out", str(tmp_path / "p.json")]) == 1
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_unknown_preset_and_missing_file(capsys):
    assert main(["plan", str(EXAMPLE), "--out", "-", "--preset", "roomba"]) == 1
    assert "known presets: pioneer-2dxe" in capsys.readouterr().err
    assert main(["plan", "/nonexistent.json", "--out", "-"]) == 1


def test_debug_shows_the_traceback(tmp_path):
    with pytest.raises(FormatError):
        main(["--debug", "plan", "/nonexistent.json", "--out", "-"])


def test_figures_and_module_entry_point(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "fingerdrive", "figures", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    png = tmp_path / "figure4.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_parse_stroke_reads_workspace_and_pose():
    doc = parse_stroke(json.loads(EXAMPLE.read_text()))
    assert doc.workspace.width_m == 15.0 and doc.start_pose == (1.2, 2.0, 0.0)


def test_core_does_not_import_heavy_edges():
    code = (
        "import fingerdrive.planning.plan, fingerdrive.io.formats, fingerdrive.cli, fingerdrive.sim.fleet, fingerdrive.io.record, sys; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in "
        "{'matplotlib','starlette','cyclonedds','mcap','foxglove','google'}))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]"


SMALL_SCENARIO = {
    "workspace": {"x_m": 0, "y_m": 0, "width_m": 15, "height_m": 10},
    "duration_s": 2.0,
    "obstacles": {"moving": [{"radius_m": 0.3, "start_m": [12, 1], "velocity_m_s": [0, 0.5]}]},
    "robots": [{"id": "r", "start_pose": [2, 5, 0], "route": {"waypoints_m": [[2, 5], [6, 5.5]]}}],
}


@pytest.mark.parametrize("extra", [[], ["--kinematic"], ["--every", "5"]])
def test_simulate_writes_the_run(tmp_path, capsys, extra):
    scenario = tmp_path / "s.json"
    scenario.write_text(json.dumps(SMALL_SCENARIO))
    out = tmp_path / "run.json"
    assert main(["simulate", str(scenario), "--out", str(out), *extra]) == 0
    doc = json.loads(out.read_text())
    rows = doc["rows"]
    every = 5 if extra[-1:] == ["5"] else 1
    assert len(rows["tick"]) == 400 // every + 1
    assert {len(rows[k]) for k in rows} == {len(rows["tick"])}
    assert doc["mode"] == ("kinematic" if extra == ["--kinematic"] else "dynamic")
    assert len(rows["control_points_m"][-1][0]) == 4
    assert doc["events"][0]["kind"] == "route"
    assert doc["summary"]["collisions"] == 0
    assert len(doc["obstacles"]["moving_positions_m"]) == len(rows["tick"])
    assert "simulated" in capsys.readouterr().out


def test_simulate_realtime_reports_deadline_misses(tmp_path, capsys):
    scenario = tmp_path / "s.json"
    scenario.write_text(json.dumps({**SMALL_SCENARIO, "duration_s": 0.2}))
    assert main(["simulate", str(scenario), "--out", str(tmp_path / "run.json"), "--realtime"]) == 0
    assert "missed their deadline" in capsys.readouterr().out


def test_simulate_errors_are_one_line(tmp_path):
    scenario = tmp_path / "s.json"
    scenario.write_text(json.dumps({**SMALL_SCENARIO, "duration_s": -1}))
    proc = subprocess.run(
        [sys.executable, "-m", "fingerdrive", "simulate", str(scenario), "--out", str(tmp_path / "r.json")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 1
    assert proc.stderr.strip().count("\n") == 0 and "duration_s" in proc.stderr


def test_figures_9_to_11_are_drawn_from_scenario_runs(tmp_path):
    import dataclasses

    from fingerdrive import figures
    from fingerdrive.io.scenario import load_scenario
    from fingerdrive.io.trace import Trace

    for name, draw in (
        ("fig9_kinematic", figures.figure9),
        ("fig10_dynamic", figures.figure10),
        ("fig11_moving_obstacle", figures.figure11),
    ):
        sc = dataclasses.replace(load_scenario(name), duration_s=2.5)
        sim = sc.build()
        trace = Trace(sim)
        sc.run(sim, on_step=trace)
        path = draw(tmp_path, (sim, trace))
        assert path.stat().st_size > 20_000


def test_plan_reads_the_stroke_through_the_one_euro_filter_when_asked(capsys):
    docs = []
    for extra in (["--touch-filter"], []):
        assert main(["plan", str(EXAMPLE), "--out", "-", *extra]) == 0
        docs.append(json.loads(capsys.readouterr().out.splitlines()[0]))
    filtered, raw = (doc["mapped_stroke_m"] for doc in docs)
    samples = json.loads(EXAMPLE.read_text())["samples"]
    assert len(filtered) == len(raw) == len(samples)
    assert filtered[-1] == raw[-1] and filtered[1:-1] != raw[1:-1]  # the lift point is the goal
