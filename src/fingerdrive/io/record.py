"""Recordings of runs as MCAP files that open in Foxglove as they are, and their replay.

Channels (``docs/formats.md`` § Recording):

==========================  =========================  ==========================================
topic                       schema                     what, how often
==========================  =========================  ==========================================
``/tf``                     foxglove.FrameTransforms   ``map`` → ``<robot>/base_link``, 50 Hz
``/robots/<id>/pose``       foxglove.PoseInFrame       each robot's pose in ``map``, 50 Hz
``/scene``                  foxglove.SceneUpdate       workspace, obstacles, robots, strokes,
                                                       waypoints, original and modified paths, 10 Hz
``/fingerdrive/tick``       fingerdrive.Tick (JSON)    every tick: poses, wheel speeds and their
                                                       references, torques, status
``/fingerdrive/input``      fingerdrive.Input (JSON)   what was done to the run (routes with their
                                                       full path, stops, obstacles), with its tick
``/fingerdrive/event``      fingerdrive.Event (JSON)   routes, status changes, collisions, stops
``/fingerdrive/stroke``     fingerdrive.Stroke (JSON)  strokes as drawn, in pad pixels
==========================  =========================  ==========================================

The metadata record ``fingerdrive`` holds the version, seed, scenario and every parameter. Chunks are
flushed to the file every second, so a process killed mid-run leaves a file readable up to its last
second (:func:`read_messages` reads such a file to where it ends).

:func:`replay` re-runs a simulation recording: the scenario's world and robots, the recorded inputs at
their ticks, and compares every tick's poses with the recorded ones.
"""

from __future__ import annotations

import dataclasses
import json
import math
import struct
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np

from fingerdrive import __version__
from fingerdrive.errors import FormatError

if TYPE_CHECKING:
    from fingerdrive.io.scenario import Scenario
    from fingerdrive.planning.plan import Plan
    from fingerdrive.sim.fleet import Event, Input, Simulator, StepResult

__all__ = [
    "RECORD_VERSION",
    "Recorder",
    "RecoverReport",
    "ReplayReport",
    "read_messages",
    "read_metadata",
    "recover",
    "replay",
]

RECORD_VERSION = 1
_POSE_EVERY_TICKS = 4  # 50 Hz
_SCENE_EVERY_TICKS = 20  # 10 Hz
_FLUSH_EVERY_S = 1.0

_JSON_SCHEMAS: dict[str, dict[str, Any]] = {
    "fingerdrive.Tick": {
        "type": "object",
        "properties": {
            "tick": {"type": "integer"},
            "time_s": {"type": "number"},
            "robots": {"type": "array", "items": {"type": "string"}},
            "pose": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}},
            "v_right_m_s": {"type": "array", "items": {"type": "number"}},
            "v_left_m_s": {"type": "array", "items": {"type": "number"}},
            "v_right_ref_m_s": {"type": "array", "items": {"type": "number"}},
            "v_left_ref_m_s": {"type": "array", "items": {"type": "number"}},
            "torque_right_n_m": {"type": "array", "items": {"type": "number"}},
            "torque_left_n_m": {"type": "array", "items": {"type": "number"}},
            "status": {"type": "array", "items": {"type": "integer"}},
        },
    },
    "fingerdrive.Input": {
        "type": "object",
        "properties": {
            "tick": {"type": "integer"},
            "kind": {"type": "string"},
            "robot": {"type": ["string", "null"]},
            "data": {"type": "object"},
        },
    },
    "fingerdrive.Event": {
        "type": "object",
        "properties": {
            "tick": {"type": "integer"},
            "time_s": {"type": "number"},
            "robot": {"type": ["string", "null"]},
            "kind": {"type": "string"},
            "detail": {"type": "string"},
        },
    },
    "fingerdrive.Stroke": {
        "type": "object",
        "properties": {
            "robots": {"type": "array", "items": {"type": "string"}},
            "samples": {"type": "array", "items": {"type": "array", "items": {"type": "number"}}},
            "width": {"type": "number"},
            "height": {"type": "number"},
        },
    },
}


