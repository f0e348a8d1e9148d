"""The terrain's smooth surface: the uniform bicubic B-spline of its samples.

Every back end renders this one surface: Blender's Catmull–Clark subdivision of the
sample grid converges to it (its limit surface on a regular grid), the RSL export
writes it as a B-spline ``PatchMesh``, and Cycles' *Cubic* image interpolation
evaluates it from a texture of its control points. Control points: the samples
(z = height − the lowest sample, metres) plus one phantom ring ``2·P_edge −
P_inner``, so the surface reaches the map's edge and is straight across it. Sample
(row r, col j) sits at span (r, j)'s start: x = (j − (cols−1)/2)·dx, y = ((rows−1)/2
− r)·dy, as everywhere in the model.

The smooth normal a layer's slope and aspect limits read (spec §4.3) is this
surface's normal: exact here (:func:`surface_normals`), independent of how finely a
renderer tessellates the surface.
"""

from __future__ import annotations

import numpy as np

from .heightmap import Heightmap
from .terrain_fields import FieldGrid

__all__ = ["control_points", "control_grid", "span_weights", "surface_heights",
           "surface_normals"]


def control_points(heightmap: Heightmap) -> np.ndarray:
    """(rows + 2, cols + 2) float64 control heights, rows north → south: the samples minus
    the lowest sample, and the phantom ring."""
    h = np.asarray(heightmap.heights, dtype=np.float64)
    h = h - h.min()
    rows, cols = h.shape
    c = np.empty((rows + 2, cols + 2))
    c[1:-1, 1:-1] = h
    c[0, 1:-1] = 2 * h[0] - h[1]
    c[-1, 1:-1] = 2 * h[-1] - h[-2]
    c[:, 0] = 2 * c[:, 1] - c[:, 2]
    c[:, -1] = 2 * c[:, -2] - c[:, -3]
    return c


def control_grid(heightmap: Heightmap) -> FieldGrid:
    """Where the control points sit, as a :class:`FieldGrid` (the phantom ring one cell
    outside the map): a texture of :func:`control_points` read at u′ = ½ + x·sx,
    v′ = ½ + y·sy (``FieldGrid.texel_scale``) with a uniform cubic B-spline filter
    (Cycles' *Cubic*) gives :func:`surface_heights`."""
    return FieldGrid(heightmap.cols + 2, heightmap.rows + 2, *heightmap.cell_xy_m)


def span_weights(u: np.ndarray, n_spans: int, derivative: bool = False):
    """Span index (0..n_spans−1) and the 4 uniform cubic B-spline weights at parameter
    ``u`` (d/du of them with ``derivative``)."""
    i = np.clip(np.floor(u).astype(np.int64), 0, n_spans - 1)
    t = u - i
    if derivative:
        w = np.stack([-3 * (1 - t) ** 2, 9 * t ** 2 - 12 * t, -9 * t ** 2 + 6 * t + 3,
                      3 * t ** 2], axis=-1) / 6.0
    else:
        w = np.stack([(1 - t) ** 3, 3 * t ** 3 - 6 * t ** 2 + 4,
                      -3 * t ** 3 + 3 * t ** 2 + 3 * t + 1, t ** 3], axis=-1) / 6.0
    return i, w


def _params(heightmap: Heightmap, xs, ys):
    rows, cols = heightmap.heights.shape
    dx, dy = heightmap.cell_xy_m
    u = np.clip(np.asarray(xs, dtype=np.float64) / dx + (cols - 1) / 2.0, 0.0, cols - 1.0)
    v = np.clip((rows - 1) / 2.0 - np.asarray(ys, dtype=np.float64) / dy, 0.0, rows - 1.0)
    return u, v


def _evaluate(c, iu, wu, iv, wv):
    tmp = sum(wu[None, :, k] * c[:, iu + k] for k in range(4))          # (rows+2, len(xs))
    return sum(wv[:, k, None] * tmp[iv + k, :] for k in range(4))       # (len(ys), len(xs))


def surface_heights(heightmap: Heightmap, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """z (metres above the lowest sample) of the surface at the grid ``xs`` (west → east,
    metres) × ``ys`` (north → south): (len(ys), len(xs)) float64."""
    rows, cols = heightmap.heights.shape
    u, v = _params(heightmap, xs, ys)
    iu, wu = span_weights(u, cols - 1)
    iv, wv = span_weights(v, rows - 1)
    return _evaluate(control_points(heightmap), iu, wu, iv, wv)


def surface_normals(heightmap: Heightmap, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Unit normals (object space, z up) of the surface at the grid ``xs`` × ``ys`` (as
    :func:`surface_heights`): (len(ys), len(xs), 3) float64, from the exact derivatives."""
    rows, cols = heightmap.heights.shape
    dx, dy = heightmap.cell_xy_m
    u, v = _params(heightmap, xs, ys)
    c = control_points(heightmap)
    iu, wu = span_weights(u, cols - 1)
    iv, wv = span_weights(v, rows - 1)
    _, du = span_weights(u, cols - 1, derivative=True)
    _, dv = span_weights(v, rows - 1, derivative=True)
    dz_dx = _evaluate(c, iu, du, iv, wv) / dx
    dz_dy = -_evaluate(c, iu, wu, iv, dv) / dy          # v runs south
    n = np.stack([-dz_dx, -dz_dy, np.ones_like(dz_dx)], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)
