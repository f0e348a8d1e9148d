"""Image error metrics for the benchmarks, all through OpenImageIO (bpy-free).

Renders are written as 32-bit float EXR (scene-linear Rec.709). Errors are
measured on the *display* image — the linear pixels turned into sRGB with
``ImageBufAlgo.colorconvert("linear", "sRGB")`` (the plain sRGB transfer
function: what the Standard view transform shows) and clipped to 0..1 with
``ImageBufAlgo.clamp`` — so an error is in sRGB 0..1 units, the units of an
8-bit PNG divided by 255. ``ImageBufAlgo.compare`` gives the RMSE over every
pixel and channel, the largest absolute difference, and the PSNR computed
from that RMSE (peak 1); ``ImageBufAlgo.computePixelStats`` the mean level.
"""

from __future__ import annotations

import math
import pathlib

import OpenImageIO as oiio
from OpenImageIO import ImageBufAlgo as IBA


def read_linear(path) -> oiio.ImageBuf:
    """The RGB channels of an EXR (scene-linear float)."""
    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        raise OSError(f"{path}: {buf.geterror()}")
    if buf.nchannels > 3:
        buf = IBA.channels(buf, (0, 1, 2))
    return buf


def display(path_or_buf) -> oiio.ImageBuf:
    """sRGB-encoded, clipped to 0..1 (what the Standard view transform displays)."""
    buf = path_or_buf if isinstance(path_or_buf, oiio.ImageBuf) else read_linear(path_or_buf)
    out = IBA.colorconvert(buf, "linear", "sRGB")
    if out.has_error:
        raise RuntimeError(out.geterror())
    return IBA.clamp(out, 0.0, 1.0)


def compare(a, b) -> dict:
    """RMSE, max |a − b| and PSNR (dB, from the RMSE, peak 1) of two display images."""
    r = IBA.compare(a, b, 1.0, 1.0)
    rmse = float(r.rms_error)
    psnr = float(r.PSNR) if rmse > 0 else math.inf
    return {"rmse": rmse, "max": float(r.maxerror), "psnr": psnr}


def compare_files(a, b, linear: bool = False) -> dict:
    """:func:`compare` of two EXR files (display images; ``linear=True``: raw linear pixels)."""
    if linear:
        return compare(read_linear(a), read_linear(b))
    return compare(display(a), display(b))


def mean_level(buf) -> float:
    """Mean over pixels and channels (``computePixelStats``)."""
    st = IBA.computePixelStats(buf)
    return float(sum(st.avg) / len(st.avg))


def exists(path) -> bool:
    return pathlib.Path(path).is_file()
