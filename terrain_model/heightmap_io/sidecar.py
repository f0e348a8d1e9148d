"""Sidecar metadata beside a RAW heightmap: the project's JSON and ENVI ``.hdr``.

A headerless RAW file says nothing of its shape, heights or spacing; a
sidecar does. :func:`find_sidecar` looks, in this order, for

* ``NAME.r16.hdr``, then ``NAME.hdr``: an ENVI header (text starting with
  ``ENVI``; a ``.hdr`` that does not is another format's and is skipped);
* ``NAME.json``: the project's own sidecar (``scenes/dems/*.json``), unless
  its ``"file"`` names another file;

and returns a :class:`Sidecar`, or None. The loader uses its values only
for the options the caller left unset. Content it cannot use, or that
contradicts the data file (its size, the bit depth of ``.r8``/``.r16``),
raises HeightmapError naming the sidecar, the key and the value.

JSON keys (others are descriptive and ignored)
----------------------------------------------
=====================  =========================================================
width, height          samples a row, rows (required)
format                 words from raw, unsigned, 8-bit, 16-bit, little-endian,
                       big-endian, row-major, no header; without a bit depth the
                       file size gives it (1 or 2 bytes a sample)
row_order              ``first row = north edge[, first column = west edge]``
min/max_elevation_m    codes 0..max map to min..max metres (``encoding``, if
                       given, must be ``normalised: ...``)
cell_size              ``{"m": d}``, ``{"deg": d}`` or ``{"deg_ew": dx, "deg_ns": dy}``;
                       degrees → WGS84 metres at the centre latitude of
                       ``bounds_deg`` (``north``, ``south``)
=====================  =========================================================

ENVI keys
---------
``samples``, ``lines``, ``bands`` (must be 1), ``header offset`` (bytes,
default 0), ``data type`` (1 uint8, 2 int16, 4 float32, 12 uint16),
``byte order`` (0 little, 1 big; default 0), ``map info = {projection, ref
x, ref y, easting, northing, x size, y size, ..., units=Meters|Feet|Degrees}``
→ cells (feet × 0.3048; degrees as WGS84 metres at the raster's centre
latitude, from the northing at ``ref y``; without ``units=``, degrees for
``Geographic Lat/Lon``, else metres; a rotation is refused), ``data ignore
value`` → no-data. int16 and float32 samples are metres; uint8/uint16 are
codes (:mod:`.raw`'s height rule).
"""

from __future__ import annotations

import json
import math
import numbers
import pathlib
import re
from dataclasses import dataclass

from ..errors import HeightmapError
from .geodesy import degrees_to_metres
from .raw import file_size, sample_bits

__all__ = ["Sidecar", "find_sidecar"]

#: extension → the bit depth it fixes (``.raw`` and others take the sidecar's)
_EXT_BITS = {".r8": 8, ".r16": 16}
_UINT = {8: "uint8", 16: "uint16"}
_FORMAT_WORDS = {"raw", "unsigned", "8-bit", "16-bit", "little-endian", "big-endian", "row-major", "headerless"}
_FORMAT_EXAMPLE = '"raw, unsigned 16-bit little-endian, row-major, no header"'
_NORTH_FIRST = re.compile(r"\s*first row\s*=\s*north( edge)?\s*(,\s*first column\s*=\s*west( edge)?\s*)?", re.I)
_NORMALISED = re.compile(r"\s*normali[sz]ed\b", re.I)
_ENVI_TYPES = {1: "uint8", 2: "int16", 4: "float32", 12: "uint16"}
_ENVI_OTHER_TYPES = {3: "int32", 5: "float64", 6: "complex64", 9: "complex128", 13: "uint32", 14: "int64",
                     15: "uint64"}
_ENVI_ENTRY = re.compile(r"^[ \t]*([^=\n{}]+?)[ \t]*=[ \t]*(\{[^}]*\}|[^\n]*)", re.M)
#: ENVI ``units=`` (lower case) → metres a unit; None = degrees
_ENVI_UNITS = {"meters": 1.0, "feet": 0.3048, "degrees": None}