def _plan_data(plan: Plan) -> dict[str, Any]:
    # Python's float repr round-trips exactly: the replayed path is bit-identical.
    return {
        "segments_m": plan.segments_m.tolist(),
        "segment_lengths_m": plan.segment_lengths_m.tolist(),
        "waypoints_m": plan.waypoints_m.tolist(),
        "mapped_stroke_m": plan.mapped_stroke_m.tolist(),
        "tolerance_m": plan.tolerance_m,
        "start_heading_rad": plan.start_heading_rad,
    }


class Recorder:
    """Writes one run to ``path``. Attach it to a simulator (:meth:`attach`) and call it after every
    tick (it is an ``on_step`` callback); :meth:`close` at the end.

    Args:
        metadata: Extra entries of the ``fingerdrive`` metadata record (strings or JSON-able values).
        wall_clock: Log each message at the time it is written (runs paced by the wall clock: serve,
            follow). Otherwise tick ``i`` is logged at ``origin_ns + i * dt``, ``origin_ns`` being the
            time the recording started: a batch simulation keeps its own time line.
    """

    def __init__(
        self, path: str | Path, *, metadata: dict[str, Any] | None = None, wall_clock: bool = False
    ) -> None:
        from mcap.writer import Writer

        self._file: BinaryIO = open(path, "wb")  # noqa: SIM115 (closed by close())
        self._writer = Writer(self._file)
        self._writer.start(profile="", library=f"fingerdrive {__version__}")
        meta = {"record_version": RECORD_VERSION, "fingerdrive_version": __version__, **(metadata or {})}
        self._writer.add_metadata(
            "fingerdrive", {k: v if isinstance(v, str) else json.dumps(v) for k, v in meta.items()}
        )
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self.origin_ns = time.time_ns()
        self.wall_clock = wall_clock
        self.dt_ns = 5_000_000
        self.tick = 0
        self._last_flush = time.monotonic()
        self._paths_dirty = True
        self.closed = False
        self._fresh_events: list[Event] = []

    # ---- writing ----

    def _channel(self, topic: str, schema: str) -> int:
        if topic not in self._channels:
            if schema not in self._schemas:
                if schema in _JSON_SCHEMAS:
                    self._schemas[schema] = self._writer.register_schema(
                        schema, "jsonschema", json.dumps(_JSON_SCHEMAS[schema]).encode()
                    )
                else:
                    import foxglove.messages as fm

                    s = getattr(fm, schema.removeprefix("foxglove.")).get_schema()
                    self._schemas[schema] = self._writer.register_schema(s.name, s.encoding, bytes(s.data))
            encoding = "json" if schema in _JSON_SCHEMAS else "protobuf"
            self._channels[topic] = self._writer.register_channel(topic, encoding, self._schemas[schema])
        return self._channels[topic]

    def _now_ns(self) -> int:
        return time.time_ns() if self.wall_clock else self.origin_ns + self.tick * self.dt_ns

    def write_json(self, topic: str, schema: str, doc: dict[str, Any]) -> None:
        t = self._now_ns()
        self._writer.add_message(
            self._channel(topic, schema), t, json.dumps(doc, allow_nan=False).encode(), t
        )

    def write_foxglove(self, topic: str, message: Any) -> None:
        t = self._now_ns()
        self._writer.add_message(
            self._channel(topic, "foxglove." + type(message).__name__), t, message.encode(), t
        )

    def maybe_flush(self) -> None:
        now = time.monotonic()
        if now - self._last_flush >= _FLUSH_EVERY_S:
            self._writer.flush()  # type: ignore[no-untyped-call]
            self._last_flush = now

    # ---- what a run produces ----

    def attach(self, sim: Simulator) -> Recorder:
        """Record ``sim``'s inputs from now on, and its first state."""
        self.dt_ns = round(sim.dt_s * 1e9)
        self.tick = sim.tick_count
        sim.input_listeners.append(self.on_input)
        sim.event_listeners.append(self._on_event)
        self._scene(sim)
        return self

    def _on_event(self, event: Event) -> None:
        self._fresh_events.append(event)

    def on_input(self, note: Input) -> None:
        data = dict(note.data)
        if note.kind == "follow":
            data = _plan_data(data.pop("plan"))
        self.write_json(
            "/fingerdrive/input",
            "fingerdrive.Input",
            {"tick": note.tick, "kind": note.kind, "robot": note.robot, "data": data},
        )
        self._paths_dirty = True

    def stroke(self, robots: list[str], samples: list[list[float]], width: float, height: float) -> None:
        self.write_json(
            "/fingerdrive/stroke",
            "fingerdrive.Stroke",
            {"robots": robots, "samples": samples, "width": width, "height": height},
        )

    def __call__(self, sim: Simulator, result: StepResult) -> None:
        self.tick = sim.tick_count
        p = sim.plant
        vr, vl = p.wheel_speeds_m_s(sim.robots)
        self.write_json(
            "/fingerdrive/tick",
            "fingerdrive.Tick",
            {
                "tick": sim.tick_count,
                "time_s": sim.time_s,
                "robots": list(sim.ids),
                "pose": np.column_stack([p.x_m, p.y_m, p.heading_rad]).tolist(),
                "v_right_m_s": vr.tolist(),
                "v_left_m_s": vl.tolist(),
                "v_right_ref_m_s": result.v_right_ref_m_s.tolist(),
                "v_left_ref_m_s": result.v_left_ref_m_s.tolist(),
                "torque_right_n_m": result.torque_right_n_m.tolist(),
                "torque_left_n_m": result.torque_left_n_m.tolist(),
                "status": result.status.tolist(),
            },
        )
        # All of the simulator's events, not only the tick's: routes and stops happen between ticks.
        fresh = self._write_events()
        if sim.tick_count % _POSE_EVERY_TICKS == 0:
            self._poses(sim)
        if sim.tick_count % _SCENE_EVERY_TICKS == 0 or fresh:
            self._scene(sim)
        self.maybe_flush()

    def _write_events(self) -> list[Event]:
        fresh, self._fresh_events = self._fresh_events, []
        for e in fresh:
            self.write_json("/fingerdrive/event", "fingerdrive.Event", e.to_json())
        return fresh

    def event(self, event: Event) -> None:
        """Write an event of the shell's own at once (``follow``'s odometry hold, while the simulator
        does not tick), after the simulator's not yet written."""
        self._fresh_events.append(event)
        self._write_events()

    def _poses(self, sim: Simulator) -> None:
        import foxglove.messages as fm

        stamp = fm.Timestamp(sec=self._now_ns() // 1_000_000_000, nsec=self._now_ns() % 1_000_000_000)
        transforms = []
        for rid, (x, y, h) in zip(sim.ids, _poses(sim), strict=True):
            q = fm.Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * h), w=math.cos(0.5 * h))
            transforms.append(
                fm.FrameTransform(
                    timestamp=stamp,
                    parent_frame_id="map",
                    child_frame_id=f"{rid}/base_link",
                    translation=fm.Vector3(x=x, y=y, z=0.0),
                    rotation=q,
                )
            )
            self.write_foxglove(
                f"/robots/{rid}/pose",
                fm.PoseInFrame(
                    timestamp=stamp,
                    frame_id="map",
                    pose=fm.Pose(position=fm.Vector3(x=x, y=y, z=0.0), orientation=q),
                ),
            )
        self.write_foxglove("/tf", fm.FrameTransforms(transforms=transforms))

    def _scene(self, sim: Simulator) -> None:
        self.write_foxglove("/scene", scene_update(sim, self._now_ns()))

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._write_events()  # a stop on shutdown comes after the last tick
            self._writer.finish()  # type: ignore[no-untyped-call]
            self._file.close()


