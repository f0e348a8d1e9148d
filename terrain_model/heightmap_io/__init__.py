"""Heightmap loaders and writers (bpy-free): RAW 8/16-bit, SRTM ``.hgt``,
Terragen ``.ter`` and images (PNG/TIFF/EXR through OpenImageIO; GeoTIFF tags
through tifffile).

Height rule
-----------
metres = native × ``height_scale``, where *native* is

=============  ==============================================================
RAW 8-bit      the byte value 0..255 (the thesis's scaleY: 1.0 → byte 255 = 255 m)
RAW 16-bit     value / 256 (a 16-bit map and its 8-bit reduction give the same metres)
8-bit image    value 0..255, like RAW 8-bit
16-bit image   value / 256, like RAW 16-bit
float image    the value, in metres (signed integer images too)
RAW int16/f32  the value, metres (only as an ENVI header describes the file)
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

RAW sidecars (:mod:`.sidecar`): ``NAME.r16.hdr``/``NAME.hdr`` (ENVI) or
``NAME.json`` (the project's own, as beside ``scenes/dems/*.r16``) give a
RAW file's width and height, sample type and byte order, header offset,
elevation range, cell size and no-data value. They fill only the options
the caller left unset (``width``, ``bits`` on ``.raw``, ``byte_order``,
``elevation_range_m``, ``cell_size_m``); explicit options win, and one that
makes the sidecar's shape impossible is an error naming both. A note
(``read NAME.json: 87 × 61 samples, 94..195 m, cells 10 m``) says what was
used. Without a sidecar a non-square RAW is refused, naming the shapes that
fit (``HeightmapError.field``/``choices``).

Orientation: arrays are north-up (row 0 = north), as RAW, ``.hgt`` and
images store them; ``.ter`` stores rows south → north and is flipped.
``flip_ns=True`` swaps north and south (Terragen's way of reading RAW),
both when reading and when writing.

Cell size (east-west x between columns, north-south y between rows) is
the file's own unless ``cell_size_m`` is given (then square, or
(``cell_size_m``, ``cell_size_y_m``)): ``.ter`` → SCAL (30 m by default);
``.hgt`` → 3″/1″ as WGS84 metres at the latitude in the tile's name
(``N46E007.hgt``: 64.0 m × 92.6 m; square 90/30 m without one); a GeoTIFF
→ its pixel scale in metres (:mod:`.geotiff`); RAW → its sidecar's;
everything else 1 m. The
loaded map's ``cell_size_y_m`` is None when x == y.

No-data (``.hgt`` -32768, NaN/inf in float images and float RAW, a
GeoTIFF's GDAL_NODATA value, an ENVI ``data ignore value``): ``nodata="fill"``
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
from ..heightmap import Heightmap, cell_pair
from ..atomic import atomic_output
from .nodata import fill_nodata

__all__ = [
    "FORMATS",
    "file_metadata",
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


def _check_cells(p, cell_size_m, cell_size_y_m) -> tuple[float, float] | None:
    """(east-west, north-south) metres asked for, or None for the file's own spacing."""
    if cell_size_m is None:
        if cell_size_y_m is not None:
            raise HeightmapError(p, f"cell_size_y_m={cell_size_y_m!r} needs cell_size_m (the east-west "
                                    f"spacing) too", "pass cell_size_m=, or neither for the file's own spacing")
        return None
    x = _positive_finite(p, "cell_size_m", cell_size_m)
    return x, x if cell_size_y_m is None else _positive_finite(p, "cell_size_y_m", cell_size_y_m)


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


_RAW_NAMES = {8: "raw8", 16: "raw16", 32: "raw32"}


def _read_raw_file(p, fmt: str, depth: str | None, width, byte_order, flip: bool, hs: float, rng, cell):
    """(heights, mask, notes, default cell, format name) of a RAW file; its sidecar, if any,
    fills the options left unset. ``depth`` is the option that fixed the bit depth
    (``"bits=16"``, ``"format='raw16'"``) or None."""
    from .raw import read_raw, sample_bits
    from .sidecar import find_sidecar

    side = find_sidecar(p)
    sample = "uint8" if fmt == "raw8" else "uint16"
    if side is None:
        heights, mask, notes = read_raw(p, sample=sample, width=width, byte_order=byte_order or "little",
                                        flip_ns=flip, height_scale=hs, elevation_range_m=rng)
        return heights, mask, notes, 1.0, fmt
    other_depth = depth is not None and side.bits != sample_bits(sample)
    if other_depth and width is None:
        raise _depth_contradicts(p, side, depth, sample_bits(sample))
    if not other_depth:
        sample = side.sample
    given = {"width": (width, side.width), "byte_order": (byte_order, side.byte_order if side.bits > 8 else None),
             "elevation_range_m": (rng, side.elevation_range_m), "cell_size_m": (cell, side.cell_xy_m)}
    overridden = [depth.partition("=")[0]] if other_depth else []
    overridden += [k for k, (mine, theirs) in given.items() if None not in (mine, theirs) and mine != theirs]
    heights, mask, notes = read_raw(
        p, sample=sample, width=side.width if width is None else width,
        byte_order=byte_order or side.byte_order, flip_ns=flip, height_scale=hs,
        elevation_range_m=side.elevation_range_m if rng is None else rng, header_offset=side.header_offset,
        nodata_value=side.nodata_value,
        hint=f"{side.path.name} says {side.width} × {side.height} {side.sample} samples",
    )
    if overridden:
        notes.insert(0, f"the options given override {side.path.name}: {', '.join(overridden)}")
    return heights, mask, [side.note, *notes], side.cell_xy_m or 1.0, _RAW_NAMES[sample_bits(sample)]


