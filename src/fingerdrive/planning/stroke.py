"""Touch strokes: raw samples from a pad or screen, gesture classification, jitter filtering and
de-duplication.

A stroke is what one finger produced between touching and lifting: samples ``(u, v, t_s)`` in the
pad's own unit (metres, millimetres or pixels: only the ratio to the pad's width and height matters)
and seconds. This stage normalises them to pad fractions with y pointing up, the only form the
``mapping`` stage accepts. Pixels and pad units exist only here and in ``mapping``.

A route may be read through the 1€ filter (:class:`OneEuro`; Casiez, Roussel & Vogel, "1€ Filter: a
simple speed-based low-pass filter for noisy input in interactive systems", CHI 2012): a low-pass
filter whose cut-off rises with the finger's speed, so that a jittery sensor's noise where the finger
slows does not become waypoints, while a fast stroke lags little. It cuts corners by its lag, so it is
off by default (``PlanParams.touch_filter``; decision 0035).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from fingerdrive import _check
from fingerdrive._check import FloatArray
from fingerdrive.errors import StrokeError

__all__ = [
    "Gesture",
    "GestureParams",
    "OneEuro",
    "Pad",
    "Stroke",
    "classify",
    "distinct_indices",
    "one_euro",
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


@dataclass(frozen=True, kw_only=True)
class OneEuro:
    """The 1€ filter's parameters (Casiez et al. 2012), in pad heights, so that one setting suits
    every pad and screen.

    Attributes:
        min_cutoff_hz: Cut-off frequency of the position filter with the finger at rest, Hz: it sets
            how much jitter is left where the finger is slow.
        beta: How fast the cut-off rises with the finger's speed, Hz per (pad height/s): it sets the lag
            of a fast stroke.
        d_cutoff_hz: Cut-off frequency of the speed estimate, Hz (the paper's 1 Hz).
    """

    min_cutoff_hz: float = 1.0
    beta: float = 4.0
    d_cutoff_hz: float = 1.0

    def __post_init__(self) -> None:
        _check.in_range("min_cutoff_hz", self.min_cutoff_hz, 1e-3, 1e4, "Hz")
        _check.in_range("beta", self.beta, 0.0, 1e6, "Hz/(pad height/s)")
        _check.in_range("d_cutoff_hz", self.d_cutoff_hz, 1e-3, 1e4, "Hz")


#: The shortest sample period the filter takes, s: 1 kHz, beyond any touch sensor's rate.
MIN_PERIOD_S = 1e-3


def one_euro(xy: FloatArray, t_s: FloatArray, params: OneEuro) -> FloatArray:
    """``xy`` (``(N, 2)``, pad heights) through the 1€ filter at the sample times ``t_s``, s.

    One cut-off for both axes, from the speed's magnitude, so a fast stroke is not bent towards
    one axis. A sample at the time of the one before it (a coalesced touch event) is taken a median
    sample period later, and none less than ``MIN_PERIOD_S`` after the one before. Samples without
    timing (all at one time) are returned as they are. The last sample is kept where it is: it is
    where the finger lifted, the route's goal.
    """
    out = np.array(xy, dtype=np.float64)
    n = out.shape[0]
    dt = np.diff(np.asarray(t_s, dtype=np.float64))
    if n < 3 or not (dt > 0).any():
        return out
    dt = np.maximum(np.where(dt > 0, dt, float(np.median(dt[dt > 0]))), MIN_PERIOD_S)
    two_pi = 2.0 * math.pi
    x, y = float(out[0, 0]), float(out[0, 1])
    dx = dy = 0.0
    for i in range(1, n - 1):
        step = float(dt[i - 1])
        a_d = 1.0 / (1.0 + 1.0 / (two_pi * params.d_cutoff_hz * step))
        dx += a_d * ((out[i, 0] - x) / step - dx)
        dy += a_d * ((out[i, 1] - y) / step - dy)
        cutoff = params.min_cutoff_hz + params.beta * math.hypot(dx, dy)
        a = 1.0 / (1.0 + 1.0 / (two_pi * cutoff * step))
        x += a * (out[i, 0] - x)
        y += a * (out[i, 1] - y)
        out[i, 0], out[i, 1] = x, y
    return out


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

    def pad_fractions(self, smoothing: OneEuro | None = None) -> FloatArray:
        """Samples as ``(N, 2)`` fractions of the pad in ``[0, 1]``, y up; outside samples clipped;
        through the 1€ filter (:func:`one_euro`) with ``smoothing``, or as they are with ``None``."""
        uv = self.samples[:, :2] / np.array([self.pad.width, self.pad.height])
        if self.pad.y_down:
            uv[:, 1] = 1.0 - uv[:, 1]
        out: FloatArray = np.clip(uv, 0.0, 1.0)
        if smoothing is not None:
            heights = np.array([self.pad.aspect, 1.0])
            out[1:-1] = (one_euro(out * heights, self.samples[:, 2], smoothing) / heights)[1:-1]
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
