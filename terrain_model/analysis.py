"""Terrain analysis fields from final heights: flow accumulation, curvature,
aspect and exposure (sky-view factor).

Every function takes ``heights`` (2-D, metres, row 0 = north, column 0 =
west) and ``cell_xy_m`` — (east-west, north-south) spacing in metres, or one
number for square cells — and returns float32 arrays of the map's shape,
computed with the true spacings. Pure numpy, vectorised (loops run over
flow-path levels, flat fronts or sample directions, never over cells),
deterministic.
"""

from __future__ import annotations

import math
import numbers
from typing import NamedTuple

import numpy as np

from .errors import FieldError
from .heightmap import cell_pair

__all__ = ["flow_receivers", "flow_accumulation", "flow_log", "curvature", "aspect", "Aspect",
           "exposure", "FLAT_SLOPE"]

_F32 = np.float32
#: Rise over run below which a cell counts as flat for :func:`aspect`.
FLAT_SLOPE = 1e-6
#: Horizon samples of :func:`exposure`: every cell out to this many steps, then each
#: ``_SAMPLE_GROWTH`` times further than the last.
_DENSE_STEPS = 8
_SAMPLE_GROWTH = 1.15


def _cells(cell_xy_m) -> tuple[float, float]:
    try:
        dx, dy = cell_pair(cell_xy_m)
    except (TypeError, ValueError):
        raise FieldError("cell_xy_m", f"{cell_xy_m!r} is not a spacing in metres") from None
    if not (math.isfinite(dx) and math.isfinite(dy) and dx > 0 and dy > 0):
        raise FieldError("cell_xy_m", f"{cell_xy_m!r} must be finite and > 0")
    return dx, dy


def _heights(heights) -> np.ndarray:
    h = np.ascontiguousarray(heights, dtype=_F32)
    if h.ndim != 2 or min(h.shape) < 2:
        raise FieldError("heights", f"shape {h.shape} is not 2-D (rows, cols) of at least 2×2")
    if not np.isfinite(h).all():
        raise FieldError("heights", "contain NaN or infinite values")
    return h


# --------------------------------------------------------------------------
# Flow: D8 receivers with flats routed to their outlets, then accumulation
# --------------------------------------------------------------------------

#: D8 neighbour offsets (row, col): axis neighbours first, so ties go to them.
_D8 = ((0, 1), (0, -1), (-1, 0), (1, 0), (-1, 1), (1, 1), (1, -1), (-1, -1))


def _shift_slices(di, dj, rows, cols):
    """(slice of cells, slice of their neighbours at (+di, +dj)) inside the map."""
    def axis(d, n):
        return (slice(0, n - d), slice(d, n)) if d >= 0 else (slice(-d, n), slice(0, n + d))
    (ra, rb), (ca, cb) = axis(di, rows), axis(dj, cols)
    return (ra, ca), (rb, cb)


def _steepest(h, dx, dy):
    """Index (0..7 in :data:`_D8`) of the steepest lower neighbour, −1 where none;
    and a mask of cells with an equal-height neighbour."""
    rows, cols = h.shape
    best = np.zeros(h.shape, _F32)
    which = np.full(h.shape, -1, np.int8)
    equal = np.zeros(h.shape, bool)
    diag = math.hypot(dx, dy)
    for k, (di, dj) in enumerate(_D8):
        a, b = _shift_slices(di, dj, rows, cols)
        dist = diag if di and dj else (dx if dj else dy)
        slope = h[a] - h[b]
        equal[a] |= slope == 0
        slope *= _F32(1.0 / dist)
        steeper = slope > best[a]
        best[a][steeper] = slope[steeper]
        which[a][steeper] = k
    return which, equal


def _route_flats(h, rcv, undrained, seeds):
    """Breadth-first from ``seeds`` (flat indices) over equal-height ``undrained``
    cells: each reached cell drains to the neighbour that reached it."""
    rows, cols = h.shape
    hf = h.ravel()
    front = seeds
    while front.size:
        r, c = np.divmod(front, cols)
        claimed = []
        for di, dj in _D8:
            rr, cc = r + di, c + dj
            ok = (rr >= 0) & (rr < rows) & (cc >= 0) & (cc < cols)
            src = front[ok]
            nb = (rr[ok] * cols + cc[ok])
            take = undrained[nb] & (hf[nb] == hf[src])
            nb, src = nb[take], src[take]
            rcv[nb] = src
            undrained[nb] = False
            claimed.append(nb)
        front = np.unique(np.concatenate(claimed))


