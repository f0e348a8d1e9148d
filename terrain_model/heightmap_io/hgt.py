"""SRTM ``.hgt`` tiles: headerless big-endian int16, 1201² (3″) or 3601² (1″) samples.

Height rule: metres = int16 value × ``height_scale`` (the file is in metres).
-32768 marks no data (voids); the loader fills or rejects those.
Rows run north → south, as the project's arrays do.

Cell size default: 90 m for 1201² and 30 m for 3601² — approximate: the
tile is 1° × 1°, so the north-south spacing is 3″/1″ of latitude
(≈ 92.6 m / 30.9 m) and the east-west spacing shrinks with cos(latitude).
Pass ``cell_size_m=`` for the real value.

The writer stores round(metres / height_scale) and refuses values outside
-32767..32767 (never clips); it writes only the two valid tile sizes.
"""

from __future__ import annotations

import pathlib

import numpy as np

from ..errors import HeightmapError
from .raw import codes_to_metres, file_size, quantise, read_array

__all__ = ["read_hgt", "write_hgt", "HGT_SIDES", "HGT_NODATA"]

HGT_SIDES = {1201: 90.0, 3601: 30.0}
HGT_NODATA = -32768


def _valid_sizes() -> str:
    return " or ".join(f"{2 * s * s} bytes ({s}²)" for s in HGT_SIDES)


def read_hgt(path: pathlib.Path, *, flip_ns: bool, height_scale: float):
    """Returns (heights float32 north-up, nodata mask or None, notes, default cell size m)."""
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
    cell = HGT_SIDES[side]
    notes = [
        f"SRTM {side}² tile: cell size {cell:g} m is approximate "
        f"({'3' if side == 1201 else '1'} arc-second; east-west spacing shrinks with latitude)"
    ]
    return heights, mask, notes, cell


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
