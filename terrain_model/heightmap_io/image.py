"""Image heightmaps through OpenImageIO: 8/16-bit PNG and TIFF, float TIFF and EXR.

Height rule (metres = native × ``height_scale``):

* 8-bit image: native = value 0..255 (like RAW 8-bit);
* 16-bit image: native = value / 256 (like RAW 16-bit, so 65535 → 255.996 m);
* signed 16/32-bit integer image (e.g. an SRTM GeoTIFF): native = value in metres;
* float (half/float/double) image: native = value in metres.

``elevation_range_m=(lo, hi)`` (8/16-bit images only) instead maps code
0..255 / 0..65535 linearly to lo..hi metres; ``height_scale`` still multiplies.

Pixels are read raw, never colour-managed: the file's native integer type
or float is requested from OIIO (``read_image(0, 0, 0, 1, "uint16")`` etc.),
alpha is not (un)premultiplied (``oiio:UnassociatedAlpha``) and only the
first channel is read (a note says so when there are more). Rows are
north-up (image row 0 = north). NaN/inf pixels of float images are no-data.
Without OpenImageIO, uncompressed or deflate TIFFs are read with tifffile.

GeoTIFF (``.tif``/``.tiff``, tags read with tifffile, :mod:`.geotiff`): the
pixel scale in metres becomes the default cell size (east-west, north-south)
and GDAL_NODATA samples are no-data; a note says what was read. A TIFF
without geo tags, like any other image, defaults to 1 m cells. Without
tifffile the tags are not read (a note says so).

Writers: ``.png`` 8/16-bit (default 16), ``.tif``/``.tiff`` 8/16-bit or
float (``bits=32``; default 16), ``.exr`` float only (default). Integer
writers quantise with rounding and refuse (never clip) values that do not fit.

OpenImageIO and tifffile are imported inside the functions, so the model imports without them.
"""

from __future__ import annotations

import pathlib

import numpy as np

from ..errors import HeightmapError
from .geotiff import read_geotiff, read_tiff_pixels
from .raw import codes_to_metres, file_size, quantise, require_min_shape

__all__ = ["read_image", "write_image", "IMAGE_EXTENSIONS", "IMAGE_WRITE_BITS"]

IMAGE_EXTENSIONS = (".png", ".tif", ".tiff", ".exr")
#: allowed ``bits`` per extension when writing, first = default
IMAGE_WRITE_BITS = {".png": (16, 8), ".tif": (16, 8, 32), ".tiff": (16, 8, 32), ".exr": (32,)}


def _oiio_missing(path) -> HeightmapError:
    return HeightmapError(
        path, "OpenImageIO is not available, so images cannot be read or written",
        "install OpenImageIO or use .r16/.raw/.hgt/.ter",
    )


def _oiio(path):
    try:
        import OpenImageIO as oiio  # noqa: N813
    except ImportError as exc:
        raise _oiio_missing(path) from exc
    return oiio


_TIFF_EXTENSIONS = (".tif", ".tiff")
#: 8/16-bit code images: dtype → largest code; every other supported dtype is metres
_CODE_MAX = {np.dtype(np.uint8): 255, np.dtype(np.uint16): 65535}
_METRE_DTYPES = tuple(np.dtype(t) for t in (np.int16, np.int32, np.float16, np.float32, np.float64))


def _unsupported(path, what) -> HeightmapError:
    return HeightmapError(
        path, f"unsupported pixel type {what} (supported: uint8, uint16, int16, int32, half, float, double)",
        "convert the image to 16-bit or float",
    )


def _read_pixels_oiio(path: pathlib.Path, oiio) -> tuple[np.ndarray, int, str]:
    """(first channel, 2-D: uint8/uint16/int16/int32 or float32 for any float; channel count,
    first channel's name or "")."""
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    config.attribute("oiio:RawColor", 1)
    inp = oiio.ImageInput.open(str(path), config)
    if inp is None:
        raise HeightmapError(path, f"cannot read the image: {oiio.geterror() or 'unknown OpenImageIO error'}")
    try:
        spec = inp.spec()
        width, height, nch = int(spec.width), int(spec.height), int(spec.nchannels)
        require_min_shape(path, height, width)
        B = oiio.BASETYPE
        requests = {B.UINT8: "uint8", B.UINT16: "uint16", B.INT16: "int16", B.INT32: "int32",
                    B.HALF: "float", B.FLOAT: "float", B.DOUBLE: "float"}
        request = requests.get(spec.format.basetype)
        if request is None:
            raise _unsupported(path, spec.format)
        pixels = inp.read_image(0, 0, 0, 1, request)
        if pixels is None or inp.has_error:
            raise HeightmapError(
                path, f"cannot read the image pixels: {inp.geterror() or oiio.geterror() or 'read failed'}"
            )
    finally:
        inp.close()
    pixels = np.asarray(pixels)
    if pixels.ndim == 3:
        pixels = pixels[:, :, 0]
    elif pixels.ndim != 2:
        raise HeightmapError(path, f"unexpected pixel array shape {pixels.shape}")
    if pixels.shape != (height, width):
        raise HeightmapError(path, f"read {pixels.shape} pixels, expected {(height, width)}")
    names = list(spec.channelnames) if spec.channelnames else []
    return pixels, nch, names[0] if names else ""


