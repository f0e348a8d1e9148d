"""SRTM ``.hgt`` tiles: headerless big-endian int16, 1201² (3″) or 3601² (1″) samples.

Height rule: metres = int16 value × ``height_scale`` (the file is in metres).
-32768 marks no data (voids); the loader fills or rejects those.
Rows run north → south, as the project's arrays do.

Cell size: a tile is 1° × 1° with 3″ (1201²) or 1″ (3601²) between
samples. Its name (``N46E007.hgt``, ``s12w077.SRTMGL1.hgt``: the south-west
corner) gives the latitude, and the spacing is that angle's WGS84 arc at
the tile's centre latitude (:mod:`.geodesy`): east-west (x) narrower than
north-south (y) away from the equator — N46E007 3″ is ≈ 64.0 m × 92.6 m.
A name without a latitude falls back to square 90 m / 30 m cells
(approximate; a note says so).

The writer stores round(metres / height_scale) and refuses values outside
-32767..32767 (never clips); it writes only the two valid tile sizes.
"""

from __future__ import annotations

import pathlib
import re

import numpy as np

from ..errors import HeightmapError
from .geodesy import degrees_to_metres
from .raw import codes_to_metres, file_size, quantise, read_array

__all__ = ["read_hgt", "write_hgt", "parse_tile_name", "HGT_SIDES", "HGT_NODATA"]

#: tile side (samples) → arc-seconds between samples
HGT_SIDES = {1201: 3, 3601: 1}
HGT_NODATA = -32768
_TILE_NAME = re.compile(r"([NS])(\d{2})([EW])(\d{3})(?![A-Za-z0-9])", re.IGNORECASE)


def _valid_sizes() -> str:
    return " or ".join(f"{2 * s * s} bytes ({s}²)" for s in HGT_SIDES)


def parse_tile_name(path: pathlib.Path) -> tuple[str, int] | None:
    """(tile name, south-edge latitude in degrees, -90..89) from a name starting like
    ``N46E007.hgt`` (case-insensitive; ``.``/``_`` and any suffix may follow the
    code); None if the name has none."""
    m = _TILE_NAME.match(path.name)
    if m is None:
        return None
    lat = int(m[2]) if m[1].upper() == "N" else -int(m[2])
    if not (-90 <= lat <= 89 and int(m[4]) <= 180):
        return None
    return m[0].upper(), lat


def _tile_cells(path: pathlib.Path, side: int):
    """(default cell: (x, y) metres or a square size, note) for a tile of ``side``²."""
    arcsec = HGT_SIDES[side]
    found = parse_tile_name(path)
    if found is None:
        cell = 30.0 * arcsec
        return cell, (
            f"SRTM {side}² tile: the name {path.name!r} gives no latitude, so cells are "
            f"{cell:g} m × {cell:g} m (square, approximate: east-west spacing shrinks with latitude); "
            f"name the tile like N46E007.hgt or pass cell_size_m"
        )
    name, lat = found
    centre = lat + 0.5
    x, y = degrees_to_metres(arcsec / 3600.0, arcsec / 3600.0, centre)
    hemisphere = "N" if centre > 0 else "S"
    return (x, y), (
        f"SRTM {side}² tile {name}: cells {x:.1f} m east-west × {y:.1f} m north-south "
        f"({arcsec}″ at {abs(centre):g}° {hemisphere}, WGS84)"
    )


def read_hgt(path: pathlib.Path, *, flip_ns: bool, height_scale: float):
    """Returns (heights float32 north-up, nodata mask or None, notes, default cell:
    (x, y) metres from the tile name, or the square 90/30 m fallback)."""
    size = file_size(path)
    side = None
    for s in HGT_SIDES:
        if size == 2 * s * s:
            side = s
    if side is None:
        raise HeightmapError(
            path, f"{size} bytes is not an SRTM .hgt size: a tile is {_valid_sizes()}",
            "the file is truncated or not an SRTM tile; load a headerless 16-bit map as raw16 instead",
        )
    codes = read_array(path, np.dtype(">i2"), side * side).reshape(side, side)
    mask = codes == HGT_NODATA
    if flip_ns:
        mask = mask[::-1]
    if not mask.any():
        mask = None
    heights = codes_to_metres(codes, height_scale, 0.0, flip_ns)
    cell, note = _tile_cells(path, side)
    return heights, mask, [note], cell


def write_hgt(heights: np.ndarray, tmp_path: pathlib.Path, final_path, *, flip_ns: bool,
              height_scale: float) -> None:
    rows, cols = heights.shape
    if rows != cols or rows not in HGT_SIDES:
        raise HeightmapError(
            final_path,
            f"an SRTM .hgt tile is 1201×1201 or 3601×3601 samples, this map is {cols}×{rows}",
            "resample the map or save as .r16/.ter/.tif",
        )
    h = heights[::-1] if flip_ns else heights
    codes = quantise(final_path, h, height_scale, -32767, 32767,
                     ".hgt (int16 metres, -32768 reserved for no data)", height_scale, ">i2")
    codes.tofile(tmp_path)
