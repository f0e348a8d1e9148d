"""Filling no-data samples (SRTM voids, NaN/inf in float images) from their neighbours.

Method: a push–pull pyramid (vectorised numpy, no per-sample loops).

* Push: build coarser levels by summing ``value × weight`` and ``weight``
  over 2×2 blocks (weight 1 for a valid sample, 0 for no-data), until a
  level has no empty cell.
* Pull: from the coarsest level down, each finer level holds its complete
  blocks (every sample valid; at full resolution: the valid samples) fixed,
  gives its empty cells the bilinear upsampling of the coarser level, keeps
  the partial blocks' own means as a start, and smooths all non-fixed
  cells with a few Jacobi steps (mean of the four neighbours). Only
  complete blocks are fixed because a partial block's mean sits off the
  block centre and would bias the fill.

The result is a smooth surface through the hole's rim that follows the
surrounding slope (a tilted plane is reproduced to within a few per cent of
the height change across the hole), found in O(N). Levels where holes are
sparse work on the hole cells by index, dense ones on whole arrays. Only the bounding box of the holes (plus a margin as large as
that box) is processed, so a few small voids in a large map cost almost
nothing. Valid samples are returned unchanged.
"""

from __future__ import annotations

import numpy as np

__all__ = ["fill_nodata"]

_SMOOTH_STEPS = 4  # Jacobi steps a coarse level
_SMOOTH_STEPS_FINEST = 2  # at full resolution
_SPARSE_FRACTION = 0.25  # below this share of holes a level works by index