def _read_pixels(path: pathlib.Path) -> tuple[np.ndarray, int, str]:
    """(first channel 2-D, channel count, its name or "") through OpenImageIO, or through
    tifffile for a TIFF when OpenImageIO is absent (:func:`.geotiff.read_tiff_pixels`)."""
    try:
        import OpenImageIO as oiio  # noqa: N813
    except ImportError as exc:
        found = read_tiff_pixels(path) if path.suffix.lower() in _TIFF_EXTENSIONS else None
        if found is None:
            raise _oiio_missing(path) from exc
    else:
        return _read_pixels_oiio(path, oiio)
    pixels, nch = found
    require_min_shape(path, *pixels.shape)
    if pixels.dtype not in _CODE_MAX and pixels.dtype not in _METRE_DTYPES:
        raise _unsupported(path, pixels.dtype)
    return pixels, nch, ""


def _to_metres(path, pixels: np.ndarray, flip_ns: bool, height_scale: float, elevation_range_m,
               notes: list[str]) -> tuple[np.ndarray, np.ndarray | None]:
    """(heights float32 north-up, mask of non-finite heights or None) by the height rule."""
    max_code = _CODE_MAX.get(pixels.dtype)
    if max_code is not None:
        if elevation_range_m is None:
            factor = height_scale * (1.0 if max_code == 255 else 1.0 / 256.0)
            offset = 0.0
        else:
            lo, hi = elevation_range_m
            factor = (hi - lo) / max_code * height_scale
            offset = lo * height_scale
            notes.append(f"codes 0..{max_code} mapped to {lo:g}..{hi:g} m")
        return codes_to_metres(pixels, factor, offset, flip_ns), None
    if elevation_range_m is not None:
        raise HeightmapError(
            path, f"elevation_range_m applies to 8/16-bit images only; this one is {pixels.dtype} "
                  f"(already metres)", "leave elevation_range_m unset (use height_scale)",
        )
    src = pixels[::-1] if flip_ns else pixels
    heights = np.asarray(src, dtype=np.float32 if pixels.dtype == np.float32 else np.float64) * height_scale
    bad = ~np.isfinite(heights)
    heights = heights.astype(np.float32)
    bad |= ~np.isfinite(heights)
    return heights, bad if bad.any() else None


def read_image(path: pathlib.Path, *, flip_ns: bool, height_scale: float, elevation_range_m,
               file_cell: bool = True):
    """Returns (heights float32 north-up, nodata mask or None, notes, default cell: 1.0 m, or
    a GeoTIFF's (east-west, north-south) metres).

    ``file_cell=False`` (the caller sets the cell size) skips the GeoTIFF's spacing.
    """
    file_size(path)
    # tags first: an unsupported georeferencing fails before a large raster is read
    geo, notes = read_geotiff(path, spacing=file_cell) if path.suffix.lower() in _TIFF_EXTENSIONS else (None, [])
    pixels, nch, first = _read_pixels(path)
    if nch > 1:
        notes.append(f"used the first{f' ({first})' if first else ''} of {nch} channels")
    heights, mask = _to_metres(path, pixels, flip_ns, height_scale, elevation_range_m, notes)
    if geo is None:
        return heights, mask, notes, 1.0
    nodata = geo.nodata_mask(pixels)
    count = 0 if nodata is None else int(np.count_nonzero(nodata))
    notes.append(geo.note(count))
    if count:
        nodata = nodata[::-1] if flip_ns else nodata
        mask = nodata if mask is None else mask | nodata
    return heights, mask, notes, geo.cell_xy_m or 1.0


def write_image(heights: np.ndarray, tmp_path: pathlib.Path, final_path: pathlib.Path, *, bits: int,
                flip_ns: bool, height_scale: float) -> None:
    oiio = _oiio(final_path)
    ext = final_path.suffix.lower()
    h = heights[::-1] if flip_ns else heights
    if bits == 8:
        pixels = quantise(final_path, h, height_scale, 0, 255, "an 8-bit image (0..255)", height_scale, np.uint8)
        fmt = "uint8"
    elif bits == 16:
        pixels = quantise(final_path, h, height_scale / 256.0, 0, 65535,
                          "a 16-bit image (codes 0..65535 = value/256 m)", height_scale, np.uint16)
        fmt = "uint16"
    else:
        if not np.all(np.isfinite(h)):
            raise HeightmapError(final_path, "the heightmap has NaN or infinite heights; nothing was written")
        pixels = (np.asarray(h, dtype=np.float64) / height_scale).astype(np.float32)
        if not np.all(np.isfinite(pixels)):
            raise HeightmapError(final_path, f"height_scale={height_scale:g} makes heights overflow float32")
        fmt = "float"
    rows, cols = pixels.shape
    pixels = np.ascontiguousarray(pixels).reshape(rows, cols, 1)  # OIIO wants (height, width, channels)
    spec = oiio.ImageSpec(cols, rows, 1, fmt)
    spec.channelnames = ("Y",)
    if ext == ".exr":
        spec.attribute("compression", "zip")
    out = oiio.ImageOutput.create(str(tmp_path))
    if out is None:
        raise HeightmapError(final_path, f"cannot create an image writer: {oiio.geterror()}")
    try:
        if not out.open(str(tmp_path), spec):
            raise HeightmapError(final_path, f"cannot open the image for writing: {out.geterror()}")
        if not out.write_image(pixels):
            raise HeightmapError(final_path, f"cannot write the image: {out.geterror()}")
    finally:
        ok = out.close()
    if not ok:
        raise HeightmapError(final_path, f"cannot finish writing the image: {out.geterror()}")
