import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader
from mcap.writer import Writer

from fingerdrive.cli import main
from fingerdrive.errors import FormatError
from fingerdrive.protocol import decode
from fingerdrive.record import (
    Recorder,
    json_messages,
    read_messages,
    read_metadata,
    replay,
    scenario_metadata,
)
from fingerdrive.scenario import load_scenario, resolve
from fingerdrive.server.session import Session

SCENARIO = {
    "workspace": {"x_m": 0, "y_m": 0, "width_m": 15, "height_m": 10},
    "duration_s": 6.0,
    "seed": 3,
    "position_noise_m": 0.002,
    "obstacles": {
        "circles": [{"center_m": [5, 5.3], "radius_m": 0.4}],
        "moving": [{"radius_m": 0.3, "start_m": [7, 1], "velocity_m_s": [0, 0.6]}],
    },
    "robots": [
        {"id": "a", "start_pose": [2, 5, 0], "route": {"waypoints_m": [[2, 5], [8, 5.5]]}},
        {"id": "b", "start_pose": [2, 2, 0], "route": {"waypoints_m": [[2, 2], [6, 3]], "start_s": 1.0}},
    ],
}

CHANNELS = {
    "/tf": "foxglove.FrameTransforms",
    "/robots/a/pose": "foxglove.PoseInFrame",
    "/robots/b/pose": "foxglove.PoseInFrame",
    "/scene": "foxglove.SceneUpdate",
    "/fingerdrive/tick": "fingerdrive.Tick",
    "/fingerdrive/input": "fingerdrive.Input",
    "/fingerdrive/event": "fingerdrive.Event",
}


@pytest.fixture
def recording(tmp_path):
    scenario = tmp_path / "s.json"
    scenario.write_text(json.dumps(SCENARIO))
    rec = tmp_path / "run.mcap"
    assert main(["simulate", str(scenario), "--record", str(rec)]) == 0
    return rec


def _decoder(schema):
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def test_a_recording_has_every_channel_with_foxglove_schemas_that_decode(recording):
    seen: dict[str, str] = {}
    decoded = {}
    with open(recording, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count > 0
        for schema, channel, message in reader.iter_messages():
            seen[channel.topic] = schema.name
            if schema.encoding == "protobuf" and channel.topic not in decoded:
                decoded[channel.topic] = _decoder(schema).FromString(message.data)
            elif schema.encoding == "jsonschema":
                assert channel.message_encoding == "json"
                json.loads(message.data)
    assert seen == CHANNELS
    tf = decoded["/tf"].transforms
    assert [t.child_frame_id for t in tf] == ["a/base_link", "b/base_link"] and tf[0].parent_frame_id == "map"
    entities = {e.id for e in decoded["/scene"].entities}
    assert {"world", "moving", "robot/a", "robot/b"} <= entities
    meta = read_metadata(recording)
    assert meta["seed"] == "3" and meta["mode"] == "dynamic" and json.loads(meta["scenario"]) == SCENARIO
    assert json.loads(meta["params"])["tracker"]["dt_s"] == 0.005
    inputs = list(json_messages(recording, "/fingerdrive/input"))
    assert [(n["tick"], n["kind"], n["robot"]) for n in inputs] == [(0, "follow", "a"), (200, "follow", "b")]


def test_replay_reproduces_a_simulation_bit_for_bit(recording, capsys):
    report = replay(recording)
    assert report.reproduces and report.ticks == report.recorded_ticks == 1200
    assert report.max_pose_error_m == 0.0 and report.inputs == 2
    assert main(["replay", str(recording)]) == 0
    assert "reproduces" in capsys.readouterr().out


def _tampered_copy(src, dst, tick, dx):
    with open(src, "rb") as f, open(dst, "wb") as out:
        reader = make_reader(f)
        writer = Writer(out)
        writer.start()
        schemas, channels = {}, {}
        for schema, channel, message in reader.iter_messages():
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id]
                )
            data = message.data
            if channel.topic == "/fingerdrive/tick":
                doc = json.loads(data)
                if doc["tick"] == tick:
                    doc["pose"][0][0] += dx
                    data = json.dumps(doc).encode()
            writer.add_message(channels[channel.id], message.log_time, data, message.publish_time)
        for meta in reader.iter_metadata():
            writer.add_metadata(meta.name, meta.metadata)
        writer.finish()


