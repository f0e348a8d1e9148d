"""Terragen ``.ter`` terrain files (read and write).

Layout (Planetside's "Terragen Terrain file specification"; all values
little-endian; chunks are a 4-byte marker then data, with no length field,
aligned to 4 bytes):

=========  ================================================================
header     ``TERRAGEN`` then ``TERRAIN `` (16 bytes)
``SIZE``   int16 (points on the shortest side − 1), 2 bytes padding
``XPTS``   int16 points in x (west→east), 2 bytes padding — non-square only
``YPTS``   int16 points in y (south→north), 2 bytes padding — non-square only
``SCAL``   3 × float32: metres per terrain unit in x, y, z (default 30)
``CRAD``   float32 planet radius in km (ignored here)
``CRVM``   uint32 curve mode (0 flat, 1 draped on a sphere; ignored here)
``ALTW``   int16 HeightScale, int16 BaseHeight, then XPTS × YPTS int16
           elevations, rows from **south to north**
``EOF ``   end marker (old Terragen versions need it; GDAL omits it)
=========  ================================================================

Height rule: metres = (BaseHeight + Elevation × HeightScale / 65536) × SCAL_z
× ``height_scale`` (terrain units → metres by the SCAL chunk, 30 m a unit
by default). Cell size defaults to (SCAL_x, SCAL_y). Rows are flipped to north-up
(``flip_ns=True`` keeps the file's south-first order). A ``.ter`` cannot
hold no-data.

The writer stores SCAL = (cell_size_m, north-south spacing, cell_size_m), picks the integer BaseHeight
nearest the middle of the range and the smallest HeightScale that holds
it, so the int16 range is used fully; a written file reads back within
one quantisation step (HeightScale / 65536 terrain units, at least
SCAL / 65536 m). Heights that do not fit the int16 fields raise.
"""

from __future__ import annotations

import math
import pathlib
import struct

import numpy as np

from ..errors import HeightmapError
from .raw import file_size, require_min_shape

__all__ = ["read_ter", "write_ter", "TER_MAGIC", "DEFAULT_SCAL_M"]

TER_MAGIC = b"TERRAGENTERRAIN "
DEFAULT_SCAL_M = 30.0


def _read_bytes(path: pathlib.Path) -> bytes:
    file_size(path)
    try:
        with open(path, "rb") as fh:
            return fh.read()
    except OSError as exc:
        raise HeightmapError(path, f"cannot read the file: {exc.strerror or exc}") from exc


def read_ter(path: pathlib.Path, *, flip_ns: bool, height_scale: float):
    """Returns (heights float32 north-up, notes, default cell size m)."""
    data = _read_bytes(path)
    try:
        return _parse(path, data, flip_ns, height_scale)
    except struct.error as exc:
        raise HeightmapError(path, f"truncated or corrupt Terragen file ({exc})") from exc


