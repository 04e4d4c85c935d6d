"""The robots' world: a workspace rectangle, static obstacles (circles, polygons, an occupancy grid) and
moving obstacles, packed as the on-line engine reads them (:meth:`World.kernel_arrays`). The distances
to them are the engine's (``fingerdrive.online.schemas.surfaces_at``), written once there.

An occupancy grid is the ROS ``map_server`` format as SLAM
tools save it (a YAML file naming a PGM image; see :func:`load_map`): its extent becomes the workspace
and its occupied cells static obstacles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from fingerdrive import _check
from fingerdrive._check import FloatArray
from fingerdrive.errors import FormatError, ParameterError
from fingerdrive.planning.mapping import Workspace

#: Directions in which an occupancy grid keeps its nearest obstacle per cell, like a range sensor's beams
#: (a robot between two walls feels both): the engine's map columns.
SECTORS = 8

__all__ = [
    "SECTORS",
    "Circle",
    "MovingObstacle",
    "OccupancyGrid",
    "Polygon",
    "World",
    "load_map",
    "read_pgm",
]


@dataclass(frozen=True)
class Circle:
    """A static disc: centre, m, and radius, m."""

    center_m: tuple[float, float]
    radius_m: float

    def __post_init__(self) -> None:
        _check.finite("circle center x_m", self.center_m[0], "m")
        _check.finite("circle center y_m", self.center_m[1], "m")
        _check.positive("circle radius_m", self.radius_m, "m")


@dataclass(frozen=True)
class Polygon:
    """A static simple polygon given by its vertices in order (either orientation), m."""

    vertices_m: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        v = _check.points("polygon vertices_m", self.vertices_m, min_rows=3, error=ParameterError)
        x, y = v[:, 0], v[:, 1]
        area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
        if area <= 1e-12:
            raise ParameterError(f"polygon vertices_m enclose no area: {v.tolist()}")

    @property
    def array(self) -> FloatArray:
        return np.array(self.vertices_m, dtype=np.float64)


@dataclass(frozen=True)
class MovingObstacle:
    """A disc moving at constant velocity, or looping along waypoints at constant speed.

    Attributes:
        radius_m: Radius, m.
        start_m: Position at time 0 (constant-velocity form), m.
        velocity_m_s: Constant velocity, m/s (constant-velocity form).
        waypoints_m: Closed loop it travels, starting at the first point (looping form), m.
        speed_m_s: Speed along the loop, m/s (looping form).
    """

    radius_m: float
    start_m: tuple[float, float] | None = None
    velocity_m_s: tuple[float, float] | None = None
    waypoints_m: tuple[tuple[float, float], ...] | None = None
    speed_m_s: float | None = None

    def __post_init__(self) -> None:
        _check.positive("moving obstacle radius_m", self.radius_m, "m")
        linear = self.start_m is not None and self.velocity_m_s is not None
        looping = self.waypoints_m is not None and self.speed_m_s is not None
        if linear == looping:
            raise ParameterError(
                "a moving obstacle needs either start_m and velocity_m_s, or waypoints_m and speed_m_s"
            )
        if looping:
            pts = _check.points(
                "moving obstacle waypoints_m", self.waypoints_m, min_rows=2, error=ParameterError
            )
            _check.non_negative("moving obstacle speed_m_s", self.speed_m_s or 0.0, "m/s")
            if np.hypot(*np.diff(np.vstack([pts, pts[:1]]), axis=0).T).sum() <= 0:
                raise ParameterError("moving obstacle waypoints_m must not all coincide")
        else:
            for name, value in (("start_m", self.start_m), ("velocity_m_s", self.velocity_m_s)):
                _check.points(f"moving obstacle {name}", [value], error=ParameterError)

    def state(self, time_s: float) -> tuple[FloatArray, FloatArray]:
        """Position, m, and velocity, m/s, at ``time_s``."""
        if self.start_m is not None and self.velocity_m_s is not None:
            v = np.array(self.velocity_m_s, dtype=np.float64)
            return np.array(self.start_m, dtype=np.float64) + v * time_s, v
        loop = np.array(self.waypoints_m, dtype=np.float64)
        loop = np.vstack([loop, loop[:1]])
        legs = np.hypot(*np.diff(loop, axis=0).T)
        ends = np.concatenate([[0.0], np.cumsum(legs)])
        speed = float(self.speed_m_s or 0.0)
        s = (speed * time_s) % ends[-1]
        i = int(np.clip(np.searchsorted(ends, s, side="right") - 1, 0, legs.size - 1))
        while legs[i] == 0.0:
            i = (i + 1) % legs.size
        direction = (loop[i + 1] - loop[i]) / legs[i]
        return loop[i] + direction * (s - ends[i]), direction * speed


def read_pgm(path: Path) -> NDArray[np.uint16]:
    """A PGM image (binary P5 or text P2, 8 or 16 bit) as a ``(rows, cols)`` array, row 0 at the top."""
    data = path.read_bytes()
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:
        while pos < len(data) and data[pos : pos + 1].isspace():
            pos += 1
        if data[pos : pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        start = pos
        while pos < len(data) and not data[pos : pos + 1].isspace():
            pos += 1
        tokens.append(data[start:pos])
        if not tokens[-1]:
            raise FormatError(f"{path}: truncated PGM header")
    magic, w, h, maxval = tokens[0], int(tokens[1]), int(tokens[2]), int(tokens[3])
    if magic not in (b"P5", b"P2") or w <= 0 or h <= 0 or not 0 < maxval < 65536:
        raise FormatError(f"{path}: not a PGM image (magic {magic!r}, {w}x{h}, maxval {maxval})")
    if magic == b"P2":
        values = np.array(data[pos:].split(), dtype=np.int64)
    else:
        pos += 1  # the single whitespace after maxval
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        available = (len(data) - pos) // dtype.itemsize
        values = np.frombuffer(data, dtype=dtype, count=min(w * h, available), offset=pos).astype(np.int64)
    if values.size < w * h:
        raise FormatError(f"{path}: PGM has {values.size} pixels, header says {w}x{h}")
    return (values[: w * h].reshape(h, w) * (255.0 / maxval)).round().astype(np.uint16)


def _parse_map_yaml(text: str, path: Path) -> dict[str, str]:
    """The flat ``key: value`` YAML that map_server writes (no YAML library needed for it)."""
    out: dict[str, str] = {}
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        key, sep, value = line.partition(":")
        if not sep:
            raise FormatError(f"{path}: cannot read line {raw!r} (expected key: value)")
        out[key.strip()] = value.strip().strip("'\"")
    return out


@dataclass(eq=False)
class OccupancyGrid:
    """Occupied cells of a map, with the nearest occupied point precomputed for every cell.

    Attributes:
        occupied: ``(rows, cols)`` bool, row 0 at the top (largest y), as in the image.
        resolution_m: Cell size, m.
        origin_m: Map position of the lower-left corner of the lower-left cell, m.
        max_range_m: Nearest-obstacle lookups are exact up to this distance; beyond it they report
            ``inf`` (the motor schemas ignore them anyway).
    """

    occupied: NDArray[np.bool_]
    resolution_m: float
    origin_m: tuple[float, float] = (0.0, 0.0)
    max_range_m: float = 2.0
    _nearest: FloatArray = field(init=False, repr=False)
    _distance: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        _check.positive("resolution_m", self.resolution_m, "m")
        _check.positive("max_range_m", self.max_range_m, "m")
        if self.occupied.ndim != 2 or min(self.occupied.shape) < 1:
            raise ParameterError(f"occupied must be a non-empty 2-D array, got shape {self.occupied.shape}")
        self._nearest, self._distance = self._nearest_field()

    @property
    def workspace(self) -> Workspace:
        rows, cols = self.occupied.shape
        return Workspace(
            x_m=self.origin_m[0],
            y_m=self.origin_m[1],
            width_m=cols * self.resolution_m,
            height_m=rows * self.resolution_m,
        )

    def cell_centers(self, rows: NDArray[np.intp], cols: NDArray[np.intp]) -> FloatArray:
        n_rows = self.occupied.shape[0]
        x = self.origin_m[0] + (cols + 0.5) * self.resolution_m
        y = self.origin_m[1] + (n_rows - rows - 0.5) * self.resolution_m
        return np.stack([x, y], axis=-1)

    def _cells(self, points: FloatArray) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.bool_]]:
        rows_n, cols_n = self.occupied.shape
        col = np.floor((points[..., 0] - self.origin_m[0]) / self.resolution_m).astype(np.intp)
        row = rows_n - 1 - np.floor((points[..., 1] - self.origin_m[1]) / self.resolution_m).astype(np.intp)
        inside = (col >= 0) & (col < cols_n) & (row >= 0) & (row < rows_n)
        return np.clip(row, 0, rows_n - 1), np.clip(col, 0, cols_n - 1), inside

    def is_occupied(self, points: FloatArray) -> NDArray[np.bool_]:
        """Occupied, or off the map (which counts as occupied)."""
        row, col, inside = self._cells(points)
        out: NDArray[np.bool_] = ~inside | self.occupied[row, col]
        return out

    def _nearest_field(self) -> tuple[FloatArray, FloatArray]:
        """For every cell and direction sector, the centre of the nearest occupied cell on an
        obstacle's boundary within ``max_range_m``: boundary cells are bucketed into tiles of that size,
        so each cell only looks at the tiles around its own."""
        occ = self.occupied
        rows_n, cols_n = occ.shape
        padded = np.pad(occ, 1, constant_values=False)
        interior = padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:] & occ
        b_rows, b_cols = np.nonzero(occ & ~interior)
        nearest = np.full((rows_n, cols_n, SECTORS, 2), np.nan)
        distance = np.full((rows_n, cols_n, SECTORS), np.inf)
        # Occupied cells are their own nearest obstacle in every direction.
        o_rows, o_cols = np.nonzero(occ)
        if b_rows.size == 0:
            return nearest, distance
        tile = max(1, math.ceil(self.max_range_m / self.resolution_m))
        tiles_r, tiles_c = rows_n // tile + 1, cols_n // tile + 1
        b_xy = self.cell_centers(b_rows, b_cols)
        b_tile = (b_rows // tile) * tiles_c + b_cols // tile
        order = np.argsort(b_tile, kind="stable")
        b_xy, b_tile = b_xy[order], b_tile[order]
        reach = self.max_range_m + self.resolution_m
        for tr in range(tiles_r):
            for tc in range(tiles_c):
                r0, c0 = tr * tile, tc * tile
                rr, cc = np.mgrid[r0 : min(r0 + tile, rows_n), c0 : min(c0 + tile, cols_n)]
                if rr.size == 0:
                    continue
                near_tiles = [
                    (tr + dr) * tiles_c + (tc + dc)
                    for dr in (-1, 0, 1)
                    for dc in (-1, 0, 1)
                    if 0 <= tr + dr < tiles_r and 0 <= tc + dc < tiles_c
                ]
                lo = np.searchsorted(b_tile, near_tiles, side="left")
                hi = np.searchsorted(b_tile, near_tiles, side="right")
                cand = np.concatenate([b_xy[a:b] for a, b in zip(lo, hi, strict=True)])
                if cand.size == 0:
                    continue
                rr, cc = rr.ravel(), cc.ravel()
                q = self.cell_centers(rr, cc)
                diff = cand[None, :, :] - q[:, None, :]
                d2 = (diff**2).sum(axis=-1)
                sector = (
                    np.floor((np.arctan2(diff[..., 1], diff[..., 0]) + np.pi) / (2 * np.pi) * SECTORS)
                ).astype(np.intp) % SECTORS
                for k in range(SECTORS):
                    masked = np.where((sector == k) & (d2 > 0), d2, np.inf)
                    best = masked.argmin(axis=1)
                    dist = np.sqrt(masked[np.arange(q.shape[0]), best])
                    ok = dist <= reach
                    nearest[rr[ok], cc[ok], k] = cand[best[ok]]
                    distance[rr[ok], cc[ok], k] = dist[ok]
        nearest[o_rows, o_cols] = self.cell_centers(o_rows, o_cols)[:, None, :]
        distance[o_rows, o_cols] = 0.0
        return nearest, distance


def load_map(
    yaml_path: str | Path, *, max_range_m: float = 2.0, unknown_is_occupied: bool = True
) -> OccupancyGrid:
    """Load a ROS ``map_server`` map: the YAML (``image``, ``resolution``, ``origin``, ``negate``,
    ``occupied_thresh``, ``free_thresh``, optional ``mode``) and the PGM it names.

    Cells follow map_server's trinary reading: occupancy ``p = (255 - v) / 255`` (``v / 255`` if
    ``negate``); ``p > occupied_thresh`` is occupied, ``p < free_thresh`` free, anything between unknown,
    and unknown counts as occupied unless ``unknown_is_occupied`` is false (robots keep off what the
    map has not seen). ``mode: raw`` reads pixel values >= 100 as occupied. ``origin``'s yaw is ignored,
    as map_server's consumers do. Only PGM images are read.

    Raises:
        FormatError: a missing or malformed file or field.
    """
    path = Path(yaml_path)
    try:
        meta = _parse_map_yaml(path.read_text(encoding="utf-8"), path)
    except OSError as exc:
        raise FormatError(f"cannot read map {path}: {exc.strerror}") from None
    try:
        image = path.parent / meta["image"]
        resolution = float(meta["resolution"])
        origin = [float(v) for v in meta["origin"].strip("[]").split(",")]
        negate = meta.get("negate", "0").strip().lower() in ("1", "true")
        occupied_thresh = float(meta.get("occupied_thresh", "0.65"))
        free_thresh = float(meta.get("free_thresh", "0.196"))
    except KeyError as exc:
        raise FormatError(f"{path}: missing field {exc.args[0]!r}") from None
    except ValueError as exc:
        raise FormatError(f"{path}: bad value: {exc}") from None
    mode = meta.get("mode", "trinary")
    if mode not in ("trinary", "scale", "raw"):
        raise FormatError(f"{path}: unknown mode {mode!r}")
    if len(origin) != 3 or not all(math.isfinite(v) for v in origin):
        raise FormatError(f"{path}: origin must be [x, y, yaw], got {meta['origin']!r}")
    if not resolution > 0:
        raise FormatError(f"{path}: resolution must be > 0 m, got {resolution}")
    if image.suffix.lower() != ".pgm":
        raise FormatError(f"{path}: only PGM map images are supported, got {image.name}")
    try:
        pixels = read_pgm(image).astype(np.float64)
    except OSError as exc:
        raise FormatError(f"cannot read map image {image}: {exc.strerror}") from None
    p = pixels / 255.0 if negate else (255.0 - pixels) / 255.0
    if not 0.0 <= free_thresh <= occupied_thresh <= 1.0:
        raise FormatError(
            f"{path}: need 0 <= free_thresh <= occupied_thresh <= 1, got {free_thresh}, {occupied_thresh}"
        )
    if mode == "raw":
        occupied = pixels >= 100
    else:
        occupied = ~(p < free_thresh) if unknown_is_occupied else p > occupied_thresh
    return OccupancyGrid(occupied, resolution, (origin[0], origin[1]), max_range_m)


@dataclass(frozen=True, eq=False)
class KernelArrays:
    """Static obstacles packed for the on-line engine: circles ``(C, 3)`` as ``x, y, r``; polygon edges
    ``(E, 5)`` as ``ax, ay, bx, by, polygon``; the grid's per-sector fields and ``rows, cols,
    resolution, origin x, origin y, present``."""

    circles: FloatArray
    edges: FloatArray
    n_polygons: int
    grid_nearest: FloatArray
    grid_distance: FloatArray
    grid_meta: FloatArray


@dataclass(eq=False)
class World:
    """Workspace and obstacles. The workspace boundary is itself an obstacle (a wall) to the schemas.

    Attributes:
        workspace: The rectangle robots must stay in (the map's extent when ``grid`` is given).
        circles, polygons: Static obstacles.
        moving: Moving obstacles.
        grid: An occupancy grid of further static obstacles, or ``None``.
    """

    workspace: Workspace
    circles: list[Circle] = field(default_factory=list)
    polygons: list[Polygon] = field(default_factory=list)
    moving: list[MovingObstacle] = field(default_factory=list)
    grid: OccupancyGrid | None = None

    def __post_init__(self) -> None:
        self._refresh()

    def _refresh(self) -> None:
        self._kernel: KernelArrays | None = None
        #: What other modules derive from the static obstacles (a planner's free space), by their key;
        #: emptied whenever a static obstacle is added or removed.
        self.derived: dict[object, object] = {}
        self._c_center = np.array([c.center_m for c in self.circles], dtype=np.float64).reshape(-1, 2)
        self._c_radius = np.array([c.radius_m for c in self.circles], dtype=np.float64)
        edges = [(p.array, np.roll(p.array, -1, axis=0)) for p in self.polygons]
        self._e_start = np.vstack([a for a, _ in edges]).reshape(-1, 2) if edges else np.zeros((0, 2))
        self._e_end = np.vstack([b for _, b in edges]).reshape(-1, 2) if edges else np.zeros((0, 2))
        self._e_owner = (
            np.concatenate([np.full(len(a), i) for i, (a, _) in enumerate(edges)]).astype(np.intp)
            if edges
            else np.zeros(0, np.intp)
        )

    def kernel_arrays(self) -> KernelArrays:
        """The static world as the compiled tick reads it (cached until an obstacle is added)."""
        if self._kernel is None:
            g = self.grid
            edges = np.column_stack([self._e_start, self._e_end, self._e_owner.astype(np.float64)])
            self._kernel = KernelArrays(
                circles=np.ascontiguousarray(
                    np.column_stack([self._c_center, self._c_radius]).reshape(-1, 3)
                ),
                edges=np.ascontiguousarray(edges.reshape(-1, 5)),
                n_polygons=len(self.polygons),
                grid_nearest=np.zeros(0) if g is None else g._nearest,
                grid_distance=np.zeros(0) if g is None else g._distance,
                grid_meta=np.zeros(6)
                if g is None
                else np.array([*g.occupied.shape, g.resolution_m, *g.origin_m, 1.0], dtype=np.float64),
            )
        return self._kernel

    def add_circle(self, circle: Circle) -> None:
        self.circles.append(circle)
        self._refresh()

    def add_polygon(self, polygon: Polygon) -> None:
        self.polygons.append(polygon)
        self._refresh()

    def add_moving(self, obstacle: MovingObstacle) -> None:
        self.moving.append(obstacle)  # moving obstacles are queried live: nothing cached to redo

    def remove_circle(self, index: int) -> None:
        del self.circles[index]
        self._refresh()

    def remove_moving(self, index: int) -> None:
        del self.moving[index]

    def moving_state(self, time_s: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Positions ``(Q, 2)``, m, velocities ``(Q, 2)``, m/s, and radii ``(Q,)``, m, at ``time_s``."""
        if not self.moving:
            return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0)
        states = [m.state(time_s) for m in self.moving]
        return (
            np.array([s[0] for s in states]),
            np.array([s[1] for s in states]),
            np.array([m.radius_m for m in self.moving]),
        )
