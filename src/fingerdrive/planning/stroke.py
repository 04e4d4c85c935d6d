"""Touch strokes: raw samples from a pad or screen, gesture classification and de-duplication.

A stroke is what one finger produced between touching and lifting: samples ``(u, v, t_s)`` in the
pad's own unit (metres, millimetres or pixels: only the ratio to the pad's width and height matters)
and seconds. This stage normalises them to pad fractions with y pointing up, the only form the
``mapping`` stage accepts. Pixels and pad units exist only here and in ``mapping``.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from fingerdrive import _check
from fingerdrive._check import FloatArray
from fingerdrive.errors import StrokeError

__all__ = [
    "Gesture",
    "GestureParams",
    "Pad",
    "Stroke",
    "classify",
    "distinct_indices",
]

IntArray = NDArray[np.intp]


@dataclass(frozen=True, kw_only=True)
class Pad:
    """The touch surface.

    Attributes:
        width: Width in the pad's own unit (the paper's pad: 0.06 m).
        height: Height in the same unit (the paper's pad: 0.04 m).
        y_down: True when ``v`` grows downwards (screens, most touchpads).
    """

    width: float
    height: float
    y_down: bool = True

    def __post_init__(self) -> None:
        _check.positive("pad.width", self.width, "pad units")
        _check.positive("pad.height", self.height, "pad units")

    @property
    def aspect(self) -> float:
        """Width over height."""
        return self.width / self.height


#: The touchpad of the paper (Sec. IV): 0.06 m x 0.04 m, origin top left.
PAPER_PAD = Pad(width=0.06, height=0.04, y_down=True)


class Gesture(enum.Enum):
    """What a stroke means to the supervisor (paper Sec. IV: tap selects, drag draws a route)."""

    TAP = "tap"
    DRAG = "drag"


@dataclass(frozen=True, kw_only=True)
class GestureParams:
    """Thresholds separating a tap from a drag.

    Attributes:
        tap_max_travel_fraction: A stroke whose travelled length is below this fraction of the pad
            width is a tap. Default 1/30: 2 mm on the paper's 60 mm pad (spec §2.2).
        tap_max_duration_s: A stroke shorter than this in time is a tap, s (spec §2.2: 0.2 s).
    """

    tap_max_travel_fraction: float = 1.0 / 30.0
    tap_max_duration_s: float = 0.2

    def __post_init__(self) -> None:
        _check.in_range("tap_max_travel_fraction", self.tap_max_travel_fraction, 0.0, 1.0)
        _check.non_negative("tap_max_duration_s", self.tap_max_duration_s, "s")


@dataclass(frozen=True, kw_only=True, eq=False)
class Stroke:
    """Validated touch samples of one finger.

    Attributes:
        pad: The surface the samples were taken on.
        samples: ``(N, 3)`` array of ``u, v, t_s`` as given (a private copy).
        clipped: Number of samples that lay outside the pad and were clipped onto its edge.
    """

    pad: Pad
    samples: FloatArray
    clipped: int = field(default=0)

    @classmethod
    def from_samples(cls, pad: Pad, samples: object) -> Stroke:
        """Validate samples ``[[u, v, t_s], ...]`` (``t_s`` may be omitted: then 0 for all).

        Raises:
            StrokeError: no samples, wrong shape, a non-finite value, or time going backwards.
        """
        try:
            arr = np.array(samples, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise StrokeError(f"samples must be rows of numbers [u, v, t_s]: {exc}") from None
        if arr.size == 0:
            raise StrokeError("a stroke needs at least one sample, got none")
        if arr.ndim != 2 or arr.shape[1] not in (2, 3):
            raise StrokeError(f"samples must have shape (N, 3) as [u, v, t_s], got {arr.shape}")
        if arr.shape[1] == 2:
            arr = np.column_stack([arr, np.zeros(arr.shape[0])])
        finite = np.isfinite(arr).all(axis=1)
        if not finite.all():
            row = int(np.flatnonzero(~finite)[0])
            raise StrokeError(f"sample {row} is not finite: {arr[row].tolist()}")
        dt = np.diff(arr[:, 2])
        if (dt < 0).any():
            row = int(np.flatnonzero(dt < 0)[0]) + 1
            raise StrokeError(
                f"sample times must not decrease: sample {row} has t_s={arr[row, 2]!r} "
                f"after t_s={arr[row - 1, 2]!r}"
            )
        outside = (arr[:, 0] < 0) | (arr[:, 0] > pad.width) | (arr[:, 1] < 0) | (arr[:, 1] > pad.height)
        return cls(pad=pad, samples=arr, clipped=int(outside.sum()))

    def __len__(self) -> int:
        return int(self.samples.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.samples[-1, 2] - self.samples[0, 2])

    def pad_fractions(self) -> FloatArray:
        """Samples as ``(N, 2)`` fractions of the pad in ``[0, 1]``, y up; outside samples clipped."""
        uv = self.samples[:, :2] / np.array([self.pad.width, self.pad.height])
        if self.pad.y_down:
            uv[:, 1] = 1.0 - uv[:, 1]
        out: FloatArray = np.clip(uv, 0.0, 1.0)
        return out

    def travel_fraction(self) -> float:
        """Length travelled by the finger, as a fraction of the pad width."""
        uv = self.pad_fractions() * np.array([self.pad.aspect, 1.0])
        return float(np.hypot(*np.diff(uv, axis=0).T).sum() / self.pad.aspect)


def classify(stroke: Stroke, params: GestureParams | None = None) -> Gesture:
    """Tap or drag (spec §2.2): a short travel, or a short but timed duration, is a tap.

    Strokes whose samples all carry the same time (files written without timing) are judged by their
    travel alone.
    """
    p = params or GestureParams()
    if stroke.travel_fraction() < p.tap_max_travel_fraction:
        return Gesture.TAP
    if 0.0 < stroke.duration_s < p.tap_max_duration_s:
        return Gesture.TAP
    return Gesture.DRAG


def distinct_indices(points: FloatArray) -> IntArray:
    """Indices of the samples that differ from their predecessor (the first is always kept).

    A finger resting still repeats its position; repeats carry no route information and would give
    zero-length vectors to the k-cosine detector (eq. 1).
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.shape[0] == 0:
        return np.zeros(0, dtype=np.intp)
    moved = (np.diff(pts, axis=0) != 0.0).any(axis=1)
    return np.concatenate([[0], np.flatnonzero(moved) + 1]).astype(np.intp)
