"""GeoTIFF georeferencing through tifffile: the cell spacing and GDAL's no-data value.

tifffile (pure Python) parses the file; this module only interprets the
first page's tags:

=====================  =====  ================================================
ModelPixelScaleTag     33550  (sx, sy, sz): cell size in CRS units
ModelTiepointTag       33922  (i, j, k, x, y, z): raster (i, j) is CRS (x, y)
ModelTransformation    34264  4×4 raster → CRS matrix; accepted only north-up
                              (no rotation, shear or mirroring)
GeoKeyDirectoryTag     34735  GTModelTypeGeoKey 1024 (1 projected, 2 geographic),
                              ProjLinearUnitsGeoKey 3076 (9001 metre, 9002 foot,
                              9003 US survey foot; absent → metre, noted),
                              GeogAngularUnitsGeoKey 2054 (9102 degree, the default)
GDAL_NODATA            42113  ASCII number (``-9999``, ``nan``, ``-3.4e+38``)
=====================  =====  ================================================

Spacing (east-west x, north-south y, metres): projected → pixel scale × the
unit's metres; geographic → the degrees' WGS84 arcs at the raster's centre
latitude (:mod:`.geodesy`). Samples equal to GDAL_NODATA (in the pixels'
own type) are no-data. A TIFF with none of these tags is a plain image.

Without OpenImageIO, :func:`read_tiff_pixels` reads the pixels too
(uncompressed or deflate only). tifffile is imported inside the functions,
so the model imports without it.
"""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass

import numpy as np

from ..errors import HeightmapError
from .geodesy import degrees_to_metres
from .raw import value_mask

__all__ = ["GeoTiff", "read_geotiff", "read_tiff_pixels", "TIFFFILE_MISSING"]

TIFFFILE_MISSING = ("GeoTIFF tags (cell spacing, no-data) were not read: the tifffile package is missing "
                    "(pip install tifffile==2026.3.3; in Blender, reinstall the extension, which bundles it)")

_PIXEL_SCALE, _TIEPOINT, _TRANSFORM, _GEOKEYS, _GDAL_NODATA = 33550, 33922, 34264, 34735, 42113
_GEO_TAGS = (_PIXEL_SCALE, _TIEPOINT, _TRANSFORM, _GEOKEYS, _GDAL_NODATA)
_PROJECTED, _GEOGRAPHIC = 1, 2
_DEGREE = 9102
#: ProjLinearUnitsGeoKey code → (plural name, metres a unit)
_LINEAR_UNITS = {9001: ("metres", 1.0), 9002: ("feet", 0.3048), 9003: ("US survey feet", 1200.0 / 3937.0)}
_READABLE_COMPRESSION = (1, 8, 32946)   # none, Adobe deflate, deflate
_READABLE_PREDICTOR = (1, 2)            # none, horizontal differencing


@dataclass(frozen=True)
class GeoTiff:
    """What a TIFF's geo tags say."""

    cell_xy_m: tuple[float, float] | None
    """(east-west, north-south) metres; None when the file gives no spacing or it was not asked for."""
    spacing: str
    """How the spacing was found, for the note."""
    nodata_text: str | None
    """GDAL_NODATA as written in the file; None without the tag."""

    def nodata_mask(self, pixels: np.ndarray) -> np.ndarray | None:
        """bool mask of ``pixels`` equal to GDAL_NODATA in their own type; None without the tag.

        NaN matches nothing (NaN samples are no-data anyway), nor does a value
        the type cannot hold (2.5 or -32768 in uint16).
        """
        if self.nodata_text is None:
            return None
        return value_mask(pixels, float(self.nodata_text))

    def note(self, nodata_count: int) -> str:
        """``"GeoTIFF: <spacing>; no-data <value> (<count> samples)"`` (no-data part only with the tag)."""
        nodata = "" if self.nodata_text is None else f"; no-data {self.nodata_text} ({nodata_count} samples)"
        return f"GeoTIFF: {self.spacing}{nodata}"


def _tifffile():
    try:
        import tifffile
    except ImportError:
        return None
    return tifffile


def _name(code) -> str:
    """A tifffile enum's name, or the bare code."""
    return getattr(code, "name", str(code))