def flow_receivers(heights, cell_xy_m) -> np.ndarray:
    """Where each cell drains: flat index (row·cols + col) of its D8 receiver, int64,
    shape (rows·cols,); a sink (a pit, or a border cell with no lower neighbour,
    where water leaves the map) is its own receiver.

    D8 = the steepest drop (h − h_nb)/distance over the 8 neighbours at the true
    distances dx, dy, √(dx²+dy²). A cell with no lower neighbour but an
    equal-height one is on a flat: it drains toward the flat's outlet (breadth-
    first over the flat from the cells that drain, or from the border); a flat
    with no outlet drains to one of its cells (the first in row order, more
    only for flats whose shape needs them), which is a sink.
    """
    h = _heights(heights)
    dx, dy = _cells(cell_xy_m)
    rows, cols = h.shape
    n = rows * cols
    which, equal = _steepest(h, dx, dy)
    idx = np.arange(n, dtype=np.int64)
    off = np.array([di * cols + dj for di, dj in _D8] + [0], np.int64)
    rcv = idx + off[which.ravel()]                       # which = −1 → off[-1] = 0: itself
    border = np.zeros(h.shape, bool)
    border[0], border[-1], border[:, 0], border[:, -1] = True, True, True, True
    undrained = ((which < 0) & ~border & equal).ravel()
    if undrained.any():
        drained = ~undrained
        # seeds: drained cells next to an undrained one of the same height
        near = np.zeros(h.shape, bool)
        und2 = undrained.reshape(h.shape)
        for di, dj in _D8:
            a, b = _shift_slices(di, dj, rows, cols)
            near[a] |= und2[b] & (h[a] == h[b])
        _route_flats(h, rcv, undrained, np.flatnonzero(near.ravel() & drained))
        if undrained.any():                              # flats with no outlet
            und2 = undrained.reshape(h.shape)
            first = und2.copy()                          # no equal undrained cell before it
            for di, dj in ((0, -1), (-1, -1), (-1, 0), (-1, 1)):
                a, b = _shift_slices(di, dj, rows, cols)
                first[a] &= ~(und2[b] & (h[a] == h[b]))
            seeds = np.flatnonzero(first.ravel())
            undrained[seeds] = False
            _route_flats(h, rcv, undrained, seeds)
    return rcv


def _depths(rcv: np.ndarray) -> np.ndarray:
    """Steps from each cell to its sink (pointer jumping, log₂(longest path) rounds)."""
    depth = (rcv != np.arange(rcv.size)).astype(np.int64)
    ptr = rcv.copy()
    while True:
        nxt = ptr[ptr]
        if np.array_equal(nxt, ptr):
            return depth
        depth += depth[ptr]
        ptr = nxt


def flow_accumulation(heights, cell_xy_m) -> np.ndarray:
    """Upslope contributing area of each cell in m² (the cell's own area included),
    by D8 routing (:func:`flow_receivers`), float32.

    A cell's area is dx·dy; a sink's value is the area of its whole basin, and the
    sinks' values add up to the map's area. The cells are ordered by their
    distance to their sink and accumulated one distance level at a time, the
    farthest first (loops over levels, not cells).
    """
    h = _heights(heights)
    dx, dy = _cells(cell_xy_m)
    rcv = flow_receivers(h, (dx, dy))
    depth = _depths(rcv)
    order = np.argsort(-depth, kind="stable")
    counts = np.bincount(depth)
    acc = np.ones(rcv.size, np.float64)
    end = 0
    for level in range(len(counts) - 1, 0, -1):       # farthest level first; level 0 = sinks
        start, end = end, end + int(counts[level])
        cells = order[start:end]
        np.add.at(acc, rcv[cells], acc[cells])
    return (acc * (dx * dy)).astype(_F32).reshape(h.shape)


def flow_log(area_m2, cell_xy_m) -> np.ndarray:
    """log10(1 + area/cell area): 0 on ridges, ≈ log10(cells drained) in valleys, float32."""
    dx, dy = _cells(cell_xy_m)
    return np.log10(1.0 + np.asarray(area_m2, np.float64) / (dx * dy)).astype(_F32)


# --------------------------------------------------------------------------
# Derivatives, curvature, aspect
# --------------------------------------------------------------------------

def _first(h, axis, step):
    n = h.shape[axis]
    return np.gradient(h, step, axis=axis, edge_order=2 if n >= 3 else 1)


def _second(h, axis, step):
    """Compact second difference; the border repeats its inner neighbour (0 for 2 samples)."""
    out = np.zeros_like(h)
    n = h.shape[axis]
    if n < 3:
        return out
    hm = np.moveaxis(h, axis, 0)
    om = np.moveaxis(out, axis, 0)
    om[1:-1] = (hm[2:] - 2.0 * hm[1:-1] + hm[:-2]) / (step * step)
    om[0], om[-1] = om[1], om[-2]
    return out


def _gradient(h, dx, dy):
    """(∂h/∂east, ∂h/∂north) in float64 (row 0 is north, so north = −row)."""
    hd = h.astype(np.float64)
    return _first(hd, 1, dx), -_first(hd, 0, dy)