@dataclass(frozen=True)
class Sidecar:
    """What a RAW file's sidecar says."""

    path: pathlib.Path
    """The sidecar file."""
    width: int
    """Samples a row (west → east), ≥ 1."""
    height: int
    """Rows (north → south), ≥ 1."""
    sample: str
    """``"uint8"``/``"uint16"`` (codes) or ``"int16"``/``"float32"`` (metres)."""
    byte_order: str = "little"
    """``"little"`` or ``"big"``."""
    header_offset: int = 0
    """Bytes before the first sample."""
    elevation_range_m: tuple[float, float] | None = None
    """(lo, hi): codes 0..max map to lo..hi metres; None = the RAW height rule."""
    cell_xy_m: tuple[float, float] | None = None
    """(east-west, north-south) spacing in metres; None = not given."""
    cell_from: str = ""
    """How the spacing was converted (degrees, feet), for the note; "" for metres."""
    nodata_value: float | None = None
    """Samples equal to this are no-data."""

    @property
    def bits(self) -> int:
        """8, 16 or 32."""
        return sample_bits(self.sample)

    @property
    def note(self) -> str:
        """``"read maunga_whau_nz.json: 87 × 61 samples, 94..195 m, cells 10 m"``."""
        kind = " (ENVI)" if self.path.suffix.lower() == ".hdr" else ""
        typed = "" if self.sample == "uint16" else f"{self.sample} "
        parts = [f"{self.width} × {self.height} {typed}samples"]
        if self.byte_order == "big" and self.bits > 8:
            parts.append("big-endian")
        if self.header_offset:
            parts.append(f"{self.header_offset}-byte header")
        if self.elevation_range_m is not None:
            parts.append(f"{self.elevation_range_m[0]:g}..{self.elevation_range_m[1]:g} m")
        if self.cell_xy_m is not None:
            parts.append(f"cells {_cell_text(*self.cell_xy_m)}" + (f" ({self.cell_from})" if self.cell_from else ""))
        if self.nodata_value is not None:
            parts.append(f"no-data {self.nodata_value:g}")
        return f"read {self.path.name}{kind}: " + ", ".join(parts)


def _cell_text(x: float, y: float) -> str:
    return f"{x:.4g} m" if x == y else f"{x:.4g} m E-W × {y:.4g} m N-S"


def find_sidecar(data: pathlib.Path) -> Sidecar | None:
    """The sidecar of the RAW file ``data`` (module docstring), or None.

    Raises HeightmapError for a missing or unreadable ``data``, and for a
    sidecar it cannot use or that contradicts ``data``.
    """
    size = file_size(data)
    for side in dict.fromkeys((data.with_name(data.name + ".hdr"), data.with_suffix(".hdr"))):
        if side != data and side.is_file():
            found = _read_envi(side, data, size)
            if found is not None:
                return found
    side = data.with_suffix(".json")
    if side != data and side.is_file():
        return _read_json(side, data, size)
    return None


# ---------------------------------------------------------------------------
# shared
# ---------------------------------------------------------------------------

def _bad(side: pathlib.Path, data: pathlib.Path, reason: str, fix: str | None = None) -> HeightmapError:
    return HeightmapError(side, reason, fix or f"correct {side.name}, or move it away to load {data.name} "
                                               f"with explicit options only")


def _read_bytes(side: pathlib.Path, data: pathlib.Path) -> bytes:
    try:
        return side.read_bytes()
    except OSError as exc:
        raise _bad(side, data, f"cannot read this sidecar of {data.name}: {exc.strerror or exc}") from exc


def _check_fits(sc: Sidecar, data: pathlib.Path, size: int, depth: str, keys: tuple[str, str]) -> Sidecar:
    """``sc`` if its depth suits the extension and its layout fills ``data`` exactly."""
    ext = data.suffix.lower()
    ext_bits = _EXT_BITS.get(ext)
    if ext_bits is not None and ext_bits != sc.bits:
        raise _bad(sc.path, data, f"{depth} gives {sc.bits}-bit samples, but the {ext} extension of {data.name} "
                                  f"means {ext_bits}-bit")
    need = sc.header_offset + sc.width * sc.height * sc.bits // 8
    if need != size:
        offset = f" + header offset {sc.header_offset}" if sc.header_offset else ""
        raise _bad(sc.path, data, f"{keys[0]} {sc.width} × {keys[1]} {sc.height} × {sc.bits // 8} bytes{offset} = "
                                  f"{need} bytes by {depth}, but {data.name} has {size} bytes")
    return sc