def _why(exc: Exception) -> str:
    return f"{type(exc).__name__}: {exc}"


def _m(v: float) -> str:
    return f"{v:.4g}"


def read_geotiff(path: pathlib.Path, *, spacing: bool = True) -> tuple[GeoTiff | None, list[str]]:
    """(GeoTiff or None for a TIFF without geo tags, notes).

    ``spacing=False`` (the caller sets the cell size itself) skips the
    spacing, so unsupported units cannot stop the load. Without tifffile, or
    when it cannot parse the file, returns None and a note saying so.
    Raises HeightmapError for georeferencing it cannot turn into a
    north-up grid in metres, or a GDAL_NODATA that is not a number.
    """
    tifffile = _tifffile()
    if tifffile is None:
        return None, [TIFFFILE_MISSING]
    try:
        with tifffile.TiffFile(path) as tif:
            page = tif.pages.first
            tags = {code: page.tags.valueof(code) for code in _GEO_TAGS}
            keys = page.geotiff_tags or {}
            rows = int(page.imagelength)
    except Exception as exc:  # tifffile raises assorted errors on damaged files; OIIO judges the pixels
        return None, [f"GeoTIFF tags were not read: tifffile cannot parse the file ({_why(exc)})"]
    if all(v is None for v in tags.values()):
        return None, []
    nodata = _nodata_text(path, tags[_GDAL_NODATA])
    if not spacing:
        return GeoTiff(None, "cells from cell_size_m", nodata), []
    if tags[_PIXEL_SCALE] is None and tags[_TRANSFORM] is None:
        return GeoTiff(None, "no pixel scale or transformation, cells 1 m", nodata), []
    cell, what = _cell_spacing(path, tags, keys, rows)
    return GeoTiff(cell, what, nodata), []


def _nodata_text(path, value) -> str | None:
    if value is None:
        return None
    text = str(value).strip().strip("\x00").strip()
    try:
        float(text)
    except ValueError:
        raise HeightmapError(path, f"GDAL_NODATA (tag 42113) {text!r} is not a number") from None
    return text


def _key(path, keys: dict, name: str, key_id: int) -> int | None:
    """A GeoKey's integer code, or None when absent."""
    value = keys.get(name)
    if value is None:
        return None
    if isinstance(value, (int, np.integer)):
        return int(value)
    raise HeightmapError(path, f"{name} ({key_id}) = {value!r} is not a code")


def _grid(path, tags: dict, rows: int) -> tuple[float, float, float | None]:
    """(x step, y step, CRS y of the raster's centre or None) in CRS units, both steps > 0."""
    matrix = tags[_TRANSFORM]
    if matrix is not None:
        if len(matrix) != 16:
            raise HeightmapError(path, f"ModelTransformationTag (34264) holds {len(matrix)} numbers, not 16")
        a, b, _, _, e, f, _, h = (float(v) for v in matrix[:8])
        if b != 0 or e != 0 or not (a > 0 and f < 0 and math.isfinite(a) and math.isfinite(f)):
            raise HeightmapError(
                path, f"ModelTransformationTag (34264) raster → CRS terms [[{a:g}, {b:g}], [{e:g}, {f:g}]] "
                      f"are not a north-up grid (rotation, shear or mirroring is not supported)",
                "warp the raster north-up first, e.g. gdalwarp in.tif out.tif",
            )
        return a, -f, h + f * rows / 2.0
    sx, sy = (float(v) for v in tags[_PIXEL_SCALE][:2])
    if not (math.isfinite(sx) and math.isfinite(sy) and sx > 0 and sy > 0):
        raise HeightmapError(path, f"ModelPixelScaleTag (33550) x, y = {sx:g}, {sy:g} must be finite and > 0")
    tie = tags[_TIEPOINT]
    if tie is None or len(tie) < 6:
        return sx, sy, None
    return sx, sy, float(tie[4]) - (rows / 2.0 - float(tie[1])) * sy


