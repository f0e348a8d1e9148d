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

Writers: ``.png`` 8/16-bit (default 16), ``.tif``/``.tiff`` 8/16-bit or
float (``bits=32``; default 16), ``.exr`` float only (default). Integer
writers quantise with rounding and refuse (never clip) values that do not fit.

OpenImageIO is imported inside the functions, so the model imports without it.
"""

from __future__ import annotations

import pathlib

import numpy as np

from ..errors import HeightmapError
from .raw import codes_to_metres, file_size, quantise, require_min_shape

__all__ = ["read_image", "write_image", "IMAGE_EXTENSIONS", "IMAGE_WRITE_BITS"]

IMAGE_EXTENSIONS = (".png", ".tif", ".tiff", ".exr")
#: allowed ``bits`` per extension when writing, first = default
IMAGE_WRITE_BITS = {".png": (16, 8), ".tif": (16, 8, 32), ".tiff": (16, 8, 32), ".exr": (32,)}


def _oiio(path):
    try:
        import OpenImageIO as oiio  # noqa: N813
    except ImportError as exc:
        raise HeightmapError(
            path, "OpenImageIO is not available, so images cannot be read or written",
            "install OpenImageIO or use .r16/.raw/.hgt/.ter",
        ) from exc
    return oiio


def read_image(path: pathlib.Path, *, flip_ns: bool, height_scale: float, elevation_range_m):
    """Returns (heights float32 north-up, nodata mask or None, notes)."""
    file_size(path)
    oiio = _oiio(path)
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    config.attribute("oiio:RawColor", 1)
    inp = oiio.ImageInput.open(str(path), config)
    if inp is None:
        raise HeightmapError(path, f"cannot read the image: {oiio.geterror() or 'unknown OpenImageIO error'}")
    notes: list[str] = []
    try:
        spec = inp.spec()
        width, height, nch = int(spec.width), int(spec.height), int(spec.nchannels)
        require_min_shape(path, height, width)
        base = spec.format.basetype
        B = oiio.BASETYPE
        if base == B.UINT8:
            kind, request, max_code = "code", "uint8", 255
        elif base == B.UINT16:
            kind, request, max_code = "code", "uint16", 65535
        elif base in (B.INT16, B.INT32):
            kind, request, max_code = "metres", "int16" if base == B.INT16 else "int32", None
        elif base in (B.HALF, B.FLOAT, B.DOUBLE):
            kind, request, max_code = "metres", "float", None
        else:
            raise HeightmapError(
                path, f"unsupported pixel type {spec.format} (supported: uint8, uint16, int16, int32, "
                      f"half, float, double)", "convert the image to 16-bit or float",
            )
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
    if nch > 1:
        names = list(spec.channelnames) if spec.channelnames else []
        first = f" ({names[0]})" if names else ""
        notes.append(f"used the first{first} of {nch} channels")

    mask = None
    if kind == "code":
        if elevation_range_m is None:
            factor = height_scale * (1.0 if max_code == 255 else 1.0 / 256.0)
            offset = 0.0
        else:
            lo, hi = elevation_range_m
            factor = (hi - lo) / max_code * height_scale
            offset = lo * height_scale
            notes.append(f"codes 0..{max_code} mapped to {lo:g}..{hi:g} m")
        heights = codes_to_metres(pixels, factor, offset, flip_ns)
    else:
        if elevation_range_m is not None:
            raise HeightmapError(
                path, f"elevation_range_m applies to 8/16-bit images only; this one is {spec.format} "
                      f"(already metres)", "leave elevation_range_m unset (use height_scale)",
            )
        src = pixels[::-1] if flip_ns else pixels
        heights = np.asarray(src, dtype=np.float64 if request != "float" else np.float32) * height_scale
        bad = ~np.isfinite(heights)
        heights = heights.astype(np.float32)
        bad |= ~np.isfinite(heights)
        if bad.any():
            mask = bad
    return heights, mask, notes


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