# ---------------------------------------------------------------------------
# the project's JSON
# ---------------------------------------------------------------------------

def _shown(key: str, value) -> str:
    """``"width" = 87`` as the JSON holds it."""
    return f'"{key}" = {json.dumps(value)}'


def _read_json(side: pathlib.Path, data: pathlib.Path, size: int) -> Sidecar | None:
    """The JSON sidecar, or None when its ``"file"`` names another file."""
    try:
        meta = json.loads(_read_bytes(side, data).decode("utf-8"))
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError
        raise _bad(side, data, f"is not valid JSON ({exc}); it is read as the sidecar of {data.name}") from exc
    if not isinstance(meta, dict):
        raise _bad(side, data, f"holds a JSON {type(meta).__name__}, not an object; it is read as the sidecar "
                               f"of {data.name}")
    named = meta.get("file")
    if named is not None and not isinstance(named, str):
        raise _bad(side, data, f"{_shown('file', named)} is not a file name")
    if named is not None and named.casefold() != data.name.casefold():
        return None
    width, height = _json_count(side, data, meta, "width"), _json_count(side, data, meta, "height")
    bits, order, depth = _json_format(side, data, meta.get("format"))
    if bits is None:
        bits, depth = _bits_from_size(side, data, width, height, size)
    _json_row_order(side, data, meta.get("row_order"))
    cell, cell_from = _json_cells(side, data, meta)
    sc = Sidecar(side, width, height, _UINT[bits], byte_order=order, elevation_range_m=_json_range(side, data, meta),
                 cell_xy_m=cell, cell_from=cell_from)
    return _check_fits(sc, data, size, depth, ('"width"', '"height"'))


def _json_count(side, data, meta: dict, key: str) -> int:
    value = meta.get(key)
    if value is None:
        raise _bad(side, data, f'"{key}" is missing (the samples {"a row" if key == "width" else "a column"})')
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise _bad(side, data, f"{_shown(key, value)} is not a whole number >= 1")
    return value


def _json_number(side, data, meta: dict, key: str) -> float:
    value = meta.get(key)
    if value is None:
        raise _bad(side, data, f'"{key}" is missing')
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise _bad(side, data, f"{_shown(key, value)} is not a finite number")
    return float(value)


def _json_format(side, data, value) -> tuple[int | None, str, str]:
    """(bits or None when not stated, byte order, the key as shown) from ``"format"``."""
    if value is None:
        return None, "little", ""
    shown = _shown("format", value)
    words = re.split(r"[\s,;]+", value.lower().replace("no header", "headerless").strip(" ,;")) \
        if isinstance(value, str) else []
    unknown = [w for w in words if w not in _FORMAT_WORDS]
    if unknown or "raw" not in words:
        what = f"{unknown[0]!r} is not understood" if unknown else "does not say raw"
        raise _bad(side, data, f"{shown}: {what} (expected words like {_FORMAT_EXAMPLE})")
    depths = sorted({w for w in words if w.endswith("-bit")})
    orders = sorted({w for w in words if w.endswith("-endian")})
    if len(depths) > 1 or len(orders) > 1:
        raise _bad(side, data, f"{shown} contradicts itself ({' and '.join(depths if len(depths) > 1 else orders)})")
    bits = int(depths[0].removesuffix("-bit")) if depths else None
    return bits, orders[0].removesuffix("-endian") if orders else "little", shown


def _bits_from_size(side, data, width: int, height: int, size: int) -> tuple[int, str]:
    """(8 or 16, how it was found) when ``"format"`` gives no depth: the file size decides."""
    n = width * height
    if size in (n, 2 * n):
        bits = 8 * size // n
        return bits, f"{width} × {height} samples in {size} bytes"
    raise _bad(side, data, f'"width" {width} × "height" {height} = {n} samples need {n} bytes (8-bit) or '
                           f"{2 * n} bytes (16-bit), but {data.name} has {size} bytes")


def _json_row_order(side, data, value) -> None:
    if value is not None and not (isinstance(value, str) and _NORTH_FIRST.fullmatch(value)):
        raise _bad(side, data, f'{_shown("row_order", value)} is not north-first '
                               f'("first row = north edge, first column = west edge")',
                   f"store the rows north-first and correct {side.name}, or move it away and load "
                   f"{data.name} with flip_ns=True")