def _depth_contradicts(p, side, depth: str, bits: int) -> HeightmapError:
    """``bits=``/``format=`` asks for another depth than the sidecar's, so its shape cannot fill the file."""
    n = side.width * side.height
    return HeightmapError(
        p, f"{depth} contradicts {side.path.name}: its {side.width} × {side.height} samples fill the file at "
           f"{side.bits}-bit ({n * side.bits // 8} bytes), not at {bits}-bit ({n * bits // 8} bytes)",
        f"leave {depth.partition('=')[0]} unset to use the sidecar's {side.bits}-bit, or give width= as well",
    )


def file_metadata(path) -> str:
    """What a heightmap file's own metadata will set, in a line for the import dialog:
    a sidecar's note (``read NAME.json: 87 × 61 samples, ...``), an SRTM tile's latitude,
    or "" (nothing known before loading). A broken sidecar gives its error's text."""
    p = pathlib.Path(path)
    if not p.is_file():
        return ""
    ext = p.suffix.lower()
    if ext == ".hgt":
        from .hgt import parse_tile_name

        tile = parse_tile_name(p)
        return (f"SRTM tile {tile[0]}: cell sizes from its latitude" if tile
                else "SRTM tile without a latitude in its name: square cells")
    if _EXTENSIONS.get(ext) in ("raw8", "raw16"):
        from .sidecar import find_sidecar

        try:
            sc = find_sidecar(p)
        except HeightmapError as err:
            return str(err)
        return sc.note if sc is not None else ""
    return ""


def load_heightmap(path, *, format=None, bits=None, width=None, byte_order=None, flip_ns=False,
                   height_scale=1.0, elevation_range_m=None, cell_size_m=None, cell_size_y_m=None,
                   nodata="fill") -> Heightmap:
    """Load a heightmap file as a :class:`Heightmap` (float32 metres, north-up).

    Parameters
    ----------
    path : str or os.PathLike
    format : one of :data:`FORMATS`, or None to detect it from the extension.
    bits : 8 or 16 for RAW (``.raw`` is 8-bit unless ``bits=16`` or a sidecar says); None otherwise.
    width : samples a row, RAW only (default: a sidecar's, else square, side = sqrt(samples)).
    byte_order : ``"little"`` or ``"big"``, 16-bit RAW only; None (default) = a sidecar's, else little.
    flip_ns : swap north and south.
    height_scale : finite > 0; metres = native × height_scale (module docstring).
    elevation_range_m : (lo, hi) — map codes 0..max to lo..hi m (RAW, 8/16-bit images);
        None (default) = a RAW sidecar's, else the height rule.
    cell_size_m : east-west spacing (between columns), metres, finite > 0. Alone it
        sets square cells, overriding the file's spacing; None (default) keeps the
        file's own (module docstring; a RAW sidecar's).
    cell_size_y_m : north-south spacing (between rows), metres, finite > 0; only
        together with ``cell_size_m``.
    nodata : ``"fill"`` (default) or ``"reject"``.

    The result's ``cell_size_y_m`` is None when the cells are square. A RAW file's
    sidecar (:mod:`.sidecar`) fills only the options left unset; its note is in
    the result's ``notes``.
    """
    p = _as_path(path)
    fmt = _resolve_format(p, format, bits)
    if byte_order is not None:
        _check_byte_order(p, byte_order)
    hs = _positive_finite(p, "height_scale", height_scale)
    rng = _check_range(p, elevation_range_m)
    cell = _check_cells(p, cell_size_m, cell_size_y_m)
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
    default_cell: float | tuple[float, float] = 1.0
    try:
        if fmt in ("raw8", "raw16"):
            depth = f"bits={bits}" if bits is not None else None if format is None else f"format={format!r}"
            heights, mask, notes, default_cell, fmt = _read_raw_file(p, fmt, depth, width, byte_order, flip, hs,
                                                                     rng, cell)
        elif fmt == "hgt":
            from .hgt import read_hgt

            heights, mask, notes, default_cell = read_hgt(p, flip_ns=flip, height_scale=hs)
        elif fmt == "ter":
            from .terragen import read_ter

            heights, notes, default_cell = read_ter(p, flip_ns=flip, height_scale=hs)
        else:
            from .image import read_image

            heights, mask, notes, default_cell = read_image(p, flip_ns=flip, height_scale=hs,
                                                            elevation_range_m=rng, file_cell=cell is None)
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

    x, y = cell_pair(cell if cell is not None else default_cell)
    return Heightmap(
        heights=heights,
        cell_size_m=x,
        cell_size_y_m=None if x == y else y,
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

                write_ter(heights, tmp, p, flip_ns=flip, height_scale=hs, cell_size_m=cell,
                          cell_size_y_m=hm.cell_size_y_m)
            else:
                from .image import write_image

                write_image(heights, tmp, p, bits=img_bits, flip_ns=flip, height_scale=hs)
    except HeightmapError:
        raise
    except (ValueError, MemoryError) as exc:
        raise HeightmapError(p, f"write failed: {exc}; nothing was written") from exc
    return p