def _poses(sim: Simulator) -> list[tuple[float, float, float]]:
    p = sim.plant
    return [(float(x), float(y), float(h)) for x, y, h in zip(p.x_m, p.y_m, p.heading_rad, strict=True)]


_GREY = (0.55, 0.55, 0.55, 1.0)
_ORANGE = (1.0, 0.55, 0.0, 1.0)
_BLUE = (0.16, 0.45, 0.85, 1.0)
_RED = (0.85, 0.2, 0.2, 0.8)
_DARK = (0.25, 0.25, 0.25, 0.9)


def scene_update(sim: Simulator, time_ns: int) -> Any:
    """The world as Foxglove scene entities in ``map``: workspace edge, obstacles, robots, and for each
    robot with a route its mapped stroke, waypoints, original (grey) and modified (orange) paths."""
    import foxglove.messages as fm

    from fingerdrive.planning.bezier import sample

    stamp = fm.Timestamp(sec=time_ns // 1_000_000_000, nsec=time_ns % 1_000_000_000)

    def color(c: tuple[float, float, float, float]) -> Any:
        return fm.Color(r=c[0], g=c[1], b=c[2], a=c[3])

    def pose(x: float, y: float, h: float = 0.0, z: float = 0.0) -> Any:
        return fm.Pose(
            position=fm.Vector3(x=x, y=y, z=z),
            orientation=fm.Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * h), w=math.cos(0.5 * h)),
        )

    def line(
        points: np.ndarray, c: tuple[float, float, float, float], thickness: float = 0.04, loop: bool = False
    ) -> Any:
        kind = fm.LinePrimitiveLineType.LineLoop if loop else fm.LinePrimitiveLineType.LineStrip
        return fm.LinePrimitive(
            type=kind,
            pose=pose(0.0, 0.0),
            thickness=thickness,
            scale_invariant=False,
            points=[fm.Point3(x=float(x), y=float(y), z=0.01) for x, y in points],
            color=color(c),
        )

    def curve(segments: np.ndarray) -> np.ndarray:
        return sample(segments, 16)

    def cylinder(
        x: float, y: float, r: float, c: tuple[float, float, float, float], height: float = 0.5
    ) -> Any:
        return fm.CylinderPrimitive(
            pose=pose(x, y, z=0.5 * height),
            size=fm.Vector3(x=2 * r, y=2 * r, z=height),
            bottom_scale=1.0,
            top_scale=1.0,
            color=color(c),
        )

    w = sim.world
    ws = w.workspace
    corners = np.array(
        [
            [ws.x_m, ws.y_m],
            [ws.x_m + ws.width_m, ws.y_m],
            [ws.x_m + ws.width_m, ws.y_m + ws.height_m],
            [ws.x_m, ws.y_m + ws.height_m],
        ]
    )
    entities = [
        fm.SceneEntity(
            timestamp=stamp,
            frame_id="map",
            id="world",
            lines=[line(corners, _DARK, 0.05, loop=True)]
            + [line(p.array, _DARK, 0.05, loop=True) for p in w.polygons],
            cylinders=[cylinder(c.center_m[0], c.center_m[1], c.radius_m, _DARK) for c in w.circles],
        )
    ]
    mo_p, _, mo_r = w.moving_state(sim.time_s)
    entities.append(
        fm.SceneEntity(
            timestamp=stamp,
            frame_id="map",
            id="moving",
            cylinders=[
                cylinder(float(x), float(y), float(r), _RED) for (x, y), r in zip(mo_p, mo_r, strict=True)
            ],
        )
    )
    for i, rid in enumerate(sim.ids):
        x, y, h = (float(v) for v in (sim.plant.x_m[i], sim.plant.y_m[i], sim.plant.heading_rad[i]))
        r = float(sim.robots.radius_m[i])
        lines = []
        spheres = []
        plan = sim.plans.get(rid)
        if plan is not None:
            lines.append(line(plan.mapped_stroke_m, (0.3, 0.3, 0.9, 0.5), 0.02))
            lines.append(line(curve(plan.segments_m), _GREY, 0.03))
            spheres = [
                fm.SpherePrimitive(
                    pose=pose(float(px), float(py), z=0.05),
                    size=fm.Vector3(x=0.12, y=0.12, z=0.12),
                    color=color(_BLUE),
                )
                for px, py in plan.waypoints_m
            ]
            if int(sim.tracker.status[i]) in (1, 2):
                k = int(sim.tracker.n_segments[i])
                lines.append(line(curve(sim.tracker.segments[i, :k]), _ORANGE, 0.04))
        entities.append(
            fm.SceneEntity(
                timestamp=stamp,
                frame_id="map",
                id=f"robot/{rid}",
                cylinders=[cylinder(x, y, r, _BLUE, 0.25)],
                arrows=[
                    fm.ArrowPrimitive(
                        pose=pose(x, y, h, z=0.3),
                        shaft_length=r,
                        shaft_diameter=0.05,
                        head_length=0.15,
                        head_diameter=0.12,
                        color=color(_ORANGE),
                    )
                ],
                lines=lines,
                spheres=spheres,
                texts=[
                    fm.TextPrimitive(
                        pose=pose(x, y, z=0.6),
                        billboard=True,
                        font_size=14.0,
                        scale_invariant=True,
                        color=color(_DARK),
                        text=rid,
                    )
                ],
            )
        )
    return fm.SceneUpdate(entities=entities)