def _json_range(side, data, meta: dict) -> tuple[float, float] | None:
    """(min, max) metres of the normalised encoding, or None without min/max_elevation_m."""
    enc = meta.get("encoding")
    if enc is not None and not (isinstance(enc, str) and _NORMALISED.match(enc)):
        raise _bad(side, data, f'{_shown("encoding", enc)} is not understood (expected "normalised: elevation_m '
                               f'= min_elevation_m + value/65535*(max_elevation_m-min_elevation_m)")')
    if enc is None and "min_elevation_m" not in meta and "max_elevation_m" not in meta:
        return None
    lo, hi = _json_number(side, data, meta, "min_elevation_m"), _json_number(side, data, meta, "max_elevation_m")
    if lo > hi:
        raise _bad(side, data, f'{_shown("min_elevation_m", meta["min_elevation_m"])} is above '
                               f'{_shown("max_elevation_m", meta["max_elevation_m"])}')
    return lo, hi


def _positive(side, data, shown: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not (math.isfinite(value) and value > 0):
        raise _bad(side, data, f"{shown} must hold finite numbers > 0")
    return float(value)


def _json_cells(side, data, meta: dict) -> tuple[tuple[float, float] | None, str]:
    """((east-west, north-south) metres or None, how degrees were converted) from ``"cell_size"``."""
    cell = meta.get("cell_size")
    if cell is None:
        return None, ""
    shown = _shown("cell_size", cell)
    keys = [k for k in ("m", "deg", "deg_ew", "deg_ns") if isinstance(cell, dict) and k in cell]
    if keys == ["m"]:
        d = _positive(side, data, shown, cell["m"])
        return (d, d), ""
    if keys not in (["deg"], ["deg_ew", "deg_ns"]):
        raise _bad(side, data, f'{shown} is not understood (expected {{"m": metres}}, {{"deg": degrees}} or '
                               f'{{"deg_ew": degrees, "deg_ns": degrees}})')
    names = ("deg", "deg") if keys == ["deg"] else ("deg_ew", "deg_ns")
    dx, dy = (_positive(side, data, shown, cell[k]) for k in names)
    lat = _json_centre_latitude(side, data, meta)
    return degrees_to_metres(dx, dy, lat), _degrees_text(dx, dy, lat)


def _degrees_text(dx: float, dy: float, lat: float) -> str:
    """``"0.000833333° at 36.59° N, WGS84"`` (``dx° × dy°`` when they differ)."""
    angle = f"{dx:.6g}°" if dx == dy else f"{dx:.6g}° × {dy:.6g}°"
    return f"{angle} at {abs(lat):.4g}° {'N' if lat >= 0 else 'S'}, WGS84"


def _json_centre_latitude(side, data, meta: dict) -> float:
    bounds = meta.get("bounds_deg")
    north = bounds.get("north") if isinstance(bounds, dict) else None
    south = bounds.get("south") if isinstance(bounds, dict) else None
    ok = all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in (north, south))
    if not (ok and -90.0 <= south <= north <= 90.0):
        shown = _shown("bounds_deg", bounds) if "bounds_deg" in meta else '"bounds_deg" is missing'
        raise _bad(side, data, f'{shown}: a "cell_size" in degrees needs "north" >= "south" within -90..90 '
                               f"for its latitude")
    return (north + south) / 2.0


# ---------------------------------------------------------------------------
# ENVI
# ---------------------------------------------------------------------------

