"""Reading strokes and writing plans as JSON (``docs/formats.md``; JSON Schemas in ``schemas/``).

Decoding checks every field once, here at the edge, and names the field that is wrong; unknown fields
are refused so that a misspelt one is not silently ignored.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from fingerdrive.errors import FormatError, ParameterError, StrokeError
from fingerdrive.planning.mapping import Workspace
from fingerdrive.planning.plan import Plan
from fingerdrive.planning.stroke import Pad, Stroke

__all__ = ["FORMAT_VERSION", "StrokeFile", "load_json", "parse_stroke", "plan_to_json", "schema"]

FORMAT_VERSION = 1


@dataclass(frozen=True, kw_only=True, eq=False)
class StrokeFile:
    """A decoded stroke file: the stroke and the optional workspace and start pose it carries."""

    stroke: Stroke
    workspace: Workspace | None
    start_pose: tuple[float, float, float] | None


def schema(name: str) -> dict[str, Any]:
    """The JSON Schema ``name`` (``stroke`` or ``plan``) shipped with the package."""
    text = resources.files("fingerdrive").joinpath("io", "schemas", f"{name}.schema.json").read_text("utf-8")
    loaded: dict[str, Any] = json.loads(text)
    return loaded


def load_json(path: str | Path) -> Any:
    """Read a JSON file, turning I/O and syntax errors into one-line FormatErrors."""
    try:
        text = Path(path).read_text("utf-8")
    except OSError as exc:
        raise FormatError(f"cannot read {path}: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise FormatError(f"{path} is not UTF-8 text") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise FormatError(
            f"{path} is not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}"
        ) from None


def _object(value: Any, where: str, required: set[str], optional: set[str]) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise FormatError(f"{where} must be an object, got {type(value).__name__}")
    missing = sorted(required - value.keys())
    if missing:
        raise FormatError(f"{where} is missing field(s): {', '.join(missing)}")
    unknown = sorted(value.keys() - required - optional)
    if unknown:
        raise FormatError(f"{where} has unknown field(s): {', '.join(unknown)}")
    return value


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise FormatError(f"{where} must be a finite number, got {value!r}")
    return float(value)


def parse_workspace(doc: Any, where: str) -> Workspace:
    """Decode ``{"x_m", "y_m", "width_m", "height_m"}``; ``where`` names it in errors."""
    keys = {"x_m", "y_m", "width_m", "height_m"}
    ws = _object(doc, where, keys, set())
    try:
        return Workspace(**{k: _number(ws[k], f"{where}.{k}") for k in keys})
    except ParameterError as exc:
        raise FormatError(f"{where}: {exc}") from None


def parse_stroke(doc: Any) -> StrokeFile:
    """Decode a stroke document (``docs/formats.md`` § Stroke)."""
    top = _object(doc, "stroke", {"pad", "samples"}, {"workspace", "start_pose", "format_version"})
    if "format_version" in top and top["format_version"] != FORMAT_VERSION:
        raise FormatError(f"stroke.format_version must be {FORMAT_VERSION}, got {top['format_version']!r}")
    pad_doc = _object(top["pad"], "stroke.pad", {"width", "height"}, {"y_down"})
    y_down = pad_doc.get("y_down", True)
    if not isinstance(y_down, bool):
        raise FormatError(f"stroke.pad.y_down must be true or false, got {y_down!r}")
    try:
        pad = Pad(
            width=_number(pad_doc["width"], "stroke.pad.width"),
            height=_number(pad_doc["height"], "stroke.pad.height"),
            y_down=y_down,
        )
    except ParameterError as exc:
        raise FormatError(f"stroke: {exc}") from None
    samples = top["samples"]
    if not isinstance(samples, list):
        raise FormatError(f"stroke.samples must be a list of [u, v, t_s], got {type(samples).__name__}")
    for i, row in enumerate(samples):
        if not isinstance(row, list) or len(row) != 3:
            raise FormatError(f"stroke.samples[{i}] must be [u, v, t_s], got {row!r}")
        for j, x in enumerate(row):
            _number(x, f"stroke.samples[{i}][{j}]")
    try:
        stroke = Stroke.from_samples(pad, np.array(samples, dtype=np.float64).reshape(-1, 3))
    except StrokeError as exc:
        raise FormatError(f"stroke.samples: {exc}") from None
    workspace = parse_workspace(top["workspace"], "stroke.workspace") if "workspace" in top else None
    start_pose = None
    if "start_pose" in top:
        sp = top["start_pose"]
        if not isinstance(sp, list) or len(sp) != 3:
            raise FormatError(f"stroke.start_pose must be [x_m, y_m, heading_rad], got {sp!r}")
        x, y, h = (_number(v, f"stroke.start_pose[{i}]") for i, v in enumerate(sp))
        start_pose = (x, y, h)
    return StrokeFile(stroke=stroke, workspace=workspace, start_pose=start_pose)


def _rows(a: np.ndarray) -> list[Any]:
    out: list[Any] = a.tolist()
    return out


def plan_to_json(plan: Plan, *, robot: str, mapping: str) -> dict[str, Any]:
    """The plan document (``docs/formats.md`` § Plan)."""
    from fingerdrive import __version__

    prof = plan.profile
    return {
        "format_version": FORMAT_VERSION,
        "fingerdrive_version": __version__,
        "robot": robot,
        "mapping": mapping,
        "tolerance_m": plan.tolerance_m,
        "length_m": plan.length_m,
        "duration_s": prof.duration_s,
        "start_heading_rad": plan.start_heading_rad,
        "mapped_stroke_m": _rows(plan.mapped_stroke_m),
        "waypoints_m": _rows(plan.waypoints_m),
        "waypoint_sample_indices": _rows(plan.waypoint_sample_indices),
        "segments_m": _rows(plan.segments_m),
        "profile": {
            "s_m": _rows(prof.s_m),
            "time_s": _rows(prof.time_s),
            "speed_m_s": _rows(prof.speed_m_s),
            "left_wheel_m_s": _rows(prof.left_wheel_m_s),
            "right_wheel_m_s": _rows(prof.right_wheel_m_s),
            "curvature_1_m": _rows(prof.curvature_1_m),
        },
    }