# ---- reading ----


class _CutError(Exception):
    """The file ends inside a record."""


class _Exact:
    """A file whose reads give all that was asked, or nothing at its very end, or raise :class:`_CutError`:
    the mcap stream reader would take a short read at the end of a cut file for a whole record (a
    message with part of its data)."""

    def __init__(self, f: BinaryIO) -> None:
        self._f = f
        self.offset = 0

    def read(self, n: int = -1) -> bytes:
        data = self._f.read(n)
        if 0 < len(data) < n:
            raise _CutError
        self.offset += len(data)
        return data


class _Scan:
    """The complete records of an MCAP file in file order, chunks broken up into theirs; reading
    stops cleanly where the file stops being readable. After iterating: ``end`` is the offset just
    past the last complete record, ``size`` the file's size, ``complete`` whether its footer was read,
    ``error`` why reading stopped early if not at a cut (a chunk that does not decode, a bad magic)."""

    def __init__(self, f: BinaryIO) -> None:
        self._f = f
        f.seek(0, 2)
        self.size = f.tell()
        f.seek(0)
        self.end = 0
        self.complete = False
        self.error: str | None = None
        self.chunks = 0

    def __iter__(self) -> Iterator[Any]:
        from mcap.exceptions import EndOfFile, McapError
        from mcap.records import Chunk, Footer
        from mcap.stream_reader import StreamReader, breakup_chunk

        exact = _Exact(self._f)
        records = StreamReader(exact, emit_chunks=True).records  # type: ignore[arg-type]
        while True:
            start = exact.offset
            try:
                record = next(records)
            except StopIteration:
                return
            except (_CutError, EndOfFile):
                return  # the end of the file: inside a record if end < size
            except (McapError, struct.error, ValueError) as exc:
                self.error = f"unreadable at byte {start}: {exc}"
                return
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except Exception as exc:  # zstd, lz4 and CRC errors alike
                    self.error = f"the chunk at byte {start} does not decode: {exc}"
                    return
                self.chunks += 1
            else:
                inner = [record]
            self.end = exact.offset
            if isinstance(record, Footer):
                self.complete = True
            yield from inner