def _cell_spacing(path, tags: dict, keys: dict, rows: int) -> tuple[tuple[float, float], str]:
    """((x, y) metres, description) for a raster with a pixel scale or a transformation."""
    sx, sy, centre_y = _grid(path, tags, rows)
    model = _key(path, keys, "GTModelTypeGeoKey", 1024)
    if model == _PROJECTED:
        return _projected(path, keys, sx, sy)
    if model == _GEOGRAPHIC:
        return _geographic(path, keys, sx, sy, centre_y)
    what = "is missing" if model is None else f"= {model} is not supported"
    raise HeightmapError(path, f"GTModelTypeGeoKey (1024) {what} (1 projected, 2 geographic)",
                         "pass cell_size_m= to set the spacing yourself")


def _projected(path, keys: dict, sx: float, sy: float) -> tuple[tuple[float, float], str]:
    unit = _key(path, keys, "ProjLinearUnitsGeoKey", 3076)
    if unit is not None and unit not in _LINEAR_UNITS:
        known = ", ".join(f"{c} {n}" for c, (n, _) in _LINEAR_UNITS.items())
        raise HeightmapError(path, f"ProjLinearUnitsGeoKey (3076) = {unit} is not a supported linear unit "
                                   f"({known})", "pass cell_size_m= to set the spacing yourself")
    name, factor = _LINEAR_UNITS[9001 if unit is None else unit]
    x, y = sx * factor, sy * factor
    what = f"projected CRS, cells {_m(x)} m × {_m(y)} m"
    if unit is None:
        what += " (ProjLinearUnitsGeoKey absent: metres assumed)"
    elif factor != 1.0:
        what += f" ({sx:g} × {sy:g} {name})"
    return (x, y), what


def _geographic(path, keys: dict, sx: float, sy: float, lat: float | None) -> tuple[tuple[float, float], str]:
    unit = _key(path, keys, "GeogAngularUnitsGeoKey", 2054)
    if unit not in (None, _DEGREE):
        raise HeightmapError(path, f"GeogAngularUnitsGeoKey (2054) = {unit} is not supported (9102 degree)",
                             "pass cell_size_m= to set the spacing yourself")
    if lat is None:
        raise HeightmapError(path, "a geographic GeoTIFF needs ModelTiepointTag (33922) to give its latitude",
                             "pass cell_size_m= to set the spacing yourself")
    if not (math.isfinite(lat) and -90.0 < lat < 90.0):
        raise HeightmapError(path, f"the raster's centre latitude {lat:g}° (from the tie point and pixel "
                                   f"scale) is not inside -90..90", "pass cell_size_m= to set the spacing yourself")
    x, y = degrees_to_metres(sx, sy, lat)
    hemisphere = "N" if lat >= 0 else "S"
    return (x, y), (f"geographic CRS, cells {_m(x)} m × {_m(y)} m "
                    f"({sx:.6g}° × {sy:.6g}° at {abs(lat):.4g}° {hemisphere}, WGS84)")


def read_tiff_pixels(path: pathlib.Path) -> tuple[np.ndarray, int] | None:
    """(first channel of the first page, 2-D in the file's dtype; channel count), or None
    without tifffile. For uncompressed or deflate TIFFs only (HeightmapError otherwise)."""
    tifffile = _tifffile()
    if tifffile is None:
        return None
    try:
        with tifffile.TiffFile(path) as tif:
            page = tif.pages.first
            compression, predictor = page.compression, page.predictor
            readable = compression in _READABLE_COMPRESSION and predictor in _READABLE_PREDICTOR
            pixels = page.asarray() if readable else None
            axes, channels = page.axes, int(page.samplesperpixel)
    except Exception as exc:  # tifffile raises assorted errors on damaged files
        raise HeightmapError(path, f"cannot read the TIFF: {_why(exc)}") from exc
    if pixels is None:
        raise HeightmapError(
            path, f"OpenImageIO is not available and tifffile alone reads only uncompressed or deflate "
                  f"TIFFs; this one is {_name(compression)} (predictor {_name(predictor)})",
            "install OpenImageIO or save the TIFF uncompressed",
        )
    if "S" in axes:
        pixels = np.take(pixels, 0, axis=axes.index("S"))
    if pixels.ndim != 2:
        raise HeightmapError(path, f"unexpected pixel array shape {pixels.shape} (axes {axes})")
    return pixels, channels
