"""The in-memory heightmap: float32 heights in metres plus a description."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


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
        Horizontal spacing of the samples in metres (> 0).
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
    """

    heights: np.ndarray
    cell_size_m: float = 1.0
    source: str = ""
    format: str = ""
    nodata_mask: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)

    def __post_init__(self):
        self.heights = np.ascontiguousarray(self.heights, dtype=np.float32)
        if self.heights.ndim != 2:
            raise ValueError(f"heights must be 2-D, got shape {self.heights.shape}")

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
        return ((self.cols - 1) * self.cell_size_m, (self.rows - 1) * self.cell_size_m)

    @property
    def nodata_count(self) -> int:
        return 0 if self.nodata_mask is None else int(np.count_nonzero(self.nodata_mask))

    def describe(self) -> dict:
        """A plain-dict description (width, height, cell size, source, min/max, no-data)."""
        return {
            "width": self.cols,
            "height": self.rows,
            "cell_size_m": self.cell_size_m,
            "source": self.source,
            "format": self.format,
            "min_m": self.min_m,
            "max_m": self.max_m,
            "nodata_count": self.nodata_count,
            "notes": list(self.notes),
        }