def read_messages(path: str | Path) -> Iterator[tuple[str, str, int, bytes]]:
    """``(topic, schema name, log time ns, data)`` of every message, in file order. A file cut short
    (a killed recorder) is read to its last complete record."""
    from mcap.records import Channel, Message, Schema

    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, int]] = {}
    with open(path, "rb") as f:
        for r in _Scan(f):
            if isinstance(r, Schema):
                schemas[r.id] = r.name
            elif isinstance(r, Channel):
                channels[r.id] = (r.topic, r.schema_id)
            elif isinstance(r, Message) and r.channel_id in channels:
                topic, schema_id = channels[r.channel_id]
                yield topic, schemas.get(schema_id, ""), r.log_time, r.data


def read_metadata(path: str | Path) -> dict[str, str]:
    """The ``fingerdrive`` metadata record.

    Raises:
        FormatError: the file has none (not a fingerdrive recording).
    """
    from mcap.records import Metadata

    with open(path, "rb") as f:
        for record in _Scan(f):
            if isinstance(record, Metadata) and record.name == "fingerdrive":
                return dict(record.metadata)
    raise FormatError(f"{path}: no fingerdrive metadata record: not a fingerdrive recording")


@dataclass(frozen=True)
class RecoverReport:
    """What :func:`recover` read and wrote.

    ``dropped_bytes`` are the bytes after the last record read, dropped: a record cut short
    (:attr:`truncated`), or what followed an ``error`` (why reading stopped where the file was not
    cut: a chunk that does not decode); ``complete``: the input had its footer (it was closed in
    order); ``skipped``: messages of channels the file never defined."""

    messages: int
    schemas: int
    channels: int
    attachments: int
    metadata: int
    chunks: int
    size_bytes: int
    dropped_bytes: int
    complete: bool
    error: str | None
    skipped: int

    @property
    def truncated(self) -> bool:
        """The file ends inside a record."""
        return self.dropped_bytes > 0 and self.error is None