def test_replay_finds_the_first_tick_that_differs(recording, tmp_path, capsys):
    bad = tmp_path / "bad.mcap"
    _tampered_copy(recording, bad, 700, 1e-9)
    report = replay(bad)
    assert not report.reproduces and report.first_divergent_tick == 700
    assert report.max_pose_error_m == pytest.approx(1e-9, rel=1e-3)
    assert main(["replay", str(bad)]) == 3
    assert "does NOT reproduce" in capsys.readouterr().out


def test_a_served_session_records_strokes_and_controls_and_replays(tmp_path):
    rec = tmp_path / "serve.mcap"
    scenario = load_scenario("serve_default")

    def factory(sim):
        return Recorder(rec, metadata=scenario_metadata(scenario, resolve("serve_default"), sim)).attach(sim)

    session = Session(scenario, recorder_factory=factory)
    stroke = decode(
        json.dumps(
            {
                "type": "stroke",
                "samples": [[75, 400, 0], [200, 390, 0.2], [400, 380, 0.4]],
                "width": 750,
                "height": 500,
            }
        )
    )
    for _ in range(50):
        session.step()
    session.start(session.plan_stroke(stroke, session.snapshot()), stroke)
    for _ in range(300):
        session.step()
    session.add_obstacle(decode(json.dumps({"type": "add_obstacle", "center_m": [7, 2], "radius_m": 0.3})))
    session.add_obstacle(
        decode(
            json.dumps(
                {"type": "add_obstacle", "center_m": [9, 5], "radius_m": 0.3, "velocity_m_s": [0, 0.4]}
            )
        )
    )
    for _ in range(300):
        session.step()
    session.remove_obstacle(decode(json.dumps({"type": "remove_obstacle", "kind": "static", "index": 0})))
    session.control(decode(json.dumps({"type": "control", "action": "estop"})))
    for _ in range(100):
        session.step()
    session.close()
    kinds = [n["kind"] for n in json_messages(rec, "/fingerdrive/input")]
    assert kinds == ["follow", "add_circle", "add_moving", "remove_circle", "stop_all", "stop_all"]
    strokes = list(json_messages(rec, "/fingerdrive/stroke"))
    assert strokes[0]["robots"] == ["r1"] and len(strokes[0]["samples"]) == 3
    report = replay(rec)
    assert report.reproduces and report.ticks == 750, report


def test_a_file_cut_anywhere_reads_to_where_it_ends(recording, tmp_path):
    data = recording.read_bytes()
    whole = sum(1 for _ in read_messages(recording))
    counts = []
    for cut in np.linspace(100, len(data) - 1, 25).astype(int):
        part = tmp_path / "cut.mcap"
        part.write_bytes(data[:cut])
        counts.append(sum(1 for _ in read_messages(part)))
    assert counts == sorted(counts) and counts[-1] <= whole and counts[-1] > 0.9 * whole


def test_a_killed_recorder_leaves_a_file_readable_to_its_last_second(tmp_path):
    rec = tmp_path / "killed.mcap"
    p = subprocess.Popen(
        [sys.executable, "-m", "fingerdrive", "simulate", "fig10_dynamic", "--realtime", "--record", str(rec)]
    )
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and (not rec.exists() or rec.stat().st_size < 50_000):
        time.sleep(0.05)
    time.sleep(1.3)
    p.send_signal(signal.SIGKILL)
    killed_ns = time.time_ns()
    p.wait(10)
    ticks = [(t, json.loads(d)) for topic, _, t, d in read_messages(rec) if topic == "/fingerdrive/tick"]
    assert len(ticks) > 200
    assert (killed_ns - ticks[-1][0]) / 1e9 < 1.0 + 0.25
    assert [d["tick"] for _, d in ticks] == list(range(1, len(ticks) + 1))


def test_figures_from_a_recording(recording, tmp_path, capsys):
    assert main(["figures", "--from", str(recording), "--robot", "b", "--out", str(tmp_path)]) == 0
    png = tmp_path / "run-b-wheels.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["figures", "--from", str(recording), "--robot", "zz", "--out", str(tmp_path)]) == 1
    assert "no ticks of robot 'zz'" in capsys.readouterr().err


def test_replay_refuses_what_it_cannot_rerun(tmp_path):
    not_ours = tmp_path / "x.mcap"
    with open(not_ours, "wb") as f:
        w = Writer(f)
        w.start()
        w.finish()
    with pytest.raises(FormatError, match="not a fingerdrive recording"):
        replay(not_ours)
