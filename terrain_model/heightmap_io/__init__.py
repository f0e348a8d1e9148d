"""Heightmap loaders and writers (bpy-free): RAW 8/16-bit, SRTM ``.hgt``,
Terragen ``.ter`` and images (PNG/TIFF/EXR through OpenImageIO).

Height rule
-----------
metres = native × ``height_scale``, where *native* is

=============  ==============================================================
RAW 8-bit      the byte value 0..255 (the thesis's scaleY: 1.0 → byte 255 = 255 m)
RAW 16-bit     value / 256 (a 16-bit map and its 8-bit reduction give the same metres)
8-bit image    value 0..255, like RAW 8-bit
16-bit image   value / 256, like RAW 16-bit
float image    the value, in metres (signed integer images too)
``.hgt``       the int16 value, metres (-32768 = no data)
``.ter``       (BaseHeight + Elevation × HeightScale / 65536) terrain units × SCAL
               metres a unit (default 30)
=============  ==============================================================

``elevation_range_m=(lo, hi)`` (RAW and 8/16-bit images only) instead maps
code 0..max (255 or 65535) linearly to lo..hi metres — the convention of
normalised DEMs, ``elevation = lo + v / 65535 × (hi − lo)`` — and then
``height_scale`` still multiplies. Writers invert the rule: they quantise
with rounding and refuse (``HeightmapError``, never a silent clip) heights
that do not fit, naming the range and a ``height_scale`` that would fit.

Orientation: arrays are north-up (row 0 = north), as RAW, ``.hgt`` and
images store them; ``.ter`` stores rows south → north and is flipped.
``flip_ns=True`` swaps north and south (Terragen's way of reading RAW),
both when reading and when writing.

Cell size defaults: ``.ter`` → SCAL (30 m by default); ``.hgt`` → 90 m for
1201², 30 m for 3601² (approximate); everything else 1 m.

No-data (``.hgt`` -32768, NaN/inf in float images): ``nodata="fill"``
fills from neighbours (see :mod:`.nodata`), notes the count and sets
``nodata_mask``; ``nodata="reject"`` raises naming the count and the first
(row, col). A map that is entirely no-data is an error either way; NaN is
never passed on.

Every failure is a :class:`~..errors.HeightmapError` naming the file, the
reason and, where there is one, the fix. Writers go through
:func:`..atomic.atomic_output`: a temporary file in the target folder,
renamed over the target only on success, and an existing file is replaced
only with ``overwrite=True``.
"""

from __future__ import annotations

import math
import numbers
import os
import pathlib

import numpy as np

from ..errors import HeightmapError
from ..heightmap import Heightmap
from ..atomic import atomic_output
from .nodata import fill_nodata

__all__ = [
    "FORMATS",
    "detect_format",
    "load_heightmap",
    "save_heightmap",
    "fill_nodata",
]

FORMATS = ("raw8", "raw16", "hgt", "ter", "image")

_EXTENSIONS = {
    ".raw": "raw8",
    ".r8": "raw8",
    ".r16": "raw16",
    ".hgt": "hgt",
    ".ter": "ter",
    ".png": "image",
    ".tif": "image",
    ".tiff": "image",
    ".exr": "image",
}
_BITS = (8, 16, 32)
_BYTE_ORDERS = ("little", "big")
_NODATA = ("fill", "reject")


def _supported_ext() -> str:
    return ", ".join(_EXTENSIONS)


def _as_path(path) -> pathlib.Path:
    try:
        return pathlib.Path(os.fspath(path))
    except TypeError as exc:
        raise HeightmapError(repr(path), "is not a file path (expected str or os.PathLike)") from exc


def _check_bits(path, bits) -> None:
    if bits is None:
        return
    if isinstance(bits, bool) or not isinstance(bits, numbers.Integral) or int(bits) not in _BITS:
        raise HeightmapError(path, f"bits={bits!r} is not supported (allowed: None, 8, 16, 32)")


def detect_format(path, bits=None) -> str:
    """Format name from the extension (``.raw`` is 8-bit unless ``bits=16``).

    Raises HeightmapError for an unknown extension (naming the supported ones)
    or a ``bits`` that contradicts the extension.
    """
    p = _as_path(path)
    _check_bits(p, bits)
    ext = p.suffix.lower()
    if ext not in _EXTENSIONS:
        what = f"unknown heightmap extension {ext!r}" if ext else "the file name has no extension"
        raise HeightmapError(p, f"{what} (supported: {_supported_ext()})", "rename the file or pass format=")
    fmt = _EXTENSIONS[ext]
    if ext == ".raw":
        if bits in (None, 8):
            return "raw8"
        if bits == 16:
            return "raw16"
        raise HeightmapError(p, f"bits={bits} is not valid for RAW (allowed: 8, 16)")
    if fmt == "raw8" and bits not in (None, 8):
        raise HeightmapError(p, f"bits={bits} contradicts the 8-bit extension {ext!r}", "use .r16 or .raw with bits=16")
    if fmt == "raw16" and bits not in (None, 16):
        raise HeightmapError(p, f"bits={bits} contradicts the 16-bit extension {ext!r}", "use .r8 or .raw with bits=8")
    return fmt


