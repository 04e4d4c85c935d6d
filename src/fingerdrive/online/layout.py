"""The layout of the tick's buffers, written once in ``layout.pxd``.

Compiled modules cimport its enums. This module gives the same names to Python (and to the engine run
interpreted) by reading that file, and the Python names of the members (:func:`names`; the parameter
vector's in order: :data:`PARAM_NAMES`).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np

_PXD = Path(__file__).with_name("layout.pxd")


def _read(text: str) -> tuple[dict[str, dict[str, int]], dict[str, tuple[str, ...]]]:
    enums: dict[str, dict[str, int]] = {}
    named: dict[str, list[str]] = {}
    current: dict[str, int] | None = None
    enum = ""
    for line in text.splitlines():
        head = re.match(r"cdef enum:\s*#\s*(\w+)", line)
        if head:
            enum = head.group(1)
            current = enums.setdefault(enum, {})
            named[enum] = []
            continue
        member = re.match(r"    ([A-Z][A-Z0-9_]*)\s*(?:#\s*(\w+))?\s*$", line)
        if member and current is not None:
            current[member.group(1)] = len(current)
            if member.group(2):
                named[enum].append(member.group(2))
        elif line.strip() and not line.startswith("#"):
            current = None
    return enums, {k: tuple(v) for k, v in named.items() if v}


ENUMS, _NAMES = _read(_PXD.read_text())
PARAM_NAMES = _NAMES["Param"]
globals().update({name: value for members in ENUMS.values() for name, value in members.items()})
__all__ = [name for members in ENUMS.values() for name in members]


def param_vector(values: Mapping[str, float], *, complete: bool = False) -> np.ndarray:
    """The engine's parameter vector from ``values`` by name (:data:`PARAM_NAMES`); the others 0, or,
    with ``complete``, every name must be given. An unknown name is a ``KeyError``."""
    unknown = set(values) - set(PARAM_NAMES)
    if unknown:
        raise KeyError(f"not engine parameters: {sorted(unknown)}")
    if complete:
        return np.array([float(values[k]) for k in PARAM_NAMES])
    return np.array([float(values.get(k, 0.0)) for k in PARAM_NAMES])


def names(enum: str) -> tuple[str, ...]:
    """The Python names of one enum's members in order (every member but ``*_COUNT`` has one)."""
    return _NAMES[enum]


def columns(enum: str) -> tuple[str, ...]:
    """The members of one enum of ``layout.pxd`` in order, without the closing ``*_COUNT``."""
    return tuple(name for name in ENUMS[enum] if not name.endswith("_COUNT"))
