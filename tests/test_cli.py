import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest

from fingerdrive.cli import main
from fingerdrive.errors import FormatError
from fingerdrive.formats import parse_stroke, schema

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
    code = "import fingerdrive.plan, fingerdrive.formats, fingerdrive.cli, sys; print(sorted(m for m in sys.modules if m.split('.')[0] in {'matplotlib','starlette','cyclonedds','mcap'}))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]"
