"""The messages between the browser page and ``fingerdrive serve`` (``docs/protocol.md``), with no I/O.

Every message is a JSON object with a ``type``; the client's first message is ``hello`` and carries the
protocol version. :func:`decode` checks one client message completely and returns a typed value, or
raises :class:`ProtocolError` naming the field; the server sends that text back in an ``error`` message
and carries on. Whatever the bytes, :func:`decode` raises nothing else: nesting, the length of a number
and every numeric field are bounded before or while the text is parsed, so a hostile message costs no
more than a legal one of its size. :func:`encode` writes server messages. Limits (message size, samples
per stroke, the physical bounds of every field) are constants here so that the page, the server and the
documentation agree.

A long stroke is sent in pieces: every ``stroke`` message with an ``id`` carries the samples from
``offset`` on, and :class:`StrokeAssembly` (one per connection) joins them, so the size of a message
does not limit the length of a drawing.
"""

from __future__ import annotations

import collections
import itertools
import json
import math
import operator
import re
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from fingerdrive.errors import FingerdriveError

__all__ = [
    "CONTROL_MAX_BYTES",
    "MAX_DEPTH",
    "MAX_MESSAGE_BYTES",
    "MAX_OPEN_STROKES",
    "MAX_ROBOTS_PER_STROKE",
    "MAX_SAMPLES",
    "MAX_WALKER_SPEED_M_S",
    "PROTOCOL_VERSION",
    "Ack",
    "AddObstacle",
    "ClientMessage",
    "Control",
    "Hello",
    "ProtocolError",
    "RemoveObstacle",
    "RouteMessage",
    "SetParams",
    "StrokeAssembly",
    "StrokeMessage",
    "decode",
    "encode",
]

PROTOCOL_VERSION = 1
#: A client message longer than this is refused before it is parsed, bytes.
MAX_MESSAGE_BYTES = 256 * 1024
#: Samples in one stroke, however many messages carry it: a minute of drawing at 240 Hz.
MAX_SAMPLES = 15_000
MAX_ROBOTS_PER_STROKE = 64
#: Strokes being drawn at once on one connection (fingers down); a new one past this drops the oldest.
MAX_OPEN_STROKES = 10
#: JSON nesting accepted: the deepest legal message (a stroke's samples) is 3 deep.
MAX_DEPTH = 4
#: A number with more digits than this is refused before parsing (a float64 needs at most 17).
MAX_NUMBER_CHARS = 32
#: A control message at most this long is decoded and applied on arrival, ahead of all other work.
CONTROL_MAX_BYTES = 1024
#: Walkers added by an operator move at most this fast, m/s: a running person.
MAX_WALKER_SPEED_M_S = 3.0
#: Coordinates in the workspace, m, and on the drawing surface, px: far beyond any real one.
MAX_COORDINATE_M = 1e4
MAX_SURFACE_PX = 1e5
#: Sample times, s: the page's clock counts from the page's load, so days at the most.
MAX_SAMPLE_TIME_S = 1e7
MAX_OBSTACLE_INDEX = 100_000
#: Waypoints in one edited route.
MAX_WAYPOINTS = 1_000
MAX_ID_CHARS = 64
_CONTROLS = ("estop", "pause", "resume", "undo", "release")
_KINDS = "hello, ack, stroke, route, control, set, add_obstacle, remove_obstacle"
# A JSON string literal (for the nesting scan: brackets inside strings do not nest).
_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"', re.DOTALL)
_LONG_NUMBER = re.compile(rf"\d{{{MAX_NUMBER_CHARS + 1},}}")
# +1 for a byte that opens an array or object, -1 for one that closes it.
_NEST_STEP = np.zeros(256, dtype=np.int32)
_NEST_STEP[[ord("["), ord("{")]] = 1
_NEST_STEP[[ord("]"), ord("}")]] = -1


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
    nothing. With a ``stroke_id`` the message carries the samples of that stroke from ``offset`` on
    (:class:`StrokeAssembly` joins them); without, it is the whole stroke."""

    samples: tuple[tuple[float, float, float], ...]
    width: float
    height: float
    robots: tuple[str, ...]
    pointer: str
    preview: bool = False
    stroke_id: int | None = None
    offset: int = 0


@dataclass(frozen=True)
class RouteMessage:
    """A route given by its waypoints in workspace metres, as the page's route editor sends it: the
    robot drives from where it is through exactly these (no significant points are taken). With
    ``preview`` nothing starts: the server replies with the plan it would make, tagged ``route_id``."""

    robot: str
    waypoints_m: tuple[tuple[float, float], ...]
    preview: bool = False
    route_id: int | None = None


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


ClientMessage = (
    Hello | Ack | StrokeMessage | RouteMessage | Control | SetParams | AddObstacle | RemoveObstacle
)


def _show(value: Any, limit: int = 40) -> str:
    """``repr(value)`` cut to ``limit`` characters: an error message never echoes a whole message."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _fields(doc: dict[str, Any], kind: str, required: set[str], optional: set[str]) -> None:
    missing = sorted(required - doc.keys())
    if missing:
        raise ProtocolError(f"{kind}: missing field(s): {', '.join(missing)}")
    unknown = sorted(doc.keys() - required - optional - {"type"})
    if unknown:
        more = f" and {len(unknown) - 5} more" if len(unknown) > 5 else ""
        raise ProtocolError(f"{kind}: unknown field(s): {', '.join(_show(k) for k in unknown[:5])}{more}")


