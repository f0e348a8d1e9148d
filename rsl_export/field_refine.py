"""The analysis fields for Aqsis: refined and presharpened, so its texture filter keeps them.

Aqsis 1.8's ``texture()`` is an EWA (Gaussian) filter with a reconstruction variance of
about 0.2 texel² even for a point lookup (``texture_filter``): reading the fields'
samples at their texel centres returned (t₀ + 0.09·Σ four neighbours) / 1.36, so a
narrow flow channel (a 1–2 cell ridge of high flow) lost its peak and the layer that
follows it came out narrower than in Cycles, which interpolates the samples
bilinearly. The export therefore writes each field at ``k`` texels a cell — the
bilinear interpolation of the samples at ``k``·(cols − 1) + 1 by ``k``·(rows − 1) + 1
points, which the shader's own bilinear between texel centres reproduces exactly — and
presharpens those texels (``texture_filter.presharpen``) so that the lookups at their
centres return them exactly. ``k`` = :data:`REFINE` where the texture stays within
:data:`MAX_TEXELS` a side, less (at least 1) for big maps.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..terrain_model.terrain_fields import FieldGrid

__all__ = ["REFINE", "MAX_TEXELS", "refine_factor", "refined_grid", "refine_values"]

#: Texels per cell of the map in the exported field textures.
REFINE = 4
#: Largest side of an exported field texture.
MAX_TEXELS = 4096


def refine_factor(grid: FieldGrid) -> int:
    """Texels per cell for ``grid``: REFINE, or fewer (≥ 1) to keep MAX_TEXELS a side."""
    n = max(grid.cols, grid.rows) - 1
    return int(max(1, min(REFINE, (MAX_TEXELS - 1) // max(n, 1))))


def refined_grid(grid: FieldGrid, k: int) -> FieldGrid:
    """The grid of ``k`` texels a cell over the same map (same x0, y1 and extent)."""
    return dataclasses.replace(grid, cols=(grid.cols - 1) * k + 1, rows=(grid.rows - 1) * k + 1,
                               cell_x_m=grid.cell_x_m / k, cell_y_m=grid.cell_y_m / k)


def refine_values(values: np.ndarray, k: int) -> np.ndarray:
    """Bilinear interpolation of ``values`` (rows, cols) at ``k`` points a cell (the
    samples themselves kept exactly): float32 ((rows−1)k+1, (cols−1)k+1)."""
    v = np.asarray(values, dtype=np.float32)
    if k == 1:
        return v.copy()
    rows, cols = v.shape
    t = (np.arange(k, dtype=np.float32) / np.float32(k))
    # along the columns: each cell's k points, then the last sample
    left, right = v[:, :-1], v[:, 1:]
    wide = (left[:, :, None] * (1 - t) + right[:, :, None] * t).reshape(rows, (cols - 1) * k)
    wide = np.concatenate([wide, v[:, -1:]], axis=1)
    top, bottom = wide[:-1], wide[1:]
    tall = (top[:, None, :] * (1 - t)[None, :, None] + bottom[:, None, :] * t[None, :, None])
    tall = tall.reshape((rows - 1) * k, wide.shape[1])
    return np.concatenate([tall, wide[-1:]], axis=0).astype(np.float32)