def _resolve_format(p: pathlib.Path, format, bits) -> str:
    _check_bits(p, bits)
    if format is None:
        return detect_format(p, bits)
    if format not in FORMATS:
        raise HeightmapError(p, f"format={format!r} is not supported (allowed: {', '.join(FORMATS)})")
    if format == "raw8" and bits not in (None, 8):
        raise HeightmapError(p, f"bits={bits} contradicts format='raw8'")
    if format == "raw16" and bits not in (None, 16):
        raise HeightmapError(p, f"bits={bits} contradicts format='raw16'")
    if format in ("hgt", "ter") and bits not in (None, 16):
        raise HeightmapError(p, f"bits={bits} is not valid for {format!r} (always 16-bit)")
    return format


def _positive_finite(p, name: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise HeightmapError(p, f"{name}={value!r} must be a finite number > 0")
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise HeightmapError(p, f"{name}={value!r} must be a finite number > 0")
    return v


def _check_byte_order(p, byte_order) -> None:
    if byte_order not in _BYTE_ORDERS:
        raise HeightmapError(p, f"byte_order={byte_order!r} is not supported (allowed: 'little', 'big')")


def _check_range(p, elevation_range_m):
    if elevation_range_m is None:
        return None
    try:
        lo, hi = elevation_range_m
        lo, hi = float(lo), float(hi)
    except (TypeError, ValueError) as exc:
        raise HeightmapError(p, f"elevation_range_m={elevation_range_m!r} must be a pair (lo, hi) of metres") from exc
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise HeightmapError(
            p, f"elevation_range_m={elevation_range_m!r} must be finite with lo <= hi"
        )
    return lo, hi


def load_heightmap(path, *, format=None, bits=None, width=None, byte_order="little", flip_ns=False,
                   height_scale=1.0, elevation_range_m=None, cell_size_m=None, nodata="fill") -> Heightmap:
    """Load a heightmap file as a :class:`Heightmap` (float32 metres, north-up).

    Parameters
    ----------
    path : str or os.PathLike
    format : one of :data:`FORMATS`, or None to detect it from the extension.
    bits : 8 or 16 for RAW (``.raw`` is 8-bit unless ``bits=16``); None otherwise.
    width : samples a row, RAW only (default: square, side = sqrt(samples)).
    byte_order : ``"little"`` (default) or ``"big"``, 16-bit RAW only.
    flip_ns : swap north and south.
    height_scale : finite > 0; metres = native × height_scale (module docstring).
    elevation_range_m : (lo, hi) — map codes 0..max to lo..hi m (RAW, 8/16-bit images).
    cell_size_m : horizontal spacing, finite > 0 (default per format).
    nodata : ``"fill"`` (default) or ``"reject"``.
    """
    p = _as_path(path)
    fmt = _resolve_format(p, format, bits)
    _check_byte_order(p, byte_order)
    hs = _positive_finite(p, "height_scale", height_scale)
    rng = _check_range(p, elevation_range_m)
    cell = None if cell_size_m is None else _positive_finite(p, "cell_size_m", cell_size_m)
    if nodata not in _NODATA:
        raise HeightmapError(p, f"nodata={nodata!r} is not supported (allowed: 'fill', 'reject')")
    if width is not None:
        if isinstance(width, bool) or not isinstance(width, numbers.Integral) or int(width) < 2:
            raise HeightmapError(p, f"width={width!r} must be an integer >= 2")
        width = int(width)
        if fmt not in ("raw8", "raw16"):
            raise HeightmapError(p, f"width= applies to RAW only; a {fmt!r} file gives its own size")
    if rng is not None and fmt in ("hgt", "ter"):
        raise HeightmapError(
            p, f"elevation_range_m applies to RAW and 8/16-bit images only, not {fmt!r} (already metres)",
            "leave elevation_range_m unset (use height_scale)",
        )
    flip = bool(flip_ns)

    mask = None
    notes: list[str] = []
    default_cell = 1.0
    try:
        if fmt in ("raw8", "raw16"):
            from .raw import read_raw

            heights, notes = read_raw(p, bits=8 if fmt == "raw8" else 16, width=width, byte_order=byte_order,
                                      flip_ns=flip, height_scale=hs, elevation_range_m=rng)
        elif fmt == "hgt":
            from .hgt import read_hgt

            heights, mask, notes, default_cell = read_hgt(p, flip_ns=flip, height_scale=hs)
        elif fmt == "ter":
            from .terragen import read_ter

            heights, notes, default_cell = read_ter(p, flip_ns=flip, height_scale=hs)
        else:
            from .image import read_image

            heights, mask, notes = read_image(p, flip_ns=flip, height_scale=hs, elevation_range_m=rng)
    except HeightmapError:
        raise
    except (OSError, ValueError, EOFError, MemoryError) as exc:
        raise HeightmapError(p, f"cannot read the file: {exc}") from exc

    if mask is not None and mask.any():
        count = int(np.count_nonzero(mask))
        if count == mask.size:
            raise HeightmapError(p, f"every sample ({count}) is no-data: there is nothing to load")
        if nodata == "reject":
            r, c = divmod(int(np.argmax(mask)), mask.shape[1])
            raise HeightmapError(
                p, f"{count} no-data samples, the first at (row {r}, col {c})",
                "pass nodata='fill' to fill them from their neighbours",
            )
        heights, count = fill_nodata(heights, mask)
        notes.append(f"filled {count} no-data samples from their neighbours")
    else:
        mask = None

    return Heightmap(
        heights=heights,
        cell_size_m=cell if cell is not None else default_cell,
        source=str(p),
        format=fmt,
        nodata_mask=mask,
        notes=notes,
    )


def save_heightmap(heightmap, path, *, format=None, bits=None, byte_order="little", flip_ns=False,
                   height_scale=1.0, overwrite=False) -> pathlib.Path:
    """Write ``heightmap`` to ``path`` atomically; returns the path written.

    ``format`` defaults to the extension's (:func:`detect_format`). ``bits``:
    RAW 8/16; images: ``.png`` 8/16 (default 16), ``.tif`` 8/16/32 (32 = float,
    default 16), ``.exr`` 32 only. The height rule is inverted (module
    docstring); heights that do not fit raise HeightmapError and nothing is
    written. ``.ter`` stores SCAL = ``heightmap.cell_size_m``.
    """
    p = _as_path(path)
    fmt = _resolve_format(p, format, bits)
    _check_byte_order(p, byte_order)
    hs = _positive_finite(p, "height_scale", height_scale)
    if isinstance(heightmap, Heightmap):
        hm = heightmap
    elif isinstance(heightmap, np.ndarray):
        hm = Heightmap(heights=heightmap)
    else:
        raise HeightmapError(p, f"expected a Heightmap, got {type(heightmap).__name__}")
    heights = hm.heights
    if heights.shape[0] < 2 or heights.shape[1] < 2:
        raise HeightmapError(p, f"a {hm.cols}×{hm.rows} map is too small: a heightmap needs at least 2×2 samples")
    if not np.all(np.isfinite(heights)):
        raise HeightmapError(p, "the heightmap has NaN or infinite heights; nothing was written")
    flip = bool(flip_ns)

    ext = p.suffix.lower()
    img_bits = None
    if fmt == "image":
        from .image import IMAGE_WRITE_BITS

        if ext not in IMAGE_WRITE_BITS:
            raise HeightmapError(
                p, f"cannot write an image with extension {ext!r} (supported: {', '.join(IMAGE_WRITE_BITS)})"
            )
        allowed = IMAGE_WRITE_BITS[ext]
        img_bits = allowed[0] if bits is None else int(bits)
        if img_bits not in allowed:
            raise HeightmapError(
                p, f"bits={bits} is not valid for {ext} (allowed: {', '.join(map(str, allowed))})"
            )
    if fmt == "ter":
        cell = _positive_finite(p, "cell_size_m", hm.cell_size_m)

    try:
        with atomic_output(p, overwrite=bool(overwrite), error=HeightmapError) as tmp:
            if fmt in ("raw8", "raw16"):
                from .raw import write_raw

                write_raw(heights, tmp, p, bits=8 if fmt == "raw8" else 16, byte_order=byte_order,
                          flip_ns=flip, height_scale=hs)
            elif fmt == "hgt":
                from .hgt import write_hgt

                write_hgt(heights, tmp, p, flip_ns=flip, height_scale=hs)
            elif fmt == "ter":
                from .terragen import write_ter

                write_ter(heights, tmp, p, flip_ns=flip, height_scale=hs, cell_size_m=cell)
            else:
                from .image import write_image

                write_image(heights, tmp, p, bits=img_bits, flip_ns=flip, height_scale=hs)
    except HeightmapError:
        raise
    except (ValueError, MemoryError) as exc:
        raise HeightmapError(p, f"write failed: {exc}; nothing was written") from exc
    return p