def _number(value: Any, where: str, *, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ProtocolError(f"{where} must be a finite number, got {_show(value)}")
    if not low <= value <= high:
        raise ProtocolError(f"{where} must be within [{low:g}, {high:g}], got {_show(value)}")
    return float(value)


def _integer(value: Any, where: str, *, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ProtocolError(f"{where} must be an integer in [{low}, {high}], got {_show(value)}")
    return value


def _id(value: Any, where: str) -> str:
    if not isinstance(value, str) or not 0 < len(value) <= MAX_ID_CHARS:
        raise ProtocolError(f"{where} must be a robot id (a string of 1 to {MAX_ID_CHARS} characters)")
    return value


def _ids(value: Any, where: str) -> tuple[str, ...]:
    if not isinstance(value, list) or len(value) > MAX_ROBOTS_PER_STROKE:
        raise ProtocolError(f"{where} must be a list of at most {MAX_ROBOTS_PER_STROKE} robot ids")
    ids = tuple(_id(v, where) for v in value)
    if len(set(ids)) != len(ids):
        seen = collections.Counter(ids)
        twice = sorted(k for k, n in seen.items() if n > 1)
        raise ProtocolError(f"{where} names a robot more than once: {', '.join(map(_show, twice[:5]))}")
    return ids


def _point(value: Any, where: str, bound: float) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise ProtocolError(f"{where} must be [x, y], got {_show(value)}")
    return (
        _number(value[0], f"{where}[0]", low=-bound, high=bound),
        _number(value[1], f"{where}[1]", low=-bound, high=bound),
    )


def _samples(value: Any, *, may_be_empty: bool) -> tuple[tuple[float, float, float], ...]:
    """``[[u, v, t_s], ...]`` checked as a whole in compiled loops; a bad one is then found by index."""
    if may_be_empty and value == []:
        return ()
    if not isinstance(value, list) or not value:
        raise ProtocolError("stroke.samples must be a non-empty list of [u, v, t_s]")
    if len(value) > MAX_SAMPLES:
        raise ProtocolError(f"stroke has {len(value)} samples; at most {MAX_SAMPLES} are accepted")
    bounds = ((-MAX_SURFACE_PX, MAX_SURFACE_PX),) * 2 + ((0.0, MAX_SAMPLE_TIME_S),)
    if (
        set(map(type, value)) == {list}
        and set(map(len, value)) == {3}
        and set(map(type, itertools.chain.from_iterable(value))) <= {int, float}
    ):
        columns = [list(map(operator.itemgetter(j), value)) for j in range(3)]
        # No NaN can be here (the parser refuses it); an infinity (1e999) fails the bounds.
        if all(low <= min(c) and max(c) <= high for c, (low, high) in zip(columns, bounds, strict=True)):
            return tuple(zip(*columns, strict=True))
    for i, s in enumerate(value):  # something is wrong: say where
        if not isinstance(s, list) or len(s) != 3:
            raise ProtocolError(f"stroke.samples[{i}] must be [u, v, t_s], got {_show(s)}")
        for j, (v, (low_j, high_j)) in enumerate(zip(s, bounds, strict=True)):
            _number(v, f"stroke.samples[{i}][{j}]", low=low_j, high=high_j)
    raise AssertionError("unreachable: a sample failed the whole check but none failed alone")


def _prescan(text: str) -> None:
    """Refuse what would make the parser recurse deeply or build huge integers, before it runs: the
    text with its strings emptied is scanned for nesting and long numbers in compiled loops."""
    bare = _STRING.sub('""', text)
    if (long := _LONG_NUMBER.search(bare)) is not None:
        raise ProtocolError(f"a number of {len(long.group())} digits; at most {MAX_NUMBER_CHARS}")
    codes = np.frombuffer(bare.encode("utf-8", "surrogatepass"), dtype=np.uint8)
    depth = int(np.cumsum(_NEST_STEP[codes]).max(initial=0))
    if depth > MAX_DEPTH:
        raise ProtocolError(f"JSON nested {depth} deep; at most {MAX_DEPTH} levels are accepted")


def _refuse_constant(name: str) -> Any:
    raise ProtocolError(f"not valid JSON: {name} is not a number")


_DECODER = json.JSONDecoder(parse_constant=_refuse_constant)


def decode(text: str | bytes) -> ClientMessage:
    """One client message, checked; raises :class:`ProtocolError` with a message for the client, and
    nothing else, whatever ``text`` holds."""
    if isinstance(text, bytes | bytearray):
        raise ProtocolError("binary frames are not accepted: send JSON text")
    if not isinstance(text, str):
        raise ProtocolError("a message must be JSON text")
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_MESSAGE_BYTES:
        raise ProtocolError(f"message of {size} bytes is larger than {MAX_MESSAGE_BYTES}, the most accepted")
    _prescan(text)
    try:
        doc = _DECODER.decode(text)
    except json.JSONDecodeError as exc:
        raise ProtocolError(f"not valid JSON: {exc.msg} at column {exc.colno}") from None
    except RecursionError:  # not reachable past the nesting scan; kept so that nothing else escapes
        raise ProtocolError(f"JSON nested more than {MAX_DEPTH} deep") from None
    except (ValueError, UnicodeError) as exc:
        raise ProtocolError(f"not valid JSON: {_show(str(exc), 80)}") from None
    if not isinstance(doc, dict):
        raise ProtocolError("a message must be a JSON object with a type")
    return _message(doc)


def _message(doc: dict[str, Any]) -> ClientMessage:
    kind = doc.get("type")
    if kind == "hello":
        _fields(doc, kind, {"version"}, set())
        version = doc["version"]
        if type(version) is not int or version != PROTOCOL_VERSION:
            raise ProtocolError(
                f"protocol version {_show(version)} is not supported; this server speaks {PROTOCOL_VERSION}"
            )
        return Hello(PROTOCOL_VERSION)
    if kind == "ack":
        _fields(doc, kind, {"tick"}, set())
        return Ack(_integer(doc["tick"], "ack.tick", low=0, high=2**63 - 1))
    if kind == "stroke":
        return _stroke(doc)
    if kind == "route":
        _fields(doc, kind, {"robot", "waypoints_m"}, {"preview", "id"})
        points = doc["waypoints_m"]
        if not isinstance(points, list) or not 0 < len(points) <= MAX_WAYPOINTS:
            raise ProtocolError(f"route.waypoints_m must be a list of 1 to {MAX_WAYPOINTS} points [x, y]")
        preview = doc.get("preview", False)
        if not isinstance(preview, bool):
            raise ProtocolError(f"route.preview must be true or false, got {_show(preview)}")
        route_id = doc.get("id")
        return RouteMessage(
            robot=_id(doc["robot"], "route.robot"),
            waypoints_m=tuple(
                _point(p, f"route.waypoints_m[{i}]", MAX_COORDINATE_M) for i, p in enumerate(points)
            ),
            preview=preview,
            route_id=None if route_id is None else _integer(route_id, "route.id", low=0, high=2**53),
        )
    if kind == "control":
        _fields(doc, kind, {"action"}, {"robot"})
        if doc["action"] not in _CONTROLS:
            raise ProtocolError(
                f"control.action must be one of {', '.join(_CONTROLS)}, got {_show(doc['action'])}"
            )
        robot = doc.get("robot")
        return Control(doc["action"], None if robot is None else _id(robot, "control.robot"))
    if kind == "set":
        _fields(doc, kind, set(), {"tolerance_m", "speed_limits_m_s"})
        tol = doc.get("tolerance_m")
        limits = doc.get("speed_limits_m_s", {})
        if not isinstance(limits, dict) or len(limits) > MAX_ROBOTS_PER_STROKE:
            raise ProtocolError("set.speed_limits_m_s must be an object {robot id: m/s}")
        return SetParams(
            tolerance_m=None if tol is None else _number(tol, "set.tolerance_m", low=0.01, high=10.0),
            speed_limits_m_s=tuple(
                (
                    _id(k, "set.speed_limits_m_s"),
                    _number(v, f"set.speed_limits_m_s.{_show(k)}", low=0.05, high=10.0),
                )
                for k, v in limits.items()
            ),
        )
    if kind == "add_obstacle":
        _fields(doc, kind, {"center_m", "radius_m"}, {"velocity_m_s"})
        vel = doc.get("velocity_m_s")
        velocity = None
        if vel is not None:
            velocity = _point(vel, "add_obstacle.velocity_m_s", MAX_WALKER_SPEED_M_S)
            speed = math.hypot(*velocity)
            if not 0.0 < speed <= MAX_WALKER_SPEED_M_S:
                raise ProtocolError(
                    f"add_obstacle.velocity_m_s must have a speed in (0, {MAX_WALKER_SPEED_M_S:g}] m/s, "
                    f"got {speed:.3g} m/s"
                )
        return AddObstacle(
            center_m=_point(doc["center_m"], "add_obstacle.center_m", MAX_COORDINATE_M),
            radius_m=_number(doc["radius_m"], "add_obstacle.radius_m", low=0.05, high=5.0),
            velocity_m_s=velocity,
        )
    if kind == "remove_obstacle":
        _fields(doc, kind, {"kind", "index"}, set())
        if doc["kind"] not in ("static", "moving"):
            raise ProtocolError(f"remove_obstacle.kind must be static or moving, got {_show(doc['kind'])}")
        return RemoveObstacle(
            doc["kind"], _integer(doc["index"], "remove_obstacle.index", low=0, high=MAX_OBSTACLE_INDEX)
        )
    raise ProtocolError(f"unknown message type {_show(kind)}; known: {_KINDS}")


def _stroke(doc: dict[str, Any]) -> StrokeMessage:
    _fields(doc, "stroke", {"samples", "width", "height"}, {"robots", "pointer", "preview", "id", "offset"})
    preview = doc.get("preview", False)
    if not isinstance(preview, bool):
        raise ProtocolError(f"stroke.preview must be true or false, got {_show(preview)}")
    pointer = doc.get("pointer", "mouse")
    if pointer not in ("mouse", "pen", "touch"):
        raise ProtocolError(f"stroke.pointer must be mouse, pen or touch, got {_show(pointer)}")
    stroke_id = doc.get("id")
    if stroke_id is not None:
        stroke_id = _integer(stroke_id, "stroke.id", low=0, high=2**53)
    elif "offset" in doc:
        raise ProtocolError("stroke.offset needs stroke.id: the stroke the samples belong to")
    offset = _integer(doc.get("offset", 0), "stroke.offset", low=0, high=MAX_SAMPLES)
    return StrokeMessage(
        # The last piece of a stroke may bring no new samples (the finger lifted where it was).
        samples=_samples(doc["samples"], may_be_empty=offset > 0),
        width=_number(doc["width"], "stroke.width", low=1.0, high=MAX_SURFACE_PX),
        height=_number(doc["height"], "stroke.height", low=1.0, high=MAX_SURFACE_PX),
        robots=_ids(doc.get("robots", []), "stroke.robots"),
        pointer=pointer,
        preview=preview,
        stroke_id=stroke_id,
        offset=offset,
    )


class StrokeAssembly:
    """The strokes one connection is drawing, joined from their pieces (no I/O, not thread-safe: one
    connection's messages are taken in order).

    A piece with ``offset`` 0 starts its stroke (again); a later piece must start where the stroke
    ends. :meth:`add` returns the stroke so far as one :class:`StrokeMessage` (the newest piece's
    width, height, robots and pointer), and forgets a stroke once its final piece (``preview`` false)
    has come. At most :data:`MAX_OPEN_STROKES` are kept: a finger lifted with the connection lost
    leaves a stroke that is never finished."""

    def __init__(self) -> None:
        self._open: collections.OrderedDict[int, list[tuple[float, float, float]]] = collections.OrderedDict()

    def __len__(self) -> int:
        return len(self._open)

    def add(self, piece: StrokeMessage) -> StrokeMessage:
        """The whole stroke ``piece`` belongs to, so far.

        Raises:
            ProtocolError: the piece does not continue its stroke, or the stroke grew too long.
        """
        if piece.stroke_id is None:
            return piece
        sid = piece.stroke_id
        if piece.offset == 0:
            self._open.pop(sid, None)
            samples: list[tuple[float, float, float]] = []
        else:
            samples = self._open.pop(sid, [])  # refused pieces end their stroke: a resend starts at 0
            if piece.offset != len(samples):
                raise ProtocolError(
                    f"stroke {sid}: a piece from sample {piece.offset}, but the server has "
                    f"{len(samples)}: send the stroke again from offset 0"
                )
        if len(samples) + len(piece.samples) > MAX_SAMPLES:
            raise ProtocolError(
                f"stroke {sid} has {len(samples) + len(piece.samples)} samples; "
                f"at most {MAX_SAMPLES} are accepted"
            )
        samples.extend(piece.samples)
        if piece.preview:
            self._open[sid] = samples
            while len(self._open) > MAX_OPEN_STROKES:
                self._open.popitem(last=False)
        return replace(piece, samples=tuple(samples), offset=0)


def encode(message_type: str, /, **fields: Any) -> str:
    """A server message ``{"type": message_type, ...}`` as compact JSON.

    Raises:
        ValueError: a field holds a non-finite number (no NaN, infinity or a null in its place ever
            leaves the server: inputs are bounded so that none arises).
    """
    return json.dumps({"type": message_type, **fields}, separators=(",", ":"), allow_nan=False)