def recover(source: str | Path, target: str | Path, *, overwrite: bool = False) -> RecoverReport:
    """Rewrite what can be read of an MCAP file, e.g. one left by a killed recorder (no footer, no
    summary, maybe a record cut short), as a complete one: every complete schema, channel, message,
    attachment and metadata record, in file order, written by the mcap library's writer with chunk and
    message indexes, statistics and summary. ``target`` is written whole or not at all.

    Raises:
        FormatError: ``target`` is ``source``, or exists and not ``overwrite``; ``source`` is not
            an MCAP file.
    """
    import os

    from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
    from mcap.writer import Writer

    source, target = Path(source), Path(target)
    if target.exists():
        if os.path.samefile(source, target):
            raise FormatError(f"{target} is the recording itself: write the recovered file elsewhere")
        if not overwrite:
            raise FormatError(f"{target} exists: choose another output, or replace it with --force")
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    counts = {"messages": 0, "attachments": 0, "metadata": 0, "skipped": 0}
    with open(source, "rb") as f:
        scan = _Scan(f)
        tmp = target.with_name(f".{target.name}.part")
        try:
            with open(tmp, "wb") as out:
                writer: Writer | None = None
                for r in scan:
                    if isinstance(r, Header):
                        if writer is None:
                            writer = Writer(out)
                            writer.start(profile=r.profile, library=r.library)
                        continue
                    if writer is None:
                        break  # records before a header: not an MCAP file
                    if isinstance(r, Schema):
                        if r.id not in schema_ids:  # once: the summary section repeats them
                            schema_ids[r.id] = writer.register_schema(r.name, r.encoding, r.data)
                    elif isinstance(r, Channel):
                        if r.id not in channel_ids:
                            schema = schema_ids.get(r.schema_id, 0)
                            channel_ids[r.id] = writer.register_channel(
                                r.topic, r.message_encoding, schema, dict(r.metadata)
                            )
                    elif isinstance(r, Message):
                        if r.channel_id not in channel_ids:
                            counts["skipped"] += 1
                            continue
                        writer.add_message(
                            channel_ids[r.channel_id], r.log_time, r.data, r.publish_time, r.sequence
                        )
                        counts["messages"] += 1
                    elif isinstance(r, Attachment):
                        writer.add_attachment(r.create_time, r.log_time, r.name, r.media_type, r.data)
                        counts["attachments"] += 1
                    elif isinstance(r, Metadata):
                        writer.add_metadata(r.name, dict(r.metadata))
                        counts["metadata"] += 1
                    # Indexes, statistics, summary offsets, data end, footer: the writer makes its own.
                if writer is None:
                    why = scan.error or "no MCAP header"
                    raise FormatError(f"{source}: not an MCAP file, nothing to recover ({why})")
                writer.finish()  # type: ignore[no-untyped-call]
            os.replace(tmp, target)
        finally:
            tmp.unlink(missing_ok=True)
    return RecoverReport(
        schemas=len(schema_ids),
        channels=len(channel_ids),
        chunks=scan.chunks,
        size_bytes=scan.size,
        dropped_bytes=0 if scan.complete else scan.size - scan.end,
        complete=scan.complete,
        error=scan.error,
        **counts,
    )


