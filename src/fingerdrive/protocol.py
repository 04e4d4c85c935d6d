"""The messages between the browser page and ``fingerdrive serve`` (``docs/protocol.md``), with no I/O.

Every message is a JSON object with a ``type``; the client's first message is ``hello`` and carries the
protocol version. :func:`decode` checks one client message completely and returns a typed value, or
raises :class:`ProtocolError` naming the field; the server sends that text back in an ``error`` message
and carries on. :func:`encode` writes server messages. Limits (message size, samples per stroke) are
constants here so that the page, the server and the documentation agree.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from .errors import FingerdriveError

__all__ = [
    "MAX_MESSAGE_BYTES",
    "MAX_ROBOTS_PER_STROKE",
    "MAX_SAMPLES",
    "PROTOCOL_VERSION",
    "Ack",
    "AddObstacle",
    "ClientMessage",
    "Control",
    "Hello",
    "ProtocolError",
    "RemoveObstacle",
    "SetParams",
    "StrokeMessage",
    "decode",
    "encode",
]

PROTOCOL_VERSION = 1
#: A client message longer than this is refused before it is parsed, bytes.
MAX_MESSAGE_BYTES = 256 * 1024
#: Samples in one stroke: a minute of drawing at 240 Hz.
MAX_SAMPLES = 15_000
MAX_ROBOTS_PER_STROKE = 64
_CONTROLS = ("estop", "pause", "resume", "undo", "release")


class ProtocolError(FingerdriveError):
    """A client message that cannot be accepted; the text is sent back to that client."""


@dataclass(frozen=True)
class Hello:
    """First message of a connection: ``{"type": "hello", "version": 1}``."""

    version: int


@dataclass(frozen=True)
class Ack:
    """The client has taken in the state of ``tick``: ``{"type": "ack", "tick": 1234}``. A client that
    acknowledges is sent a new state only while fewer than two are unacknowledged, so one that cannot
    keep up gets fewer, fresh states instead of a queue of old ones."""

    tick: int


@dataclass(frozen=True)
class StrokeMessage:
    """A finger stroke: ``samples`` ``[[u, v, t_s], ...]`` in CSS pixels of a canvas of ``width`` ×
    ``height`` (y down), for ``robots`` (ids), or for the robot it starts on when empty. With
    ``preview`` the finger is still down: the server replies with the plan it would make, starts
    nothing."""

    samples: tuple[tuple[float, float, float], ...]
    width: float
    height: float
    robots: tuple[str, ...]
    pointer: str
    preview: bool = False


@dataclass(frozen=True)
class Control:
    """``estop`` (every robot stops, routes dropped), ``pause``/``resume`` the simulation, ``undo`` the
    last route of ``robot``, ``release`` the emergency stop."""

    action: str
    robot: str | None


@dataclass(frozen=True)
class SetParams:
    """Operator settings: the linear tolerance, m, and per-robot speed limits, m/s (``None``: unchanged)."""

    tolerance_m: float | None
    speed_limits_m_s: tuple[tuple[str, float], ...]


@dataclass(frozen=True)
class AddObstacle:
    """A static circle, or a moving one with a constant velocity, in workspace metres."""

    center_m: tuple[float, float]
    radius_m: float
    velocity_m_s: tuple[float, float] | None


@dataclass(frozen=True)
class RemoveObstacle:
    """Remove the obstacle of that kind (``static`` or ``moving``) and index."""

    kind: str
    index: int


ClientMessage = Hello | Ack | StrokeMessage | Control | SetParams | AddObstacle | RemoveObstacle


def _fields(doc: dict[str, Any], kind: str, required: set[str], optional: set[str]) -> None:
    missing = sorted(required - doc.keys())
    if missing:
        raise ProtocolError(f"{kind}: missing field(s): {', '.join(missing)}")
    unknown = sorted(doc.keys() - required - optional - {"type"})
    if unknown:
        raise ProtocolError(f"{kind}: unknown field(s): {', '.join(unknown)}")


def _number(value: Any, where: str, *, low: float = -math.inf, high: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ProtocolError(f"{where} must be a finite number, got {value!r}")
    if not low <= value <= high:
        raise ProtocolError(f"{where} must be within [{low}, {high}], got {value!r}")
    return float(value)


def _ids(value: Any, where: str) -> tuple[str, ...]:
    if not isinstance(value, list) or len(value) > MAX_ROBOTS_PER_STROKE:
        raise ProtocolError(f"{where} must be a list of at most {MAX_ROBOTS_PER_STROKE} robot ids")
    if not all(isinstance(v, str) and 0 < len(v) <= 64 for v in value):
        raise ProtocolError(f"{where} must hold robot ids (strings of 1 to 64 characters)")
    return tuple(value)


def _point(value: Any, where: str) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise ProtocolError(f"{where} must be [x, y], got {value!r}")
    return _number(value[0], f"{where}[0]"), _number(value[1], f"{where}[1]")


def decode(text: str | bytes) -> ClientMessage:
    """One client message, checked; raises :class:`ProtocolError` with a message for the client."""
    if isinstance(text, bytes):
        raise ProtocolError("binary frames are not accepted: send JSON text")
    if len(text.encode("utf-8")) > MAX_MESSAGE_BYTES:
        raise ProtocolError(f"message larger than {MAX_MESSAGE_BYTES} bytes")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ProtocolError(f"not valid JSON: {exc.msg} at column {exc.colno}") from None
    if not isinstance(doc, dict):
        raise ProtocolError("a message must be a JSON object with a type")
    kind = doc.get("type")
    if kind == "hello":
        _fields(doc, kind, {"version"}, set())
        if doc["version"] != PROTOCOL_VERSION:
            raise ProtocolError(
                f"protocol version {doc['version']!r} is not supported; this server speaks {PROTOCOL_VERSION}"
            )
        return Hello(PROTOCOL_VERSION)
    if kind == "ack":
        _fields(doc, kind, {"tick"}, set())
        tick = doc["tick"]
        if isinstance(tick, bool) or not isinstance(tick, int) or not 0 <= tick < 2**63:
            raise ProtocolError(f"ack.tick must be a tick number (an integer >= 0), got {tick!r}")
        return Ack(tick)
    if kind == "stroke":
        _fields(doc, kind, {"samples", "width", "height"}, {"robots", "pointer", "preview"})
        preview = doc.get("preview", False)
        if not isinstance(preview, bool):
            raise ProtocolError(f"stroke.preview must be true or false, got {preview!r}")
        samples = doc["samples"]
        if not isinstance(samples, list) or not samples:
            raise ProtocolError("stroke.samples must be a non-empty list of [u, v, t_s]")
        if len(samples) > MAX_SAMPLES:
            raise ProtocolError(f"stroke has {len(samples)} samples; at most {MAX_SAMPLES} are accepted")
        rows = []
        for i, s in enumerate(samples):
            if not isinstance(s, list) or len(s) != 3:
                raise ProtocolError(f"stroke.samples[{i}] must be [u, v, t_s], got {s!r}")
            rows.append(tuple(_number(v, f"stroke.samples[{i}][{j}]") for j, v in enumerate(s)))
        pointer = doc.get("pointer", "mouse")
        if pointer not in ("mouse", "pen", "touch"):
            raise ProtocolError(f"stroke.pointer must be mouse, pen or touch, got {pointer!r}")
        return StrokeMessage(
            samples=tuple(rows),  # type: ignore[arg-type]
            width=_number(doc["width"], "stroke.width", low=1.0, high=1e5),
            height=_number(doc["height"], "stroke.height", low=1.0, high=1e5),
            robots=_ids(doc.get("robots", []), "stroke.robots"),
            pointer=pointer,
            preview=preview,
        )
    if kind == "control":
        _fields(doc, kind, {"action"}, {"robot"})
        if doc["action"] not in _CONTROLS:
            raise ProtocolError(
                f"control.action must be one of {', '.join(_CONTROLS)}, got {doc['action']!r}"
            )
        robot = doc.get("robot")
        if robot is not None and not isinstance(robot, str):
            raise ProtocolError(f"control.robot must be a robot id, got {robot!r}")
        return Control(doc["action"], robot)
    if kind == "set":
        _fields(doc, kind, set(), {"tolerance_m", "speed_limits_m_s"})
        tol = doc.get("tolerance_m")
        limits = doc.get("speed_limits_m_s", {})
        if not isinstance(limits, dict) or len(limits) > MAX_ROBOTS_PER_STROKE:
            raise ProtocolError("set.speed_limits_m_s must be an object {robot id: m/s}")
        return SetParams(
            tolerance_m=None if tol is None else _number(tol, "set.tolerance_m", low=0.01, high=10.0),
            speed_limits_m_s=tuple(
                (str(k), _number(v, f"set.speed_limits_m_s.{k}", low=0.05, high=10.0))
                for k, v in limits.items()
            ),
        )
    if kind == "add_obstacle":
        _fields(doc, kind, {"center_m", "radius_m"}, {"velocity_m_s"})
        vel = doc.get("velocity_m_s")
        return AddObstacle(
            center_m=_point(doc["center_m"], "add_obstacle.center_m"),
            radius_m=_number(doc["radius_m"], "add_obstacle.radius_m", low=0.05, high=5.0),
            velocity_m_s=None if vel is None else _point(vel, "add_obstacle.velocity_m_s"),
        )
    if kind == "remove_obstacle":
        _fields(doc, kind, {"kind", "index"}, set())
        if doc["kind"] not in ("static", "moving"):
            raise ProtocolError(f"remove_obstacle.kind must be static or moving, got {doc['kind']!r}")
        index = doc["index"]
        if isinstance(index, bool) or not isinstance(index, int) or index < 0:
            raise ProtocolError(f"remove_obstacle.index must be an integer >= 0, got {index!r}")
        return RemoveObstacle(doc["kind"], index)
    known = "hello, stroke, control, set, add_obstacle, remove_obstacle"
    raise ProtocolError(f"unknown message type {kind!r}; known: {known}")


def encode(message_type: str, /, **fields: Any) -> str:
    """A server message ``{"type": message_type, ...}`` as compact JSON (non-finite numbers become null)."""

    def clean(v: Any) -> Any:
        if isinstance(v, float):
            return v if math.isfinite(v) else None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list | tuple):
            return [clean(x) for x in v]
        return v

    return json.dumps({"type": message_type, **clean(fields)}, separators=(",", ":"), allow_nan=False)