def curvature(heights, cell_xy_m) -> np.ndarray:
    """Mean curvature of the surface in 1/m, convex (hill tops, ridges) positive,
    concave (valleys, bowls) negative, float32:

        H = −[(1+h_y²)·h_xx − 2·h_x·h_y·h_xy + (1+h_x²)·h_yy] / (2·(1+h_x²+h_y²)^{3/2})

    (for gentle slopes −½∇²h). Derivatives by central differences at the true
    spacings (second-order one-sided first derivatives at the border).
    For a paraboloid h = −a·r²: H = a·(2 + 4a²r²)/(1 + 4a²r²)^{3/2}, 2a at the top.
    """
    h = _heights(heights).astype(np.float64)
    dx, dy = _cells(cell_xy_m)
    hx, hy = _first(h, 1, dx), -_first(h, 0, dy)
    hxx, hyy = _second(h, 1, dx), _second(h, 0, dy)
    hxy = -_first(hx, 0, dy)
    g = 1.0 + hx * hx + hy * hy
    num = (1.0 + hy * hy) * hxx - 2.0 * hx * hy * hxy + (1.0 + hx * hx) * hyy
    return (0.0 - num / (2.0 * g * np.sqrt(g))).astype(_F32)       # 0 − : no −0 on flats


class Aspect(NamedTuple):
    """:func:`aspect`'s result."""

    degrees: np.ndarray
    """float32 compass direction the slope faces (downhill), [0, 360): 0 north, 90 east;
    0 on flat cells."""
    flat: np.ndarray
    """bool: slope (rise over run) ≤ :data:`FLAT_SLOPE` — no aspect."""


def aspect(heights, cell_xy_m, flat_slope: float = FLAT_SLOPE) -> Aspect:
    """Compass direction each cell's slope faces (the downhill direction, −∇h), with
    the flat cells flagged; gradient by central differences at the true spacings."""
    h = _heights(heights)
    dx, dy = _cells(cell_xy_m)
    gx, gy = _gradient(h, dx, dy)
    flat = np.hypot(gx, gy) <= flat_slope
    deg = np.degrees(np.arctan2(-gx, -gy)) % 360.0
    deg = deg.astype(_F32)
    deg[(deg >= 360.0) | flat] = 0.0
    return Aspect(deg, flat)


# --------------------------------------------------------------------------
# Exposure: the sky-view factor from horizon angles
# --------------------------------------------------------------------------

def _horizon_offsets(azimuth_deg, dx, dy, rows, cols, max_distance_m):
    """Grid offsets (drow, dcol) and their distances (m) sampled along one azimuth."""
    az = math.radians(azimuth_deg)
    dcol, drow = math.sin(az) / dx, -math.cos(az) / dy     # grid steps per metre
    scale = 1.0 / max(abs(dcol), abs(drow))
    dcol, drow = dcol * scale, drow * scale                # one cell along the main axis
    limit = max(rows, cols)
    out, seen, t = [], set(), 1.0
    while t < limit:
        di, dj = int(round(t * drow)), int(round(t * dcol))
        if abs(di) >= rows or abs(dj) >= cols:
            break
        dist = math.hypot(di * dy, dj * dx)
        if max_distance_m is not None and dist > max_distance_m:
            break
        if (di, dj) not in seen:
            seen.add((di, dj))
            out.append((di, dj, dist))
        t = t + 1.0 if t < _DENSE_STEPS else math.ceil(t * _SAMPLE_GROWTH)
    return out


def exposure(heights, cell_xy_m, directions: int = 16, max_distance_m: float | None = None
             ) -> np.ndarray:
    """Sky-view factor, 0..1: the fraction of the sky hemisphere's solid angle not
    hidden by terrain, float32 — 1 on a horizontal plain or a peak, less in pits,
    valleys and at the foot of cliffs.

    For each of ``directions`` azimuths (evenly spaced from north) the horizon
    angle γ is the steepest elevation angle to the terrain along that line
    (clamped ≥ 0; samples at every cell out to 8 cells, then 15 % further
    apart, up to ``max_distance_m`` — None: the whole map); the factor is
    1 − mean(sin γ). Beyond the border the horizon is open.
    """
    h = _heights(heights)
    dx, dy = _cells(cell_xy_m)
    integral = isinstance(directions, numbers.Integral) and not isinstance(directions, bool)
    if not (integral and 1 <= int(directions) <= 360):
        raise FieldError("exposure.directions", f"{directions!r} is not an integer in 1..360")
    if max_distance_m is not None:
        ok = isinstance(max_distance_m, numbers.Real) and not isinstance(max_distance_m, bool)
        if not (ok and math.isfinite(max_distance_m) and max_distance_m > 0):
            raise FieldError("exposure.max_distance_m",
                             f"{max_distance_m!r} must be a finite distance > 0 m (or None)")
    rows, cols = h.shape
    hidden = np.zeros(h.shape, np.float64)
    tmax = np.empty(h.shape, _F32)
    for k in range(int(directions)):
        tmax.fill(0)
        for di, dj, dist in _horizon_offsets(360.0 * k / directions, dx, dy, rows, cols,
                                             max_distance_m):
            a, b = _shift_slices(di, dj, rows, cols)
            t = h[b] - h[a]
            t *= _F32(1.0 / dist)
            np.maximum(tmax[a], t, out=tmax[a])
        t64 = tmax.astype(np.float64)
        hidden += t64 / np.sqrt(1.0 + t64 * t64)           # sin(atan(tan γ))
    return np.clip(1.0 - hidden / directions, 0.0, 1.0).astype(_F32)
