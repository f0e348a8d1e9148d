"""Cycles' pixel filter for an Aqsis picture: render finer with a box, filter afterwards.

Cycles filters its samples with Blackman-Harris over ± :data:`CYCLES_FILTER_WIDTH` px
(its table spans twice the filter width, σ ≈ 0.42 px); Aqsis has no such filter, and
weighs a filter only at whole widths (docs/aqsis.md "The pixel filter's shape"). With
``pixel_filter="cycles"`` the RIB's picture frame renders :data:`SUPERSAMPLE`× the size
with a one-pixel box filter — the same micropolygons and samples a final pixel — into
uncompressed float OpenEXRs named by :func:`supersampled_name`, and :func:`finish`
applies Blackman-Harris and writes the image and the AOVs at the scene's size (bpy-free,
no OpenImageIO: ``terrain_model.exr`` reads Aqsis's files). Rendering the RIB by hand
leaves the ``*_x4.exr`` pictures for :func:`finish`.
"""

from __future__ import annotations

import math
import os
import pathlib

import numpy as np

from ..terrain_model import memory
from ..terrain_model.atomic import atomic_output
from ..terrain_model.exr import read_exr, read_exr_header, write_exr
from ..terrain_model.tiff import write_tiff
from .rsl_writer import ExportError

__all__ = ["PIXEL_FILTERS", "DEFAULT_PIXEL_FILTER", "SUPERSAMPLE", "CYCLES_FILTER_WIDTH",
           "supersample_of", "supersampled_name", "aqsis_images", "blackman_harris_down",
           "memory_needed", "check_memory", "finish"]

#: "mitchell": Aqsis filters (Mitchell 2×2, the nearest to Cycles' of its own); "cycles":
#: Cycles' Blackman-Harris, applied after Aqsis renders :data:`SUPERSAMPLE`× the size.
PIXEL_FILTERS = ("mitchell", "cycles")
DEFAULT_PIXEL_FILTER = "mitchell"
#: Aqsis's picture a side finer than the scene's for the "cycles" filter (16 sub-pixels).
SUPERSAMPLE = 4
#: Cycles' default pixel filter width (Film › Pixel Filter, px); the exported scenes keep it.
CYCLES_FILTER_WIDTH = 1.5
#: Bytes :func:`finish` holds per float sample of the k× picture: the file read whole and its
#: pixels (the first pass is k× smaller); measured peak growth 8.0 at 1280×800 RGB, 12 planned.
BYTES_PER_FINE_SAMPLE = 12


def supersample_of(pixel_filter: str) -> int:
    """The picture frame's size factor for ``pixel_filter`` (1 or :data:`SUPERSAMPLE`)."""
    return SUPERSAMPLE if pixel_filter == "cycles" else 1


def supersampled_name(name: str) -> str:
    """The file Aqsis writes for the output ``name`` under the "cycles" filter:
    ``terrain.tiff`` → ``terrain_x4.exr``, ``out_eff_Rock.exr`` → ``out_eff_Rock_x4.exr``."""
    stem = name.rsplit(".", 1)[0]
    return f"{stem}_x{SUPERSAMPLE}.exr"


def aqsis_images(names, pixel_filter: str) -> list:
    """What Aqsis writes for the outputs ``names`` (the image and the AOVs)."""
    return [supersampled_name(n) if pixel_filter == "cycles" else n for n in names]


def blackman_harris_down(img: np.ndarray, k: int, width: float = CYCLES_FILTER_WIDTH):
    """``img`` (H·k, W·k[, C]) filtered with Cycles' Blackman-Harris of ``width`` px (the
    window over 2·width: support ± width px) and sampled at the (H, W) pixel centres;
    separable, renormalised where the window passes the border; float32 stays float32 (the
    peak is about 1.3× the input), anything else is float64."""
    n = int(math.ceil(width * k))
    off = (np.arange(-n, n) + 0.5) / k                 # sub-pixel centres from the pixel's
    x = 2.0 * np.pi * (off / (2.0 * width) + 0.5)
    wts = 0.35875 - 0.48829 * np.cos(x) + 0.14128 * np.cos(2 * x) - 0.01168 * np.cos(3 * x)
    wts = np.where(np.abs(off) <= width, wts, 0.0)
    img = np.asarray(img)
    dtype = np.float32 if img.dtype == np.float32 else np.float64
    out = img.astype(dtype, copy=False)
    wts = wts.astype(dtype)
    for axis in (0, 1):
        a = np.moveaxis(out, axis, 0)
        m = a.shape[0] // k
        acc = np.zeros((m,) + a.shape[1:], dtype)
        norm = np.zeros((m,) + (1,) * (a.ndim - 1), dtype)
        for j, wt in zip(range(-n, n), wts):
            idx = np.arange(m) * k + k // 2 + j        # sub-pixel j of each output pixel
            ok = (idx >= 0) & (idx < a.shape[0])
            acc[ok] += wt * a[idx[ok]]
            norm[ok] += wt
        out = np.moveaxis(acc / norm, 0, axis)
    return out