def json_messages(path: str | Path, topic: str) -> Iterator[dict[str, Any]]:
    for t, _, _, data in read_messages(path):
        if t == topic:
            yield json.loads(data)


# ---- replay ----


@dataclass(frozen=True)
class ReplayReport:
    ticks: int
    recorded_ticks: int
    max_pose_error_m: float
    max_heading_error_rad: float
    first_divergent_tick: int | None
    inputs: int

    @property
    def reproduces(self) -> bool:
        return self.first_divergent_tick is None and self.ticks == self.recorded_ticks


def _plan_from_data(data: dict[str, Any], sim: Simulator, robot: str) -> Plan:
    from fingerdrive.planning.plan import Plan

    waypoints = np.array(data["waypoints_m"], dtype=np.float64).reshape(-1, 2)
    return Plan(
        mapped_stroke_m=np.array(data["mapped_stroke_m"], dtype=np.float64).reshape(-1, 2),
        waypoints_m=waypoints,
        waypoint_sample_indices=np.full(len(waypoints), -1, dtype=np.intp),
        segments_m=np.array(data["segments_m"], dtype=np.float64).reshape(-1, 4, 2),
        segment_lengths_m=np.array(data["segment_lengths_m"], dtype=np.float64),
        tolerance_m=float(data["tolerance_m"]),
        start_heading_rad=float(data["start_heading_rad"]),
        robot=sim.robot_params[sim.index(robot)],
        profile_spacing_m=sim.planning.profile_spacing_m,
    )


def _pose(v: Any) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def _pair(v: Any) -> tuple[float, float] | None:
    return None if v is None else (float(v[0]), float(v[1]))


def _apply(sim: Simulator, note: dict[str, Any]) -> None:
    from fingerdrive.world.obstacles import Circle, MovingObstacle

    kind, robot, data = note["kind"], note["robot"], note["data"]
    if kind == "follow":
        sim.follow(robot, _plan_from_data(data, sim, robot))
    elif kind == "stop":
        sim.stop(robot)
    elif kind == "stop_all":
        sim.stop_all()
    elif kind == "speed_limit":
        sim.set_speed_limit(robot, data["limit_m_s"])
    elif kind == "add_circle":
        x, y = data["center_m"]
        sim.add_circle(Circle((float(x), float(y)), float(data["radius_m"])))
    elif kind == "add_moving":
        loop = data.get("waypoints_m")
        sim.add_moving(
            MovingObstacle(
                float(data["radius_m"]),
                start_m=_pair(data.get("start_m")),
                velocity_m_s=_pair(data.get("velocity_m_s")),
                waypoints_m=None if loop is None else tuple((float(p[0]), float(p[1])) for p in loop),
                speed_m_s=data.get("speed_m_s"),
            )
        )
    elif kind == "remove_circle":
        sim.remove_circle(data["index"])
    elif kind == "remove_moving":
        sim.remove_moving(data["index"])
    else:
        raise FormatError(f"unknown input kind {kind!r} in the recording")