def _parse(path, data: bytes, flip_ns: bool, height_scale: float):
    if len(data) < 16 or data[:16] != TER_MAGIC:
        raise HeightmapError(
            path, f"not a Terragen terrain file: it does not start with 'TERRAGENTERRAIN ' "
                  f"(first bytes {data[:16]!r})",
        )
    pos = 16
    size = xpts = ypts = None
    scal = (DEFAULT_SCAL_M,) * 3
    notes: list[str] = []
    elev = None
    hs_bh = None
    n_bytes = len(data)
    while pos + 4 <= n_bytes:
        tag = data[pos:pos + 4]
        pos += 4
        if tag == b"EOF ":
            break
        if tag in (b"SIZE", b"XPTS", b"YPTS"):
            if pos + 4 > n_bytes:
                raise HeightmapError(path, f"truncated {tag.decode()} chunk at byte {pos - 4}")
            (value,) = struct.unpack_from("<H", data, pos)
            pos += 4
            if tag == b"SIZE":
                size = value
            elif tag == b"XPTS":
                xpts = value
            else:
                ypts = value
        elif tag == b"SCAL":
            scal = struct.unpack_from("<3f", data, pos)
            pos += 12
        elif tag == b"CRAD":
            struct.unpack_from("<f", data, pos)
            pos += 4
        elif tag == b"CRVM":
            (mode,) = struct.unpack_from("<I", data, pos)
            pos += 4
            if mode:
                notes.append(f"curve mode {mode} (drape on a sphere) ignored: loaded flat")
        elif tag == b"ALTW":
            if size is None and (xpts is None or ypts is None):
                raise HeightmapError(path, "ALTW chunk before the SIZE chunk: the map size is unknown")
            cols = xpts if xpts is not None else size + 1
            rows = ypts if ypts is not None else size + 1
            require_min_shape(path, rows, cols)
            hs_bh = struct.unpack_from("<hh", data, pos)
            pos += 4
            need = rows * cols * 2
            have = n_bytes - pos
            if need > have:
                raise HeightmapError(
                    path,
                    f"declares {cols}×{rows} samples ({need} bytes of elevations) but only {have} bytes "
                    f"follow the ALTW header: truncated or corrupt",
                )
            elev = np.frombuffer(data, dtype="<i2", count=rows * cols, offset=pos).reshape(rows, cols)
            pos += need
            if (rows * cols) % 2 and data[pos:pos + 2] == b"\0\0":
                pos += 2  # alignment padding
            break  # everything we need is read; trailing chunks (EOF) are irrelevant
        else:
            raise HeightmapError(
                path, f"unknown chunk {tag!r} at byte {pos - 4} before the elevation data "
                      f"(its size is unknown, so it cannot be skipped)",
            )
    if elev is None:
        raise HeightmapError(path, "no ALTW (elevation) chunk: truncated or not a terrain file")

    sx, sy, sz = (float(v) for v in scal)
    if not all(math.isfinite(v) and v > 0 for v in (sx, sy, sz)):
        raise HeightmapError(path, f"invalid SCAL chunk {scal}: scales must be finite and > 0")
    if not (sx == sy == sz):
        notes.append(f"non-uniform SCAL {sx:g}, {sy:g}, {sz:g} m: cells {sx:g} m east-west × "
                     f"{sy:g} m north-south, heights from z")
    height_scale_units, base_height = hs_bh
    scale = sz * height_scale / 65536.0 * height_scale_units
    offset = sz * height_scale * base_height
    src = elev if flip_ns else elev[::-1]
    heights = (src * scale + offset).astype(np.float32)
    if not np.all(np.isfinite(heights)):
        raise HeightmapError(path, f"height_scale={height_scale:g} overflows float32 heights")
    return heights, notes, (sx, sy)


def write_ter(heights: np.ndarray, tmp_path: pathlib.Path, final_path, *, flip_ns: bool,
              height_scale: float, cell_size_m: float, cell_size_y_m: float | None = None) -> None:
    rows, cols = heights.shape
    if rows > 32767 or cols > 32767:
        raise HeightmapError(final_path, f"{cols}×{rows} is too large for a .ter (at most 32767 a side)")
    if not np.all(np.isfinite(heights)):
        raise HeightmapError(final_path, "the heightmap has NaN or infinite heights; nothing was written")
    sc = float(np.float32(cell_size_m))  # SCAL is stored as float32: compute with that value
    metres_per_unit = sc * float(height_scale)
    units = np.asarray(heights, dtype=np.float64) / metres_per_unit
    lo, hi = float(units.min()), float(units.max())
    base = int(round((lo + hi) / 2.0))
    hscale = max(1, math.ceil(max((hi - base) * 65536.0 / 32767.0, (base - lo) * 65536.0 / 32768.0) - 1e-9))
    if not (-32768 <= base <= 32767) or hscale > 32767:
        hmin, hmax = float(np.min(heights)), float(np.max(heights))
        need = max(abs(hmin), abs(hmax), hmax - hmin) / 32000.0
        raise HeightmapError(
            final_path,
            f"heights {hmin:.6g} .. {hmax:.6g} m do not fit a .ter with SCAL={cell_size_m:g} m a unit and "
            f"height_scale={height_scale:g} (BaseHeight and HeightScale are int16 terrain units); "
            f"nothing was written (values are never clipped)",
            f"use cell_size_m × height_scale >= {need:.6g} m a terrain unit",
        )
    codes = np.rint((units - base) * (65536.0 / hscale))
    np.clip(codes, -32768, 32767, out=codes)  # only float rounding can reach past the bounds
    src = codes if flip_ns else codes[::-1]
    elev = np.ascontiguousarray(src, dtype="<i2")

    parts = [TER_MAGIC, b"SIZE", struct.pack("<hh", min(rows, cols) - 1, 0)]
    if rows != cols:
        parts += [b"XPTS", struct.pack("<hh", cols, 0), b"YPTS", struct.pack("<hh", rows, 0)]
    sy = sc if cell_size_y_m is None else float(np.float32(cell_size_y_m))
    parts += [b"SCAL", struct.pack("<3f", sc, sy, sc), b"ALTW", struct.pack("<hh", hscale, base)]
    tail = (b"\0\0" if (rows * cols) % 2 else b"") + b"EOF "
    with open(tmp_path, "wb") as fh:
        fh.write(b"".join(parts))
        elev.tofile(fh)
        fh.write(tail)
