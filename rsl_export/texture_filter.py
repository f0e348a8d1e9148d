"""Aqsis 1.8's texture filter at a texel centre, and the texture values that undo it.

Aqsis's ``texture()`` is an EWA Gaussian filter (``libs/tex/filtering/ewafilter.cpp``):
its covariance is the lookup's footprint plus a reconstruction variance of
1.3/(2π) texel², the weights are exp(−q) read from a 20-point table over 0..6
(linear between entries), a texel counts while q < −ln 0.05, and the sum is
normalised. A point lookup (a zero-area quad, as ``rtc_field`` makes) at a texel
centre of level 0 therefore returns (t₀ + w·Σ four neighbours) / (1 + 4w),
w = :data:`NEIGHBOUR_WEIGHT` ≈ 0.090 (the diagonals lie beyond the cut-off): a
one-texel peak of a field comes back a quarter of its height above the neighbours lower.

:func:`presharpen` solves that five-point system for the texel values (edges
clamped, as ``MakeTexture "clamp"``), so that Aqsis's lookups at the texel centres
return the samples themselves (to float32 rounding); ``tests/rsl_export`` checks it
in the real Aqsis.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["RECONSTRUCTION_VARIANCE", "NEIGHBOUR_WEIGHT", "point_lookup", "presharpen"]

#: Aqsis's reconstruction-filter variance, texel² (``reconsVar`` in ewafilter.cpp).
RECONSTRUCTION_VARIANCE = 1.3 / (2.0 * math.pi)
_TABLE_POINTS, _TABLE_MAX = 20, 6.0           # detail::negExpTable(20, 6)
_CUTOFF = -math.log(0.05)                     # CqTextureSampleOptions' truncAmount 0.05


def _neg_exp_table(x: float) -> float:
    """exp(−x) as Aqsis's table gives it (linear between its 20 entries; 0 from 6 on)."""
    if x >= _TABLE_MAX:
        return 0.0
    step = _TABLE_MAX / (_TABLE_POINTS - 1)
    i = int(x / step)
    t = x / step - i
    return (1 - t) * math.exp(-i * step) + t * math.exp(-(i + 1) * step)


def _weight(distance_sq: float) -> float:
    q = 0.5 * distance_sq / RECONSTRUCTION_VARIANCE
    return _neg_exp_table(q) if q < _CUTOFF else 0.0


#: Weight of each of the four edge neighbours against the centre's 1 (diagonals: 0).
NEIGHBOUR_WEIGHT = _weight(1.0)


def _neighbour_sum(t: np.ndarray) -> np.ndarray:
    p = np.pad(t, 1, mode="edge")
    return p[:-2, 1:-1] + p[2:, 1:-1] + p[1:-1, :-2] + p[1:-1, 2:]


def point_lookup(texels: np.ndarray) -> np.ndarray:
    """What Aqsis's point lookup returns at every texel centre of ``texels`` (rows, cols)."""
    t = np.asarray(texels, dtype=np.float64)
    w = NEIGHBOUR_WEIGHT
    return (t + w * _neighbour_sum(t)) / (1 + 4 * w)


def presharpen(values: np.ndarray, iterations: int = 16) -> np.ndarray:
    """Texel values whose :func:`point_lookup` is ``values`` (rows, cols), float32.

    Jacobi iteration t ← (1 + 4w)·v − w·Σ neighbours(t): the error shrinks by 4w ≈ 0.36
    an iteration, so 16 leave about 1e-7 of the values' range. Rows of ``values`` are
    processed whole (float32, two temporaries the size of the grid)."""
    v = np.asarray(values, dtype=np.float32)
    if v.ndim != 2 or min(v.shape) < 1:
        raise ValueError(f"presharpen needs a (rows, cols) grid, got shape {v.shape}")
    w = np.float32(NEIGHBOUR_WEIGHT)
    target = (np.float32(1) + 4 * w) * v
    t = v.copy()
    for _ in range(iterations):
        t = target - w * _neighbour_sum(t)
    return t.astype(np.float32)
