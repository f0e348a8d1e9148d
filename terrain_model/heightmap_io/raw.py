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
* int16 and float32 samples (only as an ENVI header describes them,
  :mod:`.sidecar`): native = the value in metres; no ``elevation_range_m``.

Layout: row-major, first row = north edge, square unless ``width=`` is
given (the thesis's rule: side = sqrt(number of samples)); the samples may
start after a header (``header_offset`` bytes). A count that is not a
square names the shapes that fit (:func:`plausible_shapes`) in the error's
``field``/``choices``. 16-bit RAW is little-endian unless
``byte_order="big"``. ``flip_ns=True`` swaps north and south (Terragen
reads RAW that way), both when reading and when writing. No-data: samples
equal to a given marker and non-finite floats.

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

__all__ = ["read_raw", "write_raw", "file_size", "require_min_shape", "quantise", "codes_to_metres",
           "value_mask", "SAMPLE_TYPES", "sample_bits", "sample_dtype", "plausible_shapes"]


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


def value_mask(samples: np.ndarray, value: float) -> np.ndarray:
    """bool mask of ``samples`` equal to ``value`` in their own type (a no-data marker).

    NaN matches nothing (NaN samples are no-data anyway), nor does a value the
    type cannot hold (2.5 or -32768 in uint16).
    """
    if samples.dtype.kind in "iu":
        info = np.iinfo(samples.dtype)
        if not (float(value).is_integer() and info.min <= value <= info.max):
            return np.zeros(samples.shape, dtype=bool)
        return samples == samples.dtype.type(int(value))
    with np.errstate(over="ignore"):
        return samples == samples.dtype.type(value)


# ---------------------------------------------------------------------------
# RAW
# ---------------------------------------------------------------------------

#: sample type → numpy code without the byte order; uint8/uint16 are codes, int16/float32 metres
SAMPLE_TYPES = {"uint8": "u1", "uint16": "u2", "int16": "i2", "float32": "f4"}
_CODE_MAX = {"uint8": 255, "uint16": 65535}


def sample_bits(sample: str) -> int:
    """Bits a sample of type ``sample`` (one of :data:`SAMPLE_TYPES`): 8, 16 or 32."""
    return 8 * int(SAMPLE_TYPES[sample][1])


def sample_dtype(sample: str, byte_order: str) -> np.dtype:
    """numpy dtype of ``sample`` stored ``"little"`` or ``"big"``-endian."""
    return np.dtype(("<" if byte_order == "little" else ">") + SAMPLE_TYPES[sample])


def plausible_shapes(n: int) -> list[tuple[int, int]]:
    """(width, height) pairs with width × height = ``n``, both ≥ 2 and the long side at
    most 4 × the short: the most square first, each in both orientations, at most 6."""
    short = np.arange(2, math.isqrt(n) + 1, dtype=np.int64)
    short = short[n % short == 0]
    long_ = n // short
    keep = long_ <= 4 * short
    short, long_ = short[keep][::-1], long_[keep][::-1]
    pairs = np.column_stack((long_, short, short, long_)).reshape(-1, 2)
    return list(dict.fromkeys(map(tuple, pairs.tolist())))[:6]


def _or_list(items: list) -> str:
    """``"a"``, ``"a or b"``, ``"a, b or c"``."""
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " or " + items[-1]


def _fitting(shapes: list[tuple[int, int]]) -> tuple[str, tuple[int, ...]]:
    """(``"87 × 61 or 61 × 87"``, the distinct widths ``(87, 61)``)."""
    widths = tuple(dict.fromkeys(w for w, _ in shapes))
    return _or_list([f"{w} × {h}" for w, h in shapes]), widths


def _not_square(path, n: int, size: int, bits: int) -> HeightmapError:
    shapes = plausible_shapes(n)
    if shapes:
        text, widths = _fitting(shapes)
        return HeightmapError(
            path, f"{n} {bits}-bit samples ({size} bytes) are not a square: {text} fit",
            f"give the width: {_or_list([str(w) for w in widths])}", field="width", choices=widths,
        )
    lo, hi = math.isqrt(n), math.isqrt(n) + 1
    if bits == 8:
        what = f"{size} bytes is not a square number of samples"
        near = f"{lo * lo} = {lo}², {hi * hi} = {hi}²"
    else:
        bps = bits // 8
        what = f"{size} bytes = {n} {bits}-bit samples is not a square number of samples"
        near = (f"{lo * lo} = {lo}² samples ({lo * lo * bps} bytes), "
                f"{hi * hi} = {hi}² samples ({hi * hi * bps} bytes)")
    return HeightmapError(path, f"{what} (nearest: {near})", "pass width= for a non-square map")


def _shape_for(path, n: int, width, size: int, bits: int, hint) -> tuple[int, int]:
    """(rows, cols) of ``n`` samples: square without ``width``, else ``width`` a row."""
    if width is None:
        side = math.isqrt(n)
        if side * side != n:
            raise _not_square(path, n, size, bits)
        rows = cols = side
    else:
        if n % width:
            shapes = plausible_shapes(n)
            text, widths = _fitting(shapes) if shapes else ("", ())
            raise HeightmapError(
                path,
                f"{n} samples ({size} bytes) is not a multiple of width={width} "
                f"({n // width} full rows and {n % width} samples left over)"
                + (f"; {hint}" if hint else "") + (f"; {text} fit" if text else ""),
                "check width= and the bit depth", field="width" if widths else None, choices=widths,
            )
        cols, rows = width, n // width
    require_min_shape(path, rows, cols)
    return rows, cols


def _scale(path, sample: str, height_scale: float, elevation_range_m, hint) -> tuple[float, float, list[str]]:
    """(factor, offset, notes): metres = sample × factor + offset (module docstring)."""
    max_code = _CODE_MAX.get(sample)
    if max_code is None:
        if elevation_range_m is not None:
            raise HeightmapError(
                path, f"elevation_range_m applies to 8/16-bit codes only; these samples are {sample} metres"
                      + (f" ({hint})" if hint else ""), "leave elevation_range_m unset (use height_scale)",
            )
        return height_scale, 0.0, []
    if elevation_range_m is None:
        return height_scale * (1.0 if max_code == 255 else 1.0 / 256.0), 0.0, []
    lo, hi = elevation_range_m
    return (hi - lo) / max_code * height_scale, lo * height_scale, [f"codes 0..{max_code} mapped to {lo:g}..{hi:g} m"]


def _check_overflow(path, codes: np.ndarray, heights: np.ndarray, factor: float, offset: float,
                    height_scale: float) -> None:
    """HeightmapError if scaling pushed a finite sample past float32 (integers: by the type's range)."""
    if codes.dtype.kind in "iu":
        info = np.iinfo(codes.dtype)
        top = max(abs(info.min * factor + offset), abs(info.max * factor + offset))
        bad = not np.isfinite(np.float32(top))
    else:
        bad = np.count_nonzero(np.isfinite(heights)) != np.count_nonzero(np.isfinite(codes))
    if bad:
        raise HeightmapError(path, f"height_scale={height_scale:g} overflows float32 heights")


def _nodata(codes: np.ndarray, value) -> np.ndarray | None:
    """bool mask of no-data samples (non-finite floats, samples equal to ``value``), or None
    when there are none."""
    mask = ~np.isfinite(codes) if codes.dtype.kind == "f" else None
    if value is not None:
        hit = value_mask(codes, value)
        mask = hit if mask is None else mask | hit
    return mask if mask is not None and mask.any() else None


def read_raw(path: pathlib.Path, *, sample: str, width, byte_order: str, flip_ns: bool,
             height_scale: float, elevation_range_m, header_offset: int = 0, nodata_value=None,
             hint: str | None = None):
    """Read a RAW map; returns (heights float32 north-up, no-data mask or None, notes).

    ``sample`` is one of :data:`SAMPLE_TYPES` (uint8/uint16 are codes, int16/float32
    metres); the samples start ``header_offset`` bytes in. No-data: samples equal to
    ``nodata_value`` and non-finite floats. ``hint`` (what a sidecar says) is added to
    size and sample-type errors.
    """
    size = file_size(path)
    bits = sample_bits(sample)
    bps, data = bits // 8, size - header_offset
    if data % bps:
        raise HeightmapError(
            path, f"{data} bytes is an odd size for {bits}-bit RAW ({bps} bytes a sample)",
            "the file is truncated or 8-bit: pass bits=8 / use .r8", field="bits", choices=(8,),
        )
    n = data // bps
    rows, cols = _shape_for(path, n, width, data, bits, hint)
    factor, offset, notes = _scale(path, sample, height_scale, elevation_range_m, hint)
    codes = read_array(path, sample_dtype(sample, byte_order), n, header_offset).reshape(rows, cols)
    with np.errstate(over="ignore"):
        heights = codes_to_metres(codes, factor, offset, flip_ns)
    _check_overflow(path, codes, heights, factor, offset, height_scale)
    mask = _nodata(codes, nodata_value)
    return heights, mask[::-1] if flip_ns and mask is not None else mask, notes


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