def memory_needed(size, channels: int = 3, k: int = SUPERSAMPLE) -> int:
    """Bytes :func:`finish` holds at once for a ``size`` = (width, height) picture of
    ``channels`` float channels: :data:`BYTES_PER_FINE_SAMPLE` a sample of the k× picture."""
    return int(BYTES_PER_FINE_SAMPLE * int(size[0]) * k * int(size[1]) * k * int(channels))


def check_memory(where, size, channels: int = 3, *, k: int = SUPERSAMPLE, budget=None) -> None:
    """Refuse (one :class:`ExportError` at ``where``) a "cycles" filter whose k× picture
    would not fit in what this process may grow by (``memory.budget``), before Aqsis runs."""
    budget = budget if budget is not None else memory.budget()
    need, allowed = memory_needed(size, channels, k), budget.growth_bytes
    if allowed is not None and need > allowed:
        cols, rows = int(size[0]) * k, int(size[1]) * k
        raise ExportError(where, f"Cycles' pixel filter would need about "
                          f"{memory.format_bytes(need)} to filter the {cols}x{rows} picture, "
                          f"more than this machine allows now ({budget.describe()})",
                          "use --pixel-filter mitchell or a smaller --res / image size",
                          panel_fix="set Pixel Filter to Mitchell, or make the image smaller")


def _fine(folder: pathlib.Path, name: str, cols: int, rows: int, k: int):
    """Aqsis's k× picture for the output ``name``, checked from its header: (path, the
    channels in output order: R, G, B for a ``.tiff``); ExportError for a missing,
    unreadable or misshapen one."""
    src = folder / supersampled_name(name)
    try:
        shape, channels, _ = read_exr_header(src)
    except (OSError, ValueError) as exc:
        raise ExportError(src, f"cannot read Aqsis's {k}x picture: {exc}",
                          "render the folder's terrain.rib with aqsis first") from None
    if shape != (rows * k, cols * k):
        raise ExportError(src, f"is {shape[1]}x{shape[0]} px, expected "
                          f"{cols * k}x{rows * k} ({k}x {cols}x{rows})",
                          "render this export's terrain.rib again")
    if name.endswith((".tif", ".tiff")):
        rgb = [n for c in "RGB" for n in channels if n == c or n.endswith("." + c)][:3]
        if len(rgb) != 3:
            raise ExportError(src, f"holds channels {channels}, not R, G and B",
                              "render this export's terrain.rib again")
        return src, rgb
    return src, channels


def finish(folder, names, size, *, k: int = SUPERSAMPLE,
           width: float = CYCLES_FILTER_WIDTH) -> list:
    """Filter the ``*_x4.exr`` pictures Aqsis wrote in ``folder`` down to the outputs
    ``names`` at ``size`` = (width, height) px: a ``.tiff`` as 8-bit RGB (the sRGB picture,
    clipped and rounded, as Aqsis's ``Quantize "rgba" 255``), an ``.exr`` as float with
    Aqsis's channel names. Every fine picture's header is checked first (a missing or
    misshapen one raises :class:`ExportError` naming it and nothing is written), then each
    is read, filtered and written atomically in turn (one in memory at a time:
    :func:`memory_needed`) and the fine pictures are removed. Returns the outputs' paths."""
    folder = pathlib.Path(os.fspath(folder))
    cols, rows = int(size[0]), int(size[1])
    fine = [_fine(folder, name, cols, rows, k) for name in names]
    written = []
    for name, (src, channels) in zip(names, fine):
        px, stored, _ = read_exr(src)
        out = blackman_harris_down(px, k, width)[..., [stored.index(c) for c in channels]]
        del px
        dest = folder / name
        with atomic_output(dest, True, error=ExportError) as tmp:
            if name.endswith((".tif", ".tiff")):
                write_tiff(tmp, np.clip(np.floor(out * 255.0 + 0.5), 0, 255).astype(np.uint8))
            else:
                write_exr(tmp, out.astype(np.float32), channels=tuple(channels))
        written.append(dest)
    for src, _ in fine:
        src.unlink()
    return written
