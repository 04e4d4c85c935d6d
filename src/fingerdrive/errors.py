"""Exceptions raised at fingerdrive's public edges.

Inside the 200 Hz loop nothing is raised: expected outcomes (goal reached, blocked) are status
values. These exceptions are for input that cannot be turned into a plan or a simulation.
"""

from __future__ import annotations

__all__ = [
    "FingerdriveError",
    "FormatError",
    "ParameterError",
    "PathError",
    "StrokeError",
    "UnknownPresetError",
]


class FingerdriveError(Exception):
    """Base class of every error fingerdrive raises on purpose."""


class ParameterError(FingerdriveError, ValueError):
    """A parameter is out of its range: the message names the field, the value, the bound and the unit."""


class StrokeError(FingerdriveError, ValueError):
    """Touch samples that cannot become a route (empty, non-finite, time running backwards, ...)."""


class PathError(FingerdriveError, ValueError):
    """Waypoints or control points that cannot form a path (too few, coincident, non-finite)."""


class FormatError(FingerdriveError, ValueError):
    """A file or message that does not follow its documented format (``docs/formats.md``)."""


class UnknownPresetError(FingerdriveError, LookupError):
    """A robot preset name that is not registered."""
