"""Terrain-analysis fields a layer can be placed by: flow, curvature, exposure, deposition.

Computed once per terrain from its final heights (after decimation and erosion) at
the samples (``analysis``; deposition from ``erosion``, 0 without it), and looked up
at any surface point by **bilinear interpolation of the samples** — the same lookup in
every back end:

* the reference: :func:`sample_at` (x, y of object-space points);
* Cycles: one float image per field, Image Texture *Linear* at
  u′ = ½ + x/(cols·dx), v′ = ½ + y/(rows·dy) (texel centres = samples), read from the
  object position — so the fields survive subdivision and the adaptive path (a coarse
  carrier mesh displaced by the height texture) exactly, which a mesh attribute on the
  carrier would not;
* RSL: ``rtc_<field>.tex``, four point lookups at texel centres, bilinear in the shader.

Units (:data:`~.layers.FIELD_UNITS`): flow = log10(1 + upslope area / cell area) (0 on
ridges, about log10 of the cells drained in valleys); curvature = mean curvature, 1/m,
convex positive; exposure = sky-view factor 0..1; deposition = metres laid down by
erosion. Aspect needs no field: every back end takes it from the shading normal.
"""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np

from .heightmap import Heightmap
from .layers import FIELD_QUANTITIES

__all__ = ["FieldGrid", "field_grid", "compute_fields", "sample_at", "EXPOSURE_DIRECTIONS"]

_F32 = np.float32
#: Azimuths of the exposure (sky-view) estimate.
EXPOSURE_DIRECTIONS = 16


@dataclasses.dataclass(frozen=True)
class FieldGrid:
    """Where the samples of a ``cols × rows`` map sit (metres, object space, centred)."""

    cols: int
    rows: int
    cell_x_m: float
    cell_y_m: float

    @property
    def x0(self) -> float:
        """x of the west column."""
        return -(self.cols - 1) / 2.0 * self.cell_x_m

    @property
    def y1(self) -> float:
        """y of the north row."""
        return (self.rows - 1) / 2.0 * self.cell_y_m

    @property
    def texel_scale(self) -> tuple:
        """(1/(cols·dx), 1/(rows·dy)): u′ = ½ + x·sx, v′ = ½ + y·sy (v′ = 1 north)."""
        return 1.0 / (self.cols * self.cell_x_m), 1.0 / (self.rows * self.cell_y_m)


def field_grid(heightmap: Heightmap) -> FieldGrid:
    return FieldGrid(heightmap.cols, heightmap.rows, *heightmap.cell_xy_m)


#: The last computed fields: (heights digest, spacing, name) → array.
_CACHE: dict = {}
_CACHE_KEEP = 8


def _digest(heightmap: Heightmap) -> str:
    h = hashlib.sha256()
    h.update(repr((heightmap.heights.shape, heightmap.cell_xy_m)).encode())
    h.update(heightmap.heights.tobytes())
    if heightmap.deposition_m is not None:
        h.update(np.ascontiguousarray(heightmap.deposition_m, _F32).tobytes())
    return h.hexdigest()


def _compute(heightmap: Heightmap, name: str) -> np.ndarray:
    from . import analysis

    h, cell = heightmap.heights, heightmap.cell_xy_m
    if name == "flow":
        return analysis.flow_log(analysis.flow_accumulation(h, cell), cell)
    if name == "curvature":
        return analysis.curvature(h, cell)
    if name == "exposure":
        return analysis.exposure(h, cell, directions=EXPOSURE_DIRECTIONS)
    if name == "deposition":
        if heightmap.deposition_m is None:
            return np.zeros(h.shape, _F32)
        return np.ascontiguousarray(heightmap.deposition_m, _F32)
    raise ValueError(f"unknown field {name!r} (one of {', '.join(FIELD_QUANTITIES)})")


def compute_fields(heightmap: Heightmap, names=FIELD_QUANTITIES) -> dict:
    """``{name: float32 (rows, cols)}`` for ``names`` (kept for the same terrain)."""
    key0 = _digest(heightmap)
    out = {}
    for name in names:
        key = (key0, name)
        hit = _CACHE.get(key)
        if hit is None:
            hit = _compute(heightmap, name)
            hit.setflags(write=False)
            if len(_CACHE) >= _CACHE_KEEP:
                _CACHE.pop(next(iter(_CACHE)))
            _CACHE[key] = hit
        out[name] = hit
    return out


def field_notes(heightmap: Heightmap, names) -> list:
    """Remarks on fields that cannot mean much for this terrain."""
    if "deposition" in names and heightmap.deposition_m is None:
        return ["deposition limits: the terrain is not eroded ([terrain.erosion] is off), so "
                "deposition is 0 everywhere"]
    return []


def sample_at(values: np.ndarray, grid: FieldGrid, points) -> np.ndarray:
    """Bilinear interpolation of the samples ``values`` (rows, cols; row 0 north) at the
    x, y of object-space ``points`` (..., 3), clamped to the map; float32 (...)."""
    p = np.asarray(points, dtype=np.float64)
    v = np.asarray(values, dtype=_F32)
    c = np.clip((p[..., 0] - grid.x0) / grid.cell_x_m, 0.0, grid.cols - 1)
    r = np.clip((grid.y1 - p[..., 1]) / grid.cell_y_m, 0.0, grid.rows - 1)
    c0 = np.minimum(np.floor(c).astype(np.int64), grid.cols - 2)
    r0 = np.minimum(np.floor(r).astype(np.int64), grid.rows - 2)
    fc = (c - c0).astype(_F32)
    fr = (r - r0).astype(_F32)
    top = v[r0, c0] * (1 - fc) + v[r0, c0 + 1] * fc
    bottom = v[r0 + 1, c0] * (1 - fc) + v[r0 + 1, c0 + 1] * fc
    return (top * (1 - fr) + bottom * fr).astype(_F32)
