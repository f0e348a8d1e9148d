"""The in-memory heightmap: float32 heights in metres plus a description, and the
bilinear height lookup on it (:func:`terrain_height_at`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import HeightmapError


@dataclass(frozen=True)
class Decimation:
    """What :func:`~.terrain.decimate` did to a map (``Heightmap.decimation``)."""

    factor: int
    """Every ``factor``-th sample was kept in each direction (≥ 2)."""
    rms_m: float
    """RMS height error (metres) of bilinearly re-interpolating the kept samples at the
    original samples they span."""
    dropped_rows: int = 0
    """Trailing rows past the last multiple of ``factor`` that were dropped."""
    dropped_cols: int = 0
    """Trailing columns dropped likewise."""


@dataclass
class Heightmap:
    """A regular-grid height field.

    Attributes
    ----------
    heights : np.ndarray
        float32, shape (rows, cols), metres. Row 0 is the **north** edge,
        column 0 the west edge. Finite everywhere once a loader returns it
        (no-data is filled or rejected, never passed on).
    cell_size_m : float
        East-west spacing of the samples (between columns) in metres (> 0).
    source : str
        Where it came from: a file path or a generator description.
    format : str
        Format name (``"raw8"``, ``"raw16"``, ``"hgt"``, ``"ter"``, ``"image"``,
        ``"generated"``, ...).
    nodata_mask : np.ndarray or None
        bool, same shape as ``heights``: True where the source had no data
        (those samples were filled). None when the source had none.
    notes : list of str
        Human-readable remarks made while loading (e.g. "filled 12 no-data
        samples", "used the first of 3 channels").
    decimation : Decimation or None
        Set by :func:`~.terrain.decimate` on the map it returns (factor and
        RMS height error); None for a map that was not decimated.
    cell_size_y_m : float or None
        North-south spacing (between rows) in metres (> 0); None = square cells
        (``cell_size_m``). Geographic grids (SRTM, a GeoTIFF in degrees) have
        narrower east-west cells away from the equator.
    deposition_m : np.ndarray or None
        float32, same shape as ``heights``: metres laid down by erosion (≥ 0), set
        on an eroded map (``terrain.eroded``); None when not eroded.
    """

    heights: np.ndarray
    cell_size_m: float = 1.0
    source: str = ""
    format: str = ""
    nodata_mask: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)
    decimation: Decimation | None = None
    cell_size_y_m: float | None = None
    deposition_m: np.ndarray | None = None

    def __post_init__(self):
        self.heights = np.ascontiguousarray(self.heights, dtype=np.float32)
        if self.heights.ndim != 2:
            raise ValueError(f"heights must be 2-D, got shape {self.heights.shape}")
        rows, cols = self.heights.shape
        if rows < 2 or cols < 2:
            raise HeightmapError(self.source or "the heightmap", f"a {cols}×{rows} map is too "
                                 "small: a heightmap needs at least 2×2 samples")

    @property
    def cell_x_m(self) -> float:
        """East-west spacing (between columns), metres."""
        return float(self.cell_size_m)

    @property
    def cell_y_m(self) -> float:
        """North-south spacing (between rows), metres."""
        return float(self.cell_size_m if self.cell_size_y_m is None else self.cell_size_y_m)

    @property
    def cell_xy_m(self) -> tuple[float, float]:
        """(east-west, north-south) spacing, metres."""
        return self.cell_x_m, self.cell_y_m

    @property
    def cell_text(self) -> str:
        """The spacing in words: ``"30 m"`` (square) or ``"64.4 m E-W × 92.6 m N-S"``."""
        dx, dy = self.cell_xy_m
        if dx == dy:
            return f"{dx:.4g} m"
        return f"{dx:.4g} m E-W × {dy:.4g} m N-S"

    @property
    def rows(self) -> int:
        """Number of rows (north→south samples)."""
        return int(self.heights.shape[0])

    @property
    def cols(self) -> int:
        """Number of columns (west→east samples)."""
        return int(self.heights.shape[1])

    @property
    def width(self) -> int:
        """Samples west→east (= cols)."""
        return self.cols

    @property
    def height(self) -> int:
        """Samples north→south (= rows)."""
        return self.rows

    @property
    def min_m(self) -> float:
        return float(np.min(self.heights))

    @property
    def max_m(self) -> float:
        return float(np.max(self.heights))

    @property
    def range_m(self) -> float:
        """max − min in metres (0 for a flat map)."""
        return self.max_m - self.min_m

    @property
    def extent_m(self) -> tuple[float, float]:
        """(east-west, north-south) size in metres between the outer samples."""
        return ((self.cols - 1) * self.cell_x_m, (self.rows - 1) * self.cell_y_m)

    @property
    def nodata_count(self) -> int:
        return 0 if self.nodata_mask is None else int(np.count_nonzero(self.nodata_mask))


def cell_pair(cell) -> tuple[float, float]:
    """(east-west, north-south) spacing in metres from one spacing (square cells) or a pair."""
    if isinstance(cell, (tuple, list)):
        return float(cell[0]), float(cell[1])
    return float(cell), float(cell)


def terrain_height_at(heightmap: Heightmap, x_m: float, y_m: float) -> float:
    """Bilinear height (metres above the lowest sample) at map-centred (x, y).

    Outside the map the nearest edge is used. Reads only the four samples around
    the point (plus the map's minimum), so a streaming export of a large map can
    use it too.
    """
    h = heightmap.heights
    rows, cols = h.shape
    c = x_m / heightmap.cell_x_m + (cols - 1) / 2.0
    r = (rows - 1) / 2.0 - y_m / heightmap.cell_y_m
    c = min(max(c, 0.0), cols - 1.0)
    r = min(max(r, 0.0), rows - 1.0)
    c0 = min(int(c), cols - 2)
    r0 = min(int(r), rows - 2)
    tc, tr = c - c0, r - r0
    q = h[r0:r0 + 2, c0:c0 + 2].astype(np.float64) - heightmap.min_m
    top = q[0, 0] * (1 - tc) + q[0, 1] * tc
    bottom = q[1, 0] * (1 - tc) + q[1, 1] * tc
    return float(top * (1 - tr) + bottom * tr)
