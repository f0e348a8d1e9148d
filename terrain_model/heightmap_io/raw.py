"""Headerless RAW heightmaps (8-bit ``.raw``/``.r8``, 16-bit ``.r16``), plus the
byte-level helpers the other readers and writers share.

Height rule (metres = native × ``height_scale``)
-----------------------------------------------
* RAW 8-bit: native = the byte value 0..255 (the thesis's ``scaleY``: with
  ``height_scale=1.0`` byte 255 is 255 m above byte 0).
* RAW 16-bit: native = value / 256, so a 16-bit map and its 8-bit reduction
  (value >> 8) give the same metres; 65535 is 255.996 m.
* ``elevation_range_m=(lo, hi)`` replaces that: code 0..max (255 or 65535)
  maps linearly to lo..hi metres (the convention of normalised DEMs,
  ``elevation = lo + v / 65535 × (hi − lo)``); ``height_scale`` then still
  multiplies.

Layout: row-major, first row = north edge, square unless ``width=`` is
given (the thesis's rule: side = sqrt(number of samples)). 16-bit RAW is
little-endian unless ``byte_order="big"``. ``flip_ns=True`` swaps north and
south (Terragen reads RAW that way), both when reading and when writing.

Writers invert the rule: code = round(metres / height_scale / step) and
refuse (never clip) heights that do not fit, naming the range and the
``height_scale`` that would fit.
"""

from __future__ import annotations

import math
import os
import pathlib

import numpy as np

from ..errors import HeightmapError

__all__ = ["read_raw", "write_raw", "file_size", "require_min_shape", "quantise", "codes_to_metres"]


# ---------------------------------------------------------------------------
# shared helpers
# ---------------------------------------------------------------------------

def file_size(path: pathlib.Path) -> int:
    """Size in bytes of a readable, non-empty regular file, or HeightmapError."""
    try:
        st = os.stat(path)
    except FileNotFoundError as exc:
        raise HeightmapError(path, "file not found", "check the path") from exc
    except OSError as exc:
        raise HeightmapError(path, f"cannot access the file: {exc.strerror or exc}") from exc
    if os.path.isdir(path):
        raise HeightmapError(path, "is a directory, not a heightmap file", "choose a file")
    if not os.path.isfile(path):
        raise HeightmapError(path, "is not a regular file")
    if not os.access(path, os.R_OK):
        raise HeightmapError(path, "is not readable (permission denied)", "check the file's permissions")
    if st.st_size == 0:
        raise HeightmapError(path, "the file is empty (0 bytes)", "export the heightmap again")
    return int(st.st_size)


def read_array(path: pathlib.Path, dtype, count: int, offset: int = 0) -> np.ndarray:
    """``np.fromfile`` with errors turned into HeightmapError; checks the count."""
    try:
        a = np.fromfile(path, dtype=dtype, count=count, offset=offset)
    except (OSError, ValueError) as exc:
        raise HeightmapError(path, f"cannot read the file: {exc}") from exc
    if a.size != count:
        raise HeightmapError(
            path, f"truncated: expected {count} samples, read {a.size}", "the file changed or is incomplete"
        )
    return a


def require_min_shape(path, rows: int, cols: int) -> None:
    if rows < 2 or cols < 2:
        raise HeightmapError(
            path, f"a {cols}×{rows} map is too small: a heightmap needs at least 2×2 samples"
        )


def codes_to_metres(codes: np.ndarray, factor: float, offset: float, flip_ns: bool) -> np.ndarray:
    """float32 ``codes × factor + offset`` in one pass (two with an offset), optionally flipped."""
    src = codes[::-1] if flip_ns else codes
    out = np.empty(codes.shape, dtype=np.float32)
    np.multiply(src, np.float32(factor), out=out, dtype=np.float32, casting="unsafe")
    if offset:
        out += np.float32(offset)
    return out


