import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap.writer import Writer

from fingerdrive.cli import main
from fingerdrive.errors import FormatError
from fingerdrive.io.record import (
    Recorder,
    json_messages,
    read_messages,
    read_metadata,
    replay,
    scenario_metadata,
)
from fingerdrive.io.scenario import load_scenario, resolve
from fingerdrive.server.protocol import decode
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
    killed_ns = _kill_a_recorder(rec)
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


def _kill_a_recorder(rec) -> int:
    """A real recording process (a real-time simulation, flushing every second), killed mid-run;
    returns when it was killed, ns since the epoch."""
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
    return killed_ns


def _streamed(path) -> list[tuple[str, int, bytes]]:
    """What the mcap library's non-seeking reader yields in file order before it fails, if it does."""
    out = []
    with open(path, "rb") as f:
        try:
            for _, channel, message in NonSeekingReader(f).iter_messages(log_time_order=False):
                out.append((channel.topic, message.log_time, message.data))
        except Exception:
            pass
    return out


def _read_recovered(path) -> list[tuple[str, int, bytes]]:
    """The messages of a complete file, through the mcap library's default reader."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes and summary.statistics is not None
        messages = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
        assert summary.statistics.message_count == len(messages)
        assert len(list(reader.iter_messages())) == len(messages)  # in log-time order, by the index
    return messages


def test_recover_makes_a_killed_recording_readable_by_the_default_reader(tmp_path):
    rec = tmp_path / "killed.mcap"
    _kill_a_recorder(rec)
    raw = rec.read_bytes()
    with open(rec, "rb") as f, pytest.raises(McapError):
        list(make_reader(f).iter_messages())  # no footer, no summary
    streamed = _streamed(rec)
    assert len(streamed) > 200
    r = subprocess.run(
        [sys.executable, "-m", "fingerdrive", "recover", str(rec)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert r.returncode == 0, r.stderr
    out = tmp_path / "killed.recovered.mcap"
    assert f"recovered {len(streamed)} messages" in r.stdout and str(out) in r.stdout
    assert "it had no summary" in r.stdout
    assert _read_recovered(out) == streamed
    assert rec.read_bytes() == raw  # the input is left as it was
    with open(out, "rb") as f:
        assert [m.name for m in make_reader(f).iter_metadata()] == ["fingerdrive"]
    assert read_metadata(out)["command"] == "simulate"


@pytest.fixture
def flushed_recording(tmp_path):
    """A complete recording of a real-time run: a chunk flushed every second."""
    scenario = tmp_path / "s.json"
    scenario.write_text(json.dumps({**SCENARIO, "duration_s": 3.5}))
    rec = tmp_path / "run.mcap"
    assert main(["simulate", str(scenario), "--realtime", "--record", str(rec)]) == 0
    return rec


def _chunks(path):
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)


@pytest.mark.parametrize("into", ["the middle of a chunk", "a record's length field"])
def test_recover_stops_cleanly_at_a_record_cut_in_the_middle(flushed_recording, tmp_path, capsys, into):
    recording = flushed_recording
    chunks = _chunks(recording)
    assert len(chunks) >= 3
    chunk = chunks[len(chunks) // 2]
    cut = chunk.chunk_start_offset + (chunk.chunk_length // 2 if into == "the middle of a chunk" else 5)
    part = tmp_path / "cut.mcap"
    part.write_bytes(recording.read_bytes()[:cut])
    with open(part, "rb") as f, pytest.raises(McapError):
        list(make_reader(f).iter_messages())
    streamed = _streamed(part)
    whole = _streamed(recording)
    # Every message of the chunks before the cut one, and none after.
    assert 0 < len(streamed) < len(whole) and streamed == whole[: len(streamed)]
    out = tmp_path / "out.mcap"
    assert main(["recover", str(part), "-o", str(out)]) == 0
    said = capsys.readouterr().out
    dropped = cut - chunk.chunk_start_offset
    assert f"recovered {len(streamed)} messages" in said
    assert f"its tail was truncated: the last {dropped} bytes, a record cut short, dropped" in said
    assert _read_recovered(out) == streamed


def test_recover_keeps_attachments_and_metadata_and_drops_a_message_cut_short(tmp_path, capsys):
    src = tmp_path / "unchunked.mcap"
    payloads = [f"message {i} ".encode() * 20 for i in range(5)]
    with open(src, "wb") as f:
        w = Writer(f, use_chunking=False)
        w.start(profile="x-test", library="a test")
        sid = w.register_schema("test.Thing", "jsonschema", b"{}")
        cid = w.register_channel("/things", "json", sid, {"k": "v"})
        w.add_attachment(create_time=1, log_time=2, name="map.pgm", media_type="image/x-pgm", data=b"P5 ...")
        w.add_metadata("site", {"room": "lab"})
        for i, data in enumerate(payloads):
            w.add_message(cid, 100 + i, data, 100 + i, sequence=i)
        w.finish()
    raw = src.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(raw[: raw.index(payloads[-1]) + 30])  # inside the last message's data
    out = tmp_path / "out.mcap"
    assert main(["recover", str(cut), "-o", str(out)]) == 0
    assert (
        "recovered 4 messages (1 channels, 1 schemas, 1 metadata, 1 attachments)" in capsys.readouterr().out
    )
    with open(out, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        assert (header.profile, header.library) == ("x-test", "a test")
        got = [(c.topic, c.metadata, s.name, m.sequence, m.data) for s, c, m in reader.iter_messages()]
        assert got == [("/things", {"k": "v"}, "test.Thing", i, payloads[i]) for i in range(4)]
        assert [(a.name, a.media_type, a.data, a.log_time) for a in reader.iter_attachments()] == [
            ("map.pgm", "image/x-pgm", b"P5 ...", 2)
        ]
        assert [(m.name, m.metadata) for m in reader.iter_metadata()] == [("site", {"room": "lab"})]


def test_recover_never_writes_over_the_input_and_says_what_is_wrong(recording, tmp_path, capsys):
    before = recording.read_bytes()
    assert main(["recover", str(recording), "-o", str(recording)]) == 1
    assert "is the recording itself" in capsys.readouterr().err
    assert main(["recover", str(recording), "-o", str(recording), "--force"]) == 1
    assert recording.read_bytes() == before
    assert main(["recover", str(recording)]) == 0
    assert "it was complete" in capsys.readouterr().out
    assert main(["recover", str(recording)]) == 1  # run.recovered.mcap is there now
    assert "run.recovered.mcap exists" in capsys.readouterr().err
    assert main(["recover", str(recording), "--force"]) == 0
    bad = tmp_path / "notes.mcap"
    bad.write_bytes(b"these are not the bytes of an MCAP file")
    assert main(["recover", str(bad)]) == 1
    err = capsys.readouterr().err
    assert "not an MCAP file" in err and err.count("\n") == 1
    assert not (tmp_path / "notes.recovered.mcap").exists()
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []  # no partial files