def _block_sum(a: np.ndarray) -> np.ndarray:
    """Sum over 2×2 blocks; an odd last row/column is summed alone (as if zero-padded)."""
    rows, cols = a.shape
    r2, c2 = rows // 2, cols // 2
    out = np.zeros(((rows + 1) // 2, (cols + 1) // 2), dtype=a.dtype)
    body = out[:r2, :c2]
    np.add(a[0:2 * r2:2, 0:2 * c2:2], a[1:2 * r2:2, 0:2 * c2:2], out=body)
    body += a[0:2 * r2:2, 1:2 * c2:2]
    body += a[1:2 * r2:2, 1:2 * c2:2]
    if rows % 2:
        out[r2, :c2] = a[-1, 0:2 * c2:2] + a[-1, 1:2 * c2:2]
    if cols % 2:
        out[:r2, c2] = a[0:2 * r2:2, -1] + a[1:2 * r2:2, -1]
    if rows % 2 and cols % 2:
        out[r2, c2] = a[-1, -1]
    return out


def _upsample(c: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Bilinear ×2 upsampling of cell-centred samples (edges replicated), cropped to ``shape``.

    Fine cell i sits at coarse coordinate i/2 − 1/4: even cells mix 3/4 of
    their coarse cell with 1/4 of the one before, odd cells with the one after.
    """
    p = np.concatenate([c[:1], c, c[-1:]], axis=0)
    mid = 0.75 * p[1:-1]
    r = np.empty((2 * c.shape[0], c.shape[1]), dtype=c.dtype)
    np.add(mid, 0.25 * p[:-2], out=r[0::2])
    np.add(mid, 0.25 * p[2:], out=r[1::2])
    r = r[: shape[0]]
    p = np.concatenate([r[:, :1], r, r[:, -1:]], axis=1)
    mid = 0.75 * p[:, 1:-1]
    out = np.empty((r.shape[0], 2 * r.shape[1]), dtype=c.dtype)
    np.add(mid, 0.25 * p[:, :-2], out=out[:, 0::2])
    np.add(mid, 0.25 * p[:, 2:], out=out[:, 1::2])
    return out[:, : shape[1]]


def _upsample_at(c: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """The values :func:`_upsample` gives at fine cells (rows, cols), computed only there."""
    ch, cw = c.shape
    y = rows * 0.5 - 0.25
    x = cols * 0.5 - 0.25
    y0 = np.floor(y)
    x0 = np.floor(x)
    fy = (y - y0).astype(np.float32)
    fx = (x - x0).astype(np.float32)
    y0 = y0.astype(np.intp)
    x0 = x0.astype(np.intp)
    ya, yb = np.clip(y0, 0, ch - 1), np.clip(y0 + 1, 0, ch - 1)
    xa, xb = np.clip(x0, 0, cw - 1), np.clip(x0 + 1, 0, cw - 1)
    top = c[ya, xa] * (1 - fx) + c[ya, xb] * fx
    bottom = c[yb, xa] * (1 - fx) + c[yb, xb] * fx
    return top * (1 - fy) + bottom * fy


def _smooth_holes(v: np.ndarray, holes: np.ndarray, steps: int) -> None:
    """Jacobi steps (mean of 4 neighbours, edges replicated) on the hole cells, in place."""
    rows, cols = v.shape
    nb = np.empty_like(v)
    for _ in range(steps):
        if rows >= 2:
            np.add(v[:-2], v[2:], out=nb[1:-1])
            np.add(v[0], v[1], out=nb[0])
            np.add(v[-2], v[-1], out=nb[-1])
        else:
            np.multiply(v, 2, out=nb)
        if cols >= 2:
            nb[:, 1:-1] += v[:, :-2]
            nb[:, 1:-1] += v[:, 2:]
            nb[:, 0] += v[:, 0] + v[:, 1]
            nb[:, -1] += v[:, -2] + v[:, -1]
        else:
            nb += 2 * v
        nb *= 0.25
        np.copyto(v, nb, where=holes)


def _smooth_at(v: np.ndarray, idx: np.ndarray, rows: np.ndarray, cols: np.ndarray, steps: int) -> None:
    """:func:`_smooth_holes` for sparse holes: the same Jacobi steps, by flat index."""
    nrows, ncols = v.shape
    flat = v.reshape(-1)
    up = np.where(rows > 0, idx - ncols, idx)
    down = np.where(rows < nrows - 1, idx + ncols, idx)
    left = np.where(cols > 0, idx - 1, idx)
    right = np.where(cols < ncols - 1, idx + 1, idx)
    for _ in range(steps):
        new = flat[up] + flat[down]
        new += flat[left]
        new += flat[right]
        new *= 0.25
        flat[idx] = new


def _block_counts(n: int, level: int) -> np.ndarray:
    """Samples along one axis in each block of a level (2**level, fewer in the last block)."""
    size = 1 << level
    starts = np.arange(0, n, size)
    return np.minimum(size, n - starts).astype(np.float32)


def _push_pull(values: np.ndarray, valid: np.ndarray) -> None:
    """Fill the cells where ``valid`` is False, in place; ``values`` (C-contiguous) must be 0 there.

    At a coarse level only *complete* blocks (every sample valid) are held
    fixed: their mean is the surface at the block centre, whereas a partial
    block's mean sits off-centre and would bias the fill. Partial and empty
    blocks start from the coarser level and are smoothed.
    """
    rows0, cols0 = values.shape
    # level 0: weights are 0/1, so the weighted sums are the values themselves
    # (the caller guarantees at least one hole, so the map is at least 2 samples)
    levels = [(values, valid), (_block_sum(values), _block_sum(valid.view(np.uint8)).astype(np.float32))]
    while True:
        s, w = levels[-1]
        if w.shape == (1, 1) or np.all(w > 0):
            break
        levels.append((_block_sum(s), _block_sum(w)))

    s, w = levels[-1]
    current = s / np.where(w > 0, w, 1.0).astype(np.float32)
    for level in range(len(levels) - 2, -1, -1):
        s, w = levels[level]
        if level == 0:
            fine = s  # filled in place
            holes = ~w
        else:
            full = np.multiply.outer(_block_counts(rows0, level), _block_counts(cols0, level))
            fine = np.divide(s, w, out=np.zeros_like(s), where=w > 0)
            holes = w < full
        empty = holes if level == 0 else w <= 0
        n_holes = int(np.count_nonzero(holes))
        steps = _SMOOTH_STEPS if level else _SMOOTH_STEPS_FINEST
        if n_holes < _SPARSE_FRACTION * holes.size:
            idx = np.flatnonzero(holes)
            rows, cols = np.divmod(idx, fine.shape[1])
            sel = empty.reshape(-1)[idx]
            fine.reshape(-1)[idx[sel]] = _upsample_at(current, rows[sel], cols[sel])
            _smooth_at(fine, idx, rows, cols, steps)
        else:
            np.copyto(fine, _upsample(current, s.shape), where=empty)
            _smooth_holes(fine, holes, steps)
        current = fine


def fill_nodata(heights: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, int]:
    """Fill the samples where ``mask`` is True (and any NaN/inf) from their neighbours.

    Parameters
    ----------
    heights : array (rows, cols)
        Heights; values under ``mask`` are ignored (they may be NaN).
    mask : bool array, same shape
        True where the sample is no-data.

    Returns
    -------
    (filled, count) : float32 array (a new array; valid samples unchanged) and
    the number of samples filled (mask plus non-finite samples).

    Raises
    ------
    ValueError
        On mismatched shapes or when every sample is no-data (nothing to fill from).
    """
    h = np.asarray(heights, dtype=np.float32)
    m = np.asarray(mask, dtype=bool)
    if h.ndim != 2 or h.shape != m.shape:
        raise ValueError(f"heights {h.shape} and mask {m.shape} must be 2-D arrays of the same shape")
    m = m | ~np.isfinite(h)
    count = int(np.count_nonzero(m))
    if count == 0:
        return h.copy(), 0
    if count == m.size:
        raise ValueError("every sample is no-data; there is nothing to fill from")

    out = np.where(m, np.float32(0.0), h)

    # Process only the holes' bounding box plus a margin as large as the box.
    rows_any = np.flatnonzero(m.any(axis=1))
    cols_any = np.flatnonzero(m.any(axis=0))
    r0, r1 = int(rows_any[0]), int(rows_any[-1]) + 1
    c0, c1 = int(cols_any[0]), int(cols_any[-1]) + 1
    margin = max(r1 - r0, c1 - c0, 2)
    r0, r1 = max(0, r0 - margin), min(h.shape[0], r1 + margin)
    c0, c1 = max(0, c0 - margin), min(h.shape[1], c1 + margin)

    box = out[r0:r1, c0:c1]
    valid = ~m[r0:r1, c0:c1]
    # The pyramid sums values in float32: near float32's limit (|h| ≳ 1e37) they
    # would overflow to inf. Work on values scaled by a power of two (exact) so
    # that the largest is ≤ 1, and put only the filled samples back.
    peak = float(np.max(np.abs(box[valid]))) if valid.any() else 0.0
    exponent = int(np.frexp(peak)[1]) if peak > 1.0e30 else 0
    work = np.ascontiguousarray(box if exponent == 0 else np.ldexp(box, -exponent).astype(np.float32))
    _push_pull(work, valid)  # fills ``work`` in place
    holes = m[r0:r1, c0:c1]
    filled = work if exponent == 0 else np.ldexp(work, exponent).astype(np.float32)
    box[holes] = filled[holes]
    return out, count