def quantise(path, heights: np.ndarray, step_m: float, lo_code: int, hi_code: int, what: str,
             height_scale: float, out_dtype) -> np.ndarray:
    """codes = round(heights / step_m); refuse if any code lies outside lo_code..hi_code.

    ``step_m`` is the metres of one code at ``height_scale`` (so it includes it).
    """
    if not np.all(np.isfinite(heights)):
        raise HeightmapError(path, "the heightmap has NaN or infinite heights; nothing was written")
    codes = np.asarray(heights, dtype=np.float64) / step_m
    np.rint(codes, out=codes)
    cmin, cmax = float(codes.min()), float(codes.max())
    if cmin < lo_code or cmax > hi_code:
        hmin, hmax = float(np.min(heights)), float(np.max(heights))
        lo_m, hi_m = lo_code * step_m, hi_code * step_m
        unit = step_m / height_scale  # metres per code at height_scale 1
        if lo_code >= 0 and hmin < -0.5 * step_m:
            fix = (f"{what} holds no negative heights: shift the map up by at least {-hmin:.6g} m, "
                   f"or save as .ter or a float TIFF/EXR")
        else:
            need = max(hmax / (hi_code * unit) if hmax > 0 else 0.0,
                       hmin / (lo_code * unit) if (hmin < 0 and lo_code < 0) else 0.0)
            need *= 1.0 + 1e-6
            fix = f"use height_scale >= {need:.6g} (or a format with more range)"
        raise HeightmapError(
            path,
            f"heights {hmin:.6g} .. {hmax:.6g} m do not fit {what} with height_scale={height_scale:g}, "
            f"which holds {lo_m:.6g} .. {hi_m:.6g} m; nothing was written (values are never clipped)",
            fix,
        )
    return codes.astype(out_dtype)


def _nearest_squares(n: int) -> tuple[int, int]:
    s = math.isqrt(n)
    return s, s + 1


# ---------------------------------------------------------------------------
# RAW
# ---------------------------------------------------------------------------

def _shape_for(path, n: int, width, size: int, bps: int) -> tuple[int, int]:
    if width is None:
        side = math.isqrt(n)
        if side * side != n:
            lo, hi = _nearest_squares(n)
            if bps == 1:
                what = f"{size} bytes is not a square number of samples"
                near = f"{lo * lo} = {lo}², {hi * hi} = {hi}²"
            else:
                what = f"{size} bytes = {n} 16-bit samples is not a square number of samples"
                near = (f"{lo * lo} = {lo}² samples ({lo * lo * 2} bytes), "
                        f"{hi * hi} = {hi}² samples ({hi * hi * 2} bytes)")
            raise HeightmapError(path, f"{what} (nearest: {near})", "pass width= for a non-square map")
        rows = cols = side
    else:
        if n % width:
            raise HeightmapError(
                path,
                f"{n} samples ({size} bytes) is not a multiple of width={width} "
                f"({n // width} full rows and {n % width} samples left over)",
                "check width= and the bit depth",
            )
        cols, rows = width, n // width
    require_min_shape(path, rows, cols)
    return rows, cols


def read_raw(path: pathlib.Path, *, bits: int, width, byte_order: str, flip_ns: bool,
             height_scale: float, elevation_range_m):
    """Read a RAW map; returns (heights float32 north-up, notes)."""
    size = file_size(path)
    bps = 1 if bits == 8 else 2
    if bps == 2 and size % 2:
        raise HeightmapError(
            path, f"{size} bytes is an odd size for 16-bit RAW (2 bytes a sample)",
            "the file is truncated or 8-bit: pass bits=8 / use .r8",
        )
    n = size // bps
    rows, cols = _shape_for(path, n, width, size, bps)
    if bps == 1:
        dtype = np.uint8
    else:
        dtype = np.dtype("<u2" if byte_order == "little" else ">u2")
    codes = read_array(path, dtype, n).reshape(rows, cols)
    max_code = 255 if bps == 1 else 65535
    if elevation_range_m is None:
        factor = height_scale * (1.0 if bps == 1 else 1.0 / 256.0)
        offset = 0.0
    else:
        lo, hi = elevation_range_m
        factor = (hi - lo) / max_code * height_scale
        offset = lo * height_scale
    top = max(abs(offset), abs(max_code * factor + offset))
    if not np.isfinite(np.float32(top)):
        raise HeightmapError(path, f"height_scale={height_scale:g} overflows float32 heights")
    notes = []
    if elevation_range_m is not None:
        notes.append(f"codes 0..{max_code} mapped to {elevation_range_m[0]:g}..{elevation_range_m[1]:g} m")
    return codes_to_metres(codes, factor, offset, flip_ns), notes


def write_raw(heights: np.ndarray, tmp_path: pathlib.Path, final_path, *, bits: int, byte_order: str,
              flip_ns: bool, height_scale: float) -> None:
    """Write heights (north-up metres) to ``tmp_path`` as RAW ``bits``."""
    h = heights[::-1] if flip_ns else heights
    if bits == 8:
        codes = quantise(final_path, h, height_scale, 0, 255, "8-bit RAW (bytes 0..255)", height_scale, np.uint8)
    else:
        dtype = "<u2" if byte_order == "little" else ">u2"
        codes = quantise(final_path, h, height_scale / 256.0, 0, 65535,
                         "16-bit RAW (codes 0..65535 = value/256 m)", height_scale, dtype)
    codes.tofile(tmp_path)