def scenario_metadata(
    scenario: Scenario, source: str | Path | None, sim: Simulator, **extra: Any
) -> dict[str, Any]:
    """What :func:`replay` needs to rebuild a run: the scenario file's text and folder, the robots as
    they were placed, the engine, and every parameter (for the reader; the scenario file is what is
    re-run)."""
    meta: dict[str, Any] = {
        "scenario_name": scenario.name,
        "seed": scenario.seed,
        "mode": sim.mode,
        "engine": sim.engine,
        "robots": [
            {"id": rid, "preset": p.name, "start_pose": list(sim.pose(rid))}
            for rid, p in zip(sim.ids, sim.robot_params, strict=True)
        ],
        "params": {
            "tracker": dataclasses.asdict(scenario.tracker),
            "schemas": dataclasses.asdict(scenario.schemas),
            "controller": dataclasses.asdict(scenario.controller),
            "planning": dataclasses.asdict(scenario.planning),
        },
        **extra,
    }
    if source is not None:
        path = Path(source)
        meta["scenario"] = json.dumps(json.loads(path.read_text("utf-8")))
        meta["scenario_dir"] = str(path.resolve().parent)
    return meta


def replay(path: str | Path) -> ReplayReport:
    """Run the recording's simulation again from its scenario and inputs; compare every tick.

    Raises:
        FormatError: the recording holds no scenario (e.g. it drove external robots).
    """
    from fingerdrive.io.scenario import RobotSpec, parse_scenario
    from fingerdrive.world.robot import preset

    meta = read_metadata(path)
    if "scenario" not in meta or meta.get("mode") == "external":
        raise FormatError(
            f"{path}: holds no simulation to re-run (recordings of ROS 2 robots cannot be replayed)"
        )
    scenario = parse_scenario(json.loads(meta["scenario"]), Path(meta["scenario_dir"]))
    known = {r.id: r.params for r in scenario.robots}
    robots = [
        RobotSpec(r["id"], known.get(r["id"]) or preset(r["preset"]), _pose(r["start_pose"]))
        for r in json.loads(meta["robots"])
    ]
    scenario = dataclasses.replace(scenario, robots=robots, mode=meta.get("mode", scenario.mode))
    sim = scenario.build()
    inputs = sorted(json_messages(path, "/fingerdrive/input"), key=lambda n: int(n["tick"]))
    next_input = 0
    worst_pos = worst_heading = 0.0
    first_bad: int | None = None
    recorded = 0
    for rec in json_messages(path, "/fingerdrive/tick"):
        recorded += 1
        # A paused session records no ticks: the tick counter, not the message count, says when.
        while sim.tick_count < rec["tick"]:
            while next_input < len(inputs) and inputs[next_input]["tick"] <= sim.tick_count:
                _apply(sim, inputs[next_input])
                next_input += 1
            sim.step()
        got = np.column_stack([sim.plant.x_m, sim.plant.y_m, sim.plant.heading_rad])
        want = np.array(rec["pose"], dtype=np.float64).reshape(-1, 3)
        if got.shape != want.shape:
            first_bad = rec["tick"] if first_bad is None else first_bad
            continue
        pos = float(np.hypot(*(got[:, :2] - want[:, :2]).T).max(initial=0.0))
        head = float(
            np.abs(np.remainder(got[:, 2] - want[:, 2] + math.pi, math.tau) - math.pi).max(initial=0.0)
        )
        worst_pos, worst_heading = max(worst_pos, pos), max(worst_heading, head)
        if (pos > 0.0 or head > 0.0) and first_bad is None:
            first_bad = rec["tick"]
    return ReplayReport(sim.tick_count, recorded, worst_pos, worst_heading, first_bad, len(inputs))