def _read_envi(side: pathlib.Path, data: pathlib.Path, size: int) -> Sidecar | None:
    """The ENVI header, or None when the file does not start with ``ENVI``."""
    raw = _read_bytes(side, data)
    if not raw.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"ENVI"):
        return None
    fields = {" ".join(k.lower().split()): v.strip() for k, v in _ENVI_ENTRY.findall(raw.decode("latin-1"))}
    width, height = _envi_int(side, data, fields, "samples", 1), _envi_int(side, data, fields, "lines", 1)
    bands = _envi_int(side, data, fields, "bands", 1, default=1)
    if bands != 1:
        raise _bad(side, data, f"bands = {bands}: a heightmap has one band", "export a single band")
    sample, depth = _envi_sample(side, data, fields)
    order = {"0": "little", "1": "big"}.get(fields.get("byte order", "0"))
    if order is None:
        raise _bad(side, data, f"byte order = {fields['byte order']} is not 0 (little-endian) or 1 (big-endian)")
    cell, cell_from = _envi_cells(side, data, fields, height)
    sc = Sidecar(side, width, height, sample, byte_order=order,
                 header_offset=_envi_int(side, data, fields, "header offset", 0, default=0),
                 cell_xy_m=cell, cell_from=cell_from, nodata_value=_envi_nodata(side, data, fields))
    return _check_fits(sc, data, size, depth, ("samples", "lines"))


def _envi_int(side, data, fields: dict, key: str, minimum: int, default: int | None = None) -> int:
    text = fields.get(key)
    if text is None:
        if default is None:
            raise _bad(side, data, f"{key} is missing")
        return default
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or value < minimum:
        raise _bad(side, data, f"{key} = {text} is not a whole number >= {minimum}")
    return value


def _envi_sample(side, data, fields: dict) -> tuple[str, str]:
    """(sample type, the key as shown) from ``data type``."""
    code = _envi_int(side, data, fields, "data type", 0)
    shown = f"data type = {fields['data type']}"
    if code not in _ENVI_TYPES:
        name = f" ({_ENVI_OTHER_TYPES[code]})" if code in _ENVI_OTHER_TYPES else ""
        supported = ", ".join(f"{c} = {t}" for c, t in _ENVI_TYPES.items())
        raise _bad(side, data, f"{shown}{name} is not supported ({supported})",
                   "convert the data to one of those types")
    return _ENVI_TYPES[code], f"{shown} ({_ENVI_TYPES[code]})"


def _envi_nodata(side, data, fields: dict) -> float | None:
    text = fields.get("data ignore value")
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        raise _bad(side, data, f"data ignore value = {text} is not a number") from None


def _envi_cells(side, data, fields: dict, lines: int) -> tuple[tuple[float, float] | None, str]:
    """((east-west, north-south) metres or None, how they were converted) from ``map info``."""
    text = fields.get("map info")
    if text is None:
        return None, ""
    shown = f"map info = {text}"
    items = [t.strip() for t in text.strip("{} \t\r\n").split(",")]
    named = {k.strip().lower(): v.strip() for k, _, v in (t.partition("=") for t in items if "=" in t)}
    plain = [t for t in items if "=" not in t]
    try:
        ref_y, northing, sx, sy = (float(plain[i]) for i in (2, 4, 5, 6))
        rotation = float(named.get("rotation", 0))
    except (IndexError, ValueError):
        raise _bad(side, data, f"{shown} is not {{projection, ref x, ref y, easting, northing, x size, y size, "
                               f"...}}") from None
    if not (math.isfinite(sx) and math.isfinite(sy) and sx > 0 and sy > 0):
        raise _bad(side, data, f"{shown}: x size {sx:g} and y size {sy:g} must be finite and > 0")
    if rotation != 0:
        raise _bad(side, data, f"{shown}: rotation {rotation:g}° is not supported (north-up grids only)",
                   "warp the raster north-up first")
    unit = named.get("units") or ("Degrees" if plain[0].lower().startswith("geographic") else "Meters")
    if unit.lower() not in _ENVI_UNITS:
        raise _bad(side, data, f"{shown}: units={unit} is not supported (Meters, Feet, Degrees)",
                   "pass cell_size_m= and move the header away, or correct its units")
    factor = _ENVI_UNITS[unit.lower()]
    if factor == 1.0:
        return (sx, sy), ""
    if factor is not None:
        feet = f"{sx:g} ft" if sx == sy else f"{sx:g} ft × {sy:g} ft"
        return (sx * factor, sy * factor), feet
    lat = northing - (lines / 2.0 - (ref_y - 1.0)) * sy
    if not (math.isfinite(lat) and -90.0 < lat < 90.0):
        raise _bad(side, data, f"{shown}: the raster's centre latitude {lat:g}° (from the northing, ref y and "
                               f"y size) is not inside -90..90")
    return degrees_to_metres(sx, sy, lat), _degrees_text(sx, sy, lat)
