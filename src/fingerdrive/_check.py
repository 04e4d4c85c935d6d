"""Validation helpers shared by the parameter objects and the public entry points.

Every message names the field, the value, the constraint and the unit, e.g.
``max_wheel_speed_m_s must be > 0 m/s, got -0.3``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fingerdrive.errors import ParameterError, PathError

FloatArray = NDArray[np.float64]


def _unit_suffix(unit: str) -> str:
    return f" {unit}" if unit else ""


def finite(name: str, value: float, unit: str = "") -> float:
    # A string such as "1.5" would convert, and True would be 1: neither is a number of metres.
    if isinstance(value, str | bytes | bool):
        raise ParameterError(f"{name} must be a number{_unit_suffix(unit)}, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number{_unit_suffix(unit)}, got {value!r}") from None
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be a finite number{_unit_suffix(unit)}, got {value!r}")
    return v


def positive(name: str, value: float, unit: str = "") -> float:
    v = finite(name, value, unit)
    if v <= 0.0:
        raise ParameterError(f"{name} must be > 0{_unit_suffix(unit)}, got {value!r}")
    return v


def non_negative(name: str, value: float, unit: str = "") -> float:
    v = finite(name, value, unit)
    if v < 0.0:
        raise ParameterError(f"{name} must be >= 0{_unit_suffix(unit)}, got {value!r}")
    return v


def in_range(name: str, value: float, low: float, high: float, unit: str = "") -> float:
    v = finite(name, value, unit)
    if not low <= v <= high:
        raise ParameterError(f"{name} must be in [{low}, {high}]{_unit_suffix(unit)}, got {value!r}")
    return v


def positive_int(name: str, value: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ParameterError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def boolean(name: str, value: Any) -> bool:
    # A scenario's "false" is a non-empty string, and would switch the option on.
    if not isinstance(value, bool | np.bool_):
        raise ParameterError(f"{name} must be true or false, got {value!r}")
    return bool(value)


def one_of(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ParameterError(f"{name} must be one of {', '.join(allowed)}; got {value!r}")
    return str(value)


def points(
    name: str,
    value: Any,
    *,
    min_rows: int = 1,
    error: type[Exception] = PathError,
    copy: bool = True,
    finite: bool = True,
) -> FloatArray:
    """Return ``value`` as an ``(N, 2) float64`` C-contiguous array of finite numbers, or raise ``error``.

    ``copy=False`` returns ``value`` itself when it already is such an array (for read-only callers);
    ``finite=False`` leaves the finiteness check to a caller that does it more cheaply.
    """
    try:
        arr = np.array(value, dtype=np.float64, order="C", copy=True if copy else None)
    except (TypeError, ValueError) as exc:
        raise error(f"{name} must be an (N, 2) array of numbers: {exc}") from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise error(f"{name} must have shape (N, 2), got {arr.shape}")
    if arr.shape[0] < min_rows:
        raise error(f"{name} needs at least {min_rows} point(s), got {arr.shape[0]}")
    # One reduction decides the common case: a sum is finite only if every term is, or it overflowed
    # (huge finite coordinates) or met inf and -inf: expected, hence no warning.
    if finite:
        with np.errstate(over="ignore", invalid="ignore"):
            total = float(arr.sum())
        if not math.isfinite(total) and (bad := ~np.isfinite(arr).all(axis=1)).any():
            row = int(np.flatnonzero(bad)[0])
            raise error(f"{name} has a non-finite value at row {row}: {arr[row].tolist()}")
    return arr
